"""Quasi-static transitions (issue 10): transition.quasistatic and solve(transition=...)."""

from __future__ import annotations

import numpy as np
import pytest

import dualtriangle as dt
from dualtriangle import constraints, kinematics, loads, statics
from dualtriangle import transition as tr
from dualtriangle.errors import STATUS_CODES, DualTriangleError
from dualtriangle.pipeline import SIMULATION_TOLERANCE

ARM = dt.Manipulator.symmetric(n_segments=3, a=1.1, b=1.0, k=1.0, L0=0.7)  # the paper's arm
Q0 = np.array([-0.1, 0.1, 0.1])


def _sample(n, seed):
    """n random targets uniform in the reachable annulus and loads of size 0.14 k b."""
    rng = np.random.default_rng(seed)
    r_out = float(np.sum(ARM.link_lengths))  # about joint 1 at (b, 0); inner reach ~2.5 b
    r = np.sqrt(rng.uniform(2.5**2, r_out**2, n))
    phi = rng.uniform(-np.pi / 2, np.pi / 2, n)
    ang = rng.uniform(-np.pi, np.pi, n)
    T = np.stack([ARM.base_offset + r * np.cos(phi), r * np.sin(phi)], axis=1)
    F = 0.14 * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    return T, F


def test_status_order():
    i = STATUS_CODES.index
    assert i("transition_infeasible") == i("simulation_mismatch") + 1
    assert i("transition_infeasible") < i("unstable_equilibrium") < i("interrupted")


def test_ok_transition_fields():
    sol = dt.solve(ARM, (5.0, 1.0), (0.0, -0.05), Q0, transition="quasistatic")
    assert sol.success and sol.transition == "quasistatic"
    assert isinstance(sol.transition_steps, int) and 1 <= sol.transition_steps <= tr.MAX_STEPS
    assert sol.transition_fraction == 1.0
    assert 0.0 <= sol.transition_max_deviation < 1e-6
    assert sol.transition_min_rest_length > 0 and sol.transition_min_eigenvalue > 0
    assert sol.simulated is not None and sol.simulated.endpoint_error <= SIMULATION_TOLERANCE
    # at most MAX_JOINT_STEP in any joint per step
    t = tr.quasistatic(ARM, Q0, sol.q, (0.0, -0.05))
    ds = np.diff(np.concatenate([[0.0], t.fractions]))
    assert np.max(ds) * np.max(np.abs(sol.q - Q0)) <= tr.MAX_JOINT_STEP * (1 + 1e-12)
    assert t.fractions[-1] == 1.0 and np.array_equal(t.q, sol.simulated.q)


def test_q0_that_cannot_be_held():
    # the straight chain under a compression above its critical load (0.150 k b) is unstable:
    # the direct release falls off q0 and happens to land on the target; the arm cannot start
    F = (-0.2, 0.0)
    direct = dt.solve(ARM, (4.0, 0.5), F, (0.0, 0.0, 0.0))
    quasi = dt.solve(ARM, (4.0, 0.5), F, (0.0, 0.0, 0.0), transition="quasistatic")
    assert direct.success
    assert quasi.status == "transition_infeasible" and not quasi.success
    assert quasi.transition_fraction == 0.0 and quasi.transition_steps == 0
    assert "q0 cannot be held" in quasi.message and "unstable_configuration" in quasi.message
    np.testing.assert_array_equal(quasi.q, direct.q)  # the same solution, not reached


