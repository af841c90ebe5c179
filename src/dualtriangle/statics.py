"""Forward statics: the equilibrium a loaded chain actually settles into (the check the paper calls
"confirmed by simulation").

Given the 2n spring rest lengths, an end-point force and the configuration the chain is
released from, :func:`simulate` returns the equilibrium reached by a slow, heavily damped
release: the end of the overdamped gradient flow

    dq/dt = -grad V(q),    V(q) = sum_i E_i(q_i) - F . p(q)

(time in units of the damping over ``k b^2``). Everything is computed in the arm's own units
(lengths over b, V over k b^2, the force over k b), so the same q comes out for any consistent
units. The flow only ever goes downhill along the steepest-descent path, so it stays in the
basin of attraction of the start point: unlike a global or line-search minimiser, it cannot
jump over an energy barrier into another equilibrium. It is integrated by the compiled flow of
:mod:`dualtriangle._flow` (exponential-Euler steps, the exact flow of the local quadratic
model, with a third-order correction whose size bounds the step's error, so that a step cannot
cross into another basin: its docstring gives the argument) until the chain has settled
(the gradient is small and the Hessian positive definite), then polished with safeguarded
Newton steps (short, each must reduce the gradient, the Hessian positive definite at every
iterate) to rounding level. A batch of releases (:func:`_simulate_batch`, used by the
pipeline) runs the same compiled release for every element, spread over the cores.

The joint limits are stops, one-sided contacts: a joint whose flow reaches
``|q_i| = q_lim_i`` is held there while the potential presses it into the stop and let go
as soon as it pulls it back inside (the flow of the other joints goes on meanwhile). A chain
that comes to rest against a stop reports ``joint_limits`` with q at the stop; one that only
touches a stop on its way settles where the flow ends. This matters for the pipeline: the
redundancy resolution's optima often lie on a limit (1e-14 rad inside it), and a flow
towards such an equilibrium may graze the stop before it settles. A chain released exactly
at an equilibrium (the gradient below the tolerance) stays there, even at a saddle or
maximum; the flow can also end on an unstable equilibrium when it is released on its stable
manifold (e.g. on a symmetry axis). Either is ``unstable_equilibrium``, and ``falls_to`` says
where the chain settles when it leaves that point.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from . import _flow
from ._jit import PARALLEL_MIN_ROWS, parallel_chunks
from ._statics_kernels import chain_gradient_hessian, segment_table
from .errors import (
    MAGNITUDE_RANGE,
    OK,
    Status,
    as_finite_array,
    check_arm,
    check_magnitude,
    check_positive_finite,
    invalid,
)
from .manipulator import Manipulator

__all__ = ["SimulationResult", "simulate"]

#: Leaving an unstable equilibrium: the displacement along each eigenvector of a non-positive
#: eigenvalue (rad), end points closer than _SAME_POINT (rad, max norm) are one point, and a
#: bound on the releases (a chain of n joints has at most n unstable directions per point).
_FALL_DISPLACEMENT = 1e-6
_SAME_POINT = 1e-9
_MAX_FALL_RELEASES = 256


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
    status : Status
        ``"ok"``; ``"joint_limits"`` when the start is at or beyond a limit or the chain
        comes to rest against a joint stop (q is then at the stop); ``"simulation_mismatch"``
        when the flow did not settle within its time limit (a degenerate equilibrium, where
        the gradient decays only algebraically).
    message : str
        Explanation, empty on success.
    falls_to : tuple of SimulationResult
        For ``unstable_equilibrium``: the distinct points (within 1e-9 rad) where the chain
        settles when it leaves that equilibrium (see :func:`simulate`), sorted by q
        lexicographically, each with an empty ``falls_to``; empty otherwise.
    """

    q: np.ndarray
    endpoint: np.ndarray
    stable: bool
    hessian_eigenvalues: np.ndarray
    gradient_norm: float
    nit: int
    success: bool
    status: Status
    message: str
    falls_to: tuple[SimulationResult, ...] = field(default=())


#: segment tables of the arms recently simulated, by id, with a weak reference that tells a
#: reused id from the same arm (a Manipulator is immutable; the arrays are private, never
#: written: read-only flags would cost the compiled call a slower dispatch)
_TABLES: dict[int, tuple[weakref.ref, np.ndarray, np.ndarray]] = {}


