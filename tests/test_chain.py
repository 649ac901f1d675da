"""The multi-segment arm (issue: Section V-F, Fig. 27): chain files, the chain model against two
independent computations (Euler-Lagrange by automatic differentiation, Pinocchio's algorithms on a
model built here from the same numbers), the one-segment chain against the single joint, the
segment API's torque offset (C against the Python reference), and the arm in closed loop."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

from derive.functions import build_functions
from derive.functions import chain as C
from derive.params import ParamsError, load
from derive.params.chain import load_chain, parse_chain
from derive.synthesis.resolve import resolve
from validate.loop.binding import CController
from validate.loop.reference import ReferenceController
from validate.loop.sil import load_python_model

from .conftest import PARAMS, ROOT


def _segments():
    """Three different segments, one with an off-axis centre of mass and a full inertia tensor."""
    a, b, c = (
        load(PARAMS / "mass_plus300.toml"),
        load(PARAMS / "mass_plus100.toml"),
        load(PARAMS / "paper.toml"),
    )
    f = dataclasses.replace(
        b.follower,
        com=(0.003, -0.002, 0.01),
        inertia=((3e-5, 1e-6, 2e-6), (1e-6, 4e-5, -1e-6), (2e-6, -1e-6, 2e-5)),
    )
    return [a, dataclasses.replace(b, follower=f), c], [0.06, 0.045]


@pytest.fixture(scope="module")
def chain3():
    segs, spacing = _segments()
    c = C.build_chain(segs, spacing)
    return segs, spacing, c, {s.name: s.function for s in C.build(c)}


def test_chain_file_errors_name_key_value_expectation(tmp_path):
    def bad(doc, key, expected):
        with pytest.raises(ParamsError) as err:
            parse_chain(doc, "arm.toml", PARAMS)
        msg = str(err.value)
        assert "\n" not in msg and msg.startswith(f"arm.toml: {key} = ") and expected in msg, msg

    ok = {"name": "a", "chain": {"segments": ["paper.toml", "paper.toml"], "spacing": [0.05]}}
    assert parse_chain(ok, "arm.toml", PARAMS).n == 2
    bad(
        {"name": "a", "chain": {"segments": ["paper.toml", "paper.toml"], "spacing": []}},
        "chain.spacing",
        "1 spacings",
    )
    bad({"name": "a", "chain": {"segments": [], "spacing": []}}, "chain.segments", "non-empty list")
    bad(
        {"name": "a", "chain": {"segments": ["nope.toml"], "spacing": []}},
        "chain.segments",
        "readable parameter file",
    )
    bad(
        {"name": "a", "chain": {"segments": ["paper.toml", "paper.toml"], "spacing": [-1.0]}},
        "chain.spacing",
        "non-negative",
    )
    bad(
        {"name": "a", "chain": {"segments": ["paper.toml"], "spacing": [], "twist": 1}},
        "chain.twist",
        "no such key",
    )
    assert parse_chain(ok, "arm.toml", PARAMS).primary_rate == 200.0  # the default
    assert parse_chain(ok, "arm.toml", PARAMS).primary_periods == 5  # paper.toml: 1 kHz
    for rate in (300, 0, -200, 2000, True, "200", float("nan")):
        bad(
            {"name": "a", "chain": {"segments": ["paper.toml"], "spacing": [], "primary_rate": rate}},
            "chain.primary_rate",
            "divides the segments' control.rate 1000 Hz",
        )
    fast = (PARAMS / "paper.toml").read_text().replace("rate = 1000", "rate = 2000")
    assert fast != (PARAMS / "paper.toml").read_text()
    (tmp_path / "fast.toml").write_text(fast)
    (tmp_path / "paper.toml").write_text((PARAMS / "paper.toml").read_text())
    with pytest.raises(ParamsError, match="one bus clock for all"):
        parse_chain(
            {"name": "a", "chain": {"segments": ["paper.toml", "fast.toml"], "spacing": [0.05]}},
            "arm.toml",
            tmp_path,
        )
    upside = PARAMS / "paper.toml"
    text = upside.read_text().replace("gravity = [0.0, 0.0, -9.81]", "gravity = [0.0, 0.0, 9.81]")
    assert text != upside.read_text()
    (tmp_path / "down.toml").write_text(text)
    with pytest.raises(ParamsError, match="one gravity for all"):
        parse_chain(
            {"name": "a", "chain": {"segments": ["paper.toml", "down.toml"], "spacing": [0.05]}},
            "arm.toml",
            tmp_path,
        )


def test_cli_bad_chain_file_exit_2_nothing_written(tmp_path):
    arm = tmp_path / "arm.toml"
    arm.write_text('name = "a"\n[chain]\nsegments = ["missing.toml"]\nspacing = []\n')
    out = tmp_path / "out"
    r = subprocess.run(
        [sys.executable, "-m", "derive", "chain", "--params", str(arm), "--out", str(out)],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "chain.segments" in r.stderr
    assert not out.exists()


def test_one_segment_chain_is_the_single_joint(rng):
    p = load(PARAMS / "mass_plus300.toml")
    c = C.build_chain([p], [])
    fns = {s.name: s.function for s in C.build(c)}
    single = {s.name: s.function for s in build_functions(p)}
    for _ in range(20):
        q, qd, qdd, f = (
            rng.uniform(-0.3, 0.3, 2),
            rng.normal(0, 1, 2),
            rng.normal(0, 3, 2),
            rng.uniform(1, 6, 3),
        )
        np.testing.assert_allclose(
            fns["chain_inverse_dynamics"](q, qd, qdd),
            single["triad_inverse_dynamics"](q, qd, qdd),
            rtol=1e-12,
            atol=1e-15,
        )
        np.testing.assert_allclose(
            fns["chain_forward_dynamics"](q, qd, f),
            single["triad_forward_dynamics"](q, qd, f),
            rtol=1e-10,
            atol=1e-12,
        )
        np.testing.assert_allclose(
            fns["chain_mass_matrix"](q), single["triad_mass"](q), rtol=1e-12, atol=1e-18
        )
        np.testing.assert_allclose(fns["chain_string_lengths"](q), single["triad_lambda"](q), rtol=1e-14)


def test_newton_euler_matches_euler_lagrange(chain3, rng):
    """The generated inverse dynamics (recursive Newton-Euler) against M qdd + b, b from Euler-Lagrange
    by CasADi's automatic differentiation of the kinetic and potential energy."""
    segs, spacing, c, fns = chain3
    b = ca.Function("b", [c.q, c.qd], [C.lagrangian_bias(segs, spacing, c.q, c.qd)])
    for _ in range(20):
        q, qd, qdd = rng.uniform(-0.4, 0.4, 6), rng.normal(0, 1, 6), rng.normal(0, 3, 6)
        M = np.array(fns["chain_mass_matrix"](q))
        assert np.allclose(M, M.T) and np.all(np.linalg.eigvalsh(M) > 0)
        want = M @ qdd + np.array(b(q, qd)).ravel()
        got = np.array(fns["chain_inverse_dynamics"](q, qd, qdd)).ravel()
        np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-12 * np.abs(want).max())


