"""Drawing helpers on matplotlib Axes (optional extra ``plot``).

Nothing in the core package imports this module; matplotlib is imported here only. Every
function draws on an ``Axes`` it is given and returns the artists it made, so figures,
animations and tests can reuse, update or count them. Lengths are in the units of b;
angles in code are radians (figure axes may show degrees, converted at the axis only).
Every function checks its input first and raises :class:`~dualtriangle.errors.DualTriangleError`
(``invalid_parameters``) naming the argument, the expected shape or range and the value.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon, Rectangle
from numpy.typing import ArrayLike

from . import kinematics
from .errors import (
    as_finite_array,
    check_bool,
    check_int,
    check_positive_finite,
    check_real,
    invalid,
    short_repr,
)
from .manipulator import Manipulator

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = [
    "OBSTACLE_COLOR",
    "SEGMENT_COLORS",
    "DeflectionArtists",
    "ManipulatorArtists",
    "draw_compliance_ellipses",
    "draw_force_deflection",
    "draw_ground",
    "draw_manipulator",
    "draw_obstacles",
    "segment_color",
    "zigzag",
]

#: One colour per segment, used for its springs here and for its curves (Delta_i, q_i, ...)
#: in every figure, so that a segment is recognised by its colour throughout.
SEGMENT_COLORS = (
    "#1f77b4",
    "#d62728",
    "#2ca02c",
    "#9467bd",
    "#ff7f0e",
    "#8c564b",
    "#e377c2",
    "#17becf",
)

_LINK_FACE = "#c9d6e3"
_BASE_FACE = "#9a9a9a"
_EDGE = "#2b2b2b"


# --------------------------------------------------------------------------------------
# input checks (one rule for every function here)


def _check_ax(ax) -> None:
    from matplotlib.axes import Axes

    if not isinstance(ax, Axes):
        raise invalid(f"ax must be a matplotlib Axes, got {short_repr(ax)}")


def _check_int(name: str, value, lo: int) -> int:
    return check_int(name, value, lo, show=short_repr)


def _check_number(name: str, value, lo: float, hi: float, *, hi_open: bool = False) -> float:
    """A finite real number in [lo, hi] (or [lo, hi) with ``hi_open``)."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        x = float("nan")
    if isinstance(value, (bool, np.bool_, str)) or not np.isfinite(x):
        raise invalid(f"{name} must be a finite number, got {short_repr(value)}")
    if not (lo <= x and (x < hi if hi_open else x <= hi)):
        raise invalid(
            f"{name} must lie within [{lo:g}, {hi:g}{')' if hi_open else ']'}, got {x!r}"
        )
    return x


def _check_bool(name: str, value) -> bool:
    return check_bool(name, value, show=short_repr)


def _check_color(name: str, value, *, optional: bool = True) -> None:
    from matplotlib.colors import is_color_like

    if value is None and optional:
        return
    if isinstance(value, str) and value.lower() == "none":
        return  # no fill
    if not is_color_like(value):
        raise invalid(
            f"{name} must be a matplotlib colour (e.g. '#1f77b4', 'k'), got {short_repr(value)}"
        )


def _check_point(name: str, value) -> np.ndarray:
    p = as_finite_array(name, check_real(name, value))  # real, numeric and finite
    if p.shape != (2,):
        raise invalid(
            f"{name} must be one point (x, y), shape (2,), got shape {p.shape}: {short_repr(value)}"
        )
    return p


def segment_color(i: int) -> str:
    """Colour of segment ``i`` (0-based), cycling through :data:`SEGMENT_COLORS`.

    Raises
    ------
    DualTriangleError
        ``invalid_parameters`` unless ``i`` is an integer >= 0.
    """
    i = _check_int("i", i, 0)
    return SEGMENT_COLORS[i % len(SEGMENT_COLORS)]


