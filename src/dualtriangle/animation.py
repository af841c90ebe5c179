"""Animations of a move: a path CSV (``dualtriangle path``) or a MuJoCo time series (issue 11).

Every frame is drawn by :func:`plots.draw_manipulator`, so the arm looks as in every figure:
both triangles of every segment, the springs coloured by their tension ``k (L - L^0)`` (a
diverging colour map, blue compressed, red stretched, with a colour bar), the end-point trace,
the targets, the load arrow and a counter (waypoint or time). GIF is written with matplotlib's
Pillow writer (Pillow is a dependency of matplotlib); MP4 with matplotlib's FFMpegWriter (H.264,
yuv420p), through the ffmpeg on PATH or, where there is none, the binary bundled by the optional
extra ``dualtriangle[video]`` (``imageio-ffmpeg``); without either it is a clear
``invalid_parameters`` error that names the extra.
"""

from __future__ import annotations

import csv
import importlib
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import kinematics, segment
from .errors import invalid
from .manipulator import Manipulator

__all__ = ["Frames", "animate", "read_frames"]

#: Frames of a time series without ``frames``: this many, equally spaced in time.
DEFAULT_SERIES_FRAMES = 120


@dataclass(frozen=True)
class Frames:
    """What an animation shows, one entry per frame.

    Attributes
    ----------
    q : ndarray, shape (F, n)
    rest_lengths : ndarray, shape (F, n, 2)
    counter : tuple of str, length F
        The counter text of every frame (``"waypoint 3/20"`` or ``"t = 12.5"``).
    targets : ndarray, shape (T, 2)
        The targets (waypoints) to mark.
    force : ndarray, shape (F, 2)
        End-point force of every frame (units k b).
    kind : str
        ``"path"`` or ``"series"``.
    """

    q: np.ndarray
    rest_lengths: np.ndarray
    counter: tuple[str, ...]
    targets: np.ndarray
    force: np.ndarray
    kind: str


def _num(cell: str) -> float:
    cell = cell.strip()
    return float(cell) if cell else math.nan


def read_frames(arm: Manipulator, path: str | Path, frames: int | None = None) -> Frames:
    """Read a path CSV or a MuJoCo time series (CSV) into :class:`Frames`.

    A path CSV (columns ``index, x, y, status, q1.., L11..``) gives one frame per solved
    waypoint; a time series (columns ``time, q1.., L11_0..``) gives ``frames`` frames (default
    :data:`DEFAULT_SERIES_FRAMES`) equally spaced in time. ``frames`` for a path takes that
    many waypoints, equally spaced.

    Raises
    ------
    DualTriangleError
        ``invalid_parameters`` for a file that cannot be read, has neither layout, or whose
        joint count is not the arm's.
    """
    p = Path(path)
    try:
        rows = list(csv.reader(p.read_text(encoding="utf-8").splitlines()))
    except OSError as exc:
        raise invalid(f"--from: cannot read {str(path)!r}: {exc.strerror or exc}") from None
    if len(rows) < 2:
        raise invalid(f"--from {path}: no rows after the header")
    head = [c.strip() for c in rows[0]]
    col = {c: j for j, c in enumerate(head)}
    n = arm.n
    qcols = [f"q{i}" for i in range(1, n + 1)]
    if any(c not in col for c in qcols) or f"q{n + 1}" in col:
        nq = sum(1 for c in head if c[:1] == "q" and c[1:].isdigit())
        raise invalid(
            f"--from {path}: the file has {nq} joint angles (q1..), the arm {n} segments; give "
            "the arm it was made for (--segments, --config)"
        )
    body = [r for r in rows[1:] if r]
    if frames is not None and (not isinstance(frames, int) or frames < 1):
        raise invalid(f"frames must be an integer >= 1, got {frames!r}")
    if "time" in col and "L11_0" in col:
        return _series_frames(arm, path, body, col, frames)
    if "status" in col and "L11" in col and "index" in col:
        return _path_frames(arm, path, body, col, frames)
    raise invalid(
        f"--from {path}: neither a path CSV (index, x, y, status, q1, ...) nor a MuJoCo time "
        f"series (time, q1, ..., L11_0, ...); header {head!r}"
    )


def _pairs(n):
    return [f"{i}{j}" for i in range(1, n + 1) for j in (1, 2)]


