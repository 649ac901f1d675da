"""The generated controller bundle: C against the Python reference, each layer
against hand-checkable cases, every fault bit, and hostile inputs."""

from __future__ import annotations

import math
import shutil
import subprocess

import numpy as np
import pytest

from derive.codegen.config import CodegenConfig
from derive.generate import generate
from derive.model.control_law import deadband
from derive.params import load
from derive.synthesis.resolve import resolve
from validate.loop import clib
from validate.loop.binding import CController
from validate.loop.reference import ReferenceController

from .conftest import PARAMS, ROOT

GEN = ROOT / "generated"
# generated/ is the bundle of paper_auto.toml (the paper's hardware, synthesized gains).
P = resolve(load(PARAMS / "paper_auto.toml"))


def _python_model(out):
    from validate.loop.sil import load_python_model

    return load_python_model(out)


@pytest.fixture(scope="module")
def ctl():
    return CController(GEN / "c")


@pytest.fixture(scope="module")
def ref():
    return ReferenceController(P, _python_model(GEN))


@pytest.fixture(scope="module")
def float_ctl(tmp_path_factory):
    out = tmp_path_factory.mktemp("float-bundle")
    generate(P, out, CodegenConfig("float"))
    return CController(out / "c")


@pytest.fixture(scope="module")
def current_mode(tmp_path_factory):
    """The paper's simulation file in current mode with C4's rate term on (k_ω > 0) and gains small
    enough that the random healthy inputs seldom saturate the current."""
    from dataclasses import replace

    base = load(PARAMS / "paper_simulation.toml")
    p = replace(base, control=replace(base.control, kps=0.01, kw=1e-4))
    out = tmp_path_factory.mktemp("current-bundle")
    generate(p, out)
    return p, CController(out / "c"), ReferenceController(p, _python_model(out))


def healthy_run(rng, steps):
    """A random but healthy input sequence: small angles, tensions, mid-stroke motor angles."""
    q0 = rng.uniform(-0.2, 0.2, 2)
    motor = rng.uniform(30.0, 140.0, 3)
    for _ in range(steps):
        theta = q0 + rng.normal(0, 0.01, 2)
        motor = motor + rng.uniform(-0.3, 0.3, 3)  # encoders move continuously (< max_velocity dt)
        yield dict(
            q=q0 + rng.normal(0, 0.01, 2),
            qd=rng.normal(0, 0.1, 2),
            qdd=rng.normal(0, 1, 2),
            theta=theta,
            theta_dot=rng.normal(0, 0.2, 2),
            force=rng.uniform(1.0, 8.0, 3),
            motor_angle=motor.copy(),
        )


def _args(x):
    return (x["q"], x["qd"], x["qdd"], x["theta"], x["theta_dot"], x["force"], x["motor_angle"])


def _paired_runs(a, b, rng, runs, steps):
    """Both controllers from init through the same random healthy sequences."""
    for _ in range(runs):
        a.init()
        b.init()
        for x in healthy_run(rng, steps):
            yield x, a.step(*_args(x)), b.step(*_args(x))


def _rel_close(a, b, rtol):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.all(np.abs(a - b) <= rtol * np.maximum(1.0, np.abs(b)))


def assert_outputs_close(a, b, rtol: float = 1e-9) -> None:
    """One step of the C against the reference: commands, torque and force setpoints to rtol."""
    for field in ("motor_command", "torque", "force_setpoint"):
        got, exp = getattr(a, field), getattr(b, field)
        assert np.all(np.abs(got - exp) <= rtol * np.maximum(np.abs(exp), 1e-6)), (field, got, exp)


def test_c_matches_reference_double(ctl, ref, rng):
    """What the comparison visited, not how often: the pretension (no torque yet), windup and tracking on
    each axis, and every string as the one held at f_min (each of the three columns selected)."""
    modes, at_f_min = set(), set()
    for _, a, b in _paired_runs(ctl, ref, rng, 100, 40):
        assert a.faults == b.faults == 0 and a.tracking == b.tracking
        assert_outputs_close(a, b)
        if np.all(a.torque == 0):
            modes.add("pretension")
        else:
            modes.update(f"axis{i}:{'tracking' if a.tracking[i] else 'windup'}" for i in range(2))
            at_f_min.add(int(np.argmin(a.force_setpoint)))
    assert modes == {"pretension", "axis0:windup", "axis0:tracking", "axis1:windup", "axis1:tracking"}, modes
    assert at_f_min == {0, 1, 2}


def test_current_mode_matches_reference(current_mode, rng):
    _, c, r = current_mode
    inside = 0
    for _, a, b in _paired_runs(c, r, rng, 30, 30):
        assert a.faults == b.faults == 0
        assert np.allclose(a.motor_command, b.motor_command, rtol=1e-9, atol=1e-15)
        assert np.all(np.abs(a.motor_command) <= 0.19)
        inside += int(np.sum(np.abs(a.motor_command) < 0.19))
    assert inside > 0.9 * 30 * 30 * 3  # compared where the clamp does not hide the terms


