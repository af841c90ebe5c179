"""Motion planning among obstacles: from a start configuration to a target end-point (issue 12).

:func:`plan_motion` returns a sequence of configurations from q0 to one that reaches the
target, with no end-point path given, such that every straight joint-space motion between
consecutive configurations (and from q0 to the first) is collision-free and feasible at the
check resolution, and consecutive configurations are at most ``max_step`` rad apart in the
largest joint (each can be released from the previous one, :data:`transition.PATH_THRESHOLD`).

Planner ``"lattice"`` (ours, n = 3):

1. **Direct move.** :func:`feasible.resolve`'s exact feasible optimum q* of the target from q0.
   When the straight motion q0 -> q* passes :func:`obstacle_paths.check_motion`, it is the
   answer: it is the shortest motion to the feasible solution set in the objective's norm (a
   path's length in a norm is at least the norm of its total displacement, and q* minimises
   that over the feasible configurations reaching the target), so no search can beat it.
2. **Lattice.** A regular grid over the joint box (the joint limits minus
   :data:`redundancy.LIMIT_MARGIN`, intersected with the joint ranges), ``h`` rad apart at most
   in every joint; the nodes are the grid points where :func:`constraints.feasible_mask` of
   :func:`constraints.constraint_values` holds (every constraint: obstacles with the clearance,
   self-collision, rest lengths, stiffness, load margin). Edges join the 26 neighbours of a
   grid point. An edge is **certified** obstacle-free when the margins m_a, m_b of its ends
   (the smallest of ``distance - clearance`` and the self distance) satisfy
   ``m_a + m_b > sum_i R_i |dq_i|`` (R_i = :func:`obstacle_paths.lever_arms`: an outline point
   moves at most ``sum_i R_i |dq_i|`` along the motion, and the signed distance is 1-Lipschitz
   in that displacement, so the margin stays above ``(m_a + m_b - L) / 2 > 0``); the other
   edges are traced (conservative advancement, ``obstacle_paths._trace``) and dropped when they
   fail.
3. **Goal set.** The target's feasible solution-set samples (``obstacle_paths._nodes``,
   ``samples`` per (piece, branch)) plus q*; each goal and q0 is joined to the grid nodes within
   ``1.5 h`` (largest joint) by motions checked with :func:`obstacle_paths.check_motion`.
4. **Search.** Dijkstra (:func:`scipy.sparse.csgraph.dijkstra`) from q0, edge cost the
   objective's norm of dq (``||dq||_2`` for min-norm, ``||dq||_1`` sum-abs, ``||dq||_inf``
   max-abs: the path length in that norm; summing squared steps would reward more steps), to
   the cheapest goal. **Lazily validated**: every edge of the path found that was not yet
   checked by :func:`obstacle_paths.check_motion` (the physical constraints at the sub-steps,
   obstacles again) is checked; failing edges are removed and the search repeated.
5. **Shortcut.** From each configuration of the path the farthest later one reachable by a
   checked straight motion is taken (every chord is no longer than the sub-path it replaces,
   in any norm).
6. **Densify** every edge to ``max_step`` (points on the same straight motion).

Every motion of the returned plan has passed :func:`obstacle_paths.check_motion` at
``check_step`` (default: missed penetration = clearance / 2, so every point of the swept motion
keeps a distance > clearance / 2 from every obstacle; with clearance 0 the default step is
:data:`obstacle_paths.DEFAULT_STEP_NO_CLEARANCE` and the missed penetration is only stated).
The path is the shortest over the lattice graph (plus goals and q0) followed by shortcutting:
optimal on that graph, not globally (a finer ``h`` approaches the continuous optimum only
approximately: lattice paths are made of 26 directions).

Planner ``"cells"`` (the baseline: Zhao, Pashkevich, Chablat, arXiv 2108.00762, dynamic
programming on a 20 x 20 grid of end-point cells): cells over the bounding box of the
end-points of the lattice's joint box, 8-connected; Dijkstra over cells from the cell of
p(q0), each edge executed by :func:`linearized_obstacles.linearized_obstacles_path` along the
straight end-point segment from the parent's configuration to the neighbour cell's centre (the
target itself for the target's cell), configurations carried along the search tree, edge cost
the objective's norm summed over its sub-steps. A cell whose step fails (QP infeasible, joint
limits) is not entered from that parent. The last configuration is then polished onto the
target by minimum-norm Newton steps (the linearised steps reach it to first order only). The
baseline sees only the paper's joint safety discs, so its result is then evaluated with OUR
check (:func:`obstacle_paths.check_motion` and the swept distance at ``check_step``): a motion
that fails it is reported as ``collision`` (an obstacle or self-collision on the swept
motion, named with the step) or ``infeasible`` (another constraint), ``success`` False, ``q``
empty, and the rejected motion kept in :attr:`MotionPlan.rejected` with its true
``min_distance``.

Planner ``"lattice"`` for n >= 4 (a lattice is impossible in n dimensions): a **probabilistic
roadmap** with the same machinery.

1. **Direct move** to :func:`feasible.resolve`'s feasible optimum (for n >= 4 the general
   solver's best of several starts: the shortest motion to the feasible solution set when that
   optimum is the global one), when the straight motion passes the check.
2. **Roadmap.** ``nodes`` configurations drawn uniformly in the joint box
   (``numpy.random.default_rng(seed)``), kept where :func:`constraints.feasible_mask` holds.
3. **Goals**: q*, ``samples`` configurations with random free angles q_1 .. q_{n-2} in the
   joint box and the last two joints in closed form (eq. 7, both elbows;
   :func:`obstacle_paths._random_nodes`), and the ``samples`` roadmap nodes whose end-points are
   nearest the target projected onto it (:func:`obstacle_paths._project`); kept where they
   reach the target to 1e-12 b and are feasible.
4. **Edges**: every roadmap node to its ``neighbours`` nearest roadmap nodes in the largest
   joint (:class:`scipy.spatial.cKDTree`, max-norm), q0 and every goal to their ``neighbours``
   nearest roadmap nodes; certified by the lattice's Lipschitz margin rule or traced
   (``obstacle_paths._trace``) and dropped when they fail.
5. Then the lattice's lazily validated Dijkstra, shortcut, final re-check and densify (the
   same functions). The result is optimal on that graph, not globally, and the planner is
   probabilistically complete only: a ``motion_blocked`` answer means no path was found on
   this roadmap (another seed or more ``nodes`` may find one), not that none exists. The same
   arguments and seed give the same plan bit for bit.

Planner ``"cells"`` is n = 3 only (n >= 4: DualTriangleError ``invalid_parameters``, not yet).
"""

