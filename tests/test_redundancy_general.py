"""Redundancy resolution for n >= 4 segments (the compiled Newton-KKT solver, issue 9).

Every value is checked against something computed here, independently of the solver:

- an independent reference optimum: a dense scan of the first n - 2 angles with the two-link
  closed form (eq. 7) for the last two, both elbows, whose best distinct grid points and some
  random grid points are polished by SciPy SLSQP (the smooth reformulations with auxiliary
  variables) and Newton-projected onto the constraint;
- first-order optimality (KKT) with a Jacobian from central finite differences of the
  end-point (not the analytic one), multipliers by least squares;
- end-point error, joint limits, LIMIT_MARGIN at an active limit;
- batch == one target at a time == the progress path, bit for bit.
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers import complete_by_closed_form, far_targets, fd_jacobian, q0_for
from scipy.optimize import minimize

from dualtriangle import Manipulator, Segment
from dualtriangle import kinematics as kin
from dualtriangle import redundancy as rd

EXACT = ("min-norm", "sum-abs", "max-abs")
#: the reference's grid points per free angle, by n
GRID = {4: 121, 5: 31, 6: 13}


def objective(name, q, q0):
    d = np.asarray(q) - q0
    if name == "sum-abs":
        return np.abs(d).sum(-1)
    if name == "max-abs":
        return np.abs(d).max(-1)
    return (d * d).sum(-1)


# --------------------------------------------------------------------------------------
# the independent reference


def _complete(arm, T, head):
    """Configurations (both elbows) with the given first n - 2 angles that reach T (eq. 7)."""
    qs, oks = zip(*complete_by_closed_form(arm, T, head), strict=True)
    return np.concatenate(qs), np.concatenate(oks)


def _slsqp(arm, T, q0, name, x0):
    n = arm.n
    lim = arm.joint_limits - rd.LIMIT_MARGIN
    extra = {"min-norm": 0, "sum-abs": n, "max-abs": 1}[name]
    bounds = [(-m, m) for m in lim] + [(0, None)] * extra
    if name == "min-norm":

        def fun(x):
            return float(((x - q0) ** 2).sum())

        def jac(x):
            return 2 * (x - q0)

        ineq = []
    else:
        cvec = np.r_[np.zeros(n), np.ones(extra)]
        E = np.eye(n) if extra == n else np.ones((n, 1))
        A = np.r_[np.c_[-np.eye(n), E], np.c_[np.eye(n), E]]
        bv = np.r_[q0, -q0]

        def fun(x):
            return float(cvec @ x)

        def jac(x):
            return cvec

        ineq = [{"type": "ineq", "fun": lambda x: A @ x + bv, "jac": lambda x: A}]
    cons = {
        "type": "eq",
        "fun": lambda x: kin.endpoint(arm, x[:n]) - T,
        "jac": lambda x: np.c_[kin.jacobian(arm, x[:n]), np.zeros((2, extra))],
    }
    a = np.abs(x0 - q0)
    z0 = np.r_[x0, a if extra == n else ([a.max()] if extra else [])]
    res = minimize(
        fun,
        z0,
        jac=jac,
        method="SLSQP",
        bounds=bounds,
        constraints=[cons, *ineq],
        options={"maxiter": 300, "ftol": 1e-15},
    )
    q = np.clip(res.x[:n], -lim, lim)
    for _ in range(20):  # Newton projection onto p(q) = T, joints at a bound frozen
        r = T - kin.endpoint(arm, q)
        if np.hypot(*r) < 1e-13:
            break
        free = np.abs(q) < lim - 1e-12
        J = kin.jacobian(arm, q)[:, free]
        q[free] += J.T @ np.linalg.solve(J @ J.T, r)
        q = np.clip(q, -lim, lim)
    if np.hypot(*(T - kin.endpoint(arm, q))) > 1e-12 or not np.all(np.abs(q) < arm.joint_limits):
        return None
    return q


def reference(arm, T, q0, name, polish=3, random_starts=3, seed=0):
    """Best of the dense scan and of SLSQP from its best distinct and some random points."""
    n = arm.n
    lim = arm.joint_limits
    m = GRID[n]
    axes = [np.linspace(-lim[i], lim[i], m + 2)[1:-1] for i in range(n - 2)]
    head = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, n - 2)
    q, ok = _complete(arm, T, head)
    q = q[ok & np.all(np.abs(q) < lim, axis=1)]
    if not len(q):
        return np.inf
    f = objective(name, q, q0)
    best = f.min()
    picked: list[int] = []
    for i in np.argsort(f):
        if len(picked) >= polish:
            break
        if all(np.max(np.abs(q[i] - q[j])) > 0.1 for j in picked):
            picked.append(int(i))
    rng = np.random.default_rng(seed)
    extra = rng.choice(len(q), min(random_starts, len(q)), replace=False)
    for i in [*picked, *extra]:
        qq = _slsqp(arm, T, q0, name, q[i])
        if qq is not None:
            best = min(best, float(objective(name, qq, q0)))
    return best


# --------------------------------------------------------------------------------------
# first-order optimality, checked with finite differences


def kkt_violation(arm, q, q0, name, tol_active=1e-9):
    """Largest violation of the KKT conditions of the nonsmooth problem at q (FD Jacobian).

    Active: joints within tol_active of a limit; for sum-abs joints at q0 (the kink), for
    max-abs joints with |d_i| = max |d| (within tol_active).
    """
    lim = arm.joint_limits
    J = fd_jacobian(arm, q)
    d = q - q0
    at_lim = lim - np.abs(q) < 10 * rd.LIMIT_MARGIN + tol_active
    side = np.sign(q)
    if name == "min-norm":
        free = ~at_lim
        grad = 2 * d
        mu = np.linalg.lstsq(J[:, free].T, grad[free], rcond=None)[0]
        m = J.T @ mu
        viol = [np.abs(grad[free] - m[free]).max()]
        viol += list(np.maximum(side[at_lim] * (grad[at_lim] - m[at_lim]), 0))
        return max(viol)
    if name == "sum-abs":
        zero = (np.abs(d) < tol_active) & ~at_lim
        supp = ~zero & ~at_lim
        sg = np.sign(d)
        mu = np.linalg.lstsq(J[:, supp].T, sg[supp], rcond=None)[0]
        m = J.T @ mu
        viol = [np.abs(sg[supp] - m[supp]).max()]
        viol += list(np.maximum(np.abs(m[zero]) - 1, 0))
        viol += list(np.maximum(side[at_lim] * (sg[at_lim] - m[at_lim]), 0))
        return max(viol)
    t = np.abs(d).max()
    tied = (t - np.abs(d) < tol_active) & ~at_lim
    free = ~tied & ~at_lim
    sg = np.sign(d)
    # stationarity: m_free = 0, sum_tied s_a m_a = 1, s_a m_a >= 0, side * m >= 0 at a limit
    A = np.r_[J[:, free].T, (sg[tied] @ J[:, tied].T)[None]]
    b = np.r_[np.zeros(free.sum()), 1.0]
    mu = np.linalg.lstsq(A, b, rcond=None)[0]
    m = J.T @ mu
    viol = [np.abs(A @ mu - b).max()]
    viol += list(np.maximum(-sg[tied] * m[tied], 0))
    viol += list(np.maximum(-side[at_lim] * m[at_lim], 0))
    return max(viol)


def check_solution(arm, res, T, q0, name):
    q = np.atleast_2d(res.q)
    T = np.atleast_2d(T)
    assert np.all(res.success)
    assert np.max(np.linalg.norm(kin.endpoint(arm, q) - T, axis=1)) <= 1e-12 * arm.length_scale
    assert np.all(np.abs(q) < arm.joint_limits)
    np.testing.assert_array_equal(np.ravel(res.objective_value), objective(name, q, q0))
    for qi in q:
        assert kkt_violation(arm, qi, q0, name) <= 1e-6


# --------------------------------------------------------------------------------------
# tests


def test_far_targets_match_the_independent_reference_n4_to_n6():
    # issue 9: on far targets the result equals the best of the reference on >= 99 %;
    # 5 targets per (n, objective) here (45 comparisons, none may be worse); a one-off
    # measurement on 60 per (n, objective) with a denser reference agreed on 540 of 540
    worse = []
    for n in (4, 5, 6):
        arm = Manipulator.symmetric(n)
        q0 = q0_for(n)
        T = far_targets(arm, q0, 5, seed=n)
        for name in EXACT:
            res = rd.ik(arm, T, q0, name)
            check_solution(arm, res, T, q0, name)
            for i in range(len(T)):
                ref = reference(arm, T[i], q0, name)
                f = res.objective_value[i]
                if not f <= ref + 1e-9 * (1 + ref):
                    worse.append((n, name, i, f, ref))
    assert worse == []


def test_batch_equals_one_by_one_and_the_progress_path_bit_for_bit():
    arm = Manipulator.symmetric(5)
    q0 = q0_for(5)
    T = far_targets(arm, q0, 6, seed=11)
    for name in EXACT:
        batch = rd.ik(arm, T, q0, name)
        calls = []
        prog = rd.ik(arm, T, q0, name, progress=lambda i, m, nit, c=calls: c.append((i, m, nit)))
        np.testing.assert_array_equal(batch.q, prog.q)
        for i in range(len(T)):
            one = rd.ik(arm, T[i], q0, name)
            np.testing.assert_array_equal(one.q, batch.q[i])
            assert one.objective_value == batch.objective_value[i]
        # progress: every start of every target once, in order, counted over the batch
        m = len(calls) // len(T)
        assert [c[0] for c in calls] == list(range(len(T) * m))
        assert all(c[1] == len(T) * m for c in calls) and all(c[2] >= 0 for c in calls)


def _abandoned_starts(arm, T, q0, name):
    """Starts the batch solver abandons (fewer iterations than the same start run to the
    end), replaying its order: each start against the best certified objective before it."""
    from dualtriangle import _chain_ik as ck

    code = ck.OBJECTIVE_CODES[name]
    l, b0, qmax, lim = rd._chain_arrays(arm)
    q0c = np.ascontiguousarray(q0, dtype=float)
    starts = np.empty((ck.N_STARTS, arm.n))
    valid = np.empty(ck.N_STARTS, dtype=bool)
    q = np.empty(arm.n)
    abandoned = 0
    for target in np.atleast_2d(T) / arm.length_scale:
        ck.target_starts(code, l, b0, qmax, q0c, target, starts, valid)
        best = np.inf
        for k in np.flatnonzero(valid):
            args = (code, l, b0, qmax, lim, q0c, target, starts[k], rd.REACH_TOL, q)
            ok, f, nit = ck.run_start(*args)
            nit_pruned = ck._run_start(*args, best)[2]
            abandoned += nit_pruned < nit
            if ok and (best == np.inf or ck.better(f, best)):
                best = f
    return abandoned


def test_abandoned_starts_never_change_the_answer():
    # the batch / single-target solver abandons a start whose path is estimated to end
    # above the best earlier start (PRUNE_SAFETY); the progress path runs every start to the
    # end and picks the best the same way (exhaustive): equal bit for bit on a seeded
    # sample in which starts are abandoned
    abandoned = 0
    for n, count in ((4, 24), (10, 10), (30, 4)):
        arm = Manipulator.symmetric(n)
        q0 = q0_for(n)
        T = far_targets(arm, q0, count, seed=100 + n)
        for name in EXACT:
            pruned = rd.ik(arm, T, q0, name)
            full = rd.ik(arm, T, q0, name, progress=lambda i, m, nit: None)
            np.testing.assert_array_equal(pruned.q, full.q)
            np.testing.assert_array_equal(pruned.objective_value, full.objective_value)
            abandoned += _abandoned_starts(arm, T, q0, name)
    assert abandoned > 0


def test_progress_exception_stops_the_solve():
    arm = Manipulator.symmetric(6)
    q0 = q0_for(6)
    T = far_targets(arm, q0, 3, seed=2)
    seen = []

    def stop(i, m, nit):
        seen.append(i)
        if i == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        rd.ik(arm, T, q0, "min-norm", progress=stop)
    assert seen == [0, 1, 2]


def test_optimum_on_a_joint_limit_is_returned_limit_margin_inside():
    # the target p(q) with q1 0.05 rad beyond its limit: reachable only in a thin sliver
    # around q1 = q_lim (the reference's grid has no point there), so every optimum sits on
    # the limit, LIMIT_MARGIN inside, with the limit's multiplier of the right sign (FD KKT)
    arm = Manipulator.symmetric(4)
    lim = arm.joint_limits
    q0 = np.array([0.9 * lim[0], 0.1, 0.1, 0.1])
    T = kin.endpoint(arm, np.array([lim[0] + 0.05, 0.3, 0.3, 0.0]))
    for name in EXACT:
        res = rd.ik(arm, T, q0, name)
        check_solution(arm, res, T, q0, name)
        gap = lim[0] - res.q[0]
        assert 0.5 * rd.LIMIT_MARGIN <= gap <= 2 * rd.LIMIT_MARGIN
    # elsewhere the optimum leaves the limit alone and equals the reference's
    for qt in ([lim[0] + 0.05, -0.2, 0.1, 0.1], [lim[0] + 0.1, -0.3, -0.2, 0.1]):
        T = kin.endpoint(arm, np.array(qt))
        for name in EXACT:
            res = rd.ik(arm, T, q0, name)
            check_solution(arm, res, T, q0, name)
            assert res.objective_value <= reference(arm, T, q0, name) * (1 + 1e-9)


def test_unequal_segments():
    segs = (
        Segment.symmetric(a=1.1, b=1.0, L0=0.7),
        Segment.symmetric(a=0.9, b=0.8, L0=0.6),
        Segment.symmetric(a=0.7, b=0.6, L0=0.5),
        Segment.symmetric(a=1.2, b=1.3, L0=0.9),
    )
    arm = Manipulator(segments=segs)
    q0 = np.array([0.2, -0.1, 0.3, 0.1])
    T = far_targets(arm, q0, 5, seed=5)
    for name in EXACT:
        res = rd.ik(arm, T, q0, name)
        check_solution(arm, res, T, q0, name)
        for i in range(len(T)):
            assert res.objective_value[i] <= reference(arm, T[i], q0, name) + 1e-9


@pytest.mark.parametrize("name", EXACT)
def test_n100_first_order_optimal(name):
    arm = Manipulator.symmetric(100)
    q0 = q0_for(100)
    T = far_targets(arm, q0, 2, seed=1)
    res = rd.ik(arm, T, q0, name)
    check_solution(arm, res, T, q0, name)


def test_statuses_unreachable_and_joint_limits():
    arm = Manipulator.symmetric(4)
    q0 = q0_for(4)
    assert rd.ik(arm, (arm.reach + 5.0, 0.0), q0, "min-norm").status == "unreachable"
    # inside the annulus (r_min = 0) but so close to joint 1 that the chain would have to
    # fold beyond its limits: the reference's dense scan finds no admissible point either
    for T in ((1.05, 0.0), (1.0, 0.3)):
        assert reference(arm, np.array(T), q0, "sum-abs") == np.inf
        for name in EXACT:
            res = rd.ik(arm, T, q0, name)
            assert res.status == "joint_limits" and np.all(np.isnan(res.q))


def _tie_abandoned_starts(arm, T, q0, name):
    """Starts the tie rule (``_chain_ik.TIE_DIST``) abandons: the start run with both rules
    against the best earlier certified point stops sooner than with the estimate rule alone
    (``_run_start``, the tie rule off), replaying the solver's order of starts."""
    from dualtriangle import _chain_ik as ck

    code = ck.OBJECTIVE_CODES[name]
    l, b0, qmax, lim = rd._chain_arrays(arm)
    q0c = np.ascontiguousarray(q0, dtype=float)
    starts = np.empty((ck.N_STARTS, arm.n))
    valid = np.empty(ck.N_STARTS, dtype=bool)
    q = np.empty(arm.n)
    q_tie = np.empty(arm.n)
    abandoned = 0
    for target in np.atleast_2d(T) / arm.length_scale:
        ck.target_starts(code, l, b0, qmax, q0c, target, starts, valid)
        best, q_best = np.inf, np.empty(0)
        for k in np.flatnonzero(valid):
            args = (code, l, b0, qmax, lim, q0c, target, starts[k], rd.REACH_TOL)
            ok, f, nit = ck._run_start(*args, q, best)
            nit_tie = ck._run_start_near(*args, q_tie, best, q_best)[2]
            abandoned += nit_tie < nit
            if ok and (best == np.inf or ck.better(f, best)):
                best, q_best = f, q.copy()
    return abandoned