def test_current_mode_command_is_clamped_to_the_max_current(current_mode):
    """Current mode: a load cell reading far above the setpoint asks for -k_ps 10^4 N, about -100 A; the
    motor gets -max_current, in the C and the reference."""
    p, c, r = current_mode
    for ctl_ in (c, r):
        ctl_.init()
        out = ctl_.step(*_args(_healthy(force=[1e4, 1e4, 1e4])))
        assert out.faults == 0, out
        np.testing.assert_allclose(out.motor_command, -p.motor.max_current, rtol=1e-12)


def test_float_bundle_matches_double_reference(float_ctl, ref, rng):
    """Float C vs double reference: 1e-4 relative on forces and on commands (relative to k_ps |f|,
    the size of the terms whose difference is the command). Steps whose pre-deadband command lies
    within 1e-3 rad/s of a deadband edge are skipped (the compensator is discontinuous there)."""
    b_, h_ = P.control.deadband, P.control.deadband_h
    edges = np.array([h_, b_, -h_, -b_])
    compared = 0
    for x, a, b in _paired_runs(float_ctl, ref, rng, 50, 40):
        raw = P.control.kps * (b.force_setpoint - x["force"])
        if np.min(np.abs(raw[:, None] - edges[None, :])) < 1e-3:
            continue
        assert a.faults == b.faults == 0
        assert _rel_close(a.force_setpoint, b.force_setpoint, 1e-4)
        # c = k_ps (f - f_hat) cancels: its error is k_ps times the error of f, so it is measured
        # relative to the scale of the terms that cancel, k_ps |f| (and at least |c|).
        scale = np.maximum(np.abs(b.motor_command), P.control.kps * np.abs(b.force_setpoint))
        assert np.all(np.abs(a.motor_command - b.motor_command) <= 1e-4 * scale)
        compared += 1
    assert compared > 1500


def test_allocation_yields_torque_with_tensions_above_f_min(ctl, rng):
    model = clib.load_model(GEN / "c")
    for x in healthy_run(rng, 500):
        ctl.init()
        x = dict(x, force=np.maximum(x["force"], P.string.f_min))  # tensioned: no pretension
        out = ctl.step(*_args(x))
        J = model["triad_jacobian"](x["theta"])[0]
        assert np.allclose(-J @ out.force_setpoint, out.torque, rtol=1e-9, atol=1e-13)
        assert np.all(out.force_setpoint >= P.string.f_min * (1 - 1e-12))
        assert np.isclose(out.force_setpoint.min(), P.string.f_min)  # minimum total: one string at f_min


@pytest.fixture(scope="module")
def dyadic_ctl(tmp_path_factory):
    """A bundle with k_ps = 1, b = 1, h = 0.5: the boundaries of eq. 12 are exactly representable."""
    from derive.params import parse

    from .conftest import variant_doc

    doc = variant_doc(**{"control.kps": 1.0, "control.deadband": 1.0, "control.deadband_h": 0.5})
    p = parse(doc, "dyadic.toml", "0" * 64)
    out = tmp_path_factory.mktemp("dyadic")
    generate(p, out)
    return CController(out / "c")


@pytest.mark.parametrize(
    "c,expected",
    [
        (0.0, 0.0),
        (0.25, 0.0),
        (-0.25, 0.0),
        (0.4999, 0.0),
        (-0.4999, 0.0),
        (0.5, 1.0),
        (0.75, 1.0),
        (0.9999, 1.0),
        (1.0, 1.0),
        (1.5, 1.5),
        (-0.5, -1.0),
        (-0.75, -1.0),
        (-0.9999, -1.0),
        (-1.0, -1.0),
        (-1.0001, -1.0001),
        (-3.0, -3.0),
        (1e4, 441.9),
        (-1e4, -441.9),
    ],
)
def test_deadband_cases_and_boundaries(dyadic_ctl, c, expected):
    """c = f_min - f_hat on the string held at f_min (its setpoint is exactly f_min)."""
    # q a hair off theta: the error keeps its sign, so the second step is still in windup (no
    # tracking-only checks), and string at_min's setpoint is still exactly f_min.
    x = dict(
        q=[1e-9, 1e-9],
        qd=[0, 0],
        qdd=[0, 0],
        theta=[0.0, 0.0],
        theta_dot=[0, 0],
        force=[3.0, 3.0, 3.0],
        motor_angle=[78.0, 78.0, 78.0],
    )
    dyadic_ctl.init()
    f = dyadic_ctl.step(*_args(x)).force_setpoint
    at_min = int(np.argmin(f))
    assert f[at_min] == P.string.f_min
    dyadic_ctl.init()
    dyadic_ctl.step(*_args(x))  # tensioned: the pretension ends here, at rest (e = 0, tau = 0)
    force = np.array(x["force"], float)
    force[at_min] = P.string.f_min - c
    cmd = dyadic_ctl.step(*_args(dict(x, force=force))).motor_command[at_min]
    assert math.isclose(cmd, expected, rel_tol=1e-12, abs_tol=1e-12), (c, cmd)
    if abs(c) < 441.9:
        assert deadband(c, 1.0, 0.5) == expected


