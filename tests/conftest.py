"""Shared test fixtures: the arms most tests use, built in one place.

Fixtures here are opt-in (a test asks for them by name); module-level helpers of the same
name in a test module are unaffected.
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers import mixed_arm

from dualtriangle import Manipulator


@pytest.fixture
def paper_arm() -> Manipulator:
    """The paper's arm (Sec. III): three equal symmetric segments, a/b = 1.1, L0/b = 0.7."""
    return Manipulator.symmetric(3)


@pytest.fixture
def paper_q0() -> np.ndarray:
    """The paper's initial configuration of Fig. 5 and 6, (-0.1, 0.1, 0.1) rad."""
    return np.array([-0.1, 0.1, 0.1])


@pytest.fixture
def unequal_arm() -> Manipulator:
    """Three unequal, asymmetric segments (different a, b per triangle, k2 = 1.5 k1)."""
    return mixed_arm(3)


@pytest.fixture
def eq2_failing_arm() -> Manipulator:
    """``--a 0.5 --L0 1.0``: fails eq. (2), whose threshold 2b(1 - (a/b)^2) is 1.5 b."""
    return Manipulator.symmetric(3, a=0.5, L0=1.0)


@pytest.fixture
def matplotlib_agg():
    """matplotlib with the Agg backend (files only); the test is skipped without it.

    matplotlib is the optional extra ``plot``: a test that draws, or runs ``figures`` or
    ``demo`` with figures, asks for this fixture so that it is skipped, not failing, when
    matplotlib is not installed.
    """
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    return matplotlib
