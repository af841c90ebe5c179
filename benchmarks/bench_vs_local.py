"""Exact global redundancy resolution against a general-purpose local solver, same run.

Usage: ``python benchmarks/bench_vs_local.py [--targets N]``

For N random reachable targets of the paper's arm (q0 = (-0.1, 0.1, 0.1)) it solves every
objective with :func:`dualtriangle.redundancy.ik` (one batch call) and, as the baseline, with
``scipy.optimize.minimize(method="SLSQP")`` started from q0 for each target (the usual
general-purpose approach: a local optimiser on the equality constraint p(q) = target, joint
limits as bounds; sum-abs and max-abs recast as smooth problems with auxiliary variables).
It prints the time per target of both, their ratio, and how often the local solver fails or
ends worse than the global optimum (by more than 1e-9 in the objective).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.optimize import minimize

from dualtriangle import Manipulator, presets
from dualtriangle import kinematics as kin
from dualtriangle import redundancy as rd


def local_solve(arm, target, q0, objective):
    """SLSQP from q0; returns (q, success)."""
    n = arm.n
    lim = arm.joint_limits * (1 - 1e-9)

    def cons_p(x):
        return kin.endpoint(arm, x[:n]) - target

    if objective == "min-norm":
        fun = lambda x: float(np.sum((x - q0) ** 2))  # noqa: E731
        x0, bounds, cons = q0.copy(), [(-v, v) for v in lim], [{"type": "eq", "fun": cons_p}]
    elif objective == "sum-abs":
        # minimise sum u, u >= |q - q0|
        fun = lambda x: float(np.sum(x[n:]))  # noqa: E731
        x0 = np.concatenate([q0, np.full(n, 0.1)])
        bounds = [(-v, v) for v in lim] + [(0, None)] * n
        cons = [
            {"type": "eq", "fun": cons_p},
            {"type": "ineq", "fun": lambda x: x[n:] - (x[:n] - q0)},
            {"type": "ineq", "fun": lambda x: x[n:] + (x[:n] - q0)},
        ]
    else:  # max-abs: minimise t, t >= |q_i - q0_i|
        fun = lambda x: float(x[n])  # noqa: E731
        x0 = np.concatenate([q0, [0.1]])
        bounds = [(-v, v) for v in lim] + [(0, None)]
        cons = [
            {"type": "eq", "fun": cons_p},
            {"type": "ineq", "fun": lambda x: x[n] - (x[:n] - q0)},
            {"type": "ineq", "fun": lambda x: x[n] + (x[:n] - q0)},
        ]
    r = minimize(
        fun,
        x0,
        method="SLSQP",
        bounds=bounds,
        constraints=cons,
        options={"maxiter": 200, "ftol": 1e-12},
    )
    q = r.x[:n]
    ok = bool(r.success) and np.linalg.norm(cons_p(r.x)) < 1e-9
    return q, ok


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--targets", type=int, default=300)
    args = p.parse_args(argv)
    arm = Manipulator.symmetric()
    rng = np.random.default_rng(1)
    q_true = rng.uniform(-1.0, 1.0, (args.targets, 3)) * arm.joint_limits * 0.999
    T = kin.endpoint(arm, q_true)
    q0 = np.array(presets.Q0)
    N = len(T)
    print(f"{N} random reachable targets, paper's arm, q0 = {q0.tolist()}")
    print(
        f"{'objective':>10} {'global us/target':>17} {'SLSQP us/target':>16} {'ratio':>7} "
        f"{'SLSQP failed':>13} {'SLSQP worse':>12}"
    )
    for objective in ("sum-abs", "max-abs", "min-norm"):
        t = time.perf_counter()
        res = rd.ik(arm, T, q0, objective)
        t_global = (time.perf_counter() - t) / N
        t = time.perf_counter()
        failed = worse = 0
        for i in range(N):
            q, ok = local_solve(arm, T[i], q0, objective)
            if not ok:
                failed += 1
                continue
            f_local = float(rd.objective_value(objective, q, q0))
            if f_local > float(res.objective_value[i]) + 1e-9:
                worse += 1
        t_local = (time.perf_counter() - t) / N
        print(
            f"{objective:>10} {t_global * 1e6:17.1f} {t_local * 1e6:16.0f} "
            f"{t_local / t_global:7.0f} {failed / N:13.1%} {worse / N:12.1%}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
