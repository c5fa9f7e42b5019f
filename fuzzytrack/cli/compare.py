"""``fuzzytrack compare LOG... --out DIR``: simulated logs' metrics, real runs closed loop, or a replay."""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg, unused-ignore]
    """Add the ``compare`` subcommand."""
    p = sub.add_parser(
        "compare",
        help="compare controllers on run logs and write a report",
        description=(
            "Read run logs (from `fuzzytrack demo` or `fuzzytrack track`). Simulated logs get the "
            "closed-loop metrics and the claim check. Real logs (no ground truth) are compared as the "
            "closed-loop runs they are: image-domain metrics from the logged detections and rates, each "
            "with a block-bootstrap 95 %% CI, paired by segment when the runs share a source, and the "
            "gaps of each log; --replay instead replays every logged detection open loop through the "
            "crisp and the fuzzy controller. Writes DIR/report.md, DIR/report.html, DIR/metrics.csv and "
            "PNG plots, prints the metrics table, and prints the report's path last."
        ),
    )
    p.add_argument("logs", nargs="+", metavar="LOG", help="run log (.jsonl)")
    p.add_argument("--out", metavar="DIR", required=True, help="output folder")
    p.add_argument("--rules", metavar="FILE", help="rule file of the fuzzy controller used for replays")
    p.add_argument(
        "--json", action="store_true", help="print one JSON object (metrics, claims, replays, files)"
    )
    p.add_argument(
        "--replay", action="store_true", help="replay real logs open loop through the controllers instead"
    )
    p.add_argument(
        "--controller",
        action="append",
        metavar="NAME",
        help="controller to replay through (repeat; any in the registry; default crisp and fuzzy)",
    )
    p.add_argument(
        "--dead-zone",
        type=float,
        default=None,
        metavar="RATE",
        help="turn rate read as straight in the replay's direction agreement (default 0.05)",
    )
    p.add_argument(
        "--segment-s",
        type=float,
        default=5.0,
        metavar="S",
        help="segment length for runs that share a script (default 5)",
    )
    p.add_argument(
        "--shared-script",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="the real runs follow the same script (default: when every log names the same source file)",
    )
    p.set_defaults(func=run)


def _is_simulated(path: str) -> bool:
    from fuzzytrack.analysis.realruns import read_real_log

    log = read_real_log(path)
    return log.header.scenario is not None and all(r.truth is not None for r in log.records)


def _num(v: float) -> float | None:
    return None if v != v else v  # strict JSON: NaN is null


def _real_json(real: Any, files: Any) -> dict[str, Any]:
    from dataclasses import asdict

    return {
        "runs": [
            {
                **asdict(r.facts),
                "metrics": {
                    k: {"estimate": _num(iv.estimate), "ci_low": _num(iv.ci_low), "ci_high": _num(iv.ci_high)}
                    for k, iv in r.metrics.items()
                },
                "acquisitions": r.acquisitions,
                "censored": r.censored,
                "gaps": [asdict(g) for g in r.gaps],
            }
            for r in real.runs
        ],
        "paired": [
            {
                "base": p.base,
                "other": p.other,
                "metric": p.metric,
                "difference": _num(p.difference.estimate),
                "ci_low": _num(p.difference.ci_low),
                "ci_high": _num(p.difference.ci_high),
                "segments": p.segments,
            }
            for p in real.paired
        ],
        "report": str(files.markdown),
        "wrote": [str(p) for p in (files.markdown, files.html, files.csv, *files.plots)],
    }


def _run_real(args: argparse.Namespace) -> int:
    from fuzzytrack.analysis.realreport import format_real_table, write_real_report
    from fuzzytrack.analysis.realruns import LogSettings, compare_real_logs

    real = compare_real_logs(
        args.logs, settings=LogSettings(segment_s=args.segment_s), shared_script=args.shared_script
    )
    files = write_real_report(real, args.out)
    if args.json:
        import json

        print(json.dumps(_real_json(real, files)))
        return 0
    print(format_real_table(real))
    for r in real.runs:
        for g in r.gaps:
            print(f"{r.facts.log}: {g.describe()}")
    for path in (files.html, files.csv, *files.plots):
        print(f"wrote {path}")
    print(files.markdown)
    return 0


