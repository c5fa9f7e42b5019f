"""Score a detector against labelled photos and against a video with hand-marked ball-free stretches.

Photos (:func:`evaluate_photos`)
    A labels file in the format of ``../shared/data/tennis-photos/labels.csv``: a
    header ``filename,width,height,xmin,ymin,xmax,ymax`` and one row per ball box in
    pixels (corner coordinates: ``xmin = 0`` is the left edge of the first column).
    Each photo is one trial; the detector reports one ball per frame, so a photo is a
    *hit* when the detection's box overlaps one of the photo's boxes with
    IoU >= 0.5.  Reported: detection rate (photos with any detection), recall at
    IoU >= 0.5 (hits / photos), and the median and 90th percentile of the centre error
    over the hits (distance between the detection's centre of gravity and the centre
    of the matched box; a pixel's centre of gravity index ``i`` is the continuous
    coordinate ``i + 0.5``).

    Negatives: for each photo, the largest axis-aligned ball-free crop -- the biggest
    of the four strips left of, right of, above and below all of its boxes, kept
    ``margin_px`` away from them and at least ``min_side_px`` on each side.  Any
    detection in a crop is a false positive.  Photos known to show a ball that has no
    box (listed, with each image's sha256, in ``vision/data/unlabelled_balls.json``)
    give no negative.

    Rows whose box is impossible (``xmin >= xmax``, outside the image) are *damaged*:
    the photo is left out of the scores and the rows are listed in the result
    (``strict=True`` makes them an error instead).  A malformed file (missing column,
    a field that is not a number) is always an error naming the line and the field.

Video (:func:`evaluate_video`)
    Fraction of frames with a detection, separately for the frames where the ball is
    in view and for the hand-marked ball-free stretches (``vision/data/video_ball_free.json``
    for the shared video), where every detection is a false positive.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from tqdm import tqdm

from vision._cv import cv2
from vision.detection import Detection
from vision.detector import Detector

__all__ = [
    "LABEL_COLUMNS",
    "ImageOutcome",
    "LabelSet",
    "LabelledImage",
    "PhotoEvaluation",
    "VideoEvaluation",
    "ball_free_crop",
    "evaluate_photos",
    "evaluate_video",
    "load_ball_free",
    "load_labels",
    "negative_crop",
    "read_image",
    "unlabelled_ball_images",
]

#: Columns a labels file must have.
LABEL_COLUMNS: tuple[str, ...] = ("filename", "width", "height", "xmin", "ymin", "xmax", "ymax")

#: A box may reach this many pixels past the image border (rounding in labelling tools).
_BORDER_SLACK_PX = 1.0

Box = tuple[float, float, float, float]  # xmin, ymin, xmax, ymax in corner coordinates


@dataclass(frozen=True, slots=True)
class LabelledImage:
    """One photo and its ball boxes.

    Parameters
    ----------
    filename : str
        File name relative to the labels file's folder.
    width, height : int
        Image size the boxes refer to, pixels.
    boxes : tuple of tuple of float
        ``(xmin, ymin, xmax, ymax)`` per ball, corner coordinates in pixels.
    lines : tuple of int
        Line numbers of the rows in the labels file.
    """

    filename: str
    width: int
    height: int
    boxes: tuple[Box, ...]
    lines: tuple[int, ...]


@dataclass(frozen=True, slots=True)
class LabelSet:
    """The usable photos of a labels file and the damaged rows that were left out."""

    path: Path
    images: list[LabelledImage]
    damaged: list[str]


def _number(text: str, *, path: Path, line: int, column: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{path} line {line}: {column} must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"{path} line {line}: {column} must be finite, got {text!r}")
    return value


def load_labels(path: str | Path, *, strict: bool = False) -> LabelSet:
    """Read a labels file (see the module notes for the format and the checks).

    Parameters
    ----------
    path : str or Path
        The CSV file; image file names are relative to its folder.
    strict : bool, keyword-only
        Raise on a damaged row instead of leaving its photo out.

    Returns
    -------
    LabelSet
        Photos in file order, each with all of its boxes.

    Raises
    ------
    OSError
        When the file cannot be read.
    ValueError
        For a missing column, a non-numeric field, an empty file, or (``strict``) a
        damaged box; the message names the file, the line and the field.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{p}: not a UTF-8 text file ({exc.reason})") from None
    reader = csv.DictReader(text.splitlines())
    missing = [c for c in LABEL_COLUMNS if c not in (reader.fieldnames or [])]
    if missing:
        raise ValueError(
            f"{p} line 1: missing column(s) {', '.join(missing)}; need {','.join(LABEL_COLUMNS)}"
        )
    order: list[str] = []
    rows: dict[str, list[tuple[int, int, int, Box]]] = {}
    damaged: list[str] = []
    bad_files: set[str] = set()
    for i, row in enumerate(reader, start=2):
        name = (row.get("filename") or "").strip()
        if not name:
            raise ValueError(f"{p} line {i}: filename is empty")
        vals = {c: _number(row.get(c) or "", path=p, line=i, column=c) for c in LABEL_COLUMNS[1:]}
        w, h = vals["width"], vals["height"]
        if w <= 0 or h <= 0 or w != int(w) or h != int(h):
            raise ValueError(f"{p} line {i}: width and height must be positive integers, got {w}, {h}")
        box = (vals["xmin"], vals["ymin"], vals["xmax"], vals["ymax"])
        problem = _box_problem(box, w, h)
        if problem:
            msg = f"{p.name} line {i}: {name}: {problem}"
            if strict:
                raise ValueError(msg)
            damaged.append(msg)
            bad_files.add(name)
        if name not in rows:
            order.append(name)
            rows[name] = []
        rows[name].append((i, int(w), int(h), box))
    if not order:
        raise ValueError(f"{p}: no label rows after the header")
    images = []
    for name in order:
        if name in bad_files:
            continue
        entries = rows[name]
        sizes = {(e[1], e[2]) for e in entries}
        if len(sizes) > 1:
            where = ", ".join(str(e[0]) for e in entries)
            msg = f"{p.name} lines {where}: {name}: rows disagree on the image size"
            if strict:
                raise ValueError(msg)
            damaged.append(msg)
            continue
        w, h = sizes.pop()
        images.append(LabelledImage(name, w, h, tuple(e[3] for e in entries), tuple(e[0] for e in entries)))
    return LabelSet(p, images, damaged)


