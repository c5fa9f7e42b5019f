"""Cross-validated photo scores of the PaperDetector's ball model (issue 3).

    .venv/bin/python benchmarks/vision_cv.py [LABELS.csv] [--folds 5] [--seeds 4] [--json]

The paper pipeline's stages run once over the shared tennis photos and their ball-free
crops (:func:`vision.training.collect_candidates`); then, for each of ``--seeds``
random ``--folds``-fold splits, the whole fitting procedure -- standardisation, the
logistic fit and the threshold choice (highest recall with at most 5 % false
positives on the training crops) -- sees the training folds only and is scored on the
held-out fold (:func:`vision.crossval.cross_validate_ball_model`).  The mean held-out
recall and false-positive rate are what a new set of photos of the same kind should
show; the shipped model's score on all photos, through the real detectors, is printed
beside them.  ``--ablate`` also reports the procedure with one feature at a time left
out (held at a constant), to show what each measure contributes.  Not a speed
benchmark: it lives here because it is a measurement run by a command, not a test.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

# benchmarks/vision.py sits beside this file: drop this folder from the import path so
# that ``import vision`` finds the package, not that script.
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]

from vision import FastDetector, PaperDetector  # noqa: E402
from vision.crossval import cross_validate_ball_model  # noqa: E402
from vision.evaluate import evaluate_photos  # noqa: E402
from vision.evidence import FEATURES  # noqa: E402
from vision.labels import load_labels  # noqa: E402
from vision.training import collect_candidates  # noqa: E402

DEFAULT_LABELS = Path(__file__).resolve().parents[1].parent / "shared" / "data/tennis-photos/labels.csv"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("labels", nargs="?", type=Path, default=DEFAULT_LABELS)
    ap.add_argument("--folds", type=int, default=5)
    ap.add_argument("--seeds", type=int, default=4, help="number of random splits")
    ap.add_argument("--ablate", action="store_true", help="also leave out one feature at a time")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    if not args.labels.is_file():
        print(f"{args.labels}: no such labels file (the shared photos live in ../shared)", file=sys.stderr)
        return 2
    ls = load_labels(args.labels)
    table = collect_candidates(ls, progress=not args.json)
    cv = cross_validate_ball_model(table, folds=args.folds, repeats=args.seeds)
    paper = evaluate_photos(PaperDetector(), ls, progress=False)
    fast = evaluate_photos(FastDetector(), ls, progress=False)
    ablation: dict[str, tuple[float, float]] = {}
    if args.ablate:
        for k, name in enumerate(FEATURES):
            held = table.features.copy()
            held[:, k] = 0.0
            c = cross_validate_ball_model(
                dataclasses.replace(table, features=held), folds=args.folds, repeats=args.seeds
            )
            ablation[name] = (c.mean_test_recall, c.mean_test_false_positive_rate)
    if args.json:
        print(
            json.dumps(
                {
                    "folds": args.folds,
                    "seeds": args.seeds,
                    "photos": table.photos,
                    "candidates": len(table.features),
                    "mean_held_out_recall_iou50": cv.mean_test_recall,
                    "mean_held_out_false_positive_rate": cv.mean_test_false_positive_rate,
                    "folds_detail": [
                        {
                            "min_log_odds": f.min_log_odds,
                            "test_recall": f.test_recall,
                            "test_false_positive_rate": f.test_false_positive_rate,
                        }
                        for f in cv.folds
                    ],
                    "shipped_paper_all_photos": paper.summary(),
                    "shipped_fast_all_photos": fast.summary(),
                    "ablation": {
                        k: {"recall": r, "false_positive_rate": f} for k, (r, f) in ablation.items()
                    },
                }
            )
        )
        return 0
    print(cv.table())
    print(
        f"\n{args.folds}-fold cross-validation, {args.seeds} split(s), {table.photos} photos, "
        f"{len(table.features)} candidates: mean held-out recall at IoU >= 0.5 "
        f"{100 * cv.mean_test_recall:.1f} %, false positives {100 * cv.mean_test_false_positive_rate:.1f} %"
    )
    for res in (paper, fast):
        print(
            f"shipped model, {res.detector} detector, all {res.images} photos: "
            f"recall {100 * res.recall:.1f} %, "
            f"false positives {100 * res.false_positive_rate:.1f} %"
        )
    for name, (r, f) in ablation.items():
        print(f"without {name:<22} held-out recall {100 * r:5.1f} %, false positives {100 * f:4.1f} %")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
