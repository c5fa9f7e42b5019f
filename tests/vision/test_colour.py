"""Stages 1-4 (vision.colour) on constructed inputs with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from vision.colour import (
    colour_planes,
    drop_dark_and_unsaturated,
    emphasis_masks,
    green_emphasis,
    hysteresis,
    mean_filter,
    overexposed,
)


def _e_ref(bgr: np.ndarray) -> np.ndarray:
    """Paper eq. (1), G' = (G - R) + (G - B), over R + G + B + 1, in float64."""
    f = bgr.astype(np.float64)
    b, g, r = f[..., 0], f[..., 1], f[..., 2]
    return np.maximum(0.0, (2 * g - r - b) / (r + g + b + 1.0))


def test_green_emphasis_known_colours() -> None:
    px = np.array([[[0, 255, 0], [255, 255, 255], [0, 0, 0], [255, 0, 255], [60, 215, 200]]], np.uint8)
    e = green_emphasis(px)[0]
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
    seeds, grow = emphasis_masks(colour_planes(img), high=0.2, low=0.1, min_value=40, min_saturation=0.1)
    np.testing.assert_array_equal(seeds > 0, (e >= 0.2) & kept)
    np.testing.assert_array_equal(grow > 0, (e >= 0.1) & kept)
    keep = drop_dark_and_unsaturated(colour_planes(img), min_value=40, min_saturation=0.1)
    np.testing.assert_array_equal(keep > 0, kept)


def test_dark_and_white_pixels_are_dropped() -> None:
    px = np.array([[[10, 30, 10], [240, 250, 240], [60, 215, 200]]], np.uint8)  # dark green, white, ball
    keep = drop_dark_and_unsaturated(colour_planes(px), min_value=40, min_saturation=0.1)
    assert keep.tolist() == [[0, 0, 255]]


def test_overexposed_marks_clipped_pixels() -> None:
    px = np.array([[[10, 250, 10], [249, 249, 249], [255, 0, 0]]], np.uint8)
    assert overexposed(px).tolist() == [[255, 0, 255]]


def test_hysteresis_keeps_only_seeded_regions() -> None:
    grow = np.zeros((20, 40), np.uint8)
    grow[2:8, 2:12] = 255  # region with a seed
    grow[12:18, 20:30] = 255  # region without one
    seeds = np.zeros_like(grow)
    seeds[4, 5] = 255
    seeds[15, 35] = 255  # a seed outside the growth mask grows nothing
    out = hysteresis(seeds, grow)
    assert (out[2:8, 2:12] == 255).all()
    assert (out[12:18, 20:30] == 0).all()
    assert out.sum() == 255 * 60
    assert (grow[2:8, 2:12] == 255).all()  # the input is left as it was


def test_mean_filter_removes_speck_and_closes_gap() -> None:
    m = np.zeros((30, 30), np.uint8)
    m[5, 5] = 255  # lone speck
    m[10:25, 10:25] = 255
    m[10:25, 17] = 0  # one-pixel gap through the square
    out = mean_filter(m, kernel=5)
    assert out[5, 5] == 0
    assert (out[12:23, 17] == 255).all()
