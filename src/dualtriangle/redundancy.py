"""Redundancy resolution: from an initial configuration q0 to a target end-point (paper eq. 6-16).

Objectives (paper Sec. III), selected by name:

- ``"sum-abs"``: minimise ``sum_i |q_i - q0_i|`` (objective a);
- ``"max-abs"``: minimise ``max_i |q_i - q0_i|`` (objective b);
- ``"min-norm"``: minimise ``sum_i (q_i - q0_i)^2`` exactly on the nonlinear constraint
  ``p(q) = target`` (objective c without the linearisation);
- ``"linearized"``: the paper's single step, eq. (16), ``dq = J^T (J J^T)^-1 dp`` at q0.

For n = 3 the first three are solved to the GLOBAL optimum over both inverse-kinematics
branches and the whole admissible range by compiled kernels (:mod:`dualtriangle._n3`, one
target at a time, a batch over every core; see :func:`ik` for the method,
docs/conventions.md for what it guarantees); n = 1 and n = 2 have
at most two solutions and are solved in closed form; n >= 4 uses the compiled multi-start
Newton-KKT solver of :mod:`dualtriangle._chain_ik` (certified KKT points, the best of a fixed
set of starts).

Admissible means ``|q_i| < q_lim_i`` for every joint (open set). Where the best admissible value
is only approached at a limit, the returned point lies :data:`LIMIT_MARGIN` = 1e-14 rad inside
the limit, up to the rounding of q (measured 0.93e-14 .. 1.11e-14 rad for n = 3 and n = 4).
The solver guarantees are stated once in docs/conventions.md ("Solver guarantees").
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial

import numpy as np
from numpy.typing import ArrayLike

from . import _linearized, _n3, messages
from .errors import (
    MAGNITUDE_RANGE,
    OK,
    Status,
    as_finite_array,
    check_choice,
    check_int,
    check_vectors,
    invalid,
    status_array,
)
from .kinematics import _wrap, endpoint, jacobian
from .manipulator import Manipulator

__all__ = [
    "OBJECTIVES",
    "IKResult",
    "ik",
    "linearized_step",
    "objective_value",
    "workspace_radii",
]

#: Objective names accepted by :func:`ik`.
OBJECTIVES = ("sum-abs", "max-abs", "min-norm", "linearized")
#: Those of ``pipeline.solve`` / ``solve_path``: ik's and the follow-up paper's linearised steps
#: among obstacles (``"linearized-obstacles"``, :mod:`linearized_obstacles`, issue 12), which
#: needs the obstacles only the pipeline takes.
SOLVE_OBJECTIVES = (*OBJECTIVES, "linearized-obstacles")

#: Targets within this many units of b of the workspace boundary count as reachable.
REACH_TOL = 1e-12
#: Solutions at a joint limit are returned this far inside it (rad), up to the rounding of q;
#: it must stay well below 1e-12 so that the value lost is below 1e-12 relative. The
#: objective there is worse than its limit value by about LIMIT_MARGIN |df/dq_i| along the
#: curve, which grows where the curve meets the limit at a grazing angle (with 1e-13 that
#: cost up to 8e-12 relative); 1e-14 keeps it below 1e-12 and is still 5 times the rounding
#: of q at the analytic q1 / q3 window ends (at most 2.2e-15 rad measured for a/b in
#: [0.3, 10]; where it is larger, near q_lim = pi, the limit functions of
#: _candidate_functions still bracket the boundary).
LIMIT_MARGIN = 1e-14
#: eq. (16) is declared singular when cond(J J^T) exceeds this.
COND_MAX = 1e12
#: Default number of grid points per inverse-kinematics branch per arc of q1 (n = 3).
DEFAULT_GRID_POINTS = 16
#: Smallest accepted ``grid_points``.
MIN_GRID_POINTS = 16

_TWO_PI = 2.0 * math.pi


@messages.deferred_message
@dataclass(frozen=True)
class IKResult:
    """Result of :func:`ik`.

    For a single target (shape (2,)) the fields are scalars / 1-D arrays (``status`` a
    :class:`Status`, ``success`` a bool, ``message`` a str, ``objective_value`` a float,
    ``branch`` an int); for a batch (..., 2) they carry the batch axes (``status`` and
    ``message`` object arrays). See docs/conventions.md, "Results".

    Attributes
    ----------
    q : ndarray, shape (..., n)
        Joint angles (rad). NaN where the status is not ``"ok"``, except for ``"linearized"``
        landing beyond the limits, where it is the point its step lands on.
    objective : str
        The objective's name.
    objective_value : ndarray, shape (...)
        The named objective at q: ``sum |dq|``, ``max |dq|``, ``sum dq^2``
        (``"linearized"``: ``sum dq^2`` of its step); NaN where q is NaN.
    endpoint : ndarray, shape (..., 2)
        ``p(q)``; for ``"linearized"`` the point where the step lands (not the target).
    target_error : float or ndarray, shape (...)
        ``|p(q) - target|`` in the arm's length units: rounding level (about 1e-15 b) for the
        exact objectives, how far the step lands from the target for ``"linearized"``
        (eq. 16 is only a first-order step); NaN where there is no q.
    branch : ndarray of int, shape (...)
        n = 3: +1 when ``q3 >= 0``, -1 when ``q3 < 0``; 0 for other n and where q is NaN
        (JSON: null).
    success : ndarray of bool or bool
        ``status == "ok"``.
    status : ndarray of Status or Status
        ``"ok"``, ``"unreachable"``, ``"joint_limits"`` or ``"singular_jacobian"``.
    message : ndarray of str or str
        Per target: the explanation of its failure, ``""`` where ok. A batch formats its
        messages on the first read of the field (:func:`messages.deferred_message`): most
        of a large batch may fail, and writing each text costs more than solving it.
    summary : str
        The first failure (naming its index in a batch); ``""`` when every target succeeded.
    target : ndarray, shape (..., 2)
    q0 : ndarray, shape (n,)
    """

    q: np.ndarray
    objective: str
    objective_value: np.ndarray | float
    endpoint: np.ndarray
    target_error: np.ndarray | float
    branch: np.ndarray | int
    success: np.ndarray | bool
    status: np.ndarray | Status
    message: np.ndarray | str
    summary: str
    target: np.ndarray
    q0: np.ndarray


# --------------------------------------------------------------------------------------
# Small public helpers


#: One point given as a float array or a pair of Python numbers, with ``|target| / b`` this far
#: inside the accepted range (or 0), is accepted without :func:`check_vectors`' array passes.
_FAST_ACCEPT = (MAGNITUDE_RANGE[0] * (1.0 + 1e-9), MAGNITUDE_RANGE[1] * (1.0 - 1e-9))


def _check_target(arm: Manipulator, target) -> np.ndarray:
    """Finite points, shape (..., 2), with ``|target| / b`` in the accepted range or 0.

    One plain point well inside the range is accepted from two Python floats (the single-
    target path); anything else, and anything near an end of the range, goes through
    :func:`check_vectors`, which also writes the messages.
    """
    if type(target) is np.ndarray and target.dtype == np.float64 and target.shape == (2,):
        arr = target
    elif (
        type(target) is tuple
        and len(target) == 2
        and type(target[0]) in (float, int)
        and type(target[1]) in (float, int)
    ):
        arr = np.array(target, dtype=float)
    else:
        return check_vectors("target", target, arm.length_scale, "b")
    ratio = math.hypot(float(arr[0]), float(arr[1])) / arm.length_scale
    if ratio == 0.0 or _FAST_ACCEPT[0] <= ratio <= _FAST_ACCEPT[1]:  # False for NaN, inf
        return arr
    return check_vectors("target", target, arm.length_scale, "b")


def _check_progress(progress):
    if progress is not None and not callable(progress):
        raise invalid(
            f"progress must be None or a callable (i_start, n_starts, nit), got {progress!r}"
        )
    return progress


def objective_value(objective: str, q: ArrayLike, q0: ArrayLike) -> np.ndarray:
    """The named objective of the joint increments ``dq = q - q0``.

    Parameters
    ----------
    objective : str
        One of :data:`OBJECTIVES`; ``"linearized"`` is scored like ``"min-norm"``.
    q : array_like, shape (..., n)
    q0 : array_like, shape (n,)

    Returns
    -------
    value : ndarray, shape (...)
        ``sum |dq|`` (sum-abs), ``max |dq|`` (max-abs), ``sum dq^2`` (min-norm, linearized).
    """
    objective = check_choice("objective", objective, OBJECTIVES, as_list=True)
    dq = np.asarray(q, dtype=float) - np.asarray(q0, dtype=float)
    if objective == "sum-abs":
        return np.sum(np.abs(dq), axis=-1)
    if objective == "max-abs":
        return np.max(np.abs(dq), axis=-1)
    return np.sum(dq * dq, axis=-1)


def workspace_radii(arm: Manipulator) -> tuple[float, float]:
    """Annulus around joint 1 that the end-point reaches, ignoring the joint limits.

    Returns
    -------
    r_min, r_max : float
        ``r_max = sum l_i``, ``r_min = max(0, 2 max l_i - sum l_i)``.
    """
    l = arm.link_lengths
    total = float(l.sum())
    return max(0.0, 2.0 * float(l.max()) - total), total


def _jjt_inverse(J):
    """``(J J^T)^-1`` of 2 x n Jacobians and ``cond(J J^T)``, shape (..., 2, 2) and (...)."""
    A = J @ np.swapaxes(J, -1, -2)
    a, b, d = A[..., 0, 0], A[..., 0, 1], A[..., 1, 1]
    det = a * d - b * b
    tr = a + d
    lam_max = 0.5 * (tr + np.sqrt(np.maximum((a - d) ** 2 + 4.0 * b * b, 0.0)))
    with np.errstate(divide="ignore", invalid="ignore"):
        # lam_min = det / lam_max avoids the cancellation of (tr - sqrt(...)) / 2
        cond = np.where(det > 0.0, lam_max * lam_max / np.where(det > 0, det, 1.0), np.inf)
        inv = np.stack([np.stack([d, -b], -1), np.stack([-b, a], -1)], -2) / det[..., None, None]
    return inv, cond


def linearized_step(arm: Manipulator, q0: ArrayLike, target: ArrayLike) -> np.ndarray:
    """The paper's linearised minimum-norm step, eq. (16), exactly as printed.

    ``dq = J^T (J J^T)^-1 dp`` with ``J = J(q0)`` (eq. 9) and ``dp = target - p(q0)``: the
    solution of the KKT system eq. (14) of the linearised problem eq. (10)-(11).

    Parameters
    ----------
    arm : Manipulator
    q0 : array_like, shape (n,)
    target : array_like, shape (..., 2)

    Returns
    -------
    dq : ndarray, shape (..., n)
        NaN where ``J J^T`` is exactly singular (e.g. q0 = 0, or n = 1); use
        ``ik(..., objective="linearized")`` for a status (it also flags ill-conditioned
        ``J J^T``, cond > 1e12, as ``singular_jacobian``).

    Raises
    ------
    DualTriangleError
        ``invalid_parameters``: q0 or target non-finite or badly shaped, ``|target| / b``
        outside the accepted range (docs/conventions.md) and not 0.
    """
    q0 = arm.check_q("q0", q0)
    target = _check_target(arm, target)
    J = jacobian(arm, q0)
    inv, _ = _jjt_inverse(J)
    dp = target - endpoint(arm, q0)
    # written out elementwise, not as matrix products: BLAS rounds a product of one target
    # differently from that of a batch, and a batch must equal its targets one by one
    dx, dy = dp[..., 0, None], dp[..., 1, None]
    with np.errstate(invalid="ignore"):
        lam_x = dx * inv[0, 0] + dy * inv[0, 1]
        lam_y = dx * inv[1, 0] + dy * inv[1, 1]
        return lam_x * J[0] + lam_y * J[1]


# --------------------------------------------------------------------------------------
# n = 3: exact global solver, compiled (dualtriangle._n3)
#
# The solution set of p(q) = T is a curve in joint space, parametrised by joint 1 (eq. 7) over
# at most 6 smooth pieces (the arcs where joints 2-3 reach, cut by the analytic q1 and q3
# windows); the method is described in ik's Notes and in _n3's module docstring.

#: Grid parameters s in [0, 1] per grid size (np.linspace), built once per size.
_S_GRIDS: dict[int, np.ndarray] = {}


def _s_grid(G: int) -> np.ndarray:
    s = _S_GRIDS.get(G)
    if s is None:
        s = _S_GRIDS[G] = np.linspace(0.0, 1.0, G)
    return s


def _solve_n3(arm, T, q0, objective, G, links, limits):
    """Global optimum for reachable targets (N, 2) -> q (N, 3), f (N,), found (N,), and
    p(q) (N, 2) with |p(q) - T| (N,) (computed in the kernel, NaN where not found).

    Every core (``_n3.solve_batch``); one target alone goes to ``_n3.solve_one``. Both run the
    same per-target kernel, so the answers are equal bit for bit.
    """
    N = len(T)
    q = np.empty((N, 3))
    f = np.empty(N)
    ep = np.empty((N, 2))
    err = np.empty(N)
    code = _n3.OBJECTIVE_CODES[objective]
    scales = (float(arm.base_offset), float(arm.length_scale), LIMIT_MARGIN)
    if N == 1:
        f[0], err[0] = _n3.solve_one(
            T[0, 0], T[0, 1], code, q0, _s_grid(G), links, limits, *scales, q[0], ep[0]
        )
    elif N:
        T = np.ascontiguousarray(T)
        _n3.solve_batch(T, code, q0, _s_grid(G), links, limits, *scales, q, f, ep, err)
    return q, f, ~np.isnan(f), ep, err


# --------------------------------------------------------------------------------------
# n = 1, n = 2: closed form


def _solve_n1(arm, T, q0, objective):
    x = T[:, 0] - arm.base_offset
    q = np.arctan2(T[:, 1], x)[:, None]
    ok = arm.within_limits(q)
    f = objective_value(objective, q, q0)
    return np.where(ok[:, None], q, np.nan), np.where(ok, f, np.nan), ok


def _solve_n2(arm, T, q0, objective):
    """Both elbow solutions of the 2-link arm; the objective picks among the admissible."""
    l1, l2 = (float(v) for v in arm.link_lengths)
    x = T[:, 0] - arm.base_offset
    y = T[:, 1]
    r2 = x * x + y * y
    C2 = np.clip((r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2), -1.0, 1.0)
    S2 = np.sqrt(1.0 - C2 * C2)
    sols = []
    for sgn in (1.0, -1.0):  # q2 >= 0 first: the tie-break preference
        q2 = np.arctan2(sgn * S2, C2)
        q1 = _wrap(np.arctan2(y, x) - np.arctan2(l2 * sgn * S2, l1 + l2 * C2))
        sols.append(np.stack([q1, q2], axis=1))
    Q = np.stack(sols, axis=1)  # (N, 2, 2)
    ok = arm.within_limits(Q)
    fv = np.where(ok, objective_value(objective, Q, q0), np.inf)
    pick = np.argmin(fv, axis=1)  # first (q2 >= 0) on exact ties
    rows = np.arange(len(T))
    found = ok[rows, pick]
    return (
        np.where(found[:, None], Q[rows, pick], np.nan),
        np.where(found, fv[rows, pick], np.nan),
        found,
    )


# --------------------------------------------------------------------------------------
# n >= 4: the compiled multi-start Newton-KKT solver (_chain_ik)


def _chain_arrays(arm):
    """The arm in the compiled solver's form: lengths in units of b, the bounds."""
    b = arm.length_scale
    lim = arm.joint_limits
    return arm.link_lengths / b, arm.base_offset / b, lim - LIMIT_MARGIN, lim


