"""segment.equilibria's certified root isolation (issue 7) against mpmath, very dense sign-change
scans (which share no bracketing with the solver) and finite differences of the stiffness."""

import math

import mpmath as mp
import numpy as np
import pytest
from helpers import DENSE, dense_roots

from dualtriangle import DualTriangleError, Segment
from dualtriangle import segment as sg

# issue 7: K has two zeros inside one scan cell; only the last two roots were returned
ISSUE = Segment(
    a1=0.4316815968080361,
    b1=1,
    a2=0.5438898529048759,
    b2=0.8986645422608917,
    k1=0.6895388702469639,
    k2=0.6880427665069453,
    L0=1,
)
ISSUE_REST = (2.5121285878328017, 0.35341456778830227)
ISSUE_MEXT = 0.7302917092824497


def mp_f(seg, rest, m_ext):
    """f(q) = M(q) + M_ext = -dE/dq + M_ext from the corner coordinates, 50 digits."""
    a1, b1, a2, b2, k1, k2 = (mp.mpf(v) for v in (seg.a1, seg.b1, seg.a2, seg.b2, seg.k1, seg.k2))
    r1, r2, m = mp.mpf(rest[0]), mp.mpf(rest[1]), mp.mpf(m_ext)

    def energy(x):
        c, s = mp.cos(x), mp.sin(x)
        L1 = mp.hypot(b1 + b2 * c - a2 * s, -a1 + b2 * s + a2 * c)
        L2 = mp.hypot(b1 + b2 * c + a2 * s, a1 + b2 * s - a2 * c)
        return (k1 * (L1 - r1) ** 2 + k2 * (L2 - r2) ** 2) / 2

    return lambda x: -mp.diff(energy, x) + m


def test_issue_example_all_four_roots_against_mpmath():
    res = sg.equilibria(ISSUE, ISSUE_REST, ISSUE_MEXT)
    with mp.workdps(50):
        f = mp_f(ISSUE, ISSUE_REST, ISSUE_MEXT)
        # the issue's values (6 digits) as starting points; roots 5e-4 apart, so each
        # secant iteration stays with its own root
        ref = [mp.findroot(f, mp.mpf(x)) for x in (0.268210, 0.268735, 0.269259, 2.151418)]
        # stiffness K = -df/dq
        K_ref = [-mp.diff(f, x) for x in ref]
    assert len(res.equilibria) == 4
    # the roots near 0.2687 have K ~ 6e-8: rounding of f (a few 1e-16) moves them by up to
    # ~1e-8 rad, so each is checked as a root of the exact f (backward error), and its
    # distance to the exact root against that conditioning
    scale = (ISSUE.k1 + ISSUE.k2) * ISSUE.c1 * ISSUE.c2 + ISSUE_MEXT
    for e, x, K in zip(res.equilibria, ref, K_ref, strict=True):
        with mp.workdps(50):
            assert abs(f(mp.mpf(e.q))) < 2e-15 * scale
        assert abs(e.q - float(x)) < 2e-15 * scale / abs(float(K)) + 1e-15
        assert e.stiffness == pytest.approx(float(K), rel=1e-3)
        assert e.stable == (K > 0)
    assert res.stable.tolist() == [True, False, True, False]
    # and there are no others: a very dense scan sees the same four sign changes
    np.testing.assert_allclose(
        res.q, dense_roots(ISSUE, ISSUE_REST, ISSUE_MEXT), atol=2 * ISSUE.joint_limit / DENSE
    )


