"""Spring lengths, torque and stiffness near the joint limits against a 60-digit mpmath
reference built from the corner coordinates (no law of cosines, no joint limit), for equal,
almost equal and clearly unequal triangles (issue 7, "exact at the edges")."""

import math

import mpmath as mp
import numpy as np
import pytest
from helpers import FIVE

from dualtriangle import Segment
from dualtriangle import segment as sg

DPS = 60

SEGMENTS = {
    "equal": Segment.symmetric(L0=2.5),
    # the issue's arm: c1, c2 differ by one ulp (1.6e-16 relative)
    "one_ulp": Segment(a1=1.1, b1=1, a2=1.1000000000000003, b2=1, k1=1, k2=1, L0=2.5),
    "1e-6": Segment(a1=1.1, b1=1, a2=1.1 * (1 + 1e-6), b2=1, k1=1, k2=1.3, L0=2.5),
    # c1 = c2 = 5 exactly with different triangles: the exact equal-triangle branch
    "equal_c": Segment(a1=3.0, b1=4.0, a2=4.0, b2=3.0, k1=1.0, k2=1.3, L0=2.5),
    "unequal": FIVE,
}


def mp_reference(seg, q, rest):
    """L1, L2, g1, g2, M, K, dM/dDelta, dK/dDelta at q from the corner coordinates."""
    with mp.workdps(DPS):
        a1, b1, a2, b2, k1, k2 = (
            mp.mpf(v) for v in (seg.a1, seg.b1, seg.a2, seg.b2, seg.k1, seg.k2)
        )
        r1, r2 = mp.mpf(rest[0]), mp.mpf(rest[1])

        def lengths(x):
            # spring 1: (0, a1) to O + R(x)(b2, a2); spring 2: (0, -a1) to O + R(x)(b2, -a2)
            c, s = mp.cos(x), mp.sin(x)
            L1 = mp.hypot(b1 + b2 * c - a2 * s, -a1 + b2 * s + a2 * c)
            L2 = mp.hypot(b1 + b2 * c + a2 * s, a1 + b2 * s - a2 * c)
            return L1, L2

        def energy(x, delta=0):
            L1, L2 = lengths(x)
            return (k1 * (L1 - (r1 - delta)) ** 2 + k2 * (L2 - (r2 + delta)) ** 2) / 2

        x = mp.mpf(q)
        L1, L2 = lengths(x)
        # theta_1 = beta12 + q, theta_2 = beta12 - q: g_i = -dL_i/dtheta_i
        g1 = -mp.diff(lambda t: lengths(t)[0], x)
        g2 = mp.diff(lambda t: lengths(t)[1], x)
        M = -mp.diff(energy, x)
        K = mp.diff(energy, x, 2)
        dK = mp.diff(lambda dd: mp.diff(lambda t: energy(t, dd), x, 2), 0)
        return {
            "L1": L1,
            "L2": L2,
            "g1": g1,
            "g2": g2,
            "M": M,
            "K": K,
            "dM": k1 * g1 + k2 * g2,
            "dK": dK,
        }


def ours(seg, q, rest):
    L = sg.spring_lengths(seg, q)
    dM = float(sg.torque_delta_derivative(seg, q))
    return {
        "L1": float(L[0]),
        "L2": float(L[1]),
        "M": float(sg.torque(seg, q, rest)),
        "K": float(sg.stiffness(seg, q, rest)),
        "dM": dM,
        "dK": float(sg.stiffness_delta_derivative(seg, q)),
    }


def rel(x, ref):
    return abs(float((mp.mpf(x) - ref) / ref))


def edge_angles(seg):
    """Angles from 3e-8 rad to the last float before each limit."""
    ql = seg.joint_limit
    out = []
    for sign in (+1.0, -1.0):
        for dq in (3e-8, 1e-10, 1e-12, 1e-14, 4e-16 * ql):
            out.append(sign * (ql - dq))
        out.append(sign * np.nextafter(ql, 0.0))
    return out