from __future__ import annotations

import heapq
import itertools
import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from . import _stages, feasible, kinematics, messages, redundancy
from . import constraints as C
from . import obstacle_paths as op
from . import transition as _transition
from .constraints import Constraints
from .errors import as_finite_array, check_arm, invalid
from .linearized_obstacles import linearized_obstacles_path
from .manipulator import Manipulator

__all__ = [
    "CELLS",
    "LATTICE_H",
    "PLANNERS",
    "PRM_NEIGHBOURS",
    "PRM_NODES",
    "SAMPLES",
    "SUBSTEPS",
    "MotionPlan",
    "path_cost",
    "plan_motion",
]

PLANNERS = ("lattice", "cells")
OBJECTIVES = ("min-norm", "sum-abs", "max-abs")
#: Default lattice spacing (rad, largest per joint).
LATTICE_H = 0.1
#: Default solution-set samples per (piece, branch) in the goal set.
SAMPLES = 64
#: Default end-point cells per side of the baseline (the follow-up paper's 20 x 20).
CELLS = 20
#: Default linearised sub-steps per cell edge of the baseline (cells about 0.4 b wide: steps of
#: about 0.1 b, where the paper's method reaches the paper's scene; 1 step per cell does not).
SUBSTEPS = 5
#: Default random configurations of the n >= 4 roadmap.
PRM_NODES = 2000
#: Default nearest neighbours (largest joint) per roadmap node, q0 and goal.
PRM_NEIGHBOURS = 10
#: Goals and q0 are joined to the lattice nodes within this many spacings (largest joint).
_CONNECT = 1.5
#: Lazy-validation rounds before the search gives up (each removes at least one edge).
_MAX_ROUNDS = 200
_NEWTON_ITERS = 20


@dataclass(frozen=True)
class MotionPlan:
    """A planned motion (see the module docstring).

    Attributes
    ----------
    success : bool
        ``status == "ok"``.
    status : str
        ``ok``, ``unreachable``, ``collision``, ``infeasible``, ``motion_blocked`` or
        ``start_infeasible``.
    message : str
        ``""`` when ok, else the reason in words.
    q : ndarray, shape (N, n)
        The configurations after q0 (rad; N >= 1 when ok, (0, n) otherwise); consecutive ones
        (and q0 -> q[0]) at most ``max_step`` apart in the largest joint; ``q[-1]`` reaches the
        target.
    targets : ndarray, shape (N, 2)
        ``kinematics.endpoint`` of q (b).
    cost : float
        Path length in the objective's norm: ``sum_k ||q_k - q_{k-1}||`` (2-norm for min-norm,
        1-norm for sum-abs, inf-norm for max-abs); NaN when not ok.
    min_distance : float
        Smallest obstacle / self distance over the checked points of the whole swept motion (b;
        inf without obstacles; for a rejected baseline motion, that motion's).
    missed : float
        Largest possible missed penetration between checked points (b).
    check_step : float
        Largest joint motion per checked sub-step (rad).
    max_step : float
        Largest joint motion between consecutive configurations (rad).
    planner : str
    objective : str
    resolution : str
        The discretisation and the check resolution, in words.
    nodes : int
        Graph nodes (lattice: feasible grid nodes + goals + q0; roadmap (n >= 4): feasible
        random configurations + goals + q0; 2 for the direct move; cells: cells).
    expanded : int
        Lattice: straight motions checked; cells: cells expanded.
    q0 : ndarray, shape (n,)
    target : ndarray, shape (2,)
    rejected : ndarray, shape (M, n)
        The baseline's motion (after q0) when our check rejected it; (0, n) otherwise.
    """

    success: bool
    status: str
    message: str
    q: np.ndarray
    targets: np.ndarray
    cost: float
    min_distance: float
    missed: float
    check_step: float
    max_step: float
    planner: str
    objective: str
    resolution: str
    nodes: int
    expanded: int
    q0: np.ndarray
    target: np.ndarray
    rejected: np.ndarray


def path_cost(objective: str, Q: np.ndarray) -> float:
    """Length of the polyline Q (M, n) in the objective's norm (see :class:`MotionPlan`)."""
    d = np.diff(np.asarray(Q, dtype=float), axis=0)
    return float(np.sum(_norm(objective, d)))


def _norm(objective: str, d: np.ndarray) -> np.ndarray:
    if objective == "sum-abs":
        return np.sum(np.abs(d), axis=-1)
    if objective == "max-abs":
        return np.max(np.abs(d), axis=-1)
    return np.sqrt(np.sum(d * d, axis=-1))


