"""``fuzzytrack rules``: check, show, plot, draw the surface of, and convert rule files."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

__all__ = ["register", "run"]


def register(sub: Any) -> None:
    """Add the ``rules`` subcommand and its actions."""
    p = sub.add_parser(
        "rules",
        help="check, show, plot, draw or convert a rule file (.fis/.fcl/.fll)",
        description="Work with fuzzy rule files: MATLAB .fis, IEC 61131-7 .fcl, fuzzylite .fll.",
    )
    actions = p.add_subparsers(dest="action", metavar="ACTION")
    actions.required = True

    check = actions.add_parser(
        "check",
        help="read a rule file; errors name the line (exit 1)",
        description="Read FILE and report problems: a malformed file exits 1 with the file, line and what "
        "was expected; a readable one prints a one-line summary and notes (unused sets, input "
        "points where no rule fires on a 101 x 101 grid).",
    )
    check.add_argument("file", metavar="FILE")
    check.set_defaults(func=run)

    show = actions.add_parser("show", help="print a summary: variables, sets, operators, rules")
    show.add_argument("file", metavar="FILE")
    show.set_defaults(func=run)

    plot = actions.add_parser("plot", help="plot every variable's membership functions (PNG)")
    plot.add_argument("file", metavar="FILE")
    plot.add_argument("--out", required=True, metavar="PNG", help="image to write, e.g. mfs.png")
    plot.set_defaults(func=run)

    surface = actions.add_parser(
        "surface",
        help="draw each output over the input plane (PNG), with the crisp regions for the ball inputs",
        description="Draw each output over the plane of the first two inputs (others held at the middle "
        "of their range). For the ball-following inputs x_offset_px and box_size_px the crisp "
        "baseline's regions (P, F, L, R, S, B) are drawn over it for comparison.",
    )
    surface.add_argument("file", metavar="FILE")
    surface.add_argument("--out", required=True, metavar="PNG", help="image to write, e.g. surface.png")
    surface.add_argument(
        "--resolution", type=int, default=161, metavar="N", help="grid points per input (default 161)"
    )
    surface.set_defaults(func=run)

    convert = actions.add_parser(
        "convert",
        help="convert between .fis, .fcl and .fll (the extensions pick the formats)",
        description="Read SOURCE and write DEST in the format of its extension, adopting that format's "
        "conventions (output sampling, no-rule value, rule triggering); each change of meaning "
        "is listed on stderr.",
    )
    convert.add_argument("source", metavar="SOURCE")
    convert.add_argument("dest", metavar="DEST")
    convert.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Handle ``fuzzytrack rules ACTION``."""
    from fuzzy import load

    if args.action == "convert":
        return _convert(args)
    system = load(args.file)
    if args.action == "check":
        return _check(system, args.file)
    if args.action == "show":
        print(_describe(system))
        return 0
    from fuzzy.plotting import plot_memberships, plot_surface

    if args.action == "plot":
        fig = plot_memberships(system)
    else:
        if args.resolution < 2:
            raise ValueError(f"--resolution must be at least 2, got {args.resolution}")
        fig = plot_surface(system, n=args.resolution)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    print(f"wrote {args.out}")
    return 0


def _check(system: Any, file: str) -> int:
    import numpy as np

    print(
        f"{file}: ok: {system.kind} system {system.name!r}, {len(system.inputs)} inputs, "
        f"{len(system.outputs)} outputs, {len(system.rules)} rules"
    )
    used = {(p.variable, p.term) for r in system.rules for p in r.propositions()}
    used |= {(c.variable, c.term) for r in system.rules for c in r.consequents}
    for v in (*system.inputs, *system.outputs):
        for t in v.terms:
            if (v.name, t.name) not in used:
                print(f"note: set {t.name!r} of {v.name!r} is used by no rule")
    grids = np.meshgrid(
        *[np.linspace(v.range[0], v.range[1], 101 if len(system.inputs) <= 2 else 11) for v in system.inputs]
    )
    strengths = system.activations(**{v.name: g for v, g in zip(system.inputs, grids, strict=True)})
    silent = int((strengths.max(axis=0) <= 0).sum())
    if silent:
        print(f"note: no rule fires at {silent} of {grids[0].size} grid points of the input ranges")
    return 0


def _describe(system: Any) -> str:
    from fuzzy.io_text import fmt, format_rule

    lines = [f"system {system.name!r} ({system.kind}), from {system.source or '-'}"]
    for label, variables in (("input", system.inputs), ("output", system.outputs)):
        for v in variables:
            head = f"{label} {v.name} [{fmt(v.range[0])}, {fmt(v.range[1])}]"
            if label == "output":
                d = v.defuzzifier
                sampling = f", {d.resolution} samples ({d.sampling})" if d.is_integral else ""
                agg = f", aggregation {v.aggregation}" if d.is_integral else ""
                head += f": {d.method}{sampling}{agg}, no rule fired -> {v.no_rule} {fmt(v.default)}"
                if v.lock_range:
                    head += ", clipped to range"
            lines.append(head)
            for t in v.terms:
                height = f" height {fmt(t.height)}" if t.height != 1.0 else ""
                shape = t.formula if t.kind == "function" else " ".join(fmt(p) for p in t.params)
                lines.append(f"  {t.name:<16} {t.kind:<9} {shape}{height}")
    for b in system.blocks:
        extra = f", fires above {b.activation_threshold:g}" if b.activation_threshold else ""
        lines.append(
            f"rules{' ' + b.name if b.name else ''}: AND {b.conjunction}, OR {b.disjunction}, "
            f"implication {b.implication}{extra}"
        )
        lines += [f"  {k:>3}. {format_rule(r)}" for k, r in enumerate(b.rules, start=1)]
    return "\n".join(lines)


def _convert(args: argparse.Namespace) -> int:
    from fuzzy import load, save
    from fuzzy.io import convert

    src, dest = Path(args.source), Path(args.dest)
    system = load(src)
    conversion = convert(system, dest.suffix)
    save(conversion.system, dest)
    for change in conversion.changes:
        print(f"fuzzytrack rules convert: note: {change}", file=sys.stderr)
    print(f"wrote {dest}")
    return 0
