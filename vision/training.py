"""Fit the ball model (:mod:`vision.evidence`) on a labelled photo set.

1. :func:`collect_candidates` runs the paper pipeline's stages 1-6 on every photo and
   on its ball-free crop (the negatives of :func:`vision.evaluate.evaluate_photos`)
   and keeps every candidate the circle check weighs (radius in range, at least half
   of its disk in the frame), with its features and whether its box -- grown over the
   shaded side as the detector would grow it -- overlaps a labelled box with IoU >= 0.5.
2. :func:`fit_ball_model` standardises the features, fits an L2-penalised logistic
   regression (:func:`vision.evidence.fit_logistic`) and picks the detection threshold
   on the same photos, the way the detector decides: in each photo the candidate with
   the highest log-odds is the detection when it reaches the threshold; the threshold
   is the lowest that keeps the crops' false positives within ``max_false_positives``
   (the highest recall with that budget).

:func:`vision.crossval.cross_validate_ball_model` repeats step 2 on training folds
and scores held-out folds: the honest estimate for photos the model has not seen.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import hashlib
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from tqdm import tqdm

from vision.box import grown_box
from vision.circle import CircleCandidate
from vision.evidence import FEATURES, LIMITED, UNWEIGHTED, BallModel, fit_logistic
from vision.labels import (
    LabelSet,
    box_iou,
    load_labels,
    negative_crop,
    read_image,
    unlabelled_ball_images,
)
from vision.paper import run_stages
from vision.params import PaperParams

__all__ = [
    "CandidateTable",
    "ThresholdChoice",
    "choose_threshold",
    "collect_candidates",
    "fit_ball_model",
    "neutral_model",
    "photo_outcomes",
]

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]


def neutral_model() -> BallModel:
    """A model that gives every candidate log-odds 0: for collecting features before a fit."""
    k = len(FEATURES)
    return BallModel(
        FEATURES,
        np.zeros(k),
        np.ones(k),
        np.full(k, -np.inf),
        np.full(k, np.inf),
        np.zeros(k + 1),
        0.0,
        np.full(k, -np.inf),
        np.full(k, np.inf),
        {"about": "neutral: every candidate has log-odds 0"},
    )


@dataclass(frozen=True, slots=True)
class CandidateTable:
    """Every weighed candidate of a labelled photo set (see the module notes).

    Parameters
    ----------
    labels : LabelSet
        The photos.
    features : ndarray, shape (N, K)
        One row of :data:`vision.evidence.FEATURES` per candidate.
    photo : ndarray, shape (N,), int64
        Index into ``labels.images`` of the photo the candidate came from.
    in_crop : ndarray, shape (N,), bool
        True for a candidate of the photo's ball-free crop.
    ball : ndarray, shape (N,), bool
        True for a candidate of a photo whose box hits a labelled box (IoU >= 0.5).
    has_crop : ndarray, shape (P,), bool
        Whether each photo has a ball-free crop (a negative).
    sha256 : str
        Of the labels file.
    """

    labels: LabelSet
    features: F64
    photo: I64
    in_crop: npt.NDArray[np.bool_]
    ball: npt.NDArray[np.bool_]
    has_crop: npt.NDArray[np.bool_]
    sha256: str

    @property
    def photos(self) -> int:
        """Number of photos."""
        return len(self.labels.images)


def _weighed(cands: Sequence[CircleCandidate]) -> list[CircleCandidate]:
    return [c for c in cands if math.isfinite(c.log_odds)]


def collect_candidates(
    labels: str | Path | LabelSet,
    *,
    params: PaperParams | None = None,
    margin_px: int = 4,
    min_side_px: int = 64,
    progress: bool = True,
) -> CandidateTable:
    """Run stages 1-6 on every photo and ball-free crop and tabulate the weighed candidates.

    Parameters
    ----------
    labels : str, Path or LabelSet
        A labels file as for :func:`vision.evaluate.evaluate_photos`.
    params : PaperParams, keyword-only
        Pipeline settings (their ``model`` is replaced by :func:`neutral_model`).
    margin_px, min_side_px : int, keyword-only
        Crop settings, as in :func:`vision.labels.negative_crop`.
    progress : bool, keyword-only
        Show a progress bar on stderr.

    Returns
    -------
    CandidateTable
    """
    ls = labels if isinstance(labels, LabelSet) else load_labels(labels)
    base = params if params is not None else PaperParams()
    # Boxes are grown here, candidate by candidate, as the detector grows its chosen one.
    p = dataclasses.replace(base, model=neutral_model(), min_log_odds=None, grow_emphasis=0.0)
    skip = unlabelled_ball_images()
    root = ls.path.parent
    feats: list[F64] = []
    photo: list[int] = []
    in_crop: list[bool] = []
    ball: list[bool] = []
    has_crop: list[bool] = []
    for i, item in enumerate(tqdm(ls.images, desc="candidates", unit="photo", disable=not progress)):
        path = root / item.filename
        image = read_image(path)
        h, w = image.shape[:2]
        if (w, h) != (item.width, item.height):
            raise ValueError(
                f"{ls.path.name} line {item.lines[0]}: {item.filename} is {w}x{h}, "
                f"the labels say {item.width}x{item.height}"
            )
        for c in _weighed(run_stages(image, p, frame_size=(w, h)).candidates):
            bx, by, bw, bh = grown_box(image, c, params=base)
            iou = max(box_iou((bx, by, bx + bw, by + bh), t) for t in item.boxes)
            feats.append(c.features())
            photo.append(i)
            in_crop.append(False)
            ball.append(iou >= 0.5)
        crop = negative_crop(item, path, unlabelled=skip, margin_px=margin_px, min_side_px=min_side_px)
        has_crop.append(crop is not None)
        if crop is not None:
            x0, y0, x1, y1 = crop
            sub = np.ascontiguousarray(image[y0:y1, x0:x1])
            for c in _weighed(run_stages(sub, p, frame_size=(x1 - x0, y1 - y0)).candidates):
                feats.append(c.features())
                photo.append(i)
                in_crop.append(True)
                ball.append(False)
    return CandidateTable(
        labels=ls,
        features=np.array(feats, dtype=np.float64).reshape(-1, len(FEATURES)),
        photo=np.array(photo, dtype=np.int64),
        in_crop=np.array(in_crop, dtype=bool),
        ball=np.array(ball, dtype=bool),
        has_crop=np.array(has_crop, dtype=bool),
        sha256=hashlib.sha256(ls.path.read_bytes()).hexdigest(),
    )


@dataclass(frozen=True, slots=True)
class ThresholdChoice:
    """A detection threshold and what it scores on the photos it was chosen on.

    Parameters
    ----------
    min_log_odds : float
        The threshold.
    hits, photos : int
        Photos whose best candidate is a ball and reaches the threshold; photos.
    false_positives, negatives : int
        Crops with a candidate at or above the threshold; crops.
    """

    min_log_odds: float
    hits: int
    photos: int
    false_positives: int
    negatives: int

    @property
    def recall(self) -> float:
        """Hits / photos."""
        return self.hits / self.photos if self.photos else 0.0

    @property
    def false_positive_rate(self) -> float:
        """False positives / crops."""
        return self.false_positives / self.negatives if self.negatives else 0.0


def photo_outcomes(
    table: CandidateTable, log_odds: F64, photos: I64
) -> tuple[F64, npt.NDArray[np.bool_], F64]:
    """Per photo in ``photos``: the best candidate's log-odds, whether it is a ball, and the crop's best.

    A photo without a candidate has best ``-inf``; a photo without a crop has crop best
    NaN (it is no negative).
    """
    best = np.full(len(photos), -np.inf)
    hit = np.zeros(len(photos), dtype=bool)
    crop = np.where(table.has_crop[photos], -np.inf, np.nan)
    where = {int(p): j for j, p in enumerate(photos)}
    for n in range(len(log_odds)):
        j = where.get(int(table.photo[n]))
        if j is None:
            continue
        s = log_odds[n]
        if table.in_crop[n]:
            crop[j] = max(crop[j], s)
        elif s > best[j]:
            best[j], hit[j] = s, bool(table.ball[n])
    return best, hit, crop


def choose_threshold(
    best: F64, hit: npt.NDArray[np.bool_], crop: F64, max_false_positives: float
) -> ThresholdChoice:
    """The lowest threshold whose false-positive rate on the crops is within the budget.

    Recall only falls as the threshold rises, so the lowest allowed threshold has the
    highest recall.  With ``m = floor(budget * crops)`` false positives allowed, it lies
    just above the ``(m + 1)``-th highest crop score; it is put half way to the next
    score above that one, so that a new photo scoring like a training one falls on the
    same side.
    """
    negs = crop[~np.isnan(crop)]
    allowed = math.floor(max_false_positives * len(negs) + 1e-9)
    ranked = np.sort(negs[np.isfinite(negs)])[::-1]
    if allowed >= len(ranked):
        floor = -np.inf
    else:
        floor = float(ranked[allowed])
    scores = np.concatenate([best[np.isfinite(best)], ranked])
    above = scores[scores > floor]
    if not np.isfinite(floor):
        t = float(above.min()) - 1.0 if len(above) else 0.0
    elif len(above):
        t = 0.5 * (floor + float(above.min()))
    else:
        t = floor + 1.0
    hits = int(np.sum(hit & (best >= t)))
    fps = int(np.sum(negs >= t))
    return ThresholdChoice(t, hits, len(best), fps, len(negs))


def fit_ball_model(
    table: CandidateTable,
    *,
    photos: I64 | None = None,
    l2: float = 0.3,
    max_false_positives: float = 0.05,
    command: str = "",
) -> BallModel:
    """Fit the ball model on the candidates of ``photos`` (all by default) and choose its threshold.

    Parameters
    ----------
    table : CandidateTable
        From :func:`collect_candidates`.
    photos : ndarray of int, keyword-only
        Indices of the training photos.
    l2 : float, keyword-only
        Penalty of the logistic regression on the standardised features.
    max_false_positives : float, keyword-only
        Budget of the threshold choice: false positives per ball-free crop, on the
        training photos.  The default leaves a margin below the 10 % of issue 3 for
        photos the model has not seen.
    command : str, keyword-only
        The command line, recorded in the provenance.

    Returns
    -------
    BallModel
    """
    if not 0.0 <= max_false_positives < 1.0:
        raise ValueError(f"fit_ball_model: max_false_positives must be in [0, 1), got {max_false_positives}")
    rows_photos = np.arange(table.photos) if photos is None else np.asarray(photos, dtype=np.int64)
    rows = np.isin(table.photo, rows_photos)
    x, y = table.features[rows], table.ball[rows]
    if not y.any():
        raise ValueError(f"{table.labels.path}: no candidate of these photos is a ball: nothing to fit")
    if y.all():
        raise ValueError(
            f"{table.labels.path}: every candidate of these photos is a ball (no ball-free crop "
            "and no other object): nothing to tell balls from"
        )
    mean = x.mean(axis=0)
    scale = x.std(axis=0)
    scale[scale <= 1e-12] = 1.0  # a constant feature carries no evidence
    weighed = np.array([f not in UNWEIGHTED for f in FEATURES])
    weights = np.zeros(len(FEATURES) + 1)
    weights[np.r_[True, weighed]] = fit_logistic(((x - mean) / scale)[:, weighed], y, l2=l2)
    # The ball range of the limited features: where the training balls lay.
    limited = np.array([f in LIMITED for f in FEATURES])
    ball_low = np.where(limited, x[y].min(axis=0), -np.inf)
    ball_high = np.where(limited, x[y].max(axis=0), np.inf)
    # The threshold is chosen on the weighed evidence alone: the ball-range limits veto
    # kinds of candidate the training balls never showed; chosen after the veto, the
    # threshold would spend the false positives it removed on weaker candidates.
    unlimited = np.full(len(FEATURES), np.inf)
    low, high = x.min(axis=0), x.max(axis=0)
    model = BallModel(FEATURES, mean, scale, low, high, weights, 0.0, -unlimited, unlimited, {})
    choice = choose_threshold(
        *photo_outcomes(table, model.log_odds_many(table.features), rows_photos), max_false_positives
    )
    t = choice.min_log_odds
    vetted = BallModel(FEATURES, mean, scale, model.low, model.high, weights, t, ball_low, ball_high, {})
    best, hit, crop = photo_outcomes(table, vetted.log_odds_many(table.features), rows_photos)
    negs = crop[~np.isnan(crop)]
    train = ThresholdChoice(t, int(np.sum(hit & (best >= t))), len(best), int(np.sum(negs >= t)), len(negs))
    provenance: dict[str, Any] = {
        "about": (
            "logistic model of 'this circle candidate is a tennis ball' (vision.evidence); "
            "generated, do not edit: refit with the command in fitted_by"
        ),
        "fitted_by": command or "vision.training.fit_ball_model",
        "date": _dt.date.today().isoformat(),
        "labels": table.labels.path.name,
        "labels_sha256": table.sha256,
        "photos": len(rows_photos),
        "candidates": int(rows.sum()),
        "ball_candidates": int(y.sum()),
        "l2": l2,
        "max_false_positives": max_false_positives,
        "training_recall_iou50": train.recall,
        "training_false_positive_rate": train.false_positive_rate,
    }
    return BallModel(
        FEATURES,
        mean,
        scale,
        model.low,
        model.high,
        weights,
        t,
        ball_low,
        ball_high,
        provenance,
    )