def _densify(Q: np.ndarray, max_step: float) -> np.ndarray:
    """The polyline Q (M, n) (Q[0] = q0) with every edge split into equal parts of at most
    ``max_step`` in the largest joint; returns the points after Q[0]."""
    out = []
    for a, b in itertools.pairwise(Q):
        k = max(1, math.ceil(float(np.max(np.abs(b - a))) / max_step - 1e-12))
        t = np.arange(1, k + 1) / k
        pts = a + t[:, None] * (b - a)
        pts[-1] = b  # exact end (the target's configuration)
        out.append(pts)
    return np.concatenate(out) if out else np.empty((0, Q.shape[1]))


def _swept(arm, Q, c, step) -> float:
    """Smallest obstacle / self distance over the checked points of the polyline Q (b)."""
    if not c.obstacles:
        return math.inf
    return min(op._swept_distance(arm, a, b, c, step) for a, b in itertools.pairwise(Q))


def _resolution(planner, arm, step, missed, clearance, detail) -> str:
    text = (
        f"{detail}; every motion checked at sub-steps of at most {step:.4g} rad in every joint "
        f"(conservative advancement for the obstacles): at most {missed:.4g} b of penetration "
        "can be missed between checked points"
    )
    if clearance > 0.0 and missed < clearance:
        text += (
            f", below the clearance {clearance:.4g} b: every point of the swept motion keeps a "
            f"distance > {clearance - missed:.4g} b"
        )
    elif clearance > 0.0:
        text += f", NOT below the clearance {clearance:.4g} b"
    elif planner:
        text += " (clearance 0: no guarantee between checked points)"
    return text


def _result(
    status, message, q0, target, n, step, missed, max_step, planner, objective, resolution,
    nodes=0, expanded=0, min_distance=math.inf, rejected=None, arm=None, Q=None,
):  # fmt: skip
    if Q is None:
        q = np.empty((0, n))
        cost = math.nan
    else:
        q = _densify(Q, max_step)
        cost = path_cost(objective, Q)
    return MotionPlan(
        success=status == "ok",
        status=status,
        message=message,
        q=q,
        targets=kinematics.endpoint(arm, q) if len(q) else np.empty((0, 2)),
        cost=cost,
        min_distance=float(min_distance),
        missed=missed,
        check_step=step,
        max_step=max_step,
        planner=planner,
        objective=objective,
        resolution=resolution,
        nodes=int(nodes),
        expanded=int(expanded),
        q0=q0,
        target=target,
        rejected=np.empty((0, n)) if rejected is None else rejected,
    )


def _joint_box(arm: Manipulator, c: Constraints) -> tuple[np.ndarray, np.ndarray]:
    lim = np.asarray(_stages.tables(arm).limits, dtype=float) - redundancy.LIMIT_MARGIN
    lo = np.maximum(-lim, np.asarray(c.joint_lo, dtype=float))
    hi = np.minimum(lim, np.asarray(c.joint_hi, dtype=float))
    return lo, hi


def _margins(arm, g, c) -> np.ndarray:
    """Smallest of ``distance - clearance`` and the self distance per row of g (inf without)."""
    if not c.obstacles:
        return np.full(len(g), np.inf)
    return np.min(g[:, op._distance_columns(arm, c)], axis=1)