def zigzag(
    p0: ArrayLike, p1: ArrayLike, *, coils: int = 6, amplitude: float = 0.08, lead: float = 0.15
) -> np.ndarray:
    """Polyline of a zig-zag spring from ``p0`` to ``p1``.

    The first and last points are exactly ``p0`` and ``p1`` (the attachment points), so the
    drawn spring has the true spring length end to end.

    Parameters
    ----------
    p0, p1 : array_like, shape (2,)
        End points (length units).
    coils : int
        Number of full zig-zag periods.
    amplitude : float
        Half-width of the zig-zag (length units); it is reduced for very short springs so
        the drawing stays inside a slender band.
    lead : float
        Fraction of the length drawn straight at each end.

    Returns
    -------
    xy : ndarray, shape (2 * coils + 3, 2)

    Raises
    ------
    DualTriangleError
        ``invalid_parameters`` unless p0 and p1 are finite points of shape (2,), ``coils`` an
        integer >= 0, ``amplitude`` finite and >= 0 and ``lead`` within [0, 0.5).
    """
    p0 = _check_point("p0", p0)
    p1 = _check_point("p1", p1)
    coils = _check_int("coils", coils, 0)
    amplitude = _check_number("amplitude", amplitude, 0.0, np.inf)
    lead = _check_number("lead", lead, 0.0, 0.5, hi_open=True)
    d = p1 - p0
    length = float(np.hypot(d[0], d[1]))
    m = 2 * coils + 1  # interior vertices
    if length == 0.0:
        return np.repeat(p0[None, :], m + 2, axis=0)
    u = d / length
    nrm = np.array([-u[1], u[0]])
    amp = min(amplitude, 0.25 * length)
    s = np.concatenate([[0.0], np.linspace(lead, 1.0 - lead, m), [1.0]])
    # interior vertices alternate +amp, -amp; the two ends of the band sit on the axis
    side = np.zeros(m + 2)
    side[1:-1] = np.where(np.arange(m) % 2 == 0, 1.0, -1.0)
    side[1] = side[-2] = 0.0
    return p0 + np.outer(s * length, u) + np.outer(side * amp, nrm)


def draw_ground(
    ax: Axes, half_height: float, *, depth: float = 0.3, zorder: float = 1.0
) -> tuple[Rectangle, Line2D]:
    """Hatched ground at ``x = 0`` (the fixed base), spanning ``|y| <= half_height``.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    half_height : float
        Positive (length units).
    depth : float
        Positive: width of the hatched band behind ``x = 0``.
    zorder : float

    Returns
    -------
    artists : tuple (Rectangle, Line2D)

    Raises
    ------
    DualTriangleError
        ``invalid_parameters`` for an ``ax`` that is not an Axes, a non-positive or non-finite
        ``half_height`` or ``depth``, or a non-finite ``zorder``.
    """
    _check_ax(ax)
    half_height = check_positive_finite("half_height", half_height)
    depth = check_positive_finite("depth", depth)
    zorder = _check_number("zorder", zorder, -np.inf, np.inf)
    rect = Rectangle(
        (-depth, -half_height),
        depth,
        2.0 * half_height,
        facecolor="none",
        edgecolor="#555555",
        hatch="///",
        linewidth=0.0,
        zorder=zorder,
    )
    ax.add_patch(rect)
    (line,) = ax.plot(
        [0.0, 0.0], [-half_height, half_height], color="#222222", lw=2.0, zorder=zorder
    )
    return rect, line


@dataclass(frozen=True)
class ManipulatorArtists:
    """What :func:`draw_manipulator` drew.

    Attributes
    ----------
    triangles : tuple of Polygon, length 2n
        Segment i's proximal triangle at ``2i``, its distal triangle at ``2i + 1``.
    springs : tuple of Line2D, length 2n (0 without springs)
        Segment i's spring 1 (+y corners) at ``2i``, spring 2 (-y corners) at ``2i + 1``; the
        first and last vertex of each line are the spring's attachment points.
    joints : Line2D or None
        Markers at the n joints.
    endpoint : Line2D or None
        Marker at the end-point.
    base : tuple of Artist
        The hatched ground (empty when not drawn).
    """

    triangles: tuple[Polygon, ...]
    springs: tuple[Line2D, ...]
    joints: Line2D | None
    endpoint: Line2D | None
    base: tuple


