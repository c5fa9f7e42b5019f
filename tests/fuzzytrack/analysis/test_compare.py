"""fuzzytrack.analysis.compare and .report: the claim check, open-loop replay, report files, the CLI."""

from __future__ import annotations

import csv
import math
import subprocess
import sys
from pathlib import Path

import pytest

from fuzzy.crisp import CrispController
from fuzzytrack.analysis.compare import (
    check_claim,
    compare_logs,
    simulate_all,
    summarise_runs,
)
from fuzzytrack.analysis.html import embed_image
from fuzzytrack.analysis.report import format_table, write_report
from fuzzytrack.cli import main
from fuzzytrack.robot.controllers import make_controller
from fuzzytrack.runlog import FrameRecord, RunHeader, RunLogWriter
from fuzzytrack.sim import load_scenarios
from fuzzytrack.sim.metrics import RunMetrics

PNG = b"\x89PNG\r\n\x1a\n"


def m(**kw: float) -> RunMetrics:
    base = dict(
        time_to_acquire_s=2.0,
        rms_x_offset_px=30.0,
        rms_box_error_px=10.0,
        rms_x_in_view_px=40.0,
        switches_per_s=3.0,
        letter_switches_per_s=math.nan,
        turn_reversals_per_s=1.0,
        rate_tv_per_s=2.0,
        min_distance_m=0.3,
        collision=False,
        lost_s=0.0,
        duration_s=10.0,
    )
    base.update(kw)
    return RunMetrics(**base)  # type: ignore[arg-type]


def test_claim_parts() -> None:
    crisp = m()
    assert check_claim("s", crisp, m(switches_per_s=1.0, rms_x_offset_px=20.0), dt_s=1 / 30).holds
    c = check_claim("s", crisp, m(switches_per_s=4.0, rms_x_offset_px=20.0), dt_s=1 / 30)
    assert not c.holds and not c.fewer_switches and c.lower_rms_x
    # One frame later still counts as "not slower"; two frames do not.
    assert check_claim(
        "s", crisp, m(switches_per_s=1, rms_x_offset_px=1, time_to_acquire_s=2.0 + 1 / 30), dt_s=1 / 30
    ).not_slower
    assert not check_claim("s", crisp, m(time_to_acquire_s=2.0 + 2 / 30), dt_s=1 / 30).not_slower
    assert not check_claim("s", crisp, m(collision=True), dt_s=1 / 30).no_collision
    # Never acquiring is slower than acquiring, and an undefined RMS is not lower.
    never = m(time_to_acquire_s=math.nan, rms_x_offset_px=math.nan)
    assert not check_claim("s", crisp, never, dt_s=1 / 30).not_slower
    assert not check_claim("s", crisp, never, dt_s=1 / 30).lower_rms_x
    # Crisp never acquires: its missing RMS is no win for fuzzy, the RMS over the frames in
    # view decides (equal here, so not lower; lower in view, lower).
    assert not check_claim("s", never, m(), dt_s=1 / 30).lower_rms_x
    assert check_claim("s", never, m(rms_x_in_view_px=30.0), dt_s=1 / 30).lower_rms_x
    # A missing switch rate is not fewer switches, and the detail never reads "nan".
    nan_sw = check_claim("s", crisp, m(switches_per_s=math.nan), dt_s=1 / 30)
    assert not nan_sw.fewer_switches and "nan" not in nan_sw.detail and "n/a" in nan_sw.detail
    # Neither acquires: RMS over the frames in view decides.
    assert check_claim(
        "s",
        never,
        m(time_to_acquire_s=math.nan, rms_x_offset_px=math.nan, rms_x_in_view_px=30.0),
        dt_s=1 / 30,
    ).lower_rms_x
    assert check_claim("s", never, never, dt_s=1 / 30).not_slower


