"""``fuzzytrack demo``: crisp against fuzzy over every scenario family and many seeds, and example runs.

Two parts:

1. the experiment (:mod:`fuzzytrack.analysis.experiments`, batched simulator): every
   family of the packaged spec (``fuzzytrack/sim/data/experiment.toml``, the seven named
   scenarios included) on the ``--split`` split, ``--seeds`` seeds each, every controller
   on the same seeds; ``DIR/experiment/`` gets ``runs.csv``, ``summary.csv``,
   ``paired.csv`` and its report, and the demo states each comparison as a measured
   difference with its bootstrap CI and Holm-adjusted p-value;
2. example runs: one seed of each named scenario per controller through the
   python-control reference, with run logs, plots and the describing-function analysis
   (``DIR/report.md`` opens with the measured differences of part 1).  One seed decides
   nothing, so the examples carry no verdicts.
"""

from __future__ import annotations

import argparse
from dataclasses import asdict
from typing import Any

from fuzzytrack.cli._options import RULES_HELP, add_engine_option

__all__ = ["DEFAULT_CONTROLLERS", "register", "run"]

#: Controllers the demo runs when they are available (``fuzzy-fixed``: the codegen fixed-point model).
DEFAULT_CONTROLLERS: tuple[str, ...] = ("crisp", "fuzzy", "fuzzy-fixed")


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg, unused-ignore]
    """Add the ``demo`` subcommand."""
    p = sub.add_parser(
        "demo",
        help="crisp against fuzzy over every scenario family and many seeds, with CIs (no hardware)",
        description=(
            "The main job on built-in defaults. (1) Every family of the default experiment spec and the "
            "seven named scenarios over --seeds seeds of the --split split for each controller (batched "
            "simulator), with bootstrap CIs, paired Wilcoxon tests and Holm-adjusted p-values, into "
            "DIR/experiment/. (2) One example run per scenario of fuzzytrack/sim/data/scenarios.json "
            "(plus --scenarios files) per controller: run logs, metrics.csv, plots, and DIR/report.md, "
            "which opens with the measured differences of (1). Prints the example table, the measured "
            "differences and the report's path last."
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
    p.add_argument(
        "--seeds", type=int, default=20, metavar="N", help="experiment seeds per family (default 20)"
    )
    p.add_argument(
        "--split",
        choices=("train", "validation", "test"),
        default="test",
        help="experiment split (default test)",
    )
    p.add_argument(
        "--workers", type=int, metavar="N", help="experiment worker processes (default: all cores)"
    )
    p.add_argument("--no-vision", action="store_true", help="skip the vision-in-the-loop scenarios")
    p.add_argument("--no-analysis", action="store_true", help="skip the describing-function analysis")
    p.add_argument(
        "--firmware",
        choices=("host", "gpsim"),
        help="the experiment also runs every controller with the firmware in the loop (NAME+host), "
        "and each example scenario runs once through it too (run logs NAME+host, with the "
        "scenario's wire faults and the watchdog's stops)",
    )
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
            if args.rules is not None and isinstance(exc, ValueError):
                # a rule file the user named that cannot drive a controller is an error, not a skip
                raise ValueError(f"--rules {args.rules}: controller {name!r} cannot use it: {exc}") from None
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
    if args.firmware:
        from fuzzytrack.sim.firmware_loop import check_firmware_choice, open_firmware

        check_firmware_choice(args.firmware, [c.name for c in controllers])
        open_firmware(args.firmware, needs_tables=any(c.name == "fuzzy-fixed" for c in controllers)).close()
    # After the cheap checks of the arguments, before any simulation.
    out = prepare_run_dir(args.out, clean=args.clean, command="demo")
    config = SimConfig()
    exp_md, exp_lines, exp_json = _experiment(args, wanted=[c.name for c in controllers], out=out)
    runs = simulate_all(
        chosen,
        controllers,
        config=config,
        sensor_for=sensor_for,
        progress=not args.quiet,
        log_dir=out / "runs",
    )
    fw_lines: list[str] = []
    fw_logs: list[Any] = []
    if args.firmware:
        fw_lines, fw_logs = _firmware_examples(args, chosen, controllers, config, out)
    cmp = summarise_runs(runs)
    # One seed decides nothing: the examples carry no verdicts (the experiment compares).
    cmp = type(cmp)(runs=cmp.runs, claims=[], replays=cmp.replays, traces=cmp.traces, notes=cmp.notes)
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
    preamble = exp_md + "\n\n## Example runs (one seed each, for illustration)\n\n"
    files = write_report(
        cmp, out, preamble=preamble + setup_markdown(config, chosen, [c.name for c in controllers])
    )
    for note in notes:
        print(f"fuzzytrack demo: note: {note}", file=sys.stderr)
    if args.json:
        import json

        from fuzzytrack.analysis.report import summary_json

        summary = summary_json(cmp, files)
        summary["wrote"] += [str(out / "runs" / f"{r.scenario}--{r.controller}.jsonl") for r in runs]
        summary["wrote"] += [str(p) for p in fw_logs]
        summary["experiment"] = exp_json
        summary["wrote"] += exp_json.get("wrote", [])
        print(json.dumps(summary))
        return 0
    print(format_table(cmp))
    print()
    for line in exp_lines:
        print(line)
    for line in fw_lines:
        print(line)
    print(f"({len(runs)} runs in {time.perf_counter() - t0:.1f} s; run logs in {out / 'runs'})")
    for path in files.all[1:]:
        print(f"wrote {path}")
    print(f"wrote {len(runs)} run logs in {out / 'runs'}")
    print(files.markdown)
    return 0


def _firmware_examples(
    args: argparse.Namespace, scenarios: list[Any], controllers: list[Any], config: Any, out: Any
) -> tuple[list[str], list[Any]]:
    """Each example scenario once through the firmware loop: run logs and one line per run.

    The scenario's own wire faults apply (``faults`` in its file); the run log records the
    watchdog's stops (:func:`fuzzytrack.sim.firmware_loop.save_firmware_run`).
    """
    from fuzzytrack.analysis.metrics import link_metrics
    from fuzzytrack.sim.firmware_loop import open_firmware, save_firmware_run, simulate_firmware

    lines = [f"Example runs through the firmware ({args.firmware}; the scenario's own wire faults):"]
    logs = []
    fw = open_firmware(args.firmware, needs_tables=any(c.name == "fuzzy-fixed" for c in controllers))
    try:
        for sc in scenarios:
            if sc.vision:
                lines.append(f"  {sc.name:22s} skipped: the firmware loop runs on the geometric camera model")
                continue
            for ctl in controllers:
                fl = simulate_firmware(sc, ctl, fw, config=config)
                path = save_firmware_run(fl, out / "runs" / f"{sc.name}--{ctl.name}+{args.firmware}.jsonl")
                logs.append(path)
                m = link_metrics(fl)
                faults = fl.faults.describe() if fl.faults.active else "no faults"
                lines.append(
                    f"  {sc.name:22s} {ctl.name + '+' + args.firmware:18s} {faults}: "
                    f"{m.watchdog_stops} watchdog stop(s), {m.watchdog_stopped_s:.2f} s stopped, "
                    f"{m.bytes_dropped} dropped / {m.bytes_corrupted} corrupted / {m.bytes_cut} cut bytes"
                )
    finally:
        fw.close()
    return lines, logs


#: Headline comparisons the demo prints.
PRINTED_METRICS: tuple[str, ...] = ("success", "fraction_in_zone", "rms_bearing_deg", "rate_tv_per_s")


def _experiment(
    args: argparse.Namespace, *, wanted: list[str], out: Any
) -> tuple[str, list[str], dict[str, Any]]:
    """Run the experiment part; returns its Markdown section, the printed lines and the JSON part."""
    import math

    from fuzzytrack.analysis.experiment_report import build_report
    from fuzzytrack.analysis.experiments import RUN_COLUMNS, ControllerFactory, evaluate, write_csv_atomic
    from fuzzytrack.sim.families import load_spec

    spec = load_spec()
    families = None
    if args.scenario:
        known = {f.name for f in spec.families}
        families = [f"named/{n}" for n in args.scenario if f"named/{n}" in known]
        if not families:
            note = "experiment skipped: the chosen scenarios are not families of the experiment spec"
            return f"_{note}._", [note], {"skipped": note}
    controllers = {n: ControllerFactory(n, args.rules if n != "crisp" else None) for n in wanted}
    folder = out / "experiment"
    res = evaluate(
        spec,
        split=args.split,
        seeds=args.seeds,
        controllers=controllers,
        families=families,
        workers=args.workers,
        out_dir=folder,
        progress=not args.quiet,
        firmware=args.firmware,
    )
    write_csv_atomic(folder / "runs.csv", RUN_COLUMNS, res.rows)
    loops = [f"{n}+{args.firmware}" for n in wanted] if args.firmware else []
    meta = {
        "spec": "the packaged default (fuzzytrack/sim/data/experiment.toml)",
        "split": args.split,
        "seeds per family": args.seeds,
        "controllers": ", ".join(wanted),
        "rules": args.rules or "packaged default",
        "plant": spec.plant,
        "dropout": f"{spec.dropout_name} ({getattr(spec.dropout, 'fitted_from', '') or spec.dropout})",
        "camera": "geometric model for every family (rendered vision: `fuzzytrack experiment run --vision`)",
        "runs": f"{len(res.rows)} ({res.simulated_s:.0f} simulated s in {res.wall_s:.1f} s wall)",
    }
    rep = build_report(
        res.rows, folder, meta=meta, title="fuzzytrack demo: the experiment", controllers=[*wanted, *loops]
    )
    base = wanted[0]
    lines: list[str] = []
    md = [
        f"## Measured differences: {len(res.rows)} runs, "
        f"{args.seeds} seeds of the {args.split} split per family",
        "",
        "Median paired difference (same seeds) with its bootstrap 95 % CI and the Holm-adjusted "
        "Wilcoxon p-value; task metrics of `fuzzytrack/analysis/metrics.py`. Full tables, plots and "
        "every metric: [experiment/report.md](experiment/report.md).",
        "",
    ]
    pairs = [(other, base) for other in wanted[1:]]
    pairs += [(f"{n}+{args.firmware}", n) for n in wanted if args.firmware]  # firmware vs Python loop
    for other, base in pairs:
        head = (
            f"{other} - {base}, median paired difference [95 % CI], Holm-adjusted p "
            f"({args.split} split, {args.seeds} seeds):"
        )
        lines.append(head)
        md += [
            f"### {other} - {base}",
            "",
            "| family | metric | median diff [95 % CI] | p (Holm) | n |",
            "|---|---|---|---|---|",
        ]
        for p in rep.paired:
            if (p.controller_a, p.controller_b) != (other, base) or p.metric not in PRINTED_METRICS:
                continue
            ci = f"[{p.ci_low:+.3f}, {p.ci_high:+.3f}]" if math.isfinite(p.ci_low) else "[-]"
            lines.append(
                f"  {p.family:26s} {p.metric:18s} {p.median_diff:+9.3f} {ci}  p_holm {p.p_holm:.2g}  n {p.n}"
            )
            md.append(f"| {p.family} | {p.metric} | {p.median_diff:+.3f} {ci} | {p.p_holm:.2g} | {p.n} |")
        md.append("")
    if not pairs:
        lines.append("(one controller: no paired comparison)")
    wrote = [str(p) for p in (folder / "runs.csv", rep.summary_csv, rep.paired_csv, rep.markdown, rep.html)]
    data: dict[str, Any] = {
        "runs": len(res.rows),
        "report": str(rep.markdown),
        "paired": [
            {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in asdict(p).items()}
            for p in rep.paired
        ],
        "wrote": wrote,
    }
    return "\n".join(md), lines, data
