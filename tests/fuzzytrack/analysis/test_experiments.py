"""fuzzytrack.analysis.experiments and ``fuzzytrack experiment``: executors, resume, tables, report."""

from __future__ import annotations

import csv
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from fuzzytrack.analysis.experiments import (
    RUN_COLUMNS,
    ControllerFactory,
    controllers_from_names,
    evaluate,
    read_rows,
)
from fuzzytrack.cli import main
from fuzzytrack.sim.families import load_spec

REPO = Path(__file__).resolve().parents[3]

SPEC = """
[experiment]
duration_s = {duration}
dropout = "burst"
controllers = ["crisp", "fuzzy"]

[dropout.burst]
p_good_to_bad = 0.02
p_bad_to_good = 0.3

[splits]
train = [0, 100]
validation = [100, 200]
test = [200, 300]

[[family]]
name = "near"
motion = "static"
range_m = {{dist = "uniform", low = 0.6, high = 1.5}}
bearing_deg = {{dist = "uniform", low = -20, high = 20}}

[[family]]
name = "cross"
motion = "crossing"
duration_s = {half}
ahead_m = {{dist = "uniform", low = 0.8, high = 1.5}}
speed_mps = 0.2
half_width_m = 0.5
direction = {{dist = "choice", values = [-1, 1]}}

[[family]]
name = "named"
motion = "named"
scenarios = ["crossing"]
duration_s = {duration}
"""


def spec_file(tmp_path: Path, duration: float = 3.0) -> Path:
    p = tmp_path / "spec.toml"
    p.write_text(SPEC.format(duration=duration, half=duration / 2))
    return p


def same_rows(a: list[dict[str, Any]], b: list[dict[str, Any]]) -> bool:
    def eq(x: Any, y: Any) -> bool:
        return x == y or (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y))

    return len(a) == len(b) and all(
        set(r) == set(s) and all(eq(r[k], s[k]) for k in r) for r, s in zip(a, b, strict=True)
    )


def test_rows_cover_every_family_seed_and_controller(tmp_path: Path) -> None:
    spec = load_spec(spec_file(tmp_path))
    res = evaluate(
        spec,
        split="test",
        seeds=3,
        controllers=controllers_from_names(["crisp", "fuzzy"]),
        workers=1,
        progress=False,
    )
    keys = [(r["family"], r["seed"], r["controller"]) for r in res.rows]
    assert keys == [
        (f, s, c)
        for f in ("near", "cross", "named/crossing")
        for c in ("crisp", "fuzzy")
        for s in (200, 201, 202)
    ]
    assert all(set(r) == set(RUN_COLUMNS) for r in res.rows)
    assert {r["dropout"] for r in res.rows} == {"burst"} and {r["plant"] for r in res.rows} == {"ramp"}
    # Plant variants change the runs; the seeds of another split are other runs.
    no_ramp = evaluate(
        spec,
        split="test",
        seeds=3,
        controllers={"crisp": ControllerFactory("crisp")},
        plant="no-ramp",
        workers=1,
        progress=False,
    )
    assert {r["plant"] for r in no_ramp.rows} == {"no-ramp"}
    crisp = [r for r in res.rows if r["controller"] == "crisp"]
    assert any(a["rms_distance_m"] != b["rms_distance_m"] for a, b in zip(crisp, no_ramp.rows, strict=True))


def test_local_pool_and_dask_localcluster_give_identical_rows(tmp_path: Path) -> None:
    from distributed import LocalCluster

    spec = load_spec(spec_file(tmp_path))
    kw: dict[str, Any] = {
        "split": "validation",
        "seeds": 4,
        "controllers": controllers_from_names(["crisp", "fuzzy", "fuzzy-fixed"]),
        "batch": 3,
        "progress": False,
    }
    inline = evaluate(spec, workers=1, **kw)
    pool = evaluate(spec, workers=2, **kw)
    with LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, protocol="tcp", dashboard_address=None
    ) as cluster:
        address = cluster.scheduler_address.removeprefix("tcp://")
        dask = evaluate(spec, executor=f"dask://{address}", **kw)
    assert len(inline.rows) == 3 * 3 * 4
    assert same_rows(inline.rows, pool.rows)
    assert same_rows(inline.rows, dask.rows)