def plan_motion(
    arm: Manipulator,
    target: ArrayLike,
    force: ArrayLike,
    q0: ArrayLike,
    objective: str = "min-norm",
    constraints: Constraints | None = None,
    *,
    planner: str = "lattice",
    max_step: float = _transition.PATH_THRESHOLD,
    check_step: float | None = None,
    h: float = LATTICE_H,
    samples: int = SAMPLES,
    cells: int = CELLS,
    substeps: int = SUBSTEPS,
    nodes: int = PRM_NODES,
    neighbours: int = PRM_NEIGHBOURS,
    seed: int = 0,
    progress=None,
) -> MotionPlan:
    """A collision-free, feasible motion from q0 to a configuration reaching ``target``.

    Parameters
    ----------
    arm : Manipulator
        n >= 3 segments (n >= 4: the probabilistic roadmap; planner ``"cells"``: n = 3 only).
    target : array_like, shape (2,)
        End-point target (b).
    force : array_like, shape (2,)
        End-point load (k b), the same along the motion.
    q0 : array_like, shape (n,)
        Start configuration (rad).
    objective : {"min-norm", "sum-abs", "max-abs"}
        The norm of the path length (2-, 1-, inf-norm of each step) and the feasible optimum's
        objective.
    constraints : constraints.Constraints, optional
        Obstacles, clearance and the other constraints (default ``Constraints.make(arm)``).
    planner : {"lattice", "cells"}
        Ours (joint-space lattice for n = 3, probabilistic roadmap for n >= 4) or the
        follow-up paper's end-point cells (baseline, n = 3).
    max_step : float
        Largest joint motion between consecutive configurations (rad, > 0).
    check_step : float, optional
        Largest joint motion per checked sub-step (rad); default: missed penetration =
        clearance / 2 (:data:`obstacle_paths.DEFAULT_STEP_NO_CLEARANCE` without clearance).
    h : float
        Lattice spacing (rad, largest per joint; lattice only).
    samples : int
        Solution-set samples per (piece, branch) in the goal set (>= 2; lattice only; n >= 4:
        random closed-form goals, and as many projected roadmap nodes).
    cells : int
        End-point cells per side (>= 2; cells only).
    substeps : int
        Linearised sub-steps per cell edge (>= 1; cells only; default :data:`SUBSTEPS`).
    nodes : int
        Random configurations of the roadmap (>= 2; n >= 4 only; default :data:`PRM_NODES`).
    neighbours : int
        Nearest neighbours per roadmap node, q0 and goal (>= 1; n >= 4 only; default
        :data:`PRM_NEIGHBOURS`).
    seed : int
        Seed of ``numpy.random.default_rng`` for the roadmap and its goals (>= 0; n >= 4 only).
    progress : callable, optional
        Called as ``progress(stage, done, total)`` (stage a str) while planning.

    Returns
    -------
    MotionPlan

    Raises
    ------
    DualTriangleError
        ``invalid_parameters`` naming the bad argument.
    """
    check_arm(arm)
    if objective not in OBJECTIVES:
        raise invalid(f"objective must be one of {list(OBJECTIVES)}, got {objective!r}")
    if planner not in PLANNERS:
        raise invalid(f"planner must be one of {list(PLANNERS)}, got {planner!r}")
    if planner == "cells" and arm.n != 3:
        raise invalid(
            f"planner 'cells': arms of {arm.n} segments are not yet supported (n = 3 only; "
            "planner 'lattice' plans n >= 4 on a probabilistic roadmap)"
        )
    T = as_finite_array("target", target)
    if T.shape != (2,):
        raise invalid(f"target must have shape (2,), got shape {T.shape}")
    F = as_finite_array("force", force)
    if F.shape != (2,):
        raise invalid(f"force must have shape (2,), got shape {F.shape}")
    q0 = arm.check_q("q0", q0).astype(float)
    if q0.shape != (arm.n,):
        raise invalid(f"q0 must have shape ({arm.n},), got shape {q0.shape}")
    c = constraints if constraints is not None else Constraints.make(arm)
    if not isinstance(c, Constraints):
        raise invalid(f"constraints must be a Constraints (Constraints.make), got {c!r}")
    ms = _positive("max_step", max_step)
    step = (
        op._default_step(arm, c.clearance)
        if check_step is None
        else _positive("check_step", check_step)
    )
    hh = _positive("h", h)
    for name, v, lo in (
        ("samples", samples, 2), ("cells", cells, 2), ("substeps", substeps, 1),
        ("nodes", nodes, 2), ("neighbours", neighbours, 1), ("seed", seed, 0),
    ):  # fmt: skip
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < lo:
            raise invalid(f"{name} must be an integer >= {lo}, got {v!r}")
    if progress is not None and not callable(progress):
        raise invalid(f"progress must be None or a callable (stage, done, total), got {progress!r}")
    missed = op.missed_penetration(arm, step)
    lay = C.layout(arm, c)
    n = arm.n

    def finish(status, message, detail="", **kw):
        res = _resolution(planner, arm, step, missed, c.clearance, detail or planner)
        return _result(
            status, message, q0, T, n, step, missed, ms, planner, objective, res, arm=arm, **kw
        )

    # the start: joint limits, collision (as the pipeline: q0 in collision is `collision`),
    # then the other constraints
    lim = arm.joint_limits
    for i in range(n):
        if not abs(q0[i]) < lim[i]:
            return finish(
                "start_infeasible", messages.start_beyond_joint_limit(f"q0[{i}]", q0[i], lim[i])
            )
    hit = C.collisions(arm, q0, c)
    if hit:
        return finish("collision", messages.q0_in_collision(q0, hit, c.clearance))
    g0, _ = C.constraint_values(arm, q0, F, c)
    if not bool(C.feasible_mask(g0, lay)):
        return finish(
            "start_infeasible", "q0 itself violates " + ", ".join(feasible.violated_names(g0, lay))
        )

    # the target: reachable inside the joint limits (redundancy.ik, no other constraint),
    # then a feasible configuration reaching it (exact)
    reach = redundancy.ik(arm, T, q0, objective)
    # n = 3: the solution set's samples (the goal set); n >= 4: the roadmap draws its own
    Qg, has = op._nodes(arm, T, F, c, lay, samples) if n == 3 else (None, True)
    if not (reach.success and has):
        return finish(
            "unreachable",
            f"target {T.tolist()} is outside the workspace or the joint limits"
            + (f" ({reach.message})" if reach.message else ""),
        )
    out = feasible.resolve(arm, T, F, q0, objective, c)
    if not out.found:
        return finish(feasible.blocking_status(out.blocking), out.message)

    if planner == "cells":
        return _plan_cells(arm, T, F, q0, objective, c, lay, step, missed, ms, cells, substeps,
                           progress, finish)  # fmt: skip
    if n != 3:
        return _plan_prm(arm, T, F, q0, objective, c, lay, step, missed, ms, samples, out.q,
                         nodes, neighbours, seed, progress, finish)  # fmt: skip
    return _plan_lattice(arm, T, F, q0, objective, c, lay, step, missed, ms, hh, samples, Qg,
                         out.q, progress, finish)  # fmt: skip


def _positive(name, v) -> float:
    x = float(as_finite_array(name, v)) if np.ndim(v) == 0 else math.nan
    if not (math.isfinite(x) and x > 0.0):
        raise invalid(f"{name} must be a positive number (rad), got {v!r}")
    return x


# --------------------------------------------------------------------------------------
# the lattice planner


class _Checker:
    """:func:`obstacle_paths.check_motion` under the plan's load, counting the motions checked."""

    def __init__(self, arm, F, c, step):
        self.arm, self.forces, self.c, self.step = arm, [F], c, step
        self.count = 0

    def __call__(self, QA, QB) -> np.ndarray:
        self.count += len(QA)
        return op.check_motion(self.arm, QA, QB, self.forces, self.c, self.step)


def _direct(arm, q0, qstar, c, step, check, finish, detail):
    """Step 1: the straight motion q0 -> q* when it passes the check (else None)."""
    if not bool(check(q0[None], qstar[None])[0]):
        return None
    Q = np.vstack([q0, qstar])
    return finish("ok", "", detail, Q=Q, nodes=2, expanded=check.count,
                  min_distance=_swept(arm, Q, c, step))  # fmt: skip