def _arm_constants(arm):
    """The arm's kernel table in its own units and its link lengths (cached per arm)."""
    hit = _TABLES.get(id(arm))
    if hit is not None:
        ref, table, links = hit
        if ref() is arm:
            return table, links
    table = segment_table(arm, arm.length_scale, arm.stiffness_scale)
    links = np.ascontiguousarray(arm.link_lengths, dtype=float)
    if len(_TABLES) >= 64:
        _TABLES.clear()
    _TABLES[id(arm)] = (weakref.ref(arm), table, links)
    return table, links


class _Potential:
    """One loaded chain in the arm's own units, for the compiled flow.

    Lengths over ``Manipulator.length_scale`` b, stiffnesses over ``stiffness_scale`` k, the
    force over k b, so V, its gradient and its Hessian come out in units of k b^2 and no number
    the flow sees depends on the units of k and b (with k b^2 = 1e-200 or 1e200 the plain values
    underflowed or overflowed in the norms). The potential itself is
    :func:`_statics_kernels.chain_gradient_hessian` (eq. 1 and its derivatives, exact near the
    folds: docs/conventions.md, departure 15).
    """

    def __init__(self, arm, rest, F):
        b, k = arm.length_scale, arm.stiffness_scale
        self.n = arm.n
        self.table, self.links = _arm_constants(arm)
        self.base = float(arm.base_offset)
        self.rest = np.ascontiguousarray(np.asarray(rest, dtype=float) / b)
        self.F = np.asarray(F, dtype=float) / (k * b)

    def _eval(self, q):
        g = np.empty(self.n)
        H = np.empty((self.n, self.n))
        q = np.ascontiguousarray(q, dtype=float)
        chain_gradient_hessian(self.table, q, self.rest, self.F[0], self.F[1], g, H)
        return g, H

    def grad(self, q):
        return self._eval(q)[0]

    def hess(self, q):
        return self._eval(q)[1]


#: The fast path of :func:`_validate` accepts magnitudes this far inside MAGNITUDE_RANGE only
#: (far from its ends, where rounding of the ratio could matter); the rest take the full path.
_FAST_RANGE = (MAGNITUDE_RANGE[0] * 1.01, MAGNITUDE_RANGE[1] / 1.01)


def _validate_fast(arm, rest_lengths, force, q_start):
    """:func:`_validate`'s result for ordinary inputs with scalar Python checks, else None.

    None for anything the full path might reject (that path then raises its own message):
    the same arrays come out for every input this accepts.
    """
    n = arm.n
    try:
        r = np.asarray(rest_lengths, dtype=float)
        F = np.asarray(force, dtype=float)
        q = None if q_start is None else np.asarray(q_start, dtype=float)
    except (TypeError, ValueError):
        return None
    if r.shape != (n, 2) or F.shape != (2,) or (q is not None and q.shape != (n,)):
        return None
    lo, hi = _FAST_RANGE
    b = arm.length_scale
    for x in r.ravel().tolist():
        # NaN fails every comparison, inf the upper bound
        if not (lo <= x / b <= hi):
            return None
    fx, fy = F.tolist()
    if not (math.isfinite(fx) and math.isfinite(fy)):
        return None
    if fx != 0.0 or fy != 0.0:
        if not (lo <= math.hypot(fx, fy) / arm.force_scale <= hi):
            return None
    if q is None:
        return r, F, np.array(arm.straight_pose(), dtype=float)
    if not all(math.isfinite(x) for x in q.tolist()):
        return None
    return r, F, np.array(q, dtype=float)


def _validate(arm, rest_lengths, force, q_start):
    check_arm(arm, show=repr)
    fast = _validate_fast(arm, rest_lengths, force, q_start)
    if fast is not None:
        return fast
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
    # magnitudes relative to the arm's own scales (docs/conventions.md, accepted ranges),
    # before any computation: outside them the model means nothing and the flow can hang
    check_magnitude("rest_lengths", r, arm.length_scale, "b")
    check_magnitude("force", F, arm.force_scale, "k b", allow_zero=True, norm_axis=-1)
    return r, F, np.array(q, dtype=float)


@dataclass(frozen=True)
class _End:
    """Where one release ends, in the potential's own units (internal).

    ``eig`` (ascending) and ``grad`` are the Hessian's eigenvalues and the gradient at q.
    """

    q: np.ndarray
    nit: int
    status: str
    message: str
    eig: np.ndarray
    grad: np.ndarray
    endpoint: np.ndarray  # p(q) in the arm's units


