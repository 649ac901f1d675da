"""The controller bundle's template context: names, sizes and constants with units, as
plain data (templates never see SymPy objects)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

from ... import constants as K
from ...codegen.c_literals import c_literal
from ...codegen.naming import Naming
from ...codegen.toolchain import ARM_FLAGS, ARM_TARGET, BARE_METAL_LINK, SECTIONS, STRICT_FLAGS
from ...constants import (
    DET_MIN,
    F_MIN_RTOL,
    FAULTS,
    FF_FRICTION_RAMP,
    MOTOR_STEP_FACTOR,
    PRETENSION_TOL,
    integral_limit,
    pretension_rate,
)
from ...model import imu_estimator, plant_numbers
from ...model.observer import observer_constants
from ...model.regressor import adapt_signals, base_parameters_of, prior_scale
from ...params import Params, stroke_limit_ratio


def constants(p: Params) -> list[dict[str, Any]]:
    """Every parameter as (C name, value, unit, meaning), in the file's order."""
    g, f, s, mo, c, lim = p.geometry, p.follower, p.string, p.motor, p.control, p.limits
    kps, windup, tracking, kw = c.resolved_gains()
    rows = [
        ("TSA_L1", g.l1, "m", "pivot to base-triangle centroid"),
        ("TSA_L2", g.l2, "m", "pivot to follower-triangle centroid"),
        ("TSA_R", g.r, "m", "triangle exradius"),
        ("TSA_MASS", f.mass, "kg", "follower mass"),
        *[(f"TSA_COM_{i}", f.com[i], "m", f"centre of mass rho_{i + 1}") for i in range(3)],
        *[
            (f"TSA_INERTIA_{i}{j}", f.inertia[i][j], "kg m^2", f"inertia I_{i + 1}{j + 1}")
            for i in range(3)
            for j in range(3)
        ],
        *[(f"TSA_GRAVITY_{'XYZ'[i]}", f.gravity[i], "m/s^2", "gravity, base frame") for i in range(3)],
        ("TSA_UNWOUND_LENGTH", s.unwound_length, "m", "string unwound length l_u"),
        ("TSA_STRING_RADIUS", s.radius, "m", "string helix radius r_s"),
        ("TSA_STRING_STIFFNESS", s.stiffness, "N/m", "load stiffness K_L"),
        ("TSA_F_MIN", s.f_min, "N", "minimum allocated tension f_min"),
        ("TSA_MOTOR_INERTIA", mo.inertia, "kg m^2", "motor inertia J"),
        ("TSA_MOTOR_FRICTION", mo.coulomb_friction, "N m", "motor Coulomb friction C"),
        ("TSA_TORQUE_CONSTANT", mo.torque_constant, "N m/A", "motor torque constant K_t"),
        ("TSA_MAX_VELOCITY", mo.max_velocity, "rad/s", "motor velocity limit omega_s"),
        ("TSA_MAX_ACCELERATION", mo.max_acceleration, "rad/s^2", "motor acceleration limit alpha_s"),
        ("TSA_MAX_CURRENT", mo.max_current, "A", "motor current limit I_s"),
        ("TSA_STALL_TORQUE", mo.stall_torque, "N m", "motor stall torque tau_s"),
        ("TSA_RATE", c.rate, "Hz", "controller rate"),
        ("TSA_DT", c.dt, "s", "controller period 1/rate"),
        ("TSA_KPS", kps, "(rad/s)/N" if c.output == "velocity" else "A/N", "force P gain k_ps (C4)"),
        ("TSA_DEADBAND", c.deadband, "rad/s", "motor controller dead zone b (eq. 12)"),
        ("TSA_DEADBAND_H", c.deadband_h, "rad/s", "deadband compensator threshold h (eq. 12)"),
        ("TSA_WINDUP_KP", windup.kp, "1/s^2", "windup k_p"),
        ("TSA_WINDUP_KI", windup.ki, "1/s^3", "windup k_i"),
        ("TSA_WINDUP_KD", windup.kd, "1/s", "windup k_d"),
        ("TSA_TRACKING_KP", tracking.kp, "1/s^2", "tracking k_p"),
        ("TSA_TRACKING_KI", tracking.ki, "1/s^3", "tracking k_i"),
        ("TSA_TRACKING_KD", tracking.kd, "1/s", "tracking k_d"),
        (
            "TSA_INTEGRAL_LIMIT",
            integral_limit(p),
            "rad s",
            "C1 anti-windup: |error integral| clamp (derived)",
        ),
        ("TSA_KW", kw, "A/(rad/s)", "current mode: motor-rate damping k_w of C4 (0 = the paper's C4)"),
        ("TSA_PRETENSION_RATE", pretension_rate(p), "rad/s", "pretension: motor winding-rate limit"),
        (
            "TSA_PRETENSION_TOL",
            PRETENSION_TOL * s.f_min,
            "N",
            "pretension: a string reading its target within this is tensioned",
        ),
        ("TSA_JOINT_ANGLE_LIMIT", lim.joint_angle, "rad", "|theta_i| above this is a fault"),
        ("TSA_MOTOR_ANGLE_MIN", lim.motor_angle_min, "rad", "motor angle floor once tracking"),
        ("TSA_MOTOR_ANGLE_MAX", lim.motor_angle_max, "rad", "motor angle ceiling"),
        ("TSA_SLACK_FORCE", lim.slack_force, "N", "slack string tension threshold"),
        ("TSA_SLACK_TIME", lim.slack_time, "s", "slack string duration"),
        (
            "TSA_STUCK_FORCE",
            lim.stuck_force,
            "N",
            "load-cell change below which a reading counts as unchanged",
        ),
        (
            "TSA_STUCK_CHANGE",
            lim.stuck_change,
            "N",
            "model tension change that an unchanged reading contradicts",
        ),
        ("TSA_F_MIN_MIN", lim.f_min_min, "N", "online f_min: the least target set_f_min accepts"),
        ("TSA_F_MIN_MAX", lim.f_min_max, "N", "online f_min: the largest target set_f_min accepts"),
        ("TSA_F_MIN_RATE", lim.f_min_rate, "N/s", "online f_min: the ramp rate towards a new f_min"),
        ("TSA_L_MIN", s.unwound_length * stroke_limit_ratio(s.count), "m", "stroke limit l_min (derived)"),
    ]
    overridable = {
        "TSA_KPS",
        "TSA_KW",
        "TSA_WINDUP_KP",
        "TSA_WINDUP_KI",
        "TSA_WINDUP_KD",
        "TSA_TRACKING_KP",
        "TSA_TRACKING_KI",
        "TSA_TRACKING_KD",
    }
    return [
        {"name": n, "value": v, "unit": u, "doc": d, "overridable": n in overridable} for n, v, u, d in rows
    ]


