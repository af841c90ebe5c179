"""TOML configuration: schema, validation messages naming the key, merging with flags."""

from __future__ import annotations

from pathlib import Path

import pytest

from dualtriangle import config as cfg
from dualtriangle.errors import DualTriangleError
from dualtriangle.manipulator import Manipulator
from dualtriangle.segment import Segment

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "arm.toml"


def write(tmp_path, text, name="arm.toml"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def load_error(tmp_path, text) -> str:
    with pytest.raises(DualTriangleError) as info:
        cfg.load_config(write(tmp_path, text))
    assert info.value.code == "invalid_parameters"
    return info.value.message


def test_example_file_is_valid_and_is_the_papers_arm():
    c = cfg.load_config(EXAMPLE)
    arm = cfg.resolve_arm(c)
    assert arm == Manipulator.symmetric(3, a=1.1, b=1.0, k=1.0, L0=0.7)
    assert c.q0 == (-0.1, 0.1, 0.1)
    assert c.force == (0.0, -0.05)
    assert c.objective == "min-norm"


def test_empty_file_gives_the_cli_defaults(tmp_path):
    c = cfg.load_config(write(tmp_path, ""))
    assert cfg.resolve_arm(c) == Manipulator.symmetric(3, 1.1, 1.0, 1.0, 0.7)
    assert cfg.resolve_force(c, None) == (0.0, 0.0)
    assert cfg.resolve_objective(c, None) == "min-norm"
    assert cfg.resolve_q0(c, None, cfg.resolve_arm(c)) is None


def test_uniform_arm_and_flag_overrides(tmp_path):
    c = cfg.load_config(write(tmp_path, "n_segments = 4\na = 0.9\nb = 2\nk = 3\nL0 = 1.5\n"))
    assert cfg.resolve_arm(c) == Manipulator.symmetric(4, a=0.9, b=2.0, k=3.0, L0=1.5)
    # a flag overrides only its own key; the others stay as in the file (absolute, independent)
    arm = cfg.resolve_arm(c, a=1.3, n_segments=2)
    assert arm == Manipulator.symmetric(2, a=1.3, b=2.0, k=3.0, L0=1.5)


def test_per_segment_tables_general_and_symmetric(tmp_path):
    text = """
[[segments]]
a1 = 1.0
b1 = 1.0
a2 = 1.2
b2 = 0.9
k1 = 1.0
k2 = 2.0
L0 = 0.8

[[segments]]
a = 1.1
b = 1
k = 1
L0 = 0.7
"""
    c = cfg.load_config(write(tmp_path, text))
    arm = cfg.resolve_arm(c)
    assert arm.segments == (
        Segment(a1=1.0, b1=1.0, a2=1.2, b2=0.9, k1=1.0, k2=2.0, L0=0.8),
        Segment.symmetric(1.1, 1.0, 1.0, 0.7),
    )
    assert c.n == 2
    # the link between them is b2(1) + b1(2) = 0.9 + 1
    assert arm.link_lengths[0] == pytest.approx(1.9)
    assert cfg.resolve_segment(c, index=1) == arm.segments[0]
    assert cfg.resolve_segment(c, index=2) == arm.segments[1]


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        # the brief's example message
        (
            "[[segments]]\na=1\nb=1\nk=1\nL0=1\n[[segments]]\n"
            "a1=1\nb1=1\na2=-1\nb2=1\nk1=1\nk2=1\nL0=1\n",
            "arm.toml: segments[1].a2 must be a positive finite number, got -1",
        ),
        ("a = nan\n", "arm.toml: a must be a positive finite number, got nan"),
        ("L0 = inf\n", "arm.toml: L0 must be a positive finite number, got inf"),
        ("b = 0\n", "arm.toml: b must be a positive finite number, got 0"),
        ("k = 'stiff'\n", "arm.toml: k must be a positive finite number, got 'stiff'"),
        ("a = true\n", "arm.toml: a must be a positive finite number, got True"),
        ("n_segments = 0\n", "arm.toml: n_segments must be an integer >= 1, got 0"),
        ("n_segments = 2.5\n", "arm.toml: n_segments must be an integer >= 1, got 2.5"),
        ("colour = 'red'\n", "arm.toml: unknown key 'colour'"),
        ("[[segments]]\na=1\nb=1\nk=1\nL0=1\nc=2\n", "arm.toml: unknown key segments[0].c"),
        ("[[segments]]\na=1\nb=1\nk=1\n", "segments[0] (segment 1) is missing segments[0].L0"),
        ("[[segments]]\na=1\na1=1\nb=1\nk=1\nL0=1\n", "segments[0] (segment 1) mixes"),
        ("a = 1\n[[segments]]\na=1\nb=1\nk=1\nL0=1\n", "segments cannot be combined with a"),
        ("segments = []\n", "segments must be a non-empty array of tables"),
        ("segments = [1, 2]\n", "segments[0] (segment 1) must be a table, got 1"),
        ("q0 = [0.1, nan, 0.1]\n", "arm.toml: q0[1] must be a finite number, got nan"),
        ("q0 = 0.1\n", "arm.toml: q0 must be an array of numbers, got 0.1"),
        (
            "n_segments = 2\nq0 = [0.1, 0.2, 0.3]\n",
            "q0 must have 2 angles (one per segment), got 3",
        ),
        ("force = [1.0]\n", "arm.toml: force must have 2 entries, got 1"),
        ("force = [0, 'x']\n", "arm.toml: force[1] must be a finite number, got 'x'"),
        ("objective = 'fastest'\n", "arm.toml: objective must be one of sum-abs, max-abs"),
        ("a = \n", "arm.toml: not valid TOML"),
    ],
)
def test_errors_name_the_key(tmp_path, text, expected):
    assert expected in load_error(tmp_path, text)


