"""FMU export of the controller: FMPy validates it, and driven through FMPy it computes
what the bundle's C computes."""

from __future__ import annotations

import shutil
import subprocess
import sys

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")
from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

from derive.params import load  # noqa: E402
from derive.targets.fmu import build_controller_fmu, guid  # noqa: E402
from validate.loop.binding import CController  # noqa: E402

from .conftest import PARAMS, ROOT  # noqa: E402


@pytest.fixture(scope="module")
def fmu_path(tmp_path_factory):
    return build_controller_fmu(load(PARAMS / "paper.toml"), tmp_path_factory.mktemp("fmu"))


def test_fmu_validates(fmu_path):
    assert validate_fmu(str(fmu_path)) == []
    md = read_model_description(str(fmu_path))
    assert md.fmiVersion == "2.0" and md.guid == guid(load(PARAMS / "paper.toml"))
    names = {v.name: v for v in md.modelVariables}
    assert names["q[1]"].causality == "input" and names["q[1]"].unit == "rad"
    assert names["motor_command[3]"].causality == "output" and names["faults"].type == "Integer"
    assert names["kps"].causality == "calculatedParameter"
    from derive.constants import FAULTS

    for i, (name, _) in enumerate(FAULTS):  # every bit of the word named in its description
        assert f"{1 << i} {name}" in names["faults"].description, (name, names["faults"].description)


