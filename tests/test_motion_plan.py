"""Motion planning from q0 to a target end-point (issue 12, motion_plan.plan_motion).

Every expectation is derived independently of the planner: the swept motion is interpolated
densely (every 1e-3 rad of the largest joint) and evaluated with obstacles.obstacle_distances /
self_distance and constraints.constraint_values (not the planner's conservative advancement);
the no-obstacle optimum against a dense sampling of the solution set (kinematics.ik_given_q1 on
a q1 grid); the end-point by kinematics.endpoint; path lengths recomputed from the returned
configurations.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from dualtriangle import constraints as C
from dualtriangle import kinematics, motion_plan, presets
from dualtriangle import obstacles as ob
from dualtriangle.errors import DualTriangleError

ARM = presets.paper_arm()
Q0 = np.array(presets.Q0)
F = np.zeros(2)
CLEARANCE = 0.05
#: The follow-up paper's kind of scene (benchmarks/bench_obstacles.py): two circles between
#: the arm and its target; the direct move to the exact feasible optimum cuts the first.
TARGET = np.array([3.5, 3.0])
SCENE = (ob.Circle([5.2, 2.3], 0.3), ob.Circle([2.6, 3.9], 0.3))
#: A wall of three circles on the ray at 28 degrees from the base, from radius 6.16 out (beyond
#: the reach, 6 b): the whole arm crosses that ray on the way to TARGET, so the only way is
#: through the opening between the wall and the region swept near the base; GAP_PLUG (three
#: more circles from radius 4.165 in) closes it.
_RAY = np.array([math.cos(math.radians(28.0)), math.sin(math.radians(28.0))])
GAP = tuple(ob.Circle(_RAY * r, 0.35) for r in (6.16, 6.825, 7.49))
GAP_PLUG = tuple(ob.Circle(_RAY * r, 0.35) for r in (4.165, 4.83, 5.495))
DENSE_RAD = 1e-3
#: Largest penetration missed between dense points 1e-3 rad apart: 1e-3 * sum_i R_i / 2 with
#: R_i the links from joint i up to the last joint (l1 + l2 = 4 b, l2 = 2 b, 0 b) plus
#: the triangle-corner radius hypot(a, b) (hand count for the paper's arm).
DENSE_MISSED = 0.5 * DENSE_RAD * (4.0 + 2.0 + 0.0 + 3.0 * math.hypot(1.1, 1.0))


def norm(objective, d):
    d = np.atleast_2d(d)
    if objective == "sum-abs":
        return np.abs(d).sum(axis=1)
    if objective == "max-abs":
        return np.abs(d).max(axis=1)
    return np.sqrt((d * d).sum(axis=1))


def dense(q0, Q):
    """Every 1e-3 rad (largest joint) of the polyline q0, Q[0], Q[1], ... (ends included)."""
    pts = [q0[None]]
    prev = q0
    for q in Q:
        k = max(1, math.ceil(float(np.max(np.abs(q - prev))) / DENSE_RAD))
        t = np.arange(1, k + 1)[:, None] / k
        pts.append(prev + t * (q - prev))
        prev = q
    return np.concatenate(pts)


def dense_min(q0, Q, obstacles, arm=ARM):
    P = dense(q0, Q)
    d = ob.obstacle_distances(arm, P, obstacles).min() if obstacles else math.inf
    return float(d), float(ob.self_distance(arm, P).min())


def assert_valid(plan, c, q0=Q0, target=TARGET, arm=ARM):
    """The plan's promises, checked independently."""
    assert plan.success and plan.status == "ok" and plan.message == ""
    Q = plan.q
    assert Q.ndim == 2 and Q.shape[0] >= 1 and Q.shape[1] == arm.n
    steps = np.diff(np.vstack([q0, Q]), axis=0)
    assert np.max(np.abs(steps)) <= plan.max_step + 1e-12
    assert np.hypot(*(kinematics.endpoint(arm, Q[-1]) - target)) <= 1e-12
    np.testing.assert_allclose(plan.targets, kinematics.endpoint(arm, Q), atol=1e-14)
    # the path length recomputed from the configurations (collinear densification)
    assert plan.cost == pytest.approx(float(norm(plan.objective, steps).sum()), rel=1e-9)
    P = dense(q0, Q)
    if c.obstacles:
        assert ob.obstacle_distances(arm, P, c.obstacles).min() > c.clearance / 2
        assert ob.self_distance(arm, P).min() > 0.0
    phys = replace(c, obstacles=(), clearance=0.0)
    g, _ = C.constraint_values(arm, P, F, phys)
    assert C.feasible_mask(g, C.layout(arm, phys)).all()


