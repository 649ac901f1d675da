"""derive/ type-checks clean under mypy ([tool.mypy] in pyproject.toml), so that a None where a number is
meant, a wrong-length tuple or a mistyped argument is found before it reaches a parameter file; and the
Python lints and is formatted clean under ruff ([tool.ruff]: pycodestyle, pyflakes, isort, bugbear,
pyupgrade at line length 110)."""

from __future__ import annotations

import importlib.util
import subprocess
import sys

import pytest

from .conftest import ROOT


@pytest.mark.skipif(importlib.util.find_spec("mypy") is None, reason="needs mypy (pip install -e '.[dev]')")
def test_mypy_finds_nothing_in_derive():
    proc = subprocess.run(
        [sys.executable, "-m", "mypy"], cwd=ROOT, capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0 and "Success: no issues found" in proc.stdout, (
        proc.stdout[-4000:] + proc.stderr[-2000:]
    )


def _ruff(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "ruff", *args], cwd=ROOT, capture_output=True, text=True, timeout=300
    )


@pytest.mark.skipif(importlib.util.find_spec("ruff") is None, reason="needs ruff (pip install -e '.[dev]')")
def test_ruff_finds_nothing():
    proc = _ruff("check", "--no-cache", ".")
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]


@pytest.mark.skipif(importlib.util.find_spec("ruff") is None, reason="needs ruff (pip install -e '.[dev]')")
def test_ruff_format_would_change_nothing():
    proc = _ruff("format", "--check", "--no-cache", ".")
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]
