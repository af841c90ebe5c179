"""The top-level API as the issue and the README show it."""

import doctest

import numpy as np

import dualtriangle as dt


def test_package_docstring_example_runs():
    result = doctest.testmod(dt)
    assert result.attempted >= 3 and result.failed == 0


def test_issue_example_closes_the_loop():
    arm = dt.Manipulator.symmetric(n_segments=3, a=1.1, b=1.0, k=1.0, L0=0.7)
    target = np.array([4.5, 2.0])
    sol = dt.solve(arm, target, force=(0.0, -0.05), q0=(-0.1, 0.1, 0.1), objective="min-norm")
    assert sol.success and sol.status == "ok"
    # the simulator, released from q0 with the computed rest lengths, lands on the target;
    # checked here by recomputing the end-point of the simulated q with eq. (6) by hand
    q = sol.simulated.q
    b = 1.0
    x = b + 2 * b * np.cos(q[0]) + 2 * b * np.cos(q[0] + q[1]) + b * np.cos(q.sum())
    y = 2 * b * np.sin(q[0]) + 2 * b * np.sin(q[0] + q[1]) + b * np.sin(q.sum())
    assert np.hypot(x - target[0], y - target[1]) < 1e-9
    # rest lengths are L0 -+ Delta
    np.testing.assert_allclose(sol.rest_lengths[:, 0], 0.7 - sol.delta, atol=1e-15)
    np.testing.assert_allclose(sol.rest_lengths[:, 1], 0.7 + sol.delta, atol=1e-15)


def test_every_public_name_exists():
    for name in dt.__all__:
        assert hasattr(dt, name), name
