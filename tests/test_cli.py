"""The command-line contract (issues 2-4): JSON shape and types, exit codes, values checked against
independent computations (torque balance, finite differences, energy gradients, forward kinematics).

Most tests call ``main([...])`` in-process and parse stdout; two run the real entry points.
"""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dualtriangle import kinematics
from dualtriangle import segment as sg
from dualtriangle.cli import main
from dualtriangle.manipulator import Manipulator
from dualtriangle.segment import Segment

PAPER = Segment.symmetric()  # a = 1.1, b = 1, k = 1, L0 = 0.7
ARM3 = Manipulator.symmetric(3)
EXIT = {"invalid_parameters": 2}  # every other code exits 1


def _no_nan(name):
    raise AssertionError(f"JSON output contains {name}")


def run(capsys, *argv):
    """Run the CLI with --json; return (exit code, parsed JSON, stderr)."""
    argv = [str(a) for a in argv]
    if "--json" not in argv:
        argv.append("--json")
    code = main(argv)
    out, err = capsys.readouterr()
    lines = out.splitlines()
    assert len(lines) == 1, f"expected exactly one line of JSON on stdout, got {out!r}"
    obj = json.loads(lines[0], parse_constant=_no_nan)
    assert isinstance(obj, dict)
    return code, obj, err


def assert_error(code, obj, expected):
    assert obj["status"] == "error"
    assert set(obj["error"]) == {"code", "message"}
    assert obj["error"]["code"] == expected
    assert isinstance(obj["error"]["message"], str) and obj["error"]["message"]
    assert code == EXIT.get(expected, 1)


def is_float(x):
    return isinstance(x, float) and math.isfinite(x)


def floats(v, n=None):
    return isinstance(v, list) and all(is_float(x) for x in v) and (n is None or len(v) == n)


# --------------------------------------------------------------------------------------
# argument handling common to every subcommand


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["control-law", "nan"], "argument Q: must be a finite number, got 'nan'"),
        (["control-law", "0.1", "--m-ext", "inf"], "argument --m-ext: must be a finite number"),
        (["control-law", "0.1", "--m-ext", "-inf"], "argument --m-ext: must be a finite number"),
        (["control-law", "0.1", "--a", "-1"], "argument --a: must be a positive finite number"),
        (["control-law", "0.1", "--L0", "0"], "argument --L0: must be a positive finite number"),
        (["control-law", "0.1", "--b", "nan"], "argument --b: must be a positive finite number"),
        (["control-law", "abc"], "argument Q: must be a finite number, got 'abc'"),
        (["control-law", "0.1", "--bogus"], "unrecognized arguments: --bogus"),
        (["control-law"], "the following arguments are required: Q"),
        (["no-such-command"], "invalid choice: 'no-such-command'"),
        ([], "the following arguments are required: COMMAND"),
        (["equilibria", "--rest-lengths", "0.7"], "argument --rest-lengths: expected 2"),
        (["ik", "5", "nan"], "argument Y: must be a finite number"),
        (["ik", "5", "1", "--q0", "0", "nan", "0"], "argument --q0: must be a finite number"),
        (["ik", "5", "1", "--segments", "0"], "argument --segments: must be an integer >= 1"),
        (["ik", "5", "1", "--objective", "fast"], "argument --objective: invalid choice"),
        (["solve", "5", "1", "--force", "0", "nan"], "argument --force: must be a finite number"),
        (["simulate", "--rest-lengths", "0.7", "inf"], "argument --rest-lengths: must be a finite"),
        (["path", "--line", "5", "0", "4", "nan", "--out", "x.csv"], "argument --line: must be"),
        (["path", "--line", "5", "0", "4", "1"], "the following arguments are required: --out"),
        (["path", "--out", "x.csv"], "one of the arguments --line --circle --csv is required"),
        (["path", "--circle", "5", "0", "1", "--points", "1", "--out", "x.csv"], "--points"),
        (["demo", "--points", "x"], "argument --points: must be an integer >= 2"),
    ],
)
def test_bad_arguments_give_the_json_error_and_exit_2(capsys, argv, needle):
    code, obj, _ = run(capsys, *argv)
    assert_error(code, obj, "invalid_parameters")
    assert needle in obj["error"]["message"]


