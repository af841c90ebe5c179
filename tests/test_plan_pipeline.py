"""Motion plans through the pipeline and the CLI (issue 12): ``pipeline.solve_plan``,
``dualtriangle plan``, its path CSV read back by ``path --csv`` and ``animate``; and the
checks the pipeline adds to planned and unplanned motions among obstacles.

Expectations are independent of the planner: dense interpolation of every straight motion
with ``obstacles.obstacle_distances`` / ``self_distance``, the end-points by
``kinematics.endpoint``, the path length summed here from the configurations.
"""

from __future__ import annotations

import csv
import itertools
import math

import numpy as np
import pytest
from helpers import run

from dualtriangle import constraints as C
from dualtriangle import kinematics, obstacle_paths, pipeline, presets
from dualtriangle import obstacles as ob

ARM = presets.paper_arm()
Q0 = np.array(presets.Q0)
TARGET = np.array([3.5, 3.0])
SCENE = (ob.Circle([5.2, 2.3], 0.3), ob.Circle([2.6, 3.9], 0.3))
CLEARANCE = 0.02
SCENE_ARGS = (
    "--obstacle", "circle", 5.2, 2.3, 0.3, "--obstacle", "circle", 2.6, 3.9, 0.3,
    "--clearance", CLEARANCE,
)  # fmt: skip
Q0_ARGS = ("--q0", *Q0.tolist())
DENSE_RAD = 1e-3


def dense_min(qs: np.ndarray, obstacles) -> tuple[float, float]:
    """Smallest obstacle and self distance over the straight motions between consecutive rows
    of qs, every 1e-3 rad at most."""
    d_obs, d_self = math.inf, math.inf
    for qa, qb in itertools.pairwise(qs):
        k = max(2, math.ceil(float(np.max(np.abs(qb - qa))) / DENSE_RAD) + 1)
        Q = qa + np.linspace(0.0, 1.0, k)[:, None] * (qb - qa)
        d_obs = min(d_obs, float(ob.obstacle_distances(ARM, Q, obstacles).min()))
        d_self = min(d_self, float(ob.self_distance(ARM, Q).min()))
    return d_obs, d_self


