"""Simulator speed against real time: simulated seconds per wall-clock second, in one run.

    .venv/bin/python benchmarks/sim.py [--repeat N]

Runs every built-in scenario without vision in the loop (the pinhole camera model) for
each available controller, best of ``--repeat`` wall times per run, and prints the ratio
of simulated time to wall time (the target is >= 200x).  The vision-in-the-loop
scenarios (rendering plus the real detector) are timed too, for information.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

# Run as a script, this folder comes first on sys.path, where benchmarks/vision.py would
# shadow the vision package.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

from fuzzy.controller import Controller  # noqa: E402
from fuzzytrack.sim import Scenario, SimConfig, load_scenarios, simulate  # noqa: E402
from fuzzytrack.sim.render import VisionSensor  # noqa: E402


def _controllers() -> list[Controller]:
    from fuzzytrack.robot.controllers import make_controller

    out: list[Controller] = [make_controller("crisp")]
    try:
        out.append(make_controller("fuzzy"))
    except (ImportError, ValueError) as exc:
        print(f"(fuzzy not available: {exc})")
    try:
        out.append(make_controller("fuzzy-fixed"))
    except (ImportError, ValueError, OSError) as exc:
        print(f"(fuzzy-fixed not available: {exc})")
    return out


def _time(sc: Scenario, ctl: Controller) -> float:
    t0 = time.perf_counter()
    simulate(sc, ctl)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    scenarios = load_scenarios()
    controllers = _controllers()
    print(f"{'controller':12s} {'scenario':26s} {'sim s':>7s} {'wall ms':>9s} {'x real time':>12s}")
    for ctl in controllers:
        total_sim = total_wall = 0.0
        for sc in scenarios.values():
            if sc.vision:
                continue
            best = min(_time(sc, ctl) for _ in range(args.repeat))
            total_sim += sc.duration_s
            total_wall += best
            ratio = sc.duration_s / best
            print(f"{ctl.name:12s} {sc.name:26s} {sc.duration_s:7.1f} {best * 1e3:9.1f} {ratio:11.0f}x")
        ratio = total_sim / total_wall
        print(
            f"{ctl.name:12s} {'ALL (no vision)':26s} {total_sim:7.1f} {total_wall * 1e3:9.1f} {ratio:11.0f}x"
        )
    camera = SimConfig().camera
    for sc in scenarios.values():
        if not sc.vision:
            continue
        ctl = controllers[0]
        t0 = time.perf_counter()
        simulate(sc, ctl, sensor=VisionSensor(camera, seed=sc.seed))
        wall = time.perf_counter() - t0
        name = f"{sc.name} (vision)"
        print(
            f"{ctl.name:12s} {name:26s} {sc.duration_s:7.1f} {wall * 1e3:9.1f} {sc.duration_s / wall:11.1f}x"
        )


if __name__ == "__main__":
    main()