def scene(obstacles, physical=True, clearance=CLEARANCE):
    return C.Constraints.make(ARM, obstacles=obstacles, clearance=clearance, physical=physical)


def direct_optimum(c, objective="min-norm"):
    from dualtriangle import feasible

    out = feasible.resolve(ARM, TARGET, F, Q0, objective, c)
    assert out.found
    return out.q


@pytest.fixture(scope="module")
def scene_plan():
    c = scene(SCENE)
    return c, motion_plan.plan_motion(ARM, TARGET, F, Q0, constraints=c)


def test_scene_lattice_collision_free_and_feasible(scene_plan):
    c, plan = scene_plan
    assert_valid(plan, c)
    assert plan.planner == "lattice" and plan.nodes > 0 and plan.expanded > 0
    assert plan.missed == pytest.approx(c.clearance / 2)
    # the reported clearance is the one met at checked points: a dense evaluation is at most
    # the missed penetration below it
    # the true minimum lies below both point sets' minima and within each one's missed
    # penetration of it (dense points every 1e-3 rad: missed_penetration at 1e-3)
    d, s = dense_min(Q0, plan.q, SCENE)
    assert min(d, s) - DENSE_MISSED <= plan.min_distance + 1e-12
    assert min(d, s) >= plan.min_distance - plan.missed - 1e-12
    assert "not globally" in plan.resolution


def test_scene_direct_move_blocked_so_search_needed(scene_plan):
    c, plan = scene_plan
    qs = direct_optimum(c)
    d, s = dense_min(Q0, [qs], SCENE)
    assert min(d, s) <= CLEARANCE  # the direct move comes too close: the lattice had to work
    # and the lattice path, while longer than the (blocked) direct move, is not absurd
    assert plan.cost >= float(np.linalg.norm(qs - Q0)) - 1e-9
    assert plan.cost < 4.0 * float(np.linalg.norm(qs - Q0))


def test_target_through_one_gap_found_and_plugged_gap_blocks():
    c = scene(GAP, physical=False)
    qs = direct_optimum(c)
    d, _ = dense_min(Q0, [qs], GAP)
    assert d <= CLEARANCE  # the direct move is blocked
    plan = motion_plan.plan_motion(ARM, TARGET, F, Q0, constraints=c)
    assert_valid(plan, c)
    # the end-point crosses the wall's ray inside the opening (below the innermost circle)
    P = kinematics.endpoint(ARM, dense(Q0, plan.q))
    ang = np.arctan2(P[:, 1], P[:, 0])
    k = int(np.argmax(ang > math.radians(28.0)))
    assert 0 < k and np.hypot(*P[k]) < 6.16 - 0.35
    plugged = motion_plan.plan_motion(
        ARM, TARGET, F, Q0, constraints=scene((*GAP, *GAP_PLUG), physical=False)
    )
    assert plugged.status == "motion_blocked" and not plugged.success
    assert plugged.q.shape == (0, 3) and "obstacle" in plugged.message


def test_enclosed_target_is_collision():
    c = scene((ob.Circle(TARGET, 0.6),))
    for planner in motion_plan.PLANNERS:
        plan = motion_plan.plan_motion(ARM, TARGET, F, Q0, constraints=c, planner=planner)
        assert plan.status == "collision" and "obstacle:1" in plan.message
        assert plan.q.shape == (0, 3) and not plan.success


