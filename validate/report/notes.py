"""The report's notes on the harness: what the plant, the drive, the integrator and the sensors are."""

from __future__ import annotations

from derive.model.plant_numbers import STEP_FACTOR

from ..loop.plant import DriveOptions


def harness_notes(drive: DriveOptions) -> list[str]:
    return [
        "Plant: D(θ) θ̈ + C θ̇ + G = −J_Λ f with the generated functions of the plant's parameter file; "
        "tension f_n = K_L max(0, λ_n − l_s(θ_s,n)) in the joint and in the motor's load torque h f (the "
        "printed eq. 7 uses the unsaturated k there: errata k).",
        "Motors: J ω̇ = K_t I − h f − C sgn ω with Karnopp sticking; |ω| ≤ ω_s, |ω̇| ≤ α_s (eq. 8); a hard "
        "stop at the stroke-limit angle (string at l_min).",
        "Velocity mode: the motor controller ignores commands inside its dead zone (control.deadband, 10 "
        f"min⁻¹), then runs a velocity PI loop with an assumed {drive.velocity_bandwidth_hz:g} Hz bandwidth "
        f"(k_p = 2π·{drive.velocity_bandwidth_hz:g}·J/K_t A per rad/s) and a {drive.integral_corner_hz:g} Hz "
        "integral corner, current limited to I_s. Current mode: the command is the current, limited to I_s.",
        "Integration: semi-implicit Euler; the drive's proportional term (the stiffest mode) implicitly; "
        f"step = {STEP_FACTOR} / the faster of the joint-string and motor-string natural frequencies, as "
        "whole substeps of the control period (the scenario table lists them per run). The controller runs "
        "at control.rate with a zero-order hold.",
        "Sensors are ideal unless a scenario says otherwise (noise, quantization and the causal "
        "Savitzky–Golay window 11, order 1 are available and off by default).",
        "Tracking scenarios start after the windup: strings at f_min with θ = q = 0 (tracking from the "
        "first step, since e = 0); errors are measured after a 1 s settle at q = 0. The startup scenarios "
        "start from unwound strings.",
        "k_ps of Table II's experiment column is read as 100 (rad/s)/N; K_L = 1000 N/m is the paper's "
        "estimate. With them the force loop's bandwidth is about K_L h k_ps ≈ 8 rad/s at the working point, "
        "far below the paper's tracking PID (k_p = 3·10⁴ s⁻²), which is why the paper's tracking gains do "
        "not hold this model.",
    ]
