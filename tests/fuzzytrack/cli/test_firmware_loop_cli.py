"""``fuzzytrack experiment run --firmware``: the firmware-in-the-loop rows and the bad options."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from fuzzytrack.cli import main
from fuzzytrack.pic.toolchain import INSTALL_COMMAND


def _err_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err
    return err


def test_gpsim_missing_names_the_installer(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("FUZZYTRACK_PIC_PREFIX", str(tmp_path / "no-toolchain"))
    monkeypatch.setenv("PATH", str(tmp_path))  # no gpsim on PATH either
    argv = ["experiment", "run", "default", "--out", str(tmp_path / "o"), "--controller", "crisp"]
    assert main([*argv, "--firmware", "gpsim"]) != 0
    err = _err_line(capsys)
    assert "gpsim not found" in err and INSTALL_COMMAND in err


def test_gpsim_with_a_controller_the_chip_does_not_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["experiment", "run", "default", "--out", str(tmp_path / "o"), "--controller", "fuzzy"]
    assert main([*argv, "--firmware", "gpsim"]) != 0
    err = _err_line(capsys)
    assert "the chip does not run fuzzy" in err and "crisp, fuzzy-fixed" in err


def test_unknown_target_and_target_without_gpsim(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["experiment", "run", "default", "--out", str(tmp_path / "o"), "--controller", "crisp"]
    assert main([*argv, "--firmware", "host", "--target", "16f84"]) != 0
    assert "target must be one of 16f877a, 18f4550" in _err_line(capsys)
    assert main([*argv, "--target", "16f877a"]) != 0
    assert "--target applies to --firmware gpsim only" in _err_line(capsys)


def test_firmware_host_adds_rows_beside_the_python_loop(tmp_path: Path) -> None:
    out = tmp_path / "exp"
    argv = ["experiment", "run", "default", "--out", str(out), "--seeds", "2", "--workers", "1"]
    argv += ["--family", "named/static_off_centre", "--controller", "fuzzy-fixed", "--firmware", "host"]
    assert main([*argv, "--quiet"]) == 0
    with (out / "runs.csv").open(newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    by = {(r["controller"], r["seed"]): r for r in rows}
    assert {c for c, _ in by} == {"fuzzy-fixed", "fuzzy-fixed+host"}
    for (c, seed), r in by.items():
        if c == "fuzzy-fixed":
            twin = by[("fuzzy-fixed+host", seed)]
            # Same seeds and errors, different wheels: close, not equal (the wire, the chip's ticks).
            assert twin["rms_bearing_deg"] != r["rms_bearing_deg"]
            assert abs(float(twin["fraction_in_zone"]) - float(r["fraction_in_zone"])) < 0.1
    assert "fuzzy-fixed+host" in (out / "report.md").read_text(encoding="utf-8")


def test_demo_firmware_gpsim_with_a_controller_the_chip_does_not_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["demo", "--out", str(tmp_path / "d"), "--controller", "fuzzy", "--firmware", "gpsim", "--quiet"]
    assert main(argv) != 0
    assert "the chip does not run fuzzy" in _err_line(capsys)
    assert not (tmp_path / "d").exists()  # refused before any output


def test_link_cut_in_the_experiment_shows_in_the_firmware_rows_only(tmp_path: Path) -> None:
    out = tmp_path / "cut"
    argv = ["experiment", "run", "default", "--out", str(out), "--seeds", "2", "--workers", "1", "--quiet"]
    argv += ["--family", "named/static_off_centre", "--controller", "fuzzy-fixed", "--firmware", "host"]
    assert main([*argv, "--link-cut", "1:6"]) == 0
    with (out / "runs.csv").open(newline="", encoding="utf-8") as f:
        rows = {(r["controller"], r["seed"]): r for r in csv.DictReader(f)}
    for (c, seed), r in rows.items():
        if c == "fuzzy-fixed":
            cut = rows[("fuzzy-fixed+host", seed)]
            # Stopped by the watchdog 0.5 s into a 6 s cut: the robot reaches the ball later.
            assert float(cut["time_to_success_s"] or "inf") > float(r["time_to_success_s"]) + 2.0


def test_wire_faults_need_the_firmware_and_a_well_formed_cut(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["experiment", "run", "default", "--out", str(tmp_path / "o"), "--controller", "crisp"]
    assert main([*argv, "--wire-drop", "0.1"]) != 0
    assert "apply to --firmware only" in _err_line(capsys)
    assert main([*argv, "--firmware", "host", "--link-cut", "5"]) != 0
    assert "--link-cut must be START_S:LEN_S" in _err_line(capsys)


FAULTS_SPEC = Path(__file__).resolve().parents[3] / "fuzzytrack" / "sim" / "data" / "faults.toml"


def test_spec_link_cut_is_counted_in_runs_csv_and_the_report(tmp_path: Path) -> None:
    """The packaged faults spec's 1 s cut: one watchdog stop per firmware run, none for the Python loop."""
    out = tmp_path / "faults"
    argv = ["experiment", "run", str(FAULTS_SPEC), "--out", str(out), "--seeds", "2", "--workers", "1"]
    argv += ["--family", "static_link_cut", "--controller", "fuzzy-fixed", "--firmware", "host", "--quiet"]
    assert main(argv) == 0
    with (out / "runs.csv").open(newline="", encoding="utf-8") as f:
        rows = {(r["controller"], r["seed"]): r for r in csv.DictReader(f)}
    assert len(rows) == 4
    for (c, _), r in rows.items():
        if c == "fuzzy-fixed":  # the Python loop: no wire, no watchdog, empty cells
            assert r["watchdog_stops"] == "" and r["bytes_cut"] == ""
        else:
            assert r["watchdog_stops"] == "1"
            assert 0.4 < float(r["watchdog_stopped_s"]) < 0.6  # the last 0.5 s of a 1 s cut
            assert int(r["bytes_cut"]) > 0 and r["bytes_dropped"] == "0"
    report = (out / "report.md").read_text(encoding="utf-8")
    assert "## Link and watchdog (firmware loops)" in report
    assert "| static_link_cut | fuzzy-fixed+host | 2 / 2 | 2 |" in report
    assert "| static_link_cut | fuzzy-fixed | no wire (no firmware) |" in report
    assert "static_link_cut: drop 0 %, corrupt 0 %, link cut 2-3 s" in report
    # The command line overrides the spec's cut: none, no stop.
    out2 = tmp_path / "nocut"
    assert main([*argv[:4], str(out2), *argv[5:], "--link-cut", "none"]) == 0
    with (out2 / "runs.csv").open(newline="", encoding="utf-8") as f:
        stops = {r["watchdog_stops"] for r in csv.DictReader(f) if r["controller"] == "fuzzy-fixed+host"}
    assert stops == {"0"}