def test_q0_in_collision_is_collision():
    joint2 = kinematics.joint_positions(ARM, Q0)[1]
    c = scene((ob.Circle(joint2, 0.2),))
    plan = motion_plan.plan_motion(ARM, TARGET, F, Q0, constraints=c)
    assert plan.status == "collision" and "q0" in plan.message and "obstacle:1" in plan.message


def test_unreachable_target():
    plan = motion_plan.plan_motion(ARM, (50.0, 0.0), F, Q0)
    assert plan.status == "unreachable" and plan.q.shape == (0, 3)


def brute_shortest(objective, samples=4001):
    """Smallest ||q - q0|| (the objective's norm) over a dense feasible sampling of the
    solution set: q1 on a grid, (q2, q3) by kinematics.ik_given_q1, both branches."""
    c = C.Constraints.make(ARM)
    lim = ARM.joint_limits[0]
    q1 = np.linspace(-lim, lim, samples)[1:-1]
    best, step = math.inf, 0.0
    for branch in (1, -1):
        Q, residual = kinematics.ik_given_q1(ARM, TARGET, q1, np.full(q1.shape, branch))
        Q = Q[residual == 0.0]
        g, _ = C.constraint_values(ARM, Q, F, c)
        Q = Q[C.feasible_mask(g, C.layout(ARM, c))]
        if len(Q):
            v = norm(objective, Q - Q0)
            best = min(best, float(v.min()))
            # the sampling's own resolution: the largest change between neighbouring samples
            step = max(step, float(np.max(np.abs(np.diff(v)))) if len(v) > 1 else 0.0)
    return best, step


@pytest.mark.parametrize("objective", ["min-norm", "sum-abs", "max-abs"])
def test_no_obstacles_straight_line_to_the_optimum(objective):
    c = C.Constraints.make(ARM)
    plan = motion_plan.plan_motion(ARM, TARGET, F, Q0, objective, c)
    assert_valid(plan, c)
    # a straight line: every configuration on the segment q0 -> q[-1]
    d = plan.q[-1] - Q0
    t = (plan.q - Q0) @ d / (d @ d)
    np.testing.assert_allclose(plan.q, Q0 + t[:, None] * d, atol=1e-12)
    assert plan.cost == pytest.approx(float(norm(objective, d)[0]), rel=1e-12)
    # and the shortest to the feasible solution set (dense brute force, to its resolution)
    brute, resolution = brute_shortest(objective)
    assert plan.cost <= brute + 1e-9
    assert plan.cost >= brute - resolution


def test_lattice_never_worse_than_a_free_direct_move():
    # an obstacle far from the direct motion: the direct move is free, so it is the answer
    c = scene((ob.Circle([-3.0, -3.0], 0.5),))
    qs = direct_optimum(c)
    d, s = dense_min(Q0, [qs], c.obstacles)
    assert d > CLEARANCE and s > 0
    plan = motion_plan.plan_motion(ARM, TARGET, F, Q0, constraints=c)
    assert_valid(plan, c)
    assert plan.cost <= float(np.linalg.norm(qs - Q0)) + 1e-12


def test_lattice_max_step_and_objective():
    c = scene(SCENE)
    plan = motion_plan.plan_motion(ARM, TARGET, F, Q0, "sum-abs", c, max_step=0.03)
    assert_valid(plan, c)
    assert np.max(np.abs(np.diff(np.vstack([Q0, plan.q]), axis=0))) <= 0.03 + 1e-12


def test_progress_called():
    seen = []
    plan = motion_plan.plan_motion(
        ARM, TARGET, F, Q0, constraints=scene(SCENE), progress=lambda *a: seen.append(a)
    )
    assert plan.success and seen and all(isinstance(a[0], str) for a in seen)


