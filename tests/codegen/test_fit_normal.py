"""The minimax fit's fast normal equations against the sparse reference (codegen.fit)."""

from __future__ import annotations

import numpy as np
import pytest

from codegen import fit
from codegen.fit import design_matrix, fit_nodes
from codegen.grid import parse_grid
from codegen.tables import sample_rule_base
from tests.codegen.surfaces import ball_like, saddle
from tests.tolerances import FIT_NORMAL_EQUATIONS_TOL

GRIDS = ["17x17", "9x17", "33x9", "17xb55433455"]


@pytest.mark.parametrize("grid", GRIDS)
def test_separable_normal_equations_solve_the_sparse_ones(grid: str) -> None:
    """Same weighted least-squares nodes as the sparse W^T D W solve, for any positive weights."""
    g = parse_grid(grid)
    w = design_matrix(g)
    rng = np.random.default_rng(3)
    t = rng.uniform(-127, 127, size=65536)
    for d in (np.ones(65536), rng.uniform(1e-9, 1.0, size=65536)):
        fast = fit._normal_equations(g).solve(t, d)
        ref = fit._solve(w, t, d)
        assert fast.shape == (g.n_nodes,)
        assert np.max(np.abs(fast - ref)) < FIT_NORMAL_EQUATIONS_TOL


class _Reference:
    """fit_nodes' solver as before the separable one: sparse normal equations."""

    def __init__(self, grid: object) -> None:
        self.w = design_matrix(grid)  # type: ignore[arg-type]

    def solve(self, t: np.ndarray, d: np.ndarray) -> np.ndarray:
        return fit._solve(self.w, t, d)


@pytest.mark.parametrize("surface", [ball_like, saddle], ids=["ball_like", "saddle"])
@pytest.mark.parametrize("grid", ["17x17", "17xb55433455"])
def test_minimax_nodes_equal_the_reference_fit(
    surface: object, grid: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The integer nodes (what the PIC stores) are the same as with the sparse solver."""
    g = parse_grid(grid)
    smp = sample_rule_base(surface())  # type: ignore[operator]
    targets = [smp.target(o.name) for o in smp.quant.outputs]
    fast = [fit_nodes(t, g) for t in targets]
    monkeypatch.setattr(fit, "_normal_equations", _Reference)
    ref = [fit_nodes(t, g) for t in targets]
    for a, b in zip(fast, ref, strict=True):
        assert np.array_equal(a, b)
