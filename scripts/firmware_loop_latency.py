"""What the wire latency costs: firmware-loop metrics minus the Python loop's, at 9600 baud and with none.

    .venv/bin/python scripts/firmware_loop_latency.py fuzzy-fixed crisp

For every named family of the default spec, 20 validation seeds: the Python reference loop,
the host-firmware loop at 9600 baud and the host-firmware loop at 10^8 baud (the frames
arrive within a tick: no wire latency); prints the mean paired difference of four task
metrics, firmware minus Python, for each baud rate.  Run from the checkout's root.
"""

import sys

sys.path.insert(0, ".")
import numpy as np

from fuzzytrack.analysis.metrics import task_metrics_of_run
from fuzzytrack.robot.backends.host import HostFirmware
from fuzzytrack.robot.controllers import make_controller
from fuzzytrack.sim import simulate
from fuzzytrack.sim.families import load_spec
from fuzzytrack.sim.firmware_loop import FirmwareLoopConfig, simulate_firmware
from fuzzytrack.sim.variants import sim_config

spec = load_spec()
config = sim_config(spec.plant, spec.dropouts[spec.dropout_name])
fw = HostFirmware()
M = ("rms_distance_m", "rms_bearing_deg", "rate_tv_per_s", "wheel_jerk_rms_mps3")
for cname in sys.argv[1:]:
    ctl = make_controller(cname)
    for fam in [f for f in spec.families if f.name.startswith("named/")]:
        acc = {k: {m: [] for m in M} for k in ("py", "fw9600", "fw_nolat")}
        for seed in fam.seeds("validation", 20):
            sc = fam.scenario(seed)
            runs = {
                "py": simulate(sc, ctl, config=config),
                "fw9600": simulate_firmware(sc, ctl, fw, config=config).run,
                "fw_nolat": simulate_firmware(
                    sc, ctl, fw, config=config, loop=FirmwareLoopConfig(baud=100_000_000)
                ).run,
            }
            for k, r in runs.items():
                row = task_metrics_of_run(r).rows()[0]
                for m in M:
                    acc[k][m].append(float(row[m]))
        out = [cname, fam.name.replace("named/", "")]
        for m in M:
            py = np.array(acc["py"][m])
            a = np.array(acc["fw9600"][m])
            b = np.array(acc["fw_nolat"][m])
            out.append(f"{m}: d9600 {np.mean(a - py):+.4g} d0lat {np.mean(b - py):+.4g}")
        print(" | ".join(out), flush=True)