def _solve_general(arm, T, q0, objective, tol, progress=None):
    """n >= 4: the compiled O(n) Newton-KKT solver of :mod:`._chain_ik` from its starts.

    Without ``progress`` the targets run over the cores (``_chain_ik.solve_batch``; one
    target directly, ``solve_target``, without the threads' start-up); with it,
    one start after the other, ``progress(j m + k, N m, nit)`` after start k of target j
    (``m = _chain_ik.N_STARTS``, nit its Newton iterations), every start run to the end.
    Without it a start is abandoned once a converged stage estimates that it ends above the
    best earlier start (``_chain_ik.PRUNE_SAFETY``) or ties with it (its point within
    ``_chain_ik.TIE_DIST`` of the best earlier optimum; docs/conventions.md, "Solver
    guarantees"); the answers are still equal bit for bit (tested:
    ``test_abandoned_starts_never_change_the_answer``,
    ``test_starts_abandoned_as_ties_never_change_the_answer``).
    """
    from . import _chain_ik as ck

    code = ck.OBJECTIVE_CODES[objective]
    l, b0, qmax, lim = _chain_arrays(arm)
    b = arm.length_scale
    Ts = np.ascontiguousarray(T, dtype=float) / b
    q0c = np.ascontiguousarray(q0, dtype=float)
    tol_c = tol / b
    N, n = len(Ts), arm.n
    q = np.full((N, n), np.nan)
    found = np.zeros(N, dtype=bool)
    if progress is None and N == 1:
        found[0] = ck.solve_target(code, l, b0, qmax, lim, q0c, Ts[0], tol_c, q[0])[0]
    elif progress is None:
        F = np.full(N, np.nan)
        ck.solve_batch(code, l, b0, qmax, lim, q0c, Ts, tol_c, q, F, found)
    else:
        m = ck.N_STARTS
        starts = np.empty((m, n))
        valid = np.empty(m, dtype=bool)
        qk = np.empty(n)
        for j in range(N):
            ck.target_starts(code, l, b0, qmax, q0c, Ts[j], starts, valid)
            best = np.inf
            for k in range(m):
                nit = 0
                if valid[k]:
                    ok, fk, nit = ck.run_start(
                        code, l, b0, qmax, lim, q0c, Ts[j], starts[k], tol_c, qk
                    )
                    if ok and (not found[j] or ck.better(fk, best)):
                        found[j], best = True, fk
                        q[j] = qk
                progress(j * m + k, N * m, int(nit))
    q[~found] = np.nan
    f = np.where(found, objective_value(objective, np.where(found[:, None], q, 0.0), q0), np.nan)
    return q, f, found


