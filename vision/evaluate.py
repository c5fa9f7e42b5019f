"""Score a detector against labelled photos and against a video with hand-marked ball-free stretches.

The ground truth (labels file, ball-free crops, ball-free video stretches) is read by
:mod:`vision.labels`.

Photos (:func:`evaluate_photos`)
    Each photo is one trial; the detector reports one ball per frame, so a photo is a
    *hit* when the detection's box overlaps one of the photo's boxes with
    IoU >= 0.5.  Reported: detection rate (photos with any detection), recall at
    IoU >= 0.5 (hits / photos), and the median and 90th percentile of the centre error
    over the hits (distance between the detection's centre of gravity and the centre
    of the matched box; a pixel's centre of gravity index ``i`` is the continuous
    coordinate ``i + 0.5``).  Any detection in a photo's ball-free crop
    (:func:`vision.labels.negative_crop`) is a false positive; photos with a damaged
    label row are left out of the scores and the rows listed in the result.

Video (:func:`evaluate_video`)
    Fraction of frames with a detection, separately for the frames where the ball is
    in view and for the hand-marked ball-free stretches
    (:func:`vision.labels.load_ball_free`), where every detection is a false positive.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from vision.detection import Detection
from vision.detector import Detector
from vision.labels import (
    Box,
    LabelSet,
    box_iou,
    load_labels,
    negative_crop,
    read_image,
    unlabelled_ball_images,
)

__all__ = [
    "ImageOutcome",
    "PhotoEvaluation",
    "VideoEvaluation",
    "evaluate_photos",
    "evaluate_video",
]


@dataclass(frozen=True, slots=True)
class ImageOutcome:
    """What the detector did on one photo and on its ball-free crop."""

    filename: str
    found: bool
    hit: bool
    iou: float
    centre_error_px: float | None
    crop: tuple[int, int, int, int] | None
    crop_found: bool | None


@dataclass(frozen=True, slots=True)
class PhotoEvaluation:
    """Scores of one detector on a labels file (see the module notes)."""

    detector: str
    labels: str
    images: int
    detected: int
    hits: int
    negatives: int
    false_positives: int
    centre_errors_px: list[float]
    damaged: list[str]
    ms_per_image: float
    outcomes: list[ImageOutcome] = field(repr=False)

    @property
    def detection_rate(self) -> float:
        """Photos with any detection / photos."""
        return self.detected / self.images if self.images else 0.0

    @property
    def recall(self) -> float:
        """Photos whose detection matches a box with IoU >= 0.5 / photos."""
        return self.hits / self.images if self.images else 0.0

    @property
    def false_positive_rate(self) -> float:
        """Ball-free crops with a detection / crops."""
        return self.false_positives / self.negatives if self.negatives else 0.0

    @property
    def median_centre_error_px(self) -> float | None:
        """Median centre error over the hits, pixels."""
        return float(np.median(self.centre_errors_px)) if self.centre_errors_px else None

    @property
    def p90_centre_error_px(self) -> float | None:
        """90th percentile of the centre error over the hits, pixels."""
        return float(np.percentile(self.centre_errors_px, 90)) if self.centre_errors_px else None

    def summary(self) -> dict[str, Any]:
        """The scores as a JSON-ready mapping (no per-image detail)."""
        return {
            "detector": self.detector,
            "labels": self.labels,
            "images": self.images,
            "detected": self.detected,
            "detection_rate": self.detection_rate,
            "hits_iou50": self.hits,
            "recall_iou50": self.recall,
            "median_centre_error_px": self.median_centre_error_px,
            "p90_centre_error_px": self.p90_centre_error_px,
            "negatives": self.negatives,
            "false_positives": self.false_positives,
            "false_positive_rate": self.false_positive_rate,
            "ms_per_image": self.ms_per_image,
            "damaged_rows": self.damaged,
        }

    def to_dict(self) -> dict[str, Any]:
        """Scores plus one record per photo."""
        out = self.summary()
        out["outcomes"] = [asdict(o) for o in self.outcomes]
        return out

    def table(self) -> str:
        """The scores as a small text table."""

        def pct(x: float) -> str:
            return f"{100.0 * x:.1f} %"

        def px(x: float | None) -> str:
            return "-" if x is None else f"{x:.2f} px"

        rows = [
            ("detector", self.detector),
            ("photos scored", str(self.images)),
            ("detection rate", f"{pct(self.detection_rate)} ({self.detected})"),
            ("recall at IoU >= 0.5", f"{pct(self.recall)} ({self.hits})"),
            ("centre error, median", px(self.median_centre_error_px)),
            ("centre error, 90th percentile", px(self.p90_centre_error_px)),
            (
                "false positives on ball-free crops",
                f"{pct(self.false_positive_rate)} ({self.false_positives} of {self.negatives})",
            ),
            ("detector time per photo", f"{self.ms_per_image:.2f} ms"),
        ]
        width = max(len(r[0]) for r in rows)
        lines = [f"{k.ljust(width)}  {v}" for k, v in rows]
        for d in self.damaged:
            lines.append(f"left out (damaged label): {d}")
        return "\n".join(lines)


def evaluate_photos(
    detector: Detector,
    labels: str | Path | LabelSet,
    *,
    strict: bool = False,
    negatives: bool = True,
    margin_px: int = 4,
    min_side_px: int = 64,
    progress: bool = True,
) -> PhotoEvaluation:
    """Run ``detector`` on every labelled photo and on its ball-free crop.

    Parameters
    ----------
    detector : Detector
        Reset before every photo and every crop (the photos are unrelated).
    labels : str, Path or LabelSet
        The labels file (images beside it) or an already loaded set.
    strict : bool, keyword-only
        Damaged rows are an error instead of being left out.
    negatives : bool, keyword-only
        Also score the ball-free crops.
    margin_px, min_side_px : int, keyword-only
        Crop settings, see :func:`vision.labels.ball_free_crop`.
    progress : bool, keyword-only
        Show a progress bar on stderr.

    Returns
    -------
    PhotoEvaluation
        The scores and one outcome per photo.
    """
    ls = labels if isinstance(labels, LabelSet) else load_labels(labels, strict=strict)
    root = ls.path.parent
    skip_negative = unlabelled_ball_images()
    outcomes: list[ImageOutcome] = []
    errors: list[float] = []
    seconds = 0.0
    runs = 0
    for item in tqdm(ls.images, desc=f"{detector.name} photos", unit="photo", disable=not progress):
        path = root / item.filename
        image = read_image(path)
        if image.shape[1] != item.width or image.shape[0] != item.height:
            raise ValueError(
                f"{ls.path.name} line {item.lines[0]}: {item.filename} is "
                f"{image.shape[1]}x{image.shape[0]}, the labels say {item.width}x{item.height}"
            )
        detector.reset()
        t0 = time.perf_counter()
        det = detector.detect(image)
        seconds += time.perf_counter() - t0
        runs += 1
        hit, iou, err = _score(det, item.boxes)
        if hit and err is not None:
            errors.append(err)
        crop = None
        crop_found: bool | None = None
        if negatives:
            crop = negative_crop(
                item, path, unlabelled=skip_negative, margin_px=margin_px, min_side_px=min_side_px
            )
            if crop is not None:
                x0, y0, x1, y1 = crop
                detector.reset()
                crop_found = detector.detect(np.ascontiguousarray(image[y0:y1, x0:x1])).found
        outcomes.append(ImageOutcome(item.filename, det.found, hit, iou, err, crop, crop_found))
    detector.reset()
    return PhotoEvaluation(
        detector=detector.name,
        labels=str(ls.path),
        images=len(outcomes),
        detected=sum(o.found for o in outcomes),
        hits=sum(o.hit for o in outcomes),
        negatives=sum(o.crop_found is not None for o in outcomes),
        false_positives=sum(bool(o.crop_found) for o in outcomes),
        centre_errors_px=errors,
        damaged=list(ls.damaged),
        ms_per_image=1000.0 * seconds / runs if runs else 0.0,
        outcomes=outcomes,
    )


def _score(det: Detection, boxes: Sequence[Box]) -> tuple[bool, float, float | None]:
    """Hit (IoU >= 0.5 with some box), the best IoU, and the centre error to that box."""
    if not det.found or det.bbox is None or det.cx_px is None or det.cy_px is None:
        return False, 0.0, None
    b = det.bbox
    mine = (float(b.x), float(b.y), float(b.x + b.w), float(b.y + b.h))
    ious = [box_iou(mine, t) for t in boxes]
    k = int(np.argmax(ious))
    t = boxes[k]
    # A centre-of-gravity index i is the continuous coordinate i + 0.5.
    err = math.hypot(det.cx_px + 0.5 - (t[0] + t[2]) / 2.0, det.cy_px + 0.5 - (t[1] + t[3]) / 2.0)
    return ious[k] >= 0.5, float(ious[k]), float(err)


# -- video ---------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class VideoEvaluation:
    """Detections on a video, split into ball-in-view frames and ball-free stretches."""

    detector: str
    video: str
    frames: int
    in_view_frames: int
    in_view_detected: int
    ball_free_frames: int
    ball_free_detected: int
    stretches: list[dict[str, int]]
    found: list[bool] = field(repr=False)

    @property
    def detection_rate_in_view(self) -> float:
        """Frames with a detection / frames outside the ball-free stretches."""
        return self.in_view_detected / self.in_view_frames if self.in_view_frames else 0.0

    @property
    def false_positive_rate(self) -> float:
        """Frames with a detection / frames in the ball-free stretches."""
        return self.ball_free_detected / self.ball_free_frames if self.ball_free_frames else 0.0

    @property
    def detection_rate(self) -> float:
        """Frames with a detection / all frames."""
        return (self.in_view_detected + self.ball_free_detected) / self.frames if self.frames else 0.0

    def summary(self) -> dict[str, Any]:
        """JSON-ready scores."""
        return {
            "detector": self.detector,
            "video": self.video,
            "frames": self.frames,
            "detection_rate_all_frames": self.detection_rate,
            "in_view_frames": self.in_view_frames,
            "in_view_detected": self.in_view_detected,
            "detection_rate_in_view": self.detection_rate_in_view,
            "ball_free_frames": self.ball_free_frames,
            "ball_free_detected": self.ball_free_detected,
            "false_positive_rate_ball_free": self.false_positive_rate,
            "ball_free_stretches": self.stretches,
        }

    def table(self) -> str:
        """Scores as text."""
        lines = [
            f"detector                          {self.detector}",
            f"frames                            {self.frames}",
            f"detected, all frames              {100 * self.detection_rate:.1f} %",
            f"detected, ball in view            {100 * self.detection_rate_in_view:.1f} % "
            f"({self.in_view_detected} of {self.in_view_frames})",
            f"detected, ball-free stretches     {100 * self.false_positive_rate:.1f} % "
            f"({self.ball_free_detected} of {self.ball_free_frames})",
        ]
        for s in self.stretches:
            lines.append(f"  ball-free frames {s['first']}..{s['last']}: {s['detected']} detection(s)")
        return "\n".join(lines)


def evaluate_video(
    detector: Detector,
    frames: Callable[[], Any] | Any,
    ball_free: Sequence[tuple[int, int]],
    *,
    name: str = "",
    progress: bool = True,
) -> VideoEvaluation:
    """Run ``detector`` over a video's frames in order (tracking state kept between frames).

    Parameters
    ----------
    detector : Detector
        Reset once before the first frame.
    frames : iterable of Frame
        E.g. ``vision.open_source(path)``.
    ball_free : sequence of (int, int)
        Inclusive frame stretches without a ball.
    name : str, keyword-only
        The video's name for the report.
    progress : bool, keyword-only
        Show a progress bar on stderr.
    """
    detector.reset()
    total = len(frames) if hasattr(frames, "__len__") else None
    found: list[bool] = []
    for fr in tqdm(
        frames, total=total or None, desc=f"{detector.name} video", unit="frame", disable=not progress
    ):
        found.append(detector.detect(fr.image).found)
    detector.reset()
    n = len(found)
    free = np.zeros(n, dtype=bool)
    stretches = []
    for a, b in ball_free:
        if a >= n:
            raise ValueError(f"ball-free stretch [{a}, {b}] starts after the video's last frame {n - 1}")
        b = min(b, n - 1)
        free[a : b + 1] = True
        stretches.append({"first": a, "last": b, "frames": b - a + 1, "detected": int(sum(found[a : b + 1]))})
    f = np.array(found, dtype=bool)
    return VideoEvaluation(
        detector=detector.name,
        video=name,
        frames=n,
        in_view_frames=int((~free).sum()),
        in_view_detected=int((f & ~free).sum()),
        ball_free_frames=int(free.sum()),
        ball_free_detected=int((f & free).sum()),
        stretches=stretches,
        found=found,
    )
