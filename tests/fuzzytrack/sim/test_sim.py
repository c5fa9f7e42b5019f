"""fuzzytrack.sim: plant against closed-form motion, camera against hand geometry, scenarios, seeds."""

from __future__ import annotations

import json
import math
from pathlib import Path

import control as ct
import numpy as np
import pytest

from fuzzy.crisp import CrispController
from fuzzytrack.sim import (
    CameraParams,
    DriveParams,
    GeometricSensor,
    ScenarioError,
    SimConfig,
    load_scenarios,
    make_plant,
    project_ball,
    simulate,
)
from fuzzytrack.sim.camera import project_ball_scalar
from fuzzytrack.sim.run import save_run

IDEAL = DriveParams(accel_sps2=math.inf, rate_codes=0)
DT = 1.0 / 30.0


def drive(
    params: DriveParams, left: float, right: float, seconds: float, x0: tuple[float, ...] = (0, 0, 0, 0, 0)
):
    plant = make_plant(params, dt=DT)
    t = np.arange(round(seconds / DT) + 1) * DT
    u = np.vstack([np.full(t.shape, left), np.full(t.shape, right)])
    return ct.input_output_response(plant, t, u, list(x0))


def test_straight_line_is_v_times_t() -> None:
    r = drive(IDEAL, 0.5, 0.5, 2.0)
    v = 0.5 * IDEAL.max_speed_mps
    t = r.time
    # State k is the pose at t_k; the command applied from t_0 on at constant speed.
    np.testing.assert_allclose(r.outputs[0], v * t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.outputs[1], 0.0, atol=1e-12)
    np.testing.assert_allclose(r.outputs[2], 0.0, atol=1e-12)