# --------------------------------------------------------------------------------------
# The public solver


def _fmt(v) -> str:
    return "[" + ", ".join(f"{x:.17g}" for x in np.ravel(v)) + "]"


_FMT_17G = "{:.17g}".format


def _fmt_list(v: list[float]) -> str:
    """:func:`_fmt` of a row already converted with ``tolist`` (the same digits)."""
    return "[" + ", ".join(map(_FMT_17G, v)) + "]"


def _joint_limits_message(where: str, limits_text: str) -> str:
    """``joint_limits`` of a target of an exact objective; ``limits_text`` is ``_fmt(limits)``."""
    return f"{where} is reachable only with some |q_i| at or beyond the joint limits {limits_text}"


@dataclass(frozen=True)
class _OneTarget:
    """An arm's constants for :func:`ik` of one target (:func:`_ik_n3_one`,
    :func:`_ik_general_one`), made once per arm (Manipulator is frozen: :func:`_one_target`).

    ``links``, ``limits``: the arm's arrays (read only); ``lim``: the limits as floats;
    ``r_lo``, ``r_hi``: the reach bounds ``r_min - tol``, ``r_max + tol`` as ik computes them;
    ``base``: b1; ``scale``: b; ``l``, ``b0``, ``qmax``: the compiled n >= 4 solver's form
    (:func:`_chain_arrays`); ``tol``: the reach tolerance REACH_TOL b.
    """

    links: np.ndarray
    limits: np.ndarray
    lim: tuple[float, ...]
    r_lo: float
    r_hi: float
    base: float
    scale: float
    l: np.ndarray
    b0: float
    qmax: np.ndarray
    tol: float


