"""Issue 7 at the command line: honest statuses (unstable_configuration, unstable_equilibrium,
target_error), Ctrl-C (interrupted, exit 130), progress, row-by-row path CSVs, output folders,
help texts. Every asserted number is recomputed here from the segment model, forward kinematics
or finite differences; library calls are replaced only through public seams (pipeline.solve,
redundancy.ik, figures.figN) to make them slow, interrupted or failing.
"""

from __future__ import annotations

import csv
import io
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from helpers import run
from scipy.optimize import brentq

from dualtriangle import cli, kinematics
from dualtriangle import segment as sg
from dualtriangle.cli import main
from dualtriangle.manipulator import Manipulator
from dualtriangle.segment import Segment

ARM3 = Manipulator.symmetric(3)
PAPER_Q0 = (-0.1, 0.1, 0.1)


def assert_error(code, obj, expected, exit_code):
    assert obj["status"] == "error"
    assert set(obj["error"]) == {"code", "message"}
    assert obj["error"]["code"] == expected and obj["error"]["message"]
    assert code == exit_code


def fd_stiffness(seg, q, rest, h=1e-6):
    """K = -dM/dq at fixed rest lengths, by central differences of eq. (1)'s torque."""
    return -float(sg.torque(seg, q + h, rest) - sg.torque(seg, q - h, rest)) / (2 * h)


def linearized_step(arm, q0, target):
    """Eq. (16) written out: q = q0 + J^T (J J^T)^-1 (target - p(q0))."""
    q0 = np.asarray(q0, dtype=float)
    J = kinematics.jacobian(arm, q0)
    dp = np.asarray(target, dtype=float) - kinematics.endpoint(arm, q0)
    return q0 + J.T @ np.linalg.solve(J @ J.T, dp)


def read_rows(path):
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


class _TTY(io.StringIO):
    """A stderr that says it is a terminal."""

    def isatty(self):
        return True


# --------------------------------------------------------------------------------------
# control-law: the configuration it produces is judged; eq. (2) alone is a note


def test_control_law_unstable_configuration_keeps_the_numbers(capsys):
    # the example: b = 2 (a = 1.1, L0 = 0.7 absolute), q = 0.3: K = -4.04
    code, obj, _ = run(capsys, "control-law", 0.3, "--b", 2)
    assert_error(code, obj, "unstable_configuration", 1)
    seg = Segment.symmetric(a=1.1, b=2.0, k=1.0, L0=0.7)
    rest = obj["rest_lengths"]
    assert float(sg.torque(seg, 0.3, rest)) == pytest.approx(0.0, abs=1e-12)  # still held
    assert obj["delta"] == pytest.approx((rest[1] - rest[0]) / 2, abs=1e-15)
    assert obj["stiffness"] == pytest.approx(fd_stiffness(seg, 0.3, rest), rel=1e-7)
    assert obj["stiffness"] == pytest.approx(-4.04, abs=5e-3) and obj["stable"] is False
    assert "0.3" in obj["error"]["message"] and "unstable" in obj["error"]["message"]
    # eq. (2) fails too (0.7 <= 2 b (1 - (a/b)^2) = 4 (1 - 0.3025) = 2.79): a note besides
    (note,) = obj["notes"]
    assert "eq. (2)" in note and "2.79" in note


def test_control_law_unstable_text_output(capsys):
    assert main(["control-law", "0.3", "--b", "2"]) == 1
    out, err = capsys.readouterr()
    assert "stiffness K" in out and "NOT stable" in out and "note: eq. (2)" in out
    assert "error [unstable_configuration]" in err and "Traceback" not in err


