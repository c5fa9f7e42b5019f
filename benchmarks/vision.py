"""Detector speed on the shared webcam video, against the HSV tutorial recipe in the same run.

    .venv/bin/python benchmarks/vision.py [--video FILE] [--frames N] [--json]

Single-threaded (``cv2.setNumThreads(1)``), decoding outside the timing.  Each frame is
decoded and then given to every detector in turn (the order rotating from frame to frame
so that none is always first after the decode): all detectors see the same frames under
the same moment's machine load -- this shared machine's speed drifts by 20 % over
seconds -- and find the frame warm in the cache, as the tracking loop finds the frame
the camera just delivered.  ``--chunk N`` lets each detector run N consecutive frames
before the next takes over; ``--chunk 0`` plays the whole video per detector.  Both are
for exploring the measurement, not for the targets: chunks of many frames no longer fit
in the cache, which flatters a detector that reads only a window of each frame (the fast
tracker) against one that reads all of it; whole plays let the load drift between
detectors.

The fast tracker keeps its state from frame to frame as it would in the tracking loop.
The video is played ``--rounds`` times (detectors reset at the start of each, so every
round repeats the same work) and each frame's time is the least over the rounds: on a
shared machine that drops the moments when another process had the core.  Prints, per
detector, the median and 90th percentile of those milliseconds per frame, the fraction
of frames with a detection, and the ratio baseline median / detector median (how many
times faster than the baseline).

Targets from issue 3: PaperDetector no slower than the baseline (ratio >= 1),
FastDetector at least 4x faster (ratio >= 4).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

# This file is named after the package it measures: drop its own folder from the import
# path so that ``import vision`` finds the package, not this script.
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from vision import FastDetector, HsvDetector, PaperDetector, open_source  # noqa: E402
from vision.detector import Detector  # noqa: E402

DEFAULT_VIDEO = Path(__file__).resolve().parents[1].parent / "shared" / "data/video/green-ball-640x480.mp4"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--video", type=Path, default=DEFAULT_VIDEO, help="video (default: the shared one)")
    ap.add_argument("--frames", type=int, default=0, help="use the first N frames (default: all)")
    ap.add_argument(
        "--rounds", type=int, default=3, help="plays of the video; least time per frame (default 3)"
    )
    ap.add_argument(
        "--chunk",
        type=int,
        default=1,
        metavar="N",
        help="frames each detector runs before the next takes over (default 1: every frame to "
        "every detector in turn; 0: whole plays; see the notes)",
    )
    ap.add_argument("--json", action="store_true", help="print the results as one JSON object")
    args = ap.parse_args(argv)
    if not args.video.is_file():
        print(f"benchmarks/vision.py: {args.video}: no such video (pass --video)", file=sys.stderr)
        return 1
    cv2.setNumThreads(1)
    if args.rounds < 1:
        print("benchmarks/vision.py: --rounds must be at least 1", file=sys.stderr)
        return 2
    if args.chunk < 0:
        print("benchmarks/vision.py: --chunk must be 0 (whole plays) or more", file=sys.stderr)
        return 2
    detectors: list[Detector] = [HsvDetector(), PaperDetector(), FastDetector()]
    rounds: dict[str, list[list[float]]] = {d.name: [] for d in detectors}
    found: dict[str, int] = {d.name: 0 for d in detectors}
    n = 0

    def run(d: Detector, images: list[np.ndarray], first_round: bool) -> None:
        for image in images:
            t0 = time.perf_counter()
            det = d.detect(image)
            rounds[d.name][-1].append(time.perf_counter() - t0)
            if first_round:
                found[d.name] += det.found

    for rnd in range(args.rounds):
        for d in detectors:
            d.reset()
            rounds[d.name].append([])
        if args.chunk == 0:  # whole plays, one detector after the other
            k = rnd % len(detectors)
            for d in detectors[k:] + detectors[:k]:
                n = 0
                for fr in open_source(args.video):
                    if args.frames and n >= args.frames:
                        break
                    run(d, [fr.image], rnd == 0)
                    n += 1
            continue
        n, chunk, index = 0, [], 0
        for fr in open_source(args.video):
            if args.frames and n >= args.frames:
                break
            chunk.append(fr.image)
            n += 1
            if len(chunk) == args.chunk:
                k = (index + rnd) % len(detectors)
                for d in detectors[k:] + detectors[:k]:
                    run(d, chunk, rnd == 0)
                chunk, index = [], index + 1
        if chunk:
            k = (index + rnd) % len(detectors)
            for d in detectors[k:] + detectors[:k]:
                run(d, chunk, rnd == 0)
    times = {name: np.min(np.array(r), axis=0) for name, r in rounds.items()}
    base = float(np.median(times["hsv"]))
    results = {}
    for d in detectors:
        t = np.array(times[d.name]) * 1000.0
        results[d.name] = {
            "median_ms": float(np.median(t)),
            "p90_ms": float(np.percentile(t, 90)),
            "detected_fraction": found[d.name] / n,
            "speedup_vs_hsv": base * 1000.0 / float(np.median(t)),
        }
    if args.json:
        out = {
            "video": str(args.video),
            "frames": n,
            "rounds": args.rounds,
            "chunk": args.chunk,
            "threads": 1,
            "detectors": results,
        }
        print(json.dumps(out))
        return 0
    print(
        f"{args.video.name}: {n} frames x {args.rounds} rounds (least time per frame), "
        f"chunks of {args.chunk or 'all'} frames, cv2.setNumThreads(1), decoding excluded"
    )
    print(f"{'detector':10} {'median ms':>10} {'p90 ms':>8} {'detected':>9} {'x faster than hsv':>18}")
    for name, r in results.items():
        print(
            f"{name:10} {r['median_ms']:10.3f} {r['p90_ms']:8.3f} {100 * r['detected_fraction']:8.1f}% "
            f"{r['speedup_vs_hsv']:18.2f}"
        )
    paper, fast = results["paper"]["speedup_vs_hsv"], results["fast"]["speedup_vs_hsv"]
    print(f"target paper >= 1.0x: {'met' if paper >= 1.0 else 'NOT met'} ({paper:.2f}x)")
    print(f"target fast  >= 4.0x: {'met' if fast >= 4.0 else 'NOT met'} ({fast:.2f}x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
