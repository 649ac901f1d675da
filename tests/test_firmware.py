"""Firmware proof: the float bundle on QEMU's Cortex-M4F reproduces the host's double results."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys

import pytest

from .conftest import ROOT


@pytest.mark.skipif(shutil.which("arm-none-eabi-gcc") is None or shutil.which("qemu-system-arm") is None,
                    reason="needs gcc-arm-none-eabi, libnewlib-arm-none-eabi and qemu-system-arm (.ci/run installs them)")
@pytest.mark.parametrize("flags", [[], ["--feedforward"]])
def test_firmware_passes_on_emulated_cortex_m4(tmp_path, flags):
    proc = subprocess.run([sys.executable, "-m", "validate.experiments.firmware", "--out", str(tmp_path), *flags],
                          capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    line = proc.stdout.splitlines()[0]
    m = re.match(r"PASS n=(\d+) max_rel_err=(\S+) compared=(\d+) fault_mismatches=0", line)
    assert m, line
    assert int(m.group(1)) >= 1000 and float(m.group(2)) <= 1e-3
    cover = re.search(r"\((\d+) before both axes track, (\d+) faulted", proc.stdout)
    assert int(cover.group(1)) > 0 and int(cover.group(2)) > 0          # windup and a fault are covered
    assert (tmp_path / "controller_test.elf").exists()


def test_firmware_fails_on_a_wrong_expectation(tmp_path):
    """The check can fail: corrupt one expected output and the image reports FAIL with exit code 1."""
    if shutil.which("arm-none-eabi-gcc") is None or shutil.which("qemu-system-arm") is None:
        pytest.skip("needs the ARM toolchain and QEMU")
    from validate.experiments import firmware
    rows, _ = firmware.record_vectors(windup_steps=20, tracking_steps=100)
    rows[50]["out"].force_setpoint[0] *= 1.01
    firmware.write_vectors(rows, tmp_path / "test_vectors.h")
    elf = firmware.build(tmp_path)
    proc = firmware.run_qemu(elf)
    assert proc.returncode == 1 and proc.stdout.startswith("FAIL")