def _lazy_dijkstra(allq, u, v, w, valid, i_q0, i_goal, check, progress):
    """Step 4: Dijkstra from ``i_q0`` to the cheapest of ``i_goal`` over the undirected edges
    (u, v) of weight w; the edges of the path found that are not ``valid`` yet are checked
    (:class:`_Checker`), failing ones removed, and the search repeated.

    Returns (path (P, n) or None, dist (M,) from the last search, exhausted: the round limit
    was hit while a path still existed)."""
    M = len(allq)
    keys = np.minimum(u, v) * M + np.maximum(u, v)
    order = np.argsort(keys)
    keys_sorted = keys[order]
    live = np.ones(len(u), dtype=bool)
    path = None
    dist = np.full(M, np.inf)
    best = i_goal[0] if len(i_goal) else i_q0
    rnd = 0
    for rnd in range(_MAX_ROUNDS):
        A = coo_matrix((w[live], (u[live], v[live])), shape=(M, M)).tocsr()
        dist, pred = dijkstra(A, directed=False, indices=i_q0, return_predecessors=True)
        best = i_goal[np.argmin(dist[i_goal])]
        if not np.isfinite(dist[best]):
            break
        nodes_path = [int(best)]
        while nodes_path[-1] != i_q0:
            nodes_path.append(int(pred[nodes_path[-1]]))
        nodes_path.reverse()
        a = np.array(nodes_path[:-1])
        b = np.array(nodes_path[1:])
        e = order[np.searchsorted(keys_sorted, np.minimum(a, b) * M + np.maximum(a, b))]
        todo = e[~valid[e]]
        if progress is not None:
            progress("search round", rnd + 1, _MAX_ROUNDS)
        if not len(todo):
            path = allq[nodes_path]
            break
        good = check(allq[u[todo]], allq[v[todo]])
        valid[todo[good]] = True
        live[todo[~good]] = False
    exhausted = path is None and rnd == _MAX_ROUNDS - 1 and bool(np.isfinite(dist[best]))
    return path, dist, exhausted


def _shortcut(path, check) -> np.ndarray:
    """Steps 5 and the final re-check: from each configuration of the path the farthest later
    one reachable by a checked straight motion; every edge of the result checked again."""
    kept = [path[0]]
    i = 0
    while i < len(path) - 1:
        cand = np.arange(len(path) - 1, i + 1, -1)  # farthest first; i + 1 is known valid
        jbest = i + 1
        if len(cand):
            okc = check(np.repeat(path[i][None], len(cand), 0), path[cand])
            if okc.any():
                jbest = int(cand[np.argmax(okc)])
        kept.append(path[jbest])
        i = jbest
    Q = np.array(kept)
    # every edge of the returned motion has passed check_motion (lazy validation, the goal
    # connections or the shortcut); the final check is the guarantee stated, so repeat it
    final = check(Q[:-1], Q[1:])
    if not final.all():  # pragma: no cover - the same deterministic check passed before
        raise RuntimeError("motion_plan: a checked edge failed its re-check")
    return Q


