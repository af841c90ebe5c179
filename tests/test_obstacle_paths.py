"""Collision-free paths among obstacles (issue 12, obstacle_paths.plan_path).

Every expectation is derived independently of the planner: dense interpolation of the swept
motion with obstacles.obstacle_distances / self_distance (not the planner's conservative
advancement), a brute-force dynamic programme over an independent sampling of the solution
set (kinematics.ik_given_q1 on a q1 grid), the simulator released from the previous waypoint,
the pipeline's own per-waypoint path for the contrast.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dualtriangle import (
    constraints as C,
)
from dualtriangle import (
    kinematics,
    loads,
    obstacle_paths,
    pipeline,
    presets,
    redundancy,
    statics,
    transition,
)
from dualtriangle import obstacles as ob
from dualtriangle.errors import DualTriangleError

ARM = presets.paper_arm()
Q0 = np.array(presets.Q0)
CLEARANCE = 0.02
#: A few circles between the arm and its targets (the end-point moves down and in).
SCENE = (
    ob.Circle([2.8, -3.0], 0.33),
    ob.Circle([2.55, 2.25], 0.2),
    ob.Circle([4.75, -2.85], 0.25),
)
TARGETS = pipeline.line_path([5.9, -0.1], [5.0, -2.0], 8)
FORCE = np.zeros(2)
DENSE = 200


def dense_motion(qa, qb, k=DENSE):
    t = np.linspace(0.0, 1.0, k)[:, None]
    return qa + t * (qb - qa)


def dense_distance(qa, qb, obstacles, k=DENSE):
    """Smallest obstacle distance and self distance over k points of the straight motion."""
    Q = dense_motion(qa, qb, k)
    return (
        float(ob.obstacle_distances(ARM, Q, obstacles).min()),
        float(ob.self_distance(ARM, Q).min()),
    )


@pytest.fixture(scope="module")
def cons():
    return C.Constraints.make(ARM, obstacles=SCENE, clearance=CLEARANCE)


@pytest.fixture(scope="module")
def planned(cons):
    return obstacle_paths.plan_path(ARM, TARGETS, FORCE, Q0, "min-norm", cons)


def test_least_motion_path_collides_between_waypoints():
    """The pipeline's per-waypoint path: every waypoint collision-free, the motion not."""
    r = pipeline.solve_path(
        ARM, TARGETS, FORCE, q0=Q0, objective="min-norm", feasible=True, obstacles=SCENE,
        clearance=CLEARANCE,
    )  # fmt: skip
    assert all(str(s) == "ok" for s in r.status)
    qs = np.vstack([Q0, r.q])
    worst = min(dense_distance(qs[k], qs[k + 1], SCENE)[0] for k in range(len(TARGETS)))
    assert worst < -0.1  # a real penetration, not only the clearance violated


def test_waypoints_reach_and_are_feasible(planned, cons):
    assert planned.success, planned.messages
    err = np.hypot(*(kinematics.endpoint(ARM, planned.q) - TARGETS).T)
    assert np.all(err <= 1e-12 * ARM.length_scale)
    g, _ = C.constraint_values(ARM, planned.q, FORCE, cons)
    assert np.all(C.feasible_mask(g, C.layout(ARM, cons)))
    # the distances by the batch function (not the compiled per-q one of the constraints)
    assert np.all(ob.obstacle_distances(ARM, planned.q, SCENE) > CLEARANCE)
    assert np.all(ob.self_distance(ARM, planned.q) > 0.0)


def test_swept_motion_collision_free_by_dense_interpolation(planned, cons):
    qs = np.vstack([Q0, planned.q])
    lay = C.layout(ARM, cons)
    smallest = math.inf
    for k in range(len(TARGETS)):
        d_obs, d_self = dense_distance(qs[k], qs[k + 1], SCENE)
        # the guarantee: every point keeps more than clearance - missed (= clearance / 2)
        assert d_obs > CLEARANCE - planned.missed
        assert d_self > 0.0
        smallest = min(smallest, d_obs)
        # every other constraint along the motion (dense points)
        g, _ = C.constraint_values(ARM, dense_motion(qs[k], qs[k + 1]), FORCE, cons)
        phys = np.ones(g.shape[-1], dtype=bool)
        phys[11 * ARM.n + 2 :] = False  # obstacles checked above, through the other function
        assert np.all(np.where(lay.strict[phys], g[:, phys] > 0, g[:, phys] >= 0))
    # the reported clearance along the motion is what the dense check sees, to the resolution
    assert planned.min_distance >= smallest - 1e-12
    assert planned.min_distance <= smallest + 2 * planned.missed
    assert planned.missed < CLEARANCE