def draw_manipulator(
    ax: Axes,
    arm: Manipulator,
    q: ArrayLike,
    *,
    springs: bool = True,
    label: str | None = None,
    color: str | None = None,
    alpha: float = 1.0,
    spring_style: str = "zigzag",
    spring_color: str | None = None,
    spring_colors=None,
    coils: int = 6,
    base: bool = True,
    joints: bool = True,
    endpoint: bool = True,
    endpoint_color: str = "#d62728",
    zorder: float = 2.0,
    equal_aspect: bool = True,
) -> ManipulatorArtists:
    """Draw the chain at configuration ``q``, to scale.

    Every triangle is a filled polygon at its true corners (``kinematics.triangle_corners``),
    both springs of every segment run between their attachment points
    (``kinematics.spring_attachment_points``), joints are open circles, the end-point a dot,
    and the base is hatched ground at ``x = 0``. The base triangle (segment 1's proximal
    one, fixed) is drawn darker.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    arm : Manipulator
    q : array_like, shape (n,)
        Configuration (rad).
    springs : bool
        Draw the 2n springs.
    label : str, optional
        Legend label, attached to the first moving triangle (so the legend shows the fill).
    color : str, optional
        Face colour of the moving triangles (default a light blue-grey); use different colours
        and ``alpha`` to overlay several configurations.
    alpha : float
        Opacity of the triangles and springs.
    spring_style : {"zigzag", "line"}
        Zig-zag springs or straight coloured lines.
    spring_color : str, optional
        One colour for every spring; default: the segment's colour (:func:`segment_color`).
    spring_colors : sequence of 2n colours, optional
        One colour per spring, in the order of :attr:`ManipulatorArtists.springs` (segment
        i's spring 1 at ``2i``, spring 2 at ``2i + 1``), e.g. tensions through a colour map
        (the animations); overrides ``spring_color``.
    coils : int
        Zig-zag periods per spring.
    base, joints, endpoint : bool
        Draw the hatched ground, the joint markers, the end-point marker.
    endpoint_color : str
    zorder : float
        Base z-order; springs and markers are drawn above the triangles.
    equal_aspect : bool
        Set the axes to equal aspect (to scale) and rescale the view.

    Returns
    -------
    ManipulatorArtists

    Raises
    ------
    DualTriangleError
        ``invalid_parameters``, naming the argument, for an ``ax`` that is not an Axes, an
        ``arm`` that is not a Manipulator, a ``q`` that is not one finite configuration of
        shape (n,), an unknown ``spring_style``, a colour matplotlib does not know, ``alpha``
        outside [0, 1], ``coils`` not an integer >= 0, a flag that is not a bool, a ``label``
        that is not a str, a non-finite ``zorder``. Checked before anything is drawn.
    """
    _check_ax(ax)
    qv = kinematics._check_q(arm, q)
    if qv.ndim != 1:
        raise invalid(
            f"q must be one configuration of {arm.n} joint angles, shape ({arm.n},), "
            f"got shape {qv.shape}"
        )
    if not np.all(np.isfinite(qv)):
        raise invalid(f"q must be finite, got {short_repr(q)}")
    for name, flag in (
        ("springs", springs),
        ("base", base),
        ("joints", joints),
        ("endpoint", endpoint),
        ("equal_aspect", equal_aspect),
    ):
        _check_bool(name, flag)
    if label is not None and not isinstance(label, str):
        raise invalid(f"label must be a str or None, got {short_repr(label)}")
    _check_color("color", color)
    _check_color("spring_color", spring_color)
    if spring_colors is not None:
        if (
            not hasattr(spring_colors, "__len__")
            or isinstance(spring_colors, str)
            or len(spring_colors) != 2 * arm.n
        ):
            raise invalid(
                f"spring_colors must be {2 * arm.n} colours (two per segment), got "
                f"{short_repr(spring_colors)}"
            )
        for j, c in enumerate(spring_colors):
            _check_color(f"spring_colors[{j}]", c, optional=False)
    _check_color("endpoint_color", endpoint_color, optional=False)
    alpha = _check_number("alpha", alpha, 0.0, 1.0)
    if spring_style not in ("zigzag", "line"):
        raise invalid(f"spring_style must be 'zigzag' or 'line', got {short_repr(spring_style)}")
    coils = _check_int("coils", coils, 0)
    zorder = _check_number("zorder", zorder, -np.inf, np.inf)
    corners = kinematics.triangle_corners(arm, qv)  # (n, 2, 3, 2)
    ends = kinematics.spring_attachment_points(arm, qv)  # (n, 2, 2, 2)
    P = kinematics.joint_positions(arm, qv)  # (n, 2)
    p_end = kinematics.endpoint(arm, qv)  # (2,)
    face = color if color is not None else _LINK_FACE
    b_min = min(min(s.b1, s.b2) for s in arm.segments)

    base_artists: tuple = ()
    if base:
        base_artists = draw_ground(
            ax, arm.segments[0].a1 + 0.35 * b_min, depth=0.3 * b_min, zorder=zorder - 1
        )

    tris = []
    labelled = False
    for i in range(arm.n):
        for t in range(2):
            is_base = i == 0 and t == 0
            lab = None
            if label is not None and not labelled and not is_base:
                lab, labelled = label, True
            poly = Polygon(
                corners[i, t],
                closed=True,
                facecolor=_BASE_FACE if is_base else face,
                edgecolor=_EDGE,
                linewidth=1.0,
                alpha=alpha,
                zorder=zorder,
                label=lab,
            )
            ax.add_patch(poly)
            tris.append(poly)

    spr = []
    if springs:
        amp = 0.07 * b_min
        for i in range(arm.n):
            col = spring_color if spring_color is not None else segment_color(i)
            for s in range(2):
                if spring_colors is not None:
                    col = spring_colors[2 * i + s]
                p0, p1 = ends[i, s, 0], ends[i, s, 1]
                xy = (
                    zigzag(p0, p1, coils=coils, amplitude=amp)
                    if spring_style == "zigzag"
                    else np.stack([p0, p1])
                )
                (ln,) = ax.plot(
                    xy[:, 0], xy[:, 1], color=col, lw=1.3, alpha=alpha, zorder=zorder + 1
                )
                spr.append(ln)

    jnt = None
    if joints:
        (jnt,) = ax.plot(
            P[:, 0],
            P[:, 1],
            linestyle="none",
            marker="o",
            markersize=5,
            markerfacecolor="white",
            markeredgecolor=_EDGE,
            alpha=alpha,
            zorder=zorder + 2,
        )
    ep = None
    if endpoint:
        (ep,) = ax.plot(
            [p_end[0]],
            [p_end[1]],
            linestyle="none",
            marker="o",
            markersize=6,
            color=endpoint_color,
            markeredgecolor="black",
            alpha=alpha,
            zorder=zorder + 3,
        )
    if equal_aspect:
        ax.set_aspect("equal", adjustable="box")
        ax.autoscale_view()
    return ManipulatorArtists(
        triangles=tuple(tris), springs=tuple(spr), joints=jnt, endpoint=ep, base=base_artists
    )