def _plan_lattice(arm, T, F, q0, objective, c, lay, step, missed, ms, h, samples, Qg, qstar,
                  progress, finish):  # fmt: skip
    n = arm.n
    check = _Checker(arm, F, c, step)

    # 1. the direct move to the exact feasible optimum: optimal whenever it is free
    plan = _direct(arm, q0, qstar, c, step, check, finish, (
        "direct straight motion to the exact feasible optimum (feasible.resolve), free: the "
        "shortest motion to the feasible solution set in the objective's norm"
    ))  # fmt: skip
    if plan is not None:
        return plan

    # 2. the lattice
    lo, hi = _joint_box(arm, c)
    K = np.maximum(2, np.ceil((hi - lo) / h - 1e-12).astype(int) + 1)
    axes = [np.linspace(lo[i], hi[i], K[i]) for i in range(n)]
    sp = (hi - lo) / (K - 1)
    G = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, n)
    gv, _ = C.constraint_values(arm, G, F, c)
    free = C.feasible_mask(gv, lay)
    marg = _margins(arm, gv, c)
    idx = np.full(len(G), -1, dtype=np.int64)
    idx[free] = np.arange(int(free.sum()))
    Gf, mf = G[free], marg[free]
    grid_id = idx.reshape(*K)
    if progress is not None:
        progress("lattice nodes", int(free.sum()), len(G))

    # edges between the 26 neighbours (13 offsets, each pair once)
    us, vs, ws = [], [], []
    offsets = [
        o for o in np.ndindex(3, 3, 3) if tuple(x - 1 for x in o) > (0, 0, 0)
    ]  # lexicographically positive
    R = op.lever_arms(arm)
    cert_parts = []
    for o in offsets:
        d = np.array(o) - 1
        src = tuple(slice(max(0, -di), K[i] - max(0, di)) for i, di in enumerate(d))
        dst = tuple(slice(max(0, di), K[i] - max(0, -di)) for i, di in enumerate(d))
        a = grid_id[src].ravel()
        b = grid_id[dst].ravel()
        keep = (a >= 0) & (b >= 0)
        a, b = a[keep], b[keep]
        dq = d * sp
        L = float(np.sum(R * np.abs(dq)))
        us.append(a)
        vs.append(b)
        ws.append(np.full(len(a), float(_norm(objective, dq))))
        cert_parts.append(mf[a] + mf[b] > L)
    u = np.concatenate(us)
    v = np.concatenate(vs)
    w = np.concatenate(ws)
    cert = np.concatenate(cert_parts)
    # the uncertified edges: traced against the obstacles now (the rest lazily below)
    alive = np.ones(len(u), dtype=bool)
    unc = np.flatnonzero(~cert)
    if len(unc) and c.obstacles:
        alive[unc] = op._trace(arm, Gf[u[unc]], Gf[v[unc]], c, step, float(np.sum(R)))
        check.count += len(unc)
    if progress is not None:
        progress("lattice edges", int(alive.sum()), len(u))

    # 3. goals and q0, joined to nearby lattice nodes by checked motions
    goals = np.vstack([Qg, qstar[None]])
    m0 = len(Gf)
    i_q0 = m0
    i_goal = np.arange(m0 + 1, m0 + 1 + len(goals))
    allq = np.vstack([Gf, q0[None], goals])
    ext_u, ext_v = [], []
    radius = _CONNECT * sp
    for j, p in enumerate(np.vstack([q0[None], goals])):
        near = np.flatnonzero(np.all(np.abs(Gf - p) <= radius + 1e-12, axis=1))
        ext_u.append(np.full(len(near), m0 + j))
        ext_v.append(near)
    eu = np.concatenate(ext_u)
    ev = np.concatenate(ext_v)
    ok = check(allq[eu], allq[ev]) if len(eu) else np.zeros(0, dtype=bool)
    eu, ev = eu[ok], ev[ok]
    u = np.concatenate([u[alive], eu])
    v = np.concatenate([v[alive], ev])
    valid = np.concatenate([np.zeros(int(alive.sum()), dtype=bool), np.ones(len(eu), bool)])
    w = np.concatenate([w[alive], _norm(objective, allq[ev] - allq[eu])])
    M = len(allq)
    if progress is not None:
        progress("goal connections", len(eu), len(ok))

    # 4. lazily validated Dijkstra
    path, dist, exhausted = _lazy_dijkstra(allq, u, v, w, valid, i_q0, i_goal, check, progress)
    if exhausted:
        return finish(
            "motion_blocked",
            f"the lattice search stopped after {_MAX_ROUNDS} rounds of lazy edge validation "
            "without a path whose every motion passes the check",
            _lattice_detail(sp, K, len(goals), samples), nodes=M, expanded=check.count,
        )  # fmt: skip
    if path is None:
        blockers = _blockers(arm, G, gv, free, lay, grid_id, dist[:m0] if M else None, K)
        what = ", ".join(blockers) if blockers else "the checked motions"
        return finish(
            "motion_blocked",
            f"target {T.tolist()} has feasible configurations, but no collision-free feasible "
            f"motion from q0 to any of them was found on the lattice (h = {float(sp.max()):.3g} "
            f"rad, {len(goals)} goal configurations); in the way: {what}",
            _lattice_detail(sp, K, len(goals), samples),
            nodes=M, expanded=check.count,
        )  # fmt: skip

    # 5. shortcut, final re-check
    Q = _shortcut(path, check)
    return finish(
        "ok", "", _lattice_detail(sp, K, len(goals), samples), Q=Q, nodes=M,
        expanded=check.count, min_distance=_swept(arm, Q, c, step),
    )  # fmt: skip