def _box_problem(box: Box, width: float, height: float) -> str:
    x0, y0, x1, y1 = box
    if x0 >= x1:
        return f"xmin {x0} is not less than xmax {x1}"
    if y0 >= y1:
        return f"ymin {y0} is not less than ymax {y1}"
    s = _BORDER_SLACK_PX
    if x0 < -s or y0 < -s or x1 > width + s or y1 > height + s:
        return f"box ({x0}, {y0}, {x1}, {y1}) lies outside the {int(width)}x{int(height)} image"
    return ""


def box_iou(a: Box, b: Box) -> float:
    """Intersection over union of two ``(xmin, ymin, xmax, ymax)`` boxes."""
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


def ball_free_crop(
    width: int, height: int, boxes: Sequence[Box], *, margin_px: int = 4, min_side_px: int = 64
) -> tuple[int, int, int, int] | None:
    """The largest of the four strips beside all ``boxes``: ``(x0, y0, x1, y1)``, or None.

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    boxes : sequence of tuple of float
        Ball boxes ``(xmin, ymin, xmax, ymax)``.
    margin_px : int, keyword-only
        Gap kept between the crop and every box (labels are drawn by hand).
    min_side_px : int, keyword-only
        Least width and height of a crop.
    """
    x0 = min(b[0] for b in boxes)
    y0 = min(b[1] for b in boxes)
    x1 = max(b[2] for b in boxes)
    y1 = max(b[3] for b in boxes)
    strips = [
        (0, 0, math.floor(x0) - margin_px, height),
        (math.ceil(x1) + margin_px, 0, width, height),
        (0, 0, width, math.floor(y0) - margin_px),
        (0, math.ceil(y1) + margin_px, width, height),
    ]
    ok = [s for s in strips if s[2] - s[0] >= min_side_px and s[3] - s[1] >= min_side_px]
    if not ok:
        return None
    return max(ok, key=lambda s: (s[2] - s[0]) * (s[3] - s[1]))


def unlabelled_ball_images() -> dict[str, str]:
    """Photos known to show a ball without a box: file name -> sha256 of the image file."""
    text = resources.files("vision").joinpath("data/unlabelled_balls.json").read_text(encoding="utf-8")
    return {e["filename"]: e["sha256"] for e in json.loads(text)["images"]}


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def negative_crop(
    item: LabelledImage,
    path: Path,
    *,
    unlabelled: Mapping[str, str],
    margin_px: int = 4,
    min_side_px: int = 64,
) -> tuple[int, int, int, int] | None:
    """The ball-free crop that is a photo's negative (:func:`ball_free_crop`), or None.

    None also for a photo listed in ``unlabelled`` (:func:`unlabelled_ball_images`) with
    the same sha256: it shows a ball without a box.  Only listed photos are hashed.
    """
    if item.filename in unlabelled and unlabelled[item.filename] == _sha256(path):
        return None
    return ball_free_crop(item.width, item.height, item.boxes, margin_px=margin_px, min_side_px=min_side_px)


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


def read_image(path: Path) -> npt.NDArray[np.uint8]:
    """A photo as a BGR uint8 array; a missing or undecodable file is an OSError naming it."""
    if not path.is_file():
        raise OSError(f"{path}: image named in the labels file does not exist")
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise OSError(f"{path}: OpenCV cannot decode this image")
    out: npt.NDArray[np.uint8] = image
    return out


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
        Crop settings, see :func:`ball_free_crop`.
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


def load_ball_free(path: str | Path | None = None) -> list[tuple[int, int]]:
    """Ball-free frame stretches ``[(first, last), ...]`` (inclusive) from a JSON file.

    Without ``path``, the hand-marked stretches of the shared video
    (``vision/data/video_ball_free.json``).  The file holds ``{"ball_free": [[a, b], ...]}``.
    """
    if path is None:
        text = resources.files("vision").joinpath("data/video_ball_free.json").read_text(encoding="utf-8")
        where = "vision/data/video_ball_free.json"
    else:
        text = Path(path).read_text(encoding="utf-8")
        where = str(path)
    try:
        data = json.loads(text)
        spans = [(int(a), int(b)) for a, b in data["ball_free"]]
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        raise ValueError(f'{where}: need {{"ball_free": [[first, last], ...]}} ({exc})') from None
    for a, b in spans:
        if a < 0 or b < a:
            raise ValueError(f"{where}: ball_free stretch [{a}, {b}] must have 0 <= first <= last")
    return spans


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
