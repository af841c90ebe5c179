"""Shared test data and helpers that are not fixtures: segments and arms used in
``parametrize`` lists and at module level, and the CLI runner (see conftest.py for fixtures).

Test modules import it as ``helpers`` (pytest puts this folder on ``sys.path``).
"""

from __future__ import annotations

import json
import re

import numpy as np

from dualtriangle import Manipulator, Segment
from dualtriangle import kinematics as kin
from dualtriangle import segment as sg
from dualtriangle.cli import main

#: An asymmetric segment with five equilibria under the small external torque FIVE_MEXT.
FIVE = Segment(
    a1=0.36629758629327674,
    b1=1.314136889127795,
    a2=1.0524301373218485,
    b2=0.6804312254927152,
    k1=1.0961948802975265,
    k2=1.1373269853075763,
    L0=1.3707012743894382,
)
FIVE_REST = (0.68046056, 0.84217997)
FIVE_MEXT = -0.2014280189552502

#: Points of the uniform grid of :func:`dense_roots`.
DENSE = 400_000


def dense_roots(seg, rest, m_ext, n=DENSE):
    """Sign changes of M + M_ext on a uniform grid of n points over (-q_lim, q_lim).

    Independent of the solver's bracketing: a reference for ``segment.equilibria``.
    """
    qlim = seg.joint_limit
    q = np.linspace(-qlim, qlim, n)[1:-1]
    f = sg.torque(seg, q, rest) + m_ext
    idx = np.flatnonzero(np.sign(f[:-1]) * np.sign(f[1:]) < 0)
    exact = q[f == 0.0]
    return np.sort(np.concatenate([0.5 * (q[idx] + q[idx + 1]), exact]))


def mixed_arm(n: int) -> Manipulator:
    """``n`` unequal, asymmetric segments (different a, b per triangle, k2 = 1.5 k1)."""
    return Manipulator(
        segments=tuple(
            Segment(
                a1=0.9 + 0.1 * i,
                b1=1.0 + 0.2 * i,
                a2=1.2 - 0.05 * i,
                b2=0.8 + 0.15 * i,
                k1=1.0,
                k2=1.5,
                L0=0.7,
            )
            for i in range(n)
        )
    )


def _no_nan(name):
    raise AssertionError(f"JSON output contains {name}")


def run(capsys, *argv):
    """Run the CLI with --json; return (exit code, parsed JSON object, stderr)."""
    argv = [str(a) for a in argv]
    if "--json" not in argv:
        argv.append("--json")
    code = main(argv)
    out, err = capsys.readouterr()
    lines = out.splitlines()
    assert len(lines) == 1, f"expected exactly one line of JSON on stdout, got {out!r}"
    obj = json.loads(lines[0], parse_constant=_no_nan)
    assert isinstance(obj, dict)
    return code, obj, err


_NUMBER = re.compile(r"-?\d+\.\d+(?:e[-+]?\d+)?")


def rounded_numbers(text: str) -> str:
    """Numbers inside a message to 8 significant digits (how messages are compared across
    library versions, whose last digits differ)."""
    return _NUMBER.sub(lambda m: f"{float(m.group()):.8g}", text)


# --------------------------------------------------------------------------------------
# chains of n >= 4 segments: the benchmark's q0 and far targets, and the closed form eq. (7)


def q0_for(n: int) -> np.ndarray:
    """The paper's q0 = (-0.1, 0.1, 0.1) continued with 0.1 (as benchmarks/run.py)."""
    return np.r_[-0.1, np.full(n - 1, 0.1)]


def far_targets(arm, q0, count: int, seed: int) -> np.ndarray:
    """p(q) for q uniform in +-0.6 of the limits, at least half the reach from p(q0)."""
    rng = np.random.default_rng(seed)
    p0 = kin.endpoint(arm, q0)
    out: list[np.ndarray] = []
    while len(out) < count:
        T = kin.endpoint(arm, rng.uniform(-0.6, 0.6, (4 * count, arm.n)) * arm.joint_limits)
        out.extend(T[np.linalg.norm(T - p0, axis=1) >= 0.5 * arm.reach])
    return np.array(out[:count])


def fd_jacobian(arm, q, h=1e-6) -> np.ndarray:
    """dp/dq (2, n) at q by central differences of ``kinematics.endpoint`` (step h)."""
    J = np.empty((2, arm.n))
    for i in range(arm.n):
        e = np.zeros(arm.n)
        e[i] = h
        J[:, i] = (kin.endpoint(arm, q + e) - kin.endpoint(arm, q - e)) / (2 * h)
    return J


def complete_by_closed_form(arm, T, head) -> list[tuple[np.ndarray, np.ndarray]]:
    """Both elbows' configurations (rows) with the first n - 2 angles ``head`` (rows) that
    reach T by the two-link closed form (eq. 7), and where they exist: ``[(q, ok)]`` for
    elbow +1 then -1."""
    l = arm.link_lengths
    n = arm.n
    phi = np.cumsum(head, axis=1)
    px = arm.base_offset + (l[: n - 2] * np.cos(phi)).sum(1)
    py = (l[: n - 2] * np.sin(phi)).sum(1)
    vx, vy = T[0] - px, T[1] - py
    la, lb = l[n - 2], l[n - 1]
    C = (vx * vx + vy * vy - la * la - lb * lb) / (2 * la * lb)
    out = []
    for elbow in (1.0, -1.0):
        S = elbow * np.sqrt(np.clip(1 - C * C, 0, 1))
        qb = np.arctan2(S, C)
        qa = np.angle(
            np.exp(1j * (np.arctan2(vy, vx) - np.arctan2(lb * S, la + lb * C) - phi[:, -1]))
        )
        out.append((np.c_[head, qa, qb], np.abs(C) <= 1))
    return out
