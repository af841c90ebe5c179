"""One target of ``pipeline.solve`` without constraints takes a short path where every stage
succeeds (``pipeline._solve_one``): it must return what the general path (the batch state and
its stages, run for one target) returns, every field bit for bit, and leave every failure to the
general path.

The reference is the general path itself, reached by disabling the short path; both run for
the same inputs, so any difference in the arithmetic, a field or a status shows up.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dualtriangle import Manipulator, Segment, pipeline, presets
from dualtriangle import kinematics as kin


def _equal(a, b, name):
    if dataclasses.is_dataclass(a) and not isinstance(a, type):
        assert dataclasses.is_dataclass(b), name
        for f in dataclasses.fields(a):
            _equal(getattr(a, f.name), getattr(b, f.name), f"{name}.{f.name}")
    elif isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        np.testing.assert_array_equal(a, b, err_msg=name)
        assert np.shape(a) == np.shape(b), name
    elif isinstance(a, float) and np.isnan(a):
        assert isinstance(b, float) and np.isnan(b), name
    else:
        assert a == b, name
        assert type(a) is type(b), name


def _general(monkeypatch, *args, **kwargs):
    with monkeypatch.context() as m:
        m.setattr(pipeline, "_solve_one", lambda *a: None)
        return pipeline.solve(*args, **kwargs)


def _targets(arm, q0, count, seed):
    """End-points of random configurations (some beyond what the loads allow, some beyond the
    limits), one unreachable point and one near q0's end-point."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(-0.95, 0.95, (count, arm.n)) * arm.joint_limits
    T = kin.endpoint(arm, q)
    near = kin.endpoint(arm, q0 + 0.02)
    far = np.array([1.2 * float(arm.link_lengths.sum()) + float(arm.base_offset), 0.0])
    return np.vstack([T, near, far])


@pytest.mark.parametrize(
    "arm_name, n",
    [("paper", 3), ("unequal", 3), ("paper", 5)],
    ids=["paper3", "unequal3", "paper5"],
)
def test_one_target_equals_the_general_path_bit_for_bit(monkeypatch, arm_name, n):
    if arm_name == "paper":
        arm = presets.paper_arm(n)
    else:
        # symmetric segments of three sizes (as the regression fixtures' unequal3)
        arm = Manipulator(
            segments=(
                Segment.symmetric(a=1.1, b=1.0, k=1.0, L0=0.7),
                Segment.symmetric(a=0.9, b=0.8, k=1.0, L0=0.6),
                Segment.symmetric(a=0.7, b=0.6, k=1.0, L0=0.5),
            )
        )
    q0 = np.linspace(-0.1, 0.1, n)
    rng = np.random.default_rng(n)
    T = _targets(arm, q0, 10 if n > 3 else 16, seed=n)
    taken = [0, 0]  # short path results, general-path fallbacks
    real_one = pipeline._solve_one

    def counting(*a):
        out = real_one(*a)
        taken[out is None] += 1
        return out

    monkeypatch.setattr(pipeline, "_solve_one", counting)
    objectives = ("min-norm", "sum-abs", "max-abs", "linearized")
    statuses = set()
    for i, target in enumerate(T):
        F = rng.normal(size=2) * (0.02 if i % 3 else 0.3)  # some loads too large to hold
        for objective in objectives:
            for simulate in (False, True) if i % 2 == 0 else (False,):
                kw = {"force": F, "q0": q0, "objective": objective, "simulate": simulate}
                fast = pipeline.solve(arm, target, **kw)
                ref = _general(monkeypatch, arm, target, **kw)
                _equal(fast, ref, f"target {i} {objective} simulate={simulate}")
                statuses.add(str(ref.status))
    # both paths were exercised: successes on the short one, failures handed back
    assert taken[0] > 0 and taken[1] > 0
    assert "ok" in statuses and len(statuses) > 1


def test_failures_and_constraints_go_the_general_way(monkeypatch):
    arm = presets.paper_arm()
    calls = []
    real_one = pipeline._solve_one

    def spy(*a):
        out = real_one(*a)
        calls.append(out is not None)
        return out

    monkeypatch.setattr(pipeline, "_solve_one", spy)
    q0 = np.array(presets.Q0)
    target = kin.endpoint(arm, np.array([0.2, 0.3, -0.1]))
    ok = pipeline.solve(arm, target, force=presets.FORCE, q0=q0)
    assert ok.success and calls == [True]
    # beyond the reach: ik fails, the general path words it
    out = pipeline.solve(arm, np.array([50.0, 0.0]), force=presets.FORCE, q0=q0)
    assert str(out.status) == "unreachable" and calls == [True, False]
    assert out.message and out.summary == out.message
    # constraints and quasi-static transitions never take the short path
    pipeline.solve(arm, target, force=presets.FORCE, q0=q0, rest_length_bounds=(0.01, 5.0))
    pipeline.solve(arm, target, force=presets.FORCE, q0=q0, transition="quasistatic")
    assert calls == [True, False]