def test_segment_crossing_an_unstable_region():
    # both ends stable under (-0.16, 0) k b; the straight chain halfway is not
    q0 = np.array([0.6, 0.42, 0.24])
    F = (-0.16, 0.0)
    for q in (q0, -q0):
        assert (
            loads.hessian_eigenvalues(
                loads.potential_hessian(
                    ARM,
                    q,
                    loads.control_inputs(ARM, q, loads.joint_torques(ARM, q, F)).rest_lengths,
                    F,
                )
            )[0]
            > 0
        )
    t = tr.quasistatic(ARM, q0, -q0, F)
    assert t.status == "transition_infeasible" and 0.0 < t.fraction < 0.5
    assert "cannot be held" in t.message and "unstable_configuration" in t.message
    # the first configuration that cannot be held: unstable there, stable just before
    for s, sign in ((t.fraction, -1), (t.fraction - 1e-8, 1)):
        q = q0 - 2 * s * q0
        rest = loads.control_inputs(ARM, q, loads.joint_torques(ARM, q, F)).rest_lengths
        eig = loads.hessian_eigenvalues(loads.potential_hessian(ARM, q, rest, F))
        assert np.sign(eig[0]) == sign
    assert t.min_eigenvalue > 0  # the configurations passed were all stable


def test_step_cap():
    t = tr.quasistatic(ARM, Q0, (-0.4, 0.9, 0.7), (0.0, -0.05), max_steps=3)
    assert t.status == "transition_infeasible" and t.steps == 3
    assert "step cap (3 steps)" in t.message and 0 < t.fraction < 1


def test_ok_transitions_confirmed_step_by_step_by_the_simulator():
    # independent replay with the public API: every accepted step's inputs from
    # control_inputs, released with statics.simulate from the previous settled configuration
    T, F = _sample(40, seed=10)
    sol = dt.solve(ARM, T, F, Q0, transition="quasistatic")
    ok = np.flatnonzero(sol.success)
    assert ok.size >= 10
    for i in ok[:6]:
        t = tr.quasistatic(ARM, Q0, sol.q[i], F[i])
        assert t.success and t.steps == sol.transition_steps[i]
        q_now = Q0
        for s in t.fractions:
            q_cmd = sol.q[i] if s == 1.0 else Q0 + s * (sol.q[i] - Q0)
            rest = loads.control_inputs(
                ARM, q_cmd, loads.joint_torques(ARM, q_cmd, F[i])
            ).rest_lengths
            res = statics.simulate(ARM, rest, F[i], q_now)
            assert res.success
            err = np.hypot(*(res.endpoint - kinematics.endpoint(ARM, q_cmd)))
            assert err <= SIMULATION_TOLERANCE
            q_now = res.q
        assert np.hypot(*(res.endpoint - T[i])) <= SIMULATION_TOLERANCE
    # and every ok one ends on its target
    assert np.all(sol.simulated.endpoint_error[ok] <= SIMULATION_TOLERANCE)


