"""Quasi-static transitions: the rest lengths moved the way the arm would follow them (issue 10).

``pipeline.solve(..., transition="direct")`` (the paper's, the default) switches the rest
lengths from q0's to the solution's in one jump and releases the chain from q0.
``transition="quasistatic"`` moves them instead along the straight joint-space segment
``q(s) = q0 + s (q1 - q0)``, ``0 <= s <= 1``, in small steps: at every step the inputs are the
ones that hold ``q(s)`` under the load (eq. 5 with ``M_ext = tau = J(q(s))^T F``), the chain is
released (:func:`statics._simulate`) from where the previous step settled and must settle on
``q(s)``, its end-point within ``pipeline.SIMULATION_TOLERANCE`` (1e-8 b) of ``p(q(s))``.
docs/conventions.md, "Quasi-static transitions", gives the step rule and why this path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import _stages, kinematics, messages, statics
from . import constraints as _constraints
from .errors import OK, Status, check_int, check_positive_finite, invalid
from .manipulator import Manipulator

__all__ = [
    "MAX_JOINT_STEP",
    "MAX_STEPS",
    "PATH_THRESHOLD",
    "SUBSAMPLES",
    "TRANSITIONS",
    "Transition",
    "quasistatic",
]

#: The transition modes of ``solve`` / ``solve_path`` (``transition=``).
TRANSITIONS = ("direct", "quasistatic")

#: Step cap: a transition that needs more accepted steps, or a step shorter than
#: ``1 / MAX_STEPS`` of the way, is ``transition_infeasible``.
MAX_STEPS = 1000

#: Largest motion of any joint in one step (rad); steps start at this size and never exceed it.
MAX_JOINT_STEP = 0.05

#: Points per step (its end included) at which the commanded configuration is checked to be
#: realisable (control inputs exist, rest lengths positive, loaded chain stable).
SUBSAMPLES = 8

#: ``solve_path(..., transition="quasistatic")`` inserts a transition between consecutive
#: waypoints whose configurations differ by more than this in the largest joint (rad).
PATH_THRESHOLD = 0.1

# after an accepted step the next one may be this much longer (up to MAX_JOINT_STEP)
_GROW = 1.5
# a failed release halves the step
_SHRINK = 0.5


@dataclass(frozen=True)
class Transition:
    """One quasi-static transition from ``q0`` to ``q1`` under a load (a single request).

    Attributes
    ----------
    success : bool
    status : Status
        ``ok`` or ``transition_infeasible``.
    message : str
        ``""`` when ok, else where (fraction of the way) and why it fails.
    fraction : float
        1.0 when ok; else the fraction ``s`` of the straight segment where the transition
        stops: the first commanded configuration found not realisable (located by bisection to
        1e-9 of the way), or the end of the last step that settled.
    steps : int
        Accepted steps (each one release that settled on its configuration).
    releases : int
        Simulator releases run, the refused (halved) steps included.
    max_deviation : float
        Largest ``max_i |q_sim,i - q_cmd,i|`` over the accepted steps (rad).
    max_endpoint_deviation : float
        Largest ``|p(q_sim) - p(q_cmd)|`` over the accepted steps (units of b).
    min_rest_length : float
        Smallest rest length over the configurations checked (units of b).
    min_eigenvalue : float
        Smallest eigenvalue of the whole-chain Hessian over the configurations checked
        (units of k b^2).
    q : ndarray, shape (n,)
        Where the chain last settled (q1 when ok).
    endpoint : ndarray, shape (2,)
        Its end-point.
    fractions : ndarray, shape (steps,)
        The fraction of the way at the end of every accepted step, ascending (1.0 last when
        ok): step j commands ``q0 + fractions[j] (q1 - q0)``, released from where step j - 1
        settled.
    """

    success: bool
    status: Status
    message: str
    fraction: float
    steps: int
    releases: int
    max_deviation: float
    max_endpoint_deviation: float
    min_rest_length: float
    min_eigenvalue: float
    q: np.ndarray
    endpoint: np.ndarray
    fractions: np.ndarray


def _realisable(arm: Manipulator, tb, q: np.ndarray, F: np.ndarray):
    """``(code, segment, rest (n, 2), eig (n,))`` of :func:`_stages.after_ik` at ``q``."""
    n = arm.n
    tau, delta = np.empty(n), np.empty(n)
    rest, eig = np.empty((n, 2)), np.full(n, np.nan)
    code, seg, _stable, _margin = _stages.after_ik(
        tb.table, tb.singular, q, F[0], F[1], tau, delta, rest, eig
    )
    return code, seg, rest, eig, tau


def _reason(arm: Manipulator, code: int, seg: int, q, rest, eig, tau) -> str:
    """Why the configuration ``q`` cannot be held (the wording of the pipeline's codes)."""
    if code == _stages.CODE_JOINT_LIMITS:
        return f"segment {seg + 1}: " + messages.joint_limit(q[seg], arm.joint_limits[seg])
    if code == _stages.CODE_SINGULAR_CONTROL:
        return f"singular_control: segment {seg + 1}: " + messages.singular_control(q[seg])
    if code == _stages.CODE_NONPOSITIVE_REST:
        return f"nonpositive_rest_length: segment {seg + 1}: " + (
            messages.nonpositive_rest_length(rest[seg], q[seg], tau[seg])
        )
    if code == _stages.CODE_NONFINITE_CONTROL:
        return f"singular_control: the control inputs at q = {q.tolist()!r} are not finite"
    if code == _stages.CODE_NONFINITE_HESSIAN:
        return f"unstable_configuration: the Hessian at q = {q.tolist()!r} is not finite"
    return (
        f"unstable_configuration: the loaded chain at q = {q.tolist()!r} is not stable "
        f"(smallest Hessian eigenvalue {float(eig[0])!r})"
    )


class _Checker:
    """The constraints of a transition at one commanded configuration: the first function of
    :func:`constraints.constraint_values` (its compiled ``constraint_values_one``) that fails
    its inequality, one configuration at a time."""

    def __init__(self, arm: Manipulator, tb, c: _constraints.Constraints, F: np.ndarray):
        self.arm, self.c, self.F = arm, c, F
        self.lay = _constraints.layout(arm, c)
        self.args = (
            tb.table,
            tb.singular,
            np.asarray(tb.limits, dtype=float),
            np.asarray(c.joint_lo, dtype=float),
            np.asarray(c.joint_hi, dtype=float),
            _constraints.params(c, arm),
        )
        self.tb = tb
        self.g = np.empty(self.lay.size)
        self.dm = np.empty(arm.n)

    def violated(self, q: np.ndarray) -> int:
        """Index of the first constraint function (layout order) failing at q, -1 for none."""
        _constraints.constraint_values_one(
            *self.args, q, float(self.F[0]), float(self.F[1]), self.g, self.dm
        )
        ok = np.where(self.lay.strict, self.g > 0.0, self.g >= 0.0)
        return -1 if bool(ok.all()) else int(np.argmin(ok))

    def reason(self, q: np.ndarray, k: int) -> str:
        """``"violates <name> (<value> <relation> <bound>)"`` for function k failing at q."""
        self.violated(q)  # g at q
        n, c, g = self.arm.n, self.c, float(self.g[k])
        name = self.lay.names[k]
        strict = bool(self.lay.strict[k])
        if k < n:  # joint_limit:i (realisable already catches it: kept for completeness)
            i = k
            what = f"|q_{i + 1}| = {abs(float(q[i]))!r} >= {float(self.tb.limits[i])!r} rad"
        elif k < 3 * n:  # joint_range:i, lower then upper
            i, upper = divmod(k - n, 2)
            bound = float(c.joint_hi[i] if upper else c.joint_lo[i])
            what = f"q_{i + 1} = {float(q[i])!r} {'>' if upper else '<'} {bound!r} rad"
        elif k < 7 * n:  # rest_length_min / rest_length_max of segment i, spring j
            upper, r = divmod(k - 3 * n, 2 * n)
            L = float(_realisable(self.arm, self.tb, q, self.F)[2][r // 2, r % 2])
            if upper:
                what = f"L = {L!r} > {c.rest_length_max!r}"
            else:
                what = f"L = {L!r} {'<=' if strict else '<'} {c.rest_length_min!r}"
        elif k == 7 * n:  # min_stiffness
            h = c.min_stiffness
            what = (
                f"smallest Hessian eigenvalue {g + h!r} {'<=' if strict else '<'} {h!r}"
                if math.isfinite(g)
                else "the Hessian is not evaluated"
            )
        else:  # load_margin: the functions at min_load_margin times the load
            m = _stages.load_margin_bounded(
                self.tb.table,
                self.tb.singular,
                q,
                float(self.F[0]),
                float(self.F[1]),
                c.rest_length_min,
                c.rest_length_max,
            )
            what = f"load margin {float(m)!r} < {c.min_load_margin!r}"
        if not math.isfinite(g) and k != 7 * n:
            what = "not evaluated: the control law has no finite inputs there"
        return f"{name} ({what})"


def quasistatic(
    arm: Manipulator,
    q0,
    q1,
    force=(0.0, 0.0),
    *,
    max_steps: int = MAX_STEPS,
    max_joint_step: float = MAX_JOINT_STEP,
    constraints: _constraints.Constraints | None = None,
) -> Transition:
    """Move the arm from rest at ``q0`` to ``q1`` under ``force``, quasi-statically.

    Parameters
    ----------
    arm : Manipulator
    q0, q1 : array_like, shape (n,)
        Start and end configurations (rad), finite.
    force : array_like, shape (2,)
        End-point force (units of k b), held constant during the transition.
    max_steps : int
        Step cap (default :data:`MAX_STEPS` = 1000).
    max_joint_step : float
        Largest motion of any joint in one step (rad; default :data:`MAX_JOINT_STEP`).
    constraints : constraints.Constraints, optional
        Every commanded configuration checked on the way (q0 itself, the :data:`SUBSAMPLES`
        points of every step, q1 itself at the end) must also satisfy these
        (:func:`constraints.constraint_values` with :func:`constraints.feasible_mask`'s
        inequalities: rest-length bounds, min_stiffness, min_load_margin, joint ranges,
        obstacles and self-collision with the arm's outline).
        None (the default): realisable is enough, the transition of before, bit for bit.

    Returns
    -------
    Transition
        ``ok`` when every step settled on its configuration; ``transition_infeasible`` (with
        the fraction of the way and the reason) when q0 cannot be held stably under the load
        or violates a constraint (fraction 0), a configuration on the way is not realisable
        or violates a constraint (the first such configuration, located by bisection to 1e-9
        of the way; the reason names the constraint, ``"... violates rest_length_max:2:1
        (L = 1.93 > 1.9)"``), a step does not settle even at the smallest step
        ``1 / max_steps``, or the cap is reached.

    Notes
    -----
    The inputs are validated here only for shape and finiteness; ``solve`` validates the
    arm, q0 and the force before it calls this.
    """
    n = arm.n
    q0 = np.asarray(q0, dtype=float).reshape(-1)
    q1 = np.asarray(q1, dtype=float).reshape(-1)
    F = np.asarray(force, dtype=float).reshape(-1)
    if q0.shape != (n,) or q1.shape != (n,) or F.shape != (2,):
        raise invalid(
            f"q0, q1 must have shape ({n},) and force shape (2,), got {q0.shape}, {q1.shape}, "
            f"{F.shape}"
        )
    if not (np.all(np.isfinite(q0)) and np.all(np.isfinite(q1)) and np.all(np.isfinite(F))):
        raise invalid(f"q0, q1 and force must be finite, got {q0!r}, {q1!r}, {F!r}")
    max_steps = check_int("max_steps", max_steps, 1)
    max_joint_step = check_positive_finite("max_joint_step", max_joint_step)
    # pipeline.SIMULATION_TOLERANCE (not imported: pipeline imports this module)
    tol = 1e-8 * arm.length_scale
    tb = _stages.tables(arm)
    dq = q1 - q0
    span = float(np.max(np.abs(dq))) if n else 0.0
    h_max = 1.0 if span <= max_joint_step else max_joint_step / span
    h_min = 1.0 / max_steps

    done: list[float] = []
    state = {"rest": math.inf, "eig": math.inf, "dev": 0.0, "pdev": 0.0}

    def note(rest, eig):
        state["rest"] = min(state["rest"], float(np.min(rest)))
        if np.all(np.isfinite(eig)):
            state["eig"] = min(state["eig"], float(eig[0]))

    def fail(s, why, q, steps, releases):
        return Transition(
            success=False,
            status=Status.TRANSITION_INFEASIBLE,
            message=messages.transition_infeasible(s, why),
            fraction=float(s),
            steps=steps,
            releases=releases,
            max_deviation=state["dev"],
            max_endpoint_deviation=state["pdev"],
            min_rest_length=state["rest"] if math.isfinite(state["rest"]) else math.nan,
            min_eigenvalue=state["eig"] if math.isfinite(state["eig"]) else math.nan,
            q=np.array(q, dtype=float),
            endpoint=kinematics.endpoint(arm, q),
            fractions=np.array(done),
        )

    chk = None if constraints is None else _Checker(arm, tb, constraints, F)

    def violated(q) -> int:
        """The first constraint function failing at q (-1: none, or no constraints)."""
        return -1 if chk is None else chk.violated(q)

    def at(sj: float) -> np.ndarray:
        # the constraints are judged at q1 itself at the end: q0 + 1.0 (q1 - q0) may differ
        # from q1 by rounding, and a feasible optimum has constraints active to the last bit
        return q1 if sj == 1.0 else q0 + sj * dq

    # the start: at rest at q0, held by q0's inputs under the load
    code, seg, rest, eig, tau = _realisable(arm, tb, q0, F)
    if code != _stages.CODE_OK:
        if np.all(np.isfinite(rest)):
            note(rest, eig)
        return fail(
            0.0, "q0 cannot be held: " + _reason(arm, code, seg, q0, rest, eig, tau), q0, 0, 0
        )
    note(rest, eig)
    k = violated(q0)
    if chk is not None and k >= 0:
        return fail(0.0, "q0 held under the load violates " + chk.reason(q0, k), q0, 0, 0)
    q_now = q0.copy()
    s, h, steps, releases = 0.0, h_max, 0, 0
    while s < 1.0:
        h = min(h, h_max, 1.0 - s)
        s_next = 1.0 if s + h >= 1.0 - 1e-12 else s + h
        # every commanded configuration of the step realisable (SUBSAMPLES points, end included)
        bad = None
        checked = []
        for j in range(1, SUBSAMPLES + 1):
            sj = s + (s_next - s) * j / SUBSAMPLES
            code, seg, rest, eig, tau = _realisable(arm, tb, q0 + sj * dq, F)
            # the step's end exactly (s + (1 - s) may round below 1 at the last step)
            if code != _stages.CODE_OK or violated(at(s_next if j == SUBSAMPLES else sj)) >= 0:
                bad = sj
                break
            checked.append((rest, eig))
            r_end = rest
        if bad is not None:
            # locate the first configuration that cannot be held or violates a constraint
            # (bisection on s)
            lo = s + (s_next - s) * (len(checked)) / SUBSAMPLES
            hi = bad
            while hi - lo > 1e-9:
                mid = 0.5 * (lo + hi)
                if (
                    _realisable(arm, tb, q0 + mid * dq, F)[0] == _stages.CODE_OK
                    and violated(at(mid)) < 0
                ):
                    lo = mid
                else:
                    hi = mid
            for rest_j, eig_j in checked:
                note(rest_j, eig_j)
            qb = q0 + hi * dq
            code, seg, rest, eig, tau = _realisable(arm, tb, qb, F)
            if code != _stages.CODE_OK or chk is None:
                why = "the configuration on the way cannot be held: " + _reason(
                    arm, code, seg, qb, rest, eig, tau
                )
            else:
                qb = at(hi)
                why = "the commanded configuration there violates " + chk.reason(
                    qb, max(violated(qb), 0)
                )
            return fail(hi, why, q_now, steps, releases)
        q_cmd = q0 + s_next * dq
        if s_next == 1.0:
            q_cmd = q1.copy()
            r_end = _realisable(arm, tb, q_cmd, F)[2]
        releases += 1
        try:
            sim = statics._simulate(arm, r_end, F, q_now)
            ok = bool(sim.success)
            dev_p = float(np.hypot(*(sim.endpoint - kinematics.endpoint(arm, q_cmd))))
        except np.linalg.LinAlgError:
            ok, dev_p = False, math.inf
        if ok and dev_p <= tol:
            for rest_j, eig_j in checked:
                note(rest_j, eig_j)
            state["dev"] = max(state["dev"], float(np.max(np.abs(sim.q - q_cmd))))
            state["pdev"] = max(state["pdev"], dev_p)
            q_now = np.array(sim.q, dtype=float)
            s = s_next
            done.append(s)
            steps += 1
            if steps >= max_steps and s < 1.0:
                return fail(
                    s, f"the step cap ({max_steps} steps) is reached", q_now, steps, releases
                )
            h *= _GROW
            continue
        if h <= h_min * (1 + 1e-12):
            why = (
                f"released from q = {q_now.tolist()!r} with the inputs of q = "
                f"{q_cmd.tolist()!r} the chain "
                + (f"settles {dev_p!r} b from it" if math.isfinite(dev_p) else "does not settle")
                + f" even at the smallest step (1/{max_steps} of the way)"
            )
            return fail(s, why, q_now, steps, releases)
        h = max(h * _SHRINK, h_min)
    return Transition(
        success=True,
        status=OK,
        message="",
        fraction=1.0,
        steps=steps,
        releases=releases,
        max_deviation=state["dev"],
        max_endpoint_deviation=state["pdev"],
        min_rest_length=state["rest"],
        min_eigenvalue=state["eig"],
        q=q_now,
        endpoint=kinematics.endpoint(arm, q_now),
        fractions=np.array(done),
    )