def _pinocchio_model(segs, spacing):
    """The arm built in Pinocchio from the parameter files' numbers alone (not from our exports)."""
    pin = pytest.importorskip("pinocchio")
    model = pin.Model()
    model.gravity = pin.Motion(np.array(segs[0].follower.gravity), np.zeros(3))
    parent, offset = 0, np.zeros(3)
    for k, s in enumerate(segs):
        g = s.geometry
        roll = model.addJoint(
            parent, pin.JointModelRY(), pin.SE3(np.eye(3), offset + [0, 0, g.l1]), f"roll{k}"
        )
        pitch = model.addJoint(roll, pin.JointModelRX(), pin.SE3.Identity(), f"pitch{k}")
        f = s.follower
        model.appendBodyToJoint(
            pitch,
            pin.Inertia(f.mass, np.array([0, 0, g.l2]) + np.array(f.com), np.array(f.inertia)),
            pin.SE3.Identity(),
        )
        parent = pitch
        offset = np.array([0.0, 0.0, g.l2 + (spacing[k] if k < len(spacing) else 0.0)])
    tip = model.addFrame(
        pin.Frame(
            "tip",
            parent,
            0,
            pin.SE3(np.eye(3), np.array([0, 0, segs[-1].geometry.l2])),
            pin.FrameType.OP_FRAME,
        )
    )
    return pin, model, tip