def test_straight_line_with_acceleration_ramp_is_trapezoid() -> None:
    p = DriveParams(rate_codes=0)  # the firmware's 3937 steps/s^2
    r = drive(p, 1.0, 1.0, 1.0)
    a = p.accel_sps2 * p.metres_per_step  # m/s^2 at the rim
    v_max = p.max_speed_mps
    t_ramp = v_max / a
    t = r.time
    closed = np.where(t <= t_ramp, 0.5 * a * t**2, 0.5 * a * t_ramp**2 + v_max * (t - t_ramp))
    # In a straight line the mean speed of each sub-step integrates the ramp exactly.
    np.testing.assert_allclose(r.outputs[0], closed, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(r.outputs[3], np.minimum(p.accel_sps2 * t, p.max_step_rate_sps), atol=1e-9)


def test_spin_in_place_keeps_position() -> None:
    r = drive(IDEAL, 0.5, -0.5, 1.5)
    omega = -2 * 0.5 * IDEAL.max_speed_mps / IDEAL.wheel_base_m
    np.testing.assert_allclose(r.outputs[2], omega * r.time, atol=1e-12)
    np.testing.assert_allclose(r.outputs[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(r.outputs[1], 0.0, atol=1e-12)


def test_arc_matches_circle() -> None:
    r = drive(IDEAL, 0.3, 0.6, 3.0)
    vl, vr = 0.3 * IDEAL.max_speed_mps, 0.6 * IDEAL.max_speed_mps
    omega = (vr - vl) / IDEAL.wheel_base_m
    radius = IDEAL.wheel_base_m / 2 * (vr + vl) / (vr - vl)
    t = r.time
    np.testing.assert_allclose(r.outputs[0], radius * np.sin(omega * t), atol=1e-12)
    np.testing.assert_allclose(r.outputs[1], radius * (1 - np.cos(omega * t)), atol=1e-12)
    np.testing.assert_allclose(r.outputs[2], omega * t, atol=1e-12)


def test_defaults_are_the_firmware_rate_generator() -> None:
    # firmware/src/config.h: STEP_MAX_HZ 1000, one code (1000/127 steps/s) per 2 ms ramp tick.
    from fuzzytrack.sim.stepgen import DEFAULT_CONFIG, StepGenConfig

    p = DriveParams()
    assert p.max_step_rate_sps == DEFAULT_CONFIG.max_rate_steps_per_s == 1000.0
    assert p.accel_sps2 == DEFAULT_CONFIG.accel_steps_per_s2
    slow = DriveParams.from_stepgen(StepGenConfig(max_step_hz=500))
    assert slow.max_step_rate_sps == pytest.approx(500.0) and slow.accel_sps2 == pytest.approx(
        3937.0 / 2, rel=1e-3
    )
    assert p.accel_sps2 == pytest.approx(3937.0, abs=0.1)
    assert p.max_step_rate_sps / p.accel_sps2 == pytest.approx(0.254)
    assert p.max_speed_mps == pytest.approx(0.503, abs=0.001)


def test_commands_are_quantised_to_int8_codes() -> None:
    p = DriveParams(accel_sps2=math.inf)
    r = drive(p, 0.5, 0.5, 0.5)
    assert r.outputs[3][-1] == pytest.approx(round(0.5 * 127) / 127 * 1000.0)


def test_rates_beyond_one_are_clipped_to_max_step_rate() -> None:
    r = drive(IDEAL, 3.0, 3.0, 1.0)
    np.testing.assert_allclose(r.outputs[3][1:], IDEAL.max_step_rate_sps)


def test_drive_params_reject_nonsense() -> None:
    with pytest.raises(ValueError, match="wheel_base_m"):
        DriveParams(wheel_base_m=0)


# --- camera -------------------------------------------------------------------------------------

LEVEL = CameraParams(tilt_deg=0.0, forward_m=0.0, height_m=0.067 / 2)  # lens at the ball centre's height


def test_focal_length_from_fov() -> None:
    assert CameraParams().focal_px == pytest.approx(320 / math.tan(math.radians(30)), rel=1e-12)  # 554.26 px


def test_ball_straight_ahead_by_hand() -> None:
    # Hand geometry: a sphere of radius R at distance Z subtends a half-angle asin(R / Z);
    # its image edges are f tan(±asin(R / Z)) from the centre column.
    f, r_m, z = LEVEL.focal_px, 0.0335, 1.0
    width = 2 * f * math.tan(math.asin(r_m / z))
    assert width == pytest.approx(37.15, abs=0.01)
    p = project_ball(LEVEL, 0.0, 0.0, 0.0, z, 0.0)
    assert bool(p.found)
    assert float(p.box_size_px) == pytest.approx(width, rel=1e-12)
    assert float(p.x_offset_px) == pytest.approx(0.0, abs=1e-12)
    assert float(p.cy_px) == pytest.approx(240.0, abs=1e-9)


@pytest.mark.parametrize("bearing_deg", [-20.0, -5.0, 10.0, 25.0])
def test_ball_off_axis_edges_by_hand(bearing_deg: float) -> None:
    # In the horizontal plane through the lens the edges are at bearings beta ± asin(R / rho).
    f, r_m, rho = LEVEL.focal_px, 0.0335, 1.3
    b = math.radians(bearing_deg)
    a = math.asin(r_m / rho)
    # Positive bearing is to the robot's left (counter-clockwise), i.e. negative x_offset_px.
    left_edge, right_edge = -f * math.tan(b + a), -f * math.tan(b - a)
    p = project_ball(LEVEL, 0.0, 0.0, 0.0, rho * math.cos(b), rho * math.sin(b))
    assert float(p.box_size_px) == pytest.approx(right_edge - left_edge, rel=1e-9)
    assert float(p.x_offset_px) == pytest.approx((left_edge + right_edge) / 2, rel=1e-9)


def test_ball_outside_the_view_or_behind_is_not_found() -> None:
    p = CameraParams()
    assert not bool(project_ball(p, 0, 0, 0, -1.0, 0.0).found)  # behind
    assert not bool(project_ball(p, 0, 0, 0, 0.5, 2.0).found)  # far to the left, out of the 60 deg view
    assert not bool(project_ball(p, 0, 0, 0, 0.16, 0.0).found)  # under the lens, below the frame


def test_ball_cut_by_the_frame_edge_is_clipped() -> None:
    p = CameraParams()
    # Put the ball's centre exactly on the right edge: about half of it is visible.
    f = p.focal_px
    rho = 1.0
    full = project_ball(p, 0, 0, 0, rho, 0.0)
    edge_bearing = -math.atan(320 / f)
    cut = project_ball(p, 0, 0, 0, p.forward_m + rho * math.cos(edge_bearing), rho * math.sin(edge_bearing))
    assert bool(cut.found)
    assert 0.35 * float(full.box_size_px) < float(cut.box_size_px) < 0.65 * float(full.box_size_px)
    assert float(cut.x_offset_px) + float(cut.box_size_px) / 2 == pytest.approx(320.0)


def test_scalar_and_vector_projection_agree() -> None:
    rng = np.random.default_rng(0)
    p = CameraParams()
    n = 400
    x, y, th = rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), rng.uniform(-np.pi, np.pi, n)
    bx, by = rng.uniform(-2, 2, n), rng.uniform(-2, 2, n)
    vec = project_ball(p, x, y, th, bx, by)
    assert 50 < int(vec.found.sum()) < n
    for i in range(n):
        found, xo, box = project_ball_scalar(p, (x[i], y[i], th[i]), (bx[i], by[i]))
        assert found == bool(vec.found[i])
        if found:
            assert xo == pytest.approx(float(vec.x_offset_px[i]), abs=1e-9)
            assert box == pytest.approx(float(vec.box_size_px[i]), abs=1e-9)


def test_geometric_sensor_is_seeded_and_drops_frames() -> None:
    p = CameraParams(dropout_prob=0.2)
    a = GeometricSensor(p, n_frames=2000, seed=3)
    b = GeometricSensor(p, n_frames=2000, seed=3)
    c = GeometricSensor(p, n_frames=2000, seed=4)
    pose, ball = (0.0, 0.0, 0.0), (1.2, 0.1)
    ma = [a.measure(k, pose, ball, True, 1.0) for k in range(2000)]
    assert ma == [b.measure(k, pose, ball, True, 1.0) for k in range(2000)]
    assert ma != [c.measure(k, pose, ball, True, 1.0) for k in range(2000)]
    dropped = sum(m[0] == 0.0 for m in ma) / 2000
    assert 0.17 < dropped < 0.23
    xs = np.array([m[1] for m in ma if m[0]])
    truth = project_ball_scalar(p, pose, ball)[1]
    assert abs(xs.mean() - truth) < 0.3
    assert xs.std() == pytest.approx(p.noise_x_px, rel=0.1)
    assert a.measure(5, pose, ball, False, 1.0) == (0.0, 0.0, 0.0)  # occluded


# --- scenarios and closed loop -------------------------------------------------------------------


def test_default_scenarios_cover_the_issue() -> None:
    sc = load_scenarios()
    assert {
        "static_off_centre",
        "crossing",
        "zigzag",
        "circling",
        "approach_retreat",
        "hidden_2s",
        "lighting_change",
    } <= set(sc)
    hidden = sc["hidden_2s"]
    t = np.arange(0, 15, 0.1)
    assert (~hidden.ball_visible(t)).sum() * 0.1 == pytest.approx(2.0, abs=0.11)
    assert sc["lighting_change"].vision
    assert sc["lighting_change"].lighting_level(5.0) == pytest.approx(0.3)
    bx, by = sc["circling"].ball_xy(np.linspace(0, 30, 50))
    np.testing.assert_allclose(np.hypot(bx, by), 0.8)


def test_user_scenario_file_extends_and_replaces(tmp_path: Path) -> None:
    f = tmp_path / "mine.json"
    f.write_text(
        json.dumps(
            [
                {"name": "mine", "duration_s": 3, "seed": 9, "ball": {"type": "static", "x_m": 1, "y_m": 0}},
                {
                    "name": "crossing",
                    "duration_s": 2,
                    "seed": 1,
                    "ball": {"type": "static", "x_m": 2, "y_m": 0},
                },
            ]
        )
    )
    sc = load_scenarios([f])
    assert sc["mine"].seed == 9 and sc["crossing"].duration_s == 2
    assert "zigzag" in sc


@pytest.mark.parametrize(
    ("entry", "field"),
    [
        (
            {"name": "a", "duration_s": -1, "seed": 1, "ball": {"type": "static", "x_m": 1, "y_m": 0}},
            "duration_s",
        ),
        ({"name": "a", "duration_s": 1, "seed": 1, "ball": {"type": "orbit"}}, "ball.type"),
        ({"name": "a", "duration_s": 1, "seed": 1, "ball": {"type": "static", "x_m": 1}}, "y_m"),
        ({"name": "a", "duration_s": 1, "seed": "x", "ball": {"type": "static", "x_m": 1, "y_m": 0}}, "seed"),
        ({"name": "a b", "duration_s": 1, "seed": 1, "ball": {"type": "static", "x_m": 1, "y_m": 0}}, "name"),
    ],
)
def test_bad_scenario_names_file_and_field(tmp_path: Path, entry: dict[str, object], field: str) -> None:
    f = tmp_path / "bad.json"
    f.write_text(json.dumps({"scenarios": [entry]}))
    with pytest.raises(ScenarioError, match=field.replace(".", r"\.")) as info:
        load_scenarios([f], include_default=False)
    assert "bad.json" in str(info.value) and "scenario 0" in str(info.value)


def test_bad_json_names_line(tmp_path: Path) -> None:
    f = tmp_path / "broken.json"
    f.write_text('{"scenarios": [\n  {"name": }\n]}')
    with pytest.raises(ScenarioError, match=r"broken\.json:2"):
        load_scenarios([f], include_default=False)


def test_same_seed_same_run_and_other_seed_differs() -> None:
    from dataclasses import replace

    sc = load_scenarios()["zigzag"]
    a = simulate(sc, CrispController())
    b = simulate(sc, CrispController())
    for name in ("x_m", "y_m", "theta_rad", "x_offset_px", "box_size_px", "left_rate", "right_rate"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    np.testing.assert_array_equal(a.command, b.command)
    c = simulate(replace(sc, seed=sc.seed + 1), CrispController())
    assert not np.array_equal(a.x_offset_px, c.x_offset_px)


def test_closed_loop_turns_toward_and_approaches_a_static_ball() -> None:
    sc = load_scenarios()["static_off_centre"]  # ball ahead and to the right
    run = simulate(sc, CrispController())
    assert run.command[1] == "R"  # first decision (one frame of latency): turn right
    assert run.theta_rad[30] < 0  # clockwise
    d = run.ball_distance_m
    assert d[-1] < d[0] - 0.8
    assert run.command[-1] == "S"
    # One frame of latency: the decision at frame k uses what the camera saw at k - 1.
    assert not run.found[0]


def test_latency_zero_and_two_frames() -> None:
    from dataclasses import replace

    sc = load_scenarios()["static_off_centre"]
    base = SimConfig()
    for lat in (0, 2):
        cfg = replace(
            base,
            camera=replace(base.camera, latency_frames=lat, noise_x_px=0, noise_box_px=0, dropout_prob=0),
        )
        run = simulate(sc, CrispController(), config=cfg)
        first = int(np.argmax(run.found))
        assert first == lat


def test_run_log_round_trip_keeps_metrics(tmp_path: Path) -> None:
    from fuzzytrack.analysis.compare import trace_from_log
    from fuzzytrack.runlog import read_runlog
    from fuzzytrack.sim.metrics import metrics_of_run

    sc = load_scenarios()["hidden_2s"]
    run = simulate(sc, CrispController())
    path = save_run(run, tmp_path / "run.jsonl")
    log = read_runlog(path)
    assert log.header.scenario is not None and log.header.scenario["name"] == "hidden_2s"
    assert len(log.records) == len(run)
    _, metrics = trace_from_log(log)
    assert metrics is not None
    expected = metrics_of_run(run).as_dict()
    for k, v in metrics.as_dict().items():
        if isinstance(v, float) and math.isnan(v):
            assert math.isnan(expected[k]), k
        else:
            assert v == pytest.approx(expected[k], rel=1e-9), k
