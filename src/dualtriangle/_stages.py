"""Compiled stages of :func:`pipeline.solve` after the IK (paper Sec. III, steps 2-3, and the
checks the paper only asserts), for any number of segments n.

Per target, in the pipeline's order (the first failure is the target's status):

1. joint torques ``tau = J(q)^T F`` (step 2): ``tau_i = -Fx W_i + Fy U_i`` with
   ``U_i = sum_{j >= i} l_j cos phi_j``, ``W_i = sum_{j >= i} l_j sin phi_j`` (eq. 9
   generalised);
2. the control law per segment (step 3, eq. 5 sign corrected, ``M_ext = tau_i``): M is affine
   in Delta, so ``Delta_i = -(tau_i + M_i(q_i; 0)) / (dM_i/dDelta)`` and the rest lengths are
   ``(L0 - Delta_i, L0 + Delta_i)``; a segment at or beyond its joint limit is
   ``joint_limits``, one with ``|dM/dDelta| <= segment.singular_control_threshold`` is
   ``singular_control``, one with a rest length <= 0 ``nonpositive_rest_length`` (over the
   segments in this order of the codes, as :func:`segment.control_law` decides per segment),
   and torques or rest lengths that are not finite numbers are ``singular_control`` too;
3. whole-chain stability: the eigenvalues of the Hessian of the total potential
   (the one of :func:`_statics_kernels.chain_gradient_hessian`, from the segments'
   stiffnesses at hand), ``unstable_configuration`` when one is
   not finite or the smallest is <= 0;
4. the exact load margin of :func:`load_margin_one` (a figure, never a failure); with
   rest-length bounds ``[L_min, L_max]`` (:func:`after_ik_bounded`, :func:`load_margin_bounded`,
   the ``lmin, lmax`` arguments of the batch functions) "lost" is also a rest length leaving
   them. The kernels without the bounds are the bounded ones at ``0, inf``: bit for bit the
   margin of before the bounds.

The kernels return integer codes (``CODE_*``) and the numbers; the pipeline and
:mod:`loads` turn the codes of the failing targets alone into statuses and messages. A batch
kernel runs the per-target function in its ``prange`` loop, so batch answers equal the
one-by-one answers bit for bit.

Eigenvalues (:func:`symmetric_eigen`) are computed by the cyclic Jacobi method, written here,
for the small matrices of short chains (n <= 4: faster than a LAPACK call from a kernel, and
every eigenvalue to high relative accuracy), and by LAPACK for longer chains.
"""

from __future__ import annotations

import math

import numpy as np

from . import segment
from ._jit import (
    PARALLEL_MIN_ROWS,
    inlined_kernel,
    kernel,
    parallel_chunks,
    parallel_kernel,
    prange,
)
from ._statics_kernels import (
    CC,
    K1,
    K2,
    L0,
    LINK,
    QH,
    chain_gradient_hessian,
    segment_springs,
    segment_table,
    segment_terms,
)
from .manipulator import Manipulator

__all__ = [
    "CODE_JOINT_LIMITS",
    "CODE_NONFINITE_CONTROL",
    "CODE_NONFINITE_HESSIAN",
    "CODE_NONPOSITIVE_REST",
    "CODE_OK",
    "CODE_SINGULAR_CONTROL",
    "CODE_UNSTABLE",
    "PARALLEL_MIN_ROWS",
    "PENCIL_RTOL",
    "Tables",
    "after_ik",
    "after_ik_batch",
    "after_ik_bounded",
    "control_law_batch",
    "delta_bound",
    "delta_bounds",
    "eigenvalues_batch",
    "gradient_hessian_batch",
    "load_margin_batch",
    "load_margin_bounded",
    "load_margin_one",
    "symmetric_eigen",
    "tables",
    "torques",
    "torques_batch",
]

# Codes of a segment's control law (per segment) and of a target (the first failure).
CODE_OK = 0
CODE_JOINT_LIMITS = 1  # |q_i| >= q_lim (Segment.joint_limit): joint_limits
CODE_SINGULAR_CONTROL = 2  # |dM/dDelta| at or below the threshold: singular_control
CODE_NONPOSITIVE_REST = 3  # a rest length L0 -+ Delta <= 0: nonpositive_rest_length
CODE_NONFINITE_CONTROL = 4  # tau or a rest length not a finite number: singular_control
CODE_NONFINITE_HESSIAN = 5  # a Hessian eigenvalue not finite: unstable_configuration
CODE_UNSTABLE = 6  # smallest Hessian eigenvalue <= 0: unstable_configuration

#: Relative size below which a generalized eigenvalue of the load pencil counts as zero (see
#: :func:`load_margin_one`): rounding in H1 is a few ulps of its largest entry.
PENCIL_RTOL = 64.0 * np.finfo(float).eps

