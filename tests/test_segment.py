"""The single segment (paper Sec. II-III, eq. 1-5) against finite differences, hand calculations
and dense scans that do not share the code under test."""

import math

import numpy as np
import pytest
from helpers import FIVE, FIVE_MEXT, FIVE_REST, dense_roots
from hypothesis import given, settings
from hypothesis import strategies as st

from dualtriangle import DualTriangleError, Segment
from dualtriangle import segment as sg
from dualtriangle.kinematics import spring_attachment_points, triangle_corners
from dualtriangle.manipulator import Manipulator

PAPER = Segment.symmetric()  # a/b = 1.1, L0/b = 0.7, b = 1, k = 1
BISTABLE = Segment.symmetric(a=0.5, b=1.0, k=1.0, L0=1.0)  # eq. (2) fails: 1.0 < 1.5

positive = st.floats(0.2, 2.0)


@st.composite
def segments(draw):
    return Segment(
        a1=draw(positive),
        b1=draw(positive),
        a2=draw(positive),
        b2=draw(positive),
        k1=draw(positive),
        k2=draw(positive),
        L0=draw(st.floats(0.2, 3.0)),
    )


def brute_spring_lengths(seg, q):
    """Spring lengths from corner coordinates (the issue's geometry, written out by hand)."""
    O = np.array([seg.b1, 0.0])
    A, B = np.array([0.0, seg.a1]), np.array([0.0, -seg.a1])
    R = np.array([[math.cos(q), -math.sin(q)], [math.sin(q), math.cos(q)]])
    D = O + R @ np.array([seg.b2, seg.a2])
    C = O + R @ np.array([seg.b2, -seg.a2])
    return np.linalg.norm(D - A), np.linalg.norm(C - B)


def brute_energy(seg, q, r):
    L1, L2 = brute_spring_lengths(seg, q)
    return 0.5 * seg.k1 * (L1 - r[0]) ** 2 + 0.5 * seg.k2 * (L2 - r[1]) ** 2


@settings(max_examples=60, deadline=None)
@given(seg=segments(), frac=st.floats(-0.95, 0.95), r1=st.floats(0.1, 3), r2=st.floats(0.1, 3))
def test_torque_is_minus_energy_derivative(seg, frac, r1, r2):
    q = frac * seg.joint_limit
    h = 1e-6
    fd = -(brute_energy(seg, q + h, (r1, r2)) - brute_energy(seg, q - h, (r1, r2))) / (2 * h)
    M = float(sg.torque(seg, q, (r1, r2)))
    assert M == pytest.approx(fd, rel=1e-6, abs=1e-7)
    E = float(sg.spring_energy(seg, q, (r1, r2)))
    assert E == pytest.approx(brute_energy(seg, q, (r1, r2)), rel=1e-12, abs=1e-14)


@settings(max_examples=60, deadline=None)
@given(seg=segments(), frac=st.floats(-0.95, 0.95), r1=st.floats(0.1, 3), r2=st.floats(0.1, 3))
def test_stiffness_is_minus_torque_derivative(seg, frac, r1, r2):
    q = frac * seg.joint_limit
    h = 1e-6
    fd = -(sg.torque(seg, q + h, (r1, r2)) - sg.torque(seg, q - h, (r1, r2))) / (2 * h)
    assert float(sg.stiffness(seg, q, (r1, r2))) == pytest.approx(float(fd), rel=1e-5, abs=1e-6)


def test_spring_lengths_match_corner_geometry():
    seg = FIVE
    for q in np.linspace(-0.9, 0.9, 7) * seg.joint_limit:
        assert sg.spring_lengths(seg, q) == pytest.approx(brute_spring_lengths(seg, q), abs=1e-13)
    # and the chain's corners place the springs where the segment model says
    arm = Manipulator((FIVE, PAPER))
    q = np.array([0.4, -0.7])
    ends = spring_attachment_points(arm, q)
    lengths = np.linalg.norm(ends[..., 1, :] - ends[..., 0, :], axis=-1)
    assert lengths[0] == pytest.approx(sg.spring_lengths(FIVE, 0.4), abs=1e-13)
    assert lengths[1] == pytest.approx(sg.spring_lengths(PAPER, -0.7), abs=1e-13)


