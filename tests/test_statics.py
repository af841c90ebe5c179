"""The forward statics simulator against equilibria found independently: segment.equilibria, an
explicit small-step gradient flow, energy comparisons and hand-derived stiffness values."""

import math

import numpy as np
import pytest

from dualtriangle import DualTriangleError, Manipulator, Segment
from dualtriangle import loads as ld
from dualtriangle.segment import equilibria
from dualtriangle.statics import simulate

PAPER = Manipulator.symmetric(3)
# a/b = 0.5, L0/b = 1.0 fails eq. (2) (1.0 < 1.5): with equal rest lengths the segment is bistable
BISTABLE = Manipulator.symmetric(1, a=0.5, b=1.0, k=1.0, L0=1.0)


def test_released_at_an_equilibrium_it_stays():
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(-0.6, 0.6, 3)
        F = rng.normal(scale=0.1, size=2)
        ci = ld.control_inputs(PAPER, q, ld.joint_torques(PAPER, q, F))
        assert ci.success
        res = simulate(PAPER, ci.rest_lengths, F, q)
        assert res.success and res.status == "ok"
        assert np.array_equal(res.q, q)
        assert res.nit == 0
        w = np.linalg.eigvalsh(ld.potential_hessian(PAPER, q, ci.rest_lengths, F))
        assert np.allclose(res.hessian_eigenvalues, w, atol=1e-13)
        assert res.stable == (w[0] > 0)


def test_released_at_a_saddle_it_stays_and_reports_instability():
    # q = 0 with equal rest lengths is an equilibrium by symmetry; its stiffness is
    # K(0) = k (L0 b - 2 (b^2 - a^2)) = 1.0 - 2 (1 - 0.25) = -0.5 (eq. 3 at q = 0)
    res = simulate(BISTABLE, [[1.0, 1.0]], (0.0, 0.0), [0.0])
    # not a minimum: unstable_equilibrium (issue 7), q and eigenvalues of that point
    assert res.status == "unstable_equilibrium" and not res.success and res.q[0] == 0.0
    assert res.stable is False
    assert res.hessian_eigenvalues[0] == pytest.approx(-0.5, abs=1e-12)


@pytest.mark.parametrize("q_start", [1e-6, 0.3, 1.0, 2.1, -1e-6, -0.5, -2.1])
def test_bistable_segment_settles_in_the_basin_it_starts_in(q_start):
    eq = equilibria(BISTABLE.segments[0], (1.0, 1.0))
    stable = eq.q[eq.stable]
    assert stable.size == 2 and stable[1] == pytest.approx(1.68, abs=0.01)
    assert stable[0] == pytest.approx(-stable[1], abs=1e-12)
    res = simulate(BISTABLE, [[1.0, 1.0]], (0.0, 0.0), [q_start])
    assert res.success and res.stable
    expected = stable[1] if q_start > 0 else stable[0]
    assert res.q[0] == pytest.approx(expected, abs=1e-12)
    assert res.gradient_norm < 1e-10


def explicit_flow(arm, rest, F, q_start, dt=0.02, steps=6000):
    """Small-step explicit Euler on dq/dt = -grad V: an independent, basin-faithful descent."""
    q = np.array(q_start, dtype=float)
    R = np.broadcast_to(rest, (*q.shape[:-1], *np.shape(rest)))
    for _ in range(steps):
        q = q - dt * ld.potential_gradient(arm, q, R, F)
    return q


