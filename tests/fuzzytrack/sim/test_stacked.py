"""StackedController: each run of a batch decided by its own controller, as that controller decides it."""

from __future__ import annotations

import numpy as np
import pytest

from codegen.controller import FixedPointController
from codegen.grid import parse_grid
from codegen.tables import build_tables
from fuzzy.crisp import CrispController
from fuzzy.io import default_rules_path, load
from fuzzy.linear import LinearController
from fuzzytrack.analysis.tuning import FuzzySpace
from fuzzytrack.sim.stacked import StackedController

SYSTEM = load(default_rules_path())


def _fixed(k: int) -> FixedPointController:
    """The default rule base's tables (k = 0) or a perturbed candidate's (fitted by 'sample', quick)."""
    space = FuzzySpace(SYSTEM)  # type: ignore[arg-type]
    x0 = space.encode()
    x = np.clip(x0 + 0.15 * np.random.default_rng(k).standard_normal(x0.shape), 0, 1) if k else x0
    return FixedPointController(build_tables(space.decode(x), parse_grid("17x17"), method="sample"))


def _inputs(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(7)
    x = rng.uniform(-320, 320, n)  # the simulator clips to the frame before deciding
    box = rng.uniform(0, 300, n)
    found = rng.random(n) > 0.2
    return x, box, found


def _check_rows(stacked: StackedController, ctls: list, owner: np.ndarray) -> None:  # type: ignore[type-arg]
    x, box, found = _inputs(owner.size)
    d = stacked.decide_array(x, box, found)
    for c, ctl in enumerate(ctls):
        rows = owner == c
        ref = ctl.decide_array(x[rows], box[rows], found[rows])
        assert np.array_equal(d.left_rate[rows], ref.left_rate)
        assert np.array_equal(d.right_rate[rows], ref.right_rate)
        assert np.array_equal(d.command[rows], ref.command)


def test_stacked_tables_decide_exactly_as_each_fixed_point_controller() -> None:
    ctls = [_fixed(k) for k in range(3)]
    assert len({c.rates_by_code[0].tobytes() for c in ctls}) == 3  # three different tables
    owner = np.random.default_rng(1).integers(0, 3, 600)
    stacked = StackedController(ctls, owner)
    assert stacked.stacked_tables and stacked.kind == "rates"
    _check_rows(stacked, ctls, owner)


def test_other_controllers_decide_their_own_rows() -> None:
    ctls = [CrispController(), CrispController(name="crisp-tuned")]
    owner = np.repeat([0, 1], 50)
    stacked = StackedController(ctls, owner)
    assert not stacked.stacked_tables and stacked.kind == "letters"
    _check_rows(stacked, ctls, owner)
    rates = [LinearController(), _fixed(0)]
    _check_rows(StackedController(rates, owner), rates, owner)
    mixed = [CrispController(), LinearController()]
    assert StackedController(mixed, owner).kind == "rates"
    _check_rows(StackedController(mixed, owner), mixed, owner)


def test_bad_stacks_are_refused() -> None:
    with pytest.raises(ValueError, match="no controllers"):
        StackedController([], [])
    with pytest.raises(ValueError, match="owner"):
        StackedController([CrispController()], [0, 1])
    s = StackedController([CrispController()], [0, 0])
    with pytest.raises(ValueError, match="shape"):
        s.decide_array(np.zeros(3), np.zeros(3), True)
    with pytest.raises(TypeError, match="batch"):
        s.decide(0.0, 50.0, True)