def test_issue_sample_every_ok_transition_confirmed():
    # issue 10's sample (benchmarks/bench_transition.py, 300 targets, seed 10): every transition
    # reported ok ends on its target within the acceptance; a sample replayed independently
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    try:
        from bench_transition import sample
    finally:
        sys.path.pop(0)
    T, F = sample(300, 10)
    sol = dt.solve(ARM, T, F, Q0, transition="quasistatic")
    ok = np.flatnonzero(sol.success)
    assert ok.size >= 150
    assert np.all(sol.simulated.endpoint_error[ok] <= SIMULATION_TOLERANCE)
    assert np.all(sol.transition_fraction[ok] == 1.0)
    assert np.all(sol.transition_min_eigenvalue[ok] > 0)
    assert np.all(sol.transition_min_rest_length[ok] > 0)
    for i in ok[:: max(ok.size // 8, 1)]:
        q_now = Q0
        for s in tr.quasistatic(ARM, Q0, sol.q[i], F[i]).fractions:
            q_cmd = sol.q[i] if s == 1.0 else Q0 + s * (sol.q[i] - Q0)
            rest = loads.control_inputs(
                ARM, q_cmd, loads.joint_torques(ARM, q_cmd, F[i])
            ).rest_lengths
            res = statics.simulate(ARM, rest, F[i], q_now)
            assert res.success
            assert np.hypot(*(res.endpoint - kinematics.endpoint(ARM, q_cmd))) <= 1e-8
            q_now = res.q


def test_default_unchanged_bit_for_bit():
    T, F = _sample(30, seed=3)
    a = dt.solve(ARM, T, F, Q0)
    b = dt.solve(ARM, T, F, Q0, transition="direct")
    for name in ("q", "rest_lengths", "hessian_eigenvalues", "load_margin"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    np.testing.assert_array_equal(a.simulated.q, b.simulated.q)
    assert list(a.status) == list(b.status) and a.transition == "direct"
    assert a.transition_steps == 0 and np.isnan(a.transition_fraction)
    # quasistatic changes only the simulation stage: same q and inputs
    c = dt.solve(ARM, T, F, Q0, transition="quasistatic")
    np.testing.assert_array_equal(a.q, c.q)
    np.testing.assert_array_equal(a.rest_lengths, c.rest_lengths)
    before = ~np.isin(a.status.astype(str), ["ok", "simulation_mismatch"])
    assert list(a.status[before]) == list(c.status[before])


def test_invalid_transition():
    with pytest.raises(DualTriangleError, match="transition must be one of"):
        dt.solve(ARM, (5.0, 1.0), transition="slow")
    with pytest.raises(DualTriangleError, match="transition_threshold"):
        dt.solve_path(ARM, [(5.0, 1.0)], transition="quasistatic", transition_threshold=-1)


def test_path_inserts_transitions_above_the_threshold():
    targets = dt.line_path((5.0, 1.0), (4.5, -1.5), 6)
    p = dt.solve_path(ARM, targets, (0.0, -0.05), Q0, transition="quasistatic")
    d = dt.solve_path(ARM, targets, (0.0, -0.05), Q0)
    assert p.transition == "quasistatic" and d.transition_steps is None
    jump = np.max(np.abs(d.q - d.q0), axis=1)
    np.testing.assert_array_equal(p.transition_steps > 0, (jump > tr.PATH_THRESHOLD) & p.success)
    assert p.n_transitions == int(np.sum(jump > tr.PATH_THRESHOLD))
    np.testing.assert_array_equal(p.q, d.q)
    assert p.all_success


def test_cli_transition_flag_and_config(capsys, tmp_path):
    from helpers import run

    base = ("solve", 5, 1, "--force", 0, -0.05, "--q0", -0.1, 0.1, 0.1)
    code, obj, _ = run(capsys, *base, "--transition", "quasistatic")
    assert code == 0 and obj["transition"]["mode"] == "quasistatic"
    assert obj["transition"]["steps"] >= 1 and obj["transition"]["fraction"] == 1.0
    code, direct, _ = run(capsys, *base)
    assert code == 0 and "transition" not in direct and direct["q"] == obj["q"]
    code, bad, _ = run(capsys, "solve", 4, 0.5, "--force", -0.2, 0, "--transition", "quasistatic")
    assert code == 1 and bad["error"]["code"] == "transition_infeasible"
    assert bad["transition"]["fraction"] == 0.0 and len(bad["q"]) == 3
    toml = tmp_path / "arm.toml"
    toml.write_text('transition = "quasistatic"\nq0 = [-0.1, 0.1, 0.1]\n', encoding="utf-8")
    code, obj2, _ = run(capsys, "solve", 5, 1, "--force", 0, -0.05, "--config", toml)
    assert code == 0 and obj2["transition"] == obj["transition"]
    toml.write_text('transition = "fast"\n', encoding="utf-8")
    code, err, _ = run(capsys, "solve", 5, 1, "--config", toml)
    assert code == 2 and "transition" in err["error"]["message"]
    out = tmp_path / "p.csv"
    code, p, _ = run(
        capsys,
        "path",
        "--line",
        5,
        1,
        4.5,
        -1.5,
        "--points",
        6,
        "--force",
        0,
        -0.05,
        "--q0",
        -0.1,
        0.1,
        0.1,
        "--transition",
        "quasistatic",
        "--out",
        out,
        "--no-progress",
    )
    assert code == 0 and p["transition"] == "quasistatic" and p["transitions"] >= 1


# --------------------------------------------------------------------------------------
# transitions under constraints (issue 10)

# a segment whose largest rest length peaks inside (0.44 of the way) above both ends': bounds
# between the two are met at both ends and violated in between
C_Q0 = np.array([0.0, -0.65, -0.62])
C_Q1 = np.array([0.62, 0.49, 0.61])
C_F = np.array([-0.08, -0.11])


def _first_violation(q0, q1, F, c, m=20001):
    """Independent: the first of m equally spaced fractions where the commanded configuration
    violates c (constraints.constraint_values, feasible_mask), with the names failing there."""
    s = np.linspace(0.0, 1.0, m)
    g, _ = constraints.constraint_values(ARM, q0 + s[:, None] * (q1 - q0), F, c)
    lay = constraints.layout(ARM, c)
    ok = constraints.feasible_mask(g, lay)
    j = int(np.argmin(ok))
    assert not ok[j]
    bad = np.where(lay.strict, g[j] > 0, g[j] >= 0)
    return s[j], s[1] - s[0], [lay.names[k] for k in np.flatnonzero(~bad)], ok


def _rest_extremes(q0, q1, F, m=20001):
    s = np.linspace(0.0, 1.0, m)
    Q = q0 + s[:, None] * (q1 - q0)
    rest = loads.control_inputs(ARM, Q, loads.joint_torques(ARM, Q, F)).rest_lengths
    return rest.reshape(m, -1).max(axis=1), rest.reshape(m, -1).min(axis=1)


@pytest.mark.parametrize("bound", ["max", "min"])
def test_rest_length_bound_violated_between_the_ends(bound):
    hi, lo = _rest_extremes(C_Q0, C_Q1, C_F)
    if bound == "max":
        assert hi.max() > max(hi[0], hi[-1]) + 0.05  # the peak is inside
        c = constraints.Constraints.make(
            ARM, rest_length_bounds=(0.0, 0.5 * (max(hi[0], hi[-1]) + hi.max()))
        )
    else:
        assert lo.min() < min(lo[0], lo[-1]) - 0.05
        c = constraints.Constraints.make(
            ARM, rest_length_bounds=(0.5 * (min(lo[0], lo[-1]) + lo.min()), 10.0)
        )
    s_first, ds, names, ok = _first_violation(C_Q0, C_Q1, C_F, c)
    assert ok[0] and ok[-1]  # both ends satisfy the bounds
    t = tr.quasistatic(ARM, C_Q0, C_Q1, C_F, constraints=c)
    assert t.status == "transition_infeasible" and not t.success
    # the bisection's fraction within the sampling's resolution of the first violation
    assert s_first - ds <= t.fraction <= s_first + 1e-9
    assert f"rest_length_{bound}:" in names[0]
    assert f"the commanded configuration there violates {names[0]} (L = " in t.message
    assert f"fraction {t.fraction!r}" in t.message
    bound_value = c.rest_length_max if bound == "max" else c.rest_length_min
    assert f"{'>' if bound == 'max' else '<'} {bound_value!r})" in t.message
    assert np.all(np.array(t.fractions) < t.fraction)  # the steps before it settled
    # without the constraints the same transition goes through
    free = tr.quasistatic(ARM, C_Q0, C_Q1, C_F)
    assert free.success and free.steps >= 2


def test_min_stiffness_violated_on_the_way():
    # the straight chain is softest halfway under a compression (test above: unstable there)
    q0 = np.array([0.6, 0.42, 0.24])
    F = np.array([-0.16, 0.0])
    c = constraints.Constraints.make(ARM, min_stiffness=0.02)
    s_first, ds, names, ok = _first_violation(q0, -q0, F, c)
    assert ok[0] and names == ["min_stiffness"]
    t = tr.quasistatic(ARM, q0, -q0, F, constraints=c)
    free = tr.quasistatic(ARM, q0, -q0, F)
    assert t.status == "transition_infeasible" and t.fraction < free.fraction
    assert s_first - ds <= t.fraction <= s_first + 1e-9
    assert "violates min_stiffness (smallest Hessian eigenvalue " in t.message
    assert "< 0.02)" in t.message


def test_joint_range_crossed_at_the_hand_computed_fraction():
    q1 = np.array([0.5, 0.3, -0.2])
    hi2 = 0.2  # joint 2 moves from 0.1 to 0.3: it leaves the range at s = (0.2 - 0.1) / 0.2
    lim = ARM.joint_limits
    c = constraints.Constraints.make(
        ARM, joint_ranges=[(-lim[0], lim[0]), (-lim[1], hi2), (-lim[2], lim[2])]
    )
    t = tr.quasistatic(ARM, Q0, q1, (0.0, -0.05), constraints=c)
    assert t.status == "transition_infeasible"
    assert t.fraction == pytest.approx(0.5, abs=2e-9)
    assert "violates joint_range:2 (q_2 = " in t.message and "> 0.2 rad)" in t.message


def test_start_that_violates_the_constraints():
    F = np.array([0.0, -0.05])
    rest0 = loads.control_inputs(ARM, Q0, loads.joint_torques(ARM, Q0, F)).rest_lengths
    c = constraints.Constraints.make(ARM, rest_length_bounds=(0.0, float(rest0.max()) - 1e-3))
    t = tr.quasistatic(ARM, Q0, (0.2, 0.1, 0.0), F, constraints=c)
    assert t.status == "transition_infeasible" and t.fraction == 0.0 and t.steps == 0
    assert "q0 held under the load violates rest_length_max:" in t.message
    lim = ARM.joint_limits
    c = constraints.Constraints.make(ARM, joint_ranges=[(0.0, lim[0]), (0, lim[1]), (0, lim[2])])
    t = tr.quasistatic(ARM, Q0, (0.2, 0.1, 0.0), F, constraints=c)
    assert t.fraction == 0.0 and "violates joint_range:1 (q_1 = -0.1 < 0.0 rad)" in t.message
    # a load margin below the one asked for at the start
    m0 = loads.load_margin(ARM, Q0, F)
    c = constraints.Constraints.make(ARM, min_load_margin=1.5 * m0)
    t = tr.quasistatic(ARM, Q0, (0.2, 0.1, 0.0), F, constraints=c)
    assert t.fraction == 0.0 and f"violates load_margin (load margin {m0!r} < " in t.message


def test_constraints_met_everywhere_change_nothing():
    # satisfied on the whole segment (checked by sampling): the transition of None, bit for bit
    F = np.array([0.0, -0.05])
    q1 = np.array([0.4, -0.3, 0.5])
    c = constraints.Constraints.make(
        ARM, rest_length_bounds=(0.05, 2.0), min_stiffness=1e-3, min_load_margin=1.2
    )
    s = np.linspace(0.0, 1.0, 2001)
    g, _ = constraints.constraint_values(ARM, Q0 + s[:, None] * (q1 - Q0), F, c)
    assert constraints.feasible_mask(g, constraints.layout(ARM, c)).all()
    a = tr.quasistatic(ARM, Q0, q1, F)
    b = tr.quasistatic(ARM, Q0, q1, F, constraints=c)
    assert a.success and b.success
    for name in ("steps", "releases", "max_deviation", "min_rest_length", "min_eigenvalue"):
        assert getattr(a, name) == getattr(b, name), name
    assert np.array_equal(a.q, b.q) and np.array_equal(a.fractions, b.fractions)
    # the default constraints (the pipeline's own checks) are the transition of None too
    d = tr.quasistatic(ARM, C_Q0, C_Q1, C_F, constraints=constraints.Constraints.make(ARM))
    e = tr.quasistatic(ARM, C_Q0, C_Q1, C_F)
    assert d.success and np.array_equal(d.q, e.q) and np.array_equal(d.fractions, e.fractions)


def test_constraint_active_at_the_target_is_met():
    # L_max exactly the largest rest length at q1 (reached there, growing at the end): active
    # at the target, met (closed bound), so the transition goes through; a hair lower: it stops
    # just before the end
    F = np.array([0.0, -0.05])
    q1 = np.array([0.6, -0.6, 0.6])
    hi, _ = _rest_extremes(Q0, q1, F)
    assert np.all(hi[:-1] < hi[-1]) and np.all(np.diff(hi[-2000:]) > 0)
    rest1 = loads.control_inputs(ARM, q1, loads.joint_torques(ARM, q1, F)).rest_lengths
    c = constraints.Constraints.make(ARM, rest_length_bounds=(0.0, float(rest1.max())))
    g, _ = constraints.constraint_values(ARM, q1, F, c)
    lay = constraints.layout(ARM, c)
    k = lay.names.index("rest_length_max:1:2")  # segment 1's second spring: the largest
    assert g[k] == 0.0 and constraints.feasible_mask(g, lay)
    t = tr.quasistatic(ARM, Q0, q1, F, constraints=c)
    assert t.success and t.fraction == 1.0 and np.array_equal(t.q, tr.quasistatic(ARM, Q0, q1, F).q)
    c = constraints.Constraints.make(ARM, rest_length_bounds=(0.0, float(rest1.max()) - 1e-6))
    t = tr.quasistatic(ARM, Q0, q1, F, constraints=c)
    assert t.status == "transition_infeasible" and 0.99 < t.fraction < 1.0
    assert "violates rest_length_max:1:2" in t.message


def test_transition_stops_where_the_straight_motion_first_touches_an_obstacle():
    """An obstacle between two free configurations: the transition stops, naming it, where a
    dense independent sweep of the outline's distance first falls to the clearance (this
    raised before: the checker packed the obstacles without the arm)."""
    from dualtriangle import obstacles as ob

    qa, qb = Q0, Q0 + np.array([0.6, 0.0, 0.0])
    mid = kinematics.endpoint(ARM, 0.5 * (qa + qb))
    circle = ob.Circle(mid + np.array([0.0, 0.25]), 0.1)  # swept through by the last link
    cons = constraints.Constraints.make(ARM, obstacles=[circle], clearance=0.01)
    s = np.linspace(0.0, 1.0, 200_001)
    d = ob.obstacle_distances(ARM, qa + s[:, None] * (qb - qa), [circle])[:, 0]
    assert d[0] > 0.01 and d[-1] > 0.01 and d.min() < 0.0
    s_first = s[np.argmax(d <= 0.01)]  # the first dense point that fails
    out = tr.quasistatic(ARM, qa, qb, (0.0, 0.0), constraints=cons)
    assert out.status == "transition_infeasible" and "obstacle:1" in out.message
    # bisection to 1e-9 of the way, dense grid 5e-6: the stop lies within one grid cell
    assert s_first - 5e-6 - 1e-9 <= out.fraction <= s_first + 1e-9
    # the pipeline reports it too (solve with obstacles and a quasi-static transition)
    sol = dt.solve(
        ARM, kinematics.endpoint(ARM, qb), (0.0, 0.0), qa, obstacles=[circle], clearance=0.01,
        transition="quasistatic",
    )  # fmt: skip
    # its own configuration may differ from qb; a stop is the obstacle's, an ok move keeps clear
    assert sol.status in ("ok", "transition_infeasible"), sol.message
    if sol.status == "ok":
        d = ob.obstacle_distances(ARM, qa + s[::100, None] * (sol.q - qa), [circle])
        assert d.min() > 0.005  # clearance minus the check's resolution
    else:
        assert "obstacle:1" in sol.message