def rate_hz(rate: float) -> int:
    """``TSA_RATE_HZ``: the controller rate as the nearest integer (halves up), at least 1, so a
    timer reload or an ``#if`` can use it; a non-integer rate keeps its exact value in ``TSA_RATE``."""
    return max(1, math.floor(rate + 0.5))


@dataclass(frozen=True)
class Constant:
    """One ``#define`` of the bundle's config header."""

    name: str  # the bundle's macro (prefixed)
    value: float
    unit: str
    doc: str
    overridable: bool  # a gain: -DNAME=... may override it at compile time
    literal: str  # the C literal in the bundle's precision
    member: str = ""  # its member of the bundle's parameters struct (the unprefixed name, lower case)


@dataclass(frozen=True)
class FaultBit:
    macro: str
    bit: int
    doc: str


@dataclass(frozen=True)
class BundleContext:
    """Everything the templates under templates/c/ read (typed, frozen; rendered as its fields)."""

    p: str  # naming (derive.codegen.naming): prefix, its upper case, the model functions'
    P: str
    m: str
    precision: str
    real: str
    suffix: str
    params_name: str
    params_sha256: str
    output_mode: str
    velocity_mode: bool
    constants: tuple[Constant, ...]
    functions: tuple[dict, ...]
    slack_steps: int
    feedforward: bool
    soft_start_s: str
    soft_start_steps: int
    ff_reach: str
    ff_h_min: str
    ff_rate_bandwidth: str
    ff_friction_ramp: str
    rate: str
    rate_hz: int  # control.rate as an integer (nearest, at least 1) for TSA_RATE_HZ
    rate_hz_exact: bool  # control.rate is that integer
    det_min: str
    f_min_rtol: str
    motor_step_factor: str
    faults: tuple[FaultBit, ...]
    sources: tuple[str, ...]
    headers: tuple[str, ...]
    arm_flags: str
    arm_target_flags: str  # -mcpu ... -mfpu, without -O (the CMake toolchain file)
    sections_flags: str
    bare_metal_link_flags: str
    strict_flags: str
    stability: dict | None
    imu_window: int
    imu_order: int
    imu_theta_weights: tuple[str, ...]  # C literals, oldest sample first
    imu_rate_weights: tuple[str, ...]
    f_min_range: tuple[str, str]  # online f_min, N (for the README)
    f_min_rate: str  # N/s
    adapt: bool  # control.adapt
    adapt_pi: tuple[str, ...]  # pi_b of C2's model (the file's or its [envelope]'s design point), C literals
    adapt_signals: tuple[int, ...]  # the entries of Y_b (column-major) that are not 0 in the derivation
    adapt_constants: tuple[Constant, ...]
    adapt_every: int
    work_functions: tuple[str, ...]  # the model functions whose work the controller's arrays hold
    observer: bool  # control.observer: the external-torque observer compiled in
    reject: bool  # control.reject: its estimate added to C2's torque
    on_contact_stop: bool  # control.on_contact = "stop"
    on_contact_comply: bool  # control.on_contact = "comply"
    observer_gain: str  # K_O, 1/s (C literal)
    contact_threshold: str  # N m (C literal)
    comply_time: str  # s (C literal): on_contact = "comply", the fade out and back in
    observer_numbers: dict  # derive.model.observer.observer_constants (README)
    footprint: dict | None = None  # the recorded footprint of these sources (footprint.recorded), README only

    def variables(self) -> dict[str, Any]:
        """The template variables: one per field."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


def template_context(
    p: Params, precision: str, functions: list[dict], stability: dict | None = None
) -> BundleContext:
    """The bundle's context for parameter file p in ``precision``."""
    prec = precision
    naming = Naming(p.control.prefix)
    obs = observer_constants(p)
    consts = tuple(
        Constant(
            naming.macro(row["name"]),
            row["value"],
            row["unit"],
            row["doc"],
            row["overridable"],
            c_literal(row["value"], prec),
            row["name"].removeprefix("TSA_").lower(),
        )
        for row in constants(p)
    )
    names = naming.template_names()
    return BundleContext(
        p=names["p"],
        P=names["P"],
        m=names["m"],
        precision=prec,
        real=prec,
        suffix="f" if prec == "float" else "",
        params_name=p.name,
        params_sha256=p.sha256,
        output_mode=p.control.output,
        velocity_mode=p.control.output == "velocity",
        constants=consts,
        functions=tuple(functions),
        slack_steps=max(1, math.ceil(p.limits.slack_time * p.control.rate - 1e-9)),
        feedforward=p.control.feedforward,
        soft_start_s=f"{p.control.soft_start:g}",
        soft_start_steps=K.soft_start_steps(p),
        ff_reach=c_literal(plant_numbers.trig_range(p), prec),
        ff_h_min=c_literal(plant_numbers.h_min(p), prec),
        ff_rate_bandwidth=c_literal(plant_numbers.rate_bandwidth(p), prec),
        ff_friction_ramp=c_literal(FF_FRICTION_RAMP, prec),
        rate=f"{p.control.rate:g}",
        rate_hz=rate_hz(p.control.rate),
        rate_hz_exact=float(rate_hz(p.control.rate)) == p.control.rate,
        det_min=c_literal(DET_MIN, prec),
        f_min_rtol=c_literal(F_MIN_RTOL[prec], prec),
        motor_step_factor=f"{MOTOR_STEP_FACTOR:g}",
        faults=tuple(
            FaultBit(naming.macro("TSA_FAULT_" + name.upper()), i, doc)
            for i, (name, doc) in enumerate(FAULTS)
        ),
        sources=tuple(naming.file(f) for f in ("triad_model.c", "tsa_controller.c")),
        headers=tuple(
            naming.file(f) for f in ("tsa_types.h", "triad_model.h", "tsa_config.h", "tsa_controller.h")
        ),
        arm_flags=ARM_FLAGS,
        arm_target_flags=" ".join(ARM_TARGET),
        sections_flags=" ".join(SECTIONS),
        bare_metal_link_flags=" ".join(BARE_METAL_LINK),
        strict_flags=STRICT_FLAGS,
        stability=stability,
        imu_window=p.sensors.imu_window,
        imu_order=p.sensors.imu_order,
        imu_theta_weights=tuple(c_literal(float(v), prec) for v in imu_estimator.weights_of(p)[0]),
        imu_rate_weights=tuple(c_literal(float(v), prec) for v in imu_estimator.weights_of(p)[1]),
        f_min_range=(f"{p.limits.f_min_min:g}", f"{p.limits.f_min_max:g}"),
        f_min_rate=f"{p.limits.f_min_rate:g}",
        adapt=p.control.adapt,
        adapt_pi=tuple(c_literal(float(v), prec) for v in base_parameters_of(p.controller_view())),
        adapt_signals=adapt_signals(),
        adapt_every=K.ADAPT_EVERY,
        adapt_constants=tuple(
            Constant(naming.macro(n), v, u, d, False, c_literal(v, prec)) for n, v, u, d in adapt_constants(p)
        ),
        work_functions=(
            "cascade",
            "cascade_adapt",
            "feedforward_col1",
            "feedforward_col2",
            "feedforward_col3",
            "regressor",
            "adapt_regression",
            "adapt_rls",
            "cascade_observer",
            "cascade_adapt_observer",
        ),
        observer=p.control.observer,
        reject=p.control.reject,
        on_contact_stop=p.control.on_contact == "stop",
        on_contact_comply=p.control.on_contact == "comply",
        observer_gain=c_literal(obs["gain"], prec),
        comply_time=c_literal(p.observer.comply_time, prec),
        contact_threshold=c_literal(obs["threshold"], prec),
        observer_numbers=obs,
    )


