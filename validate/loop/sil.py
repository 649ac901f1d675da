"""Software in the loop: the compiled generated controller bundle driving the
compiled plant loop (csrc/sil_loop.c), run from Python through ctypes.

Two libraries: the controller bundle (built from the controller's generated
folder) and the loop (built with the plant's generated plant/triad_host_model.c). They
may come from different parameter files: that is how model mismatch and
payload changes are simulated.
"""

from __future__ import annotations

import ctypes
import importlib.util
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import clib
from .binding import CController
from derive.cache_key import cache_key
from derive.model.plant_numbers import choose_substeps, fastest_mode, motor_stop_angle

from .plant import PlantConfig

CSRC = Path(__file__).resolve().parent / "csrc"
MAX_EVENTS = 4
MAX_DELAY = 4        # csrc/sil_loop.c SIL_MAX_DELAY: control periods a command may wait
EVENT_SET_F_MIN = 6   # csrc/sil_loop.c: not a fault, the bundle's set_f_min(value) before step `start`
EVENT_SUPPORT = 7     # csrc/sil_loop.c: not a fault, the joint held from `start` until every string carries what the controller asks within `value` N
EVENT_EXTERNAL_TORQUE = 8   # csrc/sil_loop.c: not a fault, `value` N m on joint axis `channel` over [start, stop)
EVENT_WALL = 9              # csrc/sil_loop.c: not a fault, an obstacle at `value` rad on axis `channel` (stiffness, damping)

COLUMNS = ("t", "q0", "q1", "theta0", "theta1", "theta_meas0", "theta_meas1", "theta_dot0", "theta_dot1",
           "f0", "f1", "f2", "fs0", "fs1", "fs2", "motor_angle0", "motor_angle1", "motor_angle2",
           "cmd0", "cmd1", "cmd2", "tau0", "tau1", "faults", "tracking0", "tracking1", "omega0", "omega1", "omega2",
           "force_meas0", "force_meas1", "force_meas2", "external_torque0", "external_torque1",
           "external_torque_estimate0", "external_torque_estimate1", "contact")


class _Event(ctypes.Structure):
    _fields_ = [("kind", ctypes.c_int32), ("channel", ctypes.c_int32), ("start", ctypes.c_int64),
                ("stop", ctypes.c_int64), ("value", ctypes.c_double), ("stiffness", ctypes.c_double),
                ("damping", ctypes.c_double)]


class _Config(ctypes.Structure):
    _fields_ = [(n, ctypes.c_double) for n in (
        "motor_inertia", "coulomb_friction", "torque_constant", "max_velocity", "max_acceleration", "max_current",
        "motor_angle_stop", "drive_kp", "drive_ki", "drive_deadband", "dt_control", "angle_noise", "angle_quantum", "force_noise", "force_quantum",
        "stop_motor_angle")] + [(n, ctypes.c_int32) for n in ("velocity_mode", "substeps", "smoothing", "log_every", "drive_first_order")] + [
        ("seed", ctypes.c_uint64), ("n_events", ctypes.c_int32), ("events", _Event * MAX_EVENTS),
        ("engine", ctypes.c_void_p), ("estimator_fn", ctypes.c_void_p), ("estimator", ctypes.c_void_p),
        ("set_f_min_fn", ctypes.c_void_p), ("plant_params", ctypes.c_double * 16), ("command_delay", ctypes.c_int32)]


class _State(ctypes.Structure):
    _fields_ = [(n, ctypes.c_double * k) for n, k in (
        ("theta", 2), ("theta_dot", 2), ("theta_s", 3), ("omega", 3), ("drive_integral", 3), ("force", 3))]


SIL_W = 64      # csrc/sil_loop.c: real work of l_s and h in the MuJoCo build