def test_control_law_eq2_failing_alone_is_a_note(capsys):
    # a/b = 0.5, L0 = 1 fails eq. (2) (threshold 2 (1 - 0.25) = 1.5), yet q = 1.5 is stable
    code, obj, _ = run(capsys, "control-law", 1.5, "--a", 0.5, "--L0", 1.0)
    assert code == 0 and obj["status"] == "ok" and obj["stable"] is True
    seg = Segment.symmetric(a=0.5, b=1.0, k=1.0, L0=1.0)
    K = fd_stiffness(seg, 1.5, obj["rest_lengths"])
    assert K > 0 and obj["stiffness"] == pytest.approx(K, rel=1e-7)
    (note,) = obj["notes"]
    assert "eq. (2)" in note and "1.5" in note
    # the straight pose of this segment, with equal rest lengths, is indeed not stable
    assert fd_stiffness(seg, 0.0, (1.0, 1.0)) == pytest.approx(1.0 - 1.5, abs=1e-8)
    assert main(["control-law", "1.5", "--a", "0.5", "--L0", "1.0"]) == 0
    out, err = capsys.readouterr()
    assert "note: eq. (2)" in out and err == ""


# --------------------------------------------------------------------------------------
# target_error: how far the configuration puts the end-point from the target


def test_solve_linearized_says_where_the_step_lands(capsys):
    target = (5.9, 0.2)
    argv = ["solve", *target, "--objective", "linearized", "--q0", *PAPER_Q0]
    code, obj, _ = run(capsys, *argv)
    assert code == 0 and obj["status"] == "ok"  # the paper's method stays ok
    q = linearized_step(ARM3, PAPER_Q0, target)
    assert np.allclose(obj["q"], q, atol=1e-12)
    lands = kinematics.endpoint(ARM3, q)
    expected = float(np.hypot(*(lands - target)))
    assert obj["target_error"] == pytest.approx(expected, rel=1e-9)
    assert 0.1 < obj["target_error"] < 0.2  # "up to 0.15 b" in the issue
    # endpoint_error keeps its meaning: simulated end-point vs where the step lands
    assert obj["simulated"]["endpoint_error"] < 1e-8
    assert main([str(a) for a in argv]) == 0
    out, _ = capsys.readouterr()
    assert f"lands {expected:.3g} b from the target" in out


def test_solve_on_target_text(capsys):
    assert main(["solve", "5", "1", "--force", "0", "-0.05"]) == 0
    out, _ = capsys.readouterr()
    assert "the end-point is on the target" in out


def test_ik_target_error(capsys):
    target = (5.9, 0.3)
    code, obj, _ = run(capsys, "ik", *target, "--q0", *PAPER_Q0, "--objective", "linearized")
    assert code == 0
    q = linearized_step(ARM3, PAPER_Q0, target)
    expected = float(np.hypot(*(kinematics.endpoint(ARM3, q) - target)))
    assert expected > 1e-3 and obj["target_error"] == pytest.approx(expected, rel=1e-9)
    code, obj, _ = run(capsys, "ik", 5, 1, "--q0", *PAPER_Q0, "--objective", "sum-abs")
    assert code == 0 and 0 <= obj["target_error"] < 1e-12


def test_path_linearized_target_error_in_csv_and_summary(capsys, tmp_path):
    out = tmp_path / "lin.csv"
    argv = ["path", "--line", 5.9, 0.2, 5.7, 0.6, "--points", 3, "--q0", *PAPER_Q0]
    argv += ["--objective", "linearized", "--force", 0, -0.01, "--out", out]
    code, obj, _ = run(capsys, *argv)
    assert code == 0 and obj["solved"] == 3
    rows = read_rows(out)
    prev = PAPER_Q0
    errs = []
    for row in rows:
        t = (float(row["x"]), float(row["y"]))
        q = linearized_step(ARM3, prev, t)  # each waypoint from the previous one's q
        got = np.array([float(row[f"q{i}"]) for i in (1, 2, 3)])
        assert np.allclose(got, q, atol=1e-12)
        end = kinematics.endpoint(ARM3, q)
        assert np.allclose([float(row["x_end"]), float(row["y_end"])], end, atol=1e-12)
        errs.append(float(np.hypot(*(end - t))))
        assert float(row["target_error"]) == pytest.approx(errs[-1], rel=1e-9)
        assert (float(row["fx"]), float(row["fy"])) == (0.0, -0.01)
        prev = got
    assert obj["max_target_error"] == pytest.approx(max(errs), rel=1e-9)
    assert obj["max_target_error"] > 1e-3