_ONE_TARGET: dict[int, tuple[weakref.ref, _OneTarget]] = {}


def _one_target(arm) -> _OneTarget:
    """:class:`_OneTarget` of ``arm``, cached per arm (at most 64 arms)."""
    hit = _ONE_TARGET.get(id(arm))
    if hit is not None and hit[0]() is arm:
        return hit[1]
    links = arm.link_lengths
    limits = arm.joint_limits
    total = float(links.sum())
    rmin, rmax = max(0.0, 2.0 * float(links.max()) - total), total
    tol = REACH_TOL * arm.length_scale
    l, b0, qmax, _ = _chain_arrays(arm)
    value = _OneTarget(
        links=links,
        limits=limits,
        lim=tuple(limits.tolist()),
        r_lo=rmin - tol,
        r_hi=rmax + tol,
        base=float(arm.base_offset),
        scale=float(arm.length_scale),
        l=l,
        b0=float(b0),
        qmax=qmax,
        tol=tol,
    )
    if len(_ONE_TARGET) >= 64:
        _ONE_TARGET.clear()
    _ONE_TARGET[id(arm)] = (weakref.ref(arm), value)
    return value


def _reachable_one(c: _OneTarget, t: np.ndarray, q0: np.ndarray) -> tuple[float, float] | None:
    """The target as Python floats where q0 is within the limits and the target reachable
    (ik's first two checks, the same arithmetic); None otherwise (ik's general path reports
    those)."""
    if not all(abs(a) < b for a, b in zip(q0.tolist(), c.lim, strict=True)):
        return None
    tx, ty = t.tolist()  # Python floats: the same float64 arithmetic without numpy scalars
    r = np.hypot(tx - c.base, ty)
    if not (c.r_lo <= r <= c.r_hi):
        return None
    return tx, ty


def _one_result(t, q0, objective, q, f, ep, terr, branch, found, limits) -> IKResult:
    """The IKResult of one target of an exact objective, found or ``joint_limits``."""
    message = "" if found else _joint_limits_message(f"target {_fmt(t)}", _fmt(limits))
    return IKResult(
        q=q,
        objective=objective,
        objective_value=f,
        endpoint=ep,
        target_error=terr,
        branch=branch,
        success=found,
        status=OK if found else _STATUSES[_JOINT_LIMITS],
        message=message,
        summary=message,
        target=t,
        q0=q0,
    )


def _ik_n3_one(arm, t, q0, objective, G) -> IKResult | None:
    """:func:`ik` for one target, n = 3, an exact objective: Python scalars around one kernel
    call. None where q0 is beyond the limits or the target unreachable (ik's general path
    reports those; it does not solve them).
    """
    c = _one_target(arm)
    point = _reachable_one(c, t, q0)
    if point is None:
        return None
    q = np.empty(3)
    ep = np.empty(2)
    f, terr = _n3.solve_one(
        point[0], point[1], _n3.OBJECTIVE_CODES[objective], q0, _s_grid(G), c.links, c.limits,
        c.base, c.scale, LIMIT_MARGIN, q, ep,
    )  # fmt: skip
    found = f == f  # not NaN
    branch = (1 if q[2] >= 0 else -1) if found else 0
    return _one_result(t, q0, objective, q, f, ep, terr, branch, found, c.limits)


