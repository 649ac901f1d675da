"""The arm in the loop: ctypes binding of csrc/chain_loop.c, built with an arm's generated outputs
(``python -m derive chain``): the chain plant and the primary controller in one library, each
segment's controller bundle in its own (prefix segk), called through function pointers."""

from __future__ import annotations

import ctypes
import json
import time
from pathlib import Path

import numpy as np

from derive.model.plant_numbers import (
    CHAIN_STEP_FACTOR,
    chain_fastest_mode,
    choose_substeps,
    drive_gains,
    motor_stop_angle,
)
from derive.params import load

from . import clib
from .binding import CController
from .plant import rest_motor_angles
from .sil import CSRC, load_python_model
from .sil_structs import MOTOR_FIELDS, SilState

CHAIN_MAX = 8


class _MotorConfig(ctypes.Structure):  # tsa_plant.h: tsa_plant_config
    _fields_ = [(n, ctypes.c_double) for n in MOTOR_FIELDS] + [
        ("velocity_mode", ctypes.c_int),
        ("drive_first_order", ctypes.c_int),
    ]


class _Config(ctypes.Structure):
    _fields_ = [
        ("n", ctypes.c_int32),
        ("substeps", ctypes.c_int32),
        ("log_every", ctypes.c_int32),
        ("primary_periods", ctypes.c_int32),
        ("dt_control", ctypes.c_double),
        ("motor", _MotorConfig * CHAIN_MAX),
        ("step", ctypes.c_void_p * CHAIN_MAX),
        ("offset", ctypes.c_void_p * CHAIN_MAX),
        ("ctl", ctypes.c_void_p * CHAIN_MAX),
        ("primary", ctypes.c_void_p),
        ("engine", ctypes.c_void_p),
    ]


class _BusMessage(ctypes.Structure):  # arm_primary.h: arm_bus_message (36 bytes)
    _fields_ = [("segment", ctypes.c_uint8), ("flags", ctypes.c_uint8), ("sequence", ctypes.c_uint16)] + [
        (n, ctypes.c_float * 2) for n in ("q", "qd", "qdd", "torque_offset")
    ]


class _State(ctypes.Structure):
    _fields_ = [
        ("q", ctypes.c_double * (2 * CHAIN_MAX)),
        ("qd", ctypes.c_double * (2 * CHAIN_MAX)),
        ("seg", SilState * CHAIN_MAX),  # tsa_plant.h: tsa_plant_state, per segment
        ("msg", _BusMessage * CHAIN_MAX),
    ]


def chain_substeps(params: list, py) -> int:
    """Plant steps per segment period, from the arm's own fastest mode (plant_numbers.chain_fastest_mode),
    not each segment's alone, at the arm's step factor (plant_numbers.CHAIN_STEP_FACTOR)."""
    import casadi as ca

    n = len(params)
    q = ca.SX.sym("q", 2 * n)
    jac = ca.Function("string_length_jacobian", [q], [ca.jacobian(py.load("chain_string_lengths")(q), q)])
    w = chain_fastest_mode(
        params, np.array(jac(np.zeros(2 * n))), np.array(py.load("chain_mass_matrix")(np.zeros(2 * n)))
    )
    return choose_substeps(params[0], w, CHAIN_STEP_FACTOR)


def columns(n: int) -> list[str]:
    """The log's columns (csrc/chain_loop.c)."""
    axes = [f"{k + 1}{a}" for k in range(n) for a in ("roll", "pitch")]
    strings = [f"{k + 1}{s}" for k in range(n) for s in ("top", "left", "right")]
    return (
        ["t", "p_sp0", "p_sp1", "p_sp2"]
        + [f"q_sp_{a}" for a in axes]
        + [f"q_{a}" for a in axes]
        + [f"offset_{a}" for a in axes]
        + [f"force_{s}" for s in strings]
        + [f"motor_angle_{s}" for s in strings]
        + [f"cmd_{s}" for s in strings]
        + [f"faults_{k + 1}" for k in range(n)]
    )


