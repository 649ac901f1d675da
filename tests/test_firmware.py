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
@pytest.mark.parametrize("flags", [[], ["--feedforward"], ["--adapt"]])
def test_firmware_passes_on_emulated_cortex_m4(tmp_path, flags):
    proc = subprocess.run([sys.executable, "-m", "validate.experiments.firmware", "--out", str(tmp_path), *flags],
                          capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    line = proc.stdout.splitlines()[0]
    m = re.match(r"PASS n=(\d+) max_rel_err=(\S+) compared=(\d+) fault_mismatches=0 max_cmd_err_over_tol=(\S+) "
                 r"max_est_err_over_tol=(\S+)", line)
    assert m, line
    assert int(m.group(1)) >= 1000 and float(m.group(2)) <= 1e-3 and float(m.group(4)) <= 1.0 and float(m.group(5)) <= 1.0
    cover = re.search(r"\((\d+) before both axes track, (\d+) faulted", proc.stdout)
    assert int(cover.group(1)) > 0 and int(cover.group(2)) > 0          # windup and a fault are covered
    assert (tmp_path / "controller_test.elf").exists()
    if "--adapt" in flags:                        # the estimate did move, so its float state was exercised
        assert float(re.search(r"estimate moved by up to (\S+) ", proc.stdout).group(1)) > 0


@pytest.mark.skipif(shutil.which("arm-none-eabi-gcc") is None or shutil.which("qemu-system-arm") is None,
                    reason="needs gcc-arm-none-eabi, libnewlib-arm-none-eabi and qemu-system-arm (.ci/run installs them)")
@pytest.mark.parametrize("corrupt", ["force_setpoint", "motor_command"])
def test_firmware_fails_on_a_wrong_expectation(tmp_path, corrupt):
    """The check can fail: corrupt one expected output and the image reports FAIL with exit code 1.
    A command off by 0.3 rad/s (under a third of the deadband) is caught: each command is held to an
    absolute tolerance from the float precision of its own inputs, not to a fraction of k_ps |f|."""
    from validate.experiments import firmware
    rows, _ = firmware.record_vectors(windup_steps=20, tracking_steps=100)
    k = next(i for i, r in enumerate(rows) if i >= 50 and not r["edge"] and not r["out"].faults)
    if corrupt == "force_setpoint":
        rows[k]["out"].force_setpoint[0] *= 1.01
    else:
        assert 0.3 > 100 * rows[k]["tol"][0]        # the corruption is far outside the tolerance
        rows[k]["out"].motor_command[0] += 0.3
    firmware.write_vectors(rows, tmp_path / "test_vectors.h")
    elf = firmware.build(tmp_path)
    proc = firmware.run_qemu(elf)
    assert proc.returncode == 1 and proc.stdout.startswith("FAIL")