def test_spring_1_shortens_as_q_grows():
    L = sg.spring_lengths(PAPER, np.array([-0.5, 0.0, 0.5]))
    assert L[0, 0] > L[1, 0] > L[2, 0]
    assert L[0, 1] < L[1, 1] < L[2, 1]


@pytest.mark.parametrize(
    "a,b,k,L0", [(1.1, 1.0, 1.0, 0.7), (0.5, 1.0, 2.0, 1.0), (1.0, 2.0, 0.3, 1.7)]
)
def test_eq3_equals_eq1_for_symmetric_segment(a, b, k, L0):
    seg = Segment.symmetric(a=a, b=b, k=k, L0=L0)
    q = np.linspace(-0.99, 0.99, 41) * seg.joint_limit
    for delta in (-0.3, 0.0, 0.25):
        rest = sg.rest_lengths_from_delta(seg, delta)
        eq1 = sg.torque(seg, q, rest)
        eq3 = sg.torque_symmetric(q, delta, a, b, k, L0)
        np.testing.assert_allclose(eq1, eq3, atol=1e-13 * k * b * b)


def test_symmetric_stiffness_closed_form():
    # K = -d/dq of eq. (3) = 2k[(a^2 - b^2) cos q + L0 b cos(q/2)/2 + Delta a sin(q/2)/2]
    a, b, k, L0, delta = 1.1, 1.0, 1.3, 0.7, 0.2
    seg = Segment.symmetric(a=a, b=b, k=k, L0=L0)
    q = np.linspace(-1.4, 1.4, 29)
    hand = (
        2
        * k
        * ((a * a - b * b) * np.cos(q) + L0 * b * np.cos(q / 2) / 2 + delta * a * np.sin(q / 2) / 2)
    )
    np.testing.assert_allclose(
        sg.stiffness(seg, q, sg.rest_lengths_from_delta(seg, delta)), hand, atol=1e-13
    )


def test_joint_limit_is_where_edges_meet():
    for seg in (PAPER, BISTABLE, FIVE):
        qlim = seg.joint_limit
        # hand value: pi - atan(a1/b1) - atan(a2/b2)
        assert qlim == pytest.approx(
            math.pi - math.atan(seg.a1 / seg.b1) - math.atan(seg.a2 / seg.b2)
        )
        arm = Manipulator((seg,))
        for sign in (+1, -1):
            c = triangle_corners(arm, np.array([sign * qlim]))[0]
            O = c[0, 0]
            corner = 1 if sign > 0 else 2  # +q closes the +y side
            u = c[0, corner] - O  # proximal edge
            v = c[1, corner] - O  # distal edge
            cross = u[0] * v[1] - u[1] * v[0]
            # the two edges are collinear and point the same way: they lie on each other
            assert abs(cross) < 1e-12 and float(u @ v) > 0


def test_monotonicity_condition_eq2_matches_dense_scan():
    for ab in (0.3, 0.5, 0.8, 1.1):
        thr = sg.monotonicity_threshold(ab, 1.0)
        assert thr == pytest.approx(2 * (1 - ab * ab))
        for L0 in (0.2, 0.9, 1.4, 1.6, 2.5):
            seg = Segment.symmetric(a=ab, b=1.0, L0=L0)
            q = np.linspace(-1, 1, 4001) * seg.joint_limit * (1 - 1e-9)
            K = sg.stiffness(seg, q, (L0, L0))
            assert bool(np.all(K > 0)) == (L0 > thr) == sg.satisfies_monotonicity(seg)


@pytest.mark.parametrize(
    "seg,rest,m_ext,count",
    [
        (PAPER, (0.7, 0.7), 0.0, 1),
        (BISTABLE, (1.0, 1.0), 0.0, 3),
        (BISTABLE, (1.0, 1.0), 0.05, 3),
        (Segment.symmetric(a=0.5, L0=2.0), (2.0, 2.0), 0.0, 1),
        (FIVE, FIVE_REST, FIVE_MEXT, 5),
    ],
)
def test_equilibria_are_all_found_and_classified(seg, rest, m_ext, count):
    res = sg.equilibria(seg, rest, m_ext)
    qs = res.q
    assert len(qs) == count
    assert np.all(np.diff(qs) > 0)
    assert np.all(np.abs(qs) < seg.joint_limit)
    ref = dense_roots(seg, rest, m_ext)
    np.testing.assert_allclose(qs, ref, atol=2 * seg.joint_limit / 400_000)
    h = 1e-6
    for e in res.equilibria:
        assert abs(float(sg.torque(seg, e.q, rest)) + m_ext) < 1e-12
        slope = float(sg.torque(seg, e.q + h, rest) - sg.torque(seg, e.q - h, rest)) / (2 * h)
        assert e.stiffness == pytest.approx(-slope, rel=1e-5, abs=1e-7)
        assert e.stable == (slope < 0)


