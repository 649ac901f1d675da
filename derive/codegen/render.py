"""Rendering an explicit list of (template, output) pairs, each output stamped by the renderer:
the comment style follows the output's extension and the stamp names the template."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .jinja_env import TemplateFile, environment
from .stamp import Stamped, comment_style, stamp


def render(
    files: tuple[TemplateFile, ...],
    context: Mapping[str, Any],
    out_dir: Path,
    origin: Stamped,
    precision: str,
) -> list[str]:
    """Render each template with ``context`` into ``out_dir``; returns the written output names."""
    env = environment()
    out_dir.mkdir(parents=True, exist_ok=True)
    for f in files:
        head = stamp(origin, precision, comment_style(f.output), f"templates/{f.template}")
        (out_dir / f.output).parent.mkdir(parents=True, exist_ok=True)
        (out_dir / f.output).write_text(head + "\n" + env.get_template(f.template).render(**context))
    return [f.output for f in files]
