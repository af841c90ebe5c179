"""The compiled n = 3 solver (dualtriangle._n3) against independent references.

- ``reference_n3``: the first wave's whole-batch numpy implementation of the same algorithm
  (kept in tests/ only): equal optimum to 1e-12 relative and equal q on thousands of random
  targets per objective, on the paper's arm, arms of unequal segments and arms whose limits
  are near pi (except within 1e-3 b of the outer reach, where docs/conventions.md says the
  optimum is defined only to about 1e-8 relative).
- A dense scan of q1 with the closed form eq. (7) (``kinematics.ik_given_q1``) on a few hundred
  targets: the optimum is never worse than any admissible sample.
- A batch equals the one-by-one answers bit for bit.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
import reference_n3

from dualtriangle import Manipulator, Segment, _n3
from dualtriangle import kinematics as kin
from dualtriangle import redundancy as rd

EXACT = ("sum-abs", "max-abs", "min-norm")
PAPER = Manipulator.symmetric()
UNEQUAL = Manipulator(
    segments=(
        Segment(a1=0.8, b1=1.2, a2=1.0, b2=0.9, k1=1.0, k2=2.0, L0=1.0),
        Segment(a1=0.6, b1=0.7, a2=0.5, b2=1.3, k1=1.0, k2=1.0, L0=0.9),
        Segment(a1=0.3, b1=1.1, a2=0.4, b2=0.6, k1=1.0, k2=1.0, L0=0.8),
    )
)
SHORT_FIRST = Manipulator(  # links (0.6, 2, 1): the annulus has an inner hole of radius 0.4
    segments=(
        Segment(a1=1.0, b1=1.0, a2=0.3, b2=0.3, k1=1.0, k2=1.0, L0=0.7),
        Segment(a1=0.5, b1=0.3, a2=0.6, b2=1.0, k1=1.0, k2=1.0, L0=0.7),
        Segment(a1=0.4, b1=1.0, a2=0.2, b2=1.0, k1=1.0, k2=1.0, L0=0.7),
    )
)
NEAR_PI = Manipulator.symmetric(a=0.02)  # joint limits 3.1016 rad
ARMS = {"paper": PAPER, "unequal": UNEQUAL, "short_first": SHORT_FIRST, "near_pi": NEAR_PI}

#: Targets within this of the outer reach are compared only to 1e-8 (docs/conventions.md).
NEAR_REACH = 1e-3


def targets(arm, count, seed):
    """p(q) for q uniform in the limits; points uniform in the annulus' bounding disc; and a
    few within NEAR_REACH of the outer reach (a tenth each)."""
    rng = np.random.default_rng(seed)
    lim = arm.joint_limits
    n_near = count // 10
    n_q = (count - n_near) // 2
    T1 = kin.endpoint(arm, rng.uniform(-1.0, 1.0, (n_q, 3)) * lim)
    rmax = float(arm.link_lengths.sum())
    rho = np.concatenate(
        [
            rmax * np.sqrt(rng.uniform(0.0, 1.0, count - n_near - n_q)),
            rmax - NEAR_REACH * arm.length_scale * rng.uniform(0.0, 1.0, n_near),
        ]
    )
    phi = rng.uniform(-np.pi, np.pi, len(rho))
    T2 = np.stack([arm.base_offset + rho * np.cos(phi), rho * np.sin(phi)], axis=1)
    return np.concatenate([T1, T2])


def q0_for(arm, seed):
    return np.random.default_rng(seed).uniform(-0.7, 0.7, 3) * arm.joint_limits


@pytest.mark.parametrize("arm_name", list(ARMS))
@pytest.mark.parametrize("name", EXACT)
def test_equal_to_the_numpy_reference(arm_name, name):
    arm = ARMS[arm_name]
    T = targets(arm, 3000, seed=11)
    q0 = q0_for(arm, seed=5)
    res = rd.ik(arm, T, q0, name)
    reach = res.status != "unreachable"
    Tr = T[reach]
    q_ref, f_ref, found_ref = reference_n3._solve_n3(arm, Tr, q0, name, rd.DEFAULT_GRID_POINTS)
    assert np.array_equal(res.success[reach], found_ref)
    assert found_ref.sum() > 1000
    r = np.hypot(Tr[:, 0] - arm.base_offset, Tr[:, 1])
    far = r < arm.link_lengths.sum() - NEAR_REACH * arm.length_scale
    f = res.objective_value[reach]
    q = res.q[reach]
    rel = np.abs(f - f_ref) / (1.0 + np.abs(f_ref))
    ok = found_ref
    assert np.all(rel[ok & far] <= 1e-12), np.max(rel[ok & far])
    assert np.all(rel[ok & ~far] <= 1e-8)
    assert np.max(np.abs(q - q_ref)[ok & far]) <= 1e-12


def dense_best(arm, T, q0, samples):
    """Best admissible value of every objective over a dense scan of q1, both branches (eq. 7)."""
    lim = arm.joint_limits
    q1 = np.linspace(-lim[0], lim[0], samples + 2)[1:-1]
    best = {name: np.full(len(T), np.inf) for name in EXACT}
    for i, t in enumerate(T):
        for branch in (1, -1):
            q, res = kin.ik_given_q1(arm, np.broadcast_to(t, (samples, 2)), q1, branch)
            ok = (res == 0.0) & np.all(np.abs(q) < lim, axis=1)
            dq = q[ok] - q0
            if len(dq) == 0:
                continue
            for name, f in (
                ("sum-abs", np.abs(dq).sum(1)),
                ("max-abs", np.abs(dq).max(1)),
                ("min-norm", (dq * dq).sum(1)),
            ):
                best[name][i] = min(best[name][i], float(f.min()))
    return best


@pytest.mark.parametrize("arm_name", ["paper", "unequal", "near_pi"])
def test_no_worse_than_a_dense_scan(arm_name):
    arm = ARMS[arm_name]
    T = targets(arm, 100, seed=23)
    q0 = q0_for(arm, seed=3)
    best = dense_best(arm, T, q0, 20_000)
    for name in EXACT:
        res = rd.ik(arm, T, q0, name)
        f = res.objective_value
        scanned = np.isfinite(best[name])
        # every target the scan reaches admissibly is solved, never worse than a sample ...
        assert np.all(res.success[scanned])
        assert np.all(f[scanned] <= best[name][scanned] + 1e-12 * (1.0 + best[name][scanned]))
        # ... and the scan's best sample is close to it (the scan resolves about 3e-4 rad)
        assert np.all(best[name][scanned] - f[scanned] <= 0.05)


@pytest.mark.parametrize("grid_points", [16, 64, 257])
@pytest.mark.parametrize("name", EXACT)
def test_batch_equals_one_by_one_bit_for_bit(name, grid_points):
    arm = UNEQUAL
    T = targets(arm, 120, seed=31)
    q0 = q0_for(arm, seed=8)
    batch = rd.ik(arm, T, q0, name, grid_points=grid_points)
    ones = [rd.ik(arm, t, q0, name, grid_points=grid_points) for t in T]
    assert np.array_equal(batch.q, np.array([r.q for r in ones]), equal_nan=True)
    assert np.array_equal(
        batch.objective_value, np.array([r.objective_value for r in ones]), equal_nan=True
    )
    assert list(batch.status) == [r.status for r in ones]
    assert list(batch.message) == [r.message for r in ones]
    assert np.array_equal(batch.branch, [r.branch for r in ones])
    assert np.array_equal(batch.endpoint, np.array([r.endpoint for r in ones]), equal_nan=True)
    # and a batch does not depend on how it is cut
    half = rd.ik(arm, T[1::2], q0, name, grid_points=grid_points)
    assert np.array_equal(half.q, batch.q[1::2], equal_nan=True)


def _pieces(arm, target):
    pieces = np.empty((_n3.MAX_PIECES, 9))
    count = _n3._pieces(
        target[0], target[1], arm.link_lengths, arm.joint_limits, arm.base_offset,
        arm.length_scale, rd.LIMIT_MARGIN, pieces,
    )  # fmt: skip
    return pieces[:count]


def _arc_end(arm, pc, s, branch):
    """q, cos q3 and t2 (from the Jacobian: t = J_row1 x J_row2) at s, as _arc_bound takes them."""
    q1, q2, q3 = _n3._point(pc, s, branch, arm.link_lengths)
    t2 = np.cross(*kin.jacobian(arm, (q1, q2, q3)))[1]
    return q1, q2, q3, np.cos(q3), t2


@pytest.mark.parametrize("arm_name", list(ARMS))
def test_arc_bound_exceeds_the_measured_arc_length(arm_name):
    # _arc_bound (the proven bound behind the pruning and the root certificates) against the
    # length of a dense polyline on the curve (a lower bound of the arc length that converges
    # to it), on random segments of every piece and branch, also touching the folds (s = 0)
    arm = ARMS[arm_name]
    links = arm.link_lengths
    lip_t2 = np.sqrt(2) * links[0] * links[2] + links[1] * links[2]
    rng = np.random.default_rng(4)
    checked = 0
    for target in targets(arm, 40, seed=2):
        for pc in _pieces(arm, target):
            for branch in (1.0, -1.0):
                for _ in range(3):
                    sa, sb = np.sort(rng.uniform(0.0, 1.0, 2) ** 2)
                    s = np.linspace(sa, sb, 2001)
                    q = np.array([_n3._point(pc, x, branch, links) for x in s])
                    q[:, 1] = np.unwrap(q[:, 1])
                    length = np.sum(np.linalg.norm(np.diff(q, axis=0), axis=1))
                    a = _arc_end(arm, pc, sa, branch)
                    b = _arc_end(arm, pc, sb, branch)
                    bound = _n3._arc_bound(*a, *b, links, lip_t2)
                    assert length <= bound, (target, sa, sb, length, bound)
                    checked += 1
    assert checked > 100


@pytest.mark.parametrize("name", EXACT)
def test_lipschitz_constants_bound_the_gradients(name):
    # _lipschitz_constants against central differences of the candidate functions F_k and of
    # their derivatives along the flow G_k, at random q in the box the solver's curve lives in
    arm = UNEQUAL
    links, lim = arm.link_lengths, arm.joint_limits
    q0 = q0_for(arm, seed=1)
    code = _n3.OBJECTIVE_CODES[name]
    nf = _n3._N_FUNCTIONS[code]
    LF = np.zeros(15)
    LG = np.zeros(15)
    _n3._lipschitz_constants(code, q0, lim, links, LF, LG)
    rng = np.random.default_rng(9)
    h = 1e-6
    box = np.array([lim[0], np.pi, lim[2]])

    def FG(q):
        F = np.zeros(15)
        dF = np.zeros(15)
        _n3._candidate_functions(
            code, q[0], q[1], q[2], q0, lim, links, rd.LIMIT_MARGIN, True, F, dF
        )
        return F[:nf], dF[:nf]

    worst_F = np.zeros(nf)
    worst_G = np.zeros(nf)
    for q in rng.uniform(-1.0, 1.0, (400, 3)) * box * 0.999:
        gF = np.zeros((nf, 3))
        gG = np.zeros((nf, 3))
        for i in range(3):
            e = np.zeros(3)
            e[i] = h
            (Fp, Gp), (Fm, Gm) = FG(q + e), FG(q - e)
            gF[:, i] = (Fp - Fm) / (2 * h)
            gG[:, i] = (Gp - Gm) / (2 * h)
        # |q_i| - L_i has a kink at q_i = 0 (its gradient is still of norm 1 on either side)
        worst_F = np.maximum(worst_F, np.linalg.norm(gF, axis=1))
        worst_G = np.maximum(worst_G, np.linalg.norm(gG, axis=1))
    fd = 1e-6  # the finite differences' own error
    assert np.all(worst_F <= LF[:nf] * (1 + 1e-6) + fd)
    assert np.all(worst_G <= LG[:nf] * (1 + 1e-6) + fd)
    # and they are not vacuous: within a factor 20 of the sampled maximum
    assert np.all(LF[:nf] <= 20 * worst_F + 1e-12)


@pytest.mark.parametrize("arm_name", list(ARMS))
def test_point_is_the_curve_point_of_its_branch(arm_name):
    # _point (one branch: the cell scan, the refinement and the candidates) against
    # _curve_point (both branches: the grid) bit for bit, so that a point reached both ways is
    # one candidate; and either reaches the target (eq. 6, kinematics.endpoint), on random s of
    # every piece and branch and at both ends s = 0 (the fold side) and s = 1
    arm = ARMS[arm_name]
    links = arm.link_lengths
    rng = np.random.default_rng(5)
    checked = 0
    for target in targets(arm, 60, seed=3):
        for pc in _pieces(arm, target):
            for s in np.concatenate([[0.0, 1.0], rng.uniform(0.0, 1.0, 6)]):
                m = _n3._sin2_grid(np.array([s]))[0]  # as _point computes it
                q1, q2p, q2m, q3p, _, _, _ = _n3._curve_point(pc, m, links)
                for branch, expected in ((1.0, (q1, q2p, q3p)), (-1.0, (q1, q2m, -q3p))):
                    q = _n3._point(pc, s, branch, links)
                    assert q == expected, (target, s, branch, q, expected)
                    error = np.linalg.norm(kin.endpoint(arm, np.array(q)) - target)
                    assert error <= 1e-12 * arm.length_scale, (target, s, branch, error)
                    checked += 1
    assert checked > 500


def test_compact_keeps_the_ties_in_order():
    # by hand: with best 1, the tie tolerance is TIE_REL (1 + 1) = 2e-12; rows 0 and 2 are
    # within it, rows 1 and 3 beyond; the kept rows move to the front in their order
    f = [1.0, 5.0, 1.0 + 1e-12, 1.0 + 3e-12]
    cand = np.array([[0.1 * i, 0.2 * i, 0.3 * i, fi] for i, fi in enumerate(f)])
    kept = _n3._compact(cand, 4, 1.0)
    assert kept == 2
    np.testing.assert_array_equal(cand[0], [0.0, 0.0, 0.0, 1.0])
    np.testing.assert_array_equal(cand[1], [0.2, 0.4, 0.6, 1.0 + 1e-12])


@pytest.mark.parametrize("name", EXACT)
def test_candidate_buffer_overflow_gives_the_same_optimum(name):
    # a candidate buffer too small for a target's candidates overflows and the target is
    # solved again with bigger ones (_n3._solve_overflowed): buffers of 0, 1 and 2 rows give
    # the answer of the default buffer bit for bit, and that answer is never worse than a
    # dense scan of q1 with the closed form (eq. 7)
    arm = UNEQUAL
    T = targets(arm, 40, seed=41)
    q0 = q0_for(arm, seed=12)
    code = _n3.OBJECTIVE_CODES[name]
    G = rd.DEFAULT_GRID_POINTS
    s_grid = np.linspace(0.0, 1.0, G)
    m_grid = _n3._sin2_grid(s_grid)
    links, lim = arm.link_lengths, arm.joint_limits
    scales = (float(arm.base_offset), float(arm.length_scale), rd.LIMIT_MARGIN)

    def solve(t, rows):
        pieces, grid, fs, rec, lips, cand = _n3._new_scratch(G)
        if rows is not None:
            cand = np.empty((rows, 4))
        q = np.empty(3)
        f = _n3._solve_target(
            t[0], t[1], code, q0, s_grid, m_grid, links, lim, *scales, pieces, grid, fs, rec,
            lips, cand, q,
        )  # fmt: skip
        return q, f

    def overflows(t):
        # the scan alone with a one-row buffer: a count above 1 says it overflowed
        pieces, grid, fs, rec, lips, _ = _n3._new_scratch(G)
        npieces = _n3._pieces(t[0], t[1], links, lim, *scales, pieces)
        vgrid = _n3._grid_values(code, pieces, npieces, m_grid, q0, lim, links, grid)
        count, _ = _n3._scan_cells(
            code, pieces, npieces, s_grid, q0, lim, links, rd.LIMIT_MARGIN, grid, vgrid, fs,
            rec, lips[0], lips[1], np.empty((1, 4)),
        )  # fmt: skip
        return count > 1

    assert sum(overflows(t) for t in T) >= len(T) // 2  # the path is exercised
    best = dense_best(arm, T, q0, 20_000)[name]
    for i, t in enumerate(T):
        q, f = solve(t, None)
        for rows in (0, 1, 2):
            q_small, f_small = solve(t, rows)
            assert np.array_equal(q_small, q, equal_nan=True)
            assert np.array_equal(f_small, f, equal_nan=True)
        if np.isfinite(best[i]):
            assert f <= best[i] + 1e-12 * (1.0 + best[i])
            assert np.hypot(*(kin.endpoint(arm, q) - t)) <= 1e-12 * arm.length_scale
            assert np.all(np.abs(q) < lim)


@pytest.mark.parametrize("name", EXACT)
def test_joint_functions_equal_the_candidate_functions(name):
    # the root refinement evaluates a candidate function of q alone (a kink dq_i = 0, a sum or
    # difference of increments, a limit boundary) without the trigonometry of the others: the
    # same bits as the full set, and by hand (dq_i, dq_i -+ dq_j, |q_i| - (L_i - margin))
    arm = UNEQUAL
    links, lim = arm.link_lengths, arm.joint_limits
    q0 = q0_for(arm, seed=4)
    code = _n3.OBJECTIVE_CODES[name]
    nf = _n3._N_FUNCTIONS[code]
    rng = np.random.default_rng(17)
    box = np.array([lim[0], np.pi, lim[2]])
    free = [k for k in range(nf) if not _n3._needs_tangent(code, k)]
    assert free == {"sum-abs": [0, 1, 2, 7, 8, 9], "max-abs": [0, 1, 2, *range(6, 15)]}.get(
        name, [1, 2, 3]
    )
    for q in rng.uniform(-1.0, 1.0, (200, 3)) * box:
        F = np.zeros(15)
        _n3._candidate_functions(code, *q, q0, lim, links, rd.LIMIT_MARGIN, False, F, F)
        dq = q - q0
        by_hand = {nf - 3 + i: abs(q[i]) - (lim[i] - rd.LIMIT_MARGIN) for i in range(3)}
        if name != "min-norm":
            by_hand.update({i: dq[i] for i in range(3)})
        if name == "max-abs":
            pairs = ((0, 1), (0, 2), (1, 2))
            by_hand.update({6 + h: dq[i] - dq[j] for h, (i, j) in enumerate(pairs)})
            by_hand.update({9 + h: dq[i] + dq[j] for h, (i, j) in enumerate(pairs)})
        for k in free:
            value = _n3._joint_function(code, k, *q, q0, lim, rd.LIMIT_MARGIN)
            assert value == F[k]
            assert value == by_hand[k]


@pytest.mark.parametrize("arm_name", ["paper", "unequal", "near_pi"])
def test_curve_sines_from_the_complex_product(arm_name):
    # the scan's sines and cosines of q2, q3 and q2 + q3 come from eq. (7)'s complex product
    # (exp(i q2) = P / |P|) instead of sin / cos calls: _point_trig's q equals _point's bit for
    # bit, and its sines and cosines are those of libm at that q to a few ulps (of 1); the
    # grid's (_curve_point_trig) likewise
    arm = ARMS[arm_name]
    links = arm.link_lengths
    rng = np.random.default_rng(8)
    tol = 8.0 * np.spacing(1.0)
    checked = 0
    for target in targets(arm, 60, seed=4):
        for pc in _pieces(arm, target):
            for s in np.concatenate([[0.0, 1.0], rng.uniform(0.0, 1.0, 6)]):
                m = _n3._sin2_grid(np.array([s]))[0]
                grid_point = _n3._curve_point_trig(pc, m, links)
                q1, q2p, q2m, q3p, _, _, _, S3, c2p, s2p, c2m, s2m = grid_point
                assert grid_point[:7] == _n3._curve_point(pc, m, links)
                assert abs(S3 - np.sin(q3p)) <= tol
                for c2, s2, q2 in ((c2p, s2p, q2p), (c2m, s2m, q2m)):
                    assert abs(c2 - np.cos(q2)) <= tol and abs(s2 - np.sin(q2)) <= tol
                for branch in (1.0, -1.0):
                    q1, q2, q3, s2, c2, s3, c3, s23, c23 = _n3._point_trig(pc, s, branch, links)
                    assert (q1, q2, q3) == _n3._point(pc, s, branch, links)
                    by_libm = (
                        np.sin(q2), np.cos(q2), np.sin(q3), np.cos(q3), np.sin(q2 + q3),
                        np.cos(q2 + q3),
                    )  # fmt: skip
                    got = (s2, c2, s3, c3, s23, c23)
                    assert np.all(np.abs(np.subtract(got, by_libm)) <= tol), (target, s, branch)
                    checked += 1
    assert checked > 300


def _atan2_many(y, x):
    """_n3._atan2 over arrays (one compiled loop, so that a million arguments take ms)."""
    out = np.empty(len(x))
    _atan2_loop(np.ascontiguousarray(y, dtype=float), np.ascontiguousarray(x, dtype=float), out)
    return out


@numba.njit
def _atan2_loop(y, x, out):
    for i in range(x.shape[0]):
        out[i] = _n3._atan2(y[i], x[i])


@numba.njit
def _libm_atan2_loop(y, x, out):
    for i in range(x.shape[0]):
        out[i] = math.atan2(y[i], x[i])


def _libm_atan2(y, x):
    """libm's atan2 (``math.atan2``, which the refinement calls) over arrays (numpy's
    ``arctan2`` may be a vectorised one of its own)."""
    out = np.empty(len(x))
    _libm_atan2_loop(
        np.ascontiguousarray(y, dtype=float), np.ascontiguousarray(x, dtype=float), out
    )
    return out


def test_atan2_within_an_ulp_of_libm():
    # the grid's inlined atan2 (no call, no branch, so that its loop runs on vectors) against
    # libm's: at most 1 ulp apart on random arguments of every kind, and the
    # same signed zeros, multiples of pi / 4, infinities and NaN at the special arguments
    rng = np.random.default_rng(21)
    n = 1_000_000
    th = rng.uniform(-np.pi, np.pi, n)
    families = {
        "normal": (rng.normal(size=n), rng.normal(size=n)),
        "exponents": (
            rng.normal(size=n) * 10.0 ** rng.uniform(-300, 300, n),
            rng.normal(size=n) * 10.0 ** rng.uniform(-300, 300, n),
        ),
        "circle": (np.sin(th), np.cos(th)),
        "near the axes": (rng.normal(size=n) * 1e-9, rng.normal(size=n)),
        "near the diagonals": (
            (1.0 + 1e-9 * rng.normal(size=n)) * rng.choice([-1.0, 1.0], n),
            rng.choice([-1.0, 1.0], n),
        ),
        # the reduction's thresholds 7/16, 11/16, 19/16, 39/16 of the ratio
        "thresholds": (
            rng.choice([0.4375, 0.6875, 1.1875, 2.4375], n) * (1.0 + 1e-15 * rng.normal(size=n)),
            np.ones(n),
        ),
    }
    for name, (y, x) in families.items():
        got = _atan2_many(y, x)
        ref = _libm_atan2(y, x)
        ulp = np.spacing(np.maximum(np.abs(got), np.abs(ref)))
        assert np.all(np.abs(got - ref) <= ulp), name
        assert np.mean(got == ref) > 0.5, name
    special = np.array([0.0, -0.0, 1.0, -1.0, 1e-310, -1e-310, np.inf, -np.inf, np.nan])
    y, x = (a.ravel() for a in np.meshgrid(special, special))
    got = _atan2_many(y, x)
    ref = _libm_atan2(y, x)
    same = (got == ref) & (np.signbit(got) == np.signbit(ref))
    assert np.all(same | (np.isnan(got) & np.isnan(ref)))


@pytest.mark.parametrize("arm_name", list(ARMS))
@pytest.mark.parametrize("name", EXACT)
def test_grid_is_the_curve_to_the_rounding_level(arm_name, name):
    # the grid (vectorised passes, _sincos and _atan2) against the curve point of libm's sin,
    # cos and atan2 (_curve_point_trig) at every grid point of every piece: q1 bit for bit,
    # cos q3, |sin q3|, q2, q3 and the tangent to 1e-12 (rounding: up to 2e-14 measured where
    # q3 is near pi), the end-point as close to the target; the grid's own cos / sin of q2 and
    # |sin q3| those of its q to a few ulps, f and D from its q; and V the best admissible
    # grid value recomputed here
    arm = ARMS[arm_name]
    links, lim = arm.link_lengths, arm.joint_limits
    code = _n3.OBJECTIVE_CODES[name]
    q0 = q0_for(arm, 2)
    G = rd.DEFAULT_GRID_POINTS
    m_grid = _n3._sin2_grid(np.linspace(0.0, 1.0, G))
    scales = (float(arm.base_offset), float(arm.length_scale), rd.LIMIT_MARGIN)
    tol = 8.0 * np.spacing(1.0)
    scale = links.sum() ** 2
    checked = 0
    for t in targets(arm, 40, seed=6):
        pieces, grid, *_ = _n3._new_scratch(G)
        npieces = _n3._pieces(t[0], t[1], links, lim, *scales, pieces)
        vgrid = _n3._grid_values(code, pieces, npieces, m_grid, q0, lim, links, grid)
        best = np.inf
        for p in range(npieces):
            g = grid[p]
            for j in range(G):
                q1, q2p, q2m, q3p, C3, t2p, t2m, S3, *_ = _n3._curve_point_trig(
                    pieces[p], m_grid[j], links
                )
                assert g[_n3._G_Q1, j] == q1
                for row, ref in (
                    (_n3._G_C3, C3), (_n3._G_S3, S3), (_n3._G_Q2P, q2p), (_n3._G_Q2M, q2m),
                    (_n3._G_Q3P, q3p),
                ):  # fmt: skip
                    assert abs(g[row, j] - ref) <= 1e-12, (t, p, j, row)
                assert abs(g[_n3._G_T2P, j] - t2p) <= 1e-12 * scale
                assert abs(g[_n3._G_T2M, j] - t2m) <= 1e-12 * scale
                assert abs(g[_n3._G_S3, j] - np.sin(g[_n3._G_Q3P, j])) <= tol
                for row_q2, row_c2, row_s2, row_f, row_D, branch, q2_libm in (
                    (_n3._G_Q2P, _n3._G_C2P, _n3._G_S2P, _n3._G_FP, _n3._G_DP, 1.0, q2p),
                    (_n3._G_Q2M, _n3._G_C2M, _n3._G_S2M, _n3._G_FM, _n3._G_DM, -1.0, q2m),
                ):
                    q = np.array([q1, g[row_q2, j], branch * g[_n3._G_Q3P, j]])
                    q_libm = np.array([q1, q2_libm, branch * q3p])
                    assert (
                        np.hypot(*(kin.endpoint(arm, q) - t))
                        <= np.hypot(*(kin.endpoint(arm, q_libm) - t)) + 1e-12 * arm.length_scale
                    )
                    assert abs(g[row_c2, j] - np.cos(q[1])) <= tol
                    assert abs(g[row_s2, j] - np.sin(q[1])) <= tol
                    f = rd.objective_value(name, q, q0)
                    assert abs(g[row_f, j] - f) <= 4 * np.spacing(f), (t, p, j)
                    D = np.sqrt(f) if name == "min-norm" else f
                    assert abs(g[row_D, j] - D) <= 4 * np.spacing(D), (t, p, j)
                    if np.all(np.abs(q) < lim):
                        best = min(best, g[row_f, j])
                checked += 1
        assert vgrid == best
    assert checked > 300


@numba.njit
def _sincos_loops(x, s, c, s_libm, c_libm):
    for i in range(x.shape[0]):
        s[i], c[i] = _n3._sincos(x[i])
        s_libm[i] = math.sin(x[i])
        c_libm[i] = math.cos(x[i])


def test_sincos_within_an_ulp_of_libm():
    # the grid's inlined sine and cosine (no call, no branch) against libm's: within 1 ulp,
    # and within 6e-26 (far below the ulp of the values they are combined with, of the order
    # of 1) where they are near 0, on [-2 pi, 2 pi] (the grid's |e / 2| <= pi)
    rng = np.random.default_rng(22)
    n = 1_000_000
    k = rng.integers(-4, 5, n)
    families = {
        "[-2 pi, 2 pi]": rng.uniform(-2.0 * np.pi, 2.0 * np.pi, n),
        "near k pi/2": k * (np.pi / 2) * (1.0 + 1e-12 * rng.normal(size=n))
        + 1e-9 * rng.normal(size=n),
        "near odd pi/4": (k + 0.5) * (np.pi / 2) + 1e-14 * rng.normal(size=n),
        "tiny": 1e-8 * rng.normal(size=n),
    }
    for name, x in families.items():
        s, c, s_libm, c_libm = (np.empty(n) for _ in range(4))
        _sincos_loops(x, s, c, s_libm, c_libm)
        for got, ref in ((s, s_libm), (c, c_libm)):
            err = np.abs(got - ref)
            assert np.all((err <= np.spacing(np.abs(ref))) | (err <= 6e-26)), name
            assert np.mean(got == ref) > 0.5, name
    s, c, s_libm, c_libm = (np.empty(3) for _ in range(4))
    _sincos_loops(np.array([0.0, -0.0, np.nan]), s, c, s_libm, c_libm)
    assert s[0] == 0.0 and c[0] == 1.0 and s[1] == 0.0 and c[1] == 1.0
    assert np.isnan(s[2]) and np.isnan(c[2])


# --- min-norm's per-joint bounds (_variations, _min_norm_partials, _min_norm_second_look) ---


@numba.njit
def _min_norm_samples(pc, s, branch, q0, limits, links, limit_margin, h, q, FG, gF, gG):
    """At every s: q (_point), F = dq . t and G = dF/dlambda (_candidate_functions), and the
    gradients of F and G in q by central differences of _candidate_functions with step h."""
    F = np.zeros(15)
    dF = np.zeros(15)
    for j in range(s.shape[0]):
        q1, q2, q3 = _n3._point(pc, s[j], branch, links)
        q[j, 0] = q1
        q[j, 1] = q2
        q[j, 2] = q3
        _n3._candidate_functions(
            _n3.MIN_NORM, q1, q2, q3, q0, limits, links, limit_margin, True, F, dF
        )
        FG[j, 0] = F[0]
        FG[j, 1] = dF[0]
        for i in range(3):
            side = np.zeros(2)
            sideG = np.zeros(2)
            for k in range(2):
                e = h if k == 0 else -h
                _n3._candidate_functions(
                    _n3.MIN_NORM, q1 + (e if i == 0 else 0.0), q2 + (e if i == 1 else 0.0),
                    q3 + (e if i == 2 else 0.0), q0, limits, links, limit_margin, True, F, dF,
                )  # fmt: skip
                side[k] = F[0]
                sideG[k] = dF[0]
            gF[j, i] = (side[0] - side[1]) / (2.0 * h)
            gG[j, i] = (sideG[0] - sideG[1]) / (2.0 * h)


def _min_norm_record(arm, rec, i, pc, s, branch, q0):
    """Record i of the cell stack at s, as the scan makes it at a halving (_point_trig)."""
    q1, q2, q3, s2, c2, s3, c3, s23, c23 = _n3._point_trig(pc, s, branch, arm.link_lengths)
    _n3._record(
        _n3.MIN_NORM, rec, i, s, q1, q2, q3, (s2, c2, s3, c3, s23, c23), q0, arm.joint_limits,
        arm.link_lengths, rd.LIMIT_MARGIN,
    )  # fmt: skip


def _min_norm_segments(arm, seed, n_targets):
    """Segments [sa, sb] of every piece and branch of random targets, about half of them
    around a root of F = dq . t (where the bounds are needed): widths of a grid cell (1/15)
    down to 1/240, and some wider."""
    rng = np.random.default_rng(seed)
    q0 = q0_for(arm, seed)
    for target in targets(arm, n_targets, seed=seed):
        for pc in _pieces(arm, target):
            for branch in (1.0, -1.0):
                s = np.linspace(0.0, 1.0, 241)
                q = np.zeros((len(s), 3))
                FG = np.zeros((len(s), 2))
                g = np.zeros((len(s), 3))
                _min_norm_samples(
                    pc, s, branch, q0, arm.joint_limits, arm.link_lengths, rd.LIMIT_MARGIN,
                    1e-6, q, FG, g, g.copy(),
                )  # fmt: skip
                roots = s[:-1][np.sign(FG[1:, 0]) != np.sign(FG[:-1, 0])]
                for _ in range(4):
                    width = rng.choice([1 / 15, 1 / 30, 1 / 60, 1 / 120, 1 / 240, 0.3])
                    if len(roots) and rng.uniform() < 0.5:
                        centre = rng.choice(roots) + rng.uniform(-0.5, 0.5) * width
                    else:
                        centre = rng.uniform(0.0, 1.0)
                    sa = min(max(centre - 0.5 * width, 0.0), 1.0 - width)
                    yield q0, pc, branch, sa, sa + width


def _min_norm_cells(arm, seed, n_targets):
    """The segments of _min_norm_segments as the scan sees them: (q0, pc, branch, sa, sb, rec,
    LF, LG, arc, lip_t2, ends) with the two end records (the left one on top, as the scan),
    the Lipschitz constants, the arc bound and the ends' (q1, q2, q3, cos q3, t2); segments
    where q2's atan2 cut may lie inside are left out (the scan does not classify those)."""
    links, lim = arm.link_lengths, arm.joint_limits
    LF = np.zeros(15)
    LG = np.zeros(15)
    for q0, pc, branch, sa, sb in _min_norm_segments(arm, seed, n_targets):
        _n3._lipschitz_constants(_n3.MIN_NORM, q0, lim, links, LF, LG)
        lip_t2 = LG[_n3._N_FUNCTIONS[_n3.MIN_NORM] - 2]
        rec = np.zeros((2, _n3._REC))
        _min_norm_record(arm, rec, 1, pc, sa, branch, q0)
        _min_norm_record(arm, rec, 0, pc, sb, branch, q0)
        ends = [rec[r, [_n3._R_Q1, _n3._R_Q2, _n3._R_Q3, _n3._R_C3, _n3._R_T2]] for r in (1, 0)]
        arc = _n3._arc_bound(*ends[0], *ends[1], links, lip_t2)
        if abs(rec[1, _n3._R_Q2]) + arc >= np.pi or abs(rec[0, _n3._R_Q2]) + arc >= np.pi:
            continue
        yield q0, pc, branch, sa, sb, rec, LF, LG, arc, lip_t2, ends


