"""Regression fixtures: today's answers of ``pipeline.solve`` (and ``solve_path``),
``redundancy.ik`` and ``statics.simulate`` on a fixed set of cases, recorded exactly (issue 8).

The refactoring of issue 8 must not change a single number. This script runs a fixed,
seeded set of cases and writes every field of every result (status, message, every float
array, bools, ints) to ``tests/regression/fixtures.json``, floats as ``repr`` (shortest
exact round trip). ``tests/test_regression.py`` re-runs the same cases, read back from that
file (so the inputs are exact and do not depend on the random generator's stream), with the
current code and requires equal statuses and messages and bit-identical floats (NaN equal to
NaN, the sign of zero kept).

The cases (inputs are rounded to 6 decimals so that they are short and exact as written):

- ``paper``: the paper's arm ``Manipulator.symmetric(3)``, 60 targets over its workspace
  (44 end-points of configurations within 60 % of the joint limits, 6 anywhere within
  1.1 x the reach, some unreachable, and 10 near where q0 puts the end-point, so that the
  linearised step lands inside the limits), end-point loads of size up to 0.14 k b in
  random directions, q0 = (-0.1, 0.1, 0.1): ``solve`` one target at a time for all four
  objectives (sum-abs and min-norm on all 60, each simulated on every other target; max-abs
  and linearized on 40, not simulated: the simulator is the slow part), and ``ik`` on the
  whole batch for every objective;
- a ``solve`` batch (vectorised path, mixed statuses, simulated) and one without simulation;
- unequal-segment arms (``mixed3``: asymmetric triangles and springs, ``unequal3``: symmetric
  segments of three sizes, ``scaled``: the paper's arm in other units), n = 1, 2, 4;
- failing cases of every status code ``solve`` and ``simulate`` report today
  (unstable_parameters, joint_limits, unreachable, singular_jacobian, singular_control,
  nonpositive_rest_length, unstable_configuration, simulation_mismatch) and a few
  ``invalid_parameters`` errors (their message is recorded);
- ``simulate`` directly: nominal and control-law rest lengths, loads, starts near a limit,
  a chain that comes to rest against a stop;
- two ``solve_path`` runs (a loaded line, simulated; a path through an unreachable point).

Not recorded: the fields that issue 7 adds (``target_error``, ``falls_to``); the test
compares only the fields stored here. Representation, not number: ``load_margin`` None
(single target, today) is stored as NaN, 0-d arrays as scalars, statuses as ``str``; the
result convention of issue 8 (``message`` per element, ``summary``) is mapped back to the
recorded fields by :func:`field`.

The committed file was regenerated after issue 7 (its exact spring lengths and the simulator in
the arm's own units change last bits: at most 4.4e-12 absolute in a flow that does not settle,
otherwise rounding level, 1e-15 relative), and again after the ITP stall fix (a refinement
that ends one ulp narrower: q of 9 of 334 cases moves by at most 1 ulp), and after the
simulator's potential took the exact fold distances and c1 - c2 of segment.py (rounding level,
1.3e-11 in the flow that does not settle), and after issue 9's compiled
kernels (the n = 3 solver, the solve stages and the statics flow: rounding level, at most a
few 1e-15; the n = 4 cases move q by up to 4.8e-10 rad, the former SLSQP answers' own error;
fail/15 settles ok where the former integrator hit its cap on event rounds at a stop), and after
issue 10 (messages only: a failed target's nonpositive_rest_length / unstable_configuration
message goes on with whether a feasible configuration exists, "; a feasible configuration
exists (objective ...)" or "; no feasible configuration either: ..."; no number changes), and
after the linearised step eq. (16) was written out elementwise instead of as BLAS matrix
products, whose rounding depended on the batch size (the ``linearized`` cases of ``solve`` and
``ik``: q at most 3.6e-14 absolute, 3.7e-15 relative; the landing point 1.3e-13; their messages'
digits accordingly), and after issue 9's sixth session (the n = 3 solver's candidate functions
take their sines from eq. (7)'s complex product, the statics flow's step a warm-started Jacobi
and another choice of the next h: every float at rounding level, at most 1.3e-14 absolute (a
simulated end-point), q at most 3.7e-15; 14 ``simulate`` iteration counts move by -6 .. +4; no
status, flag or message other than its printed digits), and after issue 9's seventh session
(the n = 3 grid's inlined atan2 / sincos within 1 ulp of libm's, the n >= 4 min-norm barrier
phase's projection, curvature and warm inertia correction, the sum-abs early finish: every
float at rounding level, at most 3.6e-15 absolute (an objective value), q at most 7.5e-16; no
iteration count, status, flag or message other than its printed digits), and after issue 9's
eighth session (the n = 3 min-norm cell scan's second look at dq . t: a root is refined by ITP
from a whole grid cell instead of a halved one; every min-norm float and what is computed from
it at rounding level, at most 7.1e-15 absolute (a load margin), q at most 2.8e-16; sum-abs and
max-abs unchanged; no iteration count, status, flag or message other than its printed digits);
the versions of Python, numpy and scipy it ran with are in the file: bit-identity is a promise
for the same machine and library versions.

Regenerate (from the repository root, with the package installed from the code whose
numbers are to become the reference)::

    python tests/regression/generate.py

Regenerating is allowed only for a documented change of numbers: the commit that
regenerates says which numbers change and why (e.g. a formula rewritten to avoid
cancellation, changing the last bits), and the CHANGELOG / commit message records it; the
test's failure report (per field: how many floats differ, the largest absolute and relative
difference) is what it quotes. A refactoring that makes this test fail is a bug in the
refactoring, not a reason to regenerate. A change of representation only (e.g. a new
result convention) is mapped back to today's in :func:`normalise`, not regenerated.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import warnings
from pathlib import Path

import numpy as np

import dualtriangle
from dualtriangle import kinematics, pipeline, redundancy, statics
from dualtriangle.errors import DualTriangleError
from dualtriangle.manipulator import Manipulator
from dualtriangle.segment import Segment, control_law

FIXTURES = Path(__file__).with_name("fixtures.json")
SEED = 20261215
PAPER_Q0 = (-0.1, 0.1, 0.1)
DIGITS = 6  # inputs are rounded to this many decimals (short and exact as written)

# --------------------------------------------------------------------------------------
# arms (stored in the fixture as segment parameters)

_SEG_FIELDS = ("a1", "b1", "a2", "b2", "k1", "k2", "L0")


def _sym(a=1.1, b=1.0, k=1.0, L0=0.7):
    return {"a1": a, "b1": b, "a2": a, "b2": b, "k1": k, "k2": k, "L0": L0}


def _arm_specs() -> dict[str, list[dict]]:
    mixed = [
        {
            "a1": round(0.9 + 0.1 * i, 6),
            "b1": round(1.0 + 0.2 * i, 6),
            "a2": round(1.2 - 0.05 * i, 6),
            "b2": round(0.8 + 0.15 * i, 6),
            "k1": 1.0,
            "k2": 1.5,
            "L0": 0.7,
        }
        for i in range(3)
    ]
    return {
        "paper": [_sym()] * 3,
        "mixed3": mixed,
        "unequal3": [_sym(), _sym(a=0.9, b=0.8, L0=0.6), _sym(a=0.7, b=0.6, L0=0.5)],
        "scaled": [_sym(a=2.2, b=2.0, k=0.5, L0=1.4)] * 3,
        "n1": [_sym()],
        "n2": [_sym()] * 2,
        "n4": [_sym()] * 4,
        # a/b = 0.5, L0 = b: fails eq. (2) (threshold 1.5 b)
        "eq2fail": [_sym(a=0.5, b=1.0, L0=1.0)] * 3,
        # k2 = 3 k1 and a/b = 0.3: dM/dDelta vanishes inside the limits (singular control)
        "singular1": [{**_sym(a=0.3, L0=2.0), "k2": 3.0}],
    }


def build_arm(spec: list[dict]) -> Manipulator:
    segs = tuple(Segment(**{f: float(s[f]) for f in _SEG_FIELDS}) for s in spec)
    return Manipulator(segments=segs)


# --------------------------------------------------------------------------------------
# exact encoding of values (shared with tests/test_regression.py)


def _floats(a) -> str:
    return " ".join(repr(float(x)) for x in np.asarray(a, dtype=float).ravel())


def normalise(name: str, value):
    """Today's representation, with what is only representation removed (see module doc)."""
    if name == "load_margin" and value is None:
        return float("nan")
    return value


