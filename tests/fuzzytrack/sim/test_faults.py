"""Wire faults as data (fuzzytrack.sim.faults): scenario files, experiment specs, overrides."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from fuzzytrack.sim.families import SpecError, load_spec
from fuzzytrack.sim.faults import FaultOverrides, WireFaults, parse_faults
from fuzzytrack.sim.scenarios import ScenarioError, load_scenarios

PACKAGED = Path(__file__).resolve().parents[3] / "fuzzytrack" / "sim" / "data"


def _scenario_file(tmp_path: Path, faults: Any, duration_s: float = 6.0) -> Path:
    entry = {
        "name": "cut",
        "duration_s": duration_s,
        "seed": 1,
        "ball": {"type": "static", "x_m": 1.5, "y_m": 0.0},
        "faults": faults,
    }
    path = tmp_path / "faults.json"
    path.write_text(json.dumps({"scenarios": [entry]}), encoding="utf-8")
    return path


def test_scenario_file_faults_are_read() -> None:
    sc = load_scenarios([PACKAGED / "faults.json"])
    assert sc["link_cut_1s"].faults == WireFaults(cut_start_s=2.0, cut_s=1.0)
    assert sc["lossy_wire"].faults == WireFaults(drop_rate=0.02, corrupt_rate=0.01)
    assert sc["static_off_centre"].faults is None  # the packaged scenarios have none


@pytest.mark.parametrize(
    ("faults", "field", "says"),
    [
        ({"drop_rate": 1.5}, "faults.drop_rate", "must lie in 0..1, got 1.5"),
        ({"corrupt_rate": -0.1}, "faults.corrupt_rate", "must lie in 0..1"),
        ({"drop_rate": "high"}, "faults.drop_rate", "must be a number"),
        ({"link_cut": {"start_s": 1, "duration_s": -1}}, "faults.link_cut.duration_s", "must be > 0 s"),
        ({"link_cut": {"start_s": -1, "duration_s": 1}}, "faults.link_cut.start_s", "must be >= 0 s"),
        ({"link_cut": {"start_s": 5.5, "duration_s": 1}}, "faults.link_cut", "past the end of the run (6 s)"),
        ({"link_cut": {"start_s": 1}}, "faults.link_cut.duration_s", "missing"),
        ({"link_cut": [1, 2]}, "faults.link_cut", "must be an object"),
        ({"drop": 0.1}, "faults.drop", "unknown field"),
    ],
)
def test_bad_scenario_faults_are_one_line_naming_file_and_field(
    tmp_path: Path, faults: dict[str, Any], field: str, says: str
) -> None:
    path = _scenario_file(tmp_path, faults)
    with pytest.raises(ScenarioError) as exc:
        load_scenarios([path], include_default=False)
    msg = str(exc.value)
    assert "\n" not in msg
    assert msg.startswith(f"{path}: scenario 0 (cut): ")
    assert field in msg and says in msg


def _spec(tmp_path: Path, family_extra: str = "", top: str = "") -> Path:
    path = tmp_path / "spec.toml"
    path.write_text(
        f"""
[experiment]
duration_s = 8
{top}
[splits]
train = [0, 10]
validation = [10, 20]
test = [20, 30]

[[family]]
name = "ahead"
motion = "static"
range_m = 1.5
bearing_deg = 0
{family_extra}

[[family]]
name = "plain"
motion = "static"
range_m = 1.0
bearing_deg = 10
""",
        encoding="utf-8",
    )
    return path


def test_spec_faults_per_family_and_per_spec(tmp_path: Path) -> None:
    spec = load_spec(
        _spec(
            tmp_path,
            family_extra="faults = {drop_rate = 0.1, link_cut = {start_s = 2, duration_s = 1}}",
            top="[faults]\ncorrupt_rate = 0.05\n",
        )
    )
    # The family's own faults win; the spec's [faults] applies to the others.
    assert spec.family("ahead").faults == WireFaults(drop_rate=0.1, cut_start_s=2.0, cut_s=1.0)
    assert spec.family("plain").faults == WireFaults(corrupt_rate=0.05)
    assert spec.family("ahead").scenario(3).faults == spec.family("ahead").faults
    # The packaged default spec has no faults: its comparisons are the fault-free ones.
    assert all(f.faults is None for f in load_spec().families)


def test_named_family_takes_its_scenarios_faults_unless_it_has_its_own() -> None:
    spec = load_spec(PACKAGED / "faults.toml")
    assert spec.family("named/hidden_2s").faults == WireFaults(cut_start_s=4.0, cut_s=1.0)
    assert spec.family("static_link_cut").faults == WireFaults(cut_start_s=2.0, cut_s=1.0)


@pytest.mark.parametrize(
    ("extra", "top", "field", "says"),
    [
        ("faults = {drop_rate = 2}", "", "family[0] (ahead).faults.drop_rate", "must lie in 0..1"),
        (
            "faults = {link_cut = {start_s = 1, duration_s = -0.5}}",
            "",
            "family[0] (ahead).faults.link_cut.duration_s",
            "must be > 0 s",
        ),
        (
            "faults = {link_cut = {start_s = 7.5, duration_s = 1}}",
            "",
            "family[0] (ahead).faults.link_cut",
            "ends at 8.5 s, past the end of the run (8 s)",
        ),
        ("", "[faults]\nlink_cut = {start_s = 9, duration_s = 1}\n", "faults (for family[0])", "past the"),
        ("", "[faults]\ncorrupt = 0.1\n", "faults.corrupt", "unknown field"),
    ],
)
def test_bad_spec_faults_are_one_line_naming_file_and_field(
    tmp_path: Path, extra: str, top: str, field: str, says: str
) -> None:
    path = _spec(tmp_path, family_extra=extra, top=top)
    with pytest.raises(SpecError) as exc:
        load_spec(path)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(f"{path}: ")
    assert field in msg and says in msg


def test_overrides_replace_only_the_fields_given() -> None:
    own = WireFaults(drop_rate=0.1, cut_start_s=2.0, cut_s=1.0)
    assert FaultOverrides(corrupt_rate=0.2).apply(own) == WireFaults(
        drop_rate=0.1, corrupt_rate=0.2, cut_start_s=2.0, cut_s=1.0
    )
    assert FaultOverrides(link_cut=(4.0, 0.5)).apply(own).cut_start_s == 4.0
    assert FaultOverrides(no_link_cut=True).apply(own) == WireFaults(drop_rate=0.1)
    assert FaultOverrides(drop_rate=0.0).apply(None) == WireFaults()
    assert FaultOverrides().empty and not FaultOverrides(drop_rate=0.0).empty
    with pytest.raises(ValueError, match=r"--wire-drop: must lie in 0\.\.1"):
        FaultOverrides(drop_rate=1.5)


def test_parse_faults_defaults_and_activity() -> None:
    assert parse_faults("x", {}) == WireFaults() and not WireFaults().active
    assert parse_faults("x", {"drop_rate": 0}).active is False
    assert parse_faults("x", {"link_cut": {"start_s": 0, "duration_s": 1}}).active
