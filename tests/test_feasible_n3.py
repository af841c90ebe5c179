"""_feasible_n3: the n = 3 feasible global optimum against an independent brute force.

The brute force samples q1 densely over its whole limit range on both branches, gets (q2, q3)
from the closed-form ``kinematics.ik_given_q1`` (not the solver's curve pieces) and evaluates
every constraint with ``constraints.constraint_values``; its best feasible sample bounds the
solver's optimum from above (the solver must never be worse), and its feasible sets per
constraint name decide what an infeasible case must blame.
"""

import math
import re

import numpy as np
import pytest

from dualtriangle import constraints as C
from dualtriangle import kinematics, presets, redundancy
from dualtriangle._feasible_n3 import solve
from dualtriangle.manipulator import Manipulator
from dualtriangle.segment import Segment, torque_delta_derivative

F14 = np.array([0.0, -0.14])  # a load of size 0.14 k b
Q0 = np.array(presets.Q0)
N_BRUTE = 40001


@pytest.fixture(scope="module")
def arm():
    return presets.paper_arm()


def brute(arm, T, F, c, n=N_BRUTE):
    """Samples of the solution set: q (M, 3) on both branches, their g (M, m), feasibility."""
    lim = arm.joint_limits
    q1 = np.linspace(-lim[0], lim[0], n)[1:-1]
    Qs = []
    for br in (1, -1):
        q, res = kinematics.ik_given_q1(
            arm, np.broadcast_to(T, (q1.size, 2)), q1, np.full(q1.size, br)
        )
        Qs.append(q[res == 0.0])
    Q = np.concatenate(Qs)
    g, dm = C.constraint_values(arm, Q, F, c)
    return Q, g, dm, C.feasible_mask(g, C.layout(arm, c))


def check(arm, T, F, c, objective="sum-abs", q0=Q0, q_free=None):
    """Solve; assert feasibility, the end-point and never worse than the brute force."""
    lay = C.layout(arm, c)
    o = solve(arm, T, F, q0, objective, c, q_free=q_free)
    Q, g, _, ok = brute(arm, T, F, c)
    assert ok.any(), "the case must be feasible"
    assert o.found and o.blocking == () and o.message == ""
    g_o, _ = C.constraint_values(arm, o.q, F, c)
    np.testing.assert_array_equal(g_o, o.g)
    assert C.feasible_mask(o.g, lay)
    fin = np.isfinite(o.g)
    assert np.min(o.g[fin] / lay.scale[fin]) >= -1e-12
    assert np.hypot(*(kinematics.endpoint(arm, o.q) - T)) <= 1e-12 * arm.length_scale
    assert o.value == redundancy.objective_value(objective, o.q, q0)
    vb = float(redundancy.objective_value(objective, Q[ok], q0).min())
    assert o.value <= vb + 1e-12 * (1.0 + abs(vb))
    return o, Q, g, ok


def names_ok(g, lay, name):
    cols = np.array([nm == name for nm in lay.names])
    return np.all(np.where(lay.strict[cols], g[:, cols] > 0, g[:, cols] >= 0), axis=1)


# targets of the paper's arm with loads of size ~0.14 k b: the first three with a free
# optimum that fails the default constraints (the solver must move away from it), the last
# with a feasible one (found by a random survey of the workspace)
CASES = [
    (np.array([4.573, -1.102]), np.array([0.014, 0.139])),
    (np.array([4.982, 1.356]), np.array([0.14, 0.001])),
    (np.array([1.569, -3.763]), np.array([0.029, 0.137])),
    (np.array([5.813, -0.999]), np.array([0.13, 0.052])),
]


@pytest.mark.parametrize("objective", ["sum-abs", "max-abs", "min-norm"])
@pytest.mark.parametrize("case", range(len(CASES)))
def test_default_constraints_against_brute_force(arm, objective, case):
    T, F = CASES[case]
    o, *_ = check(arm, T, F, C.Constraints.make(arm), objective)
    free = redundancy.ik(arm, T, q0=Q0, objective=objective)
    c = C.Constraints.make(arm)
    g_f, _ = C.constraint_values(arm, free.q, F, c)
    if C.feasible_mask(g_f, C.layout(arm, c)):
        assert o.value == pytest.approx(free.objective_value, rel=1e-12)
    else:
        assert o.value > free.objective_value


