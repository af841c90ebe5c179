"""Feasible redundancy resolution for n = 3 (issue 10): the global optimum of the objective over
the configurations that reach the target and satisfy every constraint of :mod:`constraints`.

The solution set of eq. (7), ``p(q) = T``, is the union of the (piece, branch) curves of
:mod:`_n3` (``_n3._pieces``: at most 6 pieces, parameter s in [0, 1], q1 and q3 inside their
limits by construction; ``_n3._point``: q on branch +1 / -1). Along each curve every
constraint function ``g_k(s)`` of :func:`constraints.constraint_values_one` is continuous
except at a control-law pole (``dM_i/dDelta`` changes sign: the rest lengths of segment i
jump between -inf and +inf) and where q2 crosses its limit (beyond it the control law is not
evaluated: NaN). The feasible set on a curve is a union of intervals whose ends are roots of
some ``g_k``, and the optimum is an interval end or a local minimum of the objective inside
an interval. The method, per (piece, branch), all in one compiled kernel (:func:`_scan`):

1. **Samples**: :data:`SAMPLES` values of s (uniform, both ends included), q and every g_k,
   dM_i/dDelta and the objective at each.
2. **Barriers** per cell (two neighbouring samples) and segment i: a sign change of
   ``dM_i/dDelta`` (a pole) or of the limit function of joint i (q2: beyond it every physical
   function of segment i and the eigenvalue functions are NaN) is located by bisection to
   full resolution (:data:`S_RESOLUTION`, or until the midpoint equals an end), and every
   function is evaluated at both sides of it. The functions of segment i (its rest lengths,
   at the load and at the margin load) and the eigenvalue functions (all segments) are then
   examined on the sub-intervals between the samples and the barriers, never across one: a
   pole is never refined as a root, and a root between a sample and the pole is found from
   the value just beside the pole.
3. **Roots**: where the feasibility of one function (``g_k > 0`` strict, ``>= 0`` closed,
   NaN infeasible) differs at the two ends of a (sub-)interval, the boundary is located by
   bisection on that predicate to full resolution; its feasible-side end is a candidate.
4. **Double roots** (the first wave's rule): where ``|g_k|`` at a sample is smaller than at
   both neighbours (same sign, finite, no barrier) and the parabola through the three
   predicts a minimum of ``|g_k|`` below half the sample's value (or a sign flip), the
   extremum is located by golden section (to :data:`EXTREMUM_RESOLUTION`); where the
   feasibility flips there, both sides are bisected as in 3.
5. **Objective minima**: every local minimum of the objective among the samples of a curve
   (ends included) is refined by golden section over its two neighbouring cells to
   :data:`OBJECTIVE_RESOLUTION` in s (the kinks of sum-abs, ``dq_i = 0``, and of max-abs,
   ``|dq_i| = |dq_j|``, are minima of a unimodal function there, which golden section finds
   as well as a smooth minimum); the refined point is a candidate.
6. **Candidates**: the refined feasible ends, the refined minima and every feasible sample
   within the tie tolerance of the best; only feasible ones (every g_k, the predicate of
   :func:`constraints.feasible_mask`) compete, under :func:`_n3._choose`'s tie rule.

Guarantee (stated in docs/conventions.md): the returned q is feasible
(``feasible_mask`` True, computed by the same kernel), lies on the solution curve (end-point
error of ``_n3._point``, <= 1e-12 b), and its objective is no worse than that of any feasible
sample (so no worse than a brute force at the same density) and, for every feasible interval
whose ends are separated by the sampling (one root per cell per function, or two roots
shown by the double-root rule), equal to the interval's optimum to the refinement
resolution. Not guaranteed: feasible intervals shorter than a cell that show in no sample
and no double-root test; two poles of one segment within one cell.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from . import _n3, _stages
from . import constraints as C
from ._jit import kernel
from .constraints import Constraints, constraint_values_one
from .feasible import Outcome
from .manipulator import Manipulator
from .redundancy import LIMIT_MARGIN, objective_value

__all__ = ["SAMPLES", "solve"]

#: Samples of s per (piece, branch) curve (uniform in s, both ends included).
SAMPLES = 512
#: Boundaries (roots, poles, limit crossings) are bisected to this width in s, or until the
#: midpoint equals an end (the resolution of s near 1 is 2^-53).
S_RESOLUTION = 2.0**-54
#: An extremum of a constraint function is located to this width in s: only the sign of the
#: function there matters (each side is then bisected to S_RESOLUTION).
EXTREMUM_RESOLUTION = 2.0**-34
#: Local minima of the objective are refined to this width in s.
OBJECTIVE_RESOLUTION = 1e-15
#: Golden-section iteration cap (from width 2/SAMPLES to 1e-15 takes about 65).
GOLDEN_MAX_ITER = 200
#: Columns of the candidate rows: q1, q2, q3, objective, feasible (1/0), s, piece, branch.
_CQ1, _CQ2, _CQ3, _CV, _CFEAS, _CS, _CP, _CB = range(8)
_CFIELDS = 8
#: Start size of the candidate buffer (grown and the kernel rerun when it overflows).
_CAND_START = 1024

_INVPHI = (math.sqrt(5.0) - 1.0) / 2.0


@kernel
def _objective(obj, q1, q2, q3, q0):
    """The objective of ``dq = q - q0`` (as ``redundancy.objective_value`` sums it)."""
    d1 = q1 - q0[0]
    d2 = q2 - q0[1]
    d3 = q3 - q0[2]
    if obj == _n3.SUM_ABS:
        return abs(d1) + abs(d2) + abs(d3)
    if obj == _n3.MAX_ABS:
        return max(abs(d1), max(abs(d2), abs(d3)))
    return d1 * d1 + d2 * d2 + d3 * d3


@kernel
def _eval(pc, s, bsign, links, table, singular, limits, lo, hi, prm, fx, fy, q, g, dm):
    """q, every g_k and dM_i/dDelta at parameter s of piece ``pc`` on branch ``bsign``."""
    q1, q2, q3 = _n3._point(pc, s, bsign, links)
    q[0] = q1
    q[1] = q2
    q[2] = q3
    constraint_values_one(table, singular, limits, lo, hi, prm, q, fx, fy, g, dm)


@kernel
def _ok(v, strict):
    """The feasibility of one function value (NaN: not)."""
    if strict:
        return v > 0.0
    return v >= 0.0


@kernel
def _all_ok(g, strict):
    for k in range(g.shape[0]):
        if not _ok(g[k], strict[k]):
            return False
    return True


# fmt: off
@kernel
def _bisect(mode, k, pc, bsign, sa, sb, links, table, singular, limits, lo, hi, prm, fx, fy,
            strict, q, g, dm):
    """Locate where a predicate changes between sa and sb (it differs there); returns the
    final (sa, sb). ``mode`` 0: the feasibility of g_k; 1: ``dM_k/dDelta > 0`` (a pole)."""
    _eval(pc, sa, bsign, links, table, singular, limits, lo, hi, prm, fx, fy, q, g, dm)
    pa = _ok(g[k], strict[k]) if mode == 0 else dm[k] > 0.0
    while sb - sa > S_RESOLUTION:
        sm = 0.5 * (sa + sb)
        if sm <= sa or sm >= sb:
            break
        _eval(pc, sm, bsign, links, table, singular, limits, lo, hi, prm, fx, fy, q, g, dm)
        pm = _ok(g[k], strict[k]) if mode == 0 else dm[k] > 0.0
        if pm == pa:
            sa = sm
        else:
            sb = sm
    return sa, sb


@kernel
def _golden(which, k, sgn, obj, q0, pc, bsign, a, b, tol, links, table, singular, limits, lo,
            hi, prm, fx, fy, q, g, dm):
    """Golden-section minimum in [a, b] of the objective (``which`` 0) or of ``sgn g_k``
    (``which`` 1) to width ``tol``; returns the best point met."""
    c = b - _INVPHI * (b - a)
    d = a + _INVPHI * (b - a)
    fc = _golden_f(which, k, sgn, obj, q0, pc, bsign, c, links, table, singular, limits, lo,
                   hi, prm, fx, fy, q, g, dm)
    fd = _golden_f(which, k, sgn, obj, q0, pc, bsign, d, links, table, singular, limits, lo,
                   hi, prm, fx, fy, q, g, dm)
    for _ in range(GOLDEN_MAX_ITER):
        if b - a <= tol:
            break
        if fc <= fd:
            b = d
            d = c
            fd = fc
            c = b - _INVPHI * (b - a)
            fc = _golden_f(which, k, sgn, obj, q0, pc, bsign, c, links, table, singular,
                           limits, lo, hi, prm, fx, fy, q, g, dm)
        else:
            a = c
            c = d
            fc = fd
            d = a + _INVPHI * (b - a)
            fd = _golden_f(which, k, sgn, obj, q0, pc, bsign, d, links, table, singular,
                           limits, lo, hi, prm, fx, fy, q, g, dm)
    return c if fc <= fd else d


@kernel
def _golden_f(which, k, sgn, obj, q0, pc, bsign, s, links, table, singular, limits, lo, hi,
              prm, fx, fy, q, g, dm):
    if which == 0:
        q1, q2, q3 = _n3._point(pc, s, bsign, links)
        return _objective(obj, q1, q2, q3, q0)
    _eval(pc, s, bsign, links, table, singular, limits, lo, hi, prm, fx, fy, q, g, dm)
    v = sgn * g[k]
    return v if v == v else np.inf


@kernel
def _push(cand, count, pi, bsign, s, obj, q0, pc, links, table, singular, limits, lo, hi, prm,
          fx, fy, strict, q, g, dm):
    """Evaluate the point at s and append it to the candidates (counted past the buffer's
    end: the caller grows it and runs again)."""
    _eval(pc, s, bsign, links, table, singular, limits, lo, hi, prm, fx, fy, q, g, dm)
    if count < cand.shape[0]:
        cand[count, _CQ1] = q[0]
        cand[count, _CQ2] = q[1]
        cand[count, _CQ3] = q[2]
        cand[count, _CV] = _objective(obj, q[0], q[1], q[2], q0)
        cand[count, _CFEAS] = 1.0 if _all_ok(g, strict) else 0.0
        cand[count, _CS] = s
        cand[count, _CP] = pi
        cand[count, _CB] = bsign
    return count + 1


@kernel
def _root_on(k, pi, bsign, sa, sb, ga, gb, obj, q0, pc, links, table, singular, limits, lo,
             hi, prm, fx, fy, strict, cand, count, q, g, dm):
    """Where the feasibility of g_k differs at sa and sb (values ga, gb): bisect, push the
    feasible-side end."""
    oka = _ok(ga, strict[k])
    okb = _ok(gb, strict[k])
    if oka == okb:
        return count
    a, b = _bisect(0, k, pc, bsign, sa, sb, links, table, singular, limits, lo, hi, prm, fx, fy,
                   strict, q, g, dm)
    s = a if oka else b
    return _push(cand, count, pi, bsign, s, obj, q0, pc, links, table, singular, limits, lo, hi,
                 prm, fx, fy, strict, q, g, dm)
# fmt: on


# fmt: off
@kernel
def _scan(obj, q0, pieces, npieces, s_grid, links, table, singular, limits, lo, hi, prm, fx,
          fy, strict, segment, cand, Gs, Vs, FEs):
    """Steps 1-5 of the module docstring over every (piece, branch); returns the number of
    candidates (rows of ``cand``; more than its rows: grow and run again).

    ``Gs`` (MAX_PIECES, 2, S, m) receives every sampled g, ``Vs`` (MAX_PIECES, 2, S) the
    objective, ``FEs`` (MAX_PIECES, 2, S) the sample's feasibility (1/0), for the caller's
    tie candidates and its explanation when nothing is feasible.
    """
    S = s_grid.shape[0]
    n = 3
    m = strict.shape[0]
    q = np.empty(n)
    g = np.empty(m)
    dm = np.empty(n)
    Q = np.empty((S, n))
    DM = np.empty((S, n))
    # barriers per cell and segment: bracket ends and the g there
    has_b = np.zeros((S, n), dtype=np.bool_)
    BL = np.empty((S, n))
    BR = np.empty((S, n))
    GL = np.empty((S, n, m))
    GR = np.empty((S, n, m))
    order = np.empty(n, dtype=np.int64)
    count = 0
    for p in range(npieces):
        pc = pieces[p]
        for bi in range(2):
            bsign = 1.0 if bi == 0 else -1.0
            G = Gs[p, bi]
            V = Vs[p, bi]
            # 1. samples
            for j in range(S):
                _eval(pc, s_grid[j], bsign, links, table, singular, limits, lo, hi, prm, fx, fy,
                      Q[j], G[j], DM[j])
                V[j] = _objective(obj, Q[j, 0], Q[j, 1], Q[j, 2], q0)
                FEs[p, bi, j] = 1.0 if _all_ok(G[j], strict) else 0.0
            # 2. barriers: poles of dM_i/dDelta, crossings of joint i's limit
            for j in range(S - 1):
                for i in range(n):
                    has_b[j, i] = False
                    da = DM[j, i]
                    db = DM[j + 1, i]
                    mode = -1
                    if da == da and db == db and (da > 0.0) != (db > 0.0):
                        mode = 1
                    elif _ok(G[j, i], True) != _ok(G[j + 1, i], True):
                        mode = 0
                    if mode < 0:
                        continue
                    a, b = _bisect(mode, i, pc, bsign, s_grid[j], s_grid[j + 1], links, table,
                                   singular, limits, lo, hi, prm, fx, fy, strict, q, g, dm)
                    has_b[j, i] = True
                    BL[j, i] = a
                    BR[j, i] = b
                    _eval(pc, a, bsign, links, table, singular, limits, lo, hi, prm, fx, fy, q,
                          GL[j, i], dm)
                    _eval(pc, b, bsign, links, table, singular, limits, lo, hi, prm, fx, fy, q,
                          GR[j, i], dm)
            # 3. roots of every function, on the sub-intervals between samples and barriers
            for k in range(m):
                sk = segment[k]
                stk = strict[k]
                for j in range(S - 1):
                    nb = 0
                    if sk != -1:
                        for i in range(n):
                            if has_b[j, i] and (sk == -2 or sk == i):
                                # insertion by the barrier's position
                                t = nb
                                while t > 0 and BL[j, order[t - 1]] > BL[j, i]:
                                    order[t] = order[t - 1]
                                    t -= 1
                                order[t] = i
                                nb += 1
                    sa = s_grid[j]
                    ga = G[j, k]
                    for t in range(nb):
                        i = order[t]
                        # (the test first: a call passing arrays costs their reference counts)
                        if _ok(ga, stk) != _ok(GL[j, i, k], stk):
                            count = _root_on(k, p, bsign, sa, BL[j, i], ga, GL[j, i, k], obj,
                                             q0, pc, links, table, singular, limits, lo, hi,
                                             prm, fx, fy, strict, cand, count, q, g, dm)
                        sa = BR[j, i]
                        ga = GR[j, i, k]
                    if _ok(ga, stk) != _ok(G[j + 1, k], stk):
                        count = _root_on(k, p, bsign, sa, s_grid[j + 1], ga, G[j + 1, k], obj,
                                         q0, pc, links, table, singular, limits, lo, hi, prm,
                                         fx, fy, strict, cand, count, q, g, dm)
                # 4. double roots: |g_k| smallest at a sample among its neighbours
                for j in range(1, S - 1):
                    y0 = G[j - 1, k]
                    y1 = G[j, k]
                    y2 = G[j + 1, k]
                    if not (np.isfinite(y0) and np.isfinite(y1) and np.isfinite(y2)):
                        continue
                    if not ((y0 > 0 and y1 > 0 and y2 > 0) or (y0 < 0 and y1 < 0 and y2 < 0)):
                        continue
                    sgn = 1.0 if y1 > 0 else -1.0
                    a0 = sgn * y0
                    a1 = sgn * y1
                    a2 = sgn * y2
                    if not (a1 < a0 and a1 <= a2):
                        continue
                    if sk != -1:
                        blocked = False
                        for i in range(n):
                            if (sk == -2 or sk == i) and (has_b[j - 1, i] or has_b[j, i]):
                                blocked = True
                        if blocked:
                            continue
                    # the parabola through the three (equal spacing): its minimum
                    curv = a0 - 2.0 * a1 + a2
                    vmin = a1 - (a2 - a0) * (a2 - a0) / (8.0 * curv) if curv > 0 else a1
                    if not vmin < 0.5 * a1:
                        continue
                    sm = _golden(1, k, sgn, obj, q0, pc, bsign, s_grid[j - 1], s_grid[j + 1],
                                 EXTREMUM_RESOLUTION, links, table, singular, limits, lo, hi,
                                 prm, fx, fy, q, g, dm)
                    _eval(pc, sm, bsign, links, table, singular, limits, lo, hi, prm, fx, fy, q,
                          g, dm)
                    gm = g[k]
                    if _ok(gm, strict[k]) == _ok(y1, strict[k]):
                        continue
                    count = _root_on(k, p, bsign, s_grid[j - 1], sm, y0, gm, obj, q0, pc, links,
                                     table, singular, limits, lo, hi, prm, fx, fy, strict, cand,
                                     count, q, g, dm)
                    count = _root_on(k, p, bsign, sm, s_grid[j + 1], gm, y2, obj, q0, pc, links,
                                     table, singular, limits, lo, hi, prm, fx, fy, strict, cand,
                                     count, q, g, dm)
            # 5. local minima of the objective among the samples, refined
            for j in range(S):
                left = V[j - 1] if j > 0 else np.inf
                right = V[j + 1] if j < S - 1 else np.inf
                if not (V[j] <= left and V[j] <= right):
                    continue
                a = s_grid[j - 1] if j > 0 else s_grid[0]
                b = s_grid[j + 1] if j < S - 1 else s_grid[S - 1]
                sm = _golden(0, 0, 1.0, obj, q0, pc, bsign, a, b, OBJECTIVE_RESOLUTION, links,
                             table, singular, limits, lo, hi, prm, fx, fy, q, g, dm)
                count = _push(cand, count, p, bsign, sm, obj, q0, pc, links, table, singular,
                              limits, lo, hi, prm, fx, fy, strict, q, g, dm)
    return count
# fmt: on


def _s_grid(samples: int) -> np.ndarray:
    s = np.linspace(0.0, 1.0, samples)
    s[-1] = 1.0
    return s


def _names_ok(g: np.ndarray, lay: C.Layout, names: list[str]) -> np.ndarray:
    """Per point (rows of g) and name: every function of the name satisfied."""
    okf = np.where(lay.strict, g > 0.0, g >= 0.0)
    idx = np.array([names.index(nm) for nm in lay.names])
    out = np.ones((g.shape[0], len(names)), dtype=bool)
    for j in range(len(names)):
        out[:, j] = np.all(okf[:, idx == j], axis=1)
    return out


def _describe(name: str, gname: np.ndarray, c: Constraints) -> str:
    """The best a name reaches on the solution set, in words (gname: its functions' g at
    every point, (N, r))."""
    worst = np.min(np.where(np.isnan(gname), -np.inf, gname), axis=1)
    best = float(np.max(worst)) if worst.size else -math.inf
    if not math.isfinite(best):
        return "it cannot be evaluated anywhere on the solution set (singular control)"
    kind = name.split(":")[0]
    if kind == "rest_length_min":
        return (
            f"the largest value of that rest length on the solution set is "
            f"{best + c.rest_length_min:.6g} (L_min = {c.rest_length_min:.6g})"
        )
    if kind == "rest_length_max":
        return (
            f"the smallest value of that rest length on the solution set is "
            f"{c.rest_length_max - best:.6g} (L_max = {c.rest_length_max:.6g})"
        )
    if kind == "min_stiffness":
        rel = ">" if c.min_stiffness == 0.0 else ">="
        return (
            f"the largest smallest Hessian eigenvalue on the solution set is "
            f"{best + c.min_stiffness:.6g} (required {rel} {c.min_stiffness:.6g})"
        )
    if kind == "load_margin":
        return (
            f"at the load factor {c.min_load_margin:.6g} its best margin on the solution set "
            f"is {best:.6g} (must be >= 0)"
        )
    if kind in ("joint_limit", "joint_range"):
        return f"its largest margin on the solution set is {best:.6g} rad"
    return f"its largest margin on the solution set is {best:.6g}"


def _explain(g_all: np.ndarray, lay: C.Layout, c: Constraints) -> tuple[tuple[str, ...], str]:
    """blocking names and message from the g of every evaluated point (N, m)."""
    names: list[str] = []
    for nm in lay.names:
        if nm not in names:
            names.append(nm)
    if g_all.shape[0] == 0:
        blk = ("joint_limit:1", "joint_limit:3")
        return blk, (
            "no configuration reaching the target is inside the joint limits of joints 1 and 3"
        )
    ok = _names_ok(g_all, lay, names)
    fails_all = [j for j in range(len(names)) if not ok[:, j].any()]
    if fails_all:
        j = fails_all[0]
        nm = names[j]
        cols = np.array([x == nm for x in lay.names])
        why = _describe(nm, g_all[:, cols], c)
        return (nm,), f"no configuration reaching the target satisfies {nm} ({why})"
    relevant = [j for j in range(len(names)) if not ok[:, j].all()]
    for size in range(2, min(len(relevant), 4) + 1):
        for combo in itertools.combinations(relevant, size):
            if not np.all(ok[:, list(combo)], axis=1).any():
                nms = tuple(names[j] for j in combo)
                both = "both" if size == 2 else f"all {size} of"
                return nms, (
                    f"no configuration reaching the target satisfies {both} "
                    + ", ".join(nms[:-1])
                    + f" and {nms[-1]} (each alone can be met"
                    + (")" if size == 2 else "; no smaller set of them excludes every one)")
                )
    nms = tuple(names[j] for j in relevant)
    return nms, (
        "no configuration reaching the target satisfies all of "
        + ", ".join(nms)
        + " together (no smaller set of them explains it)"
    )


def solve(
    arm: Manipulator,
    target: np.ndarray,
    force: np.ndarray,
    q0: np.ndarray,
    objective: str,
    constraints: Constraints,
    q_free: np.ndarray | None = None,
    samples: int = SAMPLES,
) -> Outcome:
    """The feasible global optimum for one reachable target, n = 3 (validated input).

    Parameters
    ----------
    arm : Manipulator
        Three segments.
    target : ndarray, shape (2,)
    force : ndarray, shape (2,)
        End-point force (arm force units; ignored without the physical constraints).
    q0 : ndarray, shape (3,)
    objective : {"sum-abs", "max-abs", "min-norm"}
    constraints : Constraints
    q_free : ndarray, shape (3,), optional
        The unconstrained optimum; returned as it is (bit for bit) when feasible.
    samples : int
        Samples of s per (piece, branch) (default :data:`SAMPLES`).

    Returns
    -------
    Outcome
        See :class:`feasible.Outcome`; the method and its guarantee in the module docstring.
    """
    lay = C.layout(arm, constraints)
    force = np.asarray(force, dtype=float)
    q0 = np.ascontiguousarray(q0, dtype=float)
    if q_free is not None:
        qf = np.asarray(q_free, dtype=float)
        if np.all(np.isfinite(qf)):
            gf, _ = C.constraint_values(arm, qf, force, constraints)
            if bool(C.feasible_mask(gf, lay)):
                return Outcome(
                    q=qf,
                    value=float(objective_value(objective, qf, q0)),
                    found=True,
                    blocking=(),
                    message="",
                    g=gf,
                )
    tb = _stages.tables(arm)
    links = np.ascontiguousarray(arm.link_lengths, dtype=float)
    limits = np.ascontiguousarray(tb.limits, dtype=float)
    pieces = np.empty((_n3.MAX_PIECES, 9))
    t = np.asarray(target, dtype=float)
    npieces = _n3._pieces(
        float(t[0]), float(t[1]), links, limits, float(arm.base_offset),
        float(arm.length_scale), LIMIT_MARGIN, pieces,
    )  # fmt: skip
    m = lay.size
    s_grid = _s_grid(samples)
    lo = np.ascontiguousarray(constraints.joint_lo, dtype=float)
    hi = np.ascontiguousarray(constraints.joint_hi, dtype=float)
    prm = C.params(constraints, arm)
    code = _n3.OBJECTIVE_CODES[objective]
    strict = np.ascontiguousarray(lay.strict)
    segment = np.ascontiguousarray(lay.segment)
    Gs = np.empty((_n3.MAX_PIECES, 2, samples, m))
    Vs = np.empty((_n3.MAX_PIECES, 2, samples))
    FEs = np.zeros((_n3.MAX_PIECES, 2, samples))
    cap = _CAND_START
    while True:
        cand = np.empty((cap, _CFIELDS))
        count = _scan(
            code, q0, pieces, npieces, s_grid, links, tb.table, tb.singular, limits, lo, hi,
            prm, float(force[0]), float(force[1]), strict, segment, cand, Gs, Vs, FEs,
        )  # fmt: skip
        if count <= cap:
            break
        cap = count
    cand = cand[:count]
    feas = cand[:, _CFEAS] > 0.0
    fe_s = FEs[:npieces] > 0.0
    v_s = Vs[:npieces]
    best = np.inf
    if feas.any():
        best = float(cand[feas, _CV].min())
    if fe_s.any():
        best = min(best, float(v_s[fe_s].min()))
    if not math.isfinite(best):
        g_all = np.concatenate([Gs[:npieces].reshape(-1, m)])
        if count:
            gc, _ = C.constraint_values(arm, cand[:, :3], force, constraints)
            g_all = np.concatenate([g_all, gc])
        blocking, message = _explain(g_all, lay, constraints)
        nan = np.full(3, np.nan)
        return Outcome(nan, math.nan, False, blocking, message, np.full(m, np.nan))
    # the candidates: refined feasible points and the feasible samples within the tie
    tol = _n3.TIE_REL * (1.0 + abs(best))
    rows = [cand[feas][:, [_CQ1, _CQ2, _CQ3, _CV]]]
    near = fe_s & (v_s <= best + tol)
    if near.any():
        P, B, J = np.nonzero(near)
        qs = np.empty((len(P), 4))
        for r, (p, b, j) in enumerate(zip(P, B, J, strict=True)):
            q1, q2, q3 = _n3._point(pieces[p], s_grid[j], 1.0 if b == 0 else -1.0, links)
            qs[r] = (q1, q2, q3, v_s[p, b, j])
        rows.append(qs)
    allc = np.ascontiguousarray(np.concatenate(rows))
    out_q = np.empty(3)
    _n3._choose(allc, allc.shape[0], best, out_q)
    g, _ = C.constraint_values(arm, out_q, force, constraints)
    return Outcome(
        q=out_q,
        value=float(objective_value(objective, out_q, q0)),
        found=True,
        blocking=(),
        message="",
        g=g,
    )
