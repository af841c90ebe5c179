"""What every pipeline result says about its target, paths solved row by row, progress of the
n >= 4 solver, bounded inputs, and numerical trouble that must end as a status.

Distances to the target are recomputed here from eq. (6) written out by hand; magnitudes are
checked against the ranges written in docs/conventions.md (1e-6 .. 1e6 of the arm's own b and
k b).
"""

import math

import numpy as np
import pytest

from dualtriangle import DualTriangleError, Manipulator, Segment
from dualtriangle import kinematics as kin
from dualtriangle import redundancy as rd
from dualtriangle.pipeline import line_path, solve, solve_path

PAPER = Manipulator.symmetric(3)  # a/b = 1.1, L0/b = 0.7, b = k = 1
Q0 = (-0.1, 0.1, 0.1)  # the paper's initial configuration
EXACT = ("sum-abs", "max-abs", "min-norm")


def fk_by_hand(q, b=1.0):
    """Eq. (6) for three equal segments: x = b + 2bC1 + 2bC12 + bC123, y = 2bS1 + ..."""
    q1, q2, q3 = np.moveaxis(np.asarray(q, dtype=float), -1, 0)
    x = b + 2 * b * np.cos(q1) + 2 * b * np.cos(q1 + q2) + b * np.cos(q1 + q2 + q3)
    y = 2 * b * np.sin(q1) + 2 * b * np.sin(q1 + q2) + b * np.sin(q1 + q2 + q3)
    return np.stack([x, y], axis=-1)


def miss_by_hand(q, target, b=1.0):
    d = fk_by_hand(q, b) - np.asarray(target, dtype=float)
    return np.sqrt(d[..., 0] ** 2 + d[..., 1] ** 2)


# --------------------------------------------------------------------------------------
# target_error


def test_linearized_step_is_ok_and_says_how_far_it_lands():
    target = (5.9, 0.2)
    sol = solve(PAPER, target, objective="linearized", q0=Q0)
    assert sol.status == "ok" and sol.success  # the paper's method stays ok
    assert isinstance(sol.target_error, float)
    by_hand = float(miss_by_hand(sol.q, target))
    assert sol.target_error == pytest.approx(by_hand, rel=1e-12)
    assert 0.15 < by_hand < 0.16  # the first-order step lands about 0.15 b away
    # endpoint_error keeps its meaning: the simulated end-point vs where q puts it
    assert sol.simulated.endpoint_error < 1e-9
    assert np.hypot(*(sol.simulated.endpoint - fk_by_hand(sol.q))) < 1e-9
    # the same step, by eq. (16) from q0 (independent of the pipeline), lands there too
    dq = rd.linearized_step(PAPER, Q0, target)
    assert float(miss_by_hand(np.asarray(Q0) + dq, target)) == pytest.approx(by_hand, rel=1e-9)


@pytest.mark.parametrize("b", [1.0, 1e-3])
@pytest.mark.parametrize("objective", EXACT)
def test_exact_objectives_are_on_the_target(objective, b):
    arm = Manipulator.symmetric(3, a=1.1 * b, b=b, k=1.0, L0=0.7 * b)
    rng = np.random.default_rng(11)
    targets = fk_by_hand(rng.uniform(-0.6, 0.6, (6, 3)), b)
    one = solve(arm, targets[0], q0=Q0, objective=objective, simulate=False)
    assert isinstance(one.target_error, float) and one.target_error <= 1e-12 * b
    batch = solve(arm, targets, q0=Q0, objective=objective, simulate=False)
    assert batch.target_error.shape == (6,)
    ok = batch.success
    assert ok.sum() >= 4
    assert np.all(batch.target_error[ok] <= 1e-12 * b)
    np.testing.assert_allclose(
        batch.target_error[ok], miss_by_hand(batch.q[ok], targets[ok], b), rtol=0, atol=1e-14 * b
    )


def test_target_error_is_nan_without_a_configuration():
    # unreachable (no q), joint limits (no q), eq. (2) failing (nothing computed), and a
    # failure after the configuration (rest lengths), which has q and so a target error
    targets = np.array([(9.0, 0.0), (1.5, 0.0), (5.0, 1.0)])
    F = np.array([(0.0, 0.0), (0.0, 0.0), (0.0, -3.0)])
    sol = solve(PAPER, targets, F, q0=Q0)
    assert list(sol.status) == ["unreachable", "joint_limits", "nonpositive_rest_length"]
    assert np.isnan(sol.target_error[0]) and np.isnan(sol.target_error[1])
    assert sol.target_error[2] <= 1e-12
    bad = solve(Manipulator.symmetric(3, a=0.5, L0=1.0), (5.0, 1.0))
    assert bad.status == "unstable_parameters" and math.isnan(bad.target_error)