def _ik_general_one(arm, t, q0, objective) -> IKResult | None:
    """:func:`ik` for one target, n >= 4, an exact objective, no progress: one call of the
    compiled solver (:func:`_solve_general`'s single-target case) and the same numpy
    arithmetic for f, p(q) and |p(q) - T| as the batch path (so the same bits), without the
    batch path's arrays of statuses and messages. None where q0 is beyond the limits or the
    target unreachable (ik's general path reports those).
    """
    from . import _chain_ik as ck

    c = _one_target(arm)
    if _reachable_one(c, t, q0) is None:
        return None
    q = np.full((1, arm.n), np.nan)
    found = bool(
        ck.solve_target(
            ck.OBJECTIVE_CODES[objective], c.l, c.b0, c.qmax, c.limits, q0,
            np.ascontiguousarray(t, dtype=float) / c.scale, c.tol / c.scale, q[0],
        )[0]
    )  # fmt: skip
    if not found:
        q[:] = np.nan
        nan2 = np.full(2, np.nan)
        return _one_result(t, q0, objective, q[0], math.nan, nan2, math.nan, 0, False, c.limits)
    f = float(objective_value(objective, q, q0)[0])
    ep = _endpoint(c.links, c.base, q)
    terr = float(np.hypot(ep[:, 0] - t[0], ep[:, 1] - t[1])[0])
    return _one_result(t, q0, objective, q[0], f, ep[0], terr, 0, True, c.limits)


# ik's statuses, indexed by a small integer per target (0 = ok)
_STATUSES = (OK, Status("unreachable"), Status("joint_limits"), Status("singular_jacobian"))
_UNREACHABLE, _JOINT_LIMITS, _SINGULAR = 1, 2, 3
_STATUS_OBJECTS = status_array(list(_STATUSES))


def _endpoint(links, base, q):
    """``kinematics.endpoint`` of q (N, n) without its input checks (q is ik's own)."""
    phi = np.cumsum(q, axis=-1)
    x = base + np.sum(links * np.cos(phi), axis=-1)
    y = np.sum(links * np.sin(phi), axis=-1)
    return np.stack([x, y], axis=-1)


def ik(
    arm: Manipulator,
    target: ArrayLike,
    q0: ArrayLike | None = None,
    objective: str = "min-norm",
    *,
    grid_points: int | None = None,
    progress: Callable[[int, int, int], None] | None = None,
    joint_ranges: ArrayLike | None = None,
    obstacles=None,
    clearance: float | None = None,
) -> IKResult:
    """Inverse kinematics with redundancy resolution from q0 to a target end-point.

    Parameters
    ----------
    arm : Manipulator
    target : array_like, shape (2,) or (N, 2)
        End-point target(s), units of b (any leading batch shape is accepted).
    q0 : array_like, shape (n,), optional
        Initial configuration (rad); default the straight pose ``q = 0``.
    objective : str
        ``"sum-abs"``, ``"max-abs"``, ``"min-norm"`` (default) or ``"linearized"``.
    grid_points : int, optional
        n = 3 only (ignored otherwise): grid points per branch per arc of q1 (default
        :data:`DEFAULT_GRID_POINTS`, at least :data:`MIN_GRID_POINTS`). The optimum does not
        depend on it beyond rounding (see Notes).
    progress : callable, optional
        n >= 4 only (the multi-start solver; never called for n <= 3 or ``"linearized"``):
        ``progress(i_start, n_starts, nit)`` once when each start ends (``nit`` = its Newton
        iterations; the compiled iterations do not call back). With it the targets run one
        after the other instead of over the cores (same answers bit for bit). The starts are
        counted over the whole batch: target j's are ``j m .. j m + m - 1`` of
        ``n_starts = N m``. An
        exception it raises (e.g. KeyboardInterrupt) propagates and stops the solve.
    joint_ranges : array_like, shape (n, 2), optional
        Per-joint ranges ``(lo_i, hi_i)`` (rad) inside the geometric limits: the optimum over
        the configurations within them (:func:`feasible.resolve` without the load-dependent
        constraints, from the optimum under the limits alone, which is kept when it lies
        within the ranges); ``infeasible`` when no configuration reaching the target does,
        naming the ranges in the way. ``"linearized"``: a step landing outside them is
        ``infeasible``.
    obstacles : sequence of obstacles.Circle, Polygon, HalfPlane, optional
        Obstacles the arm's outline must keep clear of by more than ``clearance`` (and then
        the arm must not overlap itself): the optimum over the collision-free configurations,
        as for ``joint_ranges``; ``collision`` when the obstacles alone exclude every
        configuration reaching the target (naming them), ``infeasible`` when they do so
        together with the ranges. q0 itself in collision is ``collision`` for every target.
    clearance : float, optional
        With ``obstacles``: the distance to keep beyond (default 0).

    Returns
    -------
    IKResult

    Raises
    ------
    DualTriangleError
        ``invalid_parameters``: non-finite or badly shaped target / q0, q0 of the wrong length,
        ``|target| / b`` outside the accepted range (docs/conventions.md) and not 0, unknown
        objective, bad ``grid_points``, ``progress`` neither callable nor None.

    Notes
    -----
    Checks run in this order: input, q0 within the limits (else ``joint_limits`` for every
    target), reachability (target in the annulus :func:`workspace_radii` within 1e-12 b, else
    ``unreachable``), then for the exact objectives whether an admissible solution exists
    (else ``joint_limits``); for ``"linearized"``: cond(J(q0) J(q0)^T) <= 1e12 (else
    ``singular_jacobian``, always for n = 1), then whether the step lands inside the limits
    (else ``joint_limits``; its q is still reported). The step's landing point
    ``p(q0 + dq)`` is not the target.

    **n = 3 (global).** The solution set is a curve; it is parametrised by q1 (eq. 7) on the
    arcs where the target is reachable with |q1| < q_lim1 and |q3| < q_lim3 (both computed
    analytically), with one smooth parameter s per arc (``q1 - q1_fold ~ s^2`` at a reach
    fold, so that the sqrt-type fold becomes smooth) and both branches. The optimum of a
    piecewise-smooth function on a curve lies at a kink, at a stationary point of a smooth
    piece or on a boundary: at a root of one of the continuous functions of
    ``_candidate_functions`` (``dq_i``, ``dq_i -+ dq_j``, the tangent ``t = J_1 x J_2``, its
    combinations ``sigma . t`` for every sign pattern sigma (sum-abs) and ``dq . t``
    (min-norm), ``|q_i| - q_lim_i``), or at an arc end. Sign changes on a grid of
    ``grid_points`` per branch per arc bracket the roots. Every cell is examined with proven
    bounds (an upper bound on the curve's length in the cell, Lipschitz constants of the
    objective, of every candidate function and of its derivative along the curve): a cell is
    dropped where the objective provably exceeds the best value found or q2 is provably beyond
    its limit throughout (q1 and q3, monotone on an arc, beyond the limit at both ends also
    drop it); in a kept cell every function is shown to have no root or to be monotone, so
    that a sign change brackets its only root; where the bounds cannot decide, the cell is
    halved. Only past the halving limit (roots rounding cannot separate) does the first
    wave's rule decide: a function with the same sign at both ends of a cell whose derivative
    turns towards zero is split into two brackets at its extremum where the sign flips
    there. Every bracket is refined by the ITP method (superlinear, never slower
    than bisection; a step that rounds onto an end of a bracket a few ulps wide bisects) to
    the resolution of s. The refined points and the best grid points are the candidates; each
    is an exact closed-form solution, so ``|p(q) - target|`` is at rounding level (about
    1e-15 b). The work is compiled (numba, :mod:`dualtriangle._n3`): one target at a time
    with small fixed scratch arrays, a batch spread over every core, each target of a batch
    computed by the same code as alone (the same bits).

    What this guarantees (the global optimum and when it could be missed, ties, accuracy,
    the ill-conditioned zone near the outer reach, the optimum on a limit) is stated once in
    ``docs/conventions.md``, "Solver guarantees". ``q`` solves the problem exactly for a
    target within rounding (about 1e-16 relative) of the given one; near the outer reach the
    solution curve is a loop of size ~ sqrt(eps) for a target ``eps = reach - r`` inside it,
    which is why the optimum is ill-conditioned there. An optimum on a limit costs about
    LIMIT_MARGIN |df/dq_i| (below 1e-12 relative in the tests; more where the curve meets
    the limit at a fold, q3 -> 0, where it grows like sqrt(LIMIT_MARGIN)).

    **n = 1, 2:** closed form (n = 2: the objective picks between the two elbow solutions,
    q2 >= 0 first on ties). **n >= 4:** an O(n) interior-point Newton-KKT solver on the exact
    constraint with an exact active-set finish (:mod:`._chain_ik`), from a fixed set of starts
    (q0 and the best of a scan of exact configurations, eq. 7 for the last two joints). It
    returns the best certified admissible KKT point of those starts, not a certified global
    optimum (docs/conventions.md).
    """
    if not isinstance(arm, Manipulator):
        raise invalid(f"arm must be a Manipulator, got {arm!r}")
    if joint_ranges is not None or obstacles is not None:
        return _ik_in_ranges(
            arm, target, q0, objective, grid_points, progress, joint_ranges, obstacles, clearance
        )
    objective = check_choice("objective", objective, OBJECTIVES, as_list=True)
    T = _check_target(arm, target)
    progress = _check_progress(progress)
    q0 = _check_q0(arm, q0)
    if grid_points is None:
        G = DEFAULT_GRID_POINTS
    else:
        G = check_int("grid_points", grid_points, MIN_GRID_POINTS)
    return _ik_checked(arm, T, q0, objective, G, progress)


