"""Issue 12's `plan`: our joint-lattice planner vs the follow-up paper's end-point cells.

Usage: ``python benchmarks/bench_plan.py [--scenes 20] [--seed 12] [--clearance 0.05] [--smoke]
[--json FILE]``

The paper's arm (``presets.paper_arm()``), q0 = ``presets.Q0`` = (-0.1, 0.1, 0.1), no load,
clearance ``--clearance`` (default 0.05 b; the baseline's QP gets the same). Scenes: ``paper``
(target (3.5, 3.0) past the circles (5.2, 2.3) and (2.6, 3.9), r 0.3, as
benchmarks/bench_obstacles.py), ``gap`` (the same target behind a wall of three circles on the
ray at 28 degrees, beyond the reach: the whole arm must pass under it; the scene of
tests/test_motion_plan.py) and ``--scenes`` random scenes (seeded: 2-4 circles of r 0.2-0.6
near the straight end-point segment p(q0) -> target, targets random at 3.5-5.8 b from the
origin, angle -0.4..1.6 rad; scenes are redrawn where a circle comes within 0.6 b of the arm at
q0, the target is unreachable or no feasible configuration reaches it). Each planner runs under
two constraint sets: ``geometric`` (obstacles, clearance and self-collision only: the paper's
setting, kinematic) and ``full`` (the library's default physical constraints too: rest lengths
> 0, stable chain).

Measured per planner and constraint set: success (status ok), collision-free along the TRUE
swept motion (dense: every 1e-3 rad of the largest joint, ``obstacles.obstacle_distances`` of
the whole outline > 0 and ``self_distance`` > 0, the obstacle distance reported; for a baseline
motion that our check rejected, that rejected motion), the joint path length
(``MotionPlan.cost``, sum of ||dq||_2 per step) over the scenes both planners solve, the
smallest dense true clearance, and the time per plan (median). The baseline ("cells", 20 x 20)
sees only the paper's joint safety discs; its motion is evaluated with our check afterwards (a
collision there is ``status = collision``).
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from dualtriangle import constraints, feasible, kinematics, motion_plan, presets, redundancy
from dualtriangle.obstacles import Circle, obstacle_distances, self_distance

ARM = presets.paper_arm()
Q0 = np.array(presets.Q0)
F = np.zeros(2)
CLEARANCE = 0.05  # default of --clearance
DENSE_RAD = 1e-3
#: Random scenes keep every circle this far from the arm at q0 (b).
MIN_START_DISTANCE = 0.6
PAPER = ((3.5, 3.0), (Circle([5.2, 2.3], 0.3), Circle([2.6, 3.9], 0.3)))
#: A wall of three circles r 0.35 on the ray at 28 degrees from radius 6.16 out (the reach is
#: 6 b): the whole arm crosses that ray, so it must pass under the wall, folded (the test
#: scene of tests/test_motion_plan.py; plugging the opening makes it motion_blocked).
_RAY = np.array([math.cos(math.radians(28.0)), math.sin(math.radians(28.0))])
GAP = ((3.5, 3.0), tuple(Circle(_RAY * r, 0.35) for r in (6.16, 6.825, 7.49)))


def dense_clearance(Q: np.ndarray, obs) -> tuple[float, float]:
    """Smallest true obstacle distance and self distance along q0 -> Q[0] -> ... densely (b)."""
    pts = [Q0[None]]
    prev = Q0
    for q in Q:
        k = max(1, math.ceil(float(np.max(np.abs(q - prev))) / DENSE_RAD))
        pts.append(prev + (np.arange(1, k + 1)[:, None] / k) * (q - prev))
        prev = q
    P = np.concatenate(pts)
    return float(obstacle_distances(ARM, P, obs).min()), float(self_distance(ARM, P).min())


def random_scene(rng, clearance):
    p0 = kinematics.endpoint(ARM, Q0)
    while True:
        r = rng.uniform(3.5, 5.8)
        a = rng.uniform(-0.4, 1.6)
        target = np.array([r * math.cos(a), r * math.sin(a)])
        obs = []
        for _ in range(int(rng.integers(2, 5))):
            s = rng.uniform(0.2, 0.8)
            centre = p0 + s * (target - p0) + rng.normal(0.0, 0.6, 2)
            obs.append(Circle(centre, float(rng.uniform(0.2, 0.6))))
        c = constraints.Constraints.make(ARM, obstacles=obs, clearance=clearance)
        # a circle close to the arm at q0 can sit inside a segment's outline (between its
        # triangles and springs), trapped: such scenes are redrawn
        if np.min(obstacle_distances(ARM, Q0, obs)) <= MIN_START_DISTANCE:
            continue
        if not redundancy.ik(ARM, target, Q0).success:
            continue  # outside the workspace or the joint limits
        if not feasible.resolve(ARM, target, F, Q0, "min-norm", c).found:
            continue
        return tuple(target), tuple(obs)


def run(scenes, smoke: bool, clearance: float):
    rows = []
    for name, (target, obs) in scenes:
        for cset in ("geometric", "full"):
            c = constraints.Constraints.make(
                ARM, obstacles=obs, clearance=clearance, physical=cset == "full"
            )
            for planner in motion_plan.PLANNERS:
                kw = {"h": 0.15, "samples": 16} if smoke and planner == "lattice" else {}
                if smoke and planner == "cells":
                    kw = {"cells": 8}
                t = time.perf_counter()
                plan = motion_plan.plan_motion(
                    ARM, target, F, Q0, "min-norm", c, planner=planner, **kw
                )
                dt = time.perf_counter() - t
                motion = plan.q if plan.success else plan.rejected
                d, sd = dense_clearance(motion, obs) if len(motion) else (math.nan, math.nan)
                rows.append(
                    {
                        "scene": name,
                        "constraints": cset,
                        "planner": planner,
                        "status": plan.status,
                        "cost": plan.cost,
                        "dense_clearance": d,
                        "self_distance": sd,
                        "free": bool(len(motion) and d > 0.0 and sd > 0.0),
                        "time": dt,
                        "message": plan.message,
                    }
                )
    return rows


def table(rows) -> str:
    out = [
        "| constraints | planner | scenes | ok | motion collision-free (true outline) | "
        "collides | blocked / other | path length (both ok), median | min true clearance "
        "(ok), min | time / plan, median |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for cset in ("geometric", "full"):
        sub = [r for r in rows if r["constraints"] == cset]
        both = {
            r["scene"]
            for r in sub
            if r["status"] == "ok"
            and all(x["status"] == "ok" for x in sub if x["scene"] == r["scene"])
        }
        for planner in motion_plan.PLANNERS:
            rs = [r for r in sub if r["planner"] == planner]
            ok = [r for r in rs if r["status"] == "ok"]
            free = sum(1 for r in rs if r["free"])
            coll = sum(1 for r in rs if r["status"] == "collision")
            other = len(rs) - len(ok) - coll
            cost = [r["cost"] for r in ok if r["scene"] in both]
            clr = [r["dense_clearance"] for r in ok]
            out.append(
                f"| {cset} | {planner} | {len(rs)} | {len(ok)} | {free} | {coll} | {other} | "
                f"{np.median(cost) if cost else math.nan:.3f} ({len(cost)}) | "
                f"{min(clr) if clr else math.nan:.3f} | "
                f"{np.median([r['time'] for r in rs]):.2f} s |"
            )
    return "\n".join(out)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=12)
    ap.add_argument("--smoke", action="store_true", help="tiny sizes (a quick run)")
    ap.add_argument("--clearance", type=float, default=CLEARANCE)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    n = 1 if args.smoke else args.scenes
    rng = np.random.default_rng(args.seed)
    scenes = [("paper", PAPER), ("gap", GAP)]
    scenes += [(f"random {i}", random_scene(rng, args.clearance)) for i in range(n)]
    rows = run(scenes, args.smoke, args.clearance)
    print("per scene:")
    for r in rows:
        print(
            f"  {r['scene']:10s} {r['constraints']:9s} {r['planner']:7s} {r['status']:15s} "
            f"cost {r['cost']:.3f} clearance {r['dense_clearance']:.3f} self "
            f"{r['self_distance']:.3f} {r['time']:.2f} s"
        )
    print()
    q0 = [float(x) for x in Q0]
    print(f"clearance {args.clearance} b, paper arm, q0 = {q0}, {len(scenes)} scenes:")
    print(table(rows))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1, default=float)


if __name__ == "__main__":
    main()