def field(result, name: str):
    """The field ``name`` of a result in the representation the fixture was recorded in.

    The result convention of issue 8 (docs/conventions.md, "Results") renamed two things,
    mapped back here:
    ``message`` of ``SolveResult`` and ``IKResult`` was one text per result (for a batch the
    first failure), now the per-element ``message`` and that text is ``summary``;
    ``PathResult.messages`` is now ``PathResult.message`` and ``PathResult.message`` is
    ``summary``. ``max_endpoint_error`` None is now NaN. Raises AttributeError for a field
    the result does not have.
    """
    if name == "messages":
        value = result.message
    elif name == "message" and hasattr(result, "summary"):
        value = result.summary
    else:
        value = getattr(result, name)
    if name == "max_endpoint_error" and isinstance(value, float) and value != value:
        value = None
    return normalise(name, value)


#: Field names of every result class met, in order (written once into the fixture).
SCHEMAS: dict[str, list[str]] = {}


def encode(value):
    """Exact, compact, JSON-able form of a result value (a str, or a list).

    ``"f<shape>:<repr> <repr> ..."`` for floats (``"f:1.5"`` a scalar, ``"f3,2:..."`` an array of
    shape (3, 2)), ``"b<shape>:0110"`` bools, ``"i<shape>:1 -1"`` ints, ``"s:<text>"`` a str,
    ``"T"``/``"F"`` a bool, ``"n"`` None, ``["s<shape>", str, ...]`` an array of str,
    ``["d", {key: value}]`` a dict, and a dataclass ``[class name, value of each field ...]``
    with its field names in :data:`SCHEMAS`.
    """
    if value is None:
        return "n"
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        names = [f.name for f in dataclasses.fields(value)]
        known = SCHEMAS.setdefault(type(value).__name__, names)
        return [type(value).__name__] + [encode(field(value, n)) for n in known]
    if isinstance(value, dict):
        return ["d", {str(k): encode(v) for k, v in sorted(value.items())}]
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    if isinstance(value, (bool, np.bool_)):
        return "T" if value else "F"
    if isinstance(value, str):  # also a StrEnum member
        return "s:" + str(value)
    if isinstance(value, (int, np.integer)):
        return f"i:{int(value)}"
    if isinstance(value, (float, np.floating)):
        return "f:" + repr(float(value))
    arr = np.asarray(value)
    shape = ",".join(str(d) for d in arr.shape)
    if arr.dtype.kind == "f":
        return f"f{shape}:" + _floats(arr)
    if arr.dtype.kind == "b":
        return f"b{shape}:" + "".join("1" if x else "0" for x in arr.ravel())
    if arr.dtype.kind in "iu":
        return f"i{shape}:" + " ".join(str(int(x)) for x in arr.ravel())
    if arr.dtype.kind in "OU":
        return [f"s{shape}", *(str(x) for x in arr.ravel())]
    raise TypeError(f"cannot encode {value!r}")