@pytest.mark.parametrize("arm_name", list(ARMS))
def test_min_norm_partials_and_variations_bound_dense_samples(arm_name):
    # _min_norm_partials (bounds on |dF/dq_i|, |dG/dq_i| of F = dq . t on a segment) against
    # central differences of _candidate_functions at 101 points of every segment, and
    # _variations (bounds on the total variation of q_i) against a dense polyline's, on
    # segments of every piece and branch (those the scan would not classify: q2's atan2 cut
    # possibly inside, skipped); at least 10^4 points per arm, 4 arms
    arm = ARMS[arm_name]
    links, lim = arm.link_lengths, arm.joint_limits
    h = 1e-6
    fd = 1e-7  # the central differences' own error (rounding 1e-16 / h and O(h^2) terms)
    points = 0
    tight = []
    for q0, pc, branch, sa, sb, rec, LF, LG, arc, lip_t2, ends in _min_norm_cells(arm, 31, 36):
        bounds = np.array(_n3._min_norm_partials(rec, 1, 0, q0, LF, LG, arc, links))
        V = np.array(_n3._variations(*ends[0], *ends[1], links, lip_t2))
        s = np.linspace(sa, sb, 101)
        q = np.zeros((len(s), 3))
        FG = np.zeros((len(s), 2))
        gF = np.zeros((len(s), 3))
        gG = np.zeros((len(s), 3))
        _min_norm_samples(pc, s, branch, q0, lim, links, rd.LIMIT_MARGIN, h, q, FG, gF, gG)
        worst = np.concatenate([np.abs(gF).max(axis=0), np.abs(gG).max(axis=0)])
        assert np.all(worst <= bounds * (1 + 1e-9) + fd), (arm_name, sa, sb, worst, bounds)
        tv = np.abs(np.diff(q, axis=0)).sum(axis=0)
        assert np.all(tv <= V), (arm_name, sa, sb, tv, V)
        tight.append(np.max(worst[3:]) / np.max(bounds[3:]))
        points += len(s)
    assert points >= 10_000
    # not vacuous: on the typical segment the bound is within a factor 10 of the sampled maximum
    assert np.median(tight) > 0.1