def test_cost_is_the_sum_of_the_steps(planned):
    qs = np.vstack([Q0, planned.q])
    steps = [np.sum((qs[k + 1] - qs[k]) ** 2) for k in range(len(TARGETS))]
    assert planned.step_cost == pytest.approx(steps, rel=1e-14, abs=1e-16)
    assert planned.cost == pytest.approx(sum(steps), rel=1e-14)
    jumps = np.max(np.abs(np.diff(qs, axis=0)), axis=1)
    assert np.array_equal(planned.long_step, jumps > 0.1)


def _brute_layers(cons, q1_count=36):
    """Feasible configurations of every target from a q1 grid (ik_given_q1, both branches)."""
    lim = ARM.joint_limits[0]
    q1 = np.linspace(-lim, lim, q1_count + 2)[1:-1]
    lay = C.layout(ARM, cons)
    layers = []
    for t in TARGETS:
        Q = []
        for branch in (1.0, -1.0):
            q, res = kinematics.ik_given_q1(ARM, np.broadcast_to(t, (len(q1), 2)), q1, branch)
            Q.append(q[res == 0.0])
        Q = np.concatenate(Q)
        Q = Q[np.hypot(*(kinematics.endpoint(ARM, Q) - t).T) <= 1e-12]
        g, _ = C.constraint_values(ARM, Q, FORCE, cons)
        layers.append(Q[C.feasible_mask(g, lay)])
    return layers


def _brute_edge_ok(qa, qb, cons, k=100):
    Q = dense_motion(qa, qb, k)
    if ob.obstacle_distances(ARM, Q, SCENE).min() <= CLEARANCE:
        return False
    if ob.self_distance(ARM, Q).min() <= 0.0:
        return False
    g, _ = C.constraint_values(ARM, Q, FORCE, cons)
    return bool(np.all(C.feasible_mask(g, C.layout(ARM, cons))))


def test_cost_no_worse_than_brute_force_dp(planned, cons):
    layers = _brute_layers(cons)
    assert all(len(L) for L in layers)
    D = np.zeros(1)
    prev = Q0[None]
    for Q in layers:
        cost = np.sum((Q[None, :, :] - prev[:, None, :]) ** 2, axis=-1)
        total = D[:, None] + cost
        newD = np.full(len(Q), np.inf)
        for b in range(len(Q)):
            for a in np.argsort(total[:, b]):  # exact: the cheapest allowed predecessor
                if not math.isfinite(total[a, b]):
                    break
                if _brute_edge_ok(prev[a], Q[b], cons):
                    newD[b] = total[a, b]
                    break
        D, prev = newD, Q
    brute = float(np.min(D))
    assert math.isfinite(brute)
    assert planned.cost <= brute + 1e-9
    # and far below the per-waypoint greedy chain (whose motion collides)
    assert not planned.greedy_motion_ok
    assert planned.cost < planned.greedy_cost


def test_every_waypoint_confirmed_by_the_simulator(planned):
    qp = Q0
    for k in range(len(TARGETS)):
        q = planned.q[k]
        ctrl = loads.control_inputs(ARM, q, loads.joint_torques(ARM, q, FORCE))
        sim = statics.simulate(ARM, ctrl.rest_lengths, FORCE, q_start=qp)
        assert sim.success
        assert np.hypot(*(sim.endpoint - TARGETS[k])) <= 1e-8
        qp = q
    err = obstacle_paths.confirm(ARM, planned, FORCE, Q0)
    assert np.all(err <= 1e-8)


# a wall of circles at x = 4 with one gap around y = 0 (the arm's triangles are 2.2 b wide)
WALL = tuple(ob.Circle([4.0, s * y], 0.55) for s in (1.0, -1.0) for y in (1.95, 3.0, 4.05))


