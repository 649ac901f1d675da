"""The Jinja environment of every target and the (template, output) pair its lists are made of."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import jinja2

from ..resources import TEMPLATES


@cache
def environment() -> jinja2.Environment:
    """One environment per process: its templates are compiled once (0.7 s a generation otherwise), and
    Jinja's loader still reloads a template whose file changed."""
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(TEMPLATES)),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
    )


@dataclass(frozen=True)
class TemplateFile:
    """One rendered output: ``template`` under templates/, ``output`` relative to the target's folder."""

    template: str
    output: str
