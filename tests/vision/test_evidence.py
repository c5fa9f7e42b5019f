"""The ball model (vision.evidence), its fit (vision.training) and its cross-validation."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from fuzzytrack.sim import CameraParams
from fuzzytrack.sim.render import SceneRenderer
from tests.vision.scenes import TENNIS_BGR, clutter, dim_light_pool, draw_ball, halftone_print
from vision import FastDetector, PaperDetector
from vision.crossval import cross_validate, cross_validate_ball_model
from vision.evaluate import evaluate_photos
from vision.evidence import (
    FEATURES,
    LIMIT_MARGIN,
    LIMIT_SLOPE,
    LIMITED,
    LOWER_ONLY,
    UNWEIGHTED,
    BallModel,
    BallModelError,
    default_ball_model,
    fit_logistic,
)
from vision.params import PaperParams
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


def _inside_ball_range(m: BallModel) -> np.ndarray:
    """The middle of each limited feature's ball range (0 for the others)."""
    limited = np.array([f in LIMITED for f in FEATURES])
    lo, hi = np.where(limited, m.ball_low, 0.0), np.where(limited, m.ball_high, 0.0)
    out: np.ndarray = 0.5 * (lo + hi)
    return out


def test_model_round_trip_and_clipping(tmp_path: Path) -> None:
    m = default_ball_model()
    path = tmp_path / "m.json"
    m.save(path)
    back = BallModel.load(path)
    assert back.features == FEATURES and back.min_log_odds == m.min_log_odds
    for name in ("mean", "scale", "low", "high", "weights", "ball_low", "ball_high"):
        assert np.array_equal(getattr(back, name), getattr(m, name))
    # Inputs beyond the training range score as at its bound: no extrapolation (the
    # limited features held inside the balls' range, see the next test).
    limited = np.array([f in LIMITED for f in FEATURES])
    inside = _inside_ball_range(m)
    high = np.where(limited, inside, m.high)
    low = np.where(limited, inside, m.low)
    far = np.where(limited, inside, m.high + 100.0)
    assert m.log_odds(far) == pytest.approx(m.log_odds(high))
    assert m.log_odds_many(np.vstack([far, np.where(limited, inside, m.low - 5.0)])) == pytest.approx(
        [m.log_odds(high), m.log_odds(low)]
    )
    t = m.with_threshold(3.0)
    assert t.min_log_odds == 3.0 and np.array_equal(t.ball_low, m.ball_low)


def test_a_feature_beyond_the_balls_range_costs_log_odds_at_the_limit_slope() -> None:
    m = default_ball_model()
    limited = np.array([f in LIMITED for f in FEATURES])
    x = np.where(limited, _inside_ball_range(m), m.mean)

    def weighed(v: np.ndarray) -> float:
        return float(m.weights[0] + ((np.clip(v, m.low, m.high) - m.mean) / m.scale) @ m.weights[1:])

    assert m.log_odds(x) == pytest.approx(weighed(x))  # inside every range: the weighed evidence
    for name in LIMITED:
        k = FEATURES.index(name)
        assert m.ball_low[k] < m.ball_high[k]
        margin = LIMIT_MARGIN * (m.ball_high[k] - m.ball_low[k])
        for edge, step in ((m.ball_high[k] + margin, 0.5), (m.ball_low[k] - margin, -0.5)):
            y = x.copy()
            y[k] = edge
            assert m.log_odds(y) == pytest.approx(weighed(y))  # the widened range's end: no loss
            y[k] = edge + step
            cost = 0.0 if name in LOWER_ONLY and step > 0 else LIMIT_SLOPE * 0.5
            assert m.log_odds(y) == pytest.approx(weighed(y) - cost)
    # A ball may stand out from its surroundings more than any training ball: no upper limit.
    assert LOWER_ONLY == ("log_rim_contrast",)
    # Unweighed features carry no fitted weight: only their limits count.
    for name in UNWEIGHTED:
        assert m.weights[FEATURES.index(name) + 1] == 0.0


def test_the_ball_range_is_the_training_balls_range_and_leaves_the_threshold(tmp_path: Path) -> None:
    table = collect_candidates(_blob_set(tmp_path), progress=False)
    model = fit_ball_model(table)
    balls = table.features[table.ball]
    for name in LIMITED:
        k = FEATURES.index(name)
        assert model.ball_low[k] == balls[:, k].min() and model.ball_high[k] == balls[:, k].max()
    # The threshold is chosen on the weighed evidence alone (the limits veto, they do not
    # move it): the same model without limits picks the same one.
    free = dataclasses.replace(
        model, ball_low=np.full(len(FEATURES), -np.inf), ball_high=np.full(len(FEATURES), np.inf)
    )
    best, hit, crop = photo_outcomes(table, free.log_odds_many(table.features), np.arange(table.photos))
    assert choose_threshold(best, hit, crop, 0.05).min_log_odds == model.min_log_odds


# -- the kinds of false positive of issue 16 item 22 ------------------------------------------
# Each scene was detected by the model shipped before the ball-range limits (log-odds
# 0.4 to 4.3 above its threshold) and is vetoed now; a felt ball in the same scene still
# passes.


