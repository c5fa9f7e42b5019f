"""Speed of the fuzzy engine against scikit-fuzzy, measured in the same run.

Run: ``.venv/bin/python benchmarks/fuzzy.py [--grid 100] [--repeat 5] [--rules FILE]``

Both engines evaluate the same rule file (the packaged default rule base unless
``--rules``): fuzzytrack's ``FuzzySystem.evaluate`` and scikit-fuzzy's
``ControlSystemSimulation`` built by ``fuzzy.skfuzzy_bridge.to_skfuzzy``, on an N x N grid of
``x_offset_px`` x ``box_size_px`` (scikit-fuzzy's array mode, one ``compute()``), and as
single calls (``FuzzyController.decide`` against one ``compute()`` per point).  Each
timing is the best of ``--repeat`` runs; the ratios are printed with the times, and the
two engines' largest difference on the grid as a fraction of the output range.
Issue 4's targets: grid ratio >= 300, single decide < 50 us.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from fuzzy import FuzzyController, default_rules_path, load  # noqa: E402
from fuzzy.skfuzzy_bridge import compute, simulate, to_skfuzzy  # noqa: E402


def best_of(fn: Callable[[], object], repeat: int, number: int = 1) -> float:
    """Best mean time of one call over ``repeat`` runs of ``number`` calls (seconds)."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t0) / number)
    return min(times)


def main(argv: list[str] | None = None) -> int:
    """Print the timings and ratios; returns 0."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", type=int, default=100, help="grid points per input (default 100)")
    ap.add_argument("--repeat", type=int, default=5, help="runs per timing, best kept (default 5)")
    ap.add_argument("--rules", type=Path, default=None, help="rule file (default: the packaged rule base)")
    args = ap.parse_args(argv)
    from skfuzzy import control as ctrl

    path = args.rules or default_rules_path()
    system = load(path)
    cs = to_skfuzzy(system)
    (xv, bv) = system.inputs
    x, b = np.meshgrid(np.linspace(*xv.range, args.grid), np.linspace(*bv.range, args.grid))
    n = x.size
    print(f"rule file: {path}")
    print(f"grid: {args.grid} x {args.grid} = {n} points; best of {args.repeat}")

    ours = system.evaluate(x_offset_px=x, box_size_px=b)
    t_ours = best_of(lambda: system.evaluate(x_offset_px=x, box_size_px=b), args.repeat, number=5)
    sk_repeat = max(1, min(args.repeat, 3))
    ref = simulate(cs, x_offset_px=x, box_size_px=b)
    t_sk = best_of(lambda: simulate(cs, x_offset_px=x, box_size_px=b), sk_repeat)
    diff = max(
        float(np.max(np.abs(ours[k] - ref[k]))) / (o.range[1] - o.range[0])
        for k, o in zip(ours, system.outputs, strict=True)
    )
    print(f"grid   fuzzytrack evaluate   {t_ours * 1e3:9.3f} ms  {t_ours / n * 1e6:8.3f} us/point")
    print(f"grid   scikit-fuzzy          {t_sk * 1e3:9.1f} ms  {t_sk / n * 1e6:8.1f} us/point")
    print(f"grid   ratio (skfuzzy / ours) {t_sk / t_ours:8.0f} x   (target >= 300)")
    print(f"grid   largest difference     {diff:.2e} of the output range")

    controller = FuzzyController(system)
    rng = np.random.default_rng(0)
    pts = list(zip(rng.uniform(*xv.range, 200).tolist(), rng.uniform(*bv.range, 200).tolist(), strict=True))

    def ours_single() -> None:
        for px, pb in pts:
            controller.decide(px, pb, True)

    sim = ctrl.ControlSystemSimulation(cs, cache=False)

    def sk_single() -> None:
        for px, pb in pts[:20]:
            sim.input["x_offset_px"] = px
            sim.input["box_size_px"] = pb
            compute(sim)

    t1 = best_of(ours_single, args.repeat) / len(pts)
    t2 = best_of(sk_single, sk_repeat) / 20
    per_call = [
        best_of(lambda: controller.decide(12.5, 97.0, True), 1, number=200) for _ in range(args.repeat)
    ]
    fixed = statistics.median(per_call) * 1e6
    print(
        f"single FuzzyController.decide {t1 * 1e6:8.1f} us/call (one fixed point: {fixed:.1f}; target < 50)"
    )
    print(f"single scikit-fuzzy compute   {t2 * 1e6:8.1f} us/call")
    print(f"single ratio (skfuzzy / ours) {t2 / t1:8.0f} x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
