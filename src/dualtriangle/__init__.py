"""dualtriangle: compliant serial manipulators built from dual-triangle tensegrity segments.

Reference implementation of Zhao, Pashkevich, Klimchik, Chablat, "Kinematic control of
compliant serial manipulators composed of dual-triangles". Units, frames and signs are
written down once in ``docs/conventions.md``.
"""

from . import kinematics, segment
from .errors import STATUS_CODES, DualTriangleError
from .kinematics import endpoint, jacobian, joint_positions, triangle_corners
from .manipulator import Manipulator
from .segment import (
    ControlLawResult,
    EquilibriaResult,
    Segment,
    control_law,
    equilibria,
    spring_energy,
    spring_lengths,
    stiffness,
    torque,
)

__version__ = "0.1.0"

__all__ = [
    "STATUS_CODES",
    "ControlLawResult",
    "DualTriangleError",
    "EquilibriaResult",
    "Manipulator",
    "Segment",
    "control_law",
    "endpoint",
    "equilibria",
    "jacobian",
    "joint_positions",
    "kinematics",
    "segment",
    "spring_energy",
    "spring_lengths",
    "stiffness",
    "torque",
    "triangle_corners",
]
