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
from fuzzytrack.sim.firmware_loop import open_firmware, simulate_firmware
from fuzzytrack.sim.scenarios import Scenario
from tests.tolerances import GPSIM_LOOP_FRAME_STEPS, GPSIM_LOOP_TOTAL_STEPS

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
    gpsim_firmware: GpsimFirmware, host_firmware: HostFirmware
) -> None:
    ctl = make_controller("fuzzy-fixed")
    pic = simulate_firmware(_off_side(), ctl, gpsim_firmware)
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
    assert per_frame.max() <= GPSIM_LOOP_FRAME_STEPS, per_frame.max(axis=0)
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
