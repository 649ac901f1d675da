"""The schema of a parameter file: section -> key -> (kind, unit), the check of one value against its
kind (finite, in range, of the right shape), the defaults of the optional keys and tables, and the reading
of one table against it. Every failure is one :class:`ParamsError` line. The rules across keys and the
assembly of :class:`~derive.params.types.Params` are in :mod:`derive.params.rules`."""

from __future__ import annotations

import dataclasses
import math
import re
from typing import Any

from .sections import (
    ANY,
    GAIN_PHASES,
    KEY,
    NONNEG,
    OPTIONAL_TABLES,
    POS,
    TABLES,
    KeySpec,
)
from .types import ParamsError


def _declared(cls: type) -> dict[str, tuple[dataclasses.Field, KeySpec]]:
    return {f.name: (f, f.metadata[KEY]) for f in dataclasses.fields(cls) if KEY in f.metadata}


# The schema: table -> key -> (kind, unit), read off the declarations of derive/params/sections.py.
_DECLARED = {table: _declared(cls) for table, cls in TABLES.items()}
_SCHEMA: dict[str, dict[str, tuple[str, str]]] = {
    table: {name: (spec.kind, spec.unit) for name, (_, spec) in keys.items()}
    for table, keys in _DECLARED.items()
}
# The defaults a table's absent keys take: the declared fields' own (a computed one the loader passes).
DEFAULTS: dict[str, dict[str, Any]] = {
    table: {name: f.default for name, (f, _) in keys.items() if f.default is not dataclasses.MISSING}
    for table, keys in _DECLARED.items()
}
# What a key means and, for a default the loader computes, how (docs/parameters.md's key table).
MEANINGS: dict[str, str] = {
    f"{table}.{name}": spec.meaning + (f" {GAIN_PHASES[table]}" if table in GAIN_PHASES else "")
    for table, keys in _DECLARED.items()
    for name, (_, spec) in keys.items()
}
COMPUTED_DEFAULTS: dict[str, str] = {
    f"{table}.{name}": spec.computed
    for table, keys in _DECLARED.items()
    for name, (_, spec) in keys.items()
    if spec.computed
}
_TOP_LEVEL = {"name", *(table for table in TABLES if "." not in table)}
CONTROL_DEFAULTS = DEFAULTS["control"]
DRIVE_DEFAULTS = DEFAULTS["drive"]
LIMIT_DEFAULTS = DEFAULTS["limits"]
CONTACT_REACTIONS = ("continue", "stop", "comply")
_PREFIX = re.compile(r"[a-z][a-z0-9_]{0,15}")
_C_RESERVED = {
    "auto",
    "break",
    "case",
    "char",
    "const",
    "continue",
    "default",
    "do",
    "double",
    "else",
    "enum",
    "extern",
    "float",
    "for",
    "goto",
    "if",
    "inline",
    "int",
    "long",
    "register",
    "restrict",
    "return",
    "short",
    "signed",
    "sizeof",
    "static",
    "struct",
    "switch",
    "typedef",
    "union",
    "unsigned",
    "void",
    "volatile",
    "while",
    "casadi",
}
GAIN_MODES = ("manual", "auto")
AUTO_GAIN_KEYS = ("control.kps", "control.kw", "control.windup", "control.tracking")
OUTPUT_MODES = ("velocity", "current")


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


# No quantity of this device comes near these; beyond them the model's arithmetic overflows.
MAX_MAGNITUDE = 1e9
MIN_POSITIVE = 1e-12


def _check_magnitude(key: str, value: Any, unit_text: str, source: str, raw: Any = None) -> None:
    if abs(value) > MAX_MAGNITUDE or (value != 0 and abs(value) < MIN_POSITIVE):
        raise ParamsError(
            key,
            raw if raw is not None else value,
            f"a magnitude between {MIN_POSITIVE:g} and {MAX_MAGNITUDE:g} (or 0){unit_text}",
            source,
        )