def cusp_case(rng):
    """A random segment whose K has two zeros inside one cell of the documented scan grid (4001
    points over |q| <= q_lim (1 - 1e-12)) around a point where f vanishes: f then has three
    roots within about 1.7 cells (the case that a scan of K's signs misses).

    K is affine in the rest lengths, ``K = P(q) + r1 R1(q) + r2 R2(q)``, so K(q_c) = 0 and
    K'(q_c) = 0 (a double zero of K) is a 2x2 linear system for (r1, r2) at a chosen q_c
    (derivatives by central differences). A common shift t of both rest lengths then makes
    ``K(q_c) = -+ K'' (sep/2)^2 / 2`` with sep 0.8 cells, and ``M_ext = -M(q_c)``. The
    construction is checked with a local dense scan, independent of the solver, and kept only
    if the middle humps of f are at least 1e-11 k b^2 high (clearly above rounding, ~1e-16).
    """
    h = 1e-5
    while True:
        p = rng.uniform(0.3, 1.5, 5)
        seg = Segment(p[0], 1.0, p[1], p[2], p[3], p[4], L0=1.0)
        qlim = seg.joint_limit
        grid = np.linspace(-qlim * (1 - 1e-12), qlim * (1 - 1e-12), 4001)
        sep = 0.8 * (grid[1] - grid[0])
        i = int(rng.integers(400, 3600))
        qc = float(0.5 * (grid[i] + grid[i + 1]))  # the middle of a cell
        x = np.array([qc - h, qc, qc + h])
        P = sg.stiffness(seg, x, (0.0, 0.0))
        R1 = sg.stiffness(seg, x, (1.0, 0.0)) - P
        R2 = sg.stiffness(seg, x, (0.0, 1.0)) - P

        def d1(v):
            return (v[2] - v[0]) / (2 * h)

        A = np.array([[R1[1], R2[1]], [d1(R1), d1(R2)]])
        r = np.linalg.solve(A, -np.array([P[1], d1(P)]))
        if np.any(r <= 0.2) or np.any(r > 3):
            continue
        K3 = sg.stiffness(seg, x, r)
        Kpp = (K3[2] - 2 * K3[1] + K3[0]) / (h * h)
        t = -np.sign(Kpp) * abs(Kpp) * (sep / 2) ** 2 / 2 / (R1[1] + R2[1])
        r = r + t
        m_ext = -float(sg.torque(seg, qc, r))
        # quick rejection of humps that are too low (f near its extrema at q_c -+ sep/2)
        if min(abs(float(sg.torque(seg, qc + s * sep / 2, r)) + m_ext) for s in (-1, 1)) < 5e-12:
            continue
        # independent check of the construction on a local dense grid
        loc = np.linspace(qc - 3e-3, qc + 3e-3, 60_001)
        K = sg.stiffness(seg, loc, r)
        f = sg.torque(seg, loc, r) + m_ext
        kz = loc[np.flatnonzero(np.sign(K[:-1]) * np.sign(K[1:]) < 0)]
        fz = np.flatnonzero(np.sign(f[:-1]) * np.sign(f[1:]) < 0)
        # f at its two extrema between the roots (the zeros of K)
        hump = min(abs(float(sg.torque(seg, x, r)) + m_ext) for x in kz) if len(kz) else 0.0
        one_cell = len(kz) == 2 and grid[i] < kz[0] < kz[1] < grid[i + 1]
        if one_cell and len(fz) == 3 and hump > 1e-11:
            return seg, tuple(r), m_ext, qc


# seeds whose construction is found within about a second (the rejection loop is random)
@pytest.mark.parametrize("seed", [6, 8, 9, 10, 11, 15])
def test_two_stiffness_zeros_in_one_cell_against_dense_scan(seed):
    rng = np.random.default_rng(seed)
    seg, rest, m_ext, qc = cusp_case(rng)
    res = sg.equilibria(seg, rest, m_ext)
    ref = dense_roots(seg, rest, m_ext)
    assert len(res.q) == len(ref)
    np.testing.assert_allclose(res.q, ref, atol=2 * seg.joint_limit / DENSE)
    # the three roots near q_c alternate stable / unstable / stable (or the reverse)
    near = [e for e in res.equilibria if abs(e.q - qc) < 3e-3]
    assert len(near) == 3
    assert [e.stable for e in near] in ([True, False, True], [False, True, False])
    for e in res.equilibria:
        assert abs(float(sg.torque(seg, e.q, rest)) + m_ext) < 1e-13


@pytest.mark.parametrize("seed", range(20))
def test_random_segments_against_dense_scan(seed):
    rng = np.random.default_rng(100 + seed)
    p = rng.uniform(0.3, 1.5, 6)
    seg = Segment(p[0], p[1], p[2], p[3], p[4], p[5], L0=1.0)
    rest = tuple(rng.uniform(0.2, 2.5, 2))
    m_ext = float(rng.normal(scale=0.3))
    res = sg.equilibria(seg, rest, m_ext)
    ref = dense_roots(seg, rest, m_ext)
    assert len(res.q) == len(ref)
    np.testing.assert_allclose(res.q, ref, atol=2 * seg.joint_limit / DENSE)
    h = 1e-6
    for e in res.equilibria:
        slope = float(sg.torque(seg, e.q + h, rest) - sg.torque(seg, e.q - h, rest)) / (2 * h)
        assert e.stable == (slope < 0)


@pytest.mark.parametrize(
    "seg",
    [
        ISSUE,
        Segment.symmetric(a=0.5, L0=1.0),
        Segment(a1=1.1, b1=1, a2=1.1000000000000003, b2=1, k1=1, k2=1, L0=2.5),
        Segment(a1=1.1, b1=1, a2=1.1 * (1 + 1e-6), b2=1, k1=1, k2=1.3, L0=2.5),
        Segment(a1=0.3, b1=1.0, a2=1.2, b2=0.6, k1=0.4, k2=2.0, L0=1.0),
    ],
)
def test_stiffness_slope_bound_dominates_finite_differences(seg):
    # the certificate: on every cell, |dK/dq| <= the bound from the spring lengths at its ends
    rest = (2.5, 0.35)
    qlim = seg.joint_limit
    # cells everywhere and ever closer to both folds (d from 0.5 down to 1e-9 rad)
    starts = np.concatenate(
        [np.linspace(-0.99, 0.99, 60) * qlim, qlim - np.geomspace(0.5, 1e-9, 40)]
    )
    starts = np.concatenate([starts, -starts])
    for x0 in starts:
        d = qlim - abs(x0)
        w = min(1e-3, 0.5 * d)  # a cell that stays inside
        x1 = x0 + w if x0 < 0 else x0 - w
        a, b = min(x0, x1), max(x0, x1)
        L = sg.spring_lengths(seg, np.array([a, b]))
        bound = float(sg._stiffness_slope_bound(seg, rest, L[:, 0].min(), L[:, 1].min()))
        t = np.linspace(a, b, 41)
        step = (b - a) / 40
        K = sg.stiffness(seg, t, rest)
        slope = np.max(np.abs(np.diff(K))) / step  # mean value theorem: some |K'| equals it
        assert slope <= bound * (1 + 1e-6), (float(x0), slope, bound)


