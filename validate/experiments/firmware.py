"""Firmware proof: the float bundle on an emulated Cortex-M4F (QEMU mps2-an386).

``python -m validate.experiments.firmware [--out build/firmware]`` (``make firmware-test``):
1. generates the float bundle for params/paper.toml;
2. records test vectors from closed-loop runs of the harness (windup, tracking and a
   fault), with the host's double-precision controller outputs;
3. builds firmware/controller_test.c + start-up + linker script + the bundle into
   build/firmware/controller_test.elf with arm-none-eabi-gcc and newlib's semihosting;
4. runs it under qemu-system-arm and checks its PASS line.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from derive.codegen.c_literals import c_literal
from derive.codegen.config import CodegenConfig
from derive.codegen.toolchain import ARM, ARM_CC, FIRMWARE_WARN, SECTIONS
from derive.generate import generate
from derive.model.observer import observer_constants
from derive.params import load
from derive.resources import BUILD
from derive.targets.bundle.footprint import worst_stack

from ..loop.binding import CController
from ..loop.plant import Event, PlantConfig
from ..loop.sil import EVENT_EXTERNAL_TORQUE, ClosedLoop, load_python_model
from .runner import ROOT, bundle_for, wound_motor_angles
from .scenarios import SCENARIOS

FIRMWARE = ROOT / "firmware"
ARM_FLAGS = [*ARM, "-std=c99", *SECTIONS]
QEMU = ["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-semihosting-config", "enable=on,target=native"]
EDGE_MARGIN = 0.05  # rad/s: commands this close to a deadband edge are not compared (discontinuous there)


class Recorder:
    """Drives the closed loop with the host's double controller and records every step; with
    the feedforward, the Python reference runs in lockstep to give the command before the
    deadband (its feedforward term), for the edge test."""

    def __init__(
        self, controller: CController, reference=None, set_f_min: dict[int, float] | None = None
    ) -> None:
        """set_f_min: {row: f_min}, the bundle's online f_min set before that row's step."""
        self.c = controller
        self.ref = reference
        self.rows: list[dict] = []
        self.pending_init = True
        self.set_f_min = set_f_min or {}

    def init(self) -> None:
        self.c.init()
        if self.ref is not None:
            self.ref.init()
        self.pending_init = True

    def step(self, q, qd, qdd, theta, theta_dot, force, motor_angle):
        f_min = self.set_f_min.get(len(self.rows), 0.0)
        if f_min:
            assert self.c.set_f_min(f_min) == 0
            if self.ref is not None:
                assert self.ref.set_f_min(f_min) == 0
        r = self.c.step(q, qd, qdd, theta, theta_dot, force, motor_angle)
        ff, ff_gain = np.zeros(3), np.zeros(3)
        if self.ref is not None:
            self.ref.last_feedforward = ff  # stays zero unless the step computes one
            self.ref.last_ff_length_gain = ff_gain
            self.ref.step(q, qd, qdd, theta, theta_dot, force, motor_angle)
            ff, ff_gain = self.ref.last_feedforward, self.ref.last_ff_length_gain
            ff_length = self.ref.ff_length if self.ref.ff_length is not None else np.zeros(3)
        else:
            ff_length = np.zeros(3)
        self.rows.append(
            {
                "in": [*q, *qd, *qdd, *theta, *theta_dot, *force, *motor_angle],
                "out": r,
                "init": self.pending_init,
                "ff": ff,
                "ff_scale": ff_gain * np.abs(ff_length),
                "set_f_min": f_min,
            }
        )
        self.pending_init = False
        return r


def record_vectors(
    windup_steps: int = 80,
    tracking_steps: int = 1500,
    feedforward: bool = False,
    adapt: bool = False,
    observer: bool = False,
) -> tuple[list[dict], dict]:
    """Pretension from unwound strings into a fault (startup_offset with an encoder jump of
    +50 rad at step 60: the fault checks run during the pretension), then tracking (both), with
    the online f_min moved to FIRMWARE_F_MIN part-way (its ramp and C3 following it). With
    ``adapt`` the bundle estimates the payload online (TSA_ADAPT=1) and the plant carries the
    heaviest Table IV payload, so that the estimate moves and its torque enters C2. With ``observer``
    the bundle watches for external torques (TSA_OBSERVER=1) and the plant applies OBSERVER_LOAD_NM on
    roll from a third of the tracking part, so that the estimate moves and the contact flag rises."""
    p, out = bundle_for(ROOT / "params" / "paper.toml")
    pp, pout = bundle_for(ROOT / "params" / "mass_plus300.toml") if adapt else (p, out)
    threshold = observer_constants(p)["threshold"] if observer else 0.0
    ref = None
    if feedforward:
        from ..loop.reference import ReferenceController

        ref = ReferenceController(
            replace(p, control=replace(p.control, feedforward=True)), load_python_model(out)
        )
    rec = Recorder(
        CController(
            out / "c",
            overrides={"TSA_FEEDFORWARD": feedforward, "TSA_ADAPT": adapt, "TSA_OBSERVER": observer},
        ),
        ref,
        set_f_min={windup_steps + tracking_steps // 4: FIRMWARE_F_MIN},
    )
    for key, steps in (("startup_offset", windup_steps), ("both", tracking_steps)):
        sc = SCENARIOS[key]
        events = (Event(kind=5, channel=0, start=60, value=50.0),) if sc.start == "unwound" else ()
        if observer and sc.start != "unwound":
            events = (Event(kind=EVENT_EXTERNAL_TORQUE, channel=0, start=steps // 3, value=OBSERVER_LOAD_NM),)
        loop = ClosedLoop(out, pout, PlantConfig(pp, events=events), python_controller=rec)
        theta0 = np.array(sc.initial_theta, float)
        ts0 = (
            wound_motor_angles(p, np.array(load_python_model(out).load("triad_lambda")(theta0)).ravel())
            if sc.start == "wound"
            else np.zeros(3)
        )
        loop.reset(theta=theta0, theta_s=ts0)
        q, qd, qdd = (a[:steps] for a in sc.setpoints(p.control.rate))
        loop.run(q, qd, qdd)
    b, h = p.control.deadband, p.control.deadband_h
    for row in rec.rows:
        raw = p.control.kps * (row["out"].force_setpoint - np.array(row["in"][10:13])) + row["ff"]
        row["edge"] = bool(np.min(np.abs(np.abs(raw)[:, None] - np.array([h, b])[None, :])) < EDGE_MARGIN)
        row["tol"] = command_tolerance(
            p.control.kps,
            row["out"].force_setpoint,
            np.array(row["in"][10:13]),
            row["out"].motor_command,
            row["ff_scale"],
        )
        if adapt:  # the estimate is a recursive float state: its rounding accumulates over the run
            row["tol"] = row["tol"] + p.control.kps * ADAPT_FORCE_RTOL * np.abs(row["out"].force_setpoint)
        # the observer's residual is a recursive float state too: an absolute tolerance (N m), and the
        # contact flag not compared where the double residual is that close to the threshold (it may cross a
        # period apart); once latched both stay latched, so the rows after an edge compare again
        row["ext_tol"] = OBSERVER_ATOL
        row["contact_edge"] = bool(
            observer and np.min(np.abs(np.abs(row["out"].external_torque) - threshold)) < OBSERVER_ATOL
        )
    # The joint-angle estimator on the same angles, from the Python reference, with tolerances from the
    # float precision of its sums (COMMAND_ULPS roundings of sum |w| |x|).
    from ..loop.estimator import ReferenceImuEstimator

    est = ReferenceImuEstimator(p)
    w0, w1 = est.w_theta, est.w_rate
    for row in rec.rows:
        if row["init"]:
            est.init()
        theta = np.array(row["in"][6:8])
        a, r = est.step(theta)
        if len(est.samples) == est.window:  # the fit: sum |w| |x| over the window
            x = np.abs(np.stack(est.samples))
            scale0, scale1 = np.abs(w0) @ x, np.abs(w1) @ x
        else:  # warm-up: the raw angle, its backward difference
            scale0, scale1 = np.abs(theta), 2 * np.abs(theta) * p.control.rate
        row["est"] = [*a, *r]
        row["est_tol"] = [
            *(COMMAND_ULPS * FLOAT_EPS * (scale0 + 1e-30)),
            *(COMMAND_ULPS * FLOAT_EPS * (scale1 + 1e-30)),
        ]
    faults = [r["out"].faults for r in rec.rows]
    summary = {
        "vectors": len(rec.rows),
        "windup": sum(1 for r in rec.rows if r["out"].tracking != (1, 1)),
        "faulted": sum(1 for f in faults if f),
        "edge_skipped": sum(r["edge"] for r in rec.rows),
    }
    if observer:
        summary["observer_max_estimate"] = float(
            max(np.max(np.abs(r["out"].external_torque)) for r in rec.rows)
        )
        summary["contact_rows"] = sum(r["out"].contact for r in rec.rows)
    if adapt:  # how far the estimate moved from the file's follower by the last vector
        end = rec.c.adapt_estimate()
        rec.c.init()
        summary["adapt_moved"] = float(np.max(np.abs(end - rec.c.adapt_estimate())))
    return rec.rows, summary


FLOAT_EPS = float(np.finfo(np.float32).eps)
FIRMWARE_F_MIN = 3.4  # N: the online f_min the vectors move to during tracking
COMMAND_ULPS = (
    16.0  # float roundings a command may accumulate, in units of its inputs' own precision (measured: 1.5)
)
# With the adaptation, the part of a command that the estimate moves, bounded through the force setpoint it
# moves: k_ps x this x |f_sp| (the float force setpoints measured within 2.6e-5 of the double ones).
ADAPT_FORCE_RTOL = 1e-4
# The observer's check (--observer): a roll load during tracking, large enough for the flag (the paper's file:
# 1 mN m threshold), small enough for the cascade to ride out; the float estimate within OBSERVER_ATOL of the
# double one.
OBSERVER_LOAD_NM = 0.003
OBSERVER_ATOL = 1e-6  # N m: a thousandth of the threshold (measured: 4.9e-9, float against double)


def command_tolerance(kps: float, force_setpoint, force, command, ff_scale) -> np.ndarray:
    """Absolute tolerance (rad/s or A) of each float command against the host's double one, from the
    float precision of what it is made of: C4's k_ps (f_sp - f) with both tensions rounded, the command
    itself, and the feedforward's backward difference of two target lengths (rate / h per metre of length
    rounding, times the length: ff_scale)."""
    scale = kps * (np.abs(force_setpoint) + np.abs(force)) + np.abs(command) + 2.0 * np.asarray(ff_scale)
    return COMMAND_ULPS * FLOAT_EPS * scale


def _f(x: float) -> str:
    return c_literal(float(x), "float")


def write_vectors(rows: list[dict], path: Path) -> None:
    lines = [
        "/* Generated by validate/experiments/firmware.py from closed-loop runs of the harness: do not "
        "edit. */",
        "#ifndef TEST_VECTORS_H",
        "#define TEST_VECTORS_H",
        "#include <stdint.h>",
        "typedef struct { float in[16]; float motor_command[3]; float force_setpoint[3]; float "
        "command_tol[3]; float est[4]; float est_tol[4]; float ext[2]; float ext_tol; float set_f_min; "
        "uint32_t faults; uint8_t init; uint8_t edge; uint8_t contact; uint8_t contact_edge; } tv_vector;",
        f"#define TV_COUNT {len(rows)}",
        "static const tv_vector tv_vectors[TV_COUNT] = {",
    ]
    for r in rows:
        o = r["out"]
        arrays = (r["in"], o.motor_command, o.force_setpoint, r["tol"], r["est"], r["est_tol"])
        flags = (r["init"], r["edge"], o.contact, r.get("contact_edge", False))
        cells = ["{" + ", ".join(_f(v) for v in a) + "}" for a in (*arrays, o.external_torque)]
        cells += [
            _f(r.get("ext_tol", OBSERVER_ATOL)),
            _f(r["set_f_min"]),
            f"{o.faults}u",
            *(str(int(b)) for b in flags),
        ]
        lines.append("  {" + ", ".join(cells) + "},")
    lines += ["};", "#endif", ""]
    path.write_text("\n".join(lines))


@dataclass
class FirmwareResult:
    line: str
    returncode: int
    elf: Path
    sizes: tuple[int, int, int]
    stack: int
    instructions_per_step: float | None


def build(out: Path, feedforward: bool = False, adapt: bool = False, observer: bool = False) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    bundle = out / "bundle"
    generate(load(ROOT / "params" / "paper.toml"), bundle, CodegenConfig("float"))
    c = bundle / "c"
    srcs = [
        FIRMWARE / "startup.c",
        FIRMWARE / "controller_test.c",
        FIRMWARE / "integration_example.c",
        c / "tsa_controller.c",
        c / "triad_model.c",
    ]
    elf = out / "controller_test.elf"
    subprocess.run(
        [
            ARM_CC,
            *ARM_FLAGS,
            f"-DTSA_FEEDFORWARD={int(feedforward)}",
            f"-DTSA_ADAPT={int(adapt)}",
            f"-DTSA_OBSERVER={int(observer)}",
            *FIRMWARE_WARN,
            "-fstack-usage",
            "-fcallgraph-info=su",
            "-dumpdir",
            str(out) + "/",
            "-I",
            str(c),
            "-I",
            str(out),
            *map(str, srcs),
            "--specs=rdimon.specs",
            "-T",
            str(FIRMWARE / "mps2_an386.ld"),
            "-Wl,--gc-sections",
            "-lm",
            "-o",
            str(elf),
        ],
        check=True,
        capture_output=True,
        text=True,
    )
    return elf


def run_qemu(elf: Path, timeout: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*QEMU, "-icount", "shift=0", "-kernel", str(elf)], capture_output=True, text=True, timeout=timeout
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m validate.experiments.firmware", description=__doc__.splitlines()[0]
    )
    ap.add_argument("--out", default=str(BUILD / "firmware"))
    ap.add_argument("--feedforward", action="store_true", help="the bundle with TSA_FEEDFORWARD=1")
    ap.add_argument(
        "--adapt", action="store_true", help="the bundle with TSA_ADAPT=1 (the plant with +300 g)"
    )
    ap.add_argument(
        "--observer",
        action="store_true",
        help=f"the bundle with TSA_OBSERVER=1 (the plant with a {OBSERVER_LOAD_NM * 1e3:g} mN m roll load)",
    )
    args = ap.parse_args(argv)
    missing = [t for t in ("arm-none-eabi-gcc", "qemu-system-arm") if shutil.which(t) is None]
    if missing:
        print(
            f"error: {', '.join(missing)} not found (apt-get install gcc-arm-none-eabi "
            "libnewlib-arm-none-eabi qemu-system-arm)",
            file=sys.stderr,
        )
        return 2
    out = Path(args.out)
    rows, summary = record_vectors(feedforward=args.feedforward, adapt=args.adapt, observer=args.observer)
    out.mkdir(parents=True, exist_ok=True)
    write_vectors(rows, out / "test_vectors.h")
    elf = build(out, args.feedforward, args.adapt, args.observer)
    proc = run_qemu(elf)
    line = (proc.stdout.strip().splitlines() or [""])[-1]
    size = (
        subprocess.run(["arm-none-eabi-size", str(elf)], capture_output=True, text=True)
        .stdout.splitlines()[1]
        .split()
    )
    stack, path, ext = worst_stack([p.read_text() for p in sorted(out.glob("*.ci"))])
    ticks = re.search(r"systick_ticks_per_step=(\d+)", line)
    # mps2-an386 clocks SysTick at 25 MHz; with -icount shift=0 an instruction takes 1 ns: 40 per tick.
    instr = int(ticks.group(1)) * 40 if ticks else None
    print(line)
    print(
        f"vectors: {summary['vectors']} ({summary['windup']} before both axes track, {summary['faulted']} "
        f"faulted, {summary['edge_skipped']} commands near a deadband edge not compared)"
    )
    if "observer_max_estimate" in summary:
        print(
            f"observer: the estimate reached {summary['observer_max_estimate'] * 1e3:.3g} mN m, the contact "
            f"flag up on {summary['contact_rows']} vectors"
        )
    if "adapt_moved" in summary:
        print(
            f"adaptation: the estimate moved by up to {summary['adapt_moved']:.3g} from the file's base "
            "parameters"
        )
    print(
        f"elf: .text {size[0]} B, .data {size[1]} B, .bss {size[2]} B (test image, vectors included); "
        f"tsa_controller_step worst stack {stack} B plus libm"
    )
    if instr is not None:
        print(
            f"about {instr} instructions per step on the emulated Cortex-M4 (QEMU -icount shift=0, SysTick "
            "at 25 MHz: ±40 per step)"
        )
    return 0 if proc.returncode == 0 and line.startswith("PASS") else 1


if __name__ == "__main__":
    sys.exit(main())