class _MujocoArm:
    """The chain file's MJCF export (derive.targets.engines), opened in the loop's library."""

    def __init__(self, lib: ctypes.CDLL, chain, stiffness: list[float]) -> None:
        from derive.params.chain import chain_hash
        from derive.targets.engines import write_chain_mjcf

        out = clib.BUILD / "mujoco" / f"chain-{chain_hash(chain)[:16]}"
        xml = out / f"{chain.name}.xml"
        if not xml.exists():
            write_chain_mjcf(chain, out)
        lib.chain_mujoco_open.restype = ctypes.c_void_p
        lib.chain_mujoco_open.argtypes = [
            ctypes.c_char_p,
            ctypes.POINTER(ctypes.c_double),
            ctypes.c_int,
            ctypes.c_char_p,
            ctypes.c_int,
        ]
        lib.chain_mujoco_close.argtypes = [ctypes.c_void_p]
        k = (ctypes.c_double * (3 * len(stiffness)))(*[s for s in stiffness for _ in range(3)])
        err = ctypes.create_string_buffer(1000)
        self.handle = lib.chain_mujoco_open(str(xml).encode(), k, len(stiffness), err, len(err))
        if not self.handle:
            raise RuntimeError(
                f"MuJoCo could not load {xml} as a {len(stiffness)}-segment arm: {err.value.decode()}"
            )
        self._close = lib.chain_mujoco_close

    def __del__(self) -> None:
        if getattr(self, "handle", None):
            self._close(self.handle)
            self.handle = None


