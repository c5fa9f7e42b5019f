"""Firmware in the loop (fuzzytrack.sim.firmware_loop) with the host-built firmware."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from fuzzytrack.analysis.metrics import link_metrics
from fuzzytrack.robot.backends.host import HostFirmware
from fuzzytrack.robot.controllers import make_controller
from fuzzytrack.runlog import read_runlog
from fuzzytrack.sim.camera import CameraParams
from fuzzytrack.sim.firmware_loop import (
    WATCHDOG_S,
    FirmwareLoopConfig,
    WatchdogStop,
    WireFaults,
    save_firmware_run,
    simulate_firmware,
)
from fuzzytrack.sim.plant import DriveParams
from fuzzytrack.sim.run import SimConfig
from fuzzytrack.sim.scenarios import Scenario, load_scenarios
from fuzzytrack.sim.stepgen import DEFAULT_CONFIG
from tests.tolerances import FIRMWARE_LOOP_HOLD_M, FIRMWARE_LOOP_HOLD_RAD

# 0.31 m ahead the ball's box is 154 px: inside the paper's stop band (130..230 px).
STOP_DISTANCE_M = 0.31


def _static(x_m: float, y_m: float, duration_s: float = 3.0) -> Scenario:
    return Scenario(
        name="static",
        description="",
        duration_s=duration_s,
        seed=3,
        ball={"type": "static", "x_m": x_m, "y_m": y_m},
    )


@pytest.mark.parametrize("controller", ["fuzzy-fixed", "crisp"])
def test_ball_dead_ahead_at_stop_distance_holds_still(host_firmware: HostFirmware, controller: str) -> None:
    # No dropouts: the crisp rule spins ('P') on every missed frame, by design.
    config = SimConfig(camera=CameraParams(dropout_prob=0.0))
    fl = simulate_firmware(
        _static(STOP_DISTANCE_M, 0.0), make_controller(controller), host_firmware, config=config
    )
    run = fl.run
    assert fl.mode == "on-chip" and fl.replies >= len(run) - 2
    after = run.t_s >= 0.5  # the first frame carries no measurement yet (camera latency): a search
    k0 = int(np.argmax(after))
    moved = np.hypot(run.x_m[after] - run.x_m[k0], run.y_m[after] - run.y_m[k0])
    assert moved.max() < FIRMWARE_LOOP_HOLD_M
    assert np.abs(run.theta_rad[after] - run.theta_rad[k0]).max() < FIRMWARE_LOOP_HOLD_RAD


@pytest.mark.parametrize("controller", ["fuzzy-fixed", "crisp", "fuzzy"])
def test_ball_to_the_left_turns_toward_it(host_firmware: HostFirmware, controller: str) -> None:
    bearing0 = math.atan2(0.4, 1.0)  # 22 degrees left of the robot's heading
    fl = simulate_firmware(_static(1.0, 0.4), make_controller(controller), host_firmware)
    run = fl.run
    assert fl.mode == ("rates" if controller == "fuzzy" else "on-chip")
    bearing = np.arctan2(run.ball_y_m - run.y_m, run.ball_x_m - run.x_m) - run.theta_rad
    early = run.t_s <= 1.0
    assert run.theta_rad[early].max() > 0.5 * bearing0  # counter-clockwise: toward +y
    # The crisp rule hunts about the ball (bang-bang turns behind a frame of latency): judge
    # the last second's mean bearing; the fuzzy ones settle.
    assert np.abs(bearing[run.t_s >= 2.0]).mean() < 0.5 * bearing0
    # A left turn: the right wheel ran more steps than the left one.
    assert fl.position_steps[-1, 1] > fl.position_steps[-1, 0]


def test_wheels_move_by_the_chips_step_counts(host_firmware: HostFirmware) -> None:
    """The pose is the arc of the chip's counted steps: heading = (steps_r - steps_l) * m/step / base."""
    drive = DriveParams()
    fl = simulate_firmware(_static(1.0, -0.5), make_controller("fuzzy-fixed"), host_firmware)
    diff = fl.position_steps[:, 1] - fl.position_steps[:, 0]
    heading = diff * drive.metres_per_step / drive.wheel_base_m
    np.testing.assert_allclose(fl.run.theta_rad, heading, atol=1e-12)
    assert fl.run.theta_rad[-1] < -0.1