# --------------------------------------------------------------------------------------
# simulate: an equilibrium that is not a minimum


def test_simulate_unstable_equilibrium_and_where_it_falls(capsys):
    # the example: a/b = 0.5, equal rest lengths 0.7 < 1.5 (eq. 2 fails), released at
    # q = (0.01, 0, 0): joint 1 bends to its stable equilibrium, joints 2-3 stay at q = 0
    argv = ["simulate", "--rest-lengths", *[0.7] * 6, "--a", 0.5, "--q-start", 0.01, 0, 0]
    code, obj, _ = run(capsys, *argv)
    assert_error(code, obj, "unstable_equilibrium", 1)
    seg = Segment.symmetric(a=0.5)
    r = (0.7, 0.7)
    q1 = brentq(lambda x: float(sg.torque(seg, x, r)), 1.0, seg.joint_limit * (1 - 1e-9))
    K1, K0 = fd_stiffness(seg, q1, r), fd_stiffness(seg, 0.0, r)
    assert K0 == pytest.approx(0.7 - 2 * (1 - 0.25), abs=1e-8)  # eq. (3) by hand: -0.8
    assert obj["q"][0] == pytest.approx(q1, abs=1e-10) and obj["q"][1:] == [0.0, 0.0]
    assert obj["stable"] is False
    # unloaded, the Hessian is diag(K1, K0, K0)
    assert np.allclose(obj["hessian_eigenvalues"], sorted([K1, K0, K0]), atol=1e-6)
    # released from it the joints at 0 fall either way: the 4 minima (q1, +-q1, +-q1), sorted
    arm = Manipulator.symmetric(3, a=0.5)
    expected = sorted((q1, s2 * q1, s3 * q1) for s2 in (1, -1) for s3 in (1, -1))
    got = obj["falls_to"]
    assert len(got) == 4
    for f, q in zip(got, expected, strict=True):
        assert set(f) == {"q", "endpoint", "stable", "hessian_eigenvalues", "status"}
        assert np.allclose(f["q"], q, atol=1e-9)
        assert f["stable"] is True and f["status"] == "ok"
        assert np.allclose(f["hessian_eigenvalues"], [K1] * 3, atol=1e-6)
        assert np.allclose(f["endpoint"], kinematics.endpoint(arm, np.array(q)), atol=1e-12)
    assert main([str(a) for a in argv]) == 1
    out, err = capsys.readouterr()
    assert "falls to 4 end points" in out and "error [unstable_equilibrium]" in err


# --------------------------------------------------------------------------------------
# figures


def test_figures_eq2_note(capsys, tmp_path, monkeypatch, matplotlib_agg):
    # a/b = 0.5 with L0 = 1 fails eq. (2): make_figures says so in a note, the CLI
    # passes every note on to the JSON and stderr (the drawing itself is stubbed: it is
    # tested in test_figures)
    from dualtriangle import figures

    def stub(path, **kw):
        path.write_bytes(b"\x89PNG\r\n\x1a\n")
        return path

    for name in ("fig2", "fig3", "fig4", "fig5", "fig6"):
        monkeypatch.setattr(figures, name, stub)
    out = tmp_path / "f"
    code, obj, err = run(capsys, "figures", "--a", 0.5, "--L0", 1.0, "--out", out)
    assert code == 0
    eq2 = [n for n in obj["notes"] if "eq. (2)" in n]
    assert eq2 and all(f"figures: {n}" in err for n in eq2)
    # the paper's arm satisfies eq. (2): no such note
    code, obj, _ = run(capsys, "figures", "--out", tmp_path / "g")
    assert code == 0 and not [n for n in obj["notes"] if "eq. (2)" in n]