def _path_frames(arm, path, body, col, frames) -> Frames:
    n = arm.n
    ok = [r for r in body if r[col["status"]].strip() == "ok"]
    if not ok:
        raise invalid(f"--from {path}: no solved waypoint (status ok) to animate")
    targets = np.array([[_num(r[col["x"]]), _num(r[col["y"]])] for r in body])
    idx = np.arange(len(ok))
    if frames is not None and frames < len(ok):
        idx = np.unique(np.round(np.linspace(0, len(ok) - 1, frames)).astype(int))
    sel = [ok[i] for i in idx]
    q = np.array([[_num(r[col[f"q{i}"]]) for i in range(1, n + 1)] for r in sel])
    rest = np.array([[_num(r[col[f"L{p}"]]) for p in _pairs(n)] for r in sel]).reshape(-1, n, 2)
    if "fx" in col:
        F = np.array([[_num(r[col["fx"]]), _num(r[col["fy"]])] for r in sel])
    else:
        F = np.zeros((len(sel), 2))
    total = len(body)
    counter = tuple(f"waypoint {int(_num(r[col['index']]))}/{total - 1}" for r in sel)
    return Frames(q, rest, counter, targets, np.nan_to_num(F), "path")


def _series_frames(arm, path, body, col, frames) -> Frames:
    n = arm.n
    data = np.array([[_num(c) for c in r] for r in body])
    t = data[:, col["time"]]
    m = DEFAULT_SERIES_FRAMES if frames is None else frames
    m = min(m, len(t))
    grid = np.linspace(t[0], t[-1], m)
    idx = np.minimum(np.searchsorted(t, grid), len(t) - 1)
    sel = data[idx]
    q = sel[:, [col[f"q{i}"] for i in range(1, n + 1)]]
    rest = sel[:, [col[f"L{p}_0"] for p in _pairs(n)]].reshape(-1, n, 2)
    if "fx" in col:
        F = sel[:, [col["fx"], col["fy"]]]
    else:
        F = np.zeros((len(sel), 2))
    if "x_target" in col:
        tg = data[:, [col["x_target"], col["y_target"]]]
        tg = tg[np.all(np.isfinite(tg), axis=1)]
        targets = np.unique(tg, axis=0) if len(tg) else np.empty((0, 2))
    else:
        targets = np.empty((0, 2))
    if "waypoint" in col:
        last = int(np.nanmax(data[:, col["waypoint"]]))
        counter = tuple(
            f"t = {x:.1f}, to waypoint {int(w)}/{last}"
            for x, w in zip(sel[:, col["time"]], sel[:, col["waypoint"]], strict=True)
        )
    else:
        counter = tuple(f"t = {x:.1f}" for x in sel[:, col["time"]])
    return Frames(q, rest, counter, targets, F, "series")


def tensions(arm: Manipulator, q: np.ndarray, rest: np.ndarray) -> np.ndarray:
    """Spring tensions ``k (L - L^0)`` of every frame, shape (F, n, 2) (positive stretched)."""
    out = np.empty_like(rest)
    for i, s in enumerate(arm.segments):
        L = segment.spring_lengths(s, q[:, i])
        out[:, i, 0] = s.k1 * (L[:, 0] - rest[:, i, 0])
        out[:, i, 1] = s.k2 * (L[:, 1] - rest[:, i, 1])
    return out


def _ffmpeg_exe() -> str | None:
    """The ffmpeg binary for MP4: the one on PATH, else imageio-ffmpeg's bundled one, else None.

    ``None`` when neither is there. The bundled binary comes with the optional extra
    ``dualtriangle[video]`` (the PyPI package ``imageio-ffmpeg``), which the ``test`` extra
    includes.
    """
    import shutil

    found = shutil.which("ffmpeg")
    if found is not None:
        return found
    try:
        # imported by name: imageio-ffmpeg is optional and ships no type information
        iff = importlib.import_module("imageio_ffmpeg")
    except ImportError:
        return None
    try:
        return str(iff.get_ffmpeg_exe())
    except RuntimeError:  # the package is there but its binary is not (a broken install)
        return None


def _writer(out: Path, fps: int):
    """``(writer, rc)``: the matplotlib writer for the suffix and the rcParams it needs."""
    from matplotlib import animation as manim

    suffix = out.suffix.lower()
    if suffix == ".gif":
        return manim.PillowWriter(fps=fps), {}
    if suffix == ".mp4":
        exe = _ffmpeg_exe()
        if exe is None:
            raise invalid(
                f"{out}: MP4 needs ffmpeg, which is neither on PATH nor bundled: install the "
                "extra 'dualtriangle[video]' (pip install imageio-ffmpeg), or ffmpeg, or "
                "write a .gif (Pillow, always available with matplotlib)"
            )
        # the binary is given to matplotlib for this save only (an rc_context, no global
        # state); yuv420p is the pixel format every player reads
        return (
            manim.FFMpegWriter(fps=fps, codec="h264", extra_args=["-pix_fmt", "yuv420p"]),
            {"animation.ffmpeg_path": exe},
        )
    raise invalid(f"the animation must be a .gif or .mp4 file, got {str(out)!r}")


