"""Every target on every file: each `derive` subcommand on each shipped parameter file, and the designs
that once failed (tests/fixtures/zoo/), either works or refuses in one line, never a traceback."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from validate.experiments import zoo

from .conftest import PARAMS

FIXTURES = Path(__file__).parent / "fixtures" / "zoo"


@pytest.mark.parametrize("fixture", sorted(p.name for p in FIXTURES.glob("*.toml")))
def test_designs_that_once_failed_now_generate_and_track(fixture, tmp_path):
    row = zoo.run_design(tomllib.loads((FIXTURES / fixture).read_text()), tmp_path, targets=False, short=True)
    assert row["status"] in ("held", "generated"), row["reason"]
    assert row["metrics"]["holds"]
    assert row["metrics"]["both"]["faults"] == 0 and row["metrics"]["both"]["max_error_deg"] <= 0.5


SHIPPED = sorted(p.name for p in PARAMS.glob("*.toml") if p.name not in ("space.toml", "arm3.toml"))


@pytest.mark.parametrize("name", SHIPPED)
def test_every_target_on_every_shipped_file(name, tmp_path):
    """generate, tune, mjcf, urdf on each shipped file (and fmu on the default): exit 0 (a warning line at
    most: paper.toml's printed gains do not hold and generate says so)."""
    from validate.experiments.zoo import _cli

    pf = str(PARAMS / name)
    commands = [
        ["generate", "--params", pf, "--out", str(tmp_path / "gen")],
        ["tune", "--params", pf, "--out", str(tmp_path / "tuned.toml")],
        ["mjcf", "--params", pf, "--out", str(tmp_path / "export")],
        ["urdf", "--params", pf, "--out", str(tmp_path / "export")],
    ]
    if name == "paper_auto.toml":  # the Makefile's default, on which `make fmu` once crashed
        commands.append(["fmu", "--params", pf, "--out", str(tmp_path / "fmu")])
    for argv in commands:
        rc, err = _cli("derive", argv)
        assert rc == 0 and err.count("\n") == 0 and not err.startswith("error"), (argv[0], rc, err)


def test_validate_run_records_a_refused_auto_twin_and_runs_the_rest(tmp_path):
    """validate run --params FILE also runs FILE's _auto twin; when its synthesis refuses, the run goes on:
    the file's own gains are run and the twin is listed with its one line (it once ended in a traceback)."""
    from validate.__main__ import run_all

    fixture = Path(__file__).parent / "fixtures" / "slow_drive_manual.toml"
    metrics = run_all(["both"], str(fixture), tmp_path / "report", with_fmin=False, with_figures=False)
    assert "both" in metrics["scenarios"] and "both_auto" not in metrics["scenarios"]
    reason = metrics["refused"]["both_auto"]
    assert (
        "no stable gain set" in reason
        and "\n" not in reason
        and "sensors.angle_noise, now 0.01 rad" in reason
    ), reason
    assert "Runs that could not start" in (tmp_path / "report" / "index.html").read_text()


def test_a_refusal_crosses_a_process_boundary():
    """validate run's worker processes hand a SynthesisError back by pickling it: it must arrive as itself."""
    import pickle

    from derive.synthesis.resolve import SynthesisError

    err = SynthesisError("x.toml", None, "the drive (35 Hz) is too slow")
    back = pickle.loads(pickle.dumps(err))
    assert isinstance(back, SynthesisError) and str(back) == str(err)
