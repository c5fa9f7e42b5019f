"""Stage 7 (vision.box): the centre of gravity and the box grown over a shaded side."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tests.vision.scenes import clutter, draw_ball
from vision import PaperDetector
from vision.box import centre_of_gravity


def test_centre_of_gravity_is_the_pixel_mean() -> None:
    m = np.zeros((10, 10), np.uint8)
    m[2, 3] = m[4, 7] = 255
    assert centre_of_gravity(m) == (5.0, 3.0)  # paper eq. (2): X = sum(x_n) / n
    assert centre_of_gravity(np.zeros((4, 4), np.uint8)) is None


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
