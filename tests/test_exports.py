"""Exports that other tools accept (issue 28, item 7): MuJoCo's own URDF compiler loads the exported
URDFs (single joint and arm) and agrees with the MJCF of the same file (mass matrix, joint ranges);
the MJCF actuators pull only, up to f_max; the URDF effort and velocity limits are the parameter
file's, recomputed here from the generated model's J_Lambda and eq. 1 / eq. 7 in NumPy; `fmpy compile`
rebuilds both FMUs from their listed SourceFiles and the rebuilt ones validate and run as built."""

from __future__ import annotations

import itertools
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest

from derive.functions import build_functions
from derive.params import load
from derive.params.chain import load_chain
from derive.targets.engines import write_chain_mjcf, write_chain_urdf, write_mjcf, write_urdf

from .conftest import PARAMS, ROOT

mujoco = pytest.importorskip("mujoco")
fmpy = pytest.importorskip("fmpy")

RTOL = 1e-9
FILES = {
    "paper_auto": PARAMS / "paper_auto.toml",
    "lateral_com": ROOT / "tests" / "fixtures" / "zoo" / "lateral_com.toml",
}
ANGLES = [(0.0, 0.0), (0.3, -0.2), (-0.5, 0.6), (0.7, 0.7), (-0.78, 0.1)]


@pytest.fixture(scope="module", params=list(FILES))
def export(request, tmp_path_factory):
    """(params, generated model functions, MJCF path, URDF path) of one parameter file."""
    p = load(FILES[request.param])
    out = tmp_path_factory.mktemp(request.param)
    fns = {s.name: s.function for s in build_functions(p)}
    return p, fns, write_mjcf(p, out), write_urdf(p, out)


def _mass_matrix(m, q) -> np.ndarray:
    d = mujoco.MjData(m)
    d.qpos[:] = q
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    return M


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def _rest_transmission(p, fns) -> np.ndarray:
    """h at the wound rest state in NumPy: theta = 0, every string at f_min (eq. 1 inverted, eq. 7)."""
    lam = np.array(fns["triad_lambda"]([0.0, 0.0]), float).ravel()
    lu, rs = p.string.unwound_length, p.string.radius
    ls = lam - p.string.f_min / p.string.stiffness
    theta_s = np.sqrt(lu**2 - ls**2) / rs
    return theta_s * rs**2 / np.sqrt(lu**2 - (theta_s * rs) ** 2)


def _f_max(p, fns) -> np.ndarray:
    return p.motor.stall_torque / _rest_transmission(p, fns)


def _expected_limits(p, fns) -> tuple[list[float], list[float]]:
    """(effort, velocity) of roll and pitch. effort: the largest |torque| on the joint over the corners
    of the pull-only box [0, f_max]^3 (the extremes of a linear map), through the generated J_Lambda at
    theta = 0; velocity: the largest rate of the joint alone at which no string needs more than omega_s."""
    J = np.array(fns["triad_jacobian"]([0.0, 0.0]), float)  # 2 x 3: d lambda_n / d theta_i
    f_max, h = _f_max(p, fns), _rest_transmission(p, fns)
    corners = [np.array(c) * f_max for c in itertools.product((0.0, 1.0), repeat=3)]
    effort = [max(abs(J[i] @ f) for f in corners) for i in range(2)]
    rate = [p.motor.max_velocity * np.min(h[J[i] != 0] / np.abs(J[i][J[i] != 0])) for i in range(2)]
    for i in range(2):  # the fastest string's motor at omega_s
        assert np.max(np.abs(J[i]) * rate[i] / h) == pytest.approx(p.motor.max_velocity, rel=1e-12)
    return effort, rate


