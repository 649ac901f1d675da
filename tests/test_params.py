"""derive.params: the shipped files load; every invalid input gets a one-line answer."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest

from derive.params import ParamsError, load, parse, stroke_limit_ratio

from .conftest import DELETE, PARAMS, ROOT, dump_toml, variant_doc

SHIPPED = ["paper", "paper_simulation", "mass_none", "mass_plus100", "mass_plus200", "mass_plus300"]


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_files_load(name):
    p = load(PARAMS / f"{name}.toml")
    assert p.name == name
    assert len(p.sha256) == 64
    # The default motor_angle_max is the stroke-limit angle.
    lu, rs = p.string.unwound_length, p.string.radius
    l_min = lu * stroke_limit_ratio(p.string.count)
    assert math.isclose(math.sqrt(lu**2 - (p.limits.motor_angle_max * rs) ** 2), l_min, rel_tol=1e-12)


def test_table_values():
    p = load(PARAMS / "paper.toml")
    assert p.control.output == "velocity" and p.control.tracking.kp == 3.0e4 and p.control.windup.ki == 3000.0
    s = load(PARAMS / "paper_simulation.toml")
    assert s.control.output == "current" and s.control.kps == 19.0
    for name in ("mass_plus100", "mass_plus200", "mass_plus300"):
        assert load(PARAMS / f"{name}.toml").control.tracking.kp == 1000.0
    assert load(PARAMS / "mass_plus300.toml").follower.mass == 0.32


BAD = [
    ({"geometry.r": -0.01}, "geometry.r", "positive"),
    ({"geometry.l1": 0.0}, "geometry.l1", "positive"),
    ({"follower.mass": float("nan")}, "follower.mass", "finite"),
    ({"follower.mass": "heavy"}, "follower.mass", "number"),
    ({"follower.mass": DELETE}, "follower.mass", "missing"),
    ({"geometry.colour": 3}, "geometry.colour", "no such key"),
    ({"extra": 1}, "extra", "no such key"),
    ({"follower.inertia": [[3e-5, 1e-6, 0], [0, 3e-5, 0], [0, 0, 1e-5]]}, "follower.inertia", "symmetric"),
    (
        {"follower.inertia": [[3e-5, 0, 0], [0, -3e-5, 0], [0, 0, 1e-5]]},
        "follower.inertia",
        "positive-definite",
    ),
    ({"follower.inertia": [[1, 0], [0, 1]]}, "follower.inertia", "3x3"),
    ({"follower.com": [0, 0]}, "follower.com", "3 numbers"),
    ({"string.count": 1}, "string.count", "from 2 to 64"),
    ({"follower.mass": 1e300}, "follower.mass", "magnitude"),
    ({"follower.com": [0, 0, 1e-300]}, "follower.com", "magnitude"),
    ({"string.count": 2.5}, "string.count", "integer"),
    ({"string.unwound_length": 0.030}, "string.unwound_length", "spans the triad"),
    ({"string.unwound_length": 0.2}, "string.unwound_length", "spans the triad"),
    ({"control.output": "torque"}, "control.output", "velocity"),
    ({"control.deadband_h": 2.0}, "control.deadband_h", "h <="),
    ({"control.windup": DELETE}, "control.windup", "table"),
    ({"limits.motor_angle_max": 1000.0}, "limits.motor_angle_max", "stroke-limit"),
    ({"limits.slack_time": 1e5}, "limits.slack_time", "65535 control periods"),
    ({"name": ""}, "name", "name"),
    ({"limits.f_min_min": 3.5}, "limits.f_min_min", "at most string.f_min"),
    ({"limits.f_min_max": 2.5}, "limits.f_min_max", "at least string.f_min"),
    ({"limits.f_min_max": 25.0}, "limits.f_min_max", "inside the stroke"),
    ({"limits.f_min_min": 0.4}, "limits.f_min_min", "more than limits.slack_force"),
    ({"limits.f_min_rate": 0.0}, "limits.f_min_rate", "positive"),
]


@pytest.mark.parametrize("changes,key,expected", BAD, ids=[b[1] + ":" + b[2] for b in BAD])
def test_invalid_params_name_key_value_expectation(changes, key, expected):
    with pytest.raises(ParamsError) as err:
        parse(variant_doc(**changes), "x.toml")
    msg = str(err.value)
    assert "\n" not in msg
    assert msg.startswith(f"x.toml: {key} = ")
    assert expected in msg
    assert err.value.key == key


def test_limits_are_optional():
    p = parse(variant_doc(limits=DELETE))
    assert p.limits.slack_time == 0.05 and math.isclose(p.limits.motor_angle_min, 2 * math.pi)
    # online f_min: by default half to one and a half times f_min, never within twice the slack threshold
    assert (p.limits.f_min_min, p.limits.f_min_max) == (0.5 * p.string.f_min, 1.5 * p.string.f_min)
    q = parse(variant_doc(**{"limits.slack_force": 1.0}))
    assert q.limits.f_min_min == 2.0


def test_cli_bad_file_exit_2_one_line_nothing_written(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(dump_toml(variant_doc(**{"geometry.r": -1.0})))
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "derive", "generate", "--params", str(bad), "--out", str(out)],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert proc.returncode == 2
    assert (
        proc.stderr.count("\n") == 1 and "geometry.r = -1.0" in proc.stderr and "Traceback" not in proc.stderr
    )
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".generate-")]


def test_cli_unparsable_toml(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("name = \n")
    proc = subprocess.run(
        [sys.executable, "-m", "derive", "generate", "--params", str(bad), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert proc.returncode == 2 and "valid TOML" in proc.stderr and proc.stderr.count("\n") == 1


def test_docs_key_table_is_the_schema():
    """docs/parameters.md's key table is rendered from the schema (derive/params/keys.py), not by hand:
    every key the loader accepts is in it, with its unit, default and check."""
    from derive.params import keys
    from derive.params.schema import _SCHEMA

    table = keys.key_table_markdown()
    page = (ROOT / "docs" / "parameters.md").read_text()
    assert keys.block_in(page) == table, (
        f"docs/parameters.md's key table differs from derive/params/schema.py: run `{keys.UPDATE_COMMAND}` "
        "(from the repository root) and commit docs/parameters.md"
    )
    for section, entries in _SCHEMA.items():
        for key in entries:
            assert f"| `{section}.{key}` |" in table, f"{section}.{key} is missing from the key table"
    for wanted in (
        "`sensors.imu_window`",
        "`control.prefix`",
        "`control.adapt`",
        "`limits.f_min_min`",
        "`limits.f_min_max`",
        "`envelope.mass`",
    ):
        assert wanted in table
