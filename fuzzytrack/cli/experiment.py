"""``fuzzytrack experiment run|compare|report|fit-dropout``: scenario-family experiments with statistics."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from fuzzytrack.sim.families import ExperimentSpec
    from fuzzytrack.sim.faults import FaultOverrides

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg, unused-ignore]
    """Add the ``experiment`` subcommand and its actions."""
    p = sub.add_parser(
        "experiment",
        help="run controllers over scenario families and seeds; statistics and a report",
        description=(
            "Run controllers over the scenario families of an experiment spec (TOML/JSON; 'default' is "
            "the packaged fuzzytrack/sim/data/experiment.toml) with the batched simulator, and write "
            "runs.csv, summary.csv, paired.csv, report.md and report.html with plots."
        ),
    )
    acts = p.add_subparsers(dest="action", metavar="ACTION")
    acts.required = True
    r = acts.add_parser("run", help="run an experiment and write its tables and report")
    r.add_argument("spec", metavar="SPEC", help="experiment spec file, or 'default'")
    r.add_argument("--out", metavar="DIR", required=True, help="output folder (resumes what is there)")
    r.add_argument(
        "--split",
        choices=("train", "validation", "test"),
        default="validation",
        help="seed split (default: %(default)s)",
    )
    r.add_argument(
        "--seeds", type=int, metavar="N", help="first N seeds of the split per family (default: all)"
    )
    r.add_argument(
        "--controller",
        metavar="NAME",
        action="append",
        default=[],
        help="controller, [LABEL=]NAME[@FILE] (FILE: its rule or parameter file); repeatable "
        "(default: the spec's)",
    )
    r.add_argument("--rules", metavar="FILE", help="rule file for the fuzzy controllers")
    r.add_argument(
        "--family", metavar="NAME", action="append", default=[], help="only this family; repeatable"
    )
    r.add_argument("--plant", metavar="VARIANT", help="plant variant: ramp or no-ramp (default: the spec's)")
    r.add_argument("--dropout", metavar="MODEL", help="dropout model: iid or burst (default: the spec's)")
    r.add_argument(
        "--vision", action="store_true", help="render frames and run the detector for vision families"
    )
    r.add_argument(
        "--executor",
        default="local",
        metavar="local|dask://HOST:PORT",
        help="where to run (default: %(default)s)",
    )
    r.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: all cores)")
    r.add_argument("--batch", type=int, default=None, metavar="N", help="runs simulated together per chunk")
    r.add_argument(
        "--firmware",
        choices=("host", "gpsim"),
        help="also run every controller with the firmware in the loop (rows NAME+host, NAME+gpsim); "
        "host: the portable firmware built for the host; gpsim: the SDCC-built hex in gpsim",
    )
    r.add_argument("--target", metavar="CHIP", help="PIC target of the gpsim loop: 16f877a or 18f4550")
    r.add_argument(
        "--wire-drop",
        type=float,
        metavar="RATE",
        help="firmware loop: drop host bytes at RATE (overrides the spec's / scenario's faults.drop_rate)",
    )
    r.add_argument(
        "--wire-corrupt",
        type=float,
        metavar="RATE",
        help="firmware loop: flip one bit of host bytes at RATE (overrides faults.corrupt_rate)",
    )
    r.add_argument(
        "--link-cut",
        metavar="START_S:LEN_S|none",
        help="firmware loop: cut the link both ways for LEN_S from START_S, or 'none' "
        "(overrides faults.link_cut)",
    )
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.set_defaults(func=run)
    c = acts.add_parser(
        "compare",
        help="controllers against each other and the paper's crisp, paired, on every plant and dropout",
        description=(
            "Run the controllers (and the paper's crisp) on one split, by default the held-out test "
            "split, on every plant variant (ramp, no-ramp) and every dropout model of the spec (iid, "
            "burst), paired over the same (family, seed) runs; write runs.csv, summary.csv, "
            "comparison.csv (per metric and cell: who is better by how much, bootstrap CI of the mean "
            "paired difference, McNemar/Wilcoxon p, Holm-adjusted across the table), report.md, "
            "report.html and forest.png.  Resumes from DIR/chunks."
        ),
    )
    c.add_argument("spec", metavar="SPEC", help="experiment spec file, or 'default'")
    c.add_argument("--out", metavar="DIR", required=True, help="output folder (resumes what is there)")
    c.add_argument(
        "--controller",
        metavar="NAME",
        action="append",
        default=[],
        required=True,
        help="controller, [LABEL=]NAME[@FILE]; repeatable (crisp, the paper's, is added when missing)",
    )
    c.add_argument(
        "--reference",
        metavar="LABEL",
        help="compare each controller against this one only (default: all pairs)",
    )
    c.add_argument(
        "--split",
        choices=("train", "validation", "test"),
        default="test",
        help="seed split (default: %(default)s)",
    )
    c.add_argument(
        "--seeds", type=int, metavar="N", help="first N seeds of the split per family (default: all)"
    )
    c.add_argument("--rules", metavar="FILE", help="rule file for the fuzzy controllers without @FILE")
    c.add_argument(
        "--family", metavar="NAME", action="append", default=[], help="only this family; repeatable"
    )
    c.add_argument(
        "--plant",
        metavar="VARIANT",
        action="append",
        default=[],
        help="plant variant; repeatable (default: ramp and no-ramp)",
    )
    c.add_argument(
        "--dropout",
        metavar="MODEL",
        action="append",
        default=[],
        help="dropout model; repeatable (default: every model of the spec)",
    )
    c.add_argument(
        "--executor",
        default="local",
        metavar="local|dask://HOST:PORT",
        help="where to run (default: %(default)s)",
    )
    c.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: all cores)")
    c.add_argument("--batch", type=int, default=None, metavar="N", help="runs simulated together per chunk")
    c.add_argument("--quiet", action="store_true", help="no progress bars")
    c.set_defaults(func=run)
    rep = acts.add_parser("report", help="rebuild summary.csv, paired.csv and the report from DIR/runs.csv")
    rep.add_argument("dir", metavar="DIR")
    rep.set_defaults(func=run)
    fit = acts.add_parser(
        "fit-dropout",
        help="fit the Gilbert-Elliott burst model to a track log and print its [dropout.burst] table",
    )
    fit.add_argument("log", metavar="LOG", help="run log from `fuzzytrack track ... --log LOG`")
    fit.add_argument(
        "--ball-free",
        metavar="FILE|shared-video|none",
        default="auto",
        help='frames without a ball to leave out: a JSON file ({"ball_free": [[a, b], ...]}), '
        "'shared-video' for the hand-marked stretches of the shared video, 'none'; default: "
        "shared-video when the log's source is green-ball-640x480.mp4, else none",
    )
    fit.add_argument(
        "--frame-rate", type=float, default=30.0, metavar="HZ", help="simulator frame rate (default 30)"
    )
    fit.set_defaults(func=run)


def _run(args: argparse.Namespace) -> int:
    import json
    import sys
    import time
    from pathlib import Path

    from fuzzytrack.analysis.experiment_report import build_report
    from fuzzytrack.analysis.experiments import (
        DEFAULT_BATCH,
        RUN_COLUMNS,
        controllers_from_names,
        evaluate,
        write_csv_atomic,
    )
    from fuzzytrack.sim.families import load_spec

    spec = load_spec(None if args.spec == "default" else args.spec)
    names = args.controller or list(spec.controllers)
    controllers = controllers_from_names(names, rules=args.rules)
    for label, factory in controllers.items():
        try:
            factory()
        except (ImportError, OSError) as exc:
            raise ValueError(f"controller {label!r} is not available: {exc}") from None
    if args.firmware:
        from fuzzytrack.sim.firmware_loop import check_firmware_choice, firmware_label, open_firmware

        check_firmware_choice(args.firmware, names, target=args.target)
        if args.target and args.firmware != "gpsim":
            raise ValueError("--target applies to --firmware gpsim only")
        # Builds libfwhost (or the hex) once and checks it starts; gpsim's process is not kept.
        open_firmware(args.firmware, needs_tables="fuzzy-fixed" in names, target=args.target).close()
        args.firmware = firmware_label(args.firmware, args.target)
    elif args.target:
        raise ValueError("--target applies to --firmware gpsim only")
    faults = _wire_faults(args)
    if faults is not None:
        chosen = [spec.family(f) for f in args.family] if args.family else list(spec.families)
        for fam in chosen:
            faults.apply(fam.faults).check_duration(fam.duration_s, f"--link-cut (family {fam.name})")
    out = Path(args.out)
    t0 = time.perf_counter()
    res = evaluate(
        spec,
        split=args.split,
        seeds=args.seeds,
        controllers=controllers,
        plant=args.plant,
        dropout=args.dropout,
        vision=args.vision,
        families=args.family or None,
        executor=args.executor,
        workers=args.workers,
        batch=args.batch or DEFAULT_BATCH,
        out_dir=out,
        progress=not args.quiet,
        firmware=args.firmware,
        fault_overrides=faults,
    )
    write_csv_atomic(out / "runs.csv", RUN_COLUMNS, res.rows)
    meta = {
        "spec": spec.path,
        "split": args.split,
        "seeds per family": args.seeds if args.seeds is not None else "all",
        "controllers": names,
        "rules": args.rules or "packaged default",
        "plant": args.plant or spec.plant,
        "dropout": f"{args.dropout or spec.dropout_name}: {spec.dropouts[args.dropout or spec.dropout_name]}",
        "vision": "rendered frames + detector for vision families"
        if args.vision
        else "geometric camera model",
        "executor": args.executor,
        "runs": len(res.rows),
    }
    spec_faults = _spec_faults(spec, args.family)
    if spec_faults:
        meta["wire faults of the spec"] = spec_faults + (
            "" if args.firmware else " (firmware loops only: none ran, the Python loop has no wire)"
        )
    if faults is not None:
        meta["wire faults from the command line"] = faults.describe()
    if args.firmware:
        meta["firmware"] = (
            f"{args.firmware}: every controller also through the firmware (NAME+{args.firmware})"
        )
    from fuzzy.atomic import write_text_atomic

    write_text_atomic(out / "experiment.json", json.dumps(meta, indent=2))
    labels = [*controllers, *(f"{n}+{args.firmware}" for n in controllers if args.firmware)]
    rep = build_report(res.rows, out, meta=meta, controllers=labels)
    wall = time.perf_counter() - t0
    print(
        f"{len(res.rows)} runs ({res.reused_chunks} of {res.chunks} chunks reused), "
        f"{res.simulated_s:.0f} simulated s in {res.wall_s:.1f} s wall "
        f"({res.simulated_s / max(res.wall_s, 1e-9):.0f}x real time); report in {wall:.1f} s total",
        file=sys.stderr,
    )
    print(rep.markdown)
    return 0


def _compare(args: argparse.Namespace) -> int:
    import sys
    import time

    from fuzzytrack.analysis.compare_controllers import build_compare_report, run_compare
    from fuzzytrack.analysis.experiments import DEFAULT_BATCH, controllers_from_names
    from fuzzytrack.sim.families import load_spec

    if args.seeds is not None and args.seeds <= 0:
        raise ValueError(f"--seeds must be > 0, got {args.seeds}")
    if args.batch is not None and args.batch <= 0:
        raise ValueError(f"--batch must be > 0, got {args.batch}")
    spec = load_spec(None if args.spec == "default" else args.spec)
    for name in args.family:
        spec.family(name)
    names = list(args.controller)
    controllers = controllers_from_names(names, rules=args.rules)
    if "crisp" not in controllers:  # the paper's crisp is always in the comparison
        names = ["crisp", *names]
        controllers = {"crisp": controllers_from_names(["crisp"])["crisp"], **controllers}
    elif controllers["crisp"].name != "crisp":
        raise ValueError("label 'crisp' is the paper's crisp controller; give the other one another label")
    if len(controllers) < 2:
        raise ValueError("compare needs a controller besides crisp (--controller NAME)")
    if args.reference is not None and args.reference not in controllers:
        raise ValueError(
            f"--reference {args.reference!r} is not one of the controllers ({', '.join(controllers)})"
        )
    for label, factory in controllers.items():
        try:
            factory()
        except (ImportError, OSError) as exc:
            raise ValueError(f"controller {label!r} is not available: {exc}") from None
    t0 = time.perf_counter()
    res = run_compare(
        spec,
        controllers=controllers,
        split=args.split,
        seeds=args.seeds,
        plants=args.plant or None,
        dropouts=args.dropout or None,
        families=args.family or None,
        executor=args.executor,
        workers=args.workers,
        batch=args.batch or DEFAULT_BATCH,
        out_dir=args.out,
        progress=not args.quiet,
    )
    meta = {
        "spec": spec.path,
        "split": args.split,
        "seeds per family": args.seeds if args.seeds is not None else "all",
        "families": ", ".join(args.family) if args.family else "all",
        "controllers": [f"{k}={f.name}" + (f"@{f.rules}" if f.rules else "") for k, f in controllers.items()],
        "cells (plant, dropout)": [f"{p}, {d}" for p, d in res.cells],
        "dropout models": {d: str(spec.dropouts[d]) for d in dict.fromkeys(d for _, d in res.cells)},
        "pairs": f"each against {args.reference}"
        if args.reference
        else "every later controller - every earlier one",
        "executor": args.executor,
        "runs": len(res.rows),
    }
    durations = {f.name: f.duration_s for f in spec.families}
    rep = build_compare_report(
        res.rows,
        args.out,
        controllers=list(controllers),
        durations_s=durations,
        reference=args.reference,
        meta=meta,
    )
    print(
        f"{len(res.rows)} runs in {len(res.cells)} cells "
        f"({res.reused_chunks} of {res.chunks} chunks reused), "
        f"{res.simulated_s:.0f} simulated s in {res.wall_s:.1f} s wall; "
        f"{len(rep.table)} comparisons, report in {time.perf_counter() - t0:.1f} s total",
        file=sys.stderr,
    )
    print(rep.markdown)
    return 0


def _wire_faults(args: argparse.Namespace) -> FaultOverrides | None:
    """The ``--wire-*`` / ``--link-cut`` options as FaultOverrides, None when none is given."""
    from fuzzytrack.sim.faults import FaultOverrides

    if args.wire_drop is None and args.wire_corrupt is None and args.link_cut is None:
        return None
    if not args.firmware:
        raise ValueError("--wire-drop, --wire-corrupt and --link-cut apply to --firmware only")
    cut: tuple[float, float] | None = None
    if args.link_cut is not None and args.link_cut != "none":
        try:
            a, b = args.link_cut.split(":")
            cut = (float(a), float(b))
        except ValueError:
            raise ValueError(
                f"--link-cut must be START_S:LEN_S (e.g. 5:1) or none, got {args.link_cut!r}"
            ) from None
    return FaultOverrides(
        drop_rate=args.wire_drop,
        corrupt_rate=args.wire_corrupt,
        link_cut=cut,
        no_link_cut=args.link_cut == "none",
    )


def _spec_faults(spec: ExperimentSpec, families: list[str]) -> str:
    """The chosen families' own wire faults in one line ("" when none has any)."""
    chosen = [spec.family(f) for f in families] if families else list(spec.families)
    return "; ".join(f"{f.name}: {f.faults.describe()}" for f in chosen if f.faults is not None)