def _check_q0(arm: Manipulator, q0) -> np.ndarray:
    """ik's q0: a finite (n,) float array of its own (a copy), the straight pose for None."""
    n = arm.n
    if q0 is None:
        return arm.straight_pose()
    if type(q0) is np.ndarray and q0.dtype == np.float64 and q0.shape == (n,):
        # one configuration as the pipeline passes it: finite iff the sum is (an overflow of
        # finite entries goes the general way, which accepts it)
        if math.isfinite(sum(q0.tolist())):
            return q0.copy()
    q0 = as_finite_array("q0", q0)
    if q0.shape != (n,):
        raise invalid(
            f"q0 must hold {n} joint angles (one per segment), got shape {q0.shape}: "
            f"{np.asarray(q0).tolist()!r}"
        )
    return q0.copy()


@dataclass(frozen=True)
class _Failures:
    """What :func:`_ik_checked`'s failure messages say, copied when the result is made (a
    batch formats its messages on first read: :class:`messages.Deferred`).

    ``rows`` (k,) the failing targets' indices, ``codes`` (k,) their status codes (indices
    into ``_STATUSES``), ``T`` (k, 2) the targets, ``r`` (k,) their distances from joint 1,
    ``q`` (k, n) where the linearized steps land (None for the exact objectives); the
    constant parts of the texts formatted once (q0, the limits, the workspace annulus,
    cond(J(q0) J(q0)^T)).
    """

    rows: np.ndarray
    codes: np.ndarray
    T: np.ndarray
    r: np.ndarray
    q: np.ndarray | None
    q0_text: str
    limits_text: str
    annulus_text: str
    cond: float

    def explain(self, j: int, where: str) -> str:
        """The message of failure j (0 <= j < k), ``where`` naming the target."""
        st = _STATUSES[int(self.codes[j])]
        if st == "unreachable":
            return (
                f"{where} is unreachable: its distance {float(self.r[j]):.17g} from joint 1 "
                f"lies outside {self.annulus_text}"
            )
        if st == "singular_jacobian":
            return (
                f"eq. (16) cannot be evaluated at q0 = {self.q0_text}: cond(J J^T) = "
                f"{self.cond:.3g} > {COND_MAX:g} ({where})"
            )
        if self.q is not None:
            return (
                f"{where}: the linearized step from q0 = {self.q0_text} lands at q = "
                f"{_fmt_list(self.q[j].tolist())}, at or beyond the joint limits "
                f"|q_i| < {self.limits_text}"
            )
        return _joint_limits_message(where, self.limits_text)

    def messages(self, shape: tuple[int, ...]) -> np.ndarray:
        """Every target's message, ``""`` where ok: an object array of the batch ``shape``."""
        out = np.full(int(np.prod(shape)), "", dtype=object)
        T = self.T.tolist()
        for j, k in enumerate(self.rows.tolist()):
            out[k] = self.explain(j, f"target {_fmt_list(T[j])}")
        return out.reshape(shape)


