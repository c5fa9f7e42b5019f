"""The controller protocol (fuzzy/controller.py): every controller's kind, the shared no-ball masking."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pytest

from codegen.controller import FixedPointController
from fuzzy import CommandRates, Controller, CrispController, FuzzyController
from fuzzy.controller import CONTROLLER_KINDS, decide_rates_array

FloatArray = npt.NDArray[np.float64]


@pytest.mark.parametrize(
    ("make", "kind"),
    [
        (CrispController, "letters"),
        (FuzzyController, "rates"),
        (FixedPointController.from_rules, "rates"),
    ],
)
def test_every_controller_has_a_kind(make: object, kind: str) -> None:
    ctrl = make()  # type: ignore[operator]
    assert isinstance(ctrl, Controller)
    assert ctrl.kind == kind and ctrl.kind in CONTROLLER_KINDS
    # The kind says what its decisions carry: a letter always, or none while a ball is in view.
    d = ctrl.decide(30.0, 60.0, True)
    assert (d.command is not None) == (kind == "letters")
    assert ctrl.decide(0.0, 0.0, False).command == "P"


def test_kind_is_not_the_name() -> None:
    # A renamed crisp controller (e.g. a tuned rival) still decides letters.
    assert CrispController(name="crisp-tuned").kind == "letters"


def test_decide_rates_array_masks_where_no_ball() -> None:
    seen: list[tuple[FloatArray, FloatArray]] = []

    def rates(x: FloatArray, box: FloatArray) -> tuple[FloatArray, FloatArray]:
        seen.append((x, box))
        return x / 100.0, box / 100.0

    found = np.array([[True, False], [False, True]])
    d = decide_rates_array(
        np.array([[10.0, np.nan], [-300.0, 20.0]]), 50.0, found, rates=rates, search_rates=(0.3, -0.3)
    )
    # The ignored measurements (even NaN) never reach the rate function: 0 stands in for them.
    np.testing.assert_array_equal(seen[0][0], [[10.0, 0.0], [0.0, 20.0]])
    np.testing.assert_array_equal(seen[0][1], [[50.0, 0.0], [0.0, 50.0]])
    assert d.shape == (2, 2) and d.left_rate.dtype == np.float64
    np.testing.assert_array_equal(d.command, [["", "P"], ["P", ""]])
    np.testing.assert_array_equal(d.left_rate, [[0.1, 0.3], [0.3, 0.2]])
    np.testing.assert_array_equal(d.right_rate, [[0.5, -0.3], [-0.3, 0.5]])


def test_rate_controllers_search_with_the_p_rates() -> None:
    rates = CommandRates(P=(0.5, -0.5))
    fuzzy = FuzzyController(search_rates=rates.P).decide_array([0.0, 0.0], [60.0, 60.0], [True, False])
    fixed = FixedPointController(FixedPointController.from_rules().tables, rates=rates).decide_array(
        [0.0, 0.0], [60.0, 60.0], [True, False]
    )
    for d in (fuzzy, fixed):
        assert d.command.tolist() == ["", "P"]
        assert abs(d.left_rate[1] - 0.5) <= 0.5 / 127 and abs(d.right_rate[1] + 0.5) <= 0.5 / 127