# Symmetric eigenvalues: the cyclic Jacobi method written here up to this n (for n = 3 about
# half the time of a LAPACK call from a kernel, 0.4 us against 0.8 us), LAPACK's
# (numpy.linalg.eigvalsh / eigh in the kernel) above it, where Jacobi's O(n^3) per sweep
# loses (7x slower at n = 30, 20x at n = 100); the two are equal at n = 4-6.
_JACOBI_MAX_N = 4
# Jacobi: an off-diagonal entry is negligible once |a_pq| <= eps sqrt(|a_pp| |a_qq|)
# (the relative criterion of Demmel and Veselic, which keeps every eigenvalue to high
# relative accuracy); cyclic Jacobi converges quadratically, so the sweep cap is never met
# for finite input (a handful of sweeps for the n <= _JACOBI_MAX_N it runs on).
_JACOBI_EPS = np.finfo(float).eps
_JACOBI_MAX_SWEEPS = 60


class Tables:
    """The per-arm constants of the kernels (built once per arm, :func:`tables`).

    Attributes
    ----------
    table : ndarray, shape (n, TABLE_COLUMNS)
        :func:`_statics_kernels.segment_table` in the arm's absolute units.
    singular : ndarray, shape (n,)
        :func:`segment.singular_control_threshold` of every segment.
    limits : ndarray, shape (n,)
        ``Manipulator.joint_limits``.
    eq2_failure : int
        Index of the first segment failing eq. (2) (:func:`segment.satisfies_monotonicity`),
        -1 when none does.
    """

    __slots__ = ("arm", "eq2_failure", "limits", "singular", "table")

    def __init__(self, arm: Manipulator):
        self.arm = arm
        self.table = segment_table(arm)
        self.limits = arm.joint_limits
        self.singular = np.array([segment.singular_control_threshold(s) for s in arm.segments])
        bad = [i for i, s in enumerate(arm.segments) if not segment.satisfies_monotonicity(s)]
        self.eq2_failure = bad[0] if bad else -1


_TABLES: dict[int, Tables] = {}
_TABLES_KEPT = 64


def tables(arm: Manipulator) -> Tables:
    """The :class:`Tables` of ``arm``, computed once per arm object (the last 64 are kept)."""
    t = _TABLES.get(id(arm))
    if t is not None and t.arm is arm:
        return t
    t = Tables(arm)
    if len(_TABLES) >= _TABLES_KEPT:
        _TABLES.pop(next(iter(_TABLES)))
    _TABLES[id(arm)] = t
    return t


# --------------------------------------------------------------------------------------
# torques and the control law


# columns of a segment's unloaded terms (Delta = 0: rest lengths L0, L0) at its angle, written
# by control_law and read by the load margin
T_M0 = 0  # M_i(q_i; 0)
T_K0 = 1  # K_i(q_i; 0)
T_DM = 2  # dM_i/dDelta
T_DK = 3  # dK_i/dDelta
TERMS = 4


@inlined_kernel
def link_terms(table, q, cphi, sphi):
    """``l_j cos phi_j`` and ``l_j sin phi_j`` (n,) with ``phi_j = q_1 + ... + q_j``."""
    phi = 0.0
    for j in range(q.shape[0]):
        phi += q[j]
        cphi[j] = table[j, LINK] * math.cos(phi)
        sphi[j] = table[j, LINK] * math.sin(phi)


@inlined_kernel
def _torques_from_links(cphi, sphi, fx, fy, tau):
    U = 0.0
    W = 0.0
    for i in range(cphi.shape[0] - 1, -1, -1):  # U_i, W_i: sums over j >= i, from the tip
        U += cphi[i]
        W += sphi[i]
        tau[i] = -fx * W + fy * U


@kernel
def torques(table, q, fx, fy, tau):
    """``tau = J(q)^T F`` into ``tau`` (n,): ``tau_i = -Fx W_i + Fy U_i`` (Sec. III step 2)."""
    n = q.shape[0]
    cphi = np.empty(n)
    sphi = np.empty(n)
    link_terms(table, q, cphi, sphi)
    _torques_from_links(cphi, sphi, fx, fy, tau)


@inlined_kernel
def _hessian_from_stiffness(cphi, sphi, fx, fy, stiff, H):
    """``H_ab = K_a [a = b] + Fx U_m + Fy W_m``, ``m = max(a, b)``, into H (n, n): the Hessian
    of :func:`_statics_kernels.chain_gradient_hessian` (the same operations) from the
    segments' stiffnesses ``stiff`` (n,)."""
    U = 0.0
    W = 0.0
    for m in range(cphi.shape[0] - 1, -1, -1):
        U += cphi[m]
        W += sphi[m]
        load = fx * U + fy * W
        for j in range(m):
            H[j, m] = load
            H[m, j] = load
        H[m, m] = load + stiff[m]


@inlined_kernel
def _segment_stiffness(table, i, B1, cos1, B2, cos2, r1, r2):
    """K of :func:`_statics_kernels.segment_terms` (its operations) from the springs'
    ``B, cos d`` (:func:`_statics_kernels.segment_springs`) at rest lengths r1, r2."""
    cc = table[i, CC]
    return table[i, K1] * (cc * cos1 + r1 * B1) + table[i, K2] * (cc * cos2 + r2 * B2)


