"""Issue 9's performance table, measured in one run against the floor and the SLSQP baseline.

Usage: ``python benchmarks/run.py [--smoke] [--large] [--skip-slow] [--repeat R] [--json FILE]``

Every row of the issue's table is measured on the current code; in the same run the floor (the
closed form eq. (7), :func:`dualtriangle.kinematics.ik_given_q1`, vectorised over the same
targets: no solver can be faster) and the baseline (``scipy.optimize.minimize`` SLSQP from q0
per target, :func:`bench_vs_local.local_solve`). One table is printed: the measured rate
(targets per second) or latency (per target), its ratio to the floor (how many closed-form
evaluations it costs), the issue's goal and how far off it is (``x off`` > 1: that factor
short of the goal; <= 1: met). Rates and latencies are medians of repeats; the machine may be
shared, so the ratios are the point.

Targets (as the issue says): q uniform in +-TARGET_FRACTION of each joint limit, target =
p(q), the paper's arm, q0 = (-0.1, 0.1, 0.1), seeded. For n segments (the rows "n = ...")
the paper's segment n times, q0 = (-0.1, 0.1, ..., 0.1), and only "far" targets: at least
half the reach from the end-point of q0. Those rows time one target after another (the same
far targets every round) and report the median per target; the rows are measured in
alternation, ``n_rounds`` rounds of every row in turn, and a row's value is the median of its
rounds, a ratio row's the median of the per-round ratios (so a minute of a busy host slows
numerator and denominator alike instead of one of them).

The batch rows' ratio to the floor is measured the same way: every repeat of a row is preceded
by the floor on the same targets (median of ``floor_pair`` calls), and the ratio is the median
of the per-repeat ratios.

``--smoke``: tiny sizes and one repeat for every row (the n-segment rows with n capped at
SMOKE_MAX_N), a few seconds; it checks the harness runs and measures nothing meaningful.
``--large``: the batch ``ik`` rows again on 100k targets. ``--skip-slow``: skip the slowest
rows (sum-abs n = 30, min-norm n = 100 and the ratios that need them). ``--json FILE``: the
table (and the machine) as JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field

import numpy as np
import scipy
from bench_vs_local import local_solve

from dualtriangle import kinematics as kin
from dualtriangle import pipeline, presets, statics
from dualtriangle import redundancy as rd

#: Targets are p(q) for q uniform in +-TARGET_FRACTION of each joint limit (issue 9).
TARGET_FRACTION = 0.6
#: "Far" targets of the n-segment rows: at least this fraction of the reach from p(q0).
FAR_FRACTION = 0.5
#: The extra linearized row's targets: p(q0 + dq), dq uniform in +-NEAR_FRACTION of the limits.
NEAR_FRACTION = 0.05
#: Seed of every draw (each row draws from its own generator seeded with it).
SEED = 0
#: Largest n the n-segment rows use under --smoke.
SMOKE_MAX_N = 10
#: Rates below are per second; latencies in seconds.
RATE, LATENCY, RATIO = "/s", "s", "x"


@dataclass(frozen=True)
class Sizes:
    """How much every row measures."""

    batch: int  # targets of the batch rows
    repeat: int  # repeats of the batch rows (median)
    floor_repeat: int  # repeats of the floor (cheap; every ratio depends on it)
    single: int  # targets of the single-target solve rows, one call each
    single_sim: int  # the same with the simulation
    sim_single: int  # statics.simulate calls, one per target
    sim_batch: int  # targets of the batched simulate (statics._simulate_batch)
    slsqp: int  # targets of the SLSQP baseline, per objective
    floor_pair: int  # floor calls before each repeat of a batch row (median; the row's ratio)
    n_targets: int  # far targets per n-segment row
    n_rounds: int  # rounds of the n-segment rows, measured in alternation (median)
    max_n: int | None  # cap on n (smoke only)


FULL = Sizes(
    batch=10_000,
    repeat=5,
    floor_repeat=21,
    single=40,
    single_sim=15,
    sim_single=15,
    sim_batch=10_000,
    slsqp=60,
    floor_pair=5,
    n_targets=200,
    n_rounds=7,
    max_n=None,
)
SMOKE = Sizes(
    batch=200,
    repeat=1,
    floor_repeat=1,
    single=2,
    single_sim=1,
    sim_single=1,
    sim_batch=2,
    slsqp=2,
    floor_pair=1,
    n_targets=1,
    n_rounds=1,
    max_n=SMOKE_MAX_N,
)
LARGE_BATCH = 100_000


@dataclass
class Row:
    """One line of the table; ``value`` None when the row was skipped."""

    name: str
    unit: str  # RATE (per s), LATENCY (s per target) or RATIO (of two other rows)
    value: float | None
    floor_ratio: float | None = None  # floor evaluations per target of this row
    goal: float | None = None  # in ``unit``: a rate is a lower bound, the others upper
    floor_goal: float | None = None  # upper bound on floor_ratio
    note: str = ""
    off: float | None = field(init=False, default=None)  # > 1: that factor short of the goal
    floor_off: float | None = field(init=False, default=None)

    def __post_init__(self):
        if self.value is not None and self.goal is not None:
            self.off = self.goal / self.value if self.unit == RATE else self.value / self.goal
        if self.floor_ratio is not None and self.floor_goal is not None:
            self.floor_off = self.floor_ratio / self.floor_goal


# --------------------------------------------------------------------------------------
# timing


def median_time(fn: Callable[[], object], repeat: int) -> tuple[float, object]:
    """Median wall time of ``repeat`` calls of fn after one untimed call (which compiles or
    loads the kernels it needs), and the last result."""
    fn()
    times, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def paired_time(
    fn: Callable[[], object], base: Callable[[], object], repeat: int, base_repeat: int
) -> tuple[float, float, object]:
    """``median_time`` of fn, each repeat preceded by ``base_repeat`` calls of base (the
    floor): fn's median time, the median of the per-repeat ratios t_fn / median(t_base), and
    fn's last result. One untimed call of each comes first."""
    fn()
    base()
    times, ratios, out = [], [], None
    for _ in range(repeat):
        b = []
        for _ in range(base_repeat):
            t = time.perf_counter()
            base()
            b.append(time.perf_counter() - t)
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
        ratios.append(times[-1] / statistics.median(b))
    return statistics.median(times), statistics.median(ratios), out