def test_mujoco_loads_the_urdf_with_the_mjcf_mass_matrix(export):
    """MuJoCo's URDF compiler accepts the URDF (the cross has an inertial) and its mass matrix equals
    the MJCF's to 1e-9 relative at several angles: the cross's 1e-14 kg m^2 is below the tolerance."""
    p, _, xml, urdf = export
    mu, mx = mujoco.MjModel.from_xml_path(str(urdf)), mujoco.MjModel.from_xml_path(str(xml))
    assert (mu.nq, mu.nv) == (mx.nq, mx.nv) == (2, 2)
    assert mu.body("roll_link").mass[0] > 0 and np.all(mu.body("roll_link").inertia > 0)
    rels = [_rel(_mass_matrix(mu, q), _mass_matrix(mx, q)) for q in ANGLES]
    print(p.name, "URDF vs MJCF mass matrix, relative:", ", ".join(f"{r:.3g}" for r in rels))
    assert max(rels) <= RTOL


def test_joint_ranges_are_the_limits_in_both(export):
    p, _, xml, urdf = export
    a = p.limits.joint_angle
    for m in (mujoco.MjModel.from_xml_path(str(urdf)), mujoco.MjModel.from_xml_path(str(xml))):
        assert list(m.jnt_limited) == [1, 1]
        assert np.array_equal(m.jnt_range, [[-a, a], [-a, a]])


def test_mjcf_actuators_pull_only_up_to_f_max(export):
    """ctrlrange = forcerange = [0, f_max], f_max = tau_s / h at the wound rest state; MuJoCo then turns
    a push into no force and clamps a tension beyond f_max."""
    p, fns, xml, _ = export
    m = mujoco.MjModel.from_xml_path(str(xml))
    f_max = _f_max(p, fns)
    assert m.nu == 3 and np.all(m.actuator_ctrllimited == 1) and np.all(m.actuator_forcelimited == 1)
    for rng_ in (m.actuator_ctrlrange, m.actuator_forcerange):
        assert np.all(rng_[:, 0] == 0.0)
        np.testing.assert_allclose(rng_[:, 1], f_max, rtol=1e-12)
    d = mujoco.MjData(m)
    d.ctrl[:] = [-5.0, 0.5 * f_max[1], 10.0 * f_max[2]]
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(d.actuator_force, [0.0, 0.5 * f_max[1], f_max[2]], rtol=1e-12)


def test_urdf_effort_and_velocity_from_the_parameter_file(export):
    """URDF effort and velocity of each joint: the values of _expected_limits, recomputed in NumPy."""
    p, fns, _, urdf = export
    effort, rate = _expected_limits(p, fns)
    limits = {j.get("name"): j.find("limit") for j in ET.parse(urdf).getroot().iter("joint")}
    for i, name in enumerate(("roll", "pitch")):
        lim = limits[name]
        print(
            p.name,
            name,
            f"effort {float(lim.get('effort')):.6g} N m (expected {effort[i]:.6g}), velocity "
            f"{float(lim.get('velocity')):.6g} rad/s (expected {rate[i]:.6g})",
        )
        assert float(lim.get("effort")) == pytest.approx(effort[i], rel=1e-12)
        assert float(lim.get("velocity")) == pytest.approx(rate[i], rel=1e-12)
        assert float(lim.get("upper")) == -float(lim.get("lower")) == p.limits.joint_angle


def test_arm_urdf_loads_in_mujoco_and_agrees_with_its_mjcf(tmp_path, rng):
    """The arm's URDF (params/arm3.toml): MuJoCo loads it, mass matrices equal the MJCF's to 1e-9
    relative, the same joint ranges (each segment's limits.joint_angle), pull-only actuators."""
    chain = load_chain(PARAMS / "arm3.toml")
    mu = mujoco.MjModel.from_xml_path(str(write_chain_urdf(chain, tmp_path)))
    mx = mujoco.MjModel.from_xml_path(str(write_chain_mjcf(chain, tmp_path)))
    n = len(chain.segments)
    assert mu.nv == mx.nv == 2 * n
    rels = [_rel(_mass_matrix(mu, q), _mass_matrix(mx, q)) for q in rng.uniform(-0.7, 0.7, (5, 2 * n))]
    print("arm3 URDF vs MJCF mass matrix, relative:", ", ".join(f"{r:.3g}" for r in rels))
    assert max(rels) <= RTOL
    a = np.repeat([s.limits.joint_angle for s in chain.segments], 2)
    for m in (mu, mx):
        assert np.all(m.jnt_limited == 1) and np.array_equal(m.jnt_range, np.stack([-a, a], axis=1))
    assert np.all(mx.actuator_ctrlrange[:, 0] == 0) and np.all(mx.actuator_forcerange[:, 0] == 0)
    assert np.all(mx.actuator_ctrlrange[:, 1] > 0)