def _gradient_norm(g):
    # the same reduction for one release and for the rows of a batch (bit for bit); np.sum's
    # own reduction, called directly (np.sum's wrapper costs a single release ~1 us)
    return np.sqrt(np.add.reduce(g * g, axis=-1))


def _result(arm, end, falls_to=()):
    """The SimulationResult of an end point, eigenvalues and gradient back in units of k b^2."""
    unit = arm.energy_scale
    return SimulationResult(
        q=end.q.copy(),
        endpoint=end.endpoint.copy(),
        stable=bool(end.eig[0] > 0.0),
        hessian_eigenvalues=end.eig * unit,
        gradient_norm=float(_gradient_norm(end.grad)) * unit,
        nit=int(end.nit),
        success=end.status == OK,
        status=Status(end.status),
        message=end.message,
        falls_to=tuple(falls_to),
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


def _end(arm, code, q, held, nit, t, gn, g_abs, eig, grad, p):
    """The :class:`_End` of one compiled release (its status code and numbers)."""
    unit = arm.energy_scale
    if code == _flow.OK:
        status, message = OK, ""
    elif code == _flow.START_BEYOND:
        status, message = (
            "joint_limits",
            "released at or beyond the limits: " + _limit_message(arm, q),
        )
    elif code == _flow.AT_STOP:
        status, message = "joint_limits", _rest_message(arm, q, np.flatnonzero(held))
    elif code == _flow.NOT_SETTLED:
        status = "simulation_mismatch"
        message = (
            f"the chain did not settle: |grad V| = {gn * unit!r} > "
            f"{g_abs * unit!r} after flow time {t!r} (units of damping / (k b^2))"
        )
    else:
        status = "simulation_mismatch"
        message = (
            f"the flow integrator failed: the potential is not finite at q = {q.tolist()!r} rad"
        )
    return _End(q, int(nit), status, message, eig, grad, p)


def _release(arm, pot, q, gtol):
    """The compiled flow from q to where the chain settles (dimensionless units), an _End."""
    n = arm.n
    q_end = np.empty(n)
    held = np.zeros(n, dtype=bool)
    eig = np.empty(n)
    grad = np.empty(n)
    p = np.empty(2)
    code, nit, t, gn, g_abs = _flow.release(
        pot.table,
        pot.links,
        pot.base,
        pot.rest,
        pot.F[0],
        pot.F[1],
        np.ascontiguousarray(q, dtype=float),
        gtol,
        q_end,
        held,
        eig,
        grad,
        p,
    )
    return _end(arm, code, q_end, held, nit, t, gn, g_abs, eig, grad, p)


def _is_minimum(end):
    return bool(end.eig[0] > 0.0)


def _falls_to(arm, pot, q_eq, gtol):
    """Where the chain settles when it leaves the unstable equilibrium ``q_eq``.

    Released from ``q_eq`` displaced by ``_FALL_DISPLACEMENT`` rad along each eigenvector of a
    non-positive Hessian eigenvalue (as ``numpy.linalg.eigh`` returns them, both signs); a
    release that ends on another equilibrium that is not a minimum is left the same way again,
    until every branch ends at a minimum or elsewhere (at rest against a stop, or a failure,
    reported with its status). Returns the distinct end points (within ``_SAME_POINT`` rad),
    sorted by q lexicographically, as :class:`_End`, and whether every branch was followed
    (False after ``_MAX_FALL_RELEASES`` releases: a chain of many joints all on symmetry axes
    has ~3^n such points).
    """
    lim = arm.joint_limits
    ends: list[_End] = []
    seen = [q_eq]  # unstable equilibria already left
    todo = [q_eq]
    releases = 0
    truncated = False
    while todo and releases < _MAX_FALL_RELEASES:
        q0 = todo.pop(0)
        w, V = np.linalg.eigh(pot.hess(q0))
        for j in np.flatnonzero(w <= 0.0):
            for sign in (1.0, -1.0):
                if releases >= _MAX_FALL_RELEASES:
                    truncated = True
                    break
                releases += 1
                start = q0 + sign * _FALL_DISPLACEMENT * V[:, j]
                end = _release(arm, pot, start, gtol)
                if end.status == OK and not _is_minimum(end):
                    if np.all(np.abs(end.q) < lim) and not any(
                        np.max(np.abs(end.q - s)) <= _SAME_POINT for s in seen
                    ):
                        seen.append(end.q)
                        todo.append(end.q)
                    continue
                if not any(np.max(np.abs(end.q - e.q)) <= _SAME_POINT for e in ends):
                    ends.append(end)
    ends.sort(key=lambda e: tuple(e.q.tolist()))
    return ends, not (todo or truncated)


def simulate(
    arm: Manipulator,
    rest_lengths: ArrayLike,
    force: ArrayLike = (0.0, 0.0),
    q_start: ArrayLike | None = None,
    *,
    gtol: float = 1e-10,
) -> SimulationResult:
    """Release the chain from ``q_start`` and return the equilibrium it settles into.

    Parameters
    ----------
    arm : Manipulator
        Its segment count n must match ``rest_lengths``.
    rest_lengths : array_like, shape (n, 2)
        ``(L_i1^0, L_i2^0)`` of every segment; finite, positive, and within ``1e-6 .. 1e6``
        of ``b`` (``arm.length_scale``).
    force : array_like, shape (2,)
        End-point force ``(Fx, Fy)``; ``|F| / (k b)`` within ``1e-6 .. 1e6`` or exactly 0
        (``arm.force_scale``).
    q_start : array_like, shape (n,), optional
        Release configuration (rad); default the straight pose.
    gtol : float
        Convergence tolerance on ``|grad V|`` in units of ``k b^2`` of the first segment
        (``k = (k1 + k2) / 2``, ``b = b1``). The Newton polish goes on to rounding level.
        Where the gradient's own rounding is larger (64 eps times the size of the spring
        torque terms, ~1e-8 k b^2 for rest lengths of 1e6 b; ~1e-13 for ordinary arms) that
        floor is the tolerance instead.

    Returns
    -------
    SimulationResult

    Raises
    ------
    DualTriangleError
        ``invalid_parameters`` for a bad shape, non-finite values, non-positive rest
        lengths, or rest lengths or a force outside the accepted range (checked before any
        computation).

    Notes
    -----
    The joint limits are stops, one-sided contacts: a joint whose flow reaches
    ``|q_i| = q_lim_i`` is held there while the potential pushes it outwards and released as
    soon as it pulls it back inside (so a chain whose equilibrium lies just inside a limit,
    as the redundancy resolution's limit points do, touches the stop and settles on it). A
    chain that comes to rest against a stop (the projected gradient below the tolerance,
    the stop still pressed) is ``joint_limits``, with q at the stop.

    A chain that ends on an equilibrium whose Hessian is not positive definite (released
    exactly on it, or on its stable manifold, e.g. on a symmetry axis) stays there and is
    ``unstable_equilibrium`` (success False), with q, the end-point and the eigenvalues of that
    point; ``falls_to`` holds the distinct points (within 1e-9 rad) where it settles when it
    leaves: released from it displaced by 1e-6 rad along each eigenvector of a non-positive
    eigenvalue (both signs), and again from any release that ends on another equilibrium that
    is not a minimum, until every branch ends at a minimum (or at rest against a stop,
    ``joint_limits``); sorted by q lexicographically, each with an empty ``falls_to``.

    Everything is computed in the arm's own units (V over ``k b^2``, lengths over b), so the
    same q comes out for any consistent units.
    """
    r, F, q = _validate(arm, rest_lengths, force, q_start)
    gtol = check_positive_finite("gtol", gtol)
    return _simulate(arm, r, F, q, gtol)


def _simulate(arm, r, F, q, gtol=1e-10):
    """:func:`simulate` on validated arrays: r (n, 2) positive, F (2,), q (n,) finite.

    Rest lengths computed by the control law, not typed by a user, may lie outside the accepted
    range of an input (e.g. L0 + Delta above 1e6 b for L0 = 1e6 b) while the flow handles them
    as well as any other.
    """
    pot = _Potential(arm, r, F)
    return _settled(arm, pot, _release(arm, pot, q, gtol), gtol)


def _settled(arm, pot, end, gtol):
    """The SimulationResult of a release's end; for an equilibrium that is not a minimum, with
    where the chain falls to when it leaves it (``falls_to``)."""
    if end.status != OK or _is_minimum(end):
        return _result(arm, end)
    # an equilibrium that is not a minimum: say so, and where the chain goes when it leaves
    ends, complete = _falls_to(arm, pot, end.q, gtol)
    falls = [_result(arm, e) for e in ends]
    w0 = float(end.eig[0]) * arm.energy_scale
    where = "; ".join(
        f"q = {f.q.tolist()!r} rad ({'a minimum' if f.status == OK else f.status})" for f in falls
    )
    message = (
        f"the chain comes to rest on an equilibrium that is not a minimum: q = "
        f"{end.q.tolist()!r} rad, smallest Hessian eigenvalue {w0!r} <= 0; released from it "
        f"{_FALL_DISPLACEMENT:g} rad along each eigenvector of a non-positive eigenvalue it "
        f"settles at {len(falls)} point{'s' if len(falls) != 1 else ''}: {where}"
    )
    if not complete:
        message += f" (stopped after {_MAX_FALL_RELEASES} releases: the list may be incomplete)"
    unstable = _End(
        end.q, end.nit, "unstable_equilibrium", message, end.eig, end.grad, end.endpoint
    )
    return _result(arm, unstable, falls_to=falls)


@dataclass(frozen=True)
class _BatchSimulation:
    """:func:`_simulate_batch`'s answer: the fields of :class:`SimulationResult` per release,
    with the batch axis first (docs/conventions.md, Results), ``falls_to`` left out."""

    q: np.ndarray  # (N, n)
    endpoint: np.ndarray  # (N, 2)
    stable: np.ndarray  # (N,) bool
    hessian_eigenvalues: np.ndarray  # (N, n), units of k b^2
    gradient_norm: np.ndarray  # (N,), units of k b^2
    nit: np.ndarray  # (N,) int
    success: np.ndarray  # (N,) bool
    status: np.ndarray  # (N,) object: Status
    message: np.ndarray  # (N,) object: str


_STATUS_OK = Status(OK)


def _simulate_batch(arm, r, F, q, gtol=1e-10):
    """:func:`_simulate` of N releases at once, spread over the cores.

    ``r`` (N, n, 2) positive, ``F`` (N, 2), ``q`` (N, n) or (n,) (one start for all), all
    finite and validated. Element k equals ``_simulate(arm, r[k], F[k], q[k], gtol)`` bit for
    bit (the batch kernel runs the same compiled release; the few releases that end on an
    unstable equilibrium explore ``falls_to`` one by one for their message).
    """
    r = np.asarray(r, dtype=float)
    N, n = r.shape[0], arm.n
    b, k = arm.length_scale, arm.stiffness_scale
    table, links = _arm_constants(arm)
    rest = np.ascontiguousarray(r / b)
    F = np.asarray(F, dtype=float)
    if F.shape != (N, 2):
        F = np.broadcast_to(F, (N, 2))
    force = np.ascontiguousarray(F / (k * b))
    starts = np.empty((N, n))
    starts[...] = np.asarray(q, dtype=float)
    # the outputs in three blocks (each part a C-contiguous view), not ten allocations
    rows = np.empty((3, N, n))
    q_end, eig, grad = rows[0], rows[1], rows[2]
    held = np.zeros((N, n), dtype=bool)
    p = np.empty((N, 2))
    counts = np.empty((2, N), dtype=np.int64)
    code, nit = counts[0], counts[1]
    scalars = np.empty((3, N))
    t, gn, g_abs = scalars[0], scalars[1], scalars[2]
    # the same per-row release either way; threads only where they pay
    if N < PARALLEL_MIN_ROWS:
        run, first = _flow.release_rows, (0, N)
    else:
        run, first = _flow.release_batch, (parallel_chunks(N),)
    run(
        *first,
        table,
        links,
        float(arm.base_offset),
        rest,
        force,
        starts,
        gtol,
        q_end,
        held,
        eig,
        grad,
        p,
        code,
        nit,
        t,
        gn,
        g_abs,
    )
    unit = arm.energy_scale
    status = np.full(N, _STATUS_OK, dtype=object)
    message = np.full(N, "", dtype=object)
    stable = eig[:, 0] > 0.0
    success = np.ones(N, dtype=bool)  # status == OK, set where a status is replaced
    for i in np.flatnonzero((code != _flow.OK) | ~stable):
        end = _end(
            arm, code[i], q_end[i], held[i], nit[i], t[i], gn[i], g_abs[i], eig[i], grad[i], p[i]
        )
        res = _settled(arm, _Potential(arm, r[i], F[i]), end, gtol)
        status[i] = res.status
        message[i] = res.message
        success[i] = res.status == OK
    return _BatchSimulation(
        q=q_end,
        endpoint=p,
        stable=stable,
        hessian_eigenvalues=eig * unit,
        gradient_norm=_gradient_norm(grad) * unit,
        nit=nit,
        success=success,
        status=status,
        message=message,
    )
