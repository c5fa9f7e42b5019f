"""Tracking-loop overhead: everything but detection, per frame, against the 1 ms budget.

    .venv/bin/python benchmarks/loop.py [--frames N] [--video FILE]

Runs :func:`fuzzytrack.robot.track.run_track` over the first ``N`` frames of the shared webcam
video with the paper's detector, against ``fuzzytrack virtual-robot`` (the host-built
firmware on a real pty, in its own process as a real robot would be), for each
controller and mode, and once without a link.  For every run it prints the mean loop
time, the detection time, the overhead (loop minus detection: decision, message,
serial exchange up to the status reply, log write) with its median and 95th
percentile from the run log, and the ratios overhead / detection and overhead /
budget (1 ms), both measured in the same run.  Then it times each overhead part on its
own (decide, encode, exchange, log write) over synthetic measurements.  The
"no wait" run sends without waiting for the reply (``--ack-wait-ms 0``: each reply is
matched on the next frame), the "no link" run is the loop without a robot.  Every run
is made twice: timed by the wall clock (what the loop takes, including waiting for the
virtual robot's process to be scheduled on a shared machine) and by the loop thread's
CPU time (``time.thread_time``: the host's own work, independent of other load).
"""

from __future__ import annotations

import argparse
import os
import select
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

# Run as `python benchmarks/loop.py`, this folder is sys.path[0]; a sibling script named
# like a package (benchmarks/vision.py) would shadow it.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

BUDGET_MS = 1.0
DEFAULT_VIDEO = Path(__file__).resolve().parents[1].parent / "shared" / "data/video/green-ball-640x480.mp4"


def _start_virtual_robot() -> tuple[subprocess.Popen[str], str]:
    exe = Path(sys.executable).parent / "fuzzytrack"
    proc = subprocess.Popen(
        [str(exe), "virtual-robot"], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True
    )
    assert proc.stdout is not None
    ready, _, _ = select.select([proc.stdout], [], [], 120)
    if not ready:
        proc.kill()
        raise SystemExit("virtual-robot printed no path")
    return proc, proc.stdout.readline().strip()


def _percentile(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(q * len(s)))]


def _run(
    video: Path,
    frames: int,
    controller: str,
    mode: str,
    port: str | None,
    log: Path,
    ack_wait: float | None,
    clock: Callable[[], float],
) -> dict[str, float]:
    from fuzzytrack.robot.controllers import make_controller
    from fuzzytrack.robot.link import SerialLink
    from fuzzytrack.robot.track import run_track
    from fuzzytrack.runlog import read_runlog
    from vision import PaperDetector, open_source

    link = SerialLink(port, stderr=None) if port is not None else None
    source = open_source(video)
    try:
        summary = run_track(
            source,
            detector=PaperDetector(),
            controller=make_controller(controller),
            link=link,
            log_path=log,
            mode=mode,  # type: ignore[arg-type]
            source_name=source.name,
            frame_period_s=1 / 23.98,
            ack_wait_s=ack_wait,
            max_frames=frames,
            clock=clock,
        )
    finally:
        if link is not None:
            link.close()
        source.close()
    per_frame = [
        (r.loop_s - r.detect_s) * 1e3
        for r in read_runlog(log).records
        if r.loop_s is not None and r.detect_s is not None
    ]
    if link is not None and summary.acked != summary.commands_sent:
        print(f"  warning: {summary.commands_sent - summary.acked} message(s) not acknowledged")
    return {
        "loop": summary.mean_loop_ms,
        "detect": summary.mean_detect_ms,
        "overhead": summary.mean_overhead_ms,
        "p50": statistics.median(per_frame),
        "p95": _percentile(per_frame, 0.95),
    }


