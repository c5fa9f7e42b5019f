"""Circle geometry (vision.circlefit) against exact circles."""

from __future__ import annotations

import numpy as np
import pytest

from vision.circlefit import fit_circle


def test_fit_circle_exact_and_degenerate() -> None:
    t = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    fit = fit_circle(np.c_[100 + 25 * np.cos(t), 50 + 25 * np.sin(t)])
    assert fit == pytest.approx((100.0, 50.0, 25.0), abs=1e-9)
    arc = fit_circle(np.c_[100 + 25 * np.cos(t[:10]), 50 + 25 * np.sin(t[:10])])  # a quarter arc
    assert arc == pytest.approx((100.0, 50.0, 25.0), abs=1e-6)
    assert fit_circle(np.c_[np.arange(6.0), 2 * np.arange(6.0)]) is None  # collinear
    assert fit_circle(np.zeros((2, 2))) is None