def test_rest_length_min_active(arm):
    T, F = CASES[3]
    free = redundancy.ik(arm, T, q0=Q0, objective="sum-abs")
    c0 = C.Constraints.make(arm)
    lay0 = C.layout(arm, c0)
    g_f, _ = C.constraint_values(arm, free.q, F, c0)
    rest = slice(3 * arm.n, 5 * arm.n)
    _, g, _, ok = brute(arm, T, F, c0)
    h_free = g_f[rest].min()
    h_max = np.nanmax(np.where(ok, g[:, rest].min(axis=1), np.nan))
    assert h_max > h_free + 1e-3
    lmin = h_free + 0.02 * (h_max - h_free)
    c = C.Constraints.make(arm, rest_length_bounds=(lmin, math.inf))
    o, *_ = check(arm, T, F, c, q_free=free.q)
    lay = C.layout(arm, c)
    assert any(nm.startswith("rest_length_min") for nm in C.active(o.g, lay))
    assert o.value > free.objective_value + 1e-6  # cut off: the free optimum is not it
    del lay0


def test_rest_length_max_active(arm):
    T, F = CASES[3]
    free = redundancy.ik(arm, T, q0=Q0, objective="max-abs")
    c0 = C.Constraints.make(arm)
    g_f, _ = C.constraint_values(arm, free.q, F, c0)
    rest = slice(3 * arm.n, 5 * arm.n)  # the rest lengths minus 0 (L_min = 0)
    _, g, _, ok = brute(arm, T, F, c0)
    h_free = g_f[rest].max()
    h_min = np.nanmin(np.where(ok, g[:, rest].max(axis=1), np.nan))
    assert h_min < h_free - 1e-3
    lmax = h_free - 0.02 * (h_free - h_min)
    c = C.Constraints.make(arm, rest_length_bounds=(0.0, lmax))
    o, *_ = check(arm, T, F, c, objective="max-abs", q_free=free.q)
    assert any(nm.startswith("rest_length_max") for nm in C.active(o.g, C.layout(arm, c)))
    assert o.value > free.objective_value + 1e-6


def test_min_stiffness_active(arm):
    T, F = CASES[3]
    free = redundancy.ik(arm, T, q0=Q0, objective="min-norm")
    c0 = C.Constraints.make(arm)
    k = 7 * arm.n
    g_f, _ = C.constraint_values(arm, free.q, F, c0)
    _, g, _, ok = brute(arm, T, F, c0)
    h_max = np.nanmax(np.where(ok, g[:, k], np.nan))
    assert h_max > g_f[k] + 1e-3
    h = g_f[k] + 0.02 * (h_max - g_f[k])
    c = C.Constraints.make(arm, min_stiffness=h)
    o, *_ = check(arm, T, F, c, objective="min-norm", q_free=free.q)
    assert "min_stiffness" in C.active(o.g, C.layout(arm, c))
    assert o.value > free.objective_value + 1e-9


def test_load_margin_active(arm):
    T, F = CASES[3]
    free = redundancy.ik(arm, T, q0=Q0, objective="sum-abs")
    chosen = None
    for m in (1.5, 2.0, 3.0, 5.0, 8.0, 12.0, 20.0, 40.0):
        c = C.Constraints.make(arm, min_load_margin=m)
        lay = C.layout(arm, c)
        g_f, _ = C.constraint_values(arm, free.q, F, c)
        if not C.feasible_mask(g_f, lay) and brute(arm, T, F, c, n=4001)[3].any():
            chosen = c
            break
    assert chosen is not None
    o, *_ = check(arm, T, F, chosen, q_free=free.q)
    assert "load_margin" in C.active(o.g, C.layout(arm, chosen))
    assert o.value > free.objective_value + 1e-9