def _real_log(path: Path) -> Path:
    header = RunHeader(
        controller="crisp", source="video.mp4", frame_width=640, frame_height=480, detector="paper"
    )
    crisp = CrispController()
    with RunLogWriter(path, header) as log:
        for k in range(60):
            x = 150 * math.sin(k / 8)
            box = 60 + k
            d = crisp.decide(x, box, True)
            log.write(
                FrameRecord(
                    t_s=k / 30,
                    frame_index=k,
                    found=True,
                    x_offset_px=x,
                    box_size_px=box,
                    command=d.command,
                    left_rate=d.left_rate,
                    right_rate=d.right_rate,
                )
            )
    return path


@pytest.fixture(scope="module")
def sim_runs(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    sc = load_scenarios()
    chosen = [sc["static_off_centre"], sc["hidden_2s"]]
    wide = CrispController(centre_band_px=120.0, name="fuzzy")  # stands in as a second controller
    folder = tmp_path_factory.mktemp("runs")
    runs = simulate_all(chosen, [CrispController(), wide], progress=False, log_dir=folder)
    return runs, folder


def test_simulated_logs_give_the_same_metrics_as_the_runs(sim_runs) -> None:  # type: ignore[no-untyped-def]
    runs, folder = sim_runs
    logs = sorted(folder.glob("*.jsonl"))
    assert len(logs) == 4
    from_logs = compare_logs(logs, make=make_controller)
    direct = summarise_runs(runs)
    key = lambda s: (s.scenario, s.controller)  # noqa: E731
    a = {key(s): s.metrics.as_dict() for s in from_logs.runs}
    b = {key(s): s.metrics.as_dict() for s in direct.runs}
    assert a.keys() == b.keys()
    for k in a:
        for f, v in a[k].items():
            assert (
                (math.isnan(v) and math.isnan(b[k][f]))
                if isinstance(v, float) and math.isnan(v)
                else v == pytest.approx(b[k][f])
            ), (k, f)
    assert len(from_logs.claims) == 2 and not from_logs.replays


def test_report_files_and_contents(sim_runs, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    runs, _ = sim_runs
    cmp = summarise_runs(runs)
    files = write_report(cmp, tmp_path / "rep", preamble="Set-up paragraph.")
    md = files.markdown.read_text()
    assert "Set-up paragraph." in md and "static_off_centre" in md and "hidden_2s" in md
    assert "## The claim" in md and "command switches per second" in md
    html = files.html.read_text()
    assert html.startswith("<!DOCTYPE html>") and "<table>" in html and "static_off_centre" in html
    for p in files.plots:
        assert p.read_bytes()[:8] == PNG and p.stat().st_size > 5000
        # The HTML stands alone: each plot is embedded as a data URI of its own bytes.
        assert f"]({p.name})" in md and f'src="{p.name}"' not in html
        assert f'src="{embed_image(p)}"' in html
    assert "---|" not in html and "nan" not in md.replace("nanosecond", "")
    assert {p.name for p in files.plots} >= {"paths.png", "signals.png", "rates.png", "metrics.png"}
    with files.csv.open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4 and {r["controller"] for r in rows} == {"crisp", "fuzzy"}
    assert float(rows[0]["rate_tv_per_s"]) >= 0
    table = format_table(cmp)
    assert table.splitlines()[0].startswith("scenario") and len(table.splitlines()) == 2 + 4


def test_compare_logs_replays_real_logs(tmp_path: Path) -> None:
    real = _real_log(tmp_path / "real.jsonl")
    wide = CrispController(centre_band_px=120.0, name="wide")
    cmp = compare_logs(
        [real],
        make=lambda name: CrispController() if name == "crisp" else wide,
        replay_with=("crisp", "wide"),
    )
    assert len(cmp.replays) == 1 and not cmp.claims
    (pair,) = cmp.replays[0].pairs
    assert cmp.replays[0].n_frames == 60 and 0.3 < pair.turn_agreement.estimate < 1.0
    assert int(pair.directions.sum()) == 60
    # A real log has no ground truth: no metrics row (no distance, no collision), only its trace.
    assert not cmp.runs and len(cmp.traces) == 1
    md = write_report(cmp, tmp_path / "rep").markdown.read_text()
    assert "collision" not in md and "What a replay cannot show" in md


def test_compare_cli_simulated_and_real(sim_runs, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:  # type: ignore[no-untyped-def]
    _, folder = sim_runs
    real = _real_log(tmp_path / "real.jsonl")
    crisp_logs = sorted(folder.glob("*--crisp.jsonl"))
    # Real and simulated logs are different kinds of evidence: not mixed in one table.
    assert main(["compare", *map(str, crisp_logs), str(real), "--out", str(tmp_path / "mixed")]) == 1
    assert "mixed with simulated ones" in capsys.readouterr().err
    # --replay replays every log, simulated or real, open loop, as rate vectors.
    code = main(["compare", *map(str, crisp_logs), str(real), "--replay", "--out", str(tmp_path / "out")])
    out = capsys.readouterr()
    assert code == 0, out.err
    lines = out.out.strip().splitlines()
    assert lines[-1] == str(tmp_path / "out" / "report.md")
    assert any("turn direction agreement" in line for line in lines)
    md = (tmp_path / "out" / "report.md").read_text()
    assert "What a replay cannot show" in md and "nearest" not in md and "Agreement matrix" not in md
    assert (tmp_path / "out" / "replay.png").read_bytes()[:8] == PNG


def test_compare_cli_bad_input_is_one_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"type": "frame"}\n')
    for args in (
        ["compare", str(tmp_path / "missing.jsonl"), "--out", str(tmp_path)],
        ["compare", str(bad), "--out", str(tmp_path)],
    ):
        r = subprocess.run(
            [sys.executable, "-m", "fuzzytrack.cli", *args],
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
        )
        assert r.returncode == 1, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


def test_demo_small_prints_differences_then_path_last(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "fuzzytrack.cli",
            "demo",
            "--out",
            str(out),
            "--scenario",
            "static_off_centre",
            "--controller",
            "crisp",
            "--controller",
            "fuzzy",
            "--seeds",
            "6",
            "--no-analysis",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert r.returncode == 0, r.stderr
    lines = r.stdout.strip().splitlines()
    assert lines[-1] == str(out / "report.md")
    assert lines[0].startswith("scenario") and any(line.startswith("static_off_centre") for line in lines)
    # Every comparison is a measured difference over the seeds, never a verdict of one run.
    diffs = [line for line in lines if line.strip().startswith("named/static_off_centre")]
    assert diffs and all("[" in line and "p_holm" in line and "n 6" in line for line in diffs)
    assert "holds" not in r.stdout and "FAILS" not in r.stdout
    assert "experiment" in r.stderr and "simulating" in r.stderr  # the tqdm bars
    experiment = ("runs.csv", "summary.csv", "paired.csv", "report.md", "report.html")
    for name in ("report.html", "metrics.csv", *(f"experiment/{f}" for f in experiment)):
        assert (out / name).is_file(), name
    assert (out / "runs" / "static_off_centre--crisp.jsonl").is_file()
    assert "Measured differences" in (out / "report.md").read_text()


def test_demo_unknown_scenario_is_an_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["demo", "--scenario", "nope", "--quiet"]) == 1
    assert "unknown scenario" in capsys.readouterr().err


def test_demo_rules_option_reaches_the_fuzzy_controller(tmp_path: Path) -> None:
    from fuzzytrack.robot.controllers import make_controller as mk

    try:
        mk("fuzzy")
    except ImportError as exc:
        pytest.skip(f"needs fuzzy.FuzzyController: {exc}")
    rules = Path(__file__).resolve().parents[3] / "fuzzy" / "data" / "ball_follow.fis"
    bad = tmp_path / "bad.fis"
    bad.write_text("[System]\nName='x'\n")
    args = [
        "demo",
        "--out",
        str(tmp_path / "d"),
        "--scenario",
        "static_off_centre",
        "--seeds",
        "2",
        "--no-analysis",
        "--quiet",
    ]
    assert main([*args, "--controller", "fuzzy", "--rules", str(rules)]) == 0
    assert main([*args, "--controller", "fuzzy", "--rules", str(bad)]) == 1