def is_floats(enc) -> bool:
    return isinstance(enc, str) and enc[:1] == "f" and ":" in enc


def decode_floats(enc: str) -> np.ndarray:
    """The float array of an ``"f<shape>:..."`` encoding."""
    head, text = enc.split(":", 1)
    shape = [int(d) for d in head[1:].split(",")] if len(head) > 1 else []
    vals = np.array([float(x) for x in text.split()], dtype=float)
    return vals.reshape(shape)


#: Result fields that echo an input: stored as "=input" when they equal it exactly.
ECHO = ("target", "targets", "force", "q0", "q_start")


def _inp(v):
    """Exact input array from its stored form (None stays None)."""
    return None if v is None else decode_floats(v)



# --------------------------------------------------------------------------------------
# the cases


def _r(a):
    return np.round(np.asarray(a, dtype=float), DIGITS)


def _s(a) -> dict:
    return encode(np.asarray(a, dtype=float))


def _case(cid, kind, arm, **inputs):
    return {"id": cid, "kind": kind, "arm": arm, "inputs": inputs}


def _solve(cid, arm, target, force, q0, objective, simulate):
    q0 = None if q0 is None else _s(q0)
    return _case(
        cid, "solve", arm, target=_s(target), force=_s(force), q0=q0, objective=objective,
        simulate=simulate,
    )  # fmt: skip


def _ik(cid, arm, target, q0, objective):
    return _case(cid, "ik", arm, target=_s(target), q0=_s(q0), objective=objective)


