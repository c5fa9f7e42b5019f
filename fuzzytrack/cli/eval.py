"""``fuzzytrack eval``: evaluate a rule file at one point (JSON, rule viewer) or on a CSV table."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from fuzzytrack.cli._options import check_out_file

__all__ = ["register", "run"]


def register(sub: Any) -> None:
    """Add the ``eval`` subcommand."""
    p = sub.add_parser(
        "eval",
        help="evaluate a rule file at one point (JSON, --plot rule viewer) or on a CSV table (--csv)",
        description="Evaluate FILE with the given input values and print one JSON object with every "
        "output and each rule's firing strength (antecedent degree times weight). --plot also draws "
        "the rule viewer (one row per rule). --csv evaluates every row of a table instead, as "
        "MATLAB's evalfis does on a matrix: columns named after the inputs, outputs appended.",
    )
    p.add_argument("file", metavar="FILE", help="rule file (.fis/.fcl/.fll)")
    p.add_argument("values", nargs="*", metavar="name=value", help="one value per input variable")
    p.add_argument("--plot", metavar="PNG", default=None, help="write the rule viewer at the point")
    p.add_argument(
        "--csv", metavar="IN.csv", default=None, help="evaluate every row (header: the input names)"
    )
    p.add_argument("--out", metavar="OUT.csv", default=None, help="with --csv: write here instead of stdout")
    p.add_argument("--json", action="store_true", help="with --csv --out: the written files as a JSON list")
    p.set_defaults(func=run)


def _parse(pairs: list[str]) -> dict[str, float]:
    values: dict[str, float] = {}
    for pair in pairs:
        name, sep, text = pair.partition("=")
        if not sep or not name:
            raise ValueError(f"expected name=value, got {pair!r}")
        try:
            values[name] = float(text)
        except ValueError:
            raise ValueError(f"{name}: expected a number, got {text!r}") from None
        if not math.isfinite(values[name]):
            raise ValueError(f"{name}: expected a finite number, got {text!r}")
    return values


def _json_number(v: float) -> float | None:
    return v if math.isfinite(v) else None


def run(args: argparse.Namespace) -> int:
    """Handle ``fuzzytrack eval``."""
    from fuzzytrack.cli import CliError

    if args.csv is not None:
        if args.values or args.plot:
            raise CliError("--csv takes no name=value pairs and no --plot", code=2)
        return _run_csv(args)
    if args.out is not None:
        raise CliError("--out goes with --csv (use --plot PNG for the rule viewer)", code=2)
    if not args.values:
        raise CliError("expected name=value pairs, one per input (or --csv IN.csv)", code=2)
    if args.plot is not None:
        check_out_file(args.plot)
    from fuzzy import load
    from fuzzy.io_text import format_rule

    system = load(args.file)
    values = _parse(args.values)
    _warn_outside(system, values)
    outputs = system.evaluate(**values)
    strengths = system.activations(**values)
    result: dict[str, Any] = {
        "file": str(args.file),
        "inputs": values,
        "outputs": {k: _json_number(float(v)) for k, v in outputs.items()},
        "activations": [
            {"rule": k + 1, "text": format_rule(r), "strength": float(s)}
            for k, (r, s) in enumerate(zip(system.rules, strengths.tolist(), strict=True))
        ],
    }
    if args.plot is not None:
        from fuzzy.atomic import atomic_output
        from fuzzy.plotting import plot_rule_viewer
        from fuzzy.viewer import view_rules

        fig = plot_rule_viewer(view_rules(system, **values))
        with atomic_output(args.plot) as tmp:
            fig.savefig(tmp, dpi=100)
        result["wrote"] = [str(args.plot)]
    print(json.dumps(result))
    return 0


def _warn_outside(system: Any, values: dict[str, Any]) -> None:
    """One stderr warning per input outside its range (evaluated there, as the engine does)."""
    import sys

    for note in system.outside_range(**values):
        print(f"fuzzytrack eval: warning: {note}; evaluated there (see README, Reliability)", file=sys.stderr)


def _run_csv(args: argparse.Namespace) -> int:
    import csv
    import io

    import numpy as np

    from fuzzy import load
    from fuzzytrack.cli import CliError

    if args.out is not None:
        check_out_file(args.out)
    system = load(args.file)
    src = Path(args.csv)
    header, columns, rows = _read_table(src, system.input_names, system.output_names)
    _warn_outside(system, {name: columns[name] for name in system.input_names})
    outputs = system.evaluate(**{name: columns[name] for name in system.input_names})
    out_names = list(system.output_names)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow([*header, *out_names])
    values = np.column_stack([np.asarray(outputs[n], dtype=float).reshape(-1) for n in out_names])
    for raw, out in zip(rows, values, strict=True):
        # repr gives the shortest text that reads back as the same float (exact round trip);
        # an output no rule gave a value (NaN) is an empty cell.
        writer.writerow([*raw, *("" if math.isnan(v) else repr(float(v)) for v in out)])
    text = buf.getvalue()
    if args.out is None:
        if args.json:
            raise CliError("--json lists written files: use it with --out", code=2)
        sys.stdout.write(text)
        return 0
    from fuzzy.atomic import write_text_atomic

    out = write_text_atomic(args.out, text)
    print(json.dumps([str(out)]) if args.json else f"wrote {out}")
    return 0


def _read_table(
    path: Path, inputs: tuple[str, ...], outputs: tuple[str, ...]
) -> tuple[list[str], dict[str, Any], list[list[str]]]:
    """Header, the input columns as float arrays, and the raw rows of a CSV file.

    Every error names the file, the line and the column.
    """
    import csv

    import numpy as np

    try:
        fh = path.open(encoding="utf-8", newline="")
    except OSError as exc:
        raise OSError(f"{path}: cannot read: {exc.strerror or exc}") from None
    with fh:
        reader = csv.reader(fh)
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise ValueError(f"{path}:1: empty file; expected a header naming {', '.join(inputs)}") from None
        except (csv.Error, UnicodeDecodeError) as exc:
            raise ValueError(f"{path}:1: not a CSV file: {exc}") from None
        for name in inputs:
            if name not in header:
                raise ValueError(
                    f"{path}:1: no column {name!r}; the header must name every input ({', '.join(inputs)})"
                )
        for name in outputs:
            if name in header:
                raise ValueError(
                    f"{path}:1: column {name!r} is an output of the rule file (outputs are appended)"
                )
        dup = sorted({h for h in header if header.count(h) > 1})
        if dup:
            raise ValueError(f"{path}:1: column {dup[0]!r} appears twice")
        index = {name: header.index(name) for name in inputs}
        rows: list[list[str]] = []
        data: dict[str, list[float]] = {name: [] for name in inputs}
        try:
            for raw in reader:
                line = reader.line_num
                if not raw or all(not c.strip() for c in raw):
                    continue
                if len(raw) != len(header):
                    raise ValueError(f"{path}:{line}: {len(raw)} fields, the header has {len(header)}")
                for name, i in index.items():
                    text = raw[i].strip()
                    try:
                        v = float(text)
                    except ValueError:
                        raise ValueError(
                            f"{path}:{line}: column {name!r}: expected a number, got {text!r}"
                        ) from None
                    if not math.isfinite(v):
                        raise ValueError(
                            f"{path}:{line}: column {name!r}: expected a finite number, got {text!r}"
                        )
                    data[name].append(v)
                rows.append(raw)
        except (csv.Error, UnicodeDecodeError) as exc:
            raise ValueError(f"{path}:{reader.line_num}: not a CSV file: {exc}") from None
    if not rows:
        raise ValueError(f"{path}: no rows after the header")
    return header, {k: np.asarray(v, dtype=float) for k, v in data.items()}, rows
