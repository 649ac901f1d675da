"""The output targets as one registry (derive/targets/registry.py) and the stamp's one table of file
types (derive/codegen/stamp.py): what `derive generate` writes is what is registered."""

from __future__ import annotations

from dataclasses import FrozenInstanceError
from pathlib import Path

import pytest

from derive.codegen.stamp import COMMENT_STYLES, FILE_TYPES, comment_style
from derive.golden import ignored
from derive.targets.registry import TARGETS, build_products, target
from derive.targets.target import Target

from .conftest import ROOT


def test_each_target_has_its_own_name_and_folder():
    assert len({t.name for t in TARGETS}) == len(TARGETS)
    assert len({t.subfolder for t in TARGETS}) == len(TARGETS)
    assert {"bundle", "plant", "python"} <= {t.name for t in TARGETS}
    assert all(isinstance(t, Target) and t.produces and callable(t.write) for t in TARGETS)
    with pytest.raises(FrozenInstanceError):
        TARGETS[0].name = "other"  # type: ignore[misc]


def test_an_unknown_target_is_one_line_naming_the_known_ones():
    assert target("bundle").subfolder == "c"
    known = ", ".join(t.name for t in TARGETS)
    with pytest.raises(ValueError, match=f"no output target 'fortran'; known: {known}$"):
        target("fortran")


def test_the_committed_output_has_a_folder_per_target_and_nothing_else():
    folders = {p.name for p in (ROOT / "generated").iterdir() if p.is_dir()}
    assert folders == {t.subfolder for t in TARGETS}


def test_the_stamp_table_has_a_style_for_every_file_type():
    assert {style for _, style in FILE_TYPES} <= set(COMMENT_STYLES)
    assert comment_style("a/b/tsa_config.h") == "c" and comment_style("Makefile") == "#"
    with pytest.raises(ValueError, match="no stamp comment style for 'x.f90'"):
        comment_style("x.f90")


def test_build_products_of_a_target_are_not_compared():
    assert "build" in build_products()
    assert ignored(Path("c/build/tsa_controller.o")) and ignored(Path("c/build/libtsa.a"))
    assert not ignored(Path("c/tsa_controller.c"))
