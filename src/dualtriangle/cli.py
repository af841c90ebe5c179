"""Command-line interface: ``dualtriangle SUBCOMMAND ...`` (also ``python -m dualtriangle``).

Contract:

- Every subcommand accepts ``--json`` and then prints exactly one JSON object on stdout (logs
  and progress go to stderr); success is ``{"status": "ok", ...}``, failure
  ``{"status": "error", "error": {"code": CODE, "message": TEXT}}``. JSON numbers are always
  finite; an absent value is ``null``.
- Exit status: 0 success; 1 a well-formed request without an acceptable answer; 2 invalid input
  (``invalid_parameters``, including bad flags and bad numbers: argparse errors are turned into
  the same JSON error object under ``--json``); 130 interrupted (Ctrl-C, code ``interrupted``:
  a clean message, never a traceback; what was finished is kept and said).
- Nothing long runs silently: ``path`` shows a progress bar on a terminal (lines every few
  seconds otherwise) and writes its CSV row by row; ``ik`` of n >= 4 segments shows the
  progress of its multi-start solver.
- Radians everywhere (arguments and JSON); the human-readable summaries add degrees.
- Segment parameters ``--a --b --k --L0`` (defaults 1.1, 1, 1, 0.7, absolute and independent) and
  ``--config FILE`` (TOML, see ``examples/arm.toml`` and :mod:`dualtriangle.config`) on every
  subcommand; a flag given on the command line overrides the file.

A :class:`~dualtriangle.errors.DualTriangleError` becomes the error object and Ctrl-C
(KeyboardInterrupt) the ``interrupted`` one; any other exception is a bug and propagates with its
traceback (exit 1) rather than being reported as an answer.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import json
import math
import os
import re
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from . import config as cfg
from . import presets
from ._signals import sigint_deferred
from .errors import OK, DualTriangleError, invalid
from .redundancy import OBJECTIVES, SOLVE_OBJECTIVES
from .segment import (
    control_law,
    equilibria,
    monotonicity_threshold,
    satisfies_monotonicity,
    stiffness,
)
from .transition import PATH_THRESHOLD, TRANSITIONS

if TYPE_CHECKING:
    from .pipeline import PathResult

__all__ = ["build_parser", "main"]

#: Default output folder of ``dualtriangle demo``.
DEMO_DIR = "dualtriangle-demo"
#: The demo's animation of its loaded path (in the output folder; with the figures).
DEMO_ANIMATION = "demo_path_loaded.gif"
#: The paper's example (Sec. III, Fig. 5-6): initial configuration of the demo.
DEMO_Q0 = presets.Q0
#: Load of the demo's loaded run (end-point force, units k b).
DEMO_FORCE = presets.FORCE
#: The demo path ends this fraction of the reach away from joint 1, at 45 degrees.
DEMO_END_FRACTION = 0.85
#: Waypoints of a ``path --line`` / ``--circle`` without ``--points``.
PATH_POINTS = 20
#: The objectives a motion plan minimises (the norms of the joint steps) and its planners
#: (:mod:`dualtriangle.motion_plan`; kept here so that --help costs no import).
PLAN_OBJECTIVES = ("min-norm", "sum-abs", "max-abs")
PLANNERS = ("lattice", "cells")
_PLAN_NORMS = {"min-norm": "2-norm", "sum-abs": "1-norm", "max-abs": "largest joint"}
#: Paths with at least this many waypoints report progress on stderr every ~10 % (not on a
#: terminal; a terminal gets a progress bar for every path).
PROGRESS_MIN_POINTS = 50
#: When stderr is not a terminal, a long computation writes a progress line at least this
#: often (seconds).
PROGRESS_INTERVAL = 5.0
#: Exit status of a run interrupted by Ctrl-C (128 + SIGINT, the shell's convention).
EXIT_INTERRUPTED = 130
#: A target error at most this (in units of b) is "on the target" in the text output.
ON_TARGET = 1e-9


# --------------------------------------------------------------------------------------
# Argument parsing that never exits on bad input


class _UsageError(Exception):
    """An argparse error (bad flag, bad number): reported as ``invalid_parameters``, exit 2."""

    def __init__(self, parser: argparse.ArgumentParser, message: str):
        super().__init__(message)
        self.parser = parser
        self.message = message


# argparse (3.11) only takes "-1" and "-.5" for negative numbers; accept "-1e-3" too, and let
# "-inf" / "-nan" reach the type check so that they get the "must be finite" message.
_NEGATIVE_NUMBER = re.compile(
    r"^-(?:\d+\.?\d*(?:[eE][+-]?\d+)?|\.\d+(?:[eE][+-]?\d+)?|inf|infinity|nan)$", re.IGNORECASE
)


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_NUMBER

    def error(self, message):  # argparse hook: raise instead of printing and exiting
        raise _UsageError(self, message)


def _finite(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}") from None
    if not math.isfinite(x):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return x


def _finite_or_inf(text: str) -> float:
    """A finite number or ``inf`` (an open upper bound)."""
    try:
        x = float(text)
    except ValueError:
        x = math.nan
    if math.isnan(x) or x == -math.inf:
        raise argparse.ArgumentTypeError(f"must be a finite number or inf, got {text!r}")
    return x


def _positive(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        x = math.nan
    if not math.isfinite(x) or x <= 0.0:
        raise argparse.ArgumentTypeError(f"must be a positive finite number, got {text!r}")
    return x


def _int_at_least(lo: int):
    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer >= {lo}, got {text!r}") from None
        if n < lo:
            raise argparse.ArgumentTypeError(f"must be an integer >= {lo}, got {text!r}")
        return n

    parse.__name__ = f"integer >= {lo}"
    return parse


def _common_options() -> _Parser:
    p = _Parser(add_help=False)
    g = p.add_argument_group("output and configuration")
    g.add_argument("--json", action="store_true", help="print exactly one JSON object on stdout")
    g.add_argument(
        "--config",
        metavar="FILE",
        help="TOML file with the arm, q0, force, objective (examples/arm.toml); flags override it",
    )
    s = p.add_argument_group("segment parameters (uniform symmetric arm; lengths in units of b)")
    for flag, default, text in (
        ("--a", presets.A, "half-base a of each triangle"),
        ("--b", presets.B, "height b of each triangle"),
        ("--k", presets.K, "spring stiffness k"),
        ("--L0", presets.L0, "nominal spring rest length L0"),
    ):
        s.add_argument(
            flag,
            type=_positive,
            default=None,
            metavar=flag[2:].upper() if flag != "--L0" else "L0",
            help=f"{text} (default {default})",
        )
    return p


def _transition_option(p) -> None:
    """``--transition direct|quasistatic`` (solve, path, demo)."""
    p.add_argument(
        "--transition",
        choices=TRANSITIONS,
        default=None,
        help=(
            "how the rest lengths are moved from q0's to the solution's: direct (one jump, the "
            "paper's; default) or quasistatic (in steps the arm follows; path: between "
            f"waypoints more than {PATH_THRESHOLD:g} rad apart in the largest joint)"
        ),
    )


def _constraint_options(p, *, load: bool = True, feasible: bool = True) -> None:
    """The constraints of the feasible resolution (solve, path, demo; ik: --joint-ranges;
    plan: all but --feasible, which a plan always is)."""
    g = p.add_argument_group("constraints (issue 10; units of b and k b^2)")
    if load and feasible:
        g.add_argument(
            "--feasible",
            action="store_true",
            default=None,
            help="the best configuration over those that satisfy every constraint (the "
            "global optimum of the objective; default: the paper's least-motion one, checked)",
        )
    if load:
        g.add_argument(
            "--rest-length-bounds",
            type=_finite_or_inf,
            nargs=2,
            default=None,
            metavar=("LMIN", "LMAX"),
            help="every rest length in [LMIN, LMAX] (LMAX may be inf; default > 0)",
        )
        g.add_argument(
            "--min-stiffness",
            type=_finite,
            default=None,
            metavar="H",
            help="smallest whole-chain Hessian eigenvalue under the load at least H "
            "(default > 0: stable)",
        )
        g.add_argument(
            "--min-load-margin",
            type=_finite,
            default=None,
            metavar="M",
            help="load margin at least M (>= 1): the load times M still held, stable and "
            "within the rest-length bounds",
        )
    g.add_argument(
        "--joint-ranges",
        type=_finite,
        nargs="+",
        default=None,
        metavar="LO HI",
        help="per-joint ranges LO1 HI1 ... LOn HIn inside the joint limits (rad)",
    )
    _obstacle_arguments(
        g,
        "an obstacle the arm's outline must keep clear of (repeatable): 'circle X Y R' or "
        "'polygon X1 Y1 X2 Y2 X3 Y3 ...' (convex); the arm must not overlap itself either",
        None,
    )
    g.add_argument(
        "--clearance",
        type=_finite,
        default=None,
        metavar="C",
        help="distance to keep from every obstacle, strictly (default 0)",
    )
    g.add_argument(
        "--base-wall",
        action="store_true",
        default=None,
        help="the half-plane x < 0 behind the base is an obstacle too",
    )


def _obstacle_arguments(g, obstacle_help: str, base_wall_help: str | None) -> None:
    """``--obstacle KIND ...`` (repeatable; read by :func:`_obstacles_from`) and, with a help
    text, ``--base-wall``: the constraint options' and ``animate``'s."""
    g.add_argument(
        "--obstacle",
        nargs="+",
        action="append",
        default=None,
        metavar="KIND",
        help=obstacle_help,
    )
    if base_wall_help is not None:
        g.add_argument("--base-wall", action="store_true", default=None, help=base_wall_help)


def _constraint_kwargs(args, config) -> dict:
    """The constraint keywords of solve / solve_path from the flags and the config file."""
    return cfg.resolve_constraints(
        config,
        feasible=getattr(args, "feasible", None),
        rest_length_bounds=getattr(args, "rest_length_bounds", None),
        min_stiffness=getattr(args, "min_stiffness", None),
        min_load_margin=getattr(args, "min_load_margin", None),
        joint_ranges=args.joint_ranges,
        obstacles=_obstacles_from(args.obstacle),
        clearance=args.clearance,
        base_wall=args.base_wall,
    )


def _obstacles_from(specs) -> list | None:
    """``--obstacle circle X Y R`` / ``--obstacle polygon X1 Y1 ...`` into obstacle objects."""
    if specs is None:
        return None
    from .obstacles import Circle, Polygon

    out: list = []
    for spec in specs:
        kind, rest = spec[0].lower(), spec[1:]
        try:
            nums = [_finite(x) for x in rest]
        except argparse.ArgumentTypeError as e:
            raise invalid(f"--obstacle {' '.join(spec)}: {e}") from None
        if kind == "circle" and len(nums) == 3:
            out.append(Circle(np.asarray(nums[:2]), nums[2]))
        elif kind == "polygon" and len(nums) >= 6 and len(nums) % 2 == 0:
            out.append(Polygon(np.reshape(nums, (-1, 2))))
        else:
            raise invalid(
                f"--obstacle takes 'circle X Y R' or 'polygon X1 Y1 X2 Y2 X3 Y3 ...' (at least "
                f"three vertices), got {' '.join(spec)!r}"
            )
    return out


def _feasible_payload(sol) -> dict:
    """The JSON of ``feasible=True``: active constraints and the cost of feasibility."""
    if not sol.feasible:
        return {}
    return {
        "feasible": True,
        "active_constraints": list(sol.active_constraints),
        "feasibility_cost": float(sol.feasibility_cost),
    }


def _transition_payload(sol) -> dict:
    """The JSON ``transition`` object of a quasi-static solve (empty for direct)."""
    if sol.transition != "quasistatic":
        return {}
    return {
        "transition": {
            "mode": "quasistatic",
            "steps": int(sol.transition_steps),
            "fraction": float(sol.transition_fraction),
            "max_deviation": float(sol.transition_max_deviation),
            "min_rest_length": float(sol.transition_min_rest_length),
            "min_eigenvalue": float(sol.transition_min_eigenvalue),
        }
    }


def _arm_options(
    *,
    q0: bool = True,
    objective: bool = True,
    force: bool = True,
    segments=True,
    force_help: str = "end-point force (default 0 0)",
    objectives=None,
):
    p = _Parser(add_help=False)
    g = p.add_argument_group("manipulator and request")
    if segments:
        g.add_argument(
            "--segments",
            type=_int_at_least(1),
            default=None,
            metavar="N",
            help="number of segments of the uniform arm (default 3)",
        )
    if q0:
        g.add_argument(
            "--q0",
            type=_finite,
            nargs="+",
            default=None,
            metavar="Q",
            help=(
                "initial configuration, one angle per segment, rad (default: straight, q = 0); "
                "list it after any positional arguments"
            ),
        )
    if objective:
        g.add_argument(
            "--objective",
            choices=OBJECTIVES if objectives is None else objectives,
            default=None,
            help="redundancy resolution objective (default min-norm)"
            + (
                "; linearized-obstacles: the follow-up paper's linearised steps among circular "
                "obstacles (needs --obstacle circle ...)"
                if objectives is not None
                else ""
            ),
        )
    if force:
        g.add_argument(
            "--force",
            type=_finite,
            nargs=2,
            default=None,
            metavar=("FX", "FY"),
            help=force_help,
        )
    return p


def build_parser() -> argparse.ArgumentParser:
    """The ``dualtriangle`` argument parser (errors raise instead of exiting)."""
    common = _common_options()
    parser = _Parser(
        prog="dualtriangle",
        description=(
            "Kinematic control of compliant serial manipulators built from dual-triangle "
            "segments (Zhao, Pashkevich, Klimchik, Chablat). Angles in radians; lengths in "
            "units of b. Every subcommand takes --json."
        ),
        epilog=(
            "Exit status: 0 success, 1 no acceptable answer, 2 invalid input, 130 interrupted "
            "(Ctrl-C)."
        ),
    )
    # accepted before the subcommand too (the output mode is read from argv by main())
    parser.add_argument("--json", dest="json_anywhere", action="store_true", help=argparse.SUPPRESS)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    p = sub.add_parser(
        "control-law",
        parents=[common],
        help="control input Delta for a desired angle q (eq. 4-5)",
        description="Control input Delta that holds one segment at angle Q under torque M_ext.",
    )
    p.add_argument("q", type=_finite, metavar="Q", help="desired joint angle (rad)")
    p.add_argument("--m-ext", type=_finite, default=0.0, metavar="M", help="external torque")
    p.add_argument(
        "--segment", type=_int_at_least(1), default=None, metavar="I", help=_SEGMENT_HELP
    )
    p.set_defaults(handler=_cmd_control_law)

    p = sub.add_parser(
        "equilibria",
        parents=[common],
        help="all equilibria of one segment for given rest lengths",
        description=(
            "All equilibria M(q) + M_ext = 0 inside the joint limits, sorted by q. The rest "
            "lengths are given, so --L0 does not act here."
        ),
    )
    p.add_argument(
        "--rest-lengths",
        type=_finite,
        nargs=2,
        required=True,
        metavar=("L1_0", "L2_0"),
        help="spring rest lengths",
    )
    p.add_argument("--m-ext", type=_finite, default=0.0, metavar="M", help="external torque")
    p.add_argument(
        "--segment", type=_int_at_least(1), default=None, metavar="I", help=_SEGMENT_HELP
    )
    p.set_defaults(handler=_cmd_equilibria)

    p = sub.add_parser(
        "figures",
        parents=[common, _arm_options(q0=False, objective=False, force=False)],
        help="write the paper's figures as PNG files",
        description=(
            "Write the paper's figures (fig2_..., fig3_..., ...) as PNG files, for the paper's "
            "arm or the one given by --a --b --k --L0 --segments / --config: fig2-3 use its "
            "(first) segment, fig4-6 draw the arm (fig5-6 need 3 segments and are skipped "
            "otherwise), fig6_caption keeps the caption's a/b = 1, L0/b = 1."
        ),
    )
    p.add_argument(
        "--out",
        default="figures",
        metavar="DIR",
        help="output folder (default figures); created if missing, its parent must exist",
    )
    p.add_argument(
        "--only",
        nargs="+",
        default=None,
        metavar="NAME",
        help="only these figures: fig2 ... fig6, fig6_caption, or numbers (6 = both fig6 files)",
    )
    p.set_defaults(handler=_cmd_figures)

    p = sub.add_parser(
        "ik",
        parents=[common, _arm_options(force=False)],
        help="inverse kinematics with redundancy resolution",
        description="Configuration q that puts the end-point at (X, Y), by the chosen objective.",
    )
    p.add_argument("x", type=_finite, metavar="X", help="target end-point x (units of b)")
    p.add_argument("y", type=_finite, metavar="Y", help="target end-point y (units of b)")
    p.add_argument(
        "--no-progress",
        action="store_true",
        help="no progress on stderr (shown for n >= 4 segments, the multi-start solver)",
    )
    _constraint_options(p, load=False)
    p.set_defaults(handler=_cmd_ik)

    p = sub.add_parser(
        "solve",
        parents=[common, _arm_options(objectives=SOLVE_OBJECTIVES)],
        help="rest lengths that put the end-point at (X, Y) under a load, confirmed by simulation",
        description=(
            "The paper's control algorithm under load: q by redundancy resolution, tau = J^T F, "
            "Delta per segment, rest lengths; stability and load margin; simulated from q0."
        ),
    )
    p.add_argument("x", type=_finite, metavar="X", help="target end-point x (units of b)")
    p.add_argument("y", type=_finite, metavar="Y", help="target end-point y (units of b)")
    _transition_option(p)
    _constraint_options(p)
    p.set_defaults(handler=_cmd_solve)

    p = sub.add_parser(
        "simulate",
        parents=[common, _arm_options(q0=False, objective=False, segments=False)],
        help="equilibrium the chain settles into for given rest lengths",
        description=(
            "Forward statics: release the chain from --q-start and find its equilibrium. An "
            "equilibrium that is not a minimum is unstable_equilibrium (exit 1), with where the "
            "chain falls from it (falls_to). The rest lengths are given, so --L0 does not act."
        ),
    )
    p.add_argument(
        "--rest-lengths",
        type=_finite,
        nargs="+",
        required=True,
        metavar="L",
        help="2n rest lengths L11 L12 L21 L22 ... (n follows from the count)",
    )
    p.add_argument(
        "--q-start",
        type=_finite,
        nargs="+",
        default=None,
        metavar="Q",
        help="start configuration (default: the file's q0, else straight)",
    )
    p.set_defaults(handler=_cmd_simulate)

    p = sub.add_parser(
        "path",
        parents=[common, _arm_options(objectives=SOLVE_OBJECTIVES)],
        help="solve a sequence of targets (line, circle or CSV) into a CSV file",
        description=(
            "Solve every waypoint from the previous waypoint's configuration (the first from "
            "q0), each confirmed by simulation; one CSV row per waypoint."
        ),
    )
    _transition_option(p)
    _constraint_options(p)
    shape = p.add_mutually_exclusive_group(required=True)
    shape.add_argument(
        "--line",
        type=_finite,
        nargs=4,
        metavar=("X0", "Y0", "X1", "Y1"),
        help="waypoints equally spaced on the straight line from (X0, Y0) to (X1, Y1), both "
        "ends included",
    )
    shape.add_argument(
        "--circle",
        type=_finite,
        nargs=3,
        metavar=("CX", "CY", "R"),
        help="waypoints on the circle of centre (CX, CY) and radius R, counter-clockwise from "
        "(CX + R, CY) and back to it (closed: the last waypoint is the first)",
    )
    shape.add_argument(
        "--csv",
        metavar="FILE",
        help="waypoints from a CSV file with a header naming columns x and y (every row has "
        "the header's number of fields)",
    )
    p.add_argument(
        "--points",
        type=_int_at_least(2),
        default=None,
        metavar="N",
        help=f"waypoints on a line or circle (default {PATH_POINTS}); not with --csv",
    )
    p.add_argument(
        "--out",
        required=True,
        metavar="FILE.csv",
        help="CSV file to write, row by row as the waypoints are solved (its folder must exist; "
        "not the --csv input)",
    )
    p.add_argument(
        "--no-progress",
        action="store_true",
        help="no progress on stderr (a bar on a terminal, else a line every few seconds)",
    )
    p.add_argument(
        "--ellipses",
        default=None,
        metavar="FILE.png",
        help="also draw the arm along the path with the compliance ellipse of every solved "
        "waypoint (C = J H^-1 J^T: the end-point displacement per unit force)",
    )
    p.add_argument(
        "--plan",
        action="store_true",
        help="with --obstacle: plan the whole path first, so that the motion "
        "between waypoints is collision-free too (least total motion over the sampled free "
        "configurations; JSON 'plan' says what is guaranteed)",
    )
    p.set_defaults(handler=_cmd_path)

    p = sub.add_parser(
        "plan",
        parents=[common, _arm_options(objectives=PLAN_OBJECTIVES)],
        help="plan a collision-free motion from q0 to a target (X, Y) into a path CSV",
        description=(
            "Plan a motion from q0 to a configuration reaching (X, Y) that keeps clear of the "
            "obstacles (and itself) and keeps every constraint along the whole swept motion, "
            "shortest in the objective's norm (min-norm: the 2-norm of the joint steps, "
            "sum-abs: the 1-norm, max-abs: the largest joint); then solve every planned "
            "configuration as a path waypoint (control law, checks, simulation from the "
            "previous one), written as a path CSV that path --csv and animate read."
        ),
    )
    p.add_argument("x", type=_finite, metavar="X", help="target end-point x (units of b)")
    p.add_argument("y", type=_finite, metavar="Y", help="target end-point y (units of b)")
    p.add_argument(
        "--planner",
        choices=PLANNERS,
        default="lattice",
        help="lattice (default): a graph search in joint space, shortcut and re-checked; "
        "cells: the follow-up paper's dynamic programming over a 20 x 20 grid of end-point "
        "cells with its linearised steps (a baseline)",
    )
    _constraint_options(p, feasible=False)
    p.add_argument(
        "--out",
        required=True,
        metavar="FILE.csv",
        help="path CSV to write, row by row as the planned waypoints are solved",
    )
    p.add_argument(
        "--figure",
        default=None,
        metavar="FILE.png",
        help="also draw the arm along the motion among the obstacles and the clearance along "
        "the swept motion",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress on stderr")
    p.set_defaults(handler=_cmd_plan)

    p = sub.add_parser(
        "demo",
        parents=[
            common,
            _arm_options(
                objectives=SOLVE_OBJECTIVES,
                objective=True,
                force=True,
                q0=True,
                force_help=(
                    "end-point force of the loaded run (default "
                    f"{DEMO_FORCE[0]:g} {DEMO_FORCE[1]:g}, or the --config file's force); the "
                    "unloaded run has none"
                ),
            ),
        ],
        help="the paper's 3-segment example along a path, unloaded and loaded (start here)",
        description=(
            f"The paper's example (a/b = {presets.A / presets.B:g}, "
            f"L0/b = {presets.L0 / presets.B:g}, q0 = {DEMO_Q0}) moved along a "
            "straight line, from the end-point at q0 to the point at "
            f"{DEMO_END_FRACTION:g} of the reach from joint 1 at 45 degrees, first unloaded, "
            f"then under the end-point force F = ({DEMO_FORCE[0]:g}, {DEMO_FORCE[1]:g}) "
            "(--force), every waypoint confirmed by the statics simulator; writes the path "
            "CSVs, figures and an animation of the loaded path (GIF) to --out."
        ),
    )
    p.add_argument(
        "--out",
        default=DEMO_DIR,
        metavar="DIR",
        help=f"output folder (default {DEMO_DIR}); created if missing, its parent must exist",
    )
    p.add_argument(
        "--points",
        type=_int_at_least(2),
        default=20,
        metavar="N",
        help="waypoints on the demo path (default 20)",
    )
    p.add_argument("--no-figures", action="store_true", help="write only the CSV files")
    _transition_option(p)
    _constraint_options(p)
    p.set_defaults(handler=_cmd_demo)

    _add_design_map(sub)
    _add_deflection_parser(sub, common)

    mass = _Parser(add_help=False)
    mass.add_argument(
        "--masses",
        type=_positive,
        nargs="+",
        default=None,
        metavar="M",
        help="mass of every segment, one for all or one per segment (default 1; the time unit "
        "is sqrt(m/k))",
    )

    p = sub.add_parser(
        "export-mjcf",
        parents=[common, _arm_options(), mass],
        help="write the arm as a MuJoCo MJCF model",
        description=(
            "Write the arm as an MJCF model (docs/conventions.md, The MuJoCo model): the rest "
            "lengths of the solution for --target X Y (solved as solve does), or the given "
            "--rest-lengths; keyframe q0, damping and timestep by the model rules."
        ),
    )
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument(
        "--target",
        type=_finite,
        nargs=2,
        metavar=("X", "Y"),
        help="solve for this end-point (under --force, from --q0) and export its rest lengths",
    )
    what.add_argument(
        "--rest-lengths",
        type=_finite,
        nargs="+",
        metavar="L",
        help="2n rest lengths L11 L12 L21 L22 ... (the model is linearised at q0)",
    )
    p.add_argument("--out", required=True, metavar="FILE.xml", help="MJCF file to write")
    p.set_defaults(handler=_cmd_export_mjcf)

    p = sub.add_parser(
        "mujoco",
        parents=[common, _arm_options(objectives=SOLVE_OBJECTIVES), mass],
        help="solve as solve does, then confirm the solution dynamically in MuJoCo",
        description=(
            "Solve for (X, Y) as solve does, then run the MuJoCo model from q0 (with q0's "
            "control inputs under the load), the rest lengths moved smoothly to the solution's "
            "(with --transition quasistatic: through the quasi-static transition's inputs, one "
            "smooth ramp per step), until the motion settles; a settled end-point more than "
            "1e-6 b off, or no settling within the time cap, is simulation_mismatch."
        ),
    )
    p.add_argument("x", type=_finite, metavar="X", help="target end-point x (units of b)")
    p.add_argument("y", type=_finite, metavar="Y", help="target end-point y (units of b)")
    p.add_argument("--save-model", metavar="FILE.xml", default=None, help="also write the model")
    _transition_option(p)
    _constraint_options(p)
    p.set_defaults(handler=_cmd_mujoco)

    p = sub.add_parser(
        "mujoco-path",
        parents=[common, _arm_options(), mass],
        help="solve a path, then move MuJoCo's arm along it (time series CSV / Parquet)",
        description=(
            "Solve the waypoints as path does, then move the MuJoCo model along them: the rest "
            "lengths ramped smoothly from waypoint to waypoint, the arm settled at each; writes "
            "the time series (time, q, end-point, rest lengths, spring lengths, tensions, "
            "waypoint) to --out (.csv, or .parquet with pyarrow) and reports the settling "
            "error at every waypoint."
        ),
    )
    shape = p.add_mutually_exclusive_group(required=True)
    shape.add_argument("--line", type=_finite, nargs=4, metavar=("X0", "Y0", "X1", "Y1"))
    shape.add_argument("--circle", type=_finite, nargs=3, metavar=("CX", "CY", "R"))
    shape.add_argument("--csv", metavar="FILE", help="waypoints from a CSV with columns x, y")
    shape.add_argument(
        "--demo", action="store_true", help="the demo's path (from q0 into the upper workspace)"
    )
    p.add_argument("--points", type=_int_at_least(2), default=None, metavar="N")
    p.add_argument(
        "--out", required=True, metavar="FILE", help="time series, .csv or .parquet (pyarrow)"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress on stderr")
    _transition_option(p)
    p.set_defaults(handler=_cmd_mujoco_path)

    p = sub.add_parser(
        "animate",
        parents=[common, _arm_options(q0=False, objective=False, force=False)],
        help="render a move (path CSV or MuJoCo time series) as a GIF or MP4",
        description=(
            "Render a move as GIF (Pillow) or MP4 (ffmpeg on PATH, else the one of the extra "
            "dualtriangle[video], imageio-ffmpeg): a path CSV written by path (one "
            "frame per solved waypoint) or a time series written by mujoco-path (frames equally "
            "spaced in time); springs coloured by tension with a colour bar, the end-point "
            "trace, the targets, the load arrow and a counter. Give the arm the file was made "
            "for (arm flags or --config)."
        ),
    )
    p.add_argument("--from", dest="source", required=True, metavar="FILE", help="CSV to render")
    p.add_argument("--out", required=True, metavar="FILE", help="animation, .gif or .mp4")
    p.add_argument("--fps", type=_int_at_least(1), default=10, help="frames per second (10)")
    p.add_argument("--dpi", type=_int_at_least(1), default=80, help="dots per inch (80)")
    p.add_argument(
        "--frames",
        type=_int_at_least(1),
        default=None,
        metavar="N",
        help="number of frames (default: every waypoint of a path, 120 of a time series)",
    )
    _obstacle_arguments(
        p,
        "an obstacle to draw in every frame (repeatable): 'circle X Y R' or 'polygon X1 Y1 X2 Y2 "
        "X3 Y3 ...', as for plan and path (default: the config file's obstacles)",
        "draw the half-plane x < 0 behind the base (as for plan and path)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(handler=_cmd_animate)

    _add_sweep_parser(sub, common)
    return parser


def _axis_values(name: str, text: str) -> np.ndarray:
    """``V0:V1:N`` or ``V`` (the sweep's grid syntax, :func:`sweep.parse_axis`) as an array."""
    from .sweep import parse_axis

    axis = parse_axis(name, text)
    return axis.values(np.arange(axis.num))


def _points_values(name: str, text: str, columns: tuple[str, str]) -> np.ndarray:
    """``X0:X1:NX,Y0:Y1:NY`` or a CSV file (:func:`sweep.parse_points`) as an (M, 2) array."""
    from .sweep import parse_points

    pts = parse_points(name, text, columns)
    return pts.at(np.arange(len(pts)))


def _add_design_map(sub) -> None:
    p = sub.add_parser(
        "design-map",
        parents=[_arm_options(segments=True)],
        help="eq. (2) region, straight-chain critical load and solvability over a/b x L0/b",
        description=(
            "Over a grid of a/b and L0/b (n equal symmetric segments, b = k = 1): whether eq. (2) "
            "holds, the straight chain's critical compressive load, the fraction of a target "
            "grid that solve accepts and the smallest rest length met. Writes a CSV file (one "
            "row per cell) and optionally a figure."
        ),
    )
    p.add_argument("--json", action="store_true", help="print exactly one JSON object on stdout")
    p.add_argument(
        "--a-over-b",
        default="0.6:1.4:9",
        metavar="LO:HI:N",
        help="values of a/b (default 0.6:1.4:9)",
    )
    p.add_argument(
        "--L0-over-b",
        default="0.2:1.2:11",
        metavar="LO:HI:N",
        help="values of L0/b (default 0.2:1.2:11)",
    )
    p.add_argument(
        "--targets",
        default="1:5.5:10,-3:3:10",
        metavar="X0:X1:NX,Y0:Y1:NY|FILE",
        help="targets solved in every cell: a grid or a CSV file with columns x, y (units of b; "
        "default 1:5.5:10,-3:3:10)",
    )
    p.add_argument("--simulate", action="store_true", help="confirm every solution (slower)")
    p.add_argument("--out", required=True, metavar="FILE.csv", help="CSV file to write")
    p.add_argument("--figure", default=None, metavar="FILE.png", help="also write a figure")
    p.add_argument("--no-progress", action="store_true", help="no progress on stderr")
    p.set_defaults(handler=_cmd_design_map)


_SEGMENT_HELP = "segment number (from 1) of a --config file with [[segments]] tables (default 1)"


# --------------------------------------------------------------------------------------
# Reports and output


@dataclass
class _Report:
    """What a subcommand answers: the JSON payload, a human summary and the exit status."""

    payload: dict
    text: str
    exit_code: int = 0


class _Interrupted(Exception):
    """Ctrl-C inside a command that says what it finished (rows written, files kept)."""

    def __init__(self, message: str, extra: dict | None = None):
        super().__init__(message)
        self.message = message
        self.extra = extra or {}


def _exit_for(code: str) -> int:
    if code == "invalid_parameters":
        return 2
    if code == "interrupted":
        return EXIT_INTERRUPTED
    return 1


def _plural(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


# NumPy >= 2 writes scalars as np.float64(1.5) in repr(); messages are for people.
_NUMPY_SCALAR_REPR = re.compile(r"np\.(?:float|int|uint|bool_?)\d*\(([^()]*)\)")


def _error_report(code: str, message: str, extra: dict | None = None, text: str = "") -> _Report:
    message = _NUMPY_SCALAR_REPR.sub(r"\1", message)
    payload = {"status": "error", "error": {"code": code, "message": message}}
    if extra:
        payload.update(extra)
    return _Report(payload, text or f"error [{code}]: {message}", _exit_for(code))


def _clean(obj):
    """JSON-safe copy: numpy scalars and arrays to Python, non-finite floats to None."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        # + 0.0 turns -0.0 (e.g. the negated zero of a straight pose) into 0.0
        return x + 0.0 if math.isfinite(x) else None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def _dumps(payload: dict) -> str:
    return json.dumps(_clean(payload), allow_nan=False)


def _fmt(x, digits: int = 6) -> str:
    if x is None:
        return "-"
    x = float(x)
    if not math.isfinite(x):
        return "-"
    return f"{x + 0.0:.{digits}g}"


def _deg(x) -> str:
    return _fmt(math.degrees(float(x)), 5)


def _vec(v, digits: int = 6) -> str:
    return "(" + ", ".join(_fmt(x, digits) for x in np.ravel(v)) + ")"


# --------------------------------------------------------------------------------------
# Shared pieces of the subcommands


def _config(args):
    return None if args.config is None else cfg.load_config(args.config)


def _arm(args, config, n_segments=None):
    n = getattr(args, "segments", None) if n_segments is None else n_segments
    return cfg.resolve_arm(config, n_segments=n, a=args.a, b=args.b, k=args.k, L0=args.L0)


def _segment(args, config):
    return cfg.resolve_segment(config, index=args.segment, a=args.a, b=args.b, k=args.k, L0=args.L0)


def _failure(result, what: str) -> _Report | None:
    """The error report of a failed single-input result, or None on success."""
    if result.status == OK:
        return None
    return _error_report(result.status, result.message or f"{what} failed: {result.status}")


# --------------------------------------------------------------------------------------
# control-law, equilibria


def _eq2_note(seg) -> str:
    """Why a segment fails eq. (2), with the numbers (a note, not an error, for control-law)."""
    tail = "; this configuration is judged by its own stiffness K"
    if seg.is_symmetric:
        thr = monotonicity_threshold(seg.a1, seg.b1)
        return (
            f"eq. (2) fails: L0 = {_fmt(seg.L0, 10)} <= 2b(1 - (a/b)^2) = {_fmt(thr, 10)} "
            f"(a = {_fmt(seg.a1, 10)}, b = {_fmt(seg.b1, 10)}), so the straight pose with equal "
            "rest lengths is not stable" + tail
        )
    K0 = float(stiffness(seg, 0.0, seg.rest_lengths_nominal))
    return (
        f"eq. (2) fails: the stiffness at q = 0 with both rest lengths L0 = {_fmt(seg.L0, 10)} "
        f"is K = {_fmt(K0, 10)} <= 0, so the straight pose is not stable" + tail
    )


def _cmd_control_law(args) -> _Report:
    seg = _segment(args, _config(args))
    res = control_law(seg, args.q, args.m_ext)  # a scalar q: scalar fields
    status, message = str(res.status), str(res.message)
    # the segment command judges the configuration it produces (K <= 0 there is
    # unstable_configuration, numbers kept); the other failures have no numbers to show
    if status not in (OK, "unstable_configuration"):
        return _error_report(status, message or f"control law failed: {status}")
    notes = [] if satisfies_monotonicity(seg) else [_eq2_note(seg)]
    delta = res.delta
    rest = [float(x) for x in res.rest_lengths]
    K = res.stiffness
    S = res.sensitivity
    stable = res.stable
    payload = {
        "q": res.q,
        "m_ext": res.m_ext,
        "delta": delta,
        "rest_lengths": rest,
        "stiffness": K,
        "sensitivity": S,
        "stable": stable,
        "notes": notes,
    }
    lines = [
        f"control law at q = {_fmt(args.q)} rad ({_deg(args.q)} deg), M_ext = {_fmt(args.m_ext)}",
        f"  Delta          = {_fmt(delta, 10)}",
        f"  rest lengths   = L1_0 {_fmt(rest[0], 10)}, L2_0 {_fmt(rest[1], 10)}",
        f"  stiffness K    = {_fmt(K, 10)} "
        f"({'stable' if stable else 'NOT stable'}: K > 0 required)",
        f"  sensitivity    = dDelta/dq {_fmt(S, 10)}",
        f"  joint limit    = |q| < {_fmt(seg.joint_limit)} rad ({_deg(seg.joint_limit)} deg)",
    ]
    lines += [f"  note: {n}" for n in notes]
    text = "\n".join(lines)
    if status == OK:
        return _Report({"status": "ok", **payload}, text)
    return _error_report(status, message, extra=payload, text=text)


def _cmd_equilibria(args) -> _Report:
    seg = _segment(args, _config(args))
    r = args.rest_lengths
    if r[0] <= 0 or r[1] <= 0:
        raise invalid(f"--rest-lengths must be positive, got {r[0]!r} {r[1]!r}")
    res = equilibria(seg, r, args.m_ext)
    eqs = [{"q": e.q, "stiffness": e.stiffness, "stable": bool(e.stable)} for e in res.equilibria]
    payload = {"status": "ok", "equilibria": eqs}
    lines = [
        f"equilibria for rest lengths ({_fmt(r[0])}, {_fmt(r[1])}), M_ext = {_fmt(args.m_ext)}, "
        f"|q| < {_fmt(seg.joint_limit)} rad: {len(eqs)} found"
    ]
    for e in eqs:
        lines.append(
            f"  q = {_fmt(e['q'], 10):>14} rad ({_deg(e['q']):>8} deg)  "
            f"K = {_fmt(e['stiffness']):>11}  {'stable' if e['stable'] else 'unstable'}"
        )
    return _Report(payload, "\n".join(lines))


# --------------------------------------------------------------------------------------
# figures


def _need_matplotlib(what: str) -> None:
    """Select the Agg backend (files only, no display), or fail clearly without matplotlib.

    A missing optional dependency is reported as ``invalid_parameters`` (exit 2): the request
    cannot be served by this installation, and the message says what to install.
    """
    try:
        import matplotlib
    except ImportError:
        raise DualTriangleError(
            "invalid_parameters",
            f"{what} needs matplotlib, which is not installed: pip install 'dualtriangle[plot]'",
        ) from None
    matplotlib.use("Agg")


def _cmd_figures(args) -> _Report:
    arm = _arm(args, _config(args))
    _need_matplotlib("figures")
    from .figures import FIGURE_NAMES, make_figures

    which = None
    if args.only is not None:
        numbers = sorted({name[3:].split("_")[0] for name in FIGURE_NAMES})
        which = []
        for w in args.only:
            if w not in FIGURE_NAMES and w not in numbers:
                raise invalid(
                    f"--only: unknown figure {w!r}; choose from {', '.join(FIGURE_NAMES)} "
                    f"or a number {', '.join(numbers)}"
                )
            which.append(int(w) if w.isdigit() else w)

    out = _out_folder(args.out)
    notes: list[str] = []
    done: list[str] = []

    def progress(item):
        # make_figures reports each file written (a Path) and each figure skipped, drawn with
        # substituted parameters or affected by eq. (2) failing (a str)
        if isinstance(item, str):
            notes.append(item)
            print(f"figures: {item}", file=sys.stderr, flush=True)
        else:
            done.append(str(item))
            print(f"figures: wrote {item}", file=sys.stderr, flush=True)

    try:
        # make_figures creates the folder itself once the request is valid (its parent exists,
        # checked above, so nothing but the folder is created)
        written = make_figures(out, which=which, progress=progress, arm=arm)
    except OSError as exc:
        raise _cannot_write(exc.filename or args.out, exc) from None
    except KeyboardInterrupt:
        raise _Interrupted(
            f"interrupted (Ctrl-C) after {_plural(len(done), 'figure file')} written to {out}",
            extra={"files": done, "notes": notes},
        ) from None
    files = [str(f) for f in written]
    payload = {"status": "ok", "files": files, "notes": notes}
    text = f"wrote {_plural(len(files), 'file')}:\n" + "\n".join(f"  {f}" for f in files)
    if notes:
        text += "\nnotes:\n" + "\n".join(f"  {n}" for n in notes)
    return _Report(payload, text)


# --------------------------------------------------------------------------------------
# ik


def _target_words(target_error: float, b: float, what: str = "the end-point") -> str:
    """The target error in words: on the target, or how far from it (in units of b)."""
    if not math.isfinite(target_error):
        return f"{what}: no target error (no configuration)"
    if target_error <= ON_TARGET * b:
        return f"{what} is on the target (target error {_fmt(target_error, 3)})"
    unit = "b" if b == 1.0 else f"(= {_fmt(target_error / b, 3)} b)"
    return (
        f"{what} lands {_fmt(target_error, 3)}{' ' + unit} from the target "
        f"(target error |p(q) - target|)"
    )


def _cmd_ik(args) -> _Report:
    from .redundancy import ik

    config = _config(args)
    arm = _arm(args, config)
    q0 = cfg.resolve_q0(config, args.q0, arm)
    objective = cfg.resolve_objective(config, args.objective)
    progress = _SolverProgress("ik", enabled=not args.no_progress)
    try:
        # n >= 4 runs the multi-start Newton-KKT solver (long chains take a while): it reports
        # every finished start
        res = ik(
            arm,
            (args.x, args.y),
            q0=q0,
            objective=objective,
            progress=progress,
            **{
                k: v
                for k, v in _constraint_kwargs(args, config).items()
                if k in ("joint_ranges", "obstacles", "clearance")
            },
        )
    except KeyboardInterrupt:
        raise _Interrupted(
            f"interrupted (Ctrl-C) in ik of {_plural(arm.n, 'segment')} {progress.where()}"
        ) from None
    finally:
        progress.close()
    bad = _failure(res, "inverse kinematics")
    if bad is not None:
        return bad
    q = np.asarray(res.q, dtype=float)
    # IKResult.branch: +1 / -1 for n = 3, 0 otherwise (no branch: null in JSON)
    branch = int(res.branch) if arm.n == 3 else None
    endpoint = np.asarray(res.endpoint, dtype=float)
    target_error = float(res.target_error)
    payload = {
        "status": "ok",
        "q": q,
        "objective": str(res.objective),
        "objective_value": float(res.objective_value),
        "endpoint": endpoint,
        "target_error": target_error,
        "branch": branch,
    }
    what = "the linearized step (eq. 16)" if res.objective == "linearized" else "the end-point"
    text = "\n".join(
        [
            f"ik to ({_fmt(args.x)}, {_fmt(args.y)}), objective {res.objective}"
            + (f", branch {branch:+d}" if branch is not None else ""),
            "  q = " + _vec(q, 10) + " rad",
            "    = " + "(" + ", ".join(_deg(x) for x in q) + ") deg",
            f"  objective value = {_fmt(res.objective_value, 10)}",
            f"  end-point = {_vec(endpoint, 12)}",
            "  " + _target_words(target_error, arm.length_scale, what),
        ]
    )
    return _Report(payload, text)


# --------------------------------------------------------------------------------------
# solve


def _cartesian_payload(arm, sol, force) -> dict:
    """Cartesian compliance / stiffness at the solution (issue 13); K_C null where singular."""
    from .compliance import cartesian_stiffness

    cs = cartesian_stiffness(arm, sol.q, sol.rest_lengths, force)
    return {
        "compliance": cs.compliance,
        "compliance_eigenvalues": cs.compliance_eigenvalues,
        "principal_directions": cs.principal_directions,
        "stiffness": None if cs.singular else cs.stiffness,
        "stiffness_eigenvalues": None if cs.singular else cs.stiffness_eigenvalues,
        "singular": bool(cs.singular),
    }


def _solution_payload(sol, cartesian: dict) -> dict:
    sim = sol.simulated
    return {
        "status": "ok",
        "q": np.asarray(sol.q, dtype=float),
        "tau": np.asarray(sol.tau, dtype=float),
        "delta": np.asarray(sol.delta, dtype=float),
        "rest_lengths": np.asarray(sol.rest_lengths, dtype=float),
        "endpoint": np.asarray(sol.endpoint, dtype=float),
        "target_error": float(sol.target_error),
        "stable": bool(sol.stable),
        "hessian_eigenvalues": np.asarray(sol.hessian_eigenvalues, dtype=float),
        "load_margin": sol.load_margin,
        "simulated": {
            "q": np.asarray(sim.q, dtype=float),
            "endpoint": np.asarray(sim.endpoint, dtype=float),
            "endpoint_error": float(sim.endpoint_error),
        },
        "cartesian": cartesian,
    }


def _solution_text(p: dict, target, force, objective, b: float) -> str:
    lines = [
        f"solve: end-point ({_fmt(target[0])}, {_fmt(target[1])}) under force "
        f"({_fmt(force[0])}, {_fmt(force[1])}), objective {objective}",
        f"  {'seg':>3} {'q [rad]':>12} {'q [deg]':>9} {'tau':>11} {'Delta':>11} "
        f"{'L_i1^0':>10} {'L_i2^0':>10}",
    ]
    for i, (q, t, d, r) in enumerate(
        zip(p["q"], p["tau"], p["delta"], p["rest_lengths"], strict=True), start=1
    ):
        lines.append(
            f"  {i:>3} {_fmt(q, 8):>12} {_deg(q):>9} {_fmt(t):>11} {_fmt(d):>11} "
            f"{_fmt(r[0]):>10} {_fmt(r[1]):>10}"
        )
    ev = p["hessian_eigenvalues"]
    margin = p["load_margin"]
    lines += [
        f"  end-point {_vec(p['endpoint'], 12)}",
        "  "
        + _target_words(
            p["target_error"],
            b,
            "the linearized step (eq. 16)" if objective == "linearized" else "the end-point",
        ),
        f"  stable: smallest Hessian eigenvalue {_fmt(np.min(ev))} > 0",
        "  load margin: "
        + (
            f"x{_fmt(margin)} (the force times this loses stability or a spring)"
            if math.isfinite(margin)
            else "none (zero force)"
            if not any(force)
            else "none (no load factor > 1 loses stability or a spring)"
        ),
        f"  simulated from q0: end-point error {_fmt(p['simulated']['endpoint_error'], 3)}",
        "  " + _cartesian_words(p["cartesian"]),
    ]
    return "\n".join(lines)


def _cartesian_words(c: dict) -> str:
    V = np.asarray(c["principal_directions"], dtype=float)
    dirs = [_deg(math.atan2(V[1, j], V[0, j])) for j in range(2)]
    if c["singular"]:
        w = c["compliance_eigenvalues"]
        return (
            f"Cartesian stiffness: none (the compliance is singular here: {_fmt(w[1])} / k "
            f"along {dirs[1]} deg, 0 along {dirs[0]} deg)"
        )
    k = c["stiffness_eigenvalues"]
    return (
        f"Cartesian stiffness: {_fmt(k[0])} k along {dirs[0]} deg, "
        f"{_fmt(k[1])} k along {dirs[1]} deg"
    )


def _cmd_solve(args) -> _Report:
    from .pipeline import solve

    config = _config(args)
    arm = _arm(args, config)
    q0 = cfg.resolve_q0(config, args.q0, arm)
    force = cfg.resolve_force(config, args.force)
    objective = cfg.resolve_objective(config, args.objective)
    transition = cfg.resolve_transition(config, args.transition)
    sol = solve(
        arm,
        (args.x, args.y),
        force=force,
        q0=q0,
        objective=objective,
        simulate=True,
        transition=transition,
        **_constraint_kwargs(args, config),
    )
    if sol.status == "transition_infeasible":
        # the solution exists, the way there does not: its numbers are kept next to the error
        return _error_report(
            str(sol.status),
            str(sol.message),
            extra={
                "q": np.asarray(sol.q, dtype=float),
                "rest_lengths": np.asarray(sol.rest_lengths, dtype=float),
                **_transition_payload(sol),
            },
        )
    bad = _failure(sol, "solve")
    if bad is not None:
        return bad
    payload = _solution_payload(sol, _cartesian_payload(arm, sol, force))
    payload.update(_transition_payload(sol))
    payload.update(_feasible_payload(sol))
    text = _solution_text(payload, (args.x, args.y), force, objective, arm.length_scale)
    if "feasible" in payload:
        act = payload["active_constraints"]
        text += (
            f"\n  feasible optimum: cost of feasibility {_fmt(payload['feasibility_cost'], 6)}"
            f" (objective), active constraints: {', '.join(act) if act else 'none'}"
        )
    if "transition" in payload:
        t = payload["transition"]
        text += (
            f"\n  quasi-static transition: {t['steps']} steps, largest deviation "
            f"{_fmt(t['max_deviation'], 3)} rad, smallest rest length "
            f"{_fmt(t['min_rest_length'], 6)}, smallest eigenvalue {_fmt(t['min_eigenvalue'], 6)}"
        )
    return _Report(payload, text)


# --------------------------------------------------------------------------------------
# simulate


def _cmd_simulate(args) -> _Report:
    from .statics import simulate

    config = _config(args)
    r = list(args.rest_lengths)
    if len(r) % 2:
        raise invalid(
            f"--rest-lengths needs an even count (two per segment: L_i1 L_i2), got {len(r)}: {r!r}"
        )
    for i, x in enumerate(r):
        if x <= 0:
            raise invalid(
                f"--rest-lengths must be positive, got {x!r} for L{i // 2 + 1}{i % 2 + 1}"
            )
    n = len(r) // 2
    if config is not None and config.n is not None and config.n != n:
        raise invalid(
            f"--rest-lengths gives {n} segments ({len(r)} values) but {config.source} "
            f"describes {config.n}"
        )
    arm = _arm(args, config, n_segments=n if config is None or config.segments is None else None)
    q_start = cfg.resolve_q0(config, args.q_start, arm, flag="--q-start")
    force = cfg.resolve_force(config, args.force)
    res = simulate(arm, np.reshape(r, (n, 2)), force=force, q_start=q_start)
    status, message = res.status, res.message
    # an equilibrium that is not a minimum keeps its numbers and where the chain falls from it
    if status not in (OK, "unstable_equilibrium"):
        return _error_report(status, message or f"simulation failed: {status}")
    q = np.asarray(res.q, dtype=float)
    ev = np.asarray(res.hessian_eigenvalues, dtype=float)
    falls_to = [
        {
            "q": np.asarray(f.q, dtype=float),
            "endpoint": np.asarray(f.endpoint, dtype=float),
            "stable": bool(f.stable),
            "hessian_eigenvalues": np.asarray(f.hessian_eigenvalues, dtype=float),
            "status": str(f.status),
        }
        for f in res.falls_to
    ]
    payload = {
        "q": q,
        "endpoint": np.asarray(res.endpoint, dtype=float),
        "stable": bool(res.stable),
        "hessian_eigenvalues": ev,
        "falls_to": falls_to,
    }
    lines = [
        f"simulate: {_plural(n, 'segment')}, "
        f"force ({_fmt(force[0])}, {_fmt(force[1])}), released from "
        + ("the straight pose" if q_start is None else _vec(q_start)),
        "  q = " + _vec(q, 10) + " rad",
        "    = (" + ", ".join(_deg(x) for x in q) + ") deg",
        f"  end-point = {_vec(payload['endpoint'], 12)}",
        f"  {'stable' if payload['stable'] else 'NOT stable'}: Hessian eigenvalues {_vec(ev, 4)}",
    ]
    if status == "unstable_equilibrium":
        lines.append(
            "  an equilibrium that is not a minimum; released from it (1e-6 rad along each "
            f"eigenvector of a non-positive eigenvalue) the chain falls to "
            f"{_plural(len(falls_to), 'end point')}:"
        )
        for f in falls_to:
            lines.append(
                f"    q = {_vec(f['q'], 10)} rad, end-point {_vec(f['endpoint'], 8)}, "
                + ("stable" if f["stable"] else "NOT stable")
                + (f" ({f['status']})" if f["status"] != OK else "")
            )
    text = "\n".join(lines)
    if status == OK:
        return _Report({"status": "ok", **payload}, text)
    return _error_report(status, message, extra=payload, text=text)


# --------------------------------------------------------------------------------------
# path


def _is_tty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError, OSError):
        return False


def _bar_size(stream) -> dict:
    """tqdm's size: its own (the terminal's) unless the terminal reports 0 columns or rows (a
    pseudo-terminal without a size), where tqdm would draw nothing at all."""
    try:
        size = os.get_terminal_size(stream.fileno())
    except (AttributeError, ValueError, OSError, io.UnsupportedOperation):
        return {}
    return {} if size.columns > 0 and size.lines > 0 else {"ncols": 80, "nrows": 24}


class _PathProgress:
    """Progress of a path on stderr, passed to :func:`pipeline.solve_path` as ``progress(i, n)``.

    On a terminal a tqdm bar with rate and time left (every path); otherwise a line every ~10 %
    of a long path (at least :data:`PROGRESS_MIN_POINTS` waypoints) and at least every
    :data:`PROGRESS_INTERVAL` seconds, so that a log shows that a slow path is alive.
    """

    def __init__(self, label: str, total: int | None, enabled: bool = True, stream=None):
        self.label = label
        self.total = total
        self.stream = sys.stderr if stream is None else stream
        self.enabled = enabled
        self.bar = None
        self.t0 = self.t_last = time.perf_counter()
        self.last = -1
        if total is not None:  # None (a plan's rows are not known yet): the bar at the first row
            self._open(total)

    def _open(self, total: int) -> None:
        if self.enabled and _is_tty(self.stream):
            from tqdm import tqdm

            self.bar = tqdm(
                total=total,
                desc=self.label,
                unit="waypoint",
                file=self.stream,
                **_bar_size(self.stream),
            )

    def __call__(self, i: int, n: int) -> None:
        if not self.enabled:
            return
        if self.total is None:
            self.total = n
            self._open(n)
        done = min(i + 1, n)
        if self.bar is not None:
            self.bar.update(done - self.bar.n)
            return
        now = time.perf_counter()
        step = max(1, n // 10)
        by_share = n >= PROGRESS_MIN_POINTS and (done >= n or done // step != self.last)
        if by_share or now - self.t_last >= PROGRESS_INTERVAL:
            self.last = done // step
            self.t_last = now
            print(f"{self.label}: {done}/{n} ({now - self.t0:.1f} s)", file=self.stream, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


class _SolverProgress:
    """Progress of one long solve (``redundancy.ik``'s ``progress(i_start, n_starts, nit)``).

    On a terminal a rewritten status line; otherwise a line at least every
    :data:`PROGRESS_INTERVAL` seconds. ``i_start`` counts from 0 (as ``solve_path``'s ``i``).
    """

    def __init__(self, label: str, enabled: bool = True, stream=None):
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        self.enabled = enabled
        self.tty = _is_tty(self.stream)
        self.t0 = self.t_last = time.perf_counter()
        self.shown = False
        self.state: tuple[int, int, int] | None = None

    def __call__(self, i_start: int, n_starts: int, nit: int) -> None:
        self.state = (i_start, n_starts, nit)
        if not self.enabled:
            return
        now = time.perf_counter()
        line = (
            f"{self.label}: start {i_start + 1}/{n_starts}, {_plural(nit, 'iteration')} "
            f"({now - self.t0:.1f} s)"
        )
        if self.tty:
            if now - self.t_last >= 0.1 or not self.shown:
                print(f"\r{line}\033[K", end="", file=self.stream, flush=True)
                self.t_last, self.shown = now, True
        elif now - self.t_last >= PROGRESS_INTERVAL:
            print(line, file=self.stream, flush=True)
            self.t_last, self.shown = now, True

    def where(self) -> str:
        """Where the solver was (for the message of an interrupted run)."""
        dt = f"after {time.perf_counter() - self.t0:.1f} s"
        if self.state is None:
            return dt
        i, n, nit = self.state
        return f"at start {i + 1}/{n}, {_plural(nit, 'iteration')}, {dt}"

    def close(self) -> None:
        if self.tty and self.shown:
            print(file=self.stream, flush=True)  # end the rewritten line


def _read_waypoints(path: str) -> np.ndarray:
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise invalid(f"--csv: cannot read {path!r}: {exc.strerror or exc}") from None
    rows = [
        (lineno, row)
        for lineno, row in enumerate(csv.reader(text.splitlines()), start=1)
        if row and any(c.strip() for c in row) and not row[0].lstrip().startswith("#")
    ]
    if not rows:
        raise invalid(f"--csv {path}: no header line (expected columns x,y)")
    head_line, header = rows[0]
    names = [c.strip().lower() for c in header]
    if "x" not in names or "y" not in names:
        raise invalid(
            f"--csv {path} line {head_line}: header must name columns x and y, got {header!r}"
        )
    ix, iy = names.index("x"), names.index("y")
    points = []
    for lineno, row in rows[1:]:
        # a row with more or fewer fields than the header is a broken file, not a waypoint
        if len(row) != len(header):
            raise invalid(
                f"--csv {path} line {lineno}: {_plural(len(row), 'field')}, but the header "
                f"(line {head_line}) has {len(header)}: {row!r}"
            )
        xy = []
        for col, j in (("x", ix), ("y", iy)):
            cell = row[j].strip()
            try:
                v = float(cell)
            except ValueError:
                v = math.nan
                if cell.lower() not in ("nan", "+nan", "-nan"):
                    raise invalid(
                        f"--csv {path} line {lineno}: {col} must be a finite number, got {cell!r}"
                    ) from None
            if not math.isfinite(v):
                raise invalid(
                    f"--csv {path} line {lineno}: {col} must be a finite number, got {cell!r}"
                )
            xy.append(v)
        points.append(xy)
    if not points:
        raise invalid(f"--csv {path}: no waypoints after the header")
    return np.asarray(points, dtype=float)


def _csv_columns(n: int) -> list[str]:
    cols = ["index", "x", "y", "status"]
    cols += [f"q{i}" for i in range(1, n + 1)]
    cols += [f"delta{i}" for i in range(1, n + 1)]
    cols += [f"L{i}{j}" for i in range(1, n + 1) for j in (1, 2)]
    cols.append("endpoint_error")
    # where q puts the end-point and how far that is from the target, then the load
    cols += ["x_end", "y_end", "target_error", "fx", "fy"]
    return cols


def _cell(x) -> str:
    x = float(x)
    return repr(x + 0.0) if math.isfinite(x) else ""


def _cannot_write(path, exc: OSError) -> DualTriangleError:
    return invalid(f"--out: cannot write {str(path)!r}: {exc.strerror or exc}")


def _out_file(text: str) -> Path:
    """``--out FILE``: its folder must exist (nothing is created but the file itself)."""
    out = Path(text)
    if out.is_dir():
        raise invalid(f"--out must be a file name, got the folder {text!r}")
    folder = out.parent
    if not folder.is_dir():
        what = "is not a folder" if folder.exists() else "does not exist"
        raise invalid(f"--out: cannot write {text!r}: the folder {str(folder)!r} {what}")
    if not os.access(folder, os.W_OK) or (out.exists() and not os.access(out, os.W_OK)):
        raise invalid(f"--out: cannot write {text!r}: permission denied")
    return out


def _out_folder(text: str) -> Path:
    """``--out DIR`` of demo / figures: only the folder itself may be created, not its parents."""
    out = Path(text)
    if out.exists() and not out.is_dir():
        raise invalid(f"--out must be a folder, got the file {text!r}")
    if not out.exists() and not out.parent.is_dir():
        raise invalid(
            f"--out: cannot create {text!r}: its parent folder {str(out.parent)!r} does not "
            "exist (only the output folder itself is created)"
        )
    return out


def _same_file(a: Path, b: Path) -> bool:
    """The same file, however spelled (relative, '..', symbolic or hard links)."""
    try:
        if a.resolve() == b.resolve():
            return True
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


# Ctrl-C held back while a row and its count are brought to agree
_sigint_deferred = sigint_deferred


class _CsvRows:
    """The path CSV, written row by row as :func:`pipeline.solve_path` reports each waypoint.

    The file is opened (and the header written) with the first finished waypoint, so an
    invalid request or an interruption before it leaves an existing file alone; every row is
    flushed, so an interrupted run keeps every finished row.
    """

    def __init__(self, path: Path, n: int):
        self.path = path
        self.n = n
        self.count = 0
        self.fh: io.TextIOWrapper | None = None
        self.writer: Any = None  # csv.writer(self.fh) once the file is open

    def __call__(self, k: int, sol) -> None:  # on_waypoint(k, sol: SolveResult)
        row = self._row(k, sol)
        with _sigint_deferred():  # the row on disk and the count agree, even on Ctrl-C
            try:
                if self.fh is None:
                    self.fh = self.path.open("w", newline="", encoding="utf-8")
                    self.writer = csv.writer(self.fh)
                    self.writer.writerow(_csv_columns(self.n))
                self.writer.writerow(row)
                self.fh.flush()
            except OSError as exc:
                raise _cannot_write(self.path, exc) from None
            self.count += 1

    @staticmethod
    def _row(k: int, sol) -> list[str]:
        x, y = (float(v) for v in np.asarray(sol.target, dtype=float))
        ok = sol.status == OK
        row = [str(k), _cell(x), _cell(y), str(sol.status)]
        sim = sol.simulated
        vals = np.concatenate(
            [
                np.ravel(sol.q),
                np.ravel(sol.delta),
                np.ravel(sol.rest_lengths),
                [sim.endpoint_error if sim is not None else math.nan],
                np.ravel(sol.endpoint),
                [sol.target_error],
            ]
        ).astype(float)
        # a failed waypoint has no answer: its numbers are left empty, not made up
        row += [_cell(v) if ok else "" for v in vals]
        # the load is part of the request, written for every waypoint
        row += [_cell(v) for v in np.asarray(sol.force, dtype=float)]
        return row

    def close(self) -> None:
        if self.fh is not None:
            self.fh.close()


@dataclass
class _PathRun:
    result: PathResult
    summary: dict
    first_error: tuple[str, str] | None


def _run_path(
    arm,
    targets,
    force,
    q0,
    objective,
    out: Path,
    progress,
    transition: str = "direct",
    constraints: dict | None = None,
    planner: str | None = None,
) -> _PathRun:
    """Solve a path into the CSV ``out`` (row by row); the summary is PathResult's own counts.

    With ``planner``, ``targets`` is the one target of a motion plan
    (:func:`pipeline.solve_plan`): the rows are the planned configurations."""
    from .pipeline import solve_path, solve_plan

    rows = _CsvRows(out, arm.n)
    try:
        if planner is None:
            m = len(targets)
            res = solve_path(
                arm,
                targets,
                force=force,
                q0=q0,
                objective=objective,
                simulate=True,
                progress=progress,
                on_waypoint=rows,
                transition=transition,
                **(constraints or {}),
            )
        else:
            m = 0  # unknown until the plan is made
            res = solve_plan(
                arm,
                targets,
                force=force,
                q0=q0,
                objective=objective,
                simulate=True,
                progress=progress,
                on_waypoint=rows,
                planner=planner,
                **(constraints or {}),
            )
            m = len(res.targets)
    except KeyboardInterrupt:
        raise _Interrupted(
            f"interrupted (Ctrl-C) after {rows.count}"
            + (f" of {m}" if m else "")
            + " waypoints: "
            + (
                f"{_plural(rows.count, 'row')} written to {out}"
                if rows.count
                else f"nothing written to {out}"
            ),
            extra={"points": m, "written": rows.count, "file": str(out)},
        ) from None
    finally:
        rows.close()
        progress.close()
    summary = {
        "points": m,
        "solved": int(res.n_solved),
        "failed": dict(res.failures),
        "max_endpoint_error": res.max_endpoint_error,
        "max_target_error": res.max_target_error,
        "file": str(out),
    }
    if transition == "quasistatic":
        summary["transition"] = "quasistatic"
        summary["transitions"] = int(res.n_transitions)
        steps = res.transition_steps
        summary["transition_steps"] = 0 if steps is None else int(np.sum(steps))
    if res.planned:
        summary["plan"] = {
            "cost": res.plan_cost,
            "min_distance": res.plan_min_distance,
            "missed_penetration": res.plan_missed_penetration,
            "resolution": res.plan_resolution,
        }
    first = None
    if res.n_failed:
        i = int(np.flatnonzero(~np.asarray(res.success, dtype=bool))[0])
        code = str(res.status[i])
        detail = str(res.message[i])
        x, y = (float(v) for v in res.targets[i])
        first = (
            code,
            f"waypoint {i} at ({x!r}, {y!r}) failed: {detail or code}; "
            f"{res.n_solved} of {m} waypoints solved",
        )
    return _PathRun(res, summary, first)


def _targets(args) -> np.ndarray:
    from .pipeline import circle_path, line_path

    m = PATH_POINTS if args.points is None else args.points
    if args.line is not None:
        x0, y0, x1, y1 = args.line
        return np.asarray(line_path((x0, y0), (x1, y1), m), dtype=float)
    if args.circle is not None:
        cx, cy, r = args.circle
        if r <= 0:
            raise invalid(f"--circle radius must be positive, got {r!r}")
        return np.asarray(circle_path((cx, cy), r, m), dtype=float)
    if args.points is not None:
        raise invalid(
            f"--points {args.points} applies to --line and --circle; --csv {args.csv} gives "
            "its own waypoints"
        )
    return _read_waypoints(args.csv)


def _path_target_words(max_target_error, b: float, objective: str) -> str:
    if max_target_error is None:
        return ""
    if max_target_error <= ON_TARGET * b:
        return f"; on every target (largest target error {_fmt(max_target_error, 3)})"
    unit = "b" if b == 1.0 else f"(= {_fmt(max_target_error / b, 3)} b)"
    return (
        f"; {objective} lands up to {_fmt(max_target_error, 3)} {unit} from its targets "
        "(largest target error)"
    )


def _cmd_path(args) -> _Report:
    config = _config(args)
    arm = _arm(args, config)
    q0 = cfg.resolve_q0(config, args.q0, arm)
    force = cfg.resolve_force(config, args.force)
    objective = cfg.resolve_objective(config, args.objective)
    out = _out_file(args.out)
    if args.csv is not None and _same_file(Path(args.csv), out):
        raise invalid(
            f"--out {args.out!r} is the --csv input {args.csv!r}: writing it would destroy the "
            "waypoints; choose another --out"
        )
    targets = _targets(args)
    ellipses = _out_file(args.ellipses) if args.ellipses else None
    if ellipses is not None:
        _need_matplotlib("path --ellipses")
    progress = _PathProgress("path", len(targets), enabled=not args.no_progress)
    transition = cfg.resolve_transition(config, args.transition)
    run = _run_path(
        arm,
        targets,
        force,
        q0,
        objective,
        out,
        progress,
        transition,
        {**_constraint_kwargs(args, config), **({"plan": True} if args.plan else {})},
    )
    s = run.summary
    if ellipses is not None:
        s = {**s, "ellipses": _path_ellipses(arm, run.result, force, ellipses)}
    b = arm.length_scale
    text = (
        f"path: {s['points']} waypoints, {s['solved']} solved"
        + (f", failed {s['failed']}" if s["failed"] else "")
        + f"; largest end-point error {_fmt(s['max_endpoint_error'], 3)}"
        + _path_target_words(s["max_target_error"], b, objective)
        + f"; wrote {s['file']}"
    )
    if run.first_error is None:
        return _Report({"status": "ok", **s}, text)
    code, message = run.first_error
    return _error_report(code, message, extra=s, text=text)


def _cmd_plan(args) -> _Report:
    config = _config(args)
    arm = _arm(args, config)
    q0 = cfg.resolve_q0(config, args.q0, arm)
    force = cfg.resolve_force(config, args.force)
    objective = cfg.resolve_objective(config, args.objective)
    if objective not in PLAN_OBJECTIVES:
        raise invalid(
            f"plan: --objective must be one of {list(PLAN_OBJECTIVES)}, got {objective!r}"
        )
    out = _out_file(args.out)
    figure = _out_file(args.figure) if args.figure else None
    if figure is not None:
        _need_matplotlib("plan --figure")
    kwargs = _constraint_kwargs(args, config)
    kwargs.pop("feasible", None)  # a plan is feasible by construction (a config file's key)
    progress = _PathProgress("plan", None, enabled=not args.no_progress)
    if not args.no_progress:
        print(f"plan: planning ({args.planner}) ...", file=sys.stderr, flush=True)
    run = _run_path(
        arm, np.array([args.x, args.y]), force, q0, objective, out, progress, "direct", kwargs,
        planner=args.planner,
    )  # fmt: skip
    res = run.result
    s = {**run.summary, "planner": args.planner}
    if figure is not None and bool(np.all(res.success)):
        s["figure"] = str(_plan_figure(arm, res, np.asarray(q0, dtype=float), kwargs, figure))
    b = arm.length_scale
    plan = s.get("plan", {})
    text = (
        f"plan ({args.planner}): {s['points']} waypoints, {s['solved']} solved"
        + (f", failed {s['failed']}" if s["failed"] else "")
        + (
            f"; path length {_fmt(plan['cost'], 4)} rad ({_PLAN_NORMS[objective]} of the joint "
            f"steps), clearance along "
            f"the swept motion {_fmt(plan['min_distance'], 3)} b (missed penetration at most "
            f"{_fmt(plan['missed_penetration'], 2)} b)"
            if plan and math.isfinite(plan["cost"])
            else ""
        )
        + f"; largest end-point error {_fmt(s['max_endpoint_error'], 3)}"
        + _path_target_words(s["max_target_error"], b, objective)
        + f"; wrote {s['file']}"
    )
    if run.first_error is None:
        return _Report({"status": "ok", **s}, text)
    code, message = run.first_error
    return _error_report(code, message, extra=s, text=text)


def _plan_figure(arm, res, q0: np.ndarray, kwargs: dict, file: Path) -> Path:
    """``plan --figure``: the arm along the planned motion and the clearance along it."""
    from .obstacle_paths import path_figure
    from .obstacles import BASE_WALL

    obstacles = list(kwargs.get("obstacles") or ()) + (
        [BASE_WALL] if kwargs.get("base_wall") else []
    )
    shown = _PlanShown(q=res.q, q0=q0, targets=res.targets, min_distance=res.plan_min_distance)
    return path_figure(shown, arm, obstacles, file, clearance=kwargs.get("clearance"), shown=5)


@dataclass(frozen=True)
class _PlanShown:
    """The fields of a planned motion :func:`obstacle_paths.path_figure` draws."""

    q: np.ndarray
    q0: np.ndarray
    targets: np.ndarray
    min_distance: float


def _path_ellipses(arm, res, force, file: Path) -> Path:
    """The figure of ``path --ellipses``: C at every solved waypoint, NaN elsewhere."""
    from .compliance import cartesian_compliance
    from .figures import path_ellipses_figure

    ok = np.flatnonzero(np.asarray(res.success))
    C = np.full((len(res.targets), 2, 2), np.nan)
    if len(ok):
        F = np.broadcast_to(np.asarray(force, dtype=float), (len(res.targets), 2))
        C[ok] = cartesian_compliance(arm, res.q[ok], res.rest_lengths[ok], F[ok])
    return path_ellipses_figure(file, arm, res, C, force=force)


# --------------------------------------------------------------------------------------
# demo: the main job


def _demo_path(arm, q0, m: int) -> np.ndarray:
    """m waypoints on a straight line from the end-point at q0 into the upper workspace.

    The line ends at :data:`DEMO_END_FRACTION` of the reach from joint 1, at 45 degrees; for
    the paper's arm (joint 1 at (1, 0), reach 5 b) that is from (5.985, -0.100) to
    (4.005, 3.005), a move that bends every joint while all rest lengths stay positive
    (smallest 0.19 b loaded) and the loaded chain keeps a load margin above 3.8.
    """
    from .kinematics import endpoint
    from .pipeline import line_path

    p0 = np.asarray(endpoint(arm, np.asarray(q0, dtype=float)), dtype=float)
    c = np.array([arm.base_offset, 0.0])
    end = c + DEMO_END_FRACTION * arm.reach * np.array([math.sqrt(0.5), math.sqrt(0.5)])
    return line_path(p0, end, m)


def _demo_table(run: _PathRun, n: int) -> list[str]:
    res = run.result
    head = f"  {'#':>3} {'x':>7} {'y':>7}  " + " ".join(
        f"{'q' + str(i) + '[deg]':>9}" for i in range(1, n + 1)
    )
    head += (
        "  "
        + " ".join(f"{'Delta' + str(i):>9}" for i in range(1, n + 1))
        + f"  {'sim.err':>8}  {'tgt.err':>8}  status"
    )
    lines = [head]
    for i, (x, y) in enumerate(res.targets):
        ok = bool(res.success[i])
        qs = " ".join(f"{_deg(v) if ok else '-':>9}" for v in res.q[i])
        ds = " ".join(f"{_fmt(v, 4) if ok else '-':>9}" for v in res.delta[i])
        e = _fmt(res.endpoint_error[i], 2) if ok else "-"
        t = _fmt(res.target_error[i], 2) if ok else "-"
        lines.append(f"  {i:>3} {x:7.3f} {y:7.3f}  {qs}  {ds}  {e:>8}  {t:>8}  {res.status[i]}")
    return lines


def _cmd_design_map(args) -> _Report:
    from .design import design_map

    out = _out_file(args.out)
    figure = _out_file(args.figure) if args.figure else None
    if figure is not None:
        _need_matplotlib("design-map --figure")
    n = args.segments or 3
    a_over_b = _axis_values("--a-over-b", args.a_over_b)
    L0_over_b = _axis_values("--L0-over-b", args.L0_over_b)
    targets = _points_values("--targets", args.targets, ("x", "y"))
    total = len(a_over_b) * len(L0_over_b)
    progress = _PathProgress("design-map", total, enabled=not args.no_progress)
    try:
        dm = design_map(
            a_over_b,
            L0_over_b,
            targets,
            n_segments=n,
            force=(0.0, 0.0) if args.force is None else args.force,
            q0=args.q0,
            objective=args.objective or "min-norm",
            simulate=args.simulate,
            progress=lambda done, total: progress(done - 1, total),
        )
    finally:
        progress.close()
    # empty cells where a value does not exist (outside eq. (2), or nothing accepted)
    header = ["a_over_b", "L0_over_b", "eq2_stable", "critical_load", "ok_fraction"]
    header.append("min_rest_length")
    try:
        with out.open("w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            for i, a in enumerate(dm.a_over_b):
                for j, L0 in enumerate(dm.L0_over_b):
                    w.writerow(
                        [
                            _cell(a),
                            _cell(L0),
                            int(dm.eq2_stable[i, j]),
                            _cell(dm.critical_load[i, j]),
                            _cell(dm.ok_fraction[i, j]),
                            _cell(dm.min_rest_length[i, j]),
                        ]
                    )
    except OSError as exc:
        raise _cannot_write(out, exc) from None
    if figure is not None:
        from .figures import design_map_figure

        design_map_figure(dm, figure)
    at = np.unravel_index(np.argmax(dm.ok_fraction), dm.ok_fraction.shape)
    best = {
        "a_over_b": float(dm.a_over_b[at[0]]),
        "L0_over_b": float(dm.L0_over_b[at[1]]),
        "ok_fraction": float(dm.ok_fraction[at]),
    }
    payload = {
        "status": "ok",
        "file": out,
        "figure": figure,
        "cells": total,
        "targets": len(dm.targets),
        "eq2_stable_cells": int(dm.eq2_stable.sum()),
        "best": best,
    }
    text = (
        f"design-map: {total} cells ({int(dm.eq2_stable.sum())} inside eq. (2)), "
        f"{len(dm.targets)} targets each -> {out}"
        + (f", {figure}" if figure else "")
        + f"\n  most targets solved: {best['ok_fraction']:.0%} at a/b = "
        f"{best['a_over_b']:g}, L0/b = {best['L0_over_b']:g}"
    )
    return _Report(payload, text)


def _cmd_demo(args) -> _Report:
    config = _config(args)
    arm = _arm(args, config)
    q0 = cfg.resolve_q0(config, args.q0, arm)
    if q0 is None:
        q0 = DEMO_Q0 if arm.n == 3 else tuple(0.1 * (-1) ** (i + 1) for i in range(arm.n))
    objective = cfg.resolve_objective(config, args.objective)
    transition = cfg.resolve_transition(config, args.transition)
    # the loaded run's force: the flag, else the file's force, else DEMO_FORCE
    load = DEMO_FORCE
    if args.force is not None or (config is not None and config.force is not None):
        load = cfg.resolve_force(config, args.force)
    out = _out_folder(args.out)
    if not args.no_figures:
        _need_matplotlib("demo (figures; use --no-figures for the CSV files only)")
    try:
        out.mkdir(exist_ok=True)  # only the demo's own folder, never its parents
    except OSError as exc:
        raise _cannot_write(out, exc) from None
    targets = _demo_path(arm, q0, args.points)
    constraints = _constraint_kwargs(args, config)
    runs: dict[str, tuple[_PathRun, tuple]] = {}
    files: list[str] = []
    stage = "unloaded path"
    try:
        for name, force in (("unloaded", (0.0, 0.0)), ("loaded", tuple(load))):
            stage = f"{name} path"
            print(f"demo: {name} path, {len(targets)} waypoints ...", file=sys.stderr, flush=True)
            progress = _PathProgress(name, len(targets))
            csv_file = out / f"path_{name}.csv"
            run = _run_path(
                arm, targets, force, q0, objective, csv_file, progress, transition, constraints
            )
            runs[name] = (run, force)
            files.append(run.summary["file"])
        if not args.no_figures:
            from .figures import demo_figure, make_figures

            stage = "figures"
            print("demo: drawing figures ...", file=sys.stderr, flush=True)
            demo_runs = {k: (run.result, force) for k, (run, force) in runs.items()}
            files.append(str(demo_figure(out / "demo_arm_along_path.png", arm, demo_runs)))

            def figure_written(item):
                if isinstance(item, str):
                    print(f"demo: figures: {item}", file=sys.stderr, flush=True)
                else:
                    files.append(str(item))

            make_figures(out, arm=arm, progress=figure_written)
            loaded_run = runs["loaded"][0]
            if loaded_run.result.n_solved:
                from .animation import animate, read_frames

                stage = "animation"
                print("demo: rendering the animation ...", file=sys.stderr, flush=True)
                gif = out / DEMO_ANIMATION
                frames = read_frames(arm, loaded_run.summary["file"])
                animate(
                    arm,
                    frames,
                    gif,
                    fps=5,
                    dpi=60,
                    progress=False,
                    title=f"loaded path, F = ({_fmt(load[0])}, {_fmt(load[1])})",
                )
                files.append(str(gif))
    except _Interrupted as exc:
        raise _Interrupted(
            f"demo, {stage}: {exc.message}; earlier files kept in {out}",
            extra={**exc.extra, "out_dir": str(out), "files": files},
        ) from None
    except KeyboardInterrupt:
        raise _Interrupted(
            f"demo, {stage}: interrupted (Ctrl-C); {_plural(len(files), 'file')} kept in {out}",
            extra={"out_dir": str(out), "files": files},
        ) from None
    cases = []
    for name, (run, force) in runs.items():
        res = run.result
        ok = np.asarray(res.success, dtype=bool)
        margins = np.asarray(res.load_margin, dtype=float)[ok]
        margins = margins[np.isfinite(margins)]
        cases.append(
            {
                "name": name,
                "force": list(force),
                **run.summary,
                # smallest rest length over the confirmed waypoints, and their smallest load
                # margin (null: no waypoint ever loses stability under a larger load)
                "min_rest_length": float(res.rest_lengths[ok].min()) if ok.any() else None,
                "min_load_margin": float(margins.min()) if margins.size else None,
            }
        )
    all_ok = all(run.first_error is None for run, _ in runs.values())
    lines = [
        f"dualtriangle demo: {arm.n}-segment arm, a = {_fmt(arm.segments[0].a1)}, "
        f"b = {_fmt(arm.segments[0].b1)}, L0 = {_fmt(arm.segments[0].L0)}, q0 = {_vec(q0)} rad, "
        f"objective {objective}; every waypoint solved from the previous one and confirmed by "
        "releasing the simulated chain from there"
    ]
    for case, (run, _) in zip(cases, runs.values(), strict=True):
        force = case["force"]
        margin = case["min_load_margin"]
        lines.append("")
        lines.append(
            f"{case['name']} (F = ({_fmt(force[0])}, {_fmt(force[1])})): "
            f"{case['solved']}/{case['points']} confirmed, "
            f"largest end-point error {_fmt(case['max_endpoint_error'], 3)} b, "
            f"largest target error {_fmt(case['max_target_error'], 3)} b, "
            f"smallest rest length {_fmt(case['min_rest_length'], 3)} b"
            + (f", smallest load margin x{_fmt(margin, 3)}" if margin is not None else "")
        )
        lines += _demo_table(run, arm.n)
    lines.append("")
    lines.append(f"wrote {_plural(len(files), 'file')} to {out}/:")
    lines += [f"  {Path(f).name}" for f in files]
    extra = {"out_dir": str(out), "cases": cases, "files": files}
    if all_ok:
        lines.append("every waypoint confirmed by simulation")
        return _Report({"status": "ok", **extra}, "\n".join(lines))
    name, code, message = next(
        (k, *run.first_error) for k, (run, _) in runs.items() if run.first_error is not None
    )
    return _error_report(code, f"{name} path: {message}", extra=extra, text="\n".join(lines))


# --------------------------------------------------------------------------------------
# deflection: force-deflection curves (issue 13)


def _add_deflection_parser(sub, common) -> None:
    p = sub.add_parser(
        "deflection",
        parents=[common, _arm_options(force_help="end-point load at lambda = 1 (not zero)")],
        help="force-deflection curves with the rest lengths held fixed (folds, bifurcations)",
        description=(
            "Start at an equilibrium under the load F (lambda = 1): the one solve finds for "
            "the target X Y (--force, --q0, --objective), or the given --rest-lengths with "
            "--q (or, without --q, where the chain settles released from --q0). With the rest "
            "lengths fixed, scale the load lambda F from --lambda-min to --lambda-max and follow "
            "the equilibria by pseudo-arclength continuation: folds and bifurcations located, "
            "branches switched at bifurcations, stability marked; a joint reaching its limit "
            "ends the branch (joint_limits, exit 1, the curves kept). Writes the curves to "
            "--out (CSV) and a figure to --figure (PNG)."
        ),
    )
    p.add_argument("x", type=_finite, nargs="?", metavar="X", help="target end-point x (b)")
    p.add_argument("y", type=_finite, nargs="?", metavar="Y", help="target end-point y (b)")
    p.add_argument(
        "--rest-lengths",
        type=_finite,
        nargs="+",
        default=None,
        metavar="L",
        help="start from these 2n rest lengths L11 L12 L21 L22 ... instead of solve's",
    )
    p.add_argument(
        "--q",
        type=_finite,
        nargs="+",
        default=None,
        metavar="Q",
        help="with --rest-lengths: the equilibrium under --force to start at (rad)",
    )
    p.add_argument(
        "--lambda-min",
        type=_finite,
        default=0.0,
        metavar="LMIN",
        help="lowest load factor (default 0; negative reverses the load)",
    )
    p.add_argument(
        "--lambda-max",
        type=_finite,
        default=2.0,
        metavar="LMAX",
        help="highest load factor (default 2)",
    )
    p.add_argument(
        "--max-branches",
        type=_int_at_least(1),
        default=8,
        metavar="N",
        help="branches at most, the main one included (default 8)",
    )
    p.add_argument("--out", metavar="FILE.csv", default=None, help="write the curves (CSV)")
    p.add_argument("--figure", metavar="FILE.png", default=None, help="write the figure (PNG)")
    p.set_defaults(handler=_cmd_deflection)


def _deflection_start(args, config):
    """(arm, q, rest_lengths, force, how) of the start, from solve or from the given inputs."""
    force = cfg.resolve_force(config, args.force)
    if force == (0.0, 0.0):
        raise invalid("--force must not be zero: the load is scaled along its direction")
    if args.rest_lengths is None:
        if args.x is None or args.y is None:
            raise invalid("deflection needs the target X Y, or --rest-lengths (with --q)")
        if args.q is not None:
            raise invalid("--q goes with --rest-lengths (the start is solve's otherwise)")
        from .pipeline import solve

        arm = _arm(args, config)
        q0 = cfg.resolve_q0(config, args.q0, arm)
        objective = cfg.resolve_objective(config, args.objective)
        sol = solve(arm, (args.x, args.y), force=force, q0=q0, objective=objective)
        bad = _failure(sol, "solve")
        if bad is not None:
            return bad
        how = f"solve ({_fmt(args.x)}, {_fmt(args.y)}), objective {objective}"
        return arm, np.asarray(sol.q), np.asarray(sol.rest_lengths), force, how
    if args.x is not None:
        raise invalid("give either the target X Y or --rest-lengths, not both")
    r = list(args.rest_lengths)
    if len(r) % 2:
        raise invalid(
            f"--rest-lengths needs an even count (two per segment: L_i1 L_i2), got {len(r)}: {r!r}"
        )
    n = len(r) // 2
    arm = _arm(args, config, n_segments=n if config is None or config.segments is None else None)
    rest = np.reshape(r, (n, 2))
    if args.q is not None:
        q = cfg.resolve_q0(None, args.q, arm, flag="--q")
        return arm, np.asarray(q, dtype=float), rest, force, "the given equilibrium"
    from .statics import simulate

    q0 = cfg.resolve_q0(config, args.q0, arm)
    sim = simulate(arm, rest, force=force, q_start=q0)
    if sim.status != OK:
        return _error_report(sim.status, f"releasing the chain to find the start: {sim.message}")
    return arm, np.asarray(sim.q), rest, force, "the equilibrium reached released from --q0"


def _deflection_columns(n: int) -> list[str]:
    return [
        "branch",
        "point",
        "lambda",
        "fx",
        "fy",
        *[f"q{i}" for i in range(1, n + 1)],
        "x_end",
        "y_end",
        "displacement",
        "transverse",
        "min_eigenvalue",
        "stable",
    ]


def _write_deflection_csv(path: Path, res) -> int:
    rows = 0
    try:
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(_deflection_columns(res.q_start.shape[0]))
            for k, b in enumerate(res.branches):
                for i in range(len(b.lam)):
                    F = b.lam[i] * res.force
                    w.writerow(
                        [
                            k,
                            b.point[i],
                            _cell(b.lam[i]),
                            _cell(F[0]),
                            _cell(F[1]),
                            *[_cell(x) for x in b.q[i]],
                            _cell(b.endpoint[i, 0]),
                            _cell(b.endpoint[i, 1]),
                            _cell(b.displacement[i]),
                            _cell(b.transverse[i]),
                            _cell(b.min_eigenvalue[i]),
                            int(bool(b.stable[i])),
                        ]
                    )
                    rows += 1
    except OSError as exc:
        raise _cannot_write(path, exc) from None
    return rows


def _cmd_deflection(args) -> _Report:
    from .deflection import force_deflection

    config = _config(args)
    out = _out_file(args.out) if args.out is not None else None
    fig_path = None
    if args.figure is not None:
        fig_path = Path(args.figure)
        if not fig_path.parent.is_dir():
            raise invalid(f"--figure: the folder {str(fig_path.parent)!r} does not exist")
        _need_matplotlib("deflection --figure")
    start = _deflection_start(args, config)
    if isinstance(start, _Report):
        return start
    arm, q, rest, force, how = start
    res = force_deflection(
        arm,
        q,
        rest,
        force,
        (args.lambda_min, args.lambda_max),
        max_branches=args.max_branches,
    )
    fmag = math.hypot(*force)
    payload: dict[str, Any] = {
        "start": {
            "from": how,
            "q": res.q_start,
            "rest_lengths": res.rest_lengths,
            "force": res.force,
        },
        "lambda_range": list(res.lambda_range),
        "lambda_critical": res.lambda_critical,
        "special_points": [
            {
                "kind": p.kind,
                "branch": p.branch,
                "index": p.index,
                "lambda": p.lam,
                "force": p.lam * res.force,
                "q": p.q,
                "endpoint": p.endpoint,
                "min_eigenvalue": p.min_eigenvalue,
                "joint": p.joint or None,
            }
            for p in res.special_points
        ],
        "branches": [
            {
                "origin": None if b.origin < 0 else b.origin,
                "ends": list(b.ends),
                "lambda": b.lam,
                "q": b.q,
                "endpoint": b.endpoint,
                "displacement": b.displacement,
                "transverse": b.transverse,
                "min_eigenvalue": b.min_eigenvalue,
                "stable": b.stable,
                "point": [str(x) for x in b.point],
            }
            for b in res.branches
        ],
        "notes": list(res.notes),
    }
    lines = [
        f"deflection: from {how}, q = {_vec(res.q_start, 8)} rad, "
        f"force ({_fmt(force[0])}, {_fmt(force[1])}) at lambda = 1, rest lengths fixed",
        f"  lambda from {_fmt(res.lambda_range[0])} to {_fmt(res.lambda_range[1])}: "
        f"{len(res.branches)} branch{'es' if len(res.branches) != 1 else ''}, "
        f"{_plural(sum(len(b.lam) for b in res.branches), 'point')}",
    ]
    if res.special_points:
        lines.append(
            f"  {'kind':<20} {'branch':>6} {'lambda':>13} {'|F| [k b]':>11} {'q [deg]':>26} "
            f"{'min eig':>10}"
        )
        for p in res.special_points:
            kind = p.kind + (f" (joint {p.joint})" if p.joint else "")
            lines.append(
                f"  {kind:<20} {p.branch:>6} {_fmt(p.lam, 10):>13} {_fmt(p.lam * fmag):>11} "
                f"{'(' + ', '.join(_deg(x) for x in p.q) + ')':>26} {_fmt(p.min_eigenvalue, 3):>10}"
            )
    else:
        lines.append("  no fold, bifurcation or joint stop in the range")
    if math.isfinite(res.lambda_critical):
        lines.append(
            f"  the start loses stability first at lambda = {_fmt(res.lambda_critical, 10)} "
            f"(|F| = {_fmt(res.lambda_critical * fmag)} k b)"
        )
    lines += [f"  note: {n}" for n in res.notes]
    if out is not None:
        with _sigint_deferred():
            rows = _write_deflection_csv(out, res)
        payload["out"] = str(out)
        lines.append(f"  wrote {_plural(rows, 'row')} to {out}")
    if fig_path is not None and res.branches:
        from .figures import deflection_figure

        try:
            deflection_figure(fig_path, arm, res)
        except OSError as exc:
            why = exc.strerror or exc
            raise invalid(f"--figure: cannot write {args.figure!r}: {why}") from None
        payload["figure"] = str(fig_path)
        lines.append(f"  wrote the figure {fig_path}")
    text = "\n".join(lines)
    if res.status == OK:
        return _Report({"status": "ok", **payload}, text)
    return _error_report(res.status, res.message, extra=payload, text=text)


# MuJoCo: export-mjcf, mujoco


def _need_mujoco(what: str) -> None:
    try:
        import mujoco  # noqa: F401
    except ImportError:
        raise invalid(
            f"{what} needs MuJoCo, which is not installed: pip install 'dualtriangle[mujoco]'"
        ) from None


def _masses(args, arm) -> float | tuple[float, ...]:
    if args.masses is None:
        return 1.0
    m = tuple(args.masses)
    if len(m) not in (1, arm.n):
        raise invalid(
            f"--masses must be one mass or one per segment ({arm.n}), got {len(m)}: {list(m)!r}"
        )
    return m[0] if len(m) == 1 else m


def _cmd_export_mjcf(args) -> _Report:
    from .mujoco import to_mjcf
    from .pipeline import solve

    config = _config(args)
    if args.rest_lengths is not None:
        r = list(args.rest_lengths)
        if len(r) % 2:
            raise invalid(f"--rest-lengths needs an even count (two per segment), got {len(r)}")
        n = len(r) // 2
        arm = _arm(
            args, config, n_segments=n if config is None or config.segments is None else None
        )
        if arm.n != n:
            raise invalid(f"--rest-lengths gives {n} segments but the arm has {arm.n}")
    else:
        arm = _arm(args, config)
    q0 = cfg.resolve_q0(config, args.q0, arm)
    force = cfg.resolve_force(config, args.force)
    masses = _masses(args, arm)
    out = _out_file(args.out)
    payload: dict = {}
    if args.target is not None:
        objective = cfg.resolve_objective(config, args.objective)
        sol = solve(arm, tuple(args.target), force=force, q0=q0, objective=objective)
        bad = _failure(sol, "solve")
        if bad is not None:
            return bad
        rest = np.asarray(sol.rest_lengths, dtype=float)
        q_lin = np.asarray(sol.q, dtype=float)
        payload["q"] = q_lin
    else:
        rest = np.reshape(args.rest_lengths, (arm.n, 2))
        q_lin = None
    to_mjcf(arm, rest, q0=q0, q=q_lin, force=force, masses=masses, path=out)
    payload.update(
        {"file": str(out), "rest_lengths": rest, "q0": np.zeros(arm.n) if q0 is None else q0}
    )
    return _Report({"status": "ok", **payload}, f"export-mjcf: wrote {out}")


def _cmd_mujoco(args) -> _Report:
    from .mujoco import confirm
    from .pipeline import solve

    config = _config(args)
    arm = _arm(args, config)
    q0 = cfg.resolve_q0(config, args.q0, arm)
    force = cfg.resolve_force(config, args.force)
    objective = cfg.resolve_objective(config, args.objective)
    masses = _masses(args, arm)
    transition = cfg.resolve_transition(config, args.transition)
    _need_mujoco("mujoco")
    save = None if args.save_model is None else _out_file(args.save_model)
    sol = solve(
        arm,
        (args.x, args.y),
        force=force,
        q0=q0,
        objective=objective,
        simulate=True,
        transition=transition,
        **_constraint_kwargs(args, config),
    )
    bad = _failure(sol, "solve")
    if bad is not None:
        return bad
    payload = _solution_payload(sol, _cartesian_payload(arm, sol, force))
    payload.update(_transition_payload(sol))  # the quasi-static transition's, as solve's JSON
    payload.update(_feasible_payload(sol))
    text = _solution_text(payload, (args.x, args.y), force, objective, arm.length_scale)
    try:
        c = confirm(sol, arm, masses=masses, transition=transition)
    except DualTriangleError as exc:
        if exc.code not in ("simulation_mismatch", "transition_infeasible"):
            raise
        return _error_report(
            exc.code, exc.message, extra={k: v for k, v in payload.items() if k != "status"}
        )
    if save is not None:
        try:
            save.write_text(c.xml, encoding="utf-8")
        except OSError as exc:
            raise _cannot_write(save, exc) from None
        payload["model_file"] = str(save)
    payload["settled"] = {
        "q": c.q,
        "endpoint": c.endpoint,
        "endpoint_error": c.endpoint_error,
        "time": c.time,
        "settled": c.settled,
        "steps": c.steps,
        "wall_time": c.wall_time,
        "transition": c.transition,
        "transition_steps": c.transition_steps,
        "max_speed": c.max_speed,
        "overshoot": c.overshoot,
    }
    text += (
        f"\n  MuJoCo from q0: settled at t = {_fmt(c.time, 4)} (sqrt(m/k)) in {c.steps} steps "
        f"({_fmt(c.wall_time, 3)} s), end-point error {_fmt(c.endpoint_error, 3)}"
    )
    if c.success:
        return _Report(payload, text)
    extra = {k: v for k, v in payload.items() if k != "status"}
    return _error_report(str(c.status), c.message, extra=extra, text=text)


def _cmd_mujoco_path(args) -> _Report:
    from .mujoco import move
    from .pipeline import solve_path

    config = _config(args)
    arm = _arm(args, config)
    q0 = cfg.resolve_q0(config, args.q0, arm)
    force = cfg.resolve_force(config, args.force)
    objective = cfg.resolve_objective(config, args.objective)
    masses = _masses(args, arm)
    transition = cfg.resolve_transition(config, args.transition)
    _need_mujoco("mujoco-path")
    out = _out_file(args.out)
    if args.demo:
        if q0 is None:
            q0 = DEMO_Q0 if arm.n == 3 else tuple(0.1 * (-1) ** (i + 1) for i in range(arm.n))
        targets = _demo_path(arm, q0, 20 if args.points is None else args.points)
    else:
        targets = _targets(args)
    if out.suffix.lower() == ".parquet":
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise invalid(
                f"--out {args.out}: Parquet needs pyarrow, which is not installed; use .csv"
            ) from None
    path = solve_path(
        arm, targets, force=force, q0=q0, objective=objective, simulate=True, transition=transition
    )
    summary: dict = {
        "points": len(targets),
        "solved": int(path.n_solved),
        "failed": dict(path.failures),
    }
    if path.n_failed:
        return _error_report(
            str(path.status[~path.success][0]),
            f"the path failed before MuJoCo ran: {path.summary}",
            extra=summary,
        )
    bar = _PathProgress("mujoco", len(targets), enabled=not args.no_progress)
    try:
        mv = move(path, arm, force=force, masses=masses, progress=bar)
    finally:
        bar.close()
    mv.save(out)
    summary.update(
        {
            "file": str(out),
            "rows": len(mv.series),
            "max_endpoint_error": mv.max_endpoint_error,
            "endpoint_error": mv.endpoint_error,
            "settle_time": mv.settle_time,
            "settled": mv.settled,
            "max_speed": mv.max_speed,
            "overshoot": mv.overshoot,
            "transitions": int(path.n_transitions),
            "q": mv.q,
            "wall_time": mv.wall_time,
            "wall_time_per_waypoint": mv.wall_time / len(targets),
        }
    )
    text = (
        f"mujoco-path: {len(targets)} waypoints, MuJoCo settled at "
        f"{int(mv.settled.sum())}; largest end-point error {_fmt(mv.max_endpoint_error, 3)}; "
        f"{_fmt(mv.wall_time / len(targets), 3)} s per waypoint; wrote {out} "
        f"({len(mv.series)} rows)"
    )
    if mv.success:
        return _Report({"status": "ok", **summary}, text)
    return _error_report(str(mv.status), mv.message, extra=summary, text=text)


def _drawn_obstacles(args, config) -> list:
    """The obstacles ``--obstacle`` / ``--base-wall`` (else the config file's) as objects."""
    from .obstacles import BASE_WALL

    kw = cfg.resolve_constraints(
        config, obstacles=_obstacles_from(args.obstacle), base_wall=args.base_wall
    )
    return list(kw.get("obstacles") or ()) + ([BASE_WALL] if kw.get("base_wall") else [])


def _cmd_animate(args) -> _Report:
    config = _config(args)
    arm = _arm(args, config)
    _need_matplotlib("animate")
    from .animation import animate, read_frames

    out = _out_file(args.out)
    if out.suffix.lower() not in (".gif", ".mp4"):
        raise invalid(f"--out must be a .gif or .mp4 file, got {args.out!r}")
    frames = read_frames(arm, args.source, args.frames)
    obstacles = _drawn_obstacles(args, config)
    bar = _PathProgress("animate", len(frames.q), enabled=not args.no_progress)
    try:
        animate(arm, frames, out, fps=args.fps, dpi=args.dpi, progress=bar, obstacles=obstacles)
    finally:
        bar.close()
    payload = {"file": str(out), "frames": len(frames.q), "kind": frames.kind}
    return _Report({"status": "ok", **payload}, f"animate: {len(frames.q)} frames written to {out}")


# --------------------------------------------------------------------------------------
# sweep: the pipeline over targets x params x loads, in chunks, into a Parquet dataset


def _add_sweep_parser(sub, common) -> None:
    from .sweep import DEFAULT_CHUNK_SIZE, DEFAULT_CHUNK_SIZE_SIMULATE

    p = sub.add_parser(
        "sweep",
        parents=[common, _arm_options(force=False)],
        help="the pipeline over a grid of targets x design parameters x loads, into Parquet",
        description=(
            "solve over every case of targets x params x loads, in chunks of consecutive cases "
            "(bounded memory), written as one Parquet file per chunk into the dataset folder "
            "--out with a manifest; rerun the same command to resume an interrupted sweep "
            "(other arguments into the same folder are refused). Numeric columns only; status "
            "as an integer code (docs/conventions.md, Sweeps)."
        ),
    )
    # grid specs may start with a minus sign ("--loads -0.1:0.1:3,0"): values, not flags
    p._negative_number_matcher = _NEGATIVE_SPEC
    p.add_argument(
        "--targets",
        required=True,
        metavar="X0:X1:NX,Y0:Y1:NY|FILE",
        help="NX x NY targets (numpy.linspace on each axis, x slowest; 'X,Y' is one target) "
        "or a CSV file with columns x, y (units of b)",
    )
    p.add_argument(
        "--params",
        default=None,
        metavar="a=V0:V1:N,L0=V0:V1:N,n=V0:V1:N",
        help="design grid of the uniform symmetric arm: any of a, L0 (units of b: a/b and L0/b "
        "for b = 1) and n (segments, integers), each V0:V1:N or one value V; default the arm "
        "of --a --L0 --segments / --config",
    )
    p.add_argument(
        "--loads",
        default=None,
        metavar="FX0:FX1:N,FY0:FY1:N|FILE",
        help="end-point forces (grid, Fx slowest; 'FX,FY' is one load) or a CSV file with "
        "columns fx, fy (units of k b); default the --config file's force, else 0,0",
    )
    p.add_argument(
        "--simulate",
        action="store_true",
        help="confirm every case with the statics simulator (much slower)",
    )
    p.add_argument(
        "--chunk-size",
        type=_int_at_least(1),
        default=None,
        metavar="N",
        help=f"cases per chunk and file (default {DEFAULT_CHUNK_SIZE}, "
        f"{DEFAULT_CHUNK_SIZE_SIMULATE} with --simulate); part of the arguments' hash",
    )
    p.add_argument(
        "--dask",
        default=None,
        metavar="SCHEDULER",
        help="compute the chunks on a Dask cluster: a scheduler address (tcp://host:8786) or "
        "'local' (a LocalCluster of one worker process per core); the same files bit for bit",
    )
    p.add_argument(
        "--out",
        required=True,
        metavar="DIR",
        help="the Parquet dataset folder (created if missing, its parent must exist)",
    )
    p.add_argument(
        "--no-progress",
        action="store_true",
        help="no progress on stderr (a bar on a terminal, else a line every few seconds)",
    )
    p.set_defaults(handler=_cmd_sweep)


#: A sweep argument that starts with "-" followed by a digit, "." or inf / nan is a value.
_NEGATIVE_SPEC = re.compile(r"^-(?:\d|\.\d|inf|nan)", re.IGNORECASE)


def _duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    seconds = round(seconds)
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


class _SweepProgress:
    """Progress of a sweep on stderr, ``progress(done_cases, n_cases)`` of :func:`run_sweep`.

    On a terminal a tqdm bar in cases with rate and time left (the rate counts this run's cases
    only, not the resumed ones); otherwise a line with the same figures at least every
    :data:`PROGRESS_INTERVAL` seconds and at the end.
    """

    def __init__(self, enabled: bool = True, stream=None):
        self.stream = sys.stderr if stream is None else stream
        self.enabled = enabled
        self.bar = None
        self.t0 = self.t_last = time.perf_counter()
        self.first: int | None = None

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if self.first is None:
            self.first, self.t0, self.t_last = done, now, now
            if _is_tty(self.stream):
                from tqdm import tqdm

                self.bar = tqdm(
                    total=total,
                    initial=done,
                    desc="sweep",
                    unit="case",
                    unit_scale=True,
                    smoothing=0.1,
                    file=self.stream,
                    **_bar_size(self.stream),
                )
            elif done:
                print(f"sweep: resuming at {done}/{total} cases", file=self.stream, flush=True)
            return
        if self.bar is not None:
            self.bar.update(done - self.bar.n)
            return
        if now - self.t_last >= PROGRESS_INTERVAL or done >= total:
            self.t_last = now
            rate = (done - self.first) / max(now - self.t0, 1e-9)
            left = (total - done) / rate if rate > 0 else math.inf
            print(
                f"sweep: {done}/{total} cases ({100.0 * done / total:.1f} %), "
                f"{rate:.4g} cases/s, {_duration(now - self.t0)} elapsed, "
                f"{_duration(left)} left",
                file=self.stream,
                flush=True,
            )

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def _cmd_sweep(args) -> _Report:
    from .sweep import SweepInterrupted, parse_params, plan_sweep, run_sweep

    config = _config(args)
    params = None if args.params is None else parse_params("--params", args.params)
    if params is not None and args.segments is not None and "n" in params:
        raise invalid(
            f"--segments {args.segments} and --params n=... both set the number of segments; "
            "give one of them"
        )
    arm = _arm(args, config)
    q0 = args.q0
    if q0 is None and config is not None and config.q0 is not None:
        q0 = config.q0
    loads = args.loads
    if loads is None:
        fx, fy = cfg.resolve_force(config, None)
        loads = f"{fx!r},{fy!r}"
    objective = cfg.resolve_objective(config, args.objective)
    plan = plan_sweep(
        args.targets,
        arm=arm,
        params=params,
        loads=loads,
        q0=q0,
        objective=objective,
        simulate=args.simulate,
        chunk_size=args.chunk_size,
        names={
            "targets": "--targets",
            "params": "--params",
            "loads": "--loads",
            "q0": "--q0",
            "objective": "--objective",
            "chunk_size": "--chunk-size",
            "arm": "arm (--config)",
        },
    )
    progress = _SweepProgress(enabled=not args.no_progress)
    try:
        res = run_sweep(plan, args.out, dask=args.dask, progress=progress, name="--out")
    except SweepInterrupted as exc:
        raise _Interrupted(
            str(exc),
            extra={
                "out": str(exc.out),
                "chunks_done": exc.chunks_done,
                "n_chunks": exc.n_chunks,
                "cases_done": exc.cases_done,
                "n_cases": exc.n_cases,
            },
        ) from None
    finally:
        progress.close()
    payload = {
        "status": "ok",
        "out": str(res.out),
        "n_cases": res.n_cases,
        "n_chunks": res.n_chunks,
        "chunks_resumed": res.chunks_resumed,
        "chunks_computed": res.chunks_computed,
        "cases_computed": res.cases_computed,
        "seconds": res.seconds,
        "cases_per_second": res.cases_per_second,
        "workers": res.workers,
        "status_counts": res.status_counts,
        "bytes": res.bytes,
        "bytes_per_case": res.bytes_per_case,
        "hash": plan.digest,
    }
    counts = ", ".join(f"{k} {v}" for k, v in res.status_counts.items())
    where = f"on {_plural(res.workers, 'Dask worker thread')}" if res.workers else "in one process"
    text = (
        f"sweep: {res.n_cases} cases in {_plural(res.n_chunks, 'chunk')}; "
        + (
            f"{res.cases_computed} computed {where} in {res.seconds:.1f} s "
            f"({_fmt(res.cases_per_second, 4)} cases/s)"
            if res.chunks_computed
            else "nothing left to compute"
        )
        + (f", {_plural(res.chunks_resumed, 'chunk')} resumed" if res.chunks_resumed else "")
        + f"; statuses: {counts}; {res.bytes} bytes ({_fmt(res.bytes_per_case, 4)} per case) "
        f"in {res.out}"
    )
    return _Report(payload, text)


# --------------------------------------------------------------------------------------
# Entry point


def _wants_json(argv: Sequence[str]) -> bool:
    head = argv[: argv.index("--")] if "--" in argv else argv
    return "--json" in head


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 ok, 1 no acceptable answer, 2 invalid,
    130 interrupted)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    as_json = _wants_json(argv)
    parser = build_parser()
    try:
        help_text = io.StringIO()
        try:
            with contextlib.redirect_stdout(help_text if as_json else sys.stdout):
                args = parser.parse_args(argv)
        except SystemExit as exc:  # --help
            code = int(exc.code or 0) if not isinstance(exc.code, str) else 2
            if as_json:  # still exactly one JSON object on stdout
                payload = {"status": "ok", "help": help_text.getvalue()}
                sys.stdout.write(_dumps(payload) + "\n")
                sys.stdout.flush()
            return code
        handler: Callable[[argparse.Namespace], _Report] = args.handler
        report = handler(args)
    except _UsageError as exc:
        report = _error_report("invalid_parameters", exc.message)
        if not as_json:
            exc.parser.print_usage(sys.stderr)
            print(f"{exc.parser.prog}: error: {exc.message}", file=sys.stderr)
            return 2
    except DualTriangleError as exc:
        report = _error_report(exc.code, exc.message)
    except _Interrupted as exc:
        report = _error_report("interrupted", exc.message, extra=exc.extra)
    except KeyboardInterrupt:
        # Ctrl-C in a command with nothing partial to report: a clean message, no traceback
        report = _error_report("interrupted", "interrupted (Ctrl-C) before the command finished")
    if as_json:
        sys.stdout.write(_dumps(report.payload) + "\n")
    elif report.payload.get("status") == "ok":
        print(report.text)
    else:
        # a failed path or demo still prints its table on stdout; the error goes to stderr
        if report.text and not report.text.startswith("error ["):
            print(report.text)
        err = report.payload["error"]
        print(f"dualtriangle: error [{err['code']}]: {err['message']}", file=sys.stderr)
    sys.stdout.flush()
    return report.exit_code
