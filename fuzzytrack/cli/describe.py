"""``fuzzytrack describe``: the describing-function analysis of the yaw loop, alone.

The same section and plot as ``fuzzytrack demo``'s (:func:`fuzzytrack.analysis.describing.analyse_yaw_loop`):
the crisp rule's limit cycles with the stepper ramp as a rate limit, predicted against the
simulator, for a sweep of the crisp turn rate and the named controllers.
"""

from __future__ import annotations

import argparse
from typing import Any

from fuzzytrack.cli._options import finite_float
from fuzzytrack.robot.controllers import CONTROLLER_NAMES

__all__ = ["register", "run"]


def _turn_rates(text: str) -> tuple[float, ...]:
    """``0.2,0.3`` or ``0.2:1.0:0.1`` (start, stop inclusive, step): turn rates in (0, 1]."""
    try:
        if ":" in text:
            lo, hi, step = (float(v) for v in text.split(":"))
            if not step > 0:
                raise ValueError
            n = round((hi - lo) / step) + 1
            values = tuple(round(lo + i * step, 10) for i in range(max(n, 0)))
        else:
            values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected rates like 0.2,0.5 or 0.2:1.0:0.1, got {text!r}"
        ) from None
    if not values or not all(0 < v <= 1 for v in values):
        raise argparse.ArgumentTypeError(f"turn rates must be in (0, 1], got {text!r}")
    return values


def _bearings(text: str) -> tuple[float, ...]:
    try:
        values = tuple(finite_float(v) for v in text.split(","))
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"expected bearings in degrees like -15,-28, got {text!r}") from None
    if not all(abs(v) < 30 for v in values):
        raise argparse.ArgumentTypeError(
            f"starting bearings must lie inside the 60 deg view (|b| < 30), got {text!r}"
        )
    return values


def register(sub: Any) -> None:
    """Add the ``describe`` subcommand."""
    p = sub.add_parser(
        "describe",
        help="describing-function analysis of the yaw loop (ramp as a rate limit) against the simulator",
        description=(
            "Predict the yaw loop's limit cycles by harmonic balance (the controller's wheel targets, then "
            "each wheel rate-limited by the stepper ramp; fuzzytrack.analysis.describing) for a sweep of the "
            "crisp turn rate and for each --controller, and simulate the same cases closed loop (ramp plant, "
            "noise-free camera, static ball), each start labelled lost, limit cycle or settles.  Writes "
            "DIR/describing.md and DIR/describing.png and prints the Markdown (or --json)."
        ),
    )
    p.add_argument("--out", default="fuzzytrack-describe", metavar="DIR", help="output folder")
    p.add_argument(
        "--controller",
        choices=CONTROLLER_NAMES,
        action="append",
        default=[],
        help="also analyse this controller turning in place and driving (repeatable; default: crisp)",
    )
    p.add_argument(
        "--turn-rates",
        type=_turn_rates,
        default=(0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0),
        metavar="LIST",
        help="crisp turn rates M swept (L/R wheel rates ±M): 0.2,0.5 or START:STOP:STEP",
    )
    p.add_argument(
        "--bearings",
        type=_bearings,
        default=(-15.0, -28.0),
        metavar="DEG,...",
        help="starting bearings of the sweep's simulations (deg, negative: ball to the right)",
    )
    p.add_argument("--json", action="store_true", help="print a JSON summary instead of the Markdown")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Handle ``fuzzytrack describe``."""
    import json
    import math

    from fuzzy.atomic import write_text_atomic
    from fuzzytrack.analysis.describing import analyse_yaw_loop
    from fuzzytrack.cli._options import check_out_dir
    from fuzzytrack.robot.controllers import make_controller

    out = check_out_dir(args.out)
    out.mkdir(parents=True, exist_ok=True)
    names = list(dict.fromkeys(args.controller or ["crisp"]))
    analysis = analyse_yaw_loop(
        [make_controller(n) for n in names],
        sweep_turn_rates=args.turn_rates,
        sweep_bearings_deg=args.bearings,
    )
    md = analysis.markdown()
    md_path = out / "describing.md"
    write_text_atomic(md_path, md + "\n")
    png = analysis.plot(out / "describing.png")
    if args.json:

        def num(v: float) -> float | None:
            return v if math.isfinite(v) else None

        ok, n = analysis.matched()
        summary = {
            "sweep": [
                {
                    "turn_rate": pt.turn_rate,
                    "predicted": [
                        {
                            "amplitude_px": num(c.amplitude_px),
                            "frequency_hz": c.frequency_hz,
                            "stable": c.stable,
                        }
                        for c in pt.prediction.cycles
                    ],
                    "simulated": [
                        {
                            "bearing_deg": s.bearing_deg,
                            "label": s.label,
                            "fundamental_px": s.fundamental_px,
                            "amplitude_px": s.amplitude_px,
                            "frequency_hz": s.frequency_hz,
                        }
                        for s in pt.simulations
                    ],
                }
                for pt in analysis.points
            ],
            "within_target": ok,
            "simulated_cycles": n,
            "wrote": [str(md_path), str(png)],
        }
        print(json.dumps(summary))
        return 0
    print(md)
    print(f"wrote {md_path}")
    print(f"wrote {png}")
    return 0
