"""The control pipeline end to end (pipeline.py): closed loop through the simulator, every error
code on an input made for it, batch = one by one, and paths."""

import math

import numpy as np
import pytest

from dualtriangle import DualTriangleError, Manipulator, Segment
from dualtriangle import loads as ld
from dualtriangle.pipeline import circle_path, line_path, solve, solve_path

PAPER = Manipulator.symmetric(3)  # a/b = 1.1, L0/b = 0.7
Q0 = (-0.1, 0.1, 0.1)  # the paper's initial configuration


def fk_by_hand(q):
    """Eq. (6): x = b + 2bC1 + 2bC12 + bC123, y = 2bS1 + 2bS12 + bS123 (b = 1)."""
    q1, q2, q3 = np.moveaxis(np.asarray(q), -1, 0)
    x = 1 + 2 * np.cos(q1) + 2 * np.cos(q1 + q2) + np.cos(q1 + q2 + q3)
    y = 2 * np.sin(q1) + 2 * np.sin(q1 + q2) + np.sin(q1 + q2 + q3)
    return np.stack([x, y], axis=-1)


def fd_energy_gradient(arm, q, rest, F, h=1e-6):
    g = np.zeros(arm.n)
    for i in range(arm.n):
        e = np.zeros(arm.n)
        e[i] = h
        g[i] = (
            ld.potential_energy(arm, q + e, rest, F) - ld.potential_energy(arm, q - e, rest, F)
        ) / (2 * h)
    return g


def test_closed_loop_many_random_targets_and_loads():
    rng = np.random.default_rng(2024)
    N = 200
    # reachable targets: end-points of random admissible configurations
    targets = fk_by_hand(rng.uniform(-0.7, 0.7, (N, 3)) * PAPER.joint_limits)
    F = rng.normal(scale=0.1, size=(N, 2))
    sol = solve(PAPER, targets, F, q0=Q0)
    ok = sol.success
    statuses = {s: int(np.sum(sol.status == s)) for s in set(sol.status)}
    assert ok.mean() >= 0.6, statuses
    err = sol.simulated.endpoint_error[ok]
    assert np.all(err < 1e-9), err.max()
    for i in np.flatnonzero(ok):
        q_sim = sol.simulated.q[i]
        # the simulated end-point, by eq. (6) written out, is on the target
        assert np.linalg.norm(fk_by_hand(q_sim) - targets[i]) < 1e-9
        assert np.allclose(q_sim, sol.q[i], atol=1e-9)
        # and it is an equilibrium: spring torques balance the load
        assert (
            np.linalg.norm(ld.potential_gradient(PAPER, q_sim, sol.rest_lengths[i], F[i])) < 1e-10
        )
    for i in np.flatnonzero(ok)[:10]:
        g_fd = fd_energy_gradient(PAPER, sol.simulated.q[i], sol.rest_lengths[i], F[i])
        assert np.allclose(g_fd, 0.0, atol=1e-7)
        # tau = J^T F is the gradient of the work F . p(q)
        q = sol.q[i]
        tau_fd = [
            (F[i] @ fk_by_hand(q + 1e-6 * e) - F[i] @ fk_by_hand(q - 1e-6 * e)) / 2e-6
            for e in np.eye(3)
        ]
        assert np.allclose(sol.tau[i], tau_fd, atol=1e-8)
    # the failures are the ones the checks are for, each with a reason
    assert set(sol.status[~ok]) <= {
        "nonpositive_rest_length",
        "unstable_configuration",
        "simulation_mismatch",
    }
    assert np.all(sol.stable[ok]) and np.all(sol.hessian_eigenvalues[ok, 0] > 0)


# targets whose exact optimum puts joint 2 on its limit (1e-14 rad inside it): the flow from q0
# towards such an equilibrium grazes the stop; the simulator must hold the joint there and let
# it go, not report the graze as the chain failing (it did: simulation_mismatch)
AT_THE_LIMIT = [
    ((3.32, 1.85), (-0.086, -0.005)),
    ((-1.22, -1.58), (-0.08, 0.113)),
    ((0.56, -2.77), (0.046, 0.146)),
    ((-0.58, 2.89), (-0.067, -0.058)),
    ((0.3, -3.07), (-0.074, 0.08)),
]


