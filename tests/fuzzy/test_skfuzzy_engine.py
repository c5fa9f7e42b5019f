"""``FuzzyController(engine="skfuzzy")`` and ``--engine skfuzzy``: scikit-fuzzy in the loop."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from fuzzy import FuzzyController, default_rules_path, load
from fuzzy.model import Conclusion, Proposition, Rule, RuleBlock
from fuzzy.skfuzzy_bridge import simulate, to_skfuzzy
from fuzzytrack.cli import main
from fuzzytrack.robot.controllers import make_controller, with_engine
from tests.tolerances import SKFUZZY_REL_TOL


def test_skfuzzy_engine_decides_as_compute_and_close_to_fuzzytrack() -> None:
    ours = FuzzyController()
    theirs = FuzzyController(engine="skfuzzy")
    assert (ours.name, theirs.name) == ("fuzzy", "fuzzy-skfuzzy")
    assert "engine='skfuzzy'" in repr(theirs)
    x, box = np.meshgrid(np.linspace(-320, 320, 9), np.linspace(0, 480, 7))
    a = ours.decide_array(x, box, True)
    b = theirs.decide_array(x, box, True)
    # scikit-fuzzy's own compute() on the same control system, independently
    ref = simulate(to_skfuzzy(load(default_rules_path())), x_offset_px=x, box_size_px=box)
    assert np.allclose(b.left_rate, np.clip(ref["left_rate"], -1, 1), rtol=0, atol=1e-12)
    # the engines differ by their integration only (tests/fuzzy/test_skfuzzy.py's bound, range 2)
    assert np.max(np.abs(a.left_rate - b.left_rate)) <= 2 * SKFUZZY_REL_TOL
    assert np.max(np.abs(a.right_rate - b.right_rate)) <= 2 * SKFUZZY_REL_TOL
    one = theirs.decide(-200.0, 60.0, True)
    assert one.left_rate == pytest.approx(float(ref_point(-200.0, 60.0)), abs=1e-12)
    assert theirs.decide(0.0, 0.0, False).command == "P"
    # beyond the universe scikit-fuzzy fires nothing; the controller clips to the range first
    assert theirs.decide(0.0, 600.0, True).left_rate == pytest.approx(
        ours.decide(0.0, 600.0, True).left_rate, abs=2e-3
    )


def ref_point(x: float, box: float) -> float:
    out = simulate(to_skfuzzy(load(default_rules_path())), x_offset_px=x, box_size_px=box)
    return float(np.clip(out["left_rate"], -1, 1))


def test_where_no_rule_fires_the_outputs_policy_applies() -> None:
    system = load(default_rules_path())
    only = Rule(
        Proposition("box_size_px", "far"), (Conclusion("left_rate", "fast"), Conclusion("right_rate", "fast"))
    )
    gap = dataclasses.replace(system, blocks=(RuleBlock((only,), conjunction="prod"),))
    c = FuzzyController(gap, engine="skfuzzy")
    near = c.decide(0.0, 300.0, True)  # no rule fires: the .fis's mid-range default, 0
    assert (near.left_rate, near.right_rate) == (0.0, 0.0)
    arr = c.decide_array(np.array([0.0, 0.0]), np.array([10.0, 300.0]), True)
    assert arr.left_rate[1] == 0.0 and arr.left_rate[0] > 0.5


def test_unknown_engine_and_engine_on_crisp_are_errors(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(ValueError, match="unknown engine 'matlab'"):
        FuzzyController(engine="matlab")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="applies only to the fuzzy controller"):
        with_engine("crisp", "skfuzzy")
    assert (
        with_engine("fuzzy", "skfuzzy") == "fuzzy-skfuzzy" and with_engine("crisp", "fuzzytrack") == "crisp"
    )
    assert make_controller("fuzzy-skfuzzy").name == "fuzzy-skfuzzy"  # a log's name replays
    assert main(["decide", "--controller", "crisp", "--engine", "skfuzzy"]) == 1
    assert "applies only to the fuzzy controller" in capsys.readouterr().err


def test_decide_engine_skfuzzy_says_which_engine_ran(capsys: pytest.CaptureFixture[str]) -> None:
    args = ["decide", "--controller", "fuzzy", "--x-offset", "-200", "--box-size", "60"]
    assert main([*args, "--engine", "skfuzzy"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["controller"] == "fuzzy-skfuzzy"
    assert out["left_rate"] == pytest.approx(ref_point(-200.0, 60.0), abs=1e-12)


@pytest.mark.slow
def test_demo_engine_skfuzzy_runs_and_names_the_engine(tmp_path: Path) -> None:
    scenarios = tmp_path / "short.json"
    scenarios.write_text(
        json.dumps(
            {
                "scenarios": [
                    {
                        "name": "short_static",
                        "description": "Ball resting ahead and to the right, 1 s.",
                        "duration_s": 1,
                        "seed": 1,
                        "ball": {"type": "static", "x_m": 1.5, "y_m": -0.5},
                    }
                ]
            }
        )
    )
    out = tmp_path / "d"
    args = ["demo", "--out", str(out), "--scenarios", str(scenarios), "--scenario", "short_static"]
    assert main([*args, "--controller", "fuzzy", "--engine", "skfuzzy", "--no-analysis", "--quiet"]) == 0
    log = out / "runs" / "short_static--fuzzy-skfuzzy.jsonl"
    assert log.is_file()
    header = json.loads(log.read_text().splitlines()[0])
    assert "fuzzy-skfuzzy" in json.dumps(header)
    assert "fuzzy-skfuzzy" in (out / "report.md").read_text()