def test_ik_target_error():
    target = np.array([[5.9, 0.2], [9.0, 0.0], [4.0, 2.0]])
    lin = rd.ik(PAPER, target, Q0, "linearized")
    assert lin.target_error.shape == (3,)
    np.testing.assert_allclose(
        lin.target_error[[0, 2]], miss_by_hand(lin.q[[0, 2]], target[[0, 2]])
    )
    assert np.isnan(lin.target_error[1])  # unreachable: no q
    for name in EXACT:
        res = rd.ik(PAPER, target[2], Q0, name)
        assert isinstance(res.target_error, float) and res.target_error <= 1e-12
        assert res.target_error == pytest.approx(float(miss_by_hand(res.q, target[2])), abs=1e-15)
    # the step that lands beyond the limits keeps its q, hence its target error
    far = rd.ik(PAPER, (1.5, 3.0), (0.3, 0.4, 0.5), "linearized")
    assert far.status == "joint_limits" and np.all(np.isfinite(far.q))
    assert far.target_error == pytest.approx(float(miss_by_hand(far.q, (1.5, 3.0))), rel=1e-12)


def test_path_target_error_and_endpoint_rows():
    targets = line_path((5.9, 0.2), (5.6, 0.8), 4)
    res = solve_path(PAPER, targets, q0=Q0, objective="linearized")
    assert res.target_error.shape == (4,) and res.endpoint.shape == (4, 2)
    ok = res.success
    assert ok.all(), res.message
    np.testing.assert_allclose(res.endpoint, fk_by_hand(res.q), atol=1e-13)
    np.testing.assert_allclose(res.target_error, miss_by_hand(res.q, targets), rtol=1e-12)
    assert res.target_error[0] > 0.1  # the first step from Q0 is the 0.15 b one
    exact = solve_path(PAPER, np.r_[targets, [(9.0, 0.0)]], q0=Q0)
    assert np.all(exact.target_error[:4] <= 1e-12) and np.isnan(exact.target_error[4])


# --------------------------------------------------------------------------------------
# solve_path(on_waypoint=)


def test_on_waypoint_sees_every_row_in_order_before_the_next_is_solved():
    targets = line_path((5.5, 0.5), (4.5, 2.0), 5)
    events = []
    res = solve_path(
        PAPER,
        targets,
        (0.02, -0.05),
        q0=Q0,
        progress=lambda i, n: events.append(("progress", i)),
        on_waypoint=lambda k, sol: events.append(("row", k, sol)),
    )
    rows = [e for e in events if e[0] == "row"]
    assert [e[1] for e in rows] == list(range(5))
    # called once per waypoint, each right after it is solved: before the progress call of
    # the same waypoint and before the next waypoint
    assert [e[:2] for e in events] == [x for k in range(5) for x in (("row", k), ("progress", k))]
    for _, k, sol in rows:
        assert sol.status == res.status[k]
        assert np.array_equal(sol.q, res.q[k]) and np.array_equal(
            sol.rest_lengths, res.rest_lengths[k]
        )
        assert sol.target_error == res.target_error[k]
        assert sol.simulated.endpoint_error == res.endpoint_error[k]
        assert np.array_equal(sol.endpoint, res.endpoint[k])
    # each row is what solve gives from that waypoint's start (res.q0[k])
    k = 3
    again = solve(PAPER, targets[k], (0.02, -0.05), q0=res.q0[k])
    assert np.array_equal(again.q, rows[k][2].q)


@pytest.mark.parametrize("exc", [KeyboardInterrupt, RuntimeError])
def test_an_exception_in_on_waypoint_stops_the_path(exc):
    targets = line_path((5.5, 0.5), (4.5, 2.0), 6)
    seen, progressed = [], []

    def on_waypoint(k, sol):
        seen.append(k)
        if k == 2:
            raise exc("stop")

    with pytest.raises(exc):
        solve_path(
            PAPER,
            targets,
            q0=Q0,
            on_waypoint=on_waypoint,
            progress=lambda i, n: progressed.append(i),
        )
    assert seen == [0, 1, 2] and progressed == [0, 1]  # nothing after waypoint 2


def test_on_waypoint_must_be_callable():
    with pytest.raises(DualTriangleError) as e:
        solve_path(PAPER, [(5.0, 1.0)], on_waypoint="rows.csv")
    assert e.value.code == "invalid_parameters" and "on_waypoint" in e.value.message


# --------------------------------------------------------------------------------------
# ik(progress=) for n >= 4