def test_figures_wrote_one_file_singular(capsys, tmp_path, monkeypatch, matplotlib_agg):
    from dualtriangle import figures

    def stub(path, **kw):  # the drawing is tested elsewhere
        path.write_bytes(b"\x89PNG\r\n\x1a\n")
        return path

    monkeypatch.setattr(figures, "fig2", stub)
    monkeypatch.setattr(figures, "fig3", stub)
    assert main(["figures", "--only", "2", "--out", str(tmp_path / "one")]) == 0
    out, _ = capsys.readouterr()
    assert out.startswith("wrote 1 file:\n") and "1 files" not in out
    assert main(["figures", "--only", "2", "3", "--out", str(tmp_path / "two")]) == 0
    out, _ = capsys.readouterr()
    assert out.startswith("wrote 2 files:\n")


# --------------------------------------------------------------------------------------
# Ctrl-C: exit 130, one JSON object (code interrupted), never a traceback


def _interrupt(*args, **kwargs):
    raise KeyboardInterrupt


def test_ctrl_c_in_solve(capsys, monkeypatch):
    from dualtriangle import pipeline

    monkeypatch.setattr(pipeline, "solve", _interrupt)
    code, obj, err = run(capsys, "solve", 5, 1)
    assert_error(code, obj, "interrupted", 130)
    assert set(obj) == {"status", "error"}
    assert main(["solve", "5", "1"]) == 130
    out, err = capsys.readouterr()
    assert out == "" and "error [interrupted]" in err and "Traceback" not in err


def test_ctrl_c_in_ik_and_simulate(capsys, monkeypatch):
    from dualtriangle import redundancy, statics

    monkeypatch.setattr(redundancy, "ik", _interrupt)
    monkeypatch.setattr(statics, "simulate", _interrupt)
    code, obj, _ = run(capsys, "ik", 5, 1)
    assert_error(code, obj, "interrupted", 130)
    assert obj["error"]["message"].startswith("interrupted (Ctrl-C) in ik of 3 segments after")

    def reporting_then_interrupted(arm, target, q0=None, objective="min-norm", *, progress=None):
        progress(1, 8, 41)
        raise KeyboardInterrupt

    monkeypatch.setattr(redundancy, "ik", reporting_then_interrupted)
    code, obj, _ = run(capsys, "ik", 5, 1, "--segments", 5)
    assert_error(code, obj, "interrupted", 130)
    assert "in ik of 5 segments at start 2/8, 41 iterations, after" in obj["error"]["message"]
    code, obj, _ = run(capsys, "simulate", "--rest-lengths", 0.7, 0.7)
    assert_error(code, obj, "interrupted", 130)


def test_ctrl_c_in_figures_keeps_what_was_written(capsys, tmp_path, monkeypatch, matplotlib_agg):
    from dualtriangle import figures

    def stub(path, **kw):
        path.write_bytes(b"\x89PNG\r\n\x1a\n")
        return path

    monkeypatch.setattr(figures, "fig2", stub)
    monkeypatch.setattr(figures, "fig3", _interrupt)
    out = tmp_path / "f"
    code, obj, _ = run(capsys, "figures", "--only", 2, 3, "--out", out)
    assert_error(code, obj, "interrupted", 130)
    assert [os.path.basename(f) for f in obj["files"]] == [p.name for p in out.iterdir()]
    assert len(obj["files"]) == 1 and "1 figure file" in obj["error"]["message"]