def _parts(port: str, log_dir: Path) -> None:
    """Each overhead part on its own, over a fixed set of measurements."""
    from fuzzytrack.robot import protocol as P
    from fuzzytrack.robot.controllers import make_controller
    from fuzzytrack.robot.link import SerialLink
    from fuzzytrack.runlog import FrameRecord, RunHeader, RunLogWriter

    inputs = [((i % 41) * 15.0 - 300.0, float((i * 7) % 250), i % 9 != 0) for i in range(2000)]

    def per_call_us(fn: object, n: int) -> float:
        t = time.perf_counter()
        for i in range(n):
            fn(i)  # type: ignore[operator]
        return (time.perf_counter() - t) / n * 1e6

    print("\nparts, microseconds per frame:")
    for name in ("crisp", "fuzzy"):
        try:
            ctl = make_controller(name)
        except (ImportError, ValueError) as exc:
            print(f"  decide {name:6s}  (not available: {exc})")
            continue
        us = per_call_us(lambda i, c=ctl: c.decide(*inputs[i % len(inputs)]), 2000)
        print(f"  decide {name:6s} {us:9.1f}")
    us = per_call_us(lambda i: P.encode_rates(i, 0.5, -0.25), 20000)
    print(f"  encode rates  {us:9.1f}")
    with SerialLink(port, stderr=None) as link:
        msgs = [P.encode_legacy("F"), P.encode_rates(1, 0.5, -0.5)]
        us = per_call_us(lambda i: link.exchange(msgs[i % 2], timeout_s=0.05), 2000)
        print(f"  exchange      {us:9.1f}  (write, wait for the 9-byte reply over the pty)")
    header = RunHeader(
        controller="crisp", source="bench", frame_width=640, frame_height=480, detector="paper"
    )
    with RunLogWriter(log_dir / "parts.jsonl", header) as w:
        rec = FrameRecord(
            t_s=0.0, frame_index=0, found=True, x_offset_px=1.0, box_size_px=50.0, bbox=[1, 2, 3, 4]
        )
        us = per_call_us(lambda i: w.write(rec), 5000)
    print(f"  log write     {us:9.1f}  (one JSON line, flushed)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=300, help="frames per run (default 300)")
    ap.add_argument("--video", type=Path, default=DEFAULT_VIDEO)
    args = ap.parse_args()
    if not args.video.is_file():
        raise SystemExit(f"{args.video}: no such video (needs ../shared)")
    proc, port = _start_virtual_robot()
    try:
        with tempfile.TemporaryDirectory() as tmp:
            print(f"{args.frames} frames of {args.video.name}; virtual robot (host firmware) on {port}")
            print(
                f"{'controller':10s} {'mode':18s} {'clock':6s} {'loop ms':>8s} {'detect':>7s} "
                f"{'overhead':>9s} {'p50':>6s} {'p95':>6s} {'ovh/det':>8s} {'ovh/budget':>11s}"
            )
            runs = [
                ("crisp", "legacy", port, None),
                ("fuzzy", "rates", port, None),
                ("crisp", "on-chip", port, None),
                ("fuzzy", "on-chip", port, None),
                ("fuzzy", "rates", port, 0.0),
                ("crisp", "legacy", None, None),
            ]
            clocks = {"wall": time.perf_counter, "cpu": time.thread_time}
            for i, ((controller, mode, p, wait), clock) in enumerate(
                (run, clock) for clock in clocks for run in runs
            ):
                try:
                    log = Path(tmp) / f"run{i}.jsonl"
                    r = _run(args.video, args.frames, controller, mode, p, log, wait, clocks[clock])
                except (ImportError, ValueError) as exc:
                    print(f"{controller:10s} {mode:18s} (not available: {exc})")
                    continue
                label = mode if p is not None else "no link"
                label += " (no wait)" if wait == 0 else ""
                print(
                    f"{controller:10s} {label:18s} {clock:6s} {r['loop']:8.3f} {r['detect']:7.3f} "
                    f"{r['overhead']:9.3f} "
                    f"{r['p50']:6.3f} {r['p95']:6.3f} {r['overhead'] / r['detect']:8.3f} "
                    f"{r['overhead'] / BUDGET_MS:11.3f}"
                )
            _parts(port, Path(tmp))
    finally:
        os.kill(proc.pid, signal.SIGTERM)
        proc.wait(timeout=30)


if __name__ == "__main__":
    main()
