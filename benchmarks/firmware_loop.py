"""Firmware-in-the-loop speed: the host-built firmware loop against the Python loop, in one run.

    .venv/bin/python benchmarks/firmware_loop.py [--controller fuzzy-fixed] [--repeat 1]
                                                 [--gpsim [--gpsim-per-chunk]] [--json]

Every named (vision-free) scenario once through

* the Python reference loop, :func:`fuzzytrack.sim.simulate` (python-control);
* the batched Python loop, :func:`fuzzytrack.sim.batch.simulate_batch` (all scenarios at once,
  each stepped for the longest one's frames);
* the firmware loop, :func:`fuzzytrack.sim.firmware_loop.simulate_firmware` with the host
  build (``libfwhost``): measurement frames at 9600 baud, the chip's 5 kHz tick, step
  counters read every 2 ms;
* with ``--gpsim``, the gpsim loop: the same, with the SDCC-built 16F877A hex in gpsim
  (instruction cycles at 20 MHz / 4, STEP edges counted from gpsim's port-write log), one
  gpsim command batch and round trip per camera frame (``GpsimFirmware.run_schedule``);
* with ``--gpsim``, gpsim on its own: the same hex given a rate frame every camera frame for
  ``--alone-s`` simulated seconds, all in one ``run_schedule`` (one command batch, no loop
  round trips): the most the gpsim loop could reach, gpsim's own speed;
* with ``--gpsim-per-chunk`` as well, the gpsim loop driven as it was before
  ``run_schedule``: a round trip per <= 2 ms chunk and per byte hand-over, the rates read
  per frame (the loop's generic path, the back end's ``run_schedule`` hidden); same
  scenarios, same run, so the two figures share the load.

Each reports simulated seconds per CPU second of this process (``time.process_time``: per
core, whatever else the machine does) and the firmware loop's ratio to each Python loop.
The gpsim loop runs in two processes (this one and gpsim, each on its own core when one is
free), so it reports simulated seconds per wall second, and the CPU seconds of both
processes (gpsim's from ``/proc/PID/stat``) beside it: simulated s / (Python + gpsim CPU s)
is its speed on one core.
The load average is printed beside the figures; ``--json`` prints one JSON object last.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

from fuzzytrack.robot.backends.host import HostFirmware  # noqa: E402
from fuzzytrack.robot.controllers import make_controller  # noqa: E402
from fuzzytrack.sim import load_scenarios, simulate  # noqa: E402
from fuzzytrack.sim.batch import frame_count, simulate_batch  # noqa: E402
from fuzzytrack.sim.families import load_spec  # noqa: E402
from fuzzytrack.sim.firmware_loop import open_firmware, simulate_firmware  # noqa: E402
from fuzzytrack.sim.variants import sim_config  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--controller", default="fuzzy-fixed", help="controller (default: %(default)s)")
    ap.add_argument("--repeat", type=int, default=1, help="passes over the named scenarios")
    ap.add_argument("--gpsim", action="store_true", help="also time the gpsim loop (16F877A hex)")
    ap.add_argument("--alone-s", type=float, default=10.0, help="simulated s of gpsim on its own")
    ap.add_argument(
        "--gpsim-per-chunk",
        action="store_true",
        help="with --gpsim: also time the gpsim loop without run_schedule (before; slow)",
    )
    ap.add_argument("--json", action="store_true", help="print one JSON object last")
    args = ap.parse_args()
    spec = load_spec()
    config = sim_config(spec.plant, spec.dropout)
    named = [s for s in load_scenarios().values() if not s.vision]
    ctl = make_controller(args.controller)
    fw = HostFirmware()
    sim_s = args.repeat * sum(s.duration_s for s in named)
    load0 = os.getloadavg()

    def timed(fn: object) -> float:
        t0 = time.process_time()
        for _ in range(args.repeat):
            fn()  # type: ignore[operator]
        return time.process_time() - t0

    ref = timed(lambda: [simulate(s, ctl, config=config) for s in named])
    n_max = max(frame_count(s.duration_s, config.dt_s) for s in named)
    bat = timed(lambda: simulate_batch(named, ctl, config=config, n_frames=n_max))
    bat_s = args.repeat * len(named) * (n_max - 1) * config.dt_s  # every run steps the longest's frames
    fwl = timed(lambda: [simulate_firmware(s, ctl, fw, config=config) for s in named])
    out = {
        "controller": args.controller,
        "scenarios": len(named),
        "simulated_s": sim_s,
        "reference_x_realtime": sim_s / ref,
        "batched_x_realtime": bat_s / bat,
        "firmware_host_x_realtime": sim_s / fwl,
        "firmware_vs_reference": ref / fwl,
        "firmware_vs_batched": (sim_s / fwl) / (bat_s / bat),
        "load_average": [*load0, *os.getloadavg()],
    }
    print(f"{len(named)} named scenarios, {sim_s:.0f} simulated s, controller {args.controller}")
    print(f"  python reference loop : {out['reference_x_realtime']:7.1f}x real time per core")
    print(f"  python batched loop   : {out['batched_x_realtime']:7.1f}x real time per core")
    print(
        f"  host firmware loop    : {out['firmware_host_x_realtime']:7.1f}x real time per core "
        f"({out['firmware_vs_reference']:.2f}x the reference, {out['firmware_vs_batched']:.3f}x the batched)"
    )
    if args.gpsim:
        alone = _gpsim_alone(args.alone_s, config.dt_s)
        out.update(alone)
        print(
            f"  gpsim on its own      : {alone['gpsim_alone_x_realtime']:7.2f}x real time on one core "
            f"({args.alone_s:g} s of frames in one command batch: {alone['gpsim_alone_cpu_s']:.1f} CPU s)"
        )
        runs = [("", False)] + ([("per_chunk_", True)] if args.gpsim_per_chunk else [])
        for prefix, per_chunk in runs:
            got = _gpsim_loop(named, ctl, config, args.repeat, sim_s, per_chunk=per_chunk)
            out.update({k.replace("gpsim_", f"gpsim_{prefix}", 1): v for k, v in got.items()})
            label = "gpsim loop, per chunk" if per_chunk else "gpsim firmware loop  "
            print(
                f"  {label}: {got['firmware_gpsim_x_realtime_wall']:7.2f}x real time (wall), "
                f"{got['firmware_gpsim_x_realtime_one_core']:.2f}x on one core "
                f"(Python {got['gpsim_loop_python_cpu_s']:.1f} + "
                f"gpsim {got['gpsim_loop_gpsim_cpu_s']:.1f} CPU s, "
                f"{got['gpsim_round_trips']:.0f} round trips, {got['gpsim_commands']:.0f} commands)"
            )
        if args.gpsim_per_chunk:
            ratio = (
                out["firmware_gpsim_x_realtime_one_core"]
                / out["firmware_gpsim_per_chunk_x_realtime_one_core"]
            )
            out["gpsim_schedule_vs_per_chunk"] = ratio
            print(f"  run_schedule against per chunk: {ratio:.2f}x (one core)")
    print(f"  load average before {load0[0]:.1f}, after {os.getloadavg()[0]:.1f} (2 cores)")
    if args.json:
        print(json.dumps(out))


def _cpu_s(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` (Linux ``/proc/PID/stat``, fields 14-15)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _gpsim_alone(sim_s: float, dt_s: float) -> dict[str, float]:
    """gpsim's own speed on this hex: a rate frame per camera frame, all in one run_schedule."""
    from fuzzytrack.robot.backends.gpsim import GpsimFirmware
    from fuzzytrack.robot.protocol import encode_rates

    fw = GpsimFirmware(chip="pic16f877a", reply_timeout_s=600.0)  # one long batch
    byte = 10 * fw.tick_hz / 9600
    rx = []
    frames = int(sim_s / dt_s)
    for k in range(frames):
        t0 = round(k * dt_s * fw.tick_hz)
        rx += [(t0 + round(i * byte), b) for i, b in enumerate(encode_rates(k & 0xFF, 0.5, 0.3))]
    try:
        g0, c0 = _cpu_s(fw.gpsim_pid), time.process_time()
        done = fw.run_schedule(round(frames * dt_s * fw.tick_hz), rx)
        gp, py = _cpu_s(fw.gpsim_pid) - g0, time.process_time() - c0
    finally:
        fw.close()
    assert done.motors.position_steps[0] > 0 and len(done.tx) > 0  # it ran and answered
    return {
        "gpsim_alone_x_realtime": frames * dt_s / gp,
        "gpsim_alone_cpu_s": gp,
        "gpsim_alone_python_cpu_s": py,
    }