def test_windup_to_tracking_switch_and_gains(ctl):
    """Axis 1's error changes sign at k = 2: tracking from that step, with the tracking gains and the
    integral rescaled by k_i,windup / k_i,tracking there (bumpless transfer) (u recovered from tau = D u,
    theta_dot = 0 and G = 0 for the paper's follower)."""
    model = clib.load_model(GEN / "c")
    thetas = [0.010, 0.005, -0.002, -0.003]
    ctl.init()
    dt = 1.0 / P.control.rate
    integral, e_prev = 0.0, 0.0
    for k, th in enumerate(thetas):
        theta = np.array([th, 0.001])
        out = ctl.step([0.0, 0.0], [0, 0], [0, 0], theta, [0, 0], [3, 3, 3], [78, 78, 78])
        e = -th
        if k == 2:
            integral *= P.control.windup.ki / P.control.tracking.ki
        integral += dt * (e + e_prev) / 2
        tracking = k >= 2
        assert out.tracking[0] == (1 if tracking else 0), k
        assert out.tracking[1] == 0  # axis 2's error never changes sign
        D = model["triad_mass"](theta)[0]
        u = np.linalg.solve(D, out.torque)
        g = P.control.tracking if tracking else P.control.windup
        assert math.isclose(u[0], g.kp * e + g.ki * integral, rel_tol=1e-9), (k, u[0])
        e_prev = e


def _switch_torques(c, hold_steps: int, theta_hold: float, force: float = 3.0):
    """Axis 1 held theta_hold off its setpoint for hold_steps periods (the integral grows, still in windup),
    axis 2 1 mrad off throughout (its error never changes sign), then two periods at -+1e-7 rad: the error
    crosses zero in the second, the switch. (torque before, torque at the switch, their tracking flags, the
    integral before the switch as the C1 update rule gives it); every string reads `force` N, at least its
    pretension target from the first period (C1 runs from there)."""
    c.init()
    dt, integral, e_prev = 1.0 / P.control.rate, 0.0, 0.0
    steps = [theta_hold] * hold_steps + [1e-7, -1e-7]
    outs = []
    for th in steps:
        outs.append(c.step([0.0, 0.0], [0, 0], [0, 0], [th, 0.001], [0, 0], [force] * 3, [78, 78, 78]))
        e = -th
        integral += dt * (e + e_prev) / 2 if len(outs) < len(steps) else 0.0
        e_prev = e
    return (
        np.asarray(outs[-2].torque, float),
        np.asarray(outs[-1].torque, float),
        (outs[-2].tracking, outs[-1].tracking),
        integral,
    )


def test_windup_to_tracking_switch_is_bumpless(ctl):
    """Bumpless transfer: with the integral grown in windup (0.01 rad for 0.3 s), the torque across the switch
    (the error -1e-7 -> +1e-7 rad) moves by less than 1e-3 of what the paper's switch (integral kept) makes
    it step, D (k_i,t - k_i,w) I, which is what the C did before (issue #27)."""
    before, at, flags, integral = _switch_torques(ctl, int(0.3 * P.control.rate), 0.01)
    assert flags == ((0, 0), (1, 0))
    D = np.array(clib.load_model(GEN / "c")["triad_mass"](np.array([-1e-7, 0.001]))[0])
    old_step = D @ np.array([(P.control.tracking.ki - P.control.windup.ki) * integral, 0.0])
    assert np.linalg.norm(old_step) > 1e-3  # the paper's switch would step the torque
    assert np.linalg.norm(at - before) < 1e-3 * np.linalg.norm(old_step), (at - before, old_step)


