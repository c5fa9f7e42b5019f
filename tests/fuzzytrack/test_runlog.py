"""fuzzytrack.runlog: round trip, truncated last line, schema errors naming the line, CSV, a killed writer."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest

from fuzzytrack.runlog import (
    CSV_COLUMNS,
    SCHEMA,
    SCHEMA_VERSION,
    EventRecord,
    FrameRecord,
    LinkRecord,
    RunHeader,
    RunLogError,
    RunLogWriter,
    TrueState,
    TruncatedRunLogWarning,
    read_runlog,
    to_csv,
)
from tests.fuzzytrack.helpers import REPO


def _header(**kw: object) -> RunHeader:
    base: dict[str, object] = {
        "controller": "crisp",
        "source": "video.mp4",
        "frame_width": 640,
        "frame_height": 480,
        "detector": "paper",
        "detector_params": {"min_radius_px": 10},
    }
    base.update(kw)
    return RunHeader(**base)  # type: ignore[arg-type]


def _frame(i: int, **kw: object) -> FrameRecord:
    base: dict[str, object] = {
        "t_s": i / 30,
        "frame_index": i,
        "found": True,
        "x_offset_px": -12.5,
        "box_size_px": 80.0,
        "cx_px": 307.5,
        "cy_px": 240.0,
        "radius_px": 40.0,
        "bbox": [267, 200, 80, 80],
        "command": "F",
        "left_rate": 0.7,
        "right_rate": 0.7,
        "link": LinkRecord(connected=True, sent=i + 1, acked=i + 1, acked_this_frame=True, chip_command="F"),
    }
    base.update(kw)
    return FrameRecord(**base)  # type: ignore[arg-type]


def _write(path: Path, n: int = 5) -> list[FrameRecord]:
    frames = [_frame(i) for i in range(n)]
    with RunLogWriter(path, _header()) as log:
        for i, f in enumerate(frames):
            log.write(f)
            if i == 2:
                log.event(0.07, "link_lost", "read failed", frame_index=2)
    return frames


def test_roundtrip_header_frames_events(tmp_path: Path) -> None:
    path = tmp_path / "run.jsonl"
    frames = _write(path)
    first = json.loads(path.read_text().splitlines()[0])
    assert (
        first["type"] == "header" and first["schema"] == SCHEMA and first["schema_version"] == SCHEMA_VERSION
    )
    assert first["fuzzytrack_version"] and first["start_time"].endswith("+00:00")
    run = read_runlog(path)
    assert run.records == frames and not run.truncated
    assert run.header.detector_params == {"min_radius_px": 10}
    assert run.events == [EventRecord(t_s=0.07, event="link_lost", detail="read failed", frame_index=2)]


def test_simulated_run_with_truth_and_scenario(tmp_path: Path) -> None:
    path = tmp_path / "sim.jsonl"
    truth = TrueState(robot_x_m=0.1, robot_y_m=0.0, robot_heading_rad=0.5, ball_x_m=2.0, ball_y_m=math.nan)
    with RunLogWriter(path, _header(scenario={"name": "straight", "seed": 3}, mode="simulated")) as log:
        log.write(_frame(0, link=None, truth=truth))
    run = read_runlog(path)
    assert run.header.scenario == {"name": "straight", "seed": 3}
    got = run.records[0].truth
    assert got is not None and got.robot_heading_rad == 0.5 and math.isnan(got.ball_y_m)
    assert "NaN" not in path.read_text()  # strict JSON: non-finite values are null


def test_each_line_is_flushed_as_written(tmp_path: Path) -> None:
    path = tmp_path / "live.jsonl"
    with RunLogWriter(path, _header()) as log:
        log.write(_frame(0))
        # Another reader sees both lines before the writer is closed.
        assert len(read_runlog(path).records) == 1
        log.write(_frame(1))
        assert len(read_runlog(path).records) == 2


def test_truncated_last_line_is_a_warning(tmp_path: Path) -> None:
    path = tmp_path / "cut.jsonl"
    _write(path, n=4)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) - 25])  # cut inside the last frame record
    with pytest.warns(TruncatedRunLogWarning, match=r"cut\.jsonl:6: last line is truncated"):
        run = read_runlog(path)
    assert run.truncated and [r.frame_index for r in run.records] == [0, 1, 2]


@pytest.mark.parametrize(
    ("line", "old", "new", "message"),
    [
        (2, None, "{not json", r":3: not valid JSON"),
        (0, '"schema_version":1', '"schema_version":99', r":1: .*schema_version 99"),
        (0, None, '{"type": "frame"}', r":1: not a fuzzytrack run log"),
        (2, '"found":true', '"found":"yes"', r":3: field 'found' must be true/false"),
        (3, '"frame_index":2,', "", r":4: FrameRecord record misses field\(s\) frame_index"),
        (2, '"type":"frame"', '"type":"frmae"', r":3: unknown record type 'frmae'"),
        (2, '"sent":2,', '"sent":"2",', r":3 \(link\): field 'sent' must be a number"),
        (2, '"type":"frame"', '"type":"frame","colour":"red"', r":3: .* unknown field\(s\) colour"),
    ],
)
def test_bad_schema_names_the_line(
    tmp_path: Path, line: int, old: str | None, new: str, message: str
) -> None:
    path = tmp_path / "bad.jsonl"
    _write(path, n=3)
    lines = path.read_text().splitlines()
    if old is None:
        lines[line] = new
    else:
        assert old in lines[line]
        lines[line] = lines[line].replace(old, new)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(RunLogError, match=message):
        read_runlog(path)


def test_empty_and_header_only(tmp_path: Path) -> None:
    empty = tmp_path / "empty.jsonl"
    empty.write_text("")
    with pytest.raises(RunLogError, match="empty file"):
        read_runlog(empty)
    only = tmp_path / "only.jsonl"
    RunLogWriter(only, _header()).close()
    assert len(read_runlog(only)) == 0


def test_to_csv(tmp_path: Path) -> None:
    path = tmp_path / "run.jsonl"
    _write(path, n=3)
    with RunLogWriter(tmp_path / "miss.jsonl", _header()) as log:
        log.write(
            FrameRecord(t_s=0.0, frame_index=0, found=False, command="P", left_rate=0.3, right_rate=-0.3)
        )
    out = to_csv(path, tmp_path / "run.csv")
    with out.open() as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == list(CSV_COLUMNS)
    assert len(rows) == 3 and rows[1]["frame_index"] == "1" and rows[1]["bbox_w"] == "80"
    assert rows[2]["link_acked"] == "3" and rows[2]["command"] == "F"
    with to_csv(tmp_path / "miss.jsonl", tmp_path / "miss.csv").open() as fh:
        miss = list(csv.DictReader(fh))
    assert miss[0]["x_offset_px"] == "" and miss[0]["found"] == "False"


WRITER_SCRIPT = """
import sys
from fuzzytrack.runlog import FrameRecord, LinkRecord, RunHeader, RunLogWriter
h = RunHeader(controller="crisp", source="kill-test", frame_width=640, frame_height=480, detector="paper")
with RunLogWriter(sys.argv[1], h) as log:
    i = 0
    while True:
        log.write(FrameRecord(t_s=i * 1e-3, frame_index=i, found=i % 3 == 0, command="P",
                              left_rate=0.3, right_rate=-0.3, bbox=None,
                              link=LinkRecord(connected=True, sent=i, acked=i)))
        i += 1
