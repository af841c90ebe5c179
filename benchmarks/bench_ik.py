"""Throughput of the batch inverse kinematics with redundancy resolution (n = 3, paper's arm).

Usage: ``python benchmarks/bench_ik.py [--targets N] [--repeat R] [--grid-points G]``

Prints targets per second for every objective of :func:`dualtriangle.redundancy.ik` on a batch
of random reachable targets (end-points of random admissible configurations), and, as the
baseline in the same run, the closed form :func:`dualtriangle.kinematics.ik_given_q1` (eq. 7)
on the same batch; the ratio says how many closed-form evaluations one exact global optimum
costs. Best of R runs (the machine may be shared).
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from dualtriangle import Manipulator, presets
from dualtriangle import kinematics as kin
from dualtriangle import redundancy as rd


def best_time(fn, repeat):
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--targets", type=int, default=10_000)
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--grid-points", type=int, default=None)
    args = p.parse_args(argv)

    arm = Manipulator.symmetric()
    lim = arm.joint_limits
    rng = np.random.default_rng(0)
    q_true = rng.uniform(-1.0, 1.0, (args.targets, 3)) * lim * 0.999
    T = kin.endpoint(arm, q_true)
    q0 = np.array(presets.Q0)  # the paper's initial configuration
    N = len(T)

    print(f"numpy {np.__version__}, python {platform.python_version()}, {os.cpu_count()} CPUs")
    print(
        f"{N} random reachable targets, q0 = {q0.tolist()}, "
        f"grid_points = {args.grid_points or rd.DEFAULT_GRID_POINTS}, best of {args.repeat}"
    )

    branch = np.where(q_true[:, 2] >= 0, 1, -1)
    t_cf, (qc, _) = best_time(lambda: kin.ik_given_q1(arm, T, q_true[:, 0], branch), args.repeat)
    cf_rate = N / t_cf
    err_cf = np.max(np.linalg.norm(kin.endpoint(arm, qc) - T, axis=1))
    print(
        f"{'ik_given_q1 (eq. 7)':>22}: {cf_rate:12,.0f} targets/s   (max |p(q) - T| = {err_cf:.1e})"
    )

    for name in rd.OBJECTIVES:
        t, res = best_time(
            lambda name=name: rd.ik(arm, T, q0, name, grid_points=args.grid_points), args.repeat
        )
        rate = N / t
        ok = np.asarray(res.success)
        if name == "linearized":
            extra = f"lands within limits: {ok.mean():.1%}"
        else:
            err = np.max(np.linalg.norm(res.endpoint[ok] - T[ok], axis=1))
            extra = f"ok {ok.mean():.1%}, max |p(q) - T| = {err:.1e}"
        print(
            f"{'ik ' + name:>22}: {rate:12,.0f} targets/s   closed form / this = "
            f"{cf_rate / rate:7.0f}   {extra}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
