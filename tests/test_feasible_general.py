"""_feasible_general (issue 10, n >= 4): the feasible optimum against an independent reference.

The reference, written here: a dense pseudo-random sampling of the exact solutions of
p(q) = T (the first n - 2 angles uniform inside the joint limits and ranges, the last two by
the two-link closed form of eq. 7, both elbows, written out below), filtered by
``constraints.feasible_mask`` of ``constraints.constraint_values`` (the shared contract's
evaluation), the best objective kept. The solver must be feasible, on target to 1e-12 b, at
least as good as the reference's best (+1e-9 relative) and the constraint that was placed to
cut off the unconstrained optimum must be active at it (within 1e-9 of its scale, counted
here from g: ``constraints.active`` also lists a function that is +inf with an infinite
scale, see NOTES-general.md).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import complete_by_closed_form, q0_for

from dualtriangle import constraints as C
from dualtriangle import kinematics as kin
from dualtriangle import presets
from dualtriangle import redundancy as rd
from dualtriangle._feasible_general import solve

#: (n, target, force): the unconstrained optimum is feasible under the defaults there
CASES = {
    4: (np.array([7.822, -0.676]), np.array([0.019, -0.139])),
    5: (np.array([8.14, -4.91]), np.array([-0.054, -0.129])),
}
SAMPLES = {4: 200_000, 5: 300_000}


def two_link_samples(arm, T, lo, hi, count, seed):
    """Exact solutions of p(q) = T: q_1..q_{n-2} uniform in [lo, hi], the last two in
    closed form (eq. 7), both elbows; rows inside [lo, hi]."""
    n = arm.n
    rng = np.random.default_rng(seed)
    Q = rng.uniform(lo[: n - 2], hi[: n - 2], (count, n - 2))
    rows = []
    for R, reached in complete_by_closed_form(arm, T, Q):
        R = R[reached]
        rows.append(R[np.all((R >= lo) & (R <= hi), axis=1)])
    return np.concatenate(rows)


def reference(arm, T, F, q0, objective, c, seed=7):
    """Best objective over the feasible samples (inf when none), and how many were feasible."""
    lim = arm.joint_limits
    lo = np.maximum(-lim, c.joint_lo)
    hi = np.minimum(lim, c.joint_hi)
    S = two_link_samples(arm, T, lo, hi, SAMPLES[arm.n], seed)
    if S.shape[0] == 0:
        return math.inf, 0, S, np.empty((0, 11 * arm.n + 2))
    assert np.max(np.hypot(*(kin.endpoint(arm, S) - T).T)) < 1e-12
    g, _ = C.constraint_values(arm, S, F, c)
    ok = C.feasible_mask(g, C.layout(arm, c))
    if not ok.any():
        return math.inf, 0, S, g
    v = rd.objective_value(objective, S[ok], q0)
    return float(v.min()), int(ok.sum()), S, g


def local_samples(arm, T, q, count, radius, seed):
    """Exact solutions near q: its first n - 2 angles moved by up to ``radius``, the last two
    in closed form on q's elbow (the sign of q_n)."""
    n = arm.n
    rng = np.random.default_rng(seed)
    Q = q[: n - 2] + rng.uniform(-radius, radius, (count, n - 2))
    l = arm.link_lengths
    ang = np.cumsum(Q, axis=1)
    dx = T[0] - arm.base_offset - (l[: n - 2] * np.cos(ang)).sum(1)
    dy = T[1] - (l[: n - 2] * np.sin(ang)).sum(1)
    l1, l2 = l[n - 2], l[n - 1]
    c = (dx**2 + dy**2 - l1**2 - l2**2) / (2 * l1 * l2)
    keep = np.abs(c) <= 1
    qb = np.sign(q[-1]) * np.arccos(c[keep])
    qa = np.arctan2(dy[keep], dx[keep])
    qa = qa - np.arctan2(l2 * np.sin(qb), l1 + l2 * np.cos(qb)) - ang[keep, -1]
    qa = (qa + np.pi) % (2 * np.pi) - np.pi
    return np.column_stack([Q[keep], qa, qb])


def active_names(g, lay):
    """The names with a finite function within 1e-9 of its scale."""
    out = []
    for k, name in enumerate(lay.names):
        if np.isfinite(g[k]) and abs(g[k]) <= C.ACTIVE_RTOL * lay.scale[k] and name not in out:
            out.append(name)
    return out