def _plan_prm(arm, T, F, q0, objective, c, lay, step, missed, ms, samples, qstar, nodes, k,
              seed, progress, finish):  # fmt: skip
    """n >= 4: the lattice's machinery on a probabilistic roadmap (see the module docstring)."""
    n = arm.n
    b = float(arm.length_scale)
    check = _Checker(arm, F, c, step)

    # 1. the direct move to the feasible optimum (as n = 3)
    plan = _direct(arm, q0, qstar, c, step, check, finish, (
        "direct straight motion to the feasible optimum (feasible.resolve, the general "
        "solver's best of several starts for n >= 4), free: the shortest motion to the "
        "feasible solution set in the objective's norm when that optimum is the global one"
    ))  # fmt: skip
    if plan is not None:
        return plan

    # 2. the roadmap: random configurations in the joint box, kept where feasible
    rng = np.random.default_rng(seed)
    lo, hi = _joint_box(arm, c)
    S = rng.uniform(lo, hi, size=(nodes, n))
    gS, _ = C.constraint_values(arm, S, F, c)
    freeS = C.feasible_mask(gS, lay)
    Sf = S[freeS]
    if progress is not None:
        progress("roadmap nodes", len(Sf), nodes)

    # 3. goals: q* first, random free angles with the last two joints in closed form (eq. 7),
    # and the roadmap nodes whose end-points are nearest the target projected onto it (goals
    # next to the roadmap); kept where they reach the target to 1e-12 b and are feasible
    parts = [qstar[None], op._random_nodes(arm, T, c, samples, rng)]
    if len(Sf):
        dT = np.hypot(*(kinematics.endpoint(arm, Sf) - T).T)
        parts.append(op._project(arm, Sf[np.argsort(dT, kind="stable")[:samples]], T))
    goals = np.concatenate(parts)
    goals = goals[np.all(np.isfinite(goals), axis=1)]
    goals = goals[np.hypot(*(kinematics.endpoint(arm, goals) - T).T) <= 1e-12 * b]
    gG, _ = C.constraint_values(arm, goals, F, c)
    goals = goals[C.feasible_mask(gG, lay)]
    m0 = len(Sf)
    i_q0 = m0
    i_goal = np.arange(m0 + 1, m0 + 1 + len(goals))
    allq = np.vstack([Sf, q0[None], goals])
    M = len(allq)
    detail = _prm_detail(nodes, seed, k, m0, len(goals), samples)
    if not m0 or not len(goals):
        return finish(
            "motion_blocked",
            f"target {T.tolist()} has a feasible configuration, but the roadmap has "
            f"{m0} feasible random configurations of {nodes} and {len(goals)} feasible goal "
            "configurations: nothing to search",
            detail, nodes=M, expanded=check.count,
        )  # fmt: skip

    # edges: every roadmap node to its k nearest roadmap nodes, q0 and every goal to their k
    # nearest roadmap nodes (largest-joint distance), each pair once
    tree = cKDTree(Sf)
    kk = min(k + 1, m0)
    _, nb = tree.query(Sf, k=kk, p=np.inf)
    nb = np.asarray(nb).reshape(m0, kk)
    ua = np.repeat(np.arange(m0), kk)
    va = nb.ravel()
    ke = min(k, m0)
    _, nb2 = tree.query(allq[m0:], k=ke, p=np.inf)
    nb2 = np.asarray(nb2).reshape(M - m0, ke)
    ub = np.repeat(np.arange(m0, M), ke)
    vb = nb2.ravel()
    ua, va = np.concatenate([ua, ub]), np.concatenate([va, vb])
    sel = (ua != va) & (va < m0)
    ua, va = ua[sel], va[sel]
    keys = np.unique(np.minimum(ua, va) * M + np.maximum(ua, va))
    u, v = keys // M, keys % M
    # certified by the Lipschitz margin rule (as the lattice), the others traced now
    gA = np.vstack([gS[freeS], C.constraint_values(arm, allq[m0:], F, c)[0]])
    marg = _margins(arm, gA, c)
    R = op.lever_arms(arm)
    dq = allq[v] - allq[u]
    cert = marg[u] + marg[v] > np.abs(dq) @ R
    alive = np.ones(len(u), dtype=bool)
    unc = np.flatnonzero(~cert)
    if len(unc) and c.obstacles:
        alive[unc] = op._trace(arm, allq[u[unc]], allq[v[unc]], c, step, float(np.sum(R)))
        check.count += len(unc)
    if progress is not None:
        progress("roadmap edges", int(alive.sum()), len(u))
    u, v = u[alive], v[alive]
    w = _norm(objective, allq[v] - allq[u])
    valid = np.zeros(len(u), dtype=bool)

    # 4. lazily validated Dijkstra
    path, dist, exhausted = _lazy_dijkstra(allq, u, v, w, valid, i_q0, i_goal, check, progress)
    if exhausted:
        return finish(
            "motion_blocked",
            f"the roadmap search stopped after {_MAX_ROUNDS} rounds of lazy edge validation "
            "without a path whose every motion passes the check",
            detail, nodes=M, expanded=check.count,
        )  # fmt: skip
    if path is None:
        blockers = _prm_blockers(S, gS, freeS, Sf, np.isfinite(dist[:m0]), lay)
        what = ", ".join(blockers) if blockers else "the checked motions"
        return finish(
            "motion_blocked",
            f"target {T.tolist()} has feasible configurations, but no collision-free feasible "
            f"motion from q0 to any of them was found on the roadmap ({m0} feasible random "
            f"configurations, seed {seed}, {len(goals)} goal configurations); in the way: "
            f"{what}",
            detail, nodes=M, expanded=check.count,
        )  # fmt: skip

    # 5. shortcut, final re-check
    Q = _shortcut(path, check)
    return finish("ok", "", detail, Q=Q, nodes=M, expanded=check.count,
                  min_distance=_swept(arm, Q, c, step))  # fmt: skip


def _prm_detail(nodes, seed, k, kept, goals, samples) -> str:
    return (
        f"shortest path, then shortcut, on a probabilistic roadmap of {nodes} random "
        f"configurations (seed {seed}), {k} nearest neighbours: optimal on that graph, not "
        f"globally; probabilistically complete only ({kept} feasible kept; q0 and {goals} "
        f"feasible goal configurations: {samples} random free angles with the last two joints "
        "in closed form, the nearest roadmap nodes projected onto the target, and the feasible "
        "optimum; largest-joint neighbours)"
    )


def _prm_blockers(S, gS, freeS, Sf, reached, lay) -> list[str]:
    """Constraint names violated at the infeasible random configurations whose nearest
    feasible one is reachable from q0 (what walls the reached part in), each once."""
    if not reached.any() or freeS.all():
        return []
    _, j = cKDTree(Sf).query(S[~freeS], k=1, p=np.inf)
    names: list[str] = []
    for row in gS[~freeS][reached[np.asarray(j)]][:2000]:
        for x in feasible.violated_names(row, lay):
            if x not in names:
                names.append(x)
    return names


def _lattice_detail(sp, K, goals, samples) -> str:
    return (
        f"shortest path on a joint lattice of {int(np.prod(K))} points ({' x '.join(map(str, K))}, "
        f"spacing {np.round(sp, 4).tolist()} rad, 26-neighbour edges) plus q0 and {goals} goal "
        f"configurations ({samples} solution-set samples per (piece, branch) and the exact "
        "feasible optimum), then shortcut: optimal on that graph, not globally"
    )


def _blockers(arm, G, gv, free, lay, grid_id, dist, K) -> list[str]:
    """Constraint names violated at the infeasible lattice points next to the part of the
    lattice reachable from q0 (what walls it in), each once."""
    if dist is None:
        return []
    reach = np.zeros(len(G), dtype=bool)
    reach[np.flatnonzero(free)[np.isfinite(dist)]] = True
    R = reach.reshape(*K)
    near = np.zeros_like(R)
    for ax in range(3):
        for s in (1, -1):
            near |= np.roll(R, s, axis=ax)
    wall = near.ravel() & ~free
    names: list[str] = []
    for row in gv[wall][:2000]:
        for x in feasible.violated_names(row, lay):
            if x not in names:
                names.append(x)
    return names