# --------------------------------------------------------------------------------------
# force-deflection curves (deflection.force_deflection)

#: Marker of each special point kind on a force-deflection plot.
_POINT_MARKERS = {"fold": ("o", "#d62728"), "bifurcation": ("s", "#2ca02c"),
                  "joint_stop": ("X", "#000000")}


@dataclass(frozen=True)
class DeflectionArtists:
    """What :func:`draw_force_deflection` drew: ``stable`` and ``unstable`` lines (one per
    stretch of a branch), one marker line per special point kind in ``points`` (keyed by the
    kind) and the ``start`` marker."""

    stable: tuple
    unstable: tuple
    points: dict
    start: Line2D | None


def draw_force_deflection(
    ax: Axes,
    result,
    *,
    quantity: str = "displacement",
    color: str = "#1f77b4",
    legend: bool = True,
) -> DeflectionArtists:
    """Draw the curves of a :class:`~dualtriangle.deflection.DeflectionResult`.

    The load ``lambda |F|`` along the direction of F (units of k b) against the end-point's
    ``displacement`` along the load or its ``transverse`` displacement (units of b, from the
    given equilibrium); stable stretches solid, unstable ones dashed, folds, bifurcations
    and joint stops marked, the given equilibrium a star.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    result : DeflectionResult
    quantity : {"displacement", "transverse"}
    color : str
        Colour of the curves.
    legend : bool
        Add a legend.

    Returns
    -------
    DeflectionArtists
    """
    from .deflection import DeflectionResult

    _check_ax(ax)
    if not isinstance(result, DeflectionResult):
        raise invalid(f"result must be a DeflectionResult, got {short_repr(result)}")
    if quantity not in ("displacement", "transverse"):
        raise invalid(f"quantity must be 'displacement' or 'transverse', got {quantity!r}")
    _check_color("color", color, optional=False)
    legend = _check_bool("legend", legend)
    fmag = float(np.hypot(*result.force))
    stable: list = []
    unstable: list = []
    for b in result.branches:
        x = getattr(b, quantity)
        y = b.lam * fmag
        st = np.asarray(b.stable, dtype=bool).copy()
        # a fold or bifurcation (H singular) is drawn with the stretch that follows it
        singular = np.flatnonzero(np.isin(b.point, ("fold", "bifurcation")))
        for i in singular[::-1]:
            st[i] = st[i + 1] if i + 1 < len(st) else st[i - 1] if i > 0 else st[i]
        # split into stretches of one stability; a stretch shares its end point with the next
        cuts = np.flatnonzero(st[1:] != st[:-1]) + 1
        bounds = [0, *cuts.tolist(), len(st)]
        for i0, i1 in itertools.pairwise(bounds):
            j1 = min(i1 + 1, len(st))
            is_st = bool(st[i0])
            (ln,) = ax.plot(
                x[i0:j1],
                y[i0:j1],
                color=color,
                lw=1.6,
                linestyle="-" if is_st else "--",
                label=(
                    None
                    if (stable if is_st else unstable)
                    else ("stable" if is_st else "unstable")
                ),
            )
            (stable if is_st else unstable).append(ln)
    points: dict = {}
    for kind, (marker, mcol) in _POINT_MARKERS.items():
        sel = [p for p in result.special_points if p.kind == kind]
        if not sel:
            continue
        xs = [getattr(result.branches[p.branch], quantity)[p.index] for p in sel]
        ys = [p.lam * fmag for p in sel]
        (ln,) = ax.plot(xs, ys, linestyle="none", marker=marker, color=mcol, markersize=7,
                        label=kind.replace("_", " "), zorder=5)
        points[kind] = ln
    start = None
    if result.branches:
        (start,) = ax.plot([0.0], [fmag], linestyle="none", marker="*", color="#ff7f0e",
                           markersize=11, markeredgecolor="black", label="given equilibrium",
                           zorder=6)
    ax.set_xlabel(
        "end-point displacement along the load / b"
        if quantity == "displacement"
        else "end-point displacement across the load / b"
    )
    ax.set_ylabel("load lambda |F| along F / (k b)")
    if legend:
        ax.legend(fontsize=8, loc="best")
    return DeflectionArtists(tuple(stable), tuple(unstable), points, start)


