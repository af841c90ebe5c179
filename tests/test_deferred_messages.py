"""A batch's ik messages are formatted on first read (messages.deferred_message), and the
linearized step's bookkeeping is one compiled pass (_linearized.landings): both must give
exactly what the one-target answers and the plain formulas give."""

import dataclasses

import numpy as np
import pytest

import dualtriangle as dt
from dualtriangle import kinematics, messages, redundancy

PAPER = dt.Manipulator.symmetric(3)
Q0 = np.array([-0.1, 0.1, 0.1])


def _mixed_targets(arm, count, seed):
    """Targets that land inside, beyond the limits and outside the workspace."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(-0.9, 0.9, (count, arm.n)) * arm.joint_limits
    T = kinematics.endpoint(arm, q)
    T[::7] *= 3.0  # unreachable
    return T


@pytest.mark.parametrize("objective", ["linearized", "min-norm", "sum-abs"])
def test_batch_messages_equal_the_single_target_messages(objective):
    T = _mixed_targets(PAPER, 60, 1)
    res = redundancy.ik(PAPER, T, q0=Q0, objective=objective)
    status = np.asarray(res.status)
    assert {"ok", "unreachable"} <= set(status.tolist())
    assert objective != "linearized" or "joint_limits" in set(status.tolist())
    for i, t in enumerate(T):
        one = redundancy.ik(PAPER, t, q0=Q0, objective=objective)
        assert res.message[i] == one.message  # the single target's text, built eagerly
        assert (res.message[i] == "") == (status[i] == "ok")
    k = int(np.flatnonzero(status != "ok")[0])
    first = redundancy.ik(PAPER, T[k], q0=Q0, objective=objective).message
    assert res.summary == first.replace("]", f"] (index {k})", 1)  # after "target [x, y]"


def test_deferred_messages_do_not_see_later_changes_to_the_result_arrays():
    T = _mixed_targets(PAPER, 30, 2)
    res = redundancy.ik(PAPER, T, q0=Q0, objective="linearized")
    expected = [redundancy.ik(PAPER, t, q0=Q0, objective="linearized").message for t in T]
    # the caller may change its arrays (and the inputs) before reading the messages
    res.q[:] = 0.0
    res.target[:] = 1.0
    T[:] = 2.0
    assert res.message.tolist() == expected


def test_message_is_a_field_of_the_dataclass_as_before():
    T = np.array([(5.0, 1.0), (9.0, 0.0)])
    res = redundancy.ik(PAPER, T, q0=Q0)
    assert "message" in [f.name for f in dataclasses.fields(res)]
    assert "unreachable" in repr(res)
    copy = dataclasses.replace(res, summary="x")
    assert copy.message.tolist() == res.message.tolist() and copy.summary == "x"
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.message = np.array(["", ""], dtype=object)  # type: ignore[misc]
    assert res.message is res.message  # formatted once, then kept
    given = redundancy.IKResult(**{f.name: getattr(res, f.name) for f in dataclasses.fields(res)})
    assert given.message is res.message  # a plain value stays what it is


def test_deferred_builds_once():
    calls = []

    def build():
        calls.append(1)
        return np.array(["a"], dtype=object)

    T = np.array([(5.0, 1.0)])
    res = redundancy.ik(PAPER, T, q0=Q0)
    fields = {f.name: getattr(res, f.name) for f in dataclasses.fields(res)}
    fields["message"] = messages.Deferred(build)
    lazy = redundancy.IKResult(**fields)
    assert calls == []
    assert lazy.message.tolist() == ["a"] and lazy.message.tolist() == ["a"]
    assert calls == [1]


@pytest.mark.parametrize("n", [3, 4, 7, 9])
def test_linearized_landings_against_the_plain_formulas(n):
    arm = dt.Manipulator.symmetric(n)
    q0 = np.array([-0.1, *([0.1] * (n - 1))])
    T = _mixed_targets(arm, 400, n)  # > PARALLEL_MIN_ROWS: the parallel kernel
    res = redundancy.ik(arm, T, q0=q0, objective="linearized")
    reach = np.asarray(res.status) != "unreachable"
    dq = redundancy.linearized_step(arm, q0, T[reach])
    q = q0 + dq
    ep = kinematics.endpoint(arm, q)
    inside = np.all(np.abs(q) < arm.joint_limits, axis=-1)
    status = np.asarray(res.status)[reach]
    assert np.array_equal(status == "ok", inside)
    # the landing is reported for every reachable target, inside the limits or not
    assert np.array_equal(res.q[reach], q)
    tol = 0.0 if n < 8 else 1e-14  # numpy sums 8 or more joints pairwise, the kernel in order
    assert np.allclose(res.objective_value[reach], np.sum(dq * dq, axis=1), rtol=tol, atol=0)
    assert np.allclose(res.endpoint[reach], ep, rtol=0, atol=tol * n)
    terr = np.hypot(*(ep - T[reach]).T)
    assert np.allclose(res.target_error[reach], terr, rtol=0, atol=tol * n)
    assert np.all(np.isnan(res.q[~reach])) and np.all(np.isnan(res.endpoint[~reach]))