@pytest.mark.parametrize("physical", [False, True])
def test_baseline_reported_honestly(physical):
    c = scene(SCENE, physical=physical, clearance=0.0)
    plan = motion_plan.plan_motion(ARM, TARGET, F, Q0, constraints=c, planner="cells")
    assert plan.planner == "cells" and plan.nodes == 400
    # at clearance 0 the paper's method gets through this scene (measured: the geometric run
    # succeeds, the physical one breaks a rest length on the way)
    assert plan.status in ("ok", "collision", "infeasible"), plan.message
    motion = plan.q if plan.success else plan.rejected
    assert len(motion) >= 1
    assert np.hypot(*(kinematics.endpoint(ARM, motion[-1]) - TARGET)) <= 1e-12
    d, s = dense_min(Q0, motion, SCENE)
    # the reported min_distance (checked points at check_step) against the dense evaluation
    assert min(d, s) - DENSE_MISSED <= plan.min_distance + 1e-12
    assert min(d, s) >= plan.min_distance - plan.missed - 1e-12
    if plan.success:
        assert_valid(plan, c)
    elif plan.status == "collision":
        assert plan.min_distance <= c.clearance + plan.missed
    else:
        assert plan.status == "infeasible"
        phys = replace(c, obstacles=(), clearance=0.0)
        g, _ = C.constraint_values(ARM, dense(Q0, motion), F, phys)
        assert not C.feasible_mask(g, C.layout(ARM, phys)).all()


def test_baseline_no_obstacles_ok():
    c = C.Constraints.make(ARM, physical=False)
    plan = motion_plan.plan_motion(ARM, TARGET, F, Q0, constraints=c, planner="cells")
    assert plan.status == "ok"
    assert np.hypot(*(kinematics.endpoint(ARM, plan.q[-1]) - TARGET)) <= 1e-12
    assert np.max(np.abs(np.diff(np.vstack([Q0, plan.q]), axis=0))) <= plan.max_step + 1e-12


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"objective": "linearized"}, "objective"),
        ({"planner": "rrt"}, "planner"),
        ({"target": [1.0, 2.0, 3.0]}, "target"),
        ({"target": [np.nan, 1.0]}, "target"),
        ({"force": [0.0]}, "force"),
        ({"q0": [0.0, 0.0]}, "q0"),
        ({"max_step": -0.1}, "max_step"),
        ({"check_step": 0.0}, "check_step"),
        ({"h": math.inf}, "h"),
        ({"samples": 1}, "samples"),
        ({"cells": 1.5}, "cells"),
        ({"substeps": 0}, "substeps"),
        ({"progress": 3}, "progress"),
        ({"nodes": 1}, "nodes"),
        ({"neighbours": 0}, "neighbours"),
        ({"seed": -1}, "seed"),
        ({"seed": 1.5}, "seed"),
        ({"constraints": "none"}, "constraints"),
    ],
)
def test_bad_inputs_name_the_argument(kwargs, name):
    args = {"target": TARGET, "force": F, "q0": Q0, **kwargs}
    with pytest.raises(DualTriangleError, match=name):
        motion_plan.plan_motion(ARM, **args)


def test_bad_arm_and_cells_n4_not_yet():
    with pytest.raises(DualTriangleError, match="arm"):
        motion_plan.plan_motion("arm", TARGET, F, Q0)
    with pytest.raises(DualTriangleError, match="not yet"):
        motion_plan.plan_motion(ARM4, TARGET4, F, Q04, planner="cells")


# ---------------------------------------------------------------------------------------------
# n >= 4: the probabilistic roadmap (the same checks, independently of the planner)

ARM4 = presets.paper_arm(4)
Q04 = np.array([0.5, -0.3, -0.4, -0.3])
TARGET4 = np.array([5.0, -2.5])
#: tests/test_obstacle_paths.py's n = 4 scene: the direct move to the feasible optimum cuts the
#: first circle.
SCENE4 = (ob.Circle([6.5, -2.25], 0.25), ob.Circle([7.75, -0.25], 0.25))
PRM_PHRASE = (
    "probabilistic roadmap of 2000 random configurations (seed 0), 10 nearest neighbours: "
    "optimal on that graph, not globally; probabilistically complete only"
)


def resolve4(c):
    from dualtriangle import feasible

    out = feasible.resolve(ARM4, TARGET4, F, Q04, "min-norm", c)
    assert out.found
    return out.q


