"""The statics simulator's gradient flow, compiled: one release (:func:`release`) and a batch of
them spread over the cores (:func:`release_batch`, whose loop body is :func:`release`, so a
batch equals the one-by-one answers bit for bit).

The flow is the overdamped release of :mod:`dualtriangle.statics`,

    dq/dt = -grad V(q),    V(q) = sum_i E_i(q_i) - F . p(q)          (eq. 1, Sec. III)

in the arm's own units (the table of :func:`_statics_kernels.segment_table` with
``length=b, stiffness=k``, the force over k b, time over damping / (k b^2)), with the joint
stops as one-sided contacts: a free joint whose step reaches ``|q_i| = q_lim_i`` is held there
(``held``) while the potential presses it into the stop and let go as soon as the pull back
inside exceeds ``_RELEASE_FRACTION`` of the tolerance.

The step: the exact flow of the local quadratic model, corrected to third order
-------------------------------------------------------------------------------
At q, with the free gradient g and the free Hessian ``H = V diag(lambda) V^T`` (cyclic Jacobi,
:func:`_jacobi`), a step of length h starts from the exponential-Euler step

    dq_1 = -V diag(phi(h, lambda_j)) V^T g,    phi(h, lambda) = (1 - exp(-h lambda)) / lambda,

the *exact* solution at time h of the flow of the quadratic model ``g . x + x H x / 2``: each
modal coordinate of the model evolves as ``exp(-h lambda_j)``, for any h. Its only error is
the model's remainder ``r = g(q + dq_1) - g(q) - H dq_1`` (second order in dq): by the
variation-of-constants formula the true flow differs from it by
``-int_0^h exp(-(h - s) H) r(s) ds``. The third-order exponential Rosenbrock method exprb32
(Hochbruck, Ostermann & Schweitzer, SIAM J. Numer. Anal. 47, 2009) takes that integral with r
linear in s: ``dq = dq_1 - 2 h V diag(phi_3(-h lambda_j)) V^T r``, and the correction is the
estimate of the exponential-Euler step's error (fast decaying modes filtered out, unstable
ones amplified as they should be).

Why an accepted step cannot leave the basin the continuous flow is in
--------------------------------------------------------------------------
An implicit-Euler step with a large h is a proximal step: ``q + dq`` minimises
``V(x) + |x - q|^2 / (2 h)``, and where V has negative curvature that minimiser can lie across
a ridge, in another basin; the linearly implicit step ``(I/h + H) dq = -g`` even flips the sign
of an unstable mode's coordinate once ``h |lambda| > 1``. The steps here are bounded instead:

1. *The step is the exact flow of the model, up to a bounded correction*: the factors
   ``exp(-h lambda_j)`` of ``dq_1`` are positive for every mode and every h, so no modal
   coordinate changes sign in it. Near a saddle, where the model holds, the coordinate along
   the unstable direction says on which side of the saddle's stable manifold (the separatrix
   between the two basins, tangent there to the stable eigenspace) the chain is, and the step
   keeps it: it cannot jump across. The correction is at most ``_STEP_TOL`` (2.).
2. *The model holds along the step* (``_STEP_TOL``): the estimated error of ``dq_1`` (the
   correction) must be at most ``_STEP_TOL`` rad (max norm), h adapted to it (it is third
   order in h), so the path follows the continuous one to well within ``_STEP_TOL`` per step;
   a trust region (``_MAX_DISPLACEMENT``) keeps even a step of an unstable mode's exponential
   growth short. In a convex basin the steps grow geometrically: as h -> inf ``dq_1`` becomes
   Newton's step, ``-H^{-1} g``.
3. *The potential decreases*: the trapezoidal estimate ``0.5 (g(q) + g(q + dq)) . dq`` of
   ``V(q + dq) - V(q)`` (exact to third order in dq, without the cancellation of a difference
   of two values of V) must be negative: a step that climbs is refused.

A step that reaches a stop is shortened to land on it (the exponential-Euler part, uncorrected).
A refused step is retried with a smaller h; as h -> 0 the step is the explicit one, ``-h g``,
the steepest-descent direction to first order. The basin is thus decided by a path that
follows the continuous one closely: releases from 1e-6 rad beside a separatrix ended where an
accurate integration of the flow (DOP853 at rtol 1e-13) ends in 20 of 20 trials (two- and
three-segment bistable chains), from 1e-7 rad in 19 of 20 (today's LSODA: 10 of 10 at both, on
the two-segment chain); tests/test_flow.py checks 1e-3 .. 1e-5 rad against the reference.

What a step costs
-----------------
One eigen-decomposition of the free Hessian (:func:`_jacobi_step`: cyclic Jacobi started from
the previous step's eigenbasis, with rotations whose divisions do not wait for each other),
the gradient alone at the exponential-Euler point (:func:`_statics_kernels.chain_gradient`,
the same operations and bits as the full evaluation's gradient: the remainder needs nothing
else) and the gradient and Hessian at the corrected point (the next step's model); a refused
step reuses the decomposition. The paper arm's releases of issue 9's benchmark take about 23
accepted steps (a few refused ones, mostly by the trust region, which cost no evaluation) and
2-3 Newton iterations; the step count is set by ``_STEP_TOL`` (measured, with the trust region
only where the free Hessian is not positive definite: ~15 steps at 1e-4, ~9-12 at 1e-3), which
the regression fixtures (nit and every bit of q) fix as it is. Measured (10k releases of the
benchmark, ~0.7 us per step): the decomposition ~30 % of a release (a cold one, from the
identity, ~220 ns: three sweeps of three rotations, each rotation a dependent chain of square
roots and divisions, latency-bound); libm's sincos / cos of the two evaluations ~24 %.

End of a release (the semantics of ``statics.simulate``)
---------------------------------------------------------
Released at or beyond a limit: no motion (``START_BEYOND``). Released where ``|grad V| <=
g_abs`` (an equilibrium, whatever its stability): it stays, 0 steps. Otherwise the flow runs
until the free gradient is below ``_SETTLE_GRADIENT`` with a positive definite free Hessian,
then a safeguarded Newton polish (:func:`_polish`: steps of at most ``_NEWTON_MAX_STEP``, each
reducing the gradient and staying inside the limits, the Hessian positive definite at every
iterate) goes to rounding level; if the polish cannot finish, the flow itself goes on to
``g_abs`` and a polish without the convexity condition follows. A held joint the polish finds
pulled back is let go and the flow goes on. A chain that ends with held joints still pressed
into their stops is ``AT_STOP`` (q at the stop), unless a Newton polish over every joint finds
the equilibrium just inside the limits (the redundancy resolution's limit points, 1e-14 rad
inside). Flow time beyond ``_T_MAX`` or ``_MAX_STEPS`` step attempts is ``NOT_SETTLED``.

``g_abs = max(gtol, gradient floor)``: the floor is 64 eps times the size of the spring torque
terms and the load's torque that cancel at an equilibrium (the gradient's own rounding; ~1e-13
for ordinary arms, ~1e-8 for rest lengths of 1e6 b).
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import kernel, parallel_kernel, prange
from ._statics_kernels import CC, K1, K2, LINK, QH, chain_gradient, chain_gradient_hessian

__all__ = [
    "AT_STOP",
    "FAILED",
    "NOT_SETTLED",
    "OK",
    "START_BEYOND",
    "release",
    "release_batch",
]

# status codes of a release
OK = 0  # an equilibrium (stable or not: the caller reads the eigenvalues)
START_BEYOND = 1  # released at or beyond a joint limit: no motion
AT_STOP = 2  # at rest against the stops of the joints marked held
NOT_SETTLED = 3  # flow time or step budget exhausted
FAILED = 4  # the potential is not finite along the flow

#: Gradient (k b^2) below which a chain with a positive definite Hessian counts as settled and
#: is handed to the Newton polish.
_SETTLE_GRADIENT = 1e-6
#: Largest Newton step of the polish (rad): the polish only refines, it never moves far.
_NEWTON_MAX_STEP = 1e-2
_MAX_NEWTON = 40
#: Flow time limit (units of damping / (k b^2)); far beyond any settling time of a chain whose
#: smallest Hessian eigenvalue exceeds ~1e-5 k b^2.
_T_MAX = 1e8
#: Step attempts of one release (accepted or not) before it counts as not settled.
_MAX_STEPS = 20000
#: Local error of a flow step (rad, max norm; see the docstring, 2.).
_STEP_TOL = 1e-5
#: Trust region of a flow step (rad, max norm).
_MAX_DISPLACEMENT = 0.05
#: Step control (the error is third order in h, hence the cube roots): after an accepted step
#: h aims at ``_GROWTH_SAFETY^3`` (0.73) of ``_STEP_TOL``, a refused one is retried aiming at
#: ``_RETRY_SAFETY^3`` (0.51) of it. Only the choice of h: every accepted step meets
#: ``_STEP_TOL`` whatever these are.
_GROWTH_SAFETY = 0.9
_RETRY_SAFETY = 0.8
#: First step length (time units) of a release, before the step control adapts it.
_H_START = 1e-2
#: A held joint is let go when the pull back inside exceeds this fraction of g_abs (not 0: a
#: pull at rounding level, as at an equilibrium right at the stop, would chatter).
_RELEASE_FRACTION = 0.1
_EPS = 2.220446049250313e-16
#: Jacobi rotations with ``_SMALL_ANGLE <= |theta| < _SMALL_ANGLE_END`` (theta the cotangent of
#: twice the angle) take a shortcut that gives the general formulas' bits (:func:`_jacobi`):
#: from 2^27 on, ``theta^2 >= 2^54`` absorbs the 1 added to it (half its ulp is >= 2) and
#: ``sqrt(fl(theta^2)) = |theta|`` exactly (IEEE binary, round to nearest); below 2^511
#: ``theta^2`` does not overflow (where it does, the general formulas give tan = 0).
_SMALL_ANGLE = 2.0**27
_SMALL_ANGLE_END = 2.0**511
#: :func:`_jacobi_step`: a rotation with ``|2 a_pr| <= _TINY_ROTATION |a_rr - a_pp|`` is
#: ``tan = a_pr / (a_rr - a_pp)``, cos = 1 exactly (``(2 a_pr)^2`` is below half an ulp of
#: ``(a_rr - a_pp)^2`` from 2^-27 down, with a factor 2 of margin), and its closed forms need
#: ``(a_rr - a_pp)^2 + (2 a_pr)^2`` free of overflow and underflow: the larger term's root within
#: ``_ROTATION_RANGE_LO .. _ROTATION_RANGE_HI`` (else the textbook formulas).
_TINY_ROTATION = 2.0**-28
#: The flow's eigen-decompositions start from the previous step's eigenbasis, and afresh (from
#: the identity) every _WARM_STEPS of them: the basis is a product of rotations, and its
#: departure from orthogonality (rounding, ~eps per decomposition) stays below ~16 eps.
_WARM_STEPS = 16
_ROTATION_RANGE_LO = 2.0**-450
_ROTATION_RANGE_HI = 2.0**450


@kernel
def _gradient_floor(table, rest, fx, fy):
    """64 eps times the size of the terms that cancel in the gradient (module docstring)."""
    n = table.shape[0]
    size = 0.0
    reach = 0.0
    for i in range(n):
        cc = table[i, CC]
        root = math.sqrt(cc)
        term = table[i, K1] * (cc + rest[i, 0] * root) + table[i, K2] * (cc + rest[i, 1] * root)
        size = max(size, term)
        reach += table[i, LINK]
    return 64.0 * _EPS * (size + math.hypot(fx, fy) * reach)


@kernel
def _free_indices(held, idx):
    """Indices of the free joints into idx[:m]; returns m."""
    m = 0
    for i in range(held.shape[0]):
        if not held[i]:
            idx[m] = i
            m += 1
    return m


@kernel
def _free_norm(g, idx, m):
    s = 0.0
    for j in range(m):
        s += g[idx[j]] * g[idx[j]]
    return math.sqrt(s)


@kernel
def _all_finite(g, H):
    n = g.shape[0]
    for i in range(n):
        if not math.isfinite(g[i]):
            return False
        for j in range(n):
            if not math.isfinite(H[i, j]):
                return False
    return True


@kernel
def _cholesky(H, idx, m, shift, L):
    """Factor ``H[idx, idx] + shift I = L L^T`` (m x m, lower); False if not positive definite."""
    for j in range(m):
        s = H[idx[j], idx[j]] + shift
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, m):
            s = H[idx[i], idx[j]]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / d
    return True


@kernel
def _cholesky_solve(L, m, b, x):
    """x[:m] = (L L^T)^{-1} b[:m]."""
    for i in range(m):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * x[k]
        x[i] = s / L[i, i]
    for i in range(m - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, m):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]


@kernel
def _lu_solve(H, idx, m, b, A, x):
    """x[:m] = H[idx, idx]^{-1} b[:m] by Gaussian elimination with partial pivoting (A is work);
    False if a pivot is exactly zero (a singular matrix)."""
    for i in range(m):
        for j in range(m):
            A[i, j] = H[idx[i], idx[j]]
        x[i] = b[i]
    for c in range(m):
        p = c
        for i in range(c + 1, m):
            if abs(A[i, c]) > abs(A[p, c]):
                p = i
        if A[p, c] == 0.0:
            return False
        if p != c:
            for j in range(m):
                tmp = A[c, j]
                A[c, j] = A[p, j]
                A[p, j] = tmp
            tmp = x[c]
            x[c] = x[p]
            x[p] = tmp
        for i in range(c + 1, m):
            f = A[i, c] / A[c, c]
            for j in range(c, m):
                A[i, j] -= f * A[c, j]
            x[i] -= f * x[c]
    for i in range(m - 1, -1, -1):
        s = x[i]
        for j in range(i + 1, m):
            s -= A[i, j] * x[j]
        x[i] = s / A[i, i]
    return True


@kernel
def _release_pulled(held, side, g, g_release):
    """Let go the held joints the potential pulls back inside (side * dV/dq_i > g_release)."""
    any_freed = False
    for i in range(held.shape[0]):
        if held[i] and side[i] * g[i] > g_release:
            held[i] = False
            any_freed = True
    return any_freed


@kernel
def _polish(table, rest, fx, fy, lim, q, held, g_abs, require_convex, g, H):
    """Safeguarded Newton on grad V = 0 over the free joints, q updated in place.

    Each step must be short (``_NEWTON_MAX_STEP``, 2-norm), keep the free joints inside the
    limits and reduce the free gradient; with ``require_convex`` the free Hessian must be
    positive definite at every iterate (the polish then converges to the minimum of the basin
    the flow is in). Iterates until the gradient stops decreasing (rounding level). g and H
    hold the gradient and Hessian at q on entry (the caller has them: not evaluated again) and
    on return. Returns (iterations, converged to g_abs).
    """
    n = q.shape[0]
    idx = np.empty(n, dtype=np.int64)
    m = _free_indices(held, idx)
    # the work arrays in two blocks (an allocation costs ~50 ns, a few percent of a release)
    vectors = np.empty((4, n))
    b, dq, q_new, g_new = vectors[0], vectors[1], vectors[2], vectors[3]
    matrices = np.empty((2, n, n))
    L, H_new = matrices[0], matrices[1]
    gn = _free_norm(g, idx, m)
    it = 0
    while it < _MAX_NEWTON and m > 0:
        for j in range(m):
            b[j] = -g[idx[j]]
        if require_convex:
            if not _cholesky(H, idx, m, 0.0, L):
                break
            _cholesky_solve(L, m, b, dq)
        elif not _lu_solve(H, idx, m, b, L, dq):
            break
        step = 0.0
        finite = True
        for j in range(m):
            if not math.isfinite(dq[j]):
                finite = False
            step += dq[j] * dq[j]
        if not finite or math.sqrt(step) > _NEWTON_MAX_STEP:
            break
        inside = True
        for i in range(n):
            q_new[i] = q[i]
        for j in range(m):
            i = idx[j]
            q_new[i] = q[i] + dq[j]
            if abs(q_new[i]) >= lim[i]:
                inside = False
        if not inside:
            break
        chain_gradient_hessian(table, q_new, rest, fx, fy, g_new, H_new)
        gn_new = _free_norm(g_new, idx, m)
        if not gn_new < gn:
            break
        it += 1
        for i in range(n):  # element by element: a slice assignment checks shapes
            q[i] = q_new[i]
            g[i] = g_new[i]
            for j in range(n):
                H[i, j] = H_new[i, j]
        gn = gn_new
        if gn == 0.0:
            break
    return it, gn <= g_abs


@kernel
def _finish(table, rest, fx, fy, lim, q, held, side, g_abs, g, H):
    """Converged to the tolerance: an equilibrium, or at rest against a stop.

    Held with a force below the tolerance (an equilibrium at the stop, or just inside it: a
    limit point of the redundancy resolution, 1e-14 rad inside): a Newton polish over every
    joint finds it if it lies inside the limits; q, g and H (the gradient and Hessian at q, on
    entry too) are then updated together. Returns (status, Newton iterations).
    """
    n = q.shape[0]
    any_held = False
    pressed_hard = False
    for i in range(n):
        if held[i]:
            any_held = True
            if side[i] * g[i] < -g_abs:
                pressed_hard = True
    if not any_held:
        return OK, 0
    if pressed_hard:
        return AT_STOP, 0
    q_p = q.copy()
    none_held = np.zeros(n, dtype=np.bool_)
    g_p = g.copy()
    H_p = H.copy()
    it, ok = _polish(table, rest, fx, fy, lim, q_p, none_held, g_abs, False, g_p, H_p)
    inside = True
    for i in range(n):
        if not abs(q_p[i]) < lim[i]:
            inside = False
    if ok and inside:
        q[:] = q_p
        g[:] = g_p
        H[:, :] = H_p
        held[:] = False
        return OK, it
    return AT_STOP, 0


@kernel
def _jacobi_planes(H, idx, m, work, pa, pv, lam):
    """:func:`_jacobi` with ``A = work[pa]`` and ``V = work[pv]`` (planes of one (k, n, n) work
    block, indexed in place): every array is an argument, used to the end, and no view is
    taken, so the step pays no reference count for it (a separate call, not inlined: an
    inlined kernel's arguments are copies that numba counts, every step)."""
    for i in range(m):
        for j in range(m):
            work[pa, i, j] = H[idx[i], idx[j]]
            work[pv, i, j] = 1.0 if i == j else 0.0
    for _sweep in range(64):
        off = 0.0
        diag = 0.0
        for i in range(m):
            diag += work[pa, i, i] * work[pa, i, i]
            for j in range(i + 1, m):
                off += work[pa, i, j] * work[pa, i, j]
        # converged when the off-diagonal part is below rounding of the diagonal (each
        # rotation zeroes its entry exactly; the others shrink quadratically per sweep)
        if off <= (_EPS * _EPS) * diag:
            break
        for p in range(m - 1):
            for r in range(p + 1, m):
                apr = work[pa, p, r]
                if apr == 0.0:
                    continue
                app = work[pa, p, p]
                arr = work[pa, r, r]
                theta = (arr - app) / (2.0 * apr)
                sign = 1.0 if theta >= 0.0 else -1.0
                a = abs(theta)
                if _SMALL_ANGLE <= a < _SMALL_ANGLE_END:
                    # the general formulas' own bits, without their two square roots: here
                    # theta^2 + 1 rounds to theta^2, whose square root is |theta| exactly,
                    # and tan^2 + 1 (tan^2 <= 2^-56) rounds to 1 (most of the last sweep)
                    tan = sign / (a + a)
                    cos = 1.0
                    sin = tan
                else:
                    tan = sign / (a + math.sqrt(theta * theta + 1.0))
                    cos = 1.0 / math.sqrt(tan * tan + 1.0)
                    sin = tan * cos
                # A <- J^T A J, entry by entry: A stays exactly symmetric (both triangles get
                # the same products), so each pair is computed once
                for k in range(m):
                    if k != p and k != r:
                        akp = work[pa, k, p]
                        akr = work[pa, k, r]
                        work[pa, k, p] = work[pa, p, k] = cos * akp - sin * akr
                        work[pa, k, r] = work[pa, r, k] = sin * akp + cos * akr
                # the (p, r) block: A J (columns p, r), then J^T of that (rows p, r)
                bpp = cos * app - sin * apr
                bpr = sin * app + cos * apr
                brp = cos * apr - sin * arr
                brr = sin * apr + cos * arr
                work[pa, p, p] = cos * bpp - sin * brp
                work[pa, r, r] = sin * bpr + cos * brr
                work[pa, p, r] = 0.0  # what the rotation makes of it, exactly
                work[pa, r, p] = 0.0
                for k in range(m):
                    vkp = work[pv, k, p]
                    vkr = work[pv, k, r]
                    work[pv, k, p] = cos * vkp - sin * vkr
                    work[pv, k, r] = sin * vkp + cos * vkr
    for i in range(m):
        lam[i] = work[pa, i, i]


@kernel
def _jacobi_step(H, idx, m, work, pa, pv, pw, lam, warm):
    """The step's eigen-decomposition: :func:`_jacobi_planes`'s cyclic sweeps, convergence test
    and update of A and V, with a shorter dependency chain per rotation (the decomposition is
    latency-bound: each rotation waits for the previous one).

    With ``d = a_rr - a_pp``, ``e = 2 a_pr``, ``R = sqrt(d^2 + e^2)`` and ``u = |d| + R``, the
    textbook ``theta = d / e``, ``tan = sign(theta) / (|theta| + sqrt(theta^2 + 1))``,
    ``cos = 1 / sqrt(tan^2 + 1)`` are, multiplied out, ``tan = sign(d) e / u`` and
    ``cos = sqrt(u / (2 R))`` (``1 + tan^2 = 2 R / u``): two square roots and two divisions as
    before, but the two divisions are independent (three on one chain before). No cancellation:
    u is a sum of non-negative numbers and ``u / (2 R)`` lies in [1/2, 1]. For
    ``|e| <= _TINY_ROTATION |d|`` (most of the last sweep) ``fl(d^2 + e^2) = fl(d^2)``, whose
    square root is ``|d|`` exactly, so the formulas give exactly ``tan = e / (2 d)``, cos = 1:
    one division. Outside ``_ROTATION_RANGE`` (d^2 + e^2 could overflow or underflow) the
    textbook formulas are used. Accurate to rounding like :func:`_jacobi` (tests/test_flow.py,
    against LAPACK), not its bits.

    ``warm``: ``work[pv]`` holds on entry the eigenvectors of a nearby matrix of the same free
    joints (the previous step's), and the sweeps start from ``A = V^T H V`` (its upper triangle
    computed, the lower one mirrored: A exactly symmetric, as the update needs; the plane pw
    is work), nearly diagonal already, so they end a sweep earlier; ``V`` ends as that basis
    times the rotations.
    """
    if warm:
        # A = V^T (H V): H V into the plane pw first
        for i in range(m):
            for j in range(m):
                s = 0.0
                for k in range(m):
                    s += H[idx[i], idx[k]] * work[pv, k, j]
                work[pw, i, j] = s
        for i in range(m):
            for j in range(i, m):
                s = 0.0
                for k in range(m):
                    s += work[pv, k, i] * work[pw, k, j]
                work[pa, i, j] = s
                work[pa, j, i] = s
    else:
        for i in range(m):
            for j in range(m):
                work[pa, i, j] = H[idx[i], idx[j]]
                work[pv, i, j] = 1.0 if i == j else 0.0
    for _sweep in range(64):
        off = 0.0
        diag = 0.0
        for i in range(m):
            diag += work[pa, i, i] * work[pa, i, i]
            for j in range(i + 1, m):
                off += work[pa, i, j] * work[pa, i, j]
        if off <= (_EPS * _EPS) * diag:  # as in _jacobi_planes
            break
        for p in range(m - 1):
            for r in range(p + 1, m):
                apr = work[pa, p, r]
                if apr == 0.0:
                    continue
                app = work[pa, p, p]
                arr = work[pa, r, r]
                d = arr - app
                e = apr + apr
                ad = abs(d)
                ae = abs(e)
                if ae <= _TINY_ROTATION * ad and ad < _ROTATION_RANGE_HI:
                    tan = e / (d + d)
                    cos = 1.0
                    sin = tan
                elif _ROTATION_RANGE_LO < max(ad, ae) < _ROTATION_RANGE_HI:
                    R = math.sqrt(d * d + e * e)
                    u = ad + R
                    tan = (e if d >= 0.0 else -e) / u
                    cos = math.sqrt(u / (R + R))
                    sin = tan * cos
                else:
                    theta = d / e
                    a = abs(theta)
                    tan = (1.0 if theta >= 0.0 else -1.0) / (a + math.sqrt(theta * theta + 1.0))
                    cos = 1.0 / math.sqrt(tan * tan + 1.0)
                    sin = tan * cos
                # the update of _jacobi_planes, statement for statement
                for k in range(m):
                    if k != p and k != r:
                        akp = work[pa, k, p]
                        akr = work[pa, k, r]
                        work[pa, k, p] = work[pa, p, k] = cos * akp - sin * akr
                        work[pa, k, r] = work[pa, r, k] = sin * akp + cos * akr
                bpp = cos * app - sin * apr
                bpr = sin * app + cos * apr
                brp = cos * apr - sin * arr
                brr = sin * apr + cos * arr
                work[pa, p, p] = cos * bpp - sin * brp
                work[pa, r, r] = sin * bpr + cos * brr
                work[pa, p, r] = 0.0
                work[pa, r, p] = 0.0
                for k in range(m):
                    vkp = work[pv, k, p]
                    vkr = work[pv, k, r]
                    work[pv, k, p] = cos * vkp - sin * vkr
                    work[pv, k, r] = sin * vkp + cos * vkr
    for i in range(m):
        lam[i] = work[pa, i, i]


@kernel
def _jacobi(H, idx, m, A, lam, V):
    """Eigen-decomposition ``H[idx, idx] = V diag(lam) V^T`` (m x m) by cyclic Jacobi
    rotations (A is work): accurate to rounding for the small symmetric matrices of a chain.

    H must be exactly symmetric (the chain's Hessians are: both triangles are written with the
    same number): a rotation then keeps A exactly symmetric, so each entry pair is computed
    once, with the bits of the whole-matrix update ``A J``, then ``J^T (A J)``
    (tests/test_flow.py checks them against that update written out in plain Python).

    The rotations are :func:`_jacobi_planes`'s (the kernel the flow calls), here on a work
    block of its own whose planes are copied out to A and V (m x m).
    """
    n = A.shape[0]
    work = np.empty((2, n, n))
    _jacobi_planes(H, idx, m, work, 0, 1, lam)
    for i in range(m):
        for j in range(m):
            A[i, j] = work[0, i, j]
            V[i, j] = work[1, i, j]


@kernel
def _eigenvalues(H, eig, work, pa, pv):
    """The eigenvalues of the whole (n, n) H into eig, ascending (Jacobi, then sorted; the
    planes pa and pv of ``work`` (k, n, n) are work)."""
    n = H.shape[0]
    idx = np.arange(n)
    _jacobi_planes(H, idx, n, work, pa, pv, eig)
    for i in range(1, n):  # insertion sort: n is small
        x = eig[i]
        j = i - 1
        while j >= 0 and eig[j] > x:
            eig[j + 1] = eig[j]
            j -= 1
        eig[j + 1] = x


@kernel
def _phi(h, lam):
    """``(1 - exp(-h lam)) / lam``: the time integral over [0, h] of the mode's decay
    (``h`` at lam = 0; grows like exp(h |lam|) for an unstable mode), and ``expm1(-h lam)``
    for :func:`_phi3` (NaN where |h lam| < 1e-8: not computed, and not needed there)."""
    x = h * lam
    if abs(x) < 1e-8:
        return h * (1.0 - 0.5 * x), math.nan
    e = math.expm1(-x)
    return -e / lam, e


@kernel
def _phi3(z, expm1_z):
    """``(exp(z) - 1 - z - z^2 / 2) / z^3`` (1/6 at z = 0), by its series for small |z|;
    ``expm1_z`` is ``expm1(z)`` (from :func:`_phi`, the same argument: ``-h lam``), used
    where |z| >= 0.1."""
    if abs(z) < 0.1:
        return 1.0 / 6.0 + z * (1.0 / 24.0 + z * (1.0 / 120.0 + z * (1.0 / 720.0 + z / 5040.0)))
    return (expm1_z - z - 0.5 * z * z) / (z * z * z)


@kernel
def _flow(table, rest, fx, fy, lim, q, held, g_abs, g, H):
    """The flow from q (in place) to where the chain settles; returns (status, nit, t, gn).

    ``g`` (n,) and ``H`` (n, n) hold the gradient and Hessian at q on entry, and at the end
    point on return.
    """
    n = q.shape[0]
    # idx[:m]: the free joints; idx[n:n + m_basis]: those of the eigenbasis in V
    idx = np.empty(2 * n, dtype=np.int64)
    # the work arrays in two blocks (an allocation costs ~50 ns, a few percent of a release)
    vectors = np.zeros((11, n))
    side = vectors[0]  # of a held joint: +1 at its upper stop, -1 at its lower one
    g_t = vectors[1]  # the gradient at the trial point
    lam = vectors[2]  # eigenvalues of the free Hessian
    c = vectors[3]  # modal coordinates of the gradient
    c_r = vectors[4]  # modal coordinates of the correction
    ph = vectors[5]  # phi(h, lam_j)
    em = vectors[6]  # expm1(-h lam_j), shared by phi and phi3
    w = vectors[7]  # the model's remainder
    dq = vectors[8]
    q_t = vectors[9]
    link_cos = vectors[10]  # work of chain_gradient
    matrices = np.empty((4, n, n))
    H_t = matrices[0]  # the Hessian at the trial point
    L = matrices[1]  # Cholesky factor
    # matrices[2]: Jacobi work (passed whole with its plane numbers: no view, no count)
    V = matrices[3]  # eigenvectors of the free Hessian
    g_release = _RELEASE_FRACTION * g_abs
    nit = 0
    steps = 0
    t = 0.0
    h = _H_START
    settling = True  # phase 1: flow until settled, then Newton; phase 2: flow to g_abs
    m_basis = -1  # V holds no eigenbasis yet
    basis_age = 0  # decompositions since V was last started from the identity
    while True:
        if not _all_finite(g, H):
            return FAILED, nit, t, math.nan
        _release_pulled(held, side, g, g_release)
        m = _free_indices(held, idx)
        gn = _free_norm(g, idx, m)
        if settling and gn <= _SETTLE_GRADIENT and _cholesky(H, idx, m, 0.0, L):
            it, ok = _polish(table, rest, fx, fy, lim, q, held, g_abs, True, g, H)
            nit += it
            if ok:
                if _release_pulled(held, side, g, g_release):
                    continue  # a held joint is pulled off its stop: flow on from here
                status, it2 = _finish(table, rest, fx, fy, lim, q, held, side, g_abs, g, H)
                return status, nit + it2, t, gn
            # the polish could not finish (e.g. a nearly singular Hessian): the flow itself
            # goes down to the tolerance from where the polish got to
            settling = False
            continue
        if gn <= g_abs:
            # converged by the flow itself (e.g. along the stable manifold of a saddle)
            it, _ok = _polish(table, rest, fx, fy, lim, q, held, g_abs, False, g, H)
            nit += it
            if _release_pulled(held, side, g, g_release):
                continue
            status, it2 = _finish(table, rest, fx, fy, lim, q, held, side, g_abs, g, H)
            return status, nit + it2, t, gn
        if t >= _T_MAX or steps >= _MAX_STEPS:
            return NOT_SETTLED, nit, t, gn
        # the exact flow of the quadratic model at q, in the eigenbasis of the free Hessian:
        # modal coordinates c_j of the gradient, dq = -V diag(phi(h, lam)) c
        # warm-started from the previous step's eigenbasis if it is one of the same free
        # joints, started afresh every _WARM_STEPS decompositions (rounding in V accumulates)
        warm = m == m_basis and basis_age < _WARM_STEPS
        for j in range(m):
            if warm and idx[n + j] != idx[j]:
                warm = False
            idx[n + j] = idx[j]
        m_basis = m
        basis_age = basis_age + 1 if warm else 1
        _jacobi_step(H, idx, m, matrices, 2, 3, 1, lam, warm)
        for j in range(m):
            s = 0.0
            for i in range(m):
                s += V[i, j] * g[idx[i]]
            c[j] = s
        # one accepted step (module docstring: conditions 1-3)
        while steps < _MAX_STEPS:
            steps += 1
            for j in range(m):
                ph[j], em[j] = _phi(h, lam[j])
            big = 0.0
            for i in range(m):
                s = 0.0
                for j in range(m):
                    s -= V[i, j] * (ph[j] * c[j])
                dq[i] = s
                big = max(big, abs(s))
            if not big <= _MAX_DISPLACEMENT:  # the trust region (inf / NaN: far outside it)
                h *= 0.5 * _MAX_DISPLACEMENT / big if math.isfinite(big) else 0.125
                continue
            # a free joint reaching its stop: the step is shortened to land on it exactly
            frac = 1.0
            hit = -1
            for j in range(m):
                i = idx[j]
                if abs(q[i] + dq[j]) >= lim[i]:
                    sgn = 1.0 if dq[j] > 0.0 else -1.0
                    a = (sgn * lim[i] - q[i]) / dq[j]
                    if a < frac:
                        frac = a
                        hit = i
            for i in range(n):
                q_t[i] = q[i]
            for j in range(m):
                dq[j] *= frac
                q_t[idx[j]] = q[idx[j]] + dq[j]
            if hit >= 0:
                q_t[hit] = lim[hit] if q_t[hit] > 0.0 else -lim[hit]
                for j in range(m):
                    if idx[j] == hit:
                        dq[j] = q_t[hit] - q[hit]
            if hit >= 0:
                # the step ends here (uncorrected): the Hessian too, for the next step
                chain_gradient_hessian(table, q_t, rest, fx, fy, g_t, H_t)
            else:
                # only the remainder's gradient: the corrected point is evaluated below
                chain_gradient(table, q_t, rest, fx, fy, g_t, link_cos)
            # 2. local error: the model's remainder r = g(q + dq) - g(q) - H dq drives the
            # deviation from the true flow; the third-order exponential Rosenbrock step
            # (exprb32) corrects the exponential-Euler one by -2 h V diag(phi3) V^T r, which is
            # also the estimate of the latter's error
            for j in range(m):
                i = idx[j]
                r = g_t[i] - g[i]
                for k in range(m):
                    r -= H[i, idx[k]] * dq[k]
                w[j] = r
            for j in range(m):
                s = 0.0
                for k in range(m):
                    s += V[k, j] * w[k]
                c_r[j] = 2.0 * h * _phi3(-h * lam[j], em[j]) * s
            err = 0.0
            for i in range(m):
                s = 0.0
                for j in range(m):
                    s += V[i, j] * c_r[j]
                if hit < 0:
                    dq[i] -= s
                err = max(err, abs(s))
            if not err <= _STEP_TOL:  # (NaN refused too)
                h *= max(0.1, min(0.5, _RETRY_SAFETY * np.cbrt(_STEP_TOL / err)))
                continue
            if hit < 0:
                inside = True
                for j in range(m):
                    q_t[idx[j]] = q[idx[j]] + dq[j]
                    if not abs(q_t[idx[j]]) < lim[idx[j]]:
                        inside = False
                if not inside:
                    h *= 0.5
                    continue
                chain_gradient_hessian(table, q_t, rest, fx, fy, g_t, H_t)
            # 3. the potential decreases (trapezoidal rule on the gradient)
            dV = 0.0
            for j in range(m):
                i = idx[j]
                dV += 0.5 * (g[i] + g_t[i]) * dq[j]
            if not dV < 0.0:
                h *= 0.5
                continue
            # accepted
            nit += 1
            t += h * frac
            for i in range(n):  # element by element: a slice assignment checks shapes
                q[i] = q_t[i]
                g[i] = g_t[i]
                for j in range(n):
                    H[i, j] = H_t[i, j]
            if hit >= 0:
                held[hit] = True
                side[hit] = 1.0 if q[hit] > 0.0 else -1.0
            growth = _GROWTH_SAFETY * np.cbrt(_STEP_TOL / err) if err > 0.0 else 4.0
            h *= max(1.0, min(4.0, growth))
            break


@kernel
def release(table, links, base, rest, fx, fy, q_start, gtol, q, held, eig, grad, p):
    """One release of the chain from ``q_start``; returns ``(status, nit, t, gn, g_abs)``.

    Outputs in place: ``q`` (n,) the end point, ``held`` (n,) bool the joints at rest against
    their stops (for ``AT_STOP``), ``eig`` (n,) the eigenvalues of the Hessian at q
    (ascending, by Jacobi rotations: no LAPACK call to compile), ``grad`` (n,) the gradient
    there, ``p`` (2,) the end-point (eq. 6: ``base`` + the sum of ``links``, the arm's link
    lengths in its own units, along the angles ``q_1 + ... + q_j``). ``t`` is the flow time,
    ``gn`` the free gradient norm where the flow ended, ``g_abs`` the tolerance used (gtol or
    the gradient floor).
    """
    n = q_start.shape[0]
    lim = np.empty(n)
    matrices = np.empty((3, n, n))  # one allocation: H, then the work of _eigenvalues
    H = matrices[0]
    for i in range(n):
        lim[i] = table[i, QH]
        q[i] = q_start[i]
        held[i] = False
    g_abs = max(gtol, _gradient_floor(table, rest, fx, fy))
    inside = True
    for i in range(n):
        if not abs(q[i]) < lim[i]:
            inside = False
    status = OK
    nit = 0
    t = 0.0
    gn = 0.0
    if not inside:
        status = START_BEYOND
    else:
        chain_gradient_hessian(table, q, rest, fx, fy, grad, H)
        s = 0.0
        for i in range(n):
            s += grad[i] * grad[i]
        gn = math.sqrt(s)
        if not gn <= g_abs:  # released exactly at an equilibrium, it stays there
            # grad and H: at the end point on return
            status, nit, t, gn = _flow(table, rest, fx, fy, lim, q, held, g_abs, grad, H)
    if not inside:
        chain_gradient_hessian(table, q, rest, fx, fy, grad, H)
    if _all_finite(grad, H):
        _eigenvalues(H, eig, matrices, 1, 2)
    else:
        eig[:] = math.nan
    phi = 0.0
    x = 0.0
    y = 0.0
    for j in range(n):
        phi += q[j]
        x += links[j] * math.cos(phi)
        y += links[j] * math.sin(phi)
    p[0] = base + x
    p[1] = y
    return status, nit, t, gn, g_abs


@kernel
def release_rows(
    lo, hi, table, links, base, rest, force, q_start, gtol, q, held, eig, grad, p, status, nit,
    t, gn, g_abs,
):  # fmt: skip
    """:func:`release` of rows lo..hi: rest (N, n, 2), force (N, 2), q_start (N, n); outputs
    q, held, eig, grad (N, n), p (N, 2) and status, nit, t, gn, g_abs (N,)."""
    for k in range(lo, hi):
        s, it, tk, gk, ga = release(
            table,
            links,
            base,
            rest[k],
            force[k, 0],
            force[k, 1],
            q_start[k],
            gtol,
            q[k],
            held[k],
            eig[k],
            grad[k],
            p[k],
        )
        status[k] = s
        nit[k] = it
        t[k] = tk
        gn[k] = gk
        g_abs[k] = ga


@parallel_kernel
def release_batch(
    chunks, table, links, base, rest, force, q_start, gtol, q, held, eig, grad, p, status, nit,
    t, gn, g_abs,
):  # fmt: skip
    """:func:`release_rows` of every row, in ``chunks`` slices spread over the cores (the same
    per-row release, so the same answers as one thread)."""
    N = rest.shape[0]
    for c in prange(chunks):
        release_rows(
            c * N // chunks, (c + 1) * N // chunks, table, links, base, rest, force, q_start,
            gtol, q, held, eig, grad, p, status, nit, t, gn, g_abs,
        )  # fmt: skip