def test_link_cut_stops_the_wheels_within_watchdog_plus_ramp(host_firmware: HostFirmware) -> None:
    cut_start, cut_s = 1.0, 1.0
    loop = FirmwareLoopConfig(faults=WireFaults(cut_start_s=cut_start, cut_s=cut_s))
    fl = simulate_firmware(
        _static(2.0, 0.0, duration_s=3.0), make_controller("fuzzy-fixed"), host_firmware, loop=loop
    )
    run = fl.run
    assert fl.bytes_cut > 0 and fl.watchdog_stops >= 1
    # Ramp from the highest applied rate to 0, one code per ramp tick.
    k_cut = int(np.searchsorted(run.t_s, cut_start))
    peak_q = max(abs(run.left_sps[k_cut]), abs(run.right_sps[k_cut])) * 127 / DEFAULT_CONFIG.max_step_hz
    ramp_s = math.ceil(peak_q) * DEFAULT_CONFIG.ramp_ticks / DEFAULT_CONFIG.tick_hz
    stop_by = cut_start + DEFAULT_CONFIG.watchdog_s[1] + ramp_s + run.dt_s
    still = (run.t_s >= stop_by) & (run.t_s < cut_start + cut_s)
    assert still.any()
    assert np.all(run.left_sps[still] == 0) and np.all(run.right_sps[still] == 0)
    assert np.all(np.diff(fl.position_steps[still], axis=0) == 0)
    # Before the watchdog's earliest time the wheels still run, and after the cut they run again.
    running = (run.t_s > cut_start) & (run.t_s < cut_start + DEFAULT_CONFIG.watchdog_s[0])
    assert np.all(run.left_sps[running] > 0)
    assert run.left_sps[-1] > 0


def test_every_byte_dropped_never_moves_the_robot(host_firmware: HostFirmware) -> None:
    loop = FirmwareLoopConfig(faults=WireFaults(drop_rate=1.0))
    fl = simulate_firmware(
        _static(2.0, 0.0, duration_s=1.0), make_controller("fuzzy"), host_firmware, loop=loop
    )
    assert fl.replies == 0 and fl.bytes_dropped == fl.frames_sent * 6
    assert np.all(fl.position_steps == 0)


def test_corrupted_bytes_are_counted_and_the_loop_still_tracks(host_firmware: HostFirmware) -> None:
    loop = FirmwareLoopConfig(faults=WireFaults(corrupt_rate=0.05))
    fl = simulate_firmware(_static(1.0, 0.4), make_controller("fuzzy-fixed"), host_firmware, loop=loop)
    assert fl.bytes_corrupted > 0
    assert fl.replies < fl.frames_sent  # a corrupted frame fails its CRC: no reply
    assert fl.run.theta_rad[-1] > 0.1


def test_reply_latency_is_the_two_frames_on_the_wire(host_firmware: HostFirmware) -> None:
    fl = simulate_firmware(_static(1.0, 0.0, duration_s=1.0), make_controller("fuzzy-fixed"), host_firmware)
    byte_s = 10 / 9600
    # 7-byte measurement frame out, 9-byte status reply back; the host build answers at once,
    # so the latency is the wire's, rounded up to whole 200 us ticks.
    assert np.all(fl.reply_latency_s >= 16 * byte_s)
    assert np.all(fl.reply_latency_s <= 16 * byte_s + 2 / DEFAULT_CONFIG.tick_hz)


def test_on_chip_with_a_controller_the_chip_does_not_run(host_firmware: HostFirmware) -> None:
    with pytest.raises(ValueError, match=r"chip does not run controller 'fuzzy'.*crisp, fuzzy-fixed"):
        simulate_firmware(
            _static(1.0, 0.0), make_controller("fuzzy"), host_firmware, loop=FirmwareLoopConfig(on_chip=True)
        )


def _cut_scenario(tmp_path: Path, faults: dict[str, object] | None) -> Scenario:
    """A scenario file with a ``faults`` object (or none), read as a user's file is."""
    entry: dict[str, object] = {
        "name": "ahead_cut",
        "duration_s": 4.0,
        "seed": 3,
        "ball": {"type": "static", "x_m": 2.0, "y_m": 0.0},
    }
    if faults is not None:
        entry["faults"] = faults
    path = tmp_path / "cut.json"
    path.write_text(json.dumps({"scenarios": [entry]}), encoding="utf-8")
    return load_scenarios([path], include_default=False)["ahead_cut"]


def test_scenario_file_link_cut_shows_a_watchdog_stop_and_counts_one(
    host_firmware: HostFirmware, tmp_path: Path
) -> None:
    """A 1 s cut from the scenario file (no loop option): one stop, in the trajectory and the metrics."""
    cut_start, cut_s = 1.0, 1.0
    sc = _cut_scenario(tmp_path, {"link_cut": {"start_s": cut_start, "duration_s": cut_s}})
    fl = simulate_firmware(sc, make_controller("fuzzy-fixed"), host_firmware)
    run = fl.run
    assert fl.faults == WireFaults(cut_start_s=cut_start, cut_s=cut_s) and fl.bytes_cut > 0
    # One stop, dated from the chip's last frame before the cut plus the watchdog time, ended
    # by the first frame after the cut, and its flagged reply reached the host just after.
    (stop,) = fl.watchdog_events
    assert cut_start + WATCHDOG_S - run.dt_s <= stop.start_s <= cut_start + WATCHDOG_S
    assert stop.end_s is not None and cut_start + cut_s <= stop.end_s <= cut_start + cut_s + run.dt_s
    assert stop.reported_s is not None and stop.end_s < stop.reported_s < stop.end_s + 0.03
    assert fl.watchdog_reports == 1
    # The trajectory: the stopped frames are the stop's, and the wheels ramp to zero within them.
    stopped = run.t_s[fl.watchdog_stopped]
    assert stopped.min() >= stop.start_s and stopped.max() < stop.end_s
    assert fl.watchdog_stopped.sum() == pytest.approx((stop.end_s - stop.start_s) / run.dt_s, abs=1)
    tail = fl.watchdog_stopped & (run.t_s >= stop.start_s + 0.3)  # past the ramp down
    assert tail.any() and np.all(run.left_sps[tail] == 0) and np.all(run.right_sps[tail] == 0)
    assert np.all(run.left_sps[~fl.watchdog_stopped & (run.t_s > 0.5)] > 0)  # driving otherwise
    m = link_metrics(fl)
    assert m.watchdog_stops == 1
    assert m.watchdog_stopped_s == pytest.approx(stop.end_s - stop.start_s)
    assert m.bytes_cut == fl.bytes_cut and m.bytes_dropped == 0 and m.chip_frame_errors == 0


