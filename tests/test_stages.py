"""The compiled stages after the IK (``_stages``) against independent values: finite differences
of the work of the force for the torques, the segment equilibrium M + tau = 0 for the control
inputs, LAPACK for the eigenvalues, a bisection on the recomputed Hessian for the load margin,
and today's (issue 8) numpy implementation (tests/reference_loads.py) for all of them; batch
kernels equal the per-target kernel bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest
import reference_loads as ref

from dualtriangle import Manipulator, Segment, constraints, kinematics, loads, pipeline, segment
from dualtriangle import _stages as st
from dualtriangle import _statics_kernels as sk

PAPER = Manipulator.symmetric(3)
UNEQUAL = Manipulator(
    (
        Segment(a1=1.1, b1=1.0, a2=0.9, b2=1.2, k1=1.0, k2=1.7, L0=0.7),
        Segment(a1=0.8, b1=0.6, a2=0.8, b2=0.6, k1=2.0, k2=2.0, L0=0.5),
        Segment(a1=1.3, b1=0.9, a2=1.0, b2=1.25, k1=0.6, k2=0.9, L0=0.9),
        Segment(a1=0.5, b1=0.5, a2=0.6, b2=0.4, k1=1.0, k2=1.0, L0=0.3),
    )
)
ARMS = {"paper": PAPER, "unequal": UNEQUAL, "one": Manipulator.symmetric(1), "seven": None}
ARMS["seven"] = Manipulator(UNEQUAL.segments + PAPER.segments)


def _draw(arm, rng, m, spread=0.9, force=0.2):
    q = rng.uniform(-spread, spread, (m, arm.n)) * arm.joint_limits
    F = rng.normal(0.0, force, (m, 2))
    return q, F


def _after_ik(arm, q, F):
    """after_ik_batch on (N, n) / (N, 2): a dict of its outputs."""
    tb = st.tables(arm)
    N, n = q.shape
    out = {
        "tau": np.full((N, n), np.nan),
        "delta": np.full((N, n), np.nan),
        "rest": np.full((N, n, 2), np.nan),
        "eig": np.full((N, n), np.nan),
        "code": np.empty(N, dtype=np.int64),
        "where": np.empty(N, dtype=np.int64),
        "stable": np.empty(N, dtype=bool),
        "margin": np.empty(N),
    }
    st.after_ik_batch(tb.table, tb.singular, q, F, *out.values())
    return out


@pytest.mark.parametrize("name", sorted(ARMS))
def test_torques_are_differences_of_the_work_of_the_force(name):
    arm = ARMS[name]
    q, F = _draw(arm, np.random.default_rng(1), 20)
    tau = loads.joint_torques(arm, q, F)
    h = 1e-6
    for j in range(len(q)):
        fd = [
            (
                F[j] @ kinematics.endpoint(arm, q[j] + h * e)
                - F[j] @ kinematics.endpoint(arm, q[j] - h * e)
            )
            / (2 * h)
            for e in np.eye(arm.n)
        ]
        np.testing.assert_allclose(tau[j], fd, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(tau, ref.torques(arm, q, F), rtol=1e-14, atol=1e-15)


@pytest.mark.parametrize("name", sorted(ARMS))
def test_control_inputs_hold_every_segment_in_equilibrium(name):
    arm = ARMS[name]
    q, F = _draw(arm, np.random.default_rng(2), 300)
    tau = loads.joint_torques(arm, q, F)
    ci = loads.control_inputs(arm, q, tau)
    d_ref, r_ref, K_ref, s_ref = ref.control_inputs(arm, q, tau)
    assert np.array_equal(ci.segment_status, s_ref)
    np.testing.assert_allclose(ci.delta, d_ref, rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(ci.rest_lengths, r_ref, rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(ci.stiffness, K_ref, rtol=1e-12, atol=1e-13)
    have = np.isfinite(ci.delta)
    assert have.sum() > 100
    L0 = np.array([s.L0 for s in arm.segments])
    for j, i in zip(*np.nonzero(have), strict=True):
        seg = arm.segments[i]
        r = ci.rest_lengths[j, i]
        assert r.tolist() == [L0[i] - ci.delta[j, i], L0[i] + ci.delta[j, i]]
        # the segment equilibrium of Sec. II with M_ext = tau_i (eq. 5): M + tau = 0
        M = float(segment.torque(seg, q[j, i], r))
        assert abs(M + tau[j, i]) <= 1e-13 * (1.0 + abs(tau[j, i]))


def test_control_law_codes_in_the_order_of_the_statuses():
    # segment 1 beyond its limit, segment 2 with a rest length <= 0: joint_limits is reported
    lim = PAPER.joint_limits
    q = np.array([[lim[0], 0.1, 0.2], [0.1, 0.2, 0.3]])
    tau = np.array([[0.0, -50.0, 0.0], [0.0, 0.0, -50.0]])
    ci = loads.control_inputs(PAPER, q, tau)
    assert ci.segment_status.tolist() == [
        ["joint_limits", "nonpositive_rest_length", "ok"],
        ["ok", "ok", "nonpositive_rest_length"],
    ]
    assert ci.status.tolist() == ["joint_limits", "nonpositive_rest_length"]
    assert ci.message[0].startswith("segment 1: q = ")
    assert ci.message[1].startswith("segment 3: rest lengths ")
    assert ci.summary.startswith("segment 1 (configuration (np.int64(0),)): q = ")
    assert np.isnan(ci.delta[0, 0]) and np.isfinite(ci.delta[0, 1:]).all()


@pytest.mark.parametrize("name", sorted(ARMS))
def test_control_law_terms_are_segment_terms_bit_for_bit(name):
    # control_law evaluates each segment's two springs once for both rest lengths: its Delta
    # and stiffness must be segment_terms' at (L0, L0) and at the rest lengths found, each
    # evaluated on its own
    arm = ARMS[name]
    tb = st.tables(arm)
    rng = np.random.default_rng(11)
    q, _ = _draw(arm, rng, 150, spread=1.05)  # a few beyond the limits
    tau = rng.normal(0.0, 0.3, q.shape) * rng.choice([0.0, 1.0, 30.0], (len(q), 1))
    N, n = q.shape
    delta, rest, stiff = np.empty((N, n)), np.empty((N, n, 2)), np.empty((N, n))
    seg_code = np.empty((N, n), dtype=np.int64)
    st.control_law_batch(tb.table, tb.singular, q, tau, delta, rest, stiff, seg_code)
    checked = 0
    for j in range(N):
        for i in range(n):
            if seg_code[j, i] not in (st.CODE_OK, st.CODE_NONPOSITIVE_REST):
                assert np.isnan(delta[j, i]) and np.isnan(stiff[j, i])
                continue
            l0 = float(tb.table[i, sk.L0])
            M0, _, dM, _ = sk.segment_terms(tb.table, i, float(q[j, i]), l0, l0)
            d = -(float(tau[j, i]) + M0) / dM
            _, K, _, _ = sk.segment_terms(tb.table, i, float(q[j, i]), l0 - d, l0 + d)
            assert delta[j, i] == d and rest[j, i].tolist() == [l0 - d, l0 + d]
            assert stiff[j, i] == K
            checked += 1
    assert checked > N * n // 2


def test_singular_control_threshold_is_the_segment_module_one():
    for arm in (PAPER, UNEQUAL):
        tb = st.tables(arm)
        for i, s in enumerate(arm.segments):
            thr = segment.singular_control_threshold(s)
            assert tb.singular[i] == thr
            assert segment.is_singular_control(s, thr) and not segment.is_singular_control(
                s, np.nextafter(thr, 1.0)
            )


@pytest.mark.parametrize("n", [1, 2, 3, 5, 12, 30])
def test_symmetric_eigen_equals_numpy(n):
    rng = np.random.default_rng(n)
    for _ in range(20):
        X = rng.normal(size=(n, n))
        # graded and indefinite matrices as well as well-conditioned ones
        D = np.diag(10.0 ** rng.uniform(-6, 6, n))
        for A in (X + X.T, D @ (X @ X.T) @ D + 1e-3 * np.eye(n)):
            w = np.empty(n)
            V = np.empty((n, n))
            st.symmetric_eigen(A.copy(), w, V, True)
            w_ref = np.linalg.eigvalsh(A)
            scale = np.max(np.abs(w_ref))
            np.testing.assert_allclose(w, w_ref, rtol=0, atol=1e-13 * scale)
            assert np.all(np.diff(w) >= 0)
            np.testing.assert_allclose(V.T @ V, np.eye(n), atol=1e-13)
            np.testing.assert_allclose(A @ V, V * w, atol=1e-12 * scale)


def test_eigenvalues_of_non_finite_matrices_are_nan():
    w = np.empty(2)
    st.symmetric_eigen(np.array([[1.0, np.inf], [np.inf, 1.0]]), w, np.empty((2, 2)), False)
    assert np.isnan(w).all()
    assert np.isnan(loads.hessian_eigenvalues(np.full((2, 3, 3), np.nan))).all()


def _stable_and_positive(arm, q, F, lam):
    """The load factor lam is acceptable: rest lengths positive, chain stable (recomputed)."""
    FF = lam * np.asarray(F)
    ci = loads.control_inputs(arm, q, loads.joint_torques(arm, q, FF))
    if not ci.success:
        return False
    H = loads.potential_hessian(arm, q, ci.rest_lengths, FF)
    return bool(np.linalg.eigvalsh(H)[0] > 0.0)


@pytest.mark.parametrize("name", ["paper", "unequal"])
def test_load_margin_is_where_a_bisection_on_the_recomputed_hessian_fails(name):
    arm = ARMS[name]
    rng = np.random.default_rng(3)
    q, F = _draw(arm, rng, 400, spread=0.6, force=0.3)
    m = loads.load_margin(arm, q, F)
    m_ref = ref.margin(arm, q, F)
    m_ref = np.where(np.isfinite(m_ref), m_ref, np.nan)
    np.testing.assert_allclose(m, m_ref, rtol=1e-12)
    checked = 0
    for j in np.flatnonzero((m > 1.0) & (m < 30.0))[:12]:
        # acceptable on a grid up to the margin, then a bisection between the last acceptable
        # and the first failing factor of a grid beyond it
        grid = np.linspace(1.0, 2.0 * m[j], 41)
        ok = [_stable_and_positive(arm, q[j], F[j], lam) for lam in grid]
        below = grid < m[j] * (1 - 1e-9)
        assert all(np.array(ok)[below])
        lo = grid[below][-1]
        hi = grid[np.flatnonzero(~np.array(ok))[0]]
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if _stable_and_positive(arm, q[j], F[j], mid) else (lo, mid)
        assert m[j] == pytest.approx(hi, rel=1e-9)
        checked += 1
    assert checked >= 8


def test_load_margin_cases():
    q = np.array([0.1, -0.2, 0.3])
    assert np.isnan(loads.load_margin(PAPER, q, (0.0, 0.0)))  # zero force: never
    assert loads.load_margin(PAPER, PAPER.joint_limits, (0.0, -0.05)) == 1.0  # beyond
    assert loads.load_margin(PAPER, q, (0.0, -50.0)) == 1.0  # already failing
    both = loads.load_margin(PAPER, [q, q], [(0.0, 0.0), (0.0, -0.05)])
    assert np.isnan(both[0]) and both[1] == loads.load_margin(PAPER, q, (0.0, -0.05))


def _overflowing_table():
    """The paper's table with links of 1e300 b: the load term of the Hessian overflows at the
    straight pose under a tensile force while the torques (W = 0) stay finite."""
    table = sk.segment_table(PAPER).copy()
    table[:, sk.LINK] = 1e300
    return table


def test_kernel_breakdowns_are_codes_not_exceptions():
    table = _overflowing_table()
    singular = st.tables(PAPER).singular
    n = PAPER.n
    tau, delta, rest, eig = np.empty(n), np.empty(n), np.empty((n, 2)), np.empty(n)
    code, where, stable, margin = st.after_ik(
        table, singular, np.zeros(n), 1e10, 0.0, tau, delta, rest, eig
    )
    assert code == st.CODE_NONFINITE_HESSIAN and where == -1 and not stable
    assert np.isnan(margin) and np.isnan(eig).all() and np.isfinite(rest).all()
    assert np.isnan(st.load_margin_one(table, singular, np.zeros(n), 1e10, 0.0))
    # torques that overflow: the control inputs are not finite numbers
    code, where, _, _ = st.after_ik(
        table, singular, np.array([0.1, 0.0, 0.0]), 1e10, 1e10, tau, delta, rest, eig
    )
    assert code == st.CODE_NONFINITE_CONTROL and where == 0


@pytest.mark.parametrize("name", sorted(ARMS))
def test_batch_equals_one_by_one_bit_for_bit(name):
    arm = ARMS[name]
    q, F = _draw(arm, np.random.default_rng(4), 200, spread=0.7, force=1.0)
    out = _after_ik(arm, q, F)
    assert len(set(out["code"].tolist())) >= 2
    tb = st.tables(arm)
    n = arm.n
    margins = np.empty(len(q))
    st.load_margin_batch(tb.table, tb.singular, q, F, margins)
    for j in range(len(q)):
        tau, delta, rest, eig = (
            np.full(n, np.nan),
            np.full(n, np.nan),
            np.full((n, 2), np.nan),
            np.full(n, np.nan),
        )
        code, where, stable, margin = st.after_ik(
            tb.table, tb.singular, q[j], F[j, 0], F[j, 1], tau, delta, rest, eig
        )
        assert (code, where, stable) == (out["code"][j], out["where"][j], out["stable"][j])
        for key, got in (("tau", tau), ("delta", delta), ("rest", rest), ("eig", eig)):
            assert np.array_equal(got, out[key][j], equal_nan=True), key
        assert np.array_equal(margin, out["margin"][j], equal_nan=True)
        one = st.load_margin_one(tb.table, tb.singular, q[j], F[j, 0], F[j, 1])
        assert np.array_equal(one, margins[j], equal_nan=True)
        if code == st.CODE_OK:
            # the pipeline's margin and eigenvalues are the public functions' own, bit for bit
            assert margin == one
            H = loads.potential_hessian(arm, q[j], rest, F[j])
            assert np.array_equal(eig, loads.hessian_eigenvalues(H))


def test_after_ik_equals_the_reference_stages():
    for arm in (PAPER, UNEQUAL):
        q, F = _draw(arm, np.random.default_rng(5), 2000)
        out = _after_ik(arm, q, F)
        tau = ref.torques(arm, q, F)
        d_ref, _, _, s_ref = ref.control_inputs(arm, q, tau)
        np.testing.assert_allclose(out["tau"], tau, rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(out["delta"], d_ref, rtol=1e-13, atol=1e-14)
        reached = out["code"] >= st.CODE_NONFINITE_HESSIAN
        reached |= out["code"] == st.CODE_OK
        w = ref.eigenvalues(ref.hessian(arm, q[reached], out["rest"][reached], F[reached]))
        np.testing.assert_allclose(out["eig"][reached], w, rtol=1e-13, atol=1e-14)
        assert np.array_equal(out["stable"][reached], w[:, 0] > 0)
        assert np.array_equal(out["code"][reached] == st.CODE_UNSTABLE, w[:, 0] <= 0)
        ok = out["code"] == st.CODE_OK
        assert 100 < ok.sum() < len(q)
        np.testing.assert_allclose(out["margin"][ok], ref.margin(arm, q[ok], F[ok]), rtol=1e-12)
        # the first control-law failure is the reference's first code over the segments
        for j in np.flatnonzero(~reached):
            codes = [
                c
                for c in ("joint_limits", "singular_control", "nonpositive_rest_length")
                if c in s_ref[j]
            ]
            assert (
                st.CODE_JOINT_LIMITS
                + ("joint_limits", "singular_control", "nonpositive_rest_length").index(codes[0])
                == out["code"][j]
            )


def test_solve_single_targets_equal_the_batch():
    rng = np.random.default_rng(6)
    q0 = np.array([-0.1, 0.1, 0.1])
    q = rng.uniform(-0.6, 0.6, (12, 3)) * PAPER.joint_limits
    T = kinematics.endpoint(PAPER, q)
    F = rng.normal(0.0, 0.1, (12, 2))
    batch = pipeline.solve(PAPER, T, F, q0=q0, simulate=False)
    for j in range(len(T)):
        one = pipeline.solve(PAPER, T[j], F[j], q0=q0, simulate=False)
        if not np.array_equal(one.q, batch.q[j], equal_nan=True):
            continue  # the IK's own batch / single agreement is its tests' business
        for name in ("tau", "delta", "rest_lengths", "hessian_eigenvalues"):
            assert np.array_equal(getattr(one, name), getattr(batch, name)[j], equal_nan=True)
        assert np.array_equal(one.load_margin, batch.load_margin[j], equal_nan=True)
        assert one.status == batch.status[j] and one.message == batch.message[j]


# --------------------------------------------------------------------------------------
# the load margin under rest-length bounds (issue 10)


def _feasible_at(arm, q, F, c, lay, lam):
    """Independent verdict at the load factor lam: every constraint function of
    constraints.constraint_values at lam F (control inputs recomputed at q, the Hessian's
    eigenvalues of the recomputed chain, not the pencil) satisfies its inequality; and the
    names of those that fail."""
    g, _ = constraints.constraint_values(arm, q, lam * np.asarray(F), c)
    ok = np.where(lay.strict, g > 0.0, g >= 0.0)
    return bool(ok.all()), {lay.names[k].rsplit(":", 2)[0] for k in np.flatnonzero(~ok)}


@pytest.mark.parametrize("name", ["paper", "unequal"])
def test_bounded_load_margin_is_where_the_constraints_first_fail(name):
    arm = ARMS[name]
    rng = np.random.default_rng(11)
    q, F = _draw(arm, rng, 300, spread=0.6, force=0.3)
    ci = loads.control_inputs(arm, q, loads.joint_torques(arm, q, F))
    rest = ci.rest_lengths.reshape(len(q), -1)
    binding = set()
    checked = 0
    for j in range(len(q)):
        if not ci.success[j] or checked >= 40:
            continue
        # bounds a little outside the rest lengths at lambda = 1, so that either may bind
        # (every third case loose ones, so that stability binds too)
        lo_r, hi_r = float(rest[j].min()), float(rest[j].max())
        loose = j % 3 == 0
        lmin = lo_r * (0.02 if loose else rng.uniform(0.5, 0.95))
        lmax = hi_r * (4.0 if loose else rng.uniform(1.02, 1.4))
        m = loads.load_margin(arm, q[j], F[j], rest_length_bounds=(lmin, lmax))
        m0 = loads.load_margin(arm, q[j], F[j])
        if not (math.isfinite(m) and 1.0 < m < 50.0):
            continue
        assert m <= (m0 if math.isfinite(m0) else math.inf)  # more ways to lose
        c = constraints.Constraints.make(arm, rest_length_bounds=(lmin, lmax))
        lay = constraints.layout(arm, c)
        grid = np.linspace(1.0, m, 41)[:-1]
        assert all(_feasible_at(arm, q[j], F[j], c, lay, lam)[0] for lam in grid)
        # bisection between the last feasible grid point and a failing factor beyond m
        lo, hi = float(grid[-1]), m * 1.05
        ok_hi, _ = _feasible_at(arm, q[j], F[j], c, lay, hi)
        assert not ok_hi
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if _feasible_at(arm, q[j], F[j], c, lay, mid)[0] else (lo, mid)
        assert m == pytest.approx(hi, rel=1e-9)
        binding |= _feasible_at(arm, q[j], F[j], c, lay, m * (1 + 1e-7))[1]
        checked += 1
    assert checked >= 20
    # each way of losing the margin met: the lower bound, the upper bound, stability
    assert {"rest_length_min", "rest_length_max", "min_stiffness"} <= binding


def test_bounded_load_margin_defaults_are_today_bit_for_bit():
    for arm in (PAPER, UNEQUAL, ARMS["seven"]):
        q, F = _draw(arm, np.random.default_rng(12), 500, spread=0.8, force=0.5)
        tb = st.tables(arm)
        a, b = np.empty(len(q)), np.empty(len(q))
        st.load_margin_batch(tb.table, tb.singular, q, F, a)
        st.load_margin_batch(tb.table, tb.singular, q, F, b, 0.0, math.inf)
        assert np.array_equal(a, b, equal_nan=True)
        default = _after_ik(arm, q, F)
        tb_out = {
            k: np.full_like(v, np.nan) if v.dtype == float else np.empty_like(v)
            for k, v in default.items()
        }
        st.after_ik_batch(tb.table, tb.singular, q, F, *tb_out.values(), 0.0, math.inf)
        for key in default:
            assert np.array_equal(default[key], tb_out[key], equal_nan=True), key
        for j in range(0, len(q), 25):
            one = st.load_margin_one(tb.table, tb.singular, q[j], F[j, 0], F[j, 1])
            bounded = st.load_margin_bounded(
                tb.table, tb.singular, q[j], F[j, 0], F[j, 1], 0.0, math.inf
            )
            assert np.array_equal(one, bounded, equal_nan=True)
        m = loads.load_margin(arm, q, F)
        assert np.array_equal(
            m, loads.load_margin(arm, q, F, rest_length_bounds=(0.0, math.inf)), equal_nan=True
        )
        # the default interval of Delta is exactly (-L0, L0)
        dlo, dhi = st.delta_bounds(arm)
        assert np.array_equal(dhi, tb.table[:, sk.L0]) and np.array_equal(dlo, -tb.table[:, sk.L0])


def test_bounded_after_ik_batch_equals_the_bounded_margin_one_by_one():
    arm = UNEQUAL
    q, F = _draw(arm, np.random.default_rng(13), 300, spread=0.6, force=0.3)
    tb = st.tables(arm)
    N, n = q.shape
    lmin, lmax = 0.2, 1.1
    outs = [
        np.full((N, n), np.nan),
        np.full((N, n), np.nan),
        np.full((N, n, 2), np.nan),
        np.full((N, n), np.nan),
        np.empty(N, dtype=np.int64),
        np.empty(N, dtype=np.int64),
        np.empty(N, dtype=bool),
        np.empty(N),
    ]
    st.after_ik_batch(tb.table, tb.singular, q, F, *outs, lmin, lmax)
    code, margin = outs[4], outs[7]
    default = _after_ik(arm, q, F)
    # the bounds enter the margin only: the codes and numbers are the pipeline's
    assert np.array_equal(code, default["code"]) and np.array_equal(
        outs[2], default["rest"], equal_nan=True
    )
    ok = code == st.CODE_OK
    assert ok.sum() > 50
    pub = loads.load_margin(arm, q[ok], F[ok], rest_length_bounds=(lmin, lmax))
    assert np.array_equal(
        np.where(np.isfinite(margin[ok]), margin[ok], np.nan), pub, equal_nan=True
    )
    batch = np.empty(N)
    st.load_margin_batch(tb.table, tb.singular, q, F, batch, lmin, lmax)
    for j in np.flatnonzero(ok):
        one = st.load_margin_bounded(tb.table, tb.singular, q[j], F[j, 0], F[j, 1], lmin, lmax)
        assert one == margin[j] == batch[j]
    # rest lengths outside the bounds at lambda = 1: no margin left
    outside = ok & (
        (default["rest"].min(axis=(1, 2)) < lmin) | (default["rest"].max(axis=(1, 2)) > lmax)
    )
    assert outside.sum() > 5 and np.all(margin[outside] == 1.0)
    assert np.all(  # more ways to lose (inf: never)
        margin[ok] <= np.where(np.isnan(default["margin"][ok]), np.inf, default["margin"][ok])
    )