@inlined_kernel
def control_law(table, singular, q, tau, delta, rest, stiff, seg_code, unloaded):
    """Eq. (5) for every segment with ``M_ext = tau_i``; returns ``(code, segment)``.

    Writes ``delta`` (n,), ``rest`` (n, 2), ``stiff`` (n,) (K_i with those rest lengths),
    ``unloaded`` (n, TERMS) (the T_* columns at Delta = 0) and ``seg_code`` (n,) (CODE_OK,
    CODE_JOINT_LIMITS, CODE_SINGULAR_CONTROL or CODE_NONPOSITIVE_REST per segment; the
    numbers of the first two are NaN). The returned
    code is the first of joint_limits, singular_control, nonpositive_rest_length present
    among the segments (the order of the codes, not of the segments), with the first segment
    that has it; ``(CODE_OK, -1)`` when every segment is ok.

    The terms are :func:`_statics_kernels.segment_terms`'s at ``(L0, L0)`` and its K at the
    rest lengths found, bit for bit, from one evaluation of the two springs per segment.
    """
    n = q.shape[0]
    for i in range(n):
        qi = q[i]
        l0 = table[i, L0]
        beyond = abs(qi) >= table[i, QH]
        qs = 0.0 if beyond else qi  # the formulas are evaluated inside the limits only
        L1, g1, B1, cos1, L2, g2, B2, cos2 = segment_springs(table, i, qs)
        k1 = table[i, K1]
        k2 = table[i, K2]
        # segment_terms(table, i, qs, l0, l0), its operations
        M0 = k1 * g1 * (L1 - l0) - k2 * g2 * (L2 - l0)
        K0 = _segment_stiffness(table, i, B1, cos1, B2, cos2, l0, l0)
        dM = k1 * g1 + k2 * g2
        dK = k2 * B2 - k1 * B1
        unloaded[i, T_M0] = M0
        unloaded[i, T_K0] = K0
        unloaded[i, T_DM] = dM
        unloaded[i, T_DK] = dK
        is_singular = abs(dM) <= singular[i] and not beyond
        # M(q; Delta) = M(q; 0) + Delta dM/dDelta, and M + tau_i = 0 (eq. 5, sign corrected)
        d = -(tau[i] + M0) / (1.0 if is_singular else dM)
        r1 = l0 - d
        r2 = l0 + d
        if beyond or is_singular:
            seg_code[i] = CODE_JOINT_LIMITS if beyond else CODE_SINGULAR_CONTROL
            delta[i] = np.nan
            rest[i, 0] = np.nan
            rest[i, 1] = np.nan
            stiff[i] = np.nan
            continue
        seg_code[i] = CODE_NONPOSITIVE_REST if (r1 <= 0.0 or r2 <= 0.0) else CODE_OK
        delta[i] = d
        rest[i, 0] = r1
        rest[i, 1] = r2
        stiff[i] = _segment_stiffness(table, i, B1, cos1, B2, cos2, r1, r2)
    for code in (CODE_JOINT_LIMITS, CODE_SINGULAR_CONTROL, CODE_NONPOSITIVE_REST):
        for i in range(n):
            if seg_code[i] == code:
                return code, i
    return CODE_OK, -1


# --------------------------------------------------------------------------------------
# symmetric eigenvalues


