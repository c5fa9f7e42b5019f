"""``fuzzytrack codegen``: fixed-point C lookup tables for the PIC from a two-input rule file."""

from __future__ import annotations

import argparse
from typing import Any

from fuzzytrack.cli._options import RULES_HELP


def register(sub: Any) -> None:
    """Add the ``codegen`` subcommand."""
    p = sub.add_parser(
        "codegen",
        help="generate fixed-point C lookup tables (fuzzy_tables.h/.c, report.json) from a rule file",
        description=(
            "Turn a two-input rule base into integer-only C lookup tables for the PIC, bit-exact "
            "with codegen's Python model, and report the error against the floating-point rule "
            "base over all 65,536 input code pairs."
        ),
    )
    p.add_argument(
        "rules",
        metavar="RULES",
        nargs="?",
        help=f"{RULES_HELP}; or a linear parameter file (.json, `fuzzytrack tune linear`'s tuned.json: "
        "the linear controller's law as tables), or 'linear' (the packaged tuned gains, "
        "as the `linear` controller); "
        "default: the packaged rule base",
    )
    size = p.add_mutually_exclusive_group()
    size.add_argument(
        "--grid",
        metavar="N0xN1",
        help="breakpoints per input, each a power of two plus one (default 17x17); an axis may also be "
        "'b' and 8 block span shifts 2..5, e.g. 17xb54444454 (non-uniform)",
    )
    size.add_argument(
        "--max-bytes",
        type=int,
        metavar="B",
        help="search the non-uniform grid with the smallest max error within B table bytes",
    )
    size.add_argument(
        "--max-error",
        metavar="E",
        help="pick the smallest grid (by table bytes) whose max error is <= E "
        "(output units, or e.g. '1%%' of each output's range)",
    )
    p.add_argument("--out", metavar="DIR", required=True, help="output folder (created if needed)")
    p.add_argument(
        "--fit",
        choices=("minimax", "lsq", "sample"),
        default="minimax",
        help="node values: minimax fit over all codes (default), least squares, "
        "or plain samples at the breakpoints",
    )
    p.add_argument("--prefix", default="fis", help="C name prefix (default fis: fis_eval, fis_eval_n)")
    p.add_argument("--plot", action="store_true", help="also write DIR/error_heatmap.png")
    p.add_argument(
        "--json", action="store_true", help="print one JSON object: the report and the written files"
    )
    p.set_defaults(func=run)


def _linear_source(rules: str) -> tuple[Any, Any]:
    """``(LinearSurface, RuleSource)`` for ``linear`` or a linear parameter file; ``(None, None)`` else."""
    if rules != "linear" and not rules.endswith(".json"):
        return None, None
    from pathlib import Path

    from codegen.tables import RuleSource
    from fuzzy.linear import LinearSurface
    from fuzzytrack.robot.params import load_linear, packaged_params_path

    # 'linear' means what the registry's `linear` controller means: the packaged tuned gains.
    path = packaged_params_path("linear") if rules == "linear" else Path(rules)
    return LinearSurface(load_linear(path).gains), RuleSource.of_file(path)


def run(args: argparse.Namespace) -> int:
    """Handle ``fuzzytrack codegen``."""
    from codegen.generate import generate, parse_error_bound
    from codegen.grid import parse_grid
    from codegen.source import default_rules_file
    from fuzzytrack.cli._options import check_out_dir

    check_out_dir(args.out)
    grid = parse_grid(args.grid) if args.grid is not None else None
    bound = parse_error_bound(args.max_error) if args.max_error is not None else None
    rules = args.rules if args.rules is not None else default_rules_file()
    system, source = _linear_source(str(rules))
    result = generate(
        rules,
        args.out,
        grid=grid,
        max_error=bound,
        max_bytes=args.max_bytes,
        method=args.fit,
        prefix=args.prefix,
        plot=args.plot,
        system=system,
        source=source,
    )
    rep = result.report
    if args.json:
        import json

        print(json.dumps({**result.summary, "wrote": [str(f) for f in result.files]}))
        return 0
    print(f"{rep.grid} grid, fit {rep.method}, {rep.table_bytes} table bytes -> {args.out}")
    print(f"{'output':<14}{'max error':>22}{'rms error':>22}{'plain bilinear max':>22}   worst at")
    base = {o.name: o for o in result.baseline.outputs}
    names = [q.name for q in result.tables.quant.inputs]
    for o in rep.outputs:
        w = o.worst
        print(
            f"{o.name:<14}{o.max_error:>12.5g} ({o.max_error_pct:5.2f} %)"
            f"{o.rms_error:>12.5g} ({o.rms_error_pct:5.2f} %)"
            f"{base[o.name].max_error:>12.5g} ({base[o.name].max_error_pct:5.2f} %)"
            f"   {names[0]}={w.inputs[0]:g} {names[1]}={w.inputs[1]:g}"
        )
    for f in result.files:
        print(f"wrote {f}")
    return 0