def test_a_link_cut_past_the_end_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["experiment", "run", "default", "--out", str(tmp_path / "o"), "--controller", "crisp"]
    argv += ["--family", "named/static_off_centre", "--firmware", "host"]
    assert main([*argv, "--link-cut", "11.5:1"]) != 0
    err = _err_line(capsys)
    assert "--link-cut (family named/static_off_centre)" in err and "past the end of the run (12 s)" in err
    assert main([*argv, "--wire-drop", "1.5"]) != 0
    assert "--wire-drop: must lie in 0..1, got 1.5" in _err_line(capsys)
    assert not (tmp_path / "o").exists()


def test_demo_firmware_logs_the_example_runs_watchdog_stop(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from fuzzytrack.runlog import read_runlog

    scenarios = FAULTS_SPEC.with_name("faults.json")
    out = tmp_path / "d"
    argv = ["demo", "--out", str(out), "--scenarios", str(scenarios), "--scenario", "link_cut_1s"]
    argv += ["--controller", "fuzzy-fixed", "--firmware", "host", "--no-analysis", "--quiet"]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    line = next(ln for ln in printed.splitlines() if "fuzzy-fixed+host" in ln and "link_cut_1s" in ln)
    assert "link cut 2-3 s: 1 watchdog stop(s)" in line
    log = read_runlog(out / "runs" / "link_cut_1s--fuzzy-fixed+host.jsonl")
    assert [e.event for e in log.events][:2] == ["link_cut", "watchdog_stop"]
    stopped = [r.t_s for r in log.records if r.truth is not None and r.truth.extra["watchdog_stopped"]]
    # From 0.5 s after the chip's last frame before the cut (t = 2 s) to the first frame after it.
    assert 2.45 < stopped[0] <= 2.5 and 2.95 < stopped[-1] <= 3.0 + 1e-9, stopped
    # The Python loop's example of the same scenario has no wire: no watchdog in its log.
    plain = read_runlog(out / "runs" / "link_cut_1s--fuzzy-fixed.jsonl")
    assert not plain.events and "watchdog_stopped" not in plain.records[0].truth.extra  # type: ignore[union-attr]