def test_joint_range_active_and_physical_false(arm):
    T, F = CASES[3]
    free = redundancy.ik(arm, T, q0=Q0, objective="sum-abs")
    lim = arm.joint_limits
    ranges = np.array([[-lim[0], lim[0]], [-lim[1], free.q[1] - 0.02], [-lim[2], lim[2]]])
    for physical in (False, True):
        c = C.Constraints.make(arm, joint_ranges=ranges, physical=physical)
        o, *_ = check(arm, T, F, c, q_free=free.q)
        assert "joint_range:2" in C.active(o.g, C.layout(arm, c))
        if not physical:
            assert np.all(np.isinf(o.g[3 * arm.n :]))


def test_joint_limit_2_active(arm):
    # a target whose least sum-abs motion from Q0 puts q2 on its limit (found by search)
    T = np.array([4.21387556290398, 0.48598353801723315])
    c = C.Constraints.make(arm, physical=False)
    o, *_ = check(arm, T, F14, c)
    assert "joint_limit:2" in C.active(o.g, C.layout(arm, c))
    free = redundancy.ik(arm, T, q0=Q0, objective="sum-abs")
    assert o.value == pytest.approx(free.objective_value, rel=1e-12)


def test_q_free_feasible_returned_unchanged(arm):
    T, F = CASES[3]
    free = redundancy.ik(arm, T, q0=Q0, objective="min-norm")
    c = C.Constraints.make(arm)
    qf = free.q.copy()
    o = solve(arm, T, F, Q0, "min-norm", c, q_free=qf)
    assert o.found
    assert o.q.tobytes() == free.q.tobytes()
    assert o.value == redundancy.objective_value("min-norm", free.q, Q0)
    # and the solver on its own finds the same optimum (the free one is feasible)
    o2 = solve(arm, T, F, Q0, "min-norm", c)
    assert o2.value == pytest.approx(o.value, rel=1e-10, abs=1e-14)


def test_infeasible_single_constraint(arm):
    T, F = CASES[3]
    c = C.Constraints.make(arm, min_stiffness=50.0)
    o = solve(arm, T, F, Q0, "sum-abs", c)
    _, g, _, ok = brute(arm, T, F, c)
    assert not ok.any()
    lay = C.layout(arm, c)
    assert not names_ok(g, lay, "min_stiffness").any()
    assert not o.found and np.all(np.isnan(o.q)) and math.isnan(o.value)
    assert o.blocking == ("min_stiffness",)
    assert "min_stiffness" in o.message
    # the message quotes the largest smallest eigenvalue on the solution set
    best = float(np.nanmax(g[:, 7 * arm.n])) + 50.0
    quoted = float(re.search(r"solution set is (-?[0-9.e+-]+)", o.message).group(1))
    assert quoted == pytest.approx(best, rel=1e-3)


def test_infeasible_pair(arm):
    # L1 + L2 = 2 L0 = 1.4 in every segment: with L_max = 0.69 the two springs of one segment
    # cannot both be short; each alone can be
    T, F = CASES[0]
    c = C.Constraints.make(arm, rest_length_bounds=(0.0, 0.69))
    o = solve(arm, T, F, Q0, "sum-abs", c)
    _, g, _, ok = brute(arm, T, F, c)
    assert not ok.any()
    lay = C.layout(arm, c)
    # the solution set: the configurations reaching T inside the limits of joints 1 and 3
    # (joint 2's limit is a constraint among the others)
    g = g[names_ok(g, lay, "joint_limit:1") & names_ok(g, lay, "joint_limit:3")]
    assert not o.found
    assert len(o.blocking) == 2
    a, b = o.blocking
    ok_a, ok_b = names_ok(g, lay, a), names_ok(g, lay, b)
    assert ok_a.any() and ok_b.any() and not (ok_a & ok_b).any()
    # no single name fails everywhere in the brute force (so a pair is the smallest set)
    assert all(names_ok(g, lay, nm).any() for nm in set(lay.names))
    assert a in o.message and b in o.message and "each alone" in o.message


def pole_arm():
    """Segment 2 has dM/dDelta = 0 at q2 ~ -1.667 inside its limits (found by search)."""
    paper = Segment.symmetric()
    odd = Segment(a1=0.5, b1=1.0, a2=0.5, b2=1.5, k1=1.0, k2=0.5, L0=0.7)
    return Manipulator(segments=(paper, odd, paper))