def animate(
    arm: Manipulator,
    frames: Frames,
    out: str | Path,
    *,
    fps: int = 10,
    dpi: int = 80,
    size: tuple[float, float] = (6.4, 4.8),
    title: str | None = None,
    progress: bool | Callable[[int, int], None] = True,
    obstacles=(),
) -> Path:
    """Render the frames to a GIF or MP4 file.

    Parameters
    ----------
    arm : Manipulator
    frames : Frames
        From :func:`read_frames`.
    out : str or Path
        ``.gif`` (Pillow) or ``.mp4`` (ffmpeg: on PATH, else ``imageio-ffmpeg``'s).
    fps, dpi : int
        Frames per second; dots per inch (the picture is ``size * dpi`` pixels).
    size : (float, float)
        Figure size in inches.
    title : str, optional
    progress : bool or callable
        True: a tqdm bar on stderr; a callable ``progress(i, n)`` after frame i.
    obstacles : sequence of obstacles.Circle, Polygon, HalfPlane
        Drawn in every frame (:func:`plots.draw_obstacles`), e.g. for a planned move.

    Returns
    -------
    Path
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import animation as manim
    from matplotlib import cm, colors

    from .obstacles import Circle, Polygon
    from .plots import draw_manipulator, draw_obstacles

    out = Path(out)
    for name, v in (("fps", fps), ("dpi", dpi)):
        if not isinstance(v, int) or isinstance(v, bool) or v < 1:
            raise invalid(f"{name} must be an integer >= 1, got {v!r}")
    writer, rc = _writer(out, fps)
    q, rest = frames.q, frames.rest_lengths
    T = tensions(arm, q, rest)
    tmax = float(np.nanmax(np.abs(T))) or 1.0
    norm = colors.Normalize(vmin=-tmax, vmax=tmax)
    cmap = matplotlib.colormaps["coolwarm"]
    corners = kinematics.triangle_corners(arm, q).reshape(len(q), -1, 2)
    ends = kinematics.endpoint(arm, q)
    obstacles = list(obstacles)
    # the frame shows the circles and polygons whole (a half-plane is clipped to the frame)
    shapes = [
        o.center + o.radius * np.array([[-1.0, -1.0], [1.0, 1.0]])
        if isinstance(o, Circle)
        else o.vertices
        for o in obstacles
        if isinstance(o, Circle | Polygon)
    ]
    pts = np.concatenate([corners.reshape(-1, 2), frames.targets.reshape(-1, 2), *shapes])
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    b = arm.length_scale
    lo, hi = pts.min(axis=0) - 0.6 * b, pts.max(axis=0) + 0.6 * b
    fmax = float(np.max(np.linalg.norm(frames.force, axis=1)))
    arrow_scale = 1.2 * b / fmax if fmax > 0 else 0.0

    fig, ax = plt.subplots(figsize=size, dpi=dpi)
    fig.colorbar(cm.ScalarMappable(norm=norm, cmap=cmap), ax=ax, label="spring tension k (L - L0)")

    def draw(f: int):
        ax.cla()
        cols = [cmap(norm(x)) for x in T[f].ravel()]
        draw_manipulator(ax, arm, q[f], spring_colors=cols, spring_style="line", equal_aspect=False)
        if len(frames.targets):
            ax.plot(*frames.targets.T, "x", color="#555555", ms=5, label="targets")
        ax.plot(ends[: f + 1, 0], ends[: f + 1, 1], "-", color="#d62728", lw=1.0, label="trace")
        F = frames.force[f]
        if arrow_scale and np.any(F):
            ax.annotate(
                "",
                xy=ends[f] + arrow_scale * F,
                xytext=ends[f],
                arrowprops=dict(arrowstyle="->", color="black", lw=1.5),
            )
            tip = ends[f] + arrow_scale * F
            ax.text(float(tip[0]), float(tip[1]), " F", fontsize=8)
        ax.text(0.02, 0.97, frames.counter[f], transform=ax.transAxes, va="top", fontsize=9)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        draw_obstacles(ax, obstacles)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("x / b")
        ax.set_ylabel("y / b")
        if title:
            ax.set_title(title, fontsize=10)
        return []

    anim = manim.FuncAnimation(fig, draw, frames=len(q), blit=False)
    bar = None
    cb = None
    if progress is True:
        from tqdm import tqdm

        bar = tqdm(total=len(q), unit="frame", desc=out.name)

        def cb(i, n):
            bar.update(1)
    elif callable(progress):
        cb = progress
    try:
        with matplotlib.rc_context(rc):
            anim.save(str(out), writer=writer, dpi=dpi, progress_callback=cb)
    except OSError as exc:
        raise invalid(f"cannot write {str(out)!r}: {exc.strerror or exc}") from None
    finally:
        if bar is not None:
            bar.close()
        plt.close(fig)
    return out