def mujoco_build(plant_dir: Path) -> tuple[list[str], list[Path], list[str], list[Path]]:
    """Compile flags, include folders, link arguments and extra sources of the SIL loop with MuJoCo as
    its joint: l_s and h (eq. 1, 7) come from the plant folder's model functions, under its prefix."""
    import mujoco
    from .binding import detect_prefix
    from derive.codegen.naming import Naming

    naming = Naming(detect_prefix(Path(plant_dir) / "c"))
    py = load_python_model(plant_dir)
    for fn in ("tsa_string_length", "tsa_transmission"):
        if py.load(fn).sz_w() > SIL_W:
            raise RuntimeError(f"{fn} needs {py.load(fn).sz_w()} work reals, csrc/sil_loop.c has {SIL_W}")
    pkg = Path(mujoco.__file__).resolve().parent
    (lib,) = sorted(pkg.glob("libmujoco.so.*"))
    # -isystem: MuJoCo's headers are not clean under the strict flags; the loop's own code still is.
    flags = ["-DSIL_ENGINE_MUJOCO", "-isystem", str(pkg / "include"),
             f"-DSIL_TSA_STRING_LENGTH={naming.function('tsa_string_length')}",
             f"-DSIL_TSA_TRANSMISSION={naming.function('tsa_transmission')}"]
    return flags, [], [str(lib), f"-Wl,-rpath,{pkg}"], [Path(plant_dir) / "c" / naming.file("triad_model.c")]


class _MujocoJoint:
    """The plant parameter file's MJCF export (derive.targets.engines), opened in the loop's library."""

    def __init__(self, lib: ctypes.CDLL, p) -> None:
        from derive.targets.engines import write_mjcf
        out = clib.BUILD / "mujoco" / cache_key(p.sha256, length=16)
        xml = out / f"{p.name}.xml"
        if not xml.exists():
            write_mjcf(p, out)
        lib.sil_mujoco_open.restype = ctypes.c_void_p
        lib.sil_mujoco_open.argtypes = [ctypes.c_char_p, ctypes.c_double, ctypes.c_char_p, ctypes.c_int]
        lib.sil_mujoco_close.argtypes = [ctypes.c_void_p]
        err = ctypes.create_string_buffer(1000)
        self.handle = lib.sil_mujoco_open(str(xml).encode(), p.string.stiffness, err, len(err))
        if not self.handle:
            raise RuntimeError(f"MuJoCo could not load {xml}: {err.value.decode()}")
        self._close = lib.sil_mujoco_close

    def __del__(self) -> None:
        if getattr(self, "handle", None):
            self._close(self.handle)
            self.handle = None