def _ik_checked(
    arm: Manipulator,
    T: np.ndarray,
    q0: np.ndarray,
    objective: str,
    G: int,
    progress: Callable[[int, int, int], None] | None = None,
) -> IKResult:
    """:func:`ik` (no joint ranges, no obstacles) of inputs validated already: T finite
    points (..., 2) in the accepted range (:func:`_check_target`), q0 a finite (n,) float
    array, objective one of :data:`OBJECTIVES`, G a valid ``grid_points``. The pipeline,
    which has validated them by its own checks, calls it directly."""
    single = T.ndim == 1
    batch_shape = T.shape[:-1]
    T = T.reshape(-1, 2)
    n = arm.n
    N = len(T)
    if single and objective != "linearized":
        # one target: Python scalars around one kernel call (same bits as the batch path)
        one = None
        if n == 3:
            one = _ik_n3_one(arm, T[0], q0, objective, G)
        elif n >= 4 and progress is None:
            one = _ik_general_one(arm, T[0], q0, objective)
        if one is not None:
            return one
    limits = arm.joint_limits
    links = arm.link_lengths
    base = float(arm.base_offset)
    tol = REACH_TOL * arm.length_scale
    q = np.full((N, n), np.nan)
    f = np.full(N, np.nan)
    # status per target as an index into _STATUSES (object arrays only at the end)
    code = np.zeros(N, dtype=np.intp)
    message = np.full(N, "", dtype=object)
    deferred = None  # a batch's failure messages, formatted on first read
    summary = ""
    r = rmin = rmax = cond = math.nan
    ep = terr = None

    if not np.all(np.abs(q0) < limits):
        code[:] = _JOINT_LIMITS
        j = int(np.argmax(np.abs(q0) >= limits))
        message[:] = summary = messages.start_beyond_joint_limit(f"q0[{j}]", q0[j], limits[j])
    else:
        total = float(links.sum())
        rmin, rmax = max(0.0, 2.0 * float(links.max()) - total), total
        r = np.hypot(T[:, 0] - base, T[:, 1])
        reach = (r <= rmax + tol) & (r >= rmin - tol)
        all_reach = bool(reach.all())
        if not all_reach:
            code[~reach] = _UNREACHABLE
        idx = slice(None) if all_reach else np.flatnonzero(reach)
        Tr = T[idx]
        if objective == "linearized":
            J = jacobian(arm, q0)
            inv, cond = _jjt_inverse(J)
            if not cond <= COND_MAX:
                code[idx] = _SINGULAR
            else:
                # linearized_step's steps, where they land, their values, p(q) and
                # |p(q) - T|, in one compiled pass
                M = len(Tr)
                qq, ff, inside = np.empty((M, n)), np.empty(M), np.empty(M, dtype=bool)
                ep_l, terr_l = np.empty((M, 2)), np.empty(M)
                p0 = endpoint(arm, q0)  # as linearized_step has it
                _linearized.landings(
                    links, base, limits, q0, J, inv, p0, Tr, qq, ff, inside, ep_l, terr_l
                )
                q[idx] = qq
                f[idx] = ff
                ep = np.full((N, 2), np.nan)
                terr = np.full(N, np.nan)
                ep[idx] = ep_l
                terr[idx] = terr_l
                code[np.flatnonzero(reach)[~inside]] = _JOINT_LIMITS
        else:
            if n == 1:
                qq, ff, found = _solve_n1(arm, Tr, q0, objective)
            elif n == 2:
                qq, ff, found = _solve_n2(arm, Tr, q0, objective)
            elif n == 3:
                qq, ff, found, ep_n3, terr_n3 = _solve_n3(arm, Tr, q0, objective, G, links, limits)
                # p(q) and |p(q) - T| from the kernel, as the single-target path has them
                ep = np.full((N, 2), np.nan)
                terr = np.full(N, np.nan)
                ep[idx] = ep_n3
                terr[idx] = terr_n3
            else:
                qq, ff, found = _solve_general(arm, Tr, q0, objective, tol, progress)
            q[idx] = qq
            f[idx] = ff
            if not found.all():
                code[np.flatnonzero(reach)[~found]] = _JOINT_LIMITS

        bad = np.flatnonzero(code)
        failures = _Failures(
            rows=bad,
            codes=code[bad],
            T=T[bad],
            r=r[bad] if isinstance(r, np.ndarray) else np.full(len(bad), r),
            q=q[bad] if objective == "linearized" else None,
            q0_text=_fmt(q0) if bad.size else "",  # 17 digits per entry: only for a message
            limits_text=_fmt(limits) if bad.size else "",
            annulus_text=f"the workspace annulus [{rmin:.17g}, {rmax:.17g}]" if bad.size else "",
            cond=cond,
        )
        if bad.size:
            k = int(bad[0])
            where = f"target {_fmt(T[k])}" + ("" if single else f" (index {k})")
            summary = failures.explain(0, where)
        if single:
            message[0] = failures.explain(0, f"target {_fmt(T[0])}") if bad.size else ""
        else:
            deferred = messages.Deferred(partial(failures.messages, batch_shape))

    failed = code != 0
    keep_q = ~failed
    if objective == "linearized":
        keep_q |= (code == _JOINT_LIMITS) & np.all(np.isfinite(q), 1)
    q[~keep_q] = np.nan
    f[~keep_q] = np.nan
    if ep is None or terr is None:
        ep = _endpoint(links, base, q)
        # NaN where q is NaN; for "linearized" how far its step lands from the target
        terr = np.hypot(ep[:, 0] - T[:, 0], ep[:, 1] - T[:, 1])
    if n == 3:
        branch = np.where(np.isnan(q[:, 2]), 0, np.where(q[:, 2] >= 0, 1, -1))
    else:
        branch = np.zeros(N, dtype=int)
    success = ~failed
    if single:
        return IKResult(
            q=q[0],
            objective=objective,
            objective_value=float(f[0]),
            endpoint=ep[0],
            target_error=float(terr[0]),
            branch=int(branch[0]),
            success=bool(success[0]),
            status=_STATUSES[code[0]],
            message=str(message[0]),
            summary=summary,
            target=T[0],
            q0=q0,
        )
    return IKResult(
        q=q.reshape((*batch_shape, n)),
        objective=objective,
        objective_value=f.reshape(batch_shape),
        endpoint=ep.reshape((*batch_shape, 2)),
        target_error=terr.reshape(batch_shape),
        branch=branch.reshape(batch_shape),
        success=success.reshape(batch_shape),
        status=_STATUS_OBJECTS[code].reshape(batch_shape),
        message=message.reshape(batch_shape) if deferred is None else deferred,  # type: ignore[arg-type]
        summary=summary,
        target=T.reshape((*batch_shape, 2)),
        q0=q0,
    )