def build_cases(arms: dict[str, Manipulator]) -> list[dict]:
    """The fixed, seeded list of cases (inputs only)."""
    rng = np.random.default_rng(SEED)
    paper = arms["paper"]
    lim = paper.joint_limits
    q0 = np.array(PAPER_Q0)
    # 60 targets over the workspace of the paper's arm
    T_ws = kinematics.endpoint(paper, rng.uniform(-0.6, 0.6, (44, 3)) * lim)
    r = paper.reach * rng.uniform(0.0, 1.1, 6)
    th = rng.uniform(-np.pi, np.pi, 6)
    T_any = np.stack([paper.base_offset + r * np.cos(th), r * np.sin(th)], axis=-1)
    T_near = kinematics.endpoint(paper, q0 + rng.uniform(-0.15, 0.15, (10, 3)))
    T = _r(np.concatenate([T_ws, T_any, T_near]))
    fm = 0.14 * np.sqrt(rng.uniform(0.0, 1.0, len(T)))
    fa = rng.uniform(-np.pi, np.pi, len(T))
    F = _r(np.stack([fm * np.cos(fa), fm * np.sin(fa)], axis=-1))
    F[::10] = 0.0  # every tenth unloaded

    cases = []
    for obj in pipeline.OBJECTIVES:
        exact = obj in ("sum-abs", "min-norm")
        # max-abs and linearized on 40 of them (the file stays small): 30 over the workspace
        # and the 10 near p(q0), where the linearised step lands inside the limits; simulated
        # (the slow part): sum-abs for the even targets, min-norm for the odd ones
        for i in range(len(T)) if exact else [*range(30), *range(50, 60)]:
            sim = exact and i % 2 == (obj == "min-norm")
            cases.append(_solve(f"paper/{obj}/{i}", "paper", T[i], F[i], q0, obj, sim))
        cases.append(_ik(f"paper/ik-batch/{obj}", "paper", T, q0, obj))

    # batches through the vectorised path: 10 workspace targets and the 6 anywhere, simulated;
    # 14 without simulation; 10 with one force for all
    idx = np.r_[0:10, 44:50]
    cases.append(_solve("paper/batch/min-norm", "paper", T[idx], F[idx], q0, "min-norm", True))
    cases.append(_solve("paper/batch/sum-abs", "paper", T[46:60], F[46:60], q0, "sum-abs", False))
    one_force = [0.05, -0.1]
    cases.append(_solve("paper/batch/max-abs", "paper", T[50:60], one_force, q0, "max-abs", False))

    # unequal-segment arms, the paper's arm in other units, other n
    sizes = {"mixed3": 4, "unequal3": 4, "scaled": 4, "n1": 3, "n2": 3, "n4": 2}
    for name, n_t in sizes.items():
        arm = arms[name]
        Ta = _r(kinematics.endpoint(arm, rng.uniform(-0.5, 0.5, (n_t, arm.n)) * arm.joint_limits))
        Fa = _r(rng.normal(size=(n_t, 2)) * 0.05 * arm.force_scale)
        q0a = _r(rng.uniform(-0.1, 0.1, arm.n))
        objs = {"n4": ("min-norm",), "scaled": ("min-norm", "sum-abs")}
        objs = objs.get(name, pipeline.OBJECTIVES)
        for obj in objs:
            for i in range(n_t):
                sim = obj != "linearized"
                cases.append(_solve(f"{name}/{obj}/{i}", name, Ta[i], Fa[i], q0a, obj, sim))
            cases.append(_ik(f"{name}/ik-batch/{obj}", name, Ta, q0a, obj))

    # failing cases of each status code solve reports today
    zero = [0.0, 0.0]
    fails = [
        ("eq2fail", [4.0, 1.0], zero, PAPER_Q0, "min-norm"),  # unstable_parameters
        ("eq2fail", [4.0, 1.0], zero, PAPER_Q0, "linearized"),
        ("paper", [4.0, 1.0], zero, [1.5, 0.0, 0.0], "min-norm"),  # q0 beyond a limit
        ("paper", [4.0, 1.0], zero, [0.0, -1.4756301202409297, 0.0], "sum-abs"),
        ("paper", [7.0, 0.0], zero, PAPER_Q0, "min-norm"),  # unreachable
        ("paper", [1.0, 0.0], zero, PAPER_Q0, "max-abs"),  # inside the inner radius
        ("paper", [-1.5, 0.2], zero, PAPER_Q0, "min-norm"),  # joint_limits (ik)
        ("paper", [5.5, 0.3], zero, [0.0, 0.0, 0.0], "linearized"),  # singular_jacobian
        ("paper", [1.0, 4.0], zero, PAPER_Q0, "linearized"),  # its step beyond the limits
        ("singular1", [1.470588, 0.882353], zero, None, "min-norm"),  # off n = 1's circle
        ("paper", [3.215471, -4.310795], [0.126464, 0.060058], PAPER_Q0, "min-norm"),  # rest<=0
        ("paper", [5.5, 0.5], [-0.3, 0.0], PAPER_Q0, "min-norm"),  # unstable_configuration
        ("paper", [5.5, 0.5], [-1.0, 0.0], PAPER_Q0, "sum-abs"),
        # simulation_mismatch: at rest against a stop; did not settle
        ("paper", [3.785787, 2.283936], [-0.247618, -0.011965], PAPER_Q0, "min-norm"),
        ("paper", [5.621468, -1.835533], [-0.250263, -0.271163], PAPER_Q0, "min-norm"),
        ("paper", [4.389883, -0.302671], [-0.134741, 0.038011], PAPER_Q0, "sum-abs"),
    ]
    for j, (name, t, f, q0f, obj) in enumerate(fails):
        cases.append(_solve(f"fail/{j}", name, t, f, q0f, obj, True))
    # singular_control: the exact singular angle of singular1 (one segment: q1 is the
    # target's polar angle about joint 1)
    q_sing = _singular_angle(arms["singular1"].segments[0])
    t_sing = kinematics.endpoint(arms["singular1"], [q_sing])
    for obj in ("sum-abs", "min-norm"):
        cases.append(_solve(f"fail/singular/{obj}", "singular1", t_sing, zero, None, obj, True))

    # paths (each waypoint from the previous one): a line from where q0 puts the end-point,
    # loaded; one through an unreachable point and back, one force per waypoint
    start = _r(kinematics.endpoint(paper, q0))
    line = _r(pipeline.line_path(start, [3.5, 3.0], 6))
    cases.append(_case("path/0", "path", "paper", targets=_s(line), force=_s([0.0, -0.05]),
                       q0=_s(q0), objective="min-norm", simulate=True))  # fmt: skip
    hop = np.array([[5.0, 1.0], [7.0, 0.0], [4.5, 1.5], [4.0, 2.0]])
    hop_force = _r(rng.uniform(-0.1, 0.1, (4, 2)))
    cases.append(_case("path/1", "path", "paper", targets=_s(hop), force=_s(hop_force),
                       q0=_s(q0), objective="sum-abs", simulate=False))  # fmt: skip

    # invalid input: the error code and message
    t41 = _s([4.0, 1.0])
    bad = [
        ("solve", {"target": _s([1.0, 2.0, 3.0]), "objective": "min-norm"}),
        ("solve", {"target": t41, "force": _s([0.0, 0.0, 0.0]), "objective": "max-abs"}),
        ("solve", {"target": t41, "q0": _s([0.1, 0.2]), "objective": "min-norm"}),
        ("ik", {"target": t41, "objective": "newton"}),
        ("simulate", {"rest": _s([[0.7, -0.7], [0.7, 0.7], [0.7, 0.7]])}),
        ("simulate", {"rest": _s([[0.7, 0.7], [0.7, 0.7]])}),
    ]
    for j, (kind, inp) in enumerate(bad):
        cases.append(_case(f"invalid/{j}", kind, "paper", **inp))

    # the simulator directly: control-law rest lengths (held at qt when unloaded), loads,
    # starts near and beyond the limits, a chain pushed against a stop
    sims = []
    for name in ("paper", "mixed3", "unequal3", "scaled"):
        arm = arms[name]
        for j in range(3):
            qt = rng.uniform(-0.5, 0.5, arm.n) * arm.joint_limits
            ft = _r(rng.normal(size=2) * 0.08 * arm.force_scale) if j else np.zeros(2)
            rest = [
                control_law(s, float(x)).rest_lengths
                for s, x in zip(arm.segments, qt, strict=True)
            ]
            start = _r(rng.uniform(-0.2, 0.2, arm.n))
            sims.append((name, _r(np.asarray(rest, dtype=float)), ft, start))
    nominal = np.full((3, 2), 0.7)
    pushed = np.array([[1.4, 0.1], [0.7, 0.7], [0.7, 0.7]])
    sims += [
        ("paper", nominal, [0.0, -0.05], [0.0, 0.0, 0.0]),
        ("paper", nominal, [0.1, 0.1], [1.4, -1.4, 1.4]),  # near the limits
        ("paper", nominal, [0.0, 0.0], [1.5, 0.0, 0.0]),  # beyond a limit
        ("paper", pushed, [-0.2, 0.0], PAPER_Q0),
    ]
    for j, (name, rest, ft, start) in enumerate(sims):
        case = _case(f"simulate/{j}", "simulate", name, rest=_s(rest), force=_s(ft),
                     q_start=_s(start))  # fmt: skip
        cases.append(case)
    return cases