@kernel
def symmetric_eigen(A, w, V, vectors):
    """Eigenvalues of the symmetric ``A`` (n, n) ascending into ``w`` (n,): cyclic Jacobi for
    ``n <= _JACOBI_MAX_N``, LAPACK above.

    ``A`` is overwritten. With ``vectors`` True the orthonormal eigenvectors are the columns
    of ``V`` (n, n), in the order of ``w``; else ``V`` is not touched. Only the upper triangle
    of ``A`` is read. A matrix with an entry that is not finite gives NaN everywhere (LAPACK
    is never called with one).
    """
    n = A.shape[0]
    for p in range(n):
        for q in range(p, n):
            if not math.isfinite(A[p, q]):
                w[:] = np.nan
                if vectors:
                    V[:, :] = np.nan
                return
    for p in range(n):
        for q in range(p):
            A[p, q] = A[q, p]
    if n > _JACOBI_MAX_N:
        if vectors:
            lapack_w, lapack_V = np.linalg.eigh(A)
            V[:, :] = lapack_V
        else:
            lapack_w = np.linalg.eigvalsh(A)
        w[:] = lapack_w
        return
    if vectors:
        for p in range(n):
            for q in range(n):
                V[p, q] = 1.0 if p == q else 0.0
    for _ in range(_JACOBI_MAX_SWEEPS):
        rotated = False
        for p in range(n - 1):
            for q in range(p + 1, n):
                apq = A[p, q]
                if apq == 0.0:
                    continue
                app = A[p, p]
                aqq = A[q, q]
                if abs(apq) <= _JACOBI_EPS * math.sqrt(abs(app)) * math.sqrt(abs(aqq)):
                    A[p, q] = 0.0
                    A[q, p] = 0.0
                    continue
                rotated = True
                # the rotation that zeroes a_pq: t = tan of its angle, the smaller root of
                # t^2 + 2 theta t - 1 = 0 (Rutishauser's formulas)
                theta = (aqq - app) / (2.0 * apq)
                if abs(theta) > 1e150:  # theta^2 would overflow: t = 1 / (2 theta)
                    t = 0.5 / theta
                else:
                    t = math.copysign(1.0, theta) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                A[p, p] = app - t * apq
                A[q, q] = aqq + t * apq
                A[p, q] = 0.0
                A[q, p] = 0.0
                for k in range(n):
                    if k != p and k != q:
                        akp = A[k, p]
                        akq = A[k, q]
                        A[k, p] = c * akp - s * akq
                        A[p, k] = A[k, p]
                        A[k, q] = s * akp + c * akq
                        A[q, k] = A[k, q]
                if vectors:
                    for k in range(n):
                        vkp = V[k, p]
                        vkq = V[k, q]
                        V[k, p] = c * vkp - s * vkq
                        V[k, q] = s * vkp + c * vkq
        if not rotated:
            break
    for p in range(n):
        w[p] = A[p, p]
    # ascending (insertion sort: n is small, and the order of equal ones is kept)
    for p in range(1, n):
        x = w[p]
        k = p - 1
        while k >= 0 and w[k] > x:
            k -= 1
        if k + 1 < p:
            for m in range(p, k + 1, -1):
                w[m] = w[m - 1]
            w[k + 1] = x
            if vectors:
                for r in range(n):
                    vp = V[r, p]
                    for m in range(p, k + 1, -1):
                        V[r, m] = V[r, m - 1]
                    V[r, k + 1] = vp


# symmetric_eigen inlined into the per-row kernels of the batches (_after_ik_into,
# _pencil_margin_into): the same code, compiled into its caller (no call, the ``vectors``
# branch decided at compile time); the same bits (_jit.inlined_kernel)
_symmetric_eigen_inlined = inlined_kernel(symmetric_eigen.py_func)


# --------------------------------------------------------------------------------------
# load margin


@kernel
def load_margin_one(table, singular, q, fx, fy):
    """:func:`load_margin_bounded` with the default bounds (rest lengths positive, no upper
    bound): today's margin, bit for bit (the same arithmetic, see :func:`delta_bounds`)."""
    return load_margin_bounded(table, singular, q, fx, fy, 0.0, np.inf)


@kernel
def load_margin_bounded(table, singular, q, fx, fy, lmin, lmax):
    """Load margin of configuration q (n,) under ``F = (fx, fy)`` with every rest length
    bounded to ``[lmin, lmax]`` (arm length units; ``0, inf`` the default): inf where never,
    1.0 where the given load already fails.

    Derivation. Scaling the force by lambda scales tau linearly. The control law is affine in
    tau (M is affine in Delta): ``Delta_i(lambda) = D0_i + lambda D1_i`` with
    ``D0_i = -M_i(q_i; 0) / (dM_i/dDelta)`` (the unloaded input, eq. 4) and
    ``D1_i = -tau_i / (dM_i/dDelta)``. K is affine in Delta too, so
    ``K_i(lambda) = K_i(D0_i) + lambda D1_i dK_i/dDelta`` and the Hessian is affine in lambda:
    ``H(lambda) = H0 + lambda H1`` with ``H0 = diag K_i(D0_i)``,
    ``H1 = diag(D1_i dK_i/dDelta) - sum_k F_k d^2 p_k/dq^2``.

    Stability. H(1) is positive definite (else the margin is 1.0). Along lambda > 1 it stays
    so until an eigenvalue reaches zero, i.e. at the smallest root lambda > 1 of
    ``det(H(1) + (lambda - 1) H1) = 0``. With the symmetric-definite pencil
    ``H1 v = nu H(1) v`` (real nu: the eigenvalues of ``S H1 S`` with ``S = H(1)^(-1/2)``, from
    the eigendecomposition ``H(1) = V D V^T``, which unlike a Cholesky factor never fails for a
    barely positive definite H(1); computed as the similar ``D^(-1/2) V^T H1 V D^(-1/2)``) the
    roots are ``lambda = 1 - 1/nu`` for ``nu < 0``; the first is at
    the most negative nu. A nu with ``|nu| <= PENCIL_RTOL max|nu|`` counts as zero.

    Rest lengths ``L0_i -+ Delta_i(lambda)`` leave ``[lmin, lmax]`` where ``Delta_i(lambda)``
    leaves the interval ``[dlo_i, dhi_i]`` of :func:`delta_bounds` (with the defaults
    ``dhi_i = L0_i``, ``dlo_i = -L0_i``: a rest length reaches zero): linear roots
    ``lambda = (dhi_i - D0_i) / D1_i`` for ``D1_i > 0``, ``(dlo_i - D0_i) / D1_i`` for
    ``D1_i < 0`` (the bound D1 points to; the other one lies below lambda = 1 when Delta(1)
    is inside).

    Failing at lambda = 1: q at or beyond a joint limit, a segment's control singular
    (as :func:`control_law` decides), ``Delta_i(1)`` at or beyond ``dlo_i`` or ``dhi_i`` (a
    rest length not positive with the defaults; a rest length at a bound counts as lost, so
    a margin is always > 1), or H(1) not positive definite. A zero force never fails (inf:
    nothing moves with lambda, whatever the bounds); an H(1) that is not finite gives NaN (not
    evaluated).
    """
    if fx == 0.0 and fy == 0.0:
        return np.inf
    n = q.shape[0]
    beyond = False
    for i in range(n):
        if abs(q[i]) >= table[i, QH]:
            beyond = True
    qs = np.zeros(n)  # the formulas are evaluated inside the limits only
    if not beyond:
        qs[:] = q
    cphi = np.empty(n)
    sphi = np.empty(n)
    link_terms(table, qs, cphi, sphi)
    tau = np.empty(n)
    _torques_from_links(cphi, sphi, fx, fy, tau)
    unloaded = np.empty((n, TERMS))
    for m in range(n):
        l0 = table[m, L0]
        M0, K0, dM, dK = segment_terms(table, m, qs[m], l0, l0)
        unloaded[m, T_M0] = M0
        unloaded[m, T_K0] = K0
        unloaded[m, T_DM] = dM
        unloaded[m, T_DK] = dK
    return _pencil_margin(table, singular, fx, fy, cphi, sphi, tau, unloaded, beyond, lmin, lmax)