# --------------------------------------------------------------------------------------
# compliance / stiffness ellipses (issue 13: "stiffness ellipses drawn along a path")


def draw_compliance_ellipses(
    ax: Axes,
    points: ArrayLike,
    matrices: ArrayLike,
    *,
    scale: float = 1.0,
    color: str = "#9467bd",
    label: str | None = None,
    samples: int = 73,
) -> tuple:
    """Draw the ellipse ``{p + scale * A u : |u| = 1}`` of a symmetric 2 x 2 matrix at each point.

    For the Cartesian compliance ``C = J H^-1 J^T`` (units of b / (k b)) it is the set of
    end-point displacements under every unit force, times ``scale``: its
    semi-axes are the eigenvalues of C along their eigenvectors (the directions in which the
    arm gives most and least); at the straight pose C has rank 1 and the ellipse is a segment.
    For a stiffness matrix ``K_C`` it is the set of forces that hold every unit displacement.
    A matrix with a non-finite entry (a stiffness that does not exist) is skipped.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    points : array_like, shape (m, 2)
        Centres (end-points, units of b).
    matrices : array_like, shape (m, 2, 2)
        Symmetric matrices (their symmetric part is used).
    scale : float
        Positive factor from the matrix's units to the axes' length units.
    color : str
    label : str, optional
        Legend label of the first ellipse drawn.
    samples : int
        Points on each ellipse (>= 8).

    Returns
    -------
    tuple of Line2D
        One line per ellipse drawn.
    """
    _check_ax(ax)
    P = as_finite_array("points", check_real("points", points))
    if P.ndim != 2 or P.shape[1] != 2:
        raise invalid(f"points must have shape (m, 2), got shape {P.shape}")
    try:
        A = np.asarray(check_real("matrices", matrices), dtype=float)
    except (TypeError, ValueError):
        raise invalid(f"matrices must be numeric, got {short_repr(matrices)}") from None
    if A.shape != (P.shape[0], 2, 2):
        raise invalid(f"matrices must have shape ({P.shape[0]}, 2, 2), got shape {A.shape}")
    scale = check_positive_finite("scale", scale)
    _check_color("color", color, optional=False)
    samples = _check_int("samples", samples, 8)
    if label is not None and not isinstance(label, str):
        raise invalid(f"label must be a str, got {short_repr(label)}")
    t = np.linspace(0.0, 2.0 * np.pi, samples)
    u = np.stack([np.cos(t), np.sin(t)])  # (2, samples)
    lines: list[Line2D] = []
    for p, M in zip(P, A, strict=True):
        if not np.all(np.isfinite(M)):
            continue
        S = 0.5 * (M + M.T)
        xy = p[:, None] + scale * (S @ u)
        (ln,) = ax.plot(xy[0], xy[1], color=color, lw=1.0, label=None if lines else label)
        lines.append(ln)
    return tuple(lines)