def test_target_reachable_only_through_the_gap_is_found():
    target = np.array([5.0, -1.2])
    cons = C.Constraints.make(ARM, obstacles=WALL, clearance=CLEARANCE)
    # the scene forces the gap: every collision-free configuration reaching the target
    # crosses x = 4 through it (dense sampling of the solution set, independent of the planner)
    lim = ARM.joint_limits[0]
    q1 = np.linspace(-lim, lim, 4001)[1:-1]
    free = []
    for branch in (1.0, -1.0):
        q, res = kinematics.ik_given_q1(ARM, np.broadcast_to(target, (len(q1), 2)), q1, branch)
        q = q[(res == 0.0) & np.all(np.abs(q) < ARM.joint_limits, axis=1)]
        free.append(q[np.all(ob.obstacle_distances(ARM, q, WALL) > CLEARANCE, axis=1)])
    free = np.concatenate(free)
    assert len(free)
    P = kinematics.joint_positions(ARM, free)
    P = np.concatenate([P, kinematics.endpoint(ARM, free)[:, None, :]], axis=1)
    x, y = P[..., 0], P[..., 1]
    cross = (x[:, :-1] - 4.0) * (x[:, 1:] - 4.0) <= 0.0
    yc = y[:, :-1] + (4.0 - x[:, :-1]) / (x[:, 1:] - x[:, :-1] + 1e-300) * (y[:, 1:] - y[:, :-1])
    assert np.all(np.abs(yc[cross]) < 1.4)
    # the unconstrained least-motion configuration hits the wall
    q_free = redundancy.ik(ARM, target, Q0, "min-norm").q
    assert ob.obstacle_distances(ARM, q_free, WALL).min() < 0.0
    path = obstacle_paths.plan_path(
        ARM, pipeline.line_path([5.9, -0.1], target, 6), FORCE, Q0, "min-norm", cons
    )
    assert path.success, path.messages
    assert np.hypot(*(kinematics.endpoint(ARM, path.q[-1]) - target)) <= 1e-12
    qs = np.vstack([Q0, path.q])
    for k in range(len(qs) - 1):
        d_obs, d_self = dense_distance(qs[k], qs[k + 1], WALL)
        assert d_obs > CLEARANCE - path.missed and d_self > 0.0


def test_enclosed_target_is_collision():
    target = np.array([4.5, 1.5])
    cons = C.Constraints.make(ARM, obstacles=(ob.Circle(target, 0.3),), clearance=CLEARANCE)
    path = obstacle_paths.plan_path(
        ARM, np.array([[5.9, 0.2], target, [5.9, 0.2]]), FORCE, Q0, "min-norm", cons
    )
    assert path.status == ("ok", "collision", "ok")
    assert "obstacle:1" in path.messages[1]
    assert np.all(np.isnan(path.q[1]))
    # the third waypoint is planned from the first
    assert path.step_cost[2] == pytest.approx(np.sum((path.q[2] - path.q[0]) ** 2), rel=1e-14)


def test_lever_arm_bound_holds():
    """Every outline point moves at most sum_i R_i |dq_i| (random small motions)."""
    R = obstacle_paths.lever_arms(ARM)
    corner = math.hypot(presets.A, presets.B)
    # joint 1 -> joint 3: l1 + l2 = 4 b; joint 2 -> joint 3: l2 = 2 b; then a triangle corner
    assert R == pytest.approx([4.0 + corner, 2.0 + corner, corner], rel=1e-15)
    rng = np.random.default_rng(3)
    q = rng.uniform(-1.2, 1.2, (2000, 3))
    dq = rng.uniform(-1e-3, 1e-3, (2000, 3))
    pa, _, _ = ob.arm_parts(ARM, q)
    pb, _, _ = ob.arm_parts(ARM, q + dq)
    moved = np.max(np.hypot(*(pb - pa).T), axis=(0, 1))
    assert np.all(moved <= np.abs(dq) @ R * (1 + 1e-9))
    step = 0.004
    assert obstacle_paths.missed_penetration(ARM, step) == pytest.approx(0.5 * step * R.sum())