def test_bad_arguments_without_json_print_usage_to_stderr(capsys):
    assert main(["control-law", "nan"]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert "usage: dualtriangle control-law" in err
    assert "argument Q: must be a finite number, got 'nan'" in err


def test_json_flag_before_the_subcommand(capsys):
    code = main(["--json", "control-law", "0.2"])
    obj = json.loads(capsys.readouterr().out)
    assert code == 0 and obj["status"] == "ok"


def test_negative_numbers_in_exponent_form_are_numbers(capsys):
    code, obj, _ = run(capsys, "control-law", "-1e-1", "--m-ext", "-2.5e-2")
    assert code == 0
    assert obj["q"] == -0.1 and obj["m_ext"] == -0.025


def test_help_exits_0(capsys):
    assert main(["--help"]) == 0
    assert "control-law" in capsys.readouterr().out


# --------------------------------------------------------------------------------------
# control-law


CONTROL_KEYS = {
    "status",
    "q",
    "m_ext",
    "delta",
    "rest_lengths",
    "stiffness",
    "sensitivity",
    "stable",
}


@pytest.mark.parametrize(("q", "m_ext"), [(0.3, 0.0), (-0.8, 0.0), (0.5, 0.2), (-1.2, -0.15)])
def test_control_law_balances_the_torque(capsys, q, m_ext):
    code, obj, _ = run(capsys, "control-law", q, "--m-ext", m_ext)
    assert code == 0
    assert set(obj) == CONTROL_KEYS and obj["status"] == "ok"
    for key in ("q", "m_ext", "delta", "stiffness", "sensitivity"):
        assert is_float(obj[key]), key
    assert floats(obj["rest_lengths"], 2) and isinstance(obj["stable"], bool)
    assert obj["q"] == q and obj["m_ext"] == m_ext
    L1, L2 = obj["rest_lengths"]
    d = obj["delta"]
    assert L1 == pytest.approx(0.7 - d, abs=1e-15) and L2 == pytest.approx(0.7 + d, abs=1e-15)
    # equilibrium M(q) + M_ext = 0 with the reported rest lengths (eq. 1)
    assert float(sg.torque(PAPER, q, [L1, L2])) + m_ext == pytest.approx(0.0, abs=1e-12)
    # stiffness K = -dM/dq at fixed rest lengths, by central differences
    h = 1e-6
    fd = -(sg.torque(PAPER, q + h, [L1, L2]) - sg.torque(PAPER, q - h, [L1, L2])) / (2 * h)
    assert obj["stiffness"] == pytest.approx(float(fd), rel=1e-7)
    assert obj["stable"] is (obj["stiffness"] > 0)
    # sensitivity dDelta/dq at fixed M_ext, by differences of two more CLI calls
    _, plus, _ = run(capsys, "control-law", q + h, "--m-ext", m_ext)
    _, minus, _ = run(capsys, "control-law", q - h, "--m-ext", m_ext)
    assert obj["sensitivity"] == pytest.approx((plus["delta"] - minus["delta"]) / (2 * h), rel=1e-6)


def test_control_law_hand_value_at_zero(capsys):
    # eq. (5) at q = 0: Delta = -M_ext / (2 k a); K = k (L0 b - 2 (b^2 - a^2)) by hand
    code, obj, _ = run(capsys, "control-law", 0, "--m-ext", 0.11, "--a", 1.1, "--L0", 0.9)
    assert code == 0
    assert obj["delta"] == pytest.approx(-0.11 / 2.2, abs=1e-15)
    assert obj["stiffness"] == pytest.approx(0.9 - 2 * (1 - 1.21), abs=1e-12)


def test_control_law_parameters_are_absolute_and_independent(capsys):
    _, base, _ = run(capsys, "control-law", 0.1)
    _, b2, _ = run(capsys, "control-law", 0.1, "--b", 2)
    seg = Segment.symmetric(a=1.1, b=2.0, k=1.0, L0=0.7)  # --b 2 does not rescale a or L0
    assert float(sg.torque(seg, 0.1, b2["rest_lengths"])) == pytest.approx(0, abs=1e-12)
    assert b2["delta"] != pytest.approx(base["delta"])


def test_control_law_reports_instability_as_data(capsys):
    # a/b = 0.5 with L0 = 1 violates eq. (2) (threshold 1.5): q = 0 is held, but unstable
    code, obj, _ = run(capsys, "control-law", 0, "--a", 0.5, "--L0", 1.0)
    assert code == 0 and obj["status"] == "ok"
    assert obj["stable"] is False
    assert obj["stiffness"] == pytest.approx(1.0 - 2 * (1 - 0.25), abs=1e-12)  # K(0) = -0.5


@pytest.mark.parametrize("factor", [1.0, 1.01, -1.0, -3.0])
def test_control_law_joint_limit(capsys, factor):
    qlim = PAPER.joint_limit  # pi - 2 atan(a/b)
    assert qlim == pytest.approx(math.pi - 2 * math.atan(1.1))
    code, obj, _ = run(capsys, "control-law", repr(factor * qlim), "--L0", 2)
    assert_error(code, obj, "joint_limits")
    # just inside the limit is a valid request (L0 = 2 keeps both rest lengths positive there)
    q_in = math.copysign(qlim * (1 - 1e-9), factor)
    code, obj, _ = run(capsys, "control-law", repr(q_in), "--L0", 2)
    assert code == 0 and min(obj["rest_lengths"]) > 0


def test_control_law_nonpositive_rest_length(capsys):
    # q = 0: Delta = -M_ext/(2ka) = 5/2.2 > L0, so L1_0 = L0 - Delta < 0
    code, obj, _ = run(capsys, "control-law", 0, "--m-ext", -5)
    assert_error(code, obj, "nonpositive_rest_length")


def _singular_config(tmp_path):
    # narrow triangles and a much stiffer spring 2: dM/dDelta = k1 c sin(th1/2) + k2 c sin(th2/2)
    # vanishes where th2 = beta - q < 0 balances it (only possible for unequal segments)
    p = tmp_path / "asym.toml"
    p.write_text(
        "[[segments]]\na1 = 0.2\nb1 = 1\na2 = 0.2\nb2 = 1\nk1 = 1\nk2 = 10\nL0 = 0.7\n",
        encoding="utf-8",
    )
    seg = Segment(a1=0.2, b1=1, a2=0.2, b2=1, k1=1, k2=10, L0=0.7)
    beta = 2 * math.atan(0.2)

    def dM(q):  # dM/dDelta written out by hand from eq. (1) with rest lengths L0 -+ Delta
        c = math.hypot(0.2, 1)
        return c * (1 * math.sin((beta + q) / 2) + 10 * math.sin((beta - q) / 2))

    from scipy.optimize import brentq

    q_sing = brentq(dM, beta, seg.joint_limit * 0.999, xtol=1e-16)
    return p, seg, q_sing


def test_control_law_singular_control(capsys, tmp_path):
    p, seg, q_sing = _singular_config(tmp_path)
    code, obj, _ = run(capsys, "control-law", repr(q_sing), "--config", p)
    assert_error(code, obj, "singular_control")
    # away from it the asymmetric segment is controlled, and the answer balances the torque
    code, obj, _ = run(capsys, "control-law", 0.3, "--config", p, "--m-ext", 0.01)
    assert code == 0
    assert float(sg.torque(seg, 0.3, obj["rest_lengths"])) + 0.01 == pytest.approx(0, abs=1e-12)


def test_control_law_config_and_override(capsys, tmp_path):
    p = tmp_path / "arm.toml"
    p.write_text("a = 0.9\nL0 = 1.2\n", encoding="utf-8")
    _, from_file, _ = run(capsys, "control-law", 0.4, "--config", p)
    seg = Segment.symmetric(a=0.9, b=1.0, k=1.0, L0=1.2)
    assert float(sg.torque(seg, 0.4, from_file["rest_lengths"])) == pytest.approx(0, abs=1e-12)
    _, over, _ = run(capsys, "control-law", 0.4, "--config", p, "--L0", 0.8)
    seg = Segment.symmetric(a=0.9, b=1.0, k=1.0, L0=0.8)  # a from the file, L0 from the flag
    assert float(sg.torque(seg, 0.4, over["rest_lengths"])) == pytest.approx(0, abs=1e-12)
    assert sum(over["rest_lengths"]) == pytest.approx(1.6)


def test_config_errors_are_invalid_parameters_naming_the_key(capsys, tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[[segments]]\na1=1\nb1=1\na2=-1\nb2=1\nk1=1\nk2=1\nL0=1\n", encoding="utf-8")
    code, obj, _ = run(capsys, "control-law", 0.1, "--config", p)
    assert_error(code, obj, "invalid_parameters")
    assert "segments[0].a2" in obj["error"]["message"] and "got -1" in obj["error"]["message"]
    code, obj, _ = run(capsys, "control-law", 0.1, "--config", tmp_path / "missing.toml")
    assert_error(code, obj, "invalid_parameters")
    assert "missing.toml" in obj["error"]["message"]


def test_control_law_human_output(capsys):
    assert main(["control-law", "0.3"]) == 0
    out, err = capsys.readouterr()
    assert "Delta" in out and "deg" in out and err == ""
    assert main(["control-law", "3"]) == 1
    out, err = capsys.readouterr()
    assert out == "" and "error [joint_limits]" in err


# --------------------------------------------------------------------------------------
# equilibria


def _brute_roots(seg, rest, m_ext, n=200000):
    """Sign changes of M + M_ext on a dense grid (independent of the solver's bracketing); the
    grid has an even number of points, so it misses the symmetric root q = 0 itself."""
    lim = seg.joint_limit * (1 - 1e-9)
    q = np.linspace(-lim, lim, n)
    f = sg.torque(seg, q, rest) + m_ext
    return q[:-1][np.sign(f[:-1]) != np.sign(f[1:])]


@pytest.mark.parametrize(
    ("params", "rest", "m_ext"),
    [
        ({}, (0.7, 0.7), 0.0),
        ({}, (0.55, 0.85), 0.05),
        ({"a": 0.5, "L0": 1.0}, (0.7, 0.7), 0.0),  # a/b < 1, below eq. (2): three equilibria
        ({"a": 0.5}, (1.0, 1.0), 0.02),
    ],
)
def test_equilibria_are_all_the_zeros(capsys, params, rest, m_ext):
    flags = [x for k, v in params.items() for x in (f"--{k}", v)]
    code, obj, _ = run(capsys, "equilibria", "--rest-lengths", *rest, "--m-ext", m_ext, *flags)
    assert code == 0 and set(obj) == {"status", "equilibria"} and obj["status"] == "ok"
    seg = Segment.symmetric(**{"a": 1.1, "b": 1.0, "k": 1.0, "L0": 0.7, **params})
    eqs = obj["equilibria"]
    qs = [e["q"] for e in eqs]
    assert qs == sorted(qs)
    brute = _brute_roots(seg, rest, m_ext)
    assert len(eqs) == len(brute) >= 1
    for e, qb in zip(eqs, brute, strict=True):
        assert set(e) == {"q", "stiffness", "stable"}
        assert is_float(e["q"]) and is_float(e["stiffness"]) and isinstance(e["stable"], bool)
        assert abs(e["q"] - qb) < 1e-4
        assert float(sg.torque(seg, e["q"], rest)) + m_ext == pytest.approx(0, abs=1e-12)
        h = 1e-6
        fd = -(sg.torque(seg, e["q"] + h, rest) - sg.torque(seg, e["q"] - h, rest)) / (2 * h)
        assert e["stiffness"] == pytest.approx(float(fd), rel=1e-6, abs=1e-9)
        assert e["stable"] is (e["stiffness"] > 0)
    if params.get("L0") == 1.0 and params.get("a") == 0.5:
        assert [e["stable"] for e in eqs] == [True, False, True]


def test_equilibria_hand_value(capsys):
    code, obj, _ = run(capsys, "equilibria", "--rest-lengths", 0.7, 0.7)
    assert code == 0
    assert len(obj["equilibria"]) == 1
    (e,) = obj["equilibria"]
    assert e["q"] == pytest.approx(0, abs=1e-12)
    assert e["stiffness"] == pytest.approx(0.7 - 2 * (1 - 1.21), abs=1e-12)  # K(0) by hand
    assert e["stable"] is True


@pytest.mark.parametrize("rest", [(0.7, -0.7), (0, 0.7)])
def test_equilibria_nonpositive_rest_lengths_are_invalid(capsys, rest):
    code, obj, _ = run(capsys, "equilibria", "--rest-lengths", *rest)
    assert_error(code, obj, "invalid_parameters")
    assert "--rest-lengths" in obj["error"]["message"]


def test_equilibria_empty_list_is_ok(capsys):
    # a torque larger than the springs can ever balance: no equilibrium, which is an answer
    code, obj, _ = run(capsys, "equilibria", "--rest-lengths", 0.7, 0.7, "--m-ext", 50)
    assert code == 0 and obj == {"status": "ok", "equilibria": []}
    q = np.linspace(-PAPER.joint_limit, PAPER.joint_limit, 10001)
    assert np.all(sg.torque(PAPER, q, (0.7, 0.7)) + 50 > 0)


# --------------------------------------------------------------------------------------
# simulate


def gradient(arm, q, rest, F):
    """grad V = -M_i(q_i) - tau_i with tau = J^T F (conventions), from the segment torque."""
    M = np.array(
        [float(sg.torque(s, qi, r)) for s, qi, r in zip(arm.segments, q, rest, strict=True)]
    )
    return -M - kinematics.jacobian(arm, np.asarray(q)).T @ np.asarray(F)


@pytest.mark.parametrize(
    ("rest", "force", "start"),
    [
        ([0.6, 0.8, 0.7, 0.7, 0.7, 0.7], None, None),
        ([0.6, 0.8, 0.75, 0.65, 0.7, 0.7], (0.0, -0.05), None),
        ([0.65, 0.75, 0.7, 0.7], (0.02, 0.03), (0.1, -0.1)),
        ([0.7, 0.7], (0.0, 0.1), None),
    ],
)
def test_simulate_finds_an_equilibrium(capsys, rest, force, start):
    argv = ["simulate", "--rest-lengths", *rest]
    if force is not None:
        argv += ["--force", *force]
    if start is not None:
        argv += ["--q-start", *start]
    code, obj, _ = run(capsys, *argv)
    n = len(rest) // 2
    assert code == 0
    assert set(obj) == {"status", "q", "endpoint", "stable", "hessian_eigenvalues"}
    assert obj["status"] == "ok" and isinstance(obj["stable"], bool)
    assert (
        floats(obj["q"], n) and floats(obj["endpoint"], 2) and floats(obj["hessian_eigenvalues"], n)
    )
    arm = Manipulator.symmetric(n)
    q = np.array(obj["q"])
    F = (0.0, 0.0) if force is None else force
    R = np.reshape(rest, (n, 2))
    assert np.linalg.norm(gradient(arm, q, R, F)) < 1e-9
    assert np.allclose(obj["endpoint"], kinematics.endpoint(arm, q), atol=1e-12)
    # Hessian by central differences of the gradient; its eigenvalues ascending
    h = 1e-6
    H = np.column_stack(
        [
            (gradient(arm, q + h * e, R, F) - gradient(arm, q - h * e, R, F)) / (2 * h)
            for e in np.eye(n)
        ]
    )
    ev = np.linalg.eigvalsh(0.5 * (H + H.T))
    assert obj["hessian_eigenvalues"] == sorted(obj["hessian_eigenvalues"])
    assert np.allclose(obj["hessian_eigenvalues"], ev, atol=1e-6)
    assert obj["stable"] is bool(ev[0] > 0)


def test_simulate_reports_instability_as_data(capsys):
    # straight chain, equal rest lengths, axial compression far beyond buckling: released at
    # the (symmetric) equilibrium it stays there, unstable
    code, obj, _ = run(capsys, "simulate", "--rest-lengths", *[0.7] * 6, "--force", -3, 0)
    assert code == 0 and obj["stable"] is False
    assert obj["q"] == [0.0, 0.0, 0.0] and obj["hessian_eigenvalues"][0] < 0


@pytest.mark.parametrize(
    ("argv", "code", "needle"),
    [
        (["--rest-lengths", 0.6, 0.8, 0.7], "invalid_parameters", "even count"),
        (["--rest-lengths", 0.6, 0], "invalid_parameters", "L12"),
        (["--rest-lengths", 0.6, 0.8, -0.1, 0.7], "invalid_parameters", "L21"),
        (["--rest-lengths", 0.6, 0.8, "--q-start", 0, 0], "invalid_parameters", "--q-start"),
        (["--rest-lengths", 0.6, 0.8, "--q-start", 1.6], "joint_limits", ""),
    ],
)
def test_simulate_errors(capsys, argv, code, needle):
    rc, obj, _ = run(capsys, "simulate", *argv)
    assert_error(rc, obj, code)
    assert needle in obj["error"]["message"]


def test_simulate_with_config(capsys, tmp_path):
    p = tmp_path / "two.toml"
    p.write_text(
        "[[segments]]\na=1.1\nb=1\nk=1\nL0=0.7\n[[segments]]\n"
        "a1=1.0\nb1=0.8\na2=1.2\nb2=1.0\nk1=2\nk2=1.5\nL0=0.9\nforce = [0.0, -0.02]\n",
        encoding="utf-8",
    )
    code, obj, _ = run(capsys, "simulate", "--rest-lengths", 0.6, 0.8, 0.9, 0.9, "--config", p)
    assert_error(code, obj, "invalid_parameters")  # force inside [[segments]] is an unknown key
    assert "segments[1].force" in obj["error"]["message"]
    p.write_text(
        "force = [0.0, -0.02]\n[[segments]]\na=1.1\nb=1\nk=1\nL0=0.7\n[[segments]]\n"
        "a1=1.0\nb1=0.8\na2=1.2\nb2=1.0\nk1=2\nk2=1.5\nL0=0.9\n",
        encoding="utf-8",
    )
    code, obj, _ = run(capsys, "simulate", "--rest-lengths", 0.6, 0.8, 0.9, 0.9, "--config", p)
    assert code == 0
    arm = Manipulator(
        segments=(
            Segment.symmetric(),
            Segment(a1=1.0, b1=0.8, a2=1.2, b2=1.0, k1=2, k2=1.5, L0=0.9),
        )
    )
    R = np.array([[0.6, 0.8], [0.9, 0.9]])
    assert np.linalg.norm(gradient(arm, np.array(obj["q"]), R, (0.0, -0.02))) < 1e-9
    # the flag overrides the file's force
    code, obj2, _ = run(
        capsys, "simulate", "--rest-lengths", 0.6, 0.8, 0.9, 0.9, "--config", p, "--force", 0, 0
    )
    assert np.linalg.norm(gradient(arm, np.array(obj2["q"]), R, (0.0, 0.0))) < 1e-9
    assert obj2["q"] != obj["q"]
    # three pairs of rest lengths do not fit the file's two segments
    code, obj, _ = run(capsys, "simulate", "--rest-lengths", *[0.7] * 6, "--config", p)
    assert_error(code, obj, "invalid_parameters")


# --------------------------------------------------------------------------------------
# figures

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_figures_writes_png_files(capsys, tmp_path):
    code, obj, err = run(capsys, "figures", "--out", tmp_path / "figs", "--only", "2", "fig3")
    assert code == 0 and set(obj) == {"status", "files"} and obj["status"] == "ok"
    names = [Path(f).name for f in obj["files"]]
    assert [n[:5] for n in names] == ["fig2_", "fig3_"]
    for f in obj["files"]:
        data = Path(f).read_bytes()
        assert data[:8] == PNG_MAGIC and len(data) > 10_000
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == sorted(names)
    assert "wrote" in err  # progress goes to stderr, stdout holds only the JSON


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--only", "fig9"], "--only: unknown figure 'fig9'"),
        (["--a", "2"], "takes no segment parameters"),
    ],
)
def test_figures_bad_requests(capsys, tmp_path, argv, needle):
    code, obj, _ = run(capsys, "figures", "--out", tmp_path, *argv)
    assert_error(code, obj, "invalid_parameters")
    assert needle in obj["error"]["message"]
    assert list(tmp_path.iterdir()) == []