@kernel
def delta_bound(l0, lmin, lmax):
    """``(dlo, dhi)``: the interval of Delta that keeps both rest lengths ``l0 - Delta``,
    ``l0 + Delta`` of a segment in ``[lmin, lmax]``.

    ``dlo = max(l0 - lmax, lmin - l0)``, ``dhi = min(l0 - lmin, lmax - l0)``; empty
    (``dlo > dhi``) when ``l0`` is outside ``[lmin, lmax]`` (the two rest lengths sum to
    ``2 l0``). The defaults ``lmin = 0``, ``lmax = inf`` give exactly ``(-l0, l0)``
    (``l0 - 0.0`` and ``0.0 - l0`` are exact, ``min(l0, inf) = l0``), so the bounded margin
    with them is today's bit for bit.
    """
    return max(l0 - lmax, lmin - l0), min(l0 - lmin, lmax - l0)


def delta_bounds(arm: Manipulator, lmin: float = 0.0, lmax: float = math.inf):
    """:func:`delta_bound` of every segment of ``arm``: ``(dlo, dhi)``, two arrays (n,)."""
    l0 = segment_table(arm)[:, L0]
    pairs = [delta_bound(float(v), float(lmin), float(lmax)) for v in l0]
    return np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])


@kernel
def _pencil_margin(table, singular, fx, fy, cphi, sphi, tau, unloaded, failing, lmin, lmax):
    """:func:`load_margin_bounded` from the link terms, torques and unloaded segment terms at
    the configuration (``failing``: already known to fail, e.g. beyond a limit)."""
    n = cphi.shape[0]
    return _pencil_margin_into(
        table,
        singular,
        fx,
        fy,
        cphi,
        sphi,
        tau,
        unloaded,
        failing,
        lmin,
        lmax,
        np.empty(n),
        np.empty(n),
        np.empty(n),
        np.empty(n),
        np.empty(n),
        np.empty((n, n)),
        np.empty((n, n)),
        np.empty((n, n)),
    )