class _PerChunk:
    """The gpsim back end with ``run_schedule`` hidden: the loop then takes its generic path
    (a round trip per <= 2 ms chunk and per byte hand-over), as before ``run_schedule``."""

    def __init__(self, fw: Any) -> None:
        self._fw = fw

    def __getattr__(self, name: str) -> Any:
        if name == "run_schedule":
            raise AttributeError(name)
        return getattr(self._fw, name)


def _gpsim_loop(
    named: list[Any], ctl: Any, config: Any, repeat: int, sim_s: float, *, per_chunk: bool
) -> dict[str, float]:
    from fuzzytrack.robot.backends.gpsim import GpsimFirmware

    fw = open_firmware("gpsim", target="16f877a")
    assert isinstance(fw, GpsimFirmware)
    pid = fw.gpsim_pid
    session = fw._session  # counting its traffic: the round trips and commands sent
    sync = session.sync
    traffic = {"round_trips": 0, "commands": 0}

    def counted(commands: Any = ()) -> list[str]:
        traffic["round_trips"] += 1
        traffic["commands"] += len(commands) + 1  # and the echo marker
        return sync(commands)

    session.sync = counted  # type: ignore[method-assign]
    chip: Any = _PerChunk(fw) if per_chunk else fw
    try:
        g0, c0, w0 = _cpu_s(pid), time.process_time(), time.perf_counter()
        for _ in range(repeat):
            for s in named:
                simulate_firmware(s, ctl, chip, config=config)
        wall, py, gp = time.perf_counter() - w0, time.process_time() - c0, _cpu_s(pid) - g0
    finally:
        fw.close()
    return {
        "firmware_gpsim_x_realtime_wall": sim_s / wall,
        "firmware_gpsim_x_realtime_one_core": sim_s / (py + gp),
        "gpsim_loop_python_cpu_s": py,
        "gpsim_loop_gpsim_cpu_s": gp,
        "gpsim_loop_wall_s": wall,
        "gpsim_round_trips": float(traffic["round_trips"]),
        "gpsim_commands": float(traffic["commands"]),
        "gpsim_commands_per_simulated_s": traffic["commands"] / sim_s,
    }


if __name__ == "__main__":
    main()
