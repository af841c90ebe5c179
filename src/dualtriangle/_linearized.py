"""Compiled bookkeeping of the paper's linearised step, eq. (16), over a batch (issue 9).

:func:`dualtriangle.redundancy.linearized_step` gives ``dq`` for every target (numpy: a few
whole-array passes); what :func:`dualtriangle.redundancy.ik` reports about each step, where it
lands ``q = q0 + dq``, ``sum dq^2``, whether ``|q_i| < q_lim_i`` for every joint, the landing
point ``p(q)`` (eq. 6) and its distance from the target, is one pass per target here. In
numpy those are a dozen passes over (N, n) arrays, each reducing along the short joint axis,
which cost several times the step itself.

Every sum runs over the joints in order (``((a_1 + a_2) + a_3) + ...``), as numpy's
``sum(axis=-1)`` does for fewer than 8 joints, so for n < 8 the numbers equal those of the
numpy passes they replace bit for bit (where libm's cos, sin and hypot are numpy's: measured
on this project's machines).
"""

from __future__ import annotations

import math

from ._jit import PARALLEL_MIN_ROWS, kernel, parallel_chunks, parallel_kernel, prange

__all__ = ["landings"]


@kernel
def _landing_rows(lo, hi, links, base, limits, q0, J, inv, p0, T, q, f, inside, ep, terr):
    n = q0.shape[0]
    for j in range(lo, hi):
        # (J J^T)^-1 dp, then J^T of it, as linearized_step writes them
        dx = T[j, 0] - p0[0]
        dy = T[j, 1] - p0[1]
        lam_x = dx * inv[0, 0] + dy * inv[0, 1]
        lam_y = dx * inv[1, 0] + dy * inv[1, 1]
        phi = 0.0
        x = 0.0
        y = 0.0
        s = 0.0
        ok = True
        for i in range(n):
            dqi = lam_x * J[0, i] + lam_y * J[1, i]
            qi = q0[i] + dqi
            q[j, i] = qi
            s += dqi * dqi
            ok = ok and abs(qi) < limits[i]
            phi += qi
            x += links[i] * math.cos(phi)
            y += links[i] * math.sin(phi)
        f[j] = s
        inside[j] = ok
        ep[j, 0] = base + x
        ep[j, 1] = y
        terr[j] = math.hypot(ep[j, 0] - T[j, 0], y - T[j, 1])


@parallel_kernel
def _landing_parallel(chunks, links, base, limits, q0, J, inv, p0, T, q, f, inside, ep, terr):
    N = T.shape[0]
    for c in prange(chunks):
        lo, hi = c * N // chunks, (c + 1) * N // chunks
        _landing_rows(lo, hi, links, base, limits, q0, J, inv, p0, T, q, f, inside, ep, terr)


def landings(links, base, limits, q0, J, inv, p0, T, q, f, inside, ep, terr) -> None:
    """The steps eq. (16) from ``q0`` (n,) to the targets ``T`` (N, 2) and where they land,
    into the outputs.

    Parameters
    ----------
    links, limits : ndarray, shape (n,)
        Link lengths and joint limits (rad) of the arm.
    base : float
        Joint 1's x coordinate (the base offset).
    q0 : ndarray, shape (n,)
    J : ndarray, shape (2, n)
        The Jacobian at q0 (eq. 9).
    inv : ndarray, shape (2, 2)
        ``(J J^T)^-1``.
    p0 : ndarray, shape (2,)
        ``p(q0)``.
    T : ndarray, shape (N, 2)
        The targets.
    q : ndarray, shape (N, n)
        Out: ``q0 + dq``.
    f : ndarray, shape (N,)
        Out: ``sum_i dq_i^2``.
    inside : ndarray of bool, shape (N,)
        Out: ``|q_i| < limits_i`` for every joint.
    ep : ndarray, shape (N, 2)
        Out: ``p(q)`` (eq. 6).
    terr : ndarray, shape (N,)
        Out: ``|p(q) - T|``.
    """
    N = T.shape[0]
    if N < PARALLEL_MIN_ROWS:
        _landing_rows(0, N, links, base, limits, q0, J, inv, p0, T, q, f, inside, ep, terr)
    else:
        _landing_parallel(
            parallel_chunks(N), links, base, limits, q0, J, inv, p0, T, q, f, inside, ep, terr
        )
