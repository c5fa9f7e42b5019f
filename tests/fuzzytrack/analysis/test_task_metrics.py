"""fuzzytrack.analysis.metrics: each task metric on hand-made trajectories with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fuzzytrack.analysis.metrics import TaskSettings, stop_distance_m, task_metrics
from fuzzytrack.sim.batch import project_rows
from fuzzytrack.sim.camera import CameraParams

DT = 1.0 / 30.0
N = 90
T = np.arange(N) * DT
ST = TaskSettings(stop_distance_m=0.35, lens_forward_m=0.1, contact_m=0.16, metres_per_step=0.0005)


def run(**kw):  # type: ignore[no-untyped-def]
    """A robot at rest at the origin facing +x, the ball 0.35 m ahead (in the zone), unless overridden."""
    base = {
        "x_m": np.zeros(N),
        "y_m": np.zeros(N),
        "theta_rad": np.zeros(N),
        "left_sps": np.zeros(N),
        "right_sps": np.zeros(N),
        "ball_x_m": np.full(N, 0.35),
        "ball_y_m": np.zeros(N),
        "in_view": np.ones(N, bool),
        "seen_found": np.ones(N, bool),
        "left_rate": np.zeros(N),
        "right_rate": np.zeros(N),
        "command": None,
    }
    base.update(kw)
    return task_metrics(T, settings=ST, **base)


def test_stop_distance_gives_the_paper_box() -> None:
    cam = CameraParams()
    d = stop_distance_m(cam)
    ok, x, box = project_rows(cam, np.zeros(1), np.zeros(1), np.zeros(1), np.array([d]), np.zeros(1))
    assert ok[0] and box[0] == pytest.approx(136.0, abs=1e-6) and x[0] == pytest.approx(0.0)


def test_dwell_of_exactly_one_second_succeeds_one_frame_short_does_not() -> None:
    far = np.full(N, 2.0)
    # In the zone on frames 10..40: t_40 - t_10 = 1.0 s -> success when the dwell completes.
    bx = far.copy()
    bx[10:41] = 0.35
    m = run(ball_x_m=bx)
    assert m.success[0] and not m.censored[0]
    assert m.time_to_success_s[0] == pytest.approx(40 * DT)
    assert m.fraction_in_zone[0] == pytest.approx(31 / N)
    # Frames 10..39: 29/30 s, one frame short.
    bx = far.copy()
    bx[10:40] = 0.35
    short = run(ball_x_m=bx)
    assert not short.success[0] and short.censored[0] and math.isnan(short.time_to_success_s[0])


def test_zone_is_bearing_and_distance() -> None:
    # 8 degrees off (tolerance 7.5) at the stop distance from the lens: never in the zone.
    a = math.radians(8.0)
    m = run(ball_x_m=np.full(N, 0.1 + 0.25 * math.cos(a)), ball_y_m=np.full(N, 0.25 * math.sin(a)))
    assert m.fraction_in_zone[0] == 0.0
    # Straight ahead but 0.11 m too far (tolerance 0.10 m).
    assert run(ball_x_m=np.full(N, 0.46)).fraction_in_zone[0] == 0.0
    assert run(ball_x_m=np.full(N, 0.44)).fraction_in_zone[0] == 1.0


def test_a_lost_frame_carries_the_penalty() -> None:
    a = math.radians(10.0)
    bx, by = np.full(N, 0.1 + math.cos(a)), np.full(N, math.sin(a))  # 10 degrees off, seen from the lens
    view = np.ones(N, bool)
    view[:30] = False  # a third of the run out of view: 30 degrees each
    m = run(ball_x_m=bx, ball_y_m=by, in_view=view)
    assert m.rms_bearing_deg[0] == pytest.approx(math.sqrt((30 * 30.0**2 + 60 * 10.0**2) / N))
    assert m.rms_distance_m[0] == pytest.approx(math.hypot(bx[0], by[0]) - 0.35)


def test_window_start_leaves_out_early_frames_for_every_controller() -> None:
    view = np.ones(N, bool)
    view[:30] = False
    st = TaskSettings(**{**{f: getattr(ST, f) for f in ST.__dataclass_fields__}, "window_start_s": 1.0})
    base = run(in_view=view)
    assert base.rms_bearing_deg[0] == pytest.approx(math.sqrt(30 * 900 / N))
    m = task_metrics(
        T,
        settings=st,
        x_m=np.zeros(N),
        y_m=np.zeros(N),
        theta_rad=np.zeros(N),
        left_sps=np.zeros(N),
        right_sps=np.zeros(N),
        ball_x_m=np.full(N, 0.35),
        ball_y_m=np.zeros(N),
        in_view=view,
        seen_found=np.ones(N, bool),
        left_rate=np.zeros(N),
        right_rate=np.zeros(N),
        command=None,
    )
    assert m.rms_bearing_deg[0] == pytest.approx(0.0)


def test_smoothness_rate_total_variation_and_wheel_jerk() -> None:
    left = np.zeros(N)
    left[30:] = 0.5  # one step of 0.5 on the left wheel
    right = np.where(np.arange(N) % 2 == 0, 0.1, -0.1)  # flicker: 89 changes of 0.2
    m = run(left_rate=left, right_rate=right)
    assert m.rate_tv_per_s[0] == pytest.approx((0.5 + 89 * 0.2) / ((N - 1) * DT))
    # Rim speed cubic in time, v = c t^3 (m/s): the third difference over dt^3 is 6 c exactly.
    c = 0.2
    sps = c * T**3 / ST.metres_per_step
    j = run(left_sps=sps, right_sps=sps)
    assert j.wheel_jerk_rms_mps3[0] == pytest.approx(6 * c, rel=1e-6)


def test_letter_switches_only_for_letter_controllers() -> None:
    letters = np.array(["F"] * 45 + ["S"] * 45)
    assert run(command=letters).letter_switches_per_s[0] == pytest.approx(1 / ((N - 1) * DT))
    assert math.isnan(run(command=np.array([""] * N)).letter_switches_per_s[0])


def test_ball_running_into_a_still_robot_is_not_an_approach_contact() -> None:
    # Robot still; the ball rolls in to 0.1 m from the axle.
    bx = np.linspace(1.0, 0.1, N)
    m = run(ball_x_m=bx)
    assert m.ball_contact[0] and not m.approach_contact[0]
    assert math.isnan(m.approach_min_distance_m[0])  # never drove toward it: undefined, not "safe"
    # Robot driving forward at 0.1 m/s onto a ball at rest 0.4 m ahead (it ends 0.30 m on).
    speed = np.full(N, 0.1 / ST.metres_per_step)
    x = 0.1 * T
    m2 = run(x_m=x, left_sps=speed, right_sps=speed, ball_x_m=np.full(N, 0.4))
    assert m2.approach_contact[0] and not m2.ball_contact[0]
    assert m2.approach_min_distance_m[0] == pytest.approx(0.4 - x[-1])


def test_lost_fraction_counts_what_the_controller_saw() -> None:
    seen = np.ones(N, bool)
    seen[::3] = False
    assert run(seen_found=seen).lost_fraction[0] == pytest.approx(30 / N)
