"""Firmware in the loop (fuzzytrack.sim.firmware_loop) with the host-built firmware."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fuzzytrack.robot.backends.host import HostFirmware
from fuzzytrack.robot.controllers import make_controller
from fuzzytrack.sim.camera import CameraParams
from fuzzytrack.sim.firmware_loop import FirmwareLoopConfig, WireFaults, simulate_firmware
from fuzzytrack.sim.plant import DriveParams
from fuzzytrack.sim.run import SimConfig
from fuzzytrack.sim.scenarios import Scenario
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
