"""Kinematics of the serial chain: positions, Jacobian, closed-form inverse kinematics (eq. 6-9).

Frames: the base frame has x along the straight arm and y to its left (CCW positive angles);
joint i sits at ``P_i``, the link after joint i points along ``phi_i = q_1 + ... + q_i``.
All functions take configurations of shape ``(..., n)`` (batch axes first) and check their
input the same way: ``arm`` must be a :class:`Manipulator` and ``q`` must be numeric with
last axis n, else :class:`DualTriangleError` (``invalid_parameters``) names the expected
shape. Entries of ``q`` may be NaN (the package's "absent" value, e.g. the q of a failed IK
target) and give NaN; infinite entries are invalid. Angles outside the joint limits are
accepted (kinematics is geometry only).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .errors import as_finite_array, check_arm, check_real, check_vectors, invalid, short_repr
from .manipulator import Manipulator

__all__ = [
    "endpoint",
    "endpoint_hessian",
    "ik_given_q1",
    "jacobian",
    "joint_positions",
    "spring_attachment_points",
    "triangle_corners",
]


def _check_q(arm, q, name: str = "q") -> np.ndarray:
    """``q`` as a float array of shape (..., n): numeric, last axis n, no infinite entry."""
    check_arm(arm)
    check_real(name, q)
    try:
        arr = np.asarray(q, dtype=float)
    except (TypeError, ValueError):
        raise invalid(
            f"{name} must be numeric joint angles (rad) of shape (..., {arm.n}), "
            f"got {short_repr(q)}"
        ) from None
    if arr.ndim == 0 or arr.shape[-1] != arm.n:
        raise invalid(
            f"{name} must have {arm.n} joint angle{'s' if arm.n != 1 else ''} (one per segment), "
            f"shape (..., {arm.n}), got shape {arr.shape}: {short_repr(q)}"
        )
    if np.isinf(arr).any():
        raise invalid(f"{name} must be finite (NaN marks an absent value), got {short_repr(q)}")
    return arr


def _angles(q):
    return np.cumsum(q, axis=-1)


def joint_positions(arm: Manipulator, q: ArrayLike) -> np.ndarray:
    """Positions of the n joints.

    Parameters
    ----------
    arm : Manipulator
    q : array_like, shape (..., n)
        Joint angles (rad), real; NaN entries give NaN (every function here takes ``arm``
        and ``q`` alike).

    Returns
    -------
    P : ndarray, shape (..., n, 2)
        ``P_1 = (b1(1), 0)``, ``P_{i+1} = P_i + l_i (cos phi_i, sin phi_i)``.

    Raises
    ------
    DualTriangleError
        ``invalid_parameters`` (every function here alike): ``arm`` not a Manipulator, ``q``
        not real numbers, its last axis not n ("q must have 3 joint angles (one per
        segment), shape (..., 3), got shape (2,): [0.1, 0.2]"), or an infinite entry.
    """
    q = _check_q(arm, q)
    phi = _angles(q)
    l = arm.link_lengths
    steps = l[:-1, None] * np.stack([np.cos(phi[..., :-1]), np.sin(phi[..., :-1])], axis=-1)
    P1 = np.broadcast_to(np.array([arm.base_offset, 0.0]), (*phi.shape[:-1], 1, 2))
    return np.concatenate([P1, P1 + np.cumsum(steps, axis=-2)], axis=-2)


def endpoint(arm: Manipulator, q: ArrayLike) -> np.ndarray:
    """End-point p(q): midpoint of the last distal triangle's base (eq. 6 for n = 3).

    ``arm`` and ``q`` (shape (..., n)) as in :func:`joint_positions`.

    Returns
    -------
    p : ndarray, shape (..., 2)
    """
    q = _check_q(arm, q)
    phi = _angles(q)
    l = arm.link_lengths
    x = arm.base_offset + np.sum(l * np.cos(phi), axis=-1)
    y = np.sum(l * np.sin(phi), axis=-1)
    return np.stack([x, y], axis=-1)


def jacobian(arm: Manipulator, q: ArrayLike) -> np.ndarray:
    """Analytic Jacobian ``dp/dq`` (eq. 9 generalised to n).

    ``J[:, i] = sum_{j >= i} l_j (-sin phi_j, cos phi_j)``.

    ``arm`` and ``q`` (shape (..., n)) as in :func:`joint_positions`.

    Returns
    -------
    J : ndarray, shape (..., 2, n)
    """
    q = _check_q(arm, q)
    phi = _angles(q)
    l = arm.link_lengths
    # reverse cumulative sums: column i collects links j >= i
    cx = np.flip(np.cumsum(np.flip(-l * np.sin(phi), -1), -1), -1)
    cy = np.flip(np.cumsum(np.flip(l * np.cos(phi), -1), -1), -1)
    return np.stack([cx, cy], axis=-2)


def endpoint_hessian(arm: Manipulator, q: ArrayLike) -> np.ndarray:
    """Second derivatives of the end-point, ``d^2 p / dq_a dq_b``.

    ``= -sum_{j >= max(a, b)} l_j (cos phi_j, sin phi_j)``.

    ``arm`` and ``q`` (shape (..., n)) as in :func:`joint_positions`.

    Returns
    -------
    H : ndarray, shape (..., 2, n, n)
    """
    q = _check_q(arm, q)
    phi = _angles(q)
    l = arm.link_lengths
    n = arm.n
    tail = -np.flip(
        np.cumsum(np.flip(l * np.stack([np.cos(phi), np.sin(phi)], axis=-2), -1), -1), -1
    )
    idx = np.maximum.outer(np.arange(n), np.arange(n))
    return tail[..., idx]


def triangle_corners(arm: Manipulator, q: ArrayLike) -> np.ndarray:
    """Corners of every triangle, for drawing and for the spring lengths.

    ``arm`` and ``q`` (shape (..., n)) as in :func:`joint_positions`.

    Returns
    -------
    corners : ndarray, shape (..., n, 2, 3, 2)
        ``[..., i, t, c, :]``: segment i, triangle t (0 proximal, 1 distal), corner c
        (0 apex = joint i, 1 the +y base corner, 2 the -y base corner), xy.
    """
    q = _check_q(arm, q)
    phi = _angles(q)
    phi_prev = np.concatenate([np.zeros((*phi.shape[:-1], 1)), phi[..., :-1]], axis=-1)
    P = joint_positions(arm, q)  # (..., n, 2)
    segs = arm.segments
    a1 = np.array([s.a1 for s in segs])
    b1 = np.array([s.b1 for s in segs])
    a2 = np.array([s.a2 for s in segs])
    b2 = np.array([s.b2 for s in segs])

    def place(angle, u, v):
        c, s = np.cos(angle), np.sin(angle)
        return np.stack([c * u - s * v, s * u + c * v], axis=-1)

    prox_p = P + place(phi_prev, -b1, a1)
    prox_m = P + place(phi_prev, -b1, -a1)
    dist_p = P + place(phi, b2, a2)
    dist_m = P + place(phi, b2, -a2)
    prox = np.stack([P, prox_p, prox_m], axis=-2)
    dist = np.stack([P, dist_p, dist_m], axis=-2)
    return np.stack([prox, dist], axis=-3)


def spring_attachment_points(arm: Manipulator, q: ArrayLike) -> np.ndarray:
    """End points of every spring.

    ``arm`` and ``q`` (shape (..., n)) as in :func:`joint_positions`.

    Returns
    -------
    ends : ndarray, shape (..., n, 2, 2, 2)
        ``[..., i, s, e, :]``: segment i, spring s (0: spring 1 on the +y corners, 1: spring 2
        on the -y corners), end e (0 on the proximal triangle, 1 on the distal one), xy.
    """
    c = triangle_corners(arm, q)  # checks arm and q
    s1 = np.stack([c[..., 0, 1, :], c[..., 1, 1, :]], axis=-2)
    s2 = np.stack([c[..., 0, 2, :], c[..., 1, 2, :]], axis=-2)
    return np.stack([s1, s2], axis=-3)


def _wrap(angle):
    """Wrap to (-pi, pi]."""
    return np.pi - np.mod(np.pi - angle, 2.0 * np.pi)


def _check_ik_given_q1(arm, target, q1, branch):
    check_arm(arm)
    if arm.n != 3:
        raise invalid(
            f"ik_given_q1 needs a 3-segment arm (eq. 7), got {arm.n} "
            f"segment{'s' if arm.n != 1 else ''}"
        )
    t = check_vectors("target", check_real("target", target), arm.length_scale, "b")
    a = as_finite_array("q1", check_real("q1", q1))
    br = as_finite_array("branch", check_real("branch", branch))
    if not np.all((br == 1.0) | (br == -1.0)):
        raise invalid(f"branch must be +1 or -1 (the sign of q3), got {short_repr(branch)}")
    try:
        np.broadcast_shapes(t.shape[:-1], a.shape, br.shape)
    except ValueError:
        raise invalid(
            f"target (shape (..., 2)), q1 and branch must broadcast over the batch: target "
            f"has batch shape {t.shape[:-1]}, q1 shape {a.shape}, branch shape {br.shape}"
        ) from None
    return t, a, br


def ik_given_q1(arm: Manipulator, target, q1, branch) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form inverse kinematics of a 3-segment chain for a given q1 (eq. 7).

    Given q1, joint 2 is fixed and joints 2-3 form a two-link arm with links ``l2, l3``:
    ``C3 = (d^2 - l2^2 - l3^2) / (2 l2 l3)``, ``S3 = branch * sqrt(1 - C3^2)``,
    ``q3 = atan2(S3, C3)``, ``q2 = atan2(v_y, v_x) - atan2(l3 S3, l2 + l3 C3) - q1`` with
    ``v`` from joint 2 to the target. For the paper's arm (l2 = 2b, l3 = b) ``C3 =
    ((x - b - 2bC1)^2 + (y - 2bS1)^2 - 5b^2) / 4b^2`` as printed; the printed q2 lost the
    parentheses of its atan arguments, and atan2 keeps the quadrant.

    Parameters
    ----------
    arm : Manipulator
        Must have 3 segments.
    target : array_like, shape (..., 2)
    q1 : array_like, shape (...)
    branch : array_like of +1 / -1, shape (...)
        +1 for ``q3 >= 0``, -1 for ``q3 <= 0``.

    Returns
    -------
    q : ndarray, shape (..., 3)
        q2 wrapped to (-pi, pi]; C3 is clipped to [-1, 1].
    residual : ndarray, shape (...)
        ``|C3| - 1`` where positive (the target is out of reach of joints 2-3 for this q1),
        else 0.

    Raises
    ------
    DualTriangleError
        ``invalid_parameters`` when ``arm`` is not a 3-segment :class:`Manipulator`, when
        ``target`` is not of shape (..., 2), not finite or ``|target| / b`` is outside the
        accepted range, when ``q1`` is not finite, when ``branch`` holds anything but +1 and
        -1, or when the batch shapes of the three do not broadcast.
    """
    target, q1, branch = _check_ik_given_q1(arm, target, q1, branch)
    l1, l2, l3 = arm.link_lengths
    vx = target[..., 0] - arm.base_offset - l1 * np.cos(q1)
    vy = target[..., 1] - l1 * np.sin(q1)
    C3 = (vx * vx + vy * vy - l2 * l2 - l3 * l3) / (2.0 * l2 * l3)
    residual = np.maximum(np.abs(C3) - 1.0, 0.0)
    C3 = np.clip(C3, -1.0, 1.0)
    S3 = np.where(branch >= 0, 1.0, -1.0) * np.sqrt(1.0 - C3 * C3)
    q3 = np.arctan2(S3, C3)
    q2 = _wrap(np.arctan2(vy, vx) - np.arctan2(l3 * S3, l2 + l3 * C3) - q1)
    q1b, q2b, q3b = np.broadcast_arrays(q1, q2, q3)
    return np.stack([q1b, q2b, q3b], axis=-1), residual
