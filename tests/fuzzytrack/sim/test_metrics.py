"""fuzzytrack.sim.metrics: each metric on hand-built traces with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fuzzytrack.sim.metrics import MetricSettings, compute_metrics, motion_class

T = np.arange(11) * 0.1  # 1 s at 10 Hz


def metrics(**kw):  # type: ignore[no-untyped-def]
    base = {
        "x_offset_px": np.zeros(11),
        "box_size_px": np.full(11, 136.0),
        "found": np.ones(11, bool),
        "left_rate": np.zeros(11),
        "right_rate": np.zeros(11),
    }
    base.update({k: v for k, v in kw.items() if k in base})
    extra = {k: v for k, v in kw.items() if k not in base}
    return compute_metrics(
        T,
        base["x_offset_px"],
        base["box_size_px"],
        base["found"],
        base["left_rate"],
        base["right_rate"],
        **extra,
    )


def test_time_to_acquire_is_first_frame_in_both_bands() -> None:
    x = np.array([200, 150, 80, 71, 70, 10, 0, 0, 0, 0, 0], float)
    box = np.array([50, 60, 131, 140, 129, 135, 136, 136, 136, 136, 136], float)
    # frame 3: |x| = 71 > 70; frame 4: box 129 < 130; frame 5: both inside.
    m = metrics(x_offset_px=x, box_size_px=box)
    assert m.time_to_acquire_s == pytest.approx(0.5)
    assert m.rms_x_offset_px == pytest.approx(math.sqrt(10**2 / 6))
    assert m.rms_box_error_px == pytest.approx(math.sqrt(1 / 6))


def test_never_acquired_is_nan() -> None:
    m = metrics(box_size_px=np.full(11, 60.0))
    assert (
        math.isnan(m.time_to_acquire_s) and math.isnan(m.rms_x_offset_px) and math.isnan(m.rms_box_error_px)
    )


def test_rms_skips_frames_without_ball() -> None:
    x = np.array([0, 30, 0, 0, 0, 0, 0, 0, 0, 0, -40], float)
    found = np.ones(11, bool)
    found[1] = False
    m = metrics(x_offset_px=x, found=found)
    assert m.rms_x_offset_px == pytest.approx(math.sqrt(40**2 / 10))
    assert m.rms_x_in_view_px == pytest.approx(math.sqrt(40**2 / 10))
    assert m.lost_s == pytest.approx(0.1)


def test_rms_in_view_is_defined_without_acquisition() -> None:
    x = np.array([0, 0, 30, -30, 30, -30, 30, -30, 30, -30, 30], float)
    found = np.r_[np.zeros(2, bool), np.ones(9, bool)]
    m = metrics(x_offset_px=x, box_size_px=np.full(11, 60.0), found=found)
    assert math.isnan(m.rms_x_offset_px)
    assert m.rms_x_in_view_px == pytest.approx(30.0)


def test_switches_count_motion_class_changes() -> None:
    # F F L L F F R R S S S: classes change 4 times in 1 s.
    pairs = [(0.7, 0.7)] * 2 + [(-0.4, 0.4)] * 2 + [(0.7, 0.7)] * 2 + [(0.4, -0.4)] * 2 + [(0, 0)] * 3
    left, right = np.array(pairs).T
    letters = np.array(list("FFLLFFRRSSS"))
    m = metrics(left_rate=left, right_rate=right, command=letters)
    assert m.switches_per_s == pytest.approx(4.0)
    assert m.letter_switches_per_s == pytest.approx(4.0)
    assert m.turn_reversals_per_s == pytest.approx(1.0)  # L ... R: one reversal; F and S hold the direction
    # Total variation: |0.7-(-0.4)| + |0.7-0.4| + ... summed over both wheels.
    tv = np.abs(np.diff(left)).sum() + np.abs(np.diff(right)).sum()
    assert m.rate_tv_per_s == pytest.approx(tv)


def test_small_continuous_wiggles_are_not_switches() -> None:
    left = 0.5 + 0.03 * np.sin(np.arange(11))
    right = 0.5 - 0.03 * np.sin(np.arange(11))
    m = metrics(left_rate=left, right_rate=right)
    assert m.switches_per_s == 0.0  # turn rate stays inside the 0.05 dead band
    assert m.turn_reversals_per_s == 0.0
    assert m.rate_tv_per_s > 0
    assert math.isnan(m.letter_switches_per_s)
    assert motion_class(0.5, 0.5) != motion_class(-0.5, -0.5) != motion_class(0.0, 0.0)


def test_min_distance_and_collision_threshold() -> None:
    d = np.linspace(1.0, 0.2, 11)
    m = metrics(ball_distance_m=d)
    assert m.min_distance_m == pytest.approx(0.2) and not m.collision
    m = metrics(ball_distance_m=np.r_[d[:-1], 0.16])
    assert m.collision  # 0.16 < 0.13 + 0.0335
    assert MetricSettings().collision_distance_m == pytest.approx(0.1635)
    assert math.isnan(metrics().min_distance_m) and not metrics().collision


def test_lost_time_uses_what_the_controller_saw() -> None:
    seen = np.ones(11, bool)
    seen[3:7] = False
    m = metrics(seen_found=seen)
    assert m.lost_s == pytest.approx(0.4)


def test_shape_mismatch_names_the_signal() -> None:
    with pytest.raises(ValueError, match="box_size_px"):
        compute_metrics(T, np.zeros(11), np.zeros(5), np.ones(11, bool), np.zeros(11), np.zeros(11))
