"""Collision-free paths among obstacles: dynamic programming over the free solution sets (issue 12).

Given end-point waypoints ``T_1 .. T_N`` and a start configuration q0, :func:`plan_path`
returns one configuration per waypoint such that every waypoint's configuration reaches its
target and is feasible (every constraint of :mod:`constraints`, obstacles and self-collision
included), the straight joint-space motion between consecutive configurations (and from q0 to
the first) stays feasible, and the path cost ``sum_k objective(q_k, q_{k-1})``
(:func:`redundancy.objective_value`, q_0 = q0) is the smallest among such paths through the
sampled configurations.

Method (n = 3; the arm's solution set for one target is the union of the (piece, branch)
curves of :mod:`_n3`):

1. **Nodes** of waypoint k: ``samples`` values of s (uniform on [0, 1], ends included) on every
   (piece, branch) of ``_n3._pieces`` through ``_n3._point`` (as :mod:`_feasible_n3` samples
   them), kept where :func:`constraints.feasible_mask` of :func:`constraints.constraint_values`
   holds; plus the per-waypoint greedy chain (:func:`feasible.resolve`'s exact feasible optimum
   of waypoint k from the greedy configuration of waypoint k - 1, from q0 for the first), so
   the greedy path is one of the paths the search sees, and for the first waypoint the exact
   feasible optimum from q0.
2. **Edges** k -> k + 1 (and q0 -> waypoint 1): allowed when the straight motion
   ``q_a + t (q_b - q_a)``, t in [0, 1], stays feasible; the edge cost is
   ``objective(q_b, q_a)``. Obstacles and self-collision (:func:`_trace`, compiled): first 15
   equally spaced interior points (a quick rejection), then conservative advancement from q_a:
   from a checked point with margin m (the smallest of ``distance - clearance`` and the self
   distance) the next is ``max(check_step, m / (2 sum_i R_i))`` further in the largest joint,
   so the checked points are at most ``check_step`` apart where the margin is small and every
   skipped point keeps at least m / 2 (the Lipschitz bound below). The other constraints
   (rest lengths, stiffness, load margin) at ``ceil(max_i |dq_i| / check_step)`` equal
   sub-steps (every 8th first), under the loads of both waypoints when they differ.
3. **Dynamic programming** layer by layer, lazily: for every node b of layer k + 1 the
   predecessors a are taken in increasing order of ``D(a) + cost(a, b)`` and the first whose
   edge is allowed is b's best (so edges that cost more than the best allowed one are never
   checked: that is the pruning); the candidates are checked in vectorised batches (1, 2, 4,
   ... per node and round). A waypoint without nodes (no feasible configuration reaches it)
   or without an allowed edge from the previous solved layer is passed over (its q NaN) and
   the next one continues from the last solved layer, as :func:`pipeline.solve_path` does.

Statuses per waypoint: ``ok``; ``unreachable`` (outside the workspace or the joint limits of
joints 1 and 3); ``collision`` / ``infeasible`` (no feasible configuration reaches the target:
the obstacles alone exclude it, or with other constraints; :func:`feasible.blocking_status` of
:func:`feasible.resolve`'s blocking names, its message kept); ``motion_blocked`` (feasible
configurations exist, but no straight joint-space motion from any solved configuration of the
previous solved waypoint to any of them stays feasible at the check resolution);
``start_infeasible`` (every waypoint, when q0 itself violates the constraints).

Resolution (the missed penetration): a joint motion dq moves an outline point at distance R_i
from joint i by at most ``sum_i R_i |dq_i|``. With R_i bounded by the links from joint i to
the last joint plus the largest triangle-corner radius (:func:`lever_arms`), a sub-step of at
most h in every joint moves every outline point by at most ``h sum_i R_i``, and between two
checked points at most h apart (both with distance > c) the signed distance to an obstacle
(1-Lipschitz in the displacement of the moving set) dips by at most half of that: the
**missed penetration**
``delta = h sum_i R_i / 2``. The same bound holds for the self distance (the relative motion of
two parts is that of the joints between them). The default ``check_step`` makes
``delta = clearance / 2``, so every point of the swept motion keeps a distance of more than
``clearance / 2 > 0`` from every obstacle (it is collision-free) and its checked points more than
``clearance``; with clearance 0 the default is 0.005 rad and delta is stated in
:attr:`ObstaclePath.resolution` (the motion is then only checked, not guaranteed, between
sub-steps). The other constraints (rest lengths, stiffness, joint ranges) are checked at the
sub-steps only; the joint limits and ranges are boxes, convex, so they hold on every straight
motion between feasible ends.

Exactness: the cost is the minimum over the paths whose configurations are nodes (step 1) and
whose edges pass the check (step 2) -- exact dynamic programming on that graph; the continuous
optimum is approached as ``samples`` grows. Steps whose largest joint motion exceeds
:data:`transition.PATH_THRESHOLD` (0.1 rad) are reported (:attr:`ObstaclePath.long_step`): the
pipeline inserts a quasi-static transition there; the collision check here is the same for
them (sub-steps of ``check_step``).

n >= 4 (the solution set of one target is (n - 2)-dimensional; :func:`_dp_general`): the
layers are built waypoint by waypoint, interleaved with the dynamic programming. The
candidate nodes of waypoint k are (a) the greedy chain's configuration (as for n = 3), (b)
every kept node of the previous solved layer (q0 for the first) projected onto target k by
damped Newton steps on ``p(q) = T_k`` with the minimum-norm correction
``dq = J^T (J J^T)^-1 (T_k - p(q))`` (:func:`_project`: a node near its parent, so the edge
from it is short), (c) ``samples`` random configurations (free angles q_1 .. q_{n-2} uniform
in the joint box, the last two joints in closed form, eq. (7) for the two-link tail, both
elbows) and (d) ``samples`` local ones (the cheapest quarter of the previous kept layer,
perturbed by normal noise of :data:`LOCAL_SPREAD` rad per joint, projected); every candidate
reaches its target to 1e-12 b (checked: ``|p(q) - T_k| <= 1e-12 b``, else dropped) and is
feasible (:func:`constraints.feasible_mask`). The same lazy relaxation (:func:`_relax`) and
motion check (:func:`check_motion`: the lever arms and the missed penetration hold for any
n) give every candidate its cost; the reachable ones are then capped at ``max_nodes``
(:data:`MAX_NODES`): the greedy node, the ``max_nodes // 2`` cheapest, then a farthest-point
spread in joint space (:func:`_spread`). The random draws come from
``numpy.random.default_rng(seed)``: the plan is reproducible for a given seed. A target
outside the workspace annulus (:func:`redundancy.workspace_radii`, 1e-12 b) is
``unreachable``; one with no feasible candidate ``collision`` / ``infeasible`` from the
feasible resolution's blocking names.

What n >= 4 guarantees: every returned configuration reaches its target to 1e-12 b and is
feasible; every straight motion between consecutive configurations (q0 first) is checked
exactly as for n = 3 (collision-free with more than ``clearance - missed`` (= clearance / 2
by default) at every point, the other constraints at the sub-steps); the cost is the
minimum over the paths through the kept nodes (exact dynamic programming on that pruned,
sampled graph: a node dropped by the cap is not revisited), so it is at most the greedy
chain's cost when the greedy chain's motion passes the check (its nodes are always kept),
but it is NOT the global optimum over the continuous solution sets, and a waypoint the
sampled graph cannot reach is ``motion_blocked`` even if some collision-free motion exists.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike

from . import _n3, _stages, feasible, kinematics, loads, redundancy, statics
from . import constraints as C
from . import obstacles as ob
from . import transition as _transition
from ._jit import parallel_kernel, prange
from .constraints import Constraints
from .errors import as_finite_array, check_arm, invalid
from .manipulator import Manipulator
from .obstacles import distances_one

__all__ = [
    "DEFAULT_STEP_NO_CLEARANCE",
    "MAX_NODES",
    "SAMPLES",
    "SAMPLES_GENERAL",
    "ObstaclePath",
    "check_motion",
    "clearance_profile",
    "confirm",
    "lever_arms",
    "missed_penetration",
    "path_figure",
    "plan_path",
]

#: Samples of s per (piece, branch) curve and waypoint (n = 3).
SAMPLES = 128
#: n >= 4: random samples (and as many local ones) per waypoint.
SAMPLES_GENERAL = 64
#: check_step (rad) when the clearance is 0 (no step makes a zero bound).
DEFAULT_STEP_NO_CLEARANCE = 0.005
#: Points per constraint evaluation batch (memory: about 50 floats per point).
_BATCH_POINTS = 200_000
#: Equally spaced interior points at which a motion is tried first (pre-rejection).
PROBES = 16
#: First-pass stride of the edge check (every 8th sub-step, then the rest).
_STRIDE = 8
#: n >= 4: the most nodes kept per waypoint after its dynamic-programming step (the layer cap).
MAX_NODES = 128
#: n >= 4: random draws of the free angles q_1 .. q_{n-2} per kept random node (rejection).
_DRAWS = 16
#: n >= 4: standard deviation (rad) of the perturbations of the local samples.
LOCAL_SPREAD = 0.15
#: n >= 4: Newton iterations of a projection onto the next target (it converges in 3-6).
_NEWTON_ITER = 30

OBJECTIVES = ("min-norm", "sum-abs", "max-abs")


@dataclass(frozen=True)
class ObstaclePath:
    """A planned path (see the module docstring).

    Attributes
    ----------
    q : ndarray, shape (N, n)
        Configuration per waypoint (rad; NaN where not solved).
    status : tuple of str, length N
        ``ok``, ``unreachable``, ``collision``, ``infeasible``, ``motion_blocked`` or
        ``start_infeasible``.
    messages : tuple of str, length N
        ``""`` for ok, else the reason in words.
    step_cost : ndarray, shape (N,)
        ``objective(q_k, q_prev)`` with q_prev the previous solved configuration (q0 first);
        NaN where not solved.
    cost : float
        Sum of the step costs of the solved waypoints.
    greedy_cost : float
        The same sum for the per-waypoint greedy chain (feasible.resolve from the previous
        greedy configuration), NaN when a greedy waypoint fails.
    greedy_motion_ok : bool
        Whether every greedy step's motion passes the same check (False: the greedy chain
        collides or violates a constraint between waypoints).
    step_distance : ndarray, shape (N,)
        Smallest signed distance to the obstacles (and to itself) over the checked points of
        the motion into waypoint k (sub-steps and both ends; b), NaN where not solved.
    min_distance : float
        The smallest of them: the clearance met along the whole swept motion, at the
        checked points (every point keeps at least ``min_distance - missed``).
    missed : float
        The largest possible missed penetration between sub-steps (b).
    check_step : float
        The largest joint motion per sub-step (rad).
    long_step : ndarray of bool, shape (N,)
        The motion into waypoint k exceeds :data:`transition.PATH_THRESHOLD` in the largest joint.
    nodes : ndarray of int, shape (N,)
        Feasible configurations sampled per waypoint (the graph's layer sizes; n >= 4: the
        feasible candidates before the cap of ``max_nodes``).
    resolution : str
        The check resolution and the discretisation, in words.
    q0 : ndarray, shape (n,)
        The start configuration.
    targets : ndarray, shape (N, 2)
        The waypoints.
    """

    q: np.ndarray
    status: tuple[str, ...]
    messages: tuple[str, ...]
    step_cost: np.ndarray
    cost: float
    greedy_cost: float
    greedy_motion_ok: bool
    step_distance: np.ndarray
    min_distance: float
    missed: float
    check_step: float
    long_step: np.ndarray
    nodes: np.ndarray
    resolution: str
    q0: np.ndarray
    targets: np.ndarray

    @property
    def success(self) -> bool:
        """Every waypoint ok."""
        return all(s == "ok" for s in self.status)


def lever_arms(arm: Manipulator) -> np.ndarray:
    """R_i (n,): a bound on the distance from joint i to any point of the moving outline it
    carries (the links from joint i to joint n plus the largest triangle-corner radius; b)."""
    links = np.asarray(arm.link_lengths, dtype=float)
    corner = max(max(math.hypot(s.a1, s.b1), math.hypot(s.a2, s.b2)) for s in arm.segments)
    # joint i (at the start of link i) carries the distal triangle of segment i and everything
    # after joint i + 1; the farthest outline point is a corner of a triangle at a later joint,
    # at most the links up to the last joint (l_i + ... + l_{n-1}) plus a corner radius away
    # (the last link ends at the end-point, the mid-point of the last triangle's far edge)
    tail = np.cumsum(links[::-1])[::-1] - links[-1]  # l_i + ... + l_{n-1}
    return tail + corner


def missed_penetration(arm: Manipulator, check_step: float) -> float:
    """The largest signed-distance dip between two checked sub-steps of at most
    ``check_step`` rad in every joint: ``check_step * sum_i R_i / 2`` (b)."""
    return 0.5 * float(check_step) * float(np.sum(lever_arms(arm)))


def _default_step(arm: Manipulator, clearance: float) -> float:
    if clearance > 0.0:
        return clearance / float(np.sum(lever_arms(arm)))  # missed = clearance / 2
    return DEFAULT_STEP_NO_CLEARANCE


def _distance_columns(arm: Manipulator, c: Constraints) -> slice:
    n = arm.n
    start = 11 * n + 2
    return slice(start, start + len(c.obstacles) + (1 if c.obstacles else 0))


def _sub_points(QA: np.ndarray, QB: np.ndarray, step: float):
    """Interior sub-step points of every edge: (P (M, n), edge index (M,), sub-step j (M,))."""
    d = np.max(np.abs(QB - QA), axis=1)
    nsub = np.maximum(1, np.ceil(d / step)).astype(np.int64)
    rep = nsub - 1
    idx = np.repeat(np.arange(len(QA)), rep)
    start = np.cumsum(rep) - rep
    j = np.arange(idx.size) - start[idx] + 1
    t = j / nsub[idx]
    P = QA[idx] + t[:, None] * (QB - QA)[idx]
    return P, idx, j


def _feasible_rows(arm, P, forces, c, lay) -> np.ndarray:
    ok = np.ones(len(P), dtype=bool)
    for s in range(0, len(P), _BATCH_POINTS):
        blk = P[s : s + _BATCH_POINTS]
        for F in forces:
            g, _ = C.constraint_values(arm, blk, F, c)
            ok[s : s + _BATCH_POINTS] &= C.feasible_mask(g, lay)
    return ok


@parallel_kernel
def _trace_kernel(
    geom, base_offset, kind, params, verts, vcount, clearance, QA, QB, step, lever_sum, ok
):
    """Conservative advancement along every motion QA[e] -> QB[e] (see :func:`_trace`)."""
    E = QA.shape[0]
    n = QA.shape[1]
    m = kind.shape[0]
    for e in prange(E):
        out = np.empty(m + 1)
        parts = np.empty((4 * n, 3, 2))
        q = np.empty(n)
        L = 0.0
        for i in range(n):
            L = max(L, abs(QB[e, i] - QA[e, i]))
        good = True
        # pre-rejection at PROBES equally spaced interior points (a motion through an obstacle
        # usually fails at one of them: rejected without the slow advancement along its edge)
        for k in range(1, PROBES):
            t = k / PROBES
            for i in range(n):
                q[i] = QA[e, i] + t * (QB[e, i] - QA[e, i])
            distances_one(geom, base_offset, q, kind, params, verts, vcount, True, out, parts)
            margin = out[m]
            for j in range(m):
                margin = min(margin, out[j] - clearance)
            if not margin > 0.0:
                good = False
                break
        u = 0.0
        while good:
            t = 1.0 if L == 0.0 else min(u / L, 1.0)
            for i in range(n):
                q[i] = QA[e, i] + t * (QB[e, i] - QA[e, i])
            distances_one(geom, base_offset, q, kind, params, verts, vcount, True, out, parts)
            margin = out[m]
            for j in range(m):
                margin = min(margin, out[j] - clearance)
            if not margin > 0.0:
                good = False
                break
            if u >= L:
                break
            u = min(L, u + max(step, 0.5 * margin / lever_sum))
        ok[e] = good


def _trace(arm, QA, QB, c, step, lever_sum) -> np.ndarray:
    """Obstacle and self-collision check of the straight motions QA[e] -> QB[e] by
    conservative advancement: from a checked point with margin m (the smallest of ``distance -
    clearance`` and the self distance) the next is ``max(step, m / (2 sum_i R_i))`` further in
    the largest joint (every point skipped keeps a margin >= m / 2 > 0, the Lipschitz bound of
    the module docstring); at most ``step`` apart where the margin is small. Both ends are
    evaluated too."""
    kind, prm, verts, count = ob._pack(c.obstacles)
    ok = np.ones(len(QA), dtype=bool)
    _trace_kernel(
        ob.geometry(arm), float(arm.base_offset), kind, prm, verts, count, float(c.clearance),
        np.ascontiguousarray(QA), np.ascontiguousarray(QB), float(step), float(lever_sum), ok,
    )  # fmt: skip
    return ok


def _fixed(arm, QA, QB, forces, c, step) -> np.ndarray:
    """Every constraint of c at the interior sub-steps (at most ``step`` apart) of each motion."""
    lay = C.layout(arm, c)
    P, idx, j = _sub_points(QA, QB, step)
    ok = np.ones(len(QA), dtype=bool)
    if not len(P):
        return ok
    # coarse pass (every _STRIDE-th sub-step) rejects most failing edges at 1/_STRIDE the cost
    coarse = j % _STRIDE == 0
    for sel in (coarse, ~coarse):
        live = sel & ok[idx]
        if not live.any():
            continue
        good = _feasible_rows(arm, P[live], forces, c, lay)
        ok[np.unique(idx[live][~good])] = False
    return ok


def check_motion(
    arm: Manipulator,
    QA: np.ndarray,
    QB: np.ndarray,
    forces,
    constraints: Constraints,
    check_step: float,
) -> np.ndarray:
    """Whether the straight motions QA[e] -> QB[e] (E, n) stay feasible.

    Obstacles and self-collision: by conservative advancement (checked points at most
    ``check_step`` rad apart in every joint where the margin is small, further where the
    Lipschitz bound allows; missed penetration :func:`missed_penetration`). Every other
    constraint (rest lengths, stiffness, load margin; under every force of ``forces``): at the
    interior sub-steps, at most ``check_step`` apart. The ends are not evaluated (they are
    nodes, checked already).

    Returns
    -------
    ok : ndarray of bool, shape (E,)
    """
    QA = np.atleast_2d(np.asarray(QA, dtype=float))
    QB = np.atleast_2d(np.asarray(QB, dtype=float))
    ok = np.ones(len(QA), dtype=bool)
    if constraints.obstacles:
        ok = _trace(arm, QA, QB, constraints, check_step, float(np.sum(lever_arms(arm))))
    if constraints.physical and ok.any():
        phys = replace(constraints, obstacles=(), clearance=0.0)
        sel = np.flatnonzero(ok)
        ok[sel] = _fixed(arm, QA[sel], QB[sel], forces, phys, check_step)
    return ok


def _swept_distance(arm, qa, qb, c, step) -> float:
    """Smallest obstacle / self distance (b) over the ends and interior sub-steps of qa -> qb."""
    P, _, _ = _sub_points(qa[None], qb[None], step)
    P = np.concatenate([qa[None], P, qb[None]])
    g, _ = C.constraint_values(arm, P, np.zeros(2), replace(c, physical=False))
    cols = g[:, _distance_columns(arm, c)].copy()
    m = len(c.obstacles)
    cols[:, :m] += c.clearance  # back to distances
    return float(np.min(cols)) if cols.size else math.inf


def _nodes(arm, target, F, c, lay, samples):
    """Feasible samples of the solution set of ``target`` (M, 3) and whether it has pieces."""
    tb = _stages.tables(arm)
    links = np.ascontiguousarray(arm.link_lengths, dtype=float)
    limits = np.ascontiguousarray(tb.limits, dtype=float)
    pieces = np.empty((_n3.MAX_PIECES, 9))
    npieces = _n3._pieces(
        float(target[0]), float(target[1]), links, limits, float(arm.base_offset),
        float(arm.length_scale), redundancy.LIMIT_MARGIN, pieces,
    )  # fmt: skip
    if npieces == 0:
        return np.empty((0, 3)), False
    s_grid = np.linspace(0.0, 1.0, samples)
    s_grid[-1] = 1.0
    Q = np.empty((npieces * 2 * samples, 3))
    r = 0
    for p in range(npieces):
        for bsign in (1.0, -1.0):
            for s in s_grid:
                Q[r] = _n3._point(pieces[p], float(s), bsign, links)
                r += 1
    Q = Q[np.all(np.isfinite(Q), axis=1)]
    # the end-point promise of every returned configuration (``_n3._point`` keeps it; a sample
    # that did not would not be a node)
    Q = Q[np.hypot(*(kinematics.endpoint(arm, Q) - target).T) <= 1e-12 * arm.length_scale]
    g, _ = C.constraint_values(arm, Q, F, c)
    return Q[C.feasible_mask(g, lay)], True


def _joint_box(arm: Manipulator, c: Constraints) -> tuple[np.ndarray, np.ndarray]:
    """The open joint box (n,) of the limits and the ranges, LIMIT_MARGIN inside the limits."""
    lim = np.asarray(arm.joint_limits, dtype=float) - redundancy.LIMIT_MARGIN
    return np.maximum(-lim, np.asarray(c.joint_lo, dtype=float)), np.minimum(
        lim, np.asarray(c.joint_hi, dtype=float)
    )


def _closed_form_last_two(arm: Manipulator, free: np.ndarray, target, elbow) -> np.ndarray:
    """q (M, n) from the free angles q_1 .. q_{n-2} (M, n-2) and the last two joints in closed
    form (eq. 7 for joints n-1, n: the two-link arm l_{n-1}, l_n from joint n-1 to the target;
    ``elbow`` (M,) the sign of q_n); NaN rows where the target is out of the two links' reach."""
    l = np.asarray(arm.link_lengths, dtype=float)
    la, lb = l[-2], l[-1]
    phi = np.cumsum(free, axis=1)
    px = arm.base_offset + np.sum(l[:-2] * np.cos(phi), axis=1)
    py = np.sum(l[:-2] * np.sin(phi), axis=1)
    vx, vy = target[0] - px, target[1] - py
    C3 = (vx * vx + vy * vy - la * la - lb * lb) / (2.0 * la * lb)
    with np.errstate(invalid="ignore"):
        S3 = elbow * np.sqrt(1.0 - C3 * C3)  # NaN where |C3| > 1: out of reach
    qb = np.arctan2(S3, C3)
    qa = kinematics._wrap(np.arctan2(vy, vx) - np.arctan2(lb * S3, la + lb * C3) - phi[:, -1])
    return np.concatenate([free, qa[:, None], qb[:, None]], axis=1)


