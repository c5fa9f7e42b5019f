"""The detectors on the shared real photos and video (skip when ../shared is absent; run in CI)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.tolerances import (
    VISION_FAST_RECALL_GAP,
    VISION_HELD_OUT_MAX_FALSE_POSITIVES,
    VISION_HELD_OUT_MIN_RECALL,
    VISION_MODEL_REFIT_RTOL,
    VISION_PHOTOS_MAX_FALSE_POSITIVES,
    VISION_PHOTOS_MAX_MEDIAN_CENTRE_ERROR_PX,
    VISION_PHOTOS_MIN_RECALL,
    VISION_VIDEO_MAX_BALL_FREE,
    VISION_VIDEO_MIN_IN_VIEW,
)
from vision import FastDetector, PaperDetector, open_source
from vision.crossval import cross_validate_ball_model
from vision.evaluate import evaluate_photos, evaluate_video
from vision.evidence import default_ball_model
from vision.labels import load_ball_free, load_labels
from vision.training import collect_candidates, fit_ball_model

pytestmark = [pytest.mark.shared, pytest.mark.slow]


@pytest.fixture(scope="module")
def photos(shared: Path) -> Path:
    return shared / "data" / "tennis-photos" / "labels.csv"


def test_shared_labels_load_with_the_damaged_row_listed(photos: Path) -> None:
    ls = load_labels(photos)
    # ../shared/README.md: 189 photos; one row of high_light12.jpg has xmin > xmax.
    assert len(ls.images) == 188
    assert len(ls.damaged) == 1 and "high_light12.jpg" in ls.damaged[0]


def test_paper_and_fast_on_the_photos(photos: Path) -> None:
    paper = evaluate_photos(PaperDetector(), photos, progress=False)
    fast = evaluate_photos(FastDetector(), photos, progress=False)
    assert paper.recall >= VISION_PHOTOS_MIN_RECALL
    assert paper.false_positive_rate <= VISION_PHOTOS_MAX_FALSE_POSITIVES
    assert paper.median_centre_error_px is not None
    assert paper.median_centre_error_px <= VISION_PHOTOS_MAX_MEDIAN_CENTRE_ERROR_PX
    assert fast.recall >= paper.recall - VISION_FAST_RECALL_GAP
    assert fast.false_positive_rate <= VISION_PHOTOS_MAX_FALSE_POSITIVES


@pytest.mark.parametrize("make", [PaperDetector, FastDetector])
def test_the_shared_video(shared: Path, make: type) -> None:
    video = shared / "data" / "video" / "green-ball-640x480.mp4"
    with open_source(video) as src:
        res = evaluate_video(make(), src, load_ball_free(), name=video.name, progress=False)
    assert res.frames == 1004  # ../shared/README.md
    assert res.detection_rate_in_view >= VISION_VIDEO_MIN_IN_VIEW
    assert res.false_positive_rate <= VISION_VIDEO_MAX_BALL_FREE


def test_the_shipped_ball_model_refits_and_holds_out(photos: Path) -> None:
    # The shipped model is what `fuzzytrack vision-fit` makes of the shared photos ...
    shipped = default_ball_model()
    assert (
        shipped.provenance["labels_sha256"] == __import__("hashlib").sha256(photos.read_bytes()).hexdigest()
    )
    table = collect_candidates(photos, progress=False)
    refit = fit_ball_model(
        table, l2=shipped.provenance["l2"], max_false_positives=shipped.provenance["max_false_positives"]
    )
    # A stage change (or an OpenCV release that moves a contour) shows up here first:
    # regenerate with the command in the model's provenance and review the vision figures.
    hint = f"shipped ball model is stale: rerun `{shipped.provenance['fitted_by']}`"
    for name in ("mean", "scale", "low", "high", "weights"):
        assert getattr(refit, name) == pytest.approx(
            getattr(shipped, name), rel=VISION_MODEL_REFIT_RTOL, abs=1e-9
        ), hint
    assert refit.min_log_odds == pytest.approx(shipped.min_log_odds, rel=VISION_MODEL_REFIT_RTOL)
    # ... and the procedure meets issue 3's targets on photos it was not fitted on.
    cv = cross_validate_ball_model(table, folds=5, repeats=4)
    assert cv.mean_test_recall >= VISION_HELD_OUT_MIN_RECALL
    assert cv.mean_test_false_positive_rate <= VISION_HELD_OUT_MAX_FALSE_POSITIVES
