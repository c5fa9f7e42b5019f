"""The paper's crisp rule, case by case.

Source of every expected letter: Abdullah et al., section III: "P" when no ball is
found (search by spinning); "F" within 70 px left or right of the frame centre;
"S" for a box size 130 to 130 + 100; "B" for a box greater than 230; "L" / "R" for
a ball left / right; forward/turn while the box is 10 to about 130. Box size is
checked before direction (the PIC flowchart, Fig. 9).
"""

from __future__ import annotations

import numpy as np
import pytest

from fuzzy import CommandRates, Controller, CrispController, Decision

CASES = [
    # (x_offset_px, box_size_px, found, command)
    (0.0, 50.0, False, "P"),  # no ball: search
    (200.0, 300.0, False, "P"),  # no ball wins over everything
    (0.0, 9.0, True, "P"),  # box below 10 counts as no ball
    (0.0, 9.99, True, "P"),
    (0.0, 10.0, True, "F"),  # box 10 is the first valid size
    (-71.0, 10.0, True, "L"),
    (71.0, 10.0, True, "R"),
    (-70.0, 50.0, True, "F"),  # centre band is inclusive at 70
    (70.0, 50.0, True, "F"),
    (-71.0, 50.0, True, "L"),
    (71.0, 50.0, True, "R"),
    (-70.5, 50.0, True, "L"),
    (70.5, 50.0, True, "R"),
    (0.0, 129.0, True, "F"),
    (-71.0, 129.0, True, "L"),
    (71.0, 129.0, True, "R"),
    (0.0, 129.9, True, "F"),
    (0.0, 130.0, True, "S"),  # stop band starts at 130
    (-300.0, 130.0, True, "S"),  # size before direction
    (300.0, 136.0, True, "S"),  # the paper's target size
    (0.0, 136.0, True, "S"),
    (0.0, 230.0, True, "S"),  # stop band ends at 230 inclusive
    (-200.0, 230.0, True, "S"),
    (0.0, 230.5, True, "B"),
    (0.0, 231.0, True, "B"),  # back above 230
    (-320.0, 231.0, True, "B"),
    (320.0, 400.0, True, "B"),
    (-320.0, 100.0, True, "L"),  # frame edges
    (320.0, 100.0, True, "R"),
    (-1.0, 100.0, True, "F"),
]


@pytest.mark.parametrize(("x", "box", "found", "expected"), CASES)
def test_paper_rule(x: float, box: float, found: bool, expected: str) -> None:
    ctl = CrispController()
    d = ctl.decide(x, box, found)
    assert d.command == expected
    assert (d.left_rate, d.right_rate) == ctl.rates.of(expected)  # type: ignore[arg-type]


def test_vectorised_equals_scalar() -> None:
    ctl = CrispController()
    x = np.array([c[0] for c in CASES])
    box = np.array([c[1] for c in CASES])
    found = np.array([c[2] for c in CASES])
    arr = ctl.decide_array(x, box, found)
    assert list(arr.command) == [c[3] for c in CASES]
    for i, (xi, bi, fi, _) in enumerate(CASES):
        assert arr[i] == ctl.decide(xi, bi, fi)


def test_vectorised_broadcasts_a_grid() -> None:
    ctl = CrispController()
    xs = np.linspace(-320, 320, 65)[None, :]
    boxes = np.linspace(0, 480, 49)[:, None]
    arr = ctl.decide_array(xs, boxes)
    assert arr.shape == (49, 65)
    assert set(np.unique(arr.command)) == {"P", "F", "S", "B", "L", "R"}


def test_thresholds_are_parameters() -> None:
    ctl = CrispController(centre_band_px=20, stop_min_px=100, stop_max_px=150)
    assert ctl.decide(30, 50, True).command == "R"
    assert ctl.decide(0, 120, True).command == "S"
    assert ctl.decide(0, 151, True).command == "B"


def test_custom_rates() -> None:
    ctl = CrispController(rates=CommandRates(F=(1.0, 1.0)))
    assert ctl.decide(0, 50, True) == Decision("F", 1.0, 1.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"stop_min_px": 300}, "stop_min_px"),
        ({"min_box_px": -1}, "min_box_px"),
        ({"centre_band_px": -5}, "centre_band_px"),
    ],
)
def test_bad_parameters(kwargs: dict[str, float], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        CrispController(**kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("x", "box", "field"),
    [(400.0, 50.0, "x_offset_px"), (float("nan"), 50.0, "x_offset_px"), (0.0, -3.0, "box_size_px")],
)
def test_bad_measurements_name_the_field(x: float, box: float, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        CrispController().decide(x, box, True)


def test_implements_the_protocol() -> None:
    assert isinstance(CrispController(), Controller)
