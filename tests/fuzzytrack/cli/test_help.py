"""Every ``fuzzytrack`` command's ``--help``: defaults shown, one example that parses; output hygiene."""

from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from fuzzytrack.cli import build_parser, main
from fuzzytrack.cli._examples import EXAMPLES
from fuzzytrack.runlog import FrameRecord, RunHeader, RunLogWriter


def _commands(
    parser: argparse.ArgumentParser, prefix: str = ""
) -> Iterator[tuple[str, argparse.ArgumentParser]]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                full = f"{prefix} {name}".strip()
                yield full, sub
                yield from _commands(sub, full)


def test_every_command_has_an_example_that_parses_and_shows_defaults() -> None:
    parser = build_parser()
    commands = dict(_commands(parser))
    missing = sorted(set(commands) - set(EXAMPLES))
    assert not missing, f"add an example for {missing} to fuzzytrack/cli/_examples.py"
    for name, sub in commands.items():
        text = sub.format_help()
        assert "example:" in text, name
        for line in EXAMPLES[name]:
            words = shlex.split(line)
            assert words[0] == "fuzzytrack" and " ".join(words[1:]).startswith(name), line
            if "--help" not in words:
                parser.parse_args(words[1:])  # a usage error would exit 2
    # Defaults come from argparse's defaults formatter.
    assert "(default: 161)" in commands["rules surface"].format_help()
    assert "(default: fuzzytrack-demo)" in commands["demo"].format_help()


def _log(path: Path) -> Path:
    header = RunHeader(controller="crisp", source="test", frame_width=640, frame_height=480, detector="paper")
    with RunLogWriter(path, header) as w:
        for k in range(3):
            w.write(
                FrameRecord(
                    t_s=k / 30,
                    frame_index=k,
                    found=True,
                    x_offset_px=10.0 * k,
                    box_size_px=50.0,
                    command="F",
                    left_rate=0.7,
                    right_rate=0.7,
                )
            )
    return path


def test_log_export_writes_csv_and_says_so(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = _log(tmp_path / "run.jsonl")
    out = tmp_path / "run.csv"
    assert main(["log", "export", str(log), "--csv", str(out)]) == 0
    assert capsys.readouterr().out.strip() == f"wrote {out}"
    rows = out.read_text().strip().splitlines()
    assert len(rows) == 1 + 3 and "x_offset_px" in rows[0]
    assert main(["log", "export", str(log), "--csv", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == [str(out)]
    # --out checked before the log is read: a folder is refused, a missing log named.
    assert main(["log", "export", str(log), "--csv", str(tmp_path)]) == 1
    assert "is a folder" in capsys.readouterr().err
    assert main(["log", "export", str(tmp_path / "nope.jsonl"), "--csv", str(out)]) == 1
    assert "nope.jsonl" in capsys.readouterr().err


def test_opencv_log_lines_silenced_unless_debug() -> None:
    # No /dev/video97: OpenCV's video back ends log "[ WARN:0@...] ... can't open camera".
    env = {k: v for k, v in os.environ.items() if k not in ("FUZZYTRACK_DEBUG", "OPENCV_LOG_LEVEL")}
    args = [sys.executable, "-m", "fuzzytrack", "detect", "97", "--max-frames", "1"]
    r = subprocess.run(args, capture_output=True, text=True, timeout=120, check=False, env=env)
    assert r.returncode == 1
    assert r.stderr.strip().splitlines() == [
        "fuzzytrack detect: error: camera 97: cannot open it (is it connected and free?)"
    ]
    debug = {**env, "FUZZYTRACK_DEBUG": "1"}
    r = subprocess.run(args, capture_output=True, text=True, timeout=120, check=False, env=debug)
    assert "WARN" in r.stderr  # OpenCV's own lines, kept for debugging


DEMO_SMALL = ["--scenario", "static_off_centre", "--controller", "crisp", "--no-analysis", "--quiet"]


def test_demo_refuses_old_run_logs_cleans_with_clean_and_prints_json(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), *DEMO_SMALL]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[-1] == str(out / "report.md")
    assert f"wrote {out / 'report.html'}" in lines and f"wrote {out / 'metrics.csv'}" in lines
    stale = out / "runs" / "older--fuzzy.jsonl"
    stale.write_text("{}\n")
    mine = out / "notes.txt"
    mine.write_text("keep me")
    # Again into the same folder: refused before any simulation, nothing removed.
    assert main(["demo", "--out", str(out), *DEMO_SMALL]) == 1
    err = capsys.readouterr().err
    assert "holds 2 run log(s) of an earlier run; pass --clean" in err and stale.is_file()
    assert main(["demo", "--out", str(out), *DEMO_SMALL, "--clean", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert not stale.exists() and mine.read_text() == "keep me"  # only its own files go
    assert summary["report"] == str(out / "report.md")
    assert str(out / "runs" / "static_off_centre--crisp.jsonl") in summary["wrote"]
    assert all(Path(p).is_file() for p in summary["wrote"])
    run = summary["runs"][0]
    assert run["scenario"] == "static_off_centre" and "time_to_acquire_s" in run["metrics"]
    # A file where the folder should be is refused before any work.
    assert main(["demo", "--out", str(mine), *DEMO_SMALL]) == 1
    assert "is a file; expected a folder" in capsys.readouterr().err
    # compare --json on the fresh logs: null for a missing metric, never NaN.
    logs = sorted((out / "runs").glob("*.jsonl"))
    assert main(["compare", *map(str, logs), "--out", str(tmp_path / "cmp"), "--json"]) == 0
    text = capsys.readouterr().out
    assert "NaN" not in text and json.loads(text)["runs"][0]["controller"] == "crisp"


def test_codegen_json_and_wrote_lines(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["codegen", "--grid", "5x5", "--fit", "sample", "--out", str(tmp_path / "t")]) == 0
    out = capsys.readouterr().out
    assert (
        f"wrote {tmp_path / 't' / 'fuzzy_tables.c'}" in out
        and f"wrote {tmp_path / 't' / 'report.json'}" in out
    )
    assert main(["codegen", "--grid", "5x5", "--fit", "sample", "--out", str(tmp_path / "t"), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["table_bytes"] > 0 and str(tmp_path / "t" / "fuzzy_tables.h") in d["wrote"]
    (tmp_path / "f").write_text("x")
    assert main(["codegen", "--out", str(tmp_path / "f")]) == 1
    assert "is a file" in capsys.readouterr().err


def test_detect_annotate_says_what_it_wrote(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import cv2
    import numpy as np

    image = tmp_path / "blank.png"
    cv2.imwrite(str(image), np.full((120, 160, 3), 90, np.uint8))
    out = tmp_path / "drawn.png"
    assert main(["detect", str(image), "--annotate", str(out), "--quiet", "--json"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["found"] is False  # stdout stays one JSON record per frame
    assert f"wrote {out}" in captured.err.splitlines() and out.is_file()