#: Colour of the obstacles in every figure and animation.
OBSTACLE_COLOR = "#a50f15"


def draw_obstacles(ax, obstacles, *, color: str = OBSTACLE_COLOR, alpha: float = 0.8) -> list:
    """Draw obstacles (:mod:`dualtriangle.obstacles`) on ``ax``.

    Circles and convex polygons as filled patches; a half-plane ``normal . x < offset`` as the
    part of it inside the axes' current limits (set the limits first), hatched.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    obstacles : sequence of obstacles.Circle, obstacles.Polygon, obstacles.HalfPlane
    color : str
    alpha : float

    Returns
    -------
    list of matplotlib.patches.Patch
        The patches added, in the order of ``obstacles``.
    """
    from matplotlib import patches

    from .obstacles import Circle, HalfPlane
    from .obstacles import Polygon as ConvexPolygon

    _check_ax(ax)
    out = []
    p: patches.Patch
    for o in obstacles:
        if isinstance(o, Circle):
            p = patches.Circle(tuple(o.center), o.radius, color=color, alpha=alpha, zorder=5)
        elif isinstance(o, ConvexPolygon):
            p = Polygon(o.vertices, closed=True, color=color, alpha=alpha, zorder=5)
        elif isinstance(o, HalfPlane):
            # clip the half-plane to the axes' box: the box corners inside it plus the points
            # where its boundary line crosses the box's edges, in angular order
            (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
            box = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
            pts = [c for c in box if float(o.normal @ c) <= o.offset]
            for a, b in zip(box, np.roll(box, -1, axis=0), strict=True):
                fa, fb = float(o.normal @ a) - o.offset, float(o.normal @ b) - o.offset
                if fa * fb < 0.0:
                    pts.append(a + fa / (fa - fb) * (b - a))
            if len(pts) < 3:
                continue
            P = np.array(pts)
            mid = P.mean(axis=0)
            P = P[np.argsort(np.arctan2(P[:, 1] - mid[1], P[:, 0] - mid[0]))]
            p = Polygon(P, closed=True, facecolor=color, alpha=0.25 * alpha, hatch="//", zorder=1)
        else:
            raise invalid(f"obstacles: not an obstacle (Circle, Polygon, HalfPlane): {o!r}")
        ax.add_patch(p)
        out.append(p)
    return out
