"""The Rust crate of ``derive generate`` (OUT/rust/, derive/targets/rust/): ``cargo test`` on the host
checks every mirrored struct's layout against the C compiler's and the wrapper's contract, and steps
the QEMU firmware test's vectors (validate/experiments/firmware.py ``record_vectors``) through the
Rust ``Controller``, every output equal bit for bit to the C bundle stepped by the Python binding
(validate/loop/binding.py). ``make rust-test``. Without cargo the test is skipped, which CI
(TSA_NO_SKIPS=1) turns into a failure."""

from __future__ import annotations

import os
import re
import shutil
import struct
import subprocess
from pathlib import Path

import pytest

from derive.codegen.config import CodegenConfig
from derive.generate import generate
from derive.params import load
from derive.targets.rust import CC_VERSION

from .conftest import PARAMS, ROOT, variant_doc, write_params

TARGET_DIR = ROOT / "build" / "rust-target"  # cargo's build products, shared by the runs (not generated/)
NO_CARGO = "needs cargo >= 1.77 (rustup; make deps checks for it, Debian 12's own cargo is too old)"
FORMAT = {"double": ("<d", "<Q", "016x"), "float": ("<f", "<I", "08x")}


def _word(x: float, precision: str) -> str:
    real, word, fmt = FORMAT[precision]
    return format(struct.unpack(word, struct.pack(real, float(x)))[0], fmt)


def _offline() -> bool:
    """The pinned cc crate is in cargo's registry cache: build without the network (CI has it)."""
    home = Path(os.environ.get("CARGO_HOME", Path.home() / ".cargo"))
    return any((home / "registry" / "cache").glob(f"*/cc-{CC_VERSION}.crate"))


@pytest.fixture(scope="module")
def vectors():
    from validate.experiments.firmware import record_vectors

    rows, summary = record_vectors()  # the QEMU firmware test's vectors (make firmware-test)
    assert summary["windup"] > 0 and summary["faulted"] > 0
    return rows


def write_vectors(rows, c_dir: Path, path: Path) -> int:
    """The vectors with the C bundle's outputs for them (one line each, tests/bundle.rs reads it)."""
    from validate.loop.binding import CController

    c = CController(c_dir)
    prec = c.precision
    lines = [f"tsa-rust-vectors {prec} {len(rows)}"]
    for r in rows:
        if r["init"]:
            c.init()
        if r["set_f_min"]:
            assert c.set_f_min(r["set_f_min"]) == 0
        x = r["in"]
        out = c.step(x[0:2], x[2:4], x[4:6], x[6:8], x[8:10], x[10:13], x[13:16])
        reals = [*out.motor_command, *out.torque, *out.force_setpoint, *out.external_torque]
        ints = [out.faults, *out.tracking, out.contact]
        lines.append(
            " ".join(
                [
                    str(int(r["init"])),
                    _word(r["set_f_min"], prec) if r["set_f_min"] else "0",
                    *(_word(v, prec) for v in x),
                    *(_word(v, prec) for v in reals),
                    *(format(int(v), "x") for v in ints),
                ]
            )
        )
    path.write_text("\n".join(lines) + "\n")
    return len(rows)


def cargo_test(out: Path, work: Path, vectors_file: Path) -> subprocess.CompletedProcess:
    """``cargo test`` of a copy of out/rust beside a copy of out/c (the crate builds ../c)."""
    for sub in ("c", "rust"):
        shutil.copytree(out / sub, work / sub, ignore=shutil.ignore_patterns("target", "Cargo.lock", "build"))
    from validate.loop.binding import detect_prefix

    env = {
        **os.environ,
        "CARGO_TARGET_DIR": str(TARGET_DIR),
        f"{detect_prefix(out / 'c').upper()}_RUST_VECTORS": str(vectors_file),
    }
    cmd = [
        "cargo",
        "test",
        *(["--offline"] if _offline() else []),
        "--",
        "--include-ignored",
        "--nocapture",
        "--test-threads=1",
    ]  # one thread: its print on its own line
    return subprocess.run(cmd, cwd=work / "rust", env=env, capture_output=True, text=True, timeout=900)


# The committed crate, and fresh ones whose mirrored structs differ: float reals; every optional state of the
# controller (feedforward, adaptation, observer and its reject term) under another prefix; current mode's
# feedforward state beside the observer without reject.
VARIANTS = {
    "double": None,
    "float": {},
    "switches": {
        "control.feedforward": True,
        "control.adapt": True,
        "control.observer": True,
        "control.reject": True,
        "control.prefix": "arm",
    },
    "current": {
        "control.output": "current",
        "control.feedforward": True,
        "control.observer": True,
        "control.kps": 0.05,
    },
}


@pytest.mark.skipif(shutil.which("cargo") is None, reason=NO_CARGO)
@pytest.mark.parametrize("variant", VARIANTS)
def test_cargo_test_steps_the_firmware_vectors_bit_for_bit_as_the_c(variant, vectors, tmp_path):
    out = tmp_path / variant
    if VARIANTS[variant] is None:
        out = ROOT / "generated"  # the committed crate
    elif variant == "float":
        generate(load(PARAMS / "paper_auto.toml"), out, CodegenConfig("float"))
    else:
        generate(load(write_params(tmp_path / f"{variant}.toml", variant_doc(**VARIANTS[variant]))), out)
    n = write_vectors(vectors, out / "c", tmp_path / "vectors.txt")
    proc = cargo_test(out, tmp_path / "work", tmp_path / "vectors.txt")
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    m = re.search(r"rust vectors: (\d+) stepped, (\d+) bit-identical to the C", proc.stdout)
    assert m and int(m.group(1)) == int(m.group(2)) == n >= 1000, proc.stdout[-2000:]
    ran = re.findall(r"^test (\w+) \.\.\. ", proc.stdout, re.M)  # (a test's own print may follow the name)
    assert {
        "every_size_and_offset_matches_the_c_compiler",
        "the_firmware_vectors_step_bit_for_bit_as_the_c",
        "faults_are_the_bundle_bits",
    } <= set(ran), proc.stdout[-2000:]
    results = re.findall(r"^test result: ok\. (\d+) passed; 0 failed; (\d+) ignored", proc.stdout, re.M)
    assert results and all(ignored == "0" for _, ignored in results), proc.stdout[-2000:]  # nothing left out
    assert "warning" not in proc.stderr, proc.stderr[-2000:]  # rustc and the C compiler (cc: -Wall -Wextra)


def test_the_crate_is_generated_for_the_committed_output():
    crate = ROOT / "generated" / "rust"
    assert f'cc = "={CC_VERSION}"' in (crate / "Cargo.toml").read_text()
    lib = (crate / "src" / "lib.rs").read_text()
    assert lib.startswith("// Generated by tsa-triad derive") and "#![no_std]" in lib
    from derive.constants import FAULT_NAMES

    for k, name in enumerate(FAULT_NAMES):  # the fault bits from derive/constants.py
        assert f"pub const {name.upper()}: Faults = Faults(1 << {k});" in lib
