"""The paper's experiments as data: trajectories, parameter files, start states, stop rules. Adding a
scenario is adding an entry to SCENARIOS; adding a trajectory is a function registered with
``@trajectory(name)`` (validate/experiments/scenario_type.py, where the Scenario type and the checks of its
fields live: this module is the table and the constants its entries share).
"""

from __future__ import annotations

import math

from ..loop.plant import SensorOptions
from .scenario_type import FEEDFORWARD_STUDY, Scenario

FMIN_ONLINE_AT = 7.0  # s into fmin_online's ramp (about half-way to the stop rule at f_min = 3 N)
FMIN_ONLINE_TO = 3.5  # N
# A joint-angle sensor like the paper's IMU: Gaussian noise and quantization (rad). Its noise moves
# the model tension of the load-cell check by K_L |J| noise (about 13 N/rad here), so that check's
# limits.stuck_change must sit above it: 0.05 N (measured: 0.02 N still trips on this sensor).
IMU_NOISE = 0.0005
IMU_QUANTUM = 0.001
FORCE_NOISE = 0.005  # N, std: a load cell's noise (the identification experiment)
NOISY_IMU = SensorOptions(angle_noise=IMU_NOISE, angle_quantum=IMU_QUANTUM, seed=3)
NOISY_SENSOR_LIMITS = (("limits.stuck_change", 0.05),)
OBSERVER_ON = (("control.observer", True),)  # the external-torque observer compiled in
# The paper's follower is light (D about 3e-5 kg m^2): 3 mN m is what its cascade rides out fault-free
# (5 mN m sets it into a limit cycle that ends at the joint limit: docs/control.md, "External torque").
LOAD_STEP_NM = 0.003
# An obstacle half-way along the roll amplitude of `both` (0.1 rad): stiff against the follower (its natural
# frequency sqrt(k / D) about 120 rad/s on the paper's follower, an eighth of the control rate), damped at
# about half the critical.
WALL = (0, 0.05, 0.5, 0.004)  # axis, rad, N m/rad, N m s/rad
PUSH_NM = 0.003  # the load-cell check above the noise (see IMU_NOISE)
NOISY_SENSORS = SensorOptions(
    angle_noise=IMU_NOISE, angle_quantum=IMU_QUANTUM, force_noise=FORCE_NOISE, seed=5
)


