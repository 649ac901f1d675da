"""Where the toolchain's files live: its data (templates, parameter files) and its work folder (caches).

In a checkout both are the repository root: ``templates/``, ``params/`` and ``build/`` next to
``derive/``. Installed from the wheel, the data are package data of ``tsa_triad`` (``tsa_triad/templates``,
``tsa_triad/params``: pyproject.toml maps the repository's folders there) and the work folder is the
current directory, or ``$TSA_TRIAD_WORK`` where set, so that nothing is ever written into site-packages.
The harness's own C sources and the report template are package data of ``validate`` in both cases.
"""

from __future__ import annotations

import os
from pathlib import Path

PACKAGES_PARENT = Path(__file__).resolve().parent.parent  # the checkout, or site-packages


def is_checkout(root: Path = PACKAGES_PARENT) -> bool:
    """True where ``root`` is the repository (its templates and pyproject.toml beside derive/)."""
    return (
        (root / "templates").is_dir() and (root / "pyproject.toml").is_file() and (root / "derive").is_dir()
    )


CHECKOUT = is_checkout()
DATA = PACKAGES_PARENT if CHECKOUT else PACKAGES_PARENT / "tsa_triad"
TEMPLATES = DATA / "templates"
PARAMS = DATA / "params"
WORK = PACKAGES_PARENT if CHECKOUT else Path(os.environ.get("TSA_TRIAD_WORK", os.getcwd())).resolve()
BUILD = WORK / "build"


def data_path(relative: str | Path) -> Path:
    """A path that names the toolchain's own data (``params/paper_auto.toml``) resolved where it lives:
    unchanged when absolute or present relative to the current directory, or when the data have no such
    file either (so that an error names the path the user gave)."""
    path = Path(relative)
    if path.is_absolute() or path.exists() or not (DATA / path).exists():
        return path
    return DATA / path
