"""Compiled potential of the chain: one segment's spring terms, the whole chain's gradient and
Hessian (eq. 1, its derivatives, and the load term of Sec. III), for the compiled solvers.

The formulas are those of :mod:`dualtriangle.segment` (``_Spring``, ``_torque_of``,
``_stiffness_of``), written for one float: with the fold distances ``d_1 = q_lim - q``,
``d_2 = q_lim + q`` of the exact geometry (``theta_i = pi - d_i``; docs/conventions.md,
departure 15), ``u_i = 2 sqrt(c1 c2) sin(d_i / 2)``,

    L_i = hypot(c1 - c2, u_i),             g_i = c1 c2 sin(theta_i) / L_i = -dL_i/dtheta_i,
    B_i = -d^2 L_i / dtheta_i^2 = u_i rho_i^3 / 4 - c1 c2 cos(d_i) ((c1 - c2) / L_i)^2 / L_i,

with ``rho_i = u_i / L_i``; for equal triangles (c1 - c2 = 0 exactly) ``L_i = |u_i|``,
``g_i = sqrt(c1 c2) cos(d_i / 2)``, ``B_i = u_i / 4``. Then (rest lengths ``r_i``)

    M = k1 g1 (L1 - r1) - k2 g2 (L2 - r2)                 (eq. 1, CCW positive)
    K = -dM/dq = k1 (c1 c2 cos d1 + r1 B1) + k2 (c1 c2 cos d2 + r2 B2)
    dM/dDelta = k1 g1 + k2 g2,   dK/dDelta = k2 B2 - k1 B1   (r1 = L0 - Delta, r2 = L0 + Delta)

and for the chain, with ``phi_j = q_1 + ... + q_j``, ``U_i = sum_{j >= i} l_j cos phi_j``,
``W_i = sum_{j >= i} l_j sin phi_j``:

    tau_i = -Fx W_i + Fy U_i                 (J^T F, eq. 9 generalised)
    dV/dq_i = -M_i - tau_i
    d^2V/dq_a dq_b = K_a [a = b] + Fx U_m + Fy W_m,   m = max(a, b).

Units: whatever the caller's table is in (:func:`segment_table` scales lengths by ``length``
and stiffnesses by ``stiffness``; the statics simulator works in the arm's own units b and k).
"""

from __future__ import annotations

import math

import numpy as np

from . import segment
from ._jit import inlined_kernel, kernel
from .manipulator import Manipulator

__all__ = [
    "CC",
    "DC",
    "K1",
    "K2",
    "L0",
    "LINK",
    "LO",
    "QH",
    "TABLE_COLUMNS",
    "chain_gradient",
    "chain_gradient_hessian",
    "segment_springs",
    "segment_table",
    "segment_terms",
    "segment_torque",
    "spring",
    "spring_force",
]

#: Columns of the per-segment table of :func:`segment_table` (one row per segment).
QH = 0  # float joint limit q_lim (Segment.joint_limit)
LO = 1  # exact q_lim minus QH (a few 1e-16 rad; segment._exact_constants)
DC = 2  # c1 - c2 without cancellation (0.0 exactly for equal triangles)
CC = 3  # c1 c2
K1 = 4  # spring stiffnesses
K2 = 5
L0 = 6  # nominal rest length (Delta = 0)
LINK = 7  # link length of the segment (joint i to joint i + 1)
TABLE_COLUMNS = 8


def segment_table(arm: Manipulator, length: float = 1.0, stiffness: float = 1.0) -> np.ndarray:
    """Per-segment constants of ``arm`` for the kernels, shape (n, TABLE_COLUMNS).

    Lengths are divided by ``length`` and spring stiffnesses by ``stiffness`` (so
    ``length=arm.length_scale, stiffness=arm.stiffness_scale`` gives the arm's own units).
    """
    rows = []
    for seg, link in zip(arm.segments, arm.link_lengths, strict=True):
        lo, dc = segment._exact_constants(seg.a1, seg.b1, seg.a2, seg.b2)
        rows.append(
            (
                seg.joint_limit,
                lo,
                dc / length,
                (seg.c1 / length) * (seg.c2 / length),
                seg.k1 / stiffness,
                seg.k2 / stiffness,
                seg.L0 / length,
                float(link) / length,
            )
        )
    return np.array(rows, dtype=float).reshape(arm.n, TABLE_COLUMNS)


@kernel
def spring_force(d, dc, cc):
    """``(L, g, u)`` of one spring at fold distance d: the length and the force factor that the
    gradient needs, and ``u`` for :func:`spring` (see the module docstring)."""
    rc = math.sqrt(cc)
    h = 0.5 * d
    u = 2.0 * rc * math.sin(h)
    if dc == 0.0:
        return abs(u), rc * math.cos(h), u
    L = math.hypot(dc, u)  # >= |dc| > 0
    return L, rc * math.cos(h) * (u / L), u