def test_ctrl_c_in_path_keeps_every_finished_row(capsys, tmp_path, monkeypatch):
    from dualtriangle import pipeline

    real = pipeline.solve
    out = tmp_path / "p.csv"
    seen = []

    def slow_then_interrupted(*args, **kwargs):
        # the rows of the waypoints finished so far are on disk before the next is solved
        seen.append(len(out.read_text(encoding="utf-8").splitlines()) if out.exists() else 0)
        if len(seen) == 4:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(pipeline, "solve", slow_then_interrupted)
    code, obj, _ = run(capsys, "path", "--line", 5, 1, 4, 2.5, "--points", 10, "--out", out)
    assert_error(code, obj, "interrupted", 130)
    assert seen == [0, 2, 3, 4]  # header + one row per finished waypoint, row by row
    assert obj["written"] == 3 and obj["points"] == 10 and obj["file"] == str(out)
    assert "3 of 10 waypoints" in obj["error"]["message"]
    rows = read_rows(out)
    assert [int(r["index"]) for r in rows] == [0, 1, 2]
    targets = np.linspace([5, 1], [4, 2.5], 10)[:3]
    for row, t in zip(rows, targets, strict=True):
        q = np.array([float(row[f"q{i}"]) for i in (1, 2, 3)])
        assert np.hypot(*(kinematics.endpoint(ARM3, q) - t)) < 1e-12


def test_sigint_to_a_long_path_exits_130_with_its_rows(tmp_path):
    out = tmp_path / "long.csv"
    argv = [sys.executable, "-m", "dualtriangle", "path", "--line", "5", "1", "4", "2.5"]
    # enough waypoints that the path is still running when the interrupt comes (compiled, 5,000
    # took 0.7 s), and time for a first call that compiles the kernels on a loaded machine
    # (over 60 s measured) before the first rows appear
    argv += ["--points", "100000", "--out", str(out), "--json"]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 600
        while time.monotonic() < deadline and proc.poll() is None:
            if out.exists() and len(out.read_text(encoding="utf-8").splitlines()) >= 4:
                break
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    # the run's own words when it did not stop on the interrupt (seen once in CI: exit 0)
    assert proc.returncode == 130, (proc.returncode, stdout[-500:], stderr[-3000:])
    assert "Traceback" not in stderr
    (line,) = stdout.splitlines()
    obj = json.loads(line)
    assert obj["status"] == "error" and obj["error"]["code"] == "interrupted"
    rows = read_rows(out)
    assert 3 <= len(rows) == obj["written"] < 100000
    assert f"{len(rows)} of 100000 waypoints" in obj["error"]["message"]
    assert all(r["status"] == "ok" and r["fy"] == "0.0" for r in rows)


# --------------------------------------------------------------------------------------
# progress


def test_ik_progress_lines_when_not_a_terminal(capsys, monkeypatch):
    from dualtriangle import redundancy

    real = redundancy.ik

    def reporting_ik(arm, target, q0=None, objective="min-norm", *, progress=None, **kw):
        for i, nit in ((0, 1), (0, 2), (1, 1)):
            progress(i, 2, nit)
        return real(arm, (9.0, 1.0), q0=q0, objective=objective)  # unreachable: exit 1

    monkeypatch.setattr(redundancy, "ik", reporting_ik)
    monkeypatch.setattr(cli, "PROGRESS_INTERVAL", 0.0)
    code, obj, err = run(capsys, "ik", 5, 1, "--segments", 4)
    assert code == 1 and obj["error"]["code"] == "unreachable"
    lines = err.splitlines()
    assert [x.split(" (")[0] for x in lines] == [
        "ik: start 1/2, 1 iteration",
        "ik: start 1/2, 2 iterations",
        "ik: start 2/2, 1 iteration",
    ]
    code, obj, err = run(capsys, "ik", 5, 1, "--segments", 4, "--no-progress")
    assert err == ""
    # with the default interval a quick solve prints nothing
    monkeypatch.setattr(cli, "PROGRESS_INTERVAL", 5.0)
    code, obj, err = run(capsys, "ik", 5, 1, "--segments", 4)
    assert err == ""