def _random_nodes(arm, target, c, samples, rng) -> np.ndarray:
    """Up to ``samples`` configurations (M, n) reaching ``target``: free angles q_1 .. q_{n-2}
    uniform in the joint box, the last two by the closed form (both elbows), inside the box."""
    n = arm.n
    lo, hi = _joint_box(arm, c)
    draws = _DRAWS * samples
    free = rng.uniform(lo[: n - 2], hi[: n - 2], size=(draws, n - 2))
    elbow = np.where(rng.random(draws) < 0.5, 1.0, -1.0)
    Q = _closed_form_last_two(arm, free, target, elbow)
    ok = np.all(np.isfinite(Q), axis=1) & np.all((Q > lo) & (Q < hi), axis=1)
    return Q[ok][:samples]


def _project(arm: Manipulator, Q: np.ndarray, target) -> np.ndarray:
    """Every row of Q (M, n) moved onto ``target`` by damped Newton steps on the end-point
    equation p(q) = target with the minimum-norm correction ``dq = J^T (J J^T)^-1 (T - p)``
    (each step scaled to at most 0.2 rad in the largest joint), so the result lies near its
    parent (to first order its minimum-norm projection onto the solution set); rows that do
    not converge to 1e-13 b, or leave the joint limits, come out NaN."""
    q = np.array(Q, dtype=float)
    if not len(q):
        return q
    tol = 1e-13 * arm.length_scale
    for _ in range(_NEWTON_ITER):
        r = target - kinematics.endpoint(arm, q)  # (M, 2)
        if float(np.max(np.hypot(r[:, 0], r[:, 1]))) <= tol:
            break
        J = kinematics.jacobian(arm, q)  # (M, 2, n)
        A = J @ np.swapaxes(J, 1, 2)  # (M, 2, 2)
        det = A[:, 0, 0] * A[:, 1, 1] - A[:, 0, 1] * A[:, 1, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            y0 = (A[:, 1, 1] * r[:, 0] - A[:, 0, 1] * r[:, 1]) / det
            y1 = (A[:, 0, 0] * r[:, 1] - A[:, 1, 0] * r[:, 0]) / det
        dq = J[:, 0, :] * y0[:, None] + J[:, 1, :] * y1[:, None]
        big = np.max(np.abs(dq), axis=1)
        scale = np.where(big > 0.2, 0.2 / np.where(big > 0.0, big, 1.0), 1.0)
        q = q + scale[:, None] * dq
        q[~np.all(np.isfinite(q), axis=1)] = np.nan
    err = np.hypot(*(kinematics.endpoint(arm, np.nan_to_num(q)) - target).T)
    bad = ~(err <= tol) | ~arm.within_limits(np.nan_to_num(q, nan=np.inf))
    q[bad] = np.nan
    return q


def _spread(Q: np.ndarray, D: np.ndarray, cap: int, must: int) -> np.ndarray:
    """Indices (sorted) of at most ``cap`` rows of Q kept: ``must`` (>= 0: always), the
    ``cap // 2`` cheapest by D, then the farthest-point spread of the rest in joint space
    (each next the one farthest, max-norm, from those kept), so both the good and the
    different configurations carry on."""
    M = len(Q)
    if M <= cap:
        return np.arange(M)
    keep = np.zeros(M, dtype=bool)
    if must >= 0:
        keep[must] = True
    order = np.argsort(D, kind="stable")
    for j in order:
        if keep.sum() >= cap // 2:
            break
        keep[j] = True
    dist = np.min(np.max(np.abs(Q[:, None, :] - Q[None, keep, :]), axis=2), axis=1)
    while keep.sum() < cap:
        dist[keep] = -1.0
        j = int(np.argmax(dist))
        keep[j] = True
        dist = np.minimum(dist, np.max(np.abs(Q - Q[j]), axis=1))
    return np.flatnonzero(keep)


def plan_path(
    arm: Manipulator,
    targets: ArrayLike,
    force: ArrayLike,
    q0: ArrayLike,
    objective: str = "min-norm",
    constraints: Constraints | None = None,
    *,
    samples: int | None = None,
    check_step: float | None = None,
    max_nodes: int = MAX_NODES,
    seed: int = 0,
) -> ObstaclePath:
    """A collision-free, feasible, least-cost path of configurations through the waypoints.

    Parameters
    ----------
    arm : Manipulator
        Three or more segments (n >= 4: the sampled layers of the module docstring).
    targets : array_like, shape (N, 2)
        End-point waypoints (b).
    force : array_like, shape (2,) or (N, 2)
        End-point load, one for all or one per waypoint (k b).
    q0 : array_like, shape (n,)
        Start configuration (rad).
    objective : {"min-norm", "sum-abs", "max-abs"}
        Step cost ``redundancy.objective_value(objective, q_k, q_{k-1})``.
    constraints : constraints.Constraints, optional
        Obstacles, clearance and the other constraints (default: the pipeline's own).
    samples : int, optional
        n = 3: samples of s per (piece, branch) and waypoint (default :data:`SAMPLES`);
        n >= 4: random and local samples per waypoint, of each kind (default
        :data:`SAMPLES_GENERAL`).
    check_step : float, optional
        Largest joint motion (rad) per checked sub-step; default: the one whose missed
        penetration is half the clearance (:data:`DEFAULT_STEP_NO_CLEARANCE` without one).
    max_nodes : int
        n >= 4: the most nodes kept per waypoint (default :data:`MAX_NODES`); unused for n = 3.
    seed : int
        n >= 4: seed of the random samples (``numpy.random.default_rng``); unused for n = 3.

    Returns
    -------
    ObstaclePath
    """
    check_arm(arm)
    if arm.n < 3:
        raise invalid(
            f"plan_path needs an arm of 3 or more segments (a redundant one), got {arm.n}"
        )
    if objective not in OBJECTIVES:
        raise invalid(f"objective must be one of {list(OBJECTIVES)}, got {objective!r}")
    T = as_finite_array("targets", targets, shape_tail=(2,))
    if T.ndim != 2 or T.shape[0] < 1:
        raise invalid(f"targets must have shape (N, 2), N >= 1, got shape {T.shape}")
    N, n = T.shape[0], arm.n
    F = np.broadcast_to(as_finite_array("force", force), (N, 2)).astype(float)
    q0 = arm.check_q("q0", q0).astype(float)
    c = constraints if constraints is not None else Constraints.make(arm)
    if np.shape(c.joint_lo) != (n,):
        raise invalid(
            f"constraints were made for an arm of {np.shape(c.joint_lo)[0]} segments, not {n} "
            "(Constraints.make(arm, ...) with this arm)"
        )
    lay = C.layout(arm, c)
    if samples is None:
        samples = SAMPLES if n == 3 else SAMPLES_GENERAL
    if not (isinstance(samples, int) and samples >= 2):
        raise invalid(f"samples must be an int >= 2, got {samples!r}")
    if not (isinstance(max_nodes, int) and max_nodes >= 2):
        raise invalid(f"max_nodes must be an int >= 2, got {max_nodes!r}")
    if not (isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0):
        raise invalid(f"seed must be an int >= 0, got {seed!r}")
    step = _default_step(arm, c.clearance) if check_step is None else float(check_step)
    if not (math.isfinite(step) and step > 0.0):
        raise invalid(f"check_step must be a positive number (rad), got {check_step!r}")
    missed = missed_penetration(arm, step)

    status = ["ok"] * N
    messages = [""] * N
    q_out = np.full((N, n), np.nan)
    nodes_count = np.zeros(N, dtype=np.int64)

    g0, _ = C.constraint_values(arm, q0, F[0], c)
    if not bool(C.feasible_mask(g0, lay)):
        bad = feasible.violated_names(g0, lay)
        msg = "q0 itself violates " + ", ".join(bad)
        return _empty(N, n, step, missed, ["start_infeasible"] * N, [msg] * N, q0, T)

    if n == 3:
        layers, preds, from_layer, prev_D, prev_k, greedy = _dp_n3(
            arm, T, F, q0, objective, c, lay, samples, step, status, messages, nodes_count
        )
    else:
        layers, preds, from_layer, prev_D, prev_k, greedy = _dp_general(
            arm, T, F, q0, objective, c, lay, samples, step, status, messages, nodes_count,
            max_nodes, np.random.default_rng(seed),
        )  # fmt: skip

    # backtrack from the cheapest node of the last solved layer
    if prev_k >= 0:
        j = int(np.argmin(prev_D))
        k = prev_k
        while k >= 0:
            q_out[k] = layers[k][j]
            j = int(preds[k][j])
            k = from_layer[k]

    step_cost = np.full(N, np.nan)
    step_dist = np.full(N, np.nan)
    long_step = np.zeros(N, dtype=bool)
    qp = q0
    for k in range(N):
        if status[k] != "ok":
            continue
        step_cost[k] = float(redundancy.objective_value(objective, q_out[k], qp))
        long_step[k] = float(np.max(np.abs(q_out[k] - qp))) > _transition.PATH_THRESHOLD
        if c.obstacles:
            step_dist[k] = _swept_distance(arm, qp, q_out[k], c, step)
        qp = q_out[k]
    solved = ~np.isnan(step_cost)
    cost = float(np.sum(step_cost[solved]))

    greedy_cost, greedy_ok = _greedy_summary(arm, greedy, q0, F, c, objective, step)
    finite = step_dist[np.isfinite(step_dist)]
    min_distance = float(finite.min()) if finite.size else math.inf
    return ObstaclePath(
        q=q_out,
        status=tuple(status),
        messages=tuple(messages),
        step_cost=step_cost,
        cost=cost,
        greedy_cost=greedy_cost,
        greedy_motion_ok=greedy_ok,
        step_distance=step_dist,
        min_distance=min_distance,
        missed=missed,
        check_step=step,
        long_step=long_step,
        nodes=nodes_count,
        resolution=_resolution(arm, step, missed, c.clearance, samples, max_nodes),
        q0=q0,
        targets=T,
    )


def _dp_n3(arm, T, F, q0, objective, c, lay, samples, step, status, messages, nodes_count):
    """n = 3: the node layers (``_nodes`` and the greedy chain), then the dynamic programme.

    Returns ``(layers, preds, from_layer, prev_D, prev_k, greedy)``; ``status``, ``messages``
    and ``nodes_count`` are filled in place."""
    N, n = T.shape[0], arm.n
    # greedy chain (also graph nodes) and the node layers
    layers: list[np.ndarray] = []
    greedy = np.full((N, n), np.nan)
    q_prev = q0
    for k in range(N):
        Q, has = _nodes(arm, T[k], F[k], c, lay, samples)
        if not has:
            status[k] = "unreachable"
            messages[k] = (
                f"target {T[k].tolist()} is outside the workspace or the joint limits of joints "
                "1 and 3"
            )
            layers.append(np.empty((0, n)))
            continue
        # the greedy chain's configuration (for the first waypoint: the exact feasible optimum
        # from q0) is a node too, so the greedy path is among those the search sees
        out = feasible.resolve(arm, T[k], F[k], q_prev, objective, c)
        if out.found:
            greedy[k] = out.q
            q_prev = out.q
            Q = np.concatenate([Q, out.q[None]])
        if not len(Q):
            status[k] = feasible.blocking_status(out.blocking)
            messages[k] = out.message
        layers.append(Q)
        nodes_count[k] = len(Q)

    # dynamic programming, layer by layer, from the start node
    prev_Q = q0[None]
    prev_D = np.zeros(1)
    prev_k = -1
    preds: list[np.ndarray | None] = [None] * N
    from_layer = [-2] * N
    for k in range(N):
        Q = layers[k]
        if status[k] != "ok":
            continue
        forces = [F[k]] if prev_k < 0 or np.array_equal(F[prev_k], F[k]) else [F[prev_k], F[k]]
        D, pred = _relax(arm, prev_Q, prev_D, Q, forces, c, objective, step)
        if not np.isfinite(D).any():
            status[k] = "motion_blocked"
            messages[k] = (
                f"no straight joint-space motion from any feasible configuration of "
                f"{'q0' if prev_k < 0 else f'waypoint {prev_k + 1}'} to any of the {len(Q)} "
                f"feasible sampled configurations reaching target {T[k].tolist()} stays "
                f"feasible (checked every {step:.3g} rad)"
            )
            continue
        # only the reachable nodes go on (their predecessors index the previous kept layer)
        keep = np.flatnonzero(np.isfinite(D))
        preds[k], layers[k], from_layer[k] = pred[keep], Q[keep], prev_k
        prev_Q, prev_D, prev_k = Q[keep], D[keep], k

    return layers, preds, from_layer, prev_D, prev_k, greedy


def _dp_general(
    arm, T, F, q0, objective, c, lay, samples, step, status, messages, nodes_count, cap, rng
):
    """n >= 4: the node layers built waypoint by waypoint with the dynamic programme.

    Layer k's candidates: (a) the greedy chain's configuration (``feasible.resolve`` from the
    previous greedy one, from q0 first), (b) every kept node of the previous solved layer (q0
    first) projected onto target k (:func:`_project`: short edges from their parents), (c)
    ``samples`` random configurations (:func:`_random_nodes`); kept where they reach the
    target to 1e-12 b and are feasible. After the relaxation (:func:`_relax`) the reachable
    nodes are capped at ``cap`` (:func:`_spread`, the greedy node always kept). Returns as
    :func:`_dp_n3`."""
    N, n = T.shape[0], arm.n
    b = float(arm.length_scale)
    r_min, r_max = redundancy.workspace_radii(arm)
    layers: list[np.ndarray] = [np.empty((0, n))] * N
    greedy = np.full((N, n), np.nan)
    q_greedy = q0
    prev_Q = q0[None]
    prev_D = np.zeros(1)
    prev_k = -1
    preds: list[np.ndarray | None] = [None] * N
    from_layer = [-2] * N
    for k in range(N):
        rho = math.hypot(T[k, 0] - arm.base_offset, T[k, 1])
        if not (r_min - 1e-12 * b <= rho <= r_max + 1e-12 * b):
            status[k] = "unreachable"
            messages[k] = (
                f"target {T[k].tolist()} is outside the workspace (distance {rho:.17g} b from "
                f"joint 1, the annulus is [{r_min:.17g}, {r_max:.17g}] b)"
            )
            continue
        out = feasible.resolve(arm, T[k], F[k], q_greedy, objective, c)
        parts = []
        if out.found:
            greedy[k] = out.q
            q_greedy = out.q
            parts.append(out.q[None])  # first: row 0 is the greedy node when found
        parts.append(_project(arm, prev_Q, T[k]))
        parts.append(_random_nodes(arm, T[k], c, samples, rng))
        # local samples: the cheapest kept nodes of the previous layer, perturbed (normal,
        # LOCAL_SPREAD rad per joint) and projected, to thicken the graph where good paths run
        cheap = prev_Q[np.argsort(prev_D, kind="stable")[: max(1, len(prev_Q) // 4)]]
        pick = cheap[rng.integers(0, len(cheap), samples)]
        parts.append(_project(arm, pick + rng.normal(0.0, LOCAL_SPREAD, pick.shape), T[k]))
        Q = np.concatenate(parts)
        is_greedy = np.zeros(len(Q), dtype=bool)
        is_greedy[0] = out.found
        # the end-point promise of every node (to 1e-12 b; NaN rows: projections that failed)
        sel = np.all(np.isfinite(Q), axis=1)
        sel[sel] = np.hypot(*(kinematics.endpoint(arm, Q[sel]) - T[k]).T) <= 1e-12 * b
        Q, is_greedy = Q[sel], is_greedy[sel]
        if len(Q):
            g, _ = C.constraint_values(arm, Q, F[k], c)
            sel = C.feasible_mask(g, lay)
            Q, is_greedy = Q[sel], is_greedy[sel]
        nodes_count[k] = len(Q)
        if not len(Q):
            status[k] = feasible.blocking_status(out.blocking) if out.blocking else "infeasible"
            messages[k] = out.message or (
                f"no feasible configuration reaching target {T[k].tolist()} was found "
                f"(the feasible resolution and {samples} random samples)"
            )
            continue
        forces = [F[k]] if prev_k < 0 or np.array_equal(F[prev_k], F[k]) else [F[prev_k], F[k]]
        D, pred = _relax(arm, prev_Q, prev_D, Q, forces, c, objective, step)
        if not np.isfinite(D).any():
            status[k] = "motion_blocked"
            messages[k] = (
                f"no straight joint-space motion from any kept configuration of "
                f"{'q0' if prev_k < 0 else f'waypoint {prev_k + 1}'} to any of the {len(Q)} "
                f"feasible sampled configurations reaching target {T[k].tolist()} stays "
                f"feasible (checked every {step:.3g} rad)"
            )
            continue
        # the reachable nodes go on, at most cap of them (the greedy one always: then the
        # greedy path stays in the graph and the cost is at most the greedy chain's)
        keep = np.flatnonzero(np.isfinite(D))
        g_at = np.flatnonzero(is_greedy[keep])
        keep = keep[_spread(Q[keep], D[keep], cap, int(g_at[0]) if g_at.size else -1)]
        preds[k], layers[k], from_layer[k] = pred[keep], Q[keep], prev_k
        prev_Q, prev_D, prev_k = Q[keep], D[keep], k
    return layers, preds, from_layer, prev_D, prev_k, greedy


def _resolution(arm, step, missed, clearance, samples, max_nodes) -> str:
    text = (
        f"motion checked at sub-steps of at most {step:.4g} rad in every joint: an outline "
        f"point moves at most {2 * missed:.4g} b per sub-step (lever arms "
        f"{np.round(lever_arms(arm), 4).tolist()} b), so at most {missed:.4g} b of penetration "
        f"can be missed between checked points"
    )
    if clearance > 0.0 and missed < clearance:
        text += (
            f", below the clearance {clearance:.4g} b: every point of the swept motion is "
            f"collision-free (distance > {clearance - missed:.4g} b)"
        )
    elif clearance > 0.0:
        text += f", NOT below the clearance {clearance:.4g} b"
    else:
        text += " (clearance 0: no guarantee between checked points)"
    if arm.n == 3:
        text += (
            f"; optimal over {samples} samples of s per (piece, branch) per waypoint plus the "
            "greedy feasible optima (exact dynamic programming on that graph)"
        )
    else:
        text += (
            f"; optimal over the sampled graph only (per waypoint: the greedy feasible optimum, "
            f"the previous waypoint's kept nodes projected onto the target, {samples} random "
            f"samples; at most {max_nodes} nodes kept per waypoint), not globally"
        )
    return text


def _empty(N, n, step, missed, status, messages, q0, T) -> ObstaclePath:
    return ObstaclePath(
        q=np.full((N, n), np.nan),
        status=tuple(status),
        messages=tuple(messages),
        step_cost=np.full(N, np.nan),
        cost=0.0,
        greedy_cost=math.nan,
        greedy_motion_ok=False,
        step_distance=np.full(N, np.nan),
        min_distance=math.inf,
        missed=missed,
        check_step=step,
        long_step=np.zeros(N, dtype=bool),
        nodes=np.zeros(N, dtype=np.int64),
        resolution=f"check_step {step:.4g} rad, missed penetration {missed:.4g} b",
        q0=q0,
        targets=T,
    )


def _greedy_summary(arm, greedy, q0, F, c, objective, step) -> tuple[float, bool]:
    if not np.all(np.isfinite(greedy)):
        return math.nan, False
    total = 0.0
    ok = True
    qp = q0
    for k in range(len(greedy)):
        total += float(redundancy.objective_value(objective, greedy[k], qp))
        forces = [F[k]] if k == 0 or np.array_equal(F[k - 1], F[k]) else [F[k - 1], F[k]]
        ok &= bool(check_motion(arm, qp[None], greedy[k][None], forces, c, step)[0])
        qp = greedy[k]
    return total, ok


def _relax(arm, QA, DA, QB, forces, c, objective, step):
    """D (Mb,) and predecessor (Mb,) of layer QB from layer QA with costs DA (lazy, exact)."""
    Ma, Mb = len(QA), len(QB)
    cost = redundancy.objective_value(objective, QB[None, :, :], QA[:, None, :])  # (Ma, Mb)
    total = DA[:, None] + cost
    order = np.argsort(total, axis=0, kind="stable")  # per column, cheapest first
    D = np.full(Mb, np.inf)
    pred = np.full(Mb, -1, dtype=np.int64)
    pos = np.zeros(Mb, dtype=np.int64)
    live = np.arange(Mb)
    chunk = 1
    while live.size:
        width = np.minimum(chunk, Ma - pos[live])
        # candidate edges of this round: (b, rank) pairs
        bs = np.repeat(live, width)
        start = np.cumsum(width) - width
        rank = pos[bs] + (np.arange(bs.size) - np.repeat(start, width))
        a = order[rank, bs]
        ok = check_motion(arm, QA[a], QB[bs], forces, c, step)
        # the first allowed candidate per b (ranks ascend within a b's block)
        done = np.zeros(Mb, dtype=bool)
        first = np.full(Mb, -1, dtype=np.int64)
        for e in np.flatnonzero(ok)[::-1]:  # reversed: the last write is the lowest rank
            first[bs[e]] = a[e]
        got = first[live] >= 0
        for b in live[got]:
            pred[b] = first[b]
            D[b] = total[first[b], b]
            done[b] = True
        pos[live] += width
        live = live[~done[live] & (pos[live] < Ma)]
        chunk = min(2 * chunk, 64)
    return D, pred


def confirm(arm: Manipulator, path: ObstaclePath, force: ArrayLike, q0: ArrayLike) -> np.ndarray:
    """End-point distance (b) between each solved waypoint's configuration and where the
    simulator settles when released from the previous solved configuration with the waypoint's
    rest lengths (``loads.control_inputs``); NaN where not solved or not settled.

    Returns
    -------
    err : ndarray, shape (N,)
    """
    N = len(path.q)
    F = np.broadcast_to(np.asarray(force, dtype=float), (N, 2))
    err = np.full(N, np.nan)
    qp = np.asarray(q0, dtype=float)
    for k in range(N):
        q = path.q[k]
        if not np.all(np.isfinite(q)):
            continue
        tau = loads.joint_torques(arm, q, F[k])
        ctrl = loads.control_inputs(arm, q, tau)
        sim = statics.simulate(arm, ctrl.rest_lengths, F[k], q_start=qp)
        if sim.success:
            err[k] = float(np.hypot(*(sim.endpoint - kinematics.endpoint(arm, q))))
        qp = q
    return err


class DrawnPath(Protocol):
    """What :func:`clearance_profile` and :func:`path_figure` read of a path: an
    :class:`ObstaclePath`, a :class:`motion_plan.MotionPlan`, or any object with these."""

    @property
    def q(self) -> np.ndarray: ...  # (N, n), NaN rows where not solved

    @property
    def q0(self) -> np.ndarray: ...  # (n,)

    @property
    def targets(self) -> np.ndarray: ...  # (N, 2)

    @property
    def min_distance(self) -> float: ...


def clearance_profile(
    arm: Manipulator, path: DrawnPath, obstacles, points: int = 50
) -> tuple[np.ndarray, np.ndarray]:
    """The smallest obstacle distance along the planned motion, densely.

    Parameters
    ----------
    arm : Manipulator
    path : ObstaclePath
    obstacles : sequence of obstacles.Circle, Polygon, HalfPlane
    points : int
        Points per step (both ends included).

    Returns
    -------
    s : ndarray, shape (M,)
        Path parameter: k + t on the motion into waypoint k + 1 (t in [0, 1]); failed waypoints
        are passed over (the motion goes from the previous solved one).
    d : ndarray, shape (M,)
        Smallest signed distance to the obstacles there (b).
    """
    qs = [path.q0] + [q for q in path.q if np.all(np.isfinite(q))]
    idx = [0] + [k + 1 for k in range(len(path.q)) if np.all(np.isfinite(path.q[k]))]
    S, D = [], []
    t = np.linspace(0.0, 1.0, points)
    for a in range(len(qs) - 1):
        Q = qs[a] + t[:, None] * (qs[a + 1] - qs[a])
        S.append(idx[a] + t * (idx[a + 1] - idx[a]))
        D.append(np.min(ob.obstacle_distances(arm, Q, obstacles), axis=-1))
    if not S:
        return np.empty(0), np.empty(0)
    return np.concatenate(S), np.concatenate(D)


def path_figure(
    path: DrawnPath, arm: Manipulator, obstacles, file, *, clearance=None, shown: int = 4
):
    """Figure: the arm at several waypoints among the obstacles, and the clearance along the
    path.

    Parameters
    ----------
    path : DrawnPath
        An :class:`ObstaclePath`, a :class:`motion_plan.MotionPlan` or the like.
    arm : Manipulator
    obstacles : sequence of obstacles.Circle, Polygon, HalfPlane
    file : str or Path
        PNG written there (folders created).
    clearance : float, optional
        Drawn as a line in the clearance panel.
    shown : int
        How many solved configurations to draw (q0, evenly spaced waypoints, the last).

    Returns
    -------
    Path
        The file written.
    """
    from pathlib import Path

    from matplotlib import patches
    from matplotlib.figure import Figure

    from . import plots

    fig = Figure(figsize=(11, 4.6), layout="constrained")
    ax, ax2 = fig.subplots(1, 2, width_ratios=(1.35, 1))
    solved = [k for k in range(len(path.q)) if np.all(np.isfinite(path.q[k]))]
    pick = sorted(set(np.linspace(0, len(solved) - 1, max(1, shown - 1)).round().astype(int)))
    configs = [("q0", path.q0)] + [(f"waypoint {solved[i] + 1}", path.q[solved[i]]) for i in pick]
    colors = ["#bbbbbb", "#9ecae1", "#6baed6", "#3182bd", "#08519c", "#08306b"]
    for j, (name, q) in enumerate(configs):
        plots.draw_manipulator(
            ax, arm, q, label=name, color=colors[min(j, len(colors) - 1)], alpha=0.55,
            spring_style="line", base=j == 0, joints=False, equal_aspect=False,
        )  # fmt: skip
    for o in obstacles:
        if isinstance(o, ob.Circle):
            ax.add_patch(
                patches.Circle(
                    (float(o.center[0]), float(o.center[1])),
                    o.radius,
                    color="#a50f15",
                    alpha=0.8,
                    zorder=5,
                )
            )
        elif isinstance(o, ob.Polygon):
            ax.add_patch(patches.Polygon(o.vertices, color="#a50f15", alpha=0.8, zorder=5))
    T = path.targets
    ax.plot(T[:, 0], T[:, 1], "k.--", lw=0.8, ms=4, label="targets", zorder=6)
    P = kinematics.endpoint(arm, path.q[solved]) if solved else np.empty((0, 2))
    ax.plot(P[:, 0], P[:, 1], "o", mfc="none", mec="#d62728", ms=7, zorder=7)
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("x / b")
    ax.set_ylabel("y / b")
    ax.legend(loc="upper left", fontsize=7)
    ax.set_title("planned path among the obstacles")
    s, d = clearance_profile(arm, path, obstacles)
    ax2.plot(s, d, color="#08519c", label="smallest obstacle distance")
    if clearance is not None:
        ax2.axhline(clearance, color="#a50f15", ls="--", lw=1, label=f"clearance {clearance:g} b")
    ax2.axhline(0.0, color="k", lw=0.6)
    ax2.set_xlabel("path parameter (waypoint index + fraction of the step)")
    ax2.set_ylabel("distance / b")
    ax2.set_title(f"clearance along the swept motion (min {path.min_distance:.3g} b)")
    ax2.legend(fontsize=7)
    out = Path(file)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=130, format="png")
    return out
