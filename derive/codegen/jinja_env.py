"""The Jinja environment of every target and the renderer of explicit (template, output) lists."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import jinja2

ROOT = Path(__file__).resolve().parents[2]
TEMPLATES = ROOT / "templates"


def environment() -> jinja2.Environment:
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


def render(files: tuple[TemplateFile, ...], context: Mapping[str, Any], out_dir: Path) -> list[str]:
    """Render each template with ``context`` into ``out_dir``; returns the written output names."""
    env = environment()
    out_dir.mkdir(parents=True, exist_ok=True)
    for f in files:
        (out_dir / f.output).write_text(env.get_template(f.template).render(**context))
    return [f.output for f in files]