@inlined_kernel
def _pencil_margin_into(
    table,
    singular,
    fx,
    fy,
    cphi,
    sphi,
    tau,
    unloaded,
    failing,
    lmin,
    lmax,
    dlo,
    dhi,
    D0,
    D1,
    w,
    H1,
    A,
    V,
):
    """:func:`_pencil_margin` in the scratch ``dlo, dhi, D0, D1, w`` (n,) and ``H1, A, V``
    (n, n), all overwritten, which a batch allocates once for all its rows; the same operations
    in the same order. Inlined into its callers: a separate call per row, with its reference
    counts, and the allocations were ~20 % of after_ik_batch at n = 3 (measured, issue 9)."""
    n = cphi.shape[0]
    # A: H(1) = H0 + H1, then V^T H1; V: the eigenvectors of H(1); w: eigenvalues
    U = 0.0
    W = 0.0
    for m in range(n - 1, -1, -1):
        U += cphi[m]
        W += sphi[m]
        # load term of H1, -sum_k F_k d^2 p_k / dq_a dq_b = Fx U_m + Fy W_m, m = max(a, b)
        load = fx * U + fy * W
        for j in range(m):
            H1[j, m] = load
            H1[m, j] = load
            A[j, m] = load
            A[m, j] = load
        dlo[m], dhi[m] = delta_bound(table[m, L0], lmin, lmax)
        dM = unloaded[m, T_DM]
        dK = unloaded[m, T_DK]
        if abs(dM) <= singular[m]:
            failing = True
            dM = 1.0
        D0[m] = -unloaded[m, T_M0] / dM
        D1[m] = -tau[m] / dM
        H1[m, m] = D1[m] * dK + load
        A[m, m] = (unloaded[m, T_K0] + D0[m] * dK) + H1[m, m]
        d1 = D0[m] + D1[m]  # Delta at lambda = 1 at or beyond a bound (defaults: abs(d1) >= L0)
        if d1 >= dhi[m] or d1 <= dlo[m]:
            failing = True
    _symmetric_eigen_inlined(A, w, V, True)
    if not math.isfinite(w[0]):
        return np.nan
    if failing or w[0] <= 0.0:
        return 1.0
    # S H1 S with S = H(1)^(-1/2) = V D^(-1/2) V^T is similar to C = D^(-1/2) V^T H1 V D^(-1/2)
    # (D = diag w): the pencil's nu are the eigenvalues of C
    for a in range(n):  # A = V^T H1
        for b in range(n):
            s = 0.0
            for k in range(n):
                s += V[k, a] * H1[k, b]
            A[a, b] = s
    for a in range(n):  # H1 = D^(-1/2) (V^T H1) V D^(-1/2), upper triangle (C is symmetric)
        for b in range(a, n):
            s = 0.0
            for k in range(n):
                s += A[a, k] * V[k, b]
            H1[a, b] = s / (math.sqrt(w[a]) * math.sqrt(w[b]))
    _symmetric_eigen_inlined(H1, w, V, False)
    nu_min = w[0]
    nu_big = max(abs(w[0]), abs(w[n - 1]))
    margin = np.inf
    if nu_min < -PENCIL_RTOL * nu_big:
        margin = 1.0 - 1.0 / nu_min
    for i in range(n):
        if D1[i] != 0.0:
            target = dhi[i] if D1[i] > 0.0 else dlo[i]  # the bound D1 points to
            lam = (target - D0[i]) / D1[i]
            if lam > 1.0 and lam < margin:
                margin = lam
    return margin


# --------------------------------------------------------------------------------------
# the stages after the IK, one target


@kernel
def after_ik(table, singular, q, fx, fy, tau, delta, rest, eig):
    """:func:`after_ik_bounded` with the default rest-length bounds (today's, bit for bit)."""
    return after_ik_bounded(table, singular, q, fx, fy, 0.0, np.inf, tau, delta, rest, eig)


@kernel
def after_ik_bounded(table, singular, q, fx, fy, lmin, lmax, tau, delta, rest, eig):
    """Steps 2-3 and the checks for one target; returns ``(code, segment, stable, margin)``.

    ``lmin``, ``lmax``: the rest-length bounds of the load margin
    (:func:`load_margin_bounded`; ``0.0, inf`` the default). They enter the margin only: the
    codes are the pipeline's (rest lengths positive), whatever the bounds.

    Writes ``tau`` (n,), ``delta`` (n,), ``rest`` (n, 2) (from the control law on, whatever the
    outcome) and ``eig`` (n,) (once the control inputs are acceptable, else left as given).
    ``code`` is the first failure (CODE_*), ``segment`` the segment it names (-1 when it
    names none), ``stable`` whether the smallest eigenvalue is > 0, ``margin`` the load margin
    of an ok target (inf: never; NaN where not evaluated).
    """
    n = q.shape[0]
    return _after_ik_into(
        table,
        singular,
        q,
        fx,
        fy,
        lmin,
        lmax,
        tau,
        delta,
        rest,
        eig,
        np.empty(n),
        np.empty(n),
        np.empty(n),
        np.empty(n, dtype=np.int64),
        np.empty((n, TERMS)),
        np.empty((n, n)),
        np.empty(n),
        np.empty(n),
        np.empty(n),
        np.empty(n),
        np.empty(n),
        np.empty((n, n)),
        np.empty((n, n)),
        np.empty((n, n)),
    )


