"""``fuzzytrack rules``: check, show, plot, draw the surface of, and convert rule files."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from fuzzytrack.cli._options import check_out_file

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

    show = actions.add_parser(
        "show",
        help="print a summary: variables, sets, operators, rules",
    )
    show.add_argument("file", metavar="FILE")
    show.add_argument("--json", action="store_true", help="one JSON object instead of text")
    show.set_defaults(func=run)

    plot = actions.add_parser(
        "plot",
        help="plot every variable's membership functions (PNG)",
    )
    plot.add_argument("file", metavar="FILE")
    plot.add_argument("--out", required=True, metavar="PNG", help="image to write, e.g. mfs.png")
    plot.set_defaults(func=run)

    surface = actions.add_parser(
        "surface",
        help="draw each output over the input plane (PNG), with the crisp regions for the ball inputs",
        description="Draw each output over the plane of two inputs (--inputs; the first two by default), "
        "the others held fixed (--fix, else the middle of their range), with a colour bar labelled "
        "with the output's name and unit; --3d adds a 3-D surface beside each map. For the "
        "ball-following inputs x_offset_px and box_size_px the crisp baseline's regions "
        "(P, F, L, R, S, B) are drawn over the map for comparison.",
    )
    surface.add_argument("file", metavar="FILE")
    surface.add_argument("--out", required=True, metavar="PNG", help="image to write, e.g. surface.png")
    surface.add_argument("--resolution", type=int, default=161, metavar="N", help="grid points per input")
    surface.add_argument(
        "--inputs", default=None, metavar="A,B", help="the two inputs to draw (default: the first two)"
    )
    surface.add_argument(
        "--fix",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="value of an input not drawn (repeatable; default: the middle of its range)",
    )
    surface.add_argument("--3d", dest="three_d", action="store_true", help="also draw 3-D surfaces")
    surface.set_defaults(func=run)

    convert = actions.add_parser(
        "convert",
        help="convert between .fis, .fcl and .fll, or from scikit-fuzzy Python (model.py:NAME)",
        description="Read SOURCE and write DEST in the format of its extension, adopting that format's "
        "conventions (output sampling, no-rule value, rule triggering); each change of meaning "
        "is listed on stderr. SOURCE may be model.py:NAME, a Python file that builds a scikit-fuzzy "
        "ControlSystem as the global NAME: the file is run (only convert files you trust).",
        epilog="example: fuzzytrack rules convert tipper.py:tipping_ctrl tipper.fis",
    )
    convert.add_argument("source", metavar="SOURCE")
    convert.add_argument("dest", metavar="DEST")
    convert.set_defaults(func=run)


#: Most input points ``rules check`` evaluates to find where no rule fires.
CHECK_POINTS = 20_000


def run(args: argparse.Namespace) -> int:
    """Handle ``fuzzytrack rules ACTION``."""
    from fuzzy import read

    if args.action == "convert":
        return _convert(args)
    reading = read(args.file)
    system = reading.system
    if args.action == "check":
        code = _check(system, args.file)
        for c in reading.conventions:
            print(f"convention: {c}")
        return code
    if args.action == "show":
        if args.json:
            print(json.dumps({**_describe_json(system), "conventions": list(reading.conventions)}))
            return 0
        print(_describe(system))
        for c in reading.conventions:
            print(f"convention: {c}")
        return 0
    from fuzzy.plotting import plot_memberships, plot_surface

    out = check_out_file(args.out)
    if args.action == "plot":
        fig = plot_memberships(system)
    else:
        if args.resolution < 2:
            raise ValueError(f"--resolution must be at least 2, got {args.resolution}")
        inputs = None if args.inputs is None else [s.strip() for s in args.inputs.split(",")]
        fixed: dict[str, float] = {}
        for pair in args.fix:
            name, sep, text = pair.partition("=")
            try:
                if not sep:
                    raise ValueError
                fixed[name.strip()] = float(text)
            except ValueError:
                raise ValueError(f"--fix: expected NAME=VALUE with a number, got {pair!r}") from None
        fig = plot_surface(system, n=args.resolution, inputs=inputs, fixed=fixed, three_d=args.three_d)
    from fuzzy.atomic import atomic_output

    # "tight" keeps the legends placed beside the panels inside the image.
    with atomic_output(out) as tmp:
        fig.savefig(tmp, dpi=110, bbox_inches="tight")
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
    n_in = len(system.inputs)
    per_input = 101 if n_in <= 2 else 11
    if per_input**n_in <= CHECK_POINTS:
        axes = [np.linspace(v.range[0], v.range[1], per_input) for v in system.inputs]
        grids = [g.ravel() for g in np.meshgrid(*axes)]
        where = "grid points of the input ranges"
    else:  # an 11^n grid of many inputs does not fit in memory: sample the box instead
        rng = np.random.default_rng(0)
        grids = [rng.uniform(v.range[0], v.range[1], CHECK_POINTS) for v in system.inputs]
        where = "random points of the input ranges (seed 0)"
    strengths = system.activations(**{v.name: g for v, g in zip(system.inputs, grids, strict=True)})
    silent = int((strengths.max(axis=0) <= 0).sum())
    if silent:
        print(f"note: no rule fires at {silent} of {grids[0].size} {where}")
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


def _describe_json(system: Any) -> dict[str, Any]:
    """``rules show --json``: the summary as plain data (numbers, lists, strings)."""
    from fuzzy.io_text import format_rule

    def num(v: float) -> float | None:
        return None if v != v else float(v)

    def variable(v: Any, kind: str) -> dict[str, Any]:
        d: dict[str, Any] = {
            "name": v.name,
            "range": [float(v.range[0]), float(v.range[1])],
            "terms": [
                {
                    "name": t.name,
                    "kind": t.kind,
                    "params": [float(p) for p in t.params],
                    **({"formula": t.formula} if t.kind == "function" else {}),
                    "height": float(t.height),
                }
                for t in v.terms
            ],
        }
        if kind == "output":
            df = v.defuzzifier
            d.update(
                defuzzifier=df.method,
                resolution=df.resolution if df.is_integral else None,
                sampling=df.sampling if df.is_integral else None,
                aggregation=v.aggregation,
                no_rule=v.no_rule,
                default=num(v.default),
                lock_range=v.lock_range,
            )
        return d

    return {
        "name": system.name,
        "kind": system.kind,
        "source": None if system.source is None else str(system.source),
        "inputs": [variable(v, "input") for v in system.inputs],
        "outputs": [variable(v, "output") for v in system.outputs],
        "blocks": [
            {
                "name": b.name,
                "conjunction": b.conjunction,
                "disjunction": b.disjunction,
                "implication": b.implication,
                "activation_threshold": b.activation_threshold,
                "rules": [format_rule(r) for r in b.rules],
            }
            for b in system.blocks
        ],
    }


def _convert(args: argparse.Namespace) -> int:
    from fuzzy import read, save
    from fuzzy.io import convert

    src, dest = args.source, Path(args.dest)
    reading = read(src)
    conversion = convert(reading.system, dest.suffix)
    save(conversion.system, dest, comments=reading.comments)
    for change in conversion.changes:
        print(f"fuzzytrack rules convert: note: {change}", file=sys.stderr)
    if reading.comments:
        print(
            f"fuzzytrack rules convert: kept the leading comment block ({len(reading.comments)} lines)",
            file=sys.stderr,
        )
    print(f"wrote {dest}")
    return 0