def test_answers_on_a_joint_limit_are_confirmed_by_the_simulation():
    T = np.array([c[0] for c in AT_THE_LIMIT])
    F = np.array([c[1] for c in AT_THE_LIMIT])
    sol = solve(PAPER, T, force=F, q0=Q0)
    assert list(sol.status) == ["ok"] * len(T), sol.message
    gap = PAPER.joint_limits[1] - np.abs(sol.q[:, 1])
    assert np.all((gap > 0) & (gap <= 1e-11))  # really on the limit
    assert np.all(sol.simulated.endpoint_error <= 1e-9)
    assert np.allclose(fk_by_hand(sol.simulated.q), T, atol=1e-9)
    # independently: explicit Euler from q0 with the stops as clipping lands on the answer
    lim = PAPER.joint_limits
    q = np.broadcast_to(np.asarray(Q0), (len(T), 3)).copy()
    for _ in range(3000):
        q = np.clip(q - 0.2 * ld.potential_gradient(PAPER, q, sol.rest_lengths, F), -lim, lim)
    assert np.allclose(q, sol.q, atol=1e-9)


def test_eq2_failure_names_the_parameters_and_the_threshold():
    # a/b = 0.5: the threshold of eq. (2) is 2b(1 - (a/b)^2) = 2 (1 - 0.25) = 1.5 > L0 = 1.0
    arm = Manipulator.symmetric(3, a=0.5, b=1.0, k=1.0, L0=1.0)
    sol = solve(arm, (5.0, 1.0))
    assert sol.status == "unstable_parameters" and not sol.success
    assert "segment 1" in sol.message and "eq. 2" in sol.message
    assert "L0 = 1.0" in sol.message and "= 1.5" in sol.message and "a = 0.5" in sol.message
    # a general segment is judged by its stiffness at q = 0 with both rest lengths L0: for
    # equal triangles eq. (3) gives K(0) = k (L0 b - 2 (b^2 - a^2)) = 1.0 - 1.5 = -0.5
    gen = Manipulator((Segment(0.5, 1.0, 0.5, 1.0, 1.0, 1.000001, 1.0),) * 3)
    sol = solve(gen, (5.0, 1.0))
    assert sol.status == "unstable_parameters"
    K0 = float(sol.message.split("K = ")[1].split(" ")[0])
    assert K0 == pytest.approx(-0.5, abs=1e-5)


def test_the_pipeline_is_confirmed_in_any_consistent_units():
    # the paper's arm in metres and N/m (b = 1 mm, k = 1e-4): the same angles as in units of b,
    # rest lengths x b, torques x k b^2 ... and the simulator must settle (it did not)
    b, k = 1e-3, 1e-4
    arm = Manipulator.symmetric(3, a=1.1 * b, b=b, k=k, L0=0.7 * b)
    ref = solve(PAPER, (5.0, 1.0), force=(0.0, -0.05), q0=Q0)
    sol = solve(arm, (5.0 * b, 1.0 * b), force=(0.0, -0.05 * k * b), q0=Q0)
    assert ref.success and sol.success, sol.message
    assert np.allclose(sol.q, ref.q, atol=1e-12)
    assert np.allclose(sol.rest_lengths, ref.rest_lengths * b, rtol=1e-12)
    assert sol.simulated.endpoint_error <= 1e-9 * b
    assert sol.load_margin == pytest.approx(ref.load_margin, rel=1e-12)


def test_single_result_fields():
    F = (0.05, -0.1)
    sol = solve(PAPER, (5.0, 1.0), F, q0=Q0)
    assert sol.success is True and sol.status == "ok" and sol.message == ""
    assert isinstance(sol.stable, bool) and sol.stable
    assert (
        sol.q.shape == (3,)
        and sol.rest_lengths.shape == (3, 2)
        and sol.hessian_eigenvalues.shape == (3,)
    )
    assert np.allclose(fk_by_hand(sol.q), (5.0, 1.0), atol=1e-12)
    assert np.allclose(sol.endpoint, (5.0, 1.0), atol=1e-12)
    assert np.allclose(sol.rest_lengths[:, 0], 0.7 - sol.delta)
    assert np.allclose(sol.rest_lengths[:, 1], 0.7 + sol.delta)
    assert np.all(np.diff(sol.hessian_eigenvalues) >= 0)
    assert isinstance(sol.load_margin, float) and sol.load_margin > 1
    assert sol.load_margin == ld.load_margin(PAPER, sol.q, F)
    assert sol.simulated.endpoint_error < 1e-9
    # unloaded: the paper's control law (eq. 4) for every segment, and no load margin
    free = solve(PAPER, (5.0, 1.0), q0=Q0, simulate=False)
    q = free.q
    a, b, L0 = 1.1, 1.0, 0.7
    eq4 = (L0 * b * np.sin(q / 2) - (b * b - a * a) * np.sin(q)) / (a * np.cos(q / 2))
    assert np.allclose(free.delta, eq4, atol=1e-14)
    assert math.isnan(free.load_margin) and free.simulated is None