def cut_bound(arm, T, F, q0, objective, kind):
    """Constraints that cut off the unconstrained optimum q_free (values at q_free)."""
    n = arm.n
    qf = rd.ik(arm, T, q0, objective).q
    g, _ = C.constraint_values(arm, qf, F, C.Constraints.make(arm))
    rest = g[3 * n : 5 * n]
    if kind == "rest_length_max":
        c = C.Constraints.make(arm, rest_length_bounds=(0.0, rest.max() - 0.02))
    elif kind == "rest_length_min":
        c = C.Constraints.make(arm, rest_length_bounds=(rest.min() + 0.02, 10.0))
    elif kind == "min_stiffness":
        c = C.Constraints.make(arm, min_stiffness=g[7 * n] + 0.003)
    elif kind == "load_margin":  # the first margin of a grid that q_free does not reach
        for m in np.arange(1.1, 4.0, 0.1):
            c = C.Constraints.make(arm, min_load_margin=m)
            gm, _ = C.constraint_values(arm, qf, F, c)
            if not C.feasible_mask(gm, C.layout(arm, c)):
                break
    else:  # joint_range: the joint that moves most may move only half as far
        j = int(np.argmax(np.abs(qf - q0)))
        r = np.column_stack([-arm.joint_limits, arm.joint_limits])
        r[j] = (
            (q0[j], q0[j] + 0.5 * (qf[j] - q0[j]))
            if qf[j] > q0[j]
            else (
                q0[j] + 0.5 * (qf[j] - q0[j]),
                q0[j],
            )
        )
        c = C.Constraints.make(arm, joint_ranges=r)
    gf, _ = C.constraint_values(arm, qf, F, c)
    assert not C.feasible_mask(gf, C.layout(arm, c))  # the bound does cut q_free off
    return qf, c


@pytest.fixture(scope="module")
def arms():
    return {n: presets.paper_arm(n) for n in CASES}


@pytest.mark.parametrize("objective", ["min-norm", "sum-abs", "max-abs"])
@pytest.mark.parametrize("n", [4, 5])
def test_feasible_free_optimum_is_returned_unchanged(arms, n, objective):
    arm = arms[n]
    T, F = CASES[n]
    q0 = q0_for(n)
    qf = rd.ik(arm, T, q0, objective).q
    c = C.Constraints.make(arm, rest_length_bounds=(0.0, 5.0))
    o = solve(arm, T, F, q0, objective, c, q_free=qf)
    assert o.found and o.blocking == () and o.message == ""
    assert o.q.tobytes() == qf.tobytes()
    assert o.value == rd.objective_value(objective, qf, q0)
    g, _ = C.constraint_values(arm, qf, F, c)
    np.testing.assert_array_equal(o.g, g)


CUT = [
    (4, "min-norm", "rest_length_max"),
    (4, "sum-abs", "rest_length_min"),
    (4, "max-abs", "min_stiffness"),
    (4, "max-abs", "load_margin"),
    (4, "sum-abs", "joint_range"),
    (5, "min-norm", "min_stiffness"),
    (5, "max-abs", "rest_length_max"),
    (5, "sum-abs", "load_margin"),
    (5, "max-abs", "joint_range"),
]


@pytest.mark.parametrize("n, objective, kind", CUT)
def test_cut_optimum_against_dense_sampling(arms, n, objective, kind):
    arm = arms[n]
    T, F = CASES[n]
    q0 = q0_for(n)
    qf, c = cut_bound(arm, T, F, q0, objective, kind)
    o = solve(arm, T, F, q0, objective, c, q_free=qf)
    assert o.found, o.message
    lay = C.layout(arm, c)
    g, _ = C.constraint_values(arm, o.q, F, c)
    np.testing.assert_array_equal(g, o.g)
    assert C.feasible_mask(g, lay)
    assert np.hypot(*(kin.endpoint(arm, o.q) - T)) <= 1e-12 * arm.length_scale
    assert o.value == pytest.approx(float(rd.objective_value(objective, o.q, q0)), rel=0, abs=0)
    ref, count, _, _ = reference(arm, T, F, q0, objective, c)
    print(
        f"n={n} {objective} {kind}: solver {o.value:.12g}, reference {ref:.12g} ({count} feasible)"
    )
    assert count > 0
    assert o.value <= ref + 1e-9 * (1.0 + abs(ref))
    # locally optimal: no feasible exact solution nearby is better
    L = local_samples(arm, T, o.q, 20_000, 0.03, 11)
    gl, _ = C.constraint_values(arm, L, F, c)
    okl = C.feasible_mask(gl, lay)
    assert okl.sum() > 100
    best_local = float(rd.objective_value(objective, L[okl], q0).min())
    print(f"  best of {okl.sum()} feasible nearby samples: {best_local:.12g}")
    assert o.value <= best_local + 1e-9 * (1.0 + abs(best_local)), best_local
    # cut off by the bound: the free optimum is not feasible, so the bound is active
    assert o.value > rd.objective_value(objective, qf, q0)
    act = active_names(g, lay)
    assert any(a.startswith(kind) for a in act), act