"""


def test_writer_killed_mid_run_leaves_every_completed_line(tmp_path: Path) -> None:
    path = tmp_path / "killed.jsonl"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen([sys.executable, "-c", WRITER_SCRIPT, str(path)], env=env)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if path.exists() and path.stat().st_size > 200_000:
                break
            time.sleep(0.02)
        else:
            pytest.fail("writer did not get going")
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    assert proc.returncode == -signal.SIGKILL
    data = path.read_bytes()
    complete = data.count(b"\n") - 1  # minus the header line
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run = read_runlog(path)
    # Every completed line is there, in order; at most the last (cut) line is dropped, with a warning.
    assert len(run.records) == complete
    assert [r.frame_index for r in run.records] == list(range(complete))
    cut = not data.endswith(b"\n")
    assert run.truncated == cut
    assert [w.category for w in caught] == ([TruncatedRunLogWarning] if cut else [])


# A log written by the reader's predecessor (hand-written type tables; commit d48c135):
# its key order (``frame_timestamp_s`` after the rates, ``connected`` first in the link)
# differs from today's writer, which must not matter to the reader.
OLD_LOG = """\
{"type":"header","schema":"fuzzytrack.runlog","schema_version":1,"controller":"crisp","source":"sim","frame_width":640,"frame_height":480,"detector":"simulated","detector_params":{},"rule_file":null,"rule_sha256":null,"mode":"legacy","port":null,"scenario":null,"start_time":"2026-12-17T16:00:00.000+00:00","fuzzytrack_version":"0.1.0","extra":{}}
{"type":"frame","t_s":0.0,"frame_index":0,"found":true,"x_offset_px":12.5,"box_size_px":60.0,"cx_px":null,"cy_px":null,"radius_px":null,"bbox":[1,2,3,4],"command":"F","left_rate":0.5,"right_rate":0.5,"frame_timestamp_s":0.04,"detect_s":null,"loop_s":null,"link":{"connected":true,"sent":1,"acked":1,"corrupt":0,"lost":0,"unsent":0,"reconnects":0,"acked_this_frame":true,"chip_command":"F","chip_left_rate_q":null,"chip_right_rate_q":null,"chip_flags":0},"truth":{"robot_x_m":0.0,"robot_y_m":0.0,"robot_heading_rad":null,"ball_x_m":1.0,"ball_y_m":2.0,"extra":{"v":1.0}}}
{"type":"event","t_s":0.1,"event":"stop","detail":"end","frame_index":0}
"""


def test_reads_a_log_of_the_previous_writer(tmp_path: Path) -> None:
    path = tmp_path / "old.jsonl"
    path.write_text(OLD_LOG, encoding="utf-8")
    run = read_runlog(path)
    rec = run.records[0]
    assert rec.frame_timestamp_s == 0.04 and rec.bbox == [1, 2, 3, 4]
    assert rec.link == LinkRecord(
        connected=True, sent=1, acked=1, acked_this_frame=True, chip_command="F", chip_flags=0
    )
    assert rec.truth is not None and math.isnan(rec.truth.robot_heading_rad) and rec.truth.extra == {"v": 1.0}
    assert run.events[0].event == "stop"
    # Written again and read back: the same records.
    again = tmp_path / "again.jsonl"
    with RunLogWriter(again, run.header) as log:
        log.write(rec)
    assert read_runlog(again).records[0] == rec


def _all_fields() -> list[tuple[int, str | None, str]]:
    """(line, nested record key or None, field) for every field of every record of a written log."""
    out: list[tuple[int, str | None, str]] = []
    out += [(0, None, f.name) for f in dataclasses.fields(RunHeader)]
    out += [(1, None, f.name) for f in dataclasses.fields(FrameRecord)]
    out += [(1, "link", f.name) for f in dataclasses.fields(LinkRecord)]
    out += [(1, "truth", f.name) for f in dataclasses.fields(TrueState)]
    out += [(2, None, f.name) for f in dataclasses.fields(EventRecord)]
    return out


@pytest.mark.parametrize(("line", "nested", "name"), _all_fields())
def test_every_dataclass_field_is_type_checked(
    tmp_path: Path, line: int, nested: str | None, name: str
) -> None:
    """A field of any record holding a value of a wrong JSON type is named in the error.

    A JSON array fits no scalar field and an object fits none but dicts; ``True`` fits
    only booleans. The reader's rules come from the dataclasses, so a field added to a
    record is checked without another table to update.
    """
    lines = [json.loads(raw) for raw in OLD_LOG.splitlines()]
    target = lines[line][nested] if nested is not None else lines[line]
    value = target.get(name)
    bad: object = "x" if isinstance(value, dict | list) else True if isinstance(value, str) else [value]
    target[name] = bad
    path = tmp_path / "bad.jsonl"
    path.write_text("".join(json.dumps(obj) + "\n" for obj in lines), encoding="utf-8")
    where = f":{line + 1}" + (f" \\({nested}\\)" if nested else "")
    with pytest.raises(RunLogError, match=rf"{where}: field {name!r} must be"):
        read_runlog(path)


def test_csv_columns_follow_the_record_fields() -> None:
    """Every scalar field of a frame record (nested ones prefixed) is a column, in field order."""
    expected: list[str] = []
    for f in dataclasses.fields(FrameRecord):
        if f.name == "bbox":
            expected += ["bbox_x", "bbox_y", "bbox_w", "bbox_h"]
        elif f.name == "link":
            expected += [f"link_{g.name}" for g in dataclasses.fields(LinkRecord)]
        elif f.name == "truth":
            expected += [f"true_{g.name}" for g in dataclasses.fields(TrueState) if g.name != "extra"]
        else:
            expected.append(f.name)
    assert list(CSV_COLUMNS) == expected
