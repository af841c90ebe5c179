"""The paper's parameters and example, in one place (Sec. III, Fig. 5-6).

Every default of the library, the configuration files and the command line that stands for
"the paper's arm" comes from here: :meth:`Segment.symmetric
<dualtriangle.segment.Segment.symmetric>`, :meth:`Manipulator.symmetric
<dualtriangle.manipulator.Manipulator.symmetric>`, :data:`dualtriangle.config.DEFAULTS`, the
CLI's ``--a --b --k --L0`` and ``demo``, and the figures. The values are absolute and
independent (``docs/conventions.md``, "Units"): giving another ``b`` does not rescale ``a``.

This module imports nothing from the package, so every other module can use it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .manipulator import Manipulator

__all__ = [
    "CAPTION_A",
    "CAPTION_L0",
    "FORCE",
    "L0",
    "N_SEGMENTS",
    "Q0",
    "A",
    "B",
    "K",
    "caption_arm",
    "paper_arm",
]

#: Half-base ``a`` of each triangle (the paper's a/b = 1.1).
A = 1.1
#: Height ``b`` of each triangle: the length unit.
B = 1.0
#: Spring stiffness ``k``.
K = 1.0
#: Nominal rest length ``L0`` (the paper's L0/b = 0.7).
L0 = 0.7
#: Number of segments of the paper's arm.
N_SEGMENTS = 3
#: The paper's initial configuration of Fig. 5 and 6 (rad).
Q0 = (-0.1, 0.1, 0.1)
#: The example load: a downward end-point force of 0.05 k b (a small payload), used by the
#: README's example, the ``demo``'s loaded run and Fig. 6.
FORCE = (0.0, -0.05)
#: Fig. 6's printed caption gives other parameters than the text: a/b = 1.0, L0/b = 1.0
#: (``docs/conventions.md``, departure 12).
CAPTION_A = 1.0
CAPTION_L0 = 1.0


def paper_arm(n_segments: int = N_SEGMENTS) -> Manipulator:
    """The paper's arm: ``n_segments`` equal symmetric segments with :data:`A`, :data:`B`,
    :data:`K`, :data:`L0` (three for the paper's own)."""
    from .manipulator import Manipulator

    return Manipulator.symmetric(n_segments, a=A, b=B, k=K, L0=L0)


def caption_arm() -> Manipulator:
    """The three-segment arm of Fig. 6's printed caption (:data:`CAPTION_A`,
    :data:`CAPTION_L0`, with :data:`B` and :data:`K`)."""
    from .manipulator import Manipulator

    return Manipulator.symmetric(N_SEGMENTS, a=CAPTION_A, b=B, k=K, L0=CAPTION_L0)