def test_fmu_equals_bundle(fmu_path, rng, tmp_path):
    md = read_model_description(str(fmu_path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzip = extract(str(fmu_path))
    slave = FMU2Slave(
        guid=md.guid,
        unzipDirectory=unzip,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="ctl",
    )
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()

    from derive.codegen.config import CodegenConfig
    from derive.generate import generate

    paper = tmp_path / "fmu-ref"
    generate(load(PARAMS / "paper.toml"), paper, CodegenConfig())  # the FMU's own parameter file
    ref = CController(paper / "c")
    motor = np.full(3, 78.0)
    dt = load(PARAMS / "paper.toml").control.dt
    inputs = [
        f"{f}[{i + 1}]"
        for f, n in (
            ("q", 2),
            ("qd", 2),
            ("qdd", 2),
            ("theta", 2),
            ("theta_dot", 2),
            ("force", 3),
            ("motor_angle", 3),
        )
        for i in range(n)
    ]
    outputs = [
        f"{f}[{i + 1}]"
        for f, n in (("motor_command", 3), ("torque", 2), ("force_setpoint", 3))
        for i in range(n)
    ]
    for k in range(300):
        motor = motor + rng.uniform(-0.2, 0.2, 3)
        x = [
            *rng.normal(0, 0.01, 2),
            *rng.normal(0, 0.1, 2),
            *rng.normal(0, 1, 2),
            *rng.normal(0, 0.01, 2),
            *rng.normal(0, 0.2, 2),
            *rng.uniform(1, 8, 3),
            *motor,
        ]
        slave.setReal([vr[n] for n in inputs], x)
        slave.doStep(currentCommunicationPoint=k * dt, communicationStepSize=dt)
        got = slave.getReal([vr[n] for n in outputs])
        r = ref.step(x[0:2], x[2:4], x[4:6], x[6:8], x[8:10], x[10:13], x[13:16])
        assert np.allclose(got, [*r.motor_command, *r.torque, *r.force_setpoint], rtol=1e-12, atol=1e-15)
        assert slave.getInteger([vr["faults"]])[0] == r.faults
    slave.terminate()
    slave.freeInstance()
    shutil.rmtree(unzip, ignore_errors=True)


def test_fmu_cli(tmp_path):
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "derive",
            "fmu",
            "--params",
            str(PARAMS / "paper.toml"),
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "triad_controller.fmu").exists() and (tmp_path / "triad_plant.fmu").exists()


def test_plant_fmu_validates_and_cosimulation_reproduces_the_harness(tmp_path):
    """Controller FMU + plant FMU connected in FMPy against the harness's compiled loop on the
    both-axes scenario (4 s, tuned gains): the same trajectory to 1e-9 rad, the same error."""
    from derive.targets.fmu import build_plant_fmu
    from validate.experiments import runner
    from validate.experiments.fmu_cosim import cosimulate
    from validate.experiments.scenarios import SCENARIOS

    tuned = runner.tuned_params_file(PARAMS / "paper.toml", {"kp": 3000.0, "ki": 0.0, "kd": 50.0}, tmp_path)
    p = load(tuned)
    ctrl = build_controller_fmu(p, tmp_path)
    plant = build_plant_fmu(p, tmp_path)
    assert validate_fmu(str(plant)) == []
    sc = SCENARIOS["both"]
    q, qd, qdd = (a[:4000] for a in sc.setpoints(p.control.rate))
    theta = cosimulate(ctrl, plant, q, qd, qdd, p.control.dt)
    sil = runner.run(sc, tuned, setpoints=(q, qd, qdd))
    assert np.max(np.abs(theta - sil.log.stack("theta", 2))) < 1e-9
    err = np.degrees(np.abs(q - theta))[1000:].max(axis=0)
    assert np.allclose(err, sil.metrics["max_abs_error_deg"], atol=1e-6)


def test_a_second_importer_libcosim_follows_the_harness(tmp_path):
    """The controller and plant FMUs of an auto-gains file co-simulated by libcosim (OSP, a C++ master with
    its own FMI loader, nothing shared with FMPy) on 4 s of `both`: within 1e-6 rad of the harness's
    compiled loop run with the one-period command delay that a Jacobi master implies."""
    from derive.synthesis.resolve import resolve
    from derive.targets.fmu import build_plant_fmu
    from validate.experiments import runner
    from validate.experiments.fmu_cosim import cosimulate_libcosim
    from validate.experiments.scenarios import SCENARIOS
    from validate.loop.plant import PlantConfig

    pf = PARAMS / "paper_auto.toml"
    p = resolve(load(pf))
    ctrl, plant = build_controller_fmu(p, tmp_path), build_plant_fmu(p, tmp_path)
    sc = SCENARIOS["both"]  # wound at rest, as the plant FMU starts
    q, qd, qdd = (a[:4000] for a in sc.setpoints(p.control.rate))
    theta = cosimulate_libcosim(ctrl, plant, q, qd, qdd, p.control.dt)
    delayed = runner.run(sc, pf, setpoints=(q, qd, qdd), plant=PlantConfig(p, command_delay=1))
    at_once = runner.run(sc, pf, setpoints=(q, qd, qdd))
    assert delayed.metrics["faults"] == 0
    assert np.max(np.abs(theta - delayed.log.stack("theta", 2))) < 1e-6
    assert np.max(np.abs(theta - at_once.log.stack("theta", 2))) > 1e-5  # the delay is what it models


def test_the_harness_compiles_none_of_the_sources_the_fmu_compiled(tmp_path, monkeypatch):
    """The controller FMU compiles the bundle's sources through derive/codegen/objects.py with the harness's
    flags: into an empty object cache, the FMU first, then the harness's bundle of the same file finds every
    object of its sources (a compiler that fails proves each one a hit)."""
    from derive.codegen import objects
    from validate.experiments.runner import bundle_for

    monkeypatch.setattr(objects, "BUILD", tmp_path / "clib")
    build_controller_fmu(load(PARAMS / "paper.toml"), tmp_path / "fmu")
    _, out = bundle_for(PARAMS / "paper.toml")

    def no_compiler(cmd, *args, **kwargs):
        raise AssertionError(f"compiled again: {' '.join(cmd)}")

    monkeypatch.setattr(objects.subprocess, "run", no_compiler)
    c = out / "c"
    for name in ("triad_model.c", "tsa_controller.c"):
        assert objects.compile_object(c / name, [c]).parent == tmp_path / "clib"
