"""PaperParams (vision.params): validation and scaling."""

from __future__ import annotations

import pytest

from vision.params import PaperParams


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