class ChainLoop:
    """An arm's segment bundles and primary controller against its chain plant."""

    def __init__(
        self,
        out: Path,
        coupling: bool = True,
        log_every: int = 1,
        engine: str = "compiled",
        chain=None,
        substeps: int = 0,
    ) -> None:
        """engine: the arm's multibody engine, "compiled" (the generated chain_plant) or "mujoco" (the
        chain file's MJCF export; ``chain``: its ChainParams); substeps: plant steps per segment period
        (0: chosen from the arm's fastest mode, :func:`chain_substeps`)."""
        out = Path(out)
        if engine not in ("compiled", "mujoco"):
            raise ValueError(f"engine = {engine!r}: expected compiled or mujoco")
        if engine == "mujoco" and chain is None:
            raise ValueError("the MuJoCo engine needs the chain's parameters (its MJCF export)")
        self.out = out
        segs = sorted(out.glob("segment_*"), key=lambda d: int(d.name.split("_")[1]))
        self.n = n = len(segs)
        if not 1 <= n <= CHAIN_MAX:
            raise ValueError(f"{out}: {n} segments, the loop holds 1..{CHAIN_MAX}")
        self.params = [load(d / "params.toml") for d in segs]
        self.controllers = [CController(d / "c") for d in segs]
        flags = [f"-DSIL_CTRL_REAL={self.controllers[0].precision}", f"-DARM_COUPLING={int(coupling)}"]
        includes, link = [out / "primary", segs[0] / "plant"], []
        if engine == "mujoco":
            import mujoco

            pkg = Path(mujoco.__file__).resolve().parent
            (libmj,) = sorted(pkg.glob("libmujoco.so.*"))
            flags += ["-DSIL_ENGINE_MUJOCO", "-isystem", str(pkg / "include")]
            link = [str(libmj), f"-Wl,-rpath,{pkg}"]
        self.lib = ctypes.CDLL(
            str(
                clib.build_shared(
                    out / "plant",
                    sources=[
                        CSRC / "chain_loop.c",
                        out / "plant" / "chain_host_model.c",
                        out / "primary" / "arm_primary.c",
                        out / "primary" / "arm_model.c",
                    ],
                    flags=flags,
                    name=f"chain-{n}-{int(coupling)}-{engine}",
                    include_dirs=includes,
                    link=link,
                )
            )
        )
        self.lib.chain_run.restype = ctypes.c_int64
        self.lib.chain_run.argtypes = [
            ctypes.POINTER(_Config),
            ctypes.POINTER(_State),
            ctypes.c_int64,
            ctypes.c_int64,
            ctypes.c_void_p,
            ctypes.c_void_p,
            ctypes.c_void_p,
            ctypes.c_void_p,
        ]
        self.lib.chain_primary_size.restype = ctypes.c_size_t
        self.lib.chain_state_size.restype = self.lib.chain_config_size.restype = ctypes.c_size_t
        self.width = self.lib.chain_log_width(n)
        self.columns = columns(n)
        assert self.width == len(self.columns)
        self._primary = ctypes.create_string_buffer(self.lib.chain_primary_size())
        cfg = _Config()
        info = json.loads((out / "chain.json").read_text())
        cfg.n, cfg.log_every = n, log_every
        cfg.primary_periods = self.primary_periods = int(info["primary_periods"])
        cfg.dt_control = self.params[0].control.dt
        self.py = load_python_model(out)
        self.segment_models = [load_python_model(d) for d in segs]
        for k, (p, c, _) in enumerate(zip(self.params, self.controllers, segs, strict=True)):
            kp, ki = drive_gains(p)
            mo = p.motor
            cfg.motor[k] = _MotorConfig(
                mo.inertia,
                mo.coulomb_friction,
                mo.torque_constant,
                mo.max_velocity,
                mo.max_acceleration,
                mo.max_current,
                motor_stop_angle(p),
                kp,
                ki,
                p.control.deadband,
                int(p.control.output == "velocity"),
                0,
            )
            cfg.step[k] = ctypes.cast(c.symbol("controller_step"), ctypes.c_void_p)
            cfg.offset[k] = ctypes.cast(c.symbol("controller_set_torque_offset"), ctypes.c_void_p)
            cfg.ctl[k] = ctypes.cast(c._mem, ctypes.c_void_p)
        cfg.substeps = self.substeps = substeps or chain_substeps(self.params, self.py)
        cfg.primary = ctypes.cast(self._primary, ctypes.c_void_p)
        self._engine = None
        if engine == "mujoco":
            self._engine = _MujocoArm(self.lib, chain, [p.string.stiffness for p in self.params])
            cfg.engine = self._engine.handle
        self.engine = engine
        self.cfg = cfg
        if (
            ctypes.sizeof(_State) != self.lib.chain_state_size()
            or ctypes.sizeof(_Config) != self.lib.chain_config_size()
        ):
            raise RuntimeError("validate/loop/chain.py's _State or _Config does not match csrc/chain_loop.c")
        self.reset()

    def reset(self) -> None:
        """The arm at rest, q = 0, each segment's strings wound to the tensions that hold it there (its
        allocation at the gravity torque of its lumped load, which at q = 0 is the chain's static torque on
        that joint; every string at f_min where gravity exerts none, as for the upright arm); controllers
        and primary initialised."""
        self.lib.chain_primary_init(self._primary)
        self.state = _State()
        for k, (p, c, model) in enumerate(
            zip(self.params, self.controllers, self.segment_models, strict=True)
        ):
            c.init()
            self.state.seg[k].theta_s[:] = list(rest_motor_angles(p, model, np.zeros(2)))
        self.k = 0

    def rest_tip(self) -> np.ndarray:
        return np.array(self.py.load("chain_tip")(np.zeros(2 * self.n))).ravel()

    def run(self, p: np.ndarray, pd: np.ndarray, pdd: np.ndarray) -> np.ndarray:
        """Run len(p) periods on the tip setpoint; the log (rows x columns(n))."""
        p, pd, pdd = (np.ascontiguousarray(a, dtype=np.float64).reshape(-1, 3) for a in (p, pd, pdd))
        rows = (len(p) + self.cfg.log_every - 1) // self.cfg.log_every
        log = np.full(
            (rows, self.width), np.nan
        )  # written here, so its pages are not faulted in on the clock
        t0 = time.perf_counter()
        ran = self.lib.chain_run(
            ctypes.byref(self.cfg),
            ctypes.byref(self.state),
            self.k,
            len(p),
            p.ctypes.data,
            pd.ctypes.data,
            pdd.ctypes.data,
            log.ctypes.data,
        )
        self.wall_s = time.perf_counter() - t0  # the simulation alone (chain_run)
        if ran < 0:
            raise RuntimeError("chain_run refused the configuration (segment count)")
        self.k += ran
        return log
