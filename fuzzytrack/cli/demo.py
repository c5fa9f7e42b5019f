"""``fuzzytrack demo``: every built-in scenario for crisp and fuzzy, the report, the metrics table."""

from __future__ import annotations

import argparse

from fuzzytrack.cli._options import RULES_HELP, add_engine_option

__all__ = ["DEFAULT_CONTROLLERS", "register", "run"]

#: Controllers the demo runs when they are available (``fuzzy-fixed``: the codegen fixed-point model).
DEFAULT_CONTROLLERS: tuple[str, ...] = ("crisp", "fuzzy", "fuzzy-fixed")


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg, unused-ignore]
    """Add the ``demo`` subcommand."""
    p = sub.add_parser(
        "demo",
        help="simulate every scenario for crisp and fuzzy and write the comparison report (no hardware)",
        description=(
            "The main job on built-in defaults: run every scenario of fuzzytrack/sim/data/scenarios.json "
            "(plus --scenarios files) in closed-loop simulation for each controller, write run logs, "
            "metrics.csv, report.md, report.html and plots to --out, print the metrics table, and "
            "print the report's path last."
        ),
    )
    p.add_argument(
        "--out", metavar="DIR", default="fuzzytrack-demo", help="output folder (default: %(default)s)"
    )
    p.add_argument(
        "--scenarios",
        metavar="FILE",
        action="append",
        default=[],
        help="extra scenario file (JSON); repeatable",
    )
    p.add_argument(
        "--scenario", metavar="NAME", action="append", default=[], help="run only this scenario; repeatable"
    )
    p.add_argument(
        "--controller",
        metavar="NAME",
        action="append",
        default=[],
        help="run this controller (crisp, fuzzy, fuzzy-fixed); repeatable; default: all available",
    )
    p.add_argument(
        "--rules",
        metavar="FILE",
        help=f"{RULES_HELP}, for fuzzy and fuzzy-fixed (default: the packaged rule base)",
    )
    add_engine_option(p)
    p.add_argument("--no-vision", action="store_true", help="skip the vision-in-the-loop scenarios")
    p.add_argument("--no-analysis", action="store_true", help="skip the describing-function analysis")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument(
        "--clean", action="store_true", help="remove the run logs and report of an earlier run in --out first"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object (metrics, claims, files)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Handle ``fuzzytrack demo``."""
    import sys
    import time

    from fuzzytrack.analysis.compare import simulate_all, summarise_runs
    from fuzzytrack.analysis.report import format_table, setup_markdown, write_report
    from fuzzytrack.cli._options import prepare_run_dir
    from fuzzytrack.robot.controllers import make_controller, with_engine
    from fuzzytrack.sim.run import SimConfig
    from fuzzytrack.sim.scenarios import load_scenarios

    t0 = time.perf_counter()
    scenarios = load_scenarios(args.scenarios)
    if args.scenario:
        unknown = [n for n in args.scenario if n not in scenarios]
        if unknown:
            raise ValueError(f"unknown scenario(s) {', '.join(unknown)}; known: {', '.join(scenarios)}")
        scenarios = {n: scenarios[n] for n in args.scenario}
    notes: list[str] = []
    wanted = args.controller or list(DEFAULT_CONTROLLERS)
    if args.engine != "fuzzytrack":  # the fuzzy controller on another engine; the others as they are
        wanted = [with_engine(n, args.engine) if n == "fuzzy" else n for n in wanted]
    controllers = []
    for name in wanted:
        try:
            controllers.append(make_controller(name, rules=args.rules))
        except (ImportError, ValueError) as exc:
            if args.controller:
                raise ValueError(f"controller {name!r} is not available: {exc}") from None
            notes.append(f"controller {name} not available here ({exc}); skipped")
    chosen = [s for s in scenarios.values() if not (s.vision and args.no_vision)]
    sensor_for = None
    if any(s.vision for s in chosen):
        try:
            from fuzzytrack.sim.render import vision_sensor_for

            sensor_for = vision_sensor_for
        except ImportError as exc:
            notes.append(f"vision-in-the-loop scenarios skipped: {exc}")
            chosen = [s for s in chosen if not s.vision]
    if not chosen or not controllers:
        raise ValueError("nothing to run: no scenario or no controller left")
    # After the cheap checks of the arguments, before any simulation.
    out = prepare_run_dir(args.out, clean=args.clean, command="demo")
    config = SimConfig()
    runs = simulate_all(
        chosen,
        controllers,
        config=config,
        sensor_for=sensor_for,
        progress=not args.quiet,
        log_dir=out / "runs",
    )
    cmp = summarise_runs(runs)
    cmp.notes.extend(notes)
    if not args.no_analysis:
        from fuzzytrack.analysis.describing import analyse_yaw_loop

        cmp = type(cmp)(
            runs=cmp.runs,
            claims=cmp.claims,
            replays=cmp.replays,
            traces=cmp.traces,
            notes=cmp.notes,
            analysis=analyse_yaw_loop(controllers, config=config, runs=runs),
        )
    files = write_report(cmp, out, preamble=setup_markdown(config, chosen, [c.name for c in controllers]))
    for note in notes:
        print(f"fuzzytrack demo: note: {note}", file=sys.stderr)
    if args.json:
        import json

        from fuzzytrack.analysis.report import summary_json

        summary = summary_json(cmp, files)
        summary["wrote"] += [str(out / "runs" / f"{r.scenario}--{r.controller}.jsonl") for r in runs]
        print(json.dumps(summary))
        return 0
    print(format_table(cmp))
    held = sum(c.holds for c in cmp.claims)
    if cmp.claims:
        print(
            f"\nclaim (fuzzy fewer switches, lower RMS x, not slower, no collision): "
            f"holds on {held} of {len(cmp.claims)}"
        )
    print(f"({len(runs)} runs in {time.perf_counter() - t0:.1f} s; run logs in {out / 'runs'})")
    for path in files.all[1:]:
        print(f"wrote {path}")
    print(f"wrote {len(runs)} run logs in {out / 'runs'}")
    print(files.markdown)
    return 0