SCENARIOS: dict[str, Scenario] = {
    s.key: s
    for s in [
        Scenario(
            "startup",
            "Startup from unwound strings (Fig. 15)",
            trajectory="hold",
            start="unwound",
            settle=0.0,
            figure="startup",
            duration=3.0,
            compare="windup_transition",
            paper="windup gains until the first zero crossing of the angle error, then tracking",
        ),
        Scenario(
            "startup_offset",
            "Startup from unwound strings, joint resting at (1.7, -1.1) deg",
            trajectory="hold",
            start="unwound",
            initial_theta=(0.03, -0.02),
            settle=0.0,
            figure="startup",
            duration=3.0,
            compare="windup_transition",
            paper="windup gains until the first zero crossing of the angle error, then tracking",
        ),
        Scenario(
            "startup_supported",
            "Startup from unwound strings, the follower held at (1.7, -1.1) deg until its strings are taut",
            trajectory="hold",
            start="unwound",
            initial_theta=(0.03, -0.02),
            settle=0.0,
            figure="startup",
            duration=3.0,
            support=True,
            paper="beyond the paper: a follower whose weight pulls it over is held while the strings "
            "take it up",
        ),
        Scenario(
            "roll",
            "Roll trajectory (Fig. 16, column 1)",
            trajectory="roll",
            studies=FEEDFORWARD_STUDY,
            compare="tracking_error",
            paper="experimental tracking within +-1.8 deg",
        ),
        Scenario(
            "pitch",
            "Pitch trajectory (Fig. 16, column 2)",
            trajectory="pitch",
            studies=FEEDFORWARD_STUDY,
            compare="tracking_error",
            paper="experimental tracking within +-1.8 deg",
        ),
        Scenario(
            "both",
            "Pitch and roll trajectory (Fig. 16, column 3)",
            trajectory="both",
            studies=FEEDFORWARD_STUDY,
            compare="tracking_error",
            paper="experimental tracking within +-1.8 deg",
        ),
        Scenario(
            "both_noisy_imu",
            "Pitch and roll trajectory with a noisy, quantized joint-angle sensor",
            trajectory="both",
            sensors=NOISY_IMU,
            param_changes=NOISY_SENSOR_LIMITS,
            studies=FEEDFORWARD_STUDY,
            paper="the BNO080's accelerometer angle was of poor resolution (Fig. 26)",
        ),
        Scenario(
            "both_noisy_imu_filtered",
            "Pitch and roll, noisy IMU through the bundle's estimator",
            trajectory="both",
            sensors=NOISY_IMU,
            param_changes=NOISY_SENSOR_LIMITS,
            imu_estimator=True,
            studies=FEEDFORWARD_STUDY,
            paper="Fig. 26: the accelerometer angle smoothed by a Savitzky-Golay filter",
        ),
        Scenario(
            "chirp_roll",
            "Trapezoidal chirp on roll, Table III (Fig. 18)",
            trajectory="chirp_roll",
            studies=FEEDFORWARD_STUDY,
            compare="chirp_cycles",
            paper="tracking error increasing marginally with velocity and acceleration",
        ),
        Scenario(
            "chirp_pitch",
            "Trapezoidal chirp on pitch, Table III (Fig. 18)",
            trajectory="chirp_pitch",
            studies=FEEDFORWARD_STUDY,
            compare="chirp_cycles",
            paper="tracking error increasing marginally with velocity and acceleration",
        ),
        Scenario(
            "mass_none",
            "No added mass, Table IV (Fig. 19)",
            params="params/mass_none.toml",
            studies=FEEDFORWARD_STUDY,
            compare="follower_mass",
            paper="k_p = 3e4 tracks; k_p = 1000 tracks poorly",
        ),
        Scenario(
            "mass_plus100",
            "+100 g, Table IV (Fig. 19)",
            params="params/mass_plus100.toml",
            studies=FEEDFORWARD_STUDY,
            compare="follower_mass",
            paper="k_p = 3e4 cannot reach a steady state; k_p = 1000 tracks",
        ),
        Scenario(
            "mass_plus200",
            "+200 g, Table IV (Fig. 19)",
            params="params/mass_plus200.toml",
            studies=FEEDFORWARD_STUDY,
            compare="follower_mass",
            paper="k_p = 3e4 cannot reach a steady state; k_p = 1000 tracks",
        ),
        Scenario(
            "mass_plus300",
            "+300 g, Table IV (Fig. 19)",
            params="params/mass_plus300.toml",
            studies=FEEDFORWARD_STUDY,
            compare="follower_mass",
            paper="k_p = 3e4 cannot reach a steady state; k_p = 1000 tracks",
        ),
        Scenario(
            "sim_current",
            "The paper's simulation configuration: current mode, k_ps = 19",
            params="params/paper_simulation.toml",
            studies=FEEDFORWARD_STUDY,
            compare="paper_simulation",
            paper="simulation error very small (Fig. 16)",
        ),
        Scenario(
            "fmin_online",
            "Online f_min: 3.0 -> 3.5 N mid-way through the f_min experiment's roll ramp",
            trajectory="fmin_ramp",
            duration=40.0,
            stop_motor_angle=2 * math.pi,
            f_min_online=(FMIN_ONLINE_AT, FMIN_ONLINE_TO),
            paper="Section V-C, Fig. 24: the stroke window shifted in operation; Fig. 17: 4-6 deg of range "
            "per N",
        ),
        Scenario(
            "adapt_mass",
            "Adaptation: the light follower's bundle with a 60-330 g [envelope] (mass_envelope) on the "
            "+300 g plant, noisy sensors",
            params="params/mass_envelope.toml",
            sensors=NOISY_SENSORS,
            param_changes=NOISY_SENSOR_LIMITS,
            plant="params/mass_plus300.toml",
            error_after_s=4.0,
            paper="Section V-E asks for control less dependent on the follower's mass and inertia",
        ),
        Scenario(
            "adapt_mass_fixed",
            "The same bundle and gains without the adaptation (control.adapt = false)",
            params="params/mass_envelope.toml",
            sensors=NOISY_SENSORS,
            param_changes=NOISY_SENSOR_LIMITS + (("control.adapt", False),),
            plant="params/mass_plus300.toml",
            gains_from="params/mass_envelope.toml",
            error_after_s=4.0,
            paper="Section V-E asks for control less dependent on the follower's mass and inertia",
        ),
        Scenario(
            "load_step",
            f"Pitch and roll with a sustained {LOAD_STEP_NM * 1e3:g} mN m roll torque on the follower "
            "from 4 s, observed",
            params="params/paper_auto.toml",
            param_changes=OBSERVER_ON,
            external=((0, 4.0, None, LOAD_STEP_NM),),
            paper="beyond the paper (Section V-E): the momentum observer's estimate of an external torque",
        ),
        Scenario(
            "load_step_reject",
            "As load_step, the observed torque added to C2's (control.reject)",
            params="params/paper_auto.toml",
            param_changes=OBSERVER_ON + (("control.reject", True),),
            external=((0, 4.0, None, LOAD_STEP_NM),),
            paper="beyond the paper (Section V-E): disturbance rejection with the observer's estimate",
        ),
        Scenario(
            "push",
            f"Pitch and roll with a 50 ms, {PUSH_NM * 1e3:g} mN m pitch push at 3 s",
            params="params/paper_auto.toml",
            param_changes=OBSERVER_ON,
            external=((1, 3.0, 3.05, PUSH_NM),),
            paper="beyond the paper (Section V-E): a push on the follower, detected as a contact",
        ),
        Scenario(
            "push_stop",
            'As push, the joint told to stop where the contact was seen (control.on_contact = "stop")',
            params="params/paper_auto.toml",
            param_changes=OBSERVER_ON + (("control.on_contact", "stop"),),
            external=((1, 3.0, 3.05, PUSH_NM),),
            paper="beyond the paper (Section V-E): hold the angle at contact",
        ),
        Scenario(
            "excite",
            "Identification: multi-sine on both axes, noisy sensors",
            trajectory="excite",
            sensors=SensorOptions(angle_noise=IMU_NOISE, force_noise=FORCE_NOISE, seed=7),
            param_changes=NOISY_SENSOR_LIMITS,
            studies=FEEDFORWARD_STUDY,
            paper="beyond the paper: the log for python -m validate identify",
        ),
        Scenario(
            "wall",
            f"Pitch and roll with an obstacle at roll = {WALL[1]:g} rad in the follower's path, observed",
            params="params/paper_auto.toml",
            param_changes=OBSERVER_ON,
            wall=(WALL,),
            paper="beyond the paper (Section V-E): a segment that meets an obstacle (a pipe wall, "
            "the ground)",
        ),
        Scenario(
            "wall_comply",
            'As wall, the joint told to yield at contact (control.on_contact = "comply")',
            params="params/paper_auto.toml",
            param_changes=OBSERVER_ON + (("control.on_contact", "comply"),),
            wall=(WALL,),
            paper="beyond the paper (Section V-E): yield to an obstacle, gravity compensation kept",
        ),
        Scenario(
            "wall_stop",
            'As wall, the joint told to stop where the contact was seen (control.on_contact = "stop")',
            params="params/paper_auto.toml",
            param_changes=OBSERVER_ON + (("control.on_contact", "stop"),),
            wall=(WALL,),
            paper="beyond the paper (Section V-E): hold the angle at contact",
        ),
    ]
}

FMIN_VALUES = (3.0, 3.1, 3.2, 3.3, 3.4, 3.5)
PAPER_FMIN_SLOPES = {"upper": 4.004, "lower": -6.062}  # deg/N, Section IV-C.2
PAPER_TRACKING_BOUND_DEG = 1.8
