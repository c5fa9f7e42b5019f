"""The gpsim loop (processor in the loop): the SDCC-built hex in gpsim closes the simulated loop.

One scenario, kept short (3 s of simulated time, about 4 s of gpsim on an idle core): the
ball 1 m ahead and 0.5 m to the right.  The robot must turn toward it, and the gpsim
trajectory must follow the host-firmware loop's (same seed, same firmware source) to within
one step count per wheel per camera frame.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from fuzzytrack.robot.backends.gpsim import GpsimFirmware
from fuzzytrack.robot.backends.host import HostFirmware
from fuzzytrack.robot.controllers import make_controller
from fuzzytrack.sim.firmware_loop import FirmwareLoopRun, open_firmware, simulate_firmware
from fuzzytrack.sim.scenarios import Scenario
from tests.tolerances import GPSIM_LOOP_FRAME_STEPS, GPSIM_LOOP_REVERSAL_FRAME_STEPS, GPSIM_LOOP_TOTAL_STEPS

pytestmark = [pytest.mark.toolchain, pytest.mark.slow]

BALL_XY_M = (1.0, -0.5)  # 27 degrees right of the robot's heading


@pytest.fixture(scope="module")
def gpsim_firmware(pic_toolchain: Path) -> Iterator[GpsimFirmware]:
    """The 16F877A hex (built with SDCC when missing) in one gpsim session."""
    fw = open_firmware("gpsim", target="16f877a")
    assert isinstance(fw, GpsimFirmware)
    yield fw
    fw.close()


def _off_side() -> Scenario:
    return Scenario(
        name="static_right",
        description="",
        duration_s=3.0,
        seed=5,
        ball={"type": "static", "x_m": BALL_XY_M[0], "y_m": BALL_XY_M[1]},
    )


def test_gpsim_loop_turns_toward_the_ball_and_follows_the_host_loop(
    gpsim_firmware: GpsimFirmware, host_firmware: HostFirmware, monkeypatch: pytest.MonkeyPatch
) -> None:
    ctl = make_controller("fuzzy-fixed")
    session = gpsim_firmware._session
    round_trips = []
    sync = session.sync
    monkeypatch.setattr(session, "sync", lambda cmds=(): round_trips.append(len(cmds)) or sync(cmds))
    pic = simulate_firmware(_off_side(), ctl, gpsim_firmware)
    monkeypatch.undo()
    # One gpsim round trip per camera frame (run_schedule), besides the reset's few; the
    # loop before it made one per 2 ms chunk and byte hand-over, about 17 a frame.
    assert len(round_trips) <= len(pic.run) + 8, len(round_trips)
    host = simulate_firmware(_off_side(), ctl, host_firmware)
    run = pic.run
    assert pic.firmware == "gpsim" and pic.mode == "on-chip"
    # Every frame but the last ones still on the wire got its reply from the hex.
    assert pic.replies >= len(run) - 2
    # Toward the ball: clockwise (toward -y), the left wheel ahead of the right one.
    bearing0 = math.atan2(BALL_XY_M[1], BALL_XY_M[0])
    assert run.theta_rad[run.t_s <= 1.0].min() < 0.5 * bearing0
    bearing = np.arctan2(run.ball_y_m - run.y_m, run.ball_x_m - run.x_m) - run.theta_rad
    assert np.abs(bearing[run.t_s >= 2.0]).mean() < 0.5 * abs(bearing0)
    assert pic.position_steps[-1, 0] > pic.position_steps[-1, 1] > 0
    # Same firmware source, two builds (SDCC on the PIC in gpsim, gcc on the host): the step
    # counts made within each frame agree to one step per wheel.  The chips' tick phases
    # differ (gpsim's Timer2 starts at _pic_ready's cycle, the host build's tick at 0) and
    # gpsim's usart module times bits in whole cycles, so an edge may land one frame later.
    per_frame = np.abs(np.diff(pic.position_steps, axis=0) - np.diff(host.position_steps, axis=0))
    # Frames k -> k+1 within two frames after a target reversal (the host loop's targets).
    targets = np.stack([host.run.left_rate, host.run.right_rate], axis=1)
    flips = np.flatnonzero((np.sign(targets[1:]) * np.sign(targets[:-1]) < 0).any(axis=1)) + 1
    near = np.zeros(len(per_frame), dtype=bool)
    for k in flips:
        near[max(k - 1, 0) : k + 2] = True
    assert per_frame[~near].max() <= GPSIM_LOOP_FRAME_STEPS, per_frame[~near].max(axis=0)
    assert per_frame.max() <= GPSIM_LOOP_REVERSAL_FRAME_STEPS, per_frame.max(axis=0)
    assert near.sum() <= 0.2 * len(near)  # the exception stays one (11 of 90 frames here)
    total = np.abs(pic.position_steps - host.position_steps)
    assert total.max() <= GPSIM_LOOP_TOTAL_STEPS, total.max(axis=0)
    # Without the chip (a hex that never ran) the counts would be zero: the pins moved it.
    assert pic.position_steps[-1].min() > 500


def test_experiment_run_firmware_gpsim_adds_rows_for_the_chosen_target(
    pic_toolchain: Path, tmp_path: Path
) -> None:
    import csv

    from fuzzytrack.cli import main

    out = tmp_path / "exp"
    argv = ["experiment", "run", "default", "--out", str(out), "--seeds", "1", "--workers", "1", "--quiet"]
    argv += ["--family", "named/static_off_centre", "--controller", "fuzzy-fixed"]
    assert main([*argv, "--firmware", "gpsim", "--target", "18f4550"]) == 0
    with (out / "runs.csv").open(newline="", encoding="utf-8") as f:
        rows = {r["controller"]: r for r in csv.DictReader(f)}
    assert set(rows) == {"fuzzy-fixed", "fuzzy-fixed+gpsim-18f4550"}
    chip, python = rows["fuzzy-fixed+gpsim-18f4550"], rows["fuzzy-fixed"]
    # The chip's wheels, not the Python drive model: close, not equal.
    assert chip["rms_bearing_deg"] != python["rms_bearing_deg"]
    assert abs(float(chip["fraction_in_zone"]) - float(python["fraction_in_zone"])) < 0.1


def _hold_still_run(fw: GpsimFirmware) -> FirmwareLoopRun:
    """The stop-band box dead ahead (154 px at 0.31 m), no dropouts, 2 s."""
    from fuzzytrack.sim.camera import CameraParams
    from fuzzytrack.sim.run import SimConfig

    ahead = Scenario(
        name="static_ahead",
        description="",
        duration_s=2.0,
        seed=3,
        ball={"type": "static", "x_m": 0.31, "y_m": 0.0},
    )
    config = SimConfig(camera=CameraParams(dropout_prob=0.0))
    return simulate_firmware(ahead, make_controller("fuzzy-fixed"), fw, config=config)


def test_gpsim_loop_holds_still_with_the_ball_dead_ahead_at_the_stop_distance(
    gpsim_firmware: GpsimFirmware,
) -> None:
    """The hex itself, given the stop-band box dead ahead, keeps the robot still."""
    from tests.tolerances import FIRMWARE_LOOP_HOLD_M, FIRMWARE_LOOP_HOLD_RAD

    fl = _hold_still_run(gpsim_firmware)
    run = fl.run
    assert fl.firmware == "gpsim" and fl.replies >= len(run) - 2
    after = run.t_s >= 0.5  # the first frame carries no measurement yet (camera latency)
    k0 = int(np.argmax(after))
    moved = np.hypot(run.x_m[after] - run.x_m[k0], run.y_m[after] - run.y_m[k0])
    assert moved.max() < FIRMWARE_LOOP_HOLD_M
    assert np.abs(run.theta_rad[after] - run.theta_rad[k0]).max() < FIRMWARE_LOOP_HOLD_RAD


def test_a_run_right_after_the_hold_still_run_in_the_same_session_is_answered(
    gpsim_firmware: GpsimFirmware,
) -> None:
    """Two runs back to back in one gpsim session: the second one gets its replies.

    gpsim's ``reset`` between them once left the chip mute (a reset inside the interrupt
    routine, or a few cycles before a baud clock edge: GpsimFirmware.reset); every phase of
    the reset is covered by tests/fuzzytrack/robot/test_gpsim_backend.py.
    """
    first = _hold_still_run(gpsim_firmware)
    side = Scenario(name="static_right", description="", duration_s=1.0, seed=5, ball=_off_side().ball)
    second = simulate_firmware(side, make_controller("fuzzy-fixed"), gpsim_firmware)
    assert first.replies >= len(first.run) - 2
    assert second.replies >= len(second.run) - 2
    assert second.position_steps[-1, 0] > second.position_steps[-1, 1]  # it turns toward the ball


def test_gpsim_loop_link_cut_stops_the_wheels_within_watchdog_plus_ramp(
    gpsim_firmware: GpsimFirmware,
) -> None:
    """A 1 s cut of the simulated wire: the hex's watchdog stops both wheels, which restart after."""
    from fuzzytrack.sim.firmware_loop import FirmwareLoopConfig, WireFaults
    from fuzzytrack.sim.stepgen import DEFAULT_CONFIG

    cut_start, cut_s = 1.0, 1.0
    ahead = Scenario(
        name="static_far",
        description="",
        duration_s=3.0,
        seed=3,
        ball={"type": "static", "x_m": 2.0, "y_m": 0.0},
    )
    loop = FirmwareLoopConfig(faults=WireFaults(cut_start_s=cut_start, cut_s=cut_s))
    fl = simulate_firmware(ahead, make_controller("fuzzy-fixed"), gpsim_firmware, loop=loop)
    run = fl.run
    assert fl.bytes_cut > 0
    k_cut = int(np.searchsorted(run.t_s, cut_start))
    peak_q = max(abs(run.left_sps[k_cut]), abs(run.right_sps[k_cut])) * 127 / DEFAULT_CONFIG.max_step_hz
    ramp_s = math.ceil(peak_q) * DEFAULT_CONFIG.ramp_ticks / DEFAULT_CONFIG.tick_hz
    stop_by = cut_start + DEFAULT_CONFIG.watchdog_s[1] + ramp_s + run.dt_s
    still = (run.t_s >= stop_by) & (run.t_s < cut_start + cut_s)
    assert still.any()
    assert np.all(np.diff(fl.position_steps[still], axis=0) == 0)
    k_still = int(np.argmax(still))
    assert fl.position_steps[-1, 0] > fl.position_steps[k_still, 0]  # moving again after the cut
