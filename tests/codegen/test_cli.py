"""``fuzzytrack codegen``: outputs, the --max-error search, and clear errors for bad arguments."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from codegen.generate import CANDIDATE_SIZES, choose_grid, parse_error_bound
from codegen.grid import Grid
from codegen.report import error_report
from codegen.tables import build_tables, sample_rule_base
from fuzzytrack.cli import main
from tests.codegen.cbuild import run_c
from tests.codegen.surfaces import ball_like
from tests.tolerances import CODEGEN_REPORT_ROUNDING, CODEGEN_TIPPER_INPUT_QUANTISATION

FUZZYLITE = "reference/fuzzylite"


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "fuzzytrack.cli", "codegen", *args],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


def test_default_rule_base_writes_c_report_and_plot(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["codegen", "--grid", "9x17", "--out", str(tmp_path), "--plot"]) == 0
    out = capsys.readouterr().out
    assert "9x17 grid" in out and "left_rate" in out and "right_rate" in out
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["grid"] == "9x17" and report["table_bytes"] == 2 * 9 * 17
    assert report["rules"]["path"] == "fuzzy/data/ball_follow.fis"
    for name in ("left_rate", "right_rate"):
        o = report["outputs"][name]
        assert o["max_error_pct"] == pytest.approx(
            100 * o["max_error"] / 2.0, abs=100 * CODEGEN_REPORT_ROUNDING
        )
        assert o["rms_error"] <= o["max_error"]
    assert (tmp_path / "fuzzy_tables.c").is_file() and (tmp_path / "error_heatmap.png").stat().st_size > 1000


@pytest.mark.parametrize(
    ("args", "code", "message"),
    [
        (["--grid", "16x16"], 1, "power of two plus one"),
        (["--grid", "17by17"], 1, "expected N0xN1"),
        (["--max-error", "abc"], 1, "expected a number"),
        (["--max-error=-1%"], 1, "positive"),
        (["--grid", "17x17", "--max-error", "1%"], 2, "not allowed with argument"),
        (["no/such/rules.fis"], 1, "no such rule file"),
        (["--prefix", "1x"], 1, "not a C identifier"),
    ],
)
def test_bad_arguments_are_one_line_errors(tmp_path: Path, args: list[str], code: int, message: str) -> None:
    r = _cli(*args, "--out", str(tmp_path / "out"))
    assert r.returncode == code, r.stderr
    assert message in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "Traceback" not in r.stderr


@pytest.mark.shared
def test_rule_base_with_three_inputs_is_refused(shared: Path, tmp_path: Path) -> None:
    rules = shared / FUZZYLITE / "takagi-sugeno/matlab/sltbu_fl.fis"
    r = _cli(str(rules), "--out", str(tmp_path))
    assert r.returncode == 1
    assert "sltbu_fl.fis" in r.stderr and "exactly two inputs, this one has 3" in r.stderr


def test_error_bound_parsing() -> None:
    assert parse_error_bound("1%").percent and parse_error_bound("1%").value == 1.0
    assert not parse_error_bound("0.02").percent


def test_max_error_picks_the_smallest_grid_by_bytes() -> None:
    system = ball_like()
    smp = sample_rule_base(system)
    bound = parse_error_bound("1.5%")
    tables, rep = choose_grid(system, bound, method="lsq", sampled=smp, progress=False)
    assert bound.met_by(rep)
    # brute force: every candidate with fewer table bytes misses the bound
    for a in CANDIDATE_SIZES:
        for b in CANDIDATE_SIZES:
            g = Grid.uniform(a, b)
            if g.table_bytes(2) < tables.table_bytes:
                r = error_report(build_tables(system, g, method="lsq", sampled=smp), smp)
                assert not bound.met_by(r), g.label


def test_max_error_unreachable_names_the_best(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"no grid up to 65x65 meets --max-error 0\.001 %"):
        choose_grid(ball_like(), parse_error_bound("0.001%"), method="lsq", progress=False)


@pytest.mark.shared
@pytest.mark.parametrize(
    ("rules", "grid"),
    [
        ("mamdani/matlab/tipper.fis", "17x17"),
        ("mamdani/matlab/shower.fis", "33x9"),
        ("mamdani/matlab/mam22.fis", "9x65"),
        ("takagi-sugeno/matlab/fpeaks.fis", "33x33"),
    ],
)
def test_reference_rule_bases_bit_exact_in_c(shared: Path, tmp_path: Path, rules: str, grid: str) -> None:
    """Other rule bases than the default (fuzzylite's examples via fuzzy.load): C == model everywhere."""
    from codegen.grid import parse_grid
    from codegen.source import load_rules

    system = load_rules(shared / FUZZYLITE / rules)
    tables = build_tables(system, parse_grid(grid))
    c = run_c(tables, tmp_path)
    py = tables.all_codes()
    for k, o in enumerate(tables.quant.outputs):
        assert np.array_equal(c[:, :, k], py[o.name]), o.name


@pytest.mark.shared
def test_tipper_tables_follow_matlab(shared: Path) -> None:
    """MATLAB's documented tipper values (../shared/README.md) via 33x33 tables, within their max error."""
    from codegen.grid import parse_grid
    from codegen.source import load_rules

    system = load_rules(shared / FUZZYLITE / "mamdani/matlab/tipper.fis")
    smp = sample_rule_base(system)
    tables = build_tables(system, parse_grid("33x33"), sampled=smp)
    rep = error_report(tables, smp)
    # input quantisation moves the point by up to half a code (10/510): allow the slope over that too
    for (service, food), tip in [((2, 1), 7.0169), ((4, 5), 14.4585), ((7, 8), 20.3414), ((8, 4), 22.2115)]:
        got = float(tables.evaluate(service, food)["tip"])
        assert abs(got - tip) <= rep.outputs[0].max_error + CODEGEN_TIPPER_INPUT_QUANTISATION, (
            service,
            food,
            got,
            tip,
        )
