"""``fuzzytrack vision-fit``: fit the ball model of the paper detector on labelled photos."""

from __future__ import annotations

import argparse
from typing import Any


def register(sub: Any) -> None:
    """Add the ``vision-fit`` subcommand."""
    p = sub.add_parser(
        "vision-fit",
        help="fit the detector's ball model (logistic, vision.evidence) on labelled photos",
        description=(
            "Run the paper pipeline's stages on every photo of a labels file and on its "
            "largest ball-free crop, fit the logistic ball model on the candidates, and choose "
            "the detection threshold (highest recall with at most --max-false-positives on the "
            "crops). With --cv, also report k-fold cross-validated held-out recall and false "
            "positives of the same procedure. Use the result with --ball-model on detect, "
            "vision-eval and track."
        ),
    )
    p.add_argument("labels", metavar="LABELS.csv", help="labels file (images beside it)")
    p.add_argument("--out", metavar="JSON", help="write the model here (default: print its summary only)")
    p.add_argument("--l2", type=float, default=0.3, help="penalty on the standardised weights (default 0.3)")
    p.add_argument(
        "--max-false-positives",
        type=float,
        default=0.05,
        metavar="RATE",
        help="false-positive budget on the training crops, 0..1 (default 0.05)",
    )
    p.add_argument("--cv", type=int, default=0, metavar="FOLDS", help="also cross-validate with FOLDS folds")
    p.add_argument("--repeats", type=int, default=4, help="random splits for --cv (default 4)")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Handle ``fuzzytrack vision-fit``."""
    import json
    import shlex
    import sys
    from pathlib import Path

    from fuzzytrack.cli import CliError
    from vision.crossval import cross_validate_ball_model
    from vision.training import collect_candidates, fit_ball_model

    if not 0.0 <= args.max_false_positives < 1.0:
        raise CliError(f"--max-false-positives must be in [0, 1), got {args.max_false_positives}", code=2)
    if args.l2 <= 0.0:
        raise CliError(f"--l2 must be positive, got {args.l2}", code=2)
    labels = Path(args.labels)
    if not labels.is_file():
        raise OSError(f"{labels}: no such file")
    table = collect_candidates(labels, progress=not args.quiet)
    command = (
        "fuzzytrack " + " ".join(shlex.quote(a) for a in sys.argv[1:])
        if sys.argv[1:]
        else "fuzzytrack vision-fit"
    )
    model = fit_ball_model(table, l2=args.l2, max_false_positives=args.max_false_positives, command=command)
    out: dict[str, Any] = {
        "labels": str(labels),
        "photos": table.photos,
        "candidates": len(table.features),
        "ball_candidates": int(table.ball.sum()),
        "min_log_odds": model.min_log_odds,
        "training_recall_iou50": model.provenance["training_recall_iou50"],
        "training_false_positive_rate": model.provenance["training_false_positive_rate"],
    }
    cv = None
    if args.cv:
        cv = cross_validate_ball_model(
            table,
            folds=args.cv,
            repeats=args.repeats,
            l2=args.l2,
            max_false_positives=args.max_false_positives,
        )
        out["cv_folds"] = args.cv
        out["cv_repeats"] = args.repeats
        out["mean_held_out_recall_iou50"] = cv.mean_test_recall
        out["mean_held_out_false_positive_rate"] = cv.mean_test_false_positive_rate
    if args.out:
        from fuzzy.atomic import atomic_output

        with atomic_output(args.out) as tmp:  # vision imports nothing of fuzzy: rename here
            model.save(tmp)
        out["out"] = args.out
    if args.json:
        print(json.dumps(out))
        return 0
    print(
        f"{labels}: {table.photos} photos, {len(table.features)} candidates ({int(table.ball.sum())} balls)\n"
        f"threshold {model.min_log_odds:.3f}: recall {100 * out['training_recall_iou50']:.1f} %, "
        f"false positives {100 * out['training_false_positive_rate']:.1f} % on these photos"
    )
    if cv is not None:
        print(cv.table())
    if args.out:
        print(f"wrote {args.out}")
    return 0
