"""Simulator speed: the python-control reference against the batched simulator, in one run.

    .venv/bin/python benchmarks/sim.py [--runs 2000] [--batch 1000] [--sweep-runs 1000] [--workers 2] [--json]

For each controller (crisp, fuzzy, fuzzy-fixed), vision-free (the pinhole camera model):

* reference: every named scenario once through :func:`fuzzytrack.sim.simulate`
  (``control.interconnect`` + ``input_output_response``);
* batched: ``--runs`` runs of the default spec's 20 s families through
  :func:`fuzzytrack.sim.batch.simulate_batch`, ``--batch`` runs at a time.

Both report simulated seconds per CPU second of this process (``time.process_time``:
per core, whatever else the machine is doing); the ratio batched / reference is the
speed-up measured in the same run.  Then the sweep: ``--sweep-runs`` runs of 20
simulated seconds of the default spec (crisp and fuzzy alternately by family) through
``fuzzytrack.analysis.experiments.evaluate`` on the local executor with ``--workers``
processes, timed by the wall clock from the call to the last row (pool start-up
included).  The load average is printed beside the figures.  With ``--json`` the last
line is one JSON object: ``{"reference_x_realtime": ..., "batched_x_realtime_per_core": ...,
"per_controller": {...}, "sweep_runs": ..., "sweep_wall_s": ..., "load_average": [...]}``,
where the two headline ratios are those of the slowest controller.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

# Run as a script, this folder comes first on sys.path, where benchmarks/vision.py would
# shadow the vision package.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

from fuzzytrack.analysis.experiments import ControllerFactory, evaluate  # noqa: E402
from fuzzytrack.sim import load_scenarios, simulate  # noqa: E402
from fuzzytrack.sim.batch import simulate_batch  # noqa: E402
from fuzzytrack.sim.families import load_spec  # noqa: E402
from fuzzytrack.sim.variants import sim_config  # noqa: E402

CONTROLLERS = ("crisp", "fuzzy", "fuzzy-fixed")


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--runs", type=int, default=2000, help="batched runs per controller")
    ap.add_argument("--batch", type=int, default=1000, help="runs stepped together")
    ap.add_argument("--sweep-runs", type=int, default=1000, help="runs of the local-executor sweep (0: skip)")
    ap.add_argument("--workers", type=int, default=2, help="processes of the sweep")
    ap.add_argument("--json", action="store_true", help="print one JSON object last")
    args = ap.parse_args()
    spec = load_spec()
    config = sim_config(spec.plant, spec.dropout)
    named = [s for s in load_scenarios().values() if not s.vision]
    twenty = [f for f in spec.families if f.duration_s == 20.0]
    per_seed = math.ceil(args.runs / len(twenty))
    scenarios = [f.scenario(s) for s in range(per_seed) for f in twenty][: args.runs]
    results: dict[str, dict[str, float]] = {}
    print(
        f"load average {os.getloadavg()}; {len(named)} named scenarios (reference), "
        f"{len(scenarios)} batched runs"
    )
    print(f"{'controller':12s} {'reference x':>12s} {'batched x/core':>15s} {'speed-up':>9s}")
    for name in CONTROLLERS:
        ctl = ControllerFactory(name)()
        t0 = time.process_time()
        for sc in named:
            simulate(sc, ctl, config=config)
        ref_cpu = time.process_time() - t0
        ref_x = sum(s.duration_s for s in named) / ref_cpu
        t0 = time.process_time()
        for i in range(0, len(scenarios), args.batch):
            simulate_batch(scenarios[i : i + args.batch], ctl, config=config)
        bat_cpu = time.process_time() - t0
        bat_x = sum(s.duration_s for s in scenarios) / bat_cpu
        results[name] = {"reference_x_realtime": ref_x, "batched_x_realtime_per_core": bat_x}
        print(f"{name:12s} {ref_x:11.0f}x {bat_x:14.0f}x {bat_x / ref_x:8.0f}x")
    out: dict[str, object] = {
        "reference_x_realtime": min(r["reference_x_realtime"] for r in results.values()),
        "batched_x_realtime_per_core": min(r["batched_x_realtime_per_core"] for r in results.values()),
        "per_controller": results,
        "batched_runs": len(scenarios),
        "batch": args.batch,
    }
    if args.sweep_runs > 0:
        names = [f.name for f in twenty]
        seeds = math.ceil(args.sweep_runs / (2 * len(names)))
        t0 = time.perf_counter()
        res = evaluate(
            spec,
            split="test",
            seeds=seeds,
            controllers={"crisp": ControllerFactory("crisp"), "fuzzy": ControllerFactory("fuzzy")},
            families=names,
            workers=args.workers,
            progress=False,
        )
        wall = time.perf_counter() - t0
        out.update(
            {
                "sweep_runs": len(res.rows),
                "sweep_simulated_s": res.simulated_s,
                "sweep_wall_s": wall,
                "sweep_workers": args.workers,
                "sweep_x_realtime_wall": res.simulated_s / wall,
            }
        )
        print(
            f"sweep: {len(res.rows)} runs of 20 s (crisp + fuzzy, {len(names)} families, test split) on "
            f"{args.workers} local workers: {wall:.1f} s wall ({res.simulated_s / wall:.0f}x real time)"
        )
    out["load_average"] = list(os.getloadavg())
    if args.json:
        print(json.dumps(out))


if __name__ == "__main__":
    main()
