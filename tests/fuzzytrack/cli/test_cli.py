"""The ``fuzzytrack`` command line: help, version, ``decide`` and its errors."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from fuzzytrack.cli import main

FUZZYTRACK = [sys.executable, "-m", "fuzzytrack.cli"]


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*FUZZYTRACK, *args], capture_output=True, text=True, timeout=60, check=False)


def test_help_and_version() -> None:
    r = run("--help")
    assert r.returncode == 0 and "decide" in r.stdout
    v = run("--version")
    assert v.returncode == 0 and v.stdout.startswith("fuzzytrack ")


@pytest.mark.parametrize(
    ("args", "command", "rates"),
    [
        (["--x-offset", "0", "--box-size", "50"], "F", (0.7, 0.7)),
        (["--x-offset", "-71", "--box-size", "50"], "L", (-0.4, 0.4)),
        (["--x-offset", "71", "--box-size", "50"], "R", (0.4, -0.4)),
        (["--x-offset", "0", "--box-size", "136"], "S", (0.0, 0.0)),
        (["--x-offset", "0", "--box-size", "231"], "B", (-0.5, -0.5)),
        (["--no-ball"], "P", (0.3, -0.3)),
    ],
)
def test_decide_crisp_json(
    capsys: pytest.CaptureFixture[str], args: list[str], command: str, rates: tuple[float, float]
) -> None:
    assert main(["decide", "--controller", "crisp", *args]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out == {"controller": "crisp", "command": command, "left_rate": rates[0], "right_rate": rates[1]}


def test_decide_subprocess_is_one_json_line() -> None:
    r = run("decide", "--controller", "crisp", "--x-offset", "10", "--box-size", "20")
    assert r.returncode == 0, r.stderr
    assert len(r.stdout.strip().splitlines()) == 1
    assert json.loads(r.stdout)["command"] == "F"


@pytest.mark.parametrize(
    "args",
    [
        ["decide", "--x-offset", "abc"],
        ["decide", "--controller", "nonsense"],
        ["decide", "--frobnicate"],
        ["no-such-command"],
    ],
)
def test_bad_arguments_one_line_exit_2(args: list[str]) -> None:
    r = run(*args)
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "error" in r.stderr


def test_out_of_range_value_is_a_clear_error() -> None:
    r = run("decide", "--x-offset", "1000", "--box-size", "50")
    assert r.returncode == 1
    assert "x_offset_px" in r.stderr and "Traceback" not in r.stderr
