"""``fuzzytrack rules``, ``fuzzytrack eval`` and ``fuzzytrack decide --controller fuzzy``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from fuzzy import FuzzyController, default_rules_path, load
from fuzzy.io import hand_rules_path
from fuzzytrack.cli import main

RULES = str(default_rules_path())


def test_rules_check_ok_and_bad(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    assert main(["rules", "check", RULES]) == 0
    assert "ok: mamdani system 'ball_follow', 2 inputs, 2 outputs, 25 rules" in capsys.readouterr().out
    bad = tmp_path / "bad.fis"
    text = default_rules_path().read_text().replace("Range=[0 480]", "Range=[0 480")
    bad.write_text(text)
    line = next(i for i, t in enumerate(text.splitlines(), 1) if t.startswith("Range=[0 480"))
    assert main(["rules", "check", str(bad)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"fuzzytrack rules: error: {bad}:{line}: expected Range") and "\n" not in err


def test_rules_check_notes_unused_sets_and_gaps(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    text = default_rules_path().read_text()
    rules = text[text.index("[Rules]") :].splitlines()[1:]
    gap = tmp_path / "gap.fis"
    kept = [r for r in rules if not r.startswith("1 1,")]  # the far-left/far rule goes
    gap.write_text(
        text[: text.index("[Rules]")].replace("NumRules=25", "NumRules=24")
        + "[Rules]\n"
        + "\n".join(kept)
        + "\n"
    )
    assert main(["rules", "check", str(gap)]) == 0
    out = capsys.readouterr().out
    assert "no rule fires at" in out


def test_rules_show(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["rules", "show", RULES]) == 0
    out = capsys.readouterr().out
    assert "input x_offset_px [-320, 320]" in out
    assert "centroid, 101 samples (endpoints)" in out
    assert "AND prod, OR max, implication min" in out
    assert (
        "if x_offset_px is centre and box_size_px is near then left_rate is stop and right_rate is stop"
        in out
    )


@pytest.mark.parametrize("action", ["plot", "surface"])
def test_rules_plots(action: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / f"{action}.png"
    assert main(["rules", action, RULES, "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 10_000


@pytest.mark.parametrize("suffix", [".fll", ".fcl", ".fis"])
def test_rules_convert(suffix: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    dest = tmp_path / f"ball{suffix}"
    assert main(["rules", "convert", RULES, str(dest)]) == 0
    captured = capsys.readouterr()
    assert f"wrote {dest}" in captured.out
    if suffix != ".fis":
        assert "midpoints" in captured.err  # the change of sampling is reported
    back = load(dest)
    assert [v.name for v in back.inputs] == ["x_offset_px", "box_size_px"]
    d = FuzzyController(back).decide(-50.0, 80.0, True)
    ref = FuzzyController().decide(-50.0, 80.0, True)
    assert abs(d.left_rate - ref.left_rate) < 0.02


def test_eval_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["eval", RULES, "x_offset_px=-100", "box_size_px=90"]) == 0
    out = json.loads(capsys.readouterr().out)
    system = load(default_rules_path())
    expected = system.evaluate(x_offset_px=-100.0, box_size_px=90.0)
    assert out["outputs"]["left_rate"] == pytest.approx(float(expected["left_rate"]))
    assert len(out["activations"]) == 25
    assert sum(a["strength"] for a in out["activations"]) == pytest.approx(1.0)  # the input sets sum to 1
    assert out["activations"][0]["text"].startswith("if x_offset_px is far_left and box_size_px is far then")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["x_offset_px=1"], "missing input 'box_size_px'"),
        (["x_offset_px=1", "box_size_px=2", "speed=3"], "no input 'speed'"),
        (["x_offset_px=a", "box_size_px=2"], "x_offset_px: expected a number"),
        (["x_offset_px", "box_size_px=2"], "expected name=value"),
    ],
)
def test_eval_errors(args: list[str], message: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["eval", RULES, *args]) == 1
    assert message in capsys.readouterr().err


def test_decide_fuzzy(capsys: pytest.CaptureFixture[str]) -> None:
    hand = str(hand_rules_path())  # the hand-written design: exactly 0 on the 'near' plateau
    assert (
        main(["decide", "--controller", "fuzzy", "--rules", hand, "--x-offset", "0", "--box-size", "150"])
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert out["controller"] == "fuzzy" and out["command"] is None
    assert out["left_rate"] == pytest.approx(0.0, abs=1e-9) and out["right_rate"] == pytest.approx(
        0.0, abs=1e-9
    )
    assert main(["decide", "--controller", "fuzzy", "--no-ball"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out == {"controller": "fuzzy", "command": "P", "left_rate": 0.3, "right_rate": -0.3}
    assert main(["decide", "--controller", "fuzzy", "--rules", "/nonexistent/r.fis"]) == 1
    assert "cannot read" in capsys.readouterr().err
