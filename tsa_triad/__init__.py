"""tsa-triad: the toolchain's public face. It consumes what the user types (the command line) and an
output folder's path; it produces the stages' outputs (through derive and validate) and that folder's
generated functions.

- ``tsa-triad`` (the console script, :func:`tsa_triad.cli.main`): every subcommand of ``python -m derive``
  (``tsa-triad generate``, ``fmu``, ``mjcf``, ``urdf``, ``chain``, ...) and ``python -m validate``'s under
  ``tsa-triad validate`` (``tsa-triad validate run --scenario both``).
- :func:`load`: a generated model function from an output folder, wherever that folder is
  (``tsa_triad.load("generated", "triad_lambda")``), without putting it on ``sys.path``.

In a checkout, the data (templates, parameter files) are the repository's folders; installed from the
wheel they are this package's (``tsa_triad/templates``, ``tsa_triad/params``; see derive/resources.py).
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

__all__ = ["load", "model"]


def model(directory: str | Path) -> ModuleType:
    """The generated Python package of an output folder (``DIR/python``, written by ``generate --out DIR``)
    as a module: ``model(DIR).load(name)``, ``.FUNCTION_NAMES``, ``.PARAMS_SHA256``, ``.PRECISION``."""
    init = Path(directory).resolve() / "python" / "__init__.py"
    if not init.is_file():
        raise FileNotFoundError(
            f"{directory}: expected an output folder of `tsa-triad generate` (with python/__init__.py)"
        )
    name = f"tsa_triad_generated_{abs(hash(str(init)))}"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, init)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def load(directory: str | Path, name: str):
    """The generated CasADi function ``name`` (e.g. ``"triad_lambda"``) of the output folder ``directory``."""
    return model(directory).load(name)
