"""fuzzytrack.analysis.tuning and ``fuzzytrack tune``: spaces, constraints, a tiny run, bad options."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fuzzy.io import default_rules_path, hand_rules_path, load
from fuzzy.io_fis import read_fis
from fuzzytrack.analysis.tuning import (
    REJECTED_OBJECTIVE,
    CrispSpace,
    FuzzySpace,
    LinearSpace,
    ObjectiveWeights,
    check_table,
    objective,
    read_provenance,
    tune,
)
from fuzzytrack.cli import main
from fuzzytrack.sim.families import load_spec
from tests.tolerances import FUZZY_EXACT_TOL

SYSTEM = load(default_rules_path())
HAND = load(hand_rules_path())

OPTIONS = [
    {},
    {"symmetric": True},
    {"grid_aligned": True},
    {"weights": True},
    {"symmetric": True, "grid_aligned": True, "weights": True},
]

TOY_SPEC = """
[experiment]
duration_s = 6
dropout = "iid"
controllers = ["crisp"]

[dropout.iid]
prob = 0.0

[splits]
{splits}

[[family]]
name = "near"
motion = "static"
range_m = {{dist = "uniform", low = 0.6, high = 1.2}}
bearing_deg = {{dist = "uniform", low = -25, high = 25}}
"""
SPLITS = "train = [0, 100]\nvalidation = [100, 200]\ntest = [200, 300]"


def _spec(tmp_path: Path, splits: str = SPLITS) -> Path:
    p = tmp_path / "toy.toml"
    p.write_text(TOY_SPEC.format(splits=splits), encoding="utf-8")
    return p


@pytest.mark.parametrize("options", OPTIONS, ids=lambda o: "+".join(o) or "plain")
def test_encoding_round_trips_the_shipped_rule_base(options: dict[str, bool]) -> None:
    """encode, decode: the same system (its vertices lie on the 17x17 grid, so alignment keeps them)."""
    space = FuzzySpace(SYSTEM, **options)
    x = space.encode()
    assert x.shape == (space.size,) and np.all((x >= 0) & (x <= 1))
    assert space.decode(x) == SYSTEM


def test_baseline_spaces_round_trip() -> None:
    """The crisp and linear spaces start from the shipped rates and the default gains."""
    crisp = CrispSpace().factory(CrispSpace().encode())()
    from fuzzy.decision import CommandRates
    from fuzzy.linear import LinearGains

    assert crisp.rates == CommandRates() and crisp.name == "crisp-tuned"  # type: ignore[attr-defined]
    assert LinearSpace().params(LinearSpace().encode()) == LinearGains().as_dict()


def _knot_values(var: object) -> list[float]:
    lo, hi = var.range  # type: ignore[attr-defined]
    return sorted({v for t in var.terms for v in t.params if lo < v < hi})  # type: ignore[attr-defined]


@settings(max_examples=40, deadline=None)
@given(data=st.data(), which=st.sampled_from(range(len(OPTIONS))))
def test_any_vector_gives_a_valid_rule_base(data: st.DataObject, which: int) -> None:
    """Ordered vertices, covering sets (still summing to 1), symmetry, grid nodes: for any proposal."""
    options = OPTIONS[which]
    space = FuzzySpace(SYSTEM, **options)
    x = np.array(data.draw(st.lists(st.floats(-0.5, 1.5), min_size=space.size, max_size=space.size)))
    system = space.decode(x)
    for var in (*system.inputs, *system.outputs):
        for t in var.terms:
            assert list(t.params) == sorted(t.params), (var.name, t)
    for var in system.inputs:
        lo, hi = var.range
        u = np.linspace(lo, hi, 2001)
        total = sum(t.membership(u) for t in var.terms)
        np.testing.assert_allclose(total, 1.0, atol=FUZZY_EXACT_TOL)
    if options.get("symmetric"):
        xs = _knot_values(system.inputs[0])
        np.testing.assert_allclose(xs, [-v for v in reversed(xs)], atol=FUZZY_EXACT_TOL)
        assert system.outputs[0].terms == system.outputs[1].terms
        w = {
            (r.antecedent.operands[0].term, r.antecedent.operands[1].term): r.weight
            for r in system.blocks[0].rules
        }  # type: ignore[union-attr]
        names = [t.name for t in system.inputs[0].terms]
        for (xt, bt), weight in w.items():
            assert w[(names[len(names) - 1 - names.index(xt)], bt)] == weight
    if options.get("grid_aligned"):
        # The 17x17 grid's nodes: every 16 codes, 2.5 px per code in x_offset_px, 1 px in box_size_px.
        assert all(v % 40 == 0 for v in _knot_values(system.inputs[0]))
        assert all(v % 16 == 0 for v in _knot_values(system.inputs[1]))
    for r in system.blocks[0].rules:
        assert 0.0 <= r.weight <= 1.0


def test_objective_is_the_documented_weighted_sum() -> None:
    rows = [
        {"family": "f", "success": True, "time_to_success_s": 5.0, "rms_bearing_deg": 3.0,
         "rate_tv_per_s": 2.0, "approach_contact": False},
        {"family": "f", "success": False, "time_to_success_s": float("nan"), "rms_bearing_deg": 30.0,
         "rate_tv_per_s": 0.0, "approach_contact": True},
    ]  # fmt: skip
    first = 0.5 * 5 / 10 + 0.5 * 3 / 30 + 0.05 * 2
    second = 1.0 + 0.5 * 1 + 0.5 * 1 + 2.0
    assert objective(rows, {"f": 10.0}, ObjectiveWeights()) == pytest.approx((first + second) / 2)


def test_tiny_tuning_run_improves_train_and_writes_a_loadable_fis(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """On a toy family, CMA-ES beats the start on train; tuned.fis reads back with its provenance."""
    out = tmp_path / "run"
    code = main(
        [
            "tune", str(default_rules_path()), "--spec", str(_spec(tmp_path)), "--out", str(out),
            "--budget", "11", "--popsize", "5", "--train-seeds", "2", "--validation-seeds", "2",
            "--sigma0", "0.2", "--fit", "sample", "--workers", "1", "--quiet", "--symmetric",
            "--max-table-error", "none",
        ]
    )  # fmt: skip
    assert code == 0
    with (out / "history.csv").open() as fh:
        hist = list(csv.DictReader(fh))
    assert [int(h["evaluations"]) for h in hist] == [1, 6, 11]
    assert float(hist[-1]["best_train"]) < float(hist[0]["best_train"])
    system = read_fis(out / "tuned.fis")
    assert [v.name for v in system.inputs] == ["x_offset_px", "box_size_px"]
    prov = read_provenance(out / "tuned.fis")
    assert prov["optimiser"].startswith("CMA-ES (cma ")
    assert "toy.toml" in prov["spec"] and "through=fuzzy-fixed" in prov["settings"]
    assert prov["train objective"].startswith("start ") and "validation objective" in prov
    assert (out / "convergence.png").stat().st_size > 0
    report = json.loads((out / "codegen" / "report.json").read_text())
    assert report["rules"]["path"].endswith("tuned.fis") and report["grid"] == "17x17"
    assert "table error" not in prov  # no bound given
    assert "max error" in capsys.readouterr().out
    # The tuned rule base is what a controller built from the file runs.
    from fuzzytrack.robot.controllers import make_controller

    assert make_controller("fuzzy", rules=out / "tuned.fis").decide(100.0, 50.0, True).left_rate > 0
    # A second run into the same folder is refused, nothing overwritten.
    before = (out / "tuned.fis").read_bytes()
    assert main(["tune", "crisp", "--spec", str(_spec(tmp_path)), "--out", str(out), "--budget", "1"]) == 1
    assert (out / "tuned.fis").read_bytes() == before


def test_table_check_is_codegens_report() -> None:
    """check_table's max error is what `fuzzytrack codegen` reports (committed report.json, 17x17 minimax)."""
    committed = json.loads((Path(__file__).parents[3] / "firmware" / "generated" / "report.json").read_text())
    space = FuzzySpace(SYSTEM, symmetric=True, grid_aligned=True)
    check = check_table(space.factory(space.encode()))
    assert check.max_error_pct == max(o["max_error_pct"] for o in committed["outputs"].values())
    # The fitted nodes travel with the factory: the controller built from it runs them unfitted.
    assert check.factory.nodes is not None
    np.testing.assert_array_equal(
        check.factory.tables().nodes["left_rate"], check.factory().tables.nodes["left_rate"]
    )  # type: ignore[attr-defined]
    np.testing.assert_array_equal(
        check.factory.tables().nodes["left_rate"], space.factory(space.encode()).tables().nodes["left_rate"]
    )