@kernel
def spring(d, dc, cc):
    """``(L, g, B, cos d)`` of one spring at fold distance d (see the module docstring).

    L and g are :func:`spring_force`'s (the same operations, so a gradient computed without
    the Hessian, :func:`chain_gradient`, has the same bits)."""
    L, g, u = spring_force(d, dc, cc)
    cosd = math.cos(d)
    if dc == 0.0:
        return L, g, 0.25 * u, cosd
    rho = u / L
    ratio = dc / L
    B = 0.25 * u * (rho * rho * rho) - cc * cosd * (ratio * ratio) / L
    return L, g, B, cosd


# segment_terms and segment_torque are inlined into their callers: called per segment at every
# evaluation of the chain (each step of the statics flow), a separate call adjusts the reference
# count of the table it is passed, measured as ~7 % of a release (_jit.inlined_kernel: the same
# bits)
@inlined_kernel
def segment_springs(table, i, q):
    """``(L, g, B, cos d)`` of both springs of segment ``i`` of ``table`` at angle q
    (:func:`spring`); they depend on the angle alone, so terms at several rest lengths can share
    one evaluation (``_stages.control_law``)."""
    qh = table[i, QH]
    lo = table[i, LO]
    dc = table[i, DC]
    cc = table[i, CC]
    # qh - q is exact (Sterbenz) for q within a factor 2 of qh: d keeps every digit there
    L1, g1, B1, cos1 = spring((qh - q) + lo, dc, cc)
    L2, g2, B2, cos2 = spring((qh + q) + lo, dc, cc)
    return L1, g1, B1, cos1, L2, g2, B2, cos2


@inlined_kernel
def segment_terms(table, i, q, r1, r2):
    """``(M, K, dM/dDelta, dK/dDelta)`` of segment ``i`` of ``table`` at angle q, rest r1, r2."""
    L1, g1, B1, cos1, L2, g2, B2, cos2 = segment_springs(table, i, q)
    cc = table[i, CC]
    k1 = table[i, K1]
    k2 = table[i, K2]
    M = k1 * g1 * (L1 - r1) - k2 * g2 * (L2 - r2)
    K = k1 * (cc * cos1 + r1 * B1) + k2 * (cc * cos2 + r2 * B2)
    return M, K, k1 * g1 + k2 * g2, k2 * B2 - k1 * B1


@inlined_kernel
def segment_torque(table, i, q, r1, r2):
    """``M`` of segment ``i`` of ``table`` at angle q, rest r1, r2: :func:`segment_terms`'s
    first value by the same operations, without the stiffness terms."""
    qh = table[i, QH]
    lo = table[i, LO]
    dc = table[i, DC]
    cc = table[i, CC]
    L1, g1, _ = spring_force((qh - q) + lo, dc, cc)
    L2, g2, _ = spring_force((qh + q) + lo, dc, cc)
    return table[i, K1] * g1 * (L1 - r1) - table[i, K2] * g2 * (L2 - r2)


@kernel
def chain_gradient(table, q, rest, fx, fy, grad, link_cos):
    """The gradient (n,) of :func:`chain_gradient_hessian`, bit for bit, without the Hessian.

    ``link_cos`` (n,) is work (it ends holding ``l_j cos phi_j``); ``grad`` and ``link_cos``
    share no memory with ``q``, ``rest`` or ``table``.
    """
    n = q.shape[0]
    phi = 0.0
    for j in range(n):
        phi += q[j]
        link_cos[j] = table[j, LINK] * math.cos(phi)
        grad[j] = table[j, LINK] * math.sin(phi)
    U = 0.0
    W = 0.0
    for m in range(n - 1, -1, -1):
        U += link_cos[m]
        W += grad[m]
        M = segment_torque(table, m, q[m], rest[m, 0], rest[m, 1])
        grad[m] = -M - (-fx * W + fy * U)


@kernel
def chain_gradient_hessian(table, q, rest, fx, fy, grad, hess):
    """Gradient (n,) and Hessian (n, n) of ``V = sum_i E_i - F . p`` at q, written in place.

    ``rest`` is (n, 2); ``grad`` and ``hess`` are outputs of shape (n,) and (n, n), sharing no
    memory with ``q``, ``rest`` or ``table`` (they hold intermediate terms during the call).
    """
    n = q.shape[0]
    # U_i, W_i accumulated from the tip: sums over j >= i of l_j (cos, sin) phi_j. The terms
    # l_j cos phi_j and l_j sin phi_j wait in hess[j, j] and grad[j] (no allocation per call):
    # step m of the loop below reads them before it writes them and writes no other diagonal
    # or gradient entry
    phi = 0.0
    for j in range(n):
        phi += q[j]
        hess[j, j] = table[j, LINK] * math.cos(phi)
        grad[j] = table[j, LINK] * math.sin(phi)
    U = 0.0
    W = 0.0
    for m in range(n - 1, -1, -1):
        U += hess[m, m]
        W += grad[m]
        M, K, _, _ = segment_terms(table, m, q[m], rest[m, 0], rest[m, 1])
        grad[m] = -M - (-fx * W + fy * U)
        # the load term of every entry whose larger index is m: row m from column m on, and
        # column m above it
        load = fx * U + fy * W
        for j in range(m):
            hess[j, m] = load
            hess[m, j] = load
        hess[m, m] = load + K
