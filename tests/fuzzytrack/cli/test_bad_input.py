"""Bad input that used to be accepted with exit 0 or printed raw library text (issue 16 item 18).

One rule for every command: a bad option value or usage (checked before any file is read)
exits 2 with one line; a bad file, a bad value inside one, or failed work exits 1 with one
line naming the file or field.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from fuzzytrack.cli import describe_error, main

FUZZYTRACK = [sys.executable, "-m", "fuzzytrack.cli"]


def _usage_error(capsys: pytest.CaptureFixture[str], args: list[str]) -> str:
    with pytest.raises(SystemExit) as exit_:
        main(args)
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


@pytest.mark.parametrize(
    ("args", "option"),
    [
        (
            ["track", "--source", "v.mp4", "--port", "none", "--log", "l.jsonl", "--frame-period-ms", "nan"],
            "--frame-period-ms",
        ),
        (
            ["track", "--source", "v.mp4", "--port", "none", "--log", "l.jsonl", "--frame-period-ms", "0"],
            "--frame-period-ms",
        ),
        (
            ["track", "--source", "v.mp4", "--port", "none", "--log", "l.jsonl", "--max-frames", "-3"],
            "--max-frames",
        ),
        (["track", "--source", "v.mp4", "--port", "none", "--log", "l.jsonl", "--baud", "0"], "--baud"),
        (
            ["track", "--source", "v.mp4", "--port", "none", "--log", "l.jsonl", "--ack-wait-ms", "-1"],
            "--ack-wait-ms",
        ),
        (["virtual-robot", "--duration", "-1"], "--duration"),
        (["decide", "--x-offset", "nan"], "--x-offset"),
        (["decide", "--box-size", "inf"], "--box-size"),
    ],
    ids=["period-nan", "period-0", "max-frames-neg", "baud-0", "ack-neg", "duration-neg", "x-nan", "box-inf"],
)
def test_bad_option_values_are_usage_errors(
    capsys: pytest.CaptureFixture[str], args: list[str], option: str
) -> None:
    line = _usage_error(capsys, args)  # all of these were accepted with exit 0 before
    assert option in line


def test_on_chip_without_a_robot_is_a_usage_error(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code = main(
        ["track", "--source", "v.mp4", "--port", "none", "--on-chip", "--log", str(tmp_path / "l.jsonl")]
    )
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--on-chip" in err[0]
    assert not (tmp_path / "l.jsonl").exists()


def test_decide_outside_the_range_warns_and_evaluates(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["decide", "--controller", "fuzzy", "--x-offset", "1e9", "--box-size", "100"]) == 0
    captured = capsys.readouterr()
    json.loads(captured.out)
    assert "x_offset_px = 1e+09 is outside its range [-320, 320]" in captured.err


def test_eval_outside_the_range_warns(capsys: pytest.CaptureFixture[str], repo_root: Path) -> None:
    rules = str(repo_root / "fuzzy" / "data" / "ball_follow.fis")
    assert main(["eval", rules, "x_offset_px=1e9", "box_size_px=100"]) == 0
    assert "x_offset_px = 1e+09 is outside its range" in capsys.readouterr().err


def test_demo_with_a_binary_rule_file_fails(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    bad = tmp_path / "model.fis"
    bad.write_bytes(b"\x00\x01\x02binary")
    code = main(
        [
            "demo",
            "--rules",
            str(bad),
            "--out",
            str(tmp_path / "out"),
            "--quiet",
            "--no-vision",
            "--no-analysis",
        ]
    )
    assert code == 1  # the fuzzy controllers were skipped and only crisp ran (exit 0) before
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "model.fis" in err[0] and "binary" in err[0]


def test_demo_with_a_wrong_interface_fails(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, shared: Path
) -> None:
    tipper = shared / "reference" / "fuzzylite" / "original" / "mamdani" / "matlab" / "tipper.fis"
    code = main(
        [
            "demo",
            "--rules",
            str(tipper),
            "--out",
            str(tmp_path / "out"),
            "--quiet",
            "--no-vision",
            "--no-analysis",
        ]
    )
    assert code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "tipper.fis" in err[0]


def test_os_errors_read_path_and_reason_without_errno() -> None:
    assert (
        describe_error(FileNotFoundError(2, "No such file or directory", "x.mp4"))
        == "x.mp4: No such file or directory"
    )
    assert describe_error(PermissionError(13, "Permission denied")) == "Permission denied"
    assert (
        describe_error(OSError("cannot write out.c: File too large")) == "cannot write out.c: File too large"
    )


def test_a_broken_video_gives_one_line_without_ffmpeg_logs(tmp_path: Path) -> None:
    video = tmp_path / "broken.mp4"
    video.write_bytes(b"\x00\x00\x00\x18ftypmp42" + bytes(range(256)) * 20)
    r = subprocess.run(
        [*FUZZYTRACK, "detect", str(video)], capture_output=True, text=True, timeout=120, check=False
    )
    assert r.returncode == 1
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "broken.mp4" in lines[0], (
        r.stderr
    )  # "[mov,mp4,...] moov atom not found" before
