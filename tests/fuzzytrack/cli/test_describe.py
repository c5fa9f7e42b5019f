"""``fuzzytrack describe``: the describing-function analysis as a command (files, JSON, one-line errors)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from fuzzytrack.cli import main
from tests.tolerances import DF_AMPLITUDE_TARGET


def test_describe_writes_the_section_and_the_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "df"
    assert main(["describe", "--out", str(out), "--turn-rates", "0.8", "--bearings", "-15", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    ((point,),) = [summary["sweep"]]
    (sim,) = point["simulated"]
    assert point["turn_rate"] == 0.8 and sim["label"] == "limit cycle"
    nearest = min(point["predicted"], key=lambda c: abs(c["amplitude_px"] / sim["fundamental_px"] - 1))
    assert abs(nearest["amplitude_px"] / sim["fundamental_px"] - 1) <= DF_AMPLITUDE_TARGET
    assert (summary["within_target"], summary["simulated_cycles"]) == (1, 1)
    md = (out / "describing.md").read_text(encoding="utf-8")
    assert "Describing-function analysis" in md and "1 of 1 simulated limit cycles" in md
    assert (out / "describing.png").stat().st_size > 10_000


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--turn-rates", "0,0.5"], "turn rates must be in (0, 1]"),
        (["--turn-rates", "a:b"], "expected rates like"),
        (["--bearings", "-45"], "inside the 60 deg view"),
        (["--controller", "nope"], "invalid choice"),
    ],
)
def test_describe_bad_options_are_one_line(
    args: list[str], needle: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["describe", *args])
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err


def test_describe_refuses_a_file_as_out(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["describe", "--out", str(f), "--turn-rates", "0.4"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is a file" in err[0]
    assert f.read_text() == "x"
