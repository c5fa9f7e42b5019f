"""``fuzzytrack log export``: a run log's frame records as CSV."""

from __future__ import annotations

import argparse
import json
from typing import Any

from fuzzytrack.cli._options import check_out_file

__all__ = ["register", "run"]


def register(sub: Any) -> None:
    """Add the ``log`` subcommand and its actions."""
    p = sub.add_parser(
        "log",
        help="work with run logs (JSON Lines from track, demo, experiment)",
        description="Work with fuzzytrack run logs (fuzzytrack.runlog).",
    )
    actions = p.add_subparsers(dest="action", metavar="ACTION")
    actions.required = True
    export = actions.add_parser(
        "export",
        help="write a run log's frame records as CSV (one row per frame)",
        description="Read RUN.jsonl and write one CSV row per frame record (fuzzytrack.runlog.CSV_COLUMNS: "
        "time, detection, decision, link state and, for simulated runs, the true state). Missing "
        "values are empty cells. A malformed log exits 1 naming the file and line.",
    )
    export.add_argument("log", metavar="RUN.jsonl", help="run log to read")
    export.add_argument("--csv", required=True, metavar="OUT.csv", help="CSV file to write")
    export.add_argument("--json", action="store_true", help="print the written files as a JSON list")
    export.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Handle ``fuzzytrack log export``."""
    from fuzzytrack.runlog import read_runlog, to_csv

    out = check_out_file(args.csv)
    log = read_runlog(args.log)
    written = to_csv(log, out)
    print(json.dumps([str(written)]) if args.json else f"wrote {written}")
    return 0