def load_python_model(out_dir: Path):
    """The generated Python loader module of an output folder."""
    spec = importlib.util.spec_from_file_location(f"generated_{abs(hash(str(out_dir)))}", Path(out_dir) / "python" / "__init__.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@dataclass
class Log:
    data: np.ndarray                  # rows x len(COLUMNS)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[:, COLUMNS.index(name)]

    def stack(self, prefix: str, n: int) -> np.ndarray:
        return np.stack([self[f"{prefix}{i}"] for i in range(n)], axis=1)


class ClosedLoop:
    """One controller bundle against one plant."""

    def __init__(self, controller_dir: Path, plant_dir: Path, plant: PlantConfig,
                 overrides: dict[str, float] | None = None, python_controller=None,
                 controller: CController | None = None) -> None:
        """python_controller: an object with init() and step(...) -> StepResult (the Python
        reference) to drive the same compiled plant instead of the C bundle (a cross-check).
        controller: an existing CController to continue with (its state is kept), e.g. to
        change the plant mid-run."""
        self.controller = controller or CController(Path(controller_dir) / "c", overrides=overrides)
        real = "float" if self.controller.precision == "float" else "double"
        plant_c = Path(plant_dir) / "c"
        engine_flags, engine_includes, engine_link, engine_sources = [], [], [], []
        if plant.engine == "mujoco":
            engine_flags, engine_includes, engine_link, engine_sources = mujoco_build(plant_dir)
        if plant.parameters is not None and any(e.kind in (EVENT_EXTERNAL_TORQUE, EVENT_WALL) for e in plant.events):
            raise ValueError("external torques need the compiled or the MuJoCo plant, not run-time plant parameters")
        if plant.parameters is not None:
            if plant.engine != "compiled":
                raise ValueError("run-time plant parameters need the compiled engine")
            engine_flags = ["-DSIL_PARAMETRIC"]
        self.lib = ctypes.CDLL(str(clib.build_shared(
            plant_c, sources=[CSRC / "sil_loop.c", Path(plant_dir) / "plant" / "triad_host_model.c", *engine_sources],
            flags=[f"-DSIL_CTRL_REAL={real}", *engine_flags],
            name=f"sil-{real}-{plant.engine}{'-parametric' if plant.parameters is not None else ''}", include_dirs=[Path(plant_dir) / "plant", *engine_includes],
            link=engine_link)))
        self.lib.sil_run.restype = ctypes.c_int64
        self.lib.sil_run.argtypes = [ctypes.POINTER(_Config), ctypes.POINTER(_State), ctypes.c_void_p, ctypes.c_void_p,
                                     ctypes.c_int64, ctypes.c_int64] + [ctypes.c_void_p] * 4
        assert self.lib.sil_log_width() == len(COLUMNS)
        self.step_fn = ctypes.cast(self.controller.symbol("controller_step"), ctypes.c_void_p)
        self.python_controller = python_controller
        if python_controller is not None:
            self._callback = self._wrap(python_controller)
            self.step_fn = ctypes.cast(self._callback, ctypes.c_void_p)
        self._py = load_python_model(plant_dir)
        cfg = self._configure(plant, _Config())
        p = plant.params
        self._engine = None
        if plant.engine == "mujoco":
            self._engine = _MujocoJoint(self.lib, p)
            cfg.engine = self._engine.handle
        self.estimator = None
        if plant.imu_estimator:
            from .binding import CImuEstimator
            self.estimator = CImuEstimator(self.controller)
            cfg.estimator_fn = ctypes.cast(self.estimator._step, ctypes.c_void_p)
            cfg.estimator = ctypes.cast(self.estimator._mem, ctypes.c_void_p)
        if any(e.kind == EVENT_SET_F_MIN for e in plant.events):
            if python_controller is not None:
                raise ValueError("online f_min events drive the C bundle's controller, not the Python reference")
            cfg.set_f_min_fn = ctypes.cast(self.controller.symbol("controller_set_f_min"), ctypes.c_void_p)
        self.cfg = cfg
        self.state = _State()

    def retarget(self, plant: PlantConfig) -> None:
        """Another plant of the same build (run-time parameters, motors, drive, sensors, events): the
        libraries stay loaded, the configuration is rebuilt (validate montecarlo's samples)."""
        if (plant.engine, plant.parameters is None, plant.imu_estimator) != \
                (self.plant.engine, self.plant.parameters is None, self.plant.imu_estimator):
            raise ValueError("retarget: the plant needs another build of the loop")
        engine, est_fn, est, f_fn = self.cfg.engine, self.cfg.estimator_fn, self.cfg.estimator, self.cfg.set_f_min_fn
        self.cfg = self._configure(plant, _Config())
        self.cfg.engine, self.cfg.estimator_fn, self.cfg.estimator, self.cfg.set_f_min_fn = engine, est_fn, est, f_fn

    def _configure(self, plant: PlantConfig, cfg: _Config) -> _Config:
        """The loop's run-time configuration for ``plant``: motors, drive, integration, sensors, events."""
        self.plant = plant
        py = self._py
        p = plant.params
        kp, ki = plant.drive_gains()
        mass = py.load("triad_mass")
        if plant.parameters is not None:
            vec = list(plant.parameters)
            mass_p = py.load("triad_mass_parametric")
            mass = lambda theta: mass_p(theta, vec)  # noqa: E731 (the sample's D)
        self.w_fast = fastest_mode(p, py.load("triad_jacobian"), mass, kp)
        self.substeps = plant.substeps or choose_substeps(p, self.w_fast)
        mo = p.motor
        cfg.motor_inertia, cfg.coulomb_friction, cfg.torque_constant = mo.inertia, mo.coulomb_friction, mo.torque_constant
        cfg.max_velocity, cfg.max_acceleration, cfg.max_current = mo.max_velocity, mo.max_acceleration, mo.max_current
        cfg.motor_angle_stop = motor_stop_angle(p)
        cfg.drive_kp, cfg.drive_ki, cfg.drive_deadband = kp, ki, p.control.deadband
        cfg.dt_control = p.control.dt
        s = plant.sensors
        cfg.angle_noise, cfg.angle_quantum, cfg.smoothing, cfg.seed = s.angle_noise, s.angle_quantum, int(s.smoothing), s.seed
        cfg.force_noise, cfg.force_quantum = s.force_noise, s.force_quantum
        cfg.stop_motor_angle = plant.stop_motor_angle
        cfg.velocity_mode = int(p.control.output == "velocity")
        cfg.substeps = self.substeps
        cfg.log_every = plant.log_every
        cfg.drive_first_order = int(plant.drive_first_order)
        if not 0 <= plant.command_delay <= MAX_DELAY:
            raise ValueError(f"command_delay = {plant.command_delay}: expected 0 to {MAX_DELAY} control periods")
        cfg.command_delay = plant.command_delay
        if len(plant.events) > MAX_EVENTS:
            raise ValueError(f"at most {MAX_EVENTS} events")
        cfg.n_events = len(plant.events)
        for i, e in enumerate(plant.events):
            cfg.events[i] = _Event(e.kind, e.channel, e.start, e.stop, e.value, e.stiffness, e.damping)
        if plant.parameters is not None:
            cfg.plant_params[:len(plant.parameters)] = [float(v) for v in plant.parameters]
        return cfg

    def _wrap(self, pc):
        c = self.controller
        proto = ctypes.CFUNCTYPE(ctypes.c_uint32, ctypes.c_void_p, ctypes.POINTER(c.Setpoint),
                                 ctypes.POINTER(c.Measurement), ctypes.POINTER(c.Output))

        def step(_mem, sp, m, out):
            sp, m = sp.contents, m.contents
            r = pc.step(list(sp.q), list(sp.qd), list(sp.qdd), list(m.theta), list(m.theta_dot),
                        list(m.force), list(m.motor_angle))
            o = out.contents
            o.motor_command[:] = [float(v) for v in r.motor_command]
            o.torque[:] = [float(v) for v in r.torque]
            o.force_setpoint[:] = [float(v) for v in r.force_setpoint]
            o.faults = r.faults
            o.tracking[:] = list(r.tracking)
            return r.faults
        return proto(step)

    def reset(self, theta=(0.0, 0.0), theta_dot=(0.0, 0.0), theta_s=(0.0, 0.0, 0.0)) -> None:
        self.controller.init()
        if self.estimator is not None:
            self.estimator.init()
        if self.python_controller is not None:
            self.python_controller.init()
        self.state = _State()
        self.state.theta[:] = list(theta)
        self.state.theta_dot[:] = list(theta_dot)
        self.state.theta_s[:] = list(theta_s)
        self.k = 0

    def handover(self, other: "ClosedLoop") -> None:
        """Continue from another loop's plant state and step count (same controller object)."""
        ctypes.memmove(ctypes.byref(self.state), ctypes.byref(other.state), ctypes.sizeof(_State))
        self.k = other.k

    def run(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> tuple[Log, int]:
        """Run len(q) control periods from the current state; returns the log and the steps run."""
        q, qd, qdd = (np.ascontiguousarray(a, dtype=np.float64).reshape(-1, 2) for a in (q, qd, qdd))
        n = len(q)
        rows = (n + self.plant.log_every - 1) // self.plant.log_every
        log = np.zeros((rows, len(COLUMNS)))
        ran = self.lib.sil_run(ctypes.byref(self.cfg), ctypes.byref(self.state), self.step_fn,
                               ctypes.cast(self.controller._mem, ctypes.c_void_p), self.k, n,
                               q.ctypes.data, qd.ctypes.data, qdd.ctypes.data, log.ctypes.data)
        self.k += ran
        used = (ran + self.plant.log_every - 1) // self.plant.log_every
        return Log(log[:used]), int(ran)
