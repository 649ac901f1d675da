"""Reading a parameter file from disk and writing a parameter document back as TOML."""

from __future__ import annotations

import copy
import hashlib
import tomllib
from pathlib import Path

from .rules import parse
from .types import Params, ParamsError


def _toml_value(v: object) -> str:
    """TOML of a scalar or a list: strings escaped, floats as repr (nan, inf and -inf are TOML too)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"no TOML for {type(v).__name__}")


def dump_params(doc: dict) -> str:
    """TOML text of a parameter document (nested tables of scalars and lists)."""
    lines: list[str] = []

    def table(prefix: str, d: dict) -> None:
        if prefix:
            lines.append(f"\n[{prefix}]")
        for k, v in d.items():
            if not isinstance(v, dict):
                lines.append(f"{k} = {_toml_value(v)}")
        for k, v in d.items():
            if isinstance(v, dict):
                table(f"{prefix}.{k}" if prefix else k, v)

    table("", doc)
    return "\n".join(lines).lstrip() + "\n"


def patched(doc: dict, changes: dict[str, object] | None = None, remove: tuple[str, ...] = ()) -> dict:
    """A deep copy of a parameter document with dotted keys removed (absent ones ignored) and dotted-key
    changes set ("control.tracking.kp": 1000.0), the tables on the way created where missing."""
    out = copy.deepcopy(doc)
    for dotted in remove:
        node = out
        *path, last = dotted.split(".")
        for part in path:
            node = node.get(part, {})
        node.pop(last, None)
    for dotted, value in (changes or {}).items():
        node = out
        *path, last = dotted.split(".")
        for part in path:
            node = node.setdefault(part, {})
        node[last] = value
    return out


def load(path: str | Path) -> Params:
    """Read and validate a parameter file."""
    path = Path(path)
    source = str(path)
    try:
        data = path.read_bytes()
    except OSError as err:
        raise ParamsError("params", source, f"a readable file ({err.strerror})") from None
    try:
        doc = tomllib.loads(data.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise ParamsError("params", source, f"valid TOML ({err})") from None
    return parse(doc, source, hashlib.sha256(data).hexdigest())


def parse_as_file(doc: dict, source: str) -> Params:
    """A document loaded as the file :func:`dump_params` writes of it would be (its sha256 that text's)."""
    text = dump_params(doc)
    return parse(tomllib.loads(text), source, hashlib.sha256(text.encode()).hexdigest())