def adapt_constants(p: Params) -> list[tuple[str, float, str, str]]:
    """The adaptation's constants (derive/constants.py), the filter as its per-period coefficient."""
    a = 1.0 - math.exp(-2.0 * math.pi * K.ADAPT_FILTER_HZ * p.control.dt * K.ADAPT_EVERY)
    sigma_h, sigma_j = prior_scale(p)
    return [
        (
            "TSA_ADAPT_FORGETTING",
            K.ADAPT_FORGETTING,
            "1",
            "recursive least squares: forgetting factor per period",
        ),
        (
            "TSA_ADAPT_FILTER",
            a,
            "1",
            f"low-pass coefficient per estimator step ({K.ADAPT_FILTER_HZ:g} Hz) on Y_b and the torque",
        ),
        (
            "TSA_ADAPT_SIGMA_H",
            sigma_h,
            "kg m",
            "prior standard deviation of a first moment: the largest payload at the follower's reach",
        ),
        (
            "TSA_ADAPT_SIGMA_J",
            sigma_j,
            "kg m^2",
            "prior standard deviation of an inertia about the pivot: that payload's, plus the largest "
            "follower's",
        ),
        (
            "TSA_ADAPT_SIGMA_TAU",
            K.ADAPT_SIGMA_TAU,
            "N m",
            "standard deviation of the measured torque's noise",
        ),
        ("TSA_ADAPT_RANGE", K.ADAPT_RANGE, "sigma", "the estimate used stays within the file's pi_b +- this"),
        ("TSA_ADAPT_FAULT_RANGE", K.ADAPT_FAULT_RANGE, "sigma", "the raw estimate beyond this: FAULT_ADAPT"),
        ("TSA_ADAPT_RATE", K.ADAPT_RATE, "sigma/s", "the largest change of the estimate used"),
        ("TSA_ADAPT_J_MIN", K.ADAPT_J_MIN, "kg m^2", "the least principal inertia about the pivot"),
        (
            "TSA_ADAPT_SIGNAL_LIMIT",
            K.ADAPT_SIGNAL_LIMIT,
            "SI",
            "the low-passed regressor and torque stay within +- this",
        ),
        (
            "TSA_ADAPT_P_LIMIT",
            K.ADAPT_P_LIMIT,
            "sigma_j sigma_k",
            "the covariance's entries stay within +- this",
        ),
        (
            "TSA_ADAPT_RAW_LIMIT",
            K.ADAPT_RAW_LIMIT,
            "sigma",
            "the raw estimate stays within the file's pi_b +- this",
        ),
        ("TSA_ADAPT_DET_MIN", K.adapt_det_min(), "N^2 m^2", "no gain from S with det S at or below this"),
    ]