def test_linearized_step_is_confirmed_where_it_lands():
    sol = solve(PAPER, (5.9, 0.4), (0.02, -0.05), q0=Q0, objective="linearized")
    assert sol.success, sol.message
    assert np.linalg.norm(sol.endpoint - (5.9, 0.4)) > 1e-6  # eq. (16) is only a first-order step
    assert np.allclose(sol.endpoint, fk_by_hand(sol.q), atol=1e-13)
    assert sol.simulated.endpoint_error < 1e-9
    assert np.linalg.norm(sol.simulated.endpoint - sol.endpoint) == pytest.approx(
        sol.simulated.endpoint_error
    )


# an asymmetric segment with dM/dDelta = c (k1 sin(theta1/2) + k2 sin(theta2/2)) = 0 at q = 1.5
_BETA = 2 * math.atan(0.3)
_K1 = -math.sin((_BETA - 1.5) / 2) / math.sin((_BETA + 1.5) / 2)
SINGULAR = Manipulator((Segment(a1=0.3, b1=1.0, a2=0.3, b2=1.0, k1=_K1, k2=1.0, L0=2.0),))
ONE = Manipulator.symmetric(1)

# straight three-segment chain: buckling load K0 / lambda_max(A), K0 = 1.12, A_ab = sum_{j>=max} l_j
_A3 = np.array([[5.0, 3.0, 1.0], [3.0, 3.0, 1.0], [1.0, 1.0, 1.0]])
P_CRIT3 = 1.12 / np.linalg.eigvalsh(_A3)[-1]


@pytest.mark.parametrize(
    "code, arm, target, force, q0, objective",
    [
        ("ok", PAPER, (6.0, 0.0), (-0.99 * P_CRIT3, 0.0), (0.0, 0.0, 0.0), "min-norm"),
        (
            "unstable_configuration",
            PAPER,
            (6.0, 0.0),
            (-1.01 * P_CRIT3, 0.0),
            (0.0, 0.0, 0.0),
            "min-norm",
        ),
        # eq. (2) fails (L0 = 1.0 < 2b(1 - 0.25) = 1.5); it is reported before the bad q0
        (
            "unstable_parameters",
            Manipulator.symmetric(3, a=0.5, L0=1.0),
            (5.0, 1.0),
            (0, 0),
            (0, 3.0, 0),
            "min-norm",
        ),
        # q0 beyond the limits is reported before the unreachable target
        ("joint_limits", PAPER, (9.0, 0.0), (0, 0), (0.0, 1.5, 0.0), "min-norm"),
        ("unreachable", PAPER, (9.0, 0.0), (0, 0), Q0, "min-norm"),
        ("unreachable", PAPER, (6.2, 0.0), (0, 0), Q0, "sum-abs"),
        # a target 0.5 b from joint 1 needs a fold far beyond the +-1.48 rad limits
        ("joint_limits", PAPER, (1.5, 0.0), (0, 0), Q0, "min-norm"),
        ("singular_jacobian", PAPER, (5.0, 1.0), (0, 0), (0.0, 0.0, 0.0), "linearized"),
        (
            "singular_control",
            SINGULAR,
            (1 + math.cos(1.5), math.sin(1.5)),
            (0, 0),
            (0.0,),
            "min-norm",
        ),
        ("nonpositive_rest_length", PAPER, (5.0, 1.0), (0.0, -3.0), Q0, "min-norm"),
        # a compressed single segment with two stable buckled states: the target's (q = 1.0)
        # and, released from q0 = -0.3, the other one near q = -0.79
        (
            "simulation_mismatch",
            ONE,
            (1 + math.cos(1.0), math.sin(1.0)),
            (-1.2, 0.0),
            (-0.3,),
            "min-norm",
        ),
        ("ok", ONE, (1 + math.cos(1.0), math.sin(1.0)), (-1.2, 0.0), (0.3,), "min-norm"),
    ],
)
def test_every_error_code_on_an_input_made_for_it(code, arm, target, force, q0, objective):
    sol = solve(arm, target, force, q0=q0, objective=objective)
    assert sol.status == code, sol.message
    assert sol.success == (code == "ok")
    assert (sol.message == "") == (code == "ok")
    if code == "simulation_mismatch":
        assert sol.stable and sol.simulated.endpoint_error > 1e-3
        assert sol.simulated.q[0] == pytest.approx(-0.787, abs=1e-3)
    if code == "unstable_configuration":
        assert sol.hessian_eigenvalues[0] < 0 and not sol.stable and sol.simulated is None
    if code == "nonpositive_rest_length":
        assert np.any(sol.rest_lengths <= 0)
    if code == "singular_control":
        assert np.isnan(sol.delta[0])