def _ik_in_ranges(
    arm, target, q0, objective, grid_points, progress, joint_ranges, obstacles, clearance
) -> IKResult:
    """:func:`ik` with ``joint_ranges`` / ``obstacles``: the optimum under the limits alone
    where it satisfies them, else :func:`feasible.resolve` (joint limits, ranges, obstacles;
    no load) from it."""
    from . import feasible
    from .constraints import Constraints, collisions, constraint_values, feasible_mask, layout

    cons = Constraints.make(
        arm, joint_ranges=joint_ranges, physical=False, obstacles=obstacles, clearance=clearance
    )
    free = ik(arm, target, q0=q0, objective=objective, grid_points=grid_points, progress=progress)
    single = np.ndim(free.status) == 0
    n = arm.n
    q = np.array(free.q, dtype=float).reshape(-1, n)
    N = q.shape[0]
    T = np.asarray(free.target, dtype=float).reshape(N, 2)
    status = np.array(free.status, dtype=object).reshape(N)
    message = np.array(free.message, dtype=object).reshape(N)
    f = np.array(free.objective_value, dtype=float).reshape(N)
    branch = np.array(free.branch).reshape(N)
    lay = layout(arm, cons)
    zero = np.zeros(2)
    ok = np.flatnonzero(status == OK)
    g, _ = constraint_values(arm, q[ok], zero, cons)
    inside = feasible_mask(g, lay)
    hit = collisions(arm, free.q0, cons) if status.size else []
    if hit and not np.all(status == Status("joint_limits")):
        status[:] = Status("collision")
        message[:] = messages.q0_in_collision(free.q0, hit, cons.clearance)
        q[:] = np.nan
        f[:] = np.nan
        branch[:] = 0
        ok = np.empty(0, dtype=int)
        inside = np.empty(0, dtype=bool)
    lo_s, hi_s = _fmt(cons.joint_lo), _fmt(cons.joint_hi)
    for j in np.flatnonzero(~inside):
        i = int(ok[j])
        where = f"target {_fmt_list(T[i].tolist())}"
        if objective == "linearized":
            status[i] = Status("infeasible")
            message[i] = (
                f"{where}: the linearized step from q0 lands at q = {_fmt_list(q[i].tolist())}, "
                f"outside the joint ranges [{lo_s}, {hi_s}]"
            )
            continue
        out = feasible.resolve(arm, T[i], zero, free.q0, objective, cons, q_free=q[i].copy())
        if out.found:
            q[i] = out.q
            f[i] = out.value
            branch[i] = (1 if out.q[2] >= 0 else -1) if n == 3 else 0
        else:
            status[i] = Status(feasible.blocking_status(out.blocking))
            message[i] = f"{where}: {out.message}"
            q[i] = np.nan
            f[i] = np.nan
            branch[i] = 0
    ep = _endpoint(arm.link_lengths, float(arm.base_offset), q)
    terr = np.hypot(ep[:, 0] - T[:, 0], ep[:, 1] - T[:, 1])
    if objective == "linearized":  # the landing point stays what the step gives
        ep = np.array(free.endpoint, dtype=float).reshape(N, 2)
        terr = np.array(free.target_error, dtype=float).reshape(N)
    failed = np.flatnonzero(status != OK)
    summary = ""
    if failed.size:
        k = int(failed[0])
        # ik's own summary where its failure comes first, else the range failure's message
        summary = (
            free.summary if k not in ok else str(message[k]) + ("" if single else f" (index {k})")
        )
    shape = np.shape(free.status)
    if single:
        return IKResult(
            q=q[0],
            objective=objective,
            objective_value=float(f[0]),
            endpoint=ep[0],
            target_error=float(terr[0]),
            branch=int(branch[0]),
            success=bool(status[0] == OK),
            status=Status(status[0]),
            message=str(message[0]),
            summary=summary,
            target=T[0],
            q0=free.q0,
        )
    return IKResult(
        q=q.reshape((*shape, n)),
        objective=objective,
        objective_value=f.reshape(shape),
        endpoint=ep.reshape((*shape, 2)),
        target_error=terr.reshape(shape),
        branch=branch.reshape(shape),
        success=(status == OK).reshape(shape),
        status=status_array(status).reshape(shape),
        message=message.reshape(shape),
        summary=summary,
        target=T.reshape((*shape, 2)),
        q0=free.q0,
    )
