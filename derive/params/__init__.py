"""Parameter files: TOML in, one validated, typed :class:`Params` out (SI units).

Consumes: a ``params/*.toml`` file (or an already parsed document).
Produces: :class:`Params`, the one source of truth of every later stage.
The key names are a contract shared with other tools: keys may be added, never
renamed. Every validation failure raises :class:`ParamsError`, whose message is one
line naming the key, the value and what was expected.
"""

from .rules import parse, rest_string_length, stroke_limit_ratio
from .schema import (
    AUTO_GAIN_KEYS,
    CONTROL_DEFAULTS,
    DRIVE_DEFAULTS,
    GAIN_MODES,
    LIMIT_DEFAULTS,
    MAX_MAGNITUDE,
    MIN_POSITIVE,
    OUTPUT_MODES,
)
from .sections import (
    Control,
    Drive,
    Envelope,
    Follower,
    Gains,
    Geometry,
    Limits,
    Motor,
    Observer,
    Sensors,
    StringParams,
)
from .toml_io import dump_params, load, parse_as_file, patched
from .types import Params, ParamsError

__all__ = [
    "AUTO_GAIN_KEYS",
    "CONTROL_DEFAULTS",
    "DRIVE_DEFAULTS",
    "GAIN_MODES",
    "LIMIT_DEFAULTS",
    "MAX_MAGNITUDE",
    "MIN_POSITIVE",
    "OUTPUT_MODES",
    "Control",
    "Drive",
    "Envelope",
    "Follower",
    "Observer",
    "Gains",
    "Geometry",
    "Limits",
    "Motor",
    "Params",
    "ParamsError",
    "Sensors",
    "StringParams",
    "dump_params",
    "load",
    "parse",
    "parse_as_file",
    "patched",
    "rest_string_length",
    "stroke_limit_ratio",
]
