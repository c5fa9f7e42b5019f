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
