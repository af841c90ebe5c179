"""dualtriangle: compliant serial manipulators built from dual-triangle tensegrity segments.

Reference implementation of Zhao, Pashkevich, Klimchik, Chablat, "Kinematic control of
compliant serial manipulators composed of dual-triangles". Units, frames and signs are
written down once in ``docs/conventions.md``.

>>> import dualtriangle as dt
>>> arm = dt.Manipulator.symmetric(n_segments=3, a=1.1, b=1.0, k=1.0, L0=0.7)
>>> sol = dt.solve(arm, (5.0, 1.0), force=(0.0, -0.05), q0=(-0.1, 0.1, 0.1))
>>> sol.success, str(sol.status)
(True, 'ok')
"""

from . import (
    compliance,
    deflection,
    design,
    kinematics,
    loads,
    obstacles,
    pipeline,
    presets,
    redundancy,
    segment,
    statics,
)
from .compliance import CartesianStiffness, cartesian_compliance, cartesian_stiffness
from .deflection import DeflectionResult, force_deflection
from .errors import STATUS_CODES, DualTriangleError, Status
from .kinematics import endpoint, jacobian, joint_positions, triangle_corners
from .loads import joint_torques, load_margin, potential_hessian
from .manipulator import Manipulator
from .pipeline import PathResult, SolveResult, circle_path, line_path, solve, solve_path, solve_plan
from .redundancy import OBJECTIVES, IKResult, ik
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
from .statics import SimulationResult, simulate

__version__ = "0.1.0"

__all__ = [
    "OBJECTIVES",
    "STATUS_CODES",
    "CartesianStiffness",
    "ControlLawResult",
    "DeflectionResult",
    "DualTriangleError",
    "EquilibriaResult",
    "IKResult",
    "Manipulator",
    "PathResult",
    "Segment",
    "SimulationResult",
    "SolveResult",
    "Status",
    "cartesian_compliance",
    "cartesian_stiffness",
    "circle_path",
    "compliance",
    "control_law",
    "deflection",
    "design",
    "endpoint",
    "equilibria",
    "force_deflection",
    "ik",
    "jacobian",
    "joint_positions",
    "joint_torques",
    "kinematics",
    "line_path",
    "load_margin",
    "loads",
    "obstacles",
    "pipeline",
    "potential_hessian",
    "presets",
    "redundancy",
    "segment",
    "simulate",
    "solve",
    "solve_path",
    "solve_plan",
    "spring_energy",
    "spring_lengths",
    "statics",
    "stiffness",
    "torque",
    "triangle_corners",
]