# --------------------------------------------------------------------------------------
# the baseline: the follow-up paper's end-point cells


def _polish(arm, q, T) -> np.ndarray:
    """Minimum-norm Newton steps ``dq = J^+ (T - p(q))`` until |p(q) - T| <= 1e-13 b."""
    for _ in range(_NEWTON_ITERS):
        r = T - kinematics.endpoint(arm, q)
        if float(np.hypot(*r)) <= 1e-13 * arm.length_scale:
            break
        J = kinematics.jacobian(arm, q)
        q = q + J.T @ np.linalg.solve(J @ J.T, r)
    return q


def _plan_cells(arm, T, F, q0, objective, c, lay, step, missed, ms, cells, substeps, progress,
                finish):  # fmt: skip
    from .linearized_obstacles import _circles

    obs = _circles(c.obstacles)
    lo, hi = _joint_box(arm, c)
    axes = [np.linspace(lo[i], hi[i], 25) for i in range(arm.n)]
    P = kinematics.endpoint(arm, np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3))
    pmin, pmax = P.min(axis=0), P.max(axis=0)
    size = (pmax - pmin) / cells

    def cell_of(p):
        k = np.floor((np.asarray(p) - pmin) / size).astype(int)
        return tuple(np.clip(k, 0, cells - 1))

    start, goal = cell_of(kinematics.endpoint(arm, q0)), cell_of(T)
    detail = (
        f"Dijkstra over {cells} x {cells} end-point cells (8-connected, cell "
        f"{np.round(size, 4).tolist()} b) with the follow-up paper's linearised minimum-norm "
        f"steps ({substeps} per cell edge), checked afterwards against the true outline"
    )
    best = {start: 0.0}
    conf = {start: [q0]}
    heap = [(0.0, start)]
    done = set()
    expanded = 0
    while heap:
        d0, cell = heapq.heappop(heap)
        if cell in done:
            continue
        done.add(cell)
        expanded += 1
        if progress is not None:
            progress("cells expanded", expanded, cells * cells)
        if cell == goal:
            break
        qa = conf[cell][-1]
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                nb = (cell[0] + di, cell[1] + dj)
                if (di, dj) == (0, 0) or not (0 <= nb[0] < cells and 0 <= nb[1] < cells):
                    continue
                if nb in done:
                    continue
                to = T if nb == goal else pmin + (np.array(nb) + 0.5) * size
                r = linearized_obstacles_path(arm, to[None], qa, obs, substeps=substeps,
                                              clearance=c.clearance)  # fmt: skip
                # the baseline sees its own joint discs only: a true-outline "collision" of the
                # step is not known to it (evaluated after planning)
                if r.status[0] not in ("ok", "collision"):
                    continue
                seq = r.substep_q[1:]
                cost = d0 + path_cost(objective, np.vstack([qa, seq]))
                if cost < best.get(nb, math.inf):
                    best[nb] = cost
                    conf[nb] = conf[cell] + list(seq)
                    heapq.heappush(heap, (cost, nb))
    if goal not in done:
        return finish(
            "motion_blocked",
            f"the baseline's cell search found no sequence of linearised steps from the cell of "
            f"p(q0) {[int(x) for x in start]} to the target's cell {[int(x) for x in goal]} "
            "(the QP was infeasible or left the joint limits on every way)",
            detail, nodes=cells * cells, expanded=expanded,
        )  # fmt: skip
    Q = np.array(conf[goal])
    Q[-1] = _polish(arm, Q[-1], T)
    dmin = _swept(arm, Q, c, step)
    kw = dict(nodes=cells * cells, expanded=expanded, min_distance=dmin)
    # OUR check of the baseline's motion: obstacles and self-collision with the true outline
    # (check_motion also evaluates both ends of every step), then every other constraint
    if c.obstacles:
        geo_ok = op.check_motion(arm, Q[:-1], Q[1:], [F], replace(c, physical=False), step)
        if not geo_ok.all():
            k = int(np.flatnonzero(~geo_ok)[0])
            names = C.collisions(arm, Q[k + 1], c) or _worst_on(arm, Q[k], Q[k + 1], c, step)
            return finish(
                "collision",
                f"the baseline's motion (step {k + 1} of {len(Q) - 1}, towards end-point "
                f"{np.round(kinematics.endpoint(arm, Q[k + 1]), 4).tolist()}) hits "
                f"{', '.join(names)} with the true outline (smallest distance {dmin:.4g} b, "
                f"clearance {c.clearance:g} b)",
                detail, rejected=Q[1:], **kw,
            )  # fmt: skip
    gl, _ = C.constraint_values(arm, Q[1:], F, c)
    okall = op.check_motion(arm, Q[:-1], Q[1:], [F], c, step) & C.feasible_mask(gl, lay)
    if not okall.all():
        k = int(np.flatnonzero(~okall)[0])
        names = feasible.violated_names(gl[k], lay) or ["a constraint between configurations"]
        return finish(
            "infeasible",
            f"the baseline's motion violates {', '.join(names)} at step {k + 1} of {len(Q) - 1}",
            detail, rejected=Q[1:], **kw,
        )  # fmt: skip
    return finish("ok", "", detail, Q=Q, **kw)


def _worst_on(arm, qa, qb, c, step) -> list[str]:
    """The obstacle constraints violated at the worst sub-step of qa -> qb."""
    P, _, _ = op._sub_points(qa[None], qb[None], step)
    for p in P:
        hit = C.collisions(arm, p, c)
        if hit:
            return hit
    return ["an obstacle between checked points"]