def test_multistable_chain_follows_the_descent_path():
    # two bistable segments under a sideways load: four-ish minima; from each start the
    # simulator must end where a small-step explicit gradient flow ends
    arm = Manipulator.symmetric(2, a=0.5, b=1.0, k=1.0, L0=1.0)
    rest = np.ones((2, 2))
    F = np.array([0.0, 0.02])
    rng = np.random.default_rng(1)
    starts = rng.uniform(-1.5, 1.5, (12, 2))
    ref = explicit_flow(arm, rest, F, starts)
    assert np.all(
        np.abs(ld.potential_gradient(arm, ref, np.broadcast_to(rest, (12, 2, 2)), F)) < 1e-6
    )
    distinct = {tuple(np.round(r, 3)) for r in ref}
    assert len(distinct) >= 3  # the starts really sample several basins
    for s, r in zip(starts, ref, strict=True):
        res = simulate(arm, rest, F, s)
        assert res.success and res.stable
        assert np.allclose(res.q, r, atol=1e-5)
        # downhill: never ends above where it started
        assert ld.potential_energy(arm, res.q, rest, F) <= ld.potential_energy(arm, s, rest, F)


@pytest.mark.parametrize("seed", range(4))
def test_converges_to_a_local_minimum_from_elsewhere(seed):
    rng = np.random.default_rng(10 + seed)
    segs = tuple(
        Segment(*rng.uniform(0.7, 1.3, 6), L0=rng.uniform(1.2, 1.8)) for _ in range(2 + seed % 3)
    )
    arm = Manipulator(segs)
    q_target = rng.uniform(-0.4, 0.4, arm.n)
    F = rng.normal(scale=0.05, size=2)
    ci = ld.control_inputs(arm, q_target, ld.joint_torques(arm, q_target, F))
    assert ci.success
    res = simulate(arm, ci.rest_lengths, F, q_target + rng.uniform(-0.2, 0.2, arm.n))
    assert res.success and res.status == "ok"
    g = ld.potential_gradient(arm, res.q, ci.rest_lengths, F)
    assert np.linalg.norm(g) < 1e-10
    assert res.gradient_norm == pytest.approx(np.linalg.norm(g), abs=1e-14)
    assert res.stable
    # a local minimum: no nearby configuration has a lower energy
    V = ld.potential_energy(arm, res.q, ci.rest_lengths, F)
    dirs = rng.normal(size=(50, arm.n))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    Vn = ld.potential_energy(
        arm, res.q + 1e-3 * dirs, np.broadcast_to(ci.rest_lengths, (50, arm.n, 2)), F
    )
    assert np.all(Vn > V)


def test_default_start_is_the_straight_pose_and_endpoint():
    q = np.array([0.2, -0.1, 0.3])
    ci = ld.control_inputs(PAPER, q, np.zeros(3))
    res = simulate(PAPER, ci.rest_lengths)
    assert np.allclose(res.q, q, atol=1e-13)
    x = 1 + 2 * math.cos(0.2) + 2 * math.cos(0.1) + math.cos(0.4)  # eq. (6) by hand
    y = 2 * math.sin(0.2) + 2 * math.sin(0.1) + math.sin(0.4)
    assert np.allclose(res.endpoint, (x, y), atol=1e-12)


def test_axial_compression_buckles_the_released_chain():
    # n = 2 paper segments: P_crit = K0 / (2 + sqrt 2) with K0 = 1.12 (see test_loads)
    arm = Manipulator.symmetric(2)
    P_crit = 1.12 / (2 + math.sqrt(2))
    rest = np.full((2, 2), 0.7)
    below = simulate(arm, rest, (-0.95 * P_crit, 0.0), (1e-3, -1e-3))
    assert below.success and below.stable and np.max(np.abs(below.q)) < 1e-12
    above = simulate(arm, rest, (-1.05 * P_crit, 0.0), (1e-3, -1e-3))
    assert above.success and above.stable and np.max(np.abs(above.q)) > 0.05
    # exactly straight and above the load: an (unstable) equilibrium it stays at
    stay = simulate(arm, rest, (-1.05 * P_crit, 0.0), (0.0, 0.0))
    assert stay.status == "unstable_equilibrium" and not stay.success
    assert not stay.stable and np.all(stay.q == 0.0)