def test_start_in_collision_and_bad_arms():
    cons = C.Constraints.make(ARM, obstacles=(ob.Circle([3.0, 0.0], 0.3),))
    path = obstacle_paths.plan_path(ARM, TARGETS[:2], FORCE, Q0, "min-norm", cons)
    assert path.status == ("start_infeasible",) * 2
    assert "obstacle:1" in path.messages[0]
    # n >= 4 is planned (tests below); constraints made for another arm, or n = 2, are refused
    with pytest.raises(DualTriangleError, match="made for an arm of 3 segments, not 4"):
        obstacle_paths.plan_path(
            presets.paper_arm(4), TARGETS, FORCE, np.zeros(4), "min-norm", cons
        )
    arm2 = presets.paper_arm(2)
    with pytest.raises(DualTriangleError, match="3 or more segments"):
        obstacle_paths.plan_path(arm2, TARGETS, FORCE, np.zeros(2), "min-norm")


def test_path_figure_and_clearance_profile(planned, tmp_path):
    s, d = obstacle_paths.clearance_profile(ARM, planned, SCENE, points=DENSE)
    assert s[0] == 0.0 and s[-1] == len(TARGETS)
    # the profile is the dense obstacle distance of every step (independently recomputed)
    qs = np.vstack([Q0, planned.q])
    mins = [dense_distance(qs[k], qs[k + 1], SCENE)[0] for k in range(len(TARGETS))]
    assert d.min() == pytest.approx(min(mins), abs=1e-15)
    assert d.min() > CLEARANCE - planned.missed
    out = obstacle_paths.path_figure(
        planned, ARM, SCENE, tmp_path / "f" / "path.png", clearance=CLEARANCE
    )
    assert out.stat().st_size > 10_000
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_check_motion_against_dense_interpolation():
    """Random motions among the wall's circles: allowed ones keep more than clearance - missed at
    2000 dense points; rejected ones really come within the clearance (or self-collide)."""
    cons = C.Constraints.make(ARM, obstacles=WALL, clearance=CLEARANCE, physical=False)
    step = 0.004
    missed = obstacle_paths.missed_penetration(ARM, step)
    rng = np.random.default_rng(5)
    lay = C.layout(ARM, cons)
    QA = rng.uniform(-1.3, 1.3, (4000, 3))
    g, _ = C.constraint_values(ARM, QA, FORCE, cons)
    Q = QA[C.feasible_mask(g, lay)][:200]
    QA, QB = Q[:100], Q[100:]  # independent feasible configurations: long motions
    ok = obstacle_paths.check_motion(ARM, QA, QB, [FORCE], cons, step)
    assert 10 <= ok.sum() <= len(ok) - 10  # both kinds occur
    for e in range(len(QA)):
        d_obs, d_self = dense_distance(QA[e], QB[e], WALL, k=2000)
        if ok[e]:
            assert d_obs > CLEARANCE - missed and d_self > -missed
        else:
            # the rejecting point was a real violation; 2000 points see it up to their spacing
            spacing = np.max(np.abs(QB[e] - QA[e])) / 1999 * obstacle_paths.lever_arms(ARM).sum()
            assert d_obs <= CLEARANCE + spacing or d_self <= spacing


def test_solve_path_plan_is_the_planned_path_confirmed(planned):
    # solve_path(plan=True): the planned configurations, then the pipeline's control inputs,
    # checks and simulator release from the previous waypoint; the plan's guarantee carried
    res = pipeline.solve_path(
        ARM,
        TARGETS,
        FORCE,
        q0=Q0,
        objective="min-norm",
        obstacles=SCENE,
        clearance=CLEARANCE,
        plan=True,
    )
    assert res.planned and res.all_success, res.summary
    np.testing.assert_array_equal(res.q, planned.q)
    assert res.plan_cost == planned.cost and res.plan_min_distance == planned.min_distance
    assert res.plan_min_distance - res.plan_missed_penetration > 0
    assert np.all(res.endpoint_error <= 1e-8)
    # the swept motion between the pipeline's waypoints, checked densely here as well
    qs = np.vstack([Q0, res.q])
    worst = min(dense_distance(qs[k], qs[k + 1], SCENE)[0] for k in range(len(TARGETS)))
    assert worst > 0
    with pytest.raises(DualTriangleError, match="plan=True needs obstacles"):
        pipeline.solve_path(ARM, TARGETS, FORCE, q0=Q0, plan=True)