@pytest.mark.parametrize("arm_name", list(ARMS))
def test_min_norm_second_look_holds_on_dense_samples(arm_name):
    # what _min_norm_second_look decides, against F and G at 401 points of each segment:
    # NO_ROOT never where F changes sign, MONOTONE never where G does (F is then monotone)
    arm = ARMS[arm_name]
    links, lim = arm.link_lengths, arm.joint_limits
    decided = {_n3._NO_ROOT: 0, _n3._MONOTONE: 0, _n3._UNDECIDED: 0}
    for q0, pc, branch, sa, sb, rec, LF, LG, arc, lip_t2, _ in _min_norm_cells(arm, 32, 36):
        state = _n3._min_norm_second_look(rec, 1, 0, q0, LF, LG, arc, links, lip_t2)
        decided[state] += 1
        s = np.linspace(sa, sb, 401)
        q = np.zeros((len(s), 3))
        FG = np.zeros((len(s), 2))
        g = np.zeros((len(s), 3))
        _min_norm_samples(pc, s, branch, q0, lim, links, rd.LIMIT_MARGIN, 1e-6, q, FG, g, g)
        if state == _n3._NO_ROOT:
            assert np.all(FG[:, 0] * FG[0, 0] > 0), (arm_name, sa, sb)
        elif state == _n3._MONOTONE:
            assert np.all(FG[:, 1] * FG[0, 1] > 0), (arm_name, sa, sb)
            assert np.all(np.diff(FG[:, 0]) * np.diff(FG[[0, -1], 0]) >= 0), (arm_name, sa, sb)
    # the tests decide most segments of a grid cell or less, both ways
    assert decided[_n3._NO_ROOT] > 50 and decided[_n3._MONOTONE] > 50, decided