def test_nothing_fits_the_rest_length_bounds(arms):
    n = 4
    arm = arms[n]
    T, F = CASES[n]
    q0 = q0_for(n)
    c = C.Constraints.make(arm, rest_length_bounds=(0.68, 0.72))
    _, count, _, _ = reference(arm, T, F, q0, "min-norm", c)
    assert count == 0  # nothing fits: the reference finds no feasible sample either
    o = solve(arm, T, F, q0, "min-norm", c, q_free=rd.ik(arm, T, q0, "min-norm").q)
    assert not o.found and np.all(np.isnan(o.q)) and math.isnan(o.value)
    assert o.blocking and all(b.startswith("rest_length_") for b in o.blocking), o.blocking
    assert o.message.startswith("no start (")
    for b in o.blocking:
        assert b in o.message


def test_load_margin_beyond_reach_is_infeasible(arms):
    # the first margin of the grid that min-norm's q_free misses (2.1) is met by no sample
    n = 4
    arm = arms[n]
    T, F = CASES[n]
    q0 = q0_for(n)
    qf, c = cut_bound(arm, T, F, q0, "min-norm", "load_margin")
    _, count, _, _ = reference(arm, T, F, q0, "min-norm", c)
    assert count == 0
    o = solve(arm, T, F, q0, "min-norm", c, q_free=qf)
    assert not o.found and o.blocking == ("load_margin",)
    assert o.message.startswith("no start (") and "load_margin" in o.message


def test_stiffness_above_its_largest_value_is_infeasible(arms):
    n = 4
    arm = arms[n]
    T, F = CASES[n]
    q0 = q0_for(n)
    # the largest smallest-eigenvalue over dense samples of the solution set, plus a margin
    _, _, _, g = reference(arm, T, F, q0, "sum-abs", C.Constraints.make(arm))
    h = float(np.nanmax(g[:, 7 * n])) + 0.01
    c = C.Constraints.make(arm, min_stiffness=h)
    o = solve(arm, T, F, q0, "sum-abs", c)
    assert not o.found
    assert o.blocking == ("min_stiffness",)
    assert "no start" in o.message and "min_stiffness" in o.message


@pytest.mark.parametrize("objective", ["min-norm", "max-abs"])
def test_without_load_joint_ranges_only(arms, objective):
    n = 5
    arm = arms[n]
    T, _ = CASES[n]
    q0 = q0_for(n)
    qf = rd.ik(arm, T, q0, objective).q
    j = int(np.argmax(np.abs(qf - q0)))
    r = np.column_stack([-arm.joint_limits, arm.joint_limits])
    mid = q0[j] + 0.5 * (qf[j] - q0[j])
    r[j] = (mid, arm.joint_limits[j]) if qf[j] < q0[j] else (-arm.joint_limits[j], mid)
    # the range excludes q0's side of the free optimum: make sure it cuts q_free off
    if r[j, 0] <= qf[j] <= r[j, 1]:
        r[j] = (q0[j], mid) if qf[j] > q0[j] else (mid, q0[j])
    c = C.Constraints.make(arm, joint_ranges=r, physical=False)
    F = np.zeros(2)
    lay = C.layout(arm, c)
    gf, _ = C.constraint_values(arm, qf, F, c)
    assert not C.feasible_mask(gf, lay)
    o = solve(arm, T, F, q0, objective, c, q_free=qf)
    assert o.found
    g, _ = C.constraint_values(arm, o.q, F, c)
    assert C.feasible_mask(g, lay) and np.all(np.isinf(g[3 * n :]))
    assert np.hypot(*(kin.endpoint(arm, o.q) - T)) <= 1e-12 * arm.length_scale
    ref, count, _, _ = reference(arm, T, F, q0, objective, c)
    print(f"physical=False {objective}: solver {o.value:.12g}, reference {ref:.12g} ({count})")
    assert count > 0 and o.value <= ref + 1e-9 * (1.0 + abs(ref))
    assert f"joint_range:{j + 1}" in active_names(g, lay)


