"""``fuzzytrack detect``: find the ball in every frame of a camera, video, image or folder."""

from __future__ import annotations

import argparse
from typing import Any

from fuzzytrack.cli._options import DETECTOR_CHOICES

VIDEO_SUFFIXES = (".mp4", ".avi", ".mkv", ".mov")


def register(sub: Any) -> None:
    """Add the ``detect`` subcommand."""
    p = sub.add_parser(
        "detect",
        help="detect the ball in each frame of a camera, video, image or folder",
        description=(
            "Run a ball detector on every frame of SOURCE (a camera index such as 0, a video "
            "file, an image file or a folder of images). Prints one line per frame, or with "
            "--json one JSON object per frame. --annotate writes the frames with the detection "
            "drawn: a video when OUT ends in .mp4/.avi/.mkv/.mov, one image when SOURCE is one "
            "image and OUT ends in an image suffix, otherwise a folder of PNG files."
        ),
    )
    p.add_argument("source", metavar="SOURCE", help="camera index, video, image or folder")
    p.add_argument(
        "--detector",
        choices=DETECTOR_CHOICES,
        default="paper",
        help="paper: the paper's pipeline; fast: the tracker; hsv: the tutorial baseline (default paper)",
    )
    p.add_argument(
        "--ball-model", metavar="JSON", help="ball model from `fuzzytrack vision-fit` (default: shipped)"
    )
    p.add_argument("--json", action="store_true", help="one JSON object per frame on stdout")
    p.add_argument("--annotate", metavar="OUT", help="write annotated frames (video, image or folder)")
    p.add_argument("--max-frames", type=_positive_int, metavar="N", help="stop after N frames")
    p.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=run)


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def run(args: argparse.Namespace) -> int:
    """Handle ``fuzzytrack detect``."""
    import json
    import sys
    from pathlib import Path

    import cv2
    from tqdm import tqdm

    from vision import make_detector, open_source
    from vision.annotate import annotate
    from vision.sources import IMAGE_EXTENSIONS

    # The detector (and its ball model file) first: a bad setting fails before a camera opens.
    detector = make_detector(args.detector, ball_model=args.ball_model)
    source = open_source(args.source)
    writer: Any = None
    out_dir: Path | None = None
    out_file: Path | None = None
    if args.annotate:
        out = Path(args.annotate)
        if out.suffix.lower() in VIDEO_SUFFIXES:
            out_file = out
        elif source.kind == "image" and out.suffix.lower() in IMAGE_EXTENSIONS:
            out_file = out
        else:
            out_dir = out
            out_dir.mkdir(parents=True, exist_ok=True)
        if out_file is not None and not out_file.parent.is_dir():
            raise OSError(f"{out_file.parent}: folder for --annotate does not exist")
    total = source.frame_count
    if args.max_frames is not None:
        total = min(total, args.max_frames) if total else args.max_frames
    frames = found = 0
    show_bar = not args.quiet and (total is None or total > 1)
    with source:
        bar = tqdm(
            total=total, desc=f"detect ({args.detector})", unit="frame", disable=not show_bar, file=sys.stderr
        )
        for fr in source:
            if args.max_frames is not None and frames >= args.max_frames:
                break
            det = detector.detect(fr.image)
            frames += 1
            found += det.found
            record = {"frame": fr.index, "source": fr.source, **det.to_dict()}
            if args.json:
                print(json.dumps(record), flush=True)
            elif det.found:
                print(
                    f"frame {fr.index} {fr.source}: ball at ({det.cx_px:.1f}, {det.cy_px:.1f}) px, "
                    f"radius {det.radius_px:.1f}, box {det.box_size_px:.0f} px, "
                    f"x_offset {det.x_offset_px:+.1f} px"
                )
            else:
                print(f"frame {fr.index} {fr.source}: no ball")
            if args.annotate:
                drawn = annotate(fr.image, det, label=f"#{fr.index}")
                if out_dir is not None:
                    stem = (
                        Path(fr.source).stem
                        if source.kind in ("image", "folder")
                        else f"frame_{fr.index:06d}"
                    )
                    _write(out_dir / f"{stem}.png", drawn)
                elif out_file is not None and out_file.suffix.lower() in VIDEO_SUFFIXES:
                    if writer is None:
                        h, w = drawn.shape[:2]
                        fps = 30.0 if source.kind == "camera" else _fps(args.source)
                        fourcc = cv2.VideoWriter.fourcc(
                            *("mp4v" if out_file.suffix.lower() != ".avi" else "MJPG")
                        )
                        writer = cv2.VideoWriter(str(out_file), fourcc, fps, (w, h))
                        if not writer.isOpened():
                            raise OSError(f"{out_file}: OpenCV cannot write a video here")
                    writer.write(drawn)
                elif out_file is not None:
                    _write(out_file, drawn)
            bar.update(1)
        bar.close()
    if writer is not None:
        writer.release()
    if not args.json:
        print(f"{frames} frame(s), ball found in {found}", file=sys.stderr)
    if args.annotate:
        # On stderr: stdout holds one record per frame (JSON Lines with --json).
        print(f"wrote {out_dir if out_dir is not None else out_file}", file=sys.stderr)
    return 0


def _fps(path: str) -> float:
    import cv2

    cap = cv2.VideoCapture(path)
    fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
    cap.release()
    return fps if fps > 0 else 30.0


def _write(path: Any, image: Any) -> None:
    import cv2

    if not cv2.imwrite(str(path), image):
        raise OSError(f"{path}: cannot write the annotated image")