def test_threshold_and_symmetric_cases_keep_their_answers():
    # the eq. (2) threshold: one equilibrium at q = 0 (triple root), not stable (K = 0)
    res = sg.equilibria(Segment.symmetric(a=0.5, L0=1.5), (1.5, 1.5))
    assert res.q.tolist() == [0.0]
    assert not res.equilibria[0].stable
    # a/b = 0.5, L0 = 1, Delta = 0: outer equilibria from eq. (3) by hand, cos(q/2) = 1/1.5
    res = sg.equilibria(Segment.symmetric(a=0.5, L0=1.0), (1.0, 1.0))
    q = 2 * math.acos(1 / 1.5)
    np.testing.assert_allclose(res.q, [-q, 0.0, q], atol=1e-12)


@pytest.mark.parametrize(
    "rest,m_ext,name",
    [
        ((1e300, 0.7), 0.0, "rest_lengths"),
        ((0.7, 1e-7), 0.0, "rest_lengths"),
        ((0.7, 0.7), 1e300, "m_ext"),
        ((0.7, 0.7), -1e-7, "m_ext"),
    ],
)
def test_equilibria_inputs_out_of_range_raise(rest, m_ext, name):
    with pytest.raises(DualTriangleError) as exc:
        sg.equilibria(Segment.symmetric(), rest, m_ext)
    assert exc.value.code == "invalid_parameters"
    assert name in str(exc.value) and "accepted range" in str(exc.value)


def test_equilibria_range_is_relative_to_the_segment_scales():
    # b = 1e3, k = 1e-3: k b^2 = 1e3, so M_ext = 1e8 is 1e5 k b^2 (accepted), 1e10 is not
    seg = Segment.symmetric(a=1.1e3, b=1e3, k=1e-3, L0=0.7e3)
    big = sg.equilibria(seg, (0.7e3, 0.7e3), 1e8)
    ref = sg.equilibria(Segment.symmetric(), (0.7, 0.7), 1e5)
    np.testing.assert_allclose(big.q, ref.q, atol=1e-12)
    with pytest.raises(DualTriangleError, match="m_ext"):
        sg.equilibria(seg, (0.7e3, 0.7e3), 1e10)
    with pytest.raises(DualTriangleError, match="rest_lengths"):
        sg.equilibria(seg, (0.7e3, 1e-4), 0.0)


@pytest.mark.parametrize("rest", [(1e6, 1e6), (1e-6, 1e-6), (1e6, 1e-6)])
@pytest.mark.parametrize("m_ext", [0.0, 1e6, -1e6, 1e-6])
def test_equilibria_at_the_ends_of_the_range(rest, m_ext):
    # no RuntimeWarning (the suite turns them into errors), every root is a root
    seg = Segment.symmetric()
    res = sg.equilibria(seg, rest, m_ext)
    scale = (seg.k1 + seg.k2) * (seg.c1 * seg.c2 + max(rest) * max(seg.c1, seg.c2)) + abs(m_ext)
    for e in res.equilibria:
        assert abs(float(sg.torque(seg, e.q, rest)) + m_ext) < 1e-13 * scale
    assert len(res.q) == len(dense_roots(seg, rest, m_ext))


def test_root_near_the_fold_of_almost_equal_triangles():
    # c1, c2 1e-6 apart: near the fold the stiffness term -k L^0 c1 c2 (c1 - c2)^2 cos(d) / L^3
    # dominates and f has a root 2.3e-7 rad from the limit (L there is ~ |c1 - c2|); the
    # exact f (mpmath, corner coordinates) changes sign across each reported root
    seg = Segment(a1=1.1, b1=1, a2=1.1 * (1 + 1e-6), b2=1, k1=1, k2=1.3, L0=2.5)
    rest, m_ext = (0.7, 0.9), -1.0
    res = sg.equilibria(seg, rest, m_ext)
    assert len(res.q) == 2
    assert seg.joint_limit - abs(res.q[0]) < 1e-6
    f = mp_f(seg, rest, m_ext)
    with mp.workdps(50):
        for e in res.equilibria:
            h = 1e-9 * (seg.joint_limit - abs(e.q))
            lo, hi = f(mp.mpf(e.q) - h), f(mp.mpf(e.q) + h)
            assert lo * hi < 0
            assert e.stable == (hi < lo)  # f decreasing: K = -f' > 0
