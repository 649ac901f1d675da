"""Each errata verdict, asserted: a wrong transcription or a wrong derivation fails loudly.

The expected verdicts come from working the paper by hand (see the module
docstrings of derive.kinematics, derive.dynamics, derive.tsa), not from the
errata module's output."""

from __future__ import annotations

import json

import pytest

from derive import errata

from .conftest import ROOT

EXPECTED = {
    ("3", "R_2"): False,
    ("4", "lambda_1"): True,
    ("4", "lambda_2"): False,
    ("4", "lambda_3"): False,
    ("5", "J_v"): True,
    ("5", "J_omega"): True,
    ("5", "D"): True,
    ("5", "C"): False,
    ("5", "G"): True,
    ("6", "F"): True,
    ("7", "h"): False,
    ("7", "k"): True,
    ("2", "l_min"): False,
    ("12", "deadband"): False,
    ("13", "f_max_tsa"): True,
    ("14", "p_dot_tsa"): True,
    ("15", "f_max_leadscrew"): True,
    ("16", "p_dot_leadscrew"): True,
    ("17", "f_max_direct"): True,
    ("18", "p_dot_direct"): True,
}


@pytest.fixture(scope="module")
def computed():
    """errata.all_verdicts() once for the module, in its order (SymPy's comparisons take a minute)."""
    return errata.all_verdicts()


@pytest.fixture(scope="module")
def verdicts(computed):
    return {(v.equation, v.quantity): v for v in computed}


def test_every_required_quantity_has_the_expected_verdict(verdicts):
    for key, agrees in EXPECTED.items():
        assert key in verdicts, key
        assert verdicts[key].agrees is agrees, (key, verdicts[key].detail)
        assert verdicts[key].detail


def test_committed_errata_match(computed):
    committed = json.loads((ROOT / "generated" / "errata.json").read_text())
    assert [(d["equation"], d["quantity"], d["agrees"], d["detail"]) for d in committed] == [
        (v.equation, v.quantity, v.agrees, v.detail) for v in computed
    ]
    assert set(committed[0]) == {"equation", "quantity", "agrees", "detail"}


def test_disagreements_carry_evidence(verdicts):
    for key, v in verdicts.items():
        if not v.agrees:
            assert "counterexample" in v.detail or "mismatch" in v.detail, key


def test_checker_accepts_identical_and_rejects_perturbed_forms():
    """The checker itself: a form equals itself, and a one-term perturbation is caught."""
    from derive.model import kinematics
    from derive.model import symbols as S

    lam2 = kinematics.string_lengths_squared()[1]
    assert errata._compare(lam2, lam2)[0]
    assert not errata._compare(lam2 + S.r**2 * 1e-3, lam2)[0]
