"""``fuzzytrack vision-eval``: score ball detectors on labelled photos or on a video."""

from __future__ import annotations

import argparse
from typing import Any

from fuzzytrack.cli._options import DETECTOR_CHOICES


def register(sub: Any) -> None:
    """Add the ``vision-eval`` subcommand."""
    p = sub.add_parser(
        "vision-eval",
        help="score ball detectors on labelled photos (labels.csv) or on a video",
        description=(
            "With a labels file (columns filename,width,height,xmin,ymin,xmax,ymax; images beside "
            "it): detection rate, recall at IoU >= 0.5, median and 90th-percentile centre error, "
            "and false positives on the largest ball-free crop of each photo. With a video: the "
            "fraction of frames with a detection, inside and outside the ball-free stretches "
            "(--ball-free; the shared video's hand-marked stretches are built in)."
        ),
    )
    p.add_argument("data", metavar="LABELS.csv|VIDEO", help="labels file or video")
    p.add_argument(
        "--detector",
        choices=DETECTOR_CHOICES,
        action="append",
        help="detector to score; repeat for several (default: paper)",
    )
    p.add_argument(
        "--ball-free", metavar="JSON", help='ball-free stretches {"ball_free": [[first, last], ...]}'
    )
    p.add_argument("--strict", action="store_true", help="a damaged label row is an error, not left out")
    p.add_argument(
        "--ball-model", metavar="JSON", help="ball model from `fuzzytrack vision-fit` (default: shipped)"
    )
    p.add_argument("--json", action="store_true", help="one JSON object per detector on stdout")
    p.add_argument("--per-image", action="store_true", help="with --json: include one record per photo")
    p.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Handle ``fuzzytrack vision-eval``."""
    import json
    from pathlib import Path

    from fuzzytrack.cli import CliError
    from vision import make_detector, open_source
    from vision.evaluate import evaluate_photos, evaluate_video
    from vision.evidence import BallModel
    from vision.labels import load_ball_free, load_labels

    names = args.detector or ["paper"]
    data = Path(args.data)
    if not data.exists():
        raise OSError(f"{data}: no such file")
    # Read once, shared by every detector scored.
    model = BallModel.load(args.ball_model) if args.ball_model else None
    if data.suffix.lower() == ".csv":
        if args.ball_free:
            raise CliError("--ball-free applies to a video, not to a labels file", code=2)
        labels = load_labels(data, strict=args.strict)
        for name in names:
            res = evaluate_photos(make_detector(name, ball_model=model), labels, progress=not args.quiet)
            if args.json:
                print(json.dumps(res.to_dict() if args.per_image else res.summary()))
            else:
                print(res.table())
                print()
        return 0
    if args.ball_free:
        spans = load_ball_free(args.ball_free)
    elif data.name == "green-ball-640x480.mp4":
        spans = load_ball_free()
    else:
        spans = []
    for name in names:
        with open_source(data) as src:
            vres = evaluate_video(
                make_detector(name, ball_model=model),
                src,
                spans,
                name=str(data),
                progress=not args.quiet,
            )
        if args.json:
            print(json.dumps(vres.summary()))
        else:
            print(vres.table())
            print()
    return 0