def test_missing_file_is_invalid(tmp_path):
    with pytest.raises(DualTriangleError) as info:
        cfg.load_config(tmp_path / "nope.toml")
    assert info.value.code == "invalid_parameters"
    assert "nope.toml" in info.value.message


def test_flags_cannot_override_per_segment_tables(tmp_path):
    c = cfg.load_config(write(tmp_path, "[[segments]]\na=1\nb=1\nk=1\nL0=1\n"))
    with pytest.raises(DualTriangleError, match="--a cannot override"):
        cfg.resolve_arm(c, a=1.2)
    with pytest.raises(DualTriangleError, match="--segments 3 contradicts the 1"):
        cfg.resolve_arm(c, n_segments=3)
    assert cfg.resolve_arm(c, n_segments=1).n == 1
    with pytest.raises(DualTriangleError, match="--segment must be between 1 and 1"):
        cfg.resolve_segment(c, index=2)


def test_q0_force_objective_precedence(tmp_path):
    c = cfg.load_config(
        write(tmp_path, "q0 = [0.1, 0.2, 0.3]\nforce = [1, 2]\nobjective = 'sum-abs'\n")
    )
    arm = cfg.resolve_arm(c)
    assert cfg.resolve_q0(c, None, arm) == (0.1, 0.2, 0.3)
    assert cfg.resolve_q0(c, [0.0, 0.0, -0.1], arm) == (0.0, 0.0, -0.1)
    assert cfg.resolve_force(c, None) == (1.0, 2.0)
    assert cfg.resolve_force(c, [0.5, -0.5]) == (0.5, -0.5)
    assert cfg.resolve_objective(c, None) == "sum-abs"
    assert cfg.resolve_objective(c, "max-abs") == "max-abs"
    # the file's q0 does not fit an arm with another number of segments
    with pytest.raises(DualTriangleError, match="q0 has 3 angles but the arm has 4"):
        cfg.resolve_q0(c, None, cfg.resolve_arm(c, n_segments=4))
    with pytest.raises(DualTriangleError, match="--q0 must have 3 angles"):
        cfg.resolve_q0(c, [0.1], arm)


# --------------------------------------------------------------------------------------
# accepted ranges (issue 7): the message names what the user wrote (flag, file key, default)


def _range_error(**kw) -> str:
    with pytest.raises(DualTriangleError) as info:
        cfg.resolve_arm(kw.pop("config", None), **kw)
    assert info.value.code == "invalid_parameters"
    return info.value.message


def test_flag_magnitudes_name_the_flag_and_the_range():
    from dualtriangle.errors import MAGNITUDE_RANGE

    lo, hi = MAGNITUDE_RANGE
    msg = _range_error(L0=1e9)
    assert msg.startswith("--L0 1000000000.0 with the default b = 1.0:")
    assert f"{lo:g} .. {hi:g}" in msg
    msg = _range_error(a=1e-9, b=2.0)
    assert msg.startswith("--a 1e-09 with --b 2.0:")
    # a flag for b makes the default a out of range: the message says it is the default
    assert _range_error(b=1e7).startswith("the default a = 1.1 with --b 10000000.0:")
    # the ends are accepted (a/b and L0/b exactly 1e-6 and 1e6)
    assert cfg.resolve_arm(None, L0=hi, a=lo).segments[0].L0 == hi
    assert cfg.resolve_arm(None, L0=2 * hi, b=2.0).segments[0].L0 == 2 * hi
    _range_error(L0=hi * (1 + 1e-9))


def test_file_magnitudes_name_the_file_and_key(tmp_path):
    c = cfg.load_config(write(tmp_path, "a = 1e-7\n"))
    assert _range_error(config=c).startswith("a = 1e-07 in arm.toml with the default b = 1.0:")
    c = cfg.load_config(write(tmp_path, "b = 1e-3\nL0 = 2e3\n"))
    msg = _range_error(config=c)
    assert msg.startswith("L0 = 2000.0 in arm.toml with b = 0.001 in arm.toml:")
    # a per-segment table: the segment is named
    msg = load_error(tmp_path, "[[segments]]\na = 1\nb = 1\nk = 1\nL0 = 1e7\n")
    assert msg.startswith("arm.toml: segments[0] (segment 1): L0 = 10000000.0 is outside")
    # tables whose scales differ beyond the range: the file is named
    text = "[[segments]]\na=1\nb=1\nk=1\nL0=1\n[[segments]]\na=1e7\nb=1e7\nk=1\nL0=1e7\n"
    c = cfg.load_config(write(tmp_path, text))
    msg = _range_error(config=c)
    assert msg.startswith("arm.toml: ") and "outside the accepted range" in msg
