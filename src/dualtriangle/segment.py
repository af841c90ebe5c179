"""One dual-triangle segment: geometry, energy, torque, stiffness, equilibria (paper Sec. II-III).

Geometry (see ``docs/conventions.md``): triangle 1 (proximal) has base corners (0, +a1) and
(0, -a1) and apex O = (b1, 0), the passive joint; triangle 2 (distal) has apex O and base
corners O + R(q)(b2, +a2), O + R(q)(b2, -a2). Spring 1 joins the +y corners, spring 2 the
-y corners. With c_i = sqrt(a_i^2 + b_i^2) and beta12 = atan(a1/b1) + atan(a2/b2) the spring
lengths are L_i = sqrt(c1^2 + c2^2 + 2 c1 c2 cos(theta_i)), theta_1 = beta12 + q,
theta_2 = beta12 - q (paper, text before eq. 1).

``M(q)`` is the torque the springs exert on the distal triangle about O, counter-clockwise
positive, ``M = -dE/dq`` with ``E`` the spring energy; equilibrium is ``M(q) + M_ext = 0``
and the stiffness is ``K = -dM/dq = d^2E/dq^2`` (stable when ``K > 0``).

All functions broadcast over ``q`` (shape ``(...)``); rest lengths have shape ``(..., 2)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from .errors import OK, as_finite_array, check_magnitude, check_positive_finite, invalid

__all__ = [
    "ControlLawResult",
    "EquilibriaResult",
    "Equilibrium",
    "Segment",
    "control_input_symmetric",
    "control_law",
    "equilibria",
    "monotonicity_threshold",
    "rest_lengths_from_delta",
    "satisfies_monotonicity",
    "spring_energy",
    "spring_lengths",
    "stiffness",
    "stiffness_delta_derivative",
    "torque",
    "torque_delta_derivative",
    "torque_symmetric",
]


@dataclass(frozen=True)
class Segment:
    """Parameters of one dual-triangle segment (paper Fig. 1).

    Parameters
    ----------
    a1, b1 : float
        Half-base and height of the proximal triangle (length).
    a2, b2 : float
        Half-base and height of the distal triangle (length).
    k1, k2 : float
        Stiffness of spring 1 (+y side) and spring 2 (-y side) (force / length).
    L0 : float
        Nominal rest length of both springs; the control input Delta sets
        ``L1^0 = L0 - Delta`` and ``L2^0 = L0 + Delta`` (paper Sec. III).
    """

    a1: float
    b1: float
    a2: float
    b2: float
    k1: float
    k2: float
    L0: float

    def __post_init__(self):
        for name in ("a1", "b1", "a2", "b2", "k1", "k2", "L0"):
            object.__setattr__(self, name, check_positive_finite(name, getattr(self, name)))
        # magnitudes far outside what the model means are refused before any computation:
        # lengths relative to b1, k2 relative to k1 (docs/conventions.md, accepted ranges)
        for name in ("a1", "a2", "b2", "L0"):
            check_magnitude(name, getattr(self, name), self.b1, "b1")
        check_magnitude("k2", self.k2, self.k1, "k1")

    @classmethod
    def symmetric(cls, a: float = 1.1, b: float = 1.0, k: float = 1.0, L0: float = 0.7) -> Segment:
        """The paper's symmetric segment: a1 = a2 = a, b1 = b2 = b, k1 = k2 = k.

        Defaults are the paper's example a/b = 1.1, L0/b = 0.7 with b = 1, k = 1.
        """
        for name, value in (("a", a), ("b", b), ("k", k), ("L0", L0)):
            check_positive_finite(name, value)
        return cls(a1=a, b1=b, a2=a, b2=b, k1=k, k2=k, L0=L0)

    @property
    def is_symmetric(self) -> bool:
        """True when both triangles and both springs are equal."""
        return self.a1 == self.a2 and self.b1 == self.b2 and self.k1 == self.k2

    @property
    def c1(self) -> float:
        """Distance from the joint O to a base corner of triangle 1."""
        return math.hypot(self.a1, self.b1)

    @property
    def c2(self) -> float:
        """Distance from the joint O to a base corner of triangle 2."""
        return math.hypot(self.a2, self.b2)

    @property
    def beta12(self) -> float:
        """``atan(a1/b1) + atan(a2/b2)``: the angle theta_1 = theta_2 at q = 0 (rad)."""
        return math.atan2(self.a1, self.b1) + math.atan2(self.a2, self.b2)

    @property
    def joint_limit(self) -> float:
        """Geometric joint limit ``q_lim = pi - beta12`` (rad).

        At ``|q| = q_lim`` an edge of the distal triangle lies on an edge of the proximal one
        (the triangles occupy the directions ``pi +- atan(a1/b1)`` and ``q +- atan(a2/b2)``
        seen from O); admissible angles are ``|q| < q_lim``.
        """
        return math.pi - self.beta12

    @property
    def length_scale(self) -> float:
        """``b = b1``: the length unit of tolerances and accepted ranges (conventions.md)."""
        return self.b1

    @property
    def stiffness_scale(self) -> float:
        """``k = (k1 + k2) / 2``: the stiffness unit of tolerances and accepted ranges."""
        return 0.5 * (self.k1 + self.k2)

    @property
    def rest_lengths_nominal(self) -> tuple[float, float]:
        """``(L0, L0)``: the rest lengths for Delta = 0."""
        return (self.L0, self.L0)


# --------------------------------------------------------------------------------------
# Geometry, energy, torque, stiffness (eq. 1)


def _thetas(seg: Segment, q):
    q = np.asarray(q, dtype=float)
    return seg.beta12 + q, seg.beta12 - q


def spring_lengths(seg: Segment, q) -> np.ndarray:
    """Spring lengths ``(L1, L2)`` at angle q.

    Parameters
    ----------
    seg : Segment
    q : array_like, shape (...)
        Joint angle (rad).

    Returns
    -------
    lengths : ndarray, shape (..., 2)
    """
    th1, th2 = _thetas(seg, q)
    c1, c2 = seg.c1, seg.c2
    # law of cosines; clip at 0 so that rounding at the joint limit of equal triangles
    # (where L1 -> 0) cannot give sqrt of a tiny negative number.
    s = c1 * c1 + c2 * c2
    L1 = np.sqrt(np.maximum(s + 2.0 * c1 * c2 * np.cos(th1), 0.0))
    L2 = np.sqrt(np.maximum(s + 2.0 * c1 * c2 * np.cos(th2), 0.0))
    return np.stack([L1, L2], axis=-1)


def _rest(seg: Segment, rest_lengths):
    r = np.asarray(rest_lengths, dtype=float)
    if r.shape[-1:] != (2,):
        raise invalid(f"rest_lengths must have trailing shape (2,), got shape {r.shape}")
    return r[..., 0], r[..., 1]


def rest_lengths_from_delta(seg: Segment, delta) -> np.ndarray:
    """Rest lengths ``(L0 - Delta, L0 + Delta)`` for control input Delta (paper Sec. III).

    Returns
    -------
    rest_lengths : ndarray, shape (..., 2)
    """
    delta = np.asarray(delta, dtype=float)
    return np.stack([seg.L0 - delta, seg.L0 + delta], axis=-1)


def spring_energy(seg: Segment, q, rest_lengths) -> np.ndarray:
    """Elastic energy ``E = k1 (L1 - L1^0)^2 / 2 + k2 (L2 - L2^0)^2 / 2``.

    Parameters
    ----------
    q : array_like, shape (...)
    rest_lengths : array_like, shape (..., 2)

    Returns
    -------
    energy : ndarray, shape (...)
    """
    r1, r2 = _rest(seg, rest_lengths)
    L = spring_lengths(seg, q)
    return 0.5 * seg.k1 * (L[..., 0] - r1) ** 2 + 0.5 * seg.k2 * (L[..., 1] - r2) ** 2


def _sin_over_length(seg: Segment, q):
    """``c1 c2 sin(theta_i) / L_i`` for i = 1, 2, finite up to the joint limit.

    For equal triangles (c1 = c2 = c) this is ``c sin(theta_i / 2)`` exactly (L_i =
    2 c cos(theta_i / 2)), which stays finite where L1 -> 0 at the limit; the general form
    divides by L_i, which is positive for |q| < q_lim whenever c1 != c2.
    """
    th1, th2 = _thetas(seg, q)
    if seg.c1 == seg.c2:
        c = seg.c1
        return c * np.sin(0.5 * th1), c * np.sin(0.5 * th2)
    L = spring_lengths(seg, q)
    cc = seg.c1 * seg.c2
    return cc * np.sin(th1) / L[..., 0], cc * np.sin(th2) / L[..., 1]


def torque(seg: Segment, q, rest_lengths) -> np.ndarray:
    """Spring torque ``M(q) = M1 + M2`` on the distal triangle (eq. 1), CCW positive.

    ``M1 = +k1 (1 - L1^0/L1) c1 c2 sin(theta_1)``,
    ``M2 = -k2 (1 - L2^0/L2) c1 c2 sin(theta_2)``; ``M = -dE/dq``.

    Parameters
    ----------
    q : array_like, shape (...)
    rest_lengths : array_like, shape (..., 2)

    Returns
    -------
    M : ndarray, shape (...)
    """
    r1, r2 = _rest(seg, rest_lengths)
    th1, th2 = _thetas(seg, q)
    cc = seg.c1 * seg.c2
    g1, g2 = _sin_over_length(seg, q)
    return seg.k1 * (cc * np.sin(th1) - r1 * g1) - seg.k2 * (cc * np.sin(th2) - r2 * g2)


def stiffness(seg: Segment, q, rest_lengths) -> np.ndarray:
    """Rotational stiffness ``K = -dM/dq = d^2E/dq^2`` (analytic).

    ``K = sum_i k_i c1 c2 [L_i^0 c1 c2 sin^2(theta_i) / L_i^3 - (1 - L_i^0/L_i) cos(theta_i)]``.

    Parameters
    ----------
    q : array_like, shape (...)
    rest_lengths : array_like, shape (..., 2)

    Returns
    -------
    K : ndarray, shape (...)
    """
    r1, r2 = _rest(seg, rest_lengths)
    th1, th2 = _thetas(seg, q)
    cc = seg.c1 * seg.c2
    if seg.c1 == seg.c2:
        # Equal triangles: L_i = 2c cos(theta_i/2), c^2 sin(theta_i)/L_i = c sin(theta_i/2);
        # d/dq of r_i c sin(theta_i/2) is the finite form of the term above.
        c = seg.c1
        k1 = cc * np.cos(th1) - 0.5 * r1 * c * np.cos(0.5 * th1)
        k2 = cc * np.cos(th2) - 0.5 * r2 * c * np.cos(0.5 * th2)
        return -(seg.k1 * k1 + seg.k2 * k2)
    L = spring_lengths(seg, q)
    L1, L2 = L[..., 0], L[..., 1]
    t1 = r1 * cc * np.sin(th1) ** 2 / L1**3 - (1.0 - r1 / L1) * np.cos(th1)
    t2 = r2 * cc * np.sin(th2) ** 2 / L2**3 - (1.0 - r2 / L2) * np.cos(th2)
    return cc * (seg.k1 * t1 + seg.k2 * t2)


def torque_delta_derivative(seg: Segment, q) -> np.ndarray:
    """``dM/dDelta`` at angle q: M is affine in Delta (rest lengths ``L0 -+ Delta``).

    ``dM/dDelta = k1 c1 c2 sin(theta_1)/L1 + k2 c1 c2 sin(theta_2)/L2``; for the symmetric
    segment it is ``2 k a cos(q/2) > 0`` (eq. 3).

    Returns
    -------
    dM_dDelta : ndarray, shape (...)
    """
    g1, g2 = _sin_over_length(seg, q)
    return seg.k1 * g1 + seg.k2 * g2


def stiffness_delta_derivative(seg: Segment, q) -> np.ndarray:
    """``dK/dDelta`` at angle q (K is affine in Delta too)."""
    r_plus = rest_lengths_from_delta(seg, 1.0)
    r_zero = rest_lengths_from_delta(seg, 0.0)
    # K is affine in the rest lengths, so the difference of two evaluations is exact.
    return stiffness(seg, q, r_plus) - stiffness(seg, q, r_zero)


def torque_symmetric(q, delta, a: float, b: float, k: float, L0: float) -> np.ndarray:
    """Eq. (3): ``M = 2k[(b^2 - a^2) sin q - L0 b sin(q/2) + Delta a cos(q/2)]``.

    The symmetric segment's torque with rest lengths ``L0 -+ Delta``; equal to :func:`torque`.
    """
    q = np.asarray(q, dtype=float)
    return (
        2.0
        * k
        * ((b * b - a * a) * np.sin(q) - L0 * b * np.sin(0.5 * q) + delta * a * np.cos(0.5 * q))
    )


def control_input_symmetric(q, m_ext, a: float, b: float, k: float, L0: float) -> np.ndarray:
    """Eq. (4)/(5) corrected: the Delta that makes ``M(q) + M_ext = 0`` for the symmetric segment.

    ``Delta = [-M_ext/(2k) + L0 b sin(q/2) - (b^2 - a^2) sin q] / (a cos(q/2))``.

    The paper prints ``+M_ext/2k``; solving eq. (3) with ``M_q + M_ext = 0`` gives the minus
    sign (see ``docs/conventions.md``).
    """
    q = np.asarray(q, dtype=float)
    num = (
        -np.asarray(m_ext, dtype=float) / (2.0 * k)
        + L0 * b * np.sin(0.5 * q)
        - (b * b - a * a) * np.sin(q)
    )
    return num / (a * np.cos(0.5 * q))


def monotonicity_threshold(a: float, b: float) -> float:
    """Eq. (2): the symmetric segment's M(q) with equal rest lengths is monotonic iff
    ``L0 > 2b (1 - (a/b)^2)``; this returns the right-hand side.

    It is the condition ``K(q=0) = k (L0 b - 2 (b^2 - a^2)) > 0`` (stiffness of eq. 3 at
    q = 0, Delta = 0).
    """
    return 2.0 * b * (1.0 - (a / b) ** 2)


def satisfies_monotonicity(seg: Segment) -> bool:
    """Eq. (2) for a symmetric segment; for a general one, ``K(0) > 0`` with rest lengths L0."""
    if seg.is_symmetric:
        return seg.L0 > monotonicity_threshold(seg.a1, seg.b1)
    return bool(stiffness(seg, 0.0, seg.rest_lengths_nominal) > 0.0)


# --------------------------------------------------------------------------------------
# Equilibria


@dataclass(frozen=True)
class Equilibrium:
    """One equilibrium ``M(q) + M_ext = 0`` of a segment."""

    q: float
    stiffness: float
    stable: bool


@dataclass(frozen=True)
class EquilibriaResult:
    """All equilibria inside the joint limits, sorted by q.

    Attributes
    ----------
    equilibria : tuple of Equilibrium
    rest_lengths : tuple of float
        ``(L1^0, L2^0)`` of the request.
    m_ext : float
        External torque of the request.
    success, status, message
        Always True / ``"ok"`` / ``""``: an empty list is a valid answer (invalid input
        raises instead).
    """

    equilibria: tuple[Equilibrium, ...]
    rest_lengths: tuple[float, float]
    m_ext: float
    success: bool = True
    status: str = OK
    message: str = ""

    @property
    def q(self) -> np.ndarray:
        """Equilibrium angles, shape (m,)."""
        return np.array([e.q for e in self.equilibria])

    @property
    def stable(self) -> np.ndarray:
        """Stability verdicts, shape (m,)."""
        return np.array([e.stable for e in self.equilibria], dtype=bool)


_SCAN_POINTS = 4001


def equilibria(
    seg: Segment, rest_lengths, m_ext: float = 0.0, *, scan_points: int = _SCAN_POINTS
) -> EquilibriaResult:
    """All solutions of ``M(q) + M_ext = 0`` with ``|q| < q_lim``, each with K and stability.

    Method: the critical points of ``f = M + M_ext`` (zeros of K) are bracketed on a dense
    grid and refined with Brent's method; between consecutive critical points f is
    monotonic, so each such piece holds at most one root, found by Brent's method where f
    changes sign. A critical point where ``f`` vanishes (within rounding) is a double root
    and is reported with its (zero) stiffness as not stable. Roots closer together than the
    grid spacing (2 q_lim / scan_points) of K could be missed only where K itself has two
    zeros inside one grid cell.

    Parameters
    ----------
    seg : Segment
    rest_lengths : array_like, shape (2,)
        ``(L1^0, L2^0)``; must be positive and finite.
    m_ext : float
        External torque on the distal triangle, CCW positive.

    Returns
    -------
    EquilibriaResult
    """
    r = as_finite_array("rest_lengths", rest_lengths, shape_tail=(2,))
    if r.shape != (2,):
        raise invalid(f"rest_lengths must be two numbers (L1_0, L2_0), got shape {r.shape}")
    if np.any(r <= 0):
        raise invalid(f"rest_lengths must be positive, got {r.tolist()}")
    m_arr = as_finite_array("m_ext", m_ext)
    if m_arr.ndim != 0:
        raise invalid(f"m_ext must be a scalar, got shape {m_arr.shape}")
    m_ext = float(m_arr)
    qlim = seg.joint_limit
    # stay strictly inside the open interval |q| < q_lim
    edge = qlim * (1.0 - 1e-12)
    grid = np.linspace(-edge, edge, int(scan_points))

    def f(x):
        return float(torque(seg, x, r)) + m_ext

    def kfun(x):
        return float(stiffness(seg, x, r))

    Kg = stiffness(seg, grid, r)
    crit = []
    for i in np.flatnonzero(np.sign(Kg[:-1]) * np.sign(Kg[1:]) < 0):
        crit.append(brentq(kfun, grid[i], grid[i + 1], xtol=1e-15, rtol=1e-15, maxiter=200))
    crit.extend(grid[np.flatnonzero(Kg == 0.0)].tolist())
    nodes = np.unique(np.concatenate([[-edge], np.asarray(crit, dtype=float), [edge]]))
    fn = np.array([f(x) for x in nodes])
    # scale of the torque for a rounding-level tolerance on double roots
    scale = (seg.k1 + seg.k2) * seg.c1 * seg.c2 + abs(m_ext)
    tol = 1e-12 * scale
    roots: list[float] = []
    for j in range(len(nodes) - 1):
        lo, hi, flo, fhi = nodes[j], nodes[j + 1], fn[j], fn[j + 1]
        if flo == 0.0:
            roots.append(lo)
        elif flo * fhi < 0:
            roots.append(brentq(f, lo, hi, xtol=1e-15, rtol=1e-15, maxiter=200))
    if fn[-1] == 0.0:
        roots.append(nodes[-1])
    # tangent (double) roots at interior critical points
    for j in range(1, len(nodes) - 1):
        if abs(fn[j]) <= tol and all(abs(nodes[j] - x) > 1e-9 for x in roots):
            roots.append(nodes[j])
    roots.sort()
    roots = _merge_degenerate(roots, f, tol)
    eqs = []
    for x in roots:
        K = kfun(x)
        eqs.append(Equilibrium(q=float(x), stiffness=K, stable=bool(K > 0.0)))
    return EquilibriaResult(
        equilibria=tuple(eqs), rest_lengths=(float(r[0]), float(r[1])), m_ext=m_ext
    )


def _merge_degenerate(roots: list[float], f, tol: float) -> list[float]:
    """Merge roots that rounding split off one multiple root.

    Exactly at the eq. (2) threshold ``M(q)`` has a triple root at 0; rounding of ``K(0)``
    at the 1e-16 level turns it into three roots a few 1e-6 rad apart with ``|f|`` below
    ``tol`` all the way between them. Consecutive roots with ``|f| <= tol`` on a fine sample
    of the interval between them are one equilibrium: keep the one where ``|f|`` is smallest.
    """
    if len(roots) < 2:
        return roots
    clusters = [[roots[0]]]
    for x in roots[1:]:
        lo = clusters[-1][-1]
        probe = np.linspace(lo, x, 17)
        if np.all(np.abs([f(t) for t in probe]) <= tol):
            clusters[-1].append(x)
        else:
            clusters.append([x])
    return [min(c, key=lambda t: (abs(f(t)), abs(t))) for c in clusters]


# --------------------------------------------------------------------------------------
# Control law (eq. 4, 5)


@dataclass(frozen=True)
class ControlLawResult:
    """Control input for a desired angle and external torque (eq. 4-5).

    Arrays have the broadcast shape of ``q`` and ``m_ext`` (0-d arrays for scalar input).

    Attributes
    ----------
    q, m_ext : ndarray
        The request.
    delta : ndarray
        Control input Delta; NaN where status is ``joint_limits`` or ``singular_control``.
    rest_lengths : ndarray, shape (..., 2)
        ``(L0 - Delta, L0 + Delta)``.
    stiffness : ndarray
        ``K = -dM/dq`` of the configuration reached with this Delta.
    sensitivity : ndarray
        ``dDelta/dq`` of the control law at fixed M_ext; equals ``K / (dM/dDelta)``.
    stable : ndarray of bool
        ``K > 0``.
    status : ndarray of str
        ``"ok"``, ``"joint_limits"``, ``"singular_control"`` or ``"nonpositive_rest_length"``.
    success : ndarray of bool
        ``status == "ok"``. Stability is reported as data and does not fail the result.
    message : str
        Explanation of the first failure, empty on success.
    """

    q: np.ndarray
    m_ext: np.ndarray
    delta: np.ndarray
    rest_lengths: np.ndarray
    stiffness: np.ndarray
    sensitivity: np.ndarray
    stable: np.ndarray
    status: np.ndarray
    success: np.ndarray
    message: str


def control_law(seg: Segment, q, m_ext=0.0) -> ControlLawResult:
    """Delta that puts the segment in equilibrium at angle q under external torque M_ext.

    M is affine in Delta: ``M(q; Delta) = M(q; 0) + Delta dM/dDelta(q)``, so
    ``M(q) + M_ext = 0`` gives ``Delta = -(M_ext + M(q; 0)) / (dM/dDelta)`` in closed form for
    any segment. For the symmetric segment this is eq. (5) with the sign of M_ext corrected
    (:func:`control_input_symmetric`), and eq. (4) for ``M_ext = 0``.

    Parameters
    ----------
    seg : Segment
    q : array_like, shape (...)
        Desired joint angle (rad), ``|q| < q_lim``.
    m_ext : array_like, shape (...)
        External torque on the distal triangle, CCW positive; broadcasts with q.

    Returns
    -------
    ControlLawResult

    Raises
    ------
    DualTriangleError
        ``invalid_parameters`` for non-finite q or m_ext.
    """
    q = as_finite_array("q", q)
    m_ext = as_finite_array("m_ext", m_ext)
    q, m_ext = np.broadcast_arrays(q, m_ext)
    q = q.astype(float, copy=True)
    m_ext = m_ext.astype(float, copy=True)
    qlim = seg.joint_limit
    beyond = np.abs(q) >= qlim
    qs = np.where(beyond, 0.0, q)  # evaluate the formulas only inside the limits

    dM = torque_delta_derivative(seg, qs)
    M0 = torque(seg, qs, rest_lengths_from_delta(seg, np.zeros_like(qs)))
    scale = (seg.k1 + seg.k2) * max(seg.c1, seg.c2)
    singular = (np.abs(dM) <= 1e-12 * scale) & ~beyond
    dM_safe = np.where(singular, 1.0, dM)
    delta = -(m_ext + M0) / dM_safe
    rest = rest_lengths_from_delta(seg, delta)
    K = stiffness(seg, qs, rest)
    sens = K / dM_safe
    nonpos = np.any(rest <= 0.0, axis=-1) & ~beyond & ~singular

    bad = beyond | singular
    delta = np.where(bad, np.nan, delta)
    rest = np.where(bad[..., None], np.nan, rest)
    K = np.where(bad, np.nan, K)
    sens = np.where(bad, np.nan, sens)

    status = np.full(q.shape, OK, dtype=object)
    status[nonpos] = "nonpositive_rest_length"
    status[singular] = "singular_control"
    status[beyond] = "joint_limits"
    message = ""
    if np.any(beyond):
        x = q[beyond].flat[0]
        message = f"q = {float(x)!r} rad is at or beyond the joint limit |q| < {qlim!r} rad"
    elif np.any(singular):
        x = q[singular].flat[0]
        message = f"dM/dDelta = 0 at q = {float(x)!r} rad: the angle cannot be controlled by Delta"
    elif np.any(nonpos):
        i = np.flatnonzero(nonpos.ravel())[0]
        message = (
            f"rest lengths {rest.reshape(-1, 2)[i].tolist()} for q = {float(q.ravel()[i])!r} rad, "
            f"m_ext = {float(m_ext.ravel()[i])!r} are not all positive"
        )
    return ControlLawResult(
        q=q,
        m_ext=m_ext,
        delta=delta,
        rest_lengths=rest,
        stiffness=K,
        sensitivity=sens,
        stable=np.asarray(K > 0.0),
        status=status,
        success=np.asarray(status == OK),
        message=message,
    )
