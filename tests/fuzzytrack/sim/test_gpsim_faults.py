"""Wire faults from a scenario file through the gpsim loop: the hex's watchdog stop, counted.

Marked as the other gpsim-loop tests (toolchain, slow): 2.5 s of simulated time, about 5 s
of gpsim on an idle core, in a gpsim session of its own.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from fuzzytrack.analysis.metrics import link_metrics
from fuzzytrack.robot.backends.host import HostFirmware
from fuzzytrack.robot.controllers import make_controller
from fuzzytrack.sim.firmware_loop import WATCHDOG_S, open_firmware, simulate_firmware
from fuzzytrack.sim.scenarios import load_scenarios

pytestmark = [pytest.mark.toolchain, pytest.mark.slow]


def test_gpsim_loop_reads_the_scenarios_link_cut_and_counts_one_stop(
    pic_toolchain: Path, host_firmware: HostFirmware, tmp_path: Path
) -> None:
    cut_start, cut_s = 0.5, 1.0
    path = tmp_path / "cut.json"
    entry = {
        "name": "ahead_cut",
        "duration_s": 2.5,
        "seed": 3,
        "ball": {"type": "static", "x_m": 2.0, "y_m": 0.0},
        "faults": {"link_cut": {"start_s": cut_start, "duration_s": cut_s}},
    }
    path.write_text(json.dumps([entry]), encoding="utf-8")
    sc = load_scenarios([path], include_default=False)["ahead_cut"]
    ctl = make_controller("fuzzy-fixed")
    fw = open_firmware("gpsim", target="16f877a")
    try:
        pic = simulate_firmware(sc, ctl, fw)  # no loop option: the scenario's faults
    finally:
        fw.close()
    host = simulate_firmware(sc, ctl, host_firmware)
    assert pic.faults == sc.faults and pic.bytes_cut > 0
    (stop,) = pic.watchdog_events
    assert cut_start + WATCHDOG_S - pic.run.dt_s <= stop.start_s <= cut_start + WATCHDOG_S
    assert stop.end_s is not None and stop.reported_s is not None
    assert link_metrics(pic).watchdog_stops == 1 and pic.watchdog_reports == 1
    # The hex's stop against the host build's: the same frames, to one frame either end.
    (h,) = host.watchdog_events
    assert abs(stop.start_s - h.start_s) <= pic.run.dt_s
    assert h.end_s is not None and abs(stop.end_s - h.end_s) <= pic.run.dt_s
    # In the trajectory: the stopped frames, the wheels at a standstill once the ramp is done.
    tail = pic.watchdog_stopped & (pic.run.t_s >= stop.start_s + 0.3)
    assert tail.any()
    assert np.all(np.diff(pic.position_steps[tail], axis=0) == 0)
    assert pic.position_steps[-1, 0] > pic.position_steps[np.flatnonzero(tail)[-1], 0]  # moving again
