"""Scalar control laws of the cascade that have no symbolic model: eq. 12."""

from __future__ import annotations


def deadband(c: float, b: float, h: float) -> float:
    """Eq. 12 as the paper means it (errata 'deadband'), with the motor controller's dead
    zone b and threshold 0 <= h <= b: b if h <= c < b, -b if -b < c <= -h,
    0 if -h < c < h, c otherwise; b = 0 disables the compensator."""
    if b <= 0:
        return c
    if h <= c < b:
        return b
    if -b < c <= -h:
        return -b
    if -h < c < h:
        return 0.0
    return c
