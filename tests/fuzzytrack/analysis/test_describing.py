"""fuzzytrack.analysis.describing: the dead-zone relay's describing function, the limit-cycle prediction."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest
from scipy.optimize import brentq

from fuzzy.crisp import CrispController
from fuzzy.decision import CommandRates
from fuzzytrack.analysis.describing import (
    DeadZoneRelay,
    YawLoopModel,
    analyse_yaw_loop,
    predict_limit_cycle,
    simulate_yaw,
    yaw_loop_model,
)
from fuzzytrack.sim import SimConfig


def test_dead_zone_relay_df_matches_numerical_fourier() -> None:
    relay = DeadZoneRelay(0.4, 70.0)
    amps = np.array([75.0, 99.0, 150.0, 300.0])
    analytic = np.array([relay.describing_function(a) for a in amps])
    numeric = ct.describing_function(lambda x: relay(x), amps, num_points=4000)
    np.testing.assert_allclose(numeric.real, analytic.real, rtol=2e-3)
    # Peak of N(A) at A = sqrt(2) delta, N = 2 M / (pi delta).
    assert relay.describing_function(70 * math.sqrt(2)).real == pytest.approx(2 * 0.4 / (math.pi * 70))
    assert relay.describing_function(60.0) == 0


def test_prediction_of_integrator_with_delay_against_closed_form() -> None:
    # H = K e^{-s tau} / s: phase -180 deg at w = pi / (2 tau), |H| = K / w there; the stable
    # cycle is the larger root of N(A) = w / K (Gelb and Vander Velde's relay analysis).
    model = YawLoopModel(gain_px_per_s=2600.0, delay_s=0.15)
    m, delta = 0.8, 70.0
    p = predict_limit_cycle(DeadZoneRelay(m, delta), model, name="crisp", turn_rate=m)
    w = math.pi / (2 * model.delay_s)
    target = w / model.gain_px_per_s

    def n(a: float) -> float:
        return 4 * m / (math.pi * a) * math.sqrt(1 - (delta / a) ** 2) - target

    a_big = brentq(n, delta * math.sqrt(2), 5000.0)
    assert p.limit_cycle
    assert p.frequency_hz == pytest.approx(w / (2 * math.pi), rel=0.02)
    assert p.amplitude_px == pytest.approx(a_big, rel=0.03)
    # Below the peak gain there is no cycle at all.
    low = predict_limit_cycle(DeadZoneRelay(0.2, delta), model, name="crisp", turn_rate=0.2)
    assert not low.limit_cycle and math.isnan(low.amplitude_px)
    # Gain margin = (w180 / K) / N_max with N_max = 2 M / (pi delta): below 1 exactly when a cycle exists.
    for pred, height in ((p, m), (low, 0.2)):
        expected = target / (2 * height / (math.pi * delta))
        assert pred.gain_margin == pytest.approx(expected, rel=0.02)
    assert p.gain_margin < 1 < low.gain_margin


def test_yaw_model_delay_includes_latency_hold_and_ramp() -> None:
    cfg = SimConfig()
    model = yaw_loop_model(cfg, turn_rate=0.4)
    ramp = 0.4 * cfg.drive.max_step_rate_sps / cfg.drive.accel_sps2
    assert model.delay_s == pytest.approx(cfg.dt_s + cfg.dt_s / 2 + ramp / 2)


@pytest.mark.parametrize(("turn", "cycles"), [(0.4, False), (0.8, True)])
def test_prediction_and_simulation_agree_for_crisp(turn: float, cycles: bool) -> None:
    cfg = SimConfig()
    crisp = CrispController(rates=CommandRates(L=(-turn, turn), R=(turn, -turn)))
    p = predict_limit_cycle(
        DeadZoneRelay(turn, 70.0), yaw_loop_model(cfg, turn_rate=turn), name="crisp", turn_rate=turn
    )
    s = simulate_yaw(crisp, config=cfg, turn_rate=turn)
    assert p.limit_cycle is cycles
    assert s.oscillates is cycles


def test_analysis_report_section() -> None:
    a = analyse_yaw_loop([CrispController()], sweep_turn_rates=(0.4, 0.8))
    md = a.markdown()
    assert "Describing-function analysis" in md and "| crisp | 0.4 |" in md
    assert len(a.sweep) == 2


def test_driving_crisp_loop_limit_cycles_as_predicted() -> None:
    # Switching between F and L/R makes one wheel ramp by 1.1 of full scale: the dead time
    # roughly doubles and the crisp rule limit-cycles while driving (not when turning in place).
    a = analyse_yaw_loop([CrispController()], sweep_turn_rates=())
    ((p, s),) = a.driving
    assert p.delay_s == pytest.approx(SimConfig().dt_s * 1.5 + 1.1 * 0.254 / 2, rel=0.01)
    assert p.limit_cycle and s.oscillates
    assert s.amplitude_px == pytest.approx(p.amplitude_px, rel=0.3)
    assert s.frequency_hz == pytest.approx(p.frequency_hz, rel=0.3)
    assert not a.predictions[0].limit_cycle and not a.simulations[0].oscillates
    assert "Driving toward a far ball" in a.markdown()
