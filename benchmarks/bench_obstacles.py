"""Issue 12's baseline: the follow-up paper's linearised steps vs the library's exact resolution.

Usage: ``python benchmarks/bench_obstacles.py [--scenes 50] [--seed 12] [--substeps 10]
[--clearance 0.02] [--json FILE] [--smoke]`` (``--smoke``: 2 random scenes, a short sub-step
sweep, the same rows; seconds, for the test suite).

The paper's arm (``presets.paper_arm()``, a/b = 1.1, L0/b = 0.7), q0 = ``presets.Q0``, no
load. A straight end-point path of 20 waypoints from p(q0) to a target, with circular
obstacles between the arm and its target. Three methods:

- ``linearized``: :func:`dualtriangle.linearized_obstacles.linearized_obstacles_path` (Zhao,
  Pashkevich, Chablat: minimum-norm steps with the joints kept ``r_j + sqrt(a^2 + b^2)`` from
  every centre, linearised, ``--substeps`` sub-steps per waypoint);
- ``exact``: ``pipeline.solve_path(arm, targets, force=(0, 0), q0=q0, obstacles=...,
  feasible=True)`` (each waypoint the feasible, collision-free min-norm optimum from the
  previous one, confirmed by the simulator; the motion between waypoints is NOT checked);
- ``planned``: ``pipeline.solve_path(..., plan=True)`` (:func:`obstacle_paths.plan_path`: the
  least-cost sequence over the sampled free solution sets whose straight joint-space motions
  are checked collision-free and feasible, then the pipeline's checks and simulator release).

``exact`` and ``planned`` keep ``--clearance`` (default 0.02 b: the plan's missed penetration is
then half of it, so its swept motion is collision-free by construction); the baseline keeps
its own safety discs. Time per path (wall clock, the first call's compilation excluded by a
warm-up run) for all three.

Measured for both alike: total joint motion over the configurations reached (q0, then every
solved waypoint; for the baseline also every sub-step): ``sum |dq|`` (Euclidean norm per
step) and ``sum |dq|^2`` of the waypoint-to-waypoint steps; the smallest TRUE clearance
(``obstacles.obstacle_distances``, the arm's whole outline) at the waypoints and along the
swept motion (straight joint-space motion between consecutive configurations, sampled every
``SWEEP_RAD`` = 0.005 rad of the largest joint); waypoints failed (status not ok), waypoints
whose configuration collides, and steps whose swept motion collides (clearance <= 0, and
penetrating: < -1e-9 b), and waypoints violating the feasible resolution's default physical
constraints (``constraints.Constraints.make(arm)``, F = 0: the baseline is kinematic only).
The baseline alone on the scene for 1 to 40 sub-steps per waypoint (``SUBSTEPS_SWEEP``).
Then ``--scenes`` random scenes (2-4 circles near the straight path, seeds fixed) with the
counts of scenes where each method completes the path (every waypoint solved, none
penetrating), completes it with no penetration on the swept motion either, fails a waypoint,
collides at a waypoint, and collides on the swept motion.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections import Counter

import numpy as np

import dualtriangle as dt
from dualtriangle import constraints, kinematics, presets
from dualtriangle.linearized_obstacles import linearized_obstacles_path, safety_radii
from dualtriangle.obstacles import Circle, obstacle_distances

ARM = presets.paper_arm()
#: The feasible resolution's default physical constraints (no obstacles), to count how many of
#: the baseline's configurations it would reject (the baseline knows only the kinematics).
PHYSICAL = constraints.Constraints.make(ARM)
Q0 = np.array(presets.Q0)
N_WAYPOINTS = 20
SWEEP_RAD = 0.005
#: Clearance below -this counts as penetrating (a waypoint on a constraint's boundary comes out
#: at +-1e-16: "colliding", distance <= 0 by the strict convention, but touching only).
PENETRATION_TOL = 1e-9
#: Sub-step counts of the baseline compared on the scene (its only discretisation parameter).
SUBSTEPS_SWEEP = (1, 2, 5, 10, 20, 40)
#: The scene like the paper's: a target up and back, two circles across the straight path.
SCENE_TARGET = (3.5, 3.0)
SCENE = [Circle(np.array([5.2, 2.3]), 0.3), Circle(np.array([2.6, 3.9]), 0.3)]


def straight_path(target, n=N_WAYPOINTS) -> np.ndarray:
    p0 = kinematics.endpoint(ARM, Q0)
    return p0 + np.linspace(0.0, 1.0, n + 1)[1:, None] * (np.asarray(target) - p0)


def swept_min(Q: np.ndarray, obs) -> tuple[np.ndarray, float]:
    """Per step of the configuration sequence Q (M, n): the smallest true clearance on it."""
    out = np.full(len(Q) - 1, np.inf)
    for k in range(len(Q) - 1):
        d = Q[k + 1] - Q[k]
        pts = max(2, math.ceil(float(np.max(np.abs(d))) / SWEEP_RAD) + 1)
        s = np.linspace(0.0, 1.0, pts)[:, None]
        out[k] = float(np.min(obstacle_distances(ARM, Q[k] + s * d, obs)))
    return out, float(out.min()) if out.size else float("nan")


def measure(Qw: np.ndarray, ok: np.ndarray, Qsweep: np.ndarray, obs) -> dict:
    """Qw (N, n) waypoint configurations (NaN where absent), ok (N,), Qsweep the motion."""
    seq = np.vstack([Q0[None], Qw[ok]])
    steps = np.diff(seq, axis=0)
    norms = np.linalg.norm(steps, axis=1)
    wp = obstacle_distances(ARM, Qw[ok], obs).min(axis=1) if ok.any() else np.array([])
    sw, sw_min = swept_min(Qsweep, obs)
    if ok.any():
        g, _ = constraints.constraint_values(ARM, Qw[ok], (0.0, 0.0), PHYSICAL)
        unphysical = int(np.sum(~constraints.feasible_mask(g, constraints.layout(ARM, PHYSICAL))))
    else:
        unphysical = 0
    return {
        "solved": int(ok.sum()),
        "failed": int((~ok).sum()),
        "sum_abs_dq": float(norms.sum()),
        "sum_dq2": float((norms**2).sum()),
        "largest_step": float(np.max(np.abs(steps))) if steps.size else 0.0,
        "min_clear_waypoints": float(wp.min()) if wp.size else float("nan"),
        "min_clear_swept": sw_min,
        "waypoints_colliding": int(np.sum(wp <= 0.0)),
        "waypoints_penetrating": int(np.sum(wp < -PENETRATION_TOL)),
        "steps_colliding": int(np.sum(sw <= 0.0)),
        "steps_penetrating": int(np.sum(sw < -PENETRATION_TOL)),
        "waypoints_unphysical": unphysical,
    }


def run_linearized(targets, obs, substeps) -> dict:
    t0 = time.perf_counter()
    r = linearized_obstacles_path(ARM, targets, Q0, obs, substeps=substeps)
    seconds = time.perf_counter() - t0
    reached = np.array([s in ("ok", "collision") for s in r.status])
    m = measure(r.q, reached, r.substep_q, obs)
    m["failed"] = int(np.sum([s not in ("ok", "collision") for s in r.status]))
    m["statuses"] = {str(s): int(np.sum(r.status == s)) for s in set(r.status)}
    # the baseline's "collision" flags a waypoint it reached; the path goes on
    m["failed_statuses"] = {k: v for k, v in m["statuses"].items() if k not in ("ok", "collision")}
    m["max_target_error"] = float(np.nanmax(r.target_error)) if reached.any() else float("nan")
    m["min_disc_clearance"] = float(np.nanmin(r.disc_clearance)) if reached.any() else float("nan")
    m["seconds"] = seconds
    return m


def run_exact(targets, obs, clearance=0.0, plan=False) -> dict:
    t0 = time.perf_counter()
    if plan:
        sp = dt.solve_path(
            ARM, targets, force=(0.0, 0.0), q0=Q0, obstacles=obs, clearance=clearance, plan=True
        )
    else:
        sp = dt.solve_path(
            ARM, targets, force=(0.0, 0.0), q0=Q0, obstacles=obs, clearance=clearance,
            feasible=True,
        )  # fmt: skip
    seconds = time.perf_counter() - t0
    ok = np.asarray(sp.success, dtype=bool)
    Q = np.asarray(sp.q, dtype=float)
    m = measure(Q, ok, np.vstack([Q0[None], Q[ok]]), obs)
    m["statuses"] = {str(s): int(np.sum(sp.status == s)) for s in set(sp.status)}
    m["failed_statuses"] = {k: v for k, v in m["statuses"].items() if k != "ok"}
    m["max_target_error"] = float(np.nanmax(np.asarray(sp.target_error)[ok])) if ok.any() else 0.0
    m["seconds"] = seconds
    if plan:
        m["plan_min_distance"] = float(sp.plan_min_distance)
        m["plan_missed_penetration"] = float(sp.plan_missed_penetration)
    return m


def random_scene(rng) -> tuple[np.ndarray, list[Circle]]:
    """A target up and back, 2-4 circles beside the straight path (>= r + 0.8 b off it).

    Rejected until q0 is clear of every circle, the baseline's joint discs included.
    """
    P = kinematics.joint_positions(ARM, Q0)
    R = safety_radii(ARM)
    p0 = kinematics.endpoint(ARM, Q0)
    while True:
        rho, th = rng.uniform(3.0, 4.5), rng.uniform(0.4, 1.3)
        T = np.array([ARM.base_offset + rho * math.cos(th), rho * math.sin(th)])
        d = T - p0
        nrm = np.array([-d[1], d[0]]) / np.hypot(*d)
        obs = []
        for _ in range(rng.integers(2, 5)):
            # off the end-point's own path (which must stay reachable), in the links' way
            r = float(rng.uniform(0.2, 0.5))
            side = rng.uniform(r + 0.8, 2.5) * rng.choice([-1.0, 1.0])
            obs.append(Circle(p0 + rng.uniform(0.2, 0.9) * d + side * nrm, r))
        # q0 clear for both methods (the baseline's discs too), the target not inside a disc
        ok = all(
            np.hypot(*(P[i] - o.center)) > o.radius + R[i] + 0.05
            and np.hypot(*(T - o.center)) > o.radius + 0.5
            for o in obs
            for i in range(ARM.n)
        )
        if ok:
            return T, obs


METHODS = ("linearized", "exact", "planned")
HEADERS = {
    "linearized": "linearized (baseline)",
    "exact": "exact per waypoint",
    "planned": "planned (plan=True)",
}
ROWS = [
    ("waypoints solved / failed", "solved", "failed"),
    ("sum |dq| (rad)", "sum_abs_dq", None),
    ("sum |dq|^2 (rad^2)", "sum_dq2", None),
    ("largest joint step (rad)", "largest_step", None),
    ("min true clearance, waypoints (b)", "min_clear_waypoints", None),
    ("min true clearance, swept (b)", "min_clear_swept", None),
    ("waypoints colliding (d <= 0)", "waypoints_colliding", None),
    ("waypoints penetrating (d < -1e-9)", "waypoints_penetrating", None),
    ("steps colliding (swept, d <= 0)", "steps_colliding", None),
    ("steps penetrating (swept)", "steps_penetrating", None),
    ("waypoints violating physical constr.", "waypoints_unphysical", None),
    ("max target error (b)", "max_target_error", None),
    ("time per path (s)", "seconds", None),
]
RANDOM_ROWS = (
    "complete",
    "complete_swept_free",
    "any_failed",
    "waypoint_collision",
    "waypoint_penetration",
    "swept_collision",
    "swept_penetration",
    "any_unphysical",
    "scenes_all_solved",
    "median_sum_abs_dq_all_solved",
    "median_seconds_per_path",
    "failed_waypoints_by_status",
)


def fmt(v):
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def run_all(targets, obs, substeps, clearance) -> dict:
    return {
        "linearized": run_linearized(targets, obs, substeps),
        "exact": run_exact(targets, obs, clearance),
        "planned": run_exact(targets, obs, clearance, plan=True),
    }


def markdown(out: dict) -> str:
    """The README's tables (the scene, then the random scenes), markdown."""
    lines = ["| measure | " + " | ".join(HEADERS[m] for m in METHODS) + " |"]
    lines.append("|---|" + "---:|" * len(METHODS))
    for label, k, k2 in ROWS:
        cells = [fmt(out[m][k]) + (f" / {out[m][k2]}" if k2 else "") for m in METHODS]
        lines.append(f"| {label.replace('|', chr(92) + '|')} | " + " | ".join(cells) + " |")
    rnd = out["random"]
    lines += ["", f"| {rnd['scenes']} random scenes | " + " | ".join(HEADERS[m] for m in METHODS)]
    lines[-1] += " |"
    lines.append("|---|" + "---:|" * len(METHODS))
    for k in RANDOM_ROWS[:-1]:
        lines.append(f"| {k} | " + " | ".join(fmt(rnd[m][k]) for m in METHODS) + " |")
    return "\n".join(lines)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=50)
    ap.add_argument("--seed", type=int, default=12)
    ap.add_argument("--substeps", type=int, default=10)
    ap.add_argument("--clearance", type=float, default=0.02)
    ap.add_argument("--json", type=str, default=None)
    ap.add_argument("--smoke", action="store_true", help="2 scenes, short sweep (seconds)")
    a = ap.parse_args(argv)
    scenes = 2 if a.smoke else a.scenes
    sweep = SUBSTEPS_SWEEP[:2] if a.smoke else SUBSTEPS_SWEEP
    t0 = time.perf_counter()
    targets = straight_path(SCENE_TARGET)
    # warm-up: the compiled kernels are compiled (or loaded) before anything is timed
    run_all(targets[:2], SCENE, 1, a.clearance)
    out: dict = {
        "smoke": a.smoke,
        "scene": {
            "target": list(SCENE_TARGET),
            "circles": [[*o.center.tolist(), o.radius] for o in SCENE],
            "waypoints": N_WAYPOINTS,
            "substeps": a.substeps,
            "sweep_rad": SWEEP_RAD,
            "clearance": a.clearance,
        },
    }
    out.update(run_all(targets, SCENE, a.substeps, a.clearance))
    out["substeps_sweep"] = {S: run_linearized(targets, SCENE, S) for S in sweep}

    rng = np.random.default_rng(a.seed)
    counts = {
        m: {
            "complete": 0,
            "complete_swept_free": 0,
            "any_failed": 0,
            "waypoint_collision": 0,
            "waypoint_penetration": 0,
            "swept_collision": 0,
            "swept_penetration": 0,
            "any_unphysical": 0,
            "failed_waypoints_by_status": Counter(),
        }
        for m in METHODS
    }
    every: dict[str, list[float]] = {m: [] for m in METHODS}
    secs: dict[str, list[float]] = {m: [] for m in METHODS}
    for _ in range(scenes):
        T, obs = random_scene(rng)
        tg = straight_path(T)
        trio = run_all(tg, obs, a.substeps, a.clearance)
        if all(r["failed"] == 0 for r in trio.values()):
            for name, res in trio.items():
                every[name].append(res["sum_abs_dq"])
        for name, res in trio.items():
            secs[name].append(res["seconds"])
            c = counts[name]
            c["failed_waypoints_by_status"].update(res["failed_statuses"])
            c["complete"] += res["failed"] == 0 and res["waypoints_penetrating"] == 0
            c["complete_swept_free"] += res["failed"] == 0 and res["steps_penetrating"] == 0
            c["any_failed"] += res["failed"] > 0
            c["waypoint_collision"] += res["waypoints_colliding"] > 0
            c["waypoint_penetration"] += res["waypoints_penetrating"] > 0
            c["swept_collision"] += res["steps_colliding"] > 0
            c["swept_penetration"] += res["steps_penetrating"] > 0
            c["any_unphysical"] += res["waypoints_unphysical"] > 0
    for name, c in counts.items():
        v = every[name]
        c["failed_waypoints_by_status"] = dict(c["failed_waypoints_by_status"])
        c["scenes_all_solved"] = len(v)
        c["median_sum_abs_dq_all_solved"] = float(np.median(v)) if v else float("nan")
        c["median_seconds_per_path"] = float(np.median(secs[name])) if secs[name] else math.nan
    out["random"] = {"scenes": scenes, "seed": a.seed, **counts}
    out["seconds"] = time.perf_counter() - t0

    print(
        f"scene: target {SCENE_TARGET}, circles {out['scene']['circles']}, {N_WAYPOINTS} "
        f"waypoints, clearance {a.clearance} b (exact, planned)"
    )
    print(f"{'':38s} " + " ".join(f"{HEADERS[m]:>22s}" for m in METHODS))
    for label, k, k2 in ROWS:
        cells = [fmt(out[m][k]) + (f" / {out[m][k2]}" if k2 else "") for m in METHODS]
        print(f"{label:38s} " + " ".join(f"{c:>22s}" for c in cells))
    print(f"{'statuses':38s} " + " ".join(f"{out[m]['statuses']!s:>22s}" for m in METHODS))
    L, P = out["linearized"], out["planned"]
    print(f"baseline's own joint-disc clearance min: {fmt(L['min_disc_clearance'])} b")
    print(
        f"plan: min distance at its checked points {fmt(P['plan_min_distance'])} b, missed "
        f"penetration {fmt(P['plan_missed_penetration'])} b"
    )
    print("\nbaseline on the scene vs sub-steps per waypoint:")
    print(
        f"{'substeps':>9s} {'solved':>7s} {'sum|dq|':>8s} {'max err (b)':>12s} "
        f"{'min disc (b)':>13s} {'min true swept (b)':>19s}"
    )
    for S, r in out["substeps_sweep"].items():
        print(
            f"{S:9d} {r['solved']:7d} {r['sum_abs_dq']:8.4g} {r['max_target_error']:12.3g} "
            f"{r['min_disc_clearance']:13.3g} {r['min_clear_swept']:19.4g}"
        )
    print(f"\nrandom: {scenes} scenes (seed {a.seed}), 2-4 circles, {N_WAYPOINTS} waypoints")
    for k in RANDOM_ROWS:
        print(f"{k:38s} " + " ".join(f"{fmt(counts[m][k]):>22s}" for m in METHODS))
    print("\nmarkdown (README):\n")
    print(markdown(out))
    print(f"\n{out['seconds']:.1f} s")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=1)
    return out


if __name__ == "__main__":
    main()