def test_running_into_a_joint_limit():
    # unequal triangles whose only equilibrium (found by segment.equilibria) is an unstable one
    # near the -q limit: released at 0, the descent runs away from it into the +q limit
    seg = Segment(a1=0.5, b1=1.0, a2=1.0, b2=1.0, k1=1.0, k2=1.0, L0=1.0)
    rest = (0.2, 2.0)
    eq = equilibria(seg, rest)
    assert len(eq.equilibria) == 1 and not eq.stable[0] and eq.q[0] < 0
    arm = Manipulator((seg,))
    res = simulate(arm, [rest], (0.0, 0.0), [0.0])
    assert res.success is False and res.status == "joint_limits"
    assert "segment 1" in res.message
    assert res.q[0] == pytest.approx(seg.joint_limit, abs=1e-6)
    # released beyond the limit: no motion, joint_limits
    beyond = simulate(PAPER, np.full((3, 2), 0.7), (0, 0), (0.0, PAPER.joint_limits[1] + 0.01, 0.0))
    assert beyond.status == "joint_limits" and "segment 2" in beyond.message


def projected_flow(arm, rest, F, q_start, dt=0.02, steps=8000):
    """Explicit Euler on dq/dt = -grad V with the joint stops as one-sided contacts (clip to
    the limits after each step): an independent descent that knows nothing of events."""
    lim = arm.joint_limits
    q = np.array(q_start, dtype=float)
    R = np.broadcast_to(rest, (*q.shape[:-1], arm.n, 2))
    touched = np.zeros(q.shape, dtype=bool)
    for _ in range(steps):
        q = q - dt * ld.potential_gradient(arm, q, R, F)
        touched |= np.abs(q) >= lim
        q = np.clip(q, -lim, lim)
    return q, touched


# two-segment chains under a strong load: the flow drives joint 1 into a stop, joint 2 moves
# on, the pull on joint 1 reverses and the chain settles well inside the limits (the first one
# on the other side); found by a random search with projected_flow
TOUCH_AND_GO = [
    (
        [[0.36550521674768355, 0.6377335110838693], [0.9416630971941495, 0.4310931807125634]],
        [-0.396231474563858, -0.739913789422288],
        [1.3062487701402743, 0.8567558785344049],
    ),
    (
        [[1.0993908584733054, 0.4631854549668289], [0.8872489564087551, 0.7029140164528518]],
        [-0.31329034946062223, -0.6966285813218983],
        [-1.291528438531064, 1.2141683866756163],
    ),
]


def test_a_chain_that_touches_a_stop_on_its_way_settles_where_the_projected_flow_does():
    arm = Manipulator.symmetric(2)
    rest = np.array([c[0] for c in TOUCH_AND_GO])
    F = np.array([c[1] for c in TOUCH_AND_GO])
    starts = np.array([c[2] for c in TOUCH_AND_GO])
    ref, touched = projected_flow(arm, rest, F, starts)
    ref_g = ld.potential_gradient(arm, ref, rest, F)
    assert np.all(touched[:, 0]) and np.all(np.abs(ref_g) < 1e-9)  # the reference is settled
    assert np.all(np.abs(ref) < arm.joint_limits - 0.01)  # ... inside the limits
    for R, f, s, r in zip(rest, F, starts, ref, strict=True):
        res = simulate(arm, R, f, s)
        assert res.success and res.status == "ok" and res.stable
        assert np.allclose(res.q, r, atol=1e-9)
        assert np.linalg.norm(ld.potential_gradient(arm, res.q, R, f)) < 1e-10


def test_a_chain_that_comes_to_rest_against_a_stop_is_joint_limits_at_the_stop():
    # segment 1 pulled to +q by unequal rest lengths and a load that bends the arm further
    arm = Manipulator.symmetric(2)
    rest = np.array([[0.1, 1.3], [0.7, 0.7]])
    F = np.array([-0.3, 0.3])
    ref, touched = projected_flow(arm, rest, F, [0.0, 0.0])
    assert touched[0] and abs(ref[0]) == arm.joint_limits[0]
    res = simulate(arm, rest, F, [0.0, 0.0])
    assert res.status == "joint_limits" and not res.success
    assert "rest against the joint stop of segment 1" in res.message
    assert np.allclose(res.q, ref, atol=1e-9) and abs(res.q[0]) == arm.joint_limits[0]
    g = ld.potential_gradient(arm, res.q, rest, F)
    assert np.sign(res.q[0]) * g[0] < 0  # the potential presses joint 1 into its stop
    assert abs(g[1]) < 1e-10  # the free joint is in equilibrium