def _singular_angle(seg: Segment) -> float:
    """The angle inside the limits where dM/dDelta = k1 g1 + k2 g2 changes sign (bisection)."""

    def dM(q):
        th1, th2 = seg.beta12 + q, seg.beta12 - q
        L1 = np.sqrt(seg.c1**2 + seg.c2**2 + 2 * seg.c1 * seg.c2 * np.cos(th1))
        L2 = np.sqrt(seg.c1**2 + seg.c2**2 + 2 * seg.c1 * seg.c2 * np.cos(th2))
        return seg.k1 * np.sin(th1) / L1 + seg.k2 * np.sin(th2) / L2

    lo, hi = 0.5, 0.99 * seg.joint_limit
    assert dM(lo) > 0 > dM(hi)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        lo, hi = (mid, hi) if dM(mid) > 0 else (lo, mid)
    return float(round(lo, 15))


# --------------------------------------------------------------------------------------
# running a case


def run_case(arms: dict[str, Manipulator], case: dict):
    """Run one case with the current code: the result object, or for invalid input a dict
    with the error's code and message."""
    arm = arms[case["arm"]]
    inp = {k: (_inp(v) if is_floats(v) else v) for k, v in case["inputs"].items()}
    try:
        if case["kind"] == "solve":
            return pipeline.solve(
                arm,
                inp["target"],
                force=inp.get("force", (0.0, 0.0)),
                q0=inp.get("q0"),
                objective=inp["objective"],
                simulate=inp.get("simulate", True),
            )
        if case["kind"] == "ik":
            return redundancy.ik(arm, inp["target"], q0=inp.get("q0"), objective=inp["objective"])
        if case["kind"] == "simulate":
            return statics.simulate(
                arm, inp["rest"], force=inp.get("force", (0.0, 0.0)), q_start=inp.get("q_start")
            )
        if case["kind"] == "path":
            return pipeline.solve_path(
                arm,
                inp["targets"],
                force=inp["force"],
                q0=inp.get("q0"),
                objective=inp["objective"],
                simulate=inp["simulate"],
            )
    except DualTriangleError as e:
        return {"error": e.code, "message": e.message}
    raise ValueError(f"unknown case kind {case['kind']!r}")


