"""Forward statics: the equilibrium a loaded chain actually settles into (issue 4, simulator).

Given the 2n spring rest lengths, an end-point force and the configuration the chain is
released from, :func:`simulate` returns the equilibrium reached by a slow, heavily damped
release: the end of the overdamped gradient flow

    dq/dt = -grad V(q),    V(q) = sum_i E_i(q_i) - F . p(q)

(time in units of the damping over ``k b^2``). The flow only ever goes downhill along the
steepest-descent path, so it stays in the basin of attraction of the start point: unlike a
global or line-search minimiser, it cannot jump over an energy barrier into another
equilibrium. It is integrated with a stiff method with the analytic Jacobian
``-H`` (:func:`scipy.integrate.solve_ivp` with LSODA, which integrates by BDF once the flow
is stiff) until the chain has settled (the gradient is small and the Hessian positive
definite), then polished with safeguarded Newton steps (short, each must reduce the
gradient, the Hessian positive definite at every iterate) to rounding level.

The joint limits are hard stops: if the flow reaches ``|q_i| = q_lim_i`` the simulation
stops there and reports ``joint_limits``. A chain released exactly at an equilibrium (the
gradient below the tolerance) stays there, even at a saddle or maximum, and reports its
stability; the flow can also end on an unstable equilibrium when it is released on its
stable manifold (e.g. on a symmetry axis). Stability is reported as data: it does not make
the result a failure.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from . import kinematics
from .errors import OK, as_finite_array, check_positive_finite, invalid
from .manipulator import Manipulator

__all__ = ["SimulationResult", "simulate"]

#: Gradient (in units of k b^2) below which a chain with a positive definite Hessian counts as
#: settled and is handed to the Newton polish.
_SETTLE_GRADIENT = 1e-6
#: Largest Newton step of the polish (rad): the polish only refines, it never moves far.
_NEWTON_MAX_STEP = 1e-2
_MAX_NEWTON = 40
#: Flow time limit (units of damping / (k b^2)); far beyond any settling time of a chain
#: whose smallest Hessian eigenvalue exceeds ~1e-5 k b^2.
_T_MAX = 1e8
_MAX_ROUNDS = 8
#: Stiff integrator and its tolerances (rad): accurate enough to follow the descent path.
_METHOD = "LSODA"  # switches to BDF (with the Jacobian -H) when the flow is stiff
_RTOL = 1e-6
_ATOL = 1e-9


@dataclass(frozen=True)
class SimulationResult:
    """The equilibrium a chain settles into.

    Attributes
    ----------
    q : ndarray, shape (n,)
        Final configuration (rad): the equilibrium, or where the flow stopped on failure.
    endpoint : ndarray, shape (2,)
        ``p(q)``.
    stable : bool
        The Hessian of the total potential at q is positive definite.
    hessian_eigenvalues : ndarray, shape (n,)
        Its eigenvalues, ascending (units of k b^2).
    gradient_norm : float
        ``|grad V(q)|`` (units of k b^2).
    nit : int
        Integrator steps of the flow plus Newton iterations of the polish.
    success : bool
        True when an equilibrium was reached (stable or not).
    status : str
        ``"ok"``; ``"joint_limits"`` when the start is at or beyond a limit or the flow
        reaches one; ``"simulation_mismatch"`` when the flow did not settle within its time
        limit (a degenerate equilibrium, where the gradient decays only algebraically).
    message : str
        Explanation, empty on success.
    """

    q: np.ndarray
    endpoint: np.ndarray
    stable: bool
    hessian_eigenvalues: np.ndarray
    gradient_norm: float
    nit: int
    success: bool
    status: str
    message: str


class _Potential:
    """Gradient and Hessian of V at one configuration, vectorised over the segments.

    The same formulas as :func:`segment.torque` / :func:`segment.stiffness` (eq. 1 and its
    derivative) and :func:`loads.potential_gradient` / :func:`loads.potential_hessian`,
    written once over arrays of per-segment parameters so that one evaluation costs a few
    dozen array operations instead of a loop over segments (the integrator evaluates it
    hundreds of times). Results are cached per configuration (the integrator and the events
    revisit points).
    """

    def __init__(self, arm, rest, F):
        segs = arm.segments
        self.arm = arm
        self.F = F
        self.r1, self.r2 = rest[:, 0].copy(), rest[:, 1].copy()
        self.k1 = np.array([s.k1 for s in segs])
        self.k2 = np.array([s.k2 for s in segs])
        c1 = np.array([s.c1 for s in segs])
        c2 = np.array([s.c2 for s in segs])
        self.c = c1  # used where c1 == c2
        self.cc = c1 * c2
        self.csq = c1 * c1 + c2 * c2
        self.equal = c1 == c2
        self.beta = np.array([s.beta12 for s in segs])
        self.l = arm.link_lengths
        n = arm.n
        self.idx = np.maximum.outer(np.arange(n), np.arange(n))
        self.diag = (np.arange(n), np.arange(n))
        self.all_equal = bool(np.all(self.equal))
        self.any_equal = bool(np.any(self.equal))
        self._cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}

    def _eval(self, q):
        key = q.tobytes()
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        th1 = self.beta + q
        th2 = self.beta - q
        cc, k1, k2, r1, r2 = self.cc, self.k1, self.k2, self.r1, self.r2
        s1, s2 = np.sin(th1), np.sin(th2)
        co1, co2 = np.cos(th1), np.cos(th2)
        if self.all_equal:
            # equal triangles: c^2 sin(theta)/L = c sin(theta/2), finite up to the limit
            g1, g2, K = self._equal_terms(th1, th2, co1, co2)
        else:
            L1 = np.sqrt(np.maximum(self.csq + 2.0 * cc * co1, 0.0))
            L2 = np.sqrt(np.maximum(self.csq + 2.0 * cc * co2, 0.0))
            with np.errstate(divide="ignore", invalid="ignore"):
                g1 = cc * s1 / L1
                g2 = cc * s2 / L2
                t1 = r1 * cc * s1 * s1 / L1**3 - (1.0 - r1 / L1) * co1
                t2 = r2 * cc * s2 * s2 / L2**3 - (1.0 - r2 / L2) * co2
                K = cc * (k1 * t1 + k2 * t2)
            if self.any_equal:
                e1, e2, Ke = self._equal_terms(th1, th2, co1, co2)
                g1 = np.where(self.equal, e1, g1)
                g2 = np.where(self.equal, e2, g2)
                K = np.where(self.equal, Ke, K)
        M = k1 * (cc * s1 - r1 * g1) - k2 * (cc * s2 - r2 * g2)
        phi = np.cumsum(q)
        u = self.l * np.cos(phi)
        v = self.l * np.sin(phi)
        U = np.cumsum(u[::-1])[::-1]  # sum_{j >= i} l_j cos(phi_j)
        V = np.cumsum(v[::-1])[::-1]
        Fx, Fy = self.F
        tau = -Fx * V + Fy * U  # J^T F (eq. 9 generalised)
        g = -M - tau
        W = Fx * U + Fy * V  # -sum_k F_k d2p_k/dq_a dq_b at index max(a, b)
        H = W[self.idx]
        H[self.diag] += K
        if len(self._cache) > 64:
            self._cache.clear()
        self._cache[key] = (g, H)
        return g, H

    def _equal_terms(self, th1, th2, co1, co2):
        c, cc, k1, k2, r1, r2 = self.c, self.cc, self.k1, self.k2, self.r1, self.r2
        h1, h2 = 0.5 * th1, 0.5 * th2
        g1, g2 = c * np.sin(h1), c * np.sin(h2)
        K = -(
            k1 * (cc * co1 - 0.5 * r1 * c * np.cos(h1))
            + k2 * (cc * co2 - 0.5 * r2 * c * np.cos(h2))
        )
        return g1, g2, K

    def grad(self, q):
        return self._eval(q)[0]

    def hess(self, q):
        return self._eval(q)[1]

    def lam_min(self, q):
        return float(np.linalg.eigvalsh(self.hess(q))[0])


def _validate(arm, rest_lengths, force, q_start):
    if not isinstance(arm, Manipulator):
        raise invalid(f"arm must be a Manipulator, got {arm!r}")
    r = as_finite_array("rest_lengths", rest_lengths)
    if r.ndim != 2 or r.shape[1] != 2:
        raise invalid(
            f"rest_lengths must have shape (n, 2) (one pair (L_i1^0, L_i2^0) per segment), "
            f"got shape {r.shape}: {r.tolist()!r}"
        )
    if r.shape[0] != arm.n:
        raise invalid(
            f"rest_lengths gives {r.shape[0]} segments but the manipulator has {arm.n}: "
            f"{r.tolist()!r}"
        )
    if np.any(r <= 0.0):
        raise invalid(f"rest_lengths must all be positive, got {r.tolist()!r}")
    F = as_finite_array("force", force, shape_tail=(2,))
    if F.shape != (2,):
        raise invalid(f"force must be two numbers (Fx, Fy), got shape {F.shape}")
    q = arm.straight_pose() if q_start is None else arm.check_q("q_start", q_start)
    if q.shape != (arm.n,):
        raise invalid(f"q_start must have shape ({arm.n},), got shape {q.shape}")
    return r, F, np.array(q, dtype=float)


def _result(arm, pot, q, nit, status=OK, message=""):
    g = pot.grad(q)
    w = np.linalg.eigvalsh(pot.hess(q))
    return SimulationResult(
        q=q.copy(),
        endpoint=kinematics.endpoint(arm, q),
        stable=bool(w[0] > 0.0),
        hessian_eigenvalues=w,
        gradient_norm=float(np.linalg.norm(g)),
        nit=int(nit),
        success=status == OK,
        status=status,
        message=message,
    )


def _limit_message(arm, q):
    lim = arm.joint_limits
    i = int(np.argmin(lim - np.abs(q)))
    return (
        f"segment {i + 1} reached its joint limit: q_{i + 1} = {float(q[i])!r} rad, "
        f"|q_{i + 1}| >= q_lim = {float(lim[i])!r} rad"
    )


def _newton_polish(pot, q, g_abs, lim, *, require_convex):
    """Safeguarded Newton on grad V = 0 from a settled point.

    Each step must be short (``_NEWTON_MAX_STEP``), stay inside the limits and reduce the
    gradient; with ``require_convex`` the Hessian must be positive definite at every iterate
    (the polish then converges to the minimum of the basin the flow is in). Iterates until the
    gradient stops decreasing (rounding level), well below ``g_abs``.

    Returns (q, iterations, converged).
    """
    g = pot.grad(q)
    gn = float(np.linalg.norm(g))
    it = 0
    while it < _MAX_NEWTON:
        H = pot.hess(q)
        if require_convex and np.linalg.eigvalsh(H)[0] <= 0.0:
            break
        try:
            dq = -np.linalg.solve(H, g)
        except np.linalg.LinAlgError:
            break
        if not np.all(np.isfinite(dq)) or np.linalg.norm(dq) > _NEWTON_MAX_STEP:
            break
        q_new = q + dq
        if np.any(np.abs(q_new) >= lim):
            break
        g_new = pot.grad(q_new)
        gn_new = float(np.linalg.norm(g_new))
        if gn_new >= gn:
            break
        it += 1
        q, g, gn = q_new, g_new, gn_new
        if gn == 0.0:
            break
    return q, it, gn <= g_abs


def simulate(
    arm: Manipulator, rest_lengths, force=(0.0, 0.0), q_start=None, *, gtol: float = 1e-10
):
    """Release the chain from ``q_start`` and return the equilibrium it settles into.

    Parameters
    ----------
    arm : Manipulator
        Its segment count n must match ``rest_lengths``.
    rest_lengths : array_like, shape (n, 2)
        ``(L_i1^0, L_i2^0)`` of every segment; finite and positive.
    force : array_like, shape (2,)
        End-point force ``(Fx, Fy)``.
    q_start : array_like, shape (n,), optional
        Release configuration (rad); default the straight pose.
    gtol : float
        Convergence tolerance on ``|grad V|`` in units of ``k b^2`` of the first segment
        (``k = (k1 + k2) / 2``, ``b = b1``). The Newton polish goes on to rounding level.

    Returns
    -------
    SimulationResult

    Raises
    ------
    DualTriangleError
        ``invalid_parameters`` for a bad shape, non-finite values or non-positive rest
        lengths.
    """
    r, F, q = _validate(arm, rest_lengths, force, q_start)
    gtol = check_positive_finite("gtol", gtol)
    s0 = arm.segments[0]
    unit = 0.5 * (s0.k1 + s0.k2) * s0.b1**2  # k b^2
    g_abs = gtol * unit
    lim = arm.joint_limits
    pot = _Potential(arm, r, F)

    if not np.all(np.abs(q) < lim):
        return _result(
            arm,
            pot,
            q,
            0,
            "joint_limits",
            "released at or beyond the limits: " + _limit_message(arm, q),
        )

    nit = 0
    # Released exactly at an equilibrium: it stays there (whatever its stability).
    if np.linalg.norm(pot.grad(q)) <= g_abs:
        return _result(arm, pot, q, nit)

    g_settle = _SETTLE_GRADIENT * unit
    t = 0.0

    def rhs(_t, y):
        return -pot.grad(y)

    def jac(_t, y):
        return -pot.hess(y)

    def ev_limit(_t, y):
        return float(np.min(lim - np.abs(y)))

    ev_limit.terminal, ev_limit.direction = True, -1

    def ev_settle(_t, y):
        # negative only when the gradient is small AND the Hessian is positive definite
        return max(float(np.linalg.norm(pot.grad(y))) - g_settle, -pot.lam_min(y))

    ev_settle.terminal, ev_settle.direction = True, -1

    def ev_converged(_t, y):
        # the flow itself reaches the tolerance (e.g. along the stable manifold of a saddle, or
        # at a nearly degenerate minimum); half of it, since event roots are interpolated
        return float(np.linalg.norm(pot.grad(y))) - 0.5 * g_abs

    ev_converged.terminal, ev_converged.direction = True, -1

    settling = True  # phase 1: flow until settled, then Newton; phase 2: flow to the tolerance
    for _round in range(_MAX_ROUNDS):
        gn = float(np.linalg.norm(pot.grad(q)))
        if settling and gn <= 2.0 * g_settle and pot.lam_min(q) > 0.0:  # 2: roots are interpolated
            q_p, it, ok = _newton_polish(pot, q, g_abs, lim, require_convex=True)
            nit += it
            if ok:
                return _result(arm, pot, q_p, nit)
            # the polish could not finish (e.g. a nearly singular Hessian): let the flow itself
            # go down to the tolerance from where the polish got to
            q = q_p
            settling = False
        if t >= _T_MAX:
            break
        events = (ev_limit, ev_settle, ev_converged) if settling else (ev_limit, ev_converged)
        sol = solve_ivp(
            rhs,
            (t, _T_MAX),
            q,
            method=_METHOD,
            jac=jac,
            rtol=_RTOL,
            atol=_ATOL,
            events=events,
        )
        nit += len(sol.t) - 1
        if sol.status == -1:
            return _result(
                arm,
                pot,
                q,
                nit,
                "simulation_mismatch",
                f"the flow integrator failed: {sol.message}",
            )
        t = float(sol.t[-1])
        if sol.status == 1:
            if sol.t_events[0].size:
                q = sol.y_events[0][0].copy()
                return _result(
                    arm,
                    pot,
                    q,
                    nit,
                    "joint_limits",
                    "the chain ran into a joint limit: " + _limit_message(arm, q),
                )
            if settling and sol.t_events[1].size:
                q = sol.y_events[1][0].copy()
                if pot.lam_min(q) > 0.0:
                    continue  # settled: polish at the top of the loop
                settling = False  # the Hessian turned definite only at the event root
                continue
            q = sol.y_events[-1][0].copy()
            q_p, it, _ok = _newton_polish(pot, q, g_abs, lim, require_convex=False)
            nit += it
            return _result(arm, pot, q_p, nit)
        q = sol.y[:, -1].copy()
    gn = float(np.linalg.norm(pot.grad(q)))
    if gn <= g_abs:
        return _result(arm, pot, q, nit)
    return _result(
        arm,
        pot,
        q,
        nit,
        "simulation_mismatch",
        f"the chain did not settle: |grad V| = {gn!r} > {g_abs!r} after flow time {t!r}",
    )