@pytest.mark.slow
def test_candidates_whose_tables_miss_the_bound_are_rejected(tmp_path: Path) -> None:
    """With a bound, no candidate above it is simulated or chosen; without one, tuning leaves it."""
    spec = load_spec(_spec(tmp_path))
    common = {"budget": 11, "popsize": 5, "train_seeds": 2, "validation_seeds": 2, "sigma0": 0.2,
              "executor": "local", "workers": 1, "progress": False}  # fmt: skip
    # The sample fit of the hand-written rule base misses 1 % at 17x17 (1.57 %).
    free = tune(FuzzySpace(HAND, symmetric=True, method="sample", max_table_error_pct=None), spec, **common)  # type: ignore[arg-type]
    assert free.rejected == 0 and free.train_best < free.train_initial
    unbounded_error = check_table(
        FuzzySpace(HAND, symmetric=True, method="sample").factory(free.x)
    ).max_error_pct
    assert unbounded_error > 2.0  # what tuning without the bound ships
    bounded_space = FuzzySpace(HAND, symmetric=True, method="sample", max_table_error_pct=2.0)
    res = tune(bounded_space, spec, **common)  # type: ignore[arg-type]
    assert res.rejected >= 1 and sum(int(h["rejected"]) for h in res.history) == res.rejected
    assert res.table_error_pct <= 2.0
    assert check_table(bounded_space.factory(res.x)).max_error_pct == res.table_error_pct
    # A rejected generation ranks behind every feasible candidate (its scores >= REJECTED_OBJECTIVE).
    assert all(
        h["generation_best_train"] >= REJECTED_OBJECTIVE
        for h in res.history
        if h["rejected"] == common["popsize"]
    )
    # A start whose own tables miss the bound is a one-line error naming the file.
    with pytest.raises(
        ValueError, match=r"ball_follow_hand\.fis: the starting rule base's own tables miss"
    ) as e:
        tune(FuzzySpace(HAND, symmetric=True, method="sample"), spec, **common)  # type: ignore[arg-type]
    assert "\n" not in str(e.value)


