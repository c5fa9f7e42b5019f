"""Stacked experiment chunks (several controllers in one batch) and the workers' bounded caches."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from fuzzy.io import default_rules_path, load
from fuzzytrack.analysis import experiments
from fuzzytrack.analysis.experiments import (
    CONTROLLER_CACHE_SIZE,
    ControllerFactory,
    LRUCache,
    evaluate,
    plan_chunks,
    plan_stacked_chunks,
    run_chunk,
)
from fuzzytrack.analysis.tuning import FuzzySpace
from fuzzytrack.cli import main
from fuzzytrack.sim.families import load_spec
from tests.fuzzytrack.analysis.test_experiments import same_rows, spec_file
from tests.fuzzytrack.analysis.test_tuning import _spec as toy_spec


def _candidates(n: int) -> dict[str, Any]:
    """``n`` rule-base candidates as tuning makes them (fixed-point tables, fitted by 'sample': quick)."""
    space = FuzzySpace(load(default_rules_path()), method="sample", max_table_error_pct=None)  # type: ignore[arg-type]
    x0 = space.encode()
    rng = np.random.default_rng(5)
    xs = [x0] + [np.clip(x0 + 0.15 * rng.standard_normal(x0.shape), 0, 1) for _ in range(n - 1)]
    return {f"cand{i}": space.factory(x) for i, x in enumerate(xs)}


def test_stacked_rows_equal_one_batch_per_controller(tmp_path: Path) -> None:
    """Same rows whether each controller runs alone or several share a batch, inline or in a pool."""
    spec = load_spec(spec_file(tmp_path))
    ctls = {**_candidates(3), "crisp": ControllerFactory("crisp"), "linear": ControllerFactory("linear")}
    kw: dict[str, Any] = {"split": "train", "seeds": 3, "controllers": ctls, "progress": False}
    reference = evaluate(spec, workers=1, **kw)
    assert len(reference.rows) == 5 * 3 * 3
    for stack, workers in ((5, 1), (2, 2)):
        stacked = evaluate(spec, workers=workers, stack=stack, **kw)
        assert same_rows(reference.rows, stacked.rows), (stack, workers)
        assert stacked.simulated_s == reference.simulated_s
    chunks = plan_stacked_chunks(spec, split="train", seeds=3, controllers=ctls, stack=2)
    assert [len(c.labels) for c in chunks] == [2, 2, 1]
    assert len({c.chunk_id for c in chunks}) == 3
    with pytest.raises(ValueError, match="geometric camera"):
        evaluate(spec, vision=True, stack=2, **kw)


def test_lru_cache_keeps_the_most_recent_and_closes_the_dropped() -> None:
    closed: list[str] = []
    cache = LRUCache(2, on_evict=closed.append)
    assert cache.get_or_make("a", lambda: "A") == "A"
    cache.get_or_make("b", lambda: "B")
    assert cache.get_or_make("a", lambda: "new") == "A"  # a used: b is now the oldest
    cache.get_or_make("c", lambda: "C")
    assert closed == ["B"] and "a" in cache and "c" in cache and len(cache) == 2
    cache.clear()
    assert sorted(closed) == ["A", "B", "C"] and len(cache) == 0
    with pytest.raises(ValueError, match="maxsize"):
        LRUCache(0)


def test_worker_controller_cache_is_bounded(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A worker that runs more candidates than the cache holds keeps only the most recent."""
    assert CONTROLLER_CACHE_SIZE >= 16  # a generation and its validation
    monkeypatch.setattr(experiments, "_CONTROLLERS", LRUCache(2))
    spec = load_spec(spec_file(tmp_path))
    ctls = _candidates(4)
    chunks = plan_chunks(spec, split="train", seeds=1, controllers=ctls, families=["near"])
    for c in chunks:
        run_chunk(c)
    cache = experiments._CONTROLLERS
    assert len(cache) == 2
    assert ("", ctls["cand3"]) in cache and ("", ctls["cand0"]) not in cache


def test_tuning_history_is_the_same_stacked_or_not_and_on_dask(tmp_path: Path) -> None:
    """Tuning a rule base: the stacked path (pool, Dask LocalCluster) gives the reference's history."""
    from distributed import LocalCluster

    from fuzzytrack.analysis.tuning import tune

    spec = load_spec(toy_spec(tmp_path))
    space = FuzzySpace(load(default_rules_path()), method="sample", max_table_error_pct=None)  # type: ignore[arg-type]
    kw: dict[str, Any] = {
        "budget": 9,
        "popsize": 4,
        "train_seeds": 2,
        "validation_seeds": 2,
        "sigma0": 0.2,
        "progress": False,
    }

    def history(res: Any) -> list[tuple[Any, ...]]:
        return [(h["evaluations"], h["best_train"], h["mean_train"], h["validation"]) for h in res.history]

    reference = history(tune(space, spec, workers=1, stacked=False, **kw))
    assert len(reference) == 3
    assert history(tune(space, spec, workers=2, **kw)) == reference
    out = tmp_path / "dask"
    with LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, protocol="tcp", dashboard_address=None
    ) as cluster:
        address = cluster.scheduler_address.removeprefix("tcp://")
        argv = ["tune", str(default_rules_path()), "--spec", str(toy_spec(tmp_path)), "--out", str(out),
                "--budget", "9", "--popsize", "4", "--train-seeds", "2", "--validation-seeds", "2",
                "--sigma0", "0.2", "--fit", "sample", "--max-table-error", "none", "--quiet",
                "--executor", f"dask://{address}"]  # fmt: skip
        assert main(argv) == 0
    with (out / "history.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [(int(r["evaluations"]), float(r["best_train"])) for r in rows] == [
        (h[0], h[1]) for h in reference
    ]