def test_pole_arm_has_a_pole_inside_the_limits():
    arm = pole_arm()
    s = arm.segments[1]
    q = np.linspace(-s.joint_limit, s.joint_limit, 20001)[1:-1]
    d = torque_delta_derivative(s, q)
    assert np.any(np.diff(np.sign(d)) != 0)


# targets of the pole arm whose solution set crosses the pole of segment 2 and has a
# feasible part (found by a random survey; most of this arm's workspace is infeasible)
POLE_TARGETS = [np.array([4.674, -1.071]), np.array([4.313, -1.85]), np.array([4.966, -0.703])]


@pytest.mark.parametrize("objective", ["sum-abs", "max-abs", "min-norm"])
@pytest.mark.parametrize("t", range(len(POLE_TARGETS)))
def test_pole_handled(objective, t):
    arm = pole_arm()
    T = POLE_TARGETS[t]
    c = C.Constraints.make(arm)
    Q, _, dm, _ = brute(arm, T, F14, c)
    # the brute force's solution set crosses the pole of segment 2 on a branch
    half = Q.shape[0] // 2
    assert np.any(np.diff(np.sign(dm[:half, 1])) != 0) or np.any(
        np.diff(np.sign(dm[half:, 1])) != 0
    )
    o, *_ = check(arm, T, F14, c, objective=objective)
    rest = o.g[3 * arm.n : 5 * arm.n]
    # no point beside the pole with huge rest lengths (L1 + L2 = 2 L0 with both > 0)
    assert np.all(rest <= 2.0 * 0.7 + 1e-12)
    _, dm_o = C.constraint_values(arm, o.q, F14, c)
    assert abs(dm_o[1]) > 1e-3
    # with an upper bound on the rest lengths the optimum is never better
    c2 = C.Constraints.make(arm, rest_length_bounds=(0.0, 1.3))
    o2 = solve(arm, T, F14, Q0, objective, c2)
    if o2.found:
        o2, *_ = check(arm, T, F14, c2, objective=objective)
        assert o2.value >= o.value - 1e-12 * (1.0 + o.value)


def test_kinks_found(arm):
    # CASES[3]: the free sum-abs optimum has dq2 = 0 and the max-abs one |dq1| = |dq3| (kinks
    # of the objective, where it has no derivative): the solver's own refinement finds them
    T, F = CASES[3]
    c = C.Constraints.make(arm)
    o = solve(arm, T, F, Q0, "sum-abs", c)
    assert abs(o.q[1] - Q0[1]) <= 1e-12
    assert o.value == pytest.approx(
        redundancy.ik(arm, T, q0=Q0, objective="sum-abs").objective_value, rel=1e-12
    )
    o = solve(arm, T, F, Q0, "max-abs", c)
    assert abs(abs(o.q[0] - Q0[0]) - abs(o.q[2] - Q0[2])) <= 1e-12
    assert o.value == pytest.approx(
        redundancy.ik(arm, T, q0=Q0, objective="max-abs").objective_value, rel=1e-12
    )


def _pole_of_segment_2(arm):
    """q2 where dM/dDelta of segment 2 vanishes (bisection on its sign in [-1.9, -1.4])."""
    s = arm.segments[1]
    lo, hi = -1.9, -1.4
    f_lo = float(torque_delta_derivative(s, lo))
    assert f_lo * float(torque_delta_derivative(s, hi)) < 0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if float(torque_delta_derivative(s, mid)) * f_lo > 0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


# q0 on the solution set exactly at the pole of segment 2, under a load that nearly cancels
# the numerator of Delta_2 there (tau_2 + M_2(q; 0) = 0 for F / 1.001): the infeasible band
# around the pole (|Delta_2| > L0) is then much narrower than a cell, both its edges lie
# between the same two samples, and the rest lengths of segment 2 have the same sign at both
# samples; only the values beside the pole show the band's edges, where the optimum is
POLE_BAND_CASES = [
    (-0.3, 0.8, [0.3026178375182016, -0.30261783751820176]),
    (0.6, -0.3, [0.3625703975573114, 0.0]),
    (1.0, 1.0, [0.27823383742171587, 0.2782338374217158]),
]