def _check(key: str, value: Any, kind: str, unit: str, source: str) -> Any:
    unit_text = f" in {unit}" if unit else ""
    if kind in (POS, NONNEG, ANY):
        if not _is_number(value):
            raise ParamsError(key, value, f"a number{unit_text}", source)
        if not math.isfinite(value):
            raise ParamsError(key, value, f"a finite number{unit_text}", source)
        _check_magnitude(key, value, unit_text, source)
        if kind == POS and value <= 0:
            raise ParamsError(key, value, f"a positive number{unit_text}", source)
        if kind == NONNEG and value < 0:
            raise ParamsError(key, value, f"a non-negative number{unit_text}", source)
        return float(value)
    if kind == "int>=2":
        if not isinstance(value, int) or isinstance(value, bool) or not 2 <= value <= 64:
            raise ParamsError(key, value, "an integer number of strings from 2 to 64", source)
        return value
    if kind in ("window", "order"):
        lo, hi = (3, 255) if kind == "window" else (1, 5)
        if not isinstance(value, int) or isinstance(value, bool) or not lo <= value <= hi:
            raise ParamsError(key, value, f"an integer from {lo} to {hi}", source)
        return value
    if kind in ("range", "range+"):
        ok = (
            isinstance(value, list)
            and len(value) == 2
            and all(_is_number(v) and math.isfinite(v) for v in value)
        )
        if not ok or not value[0] <= value[1] or (kind == "range+" and value[0] <= 0):
            raise ParamsError(
                key,
                value,
                f"[min, max] with {'0 < ' if kind == 'range+' else ''}min <= max{unit_text}",
                source,
            )
        for v in value:
            _check_magnitude(key, v, unit_text, source, value)
        return (float(value[0]), float(value[1]))
    if kind == "bool":
        if not isinstance(value, bool):
            raise ParamsError(key, value, "true or false", source)
        return value
    if kind == "gains":
        if value not in GAIN_MODES:
            raise ParamsError(key, value, 'one of "manual", "auto"', source)
        return value
    if kind == "prefix":
        if not isinstance(value, str) or not _PREFIX.fullmatch(value) or value in _C_RESERVED:
            raise ParamsError(
                key,
                value,
                "a C identifier prefix: a lowercase letter, then up to 15 lowercase "
                "letters, digits or '_', not a C keyword",
                source,
            )
        return value
    if kind == "contact":
        if value not in CONTACT_REACTIONS:
            raise ParamsError(key, value, f"one of {', '.join(repr(r) for r in CONTACT_REACTIONS)}", source)
        return value
    if kind == "output":
        if value not in OUTPUT_MODES:
            raise ParamsError(key, value, 'one of "velocity", "current"', source)
        return value
    if kind == "vec3":
        if not isinstance(value, list) or len(value) != 3 or not all(_is_number(v) for v in value):
            raise ParamsError(key, value, f"a list of 3 numbers{unit_text}", source)
        if not all(math.isfinite(v) for v in value):
            raise ParamsError(key, value, f"3 finite numbers{unit_text}", source)
        for v in value:
            _check_magnitude(key, v, unit_text, source, value)
        return tuple(float(v) for v in value)
    if kind == "mat3":
        ok = (
            isinstance(value, list)
            and len(value) == 3
            and all(
                isinstance(row, list) and len(row) == 3 and all(_is_number(v) for v in row) for row in value
            )
        )
        if not ok:
            raise ParamsError(key, value, f"a 3x3 list of lists of numbers{unit_text}", source)
        if not all(math.isfinite(v) for row in value for v in row):
            raise ParamsError(key, value, f"a 3x3 matrix of finite numbers{unit_text}", source)
        for row in value:
            for v in row:
                _check_magnitude(key, v, unit_text, source, value)
        return tuple(tuple(float(v) for v in row) for row in value)
    raise AssertionError(kind)


def _section(doc: dict, path: str, source: str, optional: bool = False) -> dict:
    node: Any = doc
    for part in path.split("."):
        if not isinstance(node, dict) or part not in node:
            if optional:
                return {}
            raise ParamsError(path, None, f"a [{path}] table", source)
        node = node[part]
    if not isinstance(node, dict):
        raise ParamsError(path, node, f"a [{path}] table", source)
    return node


def _read_section(doc: dict, path: str, source: str, computed: dict | None = None) -> dict[str, Any]:
    """The values of table ``path``: each key checked against its kind, an absent one its declared default
    or, for a key whose default the loader computes, ``computed``'s."""
    table = _section(doc, path, source, optional=path in OPTIONAL_TABLES)
    defaults = {**DEFAULTS[path], **(computed or {})}
    schema = _SCHEMA[path]
    subtables = {p.split(".", 1)[1] for p in _SCHEMA if p.startswith(path + ".")}
    for key in table:
        if key not in schema and key not in subtables:
            raise ParamsError(
                f"{path}.{key}", table[key], f"no such key (known: {', '.join(schema)})", source
            )
    values: dict[str, Any] = {}
    for key, (kind, unit) in schema.items():
        if key not in table:
            if key in defaults:
                values[key] = defaults[key]
                continue
            raise ParamsError(
                f"{path}.{key}", None, f"a value (missing key){' in ' + unit if unit else ''}", source
            )
        values[key] = _check(f"{path}.{key}", table[key], kind, unit, source)
    return values
