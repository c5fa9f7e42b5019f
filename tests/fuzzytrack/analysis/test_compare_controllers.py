"""``fuzzytrack experiment compare`` and fuzzytrack.analysis.compare_controllers: cells, pairs, verdicts."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from fuzzytrack.analysis.compare_controllers import (
    ALPHA,
    COMPARE_METRICS,
    COMPARISON_COLUMNS,
    comparison_table,
)
from fuzzytrack.cli import main

SPEC = """
[experiment]
duration_s = 3
dropout = "burst"
controllers = ["crisp", "fuzzy"]

[dropout.iid]
prob = 0.02

[dropout.burst]
p_good_to_bad = 0.02
p_bad_to_good = 0.3

[splits]
train = [0, 100]
validation = [100, 200]
test = [200, 300]

[[family]]
name = "near"
motion = "static"
range_m = {dist = "uniform", low = 0.6, high = 1.5}
bearing_deg = {dist = "uniform", low = -20, high = 20}

[[family]]
name = "cross"
motion = "crossing"
duration_s = 1.5
ahead_m = {dist = "uniform", low = 0.8, high = 1.5}
speed_mps = 0.2
half_width_m = 0.5
direction = {dist = "choice", values = [-1, 1]}
"""


def spec_file(tmp_path: Path) -> Path:
    p = tmp_path / "spec.toml"
    p.write_text(SPEC)
    return p


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))


def test_compare_writes_every_cell_pair_and_metric(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "cmp"
    args = [
        "experiment",
        "compare",
        str(spec_file(tmp_path)),
        "--out",
        str(out),
        "--seeds",
        "3",
        "--controller",
        "fuzzy",
        "--controller",
        "same=crisp",
        "--workers",
        "1",
        "--quiet",
    ]
    assert main(args) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == str(out / "report.md")
    runs = read_csv(out / "runs.csv")
    # crisp (added), fuzzy and same on 2 plants x 2 dropout models x 2 families x 3 seeds.
    assert len(runs) == 3 * 4 * 2 * 3
    assert {(r["plant"], r["dropout"]) for r in runs} == {
        (p, d) for p in ("ramp", "no-ramp") for d in ("iid", "burst")
    }
    assert {r["split"] for r in runs} == {"test"}
    table = read_csv(out / "comparison.csv")
    assert list(table[0]) == list(COMPARISON_COLUMNS)
    pairs = {(r["controller_a"], r["controller_b"]) for r in table}
    assert pairs == {("fuzzy", "crisp"), ("same", "crisp"), ("same", "fuzzy")}
    assert len(table) == 4 * 3 * len(COMPARE_METRICS)
    assert {r["metric"] for r in table} == set(COMPARE_METRICS)
    assert all(float(r["p_holm"]) >= float(r["p_value"]) for r in table)
    assert {r["test"] for r in table if r["metric"] == "success"} == {"McNemar exact"}
    # The paper's crisp against itself under another label: the same runs, no difference anywhere.
    same = [r for r in table if (r["controller_a"], r["controller_b"]) == ("same", "crisp")]
    assert all(float(r["mean_diff"]) == 0.0 for r in same)
    assert all(r["verdict"] == "no detectable difference" and r["better"] == "" for r in same)
    summary = read_csv(out / "summary.csv")
    assert len(summary) == 4 * 3 * len(COMPARE_METRICS)
    text = (out / "report.md").read_text()
    for p in ("ramp", "no-ramp"):
        for d in ("iid", "burst"):
            assert f"## plant {p}, dropout {d}" in text
    assert "same - crisp" in text and "n.d." in text
    assert (out / "forest.png").stat().st_size > 0
    assert "data:image/png;base64," in (out / "report.html").read_text()

    # Resumable: a second call reuses every chunk and writes the same table.
    first = (out / "comparison.csv").read_bytes()
    assert main(args) == 0
    assert "12 of 12 chunks reused" in capsys.readouterr().err
    assert (out / "comparison.csv").read_bytes() == first


def synthetic_rows(n: int, worse_by: float) -> list[dict[str, Any]]:
    """Two controllers on the same n runs: ``bad`` fails where ``good`` succeeds and is ``worse_by`` off."""
    rng = np.random.default_rng(3)
    rows = []
    for i in range(n):
        base = float(rng.uniform(5, 15))
        for ctl, extra, ok in (
            ("good", 0.0, True),
            ("bad", worse_by + float(rng.normal(0, 0.3)), i % 5 == 0),
        ):
            rows.append(
                {
                    "family": "f",
                    "seed": i,
                    "controller": ctl,
                    "plant": "ramp",
                    "dropout": "iid",
                    "success": ok,
                    "rms_bearing_deg": base + extra,
                }
            )
    return rows


def test_a_clearly_worse_controller_is_detected_with_its_difference() -> None:
    table = comparison_table(synthetic_rows(40, 2.0), ["good", "bad"], metrics=("success", "rms_bearing_deg"))
    by = {t.metric: t for t in table}
    s, r = by["success"], by["rms_bearing_deg"]
    assert (s.controller_a, s.controller_b) == ("bad", "good")
    # bad succeeds in 8 of 40 where good succeeds in all: 32 discordant pairs, all one way.
    assert s.mean_diff == pytest.approx(-0.8) and s.ci_high < 0
    assert s.p_value == pytest.approx(2 * 0.5**32) and s.p_holm < ALPHA
    assert s.better == "good" and s.verdict.startswith("good better: bad - good = -80.0 pp")
    assert r.mean_diff == pytest.approx(2.0, abs=0.2) and r.ci_low > 0
    assert r.better == "good" and r.test.startswith("Wilcoxon")


def test_an_identical_controller_shows_no_detectable_difference() -> None:
    good = [r for r in synthetic_rows(40, 0.0) if r["controller"] == "good"]
    rows = good + [dict(r, controller="twin") for r in good]
    table = comparison_table(rows, ["good", "twin"], metrics=("success", "rms_bearing_deg"))
    assert [t.verdict for t in table] == ["no detectable difference"] * 2
    assert all(t.p_value == 1.0 and t.mean_diff == 0.0 for t in table)


def test_holm_counts_every_test_of_the_table() -> None:
    rows = synthetic_rows(12, 0.5) + [dict(r, plant="no-ramp") for r in synthetic_rows(12, 0.5)]
    table = comparison_table(rows, ["good", "bad"], metrics=("rms_bearing_deg",))
    assert len(table) == 2
    ps = sorted(t.p_value for t in table)
    assert min(t.p_holm for t in table) == pytest.approx(min(1.0, 2 * ps[0]))


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--reference", "nope"], "--reference 'nope' is not one of the controllers"),
        (["--seeds", "0"], "--seeds must be > 0"),
        (["--plant", "bumpy"], "unknown plant variant 'bumpy'"),
        (["--dropout", "gamma"], "dropout model 'gamma' is not defined"),
        (["--controller", "crisp=linear"], "label 'crisp' is the paper's crisp controller"),
        (["--controller", "fuzzy"], "controller 'fuzzy' given twice"),
        (["--family", "nowhere"], "no family 'nowhere'"),
    ],
)
def test_bad_options_are_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], message: str
) -> None:
    args = ["experiment", "compare", str(spec_file(tmp_path)), "--out", str(tmp_path / "o")]
    args += ["--controller", "fuzzy", "--quiet", *extra]
    assert main(args) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err
    assert not (tmp_path / "o" / "runs.csv").exists()