def _run_replay(args: argparse.Namespace) -> int:
    from fuzzytrack.analysis.realruns import read_real_log
    from fuzzytrack.analysis.replay import replay_log
    from fuzzytrack.analysis.replayreport import format_replay_table, write_replay_report
    from fuzzytrack.robot.controllers import make_controller

    names = list(dict.fromkeys(args.controller or ["crisp", "fuzzy"]))
    if len(names) < 2:
        raise ValueError(f"--replay compares two or more controllers, got {', '.join(names)}")
    # make_controller ignores rules for crisp; an empty --rules means the packaged rule base.
    controllers = [make_controller(n, rules=args.rules or None) for n in names]
    replays = [replay_log(read_real_log(p), controllers, dead_zone=args.dead_zone) for p in args.logs]
    files = write_replay_report(replays, args.out)
    if args.json:
        import json

        def iv(x: Any) -> dict[str, float | None]:
            return {"estimate": _num(x.estimate), "ci_low": _num(x.ci_low), "ci_high": _num(x.ci_high)}

        print(
            json.dumps(
                {
                    "replays": [
                        {
                            "log": r.log,
                            "dead_zone": r.dead_zone,
                            "pairs": [
                                {
                                    "a": p.a,
                                    "b": p.b,
                                    "mean_rate_diff": iv(p.mean_rate_diff),
                                    "turn_agreement": iv(p.turn_agreement),
                                    "rate_diff_quantiles": {
                                        k: float(v) for k, v in p.rate_diff_quantiles.items()
                                    },
                                }
                                for p in r.pairs
                            ],
                            "rate_tv_per_s": {c.name: iv(c.rate_tv_per_s) for c in r.controllers},
                        }
                        for r in replays
                    ],
                    "report": str(files.markdown),
                    "wrote": [str(p) for p in (files.markdown, files.html, files.csv, *files.plots)],
                    "controllers": names,
                }
            )
        )
        return 0
    print(format_replay_table(replays))
    for path in (files.html, files.csv, *files.plots):
        print(f"wrote {path}")
    print(files.markdown)
    return 0


def run(args: argparse.Namespace) -> int:
    """Handle ``fuzzytrack compare``."""
    from pathlib import Path

    from fuzzytrack.cli._options import check_out_dir

    check_out_dir(args.out)
    for p in args.logs:
        if not Path(p).is_file():
            raise ValueError(f"{p}: no such run log")
    if args.segment_s <= 0:
        raise ValueError(f"--segment-s must be positive, got {args.segment_s:g}")
    simulated = [_is_simulated(p) for p in args.logs]
    if args.replay:
        return _run_replay(args)
    if not any(simulated):
        return _run_real(args)
    if not all(simulated):
        mixed = ", ".join(p for p, s in zip(args.logs, simulated, strict=True) if not s)
        raise ValueError(f"{mixed}: real run log(s) mixed with simulated ones; compare them separately")

    from fuzzytrack.analysis.compare import compare_logs
    from fuzzytrack.analysis.report import format_table, write_report
    from fuzzytrack.robot.controllers import make_controller

    # make_controller ignores rules for crisp; an empty --rules means the packaged rule base.
    cmp = compare_logs(args.logs, make=lambda name: make_controller(name, rules=args.rules or None))
    files = write_report(cmp, args.out, title="fuzzytrack compare: crisp versus fuzzy on run logs")
    if args.json:
        import json

        from fuzzytrack.analysis.report import summary_json

        print(json.dumps(summary_json(cmp, files)))
        return 0
    print(format_table(cmp))
    for path in files.all[1:]:
        print(f"wrote {path}")
    print(files.markdown)
    return 0