@inlined_kernel
def _after_ik_into(
    table,
    singular,
    q,
    fx,
    fy,
    lmin,
    lmax,
    tau,
    delta,
    rest,
    eig,
    cphi,
    sphi,
    stiff,
    seg_code,
    unloaded,
    H,
    dlo,
    dhi,
    D0,
    D1,
    w,
    H1,
    A,
    V,
):
    """:func:`after_ik_bounded` in scratch arrays, all overwritten: ``cphi, sphi, stiff,
    seg_code`` (n,) (``seg_code`` int64), ``unloaded`` (n, TERMS), ``H`` (n, n) and those of
    :func:`_pencil_margin_into`, which a batch allocates once for all its rows; the same
    operations in the same order."""
    n = q.shape[0]
    link_terms(table, q, cphi, sphi)
    _torques_from_links(cphi, sphi, fx, fy, tau)
    code, where = control_law(table, singular, q, tau, delta, rest, stiff, seg_code, unloaded)
    if code != CODE_OK:
        return code, where, False, np.nan
    for i in range(n):
        if not (math.isfinite(tau[i]) and math.isfinite(rest[i, 0]) and math.isfinite(rest[i, 1])):
            return CODE_NONFINITE_CONTROL, i, False, np.nan
    _hessian_from_stiffness(cphi, sphi, fx, fy, stiff, H)
    _symmetric_eigen_inlined(H, eig, H, False)  # no vectors: the V argument is not touched
    stable = eig[0] > 0.0
    for i in range(n):
        if not math.isfinite(eig[i]):
            return CODE_NONFINITE_HESSIAN, -1, stable, np.nan
    if not stable:
        return CODE_UNSTABLE, -1, False, np.nan
    if fx == 0.0 and fy == 0.0:
        return CODE_OK, -1, True, np.inf  # load_margin_one's "never"
    # the margin of load_margin_one from the terms at hand (q is inside the limits here)
    margin = _pencil_margin_into(
        table,
        singular,
        fx,
        fy,
        cphi,
        sphi,
        tau,
        unloaded,
        False,
        lmin,
        lmax,
        dlo,
        dhi,
        D0,
        D1,
        w,
        H1,
        A,
        V,
    )
    return CODE_OK, -1, True, margin


# --------------------------------------------------------------------------------------
# batches: rows lo..hi by the per-target function, serially or spread over the cores
#
# Every batch operation is one serial kernel over a range of rows (``*_rows``), which the
# parallel kernel (``*_parallel``) runs on chunks of the batch with ``prange``; the Python
# function (no suffix) picks the serial one for small batches, where starting the threads
# costs more than the work. Either way each row is the per-target function's answer, so a
# batch equals the one-by-one answers bit for bit.


@kernel
def _after_ik_rows(
    lo, hi, table, singular, q, F, tau, delta, rest, eig, code, where, stable, margin, lmin, lmax
):
    # the per-row scratch of _after_ik_into, once for the whole range of rows (overwritten by
    # every row, so each row's answer is after_ik_bounded's)
    n = q.shape[1]
    cphi = np.empty(n)
    sphi = np.empty(n)
    stiff = np.empty(n)
    seg_code = np.empty(n, dtype=np.int64)
    unloaded = np.empty((n, TERMS))
    H = np.empty((n, n))
    dlo = np.empty(n)
    dhi = np.empty(n)
    D0 = np.empty(n)
    D1 = np.empty(n)
    w = np.empty(n)
    H1 = np.empty((n, n))
    A = np.empty((n, n))
    V = np.empty((n, n))
    for j in range(lo, hi):
        c, s, ok, m = _after_ik_into(
            table,
            singular,
            q[j],
            F[j, 0],
            F[j, 1],
            lmin,
            lmax,
            tau[j],
            delta[j],
            rest[j],
            eig[j],
            cphi,
            sphi,
            stiff,
            seg_code,
            unloaded,
            H,
            dlo,
            dhi,
            D0,
            D1,
            w,
            H1,
            A,
            V,
        )
        code[j] = c
        where[j] = s
        stable[j] = ok
        margin[j] = m


@parallel_kernel
def _after_ik_parallel(
    chunks, table, singular, q, F, tau, delta, rest, eig, code, where, stable, margin, lmin, lmax
):
    N = q.shape[0]
    for c in prange(chunks):
        _after_ik_rows(
            c * N // chunks,
            (c + 1) * N // chunks,
            table,
            singular,
            q,
            F,
            tau,
            delta,
            rest,
            eig,
            code,
            where,
            stable,
            margin,
            lmin,
            lmax,
        )


def after_ik_batch(
    table,
    singular,
    q,
    F,
    tau,
    delta,
    rest,
    eig,
    code,
    where,
    stable,
    margin,
    lmin: float = 0.0,
    lmax: float = math.inf,
):
    """:func:`after_ik_bounded` for every row of q (N, n), F (N, 2) into the (N, ...) outputs,
    the load margin with the rest lengths bounded to ``[lmin, lmax]`` (defaults ``0, inf``:
    :func:`after_ik`'s, bit for bit)."""
    N = q.shape[0]
    lmin, lmax = float(lmin), float(lmax)
    if N < PARALLEL_MIN_ROWS:
        _after_ik_rows(
            0,
            N,
            table,
            singular,
            q,
            F,
            tau,
            delta,
            rest,
            eig,
            code,
            where,
            stable,
            margin,
            lmin,
            lmax,
        )
    else:
        _after_ik_parallel(
            parallel_chunks(N),
            table,
            singular,
            q,
            F,
            tau,
            delta,
            rest,
            eig,
            code,
            where,
            stable,
            margin,
            lmin,
            lmax,
        )


@kernel
def _torques_rows(lo, hi, table, q, F, tau):
    for j in range(lo, hi):
        torques(table, q[j], F[j, 0], F[j, 1], tau[j])


