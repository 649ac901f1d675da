"""The mutation run's catalog (tests/mutants/): every mutant applies to this tree exactly once and names
tests that exist, at least 50 across the areas the issue lists, and a quick subset for CI."""

from __future__ import annotations

from tests.mutants.catalog import MUTANTS, QUICK
from tests.mutants.runner import MutantError, apply, check


def test_every_mutant_applies_exactly_once_and_names_existing_tests():
    assert check(list(MUTANTS)) == []
    assert len(MUTANTS) >= 50 and len({m.id for m in MUTANTS}) == len(MUTANTS)
    areas = {m.area.split(":")[0] for m in MUTANTS}
    assert {
        "model",
        "controller",
        "synthesis",
        "identification",
        "chain",
        "exports",
        "Monte Carlo",
        "report",
        "golden checker",
        "loader",
    } <= areas, areas
    assert len(QUICK) >= 12 and set(QUICK) <= {m.id for m in MUTANTS}
    assert len({m.area.split(":")[0] for m in MUTANTS if m.id in QUICK}) >= 8


def test_a_text_not_found_exactly_once_is_refused(tmp_path):
    m = MUTANTS[0]
    (tmp_path / m.file).parent.mkdir(parents=True)
    (tmp_path / m.file).write_text("nothing to mutate\n")
    try:
        apply(m, tmp_path)
    except MutantError as err:
        assert "exactly once" in str(err)
    else:
        raise AssertionError("applied a mutant whose text is missing")