def per_call(fn: Callable[[object], object], items: Sequence) -> tuple[float, int]:
    """Median wall time of fn(item) over the items, and how many were timed. One untimed call
    on the first item comes first: it compiles or loads the kernels it needs (a cold cache
    would otherwise time a compilation)."""
    if len(items):
        fn(items[0])
    times = []
    for item in items:
        t = time.perf_counter()
        fn(item)
        times.append(time.perf_counter() - t)
    return statistics.median(times), len(times)


# --------------------------------------------------------------------------------------
# targets


def q0_for(n: int) -> np.ndarray:
    """The paper's q0 = (-0.1, 0.1, 0.1), continued with 0.1 for more segments."""
    return np.array([presets.Q0[0], *([presets.Q0[1]] * (n - 1))])


def draw(arm, count: int, seed: int = SEED):
    """``count`` configurations uniform in +-TARGET_FRACTION of the limits and their end-points."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(-TARGET_FRACTION, TARGET_FRACTION, (count, arm.n)) * arm.joint_limits
    return q, kin.endpoint(arm, q)


def far_targets(arm, q0, count: int) -> np.ndarray:
    """``count`` targets at least FAR_FRACTION of the reach from p(q0), in draw order."""
    p0 = kin.endpoint(arm, q0)
    found, seed = [], SEED
    while sum(len(f) for f in found) < count:
        _, T = draw(arm, 4 * count, seed)
        found.append(T[np.linalg.norm(T - p0, axis=1) >= FAR_FRACTION * arm.reach])
        seed += 1
    return np.concatenate(found)[:count]


# --------------------------------------------------------------------------------------
# formatting


def fmt_value(value: float | None, unit: str) -> str:
    if value is None:
        return "skipped"
    if unit == RATE:
        for scale, prefix in ((1e6, "M"), (1e3, "k")):
            if value >= scale:
                return f"{value / scale:.3g} {prefix}/s"
        return f"{value:.3g} /s"
    if unit == LATENCY:
        for scale, suffix in ((1.0, "s"), (1e-3, "ms"), (1e-6, "us")):
            if value >= scale:
                return f"{value / scale:.3g} {suffix}"
        return f"{value * 1e9:.3g} ns"
    return f"{value:.3g}x"


def fmt_goal(row: Row) -> str:
    if row.goal is None:
        return "-"
    return (">= " if row.unit == RATE else "<= ") + fmt_value(row.goal, row.unit)


def fmt_off(off: float | None) -> str:
    if off is None:
        return "-"
    return f"{off:.3g}" + (" met" if off <= 1 else "")


def fmt_ratio(r: float | None) -> str:
    return "-" if r is None else f"{r:,.0f}" if r >= 10 else f"{r:.2g}"


COLUMNS = ("row", "measured", "x floor", "goal", "x off", "floor goal", "x off (floor)", "note")


def table(rows: list[Row]) -> str:
    cells = [
        (
            r.name,
            fmt_value(r.value, r.unit),
            fmt_ratio(r.floor_ratio),
            fmt_goal(r),
            fmt_off(r.off),
            "-" if r.floor_goal is None else f"<= {r.floor_goal:g}x",
            fmt_off(r.floor_off),
            r.note,
        )
        for r in rows
    ]
    widths = [max(len(c[i]) for c in [COLUMNS, *cells]) for i in range(len(COLUMNS))]

    def line(c):
        return " | ".join(v.ljust(w) for v, w in zip(c, widths, strict=True)).rstrip()

    sep = "-|-".join("-" * w for w in widths)
    return "\n".join([line(COLUMNS), sep, *(line(c) for c in cells)])


# --------------------------------------------------------------------------------------
# the rows


class Bench:
    """Measures the rows in order; ``floor_rate`` (targets per second) set by the first."""

    def __init__(self, sizes: Sizes, skip_slow: bool):
        self.sizes = sizes
        self.skip_slow = skip_slow
        self.arm = presets.paper_arm()
        self.q0 = np.array(presets.Q0)
        self.rows: list[Row] = []
        self.floor_rate = np.nan

    def add(self, row: Row) -> Row:
        self.rows.append(row)
        print(f"  {row.name}: {fmt_value(row.value, row.unit)}", file=sys.stderr, flush=True)
        return row

    def rate(self, name, count, seconds, goal=None, floor_goal=None, note="", floor_ratio=None):
        """A rate row; its floor ratio measured alongside it (``paired_time``) or, if not
        given, from the floor's rate measured first."""
        rate = count / seconds
        if floor_ratio is None:
            floor_ratio = self.floor_rate / rate
        return self.add(Row(name, RATE, rate, floor_ratio, goal, floor_goal, note))

    def latency(self, name, seconds, goal=None, note=""):
        return self.add(Row(name, LATENCY, seconds, seconds * self.floor_rate, goal, note=note))

    def skipped(self, name, unit, goal=None, note="skipped (--skip-slow)"):
        return self.add(Row(name, unit, None, goal=goal, note=note))

    # n = 3 batch rows -----------------------------------------------------------------

    def floor_and_ik(self, count: int, suffix: str = "") -> dict[str, object]:
        """The floor on ``count`` targets (the ratios of the rows after it use it) and the batch
        ik rows on the same targets; their results."""
        s, arm, q0 = self.sizes, self.arm, self.q0
        q_true, T = draw(arm, count)
        label = f"{count:,} targets"
        branch = np.where(q_true[:, 2] >= 0, 1, -1)

        def floor():
            return kin.ik_given_q1(arm, T, q_true[:, 0], branch)

        t, _ = median_time(floor, s.floor_repeat)
        self.floor_rate = count / t
        self.rate(f"floor: ik_given_q1 (eq. 7) batch{suffix}", count, t, note=label)
        goals = {  # (rate, floor ratio) from the issue
            "min-norm": (300e3, 50),
            "sum-abs": (100e3, 150),
            "max-abs": (100e3, 150),
            "linearized": (3e6, 5),
        }
        results = {}
        for objective, (goal, floor_goal) in goals.items():
            t, ratio, res = paired_time(
                lambda o=objective: rd.ik(arm, T, q0, o), floor, s.repeat, s.floor_pair
            )
            results[objective] = res
            ok = np.mean(res.success)
            note = f"{label}, ok {ok:.0%}"
            self.rate(f"batch ik {objective}{suffix}", count, t, goal, floor_goal, note, ratio)
        if not suffix:
            # the draw lands 3 of 4 steps beyond a limit, and every failure costs a
            # message; the same row where every step lands inside (the case the issue's
            # 1.5-2.9 M/s figure fits), for comparison
            rng = np.random.default_rng(SEED)
            dq = rng.uniform(-NEAR_FRACTION, NEAR_FRACTION, (count, 3)) * arm.joint_limits
            T_near = kin.endpoint(arm, q0 + dq)
            t, res = median_time(lambda: rd.ik(arm, T_near, q0, "linearized"), s.repeat)
            note = (
                f"{label} p(q0 + dq), dq in +-{NEAR_FRACTION} limit, ok {np.mean(res.success):.0%}"
            )
            self.rate("batch ik linearized, near q0", count, t, 3e6, 5, note)
        results["T"] = T
        return results

    def solve_rows(self, T, ik_min_norm_rate: float):
        """Batch and single-target solve, then statics.simulate on its rest lengths."""
        s, arm, q0, F = self.sizes, self.arm, self.q0, presets.FORCE
        N = len(T)

        def batch():
            return pipeline.solve(arm, T, force=F, q0=q0, objective="min-norm", simulate=False)

        t, sol = median_time(batch, s.repeat)
        outside = t / N - 1.0 / ik_min_norm_rate
        self.rate(
            "batch solve min-norm, no simulation",
            N,
            t,
            200e3,
            note=f"{N:,} targets, F = {F}; {outside * 1e6:.3g} us per target outside the ik",
        )
        ok = np.flatnonzero(sol.success)

        def one(simulate):
            return lambda i: pipeline.solve(arm, T[i], force=F, q0=q0, simulate=simulate)

        t, k = per_call(one(False), ok[: s.single])
        self.latency("single solve, no simulation", t, 50e-6, f"median over {k} targets")
        t, k = per_call(one(True), ok[: s.single_sim])
        self.latency("single solve, with simulation", t, 150e-6, f"median over {k} targets")

        def sim(i):
            return statics.simulate(arm, sol.rest_lengths[i], F, q_start=q0)

        t, k = per_call(sim, ok[: s.sim_single])
        self.latency("simulate, single", t, 100e-6, f"median over {k} targets, released from q0")
        group = ok[: s.sim_batch]
        rest = sol.rest_lengths[group]
        t, _ = median_time(lambda: statics._simulate_batch(arm, rest, F, q0), s.repeat)
        self.rate(
            "simulate, batch",
            len(group),
            t,
            100e3,
            note=f"{len(group):,} targets, one call",
        )

    def slsqp_rows(self, ik_results):
        """bench_vs_local's SLSQP from q0 per target, on the first targets of the batch."""
        T = ik_results["T"][: self.sizes.slsqp]
        for objective in ("min-norm", "sum-abs", "max-abs"):
            best = np.asarray(ik_results[objective].objective_value)[: len(T)]
            failed = worse = 0
            t = time.perf_counter()
            for i, target in enumerate(T):
                q, ok = local_solve(self.arm, target, self.q0, objective)
                failed += not ok
                worse += ok and float(rd.objective_value(objective, q, self.q0)) > best[i] + 1e-9
            t = (time.perf_counter() - t) / len(T)
            share = f"failed {failed / len(T):.0%}, worse than the global {worse / len(T):.0%}"
            note = f"mean over {len(T)} targets; {share}"
            self.latency(f"baseline SLSQP {objective} (n = 3)", t, note=note)

    # n-segment rows -------------------------------------------------------------------

    def n_rows(self):
        """min-norm n = 4, 10, 30, 100 and sum-abs n = 10, 30 on far targets, in alternation
        (``n_rounds`` rounds of every row in turn); then the ratio rows, each the median of
        its per-round ratios."""
        s = self.sizes
        rows = [("min-norm", n) for n in (4, 10, 30, 100)] + [("sum-abs", 10), ("sum-abs", 30)]
        slow = {("min-norm", 100), ("sum-abs", 30)}
        goals = {("min-norm", 100): 2e-3}
        runs = {}  # (objective, n) -> (one target's ik, the far targets)
        far: dict[int, np.ndarray] = {}  # n -> far targets (one draw for both objectives)
        for objective, n in rows:
            if (objective, n) in slow and self.skip_slow:
                continue
            n_used = n if s.max_n is None else min(n, s.max_n)
            arm = presets.paper_arm(n_used)
            q0 = q0_for(n_used)
            if n_used not in far:
                far[n_used] = far_targets(arm, q0, s.n_targets)

            def run(target, arm=arm, q0=q0, objective=objective):
                return rd.ik(arm, target, q0, objective)

            runs[objective, n] = (run, far[n_used])
        rounds: dict[tuple[str, int], list[float]] = {key: [] for key in runs}
        for _ in range(s.n_rounds):
            for key, (run, T) in runs.items():
                rounds[key].append(per_call(run, T)[0])
        # printed in the order: each ratio after the rows it divides
        ratios = {
            ("min-norm", 100): ("min-norm t(100) / t(10)", ("min-norm", 10), 15),
            ("sum-abs", 10): ("sum-abs / min-norm, n = 10", ("min-norm", 10), 3),
            ("sum-abs", 30): ("sum-abs / min-norm, n = 30", ("min-norm", 30), 3),
        }
        for key in rows:
            objective, n = key
            name = f"{objective} n = {n} (far)"
            if key not in runs:
                self.skipped(name, LATENCY, goals.get(key))
            else:
                note = f"median per target over {s.n_targets} far targets, of {s.n_rounds} rounds"
                if s.max_n is not None and n > s.max_n:
                    note += f" (smoke: n = {s.max_n})"
                self.latency(name, statistics.median(rounds[key]), goals.get(key), note)
            if key in ratios:
                ratio_name, den, goal = ratios[key]
                self.paired_ratio(ratio_name, rounds, key, den, goal)

    def paired_ratio(self, name, rounds, num, den, goal):
        """The median over the rounds of the ratio of two rows measured in the same round."""
        if num not in rounds or den not in rounds:
            return self.add(Row(name, RATIO, None, goal=goal, note="needs a skipped row"))
        ratios = [a / b for a, b in zip(rounds[num], rounds[den], strict=True)]
        note = f"median of {len(ratios)} per-round ratios"
        return self.add(Row(name, RATIO, statistics.median(ratios), goal=goal, note=note))