@pytest.mark.parametrize("tracking_ki", [0.0, 0.1])
def test_bumpless_transfer_keeps_the_integral_clamp(tracking_ki):
    """With a tracking k_i of 0 the integral restarts at 0 at the switch; with one 10x below the windup k_i
    (gains the file may set by hand) the rescaled integral, 10x the old, stays within TSA_INTEGRAL_LIMIT:
    u = k_i,t I_LIMIT after a windup that left |I| > I_LIMIT / 10 (0.7 rad for 2.5 s)."""
    from derive.constants import integral_limit

    ov = {"TSA_WINDUP_KI": 1.0, "TSA_TRACKING_KI": tracking_ki, "TSA_WINDUP_KP": 0.0, "TSA_TRACKING_KP": 0.0}
    c = CController(GEN / "c", overrides=ov)
    _, at, flags, integral = _switch_torques(c, int(2.5 * P.control.rate), 0.7, force=50.0)
    assert flags[1] == (1, 0) and abs(integral) * 10 > integral_limit(P)
    D = np.array(clib.load_model(GEN / "c")["triad_mass"](np.array([-1e-7, 0.001]))[0])
    u = np.linalg.solve(D, at)
    assert u[0] == pytest.approx(-tracking_ki * integral_limit(P), rel=1e-9, abs=1e-12), (u, integral)


def _healthy(**kw):
    x = dict(
        q=[0.0, 0.0],
        qd=[0.0, 0.0],
        qdd=[0.0, 0.0],
        theta=[0.0, 0.0],
        theta_dot=[0.0, 0.0],
        force=[3.0, 3.0, 3.0],
        motor_angle=[78.0, 78.0, 78.0],
    )
    x.update(kw)
    return x


def _into_tracking(ctl, motor_angle=(78.0, 78.0, 78.0)):
    """Two steps whose errors reach zero on both axes (e_0 e_1 = 0): both axes tracking
    afterwards, at theta = 0 like the following healthy steps."""
    ctl.init()
    ctl.step(*_args(_healthy(theta=[0.001, 0.001], motor_angle=list(motor_angle))))
    out = ctl.step(*_args(_healthy(theta=[0.0, 0.0], motor_angle=list(motor_angle))))
    assert out.tracking == (1, 1) and out.faults == 0


def _assert_faulted(out, bit):
    assert out.faults & (1 << bit), out.faults
    assert np.all(out.motor_command == 0) and np.all(out.torque == 0) and np.all(out.force_setpoint == 0)


def test_fault_nonfinite_latches(ctl):
    ctl.init()
    assert ctl.step(*_args(_healthy())).faults == 0
    _assert_faulted(ctl.step(*_args(_healthy(force=[3.0, math.nan, 3.0]))), 0)
    _assert_faulted(ctl.step(*_args(_healthy())), 0)  # latched
    ctl.init()
    assert ctl.step(*_args(_healthy())).faults == 0
    _assert_faulted(ctl.step(*_args(_healthy(qd=[math.inf, 0.0]))), 0)


