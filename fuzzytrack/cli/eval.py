"""``fuzzytrack eval``: evaluate a rule file at one input point, as JSON."""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

__all__ = ["register", "run"]


def register(sub: Any) -> None:
    """Add the ``eval`` subcommand."""
    p = sub.add_parser(
        "eval",
        help="evaluate a rule file at one point: outputs and rule activations (JSON)",
        description="Evaluate FILE with the given input values and print one JSON object with every "
        "output and each rule's firing strength (antecedent degree times weight).",
    )
    p.add_argument("file", metavar="FILE", help="rule file (.fis/.fcl/.fll)")
    p.add_argument("values", nargs="+", metavar="name=value", help="one value per input variable")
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
    from fuzzy import load
    from fuzzy.io_text import format_rule

    system = load(args.file)
    values = _parse(args.values)
    outputs = system.evaluate(**values)
    strengths = system.activations(**values)
    result = {
        "file": str(args.file),
        "inputs": values,
        "outputs": {k: _json_number(float(v)) for k, v in outputs.items()},
        "activations": [
            {"rule": k + 1, "text": format_rule(r), "strength": float(s)}
            for k, (r, s) in enumerate(zip(system.rules, strengths.tolist(), strict=True))
        ],
    }
    print(json.dumps(result))
    return 0
