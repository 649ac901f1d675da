"""The identification's log (``python -m validate identify --log FILE``): its CSV format, read and written.

Columns :data:`LOG_COLUMNS` (s, rad, N, rad; at least identify.MIN_RATE_HZ), optionally followed by
:data:`ESTIMATE_COLUMNS` (N m), from the harness (``validate run --log DIR``, :func:`write_run_log`) or from
hardware. validate/experiments/identify.py fits the strings and the follower to it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

MIN_ROWS = 100  # a log shorter than this cannot excite the regressor
LOG_COLUMNS = (
    "t",
    "theta_1",
    "theta_2",
    "force_top",
    "force_left",
    "force_right",
    "motor_angle_top",
    "motor_angle_left",
    "motor_angle_right",
)
# Optional: the bundle's external-torque estimate (PREFIX_controller_external_torque, N m per axis) as two
# more columns. Rows where it exceeds BASE's contact threshold, and the observer's settling after them, are
# left out of the follower's fit: a push during the excitation is no part of the follower's dynamics.
ESTIMATE_COLUMNS = ("external_torque_1", "external_torque_2")


class IdentifyError(ValueError):
    """Bad input to the identification: one line naming what and what was expected."""


@dataclass
class Log:
    t: np.ndarray
    theta: np.ndarray  # n x 2
    force: np.ndarray  # n x 3
    motor_angle: np.ndarray  # n x 3
    external_torque: np.ndarray | None = None  # n x 2 (N m): the observer's estimate, when the log has it


def read_log(path: Path, warn=None) -> Log:
    """The CSV log (header :data:`LOG_COLUMNS`). A row with a non-finite value (a dropped sample, NaN or
    inf) is left out, with one warning through ``warn`` (default: a line on stderr) that gives their count
    and the first one's line number; a cell that is no number, a short row or fewer than
    :data:`MIN_ROWS` usable rows is an IdentifyError naming the line and column."""
    path = Path(path)
    where = f"--log = {str(path)!r}"
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as err:
        reason = getattr(err, "strerror", None) or "not text"
        raise IdentifyError(f"{where}: expected a readable CSV file ({reason})") from None
    header = tuple(lines[0].strip().split(",")) if lines else ()
    if header not in (LOG_COLUMNS, LOG_COLUMNS + ESTIMATE_COLUMNS):
        raise IdentifyError(
            f"{where}: header {','.join(header)!r}: expected {','.join(LOG_COLUMNS)!r}, optionally followed "
            f"by {','.join(ESTIMATE_COLUMNS)!r}"
        )
    rows, dropped = [], []
    for number, line in enumerate(lines[1:], start=2):  # file line numbers, the header is 1
        if not line.strip():
            continue
        cells = line.split(",")
        if len(cells) != len(header):
            raise IdentifyError(f"{where}: line {number}: {len(cells)} values, expected {len(header)}")
        values = []
        for column, cell in zip(header, cells, strict=True):
            try:
                values.append(float(cell))
            except ValueError:
                raise IdentifyError(
                    f"{where}: line {number}, column {column}: {cell.strip()!r} is not a number"
                ) from None
        if all(math.isfinite(v) for v in values):
            rows.append(values)
        else:
            dropped.append(number)
    if dropped:
        (warn or _stderr)(
            f"warning: {where}: left out {len(dropped)} row(s) with a non-finite value (the first on line "
            f"{dropped[0]})"
        )
    if len(rows) < MIN_ROWS:
        raise IdentifyError(f"{where}: expected at least {MIN_ROWS} rows of finite values, found {len(rows)}")
    data = np.array(rows, float)
    if np.any(np.diff(data[:, 0]) <= 0):
        raise IdentifyError(f"{where}: expected increasing times in column t")
    return Log(
        data[:, 0], data[:, 1:3], data[:, 3:6], data[:, 6:9], data[:, 9:11] if len(header) > 9 else None
    )


def _stderr(message: str) -> None:
    import sys

    print(message, file=sys.stderr)


def write_log(path: Path, t, theta, force, motor_angle, external_torque=None) -> Path:
    """The CSV log; with ``external_torque`` (n x 2, N m: the observer's estimate) its two columns too."""
    columns = LOG_COLUMNS if external_torque is None else LOG_COLUMNS + ESTIMATE_COLUMNS
    data = np.column_stack(
        [t, theta, force, motor_angle, *([] if external_torque is None else [external_torque])]
    )
    np.savetxt(path, data, delimiter=",", header=",".join(columns), comments="", fmt="%.10g")
    return path


def write_run_log(path: Path, result) -> Path:
    """A harness run (validate.experiments.runner.run) as the CSV log: the measured angles and tensions, the
    motor angles and, when its bundle has the observer, the observer's estimate."""
    log = result.log
    return write_log(
        path,
        log["t"],
        log.stack("theta_meas", 2),
        log.stack("force_meas", 3),
        log.stack("motor_angle", 3),
        log.stack("external_torque_estimate", 2) if result.params.control.observer else None,
    )
