"""The user's path one step off each command's own test (issue 28): output errors, interruption,
the committed output's one source, help texts, summaries, logs with bad rows, the loader by folder."""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from derive.__main__ import _parser as derive_parser
from derive.__main__ import main as derive_main
from derive.staging import STAGING_PREFIX, OutputError, check_output
from validate.__main__ import _parser as validate_parser
from validate.__main__ import main as validate_main

ROOT = Path(__file__).resolve().parent.parent
PARAMS = ROOT / "params"


def _one_line_exit_2(capsys, rc: int, *needles: str) -> str:
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "\n" not in err and err.startswith("error: "), err
    for needle in needles:
        assert needle in err, err
    return err


@pytest.mark.parametrize(
    "argv",
    [
        ["generate", "--out", "{file}"],
        ["generate", "--out", "{file}/below"],
        ["fmu", "--out", "{file}"],
        ["mjcf", "--out", "{file}"],
        ["urdf", "--out", "{file}"],
        ["chain", "--out", "{file}"],
        ["errata", "--out", "{file}"],
        ["tune", "--out", "{dir}"],
    ],
)
def test_derive_output_errors_are_one_line_before_any_slow_work(argv, tmp_path, capsys):
    (tmp_path / "a_file").write_text("x")
    (tmp_path / "a_dir").mkdir()
    argv = [a.format(file=tmp_path / "a_file", dir=tmp_path / "a_dir") for a in argv]
    err = _one_line_exit_2(capsys, derive_main(argv), "--out")
    assert "synthesizing" not in err
    assert not list(tmp_path.glob(f"{STAGING_PREFIX}*"))


@pytest.mark.parametrize(
    "argv",
    [
        ["run", "--out", "{file}"],
        ["faults", "--out", "{file}"],
        ["zoo", "--samples", "2", "--out", "{file}"],
        ["identify", "--log", "x.csv", "--params", "params/paper.toml", "--out", "{dir}"],
    ],
)
def test_validate_output_errors_are_one_line(argv, tmp_path, capsys):
    (tmp_path / "a_file").write_text("x")
    (tmp_path / "a_dir").mkdir()
    argv = [a.format(file=tmp_path / "a_file", dir=tmp_path / "a_dir") for a in argv]
    _one_line_exit_2(capsys, validate_main(argv), "--out")


def test_an_unwritable_place_is_named():
    """Not a permission bit (root ignores it): a place no process can create a folder in."""
    with pytest.raises(OutputError, match="cannot write in '/proc'"):
        check_output("/proc/tsa_triad_out")


def test_the_committed_output_has_one_source(capsys):
    golden = sorted((ROOT / "generated").rglob("*"))
    before = {p: p.stat().st_mtime_ns for p in golden if p.is_file()}
    rc = derive_main(["generate", "--params", str(PARAMS / "paper.toml"), "--out", str(ROOT / "generated")])
    _one_line_exit_2(
        capsys, rc, "generated/ is the committed output of params/paper_auto.toml", "build/paper"
    )
    assert {p: p.stat().st_mtime_ns for p in golden if p.is_file()} == before


def test_a_printed_gains_file_defaults_into_build():
    from derive.__main__ import _generate_out

    args = argparse.Namespace(params=str(PARAMS / "paper.toml"), out=None)
    assert _generate_out(args) == Path("build") / "paper"
    args = argparse.Namespace(params=str(PARAMS / "paper_auto.toml"), out=None)
    assert _generate_out(args) == Path("generated")


def _actions(parser: argparse.ArgumentParser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from ((f"{name} {a}", act) for a, act in _actions(sub))
        elif action.option_strings != ["-h", "--help"]:
            yield "/".join(action.option_strings) or action.dest, action


@pytest.mark.parametrize(
    "parser", [derive_parser("tsa-triad"), validate_parser("tsa-triad validate")], ids=["derive", "validate"]
)
def test_every_option_says_what_it_is_and_its_default(parser):
    actions = list(_actions(parser))
    assert len(actions) >= 15
    for name, action in actions:
        assert action.help and len(action.help) > 8, name
        if action.default not in (None, False) and action.option_strings and not action.required:
            sub = name.split()[0]
            text = next(
                p for n, p in parser._subparsers._group_actions[0].choices.items() if n == sub
            ).format_help()
            assert f"(default: {action.default})" in " ".join(text.split()), name


def test_sigterm_while_writing_leaves_no_staging_folder(tmp_path):
    """The generation killed while it writes its staging folder: exit 143, nothing left beside OUT."""
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "derive",
            "generate",
            "--params",
            str(PARAMS / "paper.toml"),
            "--out",
            str(out),
        ],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    deadline = time.monotonic() + 300

    def writing() -> bool:  # the stage has begun (not the writability probe, an empty folder)
        return any((d / "stability.json").exists() for d in tmp_path.glob(f"{STAGING_PREFIX}*"))

    while not writing() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.002)
    assert proc.poll() is None, "the generation ended before its staging folder was seen"
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(60) == 128 + signal.SIGTERM
    assert not list(tmp_path.glob(f"{STAGING_PREFIX}*")) and not out.exists()