def test_tiny_linear_run_writes_parameters_the_registry_loads(tmp_path: Path) -> None:
    out = tmp_path / "lin"
    argv = ["tune", "linear", "--spec", str(_spec(tmp_path)), "--out", str(out), "--budget", "5",
            "--popsize", "4", "--train-seeds", "1", "--validation-seeds", "1",
            "--workers", "1", "--quiet"]  # fmt: skip
    assert main(argv) == 0
    data = json.loads((out / "tuned.json").read_text())
    assert data["controller"] == "linear" and "objective" in data["provenance"]
    from fuzzytrack.robot.controllers import make_controller

    ctl = make_controller("linear", rules=out / "tuned.json")
    assert ctl.gains.as_dict() == pytest.approx(data["gains"])  # type: ignore[attr-defined]


ONE_INPUT = """[System]
Name='one'
Type='mamdani'
NumInputs=1
NumOutputs=1
NumRules=1
AndMethod='min'
OrMethod='max'
ImpMethod='min'
AggMethod='max'
DefuzzMethod='centroid'

[Input1]
Name='x_offset_px'
Range=[-320 320]
NumMFs=1
MF1='any':'trimf',[-320 0 320]

[Output1]
Name='left_rate'
Range=[-1 1]
NumMFs=1
MF1='z':'trimf',[-1 0 1]

[Rules]
1, 1 (1) : 1
"""


