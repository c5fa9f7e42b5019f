"""T-norms and S-norms against hand-computed values (formulas in fuzzy/norms.py, as in fuzzylite)."""

from __future__ import annotations

import numpy as np
import pytest

from fuzzy.norms import SNORMS, TNORMS, snorm, tnorm
from tests.tolerances import FUZZY_EXACT_TOL

A, B = 0.3, 0.6

T_CASES = {
    "min": [((A, B), 0.3)],
    "prod": [((A, B), 0.18)],
    "bounded_difference": [((A, B), 0.0), ((0.7, 0.6), 0.3)],
    "drastic_product": [((A, B), 0.0), ((1.0, 0.4), 0.4)],
    "einstein_product": [((A, B), 0.18 / 1.28)],
    "hamacher_product": [((A, B), 0.25), ((0.0, 0.0), 0.0)],
    "nilpotent_minimum": [((A, B), 0.0), ((0.6, 0.7), 0.6)],
}
S_CASES = {
    "max": [((A, B), 0.6)],
    "probor": [((A, B), 0.72)],
    "sum": [((A, B), 0.9), ((0.6, 0.7), 1.3)],
    "bounded_sum": [((A, B), 0.9), ((0.6, 0.7), 1.0)],
    "drastic_sum": [((A, B), 1.0), ((0.0, 0.4), 0.4)],
    "einstein_sum": [((A, B), 0.9 / 1.18)],
    "hamacher_sum": [((A, B), 0.54 / 0.82), ((1.0, 1.0), 1.0)],
    "nilpotent_maximum": [((A, B), 0.6), ((0.6, 0.7), 1.0)],
    "normalized_sum": [((A, B), 0.9), ((0.6, 0.7), 1.0)],
}


@pytest.mark.parametrize("name", sorted(TNORMS))
def test_tnorm(name: str) -> None:
    for (a, b), expected in T_CASES[name]:
        assert float(tnorm(name)(np.float64(a), np.float64(b))) == pytest.approx(
            expected, abs=FUZZY_EXACT_TOL
        )
        # identity element and commutativity
        assert float(tnorm(name)(np.float64(a), np.float64(1.0))) == pytest.approx(a, abs=FUZZY_EXACT_TOL)
        assert float(tnorm(name)(np.float64(b), np.float64(a))) == pytest.approx(
            expected, abs=FUZZY_EXACT_TOL
        )


@pytest.mark.parametrize("name", sorted(SNORMS))
def test_snorm(name: str) -> None:
    for (a, b), expected in S_CASES[name]:
        assert float(snorm(name)(np.float64(a), np.float64(b))) == pytest.approx(
            expected, abs=FUZZY_EXACT_TOL
        )
        assert float(snorm(name)(np.float64(a), np.float64(0.0))) == pytest.approx(a, abs=FUZZY_EXACT_TOL)


def test_norms_cover_tables_and_vectorise() -> None:
    assert set(T_CASES) == set(TNORMS) and set(S_CASES) == set(SNORMS)
    a = np.array([[0.0, 0.5, 1.0]])
    b = np.array([[0.2], [0.9]])
    assert tnorm("prod")(a, b).shape == (2, 3)
    with pytest.raises(ValueError, match="unknown T-norm"):
        tnorm("max")