def test_figures_without_matplotlib_is_a_clear_error(capsys, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # makes `import matplotlib` fail
    code, obj, _ = run(capsys, "figures", "--out", tmp_path / "figs")
    assert_error(code, obj, "invalid_parameters")
    assert (
        "matplotlib" in obj["error"]["message"] and "dualtriangle[plot]" in obj["error"]["message"]
    )
    assert not (tmp_path / "figs").exists()


# --------------------------------------------------------------------------------------
# entry points


def test_python_dash_m_help():
    r = subprocess.run(
        [sys.executable, "-m", "dualtriangle", "--help"], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 0
    for cmd in ("control-law", "equilibria", "figures", "ik", "solve", "simulate", "path", "demo"):
        assert cmd in r.stdout


def test_installed_console_script():
    exe = shutil.which("dualtriangle") or str(Path(sys.executable).with_name("dualtriangle"))
    assert os.path.exists(exe), "the console script dualtriangle is not installed"
    r = subprocess.run(
        [exe, "control-law", "0.2", "--json"], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 0
    obj = json.loads(r.stdout)
    assert obj["status"] == "ok"
    assert float(sg.torque(PAPER, 0.2, obj["rest_lengths"])) == pytest.approx(0, abs=1e-12)
    r = subprocess.run(
        [exe, "control-law", "nan", "--json"], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 2 and json.loads(r.stdout)["error"]["code"] == "invalid_parameters"


_ = csv  # used by the path tests below