def read_csv(path) -> list[dict]:
    with open(path, encoding="utf-8", newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def planned():
    return pipeline.solve_plan(
        ARM, TARGET, (0.0, 0.0), Q0, obstacles=list(SCENE), clearance=CLEARANCE
    )


def test_solve_plan_reaches_the_target_collision_free_and_confirmed(planned):
    res = planned
    assert res.planned and res.all_success, res.summary
    qs = np.vstack([Q0, res.q])
    # the last waypoint reaches the target; every row's target is its own end-point
    assert np.hypot(*(kinematics.endpoint(ARM, res.q[-1]) - TARGET)) <= 1e-12
    np.testing.assert_allclose(res.targets, kinematics.endpoint(ARM, res.q), atol=1e-14)
    # each step releasable from the previous one (the path threshold), every one simulated
    assert np.max(np.abs(np.diff(qs, axis=0))) <= 0.1 + 1e-12
    assert np.all(res.endpoint_error <= 1e-8)
    # collision-free along the whole swept motion (the guarantee: > clearance - missed)
    d_obs, d_self = dense_min(qs, SCENE)
    assert d_obs > CLEARANCE - res.plan_missed_penetration and d_self > 0.0
    assert res.plan_missed_penetration <= CLEARANCE / 2 + 1e-15
    assert res.plan_min_distance == pytest.approx(d_obs, abs=2 * res.plan_missed_penetration)
    # the path length in the min-norm objective's norm (2-norm of the joint steps)
    length = float(np.sum(np.linalg.norm(np.diff(qs, axis=0), axis=1)))
    assert res.plan_cost == pytest.approx(length, rel=1e-12)
    # the direct move to the exact feasible optimum cuts an obstacle: the plan is not it
    direct = pipeline.solve(ARM, TARGET, (0.0, 0.0), Q0, feasible=True, obstacles=list(SCENE),
                            clearance=CLEARANCE)  # fmt: skip
    assert dense_min(np.vstack([Q0, direct.q]), SCENE)[0] < 0.0
    assert res.plan_cost >= float(np.linalg.norm(direct.q - Q0)) - 1e-12  # no shorter than it


def test_cli_plan_writes_a_path_csv_that_path_and_animate_read(capsys, tmp_path, planned):
    out, fig = tmp_path / "plan.csv", tmp_path / "plan.png"
    code, obj, _ = run(
        capsys, "plan", *TARGET.tolist(), *Q0_ARGS, *SCENE_ARGS, "--out", out, "--figure", fig,
        "--no-progress",
    )  # fmt: skip
    assert code == 0 and obj["status"] == "ok" and obj["planner"] == "lattice"
    rows = read_csv(out)
    assert len(rows) == obj["points"] == len(planned.q)
    assert all(r["status"] == "ok" for r in rows)
    q = np.array([[float(r[f"q{i}"]) for i in (1, 2, 3)] for r in rows])
    np.testing.assert_array_equal(q, planned.q)  # the API's plan, bit for bit
    assert float(rows[-1]["x"]) == TARGET[0] and float(rows[-1]["y"]) == TARGET[1]
    assert obj["plan"]["cost"] == planned.plan_cost
    assert fig.stat().st_size > 10_000
    # path --csv --plan plans the configurations for the plan's end-points again (the least
    # motion through the sampled free solution sets): every one solved, no costlier than it
    again = tmp_path / "again.csv"
    code, obj2, _ = run(
        capsys, "path", "--csv", out, *Q0_ARGS, *SCENE_ARGS, "--feasible", "--plan", "--out",
        again, "--no-progress",
    )  # fmt: skip
    assert code == 0 and obj2["solved"] == len(rows)
    q2 = np.array([[float(r[f"q{i}"]) for i in (1, 2, 3)] for r in read_csv(again)])
    err = np.hypot(*(kinematics.endpoint(ARM, q2) - kinematics.endpoint(ARM, q)).T)
    assert np.all(err <= 1e-12)
    # animate draws the planned move with its obstacles
    gif = tmp_path / "plan.gif"
    code, obj3, _ = run(
        capsys, "animate", "--from", out, "--out", gif, "--dpi", 30, "--no-progress",
        *SCENE_ARGS[:-2],
    )  # fmt: skip
    assert code == 0 and obj3["frames"] == len(rows)


def test_cli_plan_enclosed_target_is_collision(capsys, tmp_path):
    out = tmp_path / "plan.csv"
    code, obj, _ = run(
        capsys, "plan", *TARGET.tolist(), *Q0_ARGS, "--obstacle", "circle", *TARGET.tolist(),
        0.6, "--out", out, "--no-progress",
    )  # fmt: skip
    assert code == 1 and obj["error"]["code"] == "collision", obj
    assert "obstacle:1" in obj["error"]["message"]
    rows = read_csv(out)
    assert len(rows) == 1 and rows[0]["status"] == "collision"


def test_cli_plan_rejects_bad_input(capsys, tmp_path):
    code, obj, _ = run(
        capsys, "plan", 3.5, 3.0, "--objective", "linearized", "--out", tmp_path / "p.csv"
    )
    assert code == 2 and "objective" in obj["error"]["message"]
    code, obj, _ = run(capsys, "plan", 3.5, 3.0, "--planner", "rrt", "--out", tmp_path / "p.csv")
    assert code == 2 and "rrt" in obj["error"]["message"]


# ------------------------------------------------------------------------------------------
# a planned waypoint that fails in the pipeline: the next motion starts elsewhere, checked

PATH_SCENE = (
    ob.Circle([2.8, -3.0], 0.33),
    ob.Circle([2.55, 2.25], 0.2),
    ob.Circle([4.75, -2.85], 0.25),
)
PATH_TARGETS = pipeline.line_path([5.9, -0.1], [5.0, -2.0], 8)


@pytest.mark.parametrize("failed", [2, 6])
def test_motion_from_an_earlier_waypoint_is_checked(monkeypatch, failed):
    cons = C.Constraints.make(ARM, obstacles=PATH_SCENE, clearance=CLEARANCE)
    plan = obstacle_paths.plan_path(ARM, PATH_TARGETS, np.zeros(2), Q0, "min-norm", cons)
    assert plan.success
    stage = pipeline._stage_after_ik

    def failing(batch):
        stage(batch)
        if np.array_equal(batch.target[0], PATH_TARGETS[failed]):
            batch.fail(0, "unstable_configuration", "made to fail by the test")

    monkeypatch.setattr(pipeline, "_stage_after_ik", failing)
    res = pipeline.solve_path(
        ARM, PATH_TARGETS, (0.0, 0.0), Q0, obstacles=list(PATH_SCENE), clearance=CLEARANCE,
        plan=True,
    )  # fmt: skip
    assert str(res.status[failed]) == "unstable_configuration"
    nxt = failed + 1
    np.testing.assert_array_equal(res.q0[nxt], plan.q[failed - 1])  # from the last solved one
    d_obs, _ = dense_min(np.vstack([plan.q[failed - 1], plan.q[nxt]]), PATH_SCENE)
    if failed == 6:  # that motion cuts into a circle (dense check): refused, naming it
        assert d_obs < 0.0
        assert str(res.status[nxt]) == "collision" and "obstacle:" in str(res.message[nxt])
    else:  # that one keeps clear: solved as planned
        assert d_obs > CLEARANCE
        assert str(res.status[nxt]) == "ok"
        np.testing.assert_array_equal(res.q[nxt], plan.q[nxt])
    # every later waypoint is solved or refused, never silently moved through an obstacle
    for k in range(nxt + 1, len(PATH_TARGETS)):
        if str(res.status[k]) == "ok":
            start = res.q0[k]
            assert dense_min(np.vstack([start, res.q[k]]), PATH_SCENE)[0] > CLEARANCE / 2


def test_cli_plan_four_segments_on_the_roadmap(capsys, tmp_path):
    """n = 4 (a probabilistic roadmap): the CLI's rows are collision-free by the dense check,
    each confirmed by the simulator, the last on the target."""
    arm4 = presets.paper_arm(4)
    q04 = np.array([0.5, -0.3, -0.4, -0.3])
    scene4 = (ob.Circle([6.5, -2.25], 0.25), ob.Circle([7.75, -0.25], 0.25))
    out = tmp_path / "plan4.csv"
    code, obj, _ = run(
        capsys, "plan", 5.0, -2.5, "--segments", 4, "--q0", *q04.tolist(),
        "--obstacle", "circle", 6.5, -2.25, 0.25, "--obstacle", "circle", 7.75, -0.25, 0.25,
        "--clearance", CLEARANCE, "--out", out, "--no-progress",
    )  # fmt: skip
    assert code == 0 and obj["status"] == "ok", obj
    assert "probabilistic roadmap" in obj["plan"]["resolution"]
    rows = read_csv(out)
    assert all(r["status"] == "ok" and float(r["endpoint_error"]) <= 1e-8 for r in rows)
    q = np.array([[float(r[f"q{i}"]) for i in (1, 2, 3, 4)] for r in rows])
    assert np.hypot(*(kinematics.endpoint(arm4, q[-1]) - [5.0, -2.5])) <= 1e-12
    qs = np.vstack([q04, q])
    d_obs = math.inf
    for qa, qb in itertools.pairwise(qs):
        k = max(2, math.ceil(float(np.max(np.abs(qb - qa))) / DENSE_RAD) + 1)
        Q = qa + np.linspace(0.0, 1.0, k)[:, None] * (qb - qa)
        d_obs = min(d_obs, float(ob.obstacle_distances(arm4, Q, scene4).min()))
        assert float(ob.self_distance(arm4, Q).min()) > 0.0
    assert d_obs > CLEARANCE / 2