@parallel_kernel
def _torques_parallel(chunks, table, q, F, tau):
    N = q.shape[0]
    for c in prange(chunks):
        _torques_rows(c * N // chunks, (c + 1) * N // chunks, table, q, F, tau)


def torques_batch(table, q, F, tau):
    """:func:`torques` for every row of q (N, n), F (N, 2) into tau (N, n)."""
    N = q.shape[0]
    if N < PARALLEL_MIN_ROWS:
        _torques_rows(0, N, table, q, F, tau)
    else:
        _torques_parallel(parallel_chunks(N), table, q, F, tau)


@kernel
def _control_law_rows(lo, hi, table, singular, q, tau, delta, rest, stiff, seg_code):
    unloaded = np.empty((q.shape[1], TERMS))
    for j in range(lo, hi):
        control_law(
            table, singular, q[j], tau[j], delta[j], rest[j], stiff[j], seg_code[j], unloaded
        )


@parallel_kernel
def _control_law_parallel(chunks, table, singular, q, tau, delta, rest, stiff, seg_code):
    N = q.shape[0]
    for c in prange(chunks):
        _control_law_rows(
            c * N // chunks,
            (c + 1) * N // chunks,
            table,
            singular,
            q,
            tau,
            delta,
            rest,
            stiff,
            seg_code,
        )


def control_law_batch(table, singular, q, tau, delta, rest, stiff, seg_code):
    """:func:`control_law` for every row of q, tau (N, n) into the (N, ...) outputs."""
    N = q.shape[0]
    if N < PARALLEL_MIN_ROWS:
        _control_law_rows(0, N, table, singular, q, tau, delta, rest, stiff, seg_code)
    else:
        _control_law_parallel(
            parallel_chunks(N), table, singular, q, tau, delta, rest, stiff, seg_code
        )


@kernel
def _load_margin_rows(lo, hi, table, singular, q, F, margin, lmin, lmax):
    for j in range(lo, hi):
        margin[j] = load_margin_bounded(table, singular, q[j], F[j, 0], F[j, 1], lmin, lmax)


@parallel_kernel
def _load_margin_parallel(chunks, table, singular, q, F, margin, lmin, lmax):
    N = q.shape[0]
    for c in prange(chunks):
        _load_margin_rows(
            c * N // chunks, (c + 1) * N // chunks, table, singular, q, F, margin, lmin, lmax
        )


def load_margin_batch(table, singular, q, F, margin, lmin: float = 0.0, lmax: float = math.inf):
    """:func:`load_margin_bounded` for every row of q (N, n), F (N, 2) into margin (N,), the
    rest lengths bounded to ``[lmin, lmax]`` (defaults ``0, inf``: :func:`load_margin_one`'s,
    bit for bit)."""
    N = q.shape[0]
    lmin, lmax = float(lmin), float(lmax)
    if N < PARALLEL_MIN_ROWS:
        _load_margin_rows(0, N, table, singular, q, F, margin, lmin, lmax)
    else:
        _load_margin_parallel(parallel_chunks(N), table, singular, q, F, margin, lmin, lmax)


@kernel
def _gradient_hessian_rows(lo, hi, table, q, rest, F, grad, hess):
    for j in range(lo, hi):
        chain_gradient_hessian(table, q[j], rest[j], F[j, 0], F[j, 1], grad[j], hess[j])


@parallel_kernel
def _gradient_hessian_parallel(chunks, table, q, rest, F, grad, hess):
    N = q.shape[0]
    for c in prange(chunks):
        _gradient_hessian_rows(
            c * N // chunks, (c + 1) * N // chunks, table, q, rest, F, grad, hess
        )


def gradient_hessian_batch(table, q, rest, F, grad, hess):
    """:func:`chain_gradient_hessian` for every row of q (N, n), rest (N, n, 2), F (N, 2)."""
    N = q.shape[0]
    if N < PARALLEL_MIN_ROWS:
        _gradient_hessian_rows(0, N, table, q, rest, F, grad, hess)
    else:
        _gradient_hessian_parallel(parallel_chunks(N), table, q, rest, F, grad, hess)


@kernel
def _eigenvalues_rows(lo, hi, H, w):
    n = H.shape[1]
    A = np.empty((n, n))
    for j in range(lo, hi):
        for a in range(n):
            for b in range(a, n):
                A[a, b] = 0.5 * (H[j, a, b] + H[j, b, a])
        symmetric_eigen(A, w[j], A, False)  # no vectors: the V argument is not touched


@parallel_kernel
def _eigenvalues_parallel(chunks, H, w):
    N = H.shape[0]
    for c in prange(chunks):
        _eigenvalues_rows(c * N // chunks, (c + 1) * N // chunks, H, w)


def eigenvalues_batch(H, w):
    """Eigenvalues (ascending) of the symmetric parts ``(H + H^T) / 2`` of H (N, n, n)."""
    N = H.shape[0]
    if N < PARALLEL_MIN_ROWS:
        _eigenvalues_rows(0, N, H, w)
    else:
        _eigenvalues_parallel(parallel_chunks(N), H, w)