def test_starts_abandoned_as_ties_never_change_the_answer():
    # the second rule (TIE_EPS, TIE_DIST): a start whose late path comes within TIE_DIST of
    # the best earlier optimum is abandoned as a tie. Against the exhaustive answer (the
    # progress path: every start to the end, neither rule) bit for bit on a seeded sample in
    # which many starts are abandoned that way, and on the targets of
    # test_far_targets_match_the_independent_reference_n4_to_n6 (n = 4, 5) against the
    # independent dense-scan reference
    abandoned = 0
    cases = [(n, far_targets(Manipulator.symmetric(n), q0_for(n), 5, seed=n)) for n in (4, 5)]
    for n, count in ((4, 8), (7, 8), (10, 6)):
        cases.append((n, far_targets(Manipulator.symmetric(n), q0_for(n), count, seed=300 + n)))
    for j, (n, T) in enumerate(cases):
        arm = Manipulator.symmetric(n)
        q0 = q0_for(n)
        for name in EXACT:
            fast = rd.ik(arm, T, q0, name)
            full = rd.ik(arm, T, q0, name, progress=lambda i, m, nit: None)
            np.testing.assert_array_equal(fast.q, full.q)
            np.testing.assert_array_equal(fast.objective_value, full.objective_value)
            tied = _tie_abandoned_starts(arm, T, q0, name)
            abandoned += tied
            if j < 2 and tied:
                for i in range(len(T)):
                    ref = reference(arm, T[i], q0, name)
                    assert fast.objective_value[i] <= ref + 1e-9 * (1 + ref)
    assert abandoned >= 50


