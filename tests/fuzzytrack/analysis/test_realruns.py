"""fuzzytrack.analysis.realruns and .realreport: real-log metrics with known answers, gaps, the CLI."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest

from fuzzytrack.analysis.realruns import analyse_log, compare_real_logs, read_real_log
from fuzzytrack.cli import main
from fuzzytrack.runlog import FrameRecord, LinkRecord, RunHeader, RunLogWriter
from tests.tolerances import REAL_LOG_METRIC_TOL as TOL

DT = 0.1  # 10 Hz hand-made logs: every time is an exact tenth


def _log(
    path: Path,
    *,
    x: Sequence[float | None],
    box: Sequence[float] | None = None,
    left: Sequence[float] | None = None,
    right: Sequence[float] | None = None,
    links: Sequence[LinkRecord | None] | None = None,
    index: Sequence[int] | None = None,
    events: Sequence[tuple[int, str, str]] = ((-1, "stop", "end of source"),),
    controller: str = "crisp",
    source: str = "video.mp4",
) -> Path:
    """A real run log: ``x[k]`` None means no ball in frame ``k``; events after frame k (-1: last)."""
    n = len(x)
    header = RunHeader(
        controller=controller,
        source=source,
        frame_width=640,
        frame_height=480,
        detector="paper",
        port="loop://",
    )
    with RunLogWriter(path, header) as w:
        for k in range(n):
            found = x[k] is not None
            w.write(
                FrameRecord(
                    t_s=k * DT,
                    frame_index=index[k] if index is not None else k,
                    found=found,
                    x_offset_px=x[k],
                    box_size_px=(box[k] if box is not None else 150.0) if found else None,
                    left_rate=left[k] if left is not None else 0.0,
                    right_rate=right[k] if right is not None else 0.0,
                    link=links[k] if links is not None else None,
                )
            )
            for at, ev, detail in events:
                if at == k or (at == -1 and k == n - 1):
                    w.event(k * DT + 0.01, ev, detail, frame_index=k)
    return path


def _metric(path: Path, key: str) -> float:
    return analyse_log(read_real_log(path)).metrics[key].estimate


def test_in_band_fraction(tmp_path: Path) -> None:
    # 4 of 10 frames centred at stop distance; 3 seen but off centre or too far; 3 not seen.
    x = [0.0, 10.0, -70.0, 70.0, 100.0, 0.0, 0.0, None, None, None]
    box = [150.0, 130.0, 230.0, 200.0, 150.0, 129.0, 231.0, 0.0, 0.0, 0.0]
    assert _metric(_log(tmp_path / "a.jsonl", x=x, box=box), "in_band_fraction") == pytest.approx(
        0.4, abs=TOL
    )


def test_rms_x_and_box_error_over_frames_with_the_ball(tmp_path: Path) -> None:
    x = [3.0, None, -4.0, None]
    box = [136.0 + 6, 0.0, 136.0 - 8, 0.0]
    p = _log(tmp_path / "a.jsonl", x=x, box=box)
    assert _metric(p, "rms_x_px") == pytest.approx(math.sqrt((9 + 16) / 2), abs=TOL)
    assert _metric(p, "rms_box_error_px") == pytest.approx(math.sqrt((36 + 64) / 2), abs=TOL)


def test_time_lost(tmp_path: Path) -> None:
    # 3 frames without the ball, each standing for one 0.1 s period.
    p = _log(tmp_path / "a.jsonl", x=[0.0, None, None, 0.0, None, 0.0])
    assert _metric(p, "lost_s") == pytest.approx(0.3, abs=TOL)


def test_time_to_recentre_after_each_reacquisition(tmp_path: Path) -> None:
    x: list[float | None] = [200.0, 200.0, 0.0, 0.0]  # first acquisition: centred after 0.2 s
    x += [None] * 6  # lost 0.6 s (>= 0.5 s): the next detection is a re-acquisition
    x += [150.0, 150.0, 150.0, 10.0, 0.0]  # centred 0.3 s after it
    x += [None, None, 200.0, 0.0]  # a 0.2 s dropout is flicker, not a re-acquisition
    x += [None] * 6 + [200.0, 200.0]  # re-acquired at the end, never centred: censored
    run = analyse_log(read_real_log(_log(tmp_path / "a.jsonl", x=x)))
    assert run.metrics["recentre_s"].estimate == pytest.approx((0.2 + 0.3) / 2, abs=TOL)
    assert (run.acquisitions, run.censored) == (3, 1)


def test_rate_total_variation_and_wheel_jerk(tmp_path: Path) -> None:
    left = [0.0, 0.5, 0.5, -0.5]
    p = _log(tmp_path / "tv.jsonl", x=[0.0] * 4, left=left, right=[0.0] * 4)
    # (0.5 + 0 + 1.0) over 0.3 s.
    assert _metric(p, "rate_tv_per_s") == pytest.approx(5.0, abs=TOL)
    # A step of 1 in the left rate at frame 2: acceleration per interval (0, 10, 0, 0) per s,
    # jerk (100, -100, 0) per s^2 on frames 2..4, averaged over both wheels (right: 0).
    step = [0.0, 0.0, 1.0, 1.0, 1.0]
    q = _log(tmp_path / "jerk.jsonl", x=[0.0] * 5, left=step, right=[0.0] * 5)
    assert _metric(q, "rms_jerk") == pytest.approx(math.sqrt((100**2 / 2 + 100**2 / 2 + 0) / 3), rel=1e-9)


def test_link_error_fraction_from_the_counters(tmp_path: Path) -> None:
    def lk(sent: int, lost: int, corrupt: int, unsent: int = 0) -> LinkRecord:
        return LinkRecord(
            sent=sent, acked=sent - lost - corrupt, lost=lost, corrupt=corrupt, unsent=unsent, connected=True
        )

    links = [lk(1, 0, 0), lk(2, 0, 0), lk(3, 1, 0), lk(4, 1, 1), lk(4, 1, 1, unsent=1)]
    p = _log(tmp_path / "a.jsonl", x=[0.0] * 5, links=links)
    # 3 errors (lost, corrupt, unsent) of 5 messages attempted.
    assert _metric(p, "link_error_fraction") == pytest.approx(3 / 5, abs=TOL)
    # Without a link the metric is absent, not zero.
    assert (
        "link_error_fraction"
        not in analyse_log(read_real_log(_log(tmp_path / "b.jsonl", x=[0.0] * 3))).metrics
    )


def _broken_log(path: Path, controller: str) -> Path:
    """60 frames: link lost at frame 20, restored at 30 (disconnected between), frames 40..44
    dropped, no stop event, and the last line cut off mid-record."""
    n = 60
    idx = [k if k < 40 else k + 5 for k in range(n)]
    links = [
        LinkRecord(sent=k + 1, acked=k + 1, connected=not 20 <= k < 30, unsent=max(0, min(k, 30) - 20))
        for k in range(n)
    ]
    x = [40 * math.sin(k / 5) for k in range(n)]
    _log(
        path,
        x=x,
        links=links,
        index=idx,
        controller=controller,
        events=((20, "link_lost", "port vanished"), (29, "link_restored", "loop://")),
    )
    data = path.read_bytes()
    path.write_bytes(data + b'{"type":"frame","t_s":6.0,"frame_in')
    return path


def test_gaps_of_a_broken_log_are_listed_with_times(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    a = _broken_log(tmp_path / "crisp.jsonl", "crisp")
    b = _broken_log(tmp_path / "fuzzy.jsonl", "fuzzy")
    run = analyse_log(read_real_log(a))
    kinds = {g.kind: g for g in run.gaps}
    assert set(kinds) == {"link lost", "frames dropped", "truncated end", "no stop event"}
    assert kinds["link lost"].t_s == pytest.approx(2.01) and kinds["link lost"].end_s == pytest.approx(2.91)
    assert (
        kinds["frames dropped"].t_s == pytest.approx(3.9)
        and "5 frame(s) skipped" in kinds["frames dropped"].detail
    )
    assert kinds["truncated end"].t_s == pytest.approx(5.9)
    out = tmp_path / "out"
    assert main(["compare", str(a), str(b), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert printed.strip().splitlines()[-1] == str(out / "report.md")
    md = (out / "report.md").read_text()
    for text in (
        "link lost at t=2.01..2.91 s (frame 20): port vanished",
        "frames dropped at t=3.90..4.00 s (frame 39): 5 frame(s) skipped (index 39 -> 45)",
        "truncated end at t=5.90 s",
        "no stop event at t=5.90 s",
    ):
        assert text in md and text in printed
    # Nothing a real log cannot know.
    assert "collision" not in md.split("Not in this report")[0] and "distance to the ball" not in md


def test_segments_paired_when_runs_share_a_script(tmp_path: Path) -> None:
    n = 100  # 10 s: two 5 s segments
    x = [50 * math.sin(k / 7) for k in range(n)]
    a = _log(tmp_path / "a.jsonl", x=x, left=[0.1 * (k % 2) for k in range(n)], right=[0.0] * n)
    b = _log(tmp_path / "b.jsonl", x=x, left=[0.0] * n, right=[0.0] * n, controller="fuzzy")
    cmp = compare_real_logs([a, b])
    assert cmp.shared_script
    tv = next(p for p in cmp.paired if p.metric == "rate_tv_per_s")
    # Run a's left rate changes by 0.1 every frame, b's never: b - a = -1.0 per s in each segment
    # (a segment's first frame carries the change from the previous one, so each holds 50 changes over 5 s).
    assert tv.segments == 2 and tv.difference.estimate == pytest.approx(-1.0, abs=1e-6)
    c = _log(tmp_path / "c.jsonl", x=x, source="0")
    assert not compare_real_logs([a, c]).paired


@pytest.fixture(scope="session")
def shared_video_logs(shared: Path, tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    """The shared video tracked by crisp and by fuzzy over the virtual robot: two genuine logs.

    300 frames (12.5 s of the 24 fps video) give two 5 s segments for the pairing.
    """
    video = shared / "data" / "video" / "green-ball-640x480.mp4"
    folder = tmp_path_factory.mktemp("shared-video-logs")
    logs = []
    for name in ("crisp", "fuzzy"):
        log = folder / f"{name}.jsonl"
        code = main(
            [
                "track",
                "--source",
                str(video),
                "--port",
                "virtual",
                "--controller",
                name,
                "--detector",
                "fast",
                "--max-frames",
                "300",
                "--log",
                str(log),
            ]
        )
        assert code == 0
        logs.append(log)
    return logs


@pytest.mark.shared
@pytest.mark.slow
def test_shared_video_pair_report_gives_every_figure_a_ci(
    shared_video_logs: list[Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "rep"
    assert main(["compare", *map(str, shared_video_logs), "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["compare", *map(str, shared_video_logs), "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["report"] == str(out / "report.md") and len(summary["runs"]) == 2
    assert all(None not in m.values() for r in summary["runs"] for m in r["metrics"].values())
    cmp = compare_real_logs(shared_video_logs)
    assert [r.facts.controller for r in cmp.runs] == ["crisp", "fuzzy"] and cmp.shared_script
    for r in cmp.runs:
        assert r.facts.link != "none" and r.facts.frames == 300
        for key, iv in r.metrics.items():
            assert not math.isnan(iv.estimate), key
            assert iv.ci_low <= iv.estimate <= iv.ci_high, key
    assert cmp.paired and all(p.segments == 2 for p in cmp.paired if p.metric != "recentre_s")
    md = (out / "report.md").read_text()
    table = md.split("## Metrics")[1].split("Acquisitions")[0]
    rows = [line for line in table.splitlines() if line.startswith("| ") and not line.startswith("| metric")]
    assert len(rows) == 8
    for line in rows:
        cells = [c.strip() for c in line.strip("|").split("|")][1:]
        assert all("[" in c and "]" in c and "no CI" not in c for c in cells), line
    assert "crisp" in md and "fuzzy" in md and "firmware" in md
    assert (out / "report.html").read_text().count("data:image/png;base64,") == 2
    # A recording does not answer the robot: both runs saw the same frames.
    assert np.array_equal(cmp.runs[0].series.found, cmp.runs[1].series.found)
    # The open-loop replay of the same pair: every figure with its CI as well.
    rep = tmp_path / "replay"
    assert main(["compare", *map(str, shared_video_logs), "--replay", "--out", str(rep), "--json"]) == 0
    replays = json.loads(capsys.readouterr().out)["replays"]
    assert len(replays) == 2
    for r in replays:
        figures = [p[k] for p in r["pairs"] for k in ("mean_rate_diff", "turn_agreement")]
        figures += list(r["rate_tv_per_s"].values())
        for f in figures:
            assert None not in f.values() and f["ci_low"] <= f["estimate"] <= f["ci_high"]


def test_report_under_a_file_size_limit_keeps_the_old_report(tmp_path: Path) -> None:
    """Issue 16 item 16: a failed report write names the file and leaves the previous report."""
    a = _log(tmp_path / "crisp.jsonl", x=[0.0, 10.0, None, 5.0] * 10)
    b = _log(tmp_path / "fuzzy.jsonl", x=[0.0, 5.0, None, 2.0] * 10, controller="fuzzy")
    out = tmp_path / "out"
    assert main(["compare", str(a), str(b), "--out", str(out)]) == 0
    old = {p.name: p.read_bytes() for p in out.iterdir()}
    assert {"report.md", "report.html", "metrics.csv", "signals.png"} <= set(old)
    script = textwrap.dedent(
        """
        import resource, sys
        from fuzzytrack.cli import main
        resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))
        sys.exit(main(["compare", sys.argv[1], sys.argv[2], "--out", sys.argv[3]]))
        """
    )
    r = subprocess.run(
        [sys.executable, "-c", script, str(a), str(b), str(out)],
        capture_output=True,
        text=True,
        cwd=Path(__file__).resolve().parents[3],
        timeout=300,
    )
    assert r.returncode == 1, r.stderr
    last = r.stderr.strip().splitlines()[-1]
    assert str(out) in last and "File too large" in last and "Errno" not in last, r.stderr
    # A file at or over the limit cannot have been rewritten: it must still hold the old bytes.
    assert any(len(v) >= 4096 for v in old.values())
    for p in out.iterdir():
        assert not p.name.endswith(".tmp") and not p.name.startswith("."), p.name
        if p.name in old and p.stat().st_size >= 4096:
            assert p.read_bytes() == old[p.name], p.name


def test_facts_name_the_firmware_from_the_identify_reply(tmp_path: Path) -> None:
    """``track`` logs the robot's identify reply as header extra "robot"; the report names it."""
    path = tmp_path / "run.jsonl"
    header = RunHeader(
        controller="crisp",
        source="video.mp4",
        frame_width=640,
        frame_height=480,
        detector="paper",
        port="/dev/ttyUSB0",
        extra={"robot": "fuzzytrack 16f877a, protocol 2, tables 0a1b2c3d, framed-only"},
    )
    with RunLogWriter(path, header) as w:
        for k in range(5):
            w.write(FrameRecord(t_s=k * DT, frame_index=k, found=True, x_offset_px=0.0, box_size_px=150.0))
        w.event(0.5, "stop", "end of source", frame_index=4)
    facts = analyse_log(read_real_log(path)).facts
    assert facts.firmware == "fuzzytrack 16f877a, protocol 2, tables 0a1b2c3d, framed-only"