# ---------------------------------------------------------------------------------------------
# n >= 4 (a 2-D solution set per target): the greedy chain, the previous layer projected, random
# samples; checked here as for n = 3, independently of the planner

ARM4 = presets.paper_arm(4)
Q04 = np.array([0.5, -0.3, -0.4, -0.3])
#: A circle the per-waypoint chain's motion cuts (and, for the contrast, a second one)
SCENE4 = (ob.Circle([6.5, -2.25], 0.25), ob.Circle([7.75, -0.25], 0.25))
TARGETS4 = pipeline.line_path(kinematics.endpoint(ARM4, Q04), [5.0, -2.5], 6)[1:]
DENSE_RAD = 1e-3


def dense_check4(qa, qb, obstacles):
    """Smallest obstacle and self distance on the straight motion, every 1e-3 rad at most."""
    pts = max(2, math.ceil(float(np.max(np.abs(qb - qa))) / DENSE_RAD) + 1)
    Q = qa + np.linspace(0.0, 1.0, pts)[:, None] * (qb - qa)
    return (
        float(ob.obstacle_distances(ARM4, Q, obstacles).min()),
        float(ob.self_distance(ARM4, Q).min()),
    )


@pytest.fixture(scope="module")
def cons4():
    return C.Constraints.make(ARM4, obstacles=SCENE4, clearance=CLEARANCE)


@pytest.fixture(scope="module")
def planned4(cons4):
    return obstacle_paths.plan_path(
        ARM4, TARGETS4, FORCE, Q04, "min-norm", cons4, samples=24, max_nodes=48
    )


def test_n4_per_waypoint_chain_cuts_an_obstacle_the_plan_does_not(planned4, cons4):
    # the pipeline's per-waypoint feasible chain: every waypoint collision-free, a motion not
    r = pipeline.solve_path(
        ARM4, TARGETS4, FORCE, q0=Q04, feasible=True, obstacles=SCENE4, clearance=CLEARANCE,
        simulate=False,
    )  # fmt: skip
    assert all(str(s) == "ok" for s in r.status)
    qs = np.vstack([Q04, r.q])
    assert min(dense_check4(qs[k], qs[k + 1], SCENE4)[0] for k in range(len(TARGETS4))) < 0.0
    # the planner's greedy chain is that chain (its motion check fails), the plan is free
    assert not planned4.greedy_motion_ok
    np.testing.assert_allclose(
        planned4.greedy_cost,
        np.sum(np.diff(qs, axis=0) ** 2),
        rtol=1e-9,
    )
    assert planned4.success, planned4.messages