def _fit(args: argparse.Namespace) -> int:
    from pathlib import Path

    from fuzzytrack.runlog import read_runlog
    from fuzzytrack.sim.dropout import fit_from_runlog
    from vision.labels import load_ball_free

    log = Path(args.log)
    if not log.is_file():
        raise ValueError(f"{log}: no such run log")
    choice = args.ball_free
    if choice == "auto":
        source = str(read_runlog(log).header.source or "")
        choice = "shared-video" if source.endswith("green-ball-640x480.mp4") else "none"
    absent = [] if choice == "none" else load_ball_free(None if choice == "shared-video" else choice)
    fit = fit_from_runlog(log, absent=absent)
    model = fit.model
    note = ""
    if fit.frame_rate_hz is not None and abs(fit.frame_rate_hz - args.frame_rate) > 1e-6:
        model = model.at_frame_rate(fit.frame_rate_hz, args.frame_rate)
        note = f", rescaled {fit.frame_rate_hz:.2f} -> {args.frame_rate:g} frames/s"
    left_out = "none left out" if not absent else f"{len(absent)} ball-free stretches left out"
    print(
        f"# {fit.misses} misses in {fit.frames} in-view frames, "
        f"{fit.bursts} bursts of lengths {list(fit.burst_lengths)}"
    )
    print(f"# mean burst {model.mean_burst_frames:.2f} frames, long-run loss {model.loss_rate:.4f}")
    print("[dropout.burst]")
    print(f"p_good_to_bad = {model.p_good_to_bad!r}")
    print(f"p_bad_to_good = {model.p_bad_to_good!r}")
    print(f"loss_good = {model.loss_good!r}")
    print(f"loss_bad = {model.loss_bad!r}")
    print(f'fitted_from = "{log.name} ({left_out}{note})"')
    return 0


def run(args: argparse.Namespace) -> int:
    """Handle ``fuzzytrack experiment``."""
    if args.action == "run":
        return _run(args)
    if args.action == "fit-dropout":
        return _fit(args)
    if args.action == "compare":
        return _compare(args)
    from fuzzytrack.analysis.experiment_report import write_experiment_report

    rep = write_experiment_report(args.dir)
    print(rep.markdown)
    return 0
