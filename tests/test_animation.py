"""Animations (issue 11): the file exists with the expected number of frames and pixel size."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import run

import dualtriangle as dt

pytest.importorskip("matplotlib")
Image = pytest.importorskip("PIL.Image")
an = pytest.importorskip("dualtriangle.animation")

PAPER = dt.Manipulator.symmetric(3)


@pytest.fixture
def path_csv(capsys, tmp_path):
    out = tmp_path / "p.csv"
    code, _, _ = run(
        capsys, "path", "--line", 5.985, -0.1, 4.5, 2.5, "--points", 4,
        "--q0", -0.1, 0.1, 0.1, "--force", 0, -0.05, "--out", out, "--no-progress",
    )  # fmt: skip
    assert code == 0
    return out


def test_animate_path_csv_gif(capsys, tmp_path, path_csv):
    gif = tmp_path / "a.gif"
    code, obj, _ = run(
        capsys, "animate", "--from", path_csv, "--out", gif, "--dpi", 40, "--fps", 4,
        "--no-progress",
    )  # fmt: skip
    assert code == 0 and obj == {"status": "ok", "file": str(gif), "frames": 4, "kind": "path"}
    with Image.open(gif) as im:
        assert im.n_frames == 4
        assert im.size == (round(6.4 * 40), round(4.8 * 40))


def test_animate_frames_subsample_and_tension_colours(tmp_path, path_csv):
    fr = an.read_frames(PAPER, path_csv, frames=2)
    assert len(fr.q) == 2 and fr.counter == ("waypoint 0/3", "waypoint 3/3")
    np.testing.assert_array_equal(fr.force, [[0.0, -0.05]] * 2)
    T = an.tensions(PAPER, fr.q, fr.rest_lengths)
    L = dt.spring_lengths(PAPER.segments[0], fr.q[:, 0])
    np.testing.assert_allclose(T[:, 0], L - fr.rest_lengths[:, 0], atol=1e-15)
    seen = []
    an.animate(PAPER, fr, tmp_path / "b.gif", dpi=30, progress=lambda i, n: seen.append(i))
    assert seen == [0, 1]


def test_animate_mujoco_series(capsys, tmp_path):
    pytest.importorskip("mujoco")
    series = tmp_path / "s.csv"
    code, _, _ = run(
        capsys, "mujoco-path", "--line", 5.985, -0.1, 5.5, 0.8, "--points", 2,
        "--q0", -0.1, 0.1, 0.1, "--force", 0, -0.05, "--out", series, "--no-progress",
    )  # fmt: skip
    assert code == 0
    gif = tmp_path / "s.gif"
    code, obj, _ = run(
        capsys, "animate", "--from", series, "--out", gif, "--frames", 5, "--dpi", 30,
        "--no-progress",
    )  # fmt: skip
    assert code == 0 and obj["frames"] == 5 and obj["kind"] == "series"
    with Image.open(gif) as im:
        assert im.n_frames == 5 and im.size == (192, 144)
    fr = an.read_frames(PAPER, series, frames=5)
    assert len(fr.targets) == 2 and fr.counter[0] == "t = 0.0, to waypoint 0/1"


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--out", "x.avi"], ".gif or .mp4"),
        (["--segments", "2", "--out", "x.gif"], "the arm 2 segments"),
    ],
)
def test_animate_invalid(capsys, tmp_path, monkeypatch, path_csv, argv, needle):
    monkeypatch.chdir(tmp_path)
    code, obj, _ = run(capsys, "animate", "--from", path_csv, *argv)
    assert code == 2 and needle in obj["error"]["message"]


def _mp4_frames(path):
    """(frame count, (width, height)) of an MP4, decoded by imageio-ffmpeg's own ffmpeg."""
    iff = pytest.importorskip("imageio_ffmpeg")
    gen = iff.read_frames(str(path))
    meta = next(gen)
    w, h = meta["size"]
    count = 0
    for frame in gen:  # raw rgb24 bytes of one picture each
        assert len(frame) == w * h * 3
        count += 1
    return count, (w, h), meta["codec"]


def test_animate_path_csv_mp4(capsys, tmp_path, path_csv):
    mp4 = tmp_path / "a.mp4"
    code, obj, _ = run(
        capsys, "animate", "--from", path_csv, "--out", mp4, "--dpi", 40, "--fps", 4,
        "--no-progress",
    )  # fmt: skip
    assert code == 0 and obj == {"status": "ok", "file": str(mp4), "frames": 4, "kind": "path"}
    assert _mp4_frames(mp4) == (4, (round(6.4 * 40), round(4.8 * 40)), "h264")


