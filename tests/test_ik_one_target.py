"""One target of ``redundancy.ik`` takes a short path (Python scalars around one kernel call,
``_ik_n3_one`` for n = 3 and ``_ik_general_one`` for n >= 4): it must give the result the batch
path gives for the same target, every field bit for bit, found or not.

The batch path (``_ik_checked`` over an (N, 2) array, the compiled batch kernels, numpy for f,
p(q) and |p(q) - T|) is the independent reference; p(q) is checked once more against
``kinematics.endpoint``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dualtriangle import Manipulator, presets
from dualtriangle import kinematics as kin
from dualtriangle import redundancy as rd

EXACT = ("min-norm", "sum-abs", "max-abs")


def _targets(arm, q0, count, seed):
    """End-points of random admissible configurations, plus targets reachable only beyond the
    limits (near joint 1 the chain must fold more than its limits allow)."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(-0.9, 0.9, (count, arm.n)) * arm.joint_limits
    T = kin.endpoint(arm, q)
    b1 = float(arm.base_offset)
    folded = np.array([[b1 + 0.3, 0.0], [b1 - 0.5, 0.0], [b1 + 0.05, 0.1]]) * arm.length_scale
    return np.vstack([T, folded])


def _fields_equal(one, row):
    for field in dataclasses.fields(one):
        a, b = getattr(one, field.name), getattr(row, field.name)
        if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
            np.testing.assert_array_equal(a, b, err_msg=field.name)
        elif isinstance(a, float) and np.isnan(a):
            assert np.isnan(b), field.name
        else:
            assert a == b, field.name
            assert type(a) is type(b) or field.name == "status", field.name


def _row(batch, i, where):
    """Row i of a batch result as the single-target result has it (the batch message names
    the target by index in the summary only)."""
    return rd.IKResult(
        q=batch.q[i],
        objective=batch.objective,
        objective_value=float(batch.objective_value[i]),
        endpoint=batch.endpoint[i],
        target_error=float(batch.target_error[i]),
        branch=int(batch.branch[i]),
        success=bool(batch.success[i]),
        status=batch.status[i],
        message=str(batch.message[i]),
        summary=str(batch.message[i]),
        target=batch.target[i],
        q0=batch.q0,
    )


@pytest.mark.parametrize("n", [3, 4, 6, 10])
def test_one_target_equals_its_row_of_the_batch_bit_for_bit(n):
    # a = 3 b: joint limits of about 0.64 rad, so that the folded targets fail for every n
    arm = Manipulator.symmetric(n, a=3.0 * presets.B)
    q0 = np.linspace(-0.1, 0.1, n)
    T = _targets(arm, q0, 8 if n >= 6 else 12, seed=n)
    for name in EXACT:
        batch = rd.ik(arm, T, q0, name)
        assert not np.all(batch.success) and np.any(batch.success)
        for i, target in enumerate(T):
            one = rd.ik(arm, target, q0, name)
            _fields_equal(one, _row(batch, i, target))
            if one.success:
                p = kin.endpoint(arm, one.q)
                assert np.linalg.norm(p - target) <= 1e-12 * arm.length_scale
                np.testing.assert_allclose(one.endpoint, p, rtol=0, atol=1e-14)


def test_one_target_reports_start_beyond_limits_and_unreachable_as_the_batch_does():
    arm = presets.paper_arm(5)
    q0 = np.linspace(-0.1, 0.1, 5)
    far = np.array([20.0, 0.0]) * arm.length_scale  # beyond the outer reach (9 b + b1)
    inside = kin.endpoint(arm, np.full(5, 0.2))
    q0_bad = q0.copy()
    q0_bad[2] = 1.01 * arm.joint_limits[2]
    for target, start in ((far, q0), (inside, q0_bad)):
        one = rd.ik(arm, target, start, "sum-abs")
        batch = rd.ik(arm, np.stack([target, target]), start, "sum-abs")
        assert not one.success
        assert one.status == batch.status[0]
        assert one.message == batch.message[0]