def test_bad_options_are_one_line_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    spec = str(_spec(tmp_path))
    assert _exit(["tune", "crisp", "--spec", spec, "--out", str(tmp_path / "a"), "--budget", "0"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "--budget" in err and "must be > 0" in err
    no_val = (
        _spec(tmp_path / "x", "train = [0, 100]\ntest = [200, 300]")
        if (tmp_path / "x").mkdir() is None
        else None
    )
    assert main(["tune", "crisp", "--spec", str(no_val), "--out", str(tmp_path / "b"), "--budget", "3"]) == 1
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "validation" in err and "toy.toml" in err
    rules = tmp_path / "one.fis"
    rules.write_text(ONE_INPUT, encoding="utf-8")
    assert main(["tune", str(rules), "--spec", spec, "--out", str(tmp_path / "c"), "--budget", "3"]) == 1
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "exactly two inputs" in err and "one.fis" in err
    assert not (tmp_path / "b").exists() and not (tmp_path / "c").exists()


def _exit(argv: list[str]) -> int:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    return int(exc.value.code or 0)


def test_same_tuning_on_a_dask_localcluster(tmp_path: Path) -> None:
    """The same command on a Dask LocalCluster gives the same history as in-process (deterministic)."""
    from distributed import LocalCluster

    spec = str(_spec(tmp_path))
    common = ["--budget", "5", "--popsize", "4", "--train-seeds", "1", "--validation-seeds", "1", "--quiet"]
    assert (
        main(["tune", "crisp", "--spec", spec, "--out", str(tmp_path / "inline"), "--workers", "1", *common])
        == 0
    )
    with LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, protocol="tcp", dashboard_address=None
    ) as cluster:
        address = cluster.scheduler_address.removeprefix("tcp://")
        argv = [
            "tune",
            "crisp",
            "--spec",
            spec,
            "--out",
            str(tmp_path / "dask"),
            "--executor",
            f"dask://{address}",
        ]
        assert main([*argv, *common]) == 0

    def scores(folder: str) -> list[tuple[str, str, str]]:
        with (tmp_path / folder / "history.csv").open() as fh:
            return [(h["evaluations"], h["best_train"], h["validation"]) for h in csv.DictReader(fh)]

    assert scores("inline") == scores("dask") and len(scores("dask")) == 2
    assert (
        json.loads((tmp_path / "inline" / "tuned.json").read_text())["rates"]
        == json.loads((tmp_path / "dask" / "tuned.json").read_text())["rates"]
    )


def test_shipped_default_is_the_tuned_rule_base_within_the_table_bound(repo_root: Path) -> None:
    """Issue 15 item 5: the default is the hand-written one tuned (won on validation); tables <= 1 %."""
    import hashlib

    from fuzzy.io import hand_rules_path

    prov = read_provenance(default_rules_path())
    start, tuned = (float(v) for v in prov["validation objective"].replace("start ", "").split(", tuned "))
    assert tuned < start  # it won on the validation split
    assert "max_table_error_pct=1.0" in prov["settings"] and "grid=17x17" in prov["settings"]
    assert "symmetric=True" in prov["settings"] and "through=fuzzy-fixed" in prov["settings"]
    # The committed firmware tables are the default's, within codegen's bound.
    report = json.loads((repo_root / "firmware" / "generated" / "report.json").read_text())
    assert report["rules"]["sha256"] == hashlib.sha256(default_rules_path().read_bytes()).hexdigest()
    assert report["grid"] == "17x17" and max(o["max_error_pct"] for o in report["outputs"].values()) <= 1.0
    # The hand-written one is kept beside it, and the default lies in its tuning space.
    hand = load(hand_rules_path())
    assert not read_provenance(hand_rules_path())
    default = load(default_rules_path())
    assert [v.terms for v in default.inputs] == [v.terms for v in hand.inputs]
    assert default.rules == hand.rules
    assert [v.terms for v in default.outputs] != [v.terms for v in hand.outputs]
