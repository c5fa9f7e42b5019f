"""Tuning speed: the evaluation path before this work against today's, in one run; and a full run.

    .venv/bin/python benchmarks/tuning.py [--evals 17] [--workers 2] [--popsize 8] [--json]
    .venv/bin/python benchmarks/tuning.py --full [--budget 2000] [--workers 2]

Both paths tune the shipped rule base (``fuzzy/data/ball_follow.fis``) on the default spec
with the same CMA-ES settings (``--popsize``, seed 1, default train/validation seeds), on
the local executor with ``--workers`` processes, for ``--evals`` training evaluations (each a
batch of 4 train seeds x 14 families = 56 closed-loop runs of 10-24 s, through the
fixed-point tables fitted by minimax on 17x17), every candidate simulated
(``--max-table-error none``: the worst case; with the bound, rejected candidates are
fitted but not simulated) and no early stopping:

* before: one simulated batch per candidate (``tune(stacked=False)``) and the minimax
  fit's sparse normal equations (``codegen.fit._solve``);
* after: the generation's candidates stacked into one batch per worker
  (:class:`fuzzytrack.sim.stacked.StackedController`) and the separable, banded normal
  equations (``codegen.fit._NormalEquations``).

The two must give the same history (checked: the script fails otherwise).  Wall-clock
times, seconds per evaluation and the ratio before / after are printed with the load
average (1, 5, 15 min) before and after each; the ratio is the figure to compare on a
shared machine.  ``--full`` instead runs the command a user would type, in a subprocess::

    fuzzytrack tune fuzzy/data/ball_follow.fis --spec default --out DIR --budget 2000
        --popsize 8 --seed 1 --workers 2 --patience 1000000 --max-table-error none --quiet

and prints its wall time (pool start-up and file writing included) and the evaluations it
made (CMA-ES may stop before the budget on its own criteria; the count says so).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

# Run as a script, this folder comes first on sys.path, where benchmarks/vision.py would
# shadow the vision package.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

REPO = Path(__file__).resolve().parents[1]
RULES = REPO / "fuzzy" / "data" / "ball_follow.fis"


def _load() -> str:
    a, b, c = os.getloadavg()
    return f"{a:.2f} {b:.2f} {c:.2f}"


class _SparseNormalEquations:
    """The minimax fit's solver before this work: sparse W^T D W and spsolve."""

    def __init__(self, grid: Any) -> None:
        from codegen.fit import design_matrix

        self.w = design_matrix(grid)

    def solve(self, t: Any, d: Any) -> Any:
        from codegen.fit import _solve

        return _solve(self.w, t, d)


def _tune(evals: int, workers: int, popsize: int, *, before: bool) -> tuple[float, list[tuple[Any, ...]]]:
    """Wall time and history of one tuning run on the chosen path."""
    import codegen.fit as fit
    from codegen.source import load_rules
    from fuzzytrack.analysis.tuning import FuzzySpace, tune
    from fuzzytrack.sim.families import load_spec

    saved = fit._normal_equations
    if before:
        # The pool forks after this (Linux default), so its workers fit the old way too.
        fit._normal_equations = _SparseNormalEquations  # type: ignore[assignment]
    try:
        space = FuzzySpace(load_rules(str(RULES)), max_table_error_pct=None)  # type: ignore[arg-type]
        t0 = time.perf_counter()
        res = tune(
            space,
            load_spec(),
            budget=evals,
            popsize=popsize,
            seed=1,
            patience=10**6,
            workers=workers,
            progress=False,
            stacked=not before,
        )
        wall = time.perf_counter() - t0
    finally:
        fit._normal_equations = saved
    hist = [(h["evaluations"], h["best_train"], h["mean_train"], h["validation"]) for h in res.history]
    return wall, hist


def _full(budget: int, workers: int, popsize: int) -> dict[str, Any]:
    out = Path(tempfile.mkdtemp(prefix="fuzzytrack-tune-bench-"))
    cmd = [
        sys.executable, "-m", "fuzzytrack", "tune", str(RULES), "--spec", "default", "--out", str(out),
        "--budget", str(budget), "--popsize", str(popsize), "--seed", "1", "--workers", str(workers),
        "--patience", "1000000", "--max-table-error", "none", "--quiet",
    ]  # fmt: skip
    print("command:", " ".join(cmd), flush=True)
    load0 = _load()
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, cwd=REPO)
    wall = time.perf_counter() - t0
    with (out / "history.csv").open() as fh:
        evals = int(list(csv.DictReader(fh))[-1]["evaluations"])
    print(
        f"full run: {evals} evaluations in {wall:.1f} s wall ({wall / evals:.3f} s per evaluation), "
        f"{workers} workers; load average {load0} before, {_load()} after"
    )
    return {"evaluations": evals, "wall_s": wall, "load_before": load0, "load_after": _load()}


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--evals", type=int, default=17, help="training evaluations per path (1 + k * popsize)")
    ap.add_argument("--workers", type=int, default=2, help="local worker processes")
    ap.add_argument("--popsize", type=int, default=8, help="CMA-ES population")
    ap.add_argument("--full", action="store_true", help="only the full run through the CLI")
    ap.add_argument("--budget", type=int, default=2000, help="evaluations of the full run")
    ap.add_argument("--json", action="store_true", help="print one JSON object last")
    args = ap.parse_args()
    if args.full:
        result = _full(args.budget, args.workers, args.popsize)
        if args.json:
            print(json.dumps(result))
        return
    out: dict[str, Any] = {"evals": args.evals, "workers": args.workers}
    hists = {}
    for name, before in (("before", True), ("after", False)):
        load0 = _load()
        wall, hist = _tune(args.evals, args.workers, args.popsize, before=before)
        evals = hist[-1][0]
        hists[name] = hist
        out[name] = {"wall_s": wall, "s_per_eval": wall / evals, "load_before": load0, "load_after": _load()}
        print(
            f"{name:>6}: {evals} evaluations in {wall:7.1f} s wall, {wall / evals:.3f} s per evaluation; "
            f"load average {load0} before, {_load()} after",
            flush=True,
        )
    if hists["before"] != hists["after"]:
        raise SystemExit(f"histories differ:\nbefore {hists['before']}\nafter  {hists['after']}")
    ratio = out["before"]["wall_s"] / out["after"]["wall_s"]
    out["ratio"] = ratio
    print(f"same history on both paths; before / after = {ratio:.2f}x")
    if args.json:
        print(json.dumps(out))


if __name__ == "__main__":
    main()