def test_chain_model_matches_pinocchio(chain3, rng):
    segs, spacing, c, fns = chain3
    pin, model, tip = _pinocchio_model(segs, spacing)
    data = model.createData()
    for _ in range(20):
        q, qd, qdd = rng.uniform(-0.4, 0.4, 6), rng.normal(0, 1, 6), rng.normal(0, 3, 6)
        f = rng.uniform(1, 6, 9)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(fns["chain_mass_matrix"](q), M, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(
            np.array(fns["chain_inverse_dynamics"](q, qd, qdd)).ravel(),
            pin.rnea(model, data, q, qd, qdd),
            rtol=1e-9,
            atol=1e-12,
        )
        tau = np.array(ca.Function("t", [c.q, c.force], [c.tau_strings])(q, f)).ravel()
        np.testing.assert_allclose(
            np.array(fns["chain_forward_dynamics"](q, qd, f)).ravel(),
            pin.aba(model, data, q, qd, tau),
            rtol=1e-8,
            atol=1e-9,
        )
        pin.framesForwardKinematics(model, data, q)
        np.testing.assert_allclose(
            np.array(fns["chain_tip"](q)).ravel(), data.oMf[tip].translation, atol=1e-14
        )
        pin.computeJointJacobians(model, data, q)
        J = pin.getFrameJacobian(model, data, tip, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
        np.testing.assert_allclose(fns["chain_tip_jacobian"](q), J, atol=1e-12)


def test_torque_offset_c_matches_reference_and_refuses_nonfinite(rng):
    from .test_controller import _args, assert_outputs_close, healthy_run

    p = resolve(load(PARAMS / "paper_auto.toml"))
    gen = ROOT / "generated"
    c, ref = CController(gen / "c"), ReferenceController(p, load_python_model(gen))
    compared = 0
    for _ in range(20):
        c.init()
        ref.init()
        offset = rng.normal(0, 0.01, 2)
        assert c.set_torque_offset(offset) == ref.set_torque_offset(offset) == 0
        for x in healthy_run(rng, 40):
            a, b = c.step(*_args(x)), ref.step(*_args(x))
            assert a.faults == b.faults
            if a.faults:
                continue
            assert_outputs_close(a, b)
            compared += 1
    assert compared > 500
    # the offset reaches C2's torque one for one, and a NaN is refused (the previous offset stays)
    x = dict(
        q=[0.01, -0.01],
        qd=[0.0, 0.0],
        qdd=[0.0, 0.0],
        theta=[0.0, 0.0],
        theta_dot=[0.0, 0.0],
        force=[3.0, 3.0, 3.0],
        motor_angle=[78.0, 78.0, 78.0],
    )  # wound: the cascade runs at once
    c.init()
    c.step(*_args(x))  # the pretension ends here (the offset would move its targets)
    assert c.pretensioned()
    assert c.set_torque_offset([0.01, -0.02]) == 0
    assert c.set_torque_offset([float("nan"), 0.0]) == -1
    second = c.step(*_args(x)).torque
    c.init()
    c.step(*_args(x))
    np.testing.assert_allclose(second - c.step(*_args(x)).torque, [0.01, -0.02], rtol=1e-9)


def test_default_arm_tracks_its_tip_circle_and_coupling_matters():
    """Issue goals on the default arm (the full 16 s run, about 2 x 50 ms of simulation)."""
    from validate.experiments import chain

    m = chain.study(ROOT / "params" / "arm3.toml", figures=False)
    assert not any(m["faults"])
    assert m["tip_max_error_mm"] <= 1.0 and m["joint_max_error_deg"] <= 0.5
    assert m["without_coupling_tip_max_error_mm"] >= 5 * m["tip_max_error_mm"]


def test_segment_bundles_and_primary_link_into_one_image(tmp_path):
    """Every segment bundle (prefix segk) and the primary controller compile under the strict flags and link
    into one program (no symbol collides), which steps all of them once."""
    from derive.codegen.toolchain import STRICT
    from validate.experiments.chain import chain_outputs

    _, out = chain_outputs(ROOT / "params" / "arm3.toml")
    segs = sorted(out.glob("segment_*"))
    main = tmp_path / "main.c"
    inc = "".join(f'#include "seg{k + 1}_controller.h"\n' for k in range(len(segs)))
    body = "".join(
        f"    {{ static seg{k + 1}_controller c; seg{k + 1}_controller_init(&c); }}\n"
        for k in range(len(segs))
    )
    main.write_text(
        f'#include "arm_primary.h"\n{inc}int main(void) {{\n    static arm_primary a;\n'
        f"    arm_tip_setpoint sp = {{{{0, 0, 0.2454}}, {{0, 0, 0}}, {{0, 0, 0}}}};\n"
        f"    arm_bus_message msg[ARM_N_SEGMENTS];\n    arm_primary_init(&a);\n"
        f"    arm_primary_step_tip(&a, &sp, msg);\n{body}    return msg[0].segment == 1 ? 0 : 1;\n}}\n"
    )
    sources = [main, out / "primary" / "arm_primary.c", out / "primary" / "arm_model.c"]
    includes = ["-I", str(out / "primary")]
    for d in segs:
        sources += sorted((d / "c").glob("*.c"))
        includes += ["-I", str(d / "c")]
    exe = tmp_path / "arm"
    r = subprocess.run(
        ["gcc", *STRICT, *includes, *map(str, sources), "-lm", "-o", str(exe)], capture_output=True, text=True
    )
    assert r.returncode == 0, r.stderr
    assert subprocess.run([str(exe)]).returncode == 0


def test_segments_follow_the_primarys_path_between_its_messages(tmp_path):
    """The primary at chain.primary_rate (200 Hz), the segments at 1 kHz: arm_bus_setpoint after 0 periods is
    the message itself, after ARM_SEGMENT_PERIODS it is the next message's q (the segment's setpoint is
    continuous), q̇ and q̈ are held; one message per primary step (its sequence)."""
    from derive.codegen.toolchain import STRICT
    from validate.experiments.chain import chain_outputs

    chain, out = chain_outputs(ROOT / "params" / "arm3.toml")
    assert chain.primary_periods == 5
    main = tmp_path / "bus.c"
    main.write_text(r"""#include <math.h>
#include <stdio.h>
#include "arm_primary.h"
int main(void) {
    static arm_primary a;
    arm_bus_message m0[ARM_N_SEGMENTS], m1[ARM_N_SEGMENTS];
    arm_tip_setpoint sp = {{0.0, 0.0, 0.2454}, {0.01, -0.02, 0.0}, {0.0, 0.0, 0.0}};
    double jump = 0.0, first = 0.0, held = 0.0, moved = 0.0;
    int k, i, j;
    arm_primary_init(&a);
    arm_primary_step_tip(&a, &sp, m0);
    for (k = 0; k < 40; ++k) {
        for (i = 0; i < 3; ++i) sp.p[i] += ARM_DT * sp.pd[i];
        arm_primary_step_tip(&a, &sp, m1);
        for (j = 0; j < ARM_N_SEGMENTS; ++j) {
            arm_real q[2], qd[2], qdd[2];
            arm_bus_setpoint(&m0[j], 0u, q, qd, qdd);
            for (i = 0; i < 2; ++i) first = fmax(first, fabs(q[i] - (arm_real)m0[j].q[i]));
            arm_bus_setpoint(&m0[j], ARM_SEGMENT_PERIODS, q, qd, qdd);
            for (i = 0; i < 2; ++i) {
                jump = fmax(jump, fabs(q[i] - (arm_real)m1[j].q[i]));
                moved = fmax(moved, fabs((arm_real)m1[j].q[i] - (arm_real)m0[j].q[i]));
                held = fmax(held, fabs(qd[i] - (arm_real)m0[j].qd[i])
                                  + fabs(qdd[i] - (arm_real)m0[j].qdd[i]));
            }
        }
        if (m1[0].sequence != (uint16_t)(m0[0].sequence + 1u)) return 2;
        for (j = 0; j < ARM_N_SEGMENTS; ++j) m0[j] = m1[j];
    }
    printf("%d %g %g %g %g %g %g\n", (int)ARM_SEGMENT_PERIODS, (double)ARM_RATE, (double)ARM_SEGMENT_RATE,
           first, jump, held, moved);
    return 0;
}
""")
    exe = tmp_path / "bus"
    r = subprocess.run(
        [
            "gcc",
            *STRICT,
            "-I",
            str(out / "primary"),
            str(main),
            str(out / "primary" / "arm_primary.c"),
            str(out / "primary" / "arm_model.c"),
            "-lm",
            "-o",
            str(exe),
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    r = subprocess.run([str(exe)], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout
    periods, rate, segment_rate, first, jump, held, moved = r.stdout.split()
    assert (int(periods), float(rate), float(segment_rate)) == (5, 200.0, 1000.0)
    assert float(first) == 0.0 and float(held) == 0.0
    assert float(moved) > 1e-4  # rad per message: the path moves
    assert float(jump) < 1e-6  # rad: the float message's rounding


def test_the_arms_fastest_mode_of_one_segment_is_the_single_joints():
    """chain_fastest_mode on a one-segment chain (its string-length Jacobian and mass matrix) equals the
    generalized eigenvalue problem on the single joint's own derivation (triad_jacobian, triad_mass)."""
    import scipy.linalg

    from derive.model.plant_numbers import chain_fastest_mode, motor_string_mode

    p = load(PARAMS / "mass_plus100.toml")
    c = C.build_chain([p], [])
    fns = {s.name: s.function for s in C.build(c)}
    q = ca.SX.sym("q", 2)
    jl = np.array(
        ca.Function("chain_string_jacobian", [q], [ca.jacobian(fns["chain_string_lengths"](q), q)])([0, 0])
    )
    w = chain_fastest_mode([p], jl, np.array(fns["chain_mass_matrix"]([0, 0])))
    single = {s.name: s.function for s in build_functions(p)}
    J = np.array(single["triad_jacobian"]([0, 0]))  # 2 x 3: tau = -J f
    D = np.array(single["triad_mass"]([0, 0]))
    w_joint = np.sqrt(scipy.linalg.eigh(p.string.stiffness * J @ J.T, D, eigvals_only=True).max())
    assert w == pytest.approx(max(w_joint, motor_string_mode(p)), rel=1e-9)
    assert w_joint > motor_string_mode(p)  # the check reaches the joint's mode


def test_the_arms_plant_step_changes_no_goal_figure():
    """The chain plant at its chosen step (one per 1 kHz period on the default arm: h w = 0.1) against four
    times finer: the tip's max and rms errors within 1 %, the joints' max within 3 %."""
    from validate.experiments import chain

    a = chain.run(ROOT / "params" / "arm3.toml")
    b = chain.run(ROOT / "params" / "arm3.toml", substeps=4 * a.metrics["substeps"])
    assert a.metrics["substeps"] == 1 and not any(a.metrics["faults"]) and not any(b.metrics["faults"])
    for key, rel in (("tip_max_error_mm", 0.01), ("tip_rms_error_mm", 0.01), ("joint_max_error_deg", 0.03)):
        assert a.metrics[key] == pytest.approx(b.metrics[key], rel=rel), key


def _chain_file(tmp_path):
    """A 3-segment arm with different segments (one off-centre, full inertia) as a chain file."""
    import shutil

    shutil.copy(PARAMS / "mass_plus300.toml", tmp_path / "a.toml")
    text = (PARAMS / "mass_plus100.toml").read_text()
    text = text.replace("com = [0.0, 0.0, 0.05]", "com = [0.003, -0.002, 0.01]")
    (tmp_path / "b.toml").write_text(text)
    shutil.copy(PARAMS / "paper.toml", tmp_path / "c.toml")
    arm = tmp_path / "arm.toml"
    arm.write_text(
        'name = "armx"\n[chain]\nsegments = ["a.toml", "b.toml", "c.toml"]\nspacing = [0.06, 0.045]\n'
    )
    return arm


def test_chain_exports_agree_with_the_chain_model_in_mujoco_and_pinocchio(tmp_path, rng):
    """`derive mjcf` / `derive urdf` on a chain file: MuJoCo and Pinocchio load the nested arm and agree with
    the generated chain model to 1e-9 relative (mass matrix, bias, tendon lengths = Lambda, forward dynamics
    under tensions, tip)."""
    import mujoco

    pin = pytest.importorskip("pinocchio")
    arm = _chain_file(tmp_path)
    for fmt in ("mjcf", "urdf"):
        r = subprocess.run(
            [sys.executable, "-m", "derive", fmt, "--params", str(arm), "--out", str(tmp_path / "x")],
            capture_output=True,
            text=True,
            cwd=ROOT,
        )
        assert r.returncode == 0, r.stderr
    chain = load_chain(arm)
    c = C.build_chain(list(chain.segments), list(chain.spacing))
    fns = {s.name: s.function for s in C.build(c)}
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "x" / "armx.xml"))
    data = mujoco.MjData(model)
    pm = pin.buildModelFromUrdf(str(tmp_path / "x" / "armx.urdf"))
    pm.gravity.linear = np.array(chain.gravity)
    pd = pm.createData()
    tip_frame = pm.getFrameId("tip")
    assert model.nv == pm.nv == 6 and model.ntendon == 9

    def close(a, b, what):
        a, b = np.asarray(a, float).ravel(), np.asarray(b, float).ravel()
        assert np.max(np.abs(a - b)) <= 1e-9 * np.max(np.abs(b)) + 1e-15, (what, a, b)

    for _ in range(15):
        q, qd, f = rng.uniform(-0.4, 0.4, 6), rng.normal(0, 1, 6), rng.uniform(1, 6, 9)
        data.qpos[:], data.qvel[:], data.ctrl[:] = q, qd, f
        mujoco.mj_forward(model, data)
        M = np.zeros((6, 6))
        mujoco.mj_fullM(model, data, M)
        close(M, fns["chain_mass_matrix"](q), "MuJoCo M")
        close(data.qfrc_bias, fns["chain_inverse_dynamics"](q, qd, np.zeros(6)), "MuJoCo bias")
        close(data.ten_length, fns["chain_string_lengths"](q), "MuJoCo tendon lengths")
        close(data.qacc, fns["chain_forward_dynamics"](q, qd, f), "MuJoCo forward dynamics")
        close(data.site("tip").xpos, fns["chain_tip"](q), "MuJoCo tip")
        Mp = pin.crba(pm, pd, q)
        close(np.triu(Mp) + np.triu(Mp, 1).T, fns["chain_mass_matrix"](q), "Pinocchio M")
        close(
            pin.rnea(pm, pd, q, qd, np.zeros(6)),
            fns["chain_inverse_dynamics"](q, qd, np.zeros(6)),
            "Pinocchio RNEA",
        )
        pin.framesForwardKinematics(pm, pd, q)
        close(pd.oMf[tip_frame].translation, fns["chain_tip"](q), "Pinocchio tip")


def test_arm_on_mujoco_is_the_arm_on_the_generated_plant():
    """validate chain --plant mujoco: the same bundles and primary with MuJoCo computing the arm (its MJCF
    export's bodies and tendon lengths) give the same run as the generated chain plant."""
    from validate.experiments import chain

    a = chain.run(ROOT / "params" / "arm3.toml", engine="compiled")
    b = chain.run(ROOT / "params" / "arm3.toml", engine="mujoco")
    assert b.metrics["plant_engine"] == "mujoco" and not any(b.metrics["faults"])
    cols = [c for c in a.columns if c.startswith("q_") and not c.startswith("q_sp")]
    diff = max(float(np.max(np.abs(a[c] - b[c]))) for c in cols)
    assert diff < 1e-8  # rad, over the 16 s run
    assert abs(a.metrics["tip_max_error_mm"] - b.metrics["tip_max_error_mm"]) < 0.05


def test_float_arm_cross_compiles_warning_free_for_the_cortex_m4(tmp_path):
    """The float build of the default arm (every segment bundle and the primary) under the strict flags and
    arm-none-eabi-gcc's Cortex-M4F options."""
    from derive.codegen.toolchain import ARM, ARM_CC, STRICT
    from derive.targets.chain import generate_chain

    out = tmp_path / "arm"
    generate_chain(load_chain(ROOT / "params" / "arm3.toml"), out, "float")
    units = [(out / "primary", f) for f in ("arm_primary.c", "arm_model.c")]
    for d in sorted(out.glob("segment_*")):
        units += [(d / "c", f.name) for f in sorted((d / "c").glob("*.c"))]
    for folder, name in units:
        r = subprocess.run(
            [ARM_CC, *ARM, *STRICT, "-c", name, "-o", str(tmp_path / (name + ".o"))],
            cwd=folder,
            capture_output=True,
            text=True,
        )
        assert r.returncode == 0 and not r.stderr, (name, r.stderr)


def test_lumped_bodies_load_as_parameter_files(tmp_path):
    """The lumped body of every segment of an arm of 210, 150 and 90 g followers is a valid follower: the
    sums leave a rounding residue (a com of 2.8e-17 m at the tip) that the loader refuses, so it must be 0."""
    from derive.params import dump_params, parse
    from derive.targets.chain import lumped_bodies

    from .conftest import variant_doc

    names = []
    for grams in (210, 150, 90):
        (tmp_path / f"seg{grams}.toml").write_text(
            dump_params(variant_doc(**{"follower.mass": grams / 1000}))
        )
        names.append(f"seg{grams}.toml")
    chain = parse_chain(
        {"name": "a", "chain": {"segments": names, "spacing": [0.06, 0.06]}}, "arm.toml", tmp_path
    )
    for k, lump in enumerate(lumped_bodies(chain)):
        assert all(v == 0.0 or abs(v) >= 1e-12 for v in lump.com), lump.com
        doc = {
            **chain.segments[k].raw,
            "follower": {
                **chain.segments[k].raw["follower"],
                "mass": lump.mass,
                "com": list(lump.com),
                "inertia": [list(r) for r in lump.inertia],
            },
        }
        parse(doc, "lumped")


def test_lumped_bodies_are_the_distal_followers_about_each_follower_frame(tmp_path):
    """lumped_bodies() against plain NumPy: each follower's centre of mass placed along the straight arm
    (base, l1 to the pivot, l2 to the follower frame, spacing to the next base), then for segment k the
    total mass, the first moment about F_k's origin and the inertia about that origin of followers k..n
    (parallel axis about the origin, not about the centre of mass the lump reports)."""
    from derive.params import dump_params
    from derive.targets.chain import lumped_bodies

    from .conftest import GEOMETRIES, variant_doc

    files = [
        variant_doc(**{"follower.mass": 0.21}),
        variant_doc(
            **{
                **GEOMETRIES["offset"],
                "follower.mass": 0.15,
                "follower.com": [0.003, -0.002, 0.02],
                "follower.inertia": [[3e-5, 1e-6, 2e-6], [1e-6, 4e-5, -1e-6], [2e-6, -1e-6, 2e-5]],
            }
        ),
        variant_doc(**{"follower.mass": 0.09, "follower.com": [0.0, 0.001, 0.015]}),
    ]
    spacing = [0.06, 0.045]
    for i, doc in enumerate(files):
        (tmp_path / f"s{i}.toml").write_text(dump_params(doc))
    chain = parse_chain(
        {"name": "a", "chain": {"segments": [f"s{i}.toml" for i in range(3)], "spacing": spacing}},
        "arm.toml",
        tmp_path,
    )
    origin, com = [], []
    base = np.zeros(3)
    for i, doc in enumerate(files):
        o = base + np.array([0.0, 0.0, doc["geometry"]["l1"] + doc["geometry"]["l2"]])
        origin.append(o)
        com.append(o + np.array(doc["follower"]["com"], float))
        base = o + np.array([0.0, 0.0, spacing[i] if i < 2 else 0.0])
    lumps = lumped_bodies(chain)
    assert len(lumps) == 3
    for k, lump in enumerate(lumps):
        masses = [files[j]["follower"]["mass"] for j in range(k, 3)]
        first = sum(m * (com[j] - origin[k]) for m, j in zip(masses, range(k, 3), strict=False))
        about = np.zeros((3, 3))
        for m, j in zip(masses, range(k, 3), strict=False):
            d = com[j] - origin[k]
            about += np.array(files[j]["follower"]["inertia"], float) + m * (
                d @ d * np.eye(3) - np.outer(d, d)
            )
        c = np.array(lump.com)
        assert lump.mass == pytest.approx(sum(masses), rel=1e-12)
        np.testing.assert_allclose(lump.mass * c, first, rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(
            np.array(lump.inertia) + lump.mass * (c @ c * np.eye(3) - np.outer(c, c)),
            about,
            rtol=1e-9,
            atol=1e-15,
        )


def test_an_arm_mounted_off_vertical_starts_held_and_tracks(tmp_path):
    """Gravity 30 deg from the arm's axis (an arm on a tilted base): each segment's strings start at the
    tensions that hold its lumped load at q = 0, the allocation at the chain's static torque on that joint
    (validate/loop/chain.py, ChainLoop.reset). Wound to f_min instead, as for the upright arm, this arm fell
    within 0.25 s and every segment faulted. Two paper segments, the short run."""
    import math
    import tomllib

    from derive.params import dump_params, patched
    from validate.experiments.chain import SETTLE, run

    t = math.radians(30.0)
    doc = patched(
        tomllib.loads((PARAMS / "paper.toml").read_text()),
        {"name": "paper_tilted", "follower.gravity": [0.0, 9.81 * math.sin(t), -9.81 * math.cos(t)]},
    )
    (tmp_path / "seg.toml").write_text(dump_params(doc))
    (tmp_path / "arm.toml").write_text(
        'name = "tilted2"\n[chain]\nsegments = ["seg.toml", "seg.toml"]\nspacing = [0.06]\n'
    )
    r = run(tmp_path / "arm.toml", short=True)
    assert not any(r.metrics["faults"]), r.metrics
    q = r.log[:, [r.columns.index(c) for c in r.columns if c.startswith("q_") and not c.startswith("q_sp")]]
    assert np.degrees(np.abs(q[r.log[:, 0] < SETTLE]).max()) < 0.05  # at rest while the setpoint is
    assert r.metrics["joint_max_error_deg"] <= 0.5