@pytest.mark.parametrize("name", ["paper_auto"])  # one file: the rebuild is FMPy's, the same for every joint
def test_fmpy_compile_rebuilds_both_fmus_and_they_validate(name, tmp_path):
    """`fmpy compile` rebuilds each FMU's binary from the SourceFiles of its modelDescription.xml;
    the rebuilt FMU passes `fmpy validate` and simulates as the one `derive fmu` built."""
    from fmpy import read_model_description, simulate_fmu
    from fmpy.validation import validate_fmu

    out = tmp_path / "fmu"
    proc = subprocess.run(
        [sys.executable, "-m", "derive", "fmu", "--params", str(FILES[name]), "--out", str(out)],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stderr
    for model in ("triad_controller", "triad_plant"):
        built = out / f"{model}.fmu"
        rebuilt = tmp_path / f"rebuilt_{model}.fmu"
        md = read_model_description(str(built))
        with zipfile.ZipFile(built) as z, zipfile.ZipFile(rebuilt, "w") as w:  # the FMU without its binary
            sources = sorted(
                n.removeprefix("sources/")
                for n in z.namelist()
                if n.startswith("sources/") and n.endswith(".c")
            )
            for item in z.infolist():
                if not item.filename.startswith("binaries/"):
                    w.writestr(item, z.read(item.filename))
        assert sorted(md.buildConfigurations[0].sourceFileSets[0].sourceFiles) == sources and sources
        proc = subprocess.run(
            [sys.executable, "-m", "fmpy", "compile", str(rebuilt)], capture_output=True, text=True
        )
        assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
        with zipfile.ZipFile(rebuilt) as z:
            assert f"binaries/linux64/{model}.so" in z.namelist()  # fmpy built it from the sources alone
        problems = validate_fmu(str(rebuilt))
        print(name, model, "fmpy validate:", problems or "no problems")
        assert problems == []
        proc = subprocess.run(
            [sys.executable, "-m", "fmpy", "validate", str(rebuilt)], capture_output=True, text=True
        )
        assert proc.returncode == 0 and "No problems found" in proc.stdout, proc.stdout + proc.stderr
        a, b = (
            simulate_fmu(str(f), stop_time=0.05, output_interval=float(md.defaultExperiment.stepSize))
            for f in (built, rebuilt)
        )
        assert any(np.any(a[c] != 0) for c in a.dtype.names if c != "time")  # the unit computed something
        for col in a.dtype.names:
            np.testing.assert_allclose(b[col], a[col], rtol=1e-9, atol=1e-12, err_msg=f"{model} {col}")


def test_docs_quote_the_paper_export_limits():
    """docs/exports.md quotes f_max, effort and velocity of params/paper.toml: recomputed
    here as in the tests above, they must be the figures it prints."""
    p = load(PARAMS / "paper.toml")
    fns = {s.name: s.function for s in build_functions(p)}
    effort, rate = _expected_limits(p, fns)
    f_max = _f_max(p, fns)
    text = " ".join((ROOT / "docs" / "exports.md").read_text().split())
    assert f"τₛ / h₀ (eq. 13 with the stall torque; {f_max[0]:.3g} N for the paper)" in text
    assert f"(paper: roll {effort[0]:.3f}, pitch {effort[1]:.3f} N m)" in text
    assert f"(paper: {rate[0]:.3g}, {rate[1]:.3g} rad/s)" in text