def test_n4_target_reachable_only_through_the_gap_is_found():
    """The wall of circles at x = 4 with one gap: every collision-free configuration of the
    4-segment arm reaching the target crosses x = 4 through the gap (a dense grid of the free
    angles q1, q2, both elbows, independent of the planner), the least-motion configuration
    hits the wall, the per-waypoint chain comes within the clearance between waypoints, and
    the plan threads the gap with the guarantee (dense 1e-3 rad check)."""
    q0 = np.array([0.1, -0.1, -0.3, -0.3])
    target = np.array([6.5, -1.5])
    assert ob.obstacle_distances(ARM4, q0[None], WALL).min() > CLEARANCE
    lim = ARM4.joint_limits[0]
    grid = np.linspace(-lim, lim, 201)[1:-1]
    free_angles = np.array(np.meshgrid(grid, grid)).reshape(2, -1).T
    free = []
    for elbow in (1.0, -1.0):
        # the last two joints by eq. (7) for the two-link tail, written out here
        l = ARM4.link_lengths
        phi = np.cumsum(free_angles, axis=1)
        px = ARM4.base_offset + l[0] * np.cos(phi[:, 0]) + l[1] * np.cos(phi[:, 1])
        py = l[0] * np.sin(phi[:, 0]) + l[1] * np.sin(phi[:, 1])
        vx, vy = target[0] - px, target[1] - py
        c3 = (vx**2 + vy**2 - l[2] ** 2 - l[3] ** 2) / (2 * l[2] * l[3])
        ok = np.abs(c3) <= 1.0
        s3 = elbow * np.sqrt(1.0 - c3[ok] ** 2)
        q4 = np.arctan2(s3, c3[ok])
        q3 = np.arctan2(vy[ok], vx[ok]) - np.arctan2(l[3] * s3, l[2] + l[3] * c3[ok]) - phi[ok, 1]
        q3 = np.pi - np.mod(np.pi - q3, 2 * np.pi)
        q = np.column_stack([free_angles[ok], q3, q4])
        q = q[np.all(np.abs(q) < ARM4.joint_limits, axis=1)]
        assert np.abs(kinematics.endpoint(ARM4, q) - target).max() < 1e-9
        free.append(q[np.all(ob.obstacle_distances(ARM4, q, WALL) > CLEARANCE, axis=1)])
    free = np.concatenate(free)
    assert len(free) > 100
    P = np.concatenate(
        [kinematics.joint_positions(ARM4, free), kinematics.endpoint(ARM4, free)[:, None, :]],
        axis=1,
    )
    x, y = P[..., 0], P[..., 1]
    cross = (x[:, :-1] - 4.0) * (x[:, 1:] - 4.0) <= 0.0
    yc = y[:, :-1] + (4.0 - x[:, :-1]) / (x[:, 1:] - x[:, :-1] + 1e-300) * (y[:, 1:] - y[:, :-1])
    assert cross.any(axis=1).all() and np.all(np.abs(yc[cross]) < 1.4)
    q_free = redundancy.ik(ARM4, target, q0, "min-norm").q
    assert ob.obstacle_distances(ARM4, q_free[None], WALL).min() < 0.0
    targets = pipeline.line_path(kinematics.endpoint(ARM4, q0), target, 5)[1:]
    cons = C.Constraints.make(ARM4, obstacles=WALL, clearance=CLEARANCE)
    r = pipeline.solve_path(
        ARM4, targets, FORCE, q0=q0, feasible=True, obstacles=WALL, clearance=CLEARANCE,
        simulate=False,
    )  # fmt: skip
    qs = np.vstack([q0, r.q])
    assert min(dense_check4(qs[k], qs[k + 1], WALL)[0] for k in range(len(targets))) < CLEARANCE
    path = obstacle_paths.plan_path(
        ARM4, targets, FORCE, q0, "min-norm", cons, samples=24, max_nodes=48
    )
    assert path.success, path.messages
    assert not path.greedy_motion_ok
    assert np.hypot(*(kinematics.endpoint(ARM4, path.q[-1]) - target)) <= 1e-12
    qs = np.vstack([q0, path.q])
    for k in range(len(targets)):
        d_obs, d_self = dense_check4(qs[k], qs[k + 1], WALL)
        assert d_obs > CLEARANCE / 2 and d_self > 0.0


def test_n4_waypoints_reach_and_are_feasible(planned4, cons4):
    assert planned4.success, planned4.messages
    err = np.hypot(*(kinematics.endpoint(ARM4, planned4.q) - TARGETS4).T)
    assert np.all(err <= 1e-12 * ARM4.length_scale)
    g, _ = C.constraint_values(ARM4, planned4.q, FORCE, cons4)
    assert np.all(C.feasible_mask(g, C.layout(ARM4, cons4)))
    assert np.all(ob.obstacle_distances(ARM4, planned4.q, SCENE4) > CLEARANCE)
    assert np.all(ob.self_distance(ARM4, planned4.q) > 0.0)
    assert np.all(np.abs(planned4.q) < ARM4.joint_limits)


def test_n4_swept_motion_collision_free_by_dense_interpolation(planned4, cons4):
    qs = np.vstack([Q04, planned4.q])
    assert planned4.missed == pytest.approx(CLEARANCE / 2, rel=1e-12)
    lay = C.layout(ARM4, cons4)
    for k in range(len(TARGETS4)):
        d_obs, d_self = dense_check4(qs[k], qs[k + 1], SCENE4)
        assert d_obs > CLEARANCE / 2 and d_self > 0.0
        # the physical constraints along the motion too (dense points)
        pts = math.ceil(float(np.max(np.abs(qs[k + 1] - qs[k]))) / DENSE_RAD) + 1
        Q = qs[k] + np.linspace(0.0, 1.0, pts)[:, None] * (qs[k + 1] - qs[k])
        g, _ = C.constraint_values(ARM4, Q, FORCE, cons4)
        phys = np.ones(g.shape[-1], dtype=bool)
        phys[11 * ARM4.n + 2 :] = False
        assert np.all(np.where(lay.strict[phys], g[:, phys] > 0, g[:, phys] >= 0))


