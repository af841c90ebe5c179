"""Kinematics of the chain (eq. 6-9): FK, Jacobian, Hessian, triangle corners, closed-form IK.

Reference values are computed independently: eq. (6) and eq. (9) written out as printed,
central finite differences, distances between drawn corners, and forward kinematics of the
closed-form inverse.
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers import mixed_arm

import dualtriangle as dt
from dualtriangle import Manipulator, segment
from dualtriangle import kinematics as kin
from dualtriangle.errors import DualTriangleError

RNG = np.random.default_rng(20240611)


def paper_arm():
    return Manipulator.symmetric()


ARMS = [paper_arm(), Manipulator.symmetric(1), Manipulator.symmetric(2), mixed_arm(3), mixed_arm(5)]


def random_q(arm, shape=()):
    return RNG.uniform(-1.0, 1.0, (*shape, arm.n)) * arm.joint_limits * 0.95


# --------------------------------------------------------------------------------------
# forward kinematics


def test_fk_matches_eq6_as_printed():
    arm = paper_arm()
    b = 1.0
    q = random_q(arm, (50,))
    q1, q2, q3 = q.T
    x = b + 2 * b * np.cos(q1) + 2 * b * np.cos(q1 + q2) + b * np.cos(q1 + q2 + q3)
    y = 2 * b * np.sin(q1) + 2 * b * np.sin(q1 + q2) + b * np.sin(q1 + q2 + q3)
    np.testing.assert_allclose(kin.endpoint(arm, q), np.stack([x, y], -1), atol=1e-14)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 6])
def test_straight_pose_endpoint_is_2nb(n):
    for b in (1.0, 1.7):
        arm = Manipulator.symmetric(n, a=1.1 * b, b=b, L0=0.7 * b)
        np.testing.assert_allclose(
            kin.endpoint(arm, arm.straight_pose()), [2 * n * b, 0.0], atol=1e-14
        )


@pytest.mark.parametrize("arm", ARMS, ids=lambda a: f"n{a.n}")
def test_joint_positions_links_and_endpoint(arm):
    q = random_q(arm, (7,))
    P = kin.joint_positions(arm, q)
    assert P.shape == (7, arm.n, 2)
    np.testing.assert_allclose(P[:, 0], np.broadcast_to([arm.segments[0].b1, 0.0], (7, 2)))
    # distances between consecutive joints are the rigid link lengths b2(i) + b1(i+1)
    seg = arm.segments
    for i in range(arm.n - 1):
        li = seg[i].b2 + seg[i + 1].b1
        np.testing.assert_allclose(np.linalg.norm(P[:, i + 1] - P[:, i], axis=-1), li)
    # end-point: b2(n) beyond the last joint along phi_n
    phi = q.sum(-1)
    ep = P[:, -1] + seg[-1].b2 * np.stack([np.cos(phi), np.sin(phi)], -1)
    np.testing.assert_allclose(kin.endpoint(arm, q), ep, atol=1e-14)


# --------------------------------------------------------------------------------------
# Jacobian and Hessian vs finite differences


def test_jacobian_matches_eq9_as_printed():
    arm = paper_arm()
    b = 1.0
    q = random_q(arm, (20,))
    s1, s12, s123 = np.sin(q[:, 0]), np.sin(q[:, :2].sum(1)), np.sin(q.sum(1))
    c1, c12, c123 = np.cos(q[:, 0]), np.cos(q[:, :2].sum(1)), np.cos(q.sum(1))
    J = np.empty((20, 2, 3))
    J[:, 0] = np.stack(
        [-2 * b * s1 - 2 * b * s12 - b * s123, -2 * b * s12 - b * s123, -b * s123], 1
    )
    J[:, 1] = np.stack([2 * b * c1 + 2 * b * c12 + b * c123, 2 * b * c12 + b * c123, b * c123], 1)
    np.testing.assert_allclose(kin.jacobian(arm, q), J, atol=1e-14)


@pytest.mark.parametrize("arm", ARMS, ids=lambda a: f"n{a.n}")
def test_jacobian_vs_finite_differences(arm):
    h = 1e-6
    for q in random_q(arm, (5,)):
        J = kin.jacobian(arm, q)
        assert J.shape == (2, arm.n)
        for i in range(arm.n):
            e = np.zeros(arm.n)
            e[i] = h
            fd = (kin.endpoint(arm, q + e) - kin.endpoint(arm, q - e)) / (2 * h)
            np.testing.assert_allclose(J[:, i], fd, atol=1e-8)


@pytest.mark.parametrize("arm", ARMS, ids=lambda a: f"n{a.n}")
def test_endpoint_hessian_vs_finite_differences(arm):
    h = 1e-6
    for q in random_q(arm, (4,)):
        H = kin.endpoint_hessian(arm, q)
        assert H.shape == (2, arm.n, arm.n)
        np.testing.assert_allclose(H, np.swapaxes(H, -1, -2), atol=0)
        for b in range(arm.n):
            e = np.zeros(arm.n)
            e[b] = h
            fd = (kin.jacobian(arm, q + e) - kin.jacobian(arm, q - e)) / (2 * h)  # (2, n): a
            np.testing.assert_allclose(H[:, :, b], fd, atol=1e-8)


def test_batch_shapes_broadcast():
    arm = mixed_arm(3)
    q = random_q(arm, (4, 5))
    assert kin.endpoint(arm, q).shape == (4, 5, 2)
    assert kin.jacobian(arm, q).shape == (4, 5, 2, 3)
    assert kin.endpoint_hessian(arm, q).shape == (4, 5, 2, 3, 3)
    assert kin.triangle_corners(arm, q).shape == (4, 5, 3, 2, 3, 2)
    assert kin.spring_attachment_points(arm, q).shape == (4, 5, 3, 2, 2, 2)
    np.testing.assert_allclose(kin.endpoint(arm, q)[2, 3], kin.endpoint(arm, q[2, 3]))


# --------------------------------------------------------------------------------------
# triangle corners and springs


@pytest.mark.parametrize("arm", ARMS, ids=lambda a: f"n{a.n}")
def test_spring_lengths_from_corners_equal_segment_model(arm):
    q = random_q(arm, (9,))
    C = kin.triangle_corners(arm, q)  # (..., n, 2, 3, 2)
    ends = kin.spring_attachment_points(arm, q)  # (..., n, 2, 2, 2)
    for i, seg in enumerate(arm.segments):
        L_model = segment.spring_lengths(seg, q[:, i])  # (9, 2)
        L1 = np.linalg.norm(C[:, i, 1, 1] - C[:, i, 0, 1], axis=-1)  # the +y corners
        L2 = np.linalg.norm(C[:, i, 1, 2] - C[:, i, 0, 2], axis=-1)  # the -y corners
        np.testing.assert_allclose(np.stack([L1, L2], -1), L_model, atol=1e-13)
        L_ends = np.linalg.norm(ends[:, i, :, 1] - ends[:, i, :, 0], axis=-1)
        np.testing.assert_allclose(L_ends, L_model, atol=1e-13)


@pytest.mark.parametrize("arm", ARMS, ids=lambda a: f"n{a.n}")
def test_triangles_are_rigid_and_shared_links(arm):
    q = random_q(arm, (6,))
    C = kin.triangle_corners(arm, q)
    P = kin.joint_positions(arm, q)
    seg = arm.segments
    for i, s in enumerate(seg):
        # apexes are the joint
        np.testing.assert_allclose(C[:, i, 0, 0], P[:, i], atol=1e-14)
        np.testing.assert_allclose(C[:, i, 1, 0], P[:, i], atol=1e-14)
        # corner distances: c1 from the apex, base 2 a
        for t, (a, c) in enumerate(((s.a1, s.c1), (s.a2, s.c2))):
            np.testing.assert_allclose(np.linalg.norm(C[:, i, t, 1] - P[:, i], axis=-1), c)
            np.testing.assert_allclose(np.linalg.norm(C[:, i, t, 2] - P[:, i], axis=-1), c)
            np.testing.assert_allclose(
                np.linalg.norm(C[:, i, t, 1] - C[:, i, t, 2], axis=-1), 2 * a
            )
        if i + 1 < arm.n:
            # distal base of segment i and proximal base of i+1 have the same midpoint
            # (one rigid link): both lie b2(i) resp. b1(i+1) along the same direction
            mid_d = 0.5 * (C[:, i, 1, 1] + C[:, i, 1, 2])
            mid_p = 0.5 * (C[:, i + 1, 0, 1] + C[:, i + 1, 0, 2])
            np.testing.assert_allclose(mid_d, mid_p, atol=1e-13)
    # base: segment 1's proximal base corners at (0, +-a1) whatever q is
    np.testing.assert_allclose(C[:, 0, 0, 1], np.broadcast_to([0.0, seg[0].a1], (6, 2)), atol=1e-14)
    np.testing.assert_allclose(
        C[:, 0, 0, 2], np.broadcast_to([0.0, -seg[0].a1], (6, 2)), atol=1e-14
    )
    # end-point: midpoint of the last distal base
    np.testing.assert_allclose(
        0.5 * (C[:, -1, 1, 1] + C[:, -1, 1, 2]), kin.endpoint(arm, q), atol=1e-13
    )


# --------------------------------------------------------------------------------------
# closed-form inverse kinematics for a given q1 (eq. 7)


@pytest.mark.parametrize("arm", [paper_arm(), mixed_arm(3)], ids=["paper", "mixed"])
def test_ik_given_q1_fk_of_ik_is_target_on_both_branches(arm):
    qs = RNG.uniform(-3.0, 3.0, (400, 3))
    T = kin.endpoint(arm, qs)
    for branch in (1, -1):
        q, res = kin.ik_given_q1(arm, T, qs[:, 0], branch)
        assert np.all(res == 0.0)
        np.testing.assert_allclose(kin.endpoint(arm, q), T, atol=1e-12)
        np.testing.assert_array_equal(q[:, 0], qs[:, 0])
        assert np.all(branch * q[:, 2] >= 0.0)
        assert np.all(np.abs(q[:, 1]) <= np.pi)
    # the branch that matches the sign of q3 recovers the configuration itself (mod 2 pi)
    br = np.where(qs[:, 2] >= 0, 1, -1)
    q, _ = kin.ik_given_q1(arm, T, qs[:, 0], br)
    d = np.angle(np.exp(1j * (q - qs)))
    np.testing.assert_allclose(d, 0.0, atol=1e-9)


def test_ik_given_q1_out_of_reach_residual():
    arm = paper_arm()
    # target at the outer boundary in direction 0: only q1 = 0 reaches it
    q, res = kin.ik_given_q1(arm, np.array([6.0, 0.0]), np.array([0.0, 0.5]), 1)
    assert res[0] == 0.0 and res[1] > 0.0
    np.testing.assert_allclose(q[0], 0.0, atol=1e-15)


def test_ik_given_q1_rejects_other_n():
    with pytest.raises(ValueError):
        kin.ik_given_q1(Manipulator.symmetric(4), [1.0, 1.0], 0.0, 1)


# --------------------------------------------------------------------------------------
# input validation: one rule for every public function (DualTriangleError naming the shape)

Q_FUNCTIONS = [
    kin.joint_positions,
    kin.endpoint,
    kin.jacobian,
    kin.endpoint_hessian,
    kin.triangle_corners,
    kin.spring_attachment_points,
]


def _invalid(fn, *args, match):
    with pytest.raises(DualTriangleError, match=match) as exc:
        fn(*args)
    assert exc.value.code == "invalid_parameters"
    return str(exc.value)


def test_issue_example_endpoint_with_two_angles_on_three_segments(paper_arm):
    msg = _invalid(
        dt.endpoint,
        paper_arm,
        [0.1, 0.2],
        match=r"q must have 3 joint angles \(one per segment\)",
    )
    assert "got shape (2,)" in msg and "[0.1, 0.2]" in msg and "(..., 3)" in msg
    assert "broadcast" not in msg


@pytest.mark.parametrize("fn", Q_FUNCTIONS, ids=lambda f: f.__name__)
@pytest.mark.parametrize(
    ("q", "shape"),
    [([0.1, 0.2], "(2,)"), (0.3, "()"), (np.zeros((4, 2)), "(4, 2)"), (np.zeros((2, 4)), "(2, 4)")],
)
def test_q_of_the_wrong_shape_is_invalid(fn, q, shape):
    msg = _invalid(fn, paper_arm(), q, match="q must have 3 joint angles")
    assert f"got shape {shape}" in msg


@pytest.mark.parametrize("fn", Q_FUNCTIONS, ids=lambda f: f.__name__)
def test_q_not_numeric_infinite_or_arm_wrong_is_invalid(fn):
    arm = mixed_arm(3)
    _invalid(fn, arm, "abc", match=r"q must be numeric joint angles \(rad\) of shape \(\.\.\., 3\)")
    _invalid(fn, arm, [[0.1, 0.2, 0.3], [0.1]], match="q must be numeric")
    # complex: refused, not cast with numpy's ComplexWarning (a RuntimeWarning, an error here)
    _invalid(fn, arm, np.array([0.1, 0.2j, 0.3]), match="q must be real")
    _invalid(fn, arm, [0.1, np.complex128(0.2), 0.3], match="q must be real")
    msg = _invalid(fn, arm, [0.1, np.inf, 0.0], match="q must be finite")
    assert "inf" in msg
    _invalid(fn, "arm", [0.1, 0.2, 0.3], match="arm must be a Manipulator, got 'arm'")
    # one joint: the message uses the singular
    _invalid(fn, Manipulator.symmetric(1), [0.1, 0.2], match=r"q must have 1 joint angle \(")


@pytest.mark.parametrize("fn", Q_FUNCTIONS, ids=lambda f: f.__name__)
def test_nan_q_is_absent_not_an_error(fn):
    # NaN is the package's "absent" value (e.g. the q of a failed IK target in a batch): it
    # propagates to NaN in that batch element only, with no RuntimeWarning (errors here)
    arm = mixed_arm(3)
    q = np.array([[0.1, -0.2, 0.3], [np.nan, 0.0, 0.0]])
    out = fn(arm, q)
    np.testing.assert_array_equal(out[0], fn(arm, q[0]))
    assert np.isnan(out[1]).any()
    # what does not depend on q stays: joint 1 and the base triangle's corners
    np.testing.assert_array_equal(out[1], np.where(np.isnan(out[1]), out[1], out[0]))
    assert np.all(np.isnan(kin.endpoint(arm, q[1])))


def test_validation_leaves_the_numbers_unchanged(unequal_arm):
    # list input, int input and float arrays give the same bits as before the checks
    arm = unequal_arm
    q = [1, 0, -1]
    x = np.array(q, dtype=float)
    for fn in Q_FUNCTIONS:
        np.testing.assert_array_equal(fn(arm, q), fn(arm, x))
    # eq. (6) at q = (1, 0, -1) for the straight-sum form, written out
    l = arm.link_lengths
    phi = np.cumsum(x)
    ref = [arm.base_offset + np.sum(l * np.cos(phi)), np.sum(l * np.sin(phi))]
    np.testing.assert_allclose(kin.endpoint(arm, q), ref, rtol=0, atol=1e-15)


def test_ik_given_q1_rejects_bad_input_naming_it(paper_arm):
    arm = paper_arm
    msg = _invalid(
        kin.ik_given_q1, Manipulator.symmetric(4), [1.0, 1.0], 0.0, 1, match="3-segment arm"
    )
    assert "got 4 segments" in msg
    _invalid(kin.ik_given_q1, None, [1.0, 1.0], 0.0, 1, match="arm must be a Manipulator")
    msg = _invalid(kin.ik_given_q1, arm, [1.0, 1.0, 1.0], 0.0, 1, match=r"trailing shape \(2,\)")
    assert "got shape (3,)" in msg
    _invalid(kin.ik_given_q1, arm, 1.0, 0.0, 1, match=r"target must have trailing shape \(2,\)")
    _invalid(kin.ik_given_q1, arm, [np.nan, 1.0], 0.0, 1, match="target must be finite")
    msg = _invalid(kin.ik_given_q1, arm, [1e7, 0.0], 0.0, 1, match="accepted range")
    assert "|target|" in msg
    _invalid(kin.ik_given_q1, arm, [1.0, 1.0], np.inf, 1, match="q1 must be finite")
    _invalid(kin.ik_given_q1, arm, np.array([1.0, 1j]), 0.0, 1, match="target must be real")
    _invalid(kin.ik_given_q1, arm, [1.0, 1.0], np.array(1j), 1, match="q1 must be real")
    for br in (0, 2, 0.5, [1, 0]):
        _invalid(kin.ik_given_q1, arm, [1.0, 1.0], 0.0, br, match=r"branch must be \+1 or -1")
    msg = _invalid(
        kin.ik_given_q1, arm, np.ones((4, 2)), np.zeros(3), 1, match="must broadcast"
    )
    assert "(4,)" in msg and "(3,)" in msg


def test_ik_given_q1_broadcasts_target_q1_and_branch(paper_arm):
    arm = paper_arm
    q1 = np.linspace(-0.3, 0.3, 5)
    br = np.array([1, -1, 1, -1, 1])
    q, res = kin.ik_given_q1(arm, [4.0, 1.0], q1, br)
    assert q.shape == (5, 3) and res.shape == (5,)
    for i in range(5):
        qi, ri = kin.ik_given_q1(arm, [4.0, 1.0], q1[i], int(br[i]))
        np.testing.assert_array_equal(q[i], qi)
        assert ri == res[i]
    # every solution puts the end-point on the target (FK of IK, eq. 6)
    target = np.broadcast_to([4.0, 1.0], (5, 2))
    np.testing.assert_allclose(kin.endpoint(arm, q), target, atol=1e-12)