@pytest.mark.parametrize("case", range(len(POLE_BAND_CASES)))
def test_pole_band_edges_at_any_sampling(case):
    arm = pole_arm()
    qa, qc, F = POLE_BAND_CASES[case]
    q0 = np.array([qa, _pole_of_segment_2(arm), qc])
    T = kinematics.endpoint(arm, q0)
    F = np.array(F)
    c = C.Constraints.make(arm)
    _, dm0 = C.constraint_values(arm, q0, F, c)
    assert abs(dm0[1]) < 1e-9  # q0 sits on the pole
    for objective in ("sum-abs", "min-norm"):
        o, *_ = check(arm, T, F, c, objective=objective, q0=q0)
        for samples in (64, 16):
            o2 = solve(arm, T, F, q0, objective, c, samples=samples)
            assert o2.found and C.feasible_mask(o2.g, C.layout(arm, c))
            assert o2.value == pytest.approx(o.value, rel=1e-12)


def test_double_root_inside_a_cell(arm):
    # q2 has a local maximum along the solution set (branch -1); with hi_2 just below it the
    # infeasible part is a tiny interval (two roots of hi_2 - q2 closer than a cell, the same
    # sign at every sample), and q0 sits in it: the optimum is one of its edges, which only the
    # double-root rule (the extremum of |g| located, then both sides bisected) finds
    T = CASES[3][0]
    lim = arm.joint_limits
    q1 = np.linspace(-lim[0], lim[0], 200001)[1:-1]
    q, res = kinematics.ik_given_q1(arm, np.broadcast_to(T, (q1.size, 2)), q1, -np.ones(q1.size))
    ok = (res == 0) & np.all(np.abs(q) < lim, axis=1)
    interior = ok & np.roll(ok, 1) & np.roll(ok, -1)
    peak = (q[:, 1] > np.roll(q[:, 1], 1)) & (q[:, 1] > np.roll(q[:, 1], -1)) & interior
    assert peak.any()
    j = int(np.nonzero(peak)[0][0])
    q0 = q[j]
    ranges = np.array([[-lim[0], lim[0]], [-lim[1], q0[1] - 1e-7], [-lim[2], lim[2]]])
    c = C.Constraints.make(arm, joint_ranges=ranges, physical=False)
    for objective in ("sum-abs", "min-norm"):
        o, *_ = check(arm, T, F14, c, objective=objective, q0=q0)
        assert "joint_range:2" in C.active(o.g, C.layout(arm, c))
        for samples in (64, 16):
            o2 = solve(arm, T, F14, q0, objective, c, samples=samples)
            assert o2.value == pytest.approx(o.value, rel=1e-9)


def test_resolve_dispatches_here(arm):
    from dualtriangle import feasible

    T, F = CASES[0]
    c = C.Constraints.make(arm)
    o = feasible.resolve(arm, T, F, Q0, "min-norm", c)
    o2 = solve(arm, T, F, Q0, "min-norm", c)
    assert o.found and o.q.tobytes() == o2.q.tobytes() and o.value == o2.value


@pytest.mark.parametrize("objective", ["sum-abs", "max-abs", "min-norm"])
def test_collision_free_optimum_against_brute_force(arm, objective):
    """A circle on the free optimum's joint 3: the optimum moves off it, to the best point of
    the free part of the solution set, no worse than the dense brute force over it and within
    its sampling of it."""
    from dualtriangle.obstacles import Circle, obstacle_distances

    T, F = CASES[3]
    free = redundancy.ik(arm, T, q0=Q0, objective=objective)
    joint3 = kinematics.joint_positions(arm, free.q)[2]
    circle = Circle(joint3, 0.2)
    assert obstacle_distances(arm, free.q, [circle])[0] < 0.0  # the free optimum collides
    c = C.Constraints.make(arm, obstacles=[circle], clearance=0.02)
    o, Q, _, ok = check(arm, T, F, c, objective)
    assert o.value > free.objective_value + 1e-6
    assert obstacle_distances(arm, o.q, [circle])[0] > 0.02 - 1e-12
    # the brute force's best free sample is close: the solver found the same free interval
    vb = float(redundancy.objective_value(objective, Q[ok], Q0).min())
    assert vb - o.value < 1e-3 * (1.0 + abs(vb))
