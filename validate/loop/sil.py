"""Software in the loop: the compiled generated controller bundle driving the
compiled plant loop (csrc/sil_loop.c), run from Python through ctypes.

Two libraries: the controller bundle (built from the controller's generated
folder) and the loop (built with the plant's generated plant/triad_host_model.c). They
may come from different parameter files: that is how model mismatch and
payload changes are simulated. The C's structures are mirrored in ``sil_structs``, the MuJoCo
engine's build and model in ``sil_mujoco``.
"""

from __future__ import annotations

import ctypes
import importlib.util
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from derive.model.plant_numbers import choose_substeps, fastest_mode, motor_stop_angle

from . import clib
from .binding import CController
from .plant import PlantConfig
from .sil_mujoco import MujocoJoint, mujoco_build
from .sil_structs import MAX_DELAY, MAX_EVENTS, SilConfig, SilEvent, SilState

CSRC = Path(__file__).resolve().parent / "csrc"
# csrc/sil_loop.c's event kinds that are not faults:
EVENT_SET_F_MIN = 6  # the bundle's set_f_min(value) before step `start`
# the joint held from `start` until the bundle says its pretension has ended (controller_pretensioned)
EVENT_SUPPORT = 7
EVENT_EXTERNAL_TORQUE = 8  # `value` N m on joint axis `channel` over [start, stop)
EVENT_WALL = 9  # an obstacle at `value` rad on axis `channel` (stiffness, damping)

COLUMNS = (
    "t",
    "q0",
    "q1",
    "theta0",
    "theta1",
    "theta_meas0",
    "theta_meas1",
    "theta_dot0",
    "theta_dot1",
    "f0",
    "f1",
    "f2",
    "fs0",
    "fs1",
    "fs2",
    "motor_angle0",
    "motor_angle1",
    "motor_angle2",
    "cmd0",
    "cmd1",
    "cmd2",
    "tau0",
    "tau1",
    "faults",
    "tracking0",
    "tracking1",
    "omega0",
    "omega1",
    "omega2",
    "force_meas0",
    "force_meas1",
    "force_meas2",
    "external_torque0",
    "external_torque1",
    "external_torque_estimate0",
    "external_torque_estimate1",
    "contact",
)


