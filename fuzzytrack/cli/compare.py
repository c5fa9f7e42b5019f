"""``fuzzytrack compare LOG... --out DIR``: metrics of simulated logs, open-loop replay of real ones."""

from __future__ import annotations

import argparse

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg, unused-ignore]
    """Add the ``compare`` subcommand."""
    p = sub.add_parser(
        "compare",
        help="compare crisp and fuzzy on run logs and write a report",
        description=(
            "Read run logs (from `fuzzytrack demo` or `fuzzytrack track`). Simulated logs get the "
            "closed-loop metrics and the claim check; real logs are replayed open loop through the crisp "
            "and the fuzzy controller (agreement matrix, where they differ, smoothness). Writes "
            "DIR/report.md, DIR/report.html, DIR/metrics.csv and PNG plots, prints the metrics table, "
            "and prints the report's path last."
        ),
    )
    p.add_argument("logs", nargs="+", metavar="LOG", help="run log (.jsonl)")
    p.add_argument("--out", metavar="DIR", required=True, help="output folder")
    p.add_argument("--rules", metavar="FILE", help="rule file of the fuzzy controller used for replays")
    p.add_argument(
        "--json", action="store_true", help="print one JSON object (metrics, claims, replays, files)"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Handle ``fuzzytrack compare``."""
    from pathlib import Path

    from fuzzytrack.analysis.compare import compare_logs
    from fuzzytrack.analysis.report import format_table, write_report
    from fuzzytrack.cli._options import check_out_dir
    from fuzzytrack.robot.controllers import make_controller

    check_out_dir(args.out)
    for p in args.logs:
        if not Path(p).is_file():
            raise ValueError(f"{p}: no such run log")

    # make_controller ignores rules for crisp; an empty --rules means the packaged rule base.
    cmp = compare_logs(args.logs, make=lambda name: make_controller(name, rules=args.rules or None))
    files = write_report(cmp, args.out, title="fuzzytrack compare: crisp versus fuzzy on run logs")
    if args.json:
        import json

        from fuzzytrack.analysis.report import summary_json

        print(json.dumps(summary_json(cmp, files)))
        return 0
    print(format_table(cmp))
    for rp in cmp.replays:
        print(
            f"{rp.log}: open-loop agreement {rp.crisp}/{rp.fuzzy} {rp.agreement:.1%} "
            f"over {rp.n_frames} frames"
        )
    for path in files.all[1:]:
        print(f"wrote {path}")
    print(files.markdown)
    return 0
