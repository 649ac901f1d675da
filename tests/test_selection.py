"""The harness's own C3 (validate/loop/selection.py, from the paper's eq. 6 and its lines 1-7) against
derive/'s (derive/model/allocation.py, the algebra the generated C comes from): two implementations
written apart, equal on every sign pattern and on random joints."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from derive.constants import DET_MIN
from derive.model.allocation import force_matrix_entries, select_column
from validate.loop.selection import SURVIVOR, force_matrix, select

F_MIN = 3.0


def _matrix_for(pattern: tuple[bool, bool, bool], rng: np.random.Generator) -> np.ndarray:
    """A force matrix whose three tested entries (f_23, f_31, f_12) fall on the given sides of f_min."""
    F = rng.uniform(0.0, 10.0, (3, 3))
    for (row, col), above in zip(((1, 2), (2, 0), (0, 1)), pattern, strict=True):
        F[row, col] = F_MIN + rng.uniform(0.1, 5.0) if above else F_MIN - rng.uniform(0.1, 3.0)
    return F


@pytest.mark.parametrize("pattern", list(itertools.product((True, False), repeat=3)))
def test_the_survivor_table_is_the_printed_rule_on_every_sign_pattern(pattern):
    rng = np.random.default_rng(sum(b << k for k, b in enumerate(pattern)))
    for _ in range(20):
        F = _matrix_for(pattern, rng)
        assert select(F, F_MIN) == select_column(F, F_MIN) == SURVIVOR[pattern]


def test_line_4_is_inclusive_and_lines_2_3_are_strict():
    """f_12 = f_min clears s_1 (>=), f_23 = f_min or f_31 = f_min does not clear s_2 or s_3 (>)."""
    F = np.full((3, 3), 5.0)
    F[1, 2], F[2, 0], F[0, 1] = F_MIN, F_MIN, F_MIN
    assert select(F, F_MIN) == select_column(F, F_MIN) == SURVIVOR[(False, False, True)] == 1


def test_the_tie_fallback_takes_the_admissible_column_of_least_total_tension():
    F = np.full((3, 3), F_MIN)  # every column at f_min: the printed rule clears all three
    F[:, 0] += 1e-3
    F[:, 2] += 2e-3
    F[1, 2], F[2, 0], F[0, 1] = F_MIN + 1e-12, F_MIN + 1e-12, F_MIN + 1e-12
    assert SURVIVOR[(True, True, True)] is None and select(F, F_MIN) is None
    assert select(F, F_MIN, 1e-9) == select_column(F, F_MIN, 1e-9) == 1


def test_force_matrix_equals_the_allocations_algebra_and_produces_the_torque():
    rng = np.random.default_rng(7)
    for _ in range(200):
        J = rng.normal(0.0, 0.02, (2, 3))
        tau = rng.normal(0.0, 0.05, 2)
        F = force_matrix(J, tau, F_MIN, DET_MIN)
        ref = np.array(force_matrix_entries(J, tau, F_MIN), dtype=float)
        np.testing.assert_allclose(F, ref, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(-J @ F, np.repeat(tau[:, None], 3, axis=1), atol=1e-12)
        assert np.all(np.diag(F) == F_MIN)


def test_a_degenerate_column_gets_no_tensions():
    J = np.array([[1.0, 2.0, 2.0], [0.5, 1.0, 1.0]])  # strings 2 and 3 pull alike: column 1's det is 0
    F = force_matrix(J, np.array([0.01, 0.02]), F_MIN, DET_MIN)
    assert F[0, 0] == F_MIN and F[1, 0] == 0.0 and F[2, 0] == 0.0