def test_ik_progress_on_a_terminal(capsys, monkeypatch):
    from dualtriangle import redundancy

    real = redundancy.ik

    def reporting_ik(arm, target, q0=None, objective="min-norm", *, progress=None, **kw):
        progress(0, 3, 7)
        return real(arm, (9.0, 1.0), q0=q0, objective=objective)

    monkeypatch.setattr(redundancy, "ik", reporting_ik)
    tty = _TTY()
    monkeypatch.setattr(sys, "stderr", tty)
    assert main(["ik", "5", "1", "--segments", "4", "--json"]) == 1
    text = tty.getvalue()
    assert text.startswith("\rik: start 1/3, 7 iterations") and "\n" in text


def test_ik_many_segments_reports_progress(capsys, monkeypatch):
    # the real multi-start solver (n >= 4) calls progress; shown on stderr, JSON untouched
    monkeypatch.setattr(cli, "PROGRESS_INTERVAL", 0.0)
    code, obj, err = run(capsys, "ik", 5, 1, "--segments", 4)
    assert code == 0 and len(obj["q"]) == 4
    assert err.startswith("ik: start 1/") and "iteration" in err


def test_path_progress_bar_on_a_terminal(capsys, tmp_path, monkeypatch):
    tty = _TTY()
    monkeypatch.setattr(sys, "stderr", tty)
    out = tmp_path / "p.csv"
    assert main(["path", "--line", "5", "1", "4", "2", "--points", "4", "--out", str(out)]) == 0
    bar = tty.getvalue()
    assert "4/4" in bar and "waypoint/s" in bar  # tqdm: count, rate (and time left)
    assert (
        main(
            [
                "path",
                "--line",
                "5",
                "1",
                "4",
                "2",
                "--points",
                "4",
                "--out",
                str(out),
                "--no-progress",
            ]
        )
        == 0
    )
    assert tty.getvalue() == bar  # nothing more


def test_path_progress_lines_every_few_seconds_when_not_a_terminal(capsys, tmp_path, monkeypatch):
    monkeypatch.setattr(cli, "PROGRESS_INTERVAL", 0.0)
    out = tmp_path / "p.csv"
    code, _, err = run(capsys, "path", "--line", 5, 1, 4, 2, "--points", 3, "--out", out)
    assert code == 0
    assert [x.split(" (")[0] for x in err.splitlines()] == ["path: 1/3", "path: 2/3", "path: 3/3"]


# --------------------------------------------------------------------------------------
# path: inputs and outputs


def test_path_refuses_to_overwrite_its_csv_input(capsys, tmp_path, monkeypatch):
    wp = tmp_path / "wp.csv"
    text = "x,y\n5,1\n4.8,1.4\n"
    wp.write_text(text, encoding="utf-8")
    (tmp_path / "sub").mkdir()
    link = tmp_path / "link.csv"
    link.symlink_to(wp)
    hard = tmp_path / "hard.csv"
    os.link(wp, hard)
    monkeypatch.chdir(tmp_path / "sub")
    for spelling in (str(wp), "../wp.csv", "./../sub/../wp.csv", str(link), str(hard)):
        code, obj, _ = run(capsys, "path", "--csv", "../wp.csv", "--out", spelling)
        assert_error(code, obj, "invalid_parameters", 2)
        assert "--csv input" in obj["error"]["message"]
        assert wp.read_text(encoding="utf-8") == text


def test_path_out_needs_an_existing_folder(capsys, tmp_path):
    out = tmp_path / "missing" / "deeper" / "o.csv"
    code, obj, _ = run(capsys, "path", "--line", 5, 1, 4, 2, "--out", out)
    assert_error(code, obj, "invalid_parameters", 2)
    assert obj["error"]["message"].startswith("--out: cannot write")
    assert "does not exist" in obj["error"]["message"]
    assert not (tmp_path / "missing").exists()  # nothing created at random places


