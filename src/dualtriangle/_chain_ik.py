"""Redundancy resolution for n >= 4 segments: an O(n) Newton-KKT (SQP) solver, compiled (issue 9).

Problem (paper Sec. III, objectives a-c, for any n): minimise ``f(q - q0)`` subject to the two
equations ``p(q) = T`` (eq. 6 generalised to n) and the joint bounds ``|q_i| <= qmax_i``
(``qmax = q_lim - LIMIT_MARGIN``), with f one of ``sum d_i^2`` (min-norm), ``sum |d_i|``
(sum-abs), ``max |d_i|`` (max-abs).

**Why O(n).** With ``phi_j = q_1 + ... + q_j`` and the tails ``tail_j = sum_{i >= j} l_i
(cos phi_i, sin phi_i)``, the Jacobian column j is ``(-tail_j,y, tail_j,x)`` (eq. 9) and
``d2p / dq_a dq_b = -tail_max(a, b)``. The Hessian of the Lagrangian ``f - mu . (p - T)`` is
therefore ``W + G`` with W diagonal (from f and the barrier) and ``G_ab = g_max(a, b)``,
``g_j = mu . tail_j``. On the free joints ``f_1 < ... < f_m``: ``G = U C U^T`` with U the upper
triangular matrix of ones and ``C = diag(g_{f_k} - g_{f_{k+1}})``. With ``y = U^T x`` (prefix
sums), ``(W + G) x = r`` becomes the tridiagonal system ``(D^T W D + C) y = D^T r``
(D the difference matrix), which is congruent to ``W + G``: its LDL^T factorisation (O(n))
gives both the solution and the inertia. The KKT system of the Newton step, eq. (14) with the
curvature term, then needs three such solves and a 2 x 2 Schur complement (eq. 15).

**Local solver** (one start): a primal interior-point method. The joint bounds get the barrier
``-eps log((qmax - q)(qmax + q))``; sum-abs uses the central-path smoothing of ``|d|`` (the
slack of ``|d| <= z`` eliminated: ``psi(d) = z - eps log(z^2 - d^2)``, ``z = eps + sqrt(eps^2 +
d^2)``), max-abs keeps ``t`` as a variable with ``-eps log(t^2 - d_i^2)`` (one bordered row).
Each Newton step solves the KKT system with the exact Hessian; where the reduced Hessian is not
positive definite (read off the inertia), ``tau I`` is added (inertia correction), so every step
is a descent direction of the exact penalty ``F_eps + nu |p - T|``, searched with
fraction-to-boundary, Armijo backtracking and a second-order correction (min-norm, from the
second stage on: the curvature term at any violation, the inertia correction warm-started, and
a rejected correction projected onto p = T: CURVATURE_AFTER_FIRST, TAU_WARM, PROJECT). eps shrinks
superlinearly from EPS_START to EPS_END (at most STAGE_ITER Newton steps per value). Then an
**exact active-set finish**: joints at a bound
(and for sum-abs joints that do not move, for max-abs joints with ``|d_i| = t``) are identified,
and Newton's method on the exact KKT equations of that smooth piece (no barrier, no smoothing)
converges quadratically; the sign conditions of every multiplier are then checked (first-order
optimality: the KKT conditions of the nonsmooth problem) and a wrong guess is corrected one
joint at a time; the reduced Hessian of the piece must be positive definite (second order,
from the inertia of the last KKT solve). A start whose finish does not certify its point is
discarded. For sum-abs the finish is first tried from an earlier converged stage (eps <= 1.5e-4,
identification relative to eps; HANDOVER_STAGE), and the path runs on only where that finish
is not kept.

**Starts** (global over the starts only): q0, and the SCAN_STARTS best local minima (along
each scan line) of configurations that solve ``p(q) = T`` exactly: one of the first n - 2
joints moved from q0, all of them moved by the same amount, or joints 2..n-2 bent equally
with joint 1 aiming at T; the last two joints from the two-link closed form (eq. 7) on both
elbows. Slots the scan leaves empty (long chains) get aimed uniform bends. The best
admissible certified optimum wins (ties within 1e-12 (1 + f) go to the earlier start).
:func:`solve_target` (and so the batch) abandons a start early when a converged stage of its
path estimates that it ends above the best earlier start (PRUNE_SAFETY says how and why), or,
late on the path, when it lies within TIE_DIST of the best earlier start's optimum, so that
it is estimated to end there in a tie, which the earlier start wins (TIE_EPS);
:func:`run_start` runs a start to the end. The rules only skip work: where they hold, a start
abandoned would not have won, so the answer is that of all starts run to the end (measured
bit for bit; not a proof: the estimates are local ones).

Everything works in units of b (lengths divided by ``arm.length_scale``) on float64 arrays.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import inlined_kernel, kernel, parallel_kernel, prange

MIN_NORM, SUM_ABS, MAX_ABS = 0, 1, 2
#: objective name -> kernel code
OBJECTIVE_CODES = {"min-norm": MIN_NORM, "sum-abs": SUM_ABS, "max-abs": MAX_ABS}

# --- tolerances and budgets (the one place for each) ---------------------------------------
#: Barrier / smoothing parameter: first value, last value per objective (min-norm, sum-abs,
#: max-abs; the finish takes over from there; max-abs needs the path further down, its
#: slacks t - |d_i| carry multipliers ~ 1/n), and how it shrinks (eps <- min(EPS_SHRINK eps,
#: eps^1.5)); a stage ends when the KKT residual is below STAGE_KAPPA eps.
EPS_START = 0.1
EPS_END = (1e-6, 1e-6, 1e-9)
EPS_SHRINK = 0.2
STAGE_KAPPA = 10.0
#: Newton iterations of the barrier phase of one start, at most, and per value of eps (a
#: stage not converged by then still hands its point on: the finish certifies).
MAX_BARRIER_ITER = 150
STAGE_ITER = 15
#: A joint within ID_TOL (rad) of a bound / of q0 (sum-abs) / of |d| = t (max-abs) at the
#: end of the barrier phase starts the finish on that piece (a multiplier lambda keeps the
#: path about eps / lambda from its constraint); wrong guesses are corrected by the finish
#: (primal and multiplier checks). Measured: looser (1e-3) lets max-abs walk to worse KKT
#: points.
ID_TOL = 1e-4
#: The same for the joint limits: looser, as a limit's multiplier can be small (1.5e-4 rad
#: from its limit at eps = 1e-6 was measured for an optimum on the limit); a wrong guess is
#: released by the multiplier check.
ID_TOL_BOUND = 1e-3
#: Pruning of starts (solve_target): a start is abandoned at the end of a converged stage
#: (KKT residual <= STAGE_KAPPA eps, so also |p - T| <= STAGE_KAPPA eps) with eps <=
#: PRUNE_EPS when f(q) - PRUNE_SAFETY (|mu| |p - T| + BARRIER_TERMS n eps) is above the best
#: certified objective of the earlier starts. Why: near a local optimum x* the central path
#: has f(x(eps)) - f(x*) ~ (number of log terms) eps (each log barrier's multiplier times its
#: slack is eps: the duality-gap bound of convex interior-point methods, locally), and moving
#: onto p = T changes f by about mu . (p - T). The problem is not convex, so this is an
#: estimate, not a bound: PRUNE_SAFETY is its margin. Measured against all starts run to the
#: end (tests/test_redundancy_general.py, and issue 9's measurements): the same answer bit for bit
#: on every target. In the measurement that chose the constants (2,870 starts, n = 4-100, every
#: objective) factor 1 lost no winner on converged stages; unconverged ones (far from p = T,
#: the multiplier estimate poor) did. PRUNE_EPS keeps the rule off the first stage (eps =
#: 0.1), where a converged stage can still be 0.6 b from T.
PRUNE_EPS = 0.02
PRUNE_SAFETY = 3.0
#: Second rule of solve_target: a start is also abandoned at the end of a converged stage with
#: eps <= TIE_EPS (from the third stage, eps = 2.8e-3, on) when its point lies within TIE_DIST
#: (rad, max norm) of the best certified optimum of the earlier starts: its path is then
#: estimated to end at that optimum, a tie, which goes to the earlier start, so it cannot
#: change the answer. Why: near a strict local optimum the central path approaches it as eps
#: falls. Measured on 6,480 far targets (n = 4-10: 300 each, n = 30: 40, n = 100: 20, every
#: objective; every start run to the end against the best earlier one): of 38,486 later
#: starts, the 2,851 that end strictly better than the incumbent were never closer than
#: 0.141 rad to it at these stages (sum-abs, n = 6), while 27,407 of the 27,494 that tie come
#: within TIE_DIST. An estimate, not a bound (the problem is not convex): TIE_DIST keeps a
#: factor of 2.8 from the closest better start measured.
TIE_EPS = 3e-3
TIE_DIST = 0.05
#: sum-abs: the path stops at the end of every converged stage from stage HANDOVER_STAGE on
#: (the number of reductions of eps, 3: eps = 1.5e-4; per objective, 0: never; not at
#: EPS_END, where the finish takes over anyway), and the exact finish starts from there
#: (:func:`_start_handover`). Its identification is relative to eps: on the central path of
#: psi a joint that does not move at the optimum keeps ``d / z = m_i`` with ``|m_i| < 1``,
#: so ``|d| = 2 eps m_i / (1 - m_i^2)``; one with ``|d| < HANDOVER_KINK eps`` (``|d / z| <
#: 0.99``, ID_TOL's ratio at EPS_END) starts the finish at q0, one with ``qmax - |q| <
#: HANDOVER_BOUND eps`` (bound multiplier > 1 / HANDOVER_BOUND) on its bound. The finish (at
#: most HANDOVER_ITER Newton iterations per active set) is kept only when it certifies an
#: admissible point within HANDOVER_DIST (rad, max norm) of the path's point and releases no
#: joint put at q0; otherwise the path runs on from that stage exactly as without the stop.
#: Measured (issue 9, 2,000 far targets per n = 4, 5, 6, 10, 30): where kept, the
#: local optimum the rest of the path reaches; every finish that reached another one had
#: released a joint put at q0 (the bend then moves to a neighbouring joint).
HANDOVER_STAGE = (0, 3, 0)
HANDOVER_KINK = 100.0
HANDOVER_BOUND = 300.0
HANDOVER_DIST = 0.1
HANDOVER_ITER = 8
#: Log terms per joint of F_eps per objective (min-norm: the two bounds; sum-abs: the bounds
#: and the two of ``|d| <= z``; max-abs: the bounds and the two of ``|d| <= t``).
BARRIER_TERMS = (2, 4, 4)
#: Steps keep this fraction of the distance to a bound (fraction-to-boundary rule).
FRACTION_TO_BOUNDARY = 0.99
#: Constraint violation (b) above which the barrier phase takes Gauss-Newton steps (no
#: curvature term: the multiplier estimate is poor there).
CURVATURE_FROM = 0.1
#: Per objective (min-norm only): from the second stage on (eps < EPS_START) the curvature
#: term is used at any violation. Why: on a long chain the curvature term is as large as W
#: (|mu| ~ 0.01-0.03, tails up to 199 b at n = 100), and Gauss-Newton steps there wander
#: (|p - T| between 0.4 and 10 b for whole stages, measured), while the multiplier estimate
#: of a converged first stage is good enough.
CURVATURE_AFTER_FIRST = (True, False, False)
#: Longest step of the barrier phase (rad, max norm): the Newton step is scaled down to it.
MAX_STEP = 0.5
#: Armijo constant of the line search; halvings at most.
ARMIJO = 1e-4
MAX_HALVINGS = 40
#: Projection of a rejected second-order correction onto p = T (:func:`_project`), per
#: objective (min-norm only), from the second stage on (eps < EPS_START: the first stage,
#: far from T, is where a start's path picks its basin, and longer steps there were measured
#: to end in other local optima), at most PROJECT_ITER Newton steps on p(q) = T, stopped when
#: one does not shrink |p - T| to PROJECT_RATE of its value.
PROJECT = (True, False, False)
PROJECT_ITER = 3
PROJECT_RATE = 0.5
#: Inertia correction: first tau, growth factor, largest tau tried.
TAU_FIRST, TAU_GROWTH, TAU_MAX = 1e-6, 10.0, 1e12
#: Per objective (min-norm only): after a step that needed one, the inertia correction starts
#: from the last tau divided by TAU_WARM_DIV (not below TAU_FIRST) instead of TAU_FIRST, as
#: in IPOPT (Wachter and Biegler 2006, Sec. 3.1): the curvature term of the second stage on
#: needs about the same tau from one step to the next, and each try is a factorisation.
TAU_WARM = (True, False, False)
TAU_WARM_DIV = 3.0
#: Exact finish: Newton iterations per active set, active-set corrections at most.
FINISH_ITER = 30
FINISH_ROUNDS = 8
#: Multiplier sign conditions of the finish hold to this tolerance.
MULT_TOL = 1e-9
#: Starts lie at most this fraction of qmax from 0 (strictly inside for the barrier).
START_FRACTION = 0.999
#: Scan: values per scanned joint, joints scanned at most (evenly spread), local solves from
#: the best scanned configurations (besides q0).
SCAN_VALUES = 24
SCAN_JOINTS = 12
SCAN_STARTS = 6
#: Bends (fractions of qmax) of the starts that fill the slots the scan leaves empty.
BENDS = np.array([0.0, 0.2, -0.2, 0.5, -0.5, 0.8, -0.8])

FREE, FIXED, TIED = 0, 1, 2


# --------------------------------------------------------------------------------------
# chain


@kernel
def _chain(l, b0, q, tx, ty):
    """Tails ``tail_j = sum_{i >= j} l_i (cos phi_i, sin phi_i)`` into tx, ty; returns p(q)."""
    n = q.shape[0]
    phi = 0.0
    for i in range(n):
        phi += q[i]
        tx[i] = l[i] * math.cos(phi)
        ty[i] = l[i] * math.sin(phi)
    for i in range(n - 2, -1, -1):
        tx[i] += tx[i + 1]
        ty[i] += ty[i + 1]
    return b0 + tx[0], ty[0]


@kernel
def objective(obj, q, q0):
    """The exact objective of ``d = q - q0``."""
    s = 0.0
    for i in range(q.shape[0]):
        d = q[i] - q0[i]
        if obj == MIN_NORM:
            s += d * d
        elif obj == SUM_ABS:
            s += abs(d)
        else:
            s = max(s, abs(d))
    return s


# --------------------------------------------------------------------------------------
# barrier problem


@kernel
def _barrier_value(obj, q, t, q0, qmax, eps):
    """``F_eps``: the smoothed objective plus the bound barrier; inf outside the domain."""
    if obj == SUM_ABS:
        return _sum_abs_value(q, q0, qmax, eps)
    s = 0.0
    for i in range(q.shape[0]):
        hi = qmax[i] - q[i]
        lo = qmax[i] + q[i]
        if hi <= 0.0 or lo <= 0.0:
            return np.inf
        s -= eps * math.log(hi * lo)
        d = q[i] - q0[i]
        if obj == MIN_NORM:
            s += d * d
        else:  # max-abs (sum-abs: _sum_abs_value)
            a = t - abs(d)
            if a <= 0.0:
                return np.inf
            s -= eps * math.log(a * (t + abs(d)))
    if obj == MAX_ABS:
        s += t
    return s


#: :func:`_sum_abs_value` keeps its running product within these bounds by exact powers of 2.
_PROD_BIG = 2.0**400
_PROD_SMALL = 2.0**-400


@inlined_kernel
def _sum_abs_value(q, q0, qmax, eps):
    """:func:`_barrier_value` of sum-abs: ``sum_i z_i - eps log prod_i (qmax_i - q_i)
    (qmax_i + q_i) 2 eps z_i`` (``z^2 - d^2 = 2 eps z``), the logs of all joints taken as
    one log of their product (one log per evaluation instead of 2 n: the line search's
    cost), the product rescaled by exact powers of 2 so that it neither overflows nor
    underflows. Inlined: a kernel call in one branch of _barrier_value would cost every
    objective the reference counts of its arrays."""
    s = 0.0
    prod = 1.0
    e2 = 0.0  # log2 of the scale taken out of prod
    for i in range(q.shape[0]):
        hi = qmax[i] - q[i]
        lo = qmax[i] + q[i]
        if hi <= 0.0 or lo <= 0.0:
            return np.inf
        d = q[i] - q0[i]
        z = eps + math.sqrt(eps * eps + d * d)
        s += z
        prod *= hi * lo * (2.0 * eps * z)
        if prod > _PROD_BIG:
            prod *= _PROD_SMALL
            e2 += 400.0
        elif prod < _PROD_SMALL:
            prod *= _PROD_BIG
            e2 -= 400.0
    return s - eps * (math.log(prod) + e2 * math.log(2.0))


@kernel
def _barrier_derivs(obj, q, t, q0, qmax, eps, g, W, bt):
    """Gradient g and diagonal Hessian W of F_eps in q; max-abs: the t row (bt, and the
    returned dF/dt, d2F/dt2)."""
    gt = 0.0
    beta = 0.0
    for i in range(q.shape[0]):
        hi = qmax[i] - q[i]
        lo = qmax[i] + q[i]
        g[i] = eps * (1.0 / hi - 1.0 / lo)
        W[i] = eps * (1.0 / (hi * hi) + 1.0 / (lo * lo))
        bt[i] = 0.0
        d = q[i] - q0[i]
        if obj == MIN_NORM:
            g[i] += 2.0 * d
            W[i] += 2.0
        elif obj == SUM_ABS:
            r = math.sqrt(eps * eps + d * d)
            z = eps + r
            g[i] += d / z
            W[i] += eps / (r * z)
        else:
            u = (t - abs(d)) * (t + abs(d))
            g[i] += 2.0 * eps * d / u
            h = 2.0 * eps * (t * t + d * d) / (u * u)
            W[i] += h
            bt[i] = -4.0 * eps * d * t / (u * u)
            gt -= 2.0 * eps * t / u
            beta += h
    if obj == MAX_ABS:
        gt += 1.0
    return gt, beta


# --------------------------------------------------------------------------------------
# the structured KKT solve


#: Rows of the KKT solve's workspace ``work`` (:func:`_kkt`; shape (KKT_WORK_ROWS, >= m + 1)):
#: the caller's inputs (the diagonal W, C, the border b, the constraint rows A1 and A2, the
#: gradient), the step out, then the solve's scratch. One array with named rows rather than
#: one array each, and the helpers index it by row instead of taking row views: numba keeps a
#: reference count (an atomic increment and decrement) of every array argument and every
#: view of a kernel that passes arrays on to other kernels, at every call, which was 30% of
#: the n = 10 sum-abs solve (perf).
KKT_W, KKT_CC, KKT_B, KKT_A1, KKT_A2, KKT_GRAD, KKT_DELTA = 0, 1, 2, 3, 4, 5, 6
_DD, _EE, _Y, _H1, _H2, _HG, _HB, _RS, _HV, _Y2, _Y3 = 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17
KKT_WORK_ROWS = 18


@kernel
def _factor(m, work, W, cc, dd, ee):
    """LDL^T of the tridiagonal ``T = D^T W D + C`` (rows W, cc of ``work``, length m): pivots
    into row dd, multipliers into row ee. Returns the number of negative pivots (the negative
    eigenvalues of ``W + U C U^T``, congruent to T), or -1 on a zero pivot."""
    neg = 0
    for k in range(m):
        wn = work[W, k + 1] if k + 1 < m else 0.0
        diag = work[W, k] + wn + work[cc, k]
        if k > 0:
            off = -work[W, k]
            diag -= work[ee, k - 1] * off
        if diag == 0.0 or not math.isfinite(diag):
            return -1
        work[dd, k] = diag
        if k + 1 < m:
            work[ee, k] = -wn / diag
        if diag < 0.0:
            neg += 1
    return neg


@kernel
def _solve_h(m, work, dd, ee, r, x, y):
    """``x = (W + U C U^T)^-1 r`` from the factorisation (rows of ``work``; y: scratch)."""
    for k in range(m):
        rr = work[r, k] - (work[r, k + 1] if k + 1 < m else 0.0)
        if k > 0:
            rr -= work[ee, k - 1] * work[y, k - 1]
        work[y, k] = rr
    for k in range(m):
        work[y, k] /= work[dd, k]
    for k in range(m - 2, -1, -1):
        work[y, k] -= work[ee, k] * work[y, k + 1]
    prev = 0.0
    for k in range(m):
        work[x, k] = work[y, k] - prev
        prev = work[y, k]


@kernel
def _solve_h3(m, work, dd, ee, r1, r2, r3, x1, x2, x3, y1, y2, y3):
    """:func:`_solve_h` for three right-hand sides at once (rows of ``work``): the same
    operations in the same order for each (so bit for bit the same x), interleaved, so that
    the three serial recurrences overlap in the pipeline instead of waiting on each other's
    latency."""
    for k in range(m):
        if k + 1 < m:
            a1 = work[r1, k] - work[r1, k + 1]
            a2 = work[r2, k] - work[r2, k + 1]
            a3 = work[r3, k] - work[r3, k + 1]
        else:
            a1 = work[r1, k] - 0.0
            a2 = work[r2, k] - 0.0
            a3 = work[r3, k] - 0.0
        if k > 0:
            e = work[ee, k - 1]
            a1 -= e * work[y1, k - 1]
            a2 -= e * work[y2, k - 1]
            a3 -= e * work[y3, k - 1]
        work[y1, k] = a1
        work[y2, k] = a2
        work[y3, k] = a3
    for k in range(m):
        work[y1, k] /= work[dd, k]
        work[y2, k] /= work[dd, k]
        work[y3, k] /= work[dd, k]
    for k in range(m - 2, -1, -1):
        work[y1, k] -= work[ee, k] * work[y1, k + 1]
        work[y2, k] -= work[ee, k] * work[y2, k + 1]
        work[y3, k] -= work[ee, k] * work[y3, k + 1]
    p1 = 0.0
    p2 = 0.0
    p3 = 0.0
    for k in range(m):
        work[x1, k] = work[y1, k] - p1
        work[x2, k] = work[y2, k] - p2
        work[x3, k] = work[y3, k] - p3
        p1 = work[y1, k]
        p2 = work[y2, k]
        p3 = work[y3, k]


@kernel
def _border(m, work, bvec, hb, schur, r, x):
    """Completes ``x = H^-1 r`` (row x holding the unbordered solve) for the bordered Hessian
    ``[H b; b^T beta]``, with ``hb = H^-1 b`` and the Schur complement ``schur = beta - b .
    hb`` (bvec, hb, r, x: rows of ``work``)."""
    bx = 0.0
    for k in range(m):
        bx += work[bvec, k] * work[x, k]
    xt = (work[r, m] - bx) / schur
    for k in range(m):
        work[x, k] -= work[hb, k] * xt
    work[x, m] = xt


@kernel
def _solve_z(m, has_t, work, dd, ee, y, bvec, hb, schur, r, x):
    """``x = H^-1 r`` for the (bordered, if has_t) Hessian: H, or ``[H b; b^T beta]`` with
    ``hb = H^-1 b`` and the Schur complement ``schur = beta - b . hb`` (rows of ``work``)."""
    _solve_h(m, work, dd, ee, r, x, y)
    if has_t:
        _border(m, work, bvec, hb, schur, r, x)


@kernel
def _mul_z(m, has_t, work, W, cc, bvec, beta, x, out):
    """``out = H x`` with ``H = diag(W) + U C U^T`` (bordered if has_t), in O(m) (rows of
    ``work``)."""
    run = 0.0
    for k in range(m):  # y = U^T x (prefix sums), then C y
        run += work[x, k]
        work[out, k] = work[cc, k] * run
    run = 0.0
    for k in range(m - 1, -1, -1):  # U (C y) (suffix sums)
        run += work[out, k]
        work[out, k] = run + work[W, k] * work[x, k]
    if has_t:
        bx = 0.0
        for k in range(m):
            work[out, k] += work[bvec, k] * work[x, m]
            bx += work[bvec, k] * work[x, k]
        work[out, m] = bx + beta * work[x, m]


#: Iterative-refinement passes of the KKT solve (the range-space form loses the digits that
#: a nearly singular W + G costs; one or two passes restore them).
REFINE = 2


@kernel
def _kkt(m, has_t, beta, r1, r2, work, refine, minimum_only):
    """Newton step of ``min grad . z + z^T H z / 2  s.t.  A z = r`` (eq. 14 with curvature).

    z holds the m structured variables then, if has_t, t (H bordered by the border b, beta).
    The inputs are rows of ``work`` (KKT_WORK_ROWS, >= m + 1): KKT_W (the diagonal W, m),
    KKT_CC (C, m), KKT_B (b, m), KKT_A1 and KKT_A2 (the rows of A), KKT_GRAD (grad); the step
    is written into row KKT_DELTA. Solved in the range-space form of eq. (15) (three solves
    with H, a 2 x 2 Schur complement) with ``refine`` passes of iterative refinement (REFINE
    in the finish; the path's steps need none).
    Returns (ok, mu1, mu2, neg) with neg the negative eigenvalues of the KKT matrix beyond the
    two of a minimum (0 when the reduced Hessian is positive definite); ok False when a pivot
    or a Schur complement is singular. With ``minimum_only`` (the caller has no use for a
    step that is not a minimum's: the barrier phase's inertia correction) a factorisation
    with three or more negative pivots returns at once, with ok True, the step and mu unset
    and neg >= 1: the 2 x 2 Schur complement removes at most two (neg = negative pivots +
    positive eigenvalues of the Schur complement - 2), so the full solve would report a
    neg >= 1 as well.
    """
    negh = _factor(m, work, KKT_W, KKT_CC, _DD, _EE)
    if negh < 0:
        return False, 0.0, 0.0, 0
    if minimum_only and negh >= 3:
        return True, 0.0, 0.0, negh - 2
    mt = m + 1 if has_t else m
    schur = 1.0
    if has_t:
        _solve_h(m, work, _DD, _EE, KKT_B, _HB, _Y)
        schur = beta
        for k in range(m):
            schur -= work[KKT_B, k] * work[_HB, k]
        if schur == 0.0 or not math.isfinite(schur):
            return False, 0.0, 0.0, 0
        if schur < 0.0:
            negh += 1
    for k in range(mt):
        work[KKT_DELTA, k] = 0.0
        work[_RS, k] = work[KKT_GRAD, k]
    # the three solves with H of the first pass at once: A1 -> h1, A2 -> h2, grad -> hg
    _solve_h3(m, work, _DD, _EE, KKT_A1, KKT_A2, _RS, _H1, _H2, _HG, _Y, _Y2, _Y3)
    if has_t:
        _border(m, work, KKT_B, _HB, schur, KKT_A1, _H1)
        _border(m, work, KKT_B, _HB, schur, KKT_A2, _H2)
        _border(m, work, KKT_B, _HB, schur, _RS, _HG)
    s11 = 0.0
    s12 = 0.0
    s22 = 0.0
    for k in range(mt):
        s11 += work[KKT_A1, k] * work[_H1, k]
        s12 += work[KKT_A1, k] * work[_H2, k]
        s22 += work[KKT_A2, k] * work[_H2, k]
    det = s11 * s22 - s12 * s12
    if det == 0.0 or not math.isfinite(det):
        return False, 0.0, 0.0, 0
    npos = (2 if s11 + s22 > 0.0 else 0) if det > 0.0 else 1
    mu1 = 0.0
    mu2 = 0.0
    e1 = r1
    e2 = r2
    for _pass in range(refine + 1):
        # correction of (delta, mu) for the residuals (rs: gradient part, e: constraint part)
        if _pass > 0:
            _solve_z(m, has_t, work, _DD, _EE, _Y, KKT_B, _HB, schur, _RS, _HG)
        b1 = e1
        b2 = e2
        for k in range(mt):
            b1 += work[KKT_A1, k] * work[_HG, k]
            b2 += work[KKT_A2, k] * work[_HG, k]
        d1 = (s22 * b1 - s12 * b2) / det
        d2 = (s11 * b2 - s12 * b1) / det
        mu1 += d1
        mu2 += d2
        for k in range(mt):
            work[KKT_DELTA, k] += d1 * work[_H1, k] + d2 * work[_H2, k] - work[_HG, k]
        if _pass == refine:
            break
        # residuals of H delta - A^T mu = -grad, A delta = r
        _mul_z(m, has_t, work, KKT_W, KKT_CC, KKT_B, beta, KKT_DELTA, _HV)
        e1 = r1
        e2 = r2
        for k in range(mt):
            work[_RS, k] = (
                work[KKT_GRAD, k] + work[_HV, k] - mu1 * work[KKT_A1, k] - mu2 * work[KKT_A2, k]
            )
            e1 -= work[KKT_A1, k] * work[KKT_DELTA, k]
            e2 -= work[KKT_A2, k] * work[KKT_DELTA, k]
    return True, mu1, mu2, negh + npos - 2


#: Per objective (min-norm only): the Gauss-Newton steps of the barrier phase (C = 0, H = W
#: diagonal and positive) are solved by :func:`_kkt_diagonal` instead of the tridiagonal
#: route of :func:`_kkt` (the same step in exact arithmetic; measured 5 % of the n = 100
#: solve).
GN_DIAGONAL = (True, False, False)


@kernel
def _kkt_diagonal(m, r1, r2, work):
    """:func:`_kkt` (no refinement) for a diagonal positive ``H = W`` (row KKT_W of ``work``,
    length m; no border): ``S = A W^-1 A^T`` (eq. 15), ``mu = S^-1 (r + A W^-1 grad)``, the
    step ``W^-1 (A^T mu - grad)`` into row KKT_DELTA. Returns (ok, mu1, mu2, neg) with neg =
    0 (H positive definite); ok False when S is singular."""
    s11 = 0.0
    s12 = 0.0
    s22 = 0.0
    b1 = r1
    b2 = r2
    for k in range(m):
        w = work[KKT_W, k]
        a1 = work[KKT_A1, k]
        a2 = work[KKT_A2, k]
        s11 += a1 * a1 / w
        s12 += a1 * a2 / w
        s22 += a2 * a2 / w
        gw = work[KKT_GRAD, k] / w
        b1 += a1 * gw
        b2 += a2 * gw
    det = s11 * s22 - s12 * s12
    if not det > 0.0:
        return False, 0.0, 0.0, 0
    mu1 = (s22 * b1 - s12 * b2) / det
    mu2 = (s11 * b2 - s12 * b1) / det
    for k in range(m):
        work[KKT_DELTA, k] = (
            mu1 * work[KKT_A1, k] + mu2 * work[KKT_A2, k] - work[KKT_GRAD, k]
        ) / work[KKT_W, k]
    return True, mu1, mu2, 0


# --------------------------------------------------------------------------------------
# barrier phase


@kernel
def _max_step(obj, q, t, q0, qmax, dq, dt):
    """Largest step (<= 1) keeping FRACTION_TO_BOUNDARY of every slack."""
    a = 1.0
    for i in range(q.shape[0]):
        if dq[i] > 0.0:
            a = min(a, FRACTION_TO_BOUNDARY * (qmax[i] - q[i]) / dq[i])
        elif dq[i] < 0.0:
            a = min(a, FRACTION_TO_BOUNDARY * (qmax[i] + q[i]) / -dq[i])
        if obj == MAX_ABS:
            d = q[i] - q0[i]
            ds = dt - dq[i]  # slack t - d
            if ds < 0.0:
                a = min(a, FRACTION_TO_BOUNDARY * (t - d) / -ds)
            ds = dt + dq[i]  # slack t + d
            if ds < 0.0:
                a = min(a, FRACTION_TO_BOUNDARY * (t + d) / -ds)
    return a


@kernel
def _soc(n, A1, A2, delta, alpha, e1, e2, out):
    """``out = alpha delta + A^T (A A^T)^-1 e`` (A: rows A1, A2 of length n); False if
    A A^T is singular."""
    a11 = 0.0
    a12 = 0.0
    a22 = 0.0
    for i in range(n):
        a11 += A1[i] * A1[i]
        a12 += A1[i] * A2[i]
        a22 += A2[i] * A2[i]
    det = a11 * a22 - a12 * a12
    if not det > 0.0:
        return False
    w1 = (a22 * e1 - a12 * e2) / det
    w2 = (a11 * e2 - a12 * e1) / det
    for i in range(n):
        out[i] = alpha * delta[i] + w1 * A1[i] + w2 * A2[i]
    return True


@kernel
def _lower_estimate(obj, q, q0, mu1, mu2, c1, c2, eps):
    """What the objective of the local optimum this start's path leads to is estimated not
    to fall below, from a converged stage of the path (see PRUNE_SAFETY): f(q) minus
    PRUNE_SAFETY times (|mu| |p - T| + BARRIER_TERMS n eps)."""
    n = q.shape[0]
    gap = math.hypot(mu1, mu2) * math.hypot(c1, c2) + BARRIER_TERMS[obj] * n * eps
    return objective(obj, q, q0) - PRUNE_SAFETY * gap


@kernel
def _near(q, q_best, dist):
    """``max_i |q_i - q_best_i| <= dist``."""
    for i in range(q.shape[0]):
        if not abs(q[i] - q_best[i]) <= dist:
            return False
    return True


@kernel
def _barrier_path(
    obj,
    l,
    b0,
    qmax,
    q0,
    T,
    q,
    t,
    eps_start,
    eps_end,
    incumbent,
    q_best,
    stop_eps,
    mu1_in,
    mu2_in,
    it_in,
):
    """Interior-point path from q (strictly inside), eps from eps_start to eps_end. Updates q
    in place; returns (t, mu1, mu2, eps, iterations, pruned): pruned when a converged stage
    with eps <= PRUNE_EPS gave a lower estimate (:func:`_lower_estimate`) above
    ``incumbent`` (the best objective found by earlier starts; inf: never), or when one
    with eps <= TIE_EPS ended within TIE_DIST of ``q_best`` (the incumbent's point, length
    n; length 0: never), at which point the path stops. It also stops at the end of a
    converged stage with eps_end < eps <= stop_eps (0.0: never; :func:`_start_handover`).
    With it_in >= 0 the path continues one stopped there: its multipliers mu1_in, mu2_in
    and iteration count it_in instead of the least-squares multipliers and 0 (it_in < 0),
    and then the same operations as the path that had not stopped."""
    n = q.shape[0]
    tx = np.empty(n)
    ty = np.empty(n)
    g = np.empty(n)
    W = np.empty(n)
    soc = np.empty(n)
    qt = np.empty(n)
    sx = np.empty(n)
    sy = np.empty(n)
    # the KKT solve's inputs and step are rows of its workspace (views taken once, here)
    work = np.empty((KKT_WORK_ROWS, n + 1))
    Wt = work[KKT_W]
    bt = work[KKT_B]
    cc = work[KKT_CC]
    A1 = work[KKT_A1]
    A2 = work[KKT_A2]
    grad = work[KKT_GRAD]
    delta = work[KKT_DELTA]
    has_t = obj == MAX_ABS
    eps = eps_start
    px, py = _chain(l, b0, q, tx, ty)
    gt, beta = _barrier_derivs(obj, q, t, q0, qmax, eps, g, W, bt)
    # least-squares multipliers: J^T mu ~ g
    j11 = 0.0
    j12 = 0.0
    j22 = 0.0
    v1 = 0.0
    v2 = 0.0
    for i in range(n):
        j11 += ty[i] * ty[i]
        j12 -= ty[i] * tx[i]
        j22 += tx[i] * tx[i]
        v1 -= ty[i] * g[i]
        v2 += tx[i] * g[i]
    det = j11 * j22 - j12 * j12
    mu1 = (j22 * v1 - j12 * v2) / det if det > 0.0 else 0.0
    mu2 = (j11 * v2 - j12 * v1) / det if det > 0.0 else 0.0
    tau_level = -1  # sum-abs: the last step's inertia-correction level (_inertia_search)
    it = 0
    if it_in >= 0:
        mu1 = mu1_in
        mu2 = mu2_in
        it = it_in
    stage_it = 0
    tau_last = 0.0  # the last inertia correction used (TAU_WARM)
    # F_eps at the current (q, t, eps) when known: the accepted trial point's value is reused
    # (the same function of the same arguments, so the same bits as evaluating it again)
    f_cur = 0.0
    f_known = False
    while it < MAX_BARRIER_ITER:
        c1 = px - T[0]
        c2 = py - T[1]
        # KKT residual of the barrier problem at eps
        res = max(abs(c1), abs(c2))
        for i in range(n):
            res = max(res, abs(g[i] - (-mu1 * ty[i] + mu2 * tx[i])))
        if has_t:
            res = max(res, abs(gt))
        converged = res <= STAGE_KAPPA * eps
        if converged or stage_it >= STAGE_ITER:
            if (
                converged
                and eps <= PRUNE_EPS
                and _lower_estimate(obj, q, q0, mu1, mu2, c1, c2, eps) > incumbent
            ):
                return t, mu1, mu2, eps, it, True
            if (
                converged
                and eps <= TIE_EPS
                and incumbent < np.inf
                and q_best.shape[0] == n
                and _near(q, q_best, TIE_DIST)
            ):
                return t, mu1, mu2, eps, it, True
            if eps <= eps_end:
                break
            if converged and eps <= stop_eps:
                break
            eps = max(eps_end, min(EPS_SHRINK * eps, eps**1.5))
            stage_it = 0
            gt, beta = _barrier_derivs(obj, q, t, q0, qmax, eps, g, W, bt)
            f_known = False
            continue
        it += 1
        stage_it += 1
        # Hessian of the Lagrangian: W + G, G from g_j = mu . tail_j; far from the
        # constraint the multiplier estimate means little, and Gauss-Newton (G = 0) steps
        gn_only = math.hypot(c1, c2) > CURVATURE_FROM
        if CURVATURE_AFTER_FIRST[obj] and eps < EPS_START:
            gn_only = False
        for i in range(n):
            gj = mu1 * tx[i] + mu2 * ty[i]
            gn = mu1 * tx[i + 1] + mu2 * ty[i + 1] if i + 1 < n else 0.0
            cc[i] = 0.0 if gn_only else gj - gn
            A1[i] = -ty[i]
            A2[i] = tx[i]
            grad[i] = g[i]
        A1[n] = 0.0
        A2[n] = 0.0
        grad[n] = gt
        tau = 0.0
        ok = False
        m1 = 0.0
        m2 = 0.0
        searched = obj == SUM_ABS
        if searched:
            ok, m1, m2, tau_level = _inertia_search(n, has_t, beta, c1, c2, W, Wt, work, tau_level)
        while not searched:
            for i in range(n):
                Wt[i] = W[i] + tau
            if GN_DIAGONAL[obj] and gn_only:
                ok, m1, m2, neg = _kkt_diagonal(n, -c1, -c2, work)
            else:
                ok, m1, m2, neg = _kkt(n, has_t, beta + tau, -c1, -c2, work, 0, True)
            if ok and neg == 0:
                break
            tau = TAU_FIRST if tau == 0.0 else tau * TAU_GROWTH
            if TAU_WARM[obj] and tau == TAU_FIRST and tau_last > 0.0:
                tau = max(TAU_FIRST, tau_last / TAU_WARM_DIV)
            if tau > TAU_MAX:
                ok = False
                break
        if not ok:
            break
        if tau > 0.0:
            tau_last = tau
        dt = delta[n] if has_t else 0.0
        nu = 2.0 * math.hypot(m1, m2) + 1e-3
        cnorm = math.hypot(c1, c2)
        f0 = f_cur if f_known else _barrier_value(obj, q, t, q0, qmax, eps)
        phi0 = f0 + nu * cnorm
        slope = -nu * cnorm
        for i in range(n):
            slope += g[i] * delta[i]
        slope += gt * dt
        dmax = abs(dt)
        for i in range(n):
            dmax = max(dmax, abs(delta[i]))
        alpha = min(
            _max_step(obj, q, t, q0, qmax, delta, dt), MAX_STEP / dmax if dmax > 0.0 else 1.0
        )
        accepted = False
        f_trial = 0.0
        for _k in range(MAX_HALVINGS):
            for i in range(n):
                qt[i] = q[i] + alpha * delta[i]
            tt = t + alpha * dt
            pxa, pya = _chain(l, b0, qt, sx, sy)
            f_trial = _barrier_value(obj, qt, tt, q0, qmax, eps)
            phi1 = f_trial + nu * math.hypot(pxa - T[0], pya - T[1])
            if phi1 <= phi0 + ARMIJO * alpha * slope:
                accepted = True
                break
            if _soc(n, A1, A2, delta, alpha, T[0] - pxa, T[1] - pya, soc):
                # second-order correction (against the Maratos effect, and the strong
                # curvature of long chains): back onto the constraint linearised at q, the
                # min-norm way (eq. 16)
                if _max_step(obj, q, t, q0, qmax, soc, alpha * dt) >= 1.0:
                    for i in range(n):
                        qt[i] = q[i] + soc[i]
                    project = PROJECT[obj] and eps < EPS_START
                    f_trial = _barrier_value(obj, qt, tt, q0, qmax, eps)
                    if not project and not f_trial <= phi0 + ARMIJO * alpha * slope:
                        # F_eps alone above the Armijo bound rejects the correction (the
                        # penalty term is >= 0 and adding it rounds monotonically): the same
                        # decision without the end-point's n sincos, which only the
                        # projection would use after a rejection
                        alpha *= 0.5
                        continue
                    pxa, pya = _chain(l, b0, qt, sx, sy)
                    phi2 = f_trial + nu * math.hypot(pxa - T[0], pya - T[1])
                    if phi2 <= phi0 + ARMIJO * alpha * slope:
                        accepted = True
                        break
                    if project:
                        accepted, pxa, pya, f_trial = _project(
                            l,
                            b0,
                            qmax,
                            q0,
                            T,
                            eps,
                            qt,
                            sx,
                            sy,
                            pxa,
                            pya,
                            f_trial,
                            nu,
                            phi0 + ARMIJO * alpha * slope,
                        )
                        if accepted:
                            break
            alpha *= 0.5
        if not accepted:
            break
        for i in range(n):
            q[i] = qt[i]
        t = tt
        mu1 += alpha * (m1 - mu1)
        mu2 += alpha * (m2 - mu2)
        # the accepted trial's end-point, tails and F_eps are those of the new q (sx, sy were
        # last written by the trial accepted): swap instead of evaluating them again
        px = pxa
        py = pya
        tx, sx = sx, tx
        ty, sy = sy, ty
        f_cur = f_trial
        f_known = True
        gt, beta = _barrier_derivs(obj, q, t, q0, qmax, eps, g, W, bt)
    return t, mu1, mu2, eps, it, False


@kernel
def _project(l, b0, qmax, q0, T, eps, qt, sx, sy, px, py, f_trial, nu, phi_max):
    """Min-norm line search: the rejected second-order correction qt (end-point (px, py),
    tails sx, sy, F_eps = f_trial) moved onto p = T by up to PROJECT_ITER Newton steps
    ``qt <- qt + J^T (J J^T)^-1 (T - p(qt))`` with the Jacobian J at qt (eq. 16 at the trial
    point; the second-order correction uses the one at q), until the merit ``F_eps + nu
    |p - T|`` is at most phi_max. Why: on a long chain the curvature of p carries a Newton
    step of 0.05-0.1 rad per joint off p = T by several b, more than one correction with the
    Jacobian at q takes back, and without this the line search halves the step (measured:
    n = 100, alpha = 1/4 on every step of a stage, linear convergence). Tried only while F_eps
    (without the penalty) is acceptable, and stopped when a step does not shrink |p - T| to
    PROJECT_RATE of its value. Updates qt, sx, sy in place; returns (accepted, px, py,
    F_eps) of the last point."""
    n = qt.shape[0]
    for _j in range(PROJECT_ITER):
        if not f_trial <= phi_max:
            return False, px, py, f_trial
        c1 = px - T[0]
        c2 = py - T[1]
        cn = math.hypot(c1, c2)
        # J J^T with the Jacobian columns (-sy_i, sx_i) (eq. 9 at qt)
        a11 = 0.0
        a12 = 0.0
        a22 = 0.0
        for i in range(n):
            a11 += sy[i] * sy[i]
            a12 -= sy[i] * sx[i]
            a22 += sx[i] * sx[i]
        det = a11 * a22 - a12 * a12
        if not det > 0.0:
            return False, px, py, f_trial
        w1 = (a12 * c2 - a22 * c1) / det
        w2 = (a12 * c1 - a11 * c2) / det
        for i in range(n):
            qt[i] += -sy[i] * w1 + sx[i] * w2
        px, py = _chain(l, b0, qt, sx, sy)
        cn_new = math.hypot(px - T[0], py - T[1])
        f_trial = _barrier_value(MIN_NORM, qt, 0.0, q0, qmax, eps)
        if f_trial + nu * cn_new <= phi_max:
            return True, px, py, f_trial
        if not cn_new <= PROJECT_RATE * cn:
            return False, px, py, f_trial
    return False, px, py, f_trial


@kernel
def _tau(k):
    """Level k >= 0 of the inertia correction: TAU_FIRST times TAU_GROWTH k times (the
    operations of the search in :func:`_barrier_path`, so the same bits)."""
    tau = TAU_FIRST
    for _k in range(k):
        tau = tau * TAU_GROWTH
    return tau


@inlined_kernel
def _inertia_try(n, has_t, beta, c1, c2, W, Wt, work, k):
    """One KKT solve of the barrier path's step with ``tau = _tau(k)`` (k = -1: tau = 0) added
    to the Hessian; returns (ok, mu1, mu2, accepted)."""
    tau = 0.0 if k < 0 else _tau(k)
    for i in range(n):
        Wt[i] = W[i] + tau
    ok, m1, m2, neg = _kkt(n, has_t, beta + tau, -c1, -c2, work, 0, True)
    return ok, m1, m2, ok and neg == 0


@inlined_kernel
def _inertia_search(n, has_t, beta, c1, c2, W, Wt, work, level):
    """The inertia correction of :func:`_barrier_path` (sum-abs): the smallest tau of 0,
    TAU_FIRST, TAU_FIRST TAU_GROWTH, ... (up to TAU_MAX) for which the reduced Hessian is
    positive definite, searched from the previous step's level instead of from 0 upwards.
    The negative eigenvalues of the reduced Hessian do not grow with tau, so below a
    rejected level every level is rejected and above an accepted one every level accepted:
    the level found is the one of the upward search (measured: the same optima on 2,000 far
    targets per n, issue 9), in about 3 tries where that took level + 2. Leaves the
    accepted step in ``work`` (the last solve). Returns (ok, mu1, mu2, level), level -1 for
    tau = 0."""
    ok, m1, m2, acc = _inertia_try(n, has_t, beta, c1, c2, W, Wt, work, -1)
    if acc:
        return ok, m1, m2, -1
    k = 0
    if level > 0:
        ok, m1, m2, acc = _inertia_try(n, has_t, beta, c1, c2, W, Wt, work, level - 1)
        if acc:
            # the smallest accepted level is at or below level - 1: down to the first rejected
            k = level - 1
            while k > 0:
                ok, m1, m2, acc = _inertia_try(n, has_t, beta, c1, c2, W, Wt, work, k - 1)
                if not acc:
                    break
                k -= 1
            if not acc:  # the last solve was the rejected one below: solve at k again
                ok, m1, m2, acc = _inertia_try(n, has_t, beta, c1, c2, W, Wt, work, k)
            return ok, m1, m2, k
        k = level
    tau = _tau(k)
    while tau <= TAU_MAX:
        ok, m1, m2, acc = _inertia_try(n, has_t, beta, c1, c2, W, Wt, work, k)
        if acc:
            return ok, m1, m2, k
        k += 1
        tau = tau * TAU_GROWTH
    return False, m1, m2, k


@inlined_kernel
def _barrier_phase(obj, l, b0, qmax, q0, T, q, t, eps_start, eps_end, incumbent, q_best):
    """:func:`_barrier_path` from a start to eps_end, without a stop (inlined: no second
    call with its reference counts)."""
    return _barrier_path(
        obj, l, b0, qmax, q0, T, q, t, eps_start, eps_end, incumbent, q_best, 0.0, 0.0, 0.0, -1
    )


# --------------------------------------------------------------------------------------
# exact active-set finish

#: roles of a joint in the finish: a variable, fixed at a bound, fixed at q0 (sum-abs: does
#: not move), tied to t (max-abs: d_i = s_i t)
_FREE, _AT_BOUND, _AT_Q0, _TIED = 0, 1, 2, 3
#: Newton steps below this (rad) end the finish's iteration; an unfinished iteration still
#: counts as converged when |p - T| <= tol and its last step was below FINISH_STALL.
FINISH_STEP = 1e-14
FINISH_STALL = 1e-9
#: A finish step longer than this (rad) means the piece was misidentified: the start fails.
FINISH_MAX_STEP = 1.0


@kernel
def _finish(obj, l, b0, qmax, q0, T, q, t, mu1, mu2, tol_c, init_mu, max_iter):
    """Newton's method on the exact KKT equations of the piece identified at q (the end of
    the barrier phase, or a start), then the multiplier sign checks (corrected one joint at a
    time). With init_mu the multipliers are first fitted by least squares on the piece.
    At most max_iter Newton iterations per active set. Updates q in place; returns
    (certified, iterations): certified means the KKT equations hold, every multiplier has
    its sign and the reduced Hessian of the piece is positive definite (second-order
    sufficient conditions, with the active multipliers nonzero)."""
    n = q.shape[0]
    role = np.empty(n, np.int64)
    sgn = np.empty(n)
    tx = np.empty(n)
    ty = np.empty(n)
    gg = np.empty(n)
    fidx = np.empty(n, np.int64)
    pre = np.empty(n)
    suf = np.empty(n)
    # the KKT solve's inputs and step are rows of its workspace (views taken once, here)
    work = np.empty((KKT_WORK_ROWS, n + 1))
    W = work[KKT_W]
    cc = work[KKT_CC]
    bvec = work[KKT_B]
    A1 = work[KKT_A1]
    A2 = work[KKT_A2]
    grad = work[KKT_GRAD]
    delta = work[KKT_DELTA]
    for i in range(n):
        d = q[i] - q0[i]
        sgn[i] = 1.0 if d >= 0.0 else -1.0
        if qmax[i] - abs(q[i]) < ID_TOL_BOUND:
            role[i] = _AT_BOUND
        elif obj == SUM_ABS and abs(d) < ID_TOL:
            role[i] = _AT_Q0
        elif obj == MAX_ABS and t - abs(d) < ID_TOL:
            role[i] = _TIED
        else:
            role[i] = _FREE
    has_t = obj == MAX_ABS
    if has_t:
        tmax = 0.0
        for i in range(n):
            if role[i] == _TIED:
                tmax = max(tmax, abs(q[i] - q0[i]))
        if tmax > 0.0:
            t = tmax
    if init_mu:
        # least squares a_i . mu = b_i over the piece's stationarity rows (J_i the Jacobian
        # column): free joints (min-norm: 2 d_i, sum-abs: sign d_i, max-abs: 0) and, for
        # max-abs, the t row sum_a s_a J_a . mu = 1
        _chain(l, b0, q, tx, ty)
        n11 = 0.0
        n12 = 0.0
        n22 = 0.0
        v1 = 0.0
        v2 = 0.0
        a1t = 0.0
        a2t = 0.0
        for i in range(n):
            if role[i] == _FREE:
                bi = 0.0
                if obj == MIN_NORM:
                    bi = 2.0 * (q[i] - q0[i])
                elif obj == SUM_ABS:
                    bi = sgn[i]
                n11 += ty[i] * ty[i]
                n12 -= ty[i] * tx[i]
                n22 += tx[i] * tx[i]
                v1 -= ty[i] * bi
                v2 += tx[i] * bi
            elif role[i] == _TIED:
                a1t -= sgn[i] * ty[i]
                a2t += sgn[i] * tx[i]
        if has_t:
            n11 += a1t * a1t
            n12 += a1t * a2t
            n22 += a2t * a2t
            v1 += a1t
            v2 += a2t
        det = n11 * n22 - n12 * n12
        if not det > 0.0:
            return False, 0
        mu1 = (n22 * v1 - n12 * v2) / det
        mu2 = (n11 * v2 - n12 * v1) / det
    nit = 0
    for _round in range(FINISH_ROUNDS):
        for i in range(n):
            if role[i] == _AT_BOUND:
                q[i] = qmax[i] if q[i] > 0.0 else -qmax[i]
            elif role[i] == _AT_Q0:
                q[i] = q0[i]
            elif role[i] == _TIED:
                q[i] = q0[i] + sgn[i] * t
        converged = False
        grown = False
        step = np.inf
        c1 = np.inf
        c2 = np.inf
        neg = 1
        for _it in range(max_iter):
            px, py = _chain(l, b0, q, tx, ty)
            c1 = px - T[0]
            c2 = py - T[1]
            if step <= FINISH_STEP:
                converged = True
                break
            m = 0
            ntied = 0
            for i in range(n):
                if role[i] == _FREE:
                    fidx[m] = i
                    m += 1
                elif role[i] == _TIED:
                    ntied += 1
            if has_t and ntied == 0:
                return False, nit
            if m + (1 if has_t else 0) < 2:
                # fewer variables than equations (a joint just went onto its bound): free the
                # joint at q0 (sum-abs) whose moment m_i = (J^T mu)_i is largest
                iw = -1
                best_m = -1.0
                for i in range(n):
                    if role[i] == _AT_Q0:
                        mi = abs(-mu1 * ty[i] + mu2 * tx[i])
                        if mi > best_m:
                            best_m = mi
                            iw = i
                if iw < 0:
                    return False, nit
                role[iw] = _FREE
                sgn[iw] = 1.0 if -mu1 * ty[iw] + mu2 * tx[iw] > 0.0 else -1.0
                grown = True
                break
            for j in range(n):
                gg[j] = mu1 * tx[j] + mu2 * ty[j]
            for k in range(m):
                f = fidx[k]
                cc[k] = gg[f] - (gg[fidx[k + 1]] if k + 1 < m else 0.0)
                W[k] = 2.0 if obj == MIN_NORM else 0.0
                A1[k] = -ty[f]
                A2[k] = tx[f]
                if obj == MIN_NORM:
                    grad[k] = 2.0 * (q[f] - q0[f])
                elif obj == SUM_ABS:
                    grad[k] = sgn[f]
                else:
                    grad[k] = 0.0
            beta = 0.0
            if has_t:
                # q_a = q0_a + s_a t on the tied joints: the t column of J and of the Hessian
                # G_ab = g_max(a, b) (sums over the tied joints by prefix / suffix sums)
                a1t = 0.0
                a2t = 0.0
                run = 0.0
                for a in range(n):
                    if role[a] == _TIED:
                        a1t -= sgn[a] * ty[a]
                        a2t += sgn[a] * tx[a]
                        beta += sgn[a] * gg[a] * (sgn[a] + 2.0 * run)
                        run += sgn[a]
                    pre[a] = run
                run = 0.0
                for a in range(n - 1, -1, -1):
                    suf[a] = run
                    if role[a] == _TIED:
                        run += sgn[a] * gg[a]
                for k in range(m):
                    f = fidx[k]
                    bvec[k] = gg[f] * pre[f] + suf[f]
                A1[m] = a1t
                A2[m] = a2t
                grad[m] = 1.0
            ok, m1, m2, neg = _kkt(m, has_t, beta, -c1, -c2, work, REFINE, False)
            if not ok:
                return False, nit
            nit += 1
            step = 0.0
            for k in range(m):
                q[fidx[k]] += delta[k]
                step = max(step, abs(delta[k]))
            if has_t:
                t += delta[m]
                step = max(step, abs(delta[m]))
            if not step <= FINISH_MAX_STEP:
                return False, nit  # not the piece of a nearby KKT point
            if has_t:
                for a in range(n):
                    if role[a] == _TIED:
                        q[a] = q0[a] + sgn[a] * t
            mu1 = m1
            mu2 = m2
        if grown:
            continue
        if not converged:
            if not (math.hypot(c1, c2) <= tol_c and step <= FINISH_STALL):
                return False, nit
        if not math.hypot(c1, c2) <= tol_c:
            return False, nit
        # primal conditions of the piece: free joints inside the bounds, on their side of q0
        # (sum-abs) or within t (max-abs); all violations are moved at once
        changed = False
        for i in range(n):
            if role[i] != _FREE:
                continue
            d = q[i] - q0[i]
            if abs(q[i]) > qmax[i]:
                role[i] = _AT_BOUND
                changed = True
            elif obj == SUM_ABS and sgn[i] * d <= 0.0:
                role[i] = _AT_Q0
                changed = True
            elif obj == MAX_ABS and abs(d) > t:
                role[i] = _TIED
                sgn[i] = 1.0 if d >= 0.0 else -1.0
                changed = True
        if has_t and t < 0.0:
            return False, nit
        if changed:
            continue
        # dual conditions: the multiplier of every active constraint has the right sign
        # (m_i = (J^T mu)_i; stationarity of the Lagrangian f - mu . (p - T)); the worst
        # violation is released
        worst = MULT_TOL
        iw = -1
        for i in range(n):
            mi = -mu1 * ty[i] + mu2 * tx[i]
            d = q[i] - q0[i]
            v = 0.0
            if role[i] == _AT_BOUND:
                side = 1.0 if q[i] > 0.0 else -1.0
                if obj == MIN_NORM:
                    v = side * (2.0 * d - mi)
                elif obj == SUM_ABS:
                    v = side * (sgn[i] - mi)
                else:
                    v = -side * mi
            elif role[i] == _AT_Q0:
                v = abs(mi) - 1.0
            elif role[i] == _TIED:
                v = -sgn[i] * mi
            if v > worst:
                worst = v
                iw = i
        if iw < 0:
            # first-order conditions hold; second order: the reduced Hessian of the piece
            # (from the inertia of the last KKT solve) must be positive definite
            return neg == 0, nit
        if role[iw] == _AT_Q0:
            sgn[iw] = 1.0 if -mu1 * ty[iw] + mu2 * tx[iw] > 0.0 else -1.0
        role[iw] = _FREE
    return False, nit


# --------------------------------------------------------------------------------------
# one start


@kernel
def _admissible(l, b0, lim, T, q, tol_c):
    """|q_i| < q_lim_i and |p(q) - T| <= tol."""
    n = q.shape[0]
    for i in range(n):
        if not abs(q[i]) < lim[i]:
            return False
    tx = np.empty(n)
    ty = np.empty(n)
    px, py = _chain(l, b0, q, tx, ty)
    return math.hypot(px - T[0], py - T[1]) <= tol_c


@kernel
def run_start(obj, l, b0, qmax, lim, q0, T, start, tol_c, q):
    """The local solver from one start: barrier phase, exact finish, admissibility.
    Writes the point into q; returns (certified admissible KKT point, objective, iterations)."""
    return _run_start(obj, l, b0, qmax, lim, q0, T, start, tol_c, q, np.inf)


@kernel
def _run_start(obj, l, b0, qmax, lim, q0, T, start, tol_c, q, incumbent):
    """:func:`run_start`, abandoned (returns not certified) when its path's lower estimate
    exceeds ``incumbent`` (see PRUNE_SAFETY; inf: run to the end); the tie rule (TIE_DIST)
    off."""
    return _run_start_near(obj, l, b0, qmax, lim, q0, T, start, tol_c, q, incumbent, q[:0])


@kernel
def _run_start_near(obj, l, b0, qmax, lim, q0, T, start, tol_c, q, incumbent, q_best):
    """:func:`_run_start`, also abandoned when a late stage of its path comes within TIE_DIST
    of ``q_best``, the point of ``incumbent`` (see TIE_EPS; length 0: the rule off)."""
    n = q.shape[0]
    t = 0.0
    for i in range(n):
        q[i] = min(max(start[i], -START_FRACTION * qmax[i]), START_FRACTION * qmax[i])
        t = max(t, abs(q[i] - q0[i]))
    t = 1.05 * t + 1e-2  # max-abs: strictly above every |d_i|
    if HANDOVER_STAGE[obj] > 0:
        # sum-abs: the finish from an earlier stage of the same path
        return _start_handover(obj, l, b0, qmax, lim, q0, T, tol_c, q, t, incumbent, q_best)
    # the finish certifies its point, so it is tried even where the path stopped early
    # (rounding can stall the merit function near EPS_END)
    t, mu1, mu2, _eps, it, pruned = _barrier_phase(
        obj, l, b0, qmax, q0, T, q, t, EPS_START, EPS_END[obj], incumbent, q_best
    )
    if pruned:
        return False, objective(obj, q, q0), it
    ok, it2 = _finish(obj, l, b0, qmax, q0, T, q, t, mu1, mu2, tol_c, False, FINISH_ITER)
    ok = ok and _admissible(l, b0, lim, T, q, tol_c)
    return ok, objective(obj, q, q0), it + it2


@kernel
def _stage_eps(obj, k):
    """The barrier parameter of stage k of the path (k = 0: EPS_START), by the recurrence of
    :func:`_barrier_path` (the same operations, so the same bits)."""
    eps = EPS_START
    for _k in range(k):
        eps = max(EPS_END[obj], min(EPS_SHRINK * eps, eps**1.5))
    return eps


@kernel
def _start_handover(obj, l, b0, qmax, lim, q0, T, tol_c, q, t, incumbent, q_best):
    """:func:`_run_start_near` with the handover of HANDOVER_STAGE (q: the clipped start, t:
    max-abs's start): the path stops at the end of every converged stage from that one on,
    and the exact finish is tried from there; where its point is not kept (see
    HANDOVER_STAGE), the path runs on from that stage as without the stop."""
    n = q.shape[0]
    stop = _stage_eps(obj, HANDOVER_STAGE[obj])
    eps_start = EPS_START
    mu1 = 0.0
    mu2 = 0.0
    it = -1
    it2 = 0
    qf = np.empty(n)
    at_q0 = np.empty(n, np.bool_)
    while True:
        t, mu1, mu2, eps, it, pruned = _barrier_path(
            obj,
            l,
            b0,
            qmax,
            q0,
            T,
            q,
            t,
            eps_start,
            EPS_END[obj],
            incumbent,
            q_best,
            stop,
            mu1,
            mu2,
            it,
        )
        if pruned:
            return False, objective(obj, q, q0), it + it2
        # stopped at a stage's end when converged there: a path that ends otherwise (no
        # descent step, MAX_BARRIER_ITER) ends unconverged or out of iterations, or at EPS_END,
        # and then goes to the finish as without the stop
        if not (
            EPS_END[obj] < eps <= stop
            and it < MAX_BARRIER_ITER
            and _stage_converged(obj, l, b0, qmax, q0, T, q, t, mu1, mu2, eps)
        ):
            break
        # the finish's identification relative to eps (see HANDOVER_STAGE): the identified
        # joints are put on their piece, which the finish then recognises
        for i in range(n):
            qf[i] = q[i]
            at_q0[i] = False
            if abs(qf[i] - q0[i]) < HANDOVER_KINK * eps:
                qf[i] = q0[i]
                at_q0[i] = True
            elif qmax[i] - abs(qf[i]) < HANDOVER_BOUND * eps:
                qf[i] = qmax[i] if qf[i] > 0.0 else -qmax[i]
        ok, nit = _finish(obj, l, b0, qmax, q0, T, qf, t, mu1, mu2, tol_c, False, HANDOVER_ITER)
        it2 += nit
        ok = ok and _admissible(l, b0, lim, T, qf, tol_c) and _near(qf, q, HANDOVER_DIST)
        for i in range(n):
            if at_q0[i] and qf[i] != q0[i]:
                # a joint put at q0 that the finish released (its multiplier said it moves):
                # the finish then walked from a wrong piece, which can end at a neighbouring
                # optimum (measured): not kept
                ok = False
        if ok:
            q[:] = qf
            return True, objective(obj, q, q0), it + it2
        # the rest of the path, from the stage's end (the same eps as without the stop)
        eps_start = max(EPS_END[obj], min(EPS_SHRINK * eps, eps**1.5))
        stop = eps_start
    ok, it3 = _finish(obj, l, b0, qmax, q0, T, q, t, mu1, mu2, tol_c, False, FINISH_ITER)
    ok = ok and _admissible(l, b0, lim, T, q, tol_c)
    return ok, objective(obj, q, q0), it + it2 + it3


@kernel
def _stage_converged(obj, l, b0, qmax, q0, T, q, t, mu1, mu2, eps):
    """The barrier path's stage test at (q, t, mu, eps): KKT residual <= STAGE_KAPPA eps
    (the same operations as :func:`_barrier_path`'s, so the same answer)."""
    n = q.shape[0]
    tx = np.empty(n)
    ty = np.empty(n)
    g = np.empty(n)
    W = np.empty(n)
    bt = np.empty(n)
    px, py = _chain(l, b0, q, tx, ty)
    gt, _beta = _barrier_derivs(obj, q, t, q0, qmax, eps, g, W, bt)
    res = max(abs(px - T[0]), abs(py - T[1]))
    for i in range(n):
        res = max(res, abs(g[i] - (-mu1 * ty[i] + mu2 * tx[i])))
    if obj == MAX_ABS:
        res = max(res, abs(gt))
    return res <= STAGE_KAPPA * eps


# --------------------------------------------------------------------------------------
# starts


#: local solves per target: q0 and SCAN_STARTS scanned configurations
N_STARTS = 1 + SCAN_STARTS


@kernel
def _two_link(la, lb, px, py, phi_prev, tx, ty, elbow):
    """Closed form of the last two joints (eq. 7) from joint n-1 at (px, py) with the link
    before it at angle phi_prev, to the target (tx, ty): (ok, q_{n-1}, q_n)."""
    vx = tx - px
    vy = ty - py
    C = (vx * vx + vy * vy - la * la - lb * lb) / (2.0 * la * lb)
    if not abs(C) <= 1.0:
        return False, 0.0, 0.0
    S = elbow * math.sqrt(1.0 - C * C)
    qb = math.atan2(S, C)
    qa = math.atan2(vy, vx) - math.atan2(lb * S, la + lb * C) - phi_prev
    qa = math.pi - ((math.pi - qa) % (2.0 * math.pi))  # wrap to (-pi, pi]
    return True, qa, qb


@kernel
def _aim(l, b0, q, links, T):
    """Joint 1's angle that points the chord of the first ``links`` links of q (q_1 = 0)
    at T."""
    px = 0.0
    py = 0.0
    ph = 0.0
    for i in range(links):
        ph += q[i]
        px += l[i] * math.cos(ph)
        py += l[i] * math.sin(ph)
    rho = math.atan2(T[1], T[0] - b0) - math.atan2(py, px)
    return math.pi - ((math.pi - rho) % (2.0 * math.pi))


@kernel
def _combine(obj, base, d):
    if obj == MIN_NORM:
        return base + d * d
    if obj == SUM_ABS:
        return base + abs(d)
    return max(base, abs(d))


#: The scan's helpers below run about a thousand times per target. Each reads every array
#: element it needs on all of its paths (hoisted out of branches, the family chosen by the
#: caller): numba then proves their array arguments need no reference counts, which it does
#: not where an array is read in one branch only (an atomic increment and decrement per
#: array per call: measured 6 per _scan_head call). The values and the operations on them
#: are the same.


@kernel
def _grid_u(s):
    """The grid coordinate in (-1, 1) of scan value s."""
    return (s + 0.5) / SCAN_VALUES * 2.0 - 1.0


@kernel
def _scan_head(obj, l, b0, qmax, q0, T, P, phi, fam, j, s):
    """The first n - 2 joints of scanned configuration s of a scan line (fam 0: joint j at
    grid value s, others at q0; fam 1: joints 1..n-2 all moved by the same grid value s;
    fam 2: joints 2..n-2 bent by it, joint 1 aiming at T). Returns (ok, base, px, py,
    phi_prev, kappa): ok False where a joint leaves START_FRACTION of its bound; base the
    objective of these joints, (px, py) joint n-1, phi_prev the angle of link n - 2, kappa
    the line's parameter. Independent of the elbow, so both elbows share it. (The scan
    itself calls the family's kernel directly: target_starts.)"""
    u = _grid_u(s)
    if fam == 0:
        return _head_joint(obj, qmax, q0, P, phi, j, u)
    if fam == 2:
        return _head_bend(obj, l, b0, qmax, q0, T, u)
    return _head_shift(obj, l, b0, qmax, q0, u)


@kernel
def _head_joint(obj, qmax, q0, P, phi, j, u):
    """:func:`_scan_head` of family 0 at grid coordinate u."""
    n = q0.shape[0]
    q_j = u * START_FRACTION * qmax[j]
    kappa = q_j - q0[j]
    # joints j+1 .. rotate rigidly about joint j by kappa
    ca = math.cos(kappa)
    sa = math.sin(kappa)
    rx = P[n - 2, 0] - P[j, 0]
    ry = P[n - 2, 1] - P[j, 1]
    px = P[j, 0] + ca * rx - sa * ry
    py = P[j, 1] + sa * rx + ca * ry
    phi_prev = phi[n - 3] + kappa
    base = _combine(obj, 0.0, kappa)
    return True, base, px, py, phi_prev, kappa


@kernel
def _head_bend(obj, l, b0, qmax, q0, T, u):
    """:func:`_scan_head` of family 2 at grid coordinate u."""
    n = q0.shape[0]
    qmax0 = qmax[0]
    tx = T[0]
    ty = T[1]
    # joints 2..n-2 bent by kappa, joint 1 aiming the chord joint 1 -> joint n-1 at T
    # total bend up to 1.5 pi: finer steps on long chains
    kappa = u * min(START_FRACTION * qmax[1], 1.5 * math.pi / (n - 3))
    px = 0.0
    py = 0.0
    ph = 0.0
    base = 0.0
    for i in range(n - 2):
        qi = 0.0 if i == 0 else kappa
        if not abs(qi) < START_FRACTION * qmax[i]:
            return False, 0.0, 0.0, 0.0, 0.0, kappa
        ph += qi
        px += l[i] * math.cos(ph)
        py += l[i] * math.sin(ph)
    rho = math.atan2(ty, tx - b0) - math.atan2(py, px)
    rho = math.pi - ((math.pi - rho) % (2.0 * math.pi))
    if not abs(rho) < START_FRACTION * qmax0:
        return False, 0.0, 0.0, 0.0, 0.0, kappa
    cr = math.cos(rho)
    sr = math.sin(rho)
    px, py = b0 + cr * px - sr * py, sr * px + cr * py
    phi_prev = ph + rho
    base = _combine(obj, 0.0, rho - q0[0])
    for i in range(1, n - 2):
        base = _combine(obj, base, kappa - q0[i])
    return True, base, px, py, phi_prev, kappa


@kernel
def _head_shift(obj, l, b0, qmax, q0, u):
    """:func:`_scan_head` of family 1 at grid coordinate u."""
    n = q0.shape[0]
    kappa = u * math.pi / (n - 2)
    px = b0
    py = 0.0
    ph = 0.0
    base = 0.0
    for i in range(n - 2):
        qi = q0[i] + kappa
        if not abs(qi) < START_FRACTION * qmax[i]:
            return False, 0.0, 0.0, 0.0, 0.0, kappa
        ph += qi
        px += l[i] * math.cos(ph)
        py += l[i] * math.sin(ph)
        base = _combine(obj, base, kappa)
    phi_prev = ph
    return True, base, px, py, phi_prev, kappa


@kernel
def _scan_complete(obj, l, qmax, q0, T, base, px, py, phi_prev, elbow):
    """A scanned head completed by eq. (7) on one elbow: (value, q_{n-1}, q_n), value inf
    where the completion does not exist or leaves START_FRACTION of the bounds."""
    n = q0.shape[0]
    la = l[n - 2]
    lb = l[n - 1]
    qmax_a = qmax[n - 2]
    qmax_b = qmax[n - 1]
    q0_a = q0[n - 2]
    q0_b = q0[n - 1]
    ok, qa, qb = _two_link(la, lb, px, py, phi_prev, T[0], T[1], elbow)
    if not ok:
        return np.inf, 0.0, 0.0
    if not (abs(qa) < START_FRACTION * qmax_a and abs(qb) < START_FRACTION * qmax_b):
        return np.inf, 0.0, 0.0
    v = _combine(obj, base, qa - q0_a)
    v = _combine(obj, v, qb - q0_b)
    return v, qa, qb


@kernel
def target_starts(obj, l, b0, qmax, q0, T, starts, valid):
    """The N_STARTS starts of one target: q0, then the SCAN_STARTS best local minima (along
    each scan line) of the scanned configurations that solve p(q) = T exactly."""
    n = q0.shape[0]
    P = np.empty((n, 2))  # joint positions at q0
    phi = np.empty(n)
    P[0, 0] = b0
    P[0, 1] = 0.0
    ph = 0.0
    for i in range(n):
        ph += q0[i]
        phi[i] = ph
        if i + 1 < n:
            P[i + 1, 0] = P[i, 0] + l[i] * math.cos(ph)
            P[i + 1, 1] = P[i, 1] + l[i] * math.sin(ph)
    for k in range(N_STARTS):
        valid[k] = False
    for i in range(n):
        starts[0, i] = q0[i]
    valid[0] = True
    best_v = np.full(SCAN_STARTS, np.inf)
    best_fam = np.zeros(SCAN_STARTS, np.int64)
    best_j = np.zeros(SCAN_STARTS, np.int64)
    best_s = np.zeros(SCAN_STARTS, np.int64)
    best_e = np.zeros(SCAN_STARTS)
    vals = np.empty(SCAN_VALUES)
    # the heads (first n - 2 joints) of one scan line, shared by both elbows
    head_ok = np.empty(SCAN_VALUES, np.bool_)
    head_base = np.empty(SCAN_VALUES)
    head_px = np.empty(SCAN_VALUES)
    head_py = np.empty(SCAN_VALUES)
    head_phi = np.empty(SCAN_VALUES)
    n_free = n - 2
    n_lines = min(n_free, SCAN_JOINTS)
    for fam in range(3):
        for jj in range(n_lines if fam == 0 else 1):
            # joints spread evenly over 0 .. n-3
            j = (jj * (n_free - 1)) // (n_lines - 1) if n_lines > 1 else 0
            for s in range(SCAN_VALUES):
                # _scan_head's dispatch written out: a call of it per value would cost the
                # reference counts of its array arguments (see above)
                u = _grid_u(s)
                if fam == 0:
                    ok_s, base_s, px_s, py_s, phi_s, _kappa = _head_joint(
                        obj, qmax, q0, P, phi, j, u
                    )
                elif fam == 2:
                    ok_s, base_s, px_s, py_s, phi_s, _kappa = _head_bend(obj, l, b0, qmax, q0, T, u)
                else:
                    ok_s, base_s, px_s, py_s, phi_s, _kappa = _head_shift(obj, l, b0, qmax, q0, u)
                head_ok[s] = ok_s
                head_base[s] = base_s
                head_px[s] = px_s
                head_py[s] = py_s
                head_phi[s] = phi_s
            for e in range(2):
                elbow = 1.0 if e == 0 else -1.0
                for s in range(SCAN_VALUES):
                    vals[s] = np.inf
                    if head_ok[s]:
                        v_s, _qa, _qb = _scan_complete(
                            obj,
                            l,
                            qmax,
                            q0,
                            T,
                            head_base[s],
                            head_px[s],
                            head_py[s],
                            head_phi[s],
                            elbow,
                        )
                        vals[s] = v_s
                for s in range(SCAN_VALUES):
                    v = vals[s]
                    if not v < np.inf:
                        continue
                    if s > 0 and vals[s - 1] < v:
                        continue
                    if s + 1 < SCAN_VALUES and vals[s + 1] <= v:
                        continue
                    # a local minimum along the line: insert into the sorted best list
                    k = SCAN_STARTS
                    while k > 0 and best_v[k - 1] > v:
                        k -= 1
                    if k >= SCAN_STARTS:
                        continue
                    for kk in range(SCAN_STARTS - 1, k, -1):
                        best_v[kk] = best_v[kk - 1]
                        best_fam[kk] = best_fam[kk - 1]
                        best_j[kk] = best_j[kk - 1]
                        best_s[kk] = best_s[kk - 1]
                        best_e[kk] = best_e[kk - 1]
                    best_v[k] = v
                    best_fam[k] = fam
                    best_j[k] = j
                    best_s[k] = s
                    best_e[k] = elbow
    for k in range(SCAN_STARTS):
        if not best_v[k] < np.inf:
            continue
        fam = best_fam[k]
        j = best_j[k]
        _ok, base, px, py, phi_prev, kappa = _scan_head(
            obj, l, b0, qmax, q0, T, P, phi, fam, j, best_s[k]
        )
        _v, qa, qb = _scan_complete(obj, l, qmax, q0, T, base, px, py, phi_prev, best_e[k])
        for i in range(n - 2):
            if fam == 2:
                starts[1 + k, i] = kappa if i > 0 else 0.0
            else:
                starts[1 + k, i] = q0[i] + (kappa if (fam == 1 or i == j) else 0.0)
        if fam == 2:
            # joint 1's aiming angle: from the completed configuration's chord
            starts[1 + k, 0] = _aim(l, b0, starts[1 + k], n - 2, T)
        starts[1 + k, n - 2] = qa
        starts[1 + k, n - 1] = qb
        valid[1 + k] = True
    # slots the scan left empty (long chains, where few scanned shapes close exactly):
    # uniform bends of joints 2..n aimed at T by joint 1, c = 0, +-0.2, +-0.5, +-0.8 of qmax
    # (of 1.5 pi / (n - 1) on long chains: a total bend up to 1.5 pi, not a spiral)
    nb = 0
    for k in range(1, N_STARTS):
        if valid[k]:
            continue
        c = BENDS[nb % BENDS.shape[0]]
        nb += 1
        starts[k, 0] = 0.0
        for i in range(1, n):
            starts[k, i] = c * min(START_FRACTION * qmax[i], 1.5 * math.pi / (n - 1))
        starts[k, 0] = _aim(l, b0, starts[k], n, T)
        valid[k] = True


@kernel
def better(f, best):
    """f beats best by more than the tie tolerance 1e-12 (1 + |best|)."""
    return f < best - 1e-12 * (1.0 + abs(best))


@kernel
def solve_target(obj, l, b0, qmax, lim, q0, T, tol_c, q_out):
    """One target: every start, the best certified admissible optimum into q_out.
    Returns (found, objective)."""
    n = q0.shape[0]
    starts = np.empty((N_STARTS, n))
    valid = np.empty(N_STARTS, np.bool_)
    target_starts(obj, l, b0, qmax, q0, T, starts, valid)
    q = np.empty(n)
    found = False
    best = np.inf
    for k in range(N_STARTS):
        if not valid[k]:
            continue
        # a start whose path is estimated to end above the best so far, or at the best
        # point so far (q_out, once found), is abandoned early
        ok, f, _nit = _run_start_near(
            obj, l, b0, qmax, lim, q0, T, starts[k], tol_c, q, best, q_out if found else q[:0]
        )
        if ok and (not found or better(f, best)):
            found = True
            best = f
            q_out[:] = q
    return found, best


@parallel_kernel
def solve_batch(obj, l, b0, qmax, lim, q0, Ts, tol_c, Q, F, found):
    """solve_target for every row of Ts (over the cores)."""
    for i in prange(Ts.shape[0]):
        ok, f = solve_target(obj, l, b0, qmax, lim, q0, Ts[i], tol_c, Q[i])
        found[i] = ok
        F[i] = f