def load_python_model(out_dir: Path):
    """The generated Python loader module of an output folder."""
    spec = importlib.util.spec_from_file_location(
        f"generated_{abs(hash(str(out_dir)))}", Path(out_dir) / "python" / "__init__.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@dataclass
class Log:
    data: np.ndarray  # rows x len(COLUMNS)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[:, COLUMNS.index(name)]

    def stack(self, prefix: str, n: int) -> np.ndarray:
        return np.stack([self[f"{prefix}{i}"] for i in range(n)], axis=1)


class ClosedLoop:
    """One controller bundle against one plant."""

    def __init__(
        self,
        controller_dir: Path,
        plant_dir: Path,
        plant: PlantConfig,
        overrides: dict[str, float] | None = None,
        python_controller=None,
        controller: CController | None = None,
    ) -> None:
        """python_controller: an object with init() and step(...) -> StepResult (the Python
        reference) to drive the same compiled plant instead of the C bundle (a cross-check).
        controller: an existing CController to continue with (its state is kept), e.g. to
        change the plant mid-run."""
        self.controller = controller or CController(Path(controller_dir) / "c", overrides=overrides)
        real = "float" if self.controller.precision == "float" else "double"
        plant_c = Path(plant_dir) / "c"
        engine_flags, engine_includes, engine_link, engine_sources = [], [], [], []
        if plant.engine == "mujoco":
            engine_flags, engine_includes, engine_link, engine_sources = mujoco_build(
                plant_dir, load_python_model(plant_dir)
            )
        if plant.parameters is not None and any(
            e.kind in (EVENT_EXTERNAL_TORQUE, EVENT_WALL) for e in plant.events
        ):
            raise ValueError(
                "external torques need the compiled or the MuJoCo plant, not run-time plant parameters"
            )
        if plant.parameters is not None:
            if plant.engine != "compiled":
                raise ValueError("run-time plant parameters need the compiled engine")
            engine_flags = ["-DSIL_PARAMETRIC"]
        self.lib = ctypes.CDLL(
            str(
                clib.build_shared(
                    plant_c,
                    sources=[
                        CSRC / "sil_loop.c",
                        Path(plant_dir) / "plant" / "triad_host_model.c",
                        *engine_sources,
                    ],
                    flags=[f"-DSIL_CTRL_REAL={real}", *engine_flags],
                    name=f"sil-{real}-{plant.engine}{'-parametric' if plant.parameters is not None else ''}",
                    include_dirs=[Path(plant_dir) / "plant", *engine_includes],
                    link=engine_link,
                )
            )
        )
        self.lib.sil_run.restype = ctypes.c_int64
        self.lib.sil_run.argtypes = [
            ctypes.POINTER(SilConfig),
            ctypes.POINTER(SilState),
            ctypes.c_void_p,
            ctypes.c_void_p,
            ctypes.c_int64,
            ctypes.c_int64,
        ] + [ctypes.c_void_p] * 4
        assert self.lib.sil_log_width() == len(COLUMNS)
        self.step_fn = ctypes.cast(self.controller.symbol("controller_step"), ctypes.c_void_p)
        self.python_controller = python_controller
        if python_controller is not None:
            self._callback = self._wrap(python_controller)
            self.step_fn = ctypes.cast(self._callback, ctypes.c_void_p)
        self._py = load_python_model(plant_dir)
        cfg = self._configure(plant, SilConfig())
        p = plant.params
        self._engine = None
        if plant.engine == "mujoco":
            self._engine = MujocoJoint(self.lib, p)
            cfg.engine = self._engine.handle
        self.estimator = None
        if plant.imu_estimator:
            from .binding import CImuEstimator

            self.estimator = CImuEstimator(self.controller)
            cfg.estimator_fn = ctypes.cast(self.estimator._step, ctypes.c_void_p)
            cfg.estimator = ctypes.cast(self.estimator._mem, ctypes.c_void_p)
        if any(e.kind == EVENT_SET_F_MIN for e in plant.events):
            if python_controller is not None:
                raise ValueError(
                    "online f_min events drive the C bundle's controller, not the Python reference"
                )
            cfg.set_f_min_fn = ctypes.cast(self.controller.symbol("controller_set_f_min"), ctypes.c_void_p)
        cfg.pretensioned_fn = self._pretensioned_fn(python_controller)
        self.cfg = cfg
        self.state = SilState()

    def retarget(self, plant: PlantConfig) -> None:
        """Another plant of the same build (run-time parameters, motors, drive, sensors, events): the
        libraries stay loaded, the configuration is rebuilt (validate montecarlo's samples)."""
        if (plant.engine, plant.parameters is None, plant.imu_estimator) != (
            self.plant.engine,
            self.plant.parameters is None,
            self.plant.imu_estimator,
        ):
            raise ValueError("retarget: the plant needs another build of the loop")
        hooks = ("engine", "estimator_fn", "estimator", "set_f_min_fn", "pretensioned_fn")
        kept = {name: getattr(self.cfg, name) for name in hooks}
        self.cfg = self._configure(plant, SilConfig())
        for name, value in kept.items():
            setattr(self.cfg, name, value)

    def _configure(self, plant: PlantConfig, cfg: SilConfig) -> SilConfig:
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
        cfg.motor_inertia, cfg.coulomb_friction, cfg.torque_constant = (
            mo.inertia,
            mo.coulomb_friction,
            mo.torque_constant,
        )
        cfg.max_velocity, cfg.max_acceleration, cfg.max_current = (
            mo.max_velocity,
            mo.max_acceleration,
            mo.max_current,
        )
        cfg.motor_angle_stop = motor_stop_angle(p)
        cfg.drive_kp, cfg.drive_ki, cfg.drive_deadband = kp, ki, p.control.deadband
        cfg.dt_control = p.control.dt
        s = plant.sensors
        cfg.angle_noise, cfg.angle_quantum, cfg.smoothing, cfg.seed = (
            s.angle_noise,
            s.angle_quantum,
            int(s.smoothing),
            s.seed,
        )
        cfg.force_noise, cfg.force_quantum = s.force_noise, s.force_quantum
        cfg.stop_motor_angle = plant.stop_motor_angle
        cfg.velocity_mode = int(p.control.output == "velocity")
        cfg.substeps = self.substeps
        cfg.log_every = plant.log_every
        cfg.drive_first_order = int(plant.drive_first_order)
        if not 0 <= plant.command_delay <= MAX_DELAY:
            raise ValueError(
                f"command_delay = {plant.command_delay}: expected 0 to {MAX_DELAY} control periods"
            )
        cfg.command_delay = plant.command_delay
        if len(plant.events) > MAX_EVENTS:
            raise ValueError(f"at most {MAX_EVENTS} events")
        cfg.n_events = len(plant.events)
        for i, e in enumerate(plant.events):
            cfg.events[i] = SilEvent(e.kind, e.channel, e.start, e.stop, e.value, e.stiffness, e.damping)
        if plant.parameters is not None:
            cfg.plant_params[: len(plant.parameters)] = [float(v) for v in plant.parameters]
        return cfg

    def _pretensioned_fn(self, python_controller) -> int | None:
        """The support's release (SIL_EVENT_SUPPORT): the bundle's controller_pretensioned, or the Python
        reference's flag behind a C callback of the same signature."""
        if python_controller is None:
            return ctypes.cast(self.controller.symbol("controller_pretensioned"), ctypes.c_void_p).value
        proto = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p)
        self._pretensioned_callback = proto(lambda _mem: int(python_controller.pretensioned))
        return ctypes.cast(self._pretensioned_callback, ctypes.c_void_p).value

    def _wrap(self, pc):
        c = self.controller
        proto = ctypes.CFUNCTYPE(
            ctypes.c_uint32,
            ctypes.c_void_p,
            ctypes.POINTER(c.Setpoint),
            ctypes.POINTER(c.Measurement),
            ctypes.POINTER(c.Output),
        )

        def step(_mem, sp, m, out):
            sp, m = sp.contents, m.contents
            r = pc.step(
                list(sp.q),
                list(sp.qd),
                list(sp.qdd),
                list(m.theta),
                list(m.theta_dot),
                list(m.force),
                list(m.motor_angle),
            )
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
        self.state = SilState()
        self.state.theta[:] = list(theta)
        self.state.theta_dot[:] = list(theta_dot)
        self.state.theta_s[:] = list(theta_s)
        self.k = 0

    def handover(self, other: ClosedLoop) -> None:
        """Continue from another loop's plant state and step count (same controller object)."""
        ctypes.memmove(ctypes.byref(self.state), ctypes.byref(other.state), ctypes.sizeof(SilState))
        self.k = other.k

    def run(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> tuple[Log, int]:
        """Run len(q) control periods from the current state; returns the log and the steps run."""
        q, qd, qdd = (np.ascontiguousarray(a, dtype=np.float64).reshape(-1, 2) for a in (q, qd, qdd))
        n = len(q)
        rows = (n + self.plant.log_every - 1) // self.plant.log_every
        log = np.zeros((rows, len(COLUMNS)))
        ran = self.lib.sil_run(
            ctypes.byref(self.cfg),
            ctypes.byref(self.state),
            self.step_fn,
            ctypes.cast(self.controller._mem, ctypes.c_void_p),
            self.k,
            n,
            q.ctypes.data,
            qd.ctypes.data,
            qdd.ctypes.data,
            log.ctypes.data,
        )
        self.k += ran
        used = (ran + self.plant.log_every - 1) // self.plant.log_every
        return Log(log[:used]), int(ran)
