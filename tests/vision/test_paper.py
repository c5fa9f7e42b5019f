"""The detectors on constructed frames: a ball on clutter, empty frames, a ball cut by the edge, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.tolerances import VISION_DISK_CENTRE_PX, VISION_DISK_RADIUS_PX
from tests.vision.scenes import TENNIS_BGR, clutter, disk_mask, draw_ball
from vision import Detection, FastDetector, HsvDetector, PaperDetector, make_detector

DETECTORS = [PaperDetector, FastDetector]


@pytest.mark.parametrize("make", DETECTORS)
@pytest.mark.parametrize(
    ("cx", "cy", "r"), [(320.0, 240.0, 30.0), (101.4, 377.8, 12.0), (480.6, 150.2, 95.0)]
)
def test_disk_on_clutter(make: type, cx: float, cy: float, r: float) -> None:
    img = clutter(seed=int(cx))
    draw_ball(img, cx, cy, r)
    rng = np.random.default_rng(1)
    for _ in range(40):  # green specks: too small for a ball
        x, y = int(rng.integers(0, 630)), int(rng.integers(0, 470))
        img[y : y + 2, x : x + 2] = TENNIS_BGR
    det = make().detect(img)
    assert det.found
    assert det.cx_px is not None and det.cy_px is not None and det.radius_px is not None
    # Paper eq. (2): the centre of gravity of the ball's pixels.
    ys, xs = np.nonzero(disk_mask(480, 640, cx, cy, r))
    assert math.hypot(det.cx_px - xs.mean(), det.cy_px - ys.mean()) < VISION_DISK_CENTRE_PX
    assert math.hypot(det.cx_px - cx, det.cy_px - cy) < VISION_DISK_CENTRE_PX
    assert det.radius_px == pytest.approx(r, abs=VISION_DISK_RADIUS_PX)
    assert det.bbox is not None
    box = [int(xs.min()), int(ys.min()), int(xs.max() - xs.min() + 1), int(ys.max() - ys.min() + 1)]
    # The mean filter's majority vote may shave one pixel off the outline.
    assert np.abs(np.array(det.bbox.as_list()) - box).max() <= 1
    assert det.box_size_px == det.bbox.w
    assert det.x_offset_px == pytest.approx(det.cx_px - 320.0)


@pytest.mark.parametrize("make", DETECTORS)
@pytest.mark.parametrize("colour", [(255, 255, 255), (0, 0, 0), (0, 255, 0), TENNIS_BGR])
def test_uniform_frames_hold_no_ball(make: type, colour: tuple[int, int, int]) -> None:
    img = np.empty((480, 640, 3), np.uint8)
    img[:] = colour
    det = make().detect(img)
    assert det == Detection.missing(640, 480)


def test_hsv_baseline_has_no_shape_check() -> None:
    img = np.empty((480, 640, 3), np.uint8)
    for colour in (TENNIS_BGR, (0, 255, 0)):  # hue 33 and 60, inside the recipe's 29..64
        img[:] = colour
        det = HsvDetector().detect(img)  # the recipe calls the whole frame a ball
        assert det.found and det.bbox is not None and det.bbox.w == 640
    assert not HsvDetector().detect(np.zeros((480, 640, 3), np.uint8)).found


@pytest.mark.parametrize("make", DETECTORS)
@pytest.mark.parametrize(("cx", "cy"), [(12.0, 240.0), (628.0, 200.0), (300.0, 8.0), (320.0, 470.0)])
def test_ball_cut_by_the_frame_edge(make: type, cx: float, cy: float) -> None:
    r = 40.0
    img = clutter(seed=7)
    draw_ball(img, cx, cy, r)
    det = make().detect(img)
    assert det.found and det.radius_px is not None and det.cx_px is not None and det.cy_px is not None
    assert det.radius_px == pytest.approx(r, abs=2 * VISION_DISK_RADIUS_PX)  # fitted to the visible rim
    ys, xs = np.nonzero(disk_mask(480, 640, cx, cy, r))  # the centre of gravity of what is visible
    assert math.hypot(det.cx_px - xs.mean(), det.cy_px - ys.mean()) < VISION_DISK_CENTRE_PX


@pytest.mark.parametrize("make", DETECTORS)
def test_portrait_frame(make: type) -> None:
    img = clutter(640, 480, seed=3)
    draw_ball(img, 240.0, 500.0, 35.0)
    det = make().detect(img)
    assert det.found and det.frame_width == 480 and det.frame_height == 640
    assert det.cx_px == pytest.approx(240.0, abs=VISION_DISK_CENTRE_PX)
    assert det.x_offset_px == pytest.approx(det.cx_px - 240.0)


def test_too_small_and_too_large_balls_are_missed() -> None:
    small = clutter(seed=4)
    draw_ball(small, 300.0, 200.0, 4.0)  # below min_radius_px
    assert not PaperDetector().detect(small).found
    big = clutter(seed=4)
    draw_ball(big, 320.0, 240.0, 230.0)  # above the paper's 210 px
    assert not PaperDetector().detect(big).found
    assert PaperDetector(max_radius_px=300.0).detect(big).found
    near = clutter(seed=4)
    draw_ball(near, 320.0, 240.0, 180.0)  # within the paper's 210 px
    assert PaperDetector().detect(near).found
    assert not PaperDetector(max_radius_px=150.0).detect(near).found


@pytest.mark.parametrize("name", ["paper", "fast", "hsv"])
@pytest.mark.parametrize(
    ("bad", "message"),
    [
        (np.zeros((48, 64), np.uint8), r"shape \(48, 64\) dtype uint8"),
        (np.zeros((48, 64, 4), np.uint8), r"shape \(48, 64, 4\)"),
        (np.zeros((48, 64, 3), np.float32), "dtype float32"),
        ([[1, 2, 3]], "got list"),
        (np.zeros((0, 64, 3), np.uint8), "empty"),
    ],
)
def test_bad_frames_are_value_errors(name: str, bad: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        make_detector(name).detect(bad)  # type: ignore[arg-type]


def test_stages_are_returned_for_inspection() -> None:
    img = clutter()
    draw_ball(img, 200.0, 200.0, 30.0)
    st = PaperDetector().stages(img)
    for plane in (st.keep, st.unknown, st.hysteresis, st.mean):
        assert plane is not None and plane.shape == (480, 640) and plane.dtype == np.uint8
    assert st.emphasis is not None and st.emphasis.dtype == np.float32
    assert st.emphasis_u8().shape == (480, 640)
    labels = st.labels()
    assert labels.shape == (480, 640) and labels[200, 200] > 0 and labels[5, 5] == 0
    assert st.chosen is not None and st.chosen.passed and st.candidates[0] is st.chosen


def test_overrides_and_unknown_parameter() -> None:
    assert PaperDetector(min_log_odds=2.5).params.log_odds_threshold == 2.5
    assert PaperDetector().params.log_odds_threshold == PaperDetector().params.ball_model.min_log_odds
    with pytest.raises(ValueError, match="unknown parameter"):
        PaperDetector(nonsense=1.0)
    with pytest.raises(ValueError, match="unknown detector"):
        make_detector("hough")