@pytest.mark.parametrize("name", sorted(SEGMENTS))
def test_spring_quantities_keep_full_relative_precision_at_the_limits(name):
    seg = SEGMENTS[name]
    rest = (0.7, 0.9)
    for q in edge_angles(seg):
        ref = mp_reference(seg, q, rest)
        got = ours(seg, q, rest)
        for key in ("L1", "L2", "dM", "dK"):
            assert rel(got[key], ref[key]) < 8e-15, (name, q, key, got[key], ref[key])
        # M and K add two springs: relative to the sum of the springs' magnitudes. Here the
        # springs near the fold dominate, so this is also relative to the value itself.
        assert rel(got["M"], ref["M"]) < 8e-15, (name, q, "M")
        assert rel(got["K"], ref["K"]) < 8e-15, (name, q, "K")


@pytest.mark.parametrize("name", sorted(SEGMENTS))
def test_spring_quantities_inside_the_range(name):
    seg = SEGMENTS[name]
    rng = np.random.default_rng(7)
    for q in rng.uniform(-0.98, 0.98, 12) * seg.joint_limit:
        rest = tuple(rng.uniform(0.2, 2.0, 2))
        ref = mp_reference(seg, q, rest)
        got = ours(seg, q, rest)
        for key in ("L1", "L2", "dM"):
            assert rel(got[key], ref[key]) < 1e-14, (name, q, key)
        # M and K can cancel between the springs and against the rest lengths: absolute,
        # in units of k c1 c2 (the size of each term)
        unit = (seg.k1 + seg.k2) * seg.c1 * seg.c2
        for key in ("M", "K", "dK"):
            assert abs(float(mp.mpf(got[key]) - ref[key])) < 1e-14 * unit, (name, q, key)


@pytest.mark.parametrize("name", sorted(SEGMENTS))
def test_fold_distances_are_exact_geometry(name):
    seg = SEGMENTS[name]
    with mp.workdps(DPS):
        qlim = (
            mp.pi
            - mp.atan(mp.mpf(seg.a1) / mp.mpf(seg.b1))
            - mp.atan(mp.mpf(seg.a2) / mp.mpf(seg.b2))
        )
        # the float joint limit is within a few ulps of the exact one
        assert abs(float(qlim - mp.mpf(seg.joint_limit))) < 4 * math.ulp(seg.joint_limit)
        for q in [*edge_angles(seg), 0.0, 0.3, -1.0]:
            d = sg.fold_distances(seg, q)
            assert rel(d[0], qlim - mp.mpf(q)) < 4e-16
            assert rel(d[1], qlim + mp.mpf(q)) < 4e-16


def test_issue_control_law_at_the_limit_of_almost_equal_triangles():
    # issue 7: status ok with Delta = NaN; 3e-8 rad from the limit Delta was off by 8.9e-3 b
    seg = SEGMENTS["one_ulp"]
    for q in (1.4756301202409, seg.joint_limit - 3e-8, -seg.joint_limit + 3e-8):
        res = sg.control_law(seg, q)
        ref = mp_reference(seg, q, (seg.L0, seg.L0))
        delta = -ref["M"] / ref["dM"]  # M is affine in Delta: M(Delta) = M(0) + Delta dM
        assert res.status in ("ok", "unstable_configuration")
        assert math.isfinite(float(res.delta))
        assert rel(float(res.delta), delta) < 1e-14, (q, float(res.delta), delta)
        # and the configuration produced is an equilibrium to rounding
        resid = float(sg.torque(seg, q, res.rest_lengths))
        assert abs(resid) < 1e-14 * (seg.k1 + seg.k2) * seg.c1 * seg.c2


def test_equal_triangle_branch_matches_its_closed_form_to_the_limit():
    # eq. (3) with Delta = 0 and its q-derivative for the symmetric segment, written in the
    # half angle (no cancellation either): L = 2c sin(d/2), c^2 sin(theta)/L = c cos(d/2)
    seg = SEGMENTS["equal"]
    a, b, k, L0 = seg.a1, seg.b1, seg.k1, seg.L0
    for q in edge_angles(seg):
        ref = mp_reference(seg, q, (L0, L0))
        with mp.workdps(DPS):
            x = mp.mpf(q)
            eq3 = 2 * k * ((b * b - a * a) * mp.sin(x) - L0 * b * mp.sin(x / 2))
        assert rel(float(sg.torque(seg, q, (L0, L0))), eq3) < 8e-15
        assert rel(float(sg.torque(seg, q, (L0, L0))), ref["M"]) < 8e-15