def test_bistable_segment_hand_values():
    # a/b = 0.5, L0 = 1 (Delta = 0): K(0) = k (L0 b - 2 (b^2 - a^2)) = 1 - 1.5 = -0.5
    res = sg.equilibria(BISTABLE, (1.0, 1.0))
    mid = res.equilibria[1]
    assert mid.q == 0.0 or abs(mid.q) < 1e-14
    assert mid.stiffness == pytest.approx(-0.5, abs=1e-12)
    # outer ones from eq. (3) with Delta = 0: 2 (b^2 - a^2) cos(q/2) = L0 b -> cos(q/2) = 1/1.5
    assert res.equilibria[2].q == pytest.approx(2 * math.acos(1 / 1.5), abs=1e-12)
    assert res.stable.tolist() == [True, False, True]


@pytest.mark.parametrize("seg", [PAPER, BISTABLE, FIVE, Segment(1.0, 1.2, 0.8, 0.9, 2.0, 0.7, 1.1)])
@pytest.mark.parametrize("m_ext", [0.0, 0.3, -0.2])
def test_control_law_puts_segment_in_equilibrium(seg, m_ext):
    q = np.linspace(-0.9, 0.9, 19) * seg.joint_limit
    res = sg.control_law(seg, q, m_ext)
    ok = res.status != "singular_control"
    assert ok.all()
    residual = sg.torque(seg, q, res.rest_lengths) + m_ext
    np.testing.assert_allclose(residual, 0.0, atol=1e-12)
    np.testing.assert_allclose(res.rest_lengths.sum(-1), 2 * seg.L0, atol=1e-13)
    np.testing.assert_allclose(res.stiffness, sg.stiffness(seg, q, res.rest_lengths), atol=1e-12)
    assert np.array_equal(res.stable, res.stiffness > 0)
    # sensitivity dDelta/dq by central differences of the control law itself
    h = 1e-6
    fd = (sg.control_law(seg, q + h, m_ext).delta - sg.control_law(seg, q - h, m_ext).delta) / (
        2 * h
    )
    np.testing.assert_allclose(res.sensitivity, fd, rtol=1e-6, atol=1e-7)


def test_control_law_symmetric_closed_form_and_printed_sign():
    a, b, k, L0 = 1.1, 1.0, 2.0, 0.7
    seg = Segment.symmetric(a=a, b=b, k=k, L0=L0)
    q = np.linspace(-1.2, 1.2, 13)
    m_ext = 0.37
    res = sg.control_law(seg, q, m_ext)
    hand = (-m_ext / (2 * k) + L0 * b * np.sin(q / 2) - (b * b - a * a) * np.sin(q)) / (
        a * np.cos(q / 2)
    )
    np.testing.assert_allclose(res.delta, hand, atol=1e-13)
    np.testing.assert_allclose(sg.control_input_symmetric(q, m_ext, a, b, k, L0), hand, atol=1e-13)
    # eq. (4): unloaded
    np.testing.assert_allclose(
        sg.control_law(seg, q).delta,
        (L0 * b * np.sin(q / 2) - (b * b - a * a) * np.sin(q)) / (a * np.cos(q / 2)),
        atol=1e-13,
    )
    # eq. (5) as printed (+M_ext/2k) leaves a residual torque of 2 M_ext: it is not an equilibrium
    printed = (m_ext / (2 * k) + L0 * b * np.sin(q / 2) - (b * b - a * a) * np.sin(q)) / (
        a * np.cos(q / 2)
    )
    resid = sg.torque(seg, q, sg.rest_lengths_from_delta(seg, printed)) + m_ext
    np.testing.assert_allclose(resid, 2 * m_ext, atol=1e-12)


