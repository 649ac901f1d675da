"""The twisted string's equations: l_s(theta_s) (eq. 1) and the transmission h(theta_s) (eq. 7)."""

from __future__ import annotations

from .common import ModelSX
from .spec import FunctionSpec, make_function


def build(m: ModelSX) -> list[FunctionSpec]:
    return [
        make_function(
            "tsa_string_length",
            [("theta_s", m.theta_s)],
            [("l_s", m.l_s)],
            "l_s(theta_s) = sqrt(l_u^2 - theta_s^2 r_s^2), m (eq. 1).",
        ),
        make_function(
            "tsa_transmission",
            [("theta_s", m.theta_s)],
            [("h", m.h)],
            "h(theta_s) = theta_s r_s^2 / l_s(theta_s), m (eq. 7).",
        ),
    ]