def test_demo_and_figures_create_only_their_own_folder(capsys, tmp_path, matplotlib_agg):
    for argv in (["demo", "--no-figures", "--points", "2"], ["figures", "--only", "2"]):
        out = tmp_path / "no" / "such" / "dir"
        code, obj, _ = run(capsys, *argv, "--out", out)
        assert_error(code, obj, "invalid_parameters", 2)
        assert "parent folder" in obj["error"]["message"]
        assert not (tmp_path / "no").exists()
    blocker = tmp_path / "file"
    blocker.write_text("", encoding="utf-8")
    for argv in (["demo", "--no-figures", "--points", "2"], ["figures", "--only", "2"]):
        code, obj, _ = run(capsys, *argv, "--out", blocker)
        assert_error(code, obj, "invalid_parameters", 2)
        assert "must be a folder" in obj["error"]["message"]


# --------------------------------------------------------------------------------------
# help texts match behaviour


def test_demo_help_says_line_and_the_real_default_force(capsys):
    _, obj, _ = run(capsys, "demo", "--help")
    text = " ".join(obj["help"].split())
    assert "straight line" in text and " arc" not in text
    fx, fy = cli.DEMO_FORCE
    assert f"loaded run (default {fx:g} {fy:g}" in text
    # and that is what the demo really uses for its loaded run (the test of the demo run
    # itself, tests/test_cli.py, checks the loaded case's force against (0, -0.05))
    assert cli.DEMO_FORCE == (0.0, -0.05)


def test_path_help_explains_line_and_circle(capsys):
    _, obj, _ = run(capsys, "path", "--help")
    text = " ".join(obj["help"].split())
    assert "straight line from (X0, Y0) to (X1, Y1)" in text
    assert "circle of centre (CX, CY) and radius R" in text


def test_equilibria_does_not_use_L0(capsys):
    # the README's example passes no --L0: with the rest lengths given, L0 does not act
    base = ["equilibria", "--rest-lengths", 0.7, 0.7, "--a", 0.5]
    _, a, _ = run(capsys, *base)
    _, b, _ = run(capsys, *base, "--L0", 1.0)
    _, c, _ = run(capsys, *base, "--L0", 3.0)
    assert a == b == c and len(a["equilibria"]) == 3
    seg = Segment.symmetric(a=0.5)
    for e in a["equilibria"]:
        assert float(sg.torque(seg, e["q"], (0.7, 0.7))) == pytest.approx(0, abs=1e-12)


def test_exit_status_of_every_code():
    # the README's table: invalid input 2, interrupted 130, every other failure 1
    from dualtriangle.errors import STATUS_CODES

    for code in STATUS_CODES:
        assert cli._exit_for(code) == {"invalid_parameters": 2, "interrupted": 130}.get(code, 1)


@pytest.mark.parametrize("as_json", [False, True])
def test_sigint_while_the_package_imports_exits_130_without_a_traceback(tmp_path, as_json):
    # a stand-in package that signals when its import has started and then takes long: the
    # console entry point (_dualtriangle_launch) must turn the Ctrl-C into exit 130
    fake = tmp_path / "fake" / "dualtriangle"
    fake.mkdir(parents=True)
    started = tmp_path / "started"
    (fake / "__init__.py").write_text(
        f"import pathlib, time\npathlib.Path({str(started)!r}).touch()\ntime.sleep(60)\n",
        encoding="utf-8",
    )
    env = {**os.environ, "PYTHONPATH": str(tmp_path / "fake")}
    code = "import sys, _dualtriangle_launch; sys.exit(_dualtriangle_launch.main())"
    argv = [sys.executable, "-c", code, "solve", "5", "1"] + (["--json"] if as_json else [])
    proc = subprocess.Popen(
        argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
    )
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and not started.exists():
            time.sleep(0.02)
        assert started.exists()
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    # the run's own words when it did not stop on the interrupt
    assert proc.returncode == 130, (proc.returncode, stdout[-500:], stderr[-3000:])
    assert "Traceback" not in stderr
    if as_json:
        (line,) = stdout.splitlines()
        assert json.loads(line)["error"]["code"] == "interrupted"
    else:
        assert stdout == "" and "error [interrupted]" in stderr
