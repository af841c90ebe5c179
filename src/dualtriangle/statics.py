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

The joint limits are stops, one-sided contacts: a joint whose flow reaches
``|q_i| = q_lim_i`` is held there while the potential presses it into the stop and let go
as soon as it pulls it back inside (the flow of the other joints goes on meanwhile). A chain
that comes to rest against a stop reports ``joint_limits`` with q at the stop; one that only
touches a stop on its way settles where the flow ends. This matters for the pipeline: the
redundancy resolution's optima often lie on a limit (1e-12 rad inside it), and a flow
towards such an equilibrium may graze the stop before it settles. A chain released exactly
at an equilibrium (the gradient below the tolerance) stays there, even at a saddle or
maximum, and reports its stability; the flow can also end on an unstable equilibrium when
it is released on its stable manifold (e.g. on a symmetry axis). Stability is reported as
data: it does not make the result a failure.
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
        ``"ok"``; ``"joint_limits"`` when the start is at or beyond a limit or the chain
        comes to rest against a joint stop (q is then at the stop); ``"simulation_mismatch"``
        when the flow did not settle within its time limit (a degenerate equilibrium, where
        the gradient decays only algebraically).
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


def _limit_message(arm, q, joints=None):
    lim = arm.joint_limits
    i = int(np.argmin(lim - np.abs(q))) if joints is None else int(joints[0])
    return (
        f"segment {i + 1} reached its joint limit: q_{i + 1} = {float(q[i])!r} rad, "
        f"|q_{i + 1}| >= q_lim = {float(lim[i])!r} rad"
    )


def _rest_message(arm, q, joints):
    lim = arm.joint_limits
    parts = [
        f"q_{i + 1} = {float(q[i])!r} rad (|q_{i + 1}| = q_lim = {float(lim[i])!r} rad)"
        for i in joints
    ]
    segs = ", ".join(str(int(i) + 1) for i in joints)
    return (
        f"the chain comes to rest against the joint stop of segment{'s' if len(joints) > 1 else ''}"
        f" {segs}: " + "; ".join(parts) + ", the load pressing it into the stop"
    )