def test_bad_executor_is_one_line(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    assert (
        main(
            [
                "experiment",
                "run",
                str(spec_file(tmp_path)),
                "--out",
                str(tmp_path / "o"),
                "--executor",
                "ray://x",
            ]
        )
        == 1
    )
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown executor 'ray://x'" in err


@pytest.mark.slow
def test_resume_after_a_killed_run_keeps_finished_chunks(tmp_path: Path) -> None:
    spec = spec_file(tmp_path, duration=6.0)
    out = tmp_path / "killed"
    args = [
        "experiment",
        "run",
        str(spec),
        "--out",
        str(out),
        "--seeds",
        "3",
        "--batch",
        "1",
        "--workers",
        "1",
        "--quiet",
        "--family",
        "near",
        "--family",
        "cross",
    ]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen([sys.executable, "-m", "fuzzytrack", *args], cwd=REPO, env=env)
    chunks = out / "chunks"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and proc.poll() is None:
        if chunks.is_dir() and len(list(chunks.glob("*.csv"))) >= 2:
            break
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL, "the run finished before it could be killed"
    before = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in chunks.glob("*.csv")}
    assert 2 <= len(before) < 2 * 2 * 3  # 2 families x 2 controllers x 3 seeds, one per chunk
    assert not (out / "runs.csv").exists()
    assert main(args) == 0
    after = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in chunks.glob("*.csv")}
    assert all(after[name] == kept for name, kept in before.items())  # finished chunks were not rerun
    assert len(after) == 12
    fresh = tmp_path / "fresh"
    assert main([*args[:3], "--out", str(fresh), *args[5:]]) == 0
    assert same_rows(read_rows(out / "runs.csv"), read_rows(fresh / "runs.csv"))


def test_cli_writes_the_tables_and_report_rebuilds_them(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "exp"
    args = [
        "experiment",
        "run",
        str(spec_file(tmp_path)),
        "--out",
        str(out),
        "--seeds",
        "6",
        "--workers",
        "1",
        "--quiet",
    ]
    assert main(args) == 0
    printed = capsys.readouterr().out.strip().splitlines()
    assert printed[-1] == str(out / "report.md")
    with (out / "summary.csv").open() as f:
        summary = list(csv.DictReader(f))
    assert list(summary[0]) == [
        "family",
        "split",
        "controller",
        "metric",
        "statistic",
        "estimate",
        "ci_low",
        "ci_high",
        "n",
        "detail",
    ]
    success = [r for r in summary if r["metric"] == "success"]
    assert len(success) == 3 * 2 and all(r["statistic"] == "rate (Wilson CI)" for r in success)
    times = [r for r in summary if r["metric"] == "time_to_success_s"]
    assert all(r["detail"].startswith("success in ") for r in times)
    with (out / "paired.csv").open() as f:
        pairs = list(csv.DictReader(f))
    assert list(pairs[0]) == [
        "family",
        "split",
        "controller_a",
        "controller_b",
        "metric",
        "median_diff",
        "ci_low",
        "ci_high",
        "p_value",
        "p_holm",
        "effect_size",
        "n",
    ]
    assert {(r["controller_a"], r["controller_b"]) for r in pairs} == {("fuzzy", "crisp")}
    assert all(float(r["p_holm"]) >= float(r["p_value"]) for r in pairs)
    text = (out / "report.md").read_text()
    assert "Claims as measured differences" in text and "holds" not in text and "FAILS" not in text
    html = (out / "report.html").read_text()
    assert "data:image/png;base64," in html and "<table>" in html
    first = (out / "summary.csv").read_bytes()
    (out / "summary.csv").unlink()
    assert main(["experiment", "report", str(out)]) == 0
    assert (out / "summary.csv").read_bytes() == first


def test_report_of_a_folder_without_runs_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["experiment", "report", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "runs.csv" in err


def test_fit_dropout_prints_the_spec_table(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from fuzzytrack.runlog import FrameRecord, RunHeader, RunLogWriter

    pattern = [True] * 20 + [False] * 4 + [True] * 20 + [False] * 2 + [True] * 10
    log = tmp_path / "t.jsonl"
    with RunLogWriter(
        log, RunHeader(controller="crisp", source="cam", frame_width=640, frame_height=480, detector="paper")
    ) as w:
        for k, found in enumerate(pattern):
            w.write(FrameRecord(t_s=k / 30, frame_index=k, found=found, frame_timestamp_s=k / 30))
    assert main(["experiment", "fit-dropout", str(log)]) == 0
    text = capsys.readouterr().out
    # From a hit: 49 pairs, 2 into a miss; from a miss: 6 pairs, 2 back to a hit.
    assert f"p_good_to_bad = {2 / 49!r}" in text and f"p_bad_to_good = {2 / 6!r}" in text
    import tomllib

    table = tomllib.loads("\n".join(line for line in text.splitlines() if not line.startswith("#")))
    assert table["dropout"]["burst"]["loss_bad"] == 1.0