def test_ik_progress_counts_slsqp_iterations_per_start():
    arm = Manipulator.symmetric(4)
    rng = np.random.default_rng(3)
    q0 = rng.uniform(-0.5, 0.5, 4)
    T = kin.endpoint(arm, rng.uniform(-1, 1, 4) * arm.joint_limits * 0.9)
    calls = []
    res = rd.ik(arm, T, q0, "min-norm", progress=lambda *a: calls.append(a))
    quiet = rd.ik(arm, T, q0, "min-norm")
    assert res.status == "ok" and np.array_equal(res.q, quiet.q)  # an observer only
    assert calls and all(isinstance(v, int) for c in calls for v in c)
    n_starts = calls[0][1]
    assert all(c[1] == n_starts for c in calls) and n_starts >= 2
    starts = [c[0] for c in calls]
    assert starts == sorted(starts) and set(starts) == set(range(n_starts))
    for s in range(n_starts):
        nit = [c[2] for c in calls if c[0] == s]
        # one call per iteration (1, 2, ...), then once more when the start ends
        body, last = nit[:-1], nit[-1]
        assert body == list(range(1, len(body) + 1)) and last >= len(body)
    # a batch counts its starts over the whole batch
    calls.clear()
    T2 = np.array([T, kin.endpoint(arm, 0.5 * q0)])
    rd.ik(arm, T2, q0, "sum-abs", progress=lambda *a: calls.append(a))
    assert {c[1] for c in calls} == {2 * n_starts}
    assert {c[0] for c in calls} == set(range(2 * n_starts))


def test_ik_progress_is_never_called_for_n_up_to_3_and_stops_on_an_exception():
    calls = []
    for arm in (Manipulator.symmetric(1), Manipulator.symmetric(2), PAPER):
        T = kin.endpoint(arm, np.full(arm.n, 0.3))
        for name in rd.OBJECTIVES:
            rd.ik(arm, T, np.full(arm.n, 0.2), name, progress=lambda *a: calls.append(a))
    assert calls == []
    arm = Manipulator.symmetric(4)

    def stop(i, m, nit):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        rd.ik(arm, kin.endpoint(arm, np.full(4, 0.3)), np.zeros(4), "min-norm", progress=stop)


def test_ik_progress_must_be_callable():
    with pytest.raises(DualTriangleError) as e:
        rd.ik(PAPER, (5.0, 1.0), Q0, progress=True)
    assert e.value.code == "invalid_parameters" and "progress" in e.value.message


# --------------------------------------------------------------------------------------
# bounded inputs


def _raises_range(call, name):
    with pytest.raises(DualTriangleError) as e:
        call()
    assert e.value.code == "invalid_parameters"
    assert name in e.value.message and "1e-06 .. 1e+06" in e.value.message
    return e.value.message


def test_huge_target_and_force_are_refused_before_any_computation():
    # an arm failing eq. (2) would otherwise be reported as unstable_parameters without
    # computing anything: the range check comes before even that
    bad = Manipulator.symmetric(3, a=0.5, L0=1.0)
    for arm in (PAPER, bad):
        msg = _raises_range(lambda arm=arm: solve(arm, (1e300, 0.0)), "target")
        assert "|target| = 1e+300" in msg  # the user's magnitude, not an overflowed norm
        _raises_range(lambda arm=arm: solve(arm, (5.0, 1.0), force=(1e308, 0.0)), "force")
        _raises_range(lambda arm=arm: rd.ik(arm, (1e300, 0.0)), "target")
    _raises_range(lambda: rd.linearized_step(PAPER, Q0, (0.0, 1e300)), "target")
    # a path refuses before its first waypoint is solved
    seen = []
    for kwargs in ({"targets": [(5.0, 1.0), (1e300, 0.0)]}, {"force": [(0, 0), (1e308, 0.0)]}):
        args = {"targets": [(5.0, 1.0), (4.0, 2.0)], "force": (0.0, 0.0), **kwargs}
        _raises_range(
            lambda args=args: solve_path(
                PAPER, args["targets"], args["force"], on_waypoint=lambda k, s: seen.append(k)
            ),
            "targets" if "targets" in kwargs else "force",
        )
    assert seen == []
    # the n >= 4 solver does not start either
    calls = []
    arm4 = Manipulator.symmetric(4)
    _raises_range(lambda: rd.ik(arm4, [(5.0, 1.0), (1e300, 0.0)], progress=calls.append), "target")
    assert calls == []