def test_n4_continuity_and_cost_as_reported(planned4):
    qs = np.vstack([Q04, planned4.q])
    steps = np.sum(np.diff(qs, axis=0) ** 2, axis=1)
    assert planned4.step_cost == pytest.approx(steps, rel=1e-14, abs=1e-16)
    assert planned4.cost == pytest.approx(steps.sum(), rel=1e-14)
    jumps = np.max(np.abs(np.diff(qs, axis=0)), axis=1)
    assert np.array_equal(planned4.long_step, jumps > 0.1)
    # the reported clearance is the smallest over the steps, and what the dense check sees up
    # to the two resolutions (Lipschitz: a dip of at most spacing * sum_i R_i / 2 between
    # points of either sampling)
    assert planned4.min_distance == np.min(planned4.step_distance)
    dense = min(dense_check4(qs[k], qs[k + 1], SCENE4)[0] for k in range(len(TARGETS4)))
    dense_missed = 0.5 * DENSE_RAD * obstacle_paths.lever_arms(ARM4).sum()
    assert dense - dense_missed <= planned4.min_distance <= dense + planned4.missed


def test_n4_cost_at_most_a_collision_free_greedy_chain():
    far = (ob.Circle([2.0, -3.0], 0.3),)  # away from the arm's whole motion
    cons = C.Constraints.make(ARM4, obstacles=far, clearance=CLEARANCE)
    path = obstacle_paths.plan_path(
        ARM4, TARGETS4, FORCE, Q04, "min-norm", cons, samples=16, max_nodes=32
    )
    assert path.success and path.greedy_motion_ok
    # the greedy chain independently: feasible.resolve from the previous greedy configuration,
    # its motion collision-free by the dense check
    from dualtriangle import feasible

    q, total = Q04, 0.0
    for t in TARGETS4:
        out = feasible.resolve(ARM4, t, FORCE, q, "min-norm", cons)
        assert out.found
        assert dense_check4(q, out.q, far)[0] > CLEARANCE
        total += float(np.sum((out.q - q) ** 2))
        q = out.q
    assert path.greedy_cost == pytest.approx(total, rel=1e-12)
    assert path.cost <= total * (1 + 1e-12)


def test_n4_every_waypoint_confirmed_by_the_simulator(planned4):
    qp = Q04
    for k in range(len(TARGETS4)):
        q = planned4.q[k]
        ctrl = loads.control_inputs(ARM4, q, loads.joint_torques(ARM4, q, FORCE))
        sim = statics.simulate(ARM4, ctrl.rest_lengths, FORCE, q_start=qp)
        assert sim.success
        assert np.hypot(*(sim.endpoint - TARGETS4[k])) <= 1e-8
        qp = q
    assert np.all(obstacle_paths.confirm(ARM4, planned4, FORCE, Q04) <= 1e-8)


def test_n4_lever_arm_bound_holds():
    """Every outline point moves at most sum_i R_i |dq_i| (n = 4, 5; random small motions)."""
    corner = math.hypot(presets.A, presets.B)
    for n in (4, 5):
        arm = presets.paper_arm(n)
        R = obstacle_paths.lever_arms(arm)
        links = arm.link_lengths
        expect = [float(np.sum(links[i : n - 1])) + corner for i in range(n)]
        assert R == pytest.approx(expect, rel=1e-15)
        rng = np.random.default_rng(n)
        q = rng.uniform(-1.2, 1.2, (2000, n))
        dq = rng.uniform(-1e-3, 1e-3, (2000, n))
        pa, _, _ = ob.arm_parts(arm, q)
        pb, _, _ = ob.arm_parts(arm, q + dq)
        moved = np.max(np.hypot(*(pb - pa).T), axis=(0, 1))
        assert np.all(moved <= np.abs(dq) @ R * (1 + 1e-9))


