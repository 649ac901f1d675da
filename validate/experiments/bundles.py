"""The parameter files and generated bundles the runs use, cached under build/validate: a variant of a
file (dotted-key changes, written only once validated), its auto-gains twin, and the bundle generated
once per file hash and generator sources.

Every scenario, study and Dask worker asks here for the same few files and bundles, often at once: a
variant is rewritten only when its text changes, and a bundle is generated in a folder of its own and
renamed into place, so no process ever reads another's half-written file.
"""

from __future__ import annotations

import os
import shutil
import tomllib
from pathlib import Path

from derive.cache_key import cache_key
from derive.codegen.config import CodegenConfig
from derive.generate import generate
from derive.params import Params, dump_params, load, parse, patched
from derive.resources import BUILD
from derive.staging import write_text_atomic
from derive.synthesis.resolve import resolve

CACHE = BUILD / "validate"


def variant(
    base: Path | str, changes: dict[str, object], name: str, directory: Path, remove: tuple[str, ...] = ()
) -> Path:
    """Write a parameter file: ``base`` with dotted-key changes (and dotted keys removed), under
    ``directory``."""
    doc = patched(tomllib.loads(Path(base).read_text()), {"name": name, **changes}, remove)
    directory.mkdir(parents=True, exist_ok=True)
    out = directory / f"{name}.toml"
    text = dump_params(doc)
    parse(tomllib.loads(text), str(out))  # validate before writing
    if not out.exists() or out.read_text() != text:
        write_text_atomic(out, text)  # workers may write the same variant at once
    return out


def bundle_for(params_file: Path | str) -> tuple[Params, Path]:
    """Generated output folder for a parameter file (cached by its hash and the generator's sources)."""
    p = resolve(load(params_file))  # control.gains = "auto": the synthesized numbers (cached)
    out = CACHE / f"gen-{p.name}-{cache_key(p.sha256, length=12)}"
    if not (out / "c" / "tsa_controller.c").exists():
        # Into a folder of this process's own, then renamed into place: another process generating the
        # same bundle (a Dask worker, a parallel test) never sees a half-written one.
        tmp = out.with_name(f"{out.name}.{os.getpid()}.tmp")
        shutil.rmtree(tmp, ignore_errors=True)
        generate(p, tmp, CodegenConfig())
        try:
            tmp.rename(out)
        except OSError:
            if (out / "c" / "tsa_controller.c").exists():  # another process was first: the same bundle
                shutil.rmtree(tmp, ignore_errors=True)
            else:  # a leftover without its bundle
                shutil.rmtree(out, ignore_errors=True)
                tmp.rename(out)
    return p, out


def auto_params_file(params_file: Path | str, directory: Path = CACHE / "auto") -> Path:
    """The parameter file with control.gains = "auto" in place of its gains (the KEY_auto rows)."""
    base = load(params_file)
    if base.control.gains == "auto":
        return Path(params_file)
    return variant(
        params_file,
        {"control.gains": "auto"},
        f"{base.name}_auto",
        directory,
        remove=("control.kps", "control.kw", "control.windup", "control.tracking"),
    )
