"""The ground truth the detectors are scored against (:mod:`vision.evaluate` scores them).

Labels file (:func:`load_labels`)
    The format of ``../shared/data/tennis-photos/labels.csv``: a header
    ``filename,width,height,xmin,ymin,xmax,ymax`` and one row per ball box in pixels
    (corner coordinates: ``xmin = 0`` is the left edge of the first column).  Rows whose
    box is impossible (``xmin >= xmax``, outside the image) are *damaged*: the photo is
    left out and the rows are listed (``strict=True`` makes them an error instead).  A
    malformed file (missing column, a field that is not a number) is always an error
    naming the line and the field.

Negatives (:func:`negative_crop`)
    For each photo, the largest axis-aligned ball-free crop -- the biggest of the four
    strips left of, right of, above and below all of its boxes, kept ``margin_px`` away
    from them and at least ``min_side_px`` on each side.  Photos known to show a ball
    that has no box (listed, with each image's sha256, in
    ``vision/data/unlabelled_balls.json``) give no negative.

Video ball-free stretches (:func:`load_ball_free`)
    Hand-marked frame ranges without a ball (``vision/data/video_ball_free.json`` for
    the shared video).
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import numpy.typing as npt

from vision._cv import cv2

__all__ = [
    "LABEL_COLUMNS",
    "Box",
    "LabelSet",
    "LabelledImage",
    "ball_free_crop",
    "box_iou",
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


def read_image(path: Path) -> npt.NDArray[np.uint8]:
    """A photo as a BGR uint8 array; a missing or undecodable file is an OSError naming it."""
    if not path.is_file():
        raise OSError(f"{path}: image named in the labels file does not exist")
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise OSError(f"{path}: OpenCV cannot decode this image")
    out: npt.NDArray[np.uint8] = image
    return out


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