def _newton_polish(pot, q, g_abs, lim, *, require_convex, free=None):
    """Safeguarded Newton on grad V = 0 from a settled point (over the free joints).

    Each step must be short (``_NEWTON_MAX_STEP``), keep the free joints inside the limits and
    reduce the gradient; with ``require_convex`` the Hessian must be positive definite at every
    iterate (the polish then converges to the minimum of the basin the flow is in). Iterates
    until the gradient stops decreasing (rounding level), well below ``g_abs``. Joints not in
    ``free`` (resting against a stop) are held.

    Returns (q, iterations, converged).
    """
    n = q.shape[0]
    free = np.ones(n, dtype=bool) if free is None else free
    g = pot.grad(q)[free]
    gn = float(np.linalg.norm(g))
    it = 0
    while it < _MAX_NEWTON and free.any():
        H = pot.hess(q)[np.ix_(free, free)]
        if require_convex and np.linalg.eigvalsh(H)[0] <= 0.0:
            break
        try:
            dq = -np.linalg.solve(H, g)
        except np.linalg.LinAlgError:
            break
        if not np.all(np.isfinite(dq)) or np.linalg.norm(dq) > _NEWTON_MAX_STEP:
            break
        q_new = q.copy()
        q_new[free] += dq
        if np.any(np.abs(q_new[free]) >= lim[free]):
            break
        g_new = pot.grad(q_new)[free]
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

    Notes
    -----
    The joint limits are stops, one-sided contacts: a joint whose flow reaches
    ``|q_i| = q_lim_i`` is held there while the potential pushes it outwards and released as
    soon as it pulls it back inside (so a chain whose equilibrium lies just inside a limit,
    as the redundancy resolution's limit points do, touches the stop and settles on it). A
    chain that comes to rest against a stop (the projected gradient below the tolerance,
    the stop still pressed) is ``joint_limits``, with q at the stop.
    """
    r, F, q = _validate(arm, rest_lengths, force, q_start)
    gtol = check_positive_finite("gtol", gtol)
    s0 = arm.segments[0]
    unit = 0.5 * (s0.k1 + s0.k2) * s0.b1**2  # k b^2
    g_abs = gtol * unit
    lim = arm.joint_limits
    n = arm.n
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
    # joints resting against a stop (held at side * q_lim) and the side of their stop
    active = np.zeros(n, dtype=bool)
    side = np.zeros(n)
    g_release = [0.1 * g_abs]  # doubled if an event root ever fails to bracket (see below)
    method = _METHOD

    # (the common case, no joint at a stop, takes the plain paths: these run at every step)
    def proj_grad(y):
        if not active.any():
            return pot.grad(y)
        g = pot.grad(y).copy()
        g[active] = 0.0
        return g

    def free_lam_min(y):
        if not active.any():
            return pot.lam_min(y)
        free = ~active
        if not free.any():
            return np.inf
        return float(np.linalg.eigvalsh(pot.hess(y)[np.ix_(free, free)])[0])

    # time in units of the damping over k b^2 (the potential's own scale), so that the flow, its
    # time limit and the integrator tolerances do not depend on the units of k and b
    inv_unit = 1.0 / unit

    def rhs(_t, y):
        return -inv_unit * proj_grad(y)

    def jac(_t, y):
        J = -inv_unit * pot.hess(y)
        if active.any():
            J[active, :] = 0.0
            J[:, active] = 0.0
        return J

    def ev_limit(_t, y):
        free = ~active
        return float(np.min(lim[free] - np.abs(y[free]))) if free.any() else 1.0

    ev_limit.terminal, ev_limit.direction = True, -1

    def ev_release(_t, y):
        # side * dV/dq_i < 0: the potential presses joint i into its stop; > 0: pulls it back.
        # Released above a pull of g_release (a fraction of the tolerance, not 0: a pull at
        # rounding level, as at an equilibrium right at the stop, would make the event root
        # ill-posed; such a chain is finished by the full Newton polish in finish()).
        if not active.any():
            return -1.0
        return float(np.max(side[active] * pot.grad(y)[active])) - g_release[0]

    ev_release.terminal, ev_release.direction = True, 1

    def ev_settle(_t, y):
        # negative only when the gradient is small AND the Hessian is positive definite
        return max(float(np.linalg.norm(proj_grad(y))) - g_settle, -free_lam_min(y))

    ev_settle.terminal, ev_settle.direction = True, -1

    def ev_converged(_t, y):
        # the flow itself reaches the tolerance (e.g. along the stable manifold of a saddle, or
        # at a nearly degenerate minimum); half of it, since event roots are interpolated
        return float(np.linalg.norm(proj_grad(y))) - 0.5 * g_abs

    ev_converged.terminal, ev_converged.direction = True, -1

    def release_pulled(y) -> bool:
        """Free the held joints the potential pulls back inside; True if any was freed."""
        pulled = active & (side * pot.grad(y) > g_release[0])
        active[pulled] = False
        return bool(pulled.any())

    def finish(y, it):
        """Converged to the tolerance: an equilibrium, or at rest against a stop."""
        if active.any():
            g = pot.grad(y)
            if np.all(side[active] * g[active] >= -g_abs):
                # held with a force below the tolerance: an equilibrium at the stop, or just
                # inside it (a limit point of the redundancy resolution, 1e-12 rad inside);
                # Newton over every joint finds it if it lies inside the limits
                q_p, it2, ok = _newton_polish(pot, y, g_abs, lim, require_convex=False)
                if ok and np.all(np.abs(q_p) < lim):
                    active[:] = False
                    return _result(arm, pot, q_p, it + it2)
            joints = np.flatnonzero(active)
            return _result(arm, pot, y, it, "joint_limits", _rest_message(arm, y, joints))
        return _result(arm, pot, y, it)

    settling = True  # phase 1: flow until settled, then Newton; phase 2: flow to the tolerance
    for _round in range(_MAX_ROUNDS + 4 * n):
        gn = float(np.linalg.norm(proj_grad(q)))
        if settling and gn <= 2.0 * g_settle and free_lam_min(q) > 0.0:  # 2: interpolated roots
            q_p, it, ok = _newton_polish(pot, q, g_abs, lim, require_convex=True, free=~active)
            nit += it
            if ok:
                q = q_p
                if not release_pulled(q):
                    return finish(q, nit)
                continue  # a held joint is pulled off its stop: flow on from here
            # the polish could not finish (e.g. a nearly singular Hessian): let the flow itself
            # go down to the tolerance from where the polish got to
            q = q_p
            settling = False
        if t >= _T_MAX:
            break
        events = (
            (ev_limit, ev_converged)
            + ((ev_release,) if active.any() else ())
            + ((ev_settle,) if settling else ())
        )
        try:
            sol = solve_ivp(
                rhs,
                (t, _T_MAX),
                q,
                method=method,
                jac=jac,
                rtol=_RTOL,
                atol=_ATOL,
                events=events,
            )
        except ValueError as exc:
            if "different signs" not in str(exc):
                raise
            # an event function at rounding level of its threshold at a step boundary (the
            # dense output and the step disagree in the last bit, and the root search finds no
            # bracket): redo this leg with the release threshold moved off that level and the
            # other stiff integrator
            g_release[0] *= 2.0
            method = "BDF"
            continue
        method = _METHOD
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
        if sol.status != 1:
            q = sol.y[:, -1].copy()
            continue
        # the earliest event ends this leg of the flow
        k = min((float(te[0]), k) for k, te in enumerate(sol.t_events) if te.size)[1]
        hit = events[k]
        q = sol.y_events[k][0].copy()
        if hit is ev_limit:
            # a free joint reached its stop: hold it there exactly
            free = ~active
            i = int(np.flatnonzero(free)[np.argmin(lim[free] - np.abs(q[free]))])
            side[i] = 1.0 if q[i] > 0 else -1.0
            q[i] = side[i] * lim[i]
            active[i] = True
            release_pulled(q)  # arrived moving outwards; freed at once if pulled back
            continue
        if hit is ev_release:
            # the pull on a held joint reached g_release: let that joint go (the event root is
            # interpolated, so release it by the event rather than by re-testing the threshold)
            held = np.flatnonzero(active)
            active[held[np.argmax(side[held] * pot.grad(q)[held])]] = False
            release_pulled(q)
            continue
        if hit is ev_converged:
            # converged by the flow itself
            q_p, it, _ok = _newton_polish(pot, q, g_abs, lim, require_convex=False, free=~active)
            nit += it
            if release_pulled(q_p):
                q = q_p
                continue
            return finish(q_p, nit)
        # settled (ev_settle): polish at the top of the loop if the Hessian is definite there
        if free_lam_min(q) <= 0.0:
            settling = False  # the Hessian turned definite only at the event root
    gn = float(np.linalg.norm(proj_grad(q)))
    if gn <= g_abs and not (active & (side * pot.grad(q) > g_release[0])).any():
        return finish(q, nit)
    return _result(
        arm,
        pot,
        q,
        nit,
        "simulation_mismatch",
        f"the chain did not settle: |grad V| = {gn!r} > {g_abs!r} after flow time {t!r}",
    )
