"""Each stage of the paper's pipeline on constructed inputs with known answers."""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np
import pytest

from tests.tolerances import VISION_DISK_CENTRE_PX, VISION_DISK_RADIUS_PX
from tests.vision.scenes import TENNIS_BGR, clutter, draw_ball
from vision import stages as S
from vision.stages import PaperParams


def _e_ref(bgr: np.ndarray) -> np.ndarray:
    """Paper eq. (1), G' = (G - R) + (G - B), over R + G + B + 1, in float64."""
    f = bgr.astype(np.float64)
    b, g, r = f[..., 0], f[..., 1], f[..., 2]
    return np.maximum(0.0, (2 * g - r - b) / (r + g + b + 1.0))


def test_green_emphasis_known_colours() -> None:
    px = np.array([[[0, 255, 0], [255, 255, 255], [0, 0, 0], [255, 0, 255], [60, 215, 200]]], np.uint8)
    e = S.green_emphasis(px)[0]
    assert e[0] == pytest.approx(510 / 256, rel=1e-6)  # pure green: 2G / (G + 1)
    assert e[1] == 0.0 and e[2] == 0.0  # white and black have no green excess
    assert e[3] == 0.0  # magenta: negative G' clipped to 0
    assert e[4] == pytest.approx((2 * 215 - 200 - 60) / 476, rel=1e-6)


def test_emphasis_masks_equal_thresholded_emphasis_and_stage_two() -> None:
    rng = np.random.default_rng(3)
    img = rng.integers(0, 256, (120, 160, 3), dtype=np.uint8)
    e = _e_ref(img)
    b, g, r = (img[..., i].astype(np.int64) for i in range(3))
    kept = (g >= 40) & ((r + b) <= 2 * (1 - 0.1) * g + 1e-9)
    seeds, grow = S.emphasis_masks(S.colour_planes(img), high=0.2, low=0.1, min_value=40, min_saturation=0.1)
    np.testing.assert_array_equal(seeds > 0, (e >= 0.2) & kept)
    np.testing.assert_array_equal(grow > 0, (e >= 0.1) & kept)
    keep = S.drop_dark_and_unsaturated(S.colour_planes(img), min_value=40, min_saturation=0.1)
    np.testing.assert_array_equal(keep > 0, kept)


def test_dark_and_white_pixels_are_dropped() -> None:
    px = np.array([[[10, 30, 10], [240, 250, 240], [60, 215, 200]]], np.uint8)  # dark green, white, ball
    keep = S.drop_dark_and_unsaturated(S.colour_planes(px), min_value=40, min_saturation=0.1)
    assert keep.tolist() == [[0, 0, 255]]


def test_overexposed_marks_clipped_pixels() -> None:
    px = np.array([[[10, 250, 10], [249, 249, 249], [255, 0, 0]]], np.uint8)
    assert S.overexposed(px).tolist() == [[255, 0, 255]]


def test_hysteresis_keeps_only_seeded_regions() -> None:
    grow = np.zeros((20, 40), np.uint8)
    grow[2:8, 2:12] = 255  # region with a seed
    grow[12:18, 20:30] = 255  # region without one
    seeds = np.zeros_like(grow)
    seeds[4, 5] = 255
    seeds[15, 35] = 255  # a seed outside the growth mask grows nothing
    out = S.hysteresis(seeds, grow)
    assert (out[2:8, 2:12] == 255).all()
    assert (out[12:18, 20:30] == 0).all()
    assert out.sum() == 255 * 60
    assert (grow[2:8, 2:12] == 255).all()  # the input is left as it was


def test_mean_filter_removes_speck_and_closes_gap() -> None:
    m = np.zeros((30, 30), np.uint8)
    m[5, 5] = 255  # lone speck
    m[10:25, 10:25] = 255
    m[10:25, 17] = 0  # one-pixel gap through the square
    out = S.mean_filter(m, kernel=5)
    assert out[5, 5] == 0
    assert (out[12:23, 17] == 255).all()


def test_fit_circle_exact_and_degenerate() -> None:
    t = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    fit = S.fit_circle(np.c_[100 + 25 * np.cos(t), 50 + 25 * np.sin(t)])
    assert fit == pytest.approx((100.0, 50.0, 25.0), abs=1e-9)
    arc = S.fit_circle(np.c_[100 + 25 * np.cos(t[:10]), 50 + 25 * np.sin(t[:10])])  # a quarter arc
    assert arc == pytest.approx((100.0, 50.0, 25.0), abs=1e-6)
    assert S.fit_circle(np.c_[np.arange(6.0), 2 * np.arange(6.0)]) is None  # collinear
    assert S.fit_circle(np.zeros((2, 2))) is None


def _check(img: np.ndarray, params: PaperParams) -> list[S.CircleCandidate]:
    planes = S.colour_planes(img)
    seeds, grow = S.emphasis_masks(
        planes,
        high=params.emphasis_high,
        low=params.emphasis_low,
        min_value=params.min_value,
        min_saturation=params.min_saturation,
    )
    mask = S.mean_filter(S.hysteresis(seeds, grow), kernel=params.mean_kernel)
    return S.circle_check(S.point_clusters(mask), img, mask, params=params)