def test_min_norm_projection_lands_on_the_target():
    # the min-norm line search's projection (_chain_ik._project): from points moved off
    # p = T (n = 30 and 100, random bends of 0.01-0.03 rad per joint, 0.1-15 b from T), up
    # to PROJECT_ITER Newton steps with the Jacobian at the trial point, accepted only where
    # the merit F_eps + nu |p - T| with nu = 1e4 is at most F_eps + 1: the end-point, by the
    # independent forward kinematics, within 1e-4 b of T (up to five orders of magnitude
    # closer in at most three steps: Newton's quadratic rate), and the point inside the bounds
    from dualtriangle import _chain_ik as ck
    from dualtriangle import presets

    rng = np.random.default_rng(11)
    gaps = []
    for n in (30, 100):
        arm = presets.paper_arm(n)
        l, b0, qmax, _lim = rd._chain_arrays(arm)
        q0 = q0_for(n)
        for _ in range(10):
            q = rng.uniform(-0.5, 0.5, n) * qmax
            T = kin.endpoint(arm, q) / arm.length_scale
            qt = q + rng.uniform(-1.0, 1.0, n) * rng.uniform(0.01, 0.03)
            sx = np.empty(n)
            sy = np.empty(n)
            px, py = ck._chain(l, b0, qt, sx, sy)
            gaps.append(np.hypot(px - T[0], py - T[1]))
            eps = 1e-4
            f = ck._barrier_value(ck.MIN_NORM, qt, 0.0, q0, qmax, eps)
            ok, px, py, f = ck._project(
                l, b0, qmax, q0, T, eps, qt, sx, sy, px, py, f, 1e4, f + 1.0
            )
            assert ok
            p = kin.endpoint(arm, qt) / arm.length_scale
            assert np.hypot(*(p - T)) <= 1e-4
            np.testing.assert_allclose([px, py], p, rtol=0, atol=1e-12)
            assert np.all(np.abs(qt) < qmax)
            assert f == ck._barrier_value(ck.MIN_NORM, qt, 0.0, q0, qmax, eps)
    assert min(gaps) > 0.1 and max(gaps) > 3.0
