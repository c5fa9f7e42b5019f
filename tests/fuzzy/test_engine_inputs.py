"""What the engine does with NaN, strings, out-of-range values and tiny strengths (issue 16 items 20, 21)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fuzzy import convert, default_rules_path, load, loads
from tests.tolerances import FUZZY_EXACT_TOL, MATLAB_TIPPER_ABS_TOL


def _tipper(shared: Path):  # type: ignore[no-untyped-def]
    return load(shared / "reference" / "fuzzylite" / "original" / "mamdani" / "matlab" / "tipper.fis")


def test_nan_input_gives_nan_outputs_on_every_path(shared: Path) -> None:
    system = load(default_rules_path())
    # IndexError (NaN cast to an index in the exact centroid) before.
    one = system.evaluate(x_offset_px=float("nan"), box_size_px=100.0)
    assert all(np.isnan(v) for v in one.values())
    many = system.evaluate(x_offset_px=np.array([np.nan, 0.0]), box_size_px=np.array([100.0, np.nan]))
    assert all(np.isnan(v).all() for v in many.values())
    mixed = system.evaluate(x_offset_px=np.array([np.nan, 0.0]), box_size_px=100.0)
    point = system.evaluate(x_offset_px=0.0, box_size_px=100.0)
    for name, v in mixed.items():
        assert np.isnan(v[0]) and v[1] == pytest.approx(float(point[name]), abs=FUZZY_EXACT_TOL)
    tip = _tipper(shared).evaluate(service=np.array([np.nan, 2.0]), food=np.array([1.0, 1.0]))["tip"]
    assert np.isnan(tip[0]) and tip[1] == pytest.approx(7.0169, abs=MATLAB_TIPPER_ABS_TOL)


def test_nan_input_is_not_a_no_rule_event() -> None:
    text = default_rules_path().read_text(encoding="utf-8")
    system = loads(text, "fis")
    import dataclasses

    strict = dataclasses.replace(
        system, outputs=tuple(dataclasses.replace(o, no_rule="raise") for o in system.outputs)
    )
    out = strict.evaluate(x_offset_px=np.array([np.nan, 10.0]), box_size_px=np.array([50.0, 50.0]))
    assert np.isnan(out["left_rate"][0]) and np.isfinite(out["left_rate"][1])


@pytest.mark.parametrize("value", ["12", b"12", np.array(["12"]), [None], {"a": 1}])
def test_strings_and_objects_are_refused_naming_the_input(value: object) -> None:
    system = load(default_rules_path())
    with pytest.raises(ValueError, match="input 'x_offset_px': expected numbers"):
        system.evaluate(x_offset_px=value, box_size_px=100.0)  # '12' was silently taken as 12


def test_outside_range_names_the_input_and_evaluation_is_matlab_s(shared: Path) -> None:
    tipper = _tipper(shared)
    assert tipper.outside_range(service=5.0, food=5.0) == ()
    assert tipper.outside_range(service=np.array([1.0, 25.0, -3.0]), food=5.0) == (
        "service = 2 values (e.g. 25) is outside its range [0, 10]",
    )
    assert tipper.outside_range(service=np.nan, food=5.0) == ()


def test_tiny_strengths_fire_in_matlab_files(shared: Path) -> None:
    # MATLAB's tipper at service = 25 (outside [0, 10], evaluated there as evalfis does),
    # food = 5: 'excellent' (gaussmf sigma 1.5, c 10) = exp(-15^2 / 4.5) = exp(-50) = 1.9e-22
    # fires rule 3 (OR with 'delicious' = 0); 'good' = exp(-88.9) fires rule 2 far weaker.
    # Any strength above 0 fires in MATLAB, so the output is the clipped 'generous' trimf
    # [20 25 30] at the 101 samples 0, 0.3, ..., 30: a flat cut over the samples 20.1 .. 29.7
    # (20 and 30 have membership 0), whose centroid is their mean (20.1 + 29.7) / 2 = 24.9
    # (the weaker rules change it by ~1e-17).  The exact-centroid table cancelled such
    # strengths to "no rule fired" and gave the mid-range 15.0 before.
    tip = _tipper(shared).evaluate(service=25.0, food=5.0)["tip"]
    assert float(tip) == pytest.approx(24.9, abs=MATLAB_TIPPER_ABS_TOL)
    arr = _tipper(shared).evaluate(service=np.array([25.0, 2.0]), food=np.array([5.0, 1.0]))["tip"]
    assert arr[0] == pytest.approx(24.9, abs=MATLAB_TIPPER_ABS_TOL)
    assert arr[1] == pytest.approx(7.0169, abs=MATLAB_TIPPER_ABS_TOL)


def test_tiny_strengths_do_not_fire_under_fuzzylite_s_threshold(shared: Path) -> None:
    # The same system in fuzzylite's conventions (rules fire above macheps = 1e-6): the
    # strengths of about 1e-22 do not fire, so the output is its no-rule value.
    fll = convert(_tipper(shared), "fll").system
    assert fll.blocks[0].activation_threshold == pytest.approx(1e-6)
    tip = float(fll.evaluate(service=25.0, food=5.0)["tip"])
    assert tip == fll.outputs[0].default and tip != pytest.approx(24.9, abs=0.1)