def environment() -> dict[str, object]:
    threads = {
        k: os.environ[k] for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS") if k in os.environ
    }
    return {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "cpus": os.cpu_count(),
        "machine": platform.machine(),
        "blas_threads_env": threads,
        "date_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime()),
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--smoke", action="store_true", help="tiny sizes, one repeat (checks it runs)")
    p.add_argument(
        "--large", action="store_true", help=f"batch ik rows on {LARGE_BATCH:,} targets too"
    )
    p.add_argument("--skip-slow", action="store_true", help="skip sum-abs n = 30, min-norm n = 100")
    p.add_argument("--repeat", type=int, default=None, help="repeats of the batch rows (median)")
    p.add_argument("--json", metavar="FILE", help="save the table as JSON")
    args = p.parse_args(argv)
    sizes = SMOKE if args.smoke else FULL
    if args.repeat is not None:
        if args.repeat < 1:
            p.error("--repeat must be at least 1")
        sizes = Sizes(**{**asdict(sizes), "repeat": args.repeat})

    env = environment()
    start = time.perf_counter()
    bench = Bench(sizes, args.skip_slow)
    print("measuring (rows as they finish):", file=sys.stderr)
    ik = bench.floor_and_ik(sizes.batch)
    if args.large and not args.smoke:
        floor_rate = bench.floor_rate
        bench.floor_and_ik(LARGE_BATCH, suffix=", 100k")
        bench.floor_rate = floor_rate  # the rows below run on the default batch
    min_norm_rate = next(r.value for r in bench.rows if r.name == "batch ik min-norm")
    bench.solve_rows(ik["T"], min_norm_rate)
    bench.n_rows()
    bench.slsqp_rows(ik)
    elapsed = time.perf_counter() - start

    print(
        f"dualtriangle benchmarks{' (SMOKE: sizes not representative)' if args.smoke else ''}: "
        f"python {env['python']}, numpy {env['numpy']}, scipy {env['scipy']}, {env['cpus']} CPUs, "
        f"BLAS threads env {env['blas_threads_env'] or 'unset'}, {env['date_utc']} UTC"
    )
    print(
        f"paper's arm, q0 = {presets.Q0}, targets p(q) for q uniform in +-{TARGET_FRACTION} of "
        f"each joint limit (seed {SEED}); far: >= {FAR_FRACTION} reach from p(q0); "
        f"batch rows median of {sizes.repeat}, floor of {sizes.floor_repeat}; "
        f"n-segment rows {sizes.n_targets} far targets, "
        f"median of {sizes.n_rounds} alternated rounds"
    )
    print(
        "x floor: closed-form eq. (7) evaluations per target (batch ik rows: median of the "
        f"ratios to the floor timed before each repeat, {sizes.floor_pair} calls); "
        "x off: factor short of the goal"
    )
    print()
    print(table(bench.rows))
    print()
    print(f"total {elapsed:.0f} s")
    if args.json:
        payload = {
            "environment": env,
            "smoke": args.smoke,
            "sizes": asdict(sizes),
            "elapsed_s": elapsed,
            "rows": [asdict(r) for r in bench.rows],
        }
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(payload, f, indent=2)
            f.write("\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