@pytest.mark.parametrize("bundle", ["ctl", "float_ctl"])
def test_every_input_nonfinite_faults_and_huge_finite_does_not(bundle, request):
    """Bit 0 for a NaN, +inf or -inf in any one of the sixteen inputs; never for a finite one, however
    large (the check sums x - x: +0 for every finite x, so no overflow can fake a NaN)."""
    c = request.getfixturevalue(bundle)
    huge = 3.0e38 if bundle == "float_ctl" else 1.0e308
    fields = [
        (k, i)
        for k, n in (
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
    assert len(fields) == 16
    for key, i in fields:
        for value, bad in (
            (math.nan, True),
            (math.inf, True),
            (-math.inf, True),
            (huge, False),
            (-huge, False),
        ):
            c.init()
            x = _healthy()
            x[key] = list(x[key])
            x[key][i] = value
            assert bool(c.step(*_args(x)).faults & 1) == bad, (key, i, value)


def test_fault_joint_angle(ctl):
    ctl.init()
    assert ctl.step(*_args(_healthy(theta=[0.78, -0.78]))).faults == 0
    _assert_faulted(ctl.step(*_args(_healthy(theta=[0.0, -0.80]))), 1)


def test_fault_motor_angle_max_and_min(ctl):
    ctl.init()
    _assert_faulted(ctl.step(*_args(_healthy(motor_angle=[78.0, P.limits.motor_angle_max + 0.01, 78.0]))), 2)
    # Below the 2 pi floor is fine in windup (strings start unwound) ...
    ctl.init()
    assert ctl.step(*_args(_healthy(motor_angle=[0.0, 0.0, 0.0]))).faults == 0
    # ... and a fault once both axes track.
    _into_tracking(ctl)
    _assert_faulted(ctl.step(*_args(_healthy(motor_angle=[78.0, 78.0, 6.0]))), 2)


def test_fault_slack_after_slack_time(ctl):
    """A low tension where the model also says slack (motor 2 near unwound: model tension
    ~0.05 N) is a fault only after slack_time."""
    _into_tracking(ctl, (78.0, 10.0, 78.0))
    steps = math.ceil(P.limits.slack_time * P.control.rate)
    low = _healthy(force=[3.0, 0.2, 3.0], motor_angle=[78.0, 10.0, 78.0])
    for k in range(1, steps):
        assert ctl.step(*_args(low)).faults == 0, k
    _assert_faulted(ctl.step(*_args(low)), 3)
    # A tension that recovers resets the count.
    _into_tracking(ctl, (78.0, 10.0, 78.0))
    for _ in range(steps - 1):
        ctl.step(*_args(low))
    assert ctl.step(*_args(_healthy(motor_angle=[78.0, 10.0, 78.0]))).faults == 0
    assert ctl.step(*_args(low)).faults == 0


def test_fault_broken_string_at_once(ctl):
    """No tension although the model tension K_L (lambda - l_s) is ~3 N: a broken string, in one period."""
    _into_tracking(ctl)
    _assert_faulted(ctl.step(*_args(_healthy(force=[3.0, 0.2, 3.0]))), 3)


def test_fault_broken_string_during_the_pretension(ctl, ref):
    """Bundle README, "Pretension": a string that the model says is taut (motor wound to mid-stroke:
    K_L (lambda - l_s) far above f_min / 2) but reads no tension while the strings are still being wound is
    broken: bit 3 in that period, motors stopped, in the C and the reference alike. Wound to nothing (the
    model says slack) the same zero reading is a string still to wind, not a fault."""
    for c in (ctl, ref):
        c.init()
        broken = c.step(*_args(_healthy(force=[3.0, 0.0, 3.0])))
        assert broken.faults == 1 << 3, broken.faults
        assert np.all(broken.motor_command == 0)
        c.init()
        slack = c.step(*_args(_healthy(force=[3.0, 0.0, 3.0], motor_angle=[78.0, 0.0, 78.0])))
        assert slack.faults == 0 and slack.motor_command[1] > 0  # it winds string 2 instead
        assert not (ctl.pretensioned() if c is ctl else ref.pretensioned)


def test_fault_encoder_jump(ctl):
    _into_tracking(ctl)
    assert ctl.step(*_args(_healthy(motor_angle=[78.3, 78.0, 78.0]))).faults == 0
    _assert_faulted(ctl.step(*_args(_healthy(motor_angle=[78.3 + 50.0, 78.0, 78.0]))), 2)


def test_fault_load_cell_stuck(ctl):
    """A reading frozen while the motor winds (the model tension rises) for slack_time: bit 5;
    the same frozen reading with nothing moving is not a fault."""
    steps = math.ceil(P.limits.slack_time * P.control.rate)
    _into_tracking(ctl)
    for k in range(3 * steps):
        assert ctl.step(*_args(_healthy(force=[3.0, 3.0, 3.0]))).faults == 0, k
    _into_tracking(ctl)
    faults = [
        ctl.step(*_args(_healthy(motor_angle=[78.0 + 0.05 * k, 78.0, 78.0]))).faults for k in range(steps + 1)
    ]
    # The run of unchanged readings began at the second _into_tracking step (the first one tracking),
    # so its count reaches TSA_SLACK_STEPS at loop step steps - 2; the model's change must also pass
    # TSA_STUCK_CHANGE. Never earlier, and raised by the last step.
    first = next(k for k, f in enumerate(faults) if f & (1 << 5))
    assert steps - 2 <= first <= steps, (first, steps)
    assert all(f & (1 << 5) for f in faults[first:]) and not any(f & ~(1 << 5) for f in faults)


def test_fault_allocation_on_overflowing_model(ctl):
    ctl.init()
    _assert_faulted(ctl.step(*_args(_healthy(q=[1e307, 0.0]))), 4)  # k_p e overflows to inf
    ctl.init()
    _assert_faulted(ctl.step(*_args(_healthy(theta_dot=[1e200, -1e200]))), 4)


def test_healthy_sequences_never_fault(ctl, rng):
    for _ in range(20):
        ctl.init()
        for x in healthy_run(rng, 100):
            assert ctl.step(*_args(x)).faults == 0


def test_hostile_inputs_give_finite_outputs_and_zero_commands_under_fault(ctl, rng):
    specials = np.array([math.nan, math.inf, -math.inf, 1e308, -1e308, 1e-310, -1e-310, 0.0, 1e30, -1e30])
    bits, healthy = 0, 0
    for trial in range(10_000):
        if trial % 20 == 0:
            ctl.init()
        vals = rng.normal(0, 1, 16) * 10 ** rng.uniform(-3, 3, 16)
        mask = rng.random(16) < 0.15
        vals[mask] = rng.choice(specials, mask.sum())
        x = dict(
            q=vals[0:2],
            qd=vals[2:4],
            qdd=vals[4:6],
            theta=vals[6:8],
            theta_dot=vals[8:10],
            force=vals[10:13],
            motor_angle=vals[13:16],
        )
        out = ctl.step(*_args(x))
        for field in (out.motor_command, out.torque, out.force_setpoint):
            assert np.all(np.isfinite(field))
        if out.faults:
            assert np.all(out.motor_command == 0)
        assert np.all(np.abs(out.motor_command) <= P.motor.max_velocity)
        bits |= out.faults
        healthy += not out.faults
    # the inputs reached the non-finite, joint-angle and motor-angle checks, and some steps passed them all
    assert bits & 0b111 == 0b111, bin(bits)
    assert healthy > 10


def test_bundle_builds_with_its_own_makefile_and_cmake(tmp_path):
    """The bundle builds out of tree: objects and the library go to BUILD (default build/), never next
    to the sources; make -f from another folder works too."""
    work = tmp_path / "bundle"
    shutil.copytree(GEN / "c", work)
    sources = sorted(f.name for f in work.iterdir())
    subprocess.run(["make", "-s"], cwd=work, check=True, capture_output=True, text=True)
    assert (work / "build" / "libtsa_controller.a").exists() and (
        work / "build" / "tsa_controller.o"
    ).exists()
    assert sorted(f.name for f in work.iterdir()) == sorted([*sources, "build"])  # nothing beside the sources
    out = tmp_path / "elsewhere" / "objs"
    subprocess.run(
        ["make", "-s", "-f", str(work / "Makefile"), f"BUILD={out}"],
        cwd=tmp_path,
        check=True,
        capture_output=True,
        text=True,
    )
    assert (out / "libtsa_controller.a").exists() and (out / "triad_model.o").exists()
    subprocess.run(["make", "-s", "clean"], cwd=work, check=True, capture_output=True, text=True)
    assert sorted(f.name for f in work.iterdir()) == sources
    if shutil.which("cmake") is None:
        pytest.skip("cmake not installed")
    build = tmp_path / "cmake-build"
    subprocess.run(
        ["cmake", "-S", str(GEN / "c"), "-B", str(build)], check=True, capture_output=True, text=True
    )
    subprocess.run(["cmake", "--build", str(build)], check=True, capture_output=True, text=True)
    assert (build / "libtsa_controller.a").exists()


@pytest.mark.parametrize("theta", [(0.05, -0.03), (-0.04, 0.03)])
def test_pretension_winds_to_the_tensions_that_hold_the_follower_where_it_is(theta):
    """A follower that gravity pulls over (60 deg tilt, l2 > 0): while the strings are slack the force
    setpoints are a torque balance at the measured angle, -J_Λ(θ) f = G(θ) (the generated Jacobian and
    gravity, not C3), with the least string at f_min and none below; C and the Python reference agree."""
    from validate.experiments.runner import bundle_for

    p, out = bundle_for(ROOT / "tests" / "fixtures" / "zoo" / "tilted_gravity.toml")
    py = _python_model(out)
    c, r = CController(out / "c"), ReferenceController(p, py)
    x = dict(
        q=[0.0, 0.0],
        qd=[0.0, 0.0],
        qdd=[0.0, 0.0],
        theta=list(theta),
        theta_dot=[0.0, 0.0],
        force=[0.0, 0.0, 0.0],
        motor_angle=[0.0, 0.0, 0.0],
    )
    c.init()
    r.init()
    a, b = c.step(*_args(x)), r.step(*_args(x))
    assert a.faults == b.faults == 0 and not c.pretensioned()
    f = np.asarray(a.force_setpoint, float)
    J = np.array(py.load("triad_jacobian")(np.array(theta)))
    G = np.array(py.load("triad_gravity")(np.array(theta))).ravel()
    assert np.linalg.norm(G) > 0.01  # gravity does pull it over
    np.testing.assert_allclose(-J @ f, G, rtol=1e-9, atol=1e-12)
    assert f.min() == pytest.approx(p.string.f_min, rel=1e-9) and f.max() > p.string.f_min * 1.1
    np.testing.assert_allclose(f, b.force_setpoint, rtol=1e-9)
    np.testing.assert_allclose(a.motor_command, b.motor_command, rtol=1e-9, atol=1e-12)
    x["force"] = list(f)  # they carry it: the cascade runs
    c.step(*_args(x))
    assert c.pretensioned()


def test_check_generated_ignores_build_products(tmp_path):
    """make run inside generated/c (default BUILD and BUILD=dir inside it) leaves the golden check passing;
    a stray file that is not a build product is still reported."""
    golden = tmp_path / "generated"
    shutil.copytree(GEN, golden, ignore=shutil.ignore_patterns(".stamp-*"))
    for extra in ([], ["BUILD=objs"]):
        subprocess.run(["make", "-s", *extra], cwd=golden / "c", check=True, capture_output=True, text=True)
    (golden / "c" / "objs" / "tsa_controller.d").write_text("dependency file of -MMD\n")
    assert (golden / "c" / "build" / "libtsa_controller.a").exists() and (
        golden / "c" / "objs" / "triad_model.o"
    ).exists()
    from derive.golden import compare  # check-generated's comparison, against the committed output

    assert compare(golden, GEN) == []  # (a fresh generation equals it: check-generated, make test)
    (golden / "c" / "notes.txt").write_text("not a build product\n")
    assert compare(golden, GEN) == [f"{golden / 'c' / 'notes.txt'}: committed but no longer generated"]


def test_golden_compare_reports_every_planted_difference(tmp_path):
    """derive/golden.py's compare() on a copy of generated/ against generated/: identical is []; the last
    byte of any one file changed (each file in turn, errata.md among them), a file removed and a file added
    are each reported once, naming that file."""
    from derive.golden import compare

    fresh = tmp_path / "fresh"
    shutil.copytree(GEN, fresh, ignore=shutil.ignore_patterns(".stamp-*"))
    assert compare(GEN, fresh) == []
    names = sorted(str(f.relative_to(fresh)) for f in fresh.rglob("*") if f.is_file())
    assert "errata.md" in names and len(names) > 20
    for name in names:
        f = fresh / name
        data = f.read_bytes()
        f.write_bytes(data[:-1] + bytes([data[-1] ^ 0x01]))
        problems = compare(GEN, fresh)
        assert len(problems) == 1 and f"{GEN / name} differs" in problems[0], (name, problems)
        f.write_bytes(data)
    gone = fresh / "c" / "tsa_config.h"
    kept = gone.read_bytes()
    gone.unlink()
    assert compare(GEN, fresh) == [f"{GEN / 'c' / 'tsa_config.h'}: committed but no longer generated"]
    gone.write_bytes(kept)
    (fresh / "c" / "stray.c").write_text("int x;\n")
    assert compare(GEN, fresh) == [f"{GEN / 'c' / 'stray.c'}: generated but not committed"]


def _paper_selection(F, f_min: float) -> int | None:
    """Section II-C, lines 1-7 as printed (1-based f_ij in the paper, 0-based here); the last surviving
    column."""
    s = [True, True, True]  # 1: s <- [T T T]
    if F[1][2] > f_min:
        s[1] = False  # 2: if f_23 > f_min then s_2 <- F else s_3 <- F
    else:
        s[2] = False
    if F[2][0] > f_min:
        s[2] = False  # 3: if f_31 > f_min then s_3 <- F else s_1 <- F
    else:
        s[0] = False
    if F[0][1] >= f_min:
        s[0] = False  # 4: if f_12 >= f_min then s_1 <- F else s_2 <- F
    else:
        s[1] = False
    chosen = None
    for i in range(3):  # 5-7: f <- f_{*,i} for each s_i = T
        if s[i]:
            chosen = i
    return chosen


def test_c_and_reference_select_the_papers_column_and_use_the_documented_constants(ctl, ref, rng):
    """An independent reference, not derive/constants.py nor allocation.select_column: the selection written
    here from the paper's lines 1-7 on F of the generated triad_force_matrix at the step's own torque, and the
    bundle README's constants by what they do: an encoder step above 1.5 x max velocity x dt is a jump (bit
    2), one below is not; the pretension winds at most 0.25 x max velocity; a string within 1 % of f_min of
    its target is tensioned; the fault bits in the README's order."""
    py = _python_model(GEN)
    fm = py.load("triad_force_matrix")
    cols = set()
    for x, a, b in _paired_runs(ctl, ref, rng, 40, 30):
        if np.all(a.torque == 0):
            continue  # the pretension: no torque, no selection
        for out in (a, b):
            F = np.array(fm(np.asarray(x["theta"], float), np.asarray(out.torque, float))[0])
            col = _paper_selection(F, P.string.f_min)
            assert col is not None
            np.testing.assert_allclose(out.force_setpoint, F[:, col], rtol=1e-9)
            cols.add(col)
    assert cols == {0, 1, 2}
    w, dt = P.motor.max_velocity, P.control.dt
    for c in (ctl, ref):
        for step, bit in ((1.49 * w * dt, 0), (1.51 * w * dt, 1 << 2)):
            _into_tracking(c) if c is ctl else _into_tracking_ref(c)
            r = c.step(*_args(_healthy(motor_angle=[78.0 + step, 78.0, 78.0])))
            assert r.faults == bit, (step, r.faults)
        c.init()  # every string far below its target: full rate
        r = c.step(*_args(_healthy(force=[0.5, 0.5, 0.5], motor_angle=[0.0, 0.0, 0.0])))
        assert np.allclose(r.motor_command, 0.25 * w, rtol=1e-12), r.motor_command
        c.init()  # 0.9 % of f_min short: tensioned, the cascade runs
        target = c.step(*_args(_healthy(force=[0.5, 0.5, 0.5], motor_angle=[0.0, 0.0, 0.0]))).force_setpoint
        c.init()
        c.step(*_args(_healthy(force=list(np.asarray(target) - 0.009 * P.string.f_min))))
        assert c.pretensioned() if c is ctl else c.pretensioned
        c.init()
        c.step(*_args(_healthy(force=list(np.asarray(target) - 0.011 * P.string.f_min))))
        assert not (c.pretensioned() if c is ctl else c.pretensioned)  # 1.1 % short: still pretensioning
    c = ctl  # bit order of the README's fault table
    c.init()
    assert c.step(*_args(_healthy(qd=[math.nan, 0.0]))).faults == 1 << 0
    c.init()
    assert c.step(*_args(_healthy(theta=[0.0, -0.80]))).faults == 1 << 1


def _into_tracking_ref(r):
    """_into_tracking for the Python reference."""
    r.init()
    r.step(*_args(_healthy(theta=[0.001, 0.001])))
    assert r.step(*_args(_healthy(theta=[0.0, 0.0]))).tracking == (1, 1)


def test_pretension_rate_is_one_the_drive_can_stop_from():
    """TSA_PRETENSION_RATE: 1/4 omega_s for the paper's motors (their bound is far above it); for the weak
    current-mode drive of tests/fixtures/zoo/weak_current_drive.toml (issue #27) less, the rate from which
    braking at K_t I_s / J stretches the string by 10 % of f_min (h at f_min) before the motor stops."""
    from derive.constants import PRETENSION_OVERSHOOT, pretension_rate
    from derive.synthesis.criteria import wound_transmission

    paper = load(PARAMS / "paper_auto.toml")
    assert pretension_rate(paper) == 0.25 * paper.motor.max_velocity
    weak = load(ROOT / "tests" / "fixtures" / "zoo" / "weak_current_drive.toml")
    w, mo = pretension_rate(weak), weak.motor
    assert w < 0.25 * mo.max_velocity
    stretch = (
        weak.string.stiffness
        * wound_transmission(weak)
        * w**2
        / (2 * mo.torque_constant * mo.max_current / mo.inertia)
    )
    assert stretch == pytest.approx(PRETENSION_OVERSHOOT * weak.string.f_min, rel=1e-9)


def _parameters(c: CController, members: list[str]) -> dict[str, float]:
    """PREFIX_controller_parameters() read through a ctypes struct of ``members`` (reals), then rate_hz and
    rate_hz_exact, the layout the bundle header declares."""
    import ctypes

    class Parameters(ctypes.Structure):
        _fields_ = [
            *((m, c.real) for m in members),
            ("rate_hz", ctypes.c_uint32),
            ("rate_hz_exact", ctypes.c_uint8),
        ]

    fn = c.symbol("controller_parameters")
    fn.restype, fn.argtypes = ctypes.POINTER(Parameters), []
    s = fn().contents
    return {name: getattr(s, name) for name, _ in Parameters._fields_}


def test_the_compiled_in_parameters_are_the_parameter_files(ctl, current_mode):
    """PREFIX_controller_parameters (the struct that also keeps config.h's published constants in use, MISRA
    rule 2.5): every member is the parameter file's value, read from Params itself (in both output modes), and
    a -D gain override is what it reports."""
    from derive.targets.bundle.context import constants

    members = [row["name"].removeprefix("TSA_").lower() for row in constants(P)]
    for p, c in ((P, ctl), (current_mode[0], current_mode[1])):
        got = _parameters(c, members)
        g, f, s, mo = p.geometry, p.follower, p.string, p.motor
        expect = {
            "l1": g.l1,
            "l2": g.l2,
            "r": g.r,
            "mass": f.mass,
            "com_2": f.com[2],
            "inertia_00": f.inertia[0][0],
            "inertia_22": f.inertia[2][2],
            "gravity_z": f.gravity[2],
            "unwound_length": s.unwound_length,
            "string_radius": s.radius,
            "string_stiffness": s.stiffness,
            "f_min": s.f_min,
            "torque_constant": mo.torque_constant,
            "max_current": mo.max_current,
            "rate": p.control.rate,
            "dt": 1.0 / p.control.rate,
            "kps": p.control.kps,
            "kw": p.control.kw,
            "tracking_kp": p.control.tracking.kp,
            "windup_kd": p.control.windup.kd,
            "motor_angle_max": p.limits.motor_angle_max,
            "rate_hz": round(p.control.rate),
            "rate_hz_exact": 1,
        }
        assert {k: got[k] for k in expect} == pytest.approx(expect, rel=1e-15)
        wired = {row["name"].removeprefix("TSA_").lower(): row["value"] for row in constants(p)}
        assert {k: got[k] for k in wired} == pytest.approx(wired, rel=1e-15)  # each member its own macro
    tuned = CController(GEN / "c", overrides={"TSA_TRACKING_KP": 1234.5})
    assert _parameters(tuned, members)["tracking_kp"] == 1234.5
