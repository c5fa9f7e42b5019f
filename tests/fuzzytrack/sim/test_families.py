"""fuzzytrack.sim.families: the spec format, the sampler's reproducibility, bad specs."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from fuzzytrack.sim.families import SPLITS, SpecError, load_spec
from fuzzytrack.sim.scenarios import load_scenarios

GOOD = """
[splits]
train = [0, 10]
validation = [10, 20]
test = [20, 30]

[[family]]
name = "f"
motion = "static"
duration_s = 3
range_m = {dist = "uniform", low = 0.5, high = 2.0}
bearing_deg = 10
"""


def test_default_spec_has_the_issue_families_and_the_named_scenarios() -> None:
    spec = load_spec()
    names = [f.name for f in spec.families]
    random = [f for f in spec.families if f.fixed is None]
    assert len(random) >= 5
    assert {f.motion for f in random} >= {"static", "crossing", "weave", "approach_retreat"}
    assert any(f.occlusion for f in random)
    assert [n for n in names if n.startswith("named/")] == [f"named/{n}" for n in load_scenarios()]
    for f in spec.families:
        ranges = [range(*f.splits[s]) for s in SPLITS]
        assert all(len(r) for r in ranges)
        assert not set(ranges[0]) & set(ranges[1]) and not set(ranges[1]) & set(ranges[2])
    assert spec.dropout_name == "burst" and "shared video" in spec.dropout.fitted_from  # type: ignore[attr-defined]


def test_sampler_is_reproducible_and_geometry_varies_with_the_seed() -> None:
    spec = load_spec()
    for fam in spec.families:
        a, b = fam.scenario(7), fam.scenario(7)
        assert a == b
        other = fam.scenario(8)
        assert other.seed != a.seed  # the errors differ
        if fam.fixed is None:
            assert other.ball != a.ball  # and so does the geometry
        else:
            assert other.ball == a.ball == fam.fixed.ball
    # A fresh load gives the same scenarios (nothing depends on process state).
    assert load_spec().family("crossing").scenario(123) == spec.family("crossing").scenario(123)
    assert list(spec.family("weave").seeds("test", 3)) == [20000, 20001, 20002]


def test_json_spec_is_the_same_format(tmp_path: Path) -> None:
    import json
    import tomllib

    p = tmp_path / "s.json"
    p.write_text(json.dumps(tomllib.loads(GOOD)))
    t = tmp_path / "s.toml"
    t.write_text(GOOD)
    assert load_spec(p).family("f").scenario(3) == load_spec(t).family("f").scenario(3)


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (('dist = "uniform"', 'dist = "gaussian"'), "range_m.dist: unknown distribution 'gaussian'"),
        (("validation = [10, 20]", "validation = [10, 10]"), "splits.validation: split is empty"),
        (("test = [20, 30]", "test = [5, 15]"), "overlap"),
        (('motion = "static"', 'motion = "teleport"'), "motion: unknown motion 'teleport'"),
        (("bearing_deg = 10", "bearing = 10"), "family[0] (f).bearing: unknown field"),
        (("low = 0.5, high = 2.0", "low = 3.0, high = 2.0"), "range_m: low must be <= high"),
    ],
)
def test_bad_spec_is_one_line_naming_the_field(tmp_path: Path, edit: tuple[str, str], field: str) -> None:
    p = tmp_path / "bad.toml"
    p.write_text(GOOD.replace(*edit))
    with pytest.raises(SpecError) as info:
        load_spec(p)
    msg = str(info.value)
    assert field in msg and str(p) in msg and "\n" not in msg


def test_bad_spec_on_the_command_line_is_one_line(tmp_path: Path) -> None:
    p = tmp_path / "bad.toml"
    p.write_text(GOOD.replace('dist = "uniform"', 'dist = "zipf"'))
    r = subprocess.run(
        [sys.executable, "-m", "fuzzytrack", "experiment", "run", str(p), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert r.returncode == 1
    assert r.stderr.count("\n") == 1 and "unknown distribution 'zipf'" in r.stderr
