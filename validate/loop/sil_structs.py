"""The ctypes mirror of csrc/sil_loop.c's run-time structures: ``sil_event``, ``sil_config`` and
``sil_state`` (the plant's ``tsa_plant_state``), field for field and in the C's order, so that
``sil_run`` reads the configuration Python writes. The C's limits SIL_MAX_EVENTS and SIL_MAX_DELAY
size the event array and bound the command delay.
"""

from __future__ import annotations

import ctypes

MAX_EVENTS = 4  # csrc/sil_loop.c SIL_MAX_EVENTS: the events array of sil_config
MAX_DELAY = 4  # csrc/sil_loop.c SIL_MAX_DELAY: control periods a command may wait
# The motors' and drive's numbers, in tsa_plant.h's tsa_plant_config order: sil_config starts with them.
MOTOR_FIELDS = (
    "motor_inertia",
    "coulomb_friction",
    "torque_constant",
    "max_velocity",
    "max_acceleration",
    "max_current",
    "motor_angle_stop",
    "drive_kp",
    "drive_ki",
    "drive_deadband",
)


class SilEvent(ctypes.Structure):
    """sil_event: one scheduled fault or non-fault event (kind, axis or string, [start, stop), value)."""

    _fields_ = [
        ("kind", ctypes.c_int32),
        ("channel", ctypes.c_int32),
        ("start", ctypes.c_int64),
        ("stop", ctypes.c_int64),
        ("value", ctypes.c_double),
        ("stiffness", ctypes.c_double),
        ("damping", ctypes.c_double),
    ]


class SilConfig(ctypes.Structure):
    """sil_config: motors, drive, sensors, events and the engine, estimator, f_min and pretension hooks of
    one run."""

    _fields_ = (
        [
            (n, ctypes.c_double)
            for n in (
                *MOTOR_FIELDS,
                "dt_control",
                "angle_noise",
                "angle_quantum",
                "force_noise",
                "force_quantum",
                "stop_motor_angle",
            )
        ]
        + [
            (n, ctypes.c_int32)
            for n in ("velocity_mode", "substeps", "smoothing", "log_every", "drive_first_order")
        ]
        + [
            ("seed", ctypes.c_uint64),
            ("n_events", ctypes.c_int32),
            ("events", SilEvent * MAX_EVENTS),
            ("engine", ctypes.c_void_p),
            ("estimator_fn", ctypes.c_void_p),
            ("estimator", ctypes.c_void_p),
            ("set_f_min_fn", ctypes.c_void_p),
            ("plant_params", ctypes.c_double * 16),
            ("command_delay", ctypes.c_int32),
            ("pretensioned_fn", ctypes.c_void_p),
        ]
    )


class SilState(ctypes.Structure):
    """sil_state (tsa_plant_state; each segment's in the chain loop too): joint angles and rates, motor
    angles and rates, the drives' integrals, and the string tensions of the last evaluation."""

    _fields_ = [
        (n, ctypes.c_double * k)
        for n, k in (
            ("theta", 2),
            ("theta_dot", 2),
            ("theta_s", 3),
            ("omega", 3),
            ("drive_integral", 3),
            ("force", 3),
        )
    ]