def test_control_law_loaded_straight_pose_needs_nonzero_delta():
    # the paper: under load the symmetric configuration q = 0 needs Delta = -M_ext / (2 k a)
    res = sg.control_law(PAPER, 0.0, 0.22)
    assert float(res.delta) == pytest.approx(-0.22 / (2 * 1.0 * 1.1))
    # a scalar request gives Python scalars (docs/conventions.md, "Results")
    assert isinstance(res.delta, float) and isinstance(res.success, bool)


def test_control_law_statuses():
    qlim = PAPER.joint_limit
    res = sg.control_law(PAPER, [0.0, qlim, -qlim - 0.1, 0.5], [0.0, 0.0, 0.0, 5.0])
    assert res.status.tolist() == ["ok", "joint_limits", "joint_limits", "nonpositive_rest_length"]
    assert res.success.tolist() == [True, False, False, False]
    assert np.isnan(res.delta[1]) and np.isnan(res.delta[2])
    assert "joint limit" in res.summary
    assert "joint limit" in res.message[1] and res.message[0] == ""
    # the nonpositive rest length is reported with its values
    assert np.any(res.rest_lengths[3] <= 0)
    ok = sg.control_law(PAPER, 0.3)
    assert ok.success and ok.status == "ok" and ok.message == ""


def test_singular_control_for_unequal_segment():
    # dM/dDelta = k1 c1c2 sin(theta1)/L1 + k2 c1c2 sin(theta2)/L2 can vanish when theta2 < 0;
    # find its zero by bisection on the hand formula and ask the control law there.
    seg = Segment(a1=0.3, b1=1.0, a2=0.3, b2=0.5, k1=0.2, k2=3.0, L0=1.0)
    c1, c2, beta = math.hypot(0.3, 1.0), math.hypot(0.3, 0.5), seg.beta12

    def d(q):
        t1, t2 = beta + q, beta - q
        L1 = math.sqrt(c1 * c1 + c2 * c2 + 2 * c1 * c2 * math.cos(t1))
        L2 = math.sqrt(c1 * c1 + c2 * c2 + 2 * c1 * c2 * math.cos(t2))
        return 0.2 * c1 * c2 * math.sin(t1) / L1 + 3.0 * c1 * c2 * math.sin(t2) / L2

    lo, hi = beta, seg.joint_limit * 0.999
    assert d(lo) > 0 > d(hi)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if d(mid) > 0 else (lo, mid)
    res = sg.control_law(seg, lo)
    assert res.status == "singular_control"
    assert not res.success and np.isnan(res.delta)


@pytest.mark.parametrize(
    "kwargs,name",
    [
        (dict(a=-1.0), "a"),
        (dict(b=0.0), "b"),
        (dict(k=float("nan")), "k"),
        (dict(L0=float("inf")), "L0"),
    ],
)
def test_bad_parameters_raise_named_error(kwargs, name):
    with pytest.raises(DualTriangleError) as exc:
        Segment.symmetric(**kwargs)
    assert exc.value.code == "invalid_parameters"
    assert name in str(exc.value)
    assert isinstance(exc.value, ValueError)


def test_bad_inputs_raise():
    with pytest.raises(DualTriangleError, match="q"):
        sg.control_law(PAPER, float("nan"))
    with pytest.raises(DualTriangleError, match="m_ext"):
        sg.control_law(PAPER, 0.1, float("inf"))
    with pytest.raises(DualTriangleError, match="rest_lengths"):
        sg.equilibria(PAPER, (0.7, -0.1))
    with pytest.raises(DualTriangleError, match="rest_lengths"):
        sg.equilibria(PAPER, (0.7,))
    with pytest.raises(DualTriangleError):
        Segment(1, 1, 1, 1, 1, 1, "x")


def test_segment_is_frozen():
    with pytest.raises(AttributeError):
        PAPER.a1 = 2.0


def test_threshold_triple_root_is_one_equilibrium():
    # at the eq. (2) threshold K(0) = k (L0 b - 2 (b^2 - a^2)) = 1.5 - 1.5 = 0: M has a triple
    # root at q = 0 (M ~ q^3), which rounding must not split into three equilibria
    seg = Segment.symmetric(a=0.5, L0=1.5)
    res = sg.equilibria(seg, (1.5, 1.5))
    assert len(res.equilibria) == 1
    assert abs(res.equilibria[0].q) < 1e-9
    assert abs(res.equilibria[0].stiffness) < 1e-12
    # just below the threshold the pitchfork has opened: three equilibria again
    assert len(sg.equilibria(Segment.symmetric(a=0.5, L0=1.4999), (1.4999, 1.4999)).q) == 3