def test_n4_solve_path_plan_through_the_api(planned4):
    res = pipeline.solve_path(
        ARM4, TARGETS4, FORCE, q0=Q04, obstacles=SCENE4, clearance=CLEARANCE, plan=True
    )
    assert res.planned and res.all_success, res.summary
    assert np.all(res.endpoint_error <= 1e-8)
    qs = np.vstack([Q04, res.q])
    for k in range(len(TARGETS4)):
        d_obs, d_self = dense_check4(qs[k], qs[k + 1], SCENE4)
        assert d_obs > CLEARANCE / 2 and d_self > 0.0
    assert res.plan_min_distance - res.plan_missed_penetration > 0


# ---------------------------------------------------------------------------------------------
# quasi-static transitions inserted between planned waypoints (solve_path(..., plan=True,
# transition="quasistatic")): they command configurations on the same straight motion the plan
# checked


def test_quasistatic_transition_commands_lie_on_the_checked_motion(planned, cons):
    """Recompute every transition the pipeline inserts (a long step of the plan) with the
    plan's physical constraints: each commanded configuration is ``q_a + s (q_b - q_a)`` with s
    in [0, 1] (on the checked segment), keeps the clearance (dense distances at every commanded
    and every sub-sampled configuration), and the settled states stay so close to them
    (max_deviation times the lever arms) that the settled arm keeps clearance / 2."""
    assert planned.long_step.any()
    phys = C.Constraints.make(ARM)  # the plan's physical constraints (the defaults)
    R = obstacle_paths.lever_arms(ARM).sum()
    qs = np.vstack([Q0, planned.q])
    for k in np.flatnonzero(planned.long_step):
        qa, qb = qs[k], qs[k + 1]
        tr = transition.quasistatic(ARM, qa, qb, FORCE, constraints=phys)
        assert tr.success, tr.message
        s = np.asarray(tr.fractions)
        assert s[-1] == 1.0 and np.all(np.diff(s) > 0) and s[0] > 0
        # every configuration the transition commands or checks (SUBSAMPLES per step)
        edges = np.concatenate([[0.0], s])
        sub = (
            edges[:-1, None]
            + (edges[1:] - edges[:-1])[:, None]
            * np.arange(1, transition.SUBSAMPLES + 1)[None, :]
            / transition.SUBSAMPLES
        ).ravel()
        Q = qa + sub[:, None] * (qb - qa)
        assert np.all(ob.obstacle_distances(ARM, Q, SCENE) > CLEARANCE)
        assert np.all(ob.self_distance(ARM, Q) > 0.0)
        # the motion between them: the plan's dense guarantee (every 1e-3 rad here)
        pts = math.ceil(float(np.max(np.abs(qb - qa))) / 1e-3) + 1
        Qd = qa + np.linspace(0.0, 1.0, pts)[:, None] * (qb - qa)
        assert ob.obstacle_distances(ARM, Qd, SCENE).min() > CLEARANCE - planned.missed
        # settled states within max_deviation of the commanded ones: an outline point moves
        # at most max_deviation * sum_i R_i, well inside the margin
        assert tr.max_deviation * R < CLEARANCE / 2
        np.testing.assert_allclose(tr.q, qb, rtol=0, atol=1e-7)


def test_solve_path_plan_quasistatic_one_transition_per_long_step(planned):
    res = pipeline.solve_path(
        ARM, TARGETS, FORCE, q0=Q0, obstacles=SCENE, clearance=CLEARANCE, plan=True,
        transition="quasistatic",
    )  # fmt: skip
    assert res.planned and res.all_success, res.summary
    np.testing.assert_array_equal(res.q, planned.q)
    assert planned.long_step.any()
    assert res.n_transitions == int(planned.long_step.sum())
    assert np.array_equal(res.transition_steps > 0, planned.long_step)
    # the transitions the pipeline ran are the ones recomputed along the checked segments
    phys = C.Constraints.make(ARM)
    qs = np.vstack([Q0, planned.q])
    R = obstacle_paths.lever_arms(ARM).sum()
    for k in np.flatnonzero(planned.long_step):
        tr = transition.quasistatic(ARM, qs[k], qs[k + 1], FORCE, constraints=phys)
        assert res.transition_steps[k] == tr.steps
        assert res.transition_max_deviation[k] == tr.max_deviation
        assert res.transition_max_deviation[k] * R < CLEARANCE / 2
    assert np.all(np.isnan(res.transition_max_deviation[~planned.long_step]))
