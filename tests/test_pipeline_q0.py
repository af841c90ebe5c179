"""q0 as ``solve`` and ``ik`` take it (the single-target fast paths of issue 9).

A finite configuration of n numbers is accepted whatever container holds it, with the same
answer bit for bit; anything not finite is refused naming q0; the caller's array is neither
written nor shared by ik's result.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dualtriangle import DualTriangleError, Manipulator
from dualtriangle.pipeline import solve
from dualtriangle.redundancy import ik

PAPER = Manipulator.symmetric(3)
TARGET = (4.5, 2.0)
FORCE = (0.0, -0.05)
# exactly representable in float32, so that every container holds the same three numbers
Q0 = (-0.125, 0.25, 0.0625)


def _bits(res):
    return [np.asarray(getattr(res, k), dtype=float).tobytes() for k in ("q", "rest_lengths")]


@pytest.mark.parametrize(
    "q0",
    [
        list(Q0),
        np.array(Q0),
        np.array(Q0, dtype=np.float32),
        np.array(Q0)[::-1][::-1],  # a strided view
    ],
    ids=["list", "float64", "float32", "view"],
)
def test_every_container_of_the_same_q0_gives_the_same_bits(q0):
    ref = solve(PAPER, TARGET, FORCE, Q0, simulate=False)
    res = solve(PAPER, TARGET, FORCE, q0, simulate=False)
    assert ref.status == "ok"
    assert _bits(res) == _bits(ref)
    assert res.q0.tolist() == list(Q0)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("at", [0, 1, 2])
def test_a_nonfinite_q0_is_refused_naming_q0(bad, at):
    q0 = list(Q0)
    q0[at] = bad
    for call in (
        lambda: solve(PAPER, TARGET, FORCE, q0, simulate=False),
        lambda: solve(PAPER, TARGET, FORCE, np.array(q0), simulate=False),
        lambda: ik(PAPER, TARGET, q0=np.array(q0)),
    ):
        with pytest.raises(DualTriangleError, match="q0 must be finite"):
            call()


def test_huge_finite_q0_is_accepted_and_beyond_the_limits():
    # finite entries whose sum overflows to inf: finite input, so no error; |q0| exceeds
    # every joint limit (at most pi), so the status is the q0 check's
    q0 = (1e308, 1e308, 0.0)
    assert math.isinf(sum(q0))
    res = solve(PAPER, TARGET, FORCE, q0, simulate=False)
    assert res.status == "joint_limits"
    assert "q0[0]" in res.message
    assert ik(PAPER, TARGET, q0=np.array(q0)).status == "joint_limits"


def test_the_callers_q0_is_not_written_nor_shared():
    q0 = np.array(Q0)
    res = solve(PAPER, TARGET, FORCE, q0, simulate=True)
    assert res.status == "ok"
    assert q0.tolist() == list(Q0)
    one = ik(PAPER, TARGET, q0=q0)
    assert one.q0 is not q0 and not np.shares_memory(one.q0, q0)
    q0[0] = 0.5
    assert one.q0.tolist() == list(Q0)
