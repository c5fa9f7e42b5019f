"""``fuzzytrack decide``: one decision for one measurement, as JSON."""

from __future__ import annotations

import argparse
import json
from typing import Any

from fuzzytrack.cli._options import RULES_HELP, add_engine_option, finite_float
from fuzzytrack.robot.controllers import CONTROLLER_NAMES


def register(sub: Any) -> None:
    """Add the ``decide`` subcommand."""
    p = sub.add_parser(
        "decide",
        help="decide one command for one ball measurement (JSON on stdout)",
        description="Print the controller's decision for one measurement as one JSON object.",
    )
    p.add_argument("--controller", choices=CONTROLLER_NAMES, default="crisp")
    p.add_argument(
        "--x-offset",
        type=finite_float,
        default=0.0,
        metavar="PX",
        help="x_offset_px: ball centre minus frame centre column (px, + is right)",
    )
    p.add_argument(
        "--box-size",
        type=finite_float,
        default=0.0,
        metavar="PX",
        help="box_size_px: width of the ball's bounding box (px)",
    )
    p.add_argument("--no-ball", action="store_true", help="no ball in view (search)")
    p.add_argument("--rules", metavar="RULES", help=f"{RULES_HELP}, for --controller fuzzy or fuzzy-fixed")
    add_engine_option(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Handle ``fuzzytrack decide``."""
    import sys

    from fuzzytrack.cli import CliError
    from fuzzytrack.robot.controllers import controller_spec, make_controller, with_engine

    args.controller = with_engine(args.controller, args.engine)

    if args.rules is not None and not controller_spec(args.controller).uses_rules:
        raise CliError(
            f"--rules applies only to controllers built from rules, not --controller {args.controller}",
            code=2,  # options that do not go together: a usage error
        )
    controller = make_controller(args.controller, rules=args.rules)
    system: Any = getattr(controller, "system", None)
    if hasattr(system, "outside_range") and not args.no_ball:
        for note in system.outside_range(x_offset_px=args.x_offset, box_size_px=args.box_size):
            print(
                f"fuzzytrack decide: warning: {note}; evaluated there (see README, Reliability)",
                file=sys.stderr,
            )
    decision = controller.decide(args.x_offset, args.box_size, not args.no_ball)
    out: dict[str, Any] = {
        "controller": controller.name,
        "command": decision.command,
        "left_rate": decision.left_rate,
        "right_rate": decision.right_rate,
    }
    print(json.dumps(out))
    return 0
