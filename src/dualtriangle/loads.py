"""The loaded chain: joint torques, total potential, control inputs and the load margin (Sec. III).

An end-point force ``F = (Fx, Fy)`` acts on the chain through its joint torques
``tau = J(q)^T F`` (paper Sec. III, algorithm step 2): ``tau_i`` is the torque of F about
joint i, counter-clockwise positive, acting on the distal side. Segment i is then controlled
with the loaded control law (eq. 5, sign corrected, see :func:`segment.control_law`) with
``m_ext = tau_i`` (step 3).

The paper checks the stability of each segment alone (``M' < 0``). That is not enough for a
chain: a compressive end-point load can buckle a chain whose every segment is stiff. The
whole chain is stable when the Hessian of its total potential

    V(q) = sum_i E_i(q_i; L_i1^0, L_i2^0) - F . p(q)

is positive definite, with ``grad V = -M(q) - tau`` and
``H = diag(K_i(q_i)) - sum_k F_k d^2 p_k / dq^2``.

Inputs are validated before any computation: forces need ``|F| / (k b)`` within the accepted
range or exactly 0, rest lengths ``|L^0| <= 1e6 b`` (the potential is defined for any sign and
any small size), joint torques ``|tau| <= 1e6 k b l`` (``l`` the total link length); ``k b``,
``b`` are the arm's own scales (docs/conventions.md, accepted ranges). Otherwise
``DualTriangleError(code="invalid_parameters")`` naming the input and the range.

Conventions: batch axes first; configurations ``q`` have shape ``(..., n)``, forces
``(..., 2)`` (broadcast against the batch shape of q), chain rest lengths ``(..., n, 2)``
(segment i: ``(L_i1^0, L_i2^0)``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from . import kinematics, messages, segment
from .errors import (
    OK,
    Status,
    as_finite_array,
    check_at_most,
    check_vectors,
    status_array,
)
from .manipulator import Manipulator

__all__ = [
    "ControlInputs",
    "control_inputs",
    "hessian_eigenvalues",
    "joint_torques",
    "load_margin",
    "potential_energy",
    "potential_gradient",
    "potential_hessian",
]

# Relative size below which a generalized eigenvalue of the load pencil counts as zero (see
# load_margin): rounding in H1 is a few ulps of its largest entry.
_PENCIL_RTOL = 64.0 * np.finfo(float).eps


# --------------------------------------------------------------------------------------
# validation helpers


def _force(arm: Manipulator, force) -> np.ndarray:
    """A finite force (..., 2) with ``|F| / (k b)`` in the accepted range or exactly 0."""
    return check_vectors("force", force, arm.force_scale, "k b")


def _chain_rest(arm: Manipulator, rest_lengths) -> np.ndarray:
    """Finite chain rest lengths (..., n, 2) with ``|L^0| <= 1e6 b``.

    Only the upper end of the accepted range applies here: the potential, its gradient and its
    Hessian are defined for rest lengths of any sign, and a scan of the load (as the load
    margin is defined) passes through zero and tiny rest lengths on its way.
    """
    r = as_finite_array("rest_lengths", rest_lengths, shape_tail=(arm.n, 2))
    check_at_most("rest_lengths", r, arm.length_scale, "b")
    return r


def _check_tau(arm: Manipulator, tau) -> None:
    """Joint torques no larger than an accepted force can give on this arm.

    ``|tau_i| <= |F| * (lever arm) <= 1e6 k b * l`` with ``l`` the total link length (the
    largest distance from a joint to the end-point). Small torques are all accepted (a force
    nearly along a lever arm gives a tiny torque), so only the upper end is checked.
    """
    lever = float(np.sum(arm.link_lengths))
    check_at_most("tau", tau, arm.force_scale * lever, "(k b l), l = total link length")


# --------------------------------------------------------------------------------------
# torques, energy, gradient, Hessian


def joint_torques(arm: Manipulator, q: ArrayLike, force: ArrayLike) -> np.ndarray:
    """Joint torques of an end-point force, ``tau = J(q)^T F`` (Sec. III, step 2).

    ``tau_i`` is the moment of F about joint i, CCW positive (the torque F exerts on the
    distal side of joint i); it is also ``d(F . p)/dq_i``, the rate of work of F.

    Parameters
    ----------
    arm : Manipulator
    q : array_like, shape (..., n)
        Configuration (rad).
    force : array_like, shape (..., 2)
        End-point force ``(Fx, Fy)``; broadcasts against the batch shape of q.

    Returns
    -------
    tau : ndarray, shape (..., n)
    """
    q = arm.check_q("q", q)
    F = _force(arm, force)
    return _torques(arm, q, F)


def _torques(arm, q, F):
    J = kinematics.jacobian(arm, q)  # (..., 2, n)
    return np.matmul(F[..., None, :], J)[..., 0, :]


def _per_segment(fn, arm: Manipulator, q, rest):
    """``fn(segment_i, q[..., i], rest[..., i, :])`` for every segment, stacked to (..., n)."""
    return np.stack(
        [fn(s, q[..., i], rest[..., i, :]) for i, s in enumerate(arm.segments)], axis=-1
    )


def _segment_terms(arm: Manipulator, q, rest, *, energy=False, torque=True, stiff=False):
    """Per-segment E_i, M_i, K_i at ``q[..., i]`` with ``rest[..., i, :]``, each (..., n)."""
    wanted = (
        (energy, segment.spring_energy),
        (torque, segment.torque),
        (stiff, segment.stiffness),
    )
    return [_per_segment(fn, arm, q, rest) for flag, fn in wanted if flag]


def potential_energy(
    arm: Manipulator, q: ArrayLike, rest_lengths: ArrayLike, force: ArrayLike = (0.0, 0.0)
) -> np.ndarray:
    """Total potential ``V(q) = sum_i E_i(q_i) - F . p(q)``.

    Parameters
    ----------
    arm : Manipulator
    q : array_like, shape (..., n)
    rest_lengths : array_like, shape (..., n, 2)
        ``(L_i1^0, L_i2^0)`` of every segment.
    force : array_like, shape (..., 2)

    Returns
    -------
    V : ndarray, shape (...)
    """
    q = arm.check_q("q", q)
    rest = _chain_rest(arm, rest_lengths)
    F = _force(arm, force)
    (E,) = _segment_terms(arm, q, rest, energy=True, torque=False)
    return E.sum(axis=-1) - np.sum(F * kinematics.endpoint(arm, q), axis=-1)


def potential_gradient(
    arm: Manipulator, q: ArrayLike, rest_lengths: ArrayLike, force: ArrayLike = (0.0, 0.0)
) -> np.ndarray:
    """Gradient of the total potential, ``dV/dq_i = -M_i(q_i) - tau_i``.

    Zero exactly at an equilibrium of the loaded chain: every spring torque balances the
    torque of the end-point force (``M_i + tau_i = 0``, the segment equilibrium of Sec. II with
    ``M_ext = tau_i``).

    Returns
    -------
    grad : ndarray, shape (..., n)
    """
    q = arm.check_q("q", q)
    rest = _chain_rest(arm, rest_lengths)
    F = _force(arm, force)
    return _gradient(arm, q, rest, F)


def _gradient(arm, q, rest, F):
    (M,) = _segment_terms(arm, q, rest)
    return -M - _torques(arm, q, F)


def potential_hessian(
    arm: Manipulator, q: ArrayLike, rest_lengths: ArrayLike, force: ArrayLike = (0.0, 0.0)
) -> np.ndarray:
    """Hessian of the total potential, ``H = diag(K_i(q_i)) - sum_k F_k d^2 p_k / dq^2``.

    ``K_i = -dM_i/dq_i`` is the segment stiffness; the second term is the geometric
    stiffness of the end-point load (:func:`kinematics.endpoint_hessian`).

    Returns
    -------
    H : ndarray, shape (..., n, n)
    """
    q = arm.check_q("q", q)
    rest = _chain_rest(arm, rest_lengths)
    F = _force(arm, force)
    return _hessian(arm, q, rest, F)


def _hessian(arm, q, rest, F):
    (K,) = _segment_terms(arm, q, rest, torque=False, stiff=True)
    return _diag(K) - _load_geometric(arm, q, F)


def _diag(v):
    n = v.shape[-1]
    return v[..., :, None] * np.eye(n)


def _load_geometric(arm, q, F):
    """``sum_k F_k d^2 p_k / dq^2``, shape (..., n, n)."""
    d2p = kinematics.endpoint_hessian(arm, q)  # (..., 2, n, n)
    return np.sum(F[..., :, None, None] * d2p, axis=-3)


def hessian_eigenvalues(H: ArrayLike) -> np.ndarray:
    """Eigenvalues of symmetric Hessians in ascending order (stable iff the first is > 0).

    Parameters
    ----------
    H : array_like, shape (..., n, n)

    Returns
    -------
    w : ndarray, shape (..., n)
    """
    H = np.asarray(H, dtype=float)
    return np.linalg.eigvalsh(0.5 * (H + np.swapaxes(H, -1, -2)))


# --------------------------------------------------------------------------------------
# control inputs of the chain (Sec. III, algorithm step 3)


@dataclass(frozen=True)
class ControlInputs:
    """Control inputs of every segment for configuration q and joint torques tau.

    Attributes
    ----------
    q, tau : ndarray, shape (..., n)
        The request.
    delta : ndarray, shape (..., n)
        ``Delta_i`` from the loaded control law (eq. 5, sign corrected); NaN for a segment
        whose status is ``joint_limits`` or ``singular_control``.
    rest_lengths : ndarray, shape (..., n, 2)
        ``(L0_i - Delta_i, L0_i + Delta_i)``.
    stiffness : ndarray, shape (..., n)
        Segment stiffness ``K_i`` with those rest lengths.
    segment_status : ndarray of Status, shape (..., n)
        Status of each segment's control law: ``ok``, ``joint_limits``, ``singular_control`` or
        ``nonpositive_rest_length`` (never ``unstable_configuration``: a segment's own
        ``K_i <= 0`` does not fail the chain, whose stability is the Hessian's).
    status : Status or ndarray of Status, shape (...)
        Per configuration (a single configuration, q of shape (n,), gives scalars):
        ``"ok"``, else the first applicable of ``joint_limits``,
        ``singular_control``, ``nonpositive_rest_length`` over its segments (the pipeline's
        order: every control input must exist before its rest lengths are judged).
    success : bool or ndarray of bool, shape (...)
    message : str or ndarray of str, shape (...)
        Per configuration: the explanation of its failure (naming the segment), ``""`` where
        ok.
    summary : str
        The first failure over the batch in the order of the codes above (naming the
        segment, and the configuration's index in a batch), ``""`` when every one is ok.
    """

    q: np.ndarray
    tau: np.ndarray
    delta: np.ndarray
    rest_lengths: np.ndarray
    stiffness: np.ndarray
    segment_status: np.ndarray
    status: Status | np.ndarray
    success: bool | np.ndarray
    message: str | np.ndarray
    summary: str


_CONTROL_ORDER = ("joint_limits", "singular_control", "nonpositive_rest_length")


def control_inputs(arm: Manipulator, q: ArrayLike, tau: ArrayLike) -> ControlInputs:
    """Per-segment control law (eq. 4/5 generalised) with ``m_ext = tau_i``.

    Parameters
    ----------
    arm : Manipulator
    q : array_like, shape (..., n)
        Desired configuration (rad).
    tau : array_like, shape (..., n)
        External joint torques, normally ``joint_torques(arm, q, F)``; each at most what an
        accepted force gives, ``|tau_i| <= 1e6 k b sum(l)`` (total link length ``sum(l)``).

    Returns
    -------
    ControlInputs
        A single configuration (q of shape (n,)) gives ``status`` a str and ``success`` a
        bool; a batch gives arrays. Nothing raises per configuration.
    """
    q = arm.check_q("q", q)
    tau = arm.check_q("tau", tau)
    _check_tau(arm, tau)
    q, tau = np.broadcast_arrays(q, tau)
    # the per-segment verdict K_i <= 0 (segment.control_law's unstable_configuration) is not
    # the chain's: a tensile load can hold a chain with one K_i <= 0, so only the whole-chain
    # Hessian judges stability (docs/conventions.md, Statuses)
    laws = [
        segment._control_law(s, q[..., i], tau[..., i], judge_stability=False)
        for i, s in enumerate(arm.segments)
    ]
    delta = np.stack([c.delta for c in laws], axis=-1)
    rest = np.stack([c.rest_lengths for c in laws], axis=-2)
    K = np.stack([c.stiffness for c in laws], axis=-1)
    seg_status = status_array(np.stack([c.status for c in laws], axis=-1))
    batch = q.shape[:-1]
    status = np.full(batch, OK, dtype=object)
    # fill in reverse priority so the first applicable code wins
    for code in reversed(_CONTROL_ORDER):
        status[np.any(seg_status == code, axis=-1)] = code
    # per configuration: its first failing segment in the order of the codes
    message = np.full(batch, "", dtype=object)
    flat_st = seg_status.reshape(-1, arm.n)
    for j in map(int, np.flatnonzero(status.ravel() != OK)):
        code = status.ravel()[j]
        i = int(np.flatnonzero(flat_st[j] == code)[0])
        message.reshape(-1)[j] = (
            f"segment {i + 1}: {_segment_message(arm, i, code, q, tau, rest, j)}"
        )
    summary = ""
    for code in _CONTROL_ORDER:
        hit = seg_status == code
        if np.any(hit):
            flat = hit.reshape(-1, arm.n)
            j = int(np.flatnonzero(flat.any(axis=-1))[0])
            i = int(np.flatnonzero(flat[j])[0])
            where = "" if not batch else f" (configuration {np.unravel_index(j, batch)})"
            summary = f"segment {i + 1}{where}: {_segment_message(arm, i, code, q, tau, rest, j)}"
            break
    success = status == OK
    return ControlInputs(
        q=q,
        tau=tau,
        delta=delta,
        rest_lengths=rest,
        stiffness=K,
        segment_status=seg_status,
        status=status_array(status) if batch else Status(str(status[()])),
        success=success if batch else bool(success[()]),
        message=message if batch else str(message[()]),
        summary=summary,
    )


def _segment_message(arm, i, code, q, tau, rest, j):
    qi = float(q.reshape(-1, arm.n)[j, i])
    ti = float(tau.reshape(-1, arm.n)[j, i])
    if code == "joint_limits":
        return messages.joint_limit(qi, float(arm.joint_limits[i]))
    if code == "singular_control":
        return messages.singular_control(qi)
    return messages.nonpositive_rest_length(rest.reshape(-1, arm.n, 2)[j, i], qi, ti)


# --------------------------------------------------------------------------------------
# load margin


def _margin_batch(arm: Manipulator, q, F) -> np.ndarray:
    """Load margin for q (..., n), F (..., 2): inf where never, 1.0 where already failing.

    Derivation. Scaling the force by lambda scales tau linearly. The control law is affine
    in tau (M is affine in Delta, :func:`segment.control_law`):
    ``Delta_i(lambda) = D0_i + lambda D1_i`` with ``D0_i = -M_i(q_i; 0) / (dM_i/dDelta)`` (the
    unloaded input, eq. 4) and ``D1_i = -tau_i / (dM_i/dDelta)``. K is affine in Delta too, so
    ``K_i(lambda) = K_i(D0_i) + lambda D1_i dK_i/dDelta`` and the Hessian is affine in lambda:
    ``H(lambda) = H0 + lambda H1`` with ``H0 = diag K_i(D0_i)``,
    ``H1 = diag(D1_i dK_i/dDelta) - sum_k F_k d^2 p_k/dq^2``.

    Stability. H(1) is positive definite (else the margin is 1.0). Along lambda > 1 it stays
    so until an eigenvalue reaches zero, i.e. at the smallest root lambda > 1 of
    ``det(H(1) + (lambda - 1) H1) = 0``. With the symmetric-definite pencil
    ``H1 v = nu H(1) v`` (real nu: the eigenvalues of ``S H1 S`` with ``S = H(1)^(-1/2)``, the
    reduction ``scipy.linalg.eigh(H1, H(1))`` performs with a Cholesky factor, batched here)
    the roots are ``lambda = 1 - 1/nu`` for ``nu < 0``; the first is at the most negative nu.

    Rest lengths ``L0_i -+ Delta_i(lambda)`` reach zero where ``Delta_i(lambda) = +-L0_i``:
    linear roots ``lambda = (+-L0_i - D0_i) / D1_i``; the one above 1 is on the side D1 points
    to.
    """
    n = arm.n
    batch = np.broadcast_shapes(q.shape[:-1], F.shape[:-1])
    q = np.broadcast_to(q, (*batch, n))
    F = np.broadcast_to(F, (*batch, 2))
    segs = arm.segments
    lim = arm.joint_limits
    beyond = np.any(np.abs(q) >= lim, axis=-1)
    qs = np.where(beyond[..., None], 0.0, q)
    tau = _torques(arm, qs, F)
    L0 = np.array([s.L0 for s in segs])
    dM = np.stack([segment.torque_delta_derivative(s, qs[..., i]) for i, s in enumerate(segs)], -1)
    M0 = np.stack(
        [
            segment.torque(s, qs[..., i], segment.rest_lengths_from_delta(s, 0.0))
            for i, s in enumerate(segs)
        ],
        -1,
    )
    dK = np.stack(
        [segment.stiffness_delta_derivative(s, qs[..., i]) for i, s in enumerate(segs)], -1
    )
    K00 = np.stack(
        [
            segment.stiffness(s, qs[..., i], segment.rest_lengths_from_delta(s, 0.0))
            for i, s in enumerate(segs)
        ],
        -1,
    )
    tiny = np.stack([segment.is_singular_control(s, dM[..., i]) for i, s in enumerate(segs)], -1)
    singular = np.any(tiny, axis=-1)  # as segment.control_law decides
    dM = np.where(tiny, 1.0, dM)
    D0 = -M0 / dM
    D1 = -tau / dM
    H0 = _diag(K00 + D0 * dK)
    H1 = _diag(D1 * dK) - _load_geometric(arm, qs, F)
    H_one = H0 + H1
    D_one = D0 + D1

    margin = np.full(batch, np.inf)
    # rest lengths at lambda = 1 must be positive
    rest_bad = np.any(np.abs(D_one) >= L0, axis=-1)
    # stability at lambda = 1 (eigenvalues ascending, stable iff the smallest is > 0)
    w1 = np.linalg.eigvalsh(H_one)
    unstable = w1[..., 0] <= 0.0
    failing = beyond | singular | rest_bad | unstable

    # stability root: reduce the pencil with S = H(1)^(-1/2) (from the eigendecomposition,
    # which unlike a Cholesky factor never fails for a barely positive definite H(1))
    Hs = np.where(failing[..., None, None], np.eye(n), H_one)
    w, V = np.linalg.eigh(Hs)
    S = (V / np.sqrt(w)[..., None, :]) @ np.swapaxes(V, -1, -2)
    C = S @ H1 @ S
    nu = np.linalg.eigvalsh(0.5 * (C + np.swapaxes(C, -1, -2)))
    nu_min = nu[..., 0]
    nu_tol = _PENCIL_RTOL * np.max(np.abs(nu), axis=-1)
    lam_stab = np.where(nu_min < -nu_tol, 1.0 - 1.0 / np.where(nu_min < 0, nu_min, -1.0), np.inf)
    margin = np.minimum(margin, lam_stab)

    # rest-length roots (per segment), only where D1 != 0
    D1s = np.where(D1 == 0.0, 1.0, D1)
    target = np.where(D1 > 0.0, L0, -L0)
    lam_rest = np.where(D1 != 0.0, (target - D0) / D1s, np.inf)
    lam_rest = np.where(lam_rest > 1.0, lam_rest, np.inf)
    margin = np.minimum(margin, np.min(lam_rest, axis=-1))

    margin = np.where(failing, 1.0, margin)
    zero = np.all(F == 0.0, axis=-1)
    return np.where(zero, np.inf, margin)


def load_margin(arm: Manipulator, q: ArrayLike, force: ArrayLike) -> float | np.ndarray | None:
    """Factor by which the end-point force can grow before the chain fails (exact, no bisection).

    lambda = 1 is the given load ``F``; the margin is the first lambda > 1 at which, with the
    configuration q kept and the control inputs recomputed for ``lambda F`` (eq. 5 with
    ``m_ext = lambda tau_i``), the whole chain loses stability (the Hessian of the total
    potential stops being positive definite) or a rest length reaches zero, whichever comes
    first. The Hessian and the rest lengths are affine in lambda, so the margin is the smaller
    of the first generalized eigenvalue of the pencil ``H0 + lambda H1`` above 1 and the
    first linear root of the rest lengths above 1 (see the derivation in the source).

    Parameters
    ----------
    arm : Manipulator
    q : array_like, shape (..., n)
    force : array_like, shape (..., 2)

    Returns
    -------
    margin : float or ndarray of float
        For a single configuration and force a float, for a batch an array: > 1, NaN when
        neither failure ever happens (always for a zero force), and ``1.0`` when the given
        load is itself not acceptable (q at or beyond the joint limits, control singular, a
        rest length not positive, or the chain unstable at lambda = 1: no margin is left).
        Generalized eigenvalues
        below ``64 eps`` times the largest one in magnitude count as zero (margins above about
        ``1e13 / max|nu|``, i.e. rounding noise, are reported as never).
    """
    q = arm.check_q("q", q)
    F = _force(arm, force)
    m = _margin_batch(arm, q, F)
    if m.ndim == 0:
        return float(m) if np.isfinite(m) else math.nan
    return np.where(np.isfinite(m), m, np.nan)
