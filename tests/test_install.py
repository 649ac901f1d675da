"""The wheel outside the repository (issue 28): built from pyproject.toml, installed into a fresh venv,
and every user-facing command run from an empty directory with no checkout in sight.

The fresh venv has only the wheel installed; its third-party dependencies are the project venv's
(a ``.pth`` line naming that venv's site-packages, whose own ``.pth`` files, the editable install of
this checkout among them, Python does not process), so nothing of the repository can leak in.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> tuple[Path, Path]:
    """(the console script, an empty work directory)."""
    base = tmp_path_factory.mktemp("install")
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "--quiet",
            "--disable-pip-version-check",
            "-w",
            str(base / "dist"),
            str(ROOT),
        ],
        check=True,
    )
    (wheel,) = (base / "dist").glob("tsa_triad-*.whl")
    env_dir = base / "venv"
    venv.create(env_dir, with_pip=True)
    python = env_dir / "bin" / "python"
    subprocess.run(
        [
            str(python),
            "-m",
            "pip",
            "install",
            "--no-deps",
            "--no-index",
            "--quiet",  # away from the
            "--disable-pip-version-check",
            str(wheel),
        ],
        check=True,
        cwd=base,
        env=_clean_env(),
    )  # checkout's egg-info
    purelib = Path(
        subprocess.run(
            [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
            check=True,
            capture_output=True,
            text=True,
        ).stdout.strip()
    )
    (purelib / "tsa_triad_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    script = env_dir / "bin" / "tsa-triad"  # written by pip from [project.scripts]
    work = base / "work"
    work.mkdir()
    return script, work


def _clean_env() -> dict[str, str]:
    return {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}


def _run(installed, *argv: str) -> subprocess.CompletedProcess:
    script, work = installed
    return subprocess.run(
        [str(script), *argv], cwd=work, env=_clean_env(), capture_output=True, text=True, timeout=1200
    )


def test_the_wheel_carries_the_data_and_not_the_checkout(installed):
    script, work = installed
    probe = subprocess.run(
        [
            str(script.parent / "python"),
            "-c",
            "import derive.resources as r, derive; print(r.CHECKOUT, r.TEMPLATES, derive.__file__)",
        ],
        cwd=work,
        env=_clean_env(),
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    assert probe[0] == "False" and "site-packages" in probe[1] and str(ROOT) not in probe[2]
    assert (Path(probe[1]) / "c" / "tsa_controller.c.jinja").is_file()


def test_every_command_from_an_empty_directory(installed):
    """generate, fmu, mjcf, urdf, chain, validate run --scenario both: exit 0, their outputs where they
    said, nothing written into site-packages (caches under the work directory's build/)."""
    _, work = installed
    r = _run(installed, "generate")
    assert r.returncode == 0, r.stderr
    assert "stability: holds" in r.stdout and (work / "generated" / "c" / "tsa_controller.c").is_file()
    for argv, made in (
        (["fmu"], ["build/fmu/triad_controller.fmu", "build/fmu/triad_plant.fmu"]),
        (["mjcf"], ["build/export/paper_auto.xml"]),
        (["urdf"], ["build/export/paper_auto.urdf"]),
        (["chain"], ["build/arm3/chain.json", "build/arm3/segment_3/c/seg3_controller.c"]),
    ):
        r = _run(installed, *argv)
        assert r.returncode == 0, (argv, r.stderr)
        for path in made:
            assert (work / path).is_file(), (argv, path)
    r = _run(installed, "validate", "run", "--scenario", "both", "--out", "report")
    assert r.returncode == 0, r.stderr
    metrics = json.loads((work / "report" / "metrics.json").read_text())
    auto = metrics["scenarios"]["both_auto"]
    assert auto["holds"] and (work / "report" / "index.html").is_file()
    assert any(line.startswith("both_auto") and line.endswith("yes") for line in r.stdout.splitlines())
    site = Path(
        subprocess.run(
            [
                str(installed[0].parent / "python"),
                "-c",
                "import derive, pathlib; print(pathlib.Path(derive.__file__).parent.parent)",
            ],
            cwd=work,
            env=_clean_env(),
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    )
    assert (
        "site-packages" in str(site)
        and not (site / "build").exists()
        and (work / "build" / "synthesis").is_dir()
    )


def test_bad_input_from_the_console_script_is_one_line(installed):
    r = _run(installed, "generate", "--params", "no_such.toml")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "no_such.toml" in r.stderr
