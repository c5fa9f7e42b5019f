"""The ball model (vision.evidence), its fit (vision.training) and its cross-validation."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt
import pytest

from tests.vision.scenes import TENNIS_BGR, clutter, disk_mask, draw_ball
from vision import FastDetector, PaperDetector
from vision.crossval import cross_validate, cross_validate_ball_model
from vision.evaluate import evaluate_photos
from vision.evidence import FEATURES, BallModel, BallModelError, default_ball_model, fit_logistic
from vision.training import choose_threshold, collect_candidates, fit_ball_model, photo_outcomes


def test_fit_logistic_matches_the_closed_form_of_a_saturated_model() -> None:
    # One binary feature, no penalty: the maximum-likelihood fit reproduces each group's
    # log-odds exactly (x = 0: 3 balls of 4 -> log 3; x = 1: 1 of 5 -> log 1/4).
    x = np.array([[0.0]] * 4 + [[1.0]] * 5)
    y = np.array([1, 1, 1, 0, 1, 0, 0, 0, 0], dtype=bool)
    w = fit_logistic(x, y, l2=0.0)
    assert w[0] == pytest.approx(math.log(3.0), abs=1e-9)
    assert w[0] + w[1] == pytest.approx(math.log(0.25), abs=1e-9)


def test_fit_logistic_penalised_optimum_has_zero_gradient() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(size=(200, 3))
    y = (x @ np.array([1.5, -2.0, 0.0]) + rng.normal(size=200)) > 0
    w = fit_logistic(x, y, l2=2.0)
    z = np.hstack([np.ones((200, 1)), x])
    p = 1.0 / (1.0 + np.exp(-(z @ w)))
    grad = z.T @ (p - y) + 2.0 * np.r_[0.0, w[1:]]
    assert np.abs(grad).max() < 1e-8
    assert w[1] > 0.5 and w[2] < -0.5  # the signs of the generating weights


def test_fit_logistic_bad_input() -> None:
    with pytest.raises(ValueError, match="both classes"):
        fit_logistic(np.zeros((3, 1)), np.ones(3, dtype=bool))
    with pytest.raises(ValueError, match=r"need x \(N, K\)"):
        fit_logistic(np.zeros(3), np.ones(3, dtype=bool))


def test_model_round_trip_and_clipping(tmp_path: Path) -> None:
    m = default_ball_model()
    path = tmp_path / "m.json"
    m.save(path)
    back = BallModel.load(path)
    assert back.features == FEATURES and back.min_log_odds == m.min_log_odds
    for name in ("mean", "scale", "low", "high", "weights"):
        assert np.array_equal(getattr(back, name), getattr(m, name))
    # Inputs beyond the training range score as at its bound: no extrapolation.
    far = m.high + 100.0
    assert m.log_odds(far) == pytest.approx(m.log_odds(m.high))
    assert m.log_odds_many(np.vstack([far, m.low - 5.0])) == pytest.approx(
        [m.log_odds(m.high), m.log_odds(m.low)]
    )
    assert m.with_threshold(3.0).min_log_odds == 3.0


def test_default_model_says_where_it_came_from() -> None:
    prov = default_ball_model().provenance
    assert prov["labels"] == "labels.csv" and len(prov["labels_sha256"]) == 64
    assert prov["fitted_by"].startswith("fuzzytrack vision-fit")
    assert prov["max_false_positives"] == 0.05


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        ({"format": "other"}, "field 'format'"),
        ({"features": ["log_fill"]}, "field 'features'"),
        ({"weights": [1.0, 2.0]}, "field 'weights' must be a list of 13 numbers"),
        ({"mean": ["a"] * 12}, "field 'mean'"),
        ({"min_log_odds": "x"}, "field 'min_log_odds'"),
        ({"scale": [0.0] * 12}, "scale must be positive"),
    ],
)
def test_bad_model_files_name_the_field(tmp_path: Path, edit: dict[str, object], message: str) -> None:
    data = default_ball_model().to_dict()
    data.update(edit)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(BallModelError, match=message) as err:
        BallModel.load(path)
    assert str(path) in str(err.value)


def test_unreadable_model_files(tmp_path: Path) -> None:
    with pytest.raises(BallModelError, match="cannot read"):
        BallModel.load(tmp_path / "missing.json")
    bad = tmp_path / "trunc.json"
    bad.write_text('{"format": "fuzzytrack-ball-model/1",\n "mean": [1, 2')
    with pytest.raises(BallModelError, match=r"trunc\.json line 2: not JSON"):
        BallModel.load(bad)


def test_choose_threshold_keeps_the_false_positive_budget() -> None:
    best = np.array([5.0, 4.0, 3.0, 0.5, -np.inf])
    hit = np.array([True, True, False, True, False])
    crop = np.array([2.0, 1.0, np.nan, 0.0, -1.0])  # 4 crops; photo 2 has none
    # Budget 25 %: one crop may fire; the second-highest crop (1.0) must not, so the
    # threshold lies half way from 1.0 to the next score above it (2.0).
    c = choose_threshold(best, hit, crop, 0.25)
    assert c.min_log_odds == pytest.approx(1.5)
    assert (c.hits, c.photos, c.false_positives, c.negatives) == (2, 5, 1, 4)
    assert c.recall == pytest.approx(0.4) and c.false_positive_rate == pytest.approx(0.25)
    # No budget: above every crop, half way from the highest (2.0) to the next score (3.0).
    c0 = choose_threshold(best, hit, crop, 0.0)
    assert c0.min_log_odds == pytest.approx(2.5) and c0.false_positives == 0 and c0.hits == 2


def _blob_set(root: Path) -> Path:
    """Eight labelled photos: a textured ball r=30 and, in the ball-free strip, a ball-coloured bar."""
    rows = []
    for i in range(8):
        img = clutter(seed=20 + i)
        cx = 420.0 + 10 * (i % 3)
        draw_ball(img, cx, 240.0, 30.0)
        cv2.rectangle(img, (40, 100 + 20 * i), (300, 130 + 20 * i), TENNIS_BGR, -1)
        cv2.imwrite(str(root / f"p{i}.png"), img)
        rows.append(f"p{i}.png,640,480,{cx - 30:.0f},210,{cx + 31:.0f},271")
    path = root / "labels.csv"
    path.write_text("filename,width,height,xmin,ymin,xmax,ymax\n" + "\n".join(rows) + "\n")
    return path


def test_fit_on_a_tiny_set_agrees_with_the_detector(tmp_path: Path) -> None:
    labels = _blob_set(tmp_path)
    table = collect_candidates(labels, progress=False)
    assert table.photos == 8 and table.ball.sum() == 8 and table.has_crop.all()
    assert table.in_crop.sum() >= 8  # each crop's bar is weighed
    model = fit_ball_model(table, l2=1.0, max_false_positives=0.0)
    assert model.provenance["training_recall_iou50"] == 1.0
    assert model.provenance["training_false_positive_rate"] == 0.0
    # The table's prediction is what the detectors do with the model.
    best, hit, crop = photo_outcomes(table, model.log_odds_many(table.features), np.arange(8))
    for det in (PaperDetector(model=model), FastDetector(params=PaperDetector(model=model).params)):
        ev = evaluate_photos(det, labels, progress=False)
        assert [o.hit for o in ev.outcomes] == list(hit & (best >= model.min_log_odds))
        assert [o.crop_found for o in ev.outcomes] == list(crop >= model.min_log_odds)
    cv = cross_validate_ball_model(table, folds=4, repeats=2, l2=1.0, max_false_positives=0.0)
    assert len(cv.folds) == 8 and sum(f.test_photos for f in cv.folds) == 16
    assert cv.mean_test_recall == 1.0 and cv.mean_test_false_positive_rate == 0.0
    assert "mean held-out recall 100.0 %" in cv.table()
    with pytest.raises(ValueError, match=r"folds must be in 2\.\.8"):
        cross_validate_ball_model(table, folds=9)


def test_fitting_needs_balls_and_non_balls(tmp_path: Path) -> None:
    labels = _blob_set(tmp_path)
    table = collect_candidates(labels, progress=False)
    only_balls = dataclasses.replace(
        table,
        features=table.features[table.ball],
        photo=table.photo[table.ball],
        in_crop=table.in_crop[table.ball],
        ball=table.ball[table.ball],
    )
    with pytest.raises(ValueError, match=r"labels\.csv: every candidate of these photos is a ball"):
        fit_ball_model(only_balls)
    no_balls = dataclasses.replace(table, ball=np.zeros_like(table.ball))
    with pytest.raises(ValueError, match=r"labels\.csv: no candidate of these photos is a ball"):
        fit_ball_model(no_balls)
    with pytest.raises(ValueError, match="max_false_positives must be in"):
        fit_ball_model(table, max_false_positives=1.0)


def test_grid_cross_validation_still_chooses_settings(tmp_path: Path) -> None:
    labels = _blob_set(tmp_path)
    grid = [{"min_log_odds": 1e6}, {}]  # a threshold nothing reaches, and the shipped one
    cv = cross_validate(lambda s: PaperDetector(**s), grid, labels, folds=4, progress=False)
    assert cv.full[0][0] == 0.0 and cv.full[1][0] == 1.0
    assert all(f.setting == 1 for f in cv.folds) and cv.chosen == 1
    with pytest.raises(ValueError, match="grid of settings is empty"):
        cross_validate(lambda s: PaperDetector(**s), [], labels, progress=False)


def _sunlit(ball_bgr: tuple[int, int, int], blue_texture: float = 20.0) -> npt.NDArray[np.uint8]:
    """Textured grass, greener than any tennis ball, with a clipped disk r=30 at (320, 240).

    Sunlight clips the ball's green and red; its felt texture survives in the blue channel
    (the washed-out balls of the shared photos keep a colour spread of at least 0.013,
    the flat white walls and skies of their other washed-out candidates mostly 0.001).
    """
    rng = np.random.default_rng(3)
    grass = np.empty((480, 640, 3), dtype=np.uint8)
    grass[..., 0] = rng.integers(20, 60, (480, 640))
    grass[..., 1] = rng.integers(120, 200, (480, 640))
    grass[..., 2] = rng.integers(40, 90, (480, 640))
    img = draw_ball(grass, 320.0, 240.0, 30.0, ball_bgr, texture=0.0)
    disk = disk_mask(480, 640, 320.0, 240.0, 30.0)
    blue = img[..., 0].astype(np.float64)
    blue[disk] += rng.normal(0.0, blue_texture, int(disk.sum()))
    img[..., 0] = blue.clip(0, 255).astype(np.uint8)
    return img


def test_a_ball_washed_out_on_sunlit_grass_is_found_by_its_clipped_green() -> None:
    img = _sunlit((200, 255, 255))  # green and red clipped, blue below: yellow-white
    det = PaperDetector().detect(img)
    assert det.found and det.cx_px is not None and det.cy_px is not None and det.radius_px is not None
    assert abs(det.cx_px - 320.0) < 1.0 and abs(det.cy_px - 240.0) < 1.0
    assert det.radius_px == pytest.approx(30.0, abs=1.5)
    assert FastDetector().detect(img).found
    # The same frame without the search: the colour stages see only grass.
    assert not PaperDetector(washed_search=False).detect(img).found
    st = PaperDetector().stages(img)
    assert st.washed is not None and st.washed[240, 320] == 255
    assert st.chosen is not None and st.chosen.washed


def test_a_flat_white_disk_on_grass_is_not_a_washed_out_ball() -> None:
    img = _sunlit((255, 255, 255), blue_texture=0.0)  # all three channels clipped, flat
    st = PaperDetector().stages(img)
    assert any(c.washed and c.radius_px == pytest.approx(30.0, abs=1.5) for c in st.candidates)
    assert st.chosen is None


def test_the_box_grows_over_the_balls_shaded_side() -> None:
    # A ball r=40 at (300, 240) whose lower part (y > 253) is in shadow: same hue, E = 0.09,
    # below the hysteresis levels (0.20 / 0.10) but above grow_emphasis 0.08.
    img = draw_ball(clutter(seed=7), 300.0, 240.0, 40.0)
    shade = np.zeros(img.shape[:2], np.uint8)
    cv2.circle(shade, (300, 240), 40, 255, -1)
    shade[:254] = 0
    img[shade > 0] = (100, 120, 110)  # E = (240 - 210) / 331 = 0.09, (G - R) / sum = 0.03
    plain = PaperDetector(grow_emphasis=0.0).detect(img)
    grown = PaperDetector(grow_emphasis=0.08).detect(img)
    assert plain.bbox is not None and grown.bbox is not None
    assert plain.bbox.y + plain.bbox.h <= 256  # the coloured pixels stop at the shadow
    assert grown.bbox.y == plain.bbox.y == 200
    assert grown.bbox.y + grown.bbox.h == pytest.approx(281, abs=1)  # the whole disk: rows 200..280
    assert grown.cx_px == plain.cx_px  # the centre of gravity stays the paper's (eq. 2)