def test_generate_removes_make_stamps_and_the_loader_finds_the_folder(tmp_path, capsys):
    """A bare generate into a folder that make stamped: the stamp goes (make regenerates next time), and
    tsa_triad.load reads the folder's functions by its path."""
    import tsa_triad

    out = tmp_path / "gen"
    out.mkdir()
    (out / ".stamp-params_paper_auto.toml-double").touch()
    assert derive_main(["generate", "--params", str(PARAMS / "paper.toml"), "--out", str(out)]) == 0
    assert not list(out.glob(".stamp-*"))
    import casadi

    lam = tsa_triad.load(out, "triad_lambda")
    direct = casadi.Function.deserialize((out / "python" / "triad_lambda.casadi").read_text().strip())
    theta = np.array([0.1, -0.05])
    assert np.array_equal(np.array(lam(theta)), np.array(direct(theta)))
    assert tsa_triad.model(out).PARAMS_SHA256 != tsa_triad.model(ROOT / "generated").PARAMS_SHA256
    with pytest.raises(FileNotFoundError, match="expected an output folder"):
        tsa_triad.load(tmp_path, "triad_lambda")


def _log(path: Path, rows: int, bad: dict[int, str] | None = None) -> Path:
    from validate.experiments.identify import write_log

    t = np.arange(rows) / 1000.0
    write_log(path, t, np.zeros((rows, 2)), np.ones((rows, 3)), np.ones((rows, 3)))
    if bad:
        lines = path.read_text().splitlines()
        for line, text in bad.items():
            lines[line - 1] = text
        path.write_text("\n".join(lines) + "\n")
    return path


def test_a_log_with_non_finite_rows_loses_only_them(tmp_path):
    from validate.experiments.identify import read_log

    warnings: list[str] = []
    path = _log(tmp_path / "log.csv", 21000, {502: "0.5,nan,0,1,1,1,1,1,1", 9000: "8.998,0,0,inf,1,1,1,1,1"})
    log = read_log(path, warn=warnings.append)
    assert len(log.t) == 20998 and np.all(np.isfinite(log.force))
    assert len(warnings) == 1 and "2 row(s)" in warnings[0] and "line 502" in warnings[0]


@pytest.mark.parametrize(
    "bad, needle",
    [
        ({701: "0.7,0,0,abc,1,1,1,1,1"}, "line 701, column force_top: 'abc'"),
        ({30: "0.1,0,0"}, "line 30: 3 values"),
    ],
)
def test_a_bad_cell_is_one_line(tmp_path, capsys, bad, needle):
    path = _log(tmp_path / "log.csv", 1000, bad)
    rc = validate_main(
        [
            "identify",
            "--log",
            str(path),
            "--params",
            str(PARAMS / "paper.toml"),
            "--out",
            str(tmp_path / "id.toml"),
        ]
    )
    _one_line_exit_2(capsys, rc, needle)


def test_a_header_only_log_is_one_line_and_nothing_else(tmp_path, capsys):
    path = _log(tmp_path / "log.csv", 0)
    rc = validate_main(
        [
            "identify",
            "--log",
            str(path),
            "--params",
            str(PARAMS / "paper.toml"),
            "--out",
            str(tmp_path / "id.toml"),
        ]
    )
    _one_line_exit_2(capsys, rc, "found 0")


def test_an_auto_row_alone_and_the_summary_table(tmp_path, capsys):
    """--scenario KEY_auto runs that row only; stdout ends with the table (error in deg, faults by name)."""
    assert validate_main(["run", "--scenario", "pitch_auto", "--out", str(tmp_path)]) == 0
    import json

    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert list(metrics["scenarios"]) == ["pitch_auto"]
    out = capsys.readouterr().out.splitlines()
    table = out[out.index(next(line for line in out if line.startswith("scenario"))) :]
    assert "max error (deg)" in table[0]
    row = next(line for line in table if line.startswith("pitch_auto"))
    err = max(metrics["scenarios"]["pitch_auto"]["max_abs_error_deg"])
    assert f"{err:.3f}" in row and " none " in row and row.endswith("yes")
