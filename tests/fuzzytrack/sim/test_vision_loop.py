"""Vision in the loop: rendered frames through the real detector agree with the pinhole geometry."""

from __future__ import annotations

import numpy as np
import pytest

from fuzzy.crisp import CrispController
from fuzzytrack.sim import CameraParams, load_scenarios, simulate
from fuzzytrack.sim.camera import project_ball_scalar
from fuzzytrack.sim.render import SceneRenderer, VisionSensor

P = CameraParams()


def test_render_is_a_seeded_bgr_frame() -> None:
    r = SceneRenderer(P, seed=1)
    a = r.render((0, 0, 0), (1.0, 0.0), frame_index=3)
    assert a.shape == (480, 640, 3) and a.dtype == np.uint8
    np.testing.assert_array_equal(a, SceneRenderer(P, seed=1).render((0, 0, 0), (1.0, 0.0), frame_index=3))
    assert not np.array_equal(a, r.render((0, 0, 0), (1.0, 0.0), frame_index=4))  # fresh sensor noise
    dim = r.render((0, 0, 0), (1.0, 0.0), lighting=0.4, frame_index=3)
    assert dim.mean() == pytest.approx(0.4 * a.mean(), rel=0.1)


@pytest.mark.parametrize(("ball", "lighting"), [((1.0, -0.1), 1.0), ((0.7, 0.12), 1.0), ((1.2, 0.2), 0.45)])
def test_detector_on_rendered_frames_matches_geometry(ball: tuple[float, float], lighting: float) -> None:
    sensor = VisionSensor(P, seed=2)
    found, x, box = sensor.measure(0, (0.0, 0.0, 0.0), ball, True, lighting)
    ok, x_true, box_true = project_ball_scalar(P, (0.0, 0.0, 0.0), ball)
    assert ok and found == 1.0
    assert x == pytest.approx(x_true, abs=4.0)
    assert box == pytest.approx(box_true, rel=0.15)


def test_hidden_ball_is_not_detected() -> None:
    sensor = VisionSensor(P, seed=2)
    assert sensor.measure(0, (0.0, 0.0, 0.0), (1.0, 0.0), False, 1.0)[0] == 0.0


@pytest.mark.slow
def test_vision_in_the_loop_run_tracks_the_ball() -> None:
    sc = load_scenarios()["lighting_change"]
    run = simulate(sc, CrispController(), sensor=VisionSensor(P, seed=sc.seed))
    assert run.vision
    # The detector sees the ball in most frames, dim light included.
    assert run.found[1:].mean() > 0.8
    assert run.ball_distance_m[-1] < run.ball_distance_m[0] - 0.3