def test_resolve_dispatches_here(arms):
    from dualtriangle import feasible

    n = 4
    arm = arms[n]
    T, F = CASES[n]
    q0 = q0_for(n)
    qf, c = cut_bound(arm, T, F, q0, "min-norm", "rest_length_max")
    a = feasible.resolve(arm, T, F, q0, "min-norm", c, q_free=qf)
    b = solve(arm, T, F, q0, "min-norm", c, q_free=qf)
    assert a.found and a.q.tobytes() == b.q.tobytes() and a.value == b.value


@pytest.mark.parametrize("objective", ["min-norm", "max-abs"])
def test_beyond_a_pole_of_the_rest_lengths(objective):
    # unequal triangles (a2 = 0.6 a1 / 1.1): dM/dDelta < 0 in a thin band inside the joint
    # limits; joint 3 is confined to that band, so every feasible configuration lies beyond
    # the pole (dm_3 < 0) and the solver must cross to that side of it
    from dualtriangle import Manipulator, Segment

    seg = Segment(a1=1.1, b1=1.0, a2=0.6, b2=1.0, k1=1.0, k2=1.0, L0=0.7)
    arm = Manipulator((seg,) * 4)
    n = 4
    lim = arm.joint_limits
    qs = np.linspace(0.0, lim[2], 20_001)[1:-1]
    Q = np.zeros((qs.size, n))
    Q[:, 2] = qs
    _, dm = C.constraint_values(arm, Q, (0.0, 0.0), C.Constraints.make(arm))
    band = qs[dm[:, 2] < 0.0]
    assert 0 < band.size < qs.size // 10  # a thin band near the limit
    r = np.column_stack([-lim, lim])
    r[2] = (band.min(), band.max())
    c = C.Constraints.make(arm, joint_ranges=r)
    T = np.array([5.799171594982657, -2.62379862874023])
    F = np.array([-0.01489890546211927, -0.13920496620462516])
    q0 = q0_for(n)
    o = solve(arm, T, F, q0, objective, c, q_free=rd.ik(arm, T, q0, objective).q)
    assert o.found, o.message
    g, dm_o = C.constraint_values(arm, o.q, F, c)
    assert C.feasible_mask(g, C.layout(arm, c)) and dm_o[2] < 0.0
    assert np.hypot(*(kin.endpoint(arm, o.q) - T)) <= 1e-12 * arm.length_scale
    ref, count, _, _ = reference(arm, T, F, q0, objective, c)
    print(f"beyond the pole {objective}: solver {o.value:.12g}, reference {ref:.12g} ({count})")
    assert count > 0 and o.value <= ref + 1e-9 * (1.0 + abs(ref))


@pytest.mark.parametrize(
    "low, blocking",
    [(0.7, ("joint_range:1", "joint_range:2")), (0.9, ("joint_range:2",))],
)
def test_ranges_that_cut_the_target_off_are_named(arms, low, blocking):
    # q_1 >= low and q_2 >= low (no load): at 0.7 each range alone can be met but not both
    # (the reference's samples say so), at 0.9 the range of joint 2 alone cannot be met
    n = 4
    arm = arms[n]
    T = kin.endpoint(arm, np.full(n, 0.3))
    F = np.zeros(2)
    q0 = q0_for(n)
    lim = arm.joint_limits

    def ranges(*joints):
        r = np.column_stack([-lim, lim])
        for j in joints:
            r[j] = (low, lim[j])
        return C.Constraints.make(arm, joint_ranges=r, physical=False)

    counts = [reference(arm, T, F, q0, "min-norm", ranges(*js))[1] for js in ((0,), (1,), (0, 1))]
    assert counts[2] == 0
    assert (counts[0] > 0 and counts[1] > 0) == (len(blocking) == 2)
    o = solve(arm, T, F, q0, "min-norm", ranges(0, 1))
    assert not o.found and o.blocking == blocking
    assert o.message.startswith("no start (")
    if len(blocking) == 2:
        assert "satisfies both joint_range:1 and joint_range:2" in o.message
    else:
        assert counts[1] == 0
        assert "no examined configuration satisfies joint_range:2" in o.message
