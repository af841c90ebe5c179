"""Compiled kernels of the exact n = 3 redundancy solver (paper eq. 6-9; issue 9).

One target is solved by :func:`_solve_target` with small fixed-size scratch arrays; the batch
kernel :func:`solve_batch` runs the same function for every target (``prange`` over chunks of
targets, each chunk with its own scratch), so a batch answer equals the one-by-one answer
(:func:`solve_one`) bit for bit.

The method (documented for users in :func:`dualtriangle.redundancy.ik`, guarantees in
docs/conventions.md, "Solver guarantees"):

1. **Pieces** (:func:`_pieces`). With ``T - P1 = r (cos psi, sin psi)`` and ``u = q1 - psi``,
   joint 2 sits at distance d from T, ``d^2 = r^2 + l1^2 - 2 l1 r cos u``, and eq. (7) gives
   (q2, q3) on two branches. With ``w = 1 - cos q3 = ((l2 + l3)^2 - d^2) / (2 l2 l3)``:
   ``w = K (cos u - cos u_f) + w_f``, ``K = l1 r / (l2 l3)``, anchored at the reach fold
   ``u_f = +-alpha_hi`` (``d = l2 + l3``, ``w_f = 0``) or at ``u_f = +-pi`` (``w_f = w(pi) > 0``)
   when there is no fold. ``w`` is monotone in ``|u|``, so joint 3 is admissible exactly on
   ``|u| >= alpha_3``; with the q1 window this leaves at most 6 pieces (2 arcs x 3 turns of
   q1), each parametrised by ``s`` in [0, 1] with ``u = u_f + e``,
   ``e = estart + sigma * length * sin^2(pi s / 2)`` (s = 0 on the fold side: the sqrt-type
   fold becomes smooth in s).
2. **Grid** (:func:`_grid_values`): ``grid_points`` values of s per piece (16 by default),
   both branches; the best admissible grid value V.
3. **Cells** (:func:`_scan_cells`), with proven bounds: the curve's length in a cell
   (:func:`_arc_bound`) and Lipschitz constants of every candidate function and of its
   derivative along the curve (:func:`_lipschitz_constants`). A cell is dropped where the
   objective's Lipschitz lower bound exceeds the best value found or q2 is provably beyond its
   limit throughout (also where q1 or q3, monotone on a piece, are beyond theirs at both
   ends). In a kept cell every function is shown to have no root or to be monotone
   (:func:`_classify`), so that a sign change brackets its only root; a cell the bounds cannot
   decide is halved (for min-norm's dq . t after a second look with per-joint bounds,
   :func:`_min_norm_second_look`). Past the halving limit the first wave's rule decides
   (:func:`_brackets`): a function with the same sign at both ends whose derivative turns
   towards zero has its extremum located (ITP on the derivative) and, where it changes sign
   there, two brackets.
4. **Refinement** (:func:`_itp`): scalar ITP (Oliveira & Takahashi 2021) to the resolution of
   s; both ends of every refined bracket and the admissible grid points within the tie
   tolerance of V are the candidates.
5. **Choice** (:func:`_choose`): the deterministic tie rule.

q2 and q3 are atan2 values (eq. 7); the sines and cosines of q2, q3 and q2 + q3 that the
candidate functions and the tangent need are taken from the same complex product instead of
sin / cos calls (``exp(i q2) = P / |P|``, ``exp(i q3) = C3 + i S3``, angle addition:
:func:`_point_trig`, :func:`_curve_point_trig`), within a few ulps of libm's at those q.
On the grid the sine and cosine of e/2 and the three atan2 are inlined polynomials (fdlibm's:
:func:`_sincos`, :func:`_atan2`, within 1 ulp of libm's) without calls or branches, so that its
loops run on vectors (:func:`_grid_values`); the refinement keeps libm's functions. The two
agree to the rounding level, which the bounds' rounding allowance covers.

Everything a tolerance is, is named once below.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import inlined_kernel, kernel, parallel_kernel, prange

__all__ = ["OBJECTIVE_CODES", "solve_batch", "solve_one"]

#: Objective codes of the kernels (the public names are in ``redundancy.OBJECTIVES``).
SUM_ABS, MAX_ABS, MIN_NORM = 0, 1, 2
OBJECTIVE_CODES = {"sum-abs": SUM_ABS, "max-abs": MAX_ABS, "min-norm": MIN_NORM}
#: Number of candidate functions per objective code (see :func:`_candidate_functions`).
_N_FUNCTIONS = np.array([10, 15, 4])
_MAX_FUNCTIONS = 15
#: min-norm uses 4 of the 15 slots; with derivatives, slots _MN_T .. _MN_T + 5 of dF hold t
#: and Dt, and slots 4-6 of the Lipschitz arrays the constants of t_i and d_i.
_MN_T = 4
#: In min-norm's records (:func:`_record`) slots _MN_TRIG .. _MN_TRIG + 3 of dF hold cos q2,
#: sin q2, cos(q2 + q3), sin(q2 + q3), for the bounds of :func:`_min_norm_partials`.
_MN_TRIG = 10

#: Lipschitz constants of the "distance" D (the objective, or its square root for min-norm)
#: with respect to the Euclidean norm of joint space, per objective code.
_LIPSCHITZ = np.array([math.sqrt(3.0), 1.0, 1.0])
#: A cell where the bounds cannot decide is halved, to at most 2^-MAX_HALVINGS of a grid
#: cell and at most MAX_CELL_HALVINGS times per grid cell (then the first wave's rule decides
#: what is left: see :func:`_scan_cells`). Halvings stop where rounding would blur the bounds
#: (a double root) or where a function has roots too close to separate.
MAX_HALVINGS = 24
MAX_CELL_HALVINGS = 48
# what the bounds show about a candidate function on a cell (:func:`_classify`)
_NO_ROOT, _MONOTONE, _UNDECIDED = 0, 1, 2
#: Objective values within TIE_REL (1 + |V|) of the best V count as ties.
TIE_REL = 1e-12
#: Among ties the leader's neighbourhood in q1 (rad) within which the best value is taken.
TIE_Q1_NEIGHBOURHOOD = 1e-3
#: Brackets of candidate functions are refined to this width in s (the resolution of s).
S_RESOLUTION = 2.0**-54
#: The extremum of a function in a cell is located to this width in s: only the sign of the
#: function there matters (each split bracket is checked for a sign change), and an error of
#: 2^-30 in s changes the function there by O(2^-60).
EXTREMUM_RESOLUTION = 2.0**-30
#: Iteration cap of the ITP refinement (it needs at most ~56 halvings of [0, 1] to 2^-54).
ITP_MAX_ITER = 80

# Pieces: rows of a (MAX_PIECES, _PIECE_FIELDS) array, columns named here.
MAX_PIECES = 6
_ESTART, _SIGMA, _LENGTH, _CUF, _SUF, _K, _WF, _R, _Q1F = range(9)
_PIECE_FIELDS = 9
# Grid rows per piece in the scratch array: the curve, and f and D of both branches.
# (and cos q3, t2 of both branches, for :func:`_arc_bound`; |sin q3| and cos q2, sin q2 of
# both branches, for the records of :func:`_record`).
_G_Q1, _G_Q2P, _G_Q2M, _G_Q3P, _G_FP, _G_FM, _G_DP, _G_DM, _G_C3, _G_T2P, _G_T2M = range(11)
_G_S3, _G_C2P, _G_S2P, _G_C2M, _G_S2M = range(11, 16)
# (and P's factors a, b, c, d and |P|, between the passes of :func:`_grid_values`)
_G_A, _G_B, _G_C, _G_D, _G_NORM = range(16, 21)
# (and d^2 = |T - P2|^2 and the factors l1 / d, l3 (l2 + l3) / d^2 of :func:`_arc_bound`)
_G_D2, _G_F1, _G_F3 = range(21, 24)
_GRID_ROWS = 24
# Records of the cell stack (:func:`_record`): s, q, D, then the candidate functions and
# their derivatives along the flow.
_R_S, _R_Q1, _R_Q2, _R_Q3, _R_D, _R_C3, _R_T2 = range(7)
_R_F = 7
_R_DF = _R_F + 15
_REC = _R_DF + 15
# Candidate buffer columns.
_C_Q1, _C_Q2, _C_Q3, _C_F = range(4)
_CAND_START = 128
# Rows of the candidate-function scratch: the classification of every function on the cell
# being scanned (row _F_STATE); q at the ends of the bracket :func:`_itp` returns (rows
# _F_END_A, _F_END_B: q1, q2, q3 and in column _F_KNOWN 1.0 where the end was evaluated, 0.0
# where it is an end of the initial bracket); values and derivatives at the evaluation point
# (row _F_EVAL, whose q is in row _F_Q).
_F_ROWS = 5
_F_STATE = 0
_F_END_A = 1
_F_END_B = 2
_F_Q = 3
_F_EVAL = 4
_F_KNOWN = 3

_TWO_PI = 2.0 * math.pi
_HALF_PI = 0.5 * math.pi

# :func:`_atan2`'s constants (fdlibm's s_atan.c and e_atan2.c, Sun Microsystems 1993): the
# odd polynomial of atan on |t| <= 7/16, and atan(c) = hi + lo (two doubles) at c = 1/2, 1,
# 3/2 and infinity; pi = _PI_HI + _PI_LO
_ATAN_POLY = (
    3.33333333333329318027e-01, -1.99999999998764832476e-01, 1.42857142725034663711e-01,
    -1.11111104054623557880e-01, 9.09088713343650656196e-02, -7.69187620504482999495e-02,
    6.66107313738753120669e-02, -5.83357013379057348645e-02, 4.97687799461593236017e-02,
    -3.65315727442169155270e-02, 1.62858201153657823623e-02,
)  # fmt: skip
_ATAN_HALF_HI, _ATAN_HALF_LO = 4.63647609000806093515e-01, 2.26987774529616870924e-17
_ATAN_ONE_HI, _ATAN_ONE_LO = 7.85398163397448278999e-01, 3.06161699786838301793e-17
_ATAN_3HALF_HI, _ATAN_3HALF_LO = 9.82793723247329054082e-01, 1.39033110312309984516e-17
_ATAN_INF_HI, _ATAN_INF_LO = 1.57079632679489655800e00, 6.12323399573676603587e-17
_PI_HI, _PI_LO = 3.1415926535897931160e00, 1.2246467991473531772e-16
# :func:`_sincos`'s constants (fdlibm's k_sin.c, k_cos.c, e_rem_pio2.c): the polynomials of
# sin and cos on |r| <= pi/4, and pi/2 = _PIO2_1 + _PIO2_1T (_PIO2_1 of 33 bits, so that
# k _PIO2_1 is exact for |k| < 2^20)
_SIN_POLY = (
    -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04,
    2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10,
)  # fmt: skip
_COS_POLY = (
    4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05,
    -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11,
)  # fmt: skip
_PIO2_1, _PIO2_1T = 1.57079632673412561417e00, 6.07710050650619224932e-11
_INV_PIO2 = 6.36619772367581382433e-01


# the cell scan's helpers: inlined into their callers (see _jit.inlined_kernel); the entry
# points, the loops that call these helpers, and the refinement (_itp, _brackets,
# _refine_and_push: one or two calls per target; inlined they doubled the compile time for no
# measurable speed) stay kernel
_inlined = inlined_kernel


@_inlined
def _half_angle(one_minus_c, one_plus_c):
    """``acos(c)`` from ``1 - c`` and ``1 + c`` (accurate near c = +-1; clipped to [0, pi])."""
    return 2.0 * math.atan2(math.sqrt(max(one_minus_c, 0.0)), math.sqrt(max(one_plus_c, 0.0)))


@_inlined
def _atan2(y, x):
    """``atan2(y, x)`` without a call or a branch, within 1 ulp of libm's ``math.atan2``: the
    grid's angles (:func:`_grid_angles`), in a loop the compiler can run on vectors.

    fdlibm's method (s_atan.c, e_atan2.c): with ``a = |y|``, ``b = |x|``, atan(a / b) =
    ``atan(c) + atan(t)``, ``t = (a - c b) / (b + c a)`` for c = 0, 1/2, 1, 3/2 by the ratio
    a / b (``t = -b / a`` about infinity; one division in every case, from a and b directly),
    so that |t| <= 7/16, then fdlibm's polynomial; atan(c) in two doubles. The quadrant from
    the signs of x and y (``copysign``), pi in two doubles (about the y axis, pi/2 -+
    atan(b / a) directly). Zeros, infinities and NaN give libm's values (a = b: t = 0
    exactly, also for two infinities; a = b = 0: t = 0). Finite arguments must stay below
    1e307 in magnitude (``2 b + a`` must not overflow; the grid's are of the order of the
    arm's size squared). Measured against ``math.atan2``: at most 1 ulp apart on 6e6 random
    arguments (normal, a wide exponent range, the unit circle, near the axes and the
    diagonals, at the reduction's thresholds), equal on 80-98 %; the signed zeros, multiples
    of pi/4, infinities and NaN equal (``tests/test_redundancy_n3.py::
    test_atan2_within_an_ulp_of_libm``).
    """
    a = abs(y)
    b = abs(x)
    west = math.copysign(1.0, x) < 0.0  # x < 0 or x = -0: atan2 = pi - atan(a / b)
    flip = west
    # arithmetic only in the branches, so that the compiler makes selects of them
    hi = lo = 0.0
    num = a
    den = b
    if a < 0.4375 * b or a == 0.0:
        pass
    elif a < 0.6875 * b:
        num = 2.0 * a - b
        den = 2.0 * b + a
        hi, lo = _ATAN_HALF_HI, _ATAN_HALF_LO
    elif a < 1.1875 * b or a == b:
        num = a - b
        den = a + b
        hi, lo = _ATAN_ONE_HI, _ATAN_ONE_LO
    elif a < 2.4375 * b:
        num = a - 1.5 * b
        den = b + 1.5 * a
        hi, lo = _ATAN_3HALF_HI, _ATAN_3HALF_LO
    else:
        # pi/2 -+ atan(b / a) directly, without the flip (whose rounding would move pi/2
        # itself by an ulp where b / a is 0)
        num = b if west else -b
        den = a
        hi, lo = _ATAN_INF_HI, _ATAN_INF_LO
        flip = False
    t = num / (1.0 if den == 0.0 else den)
    t = 0.0 if a == b else t
    p = _ATAN_POLY
    z = t * t
    w = z * z
    s1 = z * (p[0] + w * (p[2] + w * (p[4] + w * (p[6] + w * (p[8] + w * p[10])))))
    s2 = w * (p[1] + w * (p[3] + w * (p[5] + w * (p[7] + w * p[9]))))
    r = t - t * (s1 + s2) if hi == 0.0 else hi - ((t * (s1 + s2) - lo) - t)
    r = _PI_HI - (r - _PI_LO) if flip else r
    return math.copysign(r, y)


@_inlined
def _sincos(x):
    """``(sin x, cos x)`` without a call or a branch, for |x| <= 2 pi (the grid's
    :func:`_factors_at`: x = e/2, |e| <= 2 pi): within 1 ulp of libm's ``math.sin`` /
    ``math.cos``, and within 6e-26 where they are near 0 (the reduction's error; the values
    are combined with terms of the order of 1).

    fdlibm's method: x = k pi/2 + r with the nearest k (``pi/2`` in two doubles, the first of
    33 bits: k pi/2 exact), |r| <= pi/4; fdlibm's polynomials of sin and cos at r; the
    quadrant k mod 4 swaps them and sets the signs (selects). Measured against libm on 5e6
    random arguments in [-2 pi, 2 pi], near multiples of pi/2 and odd multiples of pi/4, and
    tiny ones (``tests/test_redundancy_n3.py::test_sincos_within_an_ulp_of_libm``).
    """
    k = np.floor(x * _INV_PIO2 + 0.5)
    r = (x - k * _PIO2_1) - k * _PIO2_1T
    z = r * r
    sp = _SIN_POLY
    sin_r = r + z * r * (sp[0] + z * (sp[1] + z * (sp[2] + z * (sp[3] + z * (sp[4] + z * sp[5])))))
    cp = _COS_POLY
    w = z * z
    tail = z * (cp[0] + z * (cp[1] + z * cp[2])) + w * w * (cp[3] + z * (cp[4] + z * cp[5]))
    hz = 0.5 * z
    one_hz = 1.0 - hz
    cos_r = one_hz + (((1.0 - one_hz) - hz) + z * tail)
    q = k - 4.0 * np.floor(0.25 * k)  # k mod 4, exactly (k is a small integer)
    odd = q == 1.0 or q == 3.0
    s = cos_r if odd else sin_r
    c = sin_r if odd else cos_r
    s = -s if q >= 2.0 else s
    c = -c if (q == 1.0 or q == 2.0) else c
    return s, c


@_inlined
def _tie_tol(v):
    """Objective values within this of the best ``v`` count as ties."""
    if np.isfinite(v):
        return TIE_REL * (1.0 + abs(v))
    return TIE_REL


@kernel
def _pieces(tx, ty, links, limits, base_offset, length_scale, limit_margin, pieces):
    """Fill ``pieces`` with the arcs of q1 on which T is reachable with |q1| < L1, |q3| < L3.

    Returns the number of pieces (rows of ``pieces``, columns ``_ESTART`` ... ``_Q1F``).
    """
    l1 = links[0]
    l2 = links[1]
    l3 = links[2]
    x = tx - base_offset
    y = ty
    r = math.hypot(x, y)
    tiny = r <= 1e-150 * length_scale
    psi = 0.0 if tiny else math.atan2(y, x)
    s = l2 + l3
    rs = 1.0 if tiny else r
    # 1 -+ c_lo, c_lo = cos of the fold angle = (r^2 + l1^2 - (l2 + l3)^2) / (2 l1 r), factored
    # so that they are accurate near the outer boundary r = l1 + l2 + l3 (where c_lo -> 1).
    om = 2.0 if tiny else (s - r + l1) * (s + r - l1) / (2.0 * l1 * rs)
    op = 0.0 if tiny else (r + l1 - s) * (r + l1 + s) / (2.0 * l1 * rs)
    fold = op > 0.0
    alpha_hi = _half_angle(om, op) if fold else math.pi
    K = 0.0 if tiny else l1 * r / (l2 * l3)
    wf = 0.0 if fold else max((s - r - l1) * (s + r + l1) / (2.0 * l2 * l3), 0.0)
    omf = max(om, 0.0) if fold else 2.0  # 1 - cos u_f
    opf = op if fold else 0.0  # 1 + cos u_f
    W3 = 2.0 * math.sin(0.5 * (limits[2] - limit_margin)) ** 2
    if K > 0.0:
        g = (W3 - wf) / K
    elif wf <= W3:
        g = np.inf
    else:
        g = -np.inf
    alpha3 = _half_angle(omf - g, opf + g)
    Lw = limits[0] - limit_margin
    cuf = math.cos(alpha_hi) if fold else -1.0
    suf_pos = math.sin(alpha_hi) if fold else 0.0
    count = 0
    if not alpha3 <= alpha_hi:
        return 0
    for arc in range(2):
        sgn = 1.0 if arc == 0 else -1.0
        # arc sgn * u in [alpha3, alpha_hi]; the fold (or u = +-pi) at u_f = sgn * alpha_hi
        a_lo = alpha3 if sgn > 0 else -alpha_hi
        a_hi = alpha_hi if sgn > 0 else -alpha3
        uf = sgn * alpha_hi
        for k in range(-1, 2):
            # q1 = psi + u - 2 pi k must lie in the window (-Lw, Lw)
            lo = max(a_lo, -Lw - psi + _TWO_PI * k)
            hi = min(a_hi, Lw - psi + _TWO_PI * k)
            if not lo <= hi:
                continue
            start = hi if sgn > 0 else lo
            pieces[count, _ESTART] = start - uf
            pieces[count, _SIGMA] = -sgn
            pieces[count, _LENGTH] = hi - lo
            pieces[count, _CUF] = cuf
            pieces[count, _SUF] = sgn * suf_pos
            pieces[count, _K] = K
            pieces[count, _WF] = wf
            pieces[count, _R] = r
            pieces[count, _Q1F] = psi + uf - _TWO_PI * k
            count += 1
    return count


@_inlined
def _curve_point(pc, m, links):
    """The solution curve (closed form, eq. 7) at ``m = sin^2(pi s / 2)`` of piece ``pc``.

    Returns ``q1, q2p, q2m, q3p, C3, t2p, t2m``: q1; q2 on branch +1 and -1 (in [-pi, pi]); q3
    on branch +1 (>= 0; branch -1 has ``q3 = -q3p``); cos q3; and on both branches
    ``t2 = dq2/dlambda = -l1 l3 sin(q2 + q3) - l2 l3 sin q3`` (see :func:`_candidate_functions`).

    With ``u = u_f + e``: ``cos u - cos u_f = -cos u_f (1 - cos e) - sin u_f sin e`` has no
    cancellation near the fold (e -> 0), and ``1 - cos e = 2 sin^2(e/2)``; then
    ``w = 1 - C3 = K (cos u - cos u_f) + w_f``, ``S3 = sqrt(w (2 - w))``,
    ``q3 = atan2(+-S3, C3)``. The direction of the target seen from joint 2, in the frame of
    link 1, is ``(r cos u - l1, -r sin u)``; eq. (7)'s ``q2 = angle(v) - atan2(l3 S3, l2 + l3
    C3) - q1`` is one atan2 of the complex product P = v conj(l2 + l3 C3 + i l3 S3), so
    ``exp(i (q2 + q3)) = P (C3 + i S3) / |P|`` (branch -1: P' and C3 - i S3) gives
    sin(q2 + q3) without another sine.
    """
    q1, q2p, q2m, q3p, C3, t2p, t2m, _, _, _, _, _ = _curve_point_trig(pc, m, links)
    return q1, q2p, q2m, q3p, C3, t2p, t2m


@_inlined
def _curve_point_trig(pc, m, links):
    """:func:`_curve_point`'s values (the same operations), then S3 = |sin q3| and cos q2,
    sin q2 of both branches from eq. (7)'s complex product, ``exp(i q2) = P / |P|``
    (:func:`_unit`), for the records of :func:`_record`: ``q1, q2p, q2m, q3p, C3, t2p, t2m,
    S3, c2p, s2p, c2m, s2m``."""
    l1 = links[0]
    l2 = links[1]
    l3 = links[2]
    q1, C3, S3, q3p, a, b, c, d = _curve_parts(pc, m, links)
    bc = b * c
    ad = a * d
    ac = a * c
    bd = b * d
    q2p = math.atan2(bc - ad, ac + bd)
    q2m = math.atan2(bc + ad, ac - bd)
    norm_P = math.sqrt((a * a + b * b) * (c * c + d * d))
    s23p = ((bc - ad) * C3 + (ac + bd) * S3) / norm_P
    s23m = ((bc + ad) * C3 - (ac - bd) * S3) / norm_P
    t2p = -l1 * l3 * s23p - l2 * l3 * S3
    t2m = -l1 * l3 * s23m + l2 * l3 * S3
    c2p, s2p = _unit(ac + bd, bc - ad, norm_P, q2p)
    c2m, s2m = _unit(ac - bd, bc + ad, norm_P, q2m)
    return q1, q2p, q2m, q3p, C3, t2p, t2m, S3, c2p, s2p, c2m, s2m


@_inlined
def _unit(x, y, norm, angle):
    """``(cos, sin)`` of ``angle = atan2(y, x)`` as ``(x, y) / norm``, ``norm = |(x, y)|`` (no
    trigonometric call; within a few ulps of ``cos angle``, ``sin angle``); from ``angle``
    where the norm is zero or not finite."""
    if norm > 0.0 and norm < np.inf:
        inv = 1.0 / norm  # one division for both
        return x * inv, y * inv
    return math.cos(angle), math.sin(angle)


@_inlined
def _branch_trig(c2, s2, C3, S3, bsign):
    """``s2, c2, s3, c3, s23, c23``: sines and cosines of q2, q3 = bsign * q3p and q2 + q3 on
    branch bsign, from cos q2, sin q2, C3 = cos q3 and S3 = |sin q3| (angle addition)."""
    s3 = bsign * S3
    return s2, c2, s3, C3, s2 * C3 + c2 * s3, c2 * C3 - s2 * s3


@_inlined
def _curve_parts(pc, m, links):
    """What both branches share at ``m`` of piece ``pc`` (:func:`_curve_point`): q1, C3 = cos
    q3, S3 = |sin q3|, q3 on branch +1, and P's factors ``v = a + i b``, ``c + i d``."""
    q1, C3, S3, a, b, c, d = _curve_factors(pc, m, links, False)
    return q1, C3, S3, math.atan2(S3, C3), a, b, c, d


@_inlined
def _curve_factors(pc, m, links, fast):
    """:func:`_curve_parts` without q3: ``q1, C3, S3, a, b, c, d`` (no atan2); with ``fast``
    the sine and cosine of e/2 from :func:`_sincos` (the grid), else from libm."""
    e = pc[_LENGTH] * m * pc[_SIGMA] + pc[_ESTART]
    return _factors_at(e, pc[_CUF], pc[_SUF], pc[_K], pc[_WF], pc[_R], pc[_Q1F], links[0],
                       links[1], links[2], fast)  # fmt: skip


@_inlined
def _factors_at(e, cuf, suf, K, wf, R, q1f, l1, l2, l3, fast):
    """:func:`_curve_factors` at ``e`` from the piece's fields and the link lengths (scalars:
    the grid's loop reads no array but its own)."""
    h = 0.5 * e
    if fast:
        sh, ch = _sincos(h)
    else:
        sh = math.sin(h)
        ch = math.cos(h)
    se = ch * sh * 2.0  # sin e
    ome = sh * sh * 2.0  # 1 - cos e
    dcos = ome * (-cuf) - suf * se  # cos u - cos u_f
    su = (suf - suf * ome) + cuf * se  # sin u = sin u_f cos e + cos u_f sin e
    cu = cuf + dcos
    w = min(max(K * dcos + wf, 0.0), 2.0)
    C3 = 1.0 - w
    S3 = math.sqrt((2.0 - w) * w)
    a = R * cu - l1
    b = -(R * su)
    c = C3 * l3 + l2
    d = S3 * l3
    return q1f + e, C3, S3, a, b, c, d


@_inlined
def _grid_angles(C3, S3, a, b, c, d, l1, l2, l3):
    """:func:`_curve_point_trig`'s angles and tangent from :func:`_curve_factors`' values, with
    :func:`_atan2` for ``math.atan2`` (within 1 ulp of it) and no branch (the unit vector
    exp(i q2) = P / |P| unguarded: :func:`_grid_values` falls back to cos / sin of q2 where
    |P| is 0 or not finite, as :func:`_unit` does): ``q3p, q2p, q2m, t2p, t2m, c2p, s2p, c2m,
    s2m, |P|``; the link lengths ``l1, l2, l3``."""
    q3p = _atan2(S3, C3)
    bc = b * c
    ad = a * d
    ac = a * c
    bd = b * d
    q2p = _atan2(bc - ad, ac + bd)
    q2m = _atan2(bc + ad, ac - bd)
    norm_P = math.sqrt((a * a + b * b) * (c * c + d * d))
    s23p = ((bc - ad) * C3 + (ac + bd) * S3) / norm_P
    s23m = ((bc + ad) * C3 - (ac - bd) * S3) / norm_P
    t2p = -l1 * l3 * s23p - l2 * l3 * S3
    t2m = -l1 * l3 * s23m + l2 * l3 * S3
    inv = 1.0 / norm_P
    return (q3p, q2p, q2m, t2p, t2m, (ac + bd) * inv, (bc - ad) * inv, (ac - bd) * inv,
            (bc + ad) * inv, norm_P)  # fmt: skip


@_inlined
def _point(pc, s, bsign, links):
    """q on branch ``bsign`` at parameter s of piece ``pc``: :func:`_curve_point`'s operations
    for that branch only (the same bits; the other branch's atan2 and the tangent unneeded)."""
    m = math.sin(_HALF_PI * s) ** 2
    q1, _, _, q3p, a, b, c, d = _curve_parts(pc, m, links)
    if bsign > 0:
        return q1, math.atan2(b * c - a * d, a * c + b * d), q3p
    return q1, math.atan2(b * c + a * d, a * c - b * d), -q3p


@_inlined
def _point_trig(pc, s, bsign, links):
    """:func:`_point` (the same q, bit for bit), then the sines and cosines of q2, q3 and
    q2 + q3 there (:func:`_branch_trig`) without trigonometric calls: ``q1, q2, q3, s2, c2,
    s3, c3, s23, c23``."""
    m = math.sin(_HALF_PI * s) ** 2
    q1, C3, S3, q3p, a, b, c, d = _curve_parts(pc, m, links)
    norm_P = math.sqrt((a * a + b * b) * (c * c + d * d))
    if bsign > 0:
        x = a * c + b * d
        y = b * c - a * d
        q3 = q3p
    else:
        x = a * c - b * d
        y = b * c + a * d
        q3 = -q3p
    q2 = math.atan2(y, x)
    c2, s2 = _unit(x, y, norm_P, q2)
    s2, c2, s3, c3, s23, c23 = _branch_trig(c2, s2, C3, S3, bsign)
    return q1, q2, q3, s2, c2, s3, c3, s23, c23


@_inlined
def _candidate_functions(obj, q1, q2, q3, q0, limits, links, limit_margin, deriv, F, dF):
    """Functions whose sign changes along the curve bracket every candidate optimum.

    Fills ``F[:nf]`` (and with ``deriv`` ``dF[:nf]``, their derivatives along the flow
    ``dq/dlambda = t``, the tangent ``t = J_row1 x J_row2`` of the curve; t does not depend on
    q1, so the derivative of c . t is ``c . Dt`` with ``Dt = t_2 dt/dq2 + t_3 dt/dq3``). All
    are continuous along the curve (smooth in s); the last three are the limit boundaries
    ``|q_i| - (q_lim_i - LIMIT_MARGIN)``, LIMIT_MARGIN inside the limits so that the refined
    point is admissible.

    - sum-abs: kinks ``dq_i = 0``; on a smooth piece with sign pattern sigma = sign(dq) the
      derivative of ``sum |dq_i|`` is proportional to ``sigma . t``: one function per pattern
      (up to the overall sign), so that a cell holding several kinks still shows the
      stationary point of every piece between them.
    - max-abs: kinks ``dq_i = 0`` and ``|dq_i| = |dq_j|`` (``dq_i -+ dq_j = 0``); stationary
      ``|dq_i|``: ``t_i = 0``.
    - min-norm: stationary points of ``sum dq^2``: ``dq . t = 0``.

    The sines and cosines come from ``math``; the scan uses :func:`_candidate_functions_trig`
    with those of eq. (7)'s complex product.
    """
    s2 = math.sin(q2)
    s3 = math.sin(q3)
    s23 = math.sin(q2 + q3)
    c2 = c3 = c23 = 0.0
    if deriv:
        c23 = math.cos(q2 + q3)
        c3 = math.cos(q3)
        c2 = math.cos(q2)
    out = np.zeros((1, 2 * _MAX_FUNCTIONS))
    _candidate_functions_trig(obj, q1, q2, q3, s2, c2, s3, c3, s23, c23, q0, limits, links,
                              limit_margin, deriv, out, 0, 0, _MAX_FUNCTIONS)  # fmt: skip
    nf = _N_FUNCTIONS[obj]
    for k in range(nf):
        F[k] = out[0, k]
    if deriv:
        for k in range(nf):
            dF[k] = out[0, _MAX_FUNCTIONS + k]
        if obj == MIN_NORM:
            for k in range(_MN_T, _MN_T + 6):
                dF[k] = out[0, _MAX_FUNCTIONS + k]


# fmt: off
@_inlined
def _candidate_functions_trig(obj, q1, q2, q3, s2, c2, s3, c3, s23, c23, q0, limits, links,
                              limit_margin, deriv, out, row, f0, d0):
    """:func:`_candidate_functions` from given sines and cosines of q2, q3 and q2 + q3 (the
    cosines are read only with ``deriv``): F_k to ``out[row, f0 + k]``, dF_k to
    ``out[row, d0 + k]``. (Written by index: views of ``out`` made here, once per record or
    ITP step, would cost numba's reference counts of ``out``, atomic operations.)"""
    l1 = links[0]
    l2 = links[1]
    l3 = links[2]
    dq1 = q1 - q0[0]
    dq2 = q2 - q0[1]
    dq3 = q3 - q0[2]
    t1 = l2 * l3 * s3
    t2 = -l1 * l3 * s23 - t1
    t3 = l1 * l2 * s2 + l1 * l3 * s23
    d1 = 0.0
    d2 = 0.0
    d3 = 0.0
    if deriv:
        a23 = l1 * l3 * c23
        b3 = l2 * l3 * c3
        d1 = b3 * t3
        d2 = -a23 * (t2 + t3) - d1
        d3 = (l1 * l2 * c2 + a23) * t2 + a23 * t3
    if obj == SUM_ABS:
        out[row, f0] = dq1
        out[row, f0 + 1] = dq2
        out[row, f0 + 2] = dq3
        out[row, f0 + 3] = t1 + t2 + t3
        out[row, f0 + 4] = t1 + t2 - t3
        out[row, f0 + 5] = t1 - t2 + t3
        out[row, f0 + 6] = t1 - t2 - t3
        j = 7
        if deriv:
            out[row, d0] = t1
            out[row, d0 + 1] = t2
            out[row, d0 + 2] = t3
            out[row, d0 + 3] = d1 + d2 + d3
            out[row, d0 + 4] = d1 + d2 - d3
            out[row, d0 + 5] = d1 - d2 + d3
            out[row, d0 + 6] = d1 - d2 - d3
    elif obj == MAX_ABS:
        out[row, f0] = dq1
        out[row, f0 + 1] = dq2
        out[row, f0 + 2] = dq3
        out[row, f0 + 3] = t1
        out[row, f0 + 4] = t2
        out[row, f0 + 5] = t3
        out[row, f0 + 6] = dq1 - dq2
        out[row, f0 + 7] = dq1 - dq3
        out[row, f0 + 8] = dq2 - dq3
        out[row, f0 + 9] = dq1 + dq2
        out[row, f0 + 10] = dq1 + dq3
        out[row, f0 + 11] = dq2 + dq3
        j = 12
        if deriv:
            out[row, d0] = t1
            out[row, d0 + 1] = t2
            out[row, d0 + 2] = t3
            out[row, d0 + 3] = d1
            out[row, d0 + 4] = d2
            out[row, d0 + 5] = d3
            out[row, d0 + 6] = t1 - t2
            out[row, d0 + 7] = t1 - t3
            out[row, d0 + 8] = t2 - t3
            out[row, d0 + 9] = t1 + t2
            out[row, d0 + 10] = t1 + t3
            out[row, d0 + 11] = t2 + t3
    else:
        out[row, f0] = dq1 * t1 + dq2 * t2 + dq3 * t3
        j = 1
        if deriv:
            out[row, d0] = (t1 * t1 + t2 * t2 + t3 * t3) + (dq1 * d1 + dq2 * d2 + dq3 * d3)
            # t and Dt themselves, for the local bounds of :func:`_classify`
            out[row, d0 + _MN_T] = t1
            out[row, d0 + _MN_T + 1] = t2
            out[row, d0 + _MN_T + 2] = t3
            out[row, d0 + _MN_T + 3] = d1
            out[row, d0 + _MN_T + 4] = d2
            out[row, d0 + _MN_T + 5] = d3
    out[row, f0 + j] = abs(q1) - (limits[0] - limit_margin)
    out[row, f0 + j + 1] = abs(q2) - (limits[1] - limit_margin)
    out[row, f0 + j + 2] = abs(q3) - (limits[2] - limit_margin)
    if deriv:
        out[row, d0 + j] = np.sign(q1) * t1
        out[row, d0 + j + 1] = np.sign(q2) * t2
        out[row, d0 + j + 2] = np.sign(q3) * t3
# fmt: on


@_inlined
def _needs_tangent(obj, k):
    """Whether candidate function k (:func:`_candidate_functions`) involves the tangent t (so
    trigonometric functions of q); the others are functions of q alone
    (:func:`_joint_function`)."""
    nf = _N_FUNCTIONS[obj]
    if k >= nf - 3:
        return False  # a limit boundary
    if obj == MIN_NORM:
        return True  # dq . t
    if obj == SUM_ABS:
        return k >= 3  # sigma . t
    return 3 <= k <= 5  # max-abs: t_i


@_inlined
def _joint_function(obj, k, q1, q2, q3, q0, limits, limit_margin):
    """Candidate function k where it is a function of q alone (see :func:`_needs_tangent`),
    computed as :func:`_candidate_functions` computes it (the same bits) without the
    trigonometric functions it needs for the others: the root refinement of a kink or of a
    limit boundary evaluates only this."""
    nf = _N_FUNCTIONS[obj]
    if k >= nf - 3:
        i = k - (nf - 3)
        q = q1 if i == 0 else (q2 if i == 1 else q3)
        return abs(q) - (limits[i] - limit_margin)
    dq1 = q1 - q0[0]
    dq2 = q2 - q0[1]
    dq3 = q3 - q0[2]
    if k == 0:
        return dq1
    if k == 1:
        return dq2
    if k == 2:
        return dq3
    # max-abs: the sums and differences of the increments (functions 6-11)
    if k == 6:
        return dq1 - dq2
    if k == 7:
        return dq1 - dq3
    if k == 8:
        return dq2 - dq3
    if k == 9:
        return dq1 + dq2
    if k == 10:
        return dq1 + dq3
    return dq2 + dq3


@_inlined
def _function_at(obj, k, deriv, pc, s, bsign, q0, limits, links, limit_margin, fs):
    """Candidate function k (or its derivative along t with ``deriv``) at parameter s; the
    curve point q there to ``fs[_F_Q, :3]``."""
    if not deriv and not _needs_tangent(obj, k):
        q1, q2, q3 = _point(pc, s, bsign, links)
        fs[_F_Q, 0] = q1
        fs[_F_Q, 1] = q2
        fs[_F_Q, 2] = q3
        return _joint_function(obj, k, q1, q2, q3, q0, limits, limit_margin)
    # the sines of the tangent from eq. (7)'s complex product (:func:`_point_trig`)
    q1, q2, q3, s2, c2, s3, c3, s23, c23 = _point_trig(pc, s, bsign, links)
    fs[_F_Q, 0] = q1
    fs[_F_Q, 1] = q2
    fs[_F_Q, 2] = q3
    # values to row _F_EVAL of fs (written by index: no views, see _candidate_functions_trig)
    _candidate_functions_trig(obj, q1, q2, q3, s2, c2, s3, c3, s23, c23, q0, limits, links,
                              limit_margin, deriv, fs, _F_EVAL, 0, _MAX_FUNCTIONS)  # fmt: skip
    if deriv:
        return fs[_F_EVAL, _MAX_FUNCTIONS + k]
    return fs[_F_EVAL, k]


@kernel
def _itp(obj, k, deriv, pc, bsign, a, b, ya, yb, eps, q0, limits, links, limit_margin, fs):
    """Scalar ITP root bracketing (Oliveira & Takahashi 2021) of function k on [a, b].

    Superlinear on smooth simple roots, never more than one step beyond bisection on any sign
    change. Returns the final bracket ``(a, b)`` (width <= 2 eps, or adjacent floats) and the
    number of evaluations; q at a and b to rows _F_END_A and _F_END_B of ``fs`` where they
    were evaluated here (column _F_KNOWN 1.0; 0.0 for an end of the initial bracket), so that
    :func:`_refine_and_push` does not evaluate the curve there again.
    """
    fs[_F_END_A, _F_KNOWN] = 0.0
    fs[_F_END_B, _F_KNOWN] = 0.0
    # orient the bracket so that the function is negative at a (or zero at a and positive at
    # b: a bracket split at an exact root)
    sg = -1.0 if (ya > 0) or (ya == 0 and yb < 0) else 1.0
    ya = ya * sg
    yb = yb * sg
    width0 = b - a
    if not width0 > 2.0 * eps:
        return a, b, 0
    n_max = math.ceil(math.log2(max(width0, 2.0 * eps) / (2.0 * eps))) + 1.0
    kappa1 = 0.2 / width0
    j = 0
    while True:
        w = b - a
        xh = 0.5 * (a + b)
        rad = eps * 2.0 ** (n_max - j) - 0.5 * w
        delta = kappa1 * w * w
        xf = (yb * a - ya * b) / (yb - ya)
        sig = np.sign(xh - xf)
        xt = xf + sig * delta if delta <= abs(xh - xf) else xh
        x = xt if abs(xt - xh) <= rad else xh - sig * rad
        # a bracket a few ulps wide can round the ITP point onto one of its ends, which would
        # re-evaluate that end without progress: bisect instead (the stop test below
        # guarantees a float strictly between the ends)
        if not (x > a and x < b):
            x = xh
        y = _function_at(obj, k, deriv, pc, x, bsign, q0, limits, links, limit_margin, fs) * sg
        if not y > 0:  # negative or zero (or NaN): x becomes the lower end
            a = x
            ya = y
            for c in range(3):
                fs[_F_END_A, c] = fs[_F_Q, c]
            fs[_F_END_A, _F_KNOWN] = 1.0
        if not y < 0:
            b = x
            yb = y
            for c in range(3):
                fs[_F_END_B, c] = fs[_F_Q, c]
            fs[_F_END_B, _F_KNOWN] = 1.0
        j += 1
        # done: narrow enough, or no float strictly between the ends
        mid = 0.5 * (a + b)
        if (b - a) <= 2.0 * eps or mid <= a or mid >= b or j > ITP_MAX_ITER:
            return a, b, j


@kernel
def _compact(cand, count, vbest):
    """Drop from the candidate buffer what the best ``vbest`` excludes, in place, keeping the
    order; returns the new count. A candidate dropped here is beyond the tie tolerance of a
    best value >= the final one, so beyond that of the final one too."""
    lim = vbest + _tie_tol(vbest)
    kept = 0
    for i in range(count):
        if cand[i, _C_F] <= lim:
            for c in range(4):
                cand[kept, c] = cand[i, c]
            kept += 1
    return kept


@_inlined
def _push(cand, count, vbest, q1, q2, q3, f):
    """Keep candidate (q, f) if it can still be within the tie tolerance of the optimum.

    The best value only decreases and the tolerance with it, so a candidate beyond the
    tolerance of the current best is beyond that of the final best. A full buffer is compacted
    (:func:`_compact`); where that leaves no room the buffer has overflowed: the count returned
    is then ``cand.shape[0] + 1`` (and stays so), and :func:`_solve_target` solves the target
    again with a bigger buffer. (The buffer is never reallocated here: an array reassigned in
    the scan's loops makes numba keep reference counts of it, atomic operations, on every
    iteration.) Returns the new count and the new best.
    """
    if not f <= vbest + _tie_tol(vbest):
        return count, vbest
    if f < vbest:
        vbest = f
    if count == cand.shape[0]:
        count = _compact(cand, count, vbest)
    if count >= cand.shape[0]:
        return cand.shape[0] + 1, vbest
    cand[count, _C_Q1] = q1
    cand[count, _C_Q2] = q2
    cand[count, _C_Q3] = q3
    cand[count, _C_F] = f
    return count + 1, vbest


@_inlined
def _objective(obj, dq1, dq2, dq3):
    """The objective of the increments (as ``redundancy.objective_value`` adds them)."""
    if obj == SUM_ABS:
        return abs(dq1) + abs(dq2) + abs(dq3)
    if obj == MAX_ABS:
        return max(max(abs(dq1), abs(dq2)), abs(dq3))
    return dq1 * dq1 + dq2 * dq2 + dq3 * dq3


@_inlined
def _push_q(obj, cand, count, vbest, q1, q2, q3, q0, limits):
    """The curve point q as a candidate, if admissible (``|q_i| < q_lim_i``); returns
    :func:`_push`'s count and best."""
    if abs(q1) < limits[0] and abs(q2) < limits[1] and abs(q3) < limits[2]:
        f = _objective(obj, q1 - q0[0], q2 - q0[1], q3 - q0[2])
        return _push(cand, count, vbest, q1, q2, q3, f)
    return count, vbest


@_inlined
def _push_end(obj, cand, count, vbest, pc, s, bsign, q0, limits, links, fs, row):
    """The end s of an ITP bracket as a candidate: its q from row ``row`` of ``fs`` where
    :func:`_itp` evaluated it (the same :func:`_point` call), else evaluated here; returns
    :func:`_push`'s count and best."""
    if fs[row, _F_KNOWN] == 1.0:
        q1 = fs[row, 0]
        q2 = fs[row, 1]
        q3 = fs[row, 2]
    else:
        q1, q2, q3 = _point(pc, s, bsign, links)
    return _push_q(obj, cand, count, vbest, q1, q2, q3, q0, limits)


@kernel
def _refine_and_push(
    obj, k, pc, bsign, lo, hi, ylo, yhi, q0, limits, links, limit_margin, fs, cand, count, vbest
):
    """Refine the bracket [lo, hi] of function k; both ends of the result are candidates
    (:func:`_push`: returns the new count and best)."""
    ra, rb, _ = _itp(
        obj, k, False, pc, bsign, lo, hi, ylo, yhi, S_RESOLUTION, q0, limits, links,
        limit_margin, fs,
    )  # fmt: skip
    count, vbest = _push_end(
        obj, cand, count, vbest, pc, ra, bsign, q0, limits, links, fs, _F_END_A
    )
    count, vbest = _push_end(
        obj, cand, count, vbest, pc, rb, bsign, q0, limits, links, fs, _F_END_B
    )
    return count, vbest


@kernel
def _grid_values(obj, pieces, npieces, m_grid, q0, limits, links, grid):
    """The curve on the grid of every piece, and f and D of both branches.

    Returns the best admissible grid value V (inf if there is none).

    Four passes over a piece's grid points, the first three without a call or a branch, so
    that the compiler runs them on vectors: the curve's factors (:func:`_factors_at`, the sine
    and cosine of e/2 from :func:`_sincos`, within 1 ulp of libm's); the angles and the tangent
    (:func:`_grid_angles`, :func:`_atan2` within 1 ulp of libm's atan2); f and D (a loop of
    their own: one loop with all the stores was not vectorised); then the fallback of
    exp(i q2) where |P| is 0 or not finite, and the best value. The grid's values are those of
    libm's functions to the rounding level (measured: q within 2e-14 rad, the tangent
    likewise; ``tests/test_redundancy_n3.py::test_grid_is_the_curve_to_the_rounding_level``).
    The refinement (:func:`_point`, :func:`_point_trig`: halvings, ITP, the candidates at
    bracket ends) keeps libm's functions, so a grid point met there again may differ in the
    last bits: a rounding-level difference, which the bounds' rounding allowance
    (:func:`_arc_bound`) covers as it covers libm's rounding.
    """
    G = m_grid.shape[0]
    vbest = np.inf
    # scalars, not array reads, inside the vector loop (which could not tell them from the
    # grid's stores)
    q01 = q0[0]
    q02 = q0[1]
    q03 = q0[2]
    l1 = links[0]
    l2 = links[1]
    l3 = links[2]
    for p in range(npieces):
        pc = pieces[p]
        g = grid[p]
        # the piece's fields as scalars (as e is computed in _curve_factors)
        length = pc[_LENGTH]
        sigma = pc[_SIGMA]
        estart = pc[_ESTART]
        cuf = pc[_CUF]
        suf = pc[_SUF]
        K = pc[_K]
        wf = pc[_WF]
        R = pc[_R]
        q1f = pc[_Q1F]
        for j in range(G):
            e = length * m_grid[j] * sigma + estart
            q1, C3, S3, a, b, c, d = _factors_at(e, cuf, suf, K, wf, R, q1f, l1, l2, l3, True)
            # :func:`_arc_bound`'s d^2 and factors at the point (its operations)
            d2 = l2 * l2 + l3 * l3 + 2.0 * l2 * l3 * C3
            g[_G_D2, j] = d2
            g[_G_F1, j] = l1 / math.sqrt(d2)
            g[_G_F3, j] = l3 * (l2 + l3) / d2
            g[_G_Q1, j] = q1
            g[_G_C3, j] = C3
            g[_G_S3, j] = S3
            g[_G_A, j] = a
            g[_G_B, j] = b
            g[_G_C, j] = c
            g[_G_D, j] = d
        for j in range(G):
            q3p, q2p, q2m, t2p, t2m, c2p, s2p, c2m, s2m, norm_P = _grid_angles(
                g[_G_C3, j], g[_G_S3, j], g[_G_A, j], g[_G_B, j], g[_G_C, j], g[_G_D, j], l1, l2,
                l3,
            )  # fmt: skip
            g[_G_Q2P, j] = q2p
            g[_G_Q2M, j] = q2m
            g[_G_Q3P, j] = q3p
            g[_G_T2P, j] = t2p
            g[_G_T2M, j] = t2m
            g[_G_C2P, j] = c2p
            g[_G_S2P, j] = s2p
            g[_G_C2M, j] = c2m
            g[_G_S2M, j] = s2m
            g[_G_NORM, j] = norm_P
        for j in range(G):
            q2p = g[_G_Q2P, j]
            q2m = g[_G_Q2M, j]
            q3p = g[_G_Q3P, j]
            dq1 = g[_G_Q1, j] - q01
            dq2p = q2p - q02
            dq2m = q2m - q02
            dq3p = q3p - q03
            dq3m = -q3p - q03
            if obj == MIN_NORM:
                fp = (dq2p * dq2p + dq3p * dq3p) + dq1 * dq1
                fm = (dq2m * dq2m + dq3m * dq3m) + dq1 * dq1
                Dp = math.sqrt(fp)
                Dm = math.sqrt(fm)
            elif obj == SUM_ABS:
                fp = (abs(dq2p) + abs(dq3p)) + abs(dq1)
                fm = (abs(dq2m) + abs(dq3m)) + abs(dq1)
                Dp = fp
                Dm = fm
            else:
                fp = max(max(abs(dq2p), abs(dq3p)), abs(dq1))
                fm = max(max(abs(dq2m), abs(dq3m)), abs(dq1))
                Dp = fp
                Dm = fm
            g[_G_FP, j] = fp
            g[_G_FM, j] = fm
            g[_G_DP, j] = Dp
            g[_G_DM, j] = Dm
        for j in range(G):
            norm_P = g[_G_NORM, j]
            if not (norm_P > 0.0 and norm_P < np.inf):  # as _unit
                g[_G_C2P, j] = math.cos(g[_G_Q2P, j])
                g[_G_S2P, j] = math.sin(g[_G_Q2P, j])
                g[_G_C2M, j] = math.cos(g[_G_Q2M, j])
                g[_G_S2M, j] = math.sin(g[_G_Q2M, j])
            if abs(g[_G_Q1, j]) < limits[0] and g[_G_Q3P, j] < limits[2]:
                if abs(g[_G_Q2P, j]) < limits[1] and g[_G_FP, j] < vbest:
                    vbest = g[_G_FP, j]
                if abs(g[_G_Q2M, j]) < limits[1] and g[_G_FM, j] < vbest:
                    vbest = g[_G_FM, j]
    return vbest


@kernel
def _lipschitz_constants(obj, q0, limits, links, LF, LG):
    """Lipschitz constants, in joint space (Euclidean), of every candidate function F_k (to
    ``LF[k]``) and of its derivative along the flow G_k = dF_k/dlambda (to ``LG[k]``).

    Proof. Each is a sum of products of the blocks below; for a block the bound M on its
    absolute value and R on the norm of its gradient in q follow from |sin|, |cos| <= 1 and
    the gradients of sin q2, sin q3 (norm 1) and sin(q2 + q3) (norm sqrt 2); sums add both,
    products use ``|fg| <= M_f M_g`` and ``|grad(fg)| <= M_f R_g + M_g R_f``:

    - ``t1 = l2 l3 s3``, ``t2 = -l1 l3 s23 - l2 l3 s3``, ``t3 = l1 l2 s2 + l1 l3 s23`` (the
      tangent, :func:`_candidate_functions`), ``t2 + t3 = l1 l2 s2 - l2 l3 s3``;
    - ``a23 = l1 l3 c23``, ``b3 = l2 l3 c3``, ``l1 l2 c2``;
    - ``d1 = b3 t3``, ``d2 = -a23 (t2 + t3) - d1``, ``d3 = (l1 l2 c2 + a23) t2 + a23 t3``
      (``Dt``, the derivative of t along the flow);
    - ``|dq_i| <= Q_i``: q1 lies in the q1 window, q2 (an atan2) in [-pi, pi], q3 in the q3
      window, so ``Q = (L1, pi, L3) + |q0|`` (min-norm: on a segment of length <= arc
      between a and b, ``|dq_i| <= (|dq_i(a)| + |dq_i(b)| + arc) / 2``, see :func:`_classify`).

    Then ``dq_i`` and ``|q_i| - L_i`` are 1-Lipschitz with G = t_i (or sign(q_i) t_i, where
    q_i keeps its sign); ``t_i`` has G = d_i; ``dq_i -+ dq_j`` is sqrt(2)-Lipschitz with
    G = t_i -+ t_j; ``sigma . t`` has G = sigma . Dt; ``dq . t`` has gradient
    ``t + J_t^T dq`` and G = ``|t|^2 + dq . Dt`` the gradient ``2 J_t^T t + Dt + J_Dt^T dq``.
    """
    l1 = links[0]
    l2 = links[1]
    l3 = links[2]
    r2 = math.sqrt(2.0)
    M1 = l2 * l3
    R1 = l2 * l3
    M2 = l1 * l3 + l2 * l3
    R2 = r2 * l1 * l3 + l2 * l3
    M3 = l1 * l2 + l1 * l3
    R3 = l1 * l2 + r2 * l1 * l3
    M23 = l1 * l2 + l2 * l3
    R23 = l1 * l2 + l2 * l3
    Ma = l1 * l3
    Ra = r2 * l1 * l3
    Mb = l2 * l3
    Rb = l2 * l3
    Mc = l1 * l2
    Rc = l1 * l2
    MD1 = Mb * M3
    RD1 = Mb * R3 + M3 * Rb
    MD2 = Ma * M23 + MD1
    RD2 = Ma * R23 + M23 * Ra + RD1
    MD3 = (Mc + Ma) * M2 + Ma * M3
    RD3 = (Mc + Ma) * R2 + M2 * (Rc + Ra) + Ma * R3 + M3 * Ra
    if obj == SUM_ABS:
        LF[0] = 1.0
        LF[1] = 1.0
        LF[2] = 1.0
        LG[0] = R1
        LG[1] = R2
        LG[2] = R3
        for k in range(3, 7):
            LF[k] = R1 + R2 + R3
            LG[k] = RD1 + RD2 + RD3
        j = 7
    elif obj == MAX_ABS:
        LF[0] = 1.0
        LF[1] = 1.0
        LF[2] = 1.0
        LG[0] = R1
        LG[1] = R2
        LG[2] = R3
        LF[3] = R1
        LF[4] = R2
        LF[5] = R3
        LG[3] = RD1
        LG[4] = RD2
        LG[5] = RD3
        for h in range(2):  # dq_i - dq_j, then dq_i + dq_j, pairs (1, 2), (1, 3), (2, 3)
            LF[6 + 3 * h] = r2
            LF[7 + 3 * h] = r2
            LF[8 + 3 * h] = r2
            LG[6 + 3 * h] = R1 + R2
            LG[7 + 3 * h] = R1 + R3
            LG[8 + 3 * h] = R2 + R3
        j = 12
    else:
        # global bounds (the local ones of :func:`_classify` are used), and in slots 4-6
        # (unused by min-norm) the Lipschitz constants R_i of t_i and RD_i of d_i
        Q1 = limits[0] + abs(q0[0])
        Q2 = math.pi + abs(q0[1])
        Q3 = limits[2] + abs(q0[2])
        LF[0] = math.sqrt(M1 * M1 + M2 * M2 + M3 * M3) + (Q1 * R1 + Q2 * R2 + Q3 * R3)
        LG[0] = (
            2.0 * (M1 * R1 + M2 * R2 + M3 * R3)
            + math.sqrt(MD1 * MD1 + MD2 * MD2 + MD3 * MD3)
            + (Q1 * RD1 + Q2 * RD2 + Q3 * RD3)
        )
        LF[4] = R1
        LF[5] = R2
        LF[6] = R3
        LG[4] = RD1
        LG[5] = RD2
        LG[6] = RD3
        j = 1
    LF[j] = 1.0
    LF[j + 1] = 1.0
    LF[j + 2] = 1.0
    LG[j] = R1
    LG[j + 1] = R2
    LG[j + 2] = R3


# fmt: off
@_inlined
def _arc_bound(q1a, q2a, q3a, c3a, t2a, q1b, q2b, q3b, c3b, t2b, links, lip_t2):
    """An upper bound on the length (Euclidean, in joint space) of the solution curve between
    two points a, b of one piece and branch, from q, cos q3 and t2 = dq2/dlambda at both;
    ``lip_t2`` is the Lipschitz constant of t2 in q.

    Proof. The Euclidean length is at most the sum of the total variations (TV) of q1, q2,
    q3. On a piece q1 and |q3| are monotone (q1 = q1_f + e(s); |q3| grows with |u|, the sign
    of q3 is the branch's), so their TV are |dq1| and |dq3|. By eq. (7),
    ``q2 = psi2 - branch * beta(|q3|)`` (mod 2 pi), psi2 the direction of the end-point seen
    from joint 2 in the frame of link 1 and ``beta(x) = atan2(l3 sin x, l2 + l3 cos x)``.
    psi2 = phi - q1, phi the direction of T - P2 in the base frame; P2 moves by l1 |dq1|, so
    ``|dphi / dq1| <= l1 / d`` with d = |T - P2|; ``|dbeta / dx| = l3 |l3 + l2 cos x| / d^2
    <= l3 (l2 + l3) / d^2``; and ``d^2 = l2^2 + l3^2 + 2 l2 l3 cos q3`` is monotone in |q3|,
    smallest at one of the ends. Hence
    ``A0 = (2 + l1 / d_min) |dq1| + (1 + l3 (l2 + l3) / d_min^2) |dq3|``. Where moreover
    t2 provably keeps its sign (its end values, of one sign, exceed what its Lipschitz
    constant allows over A0) and q2 cannot reach its atan2 cut at +-pi (|q2| + A0 < pi at
    both ends), q2 is monotone and ``A1 = |dq1| + |dq2| + |dq3|``. The smaller is returned,
    enlarged by a relative 1e-9 and an absolute 1e-12 rad for the rounding of the end values.
    """
    l1 = links[0]
    l2 = links[1]
    l3 = links[2]
    dq1 = abs(q1b - q1a)
    dq3 = abs(q3b - q3a)
    d2min = l2 * l2 + l3 * l3 + 2.0 * l2 * l3 * min(c3a, c3b)
    if not d2min > 0.0:
        return np.inf
    return _arc_with(dq1, dq3, l1 / math.sqrt(d2min), l3 * (l2 + l3) / d2min, q2a, q2b, t2a,
                     t2b, lip_t2)


@_inlined
def _arc_with(dq1, dq3, f1, f3, q2a, q2b, t2a, t2b, lip_t2):
    """:func:`_arc_bound` from |dq1|, |dq3| and its factors ``f1 = l1 / d_min``,
    ``f3 = l3 (l2 + l3) / d_min^2`` (the same operations). The grid takes the factors from
    its points: d^2 is a non-decreasing function of cos q3 and both factors decreasing
    functions of d^2, each operation correctly rounded, so the larger factor of the two ends
    is bit for bit the factor at ``d_min^2`` (:func:`_scan_cells`)."""
    arc = (2.0 + f1) * dq1 + (1.0 + f3) * dq3
    if (abs(q2a) + arc < math.pi and abs(q2b) + arc < math.pi and t2a * t2b > 0.0
            and abs(t2a) + abs(t2b) > lip_t2 * arc * (1.0 + 1e-9) + 1e-12):
        arc = min(arc, dq1 + abs(q2b - q2a) + dq3)
    return arc * (1.0 + 1e-9) + 1e-12
# fmt: on


# fmt: off
@_inlined
def _drop_cell(obj, q1a, q2a, q3a, c3a, t2a, Da, q1b, q2b, q3b, c3b, t2b, Db, links, limits,
               limit_margin, lip_t2, vbest):
    """Whether a curve segment between a and b (one piece and branch) provably holds no
    admissible point better than ``vbest`` (within the tie tolerance): q2 beyond its limit
    throughout, or the objective's Lipschitz lower bound above it (see :func:`_arc_bound`).

    |q2| - L2 is 1-Lipschitz in q, also across q2's atan2 cut; D (the objective, or its
    square root for min-norm) is _LIPSCHITZ-Lipschitz, so on the segment
    ``D >= (Da + Db - lip arc) / 2``, unless q2's cut (a jump of dq2) may lie inside.
    """
    arc = _arc_bound(q1a, q2a, q3a, c3a, t2a, q1b, q2b, q3b, c3b, t2b, links, lip_t2)
    return _drop_with(obj, arc, q2a, q2b, Da, Db, limits, limit_margin, _drop_level(obj, vbest))


@_inlined
def _drop_level(obj, vbest):
    """The D level above which :func:`_drop_cell` drops a cell, for the best value ``vbest``:
    D of ``vbest`` (its square root for min-norm) and the tie tolerance."""
    U = math.sqrt(vbest) if obj == MIN_NORM else vbest
    return U + TIE_REL * (1.0 + U)


@_inlined
def _drop_with(obj, arc, q2a, q2b, Da, Db, limits, limit_margin, Ut):
    """:func:`_drop_cell` from the segment's length bound ``arc`` and the level ``Ut`` of
    :func:`_drop_level` (the same operations)."""
    L2 = limits[1]
    if not abs(q2a) < L2 and not abs(q2b) < L2:
        La = abs(q2a) - (L2 - limit_margin)
        Lb = abs(q2b) - (L2 - limit_margin)
        if _no_root(La, Lb, 1.0, arc):
            return True
    if abs(q2a) + arc >= math.pi or abs(q2b) + arc >= math.pi:
        return False
    return (Da + Db) * 0.5 - 0.5 * _LIPSCHITZ[obj] * arc > Ut
# fmt: on


@_inlined
def _record(obj, rec, i, s, q1, q2, q3, trig, q0, limits, links, limit_margin):
    """Fill record i of the cell stack: s, q, D (the objective's Lipschitz form), cos q3, t2
    and the candidate functions and their derivatives at q; ``trig = (s2, c2, s3, c3, s23,
    c23)`` the sines and cosines of q2, q3, q2 + q3 there (:func:`_branch_trig`)."""
    s2, c2, s3, c3, s23, c23 = trig
    rec[i, _R_S] = s
    rec[i, _R_Q1] = q1
    rec[i, _R_Q2] = q2
    rec[i, _R_Q3] = q3
    dq1 = q1 - q0[0]
    dq2 = q2 - q0[1]
    dq3 = q3 - q0[2]
    if obj == MIN_NORM:
        rec[i, _R_D] = math.sqrt((dq2 * dq2 + dq3 * dq3) + dq1 * dq1)
    elif obj == SUM_ABS:
        rec[i, _R_D] = (abs(dq2) + abs(dq3)) + abs(dq1)
    else:
        rec[i, _R_D] = max(max(abs(dq2), abs(dq3)), abs(dq1))
    _candidate_functions_trig(
        obj, q1, q2, q3, s2, c2, s3, c3, s23, c23, q0, limits, links, limit_margin, True,
        rec, i, _R_F, _R_DF,
    )  # fmt: skip
    rec[i, _R_C3] = c3
    # t2: the derivative of dq2 (function 1) for sum-abs and max-abs, stored for min-norm
    rec[i, _R_T2] = rec[i, _R_DF + (_MN_T + 1 if obj == MIN_NORM else 1)]
    if obj == MIN_NORM:
        rec[i, _R_DF + _MN_TRIG] = c2
        rec[i, _R_DF + _MN_TRIG + 1] = s2
        rec[i, _R_DF + _MN_TRIG + 2] = c23
        rec[i, _R_DF + _MN_TRIG + 3] = s23


@_inlined
def _no_root(ya, yb, lip, arc):
    """A function with values ya, yb at the ends of a curve segment of length <= arc and
    Lipschitz constant lip has no root on it: it cannot reach 0 from both ends."""
    return ya * yb > 0.0 and abs(ya) + abs(yb) > lip * arc


@_inlined
def _local_bounds(rec, ia, ib, i, q0i, R, RD, arc):
    """Bounds on |dq_i|, |t_i| and |d_i| on the segment between records ia and ib (length <=
    arc; R and RD the Lipschitz constants of t_i and d_i), for :func:`_min_norm_lipschitz`."""
    dq = 0.5 * (abs(rec[ia, _R_Q1 + i] - q0i) + abs(rec[ib, _R_Q1 + i] - q0i) + arc)
    t = 0.5 * (abs(rec[ia, _R_DF + _MN_T + i]) + abs(rec[ib, _R_DF + _MN_T + i]) + R * arc)
    d = 0.5 * (abs(rec[ia, _R_DF + _MN_T + 3 + i]) + abs(rec[ib, _R_DF + _MN_T + 3 + i]) + RD * arc)
    return dq, t, d


@_inlined
def _min_norm_lipschitz(rec, ia, ib, q0, LF, LG, arc):
    """Lipschitz constants of min-norm's function 0 (``dq . t``) and of its derivative along
    the flow on the segment between records ia and ib (length <= arc): the bounds of
    :func:`_lipschitz_constants` with |dq_i|, |t_i|, |d_i| bounded on the segment (a function
    with Lipschitz constant R changes by at most R arc along it, so its absolute value is at
    most (|y(a)| + |y(b)| + R arc) / 2), capped by the global ones ``LF[0]``, ``LG[0]``."""
    # the three joints written out: a loop here would keep numba's reference counts of the
    # arrays (atomic operations) inside the cell scan's loop
    dq1, t1, d1 = _local_bounds(rec, ia, ib, 0, q0[0], LF[4], LG[4], arc)
    dq2, t2, d2 = _local_bounds(rec, ia, ib, 1, q0[1], LF[5], LG[5], arc)
    dq3, t3, d3 = _local_bounds(rec, ia, ib, 2, q0[2], LF[6], LG[6], arc)
    t_norm2 = (0.0 + t1 * t1) + t2 * t2 + t3 * t3
    d_norm2 = (0.0 + d1 * d1) + d2 * d2 + d3 * d3
    lip_F = (0.0 + dq1 * LF[4]) + dq2 * LF[5] + dq3 * LF[6]
    g1 = 2.0 * t1 * LF[4] + dq1 * LG[4]
    g2 = 2.0 * t2 * LF[5] + dq2 * LG[5]
    g3 = 2.0 * t3 * LF[6] + dq3 * LG[6]
    lip_G = ((0.0 + g1) + g2) + g3
    return min(lip_F + math.sqrt(t_norm2), LF[0]), min(lip_G + math.sqrt(d_norm2), LG[0])


# fmt: off
@_inlined
def _variations(q1a, q2a, q3a, c3a, t2a, q1b, q2b, q3b, c3b, t2b, links, lip_t2):
    """Upper bounds ``V1, V2, V3`` on the total variations of q1, q2 and q3 on the curve
    segment between two points a, b of one piece and branch (q, cos q3 and t2 at both, as
    :func:`_arc_bound` takes them), where q2's atan2 cut provably does not lie inside (the cell
    scan's ``cut`` test), for :func:`_min_norm_second_look`.

    Proof (:func:`_arc_bound`'s): q1 and q3 are monotone on a piece, so V1 = |dq1|,
    V3 = |dq3|; ``q2 = psi2 - branch * beta(|q3|)`` with ``TV(psi2) <= (1 + l1 / d_min) |dq1|``
    and ``TV(beta) <= l3 (l2 + l3) / d_min^2 |dq3|`` (q2 continuous: no cut), so V2 is at most
    their sum, and |dq2| where q2 is monotone (t2 keeps its sign over the length bound
    ``A0 = V1 + V2 + V3``, as :func:`_arc_bound` tests it). Each is enlarged as the arc is, by a
    relative 1e-9 and an absolute 1e-12 rad, for the rounding of the end values. Where
    d_min^2 <= 0 (l2 = l3, folded) V2 is inf or NaN, and every test against it fails.
    """
    l1 = links[0]
    l2 = links[1]
    l3 = links[2]
    v1 = abs(q1b - q1a)
    v3 = abs(q3b - q3a)
    d2min = l2 * l2 + l3 * l3 + 2.0 * l2 * l3 * min(c3a, c3b)
    v2 = (1.0 + l1 / math.sqrt(d2min)) * v1 + (l3 * (l2 + l3) / d2min) * v3
    a0 = v1 + v2 + v3
    if t2a * t2b > 0.0 and abs(t2a) + abs(t2b) > lip_t2 * a0 * (1.0 + 1e-9) + 1e-12:
        v2 = min(v2, abs(q2b - q2a))
    return (v1 * (1.0 + 1e-9) + 1e-12, v2 * (1.0 + 1e-9) + 1e-12,
            v3 * (1.0 + 1e-9) + 1e-12)


@_inlined
def _block_bound(ya, yb, lip, arc, top):
    """A bound on |y| on a segment of length <= arc for a block y with end values ya, yb,
    Lipschitz constant lip and |y| <= top everywhere (see :func:`_local_bounds`)."""
    return min(0.5 * (abs(ya) + abs(yb) + lip * arc), top)


@_inlined
def _min_norm_partials(rec, ia, ib, q0, LF, LG, arc, links):
    """Upper bounds on the partial derivatives |dF/dq_i| and |dG/dq_i| (i = 1, 2, 3) of
    min-norm's function 0, ``F = dq . t``, and of its derivative along the flow
    ``G = |t|^2 + dq . Dt``, on the segment between records ia and ib (length <= arc):
    ``PF1, PF2, PF3, PG1, PG2, PG3``.

    Proof. With ``A = l2 l3``, ``B = l1 l3``, ``C = l1 l2`` and the blocks
    ``a = B cos(q2 + q3)``, ``b = A cos q3``, ``c = C cos q2``, ``e = B sin(q2 + q3)``,
    ``f = C sin q2``, t and Dt of :func:`_candidate_functions` are ``t1 = A sin q3``,
    ``t2 = -e - t1``, ``t3 = f + e``, ``d1 = b t3``, ``d2 = -a p - d1`` (``p = t2 + t3 =
    f - t1``), ``d3 = (c + a) t2 + a t3``. Nothing depends on q1 but dq1, and (from
    ``da/dq2 = da/dq3 = -e``, ``db/dq3 = -t1``, ``dc/dq2 = -f``, ``dp/dq2 = c``,
    ``dp/dq3 = -b``, ``de/dq2 = de/dq3 = a``, ``df/dq2 = c``)::

        dt/dq2 = (0, -a, c + a)                        dt/dq3 = (b, -a - b, a)
        dd1/dq2 = b (c + a)                            dd1/dq3 = a b - t1 t3
        dd2/dq2 = e p - a c - b (c + a)                dd2/dq3 = e p + t1 t3
        dd3/dq2 = -f t2 - e p                          dd3/dq3 = -e p - c a - c b - a b

    so ``dF/dq1 = t1``, ``dF/dq2 = t2 - dq2 a + dq3 (c + a)``,
    ``dF/dq3 = t3 + dq1 b - dq2 (a + b) + dq3 a``, ``dG/dq1 = d1`` and, for i = 2, 3,
    ``dG/dq_i = 2 t . dt/dq_i + d_i + dq . dDt/dq_i``. Each is bounded by the triangle
    inequality with every block replaced by a bound of its absolute value on the segment:
    dq_i, t_i, d_i by :func:`_local_bounds`; a, b, c, e, f, p by ``(|y(a)| + |y(b)| + R arc) / 2``
    (:func:`_block_bound`) with R = sqrt(2) B for a and e (the gradient of q2 + q3 has norm
    sqrt 2), A for b, C for c and f, A + C for p, capped by their maxima B, A, C, B, C,
    A + C. (``tests/test_redundancy_n3.py::test_min_norm_partials_and_variations_bound_dense_
    samples`` checks the bounds against central differences at dense points of segments.)
    """
    l1 = links[0]
    l2 = links[1]
    l3 = links[2]
    A = l2 * l3
    B = l1 * l3
    C = l1 * l2
    rb = math.sqrt(2.0) * B
    Q1, T1, D1 = _local_bounds(rec, ia, ib, 0, q0[0], LF[4], LG[4], arc)
    Q2, T2, D2 = _local_bounds(rec, ia, ib, 1, q0[1], LF[5], LG[5], arc)
    Q3, T3, D3 = _local_bounds(rec, ia, ib, 2, q0[2], LF[6], LG[6], arc)
    c2a = rec[ia, _R_DF + _MN_TRIG]
    s2a = rec[ia, _R_DF + _MN_TRIG + 1]
    c23a = rec[ia, _R_DF + _MN_TRIG + 2]
    s23a = rec[ia, _R_DF + _MN_TRIG + 3]
    c2b = rec[ib, _R_DF + _MN_TRIG]
    s2b = rec[ib, _R_DF + _MN_TRIG + 1]
    c23b = rec[ib, _R_DF + _MN_TRIG + 2]
    s23b = rec[ib, _R_DF + _MN_TRIG + 3]
    a = _block_bound(B * c23a, B * c23b, rb, arc, B)
    b = _block_bound(A * rec[ia, _R_C3], A * rec[ib, _R_C3], A, arc, A)
    c = _block_bound(C * c2a, C * c2b, C, arc, C)
    e = _block_bound(B * s23a, B * s23b, rb, arc, B)
    f = _block_bound(C * s2a, C * s2b, C, arc, C)
    p = _block_bound(rec[ia, _R_DF + _MN_T + 1] + rec[ia, _R_DF + _MN_T + 2],
                     rec[ib, _R_DF + _MN_T + 1] + rec[ib, _R_DF + _MN_T + 2], A + C, arc, A + C)
    PF1 = T1
    PF2 = T2 + Q2 * a + Q3 * (c + a)
    PF3 = T3 + Q1 * b + Q2 * (a + b) + Q3 * a
    PG1 = D1
    PG2 = (2.0 * (T2 * a + T3 * (c + a)) + D2 + Q1 * (b * (c + a))
           + Q2 * (e * p + a * c + b * (c + a)) + Q3 * (f * T2 + e * p))
    PG3 = (2.0 * (T1 * b + T2 * (a + b) + T3 * a) + D3 + Q1 * (a * b + T1 * T3)
           + Q2 * (e * p + T1 * T3) + Q3 * (e * p + c * a + c * b + a * b))
    return PF1, PF2, PF3, PG1, PG2, PG3


@_inlined
def _min_norm_second_look(rec, ia, ib, q0, LF, LG, arc, links, lip_t2):
    """NO_ROOT, MONOTONE or UNDECIDED for min-norm's function 0 (``dq . t``) on the segment
    between records ia and ib (length <= arc; q2's atan2 cut not inside), where the Lipschitz
    bounds of :func:`_classify` could not decide: the same two tests with the variation of F
    and of G bounded per joint, by the partial derivatives of :func:`_min_norm_partials` times
    the total variations of :func:`_variations`.

    Proof. For a C^1 function H of q, points x, y of a curve segment and P_i >= |dH/dq_i| on
    it, ``|H(x) - H(y)| <= sum_i P_i V_i(x, y)`` (H(x) - H(y) is the integral of
    ``grad H . dq`` along the curve; V_i(x, y) the total variation of q_i between x and y). A
    root x of H inside the segment would give ``|H(a)| + |H(b)| <= sum_i P_i (V_i(a, x) +
    V_i(x, b)) = sum_i P_i V_i(a, b)`` (total variation is additive), so ``H(a) H(b) > 0`` and
    ``|H(a)| + |H(b)| > sum_i P_i V_i`` exclude a root: for H = F the function has no root
    (NO_ROOT), for H = G it is strictly monotone along the flow, at most one root (MONOTONE),
    as in :func:`_classify`. A cell either test cannot decide is still halved.
    """
    # every array read first, without a branch in between (numba's reference counts of the
    # arrays, atomic operations, are then paired in one block and pruned)
    Fa = rec[ia, _R_F]
    Fb = rec[ib, _R_F]
    Ga = rec[ia, _R_DF]
    Gb = rec[ib, _R_DF]
    PF1, PF2, PF3, PG1, PG2, PG3 = _min_norm_partials(rec, ia, ib, q0, LF, LG, arc, links)
    V1, V2, V3 = _variations(
        rec[ia, _R_Q1], rec[ia, _R_Q2], rec[ia, _R_Q3], rec[ia, _R_C3], rec[ia, _R_T2],
        rec[ib, _R_Q1], rec[ib, _R_Q2], rec[ib, _R_Q3], rec[ib, _R_C3], rec[ib, _R_T2], links,
        lip_t2,
    )  # fmt: skip
    if Fa * Fb > 0.0 and abs(Fa) + abs(Fb) > (PF1 * V1 + PF2 * V2) + PF3 * V3:
        return _NO_ROOT
    if Ga * Gb > 0.0 and abs(Ga) + abs(Gb) > (PG1 * V1 + PG2 * V2) + PG3 * V3:
        return _MONOTONE
    return _UNDECIDED
# fmt: on


@_inlined
def _classify(Fa, Fb, Ga, Gb, lip_F, lip_G, arc, smooth):
    """NO_ROOT, MONOTONE (at most one root, a sign change brackets it) or UNDECIDED for a
    candidate function with values Fa, Fb and derivatives along the flow Ga, Gb at the ends of
    a segment of length <= arc, Lipschitz constants lip_F (of F) and lip_G (of G, valid where
    ``smooth``: G continuous on the segment) (see :func:`_lipschitz_constants`). Scalars only:
    array arguments here would keep numba's reference counts (atomic operations) in the
    scan's loop over functions."""
    if _no_root(Fa, Fb, lip_F, arc):
        return _NO_ROOT
    if not smooth:
        return _UNDECIDED
    if _no_root(Ga, Gb, lip_G, arc):
        return _MONOTONE
    return _UNDECIDED


@_inlined
def _smooth(qa_i, qb_i, k, nf):
    """Whether the derivative along the flow of candidate function k is continuous between two
    points with joint values qa_i, qb_i of the joint of its limit function: |q_i| - L_i (the
    last three functions) has derivative sign(q_i) t_i, continuous only where q_i keeps its
    sign; the others are smooth."""
    return k < nf - 3 or qa_i * qb_i > 0.0


# fmt: off
@kernel
def _scan_cells(obj, pieces, npieces, s_grid, q0, limits, links, limit_margin, grid, vgrid,
                fs, rec, LF, LG, cand):
    """Pruning, certified brackets and refinement over every cell: the candidates to ``cand``;
    returns their count and the best value (a count above ``cand.shape[0]``: the buffer
    overflowed, see :func:`_push`).

    Every grid cell is examined with the proven bounds of :func:`_arc_bound` and
    :func:`_lipschitz_constants`: it is dropped where the objective's Lipschitz lower bound
    exceeds the best value found, or where q2 is provably beyond its limit throughout; every
    candidate function is shown to have no root or to be monotone (at most one root, which a
    sign change brackets); where a bound cannot decide, the cell is halved (to at most
    2^-MAX_HALVINGS of the grid cell, at most MAX_CELL_HALVINGS times per grid cell; past
    that, the first wave's rule decides what is left: a same-sign function with an extremum
    towards zero is split at the extremum).
    """
    G = s_grid.shape[0]
    nf = _N_FUNCTIONS[obj]
    vnear = vgrid + _tie_tol(vgrid)
    count = 0
    vbest = np.inf
    _lipschitz_constants(obj, q0, limits, links, LF, LG)
    lip_t2 = LG[nf - 2]  # |q2| - L2 has G = sign(q2) t2: the Lipschitz constant of t2
    vb_level = np.nan  # the best value whose level of _drop_level is ``level``
    level = np.nan
    for p in range(npieces):
        pc = pieces[p]
        g = grid[p]
        sigma = pc[_SIGMA]
        for bi in range(2):
            bsign = 1.0 if bi == 0 else -1.0
            row_q2 = _G_Q2P if bi == 0 else _G_Q2M
            row_f = _G_FP if bi == 0 else _G_FM
            row_D = _G_DP if bi == 0 else _G_DM
            row_t2 = _G_T2P if bi == 0 else _G_T2M
            row_c2 = _G_C2P if bi == 0 else _G_C2M
            row_s2 = _G_S2P if bi == 0 else _G_S2M
            cached = -1  # the grid point whose record is rec[0]
            # the admissible grid points within the tie tolerance of V
            for j in range(G):
                q1 = g[_G_Q1, j]
                q2 = g[row_q2, j]
                q3 = bsign * g[_G_Q3P, j]
                if (abs(q1) < limits[0] and g[_G_Q3P, j] < limits[2] and abs(q2) < limits[1]
                        and g[row_f, j] <= vnear):
                    count, vbest = _push(cand, count, vbest, q1, q2, q3, g[row_f, j])
            for j in range(G - 1):
                # q1 and q3 are monotone on a piece: beyond the limit at both ends is
                # inadmissible throughout
                ok13a = abs(g[_G_Q1, j]) < limits[0] and g[_G_Q3P, j] < limits[2]
                ok13b = abs(g[_G_Q1, j + 1]) < limits[0] and g[_G_Q3P, j + 1] < limits[2]
                if not ok13a and not ok13b:
                    continue
                # the grid cell is first tested from the grid's values (most cells are
                # dropped there, before their records are made): _drop_cell with the arc
                # bound's factors of the grid points (the same bits, see _arc_with) and the
                # level of the best value computed when it changes
                vb = min(vgrid, vbest)
                if vb != vb_level:
                    vb_level = vb
                    level = _drop_level(obj, vb)
                if min(g[_G_D2, j], g[_G_D2, j + 1]) > 0.0:
                    arc = _arc_with(abs(g[_G_Q1, j + 1] - g[_G_Q1, j]),
                                    abs(bsign * g[_G_Q3P, j + 1] - bsign * g[_G_Q3P, j]),
                                    max(g[_G_F1, j], g[_G_F1, j + 1]),
                                    max(g[_G_F3, j], g[_G_F3, j + 1]), g[row_q2, j],
                                    g[row_q2, j + 1], g[row_t2, j], g[row_t2, j + 1], lip_t2)
                else:
                    arc = np.inf
                if _drop_with(obj, arc, g[row_q2, j], g[row_q2, j + 1], g[row_D, j],
                              g[row_D, j + 1], limits, limit_margin, level):
                    continue
                # the cell's ends on a stack of records, left end on top; a halving inserts
                # the midpoint below the top. The bottom record is never overwritten: after a
                # cell it still holds grid point j + 1, the next cell's left end.
                if cached == j:
                    for c in range(_REC):
                        rec[1, c] = rec[0, c]
                else:
                    _record(obj, rec, 1, s_grid[j], g[_G_Q1, j], g[row_q2, j],
                            bsign * g[_G_Q3P, j], _branch_trig(g[row_c2, j], g[row_s2, j],
                                                               g[_G_C3, j], g[_G_S3, j], bsign),
                            q0, limits, links, limit_margin)
                _record(obj, rec, 0, s_grid[j + 1], g[_G_Q1, j + 1], g[row_q2, j + 1],
                        bsign * g[_G_Q3P, j + 1],
                        _branch_trig(g[row_c2, j + 1], g[row_s2, j + 1], g[_G_C3, j + 1],
                                     g[_G_S3, j + 1], bsign),
                        q0, limits, links, limit_margin)
                cached = j + 1
                top = 1
                halvings = 0
                min_width = (s_grid[j + 1] - s_grid[j]) * 2.0 ** -MAX_HALVINGS
                fresh = True  # the top interval is the grid cell, already tested
                while top >= 1:
                    ia = top
                    ib = top - 1
                    sa = rec[ia, _R_S]
                    sb = rec[ib, _R_S]
                    if not fresh and _drop_cell(
                        obj, rec[ia, _R_Q1], rec[ia, _R_Q2], rec[ia, _R_Q3], rec[ia, _R_C3],
                        rec[ia, _R_T2], rec[ia, _R_D], rec[ib, _R_Q1], rec[ib, _R_Q2],
                        rec[ib, _R_Q3], rec[ib, _R_C3], rec[ib, _R_T2], rec[ib, _R_D], links,
                        limits, limit_margin, lip_t2, min(vgrid, vbest),
                    ):
                        top -= 1
                        continue
                    fresh = False
                    arc = _arc_bound(rec[ia, _R_Q1], rec[ia, _R_Q2], rec[ia, _R_Q3],
                                     rec[ia, _R_C3], rec[ia, _R_T2], rec[ib, _R_Q1],
                                     rec[ib, _R_Q2], rec[ib, _R_Q3], rec[ib, _R_C3],
                                     rec[ib, _R_T2], links, lip_t2)
                    # q2 may pass its atan2 cut at +-pi (a jump of dq2) inside
                    cut = (abs(rec[ia, _R_Q2]) + arc >= math.pi
                           or abs(rec[ib, _R_Q2]) + arc >= math.pi)
                    undecided = cut
                    lip_F0 = LF[0]
                    lip_G0 = LG[0]
                    if obj == MIN_NORM and not cut:
                        lip_F0, lip_G0 = _min_norm_lipschitz(rec, ia, ib, q0, LF, LG, arc)
                    if not cut:
                        # the states are kept (row _F_STATE of fs) for the bracket loop below
                        for k in range(nf):
                            i = max(k - (nf - 3), 0)  # the joint of a limit function
                            state = _classify(
                                rec[ia, _R_F + k], rec[ib, _R_F + k], rec[ia, _R_DF + k],
                                rec[ib, _R_DF + k], lip_F0 if k == 0 else LF[k],
                                lip_G0 if k == 0 else LG[k], arc,
                                _smooth(rec[ia, _R_Q1 + i], rec[ib, _R_Q1 + i], k, nf))
                            if state == _UNDECIDED and k == 0 and obj == MIN_NORM:
                                state = _min_norm_second_look(rec, ia, ib, q0, LF, LG, arc,
                                                              links, lip_t2)
                            fs[_F_STATE, k] = state
                            if state == _UNDECIDED:
                                undecided = True
                                break
                    if (undecided and sb - sa > min_width and top + 1 < rec.shape[0]
                            and halvings < MAX_CELL_HALVINGS):
                        halvings += 1
                        # halve: the top record moves up, the midpoint takes its place
                        for c in range(_REC):
                            rec[top + 1, c] = rec[top, c]
                        sm = 0.5 * (sa + sb)
                        q1, q2, q3, s2, c2, s3, c3, s23, c23 = _point_trig(pc, sm, bsign, links)
                        _record(obj, rec, top, sm, q1, q2, q3, (s2, c2, s3, c3, s23, c23), q0,
                                limits, links, limit_margin)
                        count, vbest = _push_q(obj, cand, count, vbest, q1, q2, q3, q0, limits)
                        top += 1
                        continue
                    for k in range(nf):
                        if cut:
                            state = _UNDECIDED
                        elif undecided:  # the first loop stopped at an undecided k
                            i = max(k - (nf - 3), 0)
                            state = _classify(
                                rec[ia, _R_F + k], rec[ib, _R_F + k], rec[ia, _R_DF + k],
                                rec[ib, _R_DF + k], lip_F0 if k == 0 else LF[k],
                                lip_G0 if k == 0 else LG[k], arc,
                                _smooth(rec[ia, _R_Q1 + i], rec[ib, _R_Q1 + i], k, nf))
                            if state == _UNDECIDED and k == 0 and obj == MIN_NORM:
                                state = _min_norm_second_look(rec, ia, ib, q0, LF, LG, arc,
                                                              links, lip_t2)
                        else:
                            state = int(fs[_F_STATE, k])
                        if state == _NO_ROOT:
                            continue
                        Fa = rec[ia, _R_F + k]
                        Fb = rec[ib, _R_F + k]
                        if state == _MONOTONE and not (
                            (Fa > 0 and Fb < 0) or (Fa < 0 and Fb > 0)
                        ):
                            continue  # no sign change: _brackets would find no bracket
                        count, vbest = _brackets(
                            obj, k, state == _UNDECIDED, pc, bsign, sigma, sa, sb, Fa, Fb,
                            rec[ia, _R_DF + k], rec[ib, _R_DF + k], q0, limits, links,
                            limit_margin, fs, cand, count, vbest)
                    top -= 1
    return count, vbest


@kernel
def _brackets(obj, k, undecided, pc, bsign, sigma, sa, sb, Fa, Fb, dFa, dFb, q0, limits, links,
              limit_margin, fs, cand, count, vbest):
    """Refine the roots of function k in [sa, sb]: a sign change brackets one; where the cell
    could not be decided (``undecided``), a function with the same sign at both ends whose
    derivative turns towards zero inside is also split at its extremum (two roots)."""
    # the brackets: [sa, sb], or [sa, sm] and [sm, sb] when an extremum at sm separates two
    n_brackets = 0
    sm = ym = 0.0
    if (Fa > 0 and Fb < 0) or (Fa < 0 and Fb > 0):
        n_brackets = 1
    elif undecided and ((Fa > 0 and Fb > 0) or (Fa < 0 and Fb < 0)):
        # along a piece, s moves q along sigma * branch * t (dq1/ds has the sign of sigma,
        # t1 = l2 l3 sin q3 that of the branch), so dF/ds = sigma * branch * dF/dlambda
        sdir = (-1.0 if Fa < 0 else 1.0) * (sigma * bsign)
        if dFa * sdir < 0 and dFb * sdir > 0:
            ma, mb, _ = _itp(obj, k, True, pc, bsign, sa, sb, dFa, dFb, EXTREMUM_RESOLUTION,
                             q0, limits, links, limit_margin, fs)
            sm = 0.5 * (ma + mb)
            ym = _function_at(obj, k, False, pc, sm, bsign, q0, limits, links, limit_margin, fs)
            if not ym * np.sign(Fa) > 0.0:
                n_brackets = 2
    for h in range(n_brackets):
        lo = sa if h == 0 else sm
        hi = sb if n_brackets == 1 else (sm if h == 0 else sb)
        ylo = Fa if h == 0 else ym
        yhi = Fb if n_brackets == 1 else (ym if h == 0 else Fb)
        count, vbest = _refine_and_push(obj, k, pc, bsign, lo, hi, ylo, yhi, q0, limits, links,
                                        limit_margin, fs, cand, count, vbest)
    return count, vbest
# fmt: on


@kernel
def _choose(cand, count, vbest, out_q):
    """The deterministic choice among (near-)ties; returns f (NaN when there is none).

    Values within the tie tolerance of the best are ties; prefer branch +1 (q3 >= 0), then
    the smallest q1; then take the best value in the leader's neighbourhood (within
    TIE_Q1_NEIGHBOURHOOD in q1 on its branch: the exact optimum, not a neighbouring grid point
    or bracket end), the smallest q1 among equal values.
    """
    if count == 0 or not np.isfinite(vbest):
        out_q[:] = np.nan
        return np.nan
    lim = vbest + _tie_tol(vbest)
    lead = -1
    for i in range(count):
        if not cand[i, _C_F] <= lim:
            continue
        if lead < 0:
            lead = i
            continue
        bi = 1 if cand[i, _C_Q3] < 0 else 0  # 0 for branch +1 (q3 >= 0)
        bl = 1 if cand[lead, _C_Q3] < 0 else 0
        if bi < bl or (bi == bl and cand[i, _C_Q1] < cand[lead, _C_Q1]):
            lead = i
    lead_branch = cand[lead, _C_Q3] < 0
    lead_q1 = cand[lead, _C_Q1]
    best = -1
    for i in range(count):
        if not cand[i, _C_F] <= lim:
            continue
        if (cand[i, _C_Q3] < 0) != lead_branch or not abs(cand[i, _C_Q1] - lead_q1) <= (
            TIE_Q1_NEIGHBOURHOOD
        ):
            continue
        if (
            best < 0
            or cand[i, _C_F] < cand[best, _C_F]
            or (cand[i, _C_F] == cand[best, _C_F] and cand[i, _C_Q1] < cand[best, _C_Q1])
        ):
            best = i
    out_q[0] = cand[best, _C_Q1]
    out_q[1] = cand[best, _C_Q2]
    out_q[2] = cand[best, _C_Q3]
    return cand[best, _C_F]


@kernel
def _new_scratch(G):
    """Scratch of one target: pieces, grid, candidate functions, candidates."""
    pieces = np.empty((MAX_PIECES, _PIECE_FIELDS))
    grid = np.empty((MAX_PIECES, _GRID_ROWS, G))
    fs = np.empty((_F_ROWS, 2 * _MAX_FUNCTIONS))
    rec = np.empty((MAX_HALVINGS + 2, _REC))
    lips = np.empty((2, _MAX_FUNCTIONS))
    cand = np.empty((_CAND_START, 4))
    return pieces, grid, fs, rec, lips, cand


# fmt: off
@kernel
def _solve_target(tx, ty, obj, q0, s_grid, m_grid, links, limits, base_offset, length_scale,
                  limit_margin, pieces, grid, fs, rec, lips, cand, out_q):
    """Global optimum for one reachable target: writes q to ``out_q``, returns f.

    ``m_grid = sin^2(pi s_grid / 2)``. NaN (q and f) when no admissible point of the solution
    curve exists.
    """
    npieces = _pieces(tx, ty, links, limits, base_offset, length_scale, limit_margin, pieces)
    vgrid = _grid_values(obj, pieces, npieces, m_grid, q0, limits, links, grid)
    count, vbest = _scan_cells(obj, pieces, npieces, s_grid, q0, limits, links, limit_margin,
                               grid, vgrid, fs, rec, lips[0], lips[1], cand)
    if count > cand.shape[0]:
        size = max(2 * cand.shape[0], _CAND_START)
        return _solve_overflowed(obj, q0, s_grid, links, limits, limit_margin, pieces, npieces,
                                 grid, vgrid, fs, rec, lips, size, out_q)
    return _choose(cand, count, vbest, out_q)


@kernel
def _solve_overflowed(obj, q0, s_grid, links, limits, limit_margin, pieces, npieces, grid,
                      vgrid, fs, rec, lips, size, out_q):
    """:func:`_solve_target`'s scan again, with candidate buffers of ``size`` rows and larger
    until one does not overflow (:func:`_push`). The candidates that reach :func:`_choose`
    (those within the tie tolerance of the final best) and their order do not depend on the
    buffer's size, so neither does the answer."""
    while True:
        cand = np.empty((size, 4))
        count, vbest = _scan_cells(obj, pieces, npieces, s_grid, q0, limits, links,
                                   limit_margin, grid, vgrid, fs, rec, lips[0], lips[1], cand)
        if count <= size:
            return _choose(cand, count, vbest, out_q)
        size *= 2
# fmt: on


@kernel
def _sin2_grid(s_grid):
    """``sin^2(pi s / 2)`` on the grid, as :func:`_point` computes it."""
    m = np.empty(s_grid.shape[0])
    for j in range(s_grid.shape[0]):
        m[j] = math.sin(_HALF_PI * s_grid[j]) ** 2
    return m


@kernel
def _endpoint_error(tx, ty, links, base_offset, q, ep):
    """p(q) (eq. 6, summed as ``kinematics.endpoint`` sums it) into ``ep``; returns |p(q) - T|.

    NaN where q is NaN.
    """
    phi1 = q[0]
    phi2 = phi1 + q[1]
    phi3 = phi2 + q[2]
    ep[0] = base_offset + (
        (links[0] * math.cos(phi1) + links[1] * math.cos(phi2)) + links[2] * math.cos(phi3)
    )
    ep[1] = (links[0] * math.sin(phi1) + links[1] * math.sin(phi2)) + links[2] * math.sin(phi3)
    return math.hypot(ep[0] - tx, ep[1] - ty)


@kernel
def _triples(q0, links, limits):
    """q0, the link lengths and the joint limits (arrays of 3) as tuples of 3 floats, which the
    per-target kernels take: a tuple is passed by value, while every array argument of a
    compiled kernel costs numba's reference counts (atomic operations) at each call, about 20
    kernel calls with 3 such arrays each per target. Indexing gives the same values, so the
    same bits."""
    return ((q0[0], q0[1], q0[2]), (links[0], links[1], links[2]),
            (limits[0], limits[1], limits[2]))  # fmt: skip


# fmt: off
@kernel
def solve_one(tx, ty, obj, q0, s_grid, links, limits, base_offset, length_scale, limit_margin,
              out_q, out_ep):
    """One target: q to ``out_q`` (3,), p(q) to ``out_ep`` (2,); returns f and |p(q) - T|.

    All NaN when no admissible point of the solution curve exists.
    """
    pieces, grid, fs, rec, lips, cand = _new_scratch(s_grid.shape[0])
    q0t, linkst, limitst = _triples(q0, links, limits)
    f = _solve_target(tx, ty, obj, q0t, s_grid, _sin2_grid(s_grid), linkst, limitst,
                      base_offset, length_scale, limit_margin, pieces, grid, fs, rec, lips, cand,
                      out_q)
    return f, _endpoint_error(tx, ty, linkst, base_offset, out_q, out_ep)


#: Targets per chunk of the batch kernel (each chunk allocates its scratch once).
_CHUNK = 32


@parallel_kernel
def solve_batch(T, obj, q0, s_grid, links, limits, base_offset, length_scale, limit_margin,
                q_out, f_out, ep_out, err_out):
    """Every target of T (N, 2), as :func:`solve_one` (the same per-target code, so the same
    bits): q to ``q_out`` (N, 3), f to ``f_out`` (N,), p(q) to ``ep_out`` (N, 2),
    |p(q) - T| to ``err_out`` (N,).
    """
    N = T.shape[0]
    nchunks = (N + _CHUNK - 1) // _CHUNK
    m_grid = _sin2_grid(s_grid)
    q0t, linkst, limitst = _triples(q0, links, limits)
    for c in prange(nchunks):
        pieces, grid, fs, rec, lips, cand = _new_scratch(s_grid.shape[0])
        for i in range(c * _CHUNK, min(N, (c + 1) * _CHUNK)):
            f_out[i] = _solve_target(T[i, 0], T[i, 1], obj, q0t, s_grid, m_grid, linkst,
                                     limitst, base_offset, length_scale, limit_margin, pieces,
                                     grid, fs, rec, lips, cand, q_out[i])
            err_out[i] = _endpoint_error(T[i, 0], T[i, 1], linkst, base_offset, q_out[i],
                                         ep_out[i])
# fmt: on
