"""The compiled statics flow (``_flow``, ``statics._simulate_batch``) against today's LSODA
simulator kept as an independent reference (tests/reference_statics.py): the same equilibrium on
1,000 loaded releases of the pipeline (tests/data/flow_reference.npz, made by
tests/data/make_flow_reference.py), the same basin from beside a separatrix, and a batch equal to
the one-by-one answers bit for bit."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest
import reference_statics

from dualtriangle import Manipulator, Segment, statics
from dualtriangle import _statics_kernels as sk

DATA = np.load(Path(__file__).parent / "data" / "flow_reference.npz")
# the arms of tests/data/make_flow_reference.py
ARMS = {
    "paper": Manipulator.symmetric(3),
    "unequal": Manipulator(
        (
            Segment(a1=1.0, b1=1.0, a2=1.2, b2=0.9, k1=1.0, k2=1.5, L0=0.8),
            Segment(a1=1.1, b1=0.9, a2=1.0, b2=1.05, k1=1.2, k2=1.0, L0=0.7),
            Segment(a1=0.9, b1=1.1, a2=1.1, b2=1.0, k1=0.8, k2=1.1, L0=0.75),
        )
    ),
}


def _groups():
    for name, arm in ARMS.items():
        sel = np.flatnonzero(DATA["arm"] == name)
        yield arm, sel


def test_the_reference_set_holds_every_other_basin_case():
    # 1,000 releases; the generator kept every candidate where today's simulator ends in another
    # basin than the target's (the pipeline's simulation_mismatch), the rest in draw order
    assert len(DATA["arm"]) == 1000
    assert int(DATA["other_basin"].sum()) == 62
    assert {str(s) for s in DATA["status"]} == {"ok", "joint_limits"}
    assert int(np.sum(DATA["status"][DATA["other_basin"]] == "ok")) == 21  # ok, elsewhere


def test_the_same_equilibrium_as_todays_simulator_on_1000_releases():
    worst = 0.0
    for arm, sel in _groups():
        res = statics._simulate_batch(
            arm, DATA["rest"][sel], DATA["force"][sel], DATA["q_start"][sel]
        )
        assert [str(s) for s in res.status] == [str(s) for s in DATA["status"][sel]]
        assert np.array_equal(res.stable, DATA["stable"][sel])
        diff = np.max(np.abs(res.q - DATA["q"][sel]), axis=1)
        worst = max(worst, float(diff.max()))
        assert np.all(diff <= 1e-9), np.flatnonzero(diff > 1e-9)
    assert worst <= 1e-9


def _same(a, b):
    return np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True)


def test_batch_equals_one_by_one_bit_for_bit():
    cases = []
    for arm, sel in _groups():
        # every other-basin release, and the first others
        pick = np.concatenate([sel[DATA["other_basin"][sel]], sel[:40]])
        cases.append((arm, DATA["rest"][pick], DATA["force"][pick], DATA["q_start"][pick]))
    # an unstable equilibrium (falls_to), a start beyond a limit, a one-start broadcast
    saddle_arm = Manipulator.symmetric(3, a=0.5)
    cases.append(
        (
            saddle_arm,
            np.full((3, 3, 2), 0.7),
            np.zeros((3, 2)),
            np.array([[0.01, 0.0, 0.0], [0.3, -0.2, 0.1], [0.0, saddle_arm.joint_limits[1], 0.0]]),
        )
    )
    for arm, rest, F, starts in cases:
        batch = statics._simulate_batch(arm, rest, F, starts)
        for k in range(len(rest)):
            one = statics._simulate(arm, rest[k], F[k], starts[k])
            assert _same(batch.q[k], one.q)
            assert _same(batch.endpoint[k], one.endpoint)
            assert _same(batch.hessian_eigenvalues[k], one.hessian_eigenvalues)
            assert _same(batch.gradient_norm[k], one.gradient_norm)
            assert batch.nit[k] == one.nit and batch.stable[k] == one.stable
            assert batch.status[k] == one.status and batch.success[k] == one.success
            assert batch.message[k] == one.message
    statuses = {
        str(s) for arm, r, F, s0 in cases for s in statics._simulate_batch(arm, r, F, s0).status
    }
    assert statuses == {"ok", "joint_limits", "unstable_equilibrium"}
    # one start for every release
    arm, rest, F, starts = cases[0]
    shared = statics._simulate_batch(arm, rest, F, starts[0])
    for k in range(len(rest)):
        assert _same(shared.q[k], statics._simulate(arm, rest[k], F[k], starts[0]).q)


def test_the_gradient_without_the_hessian_has_the_same_bits():
    # the flow evaluates only the gradient at the exponential-Euler point of a step
    # (_statics_kernels.chain_gradient): the step must be the one the full evaluation gives, so
    # the two gradients must agree in every bit; equal and unequal triangles, near the folds
    # (|q| within 1e-12 of the limit) and at random angles, loads from zero to large
    rng = np.random.default_rng(7)
    for arm in (*ARMS.values(), Manipulator.symmetric(5, a=0.5)):
        table = sk.segment_table(arm)
        lim = arm.joint_limits
        n = arm.n
        for k in range(400):
            q = rng.uniform(-1.0, 1.0, n) * lim
            if k % 4 == 0:
                q = np.sign(q) * (lim - 10.0 ** rng.uniform(-12, -2, n))
            rest = rng.uniform(0.3, 1.2, (n, 2))
            fx, fy = rng.normal(0.0, 10.0 ** rng.uniform(-3, 1), 2)
            g_full, H = np.empty(n), np.empty((n, n))
            sk.chain_gradient_hessian(table, q, rest, fx, fy, g_full, H)
            g, work = np.empty(n), np.empty(n)
            sk.chain_gradient(table, q, rest, fx, fy, g, work)
            assert np.array_equal(g, g_full) and np.array_equal(np.signbit(g), np.signbit(g_full))
            # and the spring's length and force factor are the same numbers either way
            for i in range(n):
                for d in (lim[i] - q[i], lim[i] + q[i]):
                    L, gi, _, _ = sk.spring(d, table[i, sk.DC], table[i, sk.CC])
                    L2, g2, _ = sk.spring_force(d, table[i, sk.DC], table[i, sk.CC])
                    assert (L, gi) == (L2, g2)


# two bistable segments under a small sideways load: four minima, separated by the stable
# manifolds of saddles (the chain of test_statics.test_multistable_chain_follows_the_descent_path)
BISTABLE2 = Manipulator.symmetric(2, a=0.5, b=1.0, k=1.0, L0=1.0)
BISTABLE2_REST = np.ones((2, 2))
BISTABLE2_F = np.array([0.0, 0.02])


@pytest.mark.parametrize("seed", [1, 3])
def test_released_beside_a_separatrix_it_ends_in_the_basin_the_flow_goes_to(seed):
    # a segment between two starts that the reference sends to different minima; the point where
    # the basin changes is found by bisection with the reference (to 2^-26 of the segment), and
    # from 1e-3, 1e-4 and 1e-5 rad on either side of it the compiled flow must end where the
    # reference does: on the two different minima
    arm, rest, F = BISTABLE2, BISTABLE2_REST, BISTABLE2_F
    rng = np.random.default_rng(seed)

    def ref(p):
        return reference_statics._simulate(arm, rest, F, p).q

    while True:
        a, b = rng.uniform(-1.5, 1.5, (2, 2))
        qa, qb = ref(a), ref(b)
        if np.max(np.abs(qa - qb)) > 0.1:
            break
    lo, hi = 0.0, 1.0
    for _ in range(26):
        mid = 0.5 * (lo + hi)
        if np.max(np.abs(ref(a + mid * (b - a)) - qa)) < 1e-6:
            lo = mid
        else:
            hi = mid
    s = a + 0.5 * (lo + hi) * (b - a)
    d = (b - a) / np.linalg.norm(b - a)
    for delta in (1e-3, 1e-4, 1e-5):
        sides = []
        for sign in (-1.0, 1.0):
            p = s + sign * delta * d
            expected = ref(p)
            res = statics._simulate(arm, rest, F, p)
            assert res.status == "ok" and res.stable
            assert np.max(np.abs(res.q - expected)) <= 1e-9
            sides.append(res.q)
        assert np.max(np.abs(sides[0] - sides[1])) > 0.1  # the two basins


# --------------------------------------------------------------------------------------
# the reference itself: its integrator warnings are statuses, its event roots bracketed (the
# tests of the LSODA simulator, kept with it)

README_REST = np.array([[0.6, 0.8], [0.7, 0.7], [0.7, 0.7]])
README_F = np.array([0.0, -0.05])
PAPER = Manipulator.symmetric(3)


class _WarningLSODA(reference_statics.LSODA):
    """LSODA that warns as the real one does before it gives up (scipy's 'lsoda:' messages)."""

    def _step_impl(self):
        warnings.warn("lsoda: Repeated convergence failures (perhaps bad Jacobian).", stacklevel=1)
        return super()._step_impl()


class _FailingBDF(reference_statics.BDF):
    def _step_impl(self):
        warnings.warn("overflow encountered in a step", RuntimeWarning, stacklevel=1)
        return False, "step failed"


def test_reference_integrator_warnings_never_reach_the_user(monkeypatch, recwarn, capfd):
    rs = reference_statics
    ref = rs.simulate(PAPER, README_REST, README_F)
    monkeypatch.setitem(rs._SOLVERS, "LSODA", _WarningLSODA)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = rs.simulate(PAPER, README_REST, README_F)  # LSODA warns: BDF redoes the leg
    assert res.status == "ok" and np.max(np.abs(res.q - ref.q)) < 1e-9
    monkeypatch.setitem(rs._SOLVERS, "BDF", _FailingBDF)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        bad = rs.simulate(PAPER, README_REST, README_F)
    assert bad.status == "simulation_mismatch" and not bad.success
    assert "lsoda: Repeated convergence failures" in bad.message
    assert "overflow encountered" in bad.message and "step failed" in bad.message
    assert len(recwarn) == 0
    out, err = capfd.readouterr()
    assert out == "" and err == ""


def test_reference_event_roots_are_bracketed_by_the_step_values():
    # the dense output disagrees with the step's end state (as LSODA's can in the last bit):
    # the crossing was detected on the step values and the root search must not fail
    def ev(_t, y):
        return float(y[0])

    def sol(t):
        return np.array([1.0 - t + 1e-12])  # never crosses zero inside [0, 1] ...

    root = reference_statics._event_root(ev, sol, 0.0, 1.0, 1.0, -1e-16)  # ... the step did
    assert 0.0 <= root <= 1.0


def test_the_compiled_and_reference_simulators_agree_on_the_readme_example():
    ref = reference_statics.simulate(PAPER, README_REST, README_F)
    res = statics.simulate(PAPER, README_REST, README_F)
    assert res.status == ref.status == "ok"
    assert np.max(np.abs(res.q - ref.q)) < 1e-12
    assert np.allclose(res.hessian_eigenvalues, ref.hessian_eigenvalues, rtol=1e-12)


def test_threaded_batch_equals_the_serial_one():
    # batches below PARALLEL_MIN_ROWS run on one thread, larger ones over the cores: the same
    # per-row release, so the same bits
    from dualtriangle._jit import PARALLEL_MIN_ROWS

    arm, sel = next(iter(_groups()))
    pick = np.resize(sel, PARALLEL_MIN_ROWS + 5)
    big = statics._simulate_batch(
        arm, DATA["rest"][pick], DATA["force"][pick], DATA["q_start"][pick]
    )
    small = statics._simulate_batch(
        arm, DATA["rest"][pick[:7]], DATA["force"][pick[:7]], DATA["q_start"][pick[:7]]
    )
    assert _same(big.q[:7], small.q) and _same(big.endpoint[:7], small.endpoint)
    assert list(big.status[:7]) == list(small.status)


# --------------------------------------------------------------------------------------
# the step's eigen-decomposition (_flow._jacobi)


def _textbook_jacobi(H):
    """Cyclic Jacobi as first written: each rotation applied to whole columns, then whole rows
    of A (A J, then J^T of that), the rotation from the general formulas; plain Python floats."""
    m = len(H)
    A = [list(map(float, row)) for row in H]
    V = [[1.0 if i == j else 0.0 for j in range(m)] for i in range(m)]
    eps = 2.220446049250313e-16
    for _sweep in range(64):
        off = 0.0
        diag = 0.0
        for i in range(m):
            diag += A[i][i] * A[i][i]
            for j in range(i + 1, m):
                off += A[i][j] * A[i][j]
        if off <= (eps * eps) * diag:
            break
        for p in range(m - 1):
            for r in range(p + 1, m):
                apr = A[p][r]
                if apr == 0.0:
                    continue
                theta = (A[r][r] - A[p][p]) / (2.0 * apr)
                sign = 1.0 if theta >= 0.0 else -1.0
                tan = sign / (abs(theta) + math.sqrt(theta * theta + 1.0))
                cos = 1.0 / math.sqrt(tan * tan + 1.0)
                sin = tan * cos
                for k in range(m):
                    akp, akr = A[k][p], A[k][r]
                    A[k][p] = cos * akp - sin * akr
                    A[k][r] = sin * akp + cos * akr
                for k in range(m):
                    apk, ark = A[p][k], A[r][k]
                    A[p][k] = cos * apk - sin * ark
                    A[r][k] = sin * apk + cos * ark
                A[p][r] = A[r][p] = 0.0
                for k in range(m):
                    vkp, vkr = V[k][p], V[k][r]
                    V[k][p] = cos * vkp - sin * vkr
                    V[k][r] = sin * vkp + cos * vkr
    return np.array([A[i][i] for i in range(m)]), np.array(V)


def _symmetric_cases(rng):
    # random, nearly degenerate (gaps from 1e-3 down to 1e-12, as the chain's Hessians near
    # the straight pose), diagonal, with exact zeros, and the chain's own Hessians
    for m in (1, 2, 3, 4, 6):
        for _ in range(40):
            X = rng.normal(size=(m, m))
            yield X + X.T
            Q, _ = np.linalg.qr(rng.normal(size=(m, m)))
            w = 1.0 + 10.0 ** rng.uniform(-12, -3) * rng.normal(size=m)
            S = (Q * w) @ Q.T
            yield 0.5 * (S + S.T)  # exactly symmetric, as every Hessian the flow decomposes
        yield np.diag(rng.normal(size=m))
        Z = rng.normal(size=(m, m))
        Z = Z + Z.T
        Z[0, :] = Z[:, 0] = 0.0
        yield Z
    table = sk.segment_table(ARMS["paper"])
    for _ in range(40):
        g, H = np.empty(3), np.empty((3, 3))
        q = rng.uniform(-0.6, 0.6, 3) * ARMS["paper"].joint_limits
        sk.chain_gradient_hessian(table, q, rng.uniform(0.5, 1.0, (3, 2)), 0.1, -0.2, g, H)
        yield H


def test_jacobi_has_the_bits_of_the_textbook_rotations_and_lapacks_eigenvalues():
    # _jacobi updates one triangle of A per rotation (for an exactly symmetric matrix, as the
    # chain's Hessians are) and takes a shortcut where the square roots round away: the same
    # bits as the whole-matrix update with the general formulas (plain Python floats), and the
    # decomposition accurate to rounding against LAPACK
    from dualtriangle import _flow

    rng = np.random.default_rng(11)
    for H in _symmetric_cases(rng):
        assert np.array_equal(H, H.T)  # exactly: the one-triangle update relies on it
        m = len(H)
        idx = np.arange(m)
        A, V, lam = np.empty((m, m)), np.empty((m, m)), np.empty(m)
        _flow._jacobi(H, idx, m, A, lam, V)
        lam_ref, V_ref = _textbook_jacobi(H)
        assert np.array_equal(lam, lam_ref) and np.array_equal(V, V_ref)
        size = max(np.max(np.abs(H)), 1e-300)
        assert np.max(np.abs(np.sort(lam) - np.linalg.eigvalsh(H))) <= 1e-14 * size
        assert np.max(np.abs(V.T @ V - np.eye(m))) <= 1e-14
        assert np.max(np.abs((V * lam) @ V.T - H)) <= 1e-14 * size
    # the free joints only (a held joint left out): the decomposition of H[idx, idx]
    X = rng.normal(size=(4, 4))
    H = X + X.T
    idx = np.array([0, 2, 3, -1])
    A, V, lam = np.empty((4, 4)), np.empty((4, 4)), np.empty(4)
    _flow._jacobi(H, idx, 3, A, lam, V)
    lam_ref, V_ref = _textbook_jacobi(H[np.ix_([0, 2, 3], [0, 2, 3])])
    assert np.array_equal(lam[:3], lam_ref) and np.array_equal(V[:3, :3], V_ref)


def test_jacobi_shortcut_range_gives_the_general_formulas_bits():
    # from |theta| = 2^27 on theta^2 + 1 rounds to theta^2, whose square root is |theta|, and
    # tan^2 + 1 rounds to 1: the general formulas give (sign / (2 |theta|), 1, tan) exactly;
    # from 2^512 on theta^2 overflows and they give tan = 0, so the shortcut stops before
    from dualtriangle import _flow

    lo, hi = _flow._SMALL_ANGLE, _flow._SMALL_ANGLE_END
    rng = np.random.default_rng(5)
    thetas = [lo, math.nextafter(lo, math.inf), math.nextafter(hi, 0.0)]
    thetas += list(2.0 ** rng.uniform(27.0, 511.0, 20000))
    for t in thetas:
        for theta in (t, -t):
            sign = 1.0 if theta >= 0.0 else -1.0
            a = abs(theta)
            tan = sign / (a + math.sqrt(theta * theta + 1.0))
            cos = 1.0 / math.sqrt(tan * tan + 1.0)
            assert (tan, cos, tan * cos) == (sign / (a + a), 1.0, sign / (a + a))
    theta = 2.0**512
    assert 1.0 / (theta + math.sqrt(theta * theta + 1.0)) == 0.0 != 1.0 / (theta + theta)


def test_step_jacobi_is_accurate_to_rounding_cold_and_warm():
    # the step's decomposition (_jacobi_step: multiplied-out rotation formulas, optionally
    # started from a nearby eigenbasis) against LAPACK: eigenvalues, orthogonality and
    # reconstruction to rounding, on the cases of the textbook test and on warm starts from the
    # eigenvectors of a nearby matrix (as the flow's next step has them)
    from dualtriangle import _flow

    rng = np.random.default_rng(12)
    for H in _symmetric_cases(rng):
        m = len(H)
        idx = np.arange(m)
        size = max(np.max(np.abs(H)), 1e-300)
        work = np.empty((3, m, m))
        lam = np.empty(m)
        _flow._jacobi_step(H, idx, m, work, 0, 1, 2, lam, False)
        starts = [work[1].copy()]
        # a nearby matrix's basis: the decomposition of H plus a small symmetric change
        X = rng.normal(size=(m, m))
        H2 = H + 1e-3 * size * (X + X.T)
        _flow._jacobi_step(H2, idx, m, work, 0, 1, 2, lam, False)
        starts.append(work[1].copy())
        for V0 in [None, *starts]:
            if V0 is not None:
                work[1] = V0
            _flow._jacobi_step(H, idx, m, work, 0, 1, 2, lam, V0 is not None)
            V = work[1]
            assert np.max(np.abs(np.sort(lam) - np.linalg.eigvalsh(H))) <= 1e-14 * size
            assert np.max(np.abs(V.T @ V - np.eye(m))) <= 1e-14
            assert np.max(np.abs((V * lam) @ V.T - H)) <= 1e-14 * size
    # the free joints only (a held joint left out): the decomposition of H[idx, idx]
    X = rng.normal(size=(4, 4))
    H = X + X.T
    idx = np.array([0, 2, 3, -1])
    work = np.empty((3, 4, 4))
    lam = np.empty(4)
    _flow._jacobi_step(H, idx, 3, work, 0, 1, 2, lam, False)
    sub = H[np.ix_([0, 2, 3], [0, 2, 3])]
    assert np.max(np.abs(np.sort(lam[:3]) - np.linalg.eigvalsh(sub))) <= 1e-14 * np.max(abs(sub))


def test_step_jacobi_rotation_formulas():
    # the multiplied-out rotation of _jacobi_step: tan = sign(d) e / (|d| + R), cos =
    # sqrt((|d| + R) / (2 R)) is the textbook rotation (the same angle to rounding), and for
    # |e| <= _TINY_ROTATION |d| it is exactly (e / (2 d), 1): fl(d^2 + e^2) = fl(d^2)
    from dualtriangle import _flow

    rng = np.random.default_rng(6)
    for _ in range(20000):
        d, e = rng.normal(size=2) * 10.0 ** rng.uniform(-6, 6, 2)
        R = math.sqrt(d * d + e * e)
        u = abs(d) + R
        tan = (e if d >= 0.0 else -e) / u
        cos = math.sqrt(u / (R + R))
        theta = d / e
        t_ref = (1.0 if theta >= 0.0 else -1.0) / (abs(theta) + math.sqrt(theta * theta + 1.0))
        assert abs(tan - t_ref) <= 1e-15 * abs(t_ref)
        assert abs(cos - 1.0 / math.sqrt(t_ref * t_ref + 1.0)) <= 1e-15
        # the rotation zeroes the pair: (c^2 - s^2) a_pr + c s (a_pp - a_rr) = 0 to rounding
        s = tan * cos
        apr = 0.5 * e
        assert abs((cos * cos - s * s) * apr - cos * s * d) <= 2e-15 * max(abs(d), abs(e))
    lo = _flow._TINY_ROTATION
    for _ in range(20000):
        d = rng.normal() * 10.0 ** rng.uniform(-100, 100)
        e = d * lo * rng.uniform(-1.0, 1.0)
        R = math.sqrt(d * d + e * e)
        u = abs(d) + R
        assert ((e if d >= 0.0 else -e) / u, math.sqrt(u / (R + R))) == (e / (d + d), 1.0)
