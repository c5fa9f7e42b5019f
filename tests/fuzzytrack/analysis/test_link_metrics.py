"""Link metrics in the experiment: chunk ids follow the faults, runs.csv round trip, the report."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

from fuzzytrack.analysis.experiment_report import link_section, write_experiment_report
from fuzzytrack.analysis.experiments import (
    RUN_COLUMNS,
    controllers_from_names,
    evaluate,
    plan_chunks,
    read_rows,
    write_csv_atomic,
)
from fuzzytrack.analysis.metrics import LINK_METRICS
from fuzzytrack.sim.families import ExperimentSpec, load_spec
from fuzzytrack.sim.faults import FaultOverrides, WireFaults

FAULTS_SPEC = Path(__file__).resolve().parents[3] / "fuzzytrack" / "sim" / "data" / "faults.toml"


def _ids(spec: ExperimentSpec, fault_overrides: FaultOverrides | None = None) -> list[str]:
    """Chunk ids of family static_link_cut, fuzzy-fixed, with the host firmware (Python, firmware)."""
    chunks = plan_chunks(
        spec,
        split="validation",
        seeds=2,
        controllers=controllers_from_names(["fuzzy-fixed"]),
        families=["static_link_cut"],
        firmware="host",
        fault_overrides=fault_overrides,
    )
    return [c.chunk_id for c in chunks]


def test_chunk_ids_follow_the_faults_so_a_resume_never_reuses_other_faults() -> None:
    spec = load_spec(FAULTS_SPEC)
    fam = spec.family("static_link_cut")
    other = dataclasses.replace(fam, faults=WireFaults(cut_start_s=3.0, cut_s=1.0))
    moved = dataclasses.replace(spec, families=(other, *spec.families[1:]))
    base = _ids(spec)
    assert base == _ids(spec)  # reproducible
    assert set(base).isdisjoint(_ids(moved))
    over = _ids(spec, FaultOverrides(drop_rate=0.1))
    assert base[0] == over[0] and base[1] != over[1]  # the Python loop's chunk is the same
    assert base == _ids(spec, FaultOverrides())  # no option given is no override
    # A family without faults keeps the id it had before faults existed (its repr is unchanged).
    plain = dataclasses.replace(fam, faults=None)
    assert "faults" not in repr(plain) and "faults" not in repr(plain.scenario(0))


def test_runs_csv_round_trip_and_the_report_rebuilt_from_it(tmp_path: Path) -> None:
    spec = load_spec(FAULTS_SPEC)
    res = evaluate(
        spec,
        split="validation",
        seeds=1,
        controllers=controllers_from_names(["fuzzy-fixed"]),
        families=["static_link_cut"],
        workers=1,
        progress=False,
        firmware="host",
        out_dir=tmp_path,
    )
    by = {r["controller"]: r for r in res.rows}
    assert all(math.isnan(by["fuzzy-fixed"][m]) for m in LINK_METRICS)
    assert by["fuzzy-fixed+host"]["watchdog_stops"] == 1
    write_csv_atomic(tmp_path / "runs.csv", RUN_COLUMNS, res.rows)
    back = {r["controller"]: r for r in read_rows(tmp_path / "runs.csv")}
    assert back["fuzzy-fixed+host"]["watchdog_stops"] == 1.0
    assert math.isnan(back["fuzzy-fixed"]["watchdog_stops"])
    rep = write_experiment_report(tmp_path)
    text = rep.markdown.read_text(encoding="utf-8")
    assert "| static_link_cut | fuzzy-fixed+host | 1 / 1 | 1 |" in text
    # A resumed run reuses its chunks, with the same rows.
    again = evaluate(
        spec,
        split="validation",
        seeds=1,
        controllers=controllers_from_names(["fuzzy-fixed"]),
        families=["static_link_cut"],
        workers=1,
        progress=False,
        firmware="host",
        out_dir=tmp_path,
    )
    assert again.reused_chunks == again.chunks == 2
    assert again.rows[1]["watchdog_stopped_s"] == res.rows[1]["watchdog_stopped_s"]


def test_a_runs_table_from_before_the_link_metrics_still_reads(tmp_path: Path) -> None:
    old = [c for c in RUN_COLUMNS if c not in LINK_METRICS]
    row = {c: "" for c in old} | {"family": "f", "split": "validation", "seed": 1, "controller": "crisp"}
    row |= {"plant": "ramp", "dropout": "iid", "vision": False, "success": True}
    row |= {"censored": False, "approach_contact": False, "ball_contact": False}
    write_csv_atomic(tmp_path / "runs.csv", old, [row])
    (r,) = read_rows(tmp_path / "runs.csv")
    assert all(math.isnan(r[m]) for m in LINK_METRICS)
    assert link_section([r], ["f"], ["crisp"]) == []  # no firmware rows: no section
