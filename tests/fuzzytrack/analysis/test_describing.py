"""fuzzytrack.analysis.describing: describing functions (relay, dead zone, rate limit), harmonic balance,
the yaw loop's limit cycles predicted against simulated, and the labels of a simulated run."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest
from scipy.optimize import brentq

from fuzzy.crisp import CrispController
from fuzzy.decision import CommandRates
from fuzzytrack.analysis.describing import (
    CameraMap,
    DeadZoneRelay,
    RateLimitedStaircase,
    YawLoopModel,
    analyse_yaw_loop,
    harmonic_balance,
    predict_limit_cycle,
    ramp_slew_per_s,
    simulate_yaw,
    yaw_loop_model,
)
from fuzzytrack.sim import SimConfig
from fuzzytrack.sim.camera import project_ball
from tests.tolerances import (
    DF_AMPLITUDE_TARGET,
    DF_CLOSED_FORM_TOL,
    DF_STAIRCASE_TOL,
    DF_TIME_DOMAIN_TOL,
)

RHO = ramp_slew_per_s(SimConfig())  # the firmware ramp, 3.94 full scale per second


def _yaw_relay(m: float, delta: float, slew: float) -> RateLimitedStaircase:
    """The crisp turn rule turning in place: 0 inside the dead zone, ±M outside, wheels (M, -M)."""
    return RateLimitedStaircase((delta,), ((0.0, 0.0), (m, -m)), slew)


def test_dead_zone_relay_df_matches_numerical_fourier() -> None:
    relay = DeadZoneRelay(0.4, 70.0)
    amps = np.array([75.0, 99.0, 150.0, 300.0])
    analytic = np.array([relay.describing_function(a) for a in amps])
    numeric = ct.describing_function(lambda x: relay(x), amps, num_points=4000)
    np.testing.assert_allclose(numeric.real, analytic.real, rtol=2e-3)
    # Peak of N(A) at A = sqrt(2) delta, N = 2 M / (pi delta).
    assert relay.describing_function(70 * math.sqrt(2)).real == pytest.approx(2 * 0.4 / (math.pi * 70))
    assert relay.describing_function(60.0) == 0


def test_staircase_without_ramp_is_python_controls_relay() -> None:
    # python-control's relay (relay_hysteresis_nonlinearity with no hysteresis): N = 4 b / (pi A).
    amps = np.array([1.0, 10.0, 250.0])
    ref = np.array([ct.relay_hysteresis_nonlinearity(0.6, 0.0).describing_function(a) for a in amps])
    ours = _yaw_relay(0.6, 1e-12, math.inf).describing_function(amps, 7.0)
    np.testing.assert_allclose(ours, ref, rtol=DF_CLOSED_FORM_TOL, atol=DF_CLOSED_FORM_TOL)


def test_staircase_without_ramp_is_the_dead_zone_relay() -> None:
    # Gelb and Vander Velde's dead-zone relay, at any frequency when nothing limits the rate.
    amps = np.array([70.5, 99.0, 150.0, 600.0])
    ref = np.array([DeadZoneRelay(0.8, 70.0).describing_function(a) for a in amps])
    for w in (0.5, 9.0, 50.0):
        np.testing.assert_allclose(
            _yaw_relay(0.8, 70.0, math.inf).describing_function(amps, w), ref, rtol=DF_CLOSED_FORM_TOL
        )
    assert _yaw_relay(0.8, 70.0, RHO).describing_function(69.0, 9.0) == 0


def test_fine_staircase_is_python_controls_saturation() -> None:
    # y = clip(e / 50, -1, 1): python-control's saturation DF, scaled; a 0.25 px staircase of it.
    step, knee = 0.25, 50.0
    xs = np.arange(0.0, 200.0, step)
    targets = tuple((float(v), -float(v)) for v in np.clip(xs / knee, -1, 1))
    stair = RateLimitedStaircase(tuple(float(v) for v in xs[1:] - step / 2), targets, math.inf)
    amps = np.array([20.0, 60.0, 150.0])
    ref = np.array([ct.saturation_nonlinearity(1.0).describing_function(a / knee) for a in amps]) / knee
    np.testing.assert_allclose(stair.describing_function(amps, 3.0).real, ref, rtol=DF_STAIRCASE_TOL)


def test_fully_rate_limited_relay_closed_form() -> None:
    # Wheels that never reach M make a triangle of peak rho pi / (2 w) turning where e re-enters
    # the dead zone: N = 4 rho / (pi w A) e^{-j (pi/2 - asin(delta/A))} (module notes), any M.
    a, w, delta = 200.0, 10.0, 70.0
    assert RHO * math.pi / (2 * w) < 0.7
    expected = 4 * RHO / (math.pi * w * a) * np.exp(-1j * (math.pi / 2 - math.asin(delta / a)))
    for m in (0.7, 1.0):
        got = complex(_yaw_relay(m, delta, RHO).describing_function(a, w))
        assert got == pytest.approx(expected, rel=DF_CLOSED_FORM_TOL)
    # Without a dead zone: -j 4 rho / (pi w A), a pure quarter-period lag.
    got0 = complex(_yaw_relay(1.0, 1e-12, RHO).describing_function(a, w))
    assert got0 == pytest.approx(-4j * RHO / (math.pi * w * a), rel=1e-6, abs=1e-12)


def _brute_force_df(stair: RateLimitedStaircase, a: float, w: float, per_period: int = 20000) -> complex:
    """Rate limiters stepped in time on A sin(w t) for 30 periods; first harmonic of the last."""
    theta = (np.arange(30 * per_period) + 0.5) * (2 * math.pi / per_period)
    left, right = stair.targets_at(a * np.sin(theta))
    step = stair.slew_per_s * (2 * math.pi / w) / per_period
    yl = yr = 0.0
    turn = np.empty(theta.size)
    for k in range(theta.size):
        yl += min(step, max(-step, left[k] - yl))
        yr += min(step, max(-step, right[k] - yr))
        turn[k] = 0.5 * (yl - yr)
    last = slice(29 * per_period, None)
    th = theta[last]
    return complex(np.sum(turn[last] * (np.sin(th) + 1j * np.cos(th))) * 2 / per_period / a)


@pytest.mark.parametrize(
    ("a", "w"),
    [(90.0, 9.0), (250.0, 6.0), (600.0, 20.0)],
    ids=["near-threshold", "wheels-catch-up", "never-catch"],
)
def test_driving_staircase_against_time_domain_rate_limiter(a: float, w: float) -> None:
    # The crisp rule while driving: F (0.7, 0.7) in the dead zone, R (0.4, -0.4) right of it; each
    # wheel slews on its own, so the two wheels' waveforms differ (no symmetry to lean on).
    stair = RateLimitedStaircase((70.0,), ((0.7, 0.7), (0.4, -0.4)), RHO)
    got = complex(stair.describing_function(a, w))
    ref = _brute_force_df(stair, a, w)
    assert abs(got - ref) <= DF_TIME_DOMAIN_TOL * abs(ref)


def test_harmonic_balance_without_ramp_against_closed_form() -> None:
    # H = K e^{-s tau} / s: phase -180 deg at w = pi / (2 tau), |H| = K / w there; N(A) = w / K has
    # two roots, the larger stable (Gelb and Vander Velde) -- and Loeb's criterion says so.
    model = YawLoopModel(gain_px_per_s=2600.0, delay_s=0.15)
    m, delta = 0.8, 70.0
    p = harmonic_balance(_yaw_relay(m, delta, math.inf), model, name="crisp", turn_rate=m)
    w = math.pi / (2 * model.delay_s)

    def n(a: float) -> float:
        return 4 * m / (math.pi * a) * math.sqrt(1 - (delta / a) ** 2) - w / model.gain_px_per_s

    small, big = brentq(n, delta * 1.0001, delta * math.sqrt(2)), brentq(n, delta * math.sqrt(2), 5000.0)
    assert [c.stable for c in p.cycles] == [False, True]
    assert [c.amplitude_px for c in p.cycles] == pytest.approx([small, big], rel=1e-6)
    assert all(c.frequency_hz == pytest.approx(w / (2 * math.pi), rel=1e-6) for c in p.cycles)
    assert p.limit_cycle and p.amplitude_px == pytest.approx(big, rel=1e-6)
    low = harmonic_balance(_yaw_relay(0.2, delta, math.inf), model, name="crisp", turn_rate=0.2)
    assert not low.limit_cycle and not low.cycles and low.gain_margin > 1 > p.gain_margin


def test_harmonic_balance_finds_the_fully_rate_limited_cycle() -> None:
    # With N from the closed form above, N H = -1 at asin(delta / A) = w tau0, A = 4 rho K / (pi w^2).
    model = yaw_loop_model(SimConfig(), turn_rate=0.0, ramp_change=0.0)
    k, tau, delta = model.gain_px_per_s, model.delay_s, 70.0
    w = brentq(lambda x: delta * math.pi * x * x / (4 * RHO * k) - math.sin(x * tau), 1.0, 30.0)
    amp = 4 * RHO * k / (math.pi * w * w)
    p = harmonic_balance(_yaw_relay(1.0, delta, RHO), model, name="crisp", turn_rate=1.0)
    small = p.cycles[0]
    assert small.amplitude_px == pytest.approx(amp, rel=1e-6)
    assert small.frequency_hz == pytest.approx(w / (2 * math.pi), rel=1e-6)
    # The dead-time model has one cycle that grows with M; this one does not depend on M.
    p8 = harmonic_balance(_yaw_relay(0.8, delta, RHO), model, name="crisp", turn_rate=0.8)
    assert p8.cycles[0].amplitude_px == pytest.approx(amp, rel=1e-6)


def test_camera_map_is_the_simulators_projection() -> None:
    cfg = SimConfig()
    cam = CameraMap.of(cfg, distance_m=2.0)
    for beta in (0.05, 0.2, 0.4):
        x = float(project_ball(cfg.camera, 0.0, 0.0, beta, 2.0, 0.0).x_offset_px)
        assert cam.to_image(cam.kappa_px_per_rad * beta) == pytest.approx(abs(x), rel=1e-4)
    assert cam.to_linear(cam.to_image(150.0)) == pytest.approx(150.0, rel=1e-6)
    assert cam.to_image(-150.0) == pytest.approx(-cam.to_image(150.0))
    assert cam.to_image(cam.kappa_px_per_rad * math.radians(40)) == math.inf  # outside the 60 deg view


def test_yaw_model_delay_includes_latency_hold_and_ramp() -> None:
    cfg = SimConfig()
    model = yaw_loop_model(cfg, turn_rate=0.4)
    ramp = 0.4 * cfg.drive.max_step_rate_sps / cfg.drive.accel_sps2
    assert model.delay_s == pytest.approx(cfg.dt_s + cfg.dt_s / 2 + ramp / 2)
    assert yaw_loop_model(cfg, turn_rate=0.4, ramp_change=0.0).delay_s == pytest.approx(1.5 * cfg.dt_s)


def test_dead_time_model_prediction_of_integrator_with_delay() -> None:
    # The older model through python-control's describing_function_response, against the same closed form.
    model = YawLoopModel(gain_px_per_s=2600.0, delay_s=0.15)
    m, delta = 0.8, 70.0
    p = predict_limit_cycle(DeadZoneRelay(m, delta), model, name="crisp", turn_rate=m)
    w = math.pi / (2 * model.delay_s)
    a_big = brentq(
        lambda a: 4 * m / (math.pi * a) * math.sqrt(1 - (delta / a) ** 2) - w / model.gain_px_per_s,
        delta * math.sqrt(2),
        5000.0,
    )
    assert p.limit_cycle
    assert p.frequency_hz == pytest.approx(w / (2 * math.pi), rel=0.02)
    assert p.amplitude_px == pytest.approx(a_big, rel=0.03)


@pytest.mark.parametrize(
    ("turn", "bearing", "label"),
    [(0.4, -15.0, "settles"), (0.8, -15.0, "limit cycle"), (1.0, -28.0, "lost")],
)
def test_simulated_run_labels(turn: float, bearing: float, label: str) -> None:
    # Crisp turning in place toward a static ball 2 m ahead: slow turns settle in the dead zone,
    # fast ones limit-cycle, and from 28 deg at full rate the ball swings out of view (the rule then
    # spins searching) -- a run that once passed for "settles".
    crisp = CrispController(rates=CommandRates(L=(-turn, turn), R=(turn, -turn)))
    s = simulate_yaw(crisp, config=SimConfig(), turn_rate=turn, bearing_deg=bearing, duration_s=10.0)
    assert s.label == label
    assert s.oscillates is (label == "limit cycle")
    if label == "limit cycle":
        assert 100 < s.fundamental_px < 320 and 0.5 < s.frequency_hz < 3
    else:
        assert s.amplitude_px == 0 and s.describe() == label


def test_sweep_predictions_within_target_of_simulation(tmp_path: object) -> None:
    a = analyse_yaw_loop([CrispController()], sweep_turn_rates=(0.4, 0.8))
    low, high = a.points
    assert not low.prediction.cycles and all(s.label == "settles" for s in low.simulations)
    # M = 0.8: the simulation reaches a cycle from each start; each within the target of a prediction.
    errs = high.errors()
    assert len(errs) == 2 and all(abs(e) <= DF_AMPLITUDE_TARGET for _, _, e in errs)
    # The dead-time model misses the 15 deg run's cycle by far more than the target (issue 15).
    first = high.simulations[0]
    assert abs(high.dead_time.amplitude_px / first.fundamental_px - 1) > 2 * DF_AMPLITUDE_TARGET
    md = a.markdown()
    assert "| crisp | 0.4 |" in md and "2 of 2 simulated limit cycles are within 25 %" in md
    ((p, s),) = a.driving
    assert p.delay_s == pytest.approx(1.5 * SimConfig().dt_s)
    assert p.limit_cycle and s.oscillates
    c = p.nearest(s.fundamental_px)
    assert c is not None and c.amplitude_px == pytest.approx(s.fundamental_px, rel=DF_AMPLITUDE_TARGET)
    assert c.frequency_hz == pytest.approx(s.frequency_hz, rel=DF_AMPLITUDE_TARGET)
    assert not a.predictions[0].limit_cycle and not a.simulations[0].oscillates
    assert "Driving toward a far ball" in md
    from pathlib import Path

    png = a.plot(Path(str(tmp_path)) / "describing.png")
    assert png.stat().st_size > 10_000


def test_a_cycle_beyond_the_frame_keeps_finite_model_intersections() -> None:
    # Through the camera map a cycle wider than the view has no image amplitude (inf); the
    # intersections stay in the linear model's coordinate (notebook 03 draws them as -1/N(A)).
    cfg = SimConfig()
    model = yaw_loop_model(cfg, turn_rate=0.0, ramp_change=0.0)
    cam = CameraMap.of(cfg, distance_m=2.0)
    p = harmonic_balance(_yaw_relay(1.0, 70.0, RHO), model, name="crisp", turn_rate=1.0, camera=cam)
    assert p.cycles[-1].amplitude_px == math.inf and p.cycles[-1].stable
    assert p.limit_cycle and p.amplitude_px == math.inf
    assert all(math.isfinite(a) and a > 70 for a, _ in p.intersections)
    assert len(p.intersections) == len(p.cycles)
