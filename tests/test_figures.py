"""Figures and the drawing module: files written, artists drawn, data plotted.

Every check compares with something derived independently of the plotting code: hand
geometry, the closed forms of eq. (3)/(4) written out here, the law of cosines, finite
differences and dense scans.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from dualtriangle.errors import DualTriangleError
from dualtriangle.manipulator import Manipulator
from dualtriangle.segment import Segment, rest_lengths_from_delta, spring_lengths, torque

# the plotting modules need the optional extra "plot": without matplotlib these tests are
# skipped, not failing at collection (issue 8)
matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")

from matplotlib.figure import Figure  # noqa: E402

from dualtriangle import figures, kinematics, plots  # noqa: E402

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _eq3(q, delta, a, b, k, L0):
    # eq. (3) of the paper, written out independently of the package
    return (
        2 * k * ((b * b - a * a) * np.sin(q) - L0 * b * np.sin(q / 2) + delta * a * np.cos(q / 2))
    )


def _eq4(q, a, b, L0):
    return (L0 * b * np.sin(q / 2) - (b * b - a * a) * np.sin(q)) / (a * np.cos(q / 2))


# --------------------------------------------------------------------------------------
# the figures command


@pytest.fixture(scope="module")
def all_figures(tmp_path_factory):
    out = tmp_path_factory.mktemp("figs")
    seen = []
    paths = figures.make_figures(out, progress=seen.append)
    return out, paths, seen


DEFAULT_FILES = [
    "fig2_torque_angle.png",
    "fig3_control_law.png",
    "fig4_manipulator.png",
    "fig5_redundancy.png",
    "fig6_control_inputs.png",
    "fig6_control_inputs_caption_params.png",
]


def test_make_figures_writes_valid_pngs(all_figures):
    out, paths, seen = all_figures
    assert seen == paths  # the paper's arm: no notes, only the files
    names = [p.name for p in paths]
    assert names == DEFAULT_FILES
    for n in (2, 3, 4, 5, 6):
        assert any(name.startswith(f"fig{n}_") for name in names), names
    assert sorted(p.name for p in out.iterdir()) == sorted(names)
    import matplotlib.image as mpimg

    for p in paths:
        data = p.read_bytes()
        assert data[:8] == PNG_SIGNATURE, p
        assert len(data) > 20_000, p
        img = mpimg.imread(p)
        assert img.ndim == 3 and img.shape[0] > 400 and img.shape[1] > 800, (p, img.shape)
        # something was drawn: far from a blank page
        assert float(img[..., :3].std()) > 0.05, p


def test_make_figures_selection(tmp_path):
    p = figures.make_figures(tmp_path / "a", which=["fig2", 4])
    assert [x.name[:5] for x in p] == ["fig2_", "fig4_"]
    assert sorted(x.name for x in (tmp_path / "a").iterdir()) == sorted(x.name for x in p)
    with pytest.raises(DualTriangleError) as e:
        figures.make_figures(tmp_path / "b", which=["fig9"])
    assert e.value.code == "invalid_parameters" and "fig9" in e.value.message
    assert not (tmp_path / "b").exists()
    with pytest.raises(DualTriangleError):
        figures.fig6(tmp_path / "c.png", params="figure")
    # each figure function also works on its own
    assert figures.fig4(tmp_path / "d" / "fig4.png").read_bytes()[:8] == PNG_SIGNATURE


def test_number_selects_both_fig6_versions():
    assert figures._select(6) == ["fig6", "fig6_caption"]
    assert figures._select("fig6") == ["fig6"]


# --------------------------------------------------------------------------------------
# drawing module


def _arm_asym():
    segs = (
        Segment(a1=0.8, b1=1.2, a2=1.0, b2=0.9, k1=1.0, k2=2.0, L0=1.0),
        Segment.symmetric(a=1.1, b=1.0, k=1.0, L0=0.7),
        Segment(a1=0.6, b1=0.7, a2=0.5, b2=1.3, k1=1.0, k2=1.0, L0=0.9),
        Segment.symmetric(a=0.5, b=0.8, k=1.0, L0=1.2),
    )
    return Manipulator(segments=segs)


@pytest.mark.parametrize("n", [1, 3, 5])
def test_draw_manipulator_counts_artists(n):
    arm = Manipulator.symmetric(n_segments=n)
    fig = Figure()
    ax = fig.subplots()
    q = np.linspace(-0.4, 0.5, n)
    art = plots.draw_manipulator(ax, arm, q)
    assert len(art.triangles) == 2 * n
    assert len(art.springs) == 2 * n
    # patches: 2n triangles + the hatched ground; lines: 2n springs, ground, joints, end-point
    assert len(ax.patches) == 2 * n + 1
    assert len(ax.lines) == 2 * n + 3
    assert len(art.joints.get_xdata()) == n
    assert art.base[0].get_hatch() == "///"
    fig2 = Figure()
    ax2 = fig2.subplots()
    art2 = plots.draw_manipulator(ax2, arm, q, springs=False, base=False)
    assert len(art2.springs) == 0 and len(ax2.lines) == 2 and len(ax2.patches) == 2 * n


def test_draw_straight_pose_geometry_by_hand():
    a, b = 1.1, 1.0
    arm = Manipulator.symmetric(3, a=a, b=b)
    fig = Figure()
    ax = fig.subplots()
    art = plots.draw_manipulator(ax, arm, np.zeros(3))
    for i in range(3):
        x = (2 * i + 1) * b  # joint i+1 at x = b, 3b, 5b
        prox = np.array([[x, 0], [x - b, a], [x - b, -a]])
        dist = np.array([[x, 0], [x + b, a], [x + b, -a]])
        np.testing.assert_allclose(art.triangles[2 * i].get_xy()[:3], prox, atol=1e-14)
        np.testing.assert_allclose(art.triangles[2 * i + 1].get_xy()[:3], dist, atol=1e-14)
        for s, y in ((0, a), (1, -a)):
            xy = np.column_stack(art.springs[2 * i + s].get_data())
            np.testing.assert_allclose(xy[0], [x - b, y], atol=1e-14)
            np.testing.assert_allclose(xy[-1], [x + b, y], atol=1e-14)
    np.testing.assert_allclose(np.column_stack(art.endpoint.get_data())[0], [6 * b, 0], atol=1e-14)


def test_drawn_springs_have_the_spring_lengths():
    # the drawn attachment points must be the spring lengths of the segment model (law of
    # cosines), for unequal segments and a bent pose
    arm = _arm_asym()
    q = np.array([0.3, -0.6, 0.45, 0.2])
    fig = Figure()
    ax = fig.subplots()
    art = plots.draw_manipulator(ax, arm, q)
    for i, seg in enumerate(arm.segments):
        L = spring_lengths(seg, q[i])
        for s in range(2):
            xy = np.column_stack(art.springs[2 * i + s].get_data())
            assert math.isclose(np.hypot(*(xy[-1] - xy[0])), L[s], rel_tol=1e-12)
            # the zig-zag stays in a slender band around the straight line between its ends
            u = (xy[-1] - xy[0]) / L[s]
            off = np.abs((xy - xy[0]) @ np.array([-u[1], u[0]]))
            assert off.max() <= 0.07 * 0.7 + 1e-12
        # the triangles share the joint: both apexes at joint i
        P = kinematics.joint_positions(arm, q)[i]
        np.testing.assert_allclose(art.triangles[2 * i].get_xy()[0], P, atol=1e-14)
        np.testing.assert_allclose(art.triangles[2 * i + 1].get_xy()[0], P, atol=1e-14)


def test_triangles_are_to_scale():
    # each drawn triangle has the segment's base 2a and height b, whatever the pose
    arm = _arm_asym()
    q = np.array([-0.7, 0.9, -0.2, 0.6])
    fig = Figure()
    ax = fig.subplots()
    art = plots.draw_manipulator(ax, arm, q)
    for i, seg in enumerate(arm.segments):
        for t, (a, b) in enumerate(((seg.a1, seg.b1), (seg.a2, seg.b2))):
            apex, c1, c2 = art.triangles[2 * i + t].get_xy()[:3]
            assert math.isclose(np.hypot(*(c1 - c2)), 2 * a, rel_tol=1e-12)
            assert math.isclose(np.hypot(*(apex - (c1 + c2) / 2)), b, rel_tol=1e-12)
    assert ax.get_aspect() == 1.0


def test_zigzag_ends_and_degenerate():
    xy = plots.zigzag([0, 0], [3, 4], coils=4, amplitude=0.1)
    np.testing.assert_allclose(xy[0], [0, 0])
    np.testing.assert_allclose(xy[-1], [3, 4])
    assert len(xy) == 2 * 4 + 3
    z = plots.zigzag([1, 2], [1, 2])
    assert np.all(z == [1, 2])


def test_draw_manipulator_rejects_bad_q():
    arm = Manipulator.symmetric(3)
    ax = Figure().subplots()
    with pytest.raises(DualTriangleError):
        plots.draw_manipulator(ax, arm, [0.1, 0.2])
    with pytest.raises(DualTriangleError):
        plots.draw_manipulator(ax, arm, [0.1, np.nan, 0.0])


def _invalid(fn, *args, match, **kwargs):
    with pytest.raises(DualTriangleError, match=match) as exc:
        fn(*args, **kwargs)
    assert exc.value.code == "invalid_parameters"
    return str(exc.value)


def test_draw_manipulator_names_the_expected_shape_of_q():
    arm = Manipulator.symmetric(3)
    ax = Figure().subplots()
    msg = _invalid(
        plots.draw_manipulator, ax, arm, [0.1, 0.2], match=r"q must have 3 joint angles \("
    )
    assert "got shape (2,)" in msg and "broadcast" not in msg
    msg = _invalid(plots.draw_manipulator, ax, arm, np.zeros((2, 3)), match="one configuration")
    assert "shape (3,)" in msg and "(2, 3)" in msg
    _invalid(plots.draw_manipulator, ax, arm, [0.1, np.nan, 0.0], match="q must be finite")
    _invalid(plots.draw_manipulator, ax, arm, [0.1, np.inf, 0.0], match="q must be finite")
    _invalid(plots.draw_manipulator, ax, arm, "abc", match="q must be numeric")
    _invalid(plots.draw_manipulator, ax, "arm", [0.0] * 3, match="arm must be a Manipulator")
    _invalid(plots.draw_manipulator, "ax", arm, [0.0] * 3, match="ax must be a matplotlib Axes")
    # nothing is drawn before the checks have passed
    assert not ax.patches and not ax.lines


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"spring_style": "curly"}, "spring_style must be 'zigzag' or 'line', got 'curly'"),
        ({"color": "notacolour"}, "color must be a matplotlib colour"),
        ({"spring_color": 3}, "spring_color must be a matplotlib colour"),
        ({"endpoint_color": None}, "endpoint_color must be a matplotlib colour"),
        ({"alpha": 1.5}, r"alpha must lie within \[0, 1\], got 1.5"),
        ({"alpha": "0.5"}, "alpha must be a finite number"),
        ({"coils": -1}, "coils must be an integer >= 0, got -1"),
        ({"coils": 2.5}, "coils must be an integer >= 0, got 2.5"),
        ({"springs": "yes"}, "springs must be True or False, got 'yes'"),
        ({"base": 1}, "base must be True or False"),
        ({"joints": None}, "joints must be True or False"),
        ({"endpoint": 0}, "endpoint must be True or False"),
        ({"equal_aspect": "no"}, "equal_aspect must be True or False"),
        ({"label": 3}, "label must be a str or None, got 3"),
        ({"zorder": np.nan}, "zorder must be a finite number"),
    ],
)
def test_draw_manipulator_rejects_bad_options_naming_them(kwargs, match):
    arm = Manipulator.symmetric(3)
    ax = Figure().subplots()
    _invalid(plots.draw_manipulator, ax, arm, np.zeros(3), match=match, **kwargs)
    assert not ax.patches and not ax.lines


def test_draw_manipulator_accepts_what_the_figures_pass():
    # "none" (fig5's outline), numpy bools and ints, RGB tuples, alpha at both ends
    arm = Manipulator.symmetric(3)
    ax = Figure().subplots()
    art = plots.draw_manipulator(
        ax,
        arm,
        [0.1, 0.2, 0.3],
        color="none",
        springs=np.bool_(True),
        base=np.int64(0) == 0,
        alpha=0.0,
        coils=np.int64(3),
        spring_color=(0.1, 0.2, 0.3),
        zorder=np.float64(4),
    )
    assert len(art.springs) == 6 and len(art.base) == 2
    # coils = 3: 2 * 3 + 3 vertices per spring
    assert len(art.springs[0].get_xdata()) == 9
    plots.draw_manipulator(ax, arm, [0.0, 0.0, 0.0], alpha=1.0, spring_style="line")


def test_zigzag_draw_ground_segment_color_reject_bad_input():
    msg = _invalid(plots.zigzag, [0, 0, 0], [1, 1], match=r"p0 must be one point \(x, y\)")
    assert "shape (2,)" in msg and "(3,)" in msg
    _invalid(plots.zigzag, [0, 0], [[1, 1], [2, 2]], match="p1 must be one point")
    _invalid(plots.zigzag, [0, 0], [1, np.nan], match="p1 must be finite")
    _invalid(plots.zigzag, [0, 0], 1.0, match=r"p1 must be one point .* got shape \(\)")
    _invalid(plots.zigzag, [0, "a"], [1, 1], match="p0 must be numeric")
    _invalid(plots.zigzag, np.array([0, 1j]), [1, 1], match="p0 must be real")
    ax = Figure().subplots()
    arm = Manipulator.symmetric(3)
    _invalid(plots.draw_manipulator, ax, arm, np.zeros(3, complex), match="q must be real")
    _invalid(plots.zigzag, [0, 0], [1, 1], coils=True, match="coils must be an integer")
    _invalid(plots.zigzag, [0, 0], [1, 1], amplitude=-0.1, match="amplitude must lie within")
    _invalid(plots.zigzag, [0, 0], [1, 1], lead=0.5, match=r"lead must lie within \[0, 0.5\)")
    ax = Figure().subplots()
    _invalid(plots.draw_ground, ax, 0.0, match="half_height must be a positive finite number")
    _invalid(plots.draw_ground, ax, 1.0, depth=-1.0, match="depth must be a positive")
    _invalid(plots.draw_ground, ax, 1.0, zorder=np.inf, match="zorder must be a finite")
    _invalid(plots.draw_ground, None, 1.0, match="ax must be a matplotlib Axes, got None")
    assert not ax.patches and not ax.lines
    for bad in (-1, 1.0, True, "0"):
        _invalid(plots.segment_color, bad, match="i must be an integer >= 0")
    n = len(plots.SEGMENT_COLORS)
    assert plots.segment_color(np.int64(n + 1)) == plots.SEGMENT_COLORS[1]


# --------------------------------------------------------------------------------------
# data plotted in the figures


def test_fig2_equilibria_are_zeros_of_M_with_the_right_stability():
    b, k = 1.0, 1.0
    for a, L0s in ((0.5, [0.5, 1.0, 1.25, 2.0, 2.5]), (1.1, [0.2, 0.7, 1.0, 1.5, 2.0])):
        lim = math.pi - 2 * math.atan(a / b)
        for c in figures.torque_curves(a, L0s, b=b, k=k):
            L0 = c["L0"]
            # plotted curve is eq. (3) with Delta = 0
            np.testing.assert_allclose(c["M"], _eq3(c["q"], 0.0, a, b, k, L0), atol=1e-12)
            assert np.all(np.abs(c["q"]) < lim)
            for qe, st in zip(c["eq_q"], c["eq_stable"], strict=True):
                assert abs(_eq3(qe, 0.0, a, b, k, L0)) < 1e-10
                h = 1e-6
                K_fd = -(_eq3(qe + h, 0.0, a, b, k, L0) - _eq3(qe - h, 0.0, a, b, k, L0)) / (2 * h)
                assert st == (K_fd > 0)
            # none missed: sign changes of M on a dense grid that avoids q = 0 (simple roots)
            g = np.linspace(-lim, lim, 20000)[1:-1]
            M = _eq3(g, 0.0, a, b, k, L0)
            assert len(c["eq_q"]) == int(np.sum(np.sign(M[:-1]) * np.sign(M[1:]) < 0))
            # hand value of the nontrivial roots: cos(q/2) = L0 b / (2 (b^2 - a^2))
            x = L0 * b / (2 * (b * b - a * a))
            nontrivial = 0 < x < 1 and 2 * math.acos(x) < lim
            hand = [0.0] + ([-2 * math.acos(x), 2 * math.acos(x)] if nontrivial else [])
            np.testing.assert_allclose(np.sort(c["eq_q"]), np.sort(hand), atol=1e-9)
            # q = 0 is stable exactly when eq. (2) holds
            i0 = int(np.argmin(np.abs(c["eq_q"])))
            assert bool(c["eq_stable"][i0]) == (L0 > 2 * b * (1 - (a / b) ** 2)) == c["monotonic"]


def test_fig2_two_mode_curves_occur_only_for_small_a():
    # for a/b = 0.5 and L0 = 1 there are three equilibria, two stable; for a/b = 1.1 one
    (c,) = figures.torque_curves(0.5, [1.0])
    assert list(c["eq_stable"]) == [True, False, True]
    for c in figures.torque_curves(1.1, [0.2, 0.7, 3.0]):
        assert len(c["eq_q"]) == 1 and c["eq_stable"][0]
        assert np.all(np.diff(c["M"]) < 0)  # monotonic


def test_fig3_control_law_data():
    a, b, k = 1.1, 1.0, 1.0
    for c in figures.control_law_curves(a, [0.3, 0.7, 1.5], b=b, k=k):
        q, L0 = c["q"], c["L0"]
        np.testing.assert_allclose(c["delta"], _eq4(q, a, b, L0), atol=1e-12)
        # the segment is in equilibrium at q with these rest lengths (eq. 3)
        assert np.max(np.abs(_eq3(q, c["delta"], a, b, k, L0))) < 1e-12
        # sensitivity = dDelta/dq by central differences of eq. (4)
        h = 1e-6
        fd = (_eq4(q + h, a, b, L0) - _eq4(q - h, a, b, L0)) / (2 * h)
        np.testing.assert_allclose(c["sensitivity"], fd, rtol=1e-6, atol=1e-8)
        # stiffness = -dM/dq at fixed rest lengths (finite differences of eq. 1)
        seg = Segment.symmetric(a=a, b=b, k=k, L0=L0)
        rest = rest_lengths_from_delta(seg, c["delta"])
        Kfd = -(torque(seg, q + h, rest) - torque(seg, q - h, rest)) / (2 * h)
        np.testing.assert_allclose(c["stiffness"], Kfd, rtol=1e-6, atol=1e-8)
        # drawn solid exactly where both rest lengths are positive
        np.testing.assert_array_equal(c["ok"], (L0 - c["delta"] > 0) & (L0 + c["delta"] > 0))


def test_fig5_curves_lie_on_the_solution_set_and_optima_are_global():
    from dualtriangle.redundancy import ik

    arm = Manipulator.symmetric(3)
    target = np.array(figures.FIG5_TARGET)
    q0 = np.array(figures.PAPER_Q0)
    d = figures.redundancy_curves(arm, target, q0, n_points=40001)
    for br in (1, -1):
        ok = d[br]["ok"]
        assert ok.sum() > 100
        q = d[br]["q"][ok]
        np.testing.assert_allclose(kinematics.endpoint(arm, q) - target, 0.0, atol=1e-12)
        assert np.all(np.abs(q) < arm.joint_limits)
        assert np.all(np.sign(q[:, 2]) * br >= 0)
        np.testing.assert_allclose(d[br]["sum_abs"][ok], np.abs(q - q0).sum(-1), atol=1e-15)
        assert np.all(np.isnan(d[br]["sum_abs"][~ok]))
    qs = {}
    for name, field in (("sum-abs", "sum_abs"), ("max-abs", "max_abs")):
        r = ik(arm, target, q0=q0, objective=name)
        assert r.success
        grid_min = min(np.nanmin(d[1][field]), np.nanmin(d[-1][field]))
        # the marked optimum is no worse than the dense scan and close to it
        assert r.objective_value <= grid_min + 1e-12
        assert grid_min - r.objective_value < 1e-3
        np.testing.assert_allclose(kinematics.endpoint(arm, r.q), target, atol=1e-12)
        qs[name] = np.asarray(r.q)
    # the chosen target shows the difference between the objectives
    assert np.max(np.abs(qs["sum-abs"] - qs["max-abs"])) > 0.1


def test_fig6_control_inputs_hold_the_arm_at_the_target():
    arm = Manipulator.symmetric(3, a=1.1, L0=0.7)
    F = np.array(figures.FIG6_FORCE)
    _, path = figures.fig6_path(arm, n_points=7)
    targets = np.vstack([path, [[9.0, 0.0]]])  # the last is out of reach
    for force in (np.zeros(2), F):
        m = figures.control_input_maps(arm, targets, force=force)
        assert m["success"][:-1].all() and not m["success"][-1]
        assert m["status"][-1] == "unreachable" and np.all(np.isnan(m["delta"][-1]))
        q = m["q"][:-1]
        np.testing.assert_allclose(kinematics.endpoint(arm, q), path, atol=1e-9)
        # tau = gradient of F . p(q), by central differences
        h = 1e-6
        tau = np.zeros_like(q)
        for i in range(3):
            e = np.zeros(3)
            e[i] = h
            dp = kinematics.endpoint(arm, q + e) - kinematics.endpoint(arm, q - e)
            tau[:, i] = dp @ force / (2 * h)
        # each segment in equilibrium under its torque: M_i(q_i; Delta_i) + tau_i = 0 (eq. 3)
        M = _eq3(q, m["delta"][:-1], 1.1, 1.0, 1.0, 0.7)
        np.testing.assert_allclose(M + tau, 0.0, atol=1e-9)


def test_fig6_path_and_box():
    arm = Manipulator.symmetric(3)
    _, xy = figures.fig6_path(arm, n_points=5)
    R = figures.FIG6_ARC[0]
    np.testing.assert_allclose(np.hypot(xy[:, 0] - 1.0, xy[:, 1]), R)
    (x0, x1), (y0, y1) = figures.reachable_box(arm)
    # the straight pose's end-point (6, 0) and the paper's fig. 6 extent lie in the box
    assert x0 < -1.5 and x1 > 6.0 and y0 < -4.9 and y1 > 4.9
    assert x1 < 6.0 + 0.16 and max(-y0, y1) < 5.0 + 0.16


# --------------------------------------------------------------------------------------
# make_figures(arm=...): which parameters reach which figure


def _stub_figures(monkeypatch):
    """Replace the drawing functions by stubs that record their keyword arguments."""
    calls = []

    def stub(name):
        def draw(path, **kw):
            calls.append((name, kw))
            path = Path(path)
            path.write_bytes(b"stub")
            return path

        return draw

    for name in ("fig2", "fig3", "fig4", "fig5", "fig6"):
        monkeypatch.setattr(figures, name, stub(name))
    return calls


def _by_name(calls):
    out = {}
    for name, kw in calls:
        key = "fig6_caption" if kw.get("params") == "caption" else name
        out[key] = kw
    return out


def test_default_arm_is_the_papers(monkeypatch, tmp_path):
    calls = _stub_figures(monkeypatch)
    paths = figures.make_figures(tmp_path)
    assert [p.name for p in paths] == DEFAULT_FILES
    kw = _by_name(calls)
    paper = Manipulator.symmetric(3, a=1.1, b=1.0, k=1.0, L0=0.7)
    assert kw["fig2"] == {"a": 1.1, "b": 1.0, "k": 1.0, "note": ""}
    assert kw["fig3"] == {"a": 1.1, "b": 1.0, "k": 1.0, "L0": 0.7, "note": ""}
    assert kw["fig4"]["arm"] == paper and kw["fig5"]["arm"] == paper
    assert kw["fig5"]["q0"] == (-0.1, 0.1, 0.1)
    assert kw["fig6"] == {"params": "text", "arm": paper}
    assert kw["fig6_caption"] == {"params": "caption"}  # the caption's own arm


def test_uniform_arm_parameters_reach_every_figure(monkeypatch, tmp_path):
    calls = _stub_figures(monkeypatch)
    # L0 above the eq. (2) threshold 2b(1 - (a/b)^2) = 4 (1 - 0.16) = 3.36 (an arm that fails
    # it gets notes and no fig6: test_eq2_failing_arm_skips_fig6_with_a_note)
    arm = Manipulator.symmetric(3, a=0.8, b=2.0, k=3.0, L0=3.5)
    seen = []
    paths = figures.make_figures(tmp_path, arm=arm, progress=seen.append)
    assert [p.name for p in paths] == DEFAULT_FILES and seen == paths
    kw = _by_name(calls)
    assert kw["fig2"] == {"a": 0.8, "b": 2.0, "k": 3.0, "note": ""}
    assert kw["fig3"] == {"a": 0.8, "b": 2.0, "k": 3.0, "L0": 3.5, "note": ""}
    for name in ("fig4", "fig5", "fig6"):
        assert kw[name]["arm"] is arm
    assert kw["fig6_caption"] == {"params": "caption"}


def test_arm_without_three_segments_skips_fig5_and_fig6(monkeypatch, tmp_path):
    calls = _stub_figures(monkeypatch)
    arm = Manipulator.symmetric(4, a=1.0, L0=0.9)
    seen = []
    paths = figures.make_figures(tmp_path / "all", arm=arm, progress=seen.append)
    names = [p.name for p in paths]
    assert names == [DEFAULT_FILES[i] for i in (0, 1, 2, 5)]  # no fig5, no fig6 (text)
    notes = [x for x in seen if isinstance(x, str)]
    assert len(notes) == 2
    assert notes[0].startswith("fig5 skipped") and notes[1].startswith("fig6 skipped")
    assert all("3-segment" in n and "4 segments" in n for n in notes)
    assert _by_name(calls)["fig4"]["arm"] is arm
    # asked for explicitly: an error before anything is written
    for which in ([5], ["fig6"], [6], [2, 5]):
        n_calls = len(calls)
        with pytest.raises(DualTriangleError) as e:
            figures.make_figures(tmp_path / "only", which=which, arm=arm)
        assert e.value.code == "invalid_parameters" and "3-segment" in e.value.message
        assert not (tmp_path / "only").exists() and len(calls) == n_calls
    # the caption variant does not depend on the arm
    (p,) = figures.make_figures(tmp_path / "cap", which=["fig6_caption"], arm=arm)
    assert p.name == DEFAULT_FILES[5]


def test_without_progress_notes_go_to_stderr(monkeypatch, tmp_path, capsys):
    _stub_figures(monkeypatch)
    figures.make_figures(tmp_path, which=[2, 4], arm=Manipulator.symmetric(1))
    assert capsys.readouterr().err == ""
    figures.make_figures(tmp_path, arm=Manipulator.symmetric(2))
    err = capsys.readouterr().err
    assert "fig5 skipped" in err and "fig6 skipped" in err


def test_unequal_arm(monkeypatch, tmp_path):
    calls = _stub_figures(monkeypatch)
    general = Segment(a1=0.8, b1=1.2, a2=1.0, b2=0.9, k1=1.0, k2=2.0, L0=1.0)
    sym = Segment.symmetric(a=0.9, b=0.8, k=2.0, L0=0.6)
    # segment 1 symmetric: fig2/fig3 use it
    arm = Manipulator(segments=(sym, general, Segment.symmetric()))
    figures.make_figures(tmp_path / "a", arm=arm, which=[2, 3, 4, 5, 6])
    kw = _by_name(calls)
    assert kw["fig2"] == {"a": 0.9, "b": 0.8, "k": 2.0, "note": ""}
    assert kw["fig3"] == {"a": 0.9, "b": 0.8, "k": 2.0, "L0": 0.6, "note": ""}
    assert kw["fig4"]["arm"] is arm and kw["fig5"]["arm"] is arm and kw["fig6"]["arm"] is arm
    # segment 1 not symmetric: the paper's a, b, k, L0, with a note in the title and to progress
    calls.clear()
    arm = Manipulator(segments=(general, sym, sym))
    seen = []
    figures.make_figures(tmp_path / "b", arm=arm, which=[2, 3], progress=seen.append)
    kw = _by_name(calls)
    assert (kw["fig2"]["a"], kw["fig2"]["b"], kw["fig2"]["k"]) == (1.1, 1.0, 1.0)
    assert (kw["fig3"]["a"], kw["fig3"]["L0"]) == (1.1, 0.7)
    for name in ("fig2", "fig3"):
        assert "segment 1 is not symmetric" in kw[name]["note"]
    notes = [x for x in seen if isinstance(x, str)]
    assert [n.split(":")[0] for n in notes] == ["fig2", "fig3"]
    with pytest.raises(DualTriangleError):
        figures.make_figures(tmp_path / "c", arm=(sym, sym, sym))


# --------------------------------------------------------------------------------------
# arms that fail eq. (2): said in notes, no figure silently empty

# eq2_failing_arm (conftest): ``figures --a 0.5 --L0 1.0``, eq. (2) threshold
# 2b(1 - (a/b)^2) = 2 (1 - 0.25) = 1.5 > L0


def test_eq2_failing_arm_fig6_would_be_empty(eq2_failing_arm):
    # the reason fig6 is skipped: the pipeline refuses every target of such an arm, so every
    # map and the path would hold no control input at all
    _, path_xy = figures.fig6_path(eq2_failing_arm)
    (x0, x1), (y0, y1) = figures.reachable_box(eq2_failing_arm)
    grid = np.stack(np.meshgrid(np.linspace(x0, x1, 7), np.linspace(y0, y1, 7)), -1)
    for force in ((0.0, 0.0), (0.0, -0.05)):
        for T in (grid.reshape(-1, 2), path_xy):
            m = figures.control_input_maps(eq2_failing_arm, T, force=force)
            assert set(m["status"]) == {"unstable_parameters"}
            assert not m["success"].any() and np.all(np.isnan(m["delta"]))


def test_eq2_failing_arm_skips_fig6_with_a_note(monkeypatch, tmp_path, eq2_failing_arm):
    calls = _stub_figures(monkeypatch)
    seen = []
    paths = figures.make_figures(tmp_path / "all", arm=eq2_failing_arm, progress=seen.append)
    assert [p.name for p in paths] == [DEFAULT_FILES[i] for i in (0, 1, 2, 3, 5)]
    assert [x for x in seen if isinstance(x, Path)] == paths
    notes = [x for x in seen if isinstance(x, str)]
    assert [n.split(":")[0] for n in notes] == ["fig6 skipped", "fig3", "fig4"]
    skip, n3, n4 = notes
    # eq. (2), L0, the threshold 2b(1 - (a/b)^2) = 1.5 (by hand above), why it is skipped
    for text in ("eq. 2", "L0 = 1.0", "2b(1 - (a/b)^2) = 1.5", "unstable_parameters", "empty"):
        assert text in skip, (text, skip)
    for text in ("eq. (2)", "L0 = 1b", "2b(1 - (a/b)^2) = 1.5b", "K <= 0"):
        assert text in n3, (text, n3)
    assert "straight pose is an unstable equilibrium" in n4 and "L0 = 1.0 <=" in n4
    kw = _by_name(calls)
    assert "fig6" not in kw and kw["fig6_caption"] == {"params": "caption"}
    assert kw["fig3"]["note"] == n3.removeprefix("fig3: ")
    assert "eq. (2) fails" in kw["fig4"]["note"] and "1.5b" in kw["fig4"]["note"]
    assert kw["fig2"]["note"] == "" and kw["fig5"]["arm"] is eq2_failing_arm
    # asked for explicitly: an error naming eq. (2), before anything is written
    for which in (["fig6"], [6], [2, 6]):
        n_calls = len(calls)
        with pytest.raises(DualTriangleError) as e:
            figures.make_figures(tmp_path / "only", which=which, arm=eq2_failing_arm)
        assert e.value.code == "invalid_parameters"
        assert "fig6 cannot be drawn" in e.value.message and "eq. 2" in e.value.message
        assert "L0 = 1.0 <= 2b(1 - (a/b)^2) = 1.5" in e.value.message
        assert not (tmp_path / "only").exists() and len(calls) == n_calls
    # the caption variant does not use the arm
    (p,) = figures.make_figures(tmp_path / "cap", which=["fig6_caption"], arm=eq2_failing_arm)
    assert p.name == DEFAULT_FILES[5]


def test_eq2_notes_go_to_stderr_without_progress(monkeypatch, tmp_path, capsys, eq2_failing_arm):
    _stub_figures(monkeypatch)
    figures.make_figures(tmp_path, arm=eq2_failing_arm)
    err = capsys.readouterr().err
    assert "figures: fig6 skipped: segment 1 fails the monotonicity condition (eq. 2)" in err


def test_eq2_failing_general_segment_is_named(monkeypatch, tmp_path):
    # segment 2 is not symmetric (k2 = 2 k1): eq. (2) is K(0) > 0 with both rest lengths L0
    general = Segment(a1=0.5, b1=1.0, a2=0.5, b2=1.0, k1=1.0, k2=2.0, L0=1.0)
    # K(0) by hand from eq. (3)'s derivative with Delta = 0, per spring: k_i (L0 b - 2(b^2 -
    # a^2)) / 2 each, i.e. (k1 + k2)/2 (L0 b - 2 (b^2 - a^2)) = 1.5 (1 - 1.5) = -0.75 < 0
    arm = Manipulator(segments=(Segment.symmetric(), general, Segment.symmetric()))
    _stub_figures(monkeypatch)
    seen = []
    figures.make_figures(tmp_path, arm=arm, progress=seen.append)
    notes = [x for x in seen if isinstance(x, str)]
    skip = next(n for n in notes if n.startswith("fig6 skipped"))
    assert "segment 2 fails the monotonicity condition (eq. 2)" in skip
    K = float(re.search(r"K = (-?[\d.e-]+) <= 0", skip).group(1))
    assert math.isclose(K, -0.75, rel_tol=1e-12)
    # fig3 draws segment 1 (which satisfies eq. 2): no eq. (2) note for it
    assert not any(n.startswith("fig3") for n in notes)
    assert any(n.startswith("fig4") and "segment 2" in n for n in notes)


def test_fig6_direct_call_refuses_an_eq2_failing_arm(tmp_path, eq2_failing_arm):
    with pytest.raises(DualTriangleError) as e:
        figures.fig6(tmp_path / "f6.png", arm=eq2_failing_arm)
    assert e.value.code == "invalid_parameters" and "fig6 has nothing to draw" in str(e.value)
    assert "eq. 2" in str(e.value) and not (tmp_path / "f6.png").exists()


def test_fig6_with_no_acceptable_target_is_skipped_not_written_empty(tmp_path):
    # a/b = 20: q_lim = pi - 2 atan(20) < 0.1 rad, so the paper's q0 = (-0.1, 0.1, 0.1) is
    # beyond the limits and every target is joint_limits (eq. 2 holds: its threshold < 0)
    arm = Manipulator.symmetric(3, a=20.0, L0=0.7)
    assert math.pi - 2 * math.atan(20.0) < 0.1
    seen = []
    paths = figures.make_figures(tmp_path, which=["fig6"], arm=arm, progress=seen.append)
    assert paths == [] and list(tmp_path.iterdir()) == []
    (note,) = seen
    assert note.startswith("fig6 skipped: no target of its 40x40 maps or its path")
    assert f"joint_limits {2 * (40 * 40 + 61)}" in note


def test_eq2_failing_arm_real_fig3_fig4(saved_figures, tmp_path, eq2_failing_arm):
    a, b, k, L0 = 0.5, 1.0, 1.0, 1.0
    arm = eq2_failing_arm
    paths = figures.make_figures(tmp_path, which=[3, 4], arm=arm, progress=lambda x: None)
    assert [p.read_bytes()[:8] for p in paths] == [PNG_SIGNATURE] * 2
    title3 = saved_figures["fig3"]._suptitle.get_text()
    assert "fails eq. (2)" in title3 and "1.5b" in title3
    fig4 = saved_figures["fig4"]
    assert "eq. (2) fails" in fig4._suptitle.get_text()
    # the bent pose's segments have K < 0 there: marked, with K from eq. (3) by hand
    (box,) = [t for t in fig4.axes[1].texts if "held unloaded" in t.get_text()]
    rows = re.findall(r"= ([+-][\d.]+) b .*unstable: K = (-[\d.]+) k b", box.get_text())
    qb = figures.fig4_bent_pose(eq2_failing_arm)
    assert len(rows) == 3
    for (d, K), q in zip(rows, qb, strict=True):
        delta = _eq4(q, a, b, L0)
        K_hand = -2 * k * (
            (b * b - a * a) * np.cos(q)
            - L0 * b * np.cos(q / 2) / 2
            - delta * a * np.sin(q / 2) / 2
        )
        assert abs(float(d) - delta) <= 5e-4
        assert K_hand < 0 and math.isclose(float(K), K_hand, rel_tol=2e-3)


def test_paper_arm_figures_have_no_eq2_marks(saved_figures, tmp_path):
    seen = []
    figures.make_figures(tmp_path, which=[3, 4], progress=seen.append)
    assert all(isinstance(x, Path) for x in seen)
    assert "eq. (2)" not in saved_figures["fig3"]._suptitle.get_text()
    (box,) = [t for t in saved_figures["fig4"].axes[1].texts if "held unloaded" in t.get_text()]
    assert "unstable" not in box.get_text()


# --------------------------------------------------------------------------------------
# the given parameters in the drawn data (real figures, artists read back)


@pytest.fixture
def saved_figures(monkeypatch):
    """Figures saved to a file, kept for inspection (the files are still written)."""
    figs = {}
    real = Figure.savefig

    def save(fig, path, *args, **kwargs):
        figs[Path(path).name[:4]] = fig
        return real(fig, path, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", save)
    return figs


def test_fig2_fig3_plot_the_given_segment(saved_figures, tmp_path):
    a, b, k, L0 = 0.9, 1.0, 2.0, 1.2
    arm = Manipulator.symmetric(3, a=a, b=b, k=k, L0=L0)
    paths = figures.make_figures(tmp_path, which=[2, 3], arm=arm)
    assert [p.read_bytes()[:8] for p in paths] == [PNG_SIGNATURE] * 2
    # fig2, right panel: M(q) of eq. (3) with Delta = 0 for the given a and k, one per L0 (b)
    ax = saved_figures["fig2"].axes[1]
    assert "a/b = 0.9" in ax.get_title()
    curves = [ln for ln in ax.get_lines() if ln.get_label().startswith("$L^0$")]
    assert len(curves) == 5
    for ln in curves:
        L = float(re.match(r"\$L\^0\$ = ([\d.]+)b", ln.get_label()).group(1)) * b
        q = np.radians(ln.get_xdata())
        np.testing.assert_allclose(ln.get_ydata(), _eq3(q, 0.0, a, b, k, L) / k, atol=1e-12)
    # the left panel stays a/b = 0.5
    assert "a/b = 0.5" in saved_figures["fig2"].axes[0].get_title()
    # fig3, panel (a): Delta(q) of eq. (4) for the given a; the given L0 added and thicker
    ax = saved_figures["fig3"].axes[0]
    curves = [ln for ln in ax.get_lines() if ln.get_label().startswith("$L^0$")]
    Ls = [float(re.match(r"\$L\^0\$ = ([\d.]+)b", ln.get_label()).group(1)) for ln in curves]
    assert Ls == [0.3, 0.7, 1.0, 1.2, 1.5]
    for ln, L in zip(curves, Ls, strict=True):
        q = np.radians(ln.get_xdata())
        y = np.asarray(ln.get_ydata(), dtype=float)
        keep = np.isfinite(y)  # solid where both rest lengths are positive
        assert keep.sum() > 50
        np.testing.assert_allclose(y[keep], _eq4(q[keep], a, b, L), atol=1e-12)
        assert ln.get_linewidth() == (3.4 if L == L0 else 1.8)
        assert ("(this arm)" in ln.get_label()) == (L == L0)
    assert "a/b = 0.9" in saved_figures["fig3"]._suptitle.get_text()


def test_fig4_draws_the_given_arm(monkeypatch, saved_figures, tmp_path):
    drawn = []
    real = plots.draw_manipulator

    def spy(ax, arm, q, **kw):
        drawn.append((arm, np.array(q, dtype=float)))
        return real(ax, arm, q, **kw)

    monkeypatch.setattr(plots, "draw_manipulator", spy)
    arm = Manipulator(
        segments=(
            Segment.symmetric(a=1.0, b=1.0, k=1.0, L0=0.9),
            Segment(a1=0.8, b1=1.2, a2=1.0, b2=0.9, k1=1.0, k2=2.0, L0=1.0),
            Segment.symmetric(a=0.6, b=0.8, k=1.0, L0=0.7),
            Segment.symmetric(a=0.9, b=1.0, k=1.0, L0=1.1),
        )
    )
    (p,) = figures.make_figures(tmp_path, which=[4], arm=arm)
    assert p.read_bytes()[:8] == PNG_SIGNATURE
    assert [d[0] for d in drawn] == [arm, arm]
    np.testing.assert_array_equal(drawn[0][1], np.zeros(4))
    qb = drawn[1][1]
    np.testing.assert_allclose(qb, np.linspace(0.45, 0.75, 4))
    assert np.all(np.abs(qb) < arm.joint_limits)
    fig = saved_figures["fig4"]
    assert "Four-segment" in fig._suptitle.get_text()
    # the listed control inputs hold the bent pose: eq. (4) by hand for the symmetric segments,
    # zero torque with the listed rest lengths (3 decimals) for the general one
    (box,) = [t for t in fig.axes[1].texts if "held unloaded" in t.get_text()]
    rows = re.findall(r"= ([+-][\d.]+) b  \(\$L\^0\$∓Δ = ([\d.]+), ([\d.]+)\)", box.get_text())
    assert len(rows) == 4
    for (d, r1, r2), seg, q in zip(rows, arm.segments, qb, strict=True):
        if seg.is_symmetric:
            assert abs(float(d) - _eq4(q, seg.a1, seg.b1, seg.L0)) <= 5e-4
        M = torque(seg, q, [float(r1), float(r2)])
        assert abs(M) < 2e-3
    # the table of unequal segments names every segment
    (table,) = [t for t in fig.axes[0].texts if t.get_text().startswith("segment 1")]
    assert table.get_text().count("segment ") == 4 and "a1 0.8" in table.get_text()


def test_fig4_bent_pose_stays_inside_small_joint_limits():
    arm = Manipulator.symmetric(3, a=3.0, b=1.0)  # q_lim = pi - 2 atan(3) = 0.6435
    q = figures.fig4_bent_pose(arm)
    lim = math.pi - 2 * math.atan(3.0)
    np.testing.assert_allclose(q, [0.45, 0.7 * lim, 0.7 * lim])
    np.testing.assert_array_equal(figures.fig4_bent_pose(figures.PAPER_ARM), figures.FIG4_BENT)


def test_fig5_target_and_fig6_arc_scale_with_the_arm():
    np.testing.assert_array_equal(figures.fig5_target(figures.PAPER_ARM), figures.FIG5_TARGET)
    arm = Manipulator.symmetric(3, a=2.2, b=2.0, L0=1.4)  # the paper's arm, twice as large
    np.testing.assert_allclose(figures.fig5_target(arm), [10.0, 4.0], rtol=1e-15)
    _, xy = figures.fig6_path(arm, n_points=5)
    np.testing.assert_allclose(np.hypot(xy[:, 0] - 2.0, xy[:, 1]), 2 * 4.3, rtol=1e-15)


def test_fig6_text_variant_draws_the_given_arm(monkeypatch, saved_figures, tmp_path):
    used = []
    real = figures.control_input_maps

    def spy(arm, targets, **kw):
        used.append(arm)
        return real(arm, targets, **kw)

    monkeypatch.setattr(figures, "control_input_maps", spy)
    arm = Manipulator.symmetric(3, a=1.0, b=1.0, k=1.0, L0=0.9)
    figures.fig6(tmp_path / "given.png", params="text", arm=arm, grid=6)
    title = saved_figures["give"]._suptitle.get_text()
    assert "(given parameters)" in title and "a/b = 1, $L^0$/b = 0.9" in title
    assert used and all(u is arm for u in used)
    # the paper's shape at another scale is still the paper's figure, in units of b; the
    # caption variant ignores the arm (what would be drawn is recorded, not drawn)
    one = []
    monkeypatch.setattr(figures, "_fig6_one", lambda path, arm, **kw: one.append((arm, kw)))
    big = Manipulator.symmetric(3, a=2.2, b=2.0, k=3.0, L0=1.4)
    figures.fig6(tmp_path / "big.png", params="text", arm=big)
    figures.fig6(tmp_path / "cap.png", params="caption", arm=arm)
    assert one[0] == (big, {"grid": 40, "note": " (paper's text)"})
    caption = Manipulator.symmetric(3, a=1.0, b=1.0, k=1.0, L0=1.0)
    assert one[1] == (caption, {"grid": 40, "note": " (paper's caption)"})
    with pytest.raises(DualTriangleError):
        figures.fig6(tmp_path / "four.png", arm=Manipulator.symmetric(4), grid=6)


def test_fig5_with_an_unequal_arm(saved_figures, tmp_path):
    arm = Manipulator(
        segments=(
            Segment(a1=1.1, b1=1.0, a2=1.0, b2=1.0, k1=1.0, k2=1.2, L0=0.7),
            Segment.symmetric(a=1.0, b=1.0, k=1.0, L0=0.8),
            Segment.symmetric(a=0.9, b=0.8, k=1.0, L0=0.7),
        )
    )
    p = figures.fig5(tmp_path / "fig5.png", arm=arm)
    assert p.read_bytes()[:8] == PNG_SIGNATURE
    fig = saved_figures["fig5"]
    assert "unequal segments" in fig._suptitle.get_text()
    # the drawn target: joint 1 + (4, 2) b scaled by reach / 5 (= 4.6 / 5 here)
    s = arm.reach / 5
    marks = [ln for ax in fig.axes for ln in ax.get_lines() if ln.get_marker() == "x"]
    assert len(marks) == 3
    for ln in marks:
        np.testing.assert_allclose(
            [ln.get_xdata()[0], ln.get_ydata()[0]], [1.0 + 4 * s, 2 * s], rtol=1e-14
        )


def test_demo_figure_one_panel_per_run(tmp_path):
    from matplotlib.image import imread

    from dualtriangle.pipeline import line_path, solve_path

    arm = figures.PAPER_ARM
    targets = line_path((5.0, 1.0), (4.5, 2.0), 3)
    runs = {
        "unloaded": (solve_path(arm, targets, q0=figures.PAPER_Q0), (0.0, 0.0)),
        "loaded": (solve_path(arm, targets, q0=figures.PAPER_Q0, force=(0, -0.05)), (0, -0.05)),
    }
    path = figures.demo_figure(tmp_path / "demo.png", arm, runs)
    assert path == tmp_path / "demo.png"
    assert path.read_bytes()[:8] == PNG_SIGNATURE
    # 6.5 x 5.2 inches a panel at 120 dpi
    assert imread(path).shape[:2] == (624, 2 * 780)
