"""fuzzytrack.sim.batch against the python-control interconnection (the reference model)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fuzzytrack.robot.controllers import make_controller
from fuzzytrack.sim import SimConfig, load_scenarios, simulate
from fuzzytrack.sim.batch import simulate_batch
from fuzzytrack.sim.camera import CameraParams
from fuzzytrack.sim.dropout import GilbertElliott
from fuzzytrack.sim.variants import sim_config
from tests.tolerances import BATCH_VS_REFERENCE_M, BATCH_VS_REFERENCE_RATE

NAMED = [s for s in load_scenarios().values() if not s.vision]


def _controllers():  # type: ignore[no-untyped-def]
    from codegen.controller import FixedPointController

    return [make_controller("crisp"), make_controller("fuzzy"), FixedPointController.from_rules()]


def _agree(ref, batch, row: int = 0) -> None:  # type: ignore[no-untyped-def]
    for name in ("x_m", "y_m", "theta_rad"):
        np.testing.assert_allclose(
            getattr(batch, name)[row], getattr(ref, name), rtol=0, atol=BATCH_VS_REFERENCE_M
        )
    for name in ("left_rate", "right_rate"):
        np.testing.assert_allclose(
            getattr(batch, name)[row], getattr(ref, name), rtol=0, atol=BATCH_VS_REFERENCE_RATE
        )
    assert (batch.command[row] == ref.command).all()
    assert (batch.found[row] == ref.found).all()


@pytest.mark.slow
@pytest.mark.parametrize("plant", ["ramp", "no-ramp"])
def test_batched_equals_reference_on_every_named_scenario(plant: str) -> None:
    burst = GilbertElliott(0.05, 0.3)
    for ctl in _controllers():
        for i, sc in enumerate(NAMED):
            # Alternate the dropout models so both are covered without doubling the run time.
            config = sim_config(plant, burst if i % 2 else None)
            _agree(simulate(sc, ctl, config=config), simulate_batch([sc], ctl, config=config))


def test_one_batch_of_many_scenarios_equals_each_run_alone() -> None:
    ctl = make_controller("crisp")
    same_length = [s for s in NAMED if s.duration_s == 20.0]
    scs = [dataclasses.replace(s, seed=k) for s in same_length for k in (11, 12)]
    batch = simulate_batch(scs, ctl)
    for row, sc in enumerate(scs):
        _agree(simulate(sc, ctl), batch, row)


def test_runs_of_different_lengths_in_one_batch_are_cut_exactly() -> None:
    ctl = make_controller("fuzzy")
    short, long_ = load_scenarios()["static_off_centre"], load_scenarios()["approach_retreat"]
    batch = simulate_batch([short, long_], ctl, n_frames=721)
    alone = simulate_batch([short], ctl)
    cut = batch.select([0], alone.t_s.shape[0])
    np.testing.assert_array_equal(cut.x_m, alone.x_m)
    # The fuzzy engine's array arithmetic differs in the last bit with the array's length.
    np.testing.assert_allclose(cut.left_rate, alone.left_rate, rtol=0, atol=BATCH_VS_REFERENCE_RATE)
    with pytest.raises(ValueError, match="different numbers of frames"):
        simulate_batch([short, long_], ctl)


@pytest.mark.parametrize("latency", [0, 2])
def test_latency_matches_reference(latency: int) -> None:
    config = SimConfig(camera=CameraParams(latency_frames=latency))
    sc = load_scenarios()["crossing"]
    ctl = make_controller("crisp")
    _agree(simulate(sc, ctl, config=config), simulate_batch([sc], ctl, config=config))


@pytest.mark.slow
def test_rendered_vision_in_a_batch_equals_reference() -> None:
    from fuzzytrack.sim.render import VisionSensor

    sc = dataclasses.replace(load_scenarios()["lighting_change"], duration_s=1.5)
    ctl = make_controller("crisp")
    cam = SimConfig().camera
    ref = simulate(sc, ctl, sensor=VisionSensor(cam, seed=3))
    batch = simulate_batch([sc], ctl, sensors=[VisionSensor(cam, seed=3)])
    _agree(ref, batch)


@pytest.mark.slow
def test_the_seed_changes_a_rendered_run_and_the_same_seed_repeats_it() -> None:
    from fuzzytrack.sim.render import VisionSensor

    sc = dataclasses.replace(load_scenarios()["lighting_change"], duration_s=1.0)
    ctl = make_controller("fuzzy")
    cam = SimConfig().camera
    runs = [simulate_batch([sc], ctl, sensors=[VisionSensor(cam, seed=s)]) for s in (1, 2, 1)]
    assert not np.array_equal(runs[0].x_offset_px, runs[1].x_offset_px)
    np.testing.assert_array_equal(runs[0].x_offset_px, runs[2].x_offset_px)
    np.testing.assert_array_equal(runs[0].x_m, runs[2].x_m)
