"""fuzzytrack.analysis.replay and .replayreport: wheel-rate vectors, turn directions, the words."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from fuzzy.crisp import CrispController
from fuzzy.decision import CommandRates
from fuzzytrack.analysis.realruns import read_real_log
from fuzzytrack.analysis.replay import CANNOT_SHOW, replay_log, turn_direction
from fuzzytrack.analysis.replayreport import write_replay_report
from fuzzytrack.runlog import FrameRecord, RunHeader, RunLogWriter
from tests.tolerances import REAL_LOG_METRIC_TOL as TOL


def _log(path: Path, x: list[float | None], box: float = 50.0) -> Path:
    header = RunHeader(
        controller="crisp", source="v.mp4", frame_width=640, frame_height=480, detector="paper"
    )
    with RunLogWriter(path, header) as w:
        for k, xk in enumerate(x):
            w.write(
                FrameRecord(
                    t_s=k * 0.1,
                    frame_index=k,
                    found=xk is not None,
                    x_offset_px=xk,
                    box_size_px=box if xk is not None else None,
                )
            )
    return path


def test_turn_direction_dead_zone() -> None:
    # turn = (left - right) / 2: 0.05 is inside a 0.05 dead zone, 0.06 is a right turn.
    d = turn_direction([0.1, 0.12, -0.12, 0.4, 0.7], [0.0, 0.0, 0.0, -0.4, 0.7], dead_zone=0.05)
    assert d.tolist() == [0, 1, -1, 1, 0]


def test_replay_compares_rate_vectors_with_known_answers(tmp_path: Path) -> None:
    # Crisp: F, L, R, F; a crisp rule with a 150 px forward band: F, F, F, F.
    log = read_real_log(_log(tmp_path / "a.jsonl", [0.0, -100.0, 100.0, 0.0]))
    wide = CrispController(centre_band_px=150.0, name="wide")
    rp = replay_log(log, [CrispController(), wide])
    (pair,) = rp.pairs
    r = CommandRates()
    f, lft, rgt = np.array(r.of("F")), np.array(r.of("L")), np.array(r.of("R"))
    diffs = [0.0, float(np.linalg.norm(lft - f)), float(np.linalg.norm(rgt - f)), 0.0]
    assert pair.mean_rate_diff.estimate == pytest.approx(sum(diffs) / 4, abs=TOL)
    assert pair.rate_diff_quantiles["max"] == pytest.approx(max(diffs), abs=TOL)
    # Turn directions: crisp straight, left, right, straight; wide straight throughout.
    assert pair.turn_agreement.estimate == pytest.approx(0.5, abs=TOL)
    assert pair.directions.tolist() == [[0, 1, 0], [0, 2, 0], [0, 1, 0]]
    # Crisp's rate total variation over 0.3 s: F->L, L->R, R->F, both wheels.
    tv = sum(float(np.abs(b - a).sum()) for a, b in ((f, lft), (lft, rgt), (rgt, f))) / 0.3
    crisp = next(c for c in rp.controllers if c.name == "crisp")
    assert crisp.rate_tv_per_s.estimate == pytest.approx(tv, abs=TOL)
    assert next(c for c in rp.controllers if c.name == "wide").rate_tv_per_s.estimate == 0.0
    same = replay_log(log, [CrispController(), CrispController(name="crisp2")]).pairs[0]
    assert same.turn_agreement.estimate == 1.0 and same.mean_rate_diff.estimate == 0.0


def test_replay_report_says_what_a_replay_cannot_show(tmp_path: Path) -> None:
    x = [100 * math.sin(k / 6) if k % 9 else None for k in range(80)]
    log = read_real_log(_log(tmp_path / "a.jsonl", x, box=80.0))
    rp = replay_log(log, [CrispController(), CrispController(centre_band_px=120.0, name="wide")])
    files = write_replay_report([rp], tmp_path / "rep")
    md = files.markdown.read_text()
    assert CANNOT_SHOW in md and "would have moved differently" in md
    assert "dead zone of ±0.05" in md and "nearest" not in md
    # Every figure comes with its CI.
    assert md.count("[") - md.count("](") >= 4
    assert files.html.read_text().count("data:image/png;base64,") == 1
    with pytest.raises(ValueError, match="two or more controllers"):
        replay_log(log, [CrispController()])
