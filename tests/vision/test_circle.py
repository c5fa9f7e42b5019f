"""Clusters and the circle check (vision.circle) on constructed frames with known answers."""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np
import numpy.typing as npt
import pytest

from tests.tolerances import VISION_DISK_CENTRE_PX, VISION_DISK_RADIUS_PX
from tests.vision.scenes import TENNIS_BGR, clutter, disk_mask, draw_ball
from vision import FastDetector, PaperDetector
from vision.circle import CircleCandidate, circle_check, point_clusters
from vision.colour import colour_planes, emphasis_masks, hysteresis, mean_filter
from vision.params import PaperParams


def _check(img: np.ndarray, params: PaperParams) -> list[CircleCandidate]:
    planes = colour_planes(img)
    seeds, grow = emphasis_masks(
        planes,
        high=params.emphasis_high,
        low=params.emphasis_low,
        min_value=params.min_value,
        min_saturation=params.min_saturation,
    )
    mask = mean_filter(hysteresis(seeds, grow), kernel=params.mean_kernel)
    return circle_check(point_clusters(mask), img, mask, params=params)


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
