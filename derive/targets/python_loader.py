"""``OUT/python/``: every generated function as a serialized CasADi Function and a loader.

Consumes: all kinds of functions. Produces: ``NAME.casadi`` per function and ``__init__.py``
(``load(name)``, ``load_all()``), the same maths as the C.
"""

from __future__ import annotations

from pathlib import Path

from ..codegen.stamp import Stamped, stamp
from ..functions import FunctionSpec
from .target import Target

_LOADER = '''"""Loader for the generated model functions as CasADi Functions (same maths as the C)."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import casadi

FUNCTION_NAMES = ({names},)
PARAMS_SHA256 = {sha!r}
PRECISION = {precision!r}


@lru_cache(maxsize=None)
def load(name: str) -> casadi.Function:
    """The generated function ``name`` (e.g. "triad_lambda")."""
    if name not in FUNCTION_NAMES:
        raise KeyError(f"no generated function {{name!r}}; known: {{FUNCTION_NAMES}}")
    text = (Path(__file__).with_name(name + ".casadi")).read_text().strip()
    return casadi.Function.deserialize(text)


def load_all() -> dict[str, casadi.Function]:
    return {{n: load(n) for n in FUNCTION_NAMES}}
'''


def write_python(p: Stamped, precision: str, specs: list[FunctionSpec], out_py: Path) -> list[str]:
    """Write the serialized functions and the loader into ``out_py``; returns the written names."""
    out_py.mkdir(parents=True, exist_ok=True)
    for spec in specs:
        (out_py / f"{spec.name}.casadi").write_text(spec.function.serialize() + "\n")
    names = ", ".join(repr(s.name) for s in specs)
    (out_py / "__init__.py").write_text(
        stamp(p, precision, "#") + _LOADER.format(names=names, sha=p.sha256, precision=precision)
    )
    return [*(f"{s.name}.casadi" for s in specs), "__init__.py"]


TARGET = Target(
    "python",
    "python",
    "every generated function as a serialized CasADi Function, and a loader",
    lambda i, folder: write_python(i.params, i.precision, i.specs(), folder),
)
