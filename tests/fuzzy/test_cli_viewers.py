"""``fuzzytrack eval --plot`` / ``--csv`` and ``fuzzytrack rules surface --inputs --fix --3d``."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from fuzzy import default_rules_path, load
from fuzzytrack.cli import main

RULES = str(default_rules_path())
PNG = b"\x89PNG\r\n\x1a\n"


def test_eval_plot_writes_the_rule_viewer(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "viewer.png"
    assert main(["eval", RULES, "x_offset_px=-50", "box_size_px=60", "--plot", str(out)]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["wrote"] == [str(out)] and out.read_bytes()[:8] == PNG
    assert len(result["activations"]) == 25


def test_eval_csv_equals_evaluate_on_the_arrays(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    system = load(default_rules_path())
    rng = np.random.default_rng(17)
    x = rng.uniform(-320, 320, 10_000)
    box = rng.uniform(0, 480, 10_000)
    src = tmp_path / "in.csv"
    with src.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["run", "box_size_px", "x_offset_px"])  # any order, extra columns kept
        for k, (a, b) in enumerate(zip(x, box, strict=True)):
            w.writerow([k, repr(float(b)), repr(float(a))])
    dest = tmp_path / "out.csv"
    assert main(["eval", RULES, "--csv", str(src), "--out", str(dest)]) == 0
    assert capsys.readouterr().out.strip() == f"wrote {dest}"
    with dest.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["run", "box_size_px", "x_offset_px", "left_rate", "right_rate"]
    assert len(rows) == 10_000 and rows[9_999]["run"] == "9999"
    expected = system.evaluate(x_offset_px=x, box_size_px=box)
    for name in ("left_rate", "right_rate"):
        got = np.array([float(r[name]) for r in rows])
        np.testing.assert_array_equal(got, expected[name])  # repr round-trips exactly


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "x_offset_px,box_size_px\n1,2\n3,abc\n",
            "in.csv:3: column 'box_size_px': expected a number, got 'abc'",
        ),
        ("x_offset_px\n1\n", "in.csv:1: no column 'box_size_px'"),
        ("x_offset_px,box_size_px\n1,2,3\n", "in.csv:2: 3 fields, the header has 2"),
        ("x_offset_px,box_size_px,left_rate\n1,2,3\n", "in.csv:1: column 'left_rate' is an output"),
        ("", "in.csv:1: empty file"),
    ],
)
def test_eval_csv_bad_table_is_one_line(
    text: str, message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    src = tmp_path / "in.csv"
    src.write_text(text)
    assert main(["eval", RULES, "--csv", str(src)]) == 1
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err


def test_eval_csv_to_stdout_and_out_checked_first(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    src = tmp_path / "in.csv"
    src.write_text("x_offset_px,box_size_px\n0,60\n")
    assert main(["eval", RULES, "--csv", str(src)]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0] == "x_offset_px,box_size_px,left_rate,right_rate" and len(lines) == 2
    # --out naming a folder is refused before the rule file is even read.
    assert main(["eval", "missing.fis", "--csv", str(src), "--out", str(tmp_path)]) == 1
    assert "is a folder" in capsys.readouterr().err


def test_rules_surface_inputs_fix_3d(
    shared: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fis = shared / "reference" / "fuzzylite" / "original" / "takagi-sugeno" / "matlab" / "sltbu_fl.fll"
    system = load(fis)
    a, b, c = system.input_names[:3]
    out = tmp_path / "s.png"
    args = ["rules", "surface", str(fis), "--inputs", f"{c},{a}", "--fix", f"{b}=0.1", "--3d"]
    assert main([*args, "--resolution", "11", "--out", str(out)]) == 0
    assert capsys.readouterr().out.strip() == f"wrote {out}" and out.read_bytes()[:8] == PNG
    assert main(["rules", "surface", str(fis), "--inputs", f"{a},nope", "--out", str(out)]) == 1
    assert "no input 'nope'" in capsys.readouterr().err
    assert main(["rules", "surface", str(fis), "--fix", f"{b}=x", "--out", str(out)]) == 1
    assert "--fix: expected NAME=VALUE" in capsys.readouterr().err


def test_rules_show_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["rules", "show", RULES, "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert [v["name"] for v in d["inputs"]] == ["x_offset_px", "box_size_px"]
    assert d["outputs"][0]["defuzzifier"] == "centroid" and len(d["blocks"][0]["rules"]) == 25
