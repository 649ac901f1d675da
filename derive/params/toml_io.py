"""Reading a parameter file from disk and writing a parameter document back as TOML."""

from __future__ import annotations

import hashlib
import tomllib
from pathlib import Path

from .schema import parse
from .types import Params, ParamsError


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v + '"'
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return str(v)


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