def test_control_law_unstable_configuration_issue_example():
    # issue 7: `control-law 0.3 --b 2` (a = 1.1, L0 = 0.7, k = 1) gave stiffness -4.04 as ok
    a, b, k, L0, q = 1.1, 2.0, 1.0, 0.7, 0.3
    seg = Segment.symmetric(a=a, b=b, k=k, L0=L0)
    res = sg.control_law(seg, q)
    # eq. (4) and K = -d/dq of eq. (3), by hand
    delta = (L0 * b * math.sin(q / 2) - (b * b - a * a) * math.sin(q)) / (a * math.cos(q / 2))
    K = (
        2
        * k
        * (
            (a * a - b * b) * math.cos(q)
            + L0 * b * math.cos(q / 2) / 2
            + delta * a * math.sin(q / 2) / 2
        )
    )
    assert K < -4.0
    assert res.status == "unstable_configuration" and not res.success and not res.stable
    # every number is kept
    assert float(res.delta) == pytest.approx(delta, abs=1e-13)
    np.testing.assert_allclose(res.rest_lengths, [L0 - delta, L0 + delta], atol=1e-13)
    assert float(res.stiffness) == pytest.approx(K, abs=1e-12)
    assert float(res.sensitivity) == pytest.approx(K / (2 * k * a * math.cos(q / 2)), abs=1e-12)
    assert "q = 0.3 rad under M_ext = 0.0 is unstable: stiffness K = -4.03" in res.message
    assert "<= 0" in res.message


def test_control_law_status_order_per_element():
    # joint_limits, singular_control, nonpositive_rest_length, unstable_configuration.
    # a/b = 0.5, L0 = 1: at q = 0, K = 2k((a^2 - b^2) + L0 b / 2) = -0.5 for any Delta (by
    # hand from eq. 3); the outer pose q = 1.5 is stable
    seg = BISTABLE
    qlim = seg.joint_limit
    res = sg.control_law(seg, [qlim, 0.0, 0.0, 1.5], [0.0, 2.0, 0.0, 0.0])
    assert res.status.tolist() == [
        "joint_limits",
        "nonpositive_rest_length",  # K < 0 there too: the rest length comes first
        "unstable_configuration",
        "ok",
    ]
    np.testing.assert_allclose(res.stiffness[1:3], -0.5, atol=1e-12)
    assert np.any(res.rest_lengths[1] <= 0) and res.stiffness[3] > 0
    assert res.success.tolist() == [False, False, False, True]
    assert np.all(np.isfinite(res.delta[1:])) and np.all(np.isfinite(res.sensitivity[1:]))
    assert "joint limit" in res.summary
    only = sg.control_law(seg, [0.0, 1.5])
    assert only.status.tolist() == ["unstable_configuration", "ok"]
    assert "is unstable: stiffness K = -0.5" in only.summary


def test_control_law_external_torque_range():
    with pytest.raises(DualTriangleError) as exc:
        sg.control_law(PAPER, 0.1, 1e300)
    assert exc.value.code == "invalid_parameters" and "m_ext" in str(exc.value)
    with pytest.raises(DualTriangleError, match="m_ext"):
        sg.control_law(PAPER, [0.1, 0.2], [0.0, 1e-7])  # |M_ext| / (k b^2) below 1e-6
    # relative to the segment's own k b^2: b = 10, k = 3 gives k b^2 = 300
    seg = Segment.symmetric(a=11.0, b=10.0, k=3.0, L0=7.0)
    res = sg.control_law(seg, 0.1, 3e-4)  # 1e-6 k b^2: accepted (end of the range)
    assert res.status == "ok"
    ref = sg.control_law(PAPER, 0.1, 1e-6)  # the same arm in units of b and k
    assert float(res.delta) == pytest.approx(10 * float(ref.delta), rel=1e-12)
    with pytest.raises(DualTriangleError, match="m_ext"):
        sg.control_law(seg, 0.1, 1e-4)