def test_a_small_flat_coloured_cap_is_not_a_ball() -> None:
    # A cap of a tennis ball's colour, r = 14 px (in the 7-15 px range of the issue), with
    # 1.5 grey levels of noise: its colour spread (0.007) is below every training ball's.
    cap = draw_ball(clutter(seed=2), 320.3, 240.6, 14.0, TENNIS_BGR, texture=1.5)
    st = PaperDetector().stages(cap)
    c = st.candidates[0]
    assert c.radius_px == pytest.approx(14.0, abs=1.0)
    assert math.log(c.colour_spread) < default_ball_model().ball_low[FEATURES.index("log_colour_spread")]
    assert st.chosen is None and not FastDetector().detect(cap).found
    assert PaperDetector().detect(draw_ball(clutter(seed=2), 320.3, 240.6, 14.0)).found  # felt


@pytest.mark.parametrize("r", [30.0, 20.0])
def test_a_halftone_print_is_not_a_ball(r: float) -> None:
    img = halftone_print(r)
    st = PaperDetector().stages(img)
    c = st.candidates[0]
    assert c.radius_px == pytest.approx(r, abs=1.0) and c.fill > 0.95 and c.roundness > 0.95
    assert math.log(c.texture) > default_ball_model().ball_high[FEATURES.index("log_texture")]
    assert st.chosen is None and not FastDetector().detect(img).found
    paper = np.full((480, 640, 3), 235, np.uint8)
    assert PaperDetector().detect(draw_ball(paper, 320.0, 240.0, r)).found  # felt on the same paper


def _without_rim_limit() -> PaperParams:
    """The shipped model with the rim-contrast limit taken away (the model before it)."""
    m = default_ball_model()
    low = m.ball_low.copy()
    low[FEATURES.index("log_rim_contrast")] = -np.inf
    return PaperParams(model=dataclasses.replace(m, ball_low=low))


def _mean_level(img: np.ndarray, cx: float, cy: float, r: float) -> float:
    """Mean grey level of the three channels within 0.8 r of (cx, cy)."""
    yy, xx = np.mgrid[0 : img.shape[0], 0 : img.shape[1]]
    return float(img[np.hypot(xx - cx, yy - cy) <= 0.8 * r].mean())


#: The simulator's dim ball: scenario ``lighting_change`` (seed 7) dims the light to 30 %
#: while its ball is 1.1-1.4 m ahead; 0.7 m is where the robot takes it to.
_SIM_DIM_BALLS = [(1.2, 0.0), (0.7, 0.1)]


@pytest.mark.parametrize("r", [15.0, 25.0])
def test_a_dim_patch_in_a_dark_scene_is_not_a_ball(r: float) -> None:
    # A pool of light on a dark olive surface: the darkness threshold cuts a round,
    # well-filled disk out of it whose surroundings have its own chromaticity on every
    # side (vision.circle.CircleCandidate.rim_contrast).
    img = dim_light_pool(r)
    st = PaperDetector().stages(img)
    c = st.candidates[0]
    assert c.radius_px == pytest.approx(r, abs=1.0) and c.fill > 0.95 and c.edge > 0.95
    assert math.log(c.rim_contrast) < default_ball_model().ball_low[FEATURES.index("log_rim_contrast")]
    assert st.chosen is None and not FastDetector().detect(img).found
    # Without the rim-contrast limit both detectors took it for a ball.
    assert PaperDetector(params=_without_rim_limit()).detect(img).found
    assert FastDetector(params=_without_rim_limit()).detect(img).found
    # Brightness cannot tell it from the simulator's dim ball: the patch is the brighter.
    sim = SceneRenderer(CameraParams(), seed=7).render((0.0, 0.0, 0.0), _SIM_DIM_BALLS[0], lighting=0.3)
    ball = PaperDetector().stages(sim).chosen
    assert ball is not None
    level = _mean_level(sim, ball.circle_x_px, ball.circle_y_px, ball.radius_px)
    assert _mean_level(img, c.circle_x_px, c.circle_y_px, c.radius_px) > level


@pytest.mark.parametrize("ball", _SIM_DIM_BALLS)
def test_the_simulators_ball_in_dim_light_is_kept(ball: tuple[float, float]) -> None:
    # Lit at 30 %, the rendered ball is darker than the dim patch above, but its outline
    # is a change of surface: brown floor or off-white wall against yellow-green felt.
    sim = SceneRenderer(CameraParams(), seed=7)
    for frame in range(3):
        img = sim.render((0.0, 0.0, 0.0), ball, lighting=0.3, frame_index=frame)
        st = PaperDetector().stages(img)
        assert st.chosen is not None
        # Inside the training balls' range (0.38 against their 0.05..0.77).
        low = default_ball_model().ball_low[FEATURES.index("log_rim_contrast")]
        assert math.log(st.chosen.rim_contrast) > low
        assert FastDetector().detect(img).found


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
        ({"weights": [1.0, 2.0]}, f"field 'weights' must be a list of {len(FEATURES) + 1} numbers"),
        ({"mean": ["a"] * len(FEATURES)}, "field 'mean'"),
        ({"min_log_odds": "x"}, "field 'min_log_odds'"),
        ({"scale": [0.0] * len(FEATURES)}, "scale must be positive"),
        ({"ball_range": {"log_texture": [0.0, 1.0]}}, "field 'ball_range' must map"),
        (
            {"ball_range": {"log_colour_spread": [0, 1], "log_texture": [2, 1], "log_rim_contrast": [0, 1]}},
            r"field 'ball_range.log_texture' must be \[low, high\]",
        ),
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