def test_the_run_log_records_the_watchdog_stop(host_firmware: HostFirmware, tmp_path: Path) -> None:
    sc = _cut_scenario(tmp_path, {"link_cut": {"start_s": 1.0, "duration_s": 1.0}})
    fl = simulate_firmware(sc, make_controller("fuzzy-fixed"), host_firmware)
    log = read_runlog(save_firmware_run(fl, tmp_path / "cut.jsonl"))
    names = [e.event for e in log.events]
    assert names == ["link_cut", "watchdog_stop", "link_restored", "watchdog_rearmed", "watchdog_reported"]
    assert log.header.extra["link"]["watchdog_stops"] == 1
    assert log.header.extra["faults"]["cut_s"] == 1.0
    flags = np.array([r.truth.extra["watchdog_stopped"] for r in log.records if r.truth is not None])
    wheels = np.array([r.truth.extra["left_sps"] for r in log.records if r.truth is not None])
    np.testing.assert_array_equal(flags, fl.watchdog_stopped.astype(float))
    assert wheels[flags > 0][-1] == 0.0 and wheels[-1] > 0


def test_zero_fault_rates_are_the_fault_free_run_bit_for_bit(
    host_firmware: HostFirmware, tmp_path: Path
) -> None:
    ctl = make_controller("fuzzy-fixed")
    clean = simulate_firmware(_cut_scenario(tmp_path, None), ctl, host_firmware)
    zero = simulate_firmware(
        _cut_scenario(tmp_path, {"drop_rate": 0, "corrupt_rate": 0.0}), ctl, host_firmware
    )
    for f in dataclasses.fields(clean.run):
        a, b = getattr(clean.run, f.name), getattr(zero.run, f.name)
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b, err_msg=f.name)
    np.testing.assert_array_equal(clean.position_steps, zero.position_steps)
    np.testing.assert_array_equal(clean.reply_latency_s, zero.reply_latency_s)
    assert link_metrics(clean) == link_metrics(zero)
    assert clean.watchdog_stops == 0 and not clean.watchdog_stopped.any()
    # A real rate does change the run (the comparison above can fail).
    lossy = simulate_firmware(_cut_scenario(tmp_path, {"drop_rate": 0.05}), ctl, host_firmware)
    assert lossy.bytes_dropped > 0 and not np.array_equal(lossy.position_steps, clean.position_steps)


def test_fault_draws_are_reproducible_and_seeded_by_the_run(host_firmware: HostFirmware) -> None:
    ctl = make_controller("fuzzy-fixed")
    sc = _static(1.0, 0.4, duration_s=2.0)
    lossy = dataclasses.replace(sc, faults=WireFaults(drop_rate=0.05, corrupt_rate=0.05))
    a = simulate_firmware(lossy, ctl, host_firmware)
    b = simulate_firmware(lossy, ctl, host_firmware)
    c = simulate_firmware(dataclasses.replace(lossy, seed=4), ctl, host_firmware)
    np.testing.assert_array_equal(a.position_steps, b.position_steps)
    assert (a.bytes_dropped, a.bytes_corrupted) == (b.bytes_dropped, b.bytes_corrupted)
    assert (a.bytes_dropped, a.bytes_corrupted, a.chip_rx_dropped) != (
        c.bytes_dropped,
        c.bytes_corrupted,
        c.chip_rx_dropped,
    )
    # The loop option still wins over the scenario's faults.
    d = simulate_firmware(lossy, ctl, host_firmware, loop=FirmwareLoopConfig(faults=WireFaults()))
    assert d.bytes_dropped == 0 and d.bytes_corrupted == 0


def test_a_silent_wire_is_one_stop_still_open_at_the_end(host_firmware: HostFirmware) -> None:
    loop = FirmwareLoopConfig(faults=WireFaults(drop_rate=1.0))
    sc = _static(2.0, 0.0, duration_s=1.0)
    fl = simulate_firmware(sc, make_controller("fuzzy"), host_firmware, loop=loop)
    # The chip trips once per silence, also after reset when nothing arrives (watchdog.h).
    assert fl.watchdog_events == (WatchdogStop(WATCHDOG_S, None, None),)
    assert fl.watchdog_stopped_s == pytest.approx(len(fl.run) * fl.run.dt_s - WATCHDOG_S)