def test_mp4_through_the_bundled_ffmpeg_when_none_is_on_path(tmp_path, path_csv, monkeypatch):
    import shutil

    pytest.importorskip("imageio_ffmpeg")
    monkeypatch.setattr(shutil, "which", lambda name, *a, **k: None)
    fr = an.read_frames(PAPER, path_csv, frames=3)
    out = an.animate(PAPER, fr, tmp_path / "b.mp4", dpi=30, progress=False)
    assert _mp4_frames(out) == (3, (192, 144), "h264")


def test_mp4_without_ffmpeg_is_a_clear_error(tmp_path, path_csv, monkeypatch):
    import shutil
    import sys

    # neither an ffmpeg on PATH nor the imageio-ffmpeg package (None in sys.modules: an
    # import of it raises ImportError)
    monkeypatch.setattr(shutil, "which", lambda name, *a, **k: None)
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    fr = an.read_frames(PAPER, path_csv)
    with pytest.raises(dt.DualTriangleError, match="MP4 needs ffmpeg") as e:
        an.animate(PAPER, fr, tmp_path / "a.mp4", progress=False)
    assert "dualtriangle[video]" in e.value.message and e.value.code == "invalid_parameters"
    assert not (tmp_path / "a.mp4").exists()


def test_draw_manipulator_spring_colors():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dualtriangle.plots import draw_manipulator

    fig, ax = plt.subplots()
    try:
        cols = ["#000000", "#111111", "#222222", "#333333", "#444444", "#555555"]
        art = draw_manipulator(ax, PAPER, [0.1, 0.2, 0.3], spring_colors=cols)
        assert [s.get_color() for s in art.springs] == cols
        with pytest.raises(dt.DualTriangleError, match="spring_colors must be 6 colours"):
            draw_manipulator(ax, PAPER, [0.1, 0.2, 0.3], spring_colors=cols[:5])
        with pytest.raises(dt.DualTriangleError, match=r"spring_colors\[2\]"):
            draw_manipulator(
                ax, PAPER, [0.1, 0.2, 0.3], spring_colors=[*cols[:2], "nope", *cols[3:]]
            )
    finally:
        plt.close(fig)


def test_draw_obstacles_shapes_and_the_clipped_half_plane():
    from matplotlib.figure import Figure

    from dualtriangle import obstacles, plots

    ax = Figure().subplots()
    ax.set_xlim(-2.0, 3.0)
    ax.set_ylim(-1.0, 1.0)
    tri = np.array([[1.0, 0.0], [2.0, 0.0], [1.5, 0.5]])
    drawn = plots.draw_obstacles(
        ax, [obstacles.Circle([0.5, 0.2], 0.3), obstacles.Polygon(tri), obstacles.BASE_WALL]
    )
    circle, poly, wall = drawn
    assert tuple(circle.center) == (0.5, 0.2) and circle.radius == 0.3
    np.testing.assert_array_equal(poly.get_xy()[:3], tri)
    # x < 0 inside the box [-2, 3] x [-1, 1]: the rectangle [-2, 0] x [-1, 1], area 4 (shoelace)
    P = wall.get_xy()[:-1]
    area = 0.5 * abs(np.dot(P[:, 0], np.roll(P[:, 1], -1)) - np.dot(P[:, 1], np.roll(P[:, 0], -1)))
    assert area == pytest.approx(4.0, rel=1e-12)
    assert P[:, 0].max() == pytest.approx(0.0, abs=1e-15) and P[:, 0].min() == -2.0
    # a half-plane outside the box draws nothing; a non-obstacle is a clear error
    assert plots.draw_obstacles(ax, [obstacles.HalfPlane([1.0, 0.0], -5.0)]) == []
    with pytest.raises(dt.DualTriangleError, match="obstacles: not an obstacle"):
        plots.draw_obstacles(ax, ["circle"])


def test_animate_draws_the_obstacles_in_every_frame(capsys, tmp_path, path_csv):
    gif_plain, gif_obs = tmp_path / "plain.gif", tmp_path / "obs.gif"
    for out, extra in ((gif_plain, ()), (gif_obs, ("--obstacle", "circle", 5.0, 2.0, 0.4))):
        code, obj, _ = run(
            capsys, "animate", "--from", path_csv, "--out", out, "--dpi", 40, "--no-progress",
            *extra,
        )  # fmt: skip
        assert code == 0 and obj["frames"] == 4
    red = []
    for gif in (gif_plain, gif_obs):
        with Image.open(gif) as im:
            counts = []
            for k in range(im.n_frames):
                im.seek(k)
                a = np.asarray(im.convert("RGB"), dtype=int)
                # the obstacle colour (#a50f15 at alpha 0.8 on white: about (183, 63, 68))
                is_red = (a[..., 0] > 150) & (a[..., 1] < 100) & (a[..., 2] < 110)
                counts.append(int(np.sum(is_red)))
            red.append(counts)
    # the disc of radius 0.4 b is tens of pixels at this size, in every frame; none without it
    assert min(red[1]) > 30 + max(red[0])