@pytest.fixture(scope="module")
def scene4_plan():
    c = C.Constraints.make(ARM4, obstacles=SCENE4, clearance=CLEARANCE)
    return c, motion_plan.plan_motion(ARM4, TARGET4, F, Q04, constraints=c)


def test_n4_direct_move_cuts_an_obstacle_the_roadmap_plan_does_not(scene4_plan):
    c, plan = scene4_plan
    # the direct move to the feasible optimum, interpolated densely: it hits the first circle
    d, _ = dense_min(Q04, [resolve4(c)], SCENE4, arm=ARM4)
    assert d < 0.0
    # the roadmap's plan: collision-free (dense 1e-3 rad: > clearance / 2, self distance > 0),
    # feasible at the dense points, on the target to 1e-12 b, steps <= max_step, cost recomputed
    assert_valid(plan, c, q0=Q04, target=TARGET4, arm=ARM4)
    assert len(plan.q) > 1 and plan.planner == "lattice"
    assert plan.nodes > 2 and plan.expanded > 0
    assert PRM_PHRASE in plan.resolution
    # every waypoint feasible with every constraint (obstacles with the clearance included)
    g, _ = C.constraint_values(ARM4, plan.q, F, c)
    assert C.feasible_mask(g, C.layout(ARM4, c)).all()
    # a path is at least as long as its total displacement (triangle inequality)
    assert plan.cost >= float(np.linalg.norm(plan.q[-1] - Q04)) - 1e-12


def test_n4_same_seed_same_plan_bit_for_bit(scene4_plan):
    c, plan = scene4_plan
    again = motion_plan.plan_motion(ARM4, TARGET4, F, Q04, constraints=c, seed=0)
    np.testing.assert_array_equal(again.q, plan.q)
    assert again.cost == plan.cost and again.resolution == plan.resolution
    assert again.nodes == plan.nodes and again.expanded == plan.expanded


def test_n4_other_seed_and_smaller_roadmap_also_valid():
    c = C.Constraints.make(ARM4, obstacles=SCENE4, clearance=CLEARANCE)
    plan = motion_plan.plan_motion(
        ARM4, TARGET4, F, Q04, "sum-abs", c, seed=7, nodes=1000, neighbours=8, max_step=0.05
    )
    assert_valid(plan, c, q0=Q04, target=TARGET4, arm=ARM4)
    assert "roadmap of 1000 random configurations (seed 7), 8 nearest neighbours" in (
        plan.resolution
    )


def test_n4_no_obstacles_is_the_direct_move():
    c = C.Constraints.make(ARM4)
    qs = resolve4(c)
    plan = motion_plan.plan_motion(ARM4, TARGET4, F, Q04, constraints=c)
    assert_valid(plan, c, q0=Q04, target=TARGET4, arm=ARM4)
    np.testing.assert_array_equal(plan.q[-1], qs)
    # a straight line: every configuration on the segment q0 -> q*
    d = qs - Q04
    t = (plan.q - Q04) @ d / (d @ d)
    np.testing.assert_allclose(plan.q, Q04 + t[:, None] * d, atol=1e-12)
    assert plan.cost == pytest.approx(float(np.linalg.norm(d)), rel=1e-12)
    assert plan.nodes == 2 and "direct straight motion" in plan.resolution


def test_n4_sparse_roadmap_fails_honestly(scene4_plan):
    # probabilistically complete only: on the scene the default roadmap solves (the fixture),
    # 20 random configurations with one neighbour each find no path, and say so in the result
    c, solved = scene4_plan
    assert solved.success
    plan = motion_plan.plan_motion(ARM4, TARGET4, F, Q04, constraints=c, nodes=20, neighbours=1)
    assert plan.status == "motion_blocked" and not plan.success
    assert plan.q.shape == (0, 4) and math.isnan(plan.cost)
    assert "roadmap" in plan.message and "seed 0" in plan.message
    assert "probabilistically complete only" in plan.resolution
