"""The benchmark harness still runs: ``benchmarks/run.py --smoke`` prints every row of issue 9's
table. Benchmarks are not tests: no timing is asserted here, only that the harness runs, prints
each row and writes the same rows as JSON.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

RUN = Path(__file__).resolve().parent.parent / "benchmarks" / "run.py"

#: Every row of issue 9's table (plus the floor, the baselines and the derived ratios).
ROWS = [
    "floor: ik_given_q1 (eq. 7) batch",
    "batch ik min-norm",
    "batch ik sum-abs",
    "batch ik max-abs",
    "batch ik linearized",
    "batch ik linearized, near q0",
    "batch solve min-norm, no simulation",
    "single solve, no simulation",
    "single solve, with simulation",
    "simulate, single",
    "simulate, batch",
    "min-norm n = 4 (far)",
    "min-norm n = 10 (far)",
    "min-norm n = 30 (far)",
    "min-norm n = 100 (far)",
    "min-norm t(100) / t(10)",
    "sum-abs n = 10 (far)",
    "sum-abs / min-norm, n = 10",
    "sum-abs n = 30 (far)",
    "sum-abs / min-norm, n = 30",
    "baseline SLSQP min-norm (n = 3)",
    "baseline SLSQP sum-abs (n = 3)",
    "baseline SLSQP max-abs (n = 3)",
]
SLOW = {"min-norm n = 100 (far)", "sum-abs n = 30 (far)"}
NEED_SLOW = {"min-norm t(100) / t(10)", "sum-abs / min-norm, n = 30"}


def run(*args):
    return subprocess.run(
        [sys.executable, str(RUN), "--smoke", *args],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


def table_rows(stdout):
    """The first cell of every table line (between the header rule and the blank line)."""
    lines = stdout.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("---")) + 1
    end = lines.index("", start)
    return [line.split(" | ")[0].rstrip() for line in lines[start:end]]


def test_smoke_prints_every_row_and_its_json(tmp_path):
    out = tmp_path / "bench.json"
    proc = run("--json", str(out))
    assert proc.returncode == 0, proc.stderr
    assert table_rows(proc.stdout) == ROWS
    saved = json.loads(out.read_text(encoding="utf-8"))
    assert saved["smoke"] is True
    assert [r["name"] for r in saved["rows"]] == ROWS
    # every row measured something (smoke skips none); no bound on what
    for r in saved["rows"]:
        assert r["value"] is not None and math.isfinite(r["value"]) and r["value"] > 0, r


def test_skip_slow_still_prints_every_row():
    proc = run("--skip-slow")
    assert proc.returncode == 0, proc.stderr
    assert table_rows(proc.stdout) == ROWS
    for line in proc.stdout.splitlines():
        name = line.split(" | ")[0].rstrip()
        if name in SLOW | NEED_SLOW:
            assert "skipped" in line, line


def test_obstacle_benchmarks_smoke_print_their_tables():
    """bench_obstacles (three methods along an end-point path) and bench_plan (the motion
    planners) still run in their smoke modes and print their markdown comparison tables."""
    for name, needle in (
        ("bench_obstacles.py", "planned"),
        ("bench_plan.py", "lattice"),
    ):
        script = RUN.parent / name
        out = subprocess.run(
            [sys.executable, str(script), "--smoke"], capture_output=True, text=True, timeout=900
        )
        assert out.returncode == 0, out.stderr[-2000:]
        table = [line for line in out.stdout.splitlines() if line.startswith("|")]
        assert len(table) >= 3 and any(needle in line for line in table), out.stdout[-2000:]