@pytest.mark.parametrize(
    "kwargs",
    [
        {"target": (np.nan, 1.0)},
        {"target": (1.0, 2.0, 3.0)},
        {"target": np.zeros((2, 2, 2))},
        {"force": (np.inf, 0.0)},
        {"force": np.zeros((3, 2))},  # 3 forces for 2 targets
        {"q0": (0.0, 0.0)},
        {"q0": (0.0, np.nan, 0.0)},
        {"objective": "fastest"},
        {"simulate": "yes"},
    ],
)
def test_invalid_input_raises(kwargs):
    args = {
        "target": [(5.0, 1.0), (4.0, 2.0)],
        "force": (0.0, 0.0),
        "q0": Q0,
        "objective": "min-norm",
    }
    args.update(kwargs)
    with pytest.raises(DualTriangleError) as e:
        solve(PAPER, **args)
    assert e.value.code == "invalid_parameters"


def _same(a, b):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and np.allclose(a, b, rtol=0, atol=1e-13, equal_nan=True)


def test_batch_equals_one_by_one():
    rng = np.random.default_rng(7)
    targets = np.concatenate(
        [
            fk_by_hand(rng.uniform(-0.6, 0.6, (12, 3))),
            [(9.0, 0.0), (1.5, 0.0), (5.0, 1.0), (6.0, 0.0)],
        ]
    )
    F = rng.normal(scale=0.15, size=(len(targets), 2))
    F[14] = (0.0, -3.0)  # nonpositive rest lengths
    F[15] = (-0.5, 0.0)
    batch = solve(PAPER, targets, F, q0=Q0)
    assert batch.status.dtype == object and batch.success.dtype == bool
    assert len(set(batch.status)) >= 3
    for i, t in enumerate(targets):
        one = solve(PAPER, t, F[i], q0=Q0)
        assert one.status == batch.status[i] and one.success == batch.success[i]
        for name in ("q", "tau", "delta", "rest_lengths", "endpoint", "hessian_eigenvalues"):
            assert _same(getattr(one, name), getattr(batch, name)[i]), name
        assert one.stable == batch.stable[i]
        assert _same(one.load_margin, batch.load_margin[i])
        assert one.message == batch.message[i]
        if one.simulated is None:
            assert np.isnan(batch.simulated.endpoint_error[i])
        else:
            assert _same(one.simulated.q, batch.simulated.q[i])
            assert _same(one.simulated.endpoint_error, batch.simulated.endpoint_error[i])


def test_line_and_circle_paths():
    line = line_path((0.0, 1.0), (2.0, 5.0), 5)
    assert np.allclose(line, [(0, 1), (0.5, 2), (1, 3), (1.5, 4), (2, 5)])
    circ = circle_path((4.0, 1.0), 0.5, 9)
    assert circ.shape == (9, 2)
    assert np.allclose(np.hypot(circ[:, 0] - 4.0, circ[:, 1] - 1.0), 0.5)
    assert np.array_equal(circ[0], circ[-1]) and np.allclose(circ[2], (4.0, 1.5))
    for bad in (
        lambda: line_path((0, 0), (1, 1), 1),
        lambda: line_path((0, 0), (1, np.nan), 3),
        lambda: circle_path((0, 0), -1.0, 5),
        lambda: circle_path((0, 0), 1.0, 2.5),
    ):
        with pytest.raises(DualTriangleError):
            bad()


def test_solve_path_moves_from_waypoint_to_waypoint():
    targets = line_path((5.5, 0.5), (4.5, 2.0), 8)
    calls = []
    res = solve_path(
        PAPER, targets, (0.02, -0.05), q0=Q0, progress=lambda i, n: calls.append((i, n))
    )
    assert calls == [(i, 8) for i in range(8)]
    assert res.n_solved == 8 and res.n_failed == 0 and res.failures == {} and res.all_success
    assert np.allclose(res.q0[0], Q0)
    assert np.array_equal(res.q0[1:], res.q[:-1])  # each from the previous configuration
    assert res.max_endpoint_error < 1e-9
    assert np.allclose(fk_by_hand(res.simulated_q), targets, atol=1e-9)
    # each waypoint is what solve gives from that waypoint's q0
    k = 5
    one = solve(PAPER, targets[k], (0.02, -0.05), q0=res.q0[k])
    assert _same(one.q, res.q[k]) and _same(one.rest_lengths, res.rest_lengths[k])
    assert res.delta.shape == (8, 3) and res.rest_lengths.shape == (8, 3, 2)


def test_solve_path_skips_failed_waypoints_as_starting_points():
    targets = np.array([(5.5, 0.5), (9.0, 0.0), (5.0, 1.0)])
    res = solve_path(PAPER, targets, (0.0, 0.0), q0=Q0, progress=True)
    assert list(res.status) == ["ok", "unreachable", "ok"]
    assert res.failures == {"unreachable": 1} and res.n_solved == 2
    assert np.array_equal(res.q0[2], res.q[0])  # not from the failed waypoint
    assert np.isnan(res.endpoint_error[1]) and "unreachable" in res.summary
    assert "unreachable" in res.message[1] and res.message[0] == res.message[2] == ""
