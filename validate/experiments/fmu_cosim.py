"""Co-simulation of the controller FMU and the plant FMU, connected in FMPy (a cross-check of
the FMU export against the harness's compiled loop, and an example for FMU users)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

SENSORS = (
    [f"theta[{i}]" for i in (1, 2)]
    + [f"theta_dot[{i}]" for i in (1, 2)]
    + [f"force[{i}]" for i in (1, 2, 3)]
    + [f"motor_angle[{i}]" for i in (1, 2, 3)]
)
COMMANDS = [f"motor_command[{i}]" for i in (1, 2, 3)]
SETPOINTS = [f"{f}[{i}]" for f in ("q", "qd", "qdd") for i in (1, 2)]


class _Unit:
    def __init__(self, path: Path, name: str) -> None:
        self.md = read_model_description(str(path))
        self.dir = extract(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.fmu = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=self.dir,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def get(self, names):
        return self.fmu.getReal([self.vr[n] for n in names])

    def set(self, names, values):
        self.fmu.setReal([self.vr[n] for n in names], list(values))

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


def cosimulate(controller_fmu: Path, plant_fmu: Path, q, qd, qdd, dt: float) -> np.ndarray:
    """Run both FMUs at the control period dt: sensors -> controller -> commands -> plant.
    Returns the joint angles after each period, shape (n, 2)."""
    ctrl, plant = _Unit(controller_fmu, "controller"), _Unit(plant_fmu, "plant")
    theta = np.zeros((len(q), 2))
    try:
        for k in range(len(q)):
            ctrl.set(SETPOINTS, [*q[k], *qd[k], *qdd[k]])
            ctrl.set(SENSORS, plant.get(SENSORS))
            ctrl.fmu.doStep(currentCommunicationPoint=k * dt, communicationStepSize=dt)
            plant.set(COMMANDS, ctrl.get(COMMANDS))
            plant.fmu.doStep(currentCommunicationPoint=k * dt, communicationStepSize=dt)
            theta[k] = plant.get(["theta[1]", "theta[2]"])
    finally:
        ctrl.close()
        plant.close()
    return theta


def cosimulate_libcosim(controller_fmu: Path, plant_fmu: Path, q, qd, qdd, dt: float) -> np.ndarray:
    """The same two FMUs under a second importer, the Open Simulation Platform's libcosim (libcosimpy):
    its fixed-step master exchanges the connected variables at each communication point and then steps
    every slave (Jacobi), so the plant drives with the command of the period before, as in the harness
    with ``PlantConfig(command_delay=1)``. Setpoints enter through an override manipulator. Returns the
    joint angles after each period, shape (n, 2)."""
    from libcosimpy import CosimLogging
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    CosimLogging.log_output_level(CosimLogging.CosimLogLevel.ERROR)  # its FMI library's debug lines otherwise
    step_ns = int(round(dt * 1e9))
    if abs(step_ns - dt * 1e9) > 1e-6:
        raise ValueError(f"dt = {dt} s: libcosim steps in whole nanoseconds")
    execution = CosimExecution.from_step_size(step_size=step_ns)
    ctrl = execution.add_local_slave(
        CosimLocalSlave(fmu_path=str(controller_fmu), instance_name="controller")
    )
    plant = execution.add_local_slave(CosimLocalSlave(fmu_path=str(plant_fmu), instance_name="plant"))
    refs = {
        index: {v.name.decode(): v.reference for v in execution.slave_variables(index)}
        for index in (ctrl, plant)
    }
    for name in SENSORS:
        execution.connect_real_variables(plant, refs[plant][name], ctrl, refs[ctrl][name])
    for name in COMMANDS:
        execution.connect_real_variables(ctrl, refs[ctrl][name], plant, refs[plant][name])
    observer, override = CosimObserver.create_last_value(), CosimManipulator.create_override()
    execution.add_observer(observer)
    execution.add_manipulator(override)
    theta_refs = [refs[plant]["theta[1]"], refs[plant]["theta[2]"]]
    setpoint_refs = [refs[ctrl][name] for name in SETPOINTS]
    theta = np.zeros((len(q), 2))
    for k in range(len(q)):
        override.slave_real_values(ctrl, setpoint_refs, [*q[k], *qd[k], *qdd[k]])
        if not execution.step():
            raise RuntimeError(f"libcosim: step {k} failed")
        theta[k] = observer.last_real_values(plant, theta_refs)
    return theta
