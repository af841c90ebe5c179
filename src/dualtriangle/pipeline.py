"""The control pipeline under load, confirmed by simulation, and paths (paper Sec. III).

:func:`solve` answers "put the end-point here, under this load: which spring rest lengths, and
do they work?" in the paper's order (Sec. III, the loaded algorithm):

1. the configuration q by redundancy resolution under the joint limits alone
   (:func:`redundancy.ik`, objectives (a), (b), (c) or the linearised step of eq. 16);
2. the joint torques of the end-point force, ``tau = J(q)^T F``;
3. for each segment the control input ``Delta_i`` from the loaded control law (eq. 5, sign
   corrected) with ``M_ext = tau_i``, and the 2n rest lengths ``L_i1^0 = L0 - Delta_i``,
   ``L_i2^0 = L0 + Delta_i``;

then checks what the paper only asserts ("such algorism can ensure the stable configurations"):
the whole loaded chain must be stable (Hessian of the total potential positive definite, see
:mod:`loads`), and the forward statics simulator (:func:`statics.simulate`), released from q0
(where the arm is before the move) with these rest lengths and this force, must settle with
its end-point on the target. A configuration that fails a check is reported as the error; the
pipeline never quietly picks another configuration.

Checks run in this order and the first that applies is reported: input validation (raises
:class:`DualTriangleError`), eq. (2) for the parameters (``unstable_parameters``), q0 within the
limits (``joint_limits``), reachability and limits (``unreachable`` / ``joint_limits`` from
``ik``), singular Jacobian (``singular_jacobian``, linearised step), rest lengths
(``singular_control``, ``nonpositive_rest_length``), whole-chain stability
(``unstable_configuration``), simulation (``simulation_mismatch``). Numerical breakdown inside a
stage is that stage's status, never a warning or an exception: a control input that is not a
finite number is ``singular_control``, a Hessian without finite eigenvalues
``unstable_configuration``, a linear-algebra failure in the simulator ``simulation_mismatch``.

Every result with a target carries ``target_error = |p(q) - target|``: rounding level for the
exact objectives, how far the step lands for ``linearized`` (which stays ``ok``: it is the
paper's method).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from . import _stages, kinematics, messages, statics
from . import constraints as _constraints
from . import feasible as _feasible
from . import transition as _transition
from .errors import (
    MAGNITUDE_RANGE,
    OK,
    Status,
    as_finite_array,
    check_arm,
    check_bool,
    check_choice,
    check_int,
    check_magnitude,
    check_positive_finite,
    invalid,
    status_array,
)
from .manipulator import Manipulator
from .redundancy import (
    DEFAULT_GRID_POINTS,
    OBJECTIVES,
    SOLVE_OBJECTIVES,
    IKResult,
    _ik_checked,
    ik,
    objective_value,
)
from .segment import monotonicity_threshold, stiffness

__all__ = [
    "OBJECTIVES",
    "SIMULATION_TOLERANCE",
    "SOLVE_OBJECTIVES",
    "PathResult",
    "Simulated",
    "SolveResult",
    "circle_path",
    "line_path",
    "solve",
    "solve_path",
    "solve_plan",
]

#: A simulated end-point farther than this from where the pipeline put it (in units of b of
#: the first segment) is ``simulation_mismatch``.
SIMULATION_TOLERANCE = 1e-8


@dataclass(frozen=True)
class Simulated:
    """The simulation check of a solution.

    Attributes
    ----------
    q : ndarray, shape (..., n)
        Equilibrium the simulator settled into, released from q0 with the computed rest
        lengths and the force (or where it stopped, when it hit a joint limit).
    endpoint : ndarray, shape (..., 2)
        Its end-point.
    endpoint_error : float or ndarray, shape (...)
        Distance of that end-point from the target (for ``linearized``: from where its step
        lands, the IK end-point). In a batch, NaN for targets that failed before the
        simulation (their ``status`` says why).
    """

    q: np.ndarray
    endpoint: np.ndarray
    endpoint_error: object


@dataclass(frozen=True)
class SolveResult:
    """Result of :func:`solve`; field names are the JSON keys of ``dualtriangle solve``.

    A single target gives 1-D arrays / scalars (floats, ``status`` a :class:`Status`,
    ``success`` and ``stable`` bools, ``message`` a str); a batch of N targets gives arrays with
    a leading N axis (``status`` and ``message`` object arrays, ``success`` a bool array). Numbers
    that a failed target does not have are NaN, and its ``status`` says why
    (docs/conventions.md, "Results").

    Attributes
    ----------
    q : ndarray, shape (..., n)
        Configuration from the redundancy resolution (for failures from ``ik``, whatever it
        returned, possibly NaN).
    tau : ndarray, shape (..., n)
        Joint torques ``J(q)^T F``.
    delta : ndarray, shape (..., n)
        Control inputs ``Delta_i`` (eq. 5, sign corrected, ``M_ext = tau_i``).
    rest_lengths : ndarray, shape (..., n, 2)
        ``(L0 - Delta_i, L0 + Delta_i)`` for every segment.
    endpoint : ndarray, shape (..., 2)
        ``p(q)`` (for ``linearized``, where its step lands).
    target_error : float or ndarray, shape (...)
        ``|p(q) - target|`` in the arm's length units: rounding level (about 1e-15 b) for the
        exact objectives, how far the step lands from the target for ``linearized`` (which
        is still ``ok``: eq. 16 is the paper's method). NaN where there is no q.
    stable : bool or ndarray of bool
        Hessian of the total potential positive definite (False where not evaluated).
    hessian_eigenvalues : ndarray, shape (..., n)
        Its eigenvalues, ascending (NaN where not evaluated: before the rest lengths were
        found acceptable).
    load_margin : float or ndarray of float
        :func:`loads.load_margin` of the solution (computed once the configuration is stable):
        the first factor > 1 on the force at which stability is lost or a rest length reaches
        zero (with ``rest_length_bounds``: leaves them); NaN meaning "never" (always for a
        zero force) or not evaluated (``status`` tells which: it is evaluated for ``ok`` and
        ``simulation_mismatch``). JSON: null.
    simulated : Simulated or None
        The simulation check; None when ``simulate=False`` and, for a single target, when an
        earlier check failed.
    objective : str
        The redundancy-resolution objective.
    success : bool or ndarray of bool
    status : Status or ndarray of Status
    message : str or ndarray of str
        Per target: the explanation of its failure, ``""`` where ok.
    summary : str
        Single target: its message. Batch: ``""`` when every target succeeded, else
        ``"target i [x, y]: code: explanation"`` of the first failure, followed by
        ``" (k of N targets failed)"`` when more than one failed.
    target : ndarray, shape (..., 2)
    force : ndarray, shape (..., 2)
    q0 : ndarray, shape (n,)
        The request.
    transition : {"direct", "quasistatic"}
        How the rest lengths were moved from q0's to the solution's (see :func:`solve`).
    transition_steps : int or ndarray of int
        ``quasistatic``: accepted steps of the transition (0 where it did not run, and always
        with ``direct``).
    transition_fraction : float or ndarray
        ``quasistatic``: the fraction of the way reached (1 when ok; where it stops for
        ``transition_infeasible``); NaN where it did not run.
    transition_max_deviation : float or ndarray
        Largest ``max_i |q_sim,i - q_cmd,i|`` between a step's commanded and its simulated
        configuration (rad); NaN where it did not run.
    transition_min_rest_length : float or ndarray
        Smallest rest length met on the way (units of b); NaN where it did not run.
    transition_min_eigenvalue : float or ndarray
        Smallest whole-chain Hessian eigenvalue met on the way (k b^2); NaN where it did not
        run.
    feasible : bool
        The ``feasible`` option: q is the feasible optimum (:mod:`feasible`), not the paper's
        least-motion configuration.
    active_constraints : tuple of str, or ndarray of tuple
        ``feasible=True``: the constraints active at q (:func:`constraints.active`: within
        1e-9 relative of their bounds; names such as ``joint_limit:2``, ``joint_range:1``,
        ``rest_length_min:3:1``, ``rest_length_max:1:2``, ``min_stiffness``,
        ``load_margin``); ``()`` where none is, where q was not resolved, and without
        ``feasible``.
    feasibility_cost : float or ndarray
        ``feasible=True``: the feasible optimum's objective minus the unconstrained one's
        (the paper's least-motion configuration under the joint limits alone; 0 when that one
        is feasible); NaN where not resolved and without ``feasible``.
    """

    q: np.ndarray
    tau: np.ndarray
    delta: np.ndarray
    rest_lengths: np.ndarray
    endpoint: np.ndarray
    target_error: object
    stable: object
    hessian_eigenvalues: np.ndarray
    load_margin: float | np.ndarray
    simulated: Simulated | None
    objective: str
    success: bool | np.ndarray
    status: Status | np.ndarray
    message: str | np.ndarray
    summary: str
    target: np.ndarray
    force: np.ndarray
    q0: np.ndarray
    transition: str = "direct"
    transition_steps: int | np.ndarray = 0
    transition_fraction: float | np.ndarray = math.nan
    transition_max_deviation: float | np.ndarray = math.nan
    transition_min_rest_length: float | np.ndarray = math.nan
    transition_min_eigenvalue: float | np.ndarray = math.nan
    feasible: bool = False
    active_constraints: tuple[str, ...] | np.ndarray = ()
    feasibility_cost: float | np.ndarray = math.nan


# --------------------------------------------------------------------------------------
# validation


# solve's and solve_path's own wordings of the shared checks (errors.check_*)


def _check_arm(arm):
    if not isinstance(arm, Manipulator):  # the common case without check_arm's import
        check_arm(arm, show=repr)


# the objectives whose configuration is where first-order steps land, not on the target
_STEPPED = ("linearized", "linearized-obstacles")


def _check_objective(objective):
    check_choice("objective", objective, SOLVE_OBJECTIVES)


def _check_transition(transition):
    if not isinstance(transition, str) or transition not in _transition.TRANSITIONS:
        raise invalid(
            f"transition must be one of {list(_transition.TRANSITIONS)!r}, got {transition!r}"
        )


def _check_constraints(
    arm,
    objective,
    feasible,
    rest_length_bounds,
    min_stiffness,
    min_load_margin,
    joint_ranges,
    obstacles=None,
    clearance=None,
    base_wall=False,
) -> _constraints.Constraints | None:
    """The validated constraints; None when there are none to check (the paper's pipeline)."""
    if (
        feasible is False
        and base_wall is False
        and rest_length_bounds is None
        and min_stiffness is None
        and min_load_margin is None
        and joint_ranges is None
        and obstacles is None
        and clearance is None
    ):
        # the paper's pipeline: nothing to build (a single solve's budget is microseconds)
        if objective == "linearized-obstacles":
            raise invalid(
                "objective 'linearized-obstacles' needs obstacles (circles): it is the "
                "follow-up paper's method among them"
            )
        return None
    check_bool("feasible", feasible)
    check_bool("base_wall", base_wall)
    if base_wall:
        from .obstacles import BASE_WALL

        obstacles = [*(obstacles if obstacles is not None else ()), BASE_WALL]
    if clearance is not None and not obstacles:
        raise invalid(f"clearance {clearance!r} needs obstacles (obstacles= or base_wall=True)")
    if feasible and objective in _STEPPED:
        raise invalid(
            "feasible=True needs an exact objective ('sum-abs', 'max-abs', 'min-norm'), got "
            f"{objective!r} (first-order steps from q0, not a search over the solution set)"
        )
    if objective == "linearized-obstacles":
        if not obstacles:
            raise invalid(
                "objective 'linearized-obstacles' needs obstacles (circles): it is the "
                "follow-up paper's method among them"
            )
        if base_wall:
            raise invalid(
                "objective 'linearized-obstacles' takes circles only, not base_wall=True "
                "(a half-plane)"
            )
    cons = _constraints.Constraints.make(
        arm,
        rest_length_bounds=rest_length_bounds,
        min_stiffness=min_stiffness,
        min_load_margin=min_load_margin,
        joint_ranges=joint_ranges,
        obstacles=obstacles,
        clearance=clearance,
    )
    if not feasible and cons.is_default:
        return None
    return cons


def _check_q0(arm, q0):
    if q0 is None:
        return arm.straight_pose()
    if isinstance(q0, tuple | list | np.ndarray):
        # one configuration of numbers: ``arm.check_q``'s conversion, and accepted without
        # its array passes when finite (the sum of finite entries is finite unless it
        # overflows, which goes through check_q and is accepted there)
        try:
            q = np.asarray(q0, dtype=float)
        except (TypeError, ValueError):
            q = None
        if q is not None and q.shape == (arm.n,) and math.isfinite(sum(q.tolist())):
            return q
    q = arm.check_q("q0", q0)
    if q.shape != (arm.n,):
        raise invalid(f"q0 must be one configuration of {arm.n} joint angles, got shape {q.shape}")
    return q


def _as_points(name, value):
    """``errors.as_finite_array(name, value, shape_tail=(2,))``: the same conversion, and one
    finite point (2,) accepted without the array passes (anything else goes through it)."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        arr = None
    if arr is not None and arr.shape == (2,) and math.isfinite(arr[0]) and math.isfinite(arr[1]):
        return arr
    return as_finite_array(name, value, shape_tail=(2,))


def _check_targets(arm, target):
    t = _as_points("target", target)
    if t.ndim > 2:
        raise invalid(f"target must have shape (2,) or (N, 2), got shape {t.shape}")
    _check_vector_magnitude("target", t, arm.length_scale, "b")
    return t


def _check_force(arm, force, batch_shape):
    F = _as_points("force", force)
    # one force for every target, clearly accepted: the copies for the targets need no check
    checked = F.shape == (2,) and _clearly_accepted(F, arm.force_scale)
    try:
        F = (
            F.copy()
            if F.shape == (*batch_shape, 2)
            else np.broadcast_to(F, (*batch_shape, 2)).copy()
        )
    except ValueError:
        raise invalid(
            f"force must have shape (2,) or one force per target {(*batch_shape, 2)}, "
            f"got shape {F.shape}"
        ) from None
    if not checked:
        _check_vector_magnitude("force", F, arm.force_scale, "k b")
    return F


# one 2-vector whose |v| / scale is this far inside the accepted range (or exactly 0) is
# accepted without errors.check_magnitude's array passes; anything else goes through it, which
# decides (its ends have a 1e-12 slack) and words the error
_CLEARLY_IN_RANGE = (MAGNITUDE_RANGE[0] * (1.0 + 1e-9), MAGNITUDE_RANGE[1] * (1.0 - 1e-9))


def _clearly_accepted(v, scale) -> bool:
    """The one finite 2-vector v (2,) is 0 or its norm / scale clearly in the range."""
    x, y = float(v[0]), float(v[1])
    r = math.hypot(x, y) / scale
    return (x == 0.0 and y == 0.0) or _CLEARLY_IN_RANGE[0] < r < _CLEARLY_IN_RANGE[1]


def _check_vector_magnitude(name, v, scale, scale_name):
    """``errors.check_magnitude`` of the 2-vectors v (..., 2) by their norms, 0 allowed."""
    if v.shape == (2,) and _clearly_accepted(v, scale):
        return
    check_magnitude(name, v, scale, scale_name, allow_zero=True, norm_axis=-1)


# --------------------------------------------------------------------------------------
# the pipeline


def solve(
    arm: Manipulator,
    target,
    force=(0.0, 0.0),
    q0=None,
    objective: str = "min-norm",
    simulate: bool = True,
    transition: str = "direct",
    *,
    feasible: bool = False,
    rest_length_bounds=None,
    min_stiffness: float | None = None,
    min_load_margin: float | None = None,
    joint_ranges=None,
    obstacles=None,
    clearance: float | None = None,
    base_wall: bool = False,
) -> SolveResult:
    """Control inputs that put the end-point on the target under an end-point load.

    Parameters
    ----------
    arm : Manipulator
    target : array_like, shape (2,) or (N, 2)
        Desired end-point(s) (units of b).
    force : array_like, shape (2,) or (N, 2)
        End-point force ``(Fx, Fy)`` (units of k b), one for all targets or one per target.
    q0 : array_like, shape (n,), optional
        Configuration before the move (rad); default the straight pose. The redundancy
        resolution minimises the motion from it, and the simulator is released from it.
    objective : {"min-norm", "sum-abs", "max-abs", "linearized", "linearized-obstacles"}
        Redundancy-resolution objective (see :func:`redundancy.ik`); ``"linearized-obstacles"``
        (with circular ``obstacles``): the follow-up paper's linearised minimum-norm steps with
        active-set obstacle constraints on the joints (:mod:`linearized_obstacles`, issue 12's
        baseline), where its steps land.
    simulate : bool
        Confirm every solution with :func:`statics.simulate` (default True).
    transition : {"direct", "quasistatic"}
        ``"direct"`` (the paper's, the default): the rest lengths jump from q0's to the
        solution's and the simulator is released once from q0. ``"quasistatic"``: they are
        moved along the straight joint-space segment from q0 to the solution in steps
        (:func:`transition.quasistatic`), each one release that must settle on its
        configuration; the last step is the simulation check (``simulated``), so the
        transition runs whatever ``simulate`` says. A failure is ``transition_infeasible``,
        reported after every other check; every configuration on the way must satisfy the
        constraints below.
    feasible : bool
        ``False`` (the paper's, the default): q is the least-motion configuration under the
        joint limits (and ``joint_ranges``); a constraint it violates is reported (the
        checks below), and for a single target the message says whether a feasible
        configuration exists and what its objective would be. ``True``: q is the GLOBAL
        optimum of the objective over the configurations that reach the target and satisfy
        every constraint (:func:`feasible.resolve`; exact for n <= 3, the best of several
        starts for n >= 4), with ``active_constraints`` and ``feasibility_cost``; when there is
        none, ``infeasible`` naming the constraints that exclude it. Exact objectives only.
    rest_length_bounds : (float, float), optional
        ``(L_min, L_max)``: every rest length within them, ends included (arm length units;
        default strictly positive, no upper bound). Also the bounds of ``load_margin``.
    min_stiffness : float, optional
        The smallest eigenvalue of the whole-chain Hessian under the load at least this (arm
        energy units, k b^2; default > 0: stable).
    min_load_margin : float, optional
        ``load_margin`` at least this (>= 1; default none).
    joint_ranges : array_like, shape (n, 2), optional
        Per-joint ranges ``(lo_i, hi_i)`` inside the geometric limits (rad), for the
        redundancy resolution itself (``redundancy.ik``'s option) in both modes.
    obstacles : sequence of obstacles.Circle, Polygon, HalfPlane, optional
        Obstacles the arm's outline (triangles and springs) must keep clear of by more than
        ``clearance``, the arm not overlapping itself either (issue 12): like the joint ranges,
        they restrict the redundancy resolution in both modes; ``collision`` when they alone
        exclude every configuration reaching the target (naming them; q0 in collision:
        ``collision`` at the q0 check), ``infeasible`` when they do together with other
        constraints.
    clearance : float, optional
        With obstacles: the distance to keep beyond (>= 0, default 0).
    base_wall : bool
        Add the half-plane x < 0 behind the base (:data:`obstacles.BASE_WALL`) as an obstacle.

    Returns
    -------
    SolveResult
        See the class for the fields; a batch never raises per target.

    Raises
    ------
    DualTriangleError
        ``invalid_parameters`` for bad input, found before any computation: non-finite or
        ill-shaped target, force or q0, ``|target| / b`` or ``|F| / (k b)`` outside the
        accepted range (docs/conventions.md) and not 0, an unknown objective or transition,
        bad constraints (:meth:`constraints.Constraints.make`), ``feasible=True`` with
        ``objective="linearized"``.

    Notes
    -----
    The IK, the control law, the checks and the simulator are compiled and run over the whole
    batch; ``feasible=True`` and the hint of a failure's message run one target at a time
    (about 3 ms each for n = 3).
    """
    return _solve(
        arm,
        target,
        force,
        q0,
        objective,
        simulate,
        transition,
        feasible=feasible,
        rest_length_bounds=rest_length_bounds,
        min_stiffness=min_stiffness,
        min_load_margin=min_load_margin,
        joint_ranges=joint_ranges,
        obstacles=obstacles,
        clearance=clearance,
        base_wall=base_wall,
        hints=True,
    )


def _solve(
    arm,
    target,
    force,
    q0,
    objective,
    simulate,
    transition,
    *,
    feasible=False,
    rest_length_bounds=None,
    min_stiffness=None,
    min_load_margin=None,
    joint_ranges=None,
    obstacles=None,
    clearance=None,
    base_wall=False,
    hints: bool = True,
    q_given: np.ndarray | None = None,
    given_status: str = "ok",
    given_message: str = "",
) -> SolveResult:
    """:func:`solve`; ``hints=False`` leaves the hint of a failure's message out (sweeps and
    design maps, which keep no messages, skip its cost). ``q_given`` (one target): the
    configuration chosen already (a planned path's, :func:`solve_path` with ``plan=True``),
    with its status and message, instead of the redundancy resolution."""
    _check_arm(arm)
    _check_objective(objective)
    check_bool("simulate", simulate)
    _check_transition(transition)
    cons = _check_constraints(
        arm,
        objective,
        feasible,
        rest_length_bounds,
        min_stiffness,
        min_load_margin,
        joint_ranges,
        obstacles,
        clearance,
        base_wall,
    )
    t = _check_targets(arm, target)
    single = t.ndim == 1
    T = t.reshape(-1, 2)
    N = T.shape[0]
    F = _check_force(arm, force, t.shape[:-1]).reshape(N, 2)
    q0 = _check_q0(arm, q0)
    if (
        single
        and cons is None
        and q_given is None
        and transition == "direct"
        and objective != "linearized-obstacles"
    ):
        one = _solve_one(arm, t, F[0], q0, objective, simulate)
        if one is not None:
            return one

    # One state for the whole batch; each stage works on the targets still ok and records a
    # failure only through batch.fail, so the first failure of a target is the one reported
    # (the order of checks in the module docstring).
    batch = _Batch.start(arm, T, F, q0, objective, simulate, single)
    batch.cons = cons
    batch.feasible = feasible
    batch.given = q_given is not None
    _stage_eq2(batch)  # eq. (2) for the parameters: unstable_parameters
    _stage_q0(batch)  # q0 within the limits: joint_limits
    if q_given is not None:
        _stage_given(batch, q_given, given_status, given_message)  # a planned configuration
    elif objective == "linearized-obstacles":
        _stage_linearized_obstacles(batch)  # the follow-up paper's steps (issue 12 baseline)
    else:
        _stage_redundancy(batch)  # Sec. III step 1, redundancy.ik (eq. 16 for linearized)
    # a planned configuration (q_given) satisfies the constraints already (plan_path)
    if q_given is None and feasible:
        _stage_feasible(batch)  # the feasible optimum instead (feasible.resolve): infeasible
    elif q_given is None and cons is not None:
        _stage_constraints(batch)  # the least-motion configuration against them: infeasible
    # steps 2-3 (tau = J^T F, Delta_i from eq. (5)), then the whole-chain Hessian (what the
    # paper only asserts) and the load margin of the stable ones (a figure, never a failure)
    _stage_after_ik(batch)
    if not feasible and hints:
        _stage_hint(batch)  # a failure of the paper's choice: is a feasible one there?
    if transition == "quasistatic":
        _stage_transition(batch)  # the rest lengths moved step by step (transition.py)
    elif simulate:
        _stage_simulation(batch)  # statics.simulate released from q0
    return _result(batch)


def _solve_one(arm, t, F, q0, objective, simulate) -> SolveResult | None:
    """:func:`solve` of one target (2,) without constraints, a planned configuration or a
    transition, where every stage succeeds: the stages' own kernels and formulas in the same
    order on one target (so the same bits as the general path, tests/test_solve_one_target.py)
    without the batch's state. None where any stage fails the target: the general path then
    solves it again and words the failure (a failure costs a second solve; the success of a
    single solve, e.g. in a control loop, is what must be fast)."""
    tb = _stages.tables(arm)
    if tb.eq2_failure >= 0:
        return None
    if any(abs(x) >= lim for x, lim in zip(q0.tolist(), tb.limits.tolist(), strict=True)):
        return None
    res = _ik_checked(arm, t, q0, objective, DEFAULT_GRID_POINTS)
    if res.status != OK:
        return None
    n = arm.n
    rows = np.full((3, n), np.nan)  # tau, delta, eig (NaN until the kernel writes them)
    tau, delta, eig = rows[0], rows[1], rows[2]
    rest = np.full((n, 2), np.nan)
    fx, fy = F.tolist()
    code, _where, stable, margin = _stages.after_ik_bounded(
        tb.table, tb.singular, res.q, fx, fy, 0.0, math.inf, tau, delta, rest, eig
    )
    if code != _stages.CODE_OK:
        return None
    (px, py), (tx, ty) = res.endpoint.tolist(), t.tolist()
    simulated = None
    if simulate:
        # _stage_simulation's release of one target (the batch simulator on one row)
        try:
            sim = statics._simulate_batch(arm, rest[None], F[None], q0)
        except np.linalg.LinAlgError:
            return None
        ref = res.endpoint if objective in _STEPPED else t
        err = float(np.hypot(*(sim.endpoint[0] - ref)))
        if not (sim.success[0] and err <= SIMULATION_TOLERANCE * arm.length_scale):
            return None
        simulated = Simulated(q=sim.q[0], endpoint=sim.endpoint[0], endpoint_error=err)
    return SolveResult(
        q=res.q,
        tau=tau,
        delta=delta,
        rest_lengths=rest,
        endpoint=res.endpoint,
        target_error=float(np.hypot(px - tx, py - ty)),
        stable=bool(stable),
        hessian_eigenvalues=eig,
        load_margin=float(margin) if math.isfinite(margin) else math.nan,
        simulated=simulated,
        objective=objective,
        success=True,
        status=Status(OK),
        message="",
        summary="",
        target=t,
        force=F,
        q0=q0,
    )


@functools.lru_cache(maxsize=64)
def _float_layout(N: int, n: int) -> tuple[dict[str, tuple[int, int, tuple[int, ...]]], int]:
    """Where each float array of :class:`_Batch` lies in its one block: name -> (start, end,
    shape), and the block's size."""
    shapes = {
        "q": (N, n),
        "tau": (N, n),
        "delta": (N, n),
        "rest": (N, n, 2),
        "endpoint": (N, 2),
        "eig": (N, n),
        "margin": (N,),
        "sim_q": (N, n),
        "sim_endpoint": (N, 2),
        "sim_error": (N,),
    }
    layout, end = {}, 0
    for name, shape in shapes.items():
        layout[name] = (end, end + math.prod(shape), shape)
        end += math.prod(shape)
    return layout, end


#: A message, or how to build it for element i of the batch (called only where it is used).
_Message = str | Callable[[int], str]


@dataclass
class _Batch:
    """What :func:`solve` knows about its N targets, filled in stage by stage.

    Every per-target array has the batch axis first; a number that no stage reached stays NaN
    (``stable`` False, ``ran_sim`` False), and ``status`` / ``message`` record the first failure
    of each target through :meth:`fail` alone, so that the later stages see only the targets
    still ``ok``.
    """

    arm: Manipulator
    target: np.ndarray  # (N, 2)
    force: np.ndarray  # (N, 2)
    q0: np.ndarray  # (n,)
    objective: str
    simulate: bool
    single: bool  # one target of shape (2,): the result has scalars (docs/conventions.md)
    tables: _stages.Tables  # the arm's compiled-stage tables, looked up once per call
    q: np.ndarray  # (N, n) from the redundancy resolution
    tau: np.ndarray  # (N, n) J(q)^T F
    delta: np.ndarray  # (N, n) eq. (5)
    rest: np.ndarray  # (N, n, 2) L0 -/+ Delta
    endpoint: np.ndarray  # (N, 2) p(q)
    stable: np.ndarray  # (N,) bool
    eig: np.ndarray  # (N, n) whole-chain Hessian eigenvalues
    margin: np.ndarray  # (N,)
    sim_q: np.ndarray  # (N, n)
    sim_endpoint: np.ndarray  # (N, 2)
    sim_error: np.ndarray  # (N,)
    ran_sim: np.ndarray  # (N,) bool: the simulator returned (it may still be a mismatch)
    status: np.ndarray  # (N,) object: str / Status codes, OK until a stage fails the target
    message: np.ndarray  # (N,) object: str
    # (N,) bool: status != OK, kept by fail (a mask instead of comparing N objects)
    failed: np.ndarray
    # the batch summary quotes ik's own summary for ik's first failure (it names the target)
    summary_detail: dict[int, str] = field(default_factory=dict)
    # transition="quasistatic": per-target transition figures (see _stage_transition)
    trans: dict[str, np.ndarray] | None = None
    # the constraints (None: the paper's checks alone) and feasible=True's figures
    cons: _constraints.Constraints | None = None
    feasible: bool = False
    # q_given: a planned configuration, whose straight motion from q0 the plan has checked
    given: bool = False
    active: np.ndarray | None = None  # (N,) object: tuple of str
    cost: np.ndarray | None = None  # (N,)

    @classmethod
    def start(
        cls,
        arm: Manipulator,
        target: np.ndarray,
        force: np.ndarray,
        q0: np.ndarray,
        objective: str,
        simulate: bool,
        single: bool,
    ) -> _Batch:
        N, n = target.shape[0], arm.n
        # every float array NaN: disjoint blocks of one allocation, (N, ...) C-contiguous
        layout, size = _float_layout(N, n)
        block = np.empty(size)
        block.fill(np.nan)
        arrays = {name: block[lo:hi].reshape(shape) for name, (lo, hi, shape) in layout.items()}
        flags = np.zeros((3, N), dtype=bool)
        # object arrays filled in place (np.full's own passes cost more than the fill for one)
        status = np.empty(N, dtype=object)
        status.fill(OK)
        message = np.empty(N, dtype=object)
        message.fill("")
        return cls(
            arm=arm,
            target=target,
            force=force,
            q0=q0,
            objective=objective,
            simulate=simulate,
            single=single,
            tables=_stages.tables(arm),
            stable=flags[0],
            ran_sim=flags[1],
            failed=flags[2],
            status=status,
            message=message,
            q=arrays["q"],
            tau=arrays["tau"],
            delta=arrays["delta"],
            rest=arrays["rest"],
            endpoint=arrays["endpoint"],
            eig=arrays["eig"],
            margin=arrays["margin"],
            sim_q=arrays["sim_q"],
            sim_endpoint=arrays["sim_endpoint"],
            sim_error=arrays["sim_error"],
        )

    @property
    def ok(self) -> np.ndarray:
        """Bool mask of the targets that no stage has failed yet (a new array)."""
        return ~self.failed

    def fail(self, where: np.ndarray | int | np.integer, code: str, message: _Message) -> None:
        """Record ``code`` and ``message`` for the still-ok targets among ``where``.

        ``where`` is a bool mask over the batch, an index array or one index. A target already
        failed keeps its first failure (the checks run in the paper's order).
        """
        if isinstance(where, int | np.integer):
            k = int(where)
            if not self.failed[k]:
                self.failed[k] = True
                self.status[k] = code
                self.message[k] = message(k) if callable(message) else message
            return
        mask = np.zeros(self.status.shape, dtype=bool)
        mask[where] = True
        mask &= ~self.failed
        self.failed |= mask
        self.status[mask] = code
        if callable(message):
            for i in np.flatnonzero(mask):
                self.message[i] = message(int(i))
        else:
            self.message[mask] = message


def _stage_eq2(batch: _Batch) -> None:
    """Eq. (2): parameters that make a segment two-mode at q = 0 are refused outright."""
    bad_seg = batch.tables.eq2_failure
    if bad_seg >= 0:
        batch.fail(batch.ok, "unstable_parameters", _eq2_message(batch.arm, bad_seg))


def _stage_q0(batch: _Batch) -> None:
    """q0 within the joint limits: the simulator is released from it."""
    arm, q0 = batch.arm, batch.q0
    limits = batch.tables.limits
    beyond = [abs(x) >= lim for x, lim in zip(q0.tolist(), limits.tolist(), strict=True)]
    if any(beyond):
        at = beyond.index(True)
        batch.fail(
            batch.ok,
            "joint_limits",
            messages.start_beyond_joint_limit(f"q0[{at}]", q0[at], limits[at]),
        )
    cons = batch.cons
    if cons is not None and cons.obstacles and np.any(batch.ok):
        hit = _constraints.collisions(arm, q0, cons)
        if hit:
            batch.fail(batch.ok, "collision", messages.q0_in_collision(q0, hit, cons.clearance))


def _stage_redundancy(batch: _Batch) -> None:
    """Sec. III step 1: q by redundancy resolution under the joint limits (vectorised), and
    the joint ranges where given (with ``feasible`` they are left to :func:`_stage_feasible`:
    q is then the unconstrained optimum it starts from and costs against)."""
    arm = batch.arm
    cons = batch.cons
    ranges = None
    geometric: dict = {}
    if cons is not None and not batch.feasible:
        if cons.has_ranges:
            ranges = np.stack([cons.joint_lo, cons.joint_hi], axis=-1)
        if cons.obstacles:
            geometric = {"obstacles": cons.obstacles, "clearance": cons.clearance}
    if batch.single:
        if batch.status[0] != OK:
            return
        # a single target goes in as shape (2,) so that ik's message does not name an index
        one = _ik(batch, batch.target[0], ranges, geometric)
        batch.q[0] = one.q
        batch.endpoint[0] = one.endpoint
        if one.status != OK:
            batch.fail(0, str(one.status), str(one.message))
        return
    every = not batch.failed.any()  # the usual case: every target, no index arrays
    idx = np.arange(batch.q.shape[0]) if every else np.flatnonzero(batch.ok)
    if not idx.size:
        return
    res = _ik(batch, batch.target if every else batch.target[idx], ranges, geometric)
    q = np.asarray(res.q, dtype=float).reshape(-1, arm.n)
    endpoint = np.asarray(res.endpoint, dtype=float).reshape(-1, 2)
    if every:
        batch.q[:] = q
        batch.endpoint[:] = endpoint
    else:
        batch.q[idx] = q
        batch.endpoint[idx] = endpoint
    # ik's success is its status == OK: statuses and (deferred) messages read for its
    # failures alone
    failed = np.flatnonzero(~np.asarray(res.success, dtype=bool).reshape(-1))
    if failed.size:
        ik_status = np.asarray(res.status, dtype=object).reshape(-1)
        ik_message = np.asarray(res.message, dtype=object).reshape(-1)
        for j in failed:
            batch.fail(idx[j], ik_status[j], str(ik_message[j]))
        # the batch summary quotes ik's own account of its first failure; its index is the
        # batch's, since the stages before fail every target or none
        batch.summary_detail[int(idx[failed[0]])] = str(res.summary)


def _ik(batch: _Batch, T: np.ndarray, ranges: np.ndarray | None, geometric: dict) -> IKResult:
    """:func:`redundancy.ik` of the targets T (2,) or (M, 2) from the batch's q0.

    Without joint ranges and obstacles, ik's solver is called without ik's validation:
    solve's own checks of the target, q0 and objective are ik's (the same conversions and
    accepted ranges), and only q, endpoint, status, message and summary of its result are read
    (so q0 is not copied for it).
    """
    if ranges is None and not geometric:
        return _ik_checked(batch.arm, T, batch.q0, batch.objective, DEFAULT_GRID_POINTS)
    return ik(
        batch.arm, T, q0=batch.q0, objective=batch.objective, joint_ranges=ranges, **geometric
    )


def _stage_given(batch: _Batch, q: np.ndarray, status: str, message: str) -> None:
    """A configuration chosen before the pipeline (one target): a planned path's waypoint."""
    if batch.status[0] != OK:
        return
    if status != OK:
        batch.fail(0, status, message)
        return
    batch.q[0] = q
    batch.endpoint[0] = kinematics.endpoint(batch.arm, q)


def _stage_linearized_obstacles(batch: _Batch) -> None:
    """``objective="linearized-obstacles"``: q by the follow-up paper's linearised
    minimum-norm steps from q0 with active-set constraints keeping every joint its safety
    distance from each circle (:func:`linearized_obstacles.linearized_obstacles_path`, one leg
    of sub-steps per target); where the steps land (not on the target, as for ``linearized``).
    The arm's true outline touching an obstacle is ``collision``; the QP without a solution
    ``infeasible``; a step beyond a limit ``joint_limits``."""
    from .linearized_obstacles import linearized_obstacles_path

    cons = batch.cons
    assert cons is not None
    for i in np.flatnonzero(batch.ok):
        res = linearized_obstacles_path(
            batch.arm,
            batch.target[i : i + 1],
            batch.q0,
            list(cons.obstacles),
            clearance=cons.clearance,
        )
        q = np.asarray(res.q[0], dtype=float)
        batch.q[i] = q
        batch.endpoint[i] = np.asarray(res.endpoint[0], dtype=float)
        st = str(res.status[0])
        if st != OK:
            batch.fail(int(i), st, str(res.message[0]))


def _stage_feasible(batch: _Batch) -> None:
    """``feasible=True``: q replaced by the feasible optimum (:func:`feasible.resolve`, from
    the unconstrained optimum ik found), else ``infeasible`` with the constraints in the way."""
    arm, cons = batch.arm, batch.cons
    assert cons is not None
    N = batch.q.shape[0]
    batch.active = np.empty(N, dtype=object)
    batch.active[:] = [()] * N
    batch.cost = np.full(N, np.nan)
    lay = _constraints.layout(arm, cons)
    for i in np.flatnonzero(batch.ok):
        q_free = batch.q[i].copy()
        out = _feasible.resolve(
            arm, batch.target[i], batch.force[i], batch.q0, batch.objective, cons, q_free=q_free
        )
        if not out.found:
            batch.fail(int(i), _feasible.blocking_status(out.blocking), out.message)
            continue
        batch.q[i] = out.q
        batch.endpoint[i] = kinematics.endpoint(arm, out.q)
        batch.active[i] = tuple(_constraints.active(out.g, lay))
        free = float(objective_value(batch.objective, q_free, batch.q0))
        batch.cost[i] = max(float(out.value) - free, 0.0)


def _stage_constraints(batch: _Batch) -> None:
    """``feasible=False`` with constraints: the least-motion configuration must satisfy the
    ones the user gave (rest-length bounds, min_stiffness, min_load_margin; the joint ranges
    were ik's), else ``infeasible`` naming the first it violates. The defaults (rest lengths
    > 0, stable) stay the paper's own checks and statuses."""
    arm, cons = batch.arm, batch.cons
    assert cons is not None
    idx = np.flatnonzero(batch.ok)
    if not idx.size:
        return
    lay = _constraints.layout(arm, cons)
    g, _ = _constraints.constraint_values(arm, batch.q[idx], batch.force[idx], cons)
    user = _user_functions(lay, cons)
    ok_k = np.where(lay.strict, g > 0.0, g >= 0.0) | ~user
    for j in np.flatnonzero(~np.all(ok_k, axis=1)):
        k = int(np.flatnonzero(~ok_k[j])[0])
        i = int(idx[j])
        batch.fail(
            i,
            "infeasible",
            f"the least-motion configuration q = {batch.q[i].tolist()!r} violates "
            f"{lay.names[k]} ({_violation(lay, cons, k, g[j, k])})",
        )


def _user_functions(lay: _constraints.Layout, cons: _constraints.Constraints) -> np.ndarray:
    """The constraint functions the user asked for (bool (m,)): not the joint limits, nor the
    defaults that the paper's checks already report (positive rest lengths, stability)."""
    user = np.zeros(lay.size, dtype=bool)
    for k, name in enumerate(lay.names):
        if name.startswith("joint_range:"):
            user[k] = cons.has_ranges
        elif name.startswith("rest_length_min:"):
            user[k] = cons.rest_length_min > 0.0
        elif name.startswith("rest_length_max:"):
            user[k] = math.isfinite(cons.rest_length_max)
        elif name == "min_stiffness":
            user[k] = cons.min_stiffness > 0.0
        elif name == "load_margin":
            user[k] = cons.min_load_margin > 1.0
    return user


def _violation(lay, cons, k: int, value) -> str:
    """Words for constraint function k at its value g (value - bound)."""
    name = lay.names[k]
    value = float(value)
    if not math.isfinite(value):
        return "not evaluated there: singular control or beyond a limit"
    if name.startswith("rest_length_min:"):
        return f"L = {value + cons.rest_length_min!r} < L_min = {cons.rest_length_min!r}"
    if name.startswith("rest_length_max:"):
        return f"L = {cons.rest_length_max - value!r} > L_max = {cons.rest_length_max!r}"
    if name == "min_stiffness":
        return (
            f"smallest Hessian eigenvalue {value + cons.min_stiffness!r} < {cons.min_stiffness!r}"
        )
    if name == "load_margin":
        return f"not kept up to {cons.min_load_margin!r} times the load (g = {value!r})"
    return f"g = {value!r}"


def _stage_hint(batch: _Batch) -> None:
    """``feasible=False``: a target failed by a constraint of the paper's choice
    (``nonpositive_rest_length``, ``unstable_configuration``, ``infeasible``) gets, in its
    message, whether a feasible configuration exists (:func:`feasible.resolve`) and at what
    objective: one feasible resolution per such failure."""
    if batch.objective in _STEPPED:
        return
    if batch.single:  # no index array for one target
        hinted = [0] if batch.status[0] in _HINTED else []
    else:
        hinted = [i for i in np.flatnonzero(batch.failed).tolist() if batch.status[i] in _HINTED]
    if not hinted:
        return  # the usual case: no constraint object built (microseconds of a single solve)
    arm = batch.arm
    cons = batch.cons if batch.cons is not None else _constraints.Constraints.make(arm)
    for i in hinted:
        out = _feasible.resolve(
            arm, batch.target[i], batch.force[i], batch.q0, batch.objective, cons, q_free=None
        )
        if out.found:
            here = float(objective_value(batch.objective, batch.q[i], batch.q0))
            hint = (
                f"; a feasible configuration exists (objective {float(out.value)!r}, "
                f"{float(out.value) - here:+.6g} against this one): solve with feasible=True "
                "(CLI --feasible)"
            )
        else:
            hint = f"; no feasible configuration either: {out.message}"
        batch.message[i] = str(batch.message[i]) + hint


# failures of the paper's choice that another configuration may avoid (_stage_hint)
_HINTED = frozenset({"nonpositive_rest_length", "unstable_configuration", "infeasible"})


def _stage_after_ik(batch: _Batch) -> None:
    """Sec. III steps 2-3, whole-chain stability and the load margin, compiled
    (:func:`_stages.after_ik`) for the targets still ok.

    tau = J(q)^T F; Delta_i from eq. (5) with M_ext = tau_i (``joint_limits``,
    ``singular_control``, ``nonpositive_rest_length``; torques or rest lengths that are not
    finite numbers are ``singular_control``); the Hessian of the total potential, not the
    segments' K_i alone (a tensile load can hold a chain with one K_i <= 0):
    ``unstable_configuration`` when an eigenvalue is not finite or the smallest is <= 0; then
    the load margin of the stable ones (NaN for "never").
    """
    arm = batch.arm
    tb = batch.tables
    # the load margin is lost where a rest length leaves the bounds the user gave (issue 10)
    cons = batch.cons
    bounds: tuple[float, ...] = ()
    if cons is not None and (cons.rest_length_min != 0.0 or math.isfinite(cons.rest_length_max)):
        bounds = (cons.rest_length_min, cons.rest_length_max)
    if batch.single:
        if batch.status[0] != OK:
            return
        # one target: the per-target kernel writes into the batch's rows (no thread launch);
        # the default bounds (0, inf) are after_ik's, bit for bit
        lmin, lmax = bounds if bounds else (0.0, math.inf)
        fx, fy = batch.force[0].tolist()
        code, where, stable, margin = _stages.after_ik_bounded(
            tb.table,
            tb.singular,
            batch.q[0],
            fx,
            fy,
            lmin,
            lmax,
            batch.tau[0],
            batch.delta[0],
            batch.rest[0],
            batch.eig[0],
        )
        batch.stable[0] = stable
        # inf is "never": NaN in the result (as for not evaluated; the status tells which)
        batch.margin[0] = margin if math.isfinite(margin) else math.nan
        if code != _stages.CODE_OK:
            batch.fail(0, *_after_ik_failure(batch, 0, code, where))
        return
    every = not batch.failed.any()
    idx = np.arange(batch.q.shape[0]) if every else np.flatnonzero(batch.ok)
    if not idx.size:
        return
    m, n = idx.size, arm.n
    codes = np.empty(m, dtype=np.int64)
    wheres = np.empty(m, dtype=np.int64)
    if every:  # every target: the batch's own arrays, no index arrays
        tau, delta, rest, eig = batch.tau, batch.delta, batch.rest, batch.eig
        q, F, stable, margin = batch.q, batch.force, batch.stable, batch.margin
    else:
        tau, delta, rest = np.empty((m, n)), np.empty((m, n)), np.empty((m, n, 2))
        eig = np.full((m, n), np.nan)
        q, F = batch.q[idx], batch.force[idx]
        stable, margin = np.empty(m, dtype=bool), np.empty(m)
    _stages.after_ik_batch(
        tb.table, tb.singular, q, F, tau, delta, rest, eig, codes, wheres, stable, margin, *bounds
    )
    # inf is "never": NaN in the result (as for not evaluated; the status tells which)
    margin[~np.isfinite(margin)] = np.nan
    if not every:
        batch.tau[idx] = tau
        batch.delta[idx] = delta
        batch.rest[idx] = rest
        batch.eig[idx] = eig
        batch.stable[idx] = stable
        batch.margin[idx] = margin
    for j in np.flatnonzero(codes != _stages.CODE_OK):
        i = int(idx[j])
        batch.fail(i, *_after_ik_failure(batch, i, int(codes[j]), int(wheres[j])))


def _after_ik_failure(batch: _Batch, i: int, code: int, seg: int) -> tuple[str, str]:
    """Status and message of target i for its :func:`_stages.after_ik` code (segment seg)."""
    arm, q, tau, rest = batch.arm, batch.q[i], batch.tau[i], batch.rest[i]
    F, eig = batch.force[i], batch.eig[i]
    if code == _stages.CODE_JOINT_LIMITS:
        return "joint_limits", f"segment {seg + 1}: " + messages.joint_limit(
            q[seg], arm.joint_limits[seg]
        )
    if code == _stages.CODE_SINGULAR_CONTROL:
        return "singular_control", f"segment {seg + 1}: " + messages.singular_control(q[seg])
    if code == _stages.CODE_NONPOSITIVE_REST:
        return "nonpositive_rest_length", f"segment {seg + 1}: " + (
            messages.nonpositive_rest_length(rest[seg], q[seg], tau[seg])
        )
    if code == _stages.CODE_NONFINITE_CONTROL:
        return "singular_control", _nonfinite_message(q, tau, rest)
    if code == _stages.CODE_NONFINITE_HESSIAN:
        return "unstable_configuration", _nonfinite_hessian_message(q, F, eig)
    return "unstable_configuration", _unstable_message(q, F, eig)


def _stage_simulation(batch: _Batch) -> None:
    """Forward statics released from q0 with the computed rest lengths and force.

    It must settle with its end-point on the target (for the linearised step of eq. (16): on
    where that step lands, the IK end-point), else ``simulation_mismatch``. All the targets
    still ok are released at once by the compiled batch simulator (``statics._simulate_batch``,
    element by element equal to ``statics._simulate``).
    """
    ok = np.flatnonzero(batch.ok)
    if ok.size == 0:
        return
    arm, q0 = batch.arm, batch.q0
    b = arm.length_scale
    linearized = batch.objective in _STEPPED
    ref = batch.endpoint if linearized else batch.target
    # computed rest lengths, not user input: no accepted-range check
    try:
        sim = statics._simulate_batch(arm, batch.rest[ok], batch.force[ok], q0)
        sims: list[_SimEnd | None] = [
            _SimEnd(sim.q[j], sim.endpoint[j], sim.stable[j], sim.success[j], sim.message[j])
            for j in range(ok.size)
        ]
    except np.linalg.LinAlgError:
        # one target's breakdown must not cost the others their check: release them one by one
        sims = []
        for i in ok:
            try:
                one = statics._simulate(arm, batch.rest[i], batch.force[i], q0)
                sims.append(_SimEnd(one.q, one.endpoint, one.stable, one.success, one.message))
            except np.linalg.LinAlgError as e:
                sims.append(None)
                batch.fail(
                    i,
                    "simulation_mismatch",
                    f"the simulator released from q0 failed ({e}): solution not confirmed",
                )
    for i, end in zip(ok, sims, strict=True):
        if end is None:
            continue
        batch.ran_sim[i] = True
        batch.sim_q[i] = end.q
        batch.sim_endpoint[i] = end.endpoint
        batch.sim_error[i] = float(np.hypot(*(end.endpoint - ref[i])))
        err = float(batch.sim_error[i])
        if not end.success:
            batch.fail(
                i,
                "simulation_mismatch",
                f"the simulator released from q0 did not confirm the solution: {end.message}",
            )
        elif not err <= SIMULATION_TOLERANCE * b:
            batch.fail(
                i,
                "simulation_mismatch",
                f"released from q0 = {q0.tolist()!r} the chain settles at "
                f"q = {end.q.tolist()!r}, "
                f"end-point {end.endpoint.tolist()!r}, {err!r} ({err / b:.3g} b) from "
                f"{'where the step lands' if linearized else 'the target'} "
                f"(tolerance {SIMULATION_TOLERANCE * b!r}): another equilibrium"
                + ("" if end.stable else " (unstable)"),
            )


def _stage_transition(batch: _Batch) -> None:
    """``transition="quasistatic"``: every target still ok is reached by
    :func:`transition.quasistatic` from q0 under its load, else ``transition_infeasible``.

    The last step's settled configuration is the simulation check (``sim_q``, ``sim_endpoint``,
    ``sim_error`` against the target, as the direct release's).
    """
    N = batch.q.shape[0]
    trans = {
        "steps": np.zeros(N, dtype=np.int64),
        "fraction": np.full(N, np.nan),
        "max_deviation": np.full(N, np.nan),
        "min_rest_length": np.full(N, np.nan),
        "min_eigenvalue": np.full(N, np.nan),
    }
    batch.trans = trans
    b = batch.arm.length_scale
    ref = batch.endpoint if batch.objective in _STEPPED else batch.target
    cons = batch.cons
    for i in np.flatnonzero(batch.ok):
        if cons is not None and cons.obstacles and not batch.given:
            # the transition checks its commanded configurations (every 1/8 of a step of at
            # most MAX_JOINT_STEP); the whole straight motion is checked here first at the
            # resolution of the planned paths (missed penetration clearance / 2)
            blocked = _motion_blocker(batch.arm, batch.q0, batch.q[i], batch.force[i], cons)
            if blocked:
                batch.fail(int(i), "transition_infeasible", blocked)
                continue
        tr = _transition.quasistatic(
            batch.arm, batch.q0, batch.q[i], batch.force[i], constraints=batch.cons
        )
        trans["steps"][i] = tr.steps
        trans["fraction"][i] = tr.fraction
        trans["max_deviation"][i] = tr.max_deviation
        trans["min_rest_length"][i] = tr.min_rest_length
        trans["min_eigenvalue"][i] = tr.min_eigenvalue
        if not tr.success:
            batch.fail(int(i), "transition_infeasible", tr.message)
            continue
        batch.ran_sim[i] = True
        batch.sim_q[i] = tr.q
        batch.sim_endpoint[i] = tr.endpoint
        batch.sim_error[i] = float(np.hypot(*(tr.endpoint - ref[i])))
        if not float(batch.sim_error[i]) <= SIMULATION_TOLERANCE * b:  # the last step's check
            batch.fail(
                int(i),
                "transition_infeasible",
                f"the transition ends {float(batch.sim_error[i])!r} b from the target",
            )


def _motion_blocker(
    arm: Manipulator, qa: np.ndarray, qb: np.ndarray, force: np.ndarray, cons
) -> str:
    """Why the straight joint-space motion ``qa -> qb`` is not collision-free, ``""`` if it is.

    Obstacles and self-collision only (:func:`obstacle_paths.check_motion` by conservative
    advancement, ``check_step`` the one of the planned paths: missed penetration at most half
    the clearance); the message names the obstacle function smallest at the checked sub-steps.
    """
    from dataclasses import replace

    from .obstacle_paths import _default_step, _sub_points, check_motion, missed_penetration

    step = _default_step(arm, cons.clearance)
    geometric = replace(cons, physical=False)
    qa = np.asarray(qa, dtype=float)
    qb = np.asarray(qb, dtype=float)
    if check_motion(arm, qa[None], qb[None], [force], geometric, step)[0]:
        return ""
    P, _, _ = _sub_points(qa[None], qb[None], step)
    P = np.concatenate([qa[None], P, qb[None]])
    g, _ = _constraints.constraint_values(arm, P, force, geometric)
    lay = _constraints.layout(arm, geometric)
    start = 11 * arm.n + 2  # the obstacle functions and self_collision come last
    k = start + int(np.argmin(np.min(g[:, start:], axis=0)))
    # the first checked point where it fails (the functions are strict: > 0), and its worst
    bad = np.flatnonzero(~(g[:, k] > 0.0))
    if not bad.size:  # conservative advancement's own points only (they differ from these)
        return (
            f"the straight joint-space motion from {qa.tolist()!r} to {qb.tolist()!r} comes "
            f"to {lay.names[k]}'s bound between the checked points (smallest value "
            f"{float(np.min(g[:, k]))!r} b at sub-steps of {step:.3g} rad)"
        )
    first = int(bad[0])
    return (
        f"the straight joint-space motion from {qa.tolist()!r} to {qb.tolist()!r} violates "
        f"{lay.names[k]} from {first / (len(P) - 1):.6g} of the way on (smallest value "
        f"{float(np.min(g[:, k]))!r} b; checked every {step:.3g} rad, missed penetration at "
        f"most {missed_penetration(arm, step):.3g} b)"
    )


def _transition_fields(batch: _Batch) -> dict:
    """The ``transition_*`` fields of the result (defaults for ``direct``)."""
    if batch.trans is None:
        return {}
    t = batch.trans
    if batch.single:
        return {
            "transition": "quasistatic",
            "transition_steps": int(t["steps"][0]),
            "transition_fraction": float(t["fraction"][0]),
            "transition_max_deviation": float(t["max_deviation"][0]),
            "transition_min_rest_length": float(t["min_rest_length"][0]),
            "transition_min_eigenvalue": float(t["min_eigenvalue"][0]),
        }
    return {
        "transition": "quasistatic",
        "transition_steps": t["steps"],
        "transition_fraction": t["fraction"],
        "transition_max_deviation": t["max_deviation"],
        "transition_min_rest_length": t["min_rest_length"],
        "transition_min_eigenvalue": t["min_eigenvalue"],
    }


@dataclass(frozen=True)
class _SimEnd:
    """What the simulation stage reads of one release (``statics`` result fields)."""

    q: np.ndarray
    endpoint: np.ndarray
    stable: bool
    success: bool
    message: str


def _result(batch: _Batch) -> SolveResult:
    """The SolveResult of the batch: scalars for a single target, arrays for a batch."""
    T, p = batch.target, batch.endpoint
    # where q puts the end-point vs the target (NaN without q): the target for the exact
    # objectives, for ``linearized`` how far eq. (16)'s first-order step lands from it
    if batch.single:
        (px, py), (tx, ty) = p[0].tolist(), T[0].tolist()  # float64 without numpy scalars
        terr = np.hypot(px - tx, py - ty)
        one_status = Status(batch.status[0])
        simulated = None
        if (batch.simulate or batch.trans is not None) and batch.ran_sim[0]:
            simulated = Simulated(
                q=batch.sim_q[0],
                endpoint=batch.sim_endpoint[0],
                endpoint_error=float(batch.sim_error[0]),
            )
        return SolveResult(
            q=batch.q[0],
            tau=batch.tau[0],
            delta=batch.delta[0],
            rest_lengths=batch.rest[0],
            endpoint=p[0],
            target_error=float(terr),
            stable=bool(batch.stable[0]),
            hessian_eigenvalues=batch.eig[0],
            load_margin=float(batch.margin[0]),
            simulated=simulated,
            objective=batch.objective,
            success=one_status == OK,
            status=one_status,
            message=str(batch.message[0]),
            summary=str(batch.message[0]),
            target=T[0],
            force=batch.force[0],
            q0=batch.q0,
            **_transition_fields(batch),
            **_feasible_fields(batch),
        )
    terr = np.hypot(p[:, 0] - T[:, 0], p[:, 1] - T[:, 1])
    # status_array of the statuses, converted for the failed targets alone
    status = np.empty(batch.status.shape, dtype=object)
    status.fill(OK)
    bad = np.flatnonzero(batch.failed)
    if bad.size:
        status[bad] = status_array(batch.status[bad])
    success = ~batch.failed
    return SolveResult(
        q=batch.q,
        tau=batch.tau,
        delta=batch.delta,
        rest_lengths=batch.rest,
        endpoint=p,
        target_error=terr,
        stable=batch.stable,
        hessian_eigenvalues=batch.eig,
        load_margin=batch.margin,
        simulated=(
            Simulated(q=batch.sim_q, endpoint=batch.sim_endpoint, endpoint_error=batch.sim_error)
            if batch.simulate or batch.trans is not None
            else None
        ),
        objective=batch.objective,
        success=success,
        status=status,
        message=batch.message,
        summary=_batch_summary(batch, status, bad),
        target=T,
        force=batch.force,
        q0=batch.q0,
        **_transition_fields(batch),
        **_feasible_fields(batch),
    )


def _feasible_fields(batch: _Batch) -> dict:
    """``feasible``, ``active_constraints``, ``feasibility_cost`` (defaults without it)."""
    if not batch.feasible or batch.active is None or batch.cost is None:
        return {}
    if batch.single:
        return {
            "feasible": True,
            "active_constraints": tuple(batch.active[0]),
            "feasibility_cost": float(batch.cost[0]),
        }
    return {"feasible": True, "active_constraints": batch.active, "feasibility_cost": batch.cost}


def _batch_summary(batch: _Batch, status: np.ndarray, first: np.ndarray) -> str:
    """``"target i [x, y]: code: ..." (k of N targets failed)`` of the first failure, or "";
    ``first`` the failed targets' indices, ascending."""
    if not first.size:
        return ""
    i = int(first[0])
    detail = batch.summary_detail.get(i, batch.message[i])
    summary = f"target {i} {batch.target[i].tolist()!r}: {status[i]}: {detail}"
    if first.size > 1:
        summary += f" ({first.size} of {status.size} targets failed)"
    return summary


def _nonfinite_hessian_message(q, F, eig):
    """A Hessian that breaks down numerically: stability cannot be confirmed."""
    return (
        f"the Hessian of the loaded chain at q = {q.tolist()!r} (force "
        f"{F.tolist()!r}) could not be evaluated to finite eigenvalues "
        f"{eig.tolist()!r}: stability is not confirmed"
    )


def _unstable_message(q, F, eig):
    """The loaded chain is not a minimum of its total potential at q."""
    return (
        f"the loaded chain is unstable at q = {q.tolist()!r}: smallest Hessian "
        f"eigenvalue {float(eig[0])!r} <= 0 (force {F.tolist()!r})"
    )


def _eq2_message(arm, i):
    """Why segment i fails eq. (2), with the numbers."""
    s = arm.segments[i]
    head = f"segment {i + 1} fails the monotonicity condition (eq. 2): "
    if s.is_symmetric:
        thr = monotonicity_threshold(s.a1, s.b1)
        return head + (
            f"L0 = {float(s.L0)!r} <= 2b(1 - (a/b)^2) = {float(thr)!r} "
            f"(a = {float(s.a1)!r}, b = {float(s.b1)!r}): with equal rest lengths the stiffness "
            "at q = 0 is not positive"
        )
    K0 = float(stiffness(s, 0.0, s.rest_lengths_nominal))
    return head + (
        f"its stiffness at q = 0 with both rest lengths L0 = {float(s.L0)!r} is K = {K0!r} <= 0"
    )


def _nonfinite_message(q, tau, rest):
    """A control input that is not a finite number (the control law broke down numerically)."""
    bad = ~(np.isfinite(tau) & np.all(np.isfinite(rest), axis=-1))
    i = int(np.argmax(bad))
    return (
        f"segment {i + 1}: the control law gives no finite Delta at q = {float(q[i])!r} rad "
        f"(tau = {float(tau[i])!r}, rest lengths {rest[i].tolist()!r}): Delta cannot be "
        "computed there"
    )


# --------------------------------------------------------------------------------------
# paths


def line_path(p0: ArrayLike, p1: ArrayLike, n_points: int) -> np.ndarray:
    """``n_points`` equally spaced targets on the segment from p0 to p1, both ends included.

    Returns
    -------
    targets : ndarray, shape (n_points, 2)
    """
    a = as_finite_array("p0", p0, shape_tail=(2,))
    b = as_finite_array("p1", p1, shape_tail=(2,))
    if a.shape != (2,) or b.shape != (2,):
        raise invalid(f"p0 and p1 must be points (x, y), got shapes {a.shape} and {b.shape}")
    m = check_int("n_points", n_points, 2)
    s = np.linspace(0.0, 1.0, m)[:, None]
    return (1.0 - s) * a + s * b


def circle_path(
    center: ArrayLike, radius: float, n_points: int, *, start_angle: float = 0.0
) -> np.ndarray:
    """``n_points`` targets around a circle, counter-clockwise from ``start_angle`` (rad).

    The path is closed: the last point is the first again (``theta_k = start + 2 pi k /
    (n_points - 1)``), so the arm ends where it started.

    Returns
    -------
    targets : ndarray, shape (n_points, 2)
    """
    c = as_finite_array("center", center, shape_tail=(2,))
    if c.shape != (2,):
        raise invalid(f"center must be a point (x, y), got shape {c.shape}")
    r = check_positive_finite("radius", radius)
    a0 = as_finite_array("start_angle", start_angle)
    if a0.ndim:
        raise invalid(f"start_angle must be a number, got {start_angle!r}")
    m = check_int("n_points", n_points, 2)
    th = float(a0) + 2.0 * np.pi * np.arange(m) / (m - 1)
    pts = c + r * np.stack([np.cos(th), np.sin(th)], axis=-1)
    pts[-1] = pts[0]  # closed exactly
    return pts


@dataclass(frozen=True)
class PathResult:
    """Result of :func:`solve_path`: per-waypoint arrays (leading axis N) and summary counts.

    Attributes
    ----------
    targets : ndarray, shape (N, 2)
    q0 : ndarray, shape (N, n)
        The configuration each waypoint was solved from (and the simulator released from):
        the previous successful waypoint's q, the given q0 for the first.
    q, tau, delta : ndarray, shape (N, n)
    rest_lengths : ndarray, shape (N, n, 2)
    endpoint : ndarray, shape (N, 2)
        Where each waypoint's q puts the end-point (NaN without q).
    target_error : ndarray, shape (N,)
        ``|endpoint - target|`` in the arm's length units (as :attr:`SolveResult.target_error`;
        NaN without q).
    stable : ndarray of bool, shape (N,)
    hessian_eigenvalues : ndarray, shape (N, n)
    load_margin : ndarray, shape (N,)
        NaN meaning "never" or not evaluated (as in :class:`SolveResult`).
    simulated_q : ndarray, shape (N, n)
    endpoint_error : ndarray, shape (N,)
        Simulated end-point error; NaN where not simulated.
    status : ndarray of Status, shape (N,)
    success : ndarray of bool, shape (N,)
    message : ndarray of str, shape (N,)
        Per waypoint: the explanation of its failure (its :attr:`SolveResult.message`), ``""``
        where ok.
    objective : str
    n_solved, n_failed : int
    failures : dict
        Failure count by status code.
    max_endpoint_error : float
        Largest simulated end-point error over the solved waypoints; NaN when none was
        simulated (JSON: null).
    max_target_error : float
        Largest ``target_error`` over the solved waypoints; NaN when none was solved.
    summary : str
        The first failure, ``"waypoint i [x, y]: code: explanation"``, empty when every
        waypoint is solved.
    transition : {"direct", "quasistatic"}
        The ``transition`` option of :func:`solve_path`.
    transition_steps : ndarray of int, shape (N,), or None
        ``quasistatic``: accepted steps of the transition inserted before each waypoint (0
        where none was inserted); None with ``direct``.
    transition_fraction, transition_max_deviation, transition_min_rest_length,
    transition_min_eigenvalue : ndarray, shape (N,), or None
        ``quasistatic``: as in :class:`SolveResult`, NaN where no transition was inserted;
        None with ``direct``.
    n_transitions : int
        How many transitions were inserted (0 with ``direct``).
    feasible : bool
        The ``feasible`` option.
    active_constraints : ndarray of tuple, shape (N,), or None
    feasibility_cost : ndarray, shape (N,), or None
        ``feasible=True``: as in :class:`SolveResult` per waypoint; None without it.
    planned : bool
        ``plan=True``: the configurations come from :func:`obstacle_paths.plan_path`.
    plan_cost : float
        Its path cost (sum over the steps of the step's objective); NaN without a plan.
    plan_min_distance : float
        The smallest signed distance to the obstacles (and between the arm's own parts) at the
        checked points of the whole swept motion (b); every point of the motion keeps at least
        ``plan_min_distance - plan_missed_penetration``.
    plan_missed_penetration : float
        The largest penetration the motion check can miss between its checked points (b).
    plan_resolution : str
        The plan's check resolution and discretisation, in words.
    mujoco_q : ndarray, shape (N, n), or None
        ``mujoco``: where MuJoCo's arm, moved along the path (:func:`dualtriangle.mujoco.move`),
        settled at every waypoint; NaN where it did not run (a waypoint not solved). None
        without ``mujoco``.
    mujoco_endpoint_error : ndarray, shape (N,), or None
        ``mujoco``: distance of that settled end-point from the waypoint's ``endpoint`` (units
        of the arm's length); NaN where not run. None without ``mujoco``.
    mujoco_settle_time : ndarray, shape (N,), or None
        ``mujoco``: simulated time from the start of the waypoint's ramp to its settling
        (units ``sqrt(m / k)``); NaN where not run. None without ``mujoco``.
    mujoco_wall_time : float
        ``mujoco``: seconds MuJoCo took for the whole move; NaN without it.
    """

    targets: np.ndarray
    q0: np.ndarray
    q: np.ndarray
    tau: np.ndarray
    delta: np.ndarray
    rest_lengths: np.ndarray
    endpoint: np.ndarray
    target_error: np.ndarray
    stable: np.ndarray
    hessian_eigenvalues: np.ndarray
    load_margin: np.ndarray
    simulated_q: np.ndarray
    endpoint_error: np.ndarray
    status: np.ndarray
    success: np.ndarray
    message: np.ndarray
    objective: str
    n_solved: int
    n_failed: int
    failures: dict
    max_endpoint_error: float
    max_target_error: float
    summary: str
    transition: str = "direct"
    transition_steps: np.ndarray | None = None
    transition_fraction: np.ndarray | None = None
    transition_max_deviation: np.ndarray | None = None
    transition_min_rest_length: np.ndarray | None = None
    transition_min_eigenvalue: np.ndarray | None = None
    n_transitions: int = 0
    feasible: bool = False
    active_constraints: np.ndarray | None = None
    feasibility_cost: np.ndarray | None = None
    planned: bool = False
    plan_cost: float = math.nan
    plan_min_distance: float = math.nan
    plan_missed_penetration: float = math.nan
    plan_resolution: str = ""
    mujoco_q: np.ndarray | None = None
    mujoco_endpoint_error: np.ndarray | None = None
    mujoco_settle_time: np.ndarray | None = None
    mujoco_wall_time: float = math.nan

    @property
    def all_success(self) -> bool:
        """Every waypoint solved and confirmed."""
        return self.n_failed == 0


def _check_progress(progress) -> None:
    if not (progress is None or isinstance(progress, bool) or callable(progress)):
        raise invalid(f"progress must be None, True or a callable (i, n), got {progress!r}")


def _progress_callback(progress, total):
    _check_progress(progress)
    if progress is None or progress is False:
        return None, None
    if callable(progress):
        return progress, None
    if progress is True:
        try:  # a core dependency; a broken install still solves the path, without a bar
            from tqdm import tqdm
        except ImportError:
            return None, None
        bar = tqdm(total=total, unit="waypoint")
        return (lambda i, n: bar.update(1)), bar
    raise AssertionError("unreachable: progress checked")


def solve_path(
    arm: Manipulator,
    targets,
    force=(0.0, 0.0),
    q0=None,
    objective: str = "min-norm",
    simulate: bool = True,
    progress: Callable[[int, int], None] | bool | None = None,
    on_waypoint: Callable[[int, SolveResult], None] | None = None,
    transition: str = "direct",
    transition_threshold: float = _transition.PATH_THRESHOLD,
    *,
    feasible: bool = False,
    rest_length_bounds=None,
    min_stiffness: float | None = None,
    min_load_margin: float | None = None,
    joint_ranges=None,
    obstacles=None,
    clearance: float | None = None,
    base_wall: bool = False,
    mujoco: bool | dict = False,
    plan: bool = False,
) -> PathResult:
    """Solve a sequence of targets, each from the previous waypoint's configuration.

    Waypoint k is solved by :func:`solve` with ``q0`` the configuration of the last waypoint
    before it that succeeded (the given q0 for the first, and until one succeeds), so the arm
    moves the least from where it is; each is confirmed by the simulator released from that q0.

    Parameters
    ----------
    arm : Manipulator
    targets : array_like, shape (N, 2)
    force : array_like, shape (2,) or (N, 2)
        One force for the whole path or one per waypoint.
    q0 : array_like, shape (n,), optional
        Configuration before the first waypoint; default the straight pose.
    objective : str
    simulate : bool
    progress : callable, True or None
        ``progress(i, n)`` is called after waypoint i (0-based) of n; True shows a tqdm bar
        (on stderr).
    on_waypoint : callable, optional
        ``on_waypoint(k, sol)`` is called with waypoint k's :class:`SolveResult` right after it
        is solved, before the next one (and before ``progress``), e.g. to write a CSV row by
        row. An exception it raises (or a KeyboardInterrupt while it runs) propagates
        unchanged and stops the path.
    transition : {"direct", "quasistatic"}
        ``"quasistatic"``: where a waypoint's configuration differs from the previous one
        (the configuration it is solved from) by more than ``transition_threshold`` in the
        largest joint, it is reached by a quasi-static transition (:func:`solve` with
        ``transition="quasistatic"``, from the previous configuration, under the waypoint's
        load) instead of one release; this is also how a branch change is crossed. Default
        ``"direct"``: every waypoint is released from the previous one.
    transition_threshold : float
        Largest-joint difference (rad) above which a transition is inserted (default
        :data:`transition.PATH_THRESHOLD` = 0.1 rad).
    feasible, rest_length_bounds, min_stiffness, min_load_margin, joint_ranges, obstacles, \
    clearance, base_wall
        As in :func:`solve`, for every waypoint (with ``feasible`` each waypoint is the
        feasible optimum from the previous one; with obstacles each waypoint's configuration
        is collision-free; the motion between them is checked with ``plan=True``).
    plan : bool
        With obstacles (n >= 3; n >= 4 over sampled layers, see obstacle_paths): the whole
        path planned first
        (:func:`obstacle_paths.plan_path`: the least-cost sequence of feasible configurations
        whose straight joint-space motions between consecutive waypoints are collision-free and
        keep the constraints, by dynamic programming over the sampled free solution sets), then
        every waypoint's control inputs, checks and simulation from the previous one as usual;
        the ``plan_*`` fields say what the plan guarantees. A waypoint that no collision-free
        motion from the previous one reaches is ``collision``.
    mujoco : bool or dict
        True, or a dict of options (``masses``, ``tolerance``, ``ramp_periods``,
        ``cap_periods`` of :func:`dualtriangle.mujoco.move`): once every waypoint is solved,
        MuJoCo's arm is moved along the path (rest lengths ramped smoothly from waypoint to
        waypoint, through the quasi-static transitions where the path inserted them, failed
        waypoints passed over) and settled at each solved waypoint; one whose settled end-point
        is more than ``tolerance`` (default 1e-6 b) from its ``endpoint``, or that does not
        settle, becomes ``simulation_mismatch`` with the reason (its static solution kept).
        The ``mujoco_*`` fields carry the settled configurations and errors. Needs the
        ``mujoco`` extra. Default False: no MuJoCo (the result is the same as without the
        option).

    Returns
    -------
    PathResult

    Raises
    ------
    DualTriangleError
        ``invalid_parameters`` for bad input, found before any waypoint is solved: as
        :func:`solve` (``|targets| / b`` and ``|F| / (k b)`` in the accepted range or 0),
        ``progress`` or ``on_waypoint`` of the wrong kind, a ``mujoco`` option that is not a
        bool or a dict of valid options, or ``mujoco`` without the MuJoCo package.
    """
    _check_arm(arm)
    _check_objective(objective)
    t = as_finite_array("targets", targets, shape_tail=(2,))
    if t.ndim != 2:
        raise invalid(f"targets must have shape (N, 2), got shape {t.shape}")
    check_magnitude("targets", t, arm.length_scale, "b", allow_zero=True, norm_axis=-1)
    N = t.shape[0]
    F = _check_force(arm, force, (N,))
    q_prev = _check_q0(arm, q0)
    if on_waypoint is not None and not callable(on_waypoint):
        raise invalid(f"on_waypoint must be None or a callable (k, sol), got {on_waypoint!r}")
    # checked here, not by the first solve, so that nothing runs on bad input
    check_bool("simulate", simulate)
    _check_transition(transition)
    transition_threshold = check_positive_finite("transition_threshold", transition_threshold)
    options = {
        "feasible": feasible,
        "rest_length_bounds": rest_length_bounds,
        "min_stiffness": min_stiffness,
        "min_load_margin": min_load_margin,
        "joint_ranges": joint_ranges,
        "obstacles": obstacles,
        "clearance": clearance,
        "base_wall": base_wall,
    }
    cons = _check_constraints(arm, objective, **options)
    check_bool("plan", plan)
    if plan:
        if cons is None or not cons.obstacles:
            raise invalid("plan=True needs obstacles (obstacles= or base_wall=True)")
        if objective not in ("sum-abs", "max-abs", "min-norm"):
            raise invalid(f"plan=True needs an exact objective, got {objective!r}")
    mj_options = _mujoco_options(arm, mujoco)
    _check_progress(progress)  # before the plan and the first waypoint
    planned = None
    if plan:
        from .obstacle_paths import plan_path

        assert cons is not None
        planned = plan_path(arm, t, F, q_prev, objective, cons)
    return _path_through(
        arm, t, F, q_prev, objective, simulate, progress, on_waypoint, transition,
        transition_threshold, options, cons, planned, mj_options,
    )  # fmt: skip


def _mujoco_options(arm: Manipulator, mujoco) -> dict | None:
    """``solve_path``'s ``mujoco=`` option checked: None for False, else the move options."""
    if mujoco is False:
        return None
    from . import mujoco as _mujoco  # optional engine; imported only when asked for

    return _mujoco.path_options(arm, mujoco) or {}


def _path_through(
    arm: Manipulator,
    t: np.ndarray,
    F: np.ndarray,
    q_prev: np.ndarray,
    objective: str,
    simulate: bool,
    progress,
    on_waypoint,
    transition: str,
    transition_threshold: float,
    options: dict,
    cons: _constraints.Constraints | None,
    planned,
    mj_options: dict | None,
) -> PathResult:
    """The waypoint loop of :func:`solve_path` / :func:`solve_plan` on checked inputs.

    ``cons``: the constraints ``options`` make (checked already). ``planned`` (or None): the
    configurations chosen before the loop, with per-waypoint ``q`` (N, n), ``status`` and
    ``messages`` and the plan's ``cost``, ``min_distance``, ``missed`` and ``resolution``
    (:class:`obstacle_paths.ObstaclePath` and :class:`_PlannedWaypoints` have them); each goes
    through the later stages (control law, checks, simulation) from the previous solved
    configuration.
    """
    N, n = t.shape[0], arm.n
    feasible = bool(options.get("feasible", False))
    quasi = transition == "quasistatic"
    cb, bar = _progress_callback(progress, N)
    rows = []
    starts = np.empty((N, n))
    plan_prev = q_prev  # where the plan's motion into the next waypoint starts
    try:
        for k in range(N):
            starts[k] = q_prev
            if planned is None:
                sol = solve(arm, t[k], F[k], q_prev, objective, simulate, **options)
            else:
                # the planned configuration through the later stages
                status_k = _PLAN_STATUS.get(planned.status[k], planned.status[k])
                message_k = planned.messages[k]
                if status_k == OK and not np.array_equal(q_prev, plan_prev):
                    # an earlier planned waypoint failed in the pipeline: this motion starts
                    # from the last solved configuration, not where the plan checked it from
                    assert cons is not None  # a plan is made among obstacles
                    blocked = _motion_blocker(arm, q_prev, planned.q[k], F[k], cons)
                    if blocked:
                        status_k, message_k = (
                            "collision",
                            "the plan's motion into this waypoint started from a waypoint that "
                            f"failed; from the last solved configuration, {blocked}",
                        )
                if planned.status[k] == OK:
                    plan_prev = planned.q[k]
                given = {
                    "q_given": planned.q[k],
                    "given_status": status_k,
                    "given_message": message_k,
                    "hints": False,
                }
                sol = _solve(
                    arm, t[k], F[k], q_prev, objective, simulate, "direct", **options, **given
                )
            if quasi and sol.status not in _BEFORE_TRANSITION:
                # a jump larger than the threshold: moved there quasi-statically instead
                jump = float(np.max(np.abs(np.asarray(sol.q, dtype=float) - q_prev)))
                if jump > transition_threshold:
                    if planned is None:
                        sol = solve(
                            arm, t[k], F[k], q_prev, objective, simulate, "quasistatic", **options
                        )
                    else:
                        sol = _solve(
                            arm,
                            t[k],
                            F[k],
                            q_prev,
                            objective,
                            simulate,
                            "quasistatic",
                            **options,
                            **given,
                        )
            rows.append(sol)
            if sol.success:
                q_prev = np.asarray(sol.q, dtype=float)
            if on_waypoint is not None:
                on_waypoint(k, sol)
            if cb is not None:
                cb(k, N)
    finally:
        if bar is not None:
            bar.close()

    def stack(name, shape):
        return np.array([getattr(r, name) for r in rows], dtype=float).reshape(shape)

    sim_q = np.array(
        [r.simulated.q if r.simulated is not None else np.full(n, np.nan) for r in rows]
    )
    err = np.array(
        [r.simulated.endpoint_error if r.simulated is not None else np.nan for r in rows]
    )
    status = status_array([r.status for r in rows])
    success = status == OK
    failures: dict[str, int] = {}
    for s in status[~success]:
        failures[str(s)] = failures.get(str(s), 0) + 1
    ok_err = err[success & np.isfinite(err)]
    first = np.flatnonzero(~success)
    terr = np.array([r.target_error for r in rows], dtype=float).reshape(N)
    ok_te = terr[success & np.isfinite(terr)]
    summary = ""
    if first.size:
        i = int(first[0])
        summary = f"waypoint {i} {t[i].tolist()!r}: {status[i]}: {rows[i].message}"
    trans: dict = {}
    if quasi:
        steps = np.array([r.transition_steps for r in rows], dtype=np.int64).reshape(N)
        ran = np.array([r.transition == "quasistatic" for r in rows], dtype=bool).reshape(N)
        trans = {
            "transition": "quasistatic",
            "transition_steps": steps,
            "n_transitions": int(ran.sum()),
        }
        for name in ("fraction", "max_deviation", "min_rest_length", "min_eigenvalue"):
            trans["transition_" + name] = np.array(
                [getattr(r, "transition_" + name) for r in rows], dtype=float
            ).reshape(N)
    if planned is not None:
        trans.update(
            planned=True,
            plan_cost=float(planned.cost),
            plan_min_distance=float(planned.min_distance),
            plan_missed_penetration=float(planned.missed),
            plan_resolution=planned.resolution,
        )
    if feasible:
        act = np.empty(N, dtype=object)
        act[:] = [tuple(r.active_constraints) for r in rows]
        trans.update(
            feasible=True,
            active_constraints=act,
            feasibility_cost=np.array([r.feasibility_cost for r in rows], dtype=float),
        )
    result = PathResult(
        targets=t,
        q0=starts,
        q=stack("q", (N, n)),
        tau=stack("tau", (N, n)),
        delta=stack("delta", (N, n)),
        rest_lengths=stack("rest_lengths", (N, n, 2)),
        endpoint=stack("endpoint", (N, 2)),
        target_error=terr,
        stable=np.array([r.stable for r in rows], dtype=bool),
        hessian_eigenvalues=stack("hessian_eigenvalues", (N, n)),
        load_margin=np.array([r.load_margin for r in rows], dtype=float).reshape(N),
        simulated_q=sim_q.reshape(N, n),
        endpoint_error=err.reshape(N),
        status=status,
        success=success,
        message=np.array([r.message for r in rows], dtype=object).reshape(N),
        objective=objective,
        n_solved=int(success.sum()),
        n_failed=int((~success).sum()),
        failures=failures,
        max_endpoint_error=float(ok_err.max()) if ok_err.size else np.nan,
        max_target_error=float(ok_te.max()) if ok_te.size else np.nan,
        summary=summary,
        **trans,
    )
    if mj_options is None:
        return result
    from dataclasses import replace

    from . import mujoco as _mujoco

    # MuJoCo along the solved path: a waypoint whose dynamic settle misses becomes
    # simulation_mismatch (with the reason); the counts and the summary follow
    mq = np.full((N, n), np.nan)
    merr = np.full(N, np.nan)
    mtime = np.full(N, np.nan)
    wall = math.nan
    if success.any():
        mv = _mujoco.move(result, arm, force=F, skip_failed=True, record=False, **mj_options)
        mq, merr, mtime, wall = mv.q, mv.endpoint_error, mv.settle_time, mv.wall_time
        status = status.copy()
        msg = result.message.copy()
        reasons = np.full(N, "", dtype=object) if mv.reasons is None else mv.reasons
        for w in np.flatnonzero(success).tolist():
            if reasons[w]:
                status[w] = Status.SIMULATION_MISMATCH
                msg[w] = str(reasons[w])
        success = status == OK
        failures = {}
        for s in status[~success]:
            failures[str(s)] = failures.get(str(s), 0) + 1
        ok_err = err[success & np.isfinite(err)]
        ok_te = terr[success & np.isfinite(terr)]
        first = np.flatnonzero(~success)
        summary = ""
        if first.size:
            i = int(first[0])
            summary = f"waypoint {i} {t[i].tolist()!r}: {status[i]}: {msg[i]}"
        result = replace(
            result,
            status=status,
            success=success,
            message=msg,
            n_solved=int(success.sum()),
            n_failed=int((~success).sum()),
            failures=failures,
            max_endpoint_error=float(ok_err.max()) if ok_err.size else np.nan,
            max_target_error=float(ok_te.max()) if ok_te.size else np.nan,
            summary=summary,
        )
    return replace(
        result,
        mujoco_q=mq,
        mujoco_endpoint_error=merr,
        mujoco_settle_time=mtime,
        mujoco_wall_time=wall,
    )


@dataclass(frozen=True)
class _PlannedWaypoints:
    """A motion plan (:func:`motion_plan.plan_motion`) as :func:`_path_through` reads it: one
    waypoint per planned configuration, or the target alone with the plan's failure."""

    q: np.ndarray
    status: tuple[str, ...]
    messages: tuple[str, ...]
    cost: float
    min_distance: float
    missed: float
    resolution: str


def solve_plan(
    arm: Manipulator,
    target,
    force=(0.0, 0.0),
    q0=None,
    objective: str = "min-norm",
    simulate: bool = True,
    progress: Callable[[int, int], None] | bool | None = None,
    on_waypoint: Callable[[int, SolveResult], None] | None = None,
    *,
    planner: str = "lattice",
    rest_length_bounds=None,
    min_stiffness: float | None = None,
    min_load_margin: float | None = None,
    joint_ranges=None,
    obstacles=None,
    clearance: float | None = None,
    base_wall: bool = False,
    mujoco: bool | dict = False,
) -> PathResult:
    """Plan a collision-free, feasible motion from ``q0`` to a configuration reaching
    ``target`` (no end-point path given), then solve it as a path.

    :func:`motion_plan.plan_motion` chooses the configurations (``planner``: ``"lattice"``,
    a graph search in joint space, or ``"cells"``, the follow-up paper's dynamic programming
    over end-point cells, a baseline); every planned configuration is a waypoint (its
    end-point the target of the row), at most :data:`transition.PATH_THRESHOLD` from the
    previous one, and goes through the control law, the checks and the simulator released
    from the previous one, as :func:`solve_path` with ``plan=True`` does. The last waypoint
    reaches ``target``.

    Parameters
    ----------
    arm : Manipulator
    target : array_like, shape (2,)
        The end-point to reach (b).
    force : array_like, shape (2,)
        End-point load during the whole motion (k b).
    q0 : array_like, shape (n,), optional
        Start configuration (rad); default the straight pose.
    objective : {"min-norm", "sum-abs", "max-abs"}
        The norm of the joint motion the planner minimises (path length: the 2-, 1- or
        max-norm of the steps).
    simulate, progress, on_waypoint, mujoco
        As in :func:`solve_path` (``progress`` counts the solved waypoints after planning).
    planner : {"lattice", "cells"}
    rest_length_bounds, min_stiffness, min_load_margin, joint_ranges, obstacles, clearance, \
    base_wall
        The constraints every configuration of the motion keeps (as in :func:`solve`).

    Returns
    -------
    PathResult
        One row per planned configuration (``planned`` True, ``plan_*`` fields: the plan's
        path length, clearance along the swept motion and missed penetration); when no motion
        is found, one row for ``target`` with the plan's status (``unreachable``,
        ``collision``, ``infeasible``) and its reason.

    Raises
    ------
    DualTriangleError
        ``invalid_parameters`` for bad input, as :func:`solve_path`, or an unknown planner.
    """
    from .motion_plan import plan_motion

    _check_arm(arm)
    _check_objective(objective)
    if objective not in ("sum-abs", "max-abs", "min-norm"):
        raise invalid(f"a plan needs an exact objective, got {objective!r}")
    target = _check_targets(arm, target)
    if target.shape != (2,):
        raise invalid(f"target must have shape (2,), got shape {target.shape}")
    F = _check_force(arm, force, ())
    q_prev = _check_q0(arm, q0)
    if on_waypoint is not None and not callable(on_waypoint):
        raise invalid(f"on_waypoint must be None or a callable (k, sol), got {on_waypoint!r}")
    check_bool("simulate", simulate)
    _check_progress(progress)
    options = {
        "feasible": True,
        "rest_length_bounds": rest_length_bounds,
        "min_stiffness": min_stiffness,
        "min_load_margin": min_load_margin,
        "joint_ranges": joint_ranges,
        "obstacles": obstacles,
        "clearance": clearance,
        "base_wall": base_wall,
    }
    cons = _check_constraints(arm, objective, **options)
    assert cons is not None  # feasible=True: always built
    mj_options = _mujoco_options(arm, mujoco)
    plan = plan_motion(arm, target, F, q_prev, objective, cons, planner=planner)
    if plan.success:
        N = len(plan.q)
        t = np.array(plan.targets, dtype=float)
        t[-1] = target  # the end-point asked for (the plan's reaches it to 1e-12 b)
        waypoints = _PlannedWaypoints(
            np.asarray(plan.q, dtype=float), ("ok",) * N, ("",) * N,
            float(plan.cost), float(plan.min_distance), float(plan.missed), plan.resolution,
        )  # fmt: skip
    else:
        t = target[None]
        waypoints = _PlannedWaypoints(
            np.full((1, arm.n), np.nan), (plan.status,), (plan.message,),
            math.nan, math.nan, float(plan.missed), plan.resolution,
        )  # fmt: skip
    return _path_through(
        arm, t, np.broadcast_to(F, t.shape).copy(), q_prev, objective, simulate, progress,
        on_waypoint, "direct", _transition.PATH_THRESHOLD, options, cons, waypoints, mj_options,
    )  # fmt: skip


# a planned path's waypoint statuses that are not pipeline codes: no collision-free motion
# from the previous waypoint reaches it; q0 violates the constraints
_PLAN_STATUS = {"motion_blocked": "collision", "start_infeasible": "infeasible"}

# statuses of a direct solve that a transition cannot change: they come before it in the
# order of the checks (a simulation_mismatch or ok is retried with a transition)
_BEFORE_TRANSITION = frozenset(
    {
        "unstable_parameters",
        "joint_limits",
        "unreachable",
        "collision",
        "infeasible",
        "singular_jacobian",
        "singular_control",
        "nonpositive_rest_length",
        "unstable_configuration",
    }
)