def test_circle_check_on_disk_with_seam() -> None:
    img = clutter()
    draw_ball(img, 300.3, 200.6, 40.0)
    cv2.ellipse(img, (300, 200), (22, 32), 30, 0, 360, (230, 235, 235), 2)  # white seam on the ball
    cands = _check(img, PaperParams())
    best = cands[0]
    assert best.passed
    assert math.hypot(best.circle_x_px - 300.3, best.circle_y_px - 200.6) < VISION_DISK_CENTRE_PX
    assert best.radius_px == pytest.approx(40.0, abs=VISION_DISK_RADIUS_PX)
    assert best.fill > 0.95 and best.edge > 0.95 and best.visible == pytest.approx(1.0, abs=0.02)
    assert abs(best.green_red - (215 - 200) / 476) < 0.01


def test_a_whole_ball_outscores_a_larger_disk_cut_by_the_frame_edge() -> None:
    # Issue 3: a lawn or board cut by the frame edge fits a circle mostly outside the
    # picture; a circle larger than any ball the robot follows (65 px) loses evidence
    # with the part out of view (vision.evidence, ``cut_large``).
    img = clutter()
    draw_ball(img, 15.0, 240.0, 80.0)  # about 62 % of its disk in the frame
    draw_ball(img, 400.0, 240.0, 40.0)
    cands = _check(img, PaperParams())
    assert len(cands) == 2
    whole, cut = cands
    assert whole.passed and whole.circle_x_px == pytest.approx(400.0, abs=VISION_DISK_CENTRE_PX)
    assert cut.visible == pytest.approx(0.62, abs=0.03)
    assert whole.score > cut.score
    # The cut disk's measures are as good as the whole one's: only its size and cut differ.
    assert cut.fill > 0.95 and cut.edge > 0.95


def test_circle_check_rejects_a_bar_and_a_cross() -> None:
    img = clutter()
    cv2.rectangle(img, (300, 300), (560, 330), TENNIS_BGR, -1)  # a ball-coloured bar
    cv2.rectangle(img, (60, 120), (200, 140), TENNIS_BGR, -1)  # and a cross
    cv2.rectangle(img, (120, 60), (140, 200), TENNIS_BGR, -1)
    cands = _check(img, PaperParams())
    assert len(cands) == 2
    assert not any(c.passed for c in cands)
    # The bar's rim is not round; the cross's circle (through its four arm ends) is
    # mostly background: a third of it filled, and widely spread colour inside.
    bar = min(cands, key=lambda c: c.roundness)
    cross = max(cands, key=lambda c: c.radius_px)
    assert bar.roundness < 0.3
    assert cross.fill < 0.4 and cross.colour_spread > 0.1


def test_params_validation_and_scaling() -> None:
    with pytest.raises(ValueError, match="emphasis_low"):
        PaperParams(emphasis_low=0.3, emphasis_high=0.2)
    with pytest.raises(ValueError, match="mean_kernel"):
        PaperParams(mean_kernel=4)
    with pytest.raises(ValueError, match="min_radius_px"):
        PaperParams(min_radius_px=300.0)
    with pytest.raises(ValueError, match="min_log_odds must be finite"):
        PaperParams(min_log_odds=float("nan"))
    with pytest.raises(ValueError, match="pixel_scale must be positive"):
        PaperParams(pixel_scale=0.0)
    with pytest.raises(ValueError, match="grow_radii"):
        PaperParams(grow_radii=0.5)
    half = PaperParams().scaled(0.5)
    assert half.min_radius_px == PaperParams().min_radius_px / 2
    assert half.mean_kernel % 2 == 1
    assert half.emphasis_high == PaperParams().emphasis_high
    # The ball model measures radii in full-resolution pixels: a shrunk image says so.
    assert half.pixel_scale == 2.0 and half.scaled(0.5).pixel_scale == 4.0


def test_a_shrunk_ball_scores_as_the_full_size_one() -> None:
    # pixel_scale puts the radius back in full-resolution pixels before the model sees it,
    # so the same ball at half size (FastDetector's coarse search) keeps its log-odds
    # up to what shrinking does to its outline.
    img = draw_ball(clutter(seed=3), 320.0, 240.0, 40.0)
    small = cv2.resize(img, (320, 240), interpolation=cv2.INTER_AREA)
    full = _check(img, PaperParams())[0]
    coarse = PaperParams().scaled(0.5)
    half = _check(small, coarse)[0]
    unscaled = _check(small, dataclasses.replace(coarse, pixel_scale=1.0))[0]
    assert half.radius_px == pytest.approx(20.0, abs=1.0)
    assert half.features(2.0)[6] == pytest.approx(full.features()[6], abs=0.06)  # log radius
    assert abs(half.log_odds - full.log_odds) < abs(unscaled.log_odds - full.log_odds)


def test_centre_of_gravity_is_the_pixel_mean() -> None:
    m = np.zeros((10, 10), np.uint8)
    m[2, 3] = m[4, 7] = 255
    assert S.centre_of_gravity(m) == (5.0, 3.0)  # paper eq. (2): X = sum(x_n) / n
    assert S.centre_of_gravity(np.zeros((4, 4), np.uint8)) is None
