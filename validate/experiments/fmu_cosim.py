"""Co-simulation of the controller FMU and the plant FMU, connected in FMPy (a cross-check of
the FMU export against the harness's compiled loop, and an example for FMU users)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

SENSORS = ([f"theta[{i}]" for i in (1, 2)] + [f"theta_dot[{i}]" for i in (1, 2)]
           + [f"force[{i}]" for i in (1, 2, 3)] + [f"motor_angle[{i}]" for i in (1, 2, 3)])
COMMANDS = [f"motor_command[{i}]" for i in (1, 2, 3)]
SETPOINTS = [f"{f}[{i}]" for f in ("q", "qd", "qdd") for i in (1, 2)]


class _Unit:
    def __init__(self, path: Path, name: str) -> None:
        self.md = read_model_description(str(path))
        self.dir = extract(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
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
