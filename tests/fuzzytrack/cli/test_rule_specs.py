"""``FILE.py:NAME`` rule specs (scikit-fuzzy Python) on ``rules convert``, ``codegen``,
``decide`` and ``demo``, and their one-line errors (issue 19)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from fuzzy import default_rules_path, load
from fuzzy.io import hand_rules_path
from fuzzytrack.cli import main

SKFUZZY_BALL = default_rules_path().with_name("ball_follow_skfuzzy.py")
BALL_SPEC = f"{SKFUZZY_BALL}:ball_follow"

TIPPER = """\
import numpy as np
import skfuzzy as fuzz
from skfuzzy import control as ctrl

quality = ctrl.Antecedent(np.arange(0, 11, 1), 'quality')
service = ctrl.Antecedent(np.arange(0, 11, 1), 'service')
tip = ctrl.Consequent(np.arange(0, 26, 1), 'tip')
quality.automf(3)
service.automf(3)
tip['low'] = fuzz.trimf(tip.universe, [0, 0, 13])
tip['medium'] = fuzz.trimf(tip.universe, [0, 13, 25])
tip['high'] = fuzz.trimf(tip.universe, [13, 25, 25])
rule1 = ctrl.Rule(quality['poor'] | service['poor'], tip['low'])
rule2 = ctrl.Rule(service['average'], tip['medium'])
rule3 = ctrl.Rule(service['good'] | quality['good'], tip['high'])
tipping_ctrl = ctrl.ControlSystem([rule1, rule2, rule3])
"""


def _err_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err, err
    return err


def test_rules_convert_a_skfuzzy_python_file_to_fis(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    model = tmp_path / "tipper.py"
    model.write_text(TIPPER)
    out = tmp_path / "tipper.fis"
    assert main(["rules", "convert", f"{model}:tipping_ctrl", str(out)]) == 0
    captured = capsys.readouterr()
    assert f"wrote {out}" in captured.out
    # the .fis cannot hold scikit-fuzzy's integration nor its "raise" where no rule fires
    assert "tip: 26 skfuzzy samples -> MATLAB's 101 end points" in captured.err
    assert "tip: no-rule raise" in captured.err
    system = load(out)
    assert [(t.kind, t.params) for t in system.input("quality").terms] == [
        ("trimf", (0.0, 0.0, 5.0)),
        ("trimf", (0.0, 5.0, 10.0)),
        ("trimf", (5.0, 10.0, 10.0)),
    ]
    assert len(system.rules) == 3 and system.rules[0].antecedent.op == "or"  # type: ignore[union-attr]


def test_bad_python_rule_specs_are_one_line_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = str(tmp_path / "x.fis")
    model = tmp_path / "tipper.py"
    model.write_text(TIPPER)
    assert main(["rules", "convert", f"{model}:tipper", out]) == 1
    assert _err_line(capsys).endswith(f"{model}: defines no 'tipper'; it defines tipping_ctrl")
    raising = tmp_path / "raising.py"
    raising.write_text("import numpy as np\n\nscale = 1 / 0\n")
    assert main(["rules", "convert", f"{raising}:cs", out]) == 1
    assert _err_line(capsys).endswith(f"{raising}:3: running it raised ZeroDivisionError: division by zero")
    empty = tmp_path / "empty.py"
    empty.write_text("from skfuzzy import control as ctrl\ncs = ctrl.ControlSystem()\n")
    assert main(["rules", "convert", f"{empty}:cs", out]) == 1
    assert _err_line(capsys).endswith(
        f"{empty}: cs: the ControlSystem has no rules (scikit-fuzzy cannot compute without one)"
    )
    assert main(["rules", "convert", str(model), out]) == 1
    assert "a Python rule base is named FILE.py:NAME" in _err_line(capsys)
    assert main(["rules", "convert", f"{tmp_path / 'nope.py'}:cs", out]) == 1
    assert "nope.py: no such Python file" in _err_line(capsys)
    not_cs = tmp_path / "number.py"
    not_cs.write_text("cs = 3\n")
    assert main(["decide", "--controller", "fuzzy", "--rules", f"{not_cs}:cs"]) == 1
    assert _err_line(capsys).endswith("cs is a int, expected a skfuzzy.control.ControlSystem")
    assert not (tmp_path / "x.fis").exists()


@pytest.mark.filterwarnings("always::fuzzy.skfuzzy_import.ShapeWarning")
def test_a_term_kept_piecewise_linear_is_one_warning_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    model = tmp_path / "odd.py"
    model.write_text(
        TIPPER.replace(
            "tip['low'] = fuzz.trimf(tip.universe, [0, 0, 13])",
            "tip['low'] = np.clip(np.abs(np.sin(tip.universe / 3.0)), 0, 1)",
        )
    )
    assert main(["rules", "convert", f"{model}:tipping_ctrl", str(tmp_path / "odd.fll")]) == 0
    err = capsys.readouterr().err
    assert "fuzzytrack rules: warning: output 'tip': term 'low' fits none of trimf" in err


def test_decide_with_the_skfuzzy_ball_follower(capsys: pytest.CaptureFixture[str]) -> None:
    assert (
        main(
            [
                "decide",
                "--controller",
                "fuzzy",
                "--rules",
                BALL_SPEC,
                "--x-offset",
                "-200",
                "--box-size",
                "60",
            ]
        )
        == 0
    )
    ours = json.loads(capsys.readouterr().out)
    hand = str(hand_rules_path())
    assert (
        main(["decide", "--controller", "fuzzy", "--rules", hand, "--x-offset", "-200", "--box-size", "60"])
        == 0
    )
    packaged = json.loads(capsys.readouterr().out)
    # the same rule base as the hand-written .fis (the default is it tuned); only the output
    # integration differs (scikit-fuzzy's exact one)
    for k in ("left_rate", "right_rate"):
        assert abs(ours[k] - packaged[k]) < 2e-3
    assert ours["left_rate"] < ours["right_rate"]  # the ball is to the left: turn left


def test_demo_rules_takes_a_python_spec(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    args = [
        "demo",
        "--out",
        str(tmp_path / "d"),
        "--scenario",
        "static_off_centre",
        "--no-analysis",
        "--quiet",
    ]
    assert main([*args, "--controller", "fuzzy", "--rules", BALL_SPEC]) == 0
    assert (tmp_path / "d" / "runs" / "static_off_centre--fuzzy.jsonl").is_file()
    assert main([*args, "--controller", "fuzzy", "--rules", f"{SKFUZZY_BALL}:missing"]) == 1
    assert "defines no 'missing'" in capsys.readouterr().err


@pytest.mark.slow
def test_codegen_from_a_python_spec_names_it_in_the_banner(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "gen"
    assert main(["codegen", BALL_SPEC, "--out", str(out)]) == 0
    header = (out / "fuzzy_tables.h").read_text()
    digest = hashlib.sha256(SKFUZZY_BALL.read_bytes()).hexdigest()
    assert "fuzzy/data/ball_follow_skfuzzy.py:ball_follow" in header and digest in header
    report = json.loads((out / "report.json").read_text())
    assert report["rules"] == {"path": "fuzzy/data/ball_follow_skfuzzy.py:ball_follow", "sha256": digest}
    errors = [o["max_error_pct"] for o in report["outputs"].values()]
    assert max(errors) <= 1.0, errors  # the codegen budget, as for ball_follow.fis
    assert np.isfinite(errors).all()