def encode_outcome(outcome, case: dict):
    """The stored form of ``run_case``'s outcome: echoed inputs as ``"=input"``."""
    if isinstance(outcome, dict):
        return {"error": outcome["error"], "message": outcome["message"]}
    enc = encode(outcome)
    for j, name in enumerate(SCHEMAS[enc[0]], start=1):
        if name in ECHO and enc[j] == case["inputs"].get(name):
            enc[j] = "=input"
    return enc


def main() -> int:
    # the conditions of the test suite (pyproject): a RuntimeWarning is an error
    warnings.simplefilter("error", RuntimeWarning)
    specs = _arm_specs()
    arms = {k: build_arm(v) for k, v in specs.items()}
    cases = build_cases(arms)
    for c in cases:
        c["result"] = encode_outcome(run_case(arms, c), c)
    import scipy

    data = {
        "about": (
            "Regression fixtures of tests/test_regression.py, written by "
            "tests/regression/generate.py; regenerate only for a documented change of numbers."
        ),
        "versions": {
            "dualtriangle": getattr(dualtriangle, "__version__", ""),
            "numpy": np.__version__,
            "scipy": scipy.__version__,
            "python": sys.version.split()[0],
        },
        "arms": {
            k: [{f: repr(float(g[f])) for f in _SEG_FIELDS} for g in v] for k, v in specs.items()
        },
        "schemas": SCHEMAS,
        "cases": cases,
    }
    text = json.dumps(data, separators=(",", ":"), ensure_ascii=False)
    # one case per line: small diffs when a documented change regenerates the file
    text = text.replace('},{"id":', '},\n{"id":')
    FIXTURES.write_text(text + "\n", encoding="utf-8")
    statuses: dict[str, int] = {}
    for c in cases:
        r = c["result"]
        st = r["error"] if isinstance(r, dict) else r[1 + SCHEMAS[r[0]].index("status")]
        for key in st[1:] if isinstance(st, list) else [st.removeprefix("s:")]:
            statuses[key] = statuses.get(key, 0) + 1
    print(f"wrote {FIXTURES} ({FIXTURES.stat().st_size / 1024:.0f} kB, {len(cases)} cases)")
    print(statuses)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
