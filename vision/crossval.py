"""K-fold cross-validation of detector settings on a labelled photo set.

Choosing thresholds on the same photos that score them flatters the result.  Here
each candidate setting is run once over every photo (the detector is reset before
each photo, so a photo's outcome does not depend on the others); the photos are then
split into ``folds`` parts, and for each part the setting is chosen on the other parts
alone -- the highest recall among the settings whose false-positive rate stays within
``max_false_positives`` (the lowest false-positive rate when none does) -- and scored
on the held-out part.  The mean held-out recall and false-positive rate estimate what
a new set of photos of the same kind will show for the *procedure* of choosing a
setting, which is what a held-out judge measures.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from tqdm import tqdm

from vision.detector import Detector
from vision.evaluate import PhotoEvaluation, evaluate_photos
from vision.labels import LabelSet, load_labels
from vision.training import CandidateTable, fit_ball_model, photo_outcomes

__all__ = [
    "CrossValidation",
    "FoldResult",
    "ModelCrossValidation",
    "ModelFold",
    "cross_validate",
    "cross_validate_ball_model",
]

Setting = Mapping[str, Any]


class _HeldOutRates:
    """Rates of a fold's held-out counts (``test_photos``, ``test_hits``, ``test_negatives``,
    ``test_false_positives``), shared by :class:`FoldResult` and :class:`ModelFold`."""

    __slots__ = ()
    test_photos: int
    test_hits: int
    test_negatives: int
    test_false_positives: int

    @property
    def test_recall(self) -> float:
        """Held-out hits / held-out photos."""
        return self.test_hits / self.test_photos if self.test_photos else 0.0

    @property
    def test_false_positive_rate(self) -> float:
        """Held-out false positives / held-out ball-free crops."""
        return self.test_false_positives / self.test_negatives if self.test_negatives else 0.0


class _FoldMeans:
    """Means over ``folds`` (a list of :class:`_HeldOutRates`), shared by both cross-validations."""

    __slots__ = ()
    folds: Sequence[_HeldOutRates]

    @property
    def mean_test_recall(self) -> float:
        """Mean over the folds of the held-out recall at IoU >= 0.5."""
        return float(np.mean([f.test_recall for f in self.folds]))

    @property
    def mean_test_false_positive_rate(self) -> float:
        """Mean over the folds of the held-out false-positive rate on ball-free crops."""
        return float(np.mean([f.test_false_positive_rate for f in self.folds]))


@dataclass(frozen=True, slots=True)
class FoldResult(_HeldOutRates):
    """One fold: the setting chosen on the training photos and its scores.

    Parameters
    ----------
    setting : int
        Index into the grid of the chosen setting.
    train_recall, train_false_positive_rate : float
        Its scores on the training photos.
    test_photos, test_hits, test_negatives, test_false_positives : int
        Counts on the held-out photos.
    """

    setting: int
    train_recall: float
    train_false_positive_rate: float
    test_photos: int
    test_hits: int
    test_negatives: int
    test_false_positives: int


@dataclass(frozen=True, slots=True)
class CrossValidation(_FoldMeans):
    """Held-out scores of choosing a setting from ``grid`` by k-fold cross-validation.

    Parameters
    ----------
    grid : list of dict
        The settings tried.
    full : list of tuple of float
        ``(recall, false_positive_rate)`` of each setting on all photos.
    folds : list of FoldResult
        One per fold of every split.
    chosen : int
        The setting the same rule picks on all photos: the one to ship, whose expected
        score on new photos is the mean held-out score, not its own score on these.
    """

    grid: list[dict[str, Any]]
    full: list[tuple[float, float]]
    folds: list[FoldResult]
    chosen: int

    def table(self) -> str:
        """The folds and the means as text."""
        lines = ["fold  setting  train recall  train FP  test recall  test FP"]
        for i, f in enumerate(self.folds):
            lines.append(
                f"{i:>4}  {f.setting:>7}  {100 * f.train_recall:>10.1f} %"
                f"  {100 * f.train_false_positive_rate:>6.1f} %"
                f"  {100 * f.test_recall:>9.1f} %  {100 * f.test_false_positive_rate:>5.1f} %"
            )
        r, fp = self.full[self.chosen]
        lines.append(
            f"chosen on all photos: setting {self.chosen} {self.grid[self.chosen]} "
            f"(recall {100 * r:.1f} %, FP {100 * fp:.1f} % on these photos)"
        )
        lines.append(
            f"mean held-out recall {100 * self.mean_test_recall:.1f} %, "
            f"false positives {100 * self.mean_test_false_positive_rate:.1f} %"
        )
        for k in sorted({f.setting for f in self.folds}):
            r, fp = self.full[k]
            lines.append(
                f"setting {k}: {self.grid[k]} (all photos: recall {100 * r:.1f} %, FP {100 * fp:.1f} %)"
            )
        return "\n".join(lines)


def _splits(who: str, n: int, folds: int, repeats: int, seed: int) -> list[npt.NDArray[np.int64]]:
    """``repeats`` random splits of ``n`` photos into ``folds`` parts: the held-out parts, in order."""
    if not 2 <= folds <= n:
        raise ValueError(f"{who}: folds must be in 2..{n} (the number of photos), got {folds}")
    if repeats < 1:
        raise ValueError(f"{who}: repeats must be at least 1, got {repeats}")
    rng = np.random.default_rng(seed)
    return [p for _ in range(repeats) for p in np.array_split(rng.permutation(n), folds)]


def _choose(scores: Sequence[tuple[float, float]], max_false_positives: float) -> int:
    """Highest recall within the false-positive budget; ties to fewer false positives,
    then to the earlier (simpler) setting.  Lowest false-positive rate when none fits."""
    ok = [k for k, (_, f) in enumerate(scores) if f <= max_false_positives]
    if ok:
        return min(ok, key=lambda k: (-scores[k][0], scores[k][1], k))
    return min(range(len(scores)), key=lambda k: (scores[k][1], -scores[k][0], k))


def _rates(hit: np.ndarray, neg: np.ndarray, fp: np.ndarray, rows: np.ndarray) -> tuple[float, float]:
    recall = float(hit[rows].mean()) if len(rows) else 0.0
    n = int(neg[rows].sum())
    return recall, (float(fp[rows].sum()) / n if n else 0.0)


def cross_validate(
    make: Callable[[Setting], Detector],
    grid: Sequence[Setting],
    labels: str | Path | LabelSet,
    *,
    folds: int = 5,
    repeats: int = 1,
    seed: int = 0,
    max_false_positives: float = 0.10,
    progress: bool = True,
) -> CrossValidation:
    """Choose a setting on ``folds - 1`` parts of the photos, score it on the last, per fold.

    Parameters
    ----------
    make : callable
        Builds a detector from one setting (e.g. ``lambda s: PaperDetector(**s)``).
    grid : sequence of mapping
        The settings to choose from (at least one).
    labels : str, Path or LabelSet
        A labels file as for :func:`vision.evaluate.evaluate_photos`.
    folds : int, keyword-only
        Number of parts (2 .. number of photos).
    repeats : int, keyword-only
        Number of different random splits (each setting is still run only once); the
        result holds ``folds * repeats`` fold results.
    seed : int, keyword-only
        Seed of the first random split.
    max_false_positives : float, keyword-only
        The false-positive rate a chosen setting may have on its training photos.
    progress : bool, keyword-only
        Show a progress bar over the settings on stderr.

    Returns
    -------
    CrossValidation
        Per-fold choices and held-out scores.
    """
    if not grid:
        raise ValueError("cross_validate: the grid of settings is empty")
    ls = labels if isinstance(labels, LabelSet) else load_labels(labels)
    n = len(ls.images)
    parts = _splits("cross_validate", n, folds, repeats, seed)  # checked before the long runs
    evals: list[PhotoEvaluation] = []
    for setting in tqdm(grid, desc="settings", unit="setting", disable=not progress):
        evals.append(evaluate_photos(make(setting), ls, progress=False))
    hit = np.array([[o.hit for o in e.outcomes] for e in evals], dtype=bool)
    neg = np.array([[o.crop_found is not None for o in e.outcomes] for e in evals], dtype=bool)
    fp = np.array([[bool(o.crop_found) for o in e.outcomes] for e in evals], dtype=bool)
    everything = np.arange(n)
    full = [_rates(hit[k], neg[k], fp[k], everything) for k in range(len(grid))]
    results = []
    for part in parts:
        train = np.setdiff1d(everything, part)
        scores = [_rates(hit[k], neg[k], fp[k], train) for k in range(len(grid))]
        best = _choose(scores, max_false_positives)
        results.append(
            FoldResult(
                setting=best,
                train_recall=scores[best][0],
                train_false_positive_rate=scores[best][1],
                test_photos=len(part),
                test_hits=int(hit[best][part].sum()),
                test_negatives=int(neg[best][part].sum()),
                test_false_positives=int(fp[best][part].sum()),
            )
        )
    return CrossValidation([dict(s) for s in grid], full, results, _choose(full, max_false_positives))


@dataclass(frozen=True, slots=True)
class ModelFold(_HeldOutRates):
    """One fold of :func:`cross_validate_ball_model`: the model fitted on the others, scored on it.

    Parameters
    ----------
    min_log_odds : float
        The threshold chosen on the training photos.
    train_recall, train_false_positive_rate : float
        Its scores on the training photos.
    test_photos, test_hits, test_negatives, test_false_positives : int
        Counts on the held-out photos.
    """

    min_log_odds: float
    train_recall: float
    train_false_positive_rate: float
    test_photos: int
    test_hits: int
    test_negatives: int
    test_false_positives: int


@dataclass(frozen=True, slots=True)
class ModelCrossValidation(_FoldMeans):
    """Held-out scores of fitting the ball model (:mod:`vision.training`) by k-fold cross-validation.

    Parameters
    ----------
    folds : list of ModelFold
        One per fold of every split.
    l2, max_false_positives : float
        The fitting settings.
    """

    folds: list[ModelFold]
    l2: float
    max_false_positives: float

    def table(self) -> str:
        """The folds and the means as text."""
        lines = ["fold  threshold  train recall  train FP  test recall  test FP"]
        for i, f in enumerate(self.folds):
            lines.append(
                f"{i:>4}  {f.min_log_odds:>9.3f}  {100 * f.train_recall:>10.1f} %"
                f"  {100 * f.train_false_positive_rate:>6.1f} %"
                f"  {100 * f.test_recall:>9.1f} %  {100 * f.test_false_positive_rate:>5.1f} %"
            )
        lines.append(
            f"mean held-out recall {100 * self.mean_test_recall:.1f} % "
            f"(folds {100 * min(f.test_recall for f in self.folds):.0f}-"
            f"{100 * max(f.test_recall for f in self.folds):.0f} %), "
            f"false positives {100 * self.mean_test_false_positive_rate:.1f} % "
            f"(l2 {self.l2:g}, training budget {100 * self.max_false_positives:.1f} %)"
        )
        return "\n".join(lines)


def cross_validate_ball_model(
    table: CandidateTable,
    *,
    folds: int = 5,
    repeats: int = 4,
    seed: int = 0,
    l2: float = 0.3,
    max_false_positives: float = 0.05,
) -> ModelCrossValidation:
    """Fit the ball model on ``folds - 1`` parts of the photos, score it on the last, per fold.

    The whole procedure of :func:`vision.training.fit_ball_model` -- standardisation,
    logistic fit, threshold choice -- sees the training photos only; the held-out
    photos are then decided as the detector decides (best candidate, threshold).

    Parameters
    ----------
    table : CandidateTable
        From :func:`vision.training.collect_candidates` (the stages run once per photo).
    folds, repeats, seed : int, keyword-only
        As for :func:`cross_validate`.
    l2, max_false_positives : float, keyword-only
        As for :func:`vision.training.fit_ball_model`.

    Returns
    -------
    ModelCrossValidation
    """
    n = table.photos
    parts = _splits("cross_validate_ball_model", n, folds, repeats, seed)
    out = []
    for part in parts:
        train = np.setdiff1d(np.arange(n), part)
        model = fit_ball_model(table, photos=train, l2=l2, max_false_positives=max_false_positives)
        t = model.min_log_odds
        best, hit, crop = photo_outcomes(table, model.log_odds_many(table.features), np.sort(part))
        negs = crop[~np.isnan(crop)]
        out.append(
            ModelFold(
                min_log_odds=t,
                # The fit chose its threshold on these photos and recorded what it scored there.
                train_recall=model.provenance["training_recall_iou50"],
                train_false_positive_rate=model.provenance["training_false_positive_rate"],
                test_photos=len(part),
                test_hits=int(np.sum(hit & (best >= t))),
                test_negatives=len(negs),
                test_false_positives=int(np.sum(negs >= t)),
            )
        )
    return ModelCrossValidation(out, l2, max_false_positives)