@pytest.mark.parametrize(("b", "k"), [(1e-3, 1e-4), (1e3, 1e4), (0.05, 2e3)])
def test_any_consistent_units_give_the_same_equilibrium(b, k):
    # lengths x b, stiffness x k, force x k b: V scales by k b^2 and the equilibrium angles
    # cannot change (dimensional analysis); the flow must settle in any such units (it did not
    # for k b^2 = 1e-10: its time limit was in absolute time)
    rng = np.random.default_rng(3)
    rest = rng.uniform(0.5, 0.9, (3, 2))
    F = np.array([0.02, -0.05])
    start = np.array([-0.1, 0.1, 0.1])
    ref = simulate(PAPER, rest, F, start)
    arm = Manipulator.symmetric(3, a=1.1 * b, b=b, k=k, L0=0.7 * b)
    res = simulate(arm, rest * b, F * k * b, start)
    assert ref.success and res.success and res.stable
    assert np.allclose(res.q, ref.q, atol=1e-10)
    g = ld.potential_gradient(arm, res.q, rest * b, F * k * b)
    assert np.linalg.norm(g) < 1e-10 * k * b**2
    assert np.allclose(res.hessian_eigenvalues, ref.hessian_eigenvalues * k * b**2, rtol=1e-9)


@pytest.mark.parametrize(
    "rest, kwargs",
    [
        (np.full((2, 2), 0.7), {}),  # 2 segments for a 3-segment arm
        (np.full(6, 0.7), {}),  # flat
        (np.full((3, 3), 0.7), {}),
        ([[0.7, 0.7], [0.7, -0.1], [0.7, 0.7]], {}),
        ([[0.7, 0.7], [0.7, 0.0], [0.7, 0.7]], {}),
        ([[0.7, 0.7], [0.7, np.inf], [0.7, 0.7]], {}),
        (np.full((3, 2), 0.7), {"force": (np.nan, 0.0)}),
        (np.full((3, 2), 0.7), {"q_start": (0.0, 0.0)}),
        (np.full((3, 2), 0.7), {"q_start": (0.0, np.nan, 0.0)}),
        (np.full((3, 2), 0.7), {"gtol": -1.0}),
    ],
)
def test_invalid_input_raises(rest, kwargs):
    with pytest.raises(DualTriangleError) as e:
        simulate(PAPER, rest, **kwargs)
    assert e.value.code == "invalid_parameters"


def test_post_buckling_shape_and_amplitude_near_the_critical_load():
    # just above P_crit the straight n = 2 chain buckles into the mode of A = [[3, 1], [1, 1]]
    # for lambda_max = 2 + sqrt 2, v = (1 + sqrt 2, 1), with an amplitude ~ sqrt(P/P_crit - 1)
    # (a supercritical pitchfork); the flow must find these nearly degenerate minima
    arm = Manipulator.symmetric(2)
    P_crit = 1.12 / (2 + math.sqrt(2))
    rest = np.full((2, 2), 0.7)
    amp = {}
    for eps in (1e-6, 1e-4):
        res = simulate(arm, rest, (-(1 + eps) * P_crit, 0.0), (1e-3, -1e-3))
        assert res.success and res.stable and res.gradient_norm < 1e-10
        assert res.q[0] / res.q[1] == pytest.approx(1 + math.sqrt(2), rel=1e-3)
        amp[eps] = np.linalg.norm(res.q)
    assert amp[1e-4] / amp[1e-6] == pytest.approx(10.0, rel=1e-2)
