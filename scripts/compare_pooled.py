"""Pooled comparison of an experiment's controllers over every family: the README's tuning table.

Usage::

    python scripts/compare_pooled.py DIR [--reference LABEL] [--spec SPEC|default]

reads ``DIR/runs.csv`` (``fuzzytrack experiment run``) and prints, per controller, over
all runs of all families: success k of n with the Wilson CI, the means of
``fraction_in_zone``, ``rms_bearing_deg``, ``rate_tv_per_s`` and the tuning objective
(:func:`fuzzytrack.analysis.tuning.objective`, per run) with bootstrap CIs, and the
approach contacts; then every controller against ``--reference`` on the same runs
(median paired difference with its CI, Wilcoxon p, Holm-adjusted across the table).
The per-family tables are in ``DIR/report.md``.
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from typing import Any

import numpy as np

from fuzzytrack.analysis.experiments import read_rows
from fuzzytrack.analysis.statistics import estimate, holm, paired, success_rate
from fuzzytrack.analysis.tuning import objective
from fuzzytrack.sim.families import load_spec

METRICS = ("fraction_in_zone", "rms_bearing_deg", "rate_tv_per_s", "objective")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir")
    ap.add_argument("--reference", default="fuzzy-tuned-fixed")
    ap.add_argument("--spec", default="default")
    a = ap.parse_args()
    spec = load_spec(None if a.spec == "default" else a.spec)
    durations = {f.name: f.duration_s for f in spec.families}
    rows = read_rows(f"{a.dir}/runs.csv")
    by: dict[str, dict[tuple[str, int], dict[str, Any]]] = defaultdict(dict)
    for r in rows:
        r = dict(r)
        r["objective"] = objective([r], durations)
        by[r["controller"]][(r["family"], r["seed"])] = r
    names = list(by)
    print(
        f"runs per controller: {len(next(iter(by.values())))}; "
        f"plant {rows[0]['plant']}, dropout {rows[0]['dropout']}"
    )
    print()
    print(
        "| controller | success [95 % CI] | "
        + " | ".join(f"{m} [CI]" for m in METRICS)
        + " | approach contacts |"
    )
    print("|---|---|" + "---|" * len(METRICS) + "---|")
    for n in names:
        runs = list(by[n].values())
        s = success_rate([r["success"] for r in runs])
        cells = [f"{s.successes}/{s.n} ({100 * s.rate:.0f} % [{100 * s.ci_low:.0f}, {100 * s.ci_high:.0f}])"]
        for m in METRICS:
            e = estimate([r[m] for r in runs])
            cells.append(f"{e.estimate:.3f} [{e.ci_low:.3f}, {e.ci_high:.3f}]")
        cells.append(str(sum(bool(r["approach_contact"]) for r in runs)))
        print(f"| {n} | " + " | ".join(cells) + " |")
    if a.reference not in by:
        return
    ref = by[a.reference]
    table = []
    for n in names:
        if n == a.reference:
            continue
        keys = sorted(set(by[n]) & set(ref))
        for m in ("success", *METRICS):
            x = np.array([float(by[n][k][m]) for k in keys])
            y = np.array([float(ref[k][m]) for k in keys])
            p = paired(x, y)
            table.append((n, m, float(np.nanmean(x - y)), p))
    adj = holm([p.p_value for *_, p in table])
    print()
    print(f"Against {a.reference} on the same runs (a - {a.reference}; Wilcoxon, Holm over this table):")
    print()
    print("| controller | metric | mean diff | median diff [95 % CI] | p (Holm) |")
    print("|---|---|---|---|---|")
    for (n, m, mean_d, p), ph in zip(table, adj, strict=True):
        print(
            f"| {n} | {m} | {mean_d:+.3f} | {p.median_diff:+.3f} "
            f"[{p.ci_low:+.3f}, {p.ci_high:+.3f}] | {ph:.2g} |"
        )


if __name__ == "__main__":
    main()