def test_the_ranges_are_in_the_arms_own_units_ends_included():
    b, k = 1e-3, 1e-4  # force scale k b = 1e-7
    arm = Manipulator.symmetric(3, a=1.1 * b, b=b, k=k, L0=0.7 * b)
    # 0.5 is 0.5 k b for the paper's arm (computed: too much for its rest lengths), 5e6 k b
    # for this one (refused)
    assert solve(PAPER, (5.0, 1.0), (0.5, 0.0), q0=Q0).status == "nonpositive_rest_length"
    _raises_range(lambda: solve(arm, (5 * b, b), (0.5, 0.0), q0=Q0), "force")
    # ends included (|F| = 1e6 k b, 1e-6 k b; |target| = 1e6 b, 1e-6 b), zero accepted
    for F in [(1e6 * k * b, 0.0), (0.0, 1e-6 * k * b), (0.0, 0.0)]:
        sol = solve(arm, (5 * b, b), F, q0=Q0)
        assert sol.status == ("nonpositive_rest_length" if F[0] else "ok"), sol.message
    # 1e6 b is out of reach; 1e-6 b and the origin lie 1 b from joint 1, inside the reach
    # but only for joints beyond their limits
    for t, code in [((1e6 * b, 0.0), "unreachable"), ((0.0, 1e-6 * b), "joint_limits")]:
        assert solve(arm, t, q0=Q0).status == code
    assert solve(arm, (0.0, 0.0), q0=Q0).status == "joint_limits"
    # just outside
    _raises_range(lambda: solve(arm, (1.001e6 * b, 0.0)), "target")
    _raises_range(lambda: solve(arm, (0.999e-6 * b, 0.0)), "target")
    _raises_range(lambda: solve(arm, (5 * b, b), (0.0, 0.999e-6 * k * b)), "force")
    _raises_range(lambda: rd.ik(arm, (0.0, 0.5e-6 * b)), "target")


# --------------------------------------------------------------------------------------
# numerical trouble ends as a status


def test_control_law_breakdown_next_to_a_limit_is_a_status_not_an_error():
    # almost equal triangles (c1, c2 equal to 3e-16 relative): next to a joint limit a spring
    # length rounded to zero in the printed form of eq. (1) (NaN Delta, RuntimeWarnings). With
    # the lengths computed from the distance to the fold (segment.py, checked against mpmath
    # in test_segment.py) Delta is finite, and the true answer appears: the spring compressed
    # to almost nothing makes K hugely negative, so the loaded chain is unstable there.
    seg = Segment(a1=1.1, b1=1, a2=1.1000000000000003, b2=1, k1=1, k2=1, L0=2.5)
    arm = Manipulator((seg,) * 3)
    cases = [
        ((4.907416303221108, -1.4845233044860708), (0.07767747277249033, -0.13929332960279636)),
        ((-0.01047163756221181, 2.755765620489852), (-0.04247301712555463, -0.1011149921008371)),
    ]
    T = np.array([c[0] for c in cases])
    F = np.array([c[1] for c in cases])
    sol = solve(arm, T, F, q0=Q0, objective="sum-abs")
    # these optima lie on a joint limit (LIMIT_MARGIN inside)
    gap = np.min(arm.joint_limits - np.abs(sol.q), axis=1)
    assert np.all((gap > 0) & (gap < 1e-12))
    for i in range(len(T)):
        assert sol.status[i] == "unstable_configuration", sol.message
        assert np.all(np.isfinite(sol.delta[i])) and np.all(np.isfinite(sol.rest_lengths[i]))
        # the segment at its limit: K = -2.1216e9 k b^2 for the first target (60-digit mpmath
        # second derivative of the energy from the corner geometry gives -2121623439.32)
        assert sol.hessian_eigenvalues[i, 0] < -1e6
    one = solve(arm, T[0], F[0], q0=Q0, objective="sum-abs")
    assert one.status == sol.status[0]


def test_computed_rest_lengths_beyond_the_input_range_are_solved_not_refused():
    # L0 = 1e6 b is the end of the accepted range; the control law's L0 + Delta passes it. The
    # range is for what a user types: the pipeline's own rest lengths go on to the stability
    # check and the simulator, which confirms them.
    arm = Manipulator.symmetric(1, a=1e6, L0=1e6)
    sol = solve(arm, (1.9999999999999263, 3.8388879273025706e-07), (0.0, 1e6), objective="sum-abs")
    assert np.max(sol.rest_lengths) > 1e6
    assert sol.status == "ok", sol.message
    assert sol.simulated.endpoint_error <= 1e-8


def test_path_result_max_target_error_is_the_largest_over_solved_waypoints():
    # eq. (16)'s one step lands off its target; the largest miss over the solved waypoints,
    # recomputed here from the forward kinematics of each waypoint's q
    arm = Manipulator.symmetric(3)
    targets = line_path((5.9, 0.2), (5.0, 1.5), 6)
    res = solve_path(arm, targets, q0=Q0, objective="linearized", simulate=False)
    ok = np.asarray(res.success, dtype=bool)
    assert ok.any()
    miss = np.hypot(*(kin.endpoint(arm, res.q[ok]) - targets[ok]).T)
    assert res.max_target_error == pytest.approx(miss.max(), rel=1e-12)
    assert res.max_target_error > 1e-3  # the linearised step really misses
