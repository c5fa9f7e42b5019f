"""Firmware in the loop: the real firmware closes the simulated loop.

The Python loop (:mod:`fuzzytrack.sim.run`) models the drive; here the firmware moves it.
Per camera frame the simulated camera's measurement (the same seeded
:class:`~fuzzytrack.sim.camera.GeometricSensor` draws as the Python loop, same latency)
goes to a :class:`~fuzzytrack.robot.backends.FirmwareBackend` as the message
``track`` would send: a measurement frame (``track --on-chip``: the chip runs its crisp
rule or its fuzzy tables) for ``crisp`` and ``fuzzy-fixed``, or a rate frame carrying a
host-side controller's decision.  The bytes travel a simulated wire: byte ``i`` of a
message sent at ``t`` reaches the chip's UART at ``t + (i + 1) * 10 / baud`` (8N1), after
the previous message has left the line; the chip's replies come back the same way.

One clock: the back end's own tick (``tick_hz``: 5 kHz timer ticks for the host build,
instruction cycles at 20 MHz / 4 for gpsim).  Between events (byte arrivals, frame
times) the chip runs in chunks of at most ``pose_step_s``; after each chunk its signed
step counters are read and the pose advances by the arc those step counts make
(left and right rim travel ``d_l, d_r``, ``dtheta = (d_r - d_l) / wheel_base``, chord
``(d_l + d_r) / 2 * sinc(dtheta / 2)``), so the wheels move by the firmware's STEP/DIR
outputs, never by the Python drive model.  A
:class:`~fuzzytrack.robot.backends.ScheduledBackend` (gpsim) runs each frame period in one
call instead, the bytes due in it handed over at their ticks, and returns its STEP edges
and sent bytes tick-stamped: the pose takes the same chunks from the edges' ticks, each
chip byte goes on the wire at its own tick (one gpsim round trip per frame, not one per
chunk and byte).

Wire faults (:class:`~fuzzytrack.sim.faults.WireFaults`, the scenario's ``faults`` unless
the loop configuration gives its own): each host byte dropped or corrupted (one random
bit flipped) at a rate, and the link cut (every byte lost, both ways) for an interval.
The chip's watchdog stops then show in the trajectory (:attr:`FirmwareLoopRun.watchdog_stopped`,
:attr:`FirmwareLoopRun.watchdog_events`) and are counted.  They are read from the chip's
own replies as it sends them, before the wire: each reply whose watchdog flag is set
re-arms a stop that began the watchdog time (:data:`WATCHDOG_S`) after the chip's
previous accepted frame; a silence longer than that at the end of the run is a stop not
reported yet.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt

from fuzzy.controller import Controller
from fuzzytrack.pic.toolchain import UART_BAUD, find_gpsim, get_target
from fuzzytrack.robot.backends import FirmwareBackend, ScheduledBackend
from fuzzytrack.robot.protocol import (
    REPLY_FLAG_WATCHDOG,
    ReplyParser,
    StatusReply,
    dequantise_rate,
    encode_command,
    encode_measurement,
    encode_rates,
)
from fuzzytrack.sim.camera import GeometricSensor, Sensor, project_ball
from fuzzytrack.sim.faults import WireFaults
from fuzzytrack.sim.run import COMMAND_CODES, SimConfig, SimRun, save_run, scenario_signals
from fuzzytrack.sim.scenarios import Scenario
from fuzzytrack.sim.stepgen import DEFAULT_CONFIG, RATE_MAX_Q

__all__ = [
    "CHIP_CONTROLLERS",
    "FIRMWARE_BACKENDS",
    "WATCHDOG_S",
    "FirmwareLoopConfig",
    "FirmwareLoopRun",
    "WatchdogStop",
    "WireFaults",
    "check_firmware_choice",
    "firmware_label",
    "message_mode",
    "open_firmware",
    "save_firmware_run",
    "simulate_firmware",
]

#: ``--firmware`` values: the host build (software in the loop), the hex in gpsim (processor in the loop).
FIRMWARE_BACKENDS: tuple[str, ...] = ("host", "gpsim")

#: Controllers the chip runs itself from a measurement frame (flag ``fuzzy`` selects the tables).
CHIP_CONTROLLERS: dict[str, bool] = {"crisp": False, "fuzzy-fixed": True}

#: The link watchdog's time (s): the chip stops the motors 500..502 ms after its last valid
#: frame (firmware/PROTOCOL.md, "Link watchdog"); a stop is dated from the earliest.
WATCHDOG_S: float = DEFAULT_CONFIG.watchdog_s[0]


@dataclass(frozen=True, slots=True)
class WatchdogStop:
    """One stop of the motors by the chip's link watchdog.

    Attributes
    ----------
    start_s : float
        When the chip stopped the motors: its previous accepted frame plus :data:`WATCHDOG_S`.
    end_s : float or None
        When the frame that re-armed it reached the chip; None: still stopped at the run's end.
    reported_s : float or None
        When the reply with the watchdog flag reached the host; None: lost on the wire or
        not sent yet.
    """

    start_s: float
    end_s: float | None
    reported_s: float | None


@dataclass(frozen=True, slots=True)
class FirmwareLoopConfig:
    """How the firmware is wired into the loop.

    Parameters
    ----------
    baud : int
        Line rate (8N1, 10 bits a byte); the firmware's 9600.
    on_chip : bool or None
        Send measurement frames (the chip decides) rather than rate frames (the host
        controller decides).  None: on chip for :data:`CHIP_CONTROLLERS`, else rates.
    pose_step_s : float
        Longest chip run between two reads of its step counters (2 ms: one ramp tick).
    faults : WireFaults, optional
        Faults on the wire; None: the scenario's own (:attr:`Scenario.faults`), or none.
    """

    baud: int = UART_BAUD
    on_chip: bool | None = None
    pose_step_s: float = 0.002
    faults: WireFaults | None = None

    def __post_init__(self) -> None:
        if self.baud <= 0 or not self.pose_step_s > 0:
            raise ValueError("FirmwareLoopConfig: baud and pose_step_s must be positive")


@dataclass(frozen=True)
class FirmwareLoopRun:
    """A firmware-in-the-loop run: the per-frame trace plus what the wire and chip did.

    Attributes
    ----------
    run : SimRun
        The trace in the Python loop's form (metrics apply unchanged); ``left_sps`` and
        ``right_sps`` are the chip's applied (ramped) rates, ``left_rate``/``right_rate``
        its target rates from its latest reply (on chip) or the host's decision (rates).
    firmware : str
        ``"host"`` or ``"gpsim"``.
    mode : str
        ``"on-chip"`` or ``"rates"``.
    position_steps : ndarray, shape (n, 2)
        The chip's signed step counters (left, right) at each frame.
    reply_latency_s : ndarray
        Per answered frame, time from the first byte sent to the reply's last byte received.
    watchdog_stops : int
        Stops of the motors by the chip's link watchdog (``len(watchdog_events)``).
    watchdog_events : tuple of WatchdogStop
        Each stop: when it began, when the chip was re-armed, when the host heard of it.
    watchdog_stopped : ndarray of bool, shape (n,)
        Per frame: the watchdog holds the motors stopped (inside a stop's interval).
    watchdog_reports : int
        Replies the host received with the watchdog flag set.
    frames_sent, replies, bytes_dropped, bytes_corrupted, bytes_cut : int
        Wire counters.
    chip_rx_dropped, chip_frame_errors : int
        The chip's own link error counters at the end (its replies' uint8 counters, unwrapped).
    faults : WireFaults
        The faults the run had.
    """

    run: SimRun
    firmware: str
    mode: str
    position_steps: npt.NDArray[np.int64]
    reply_latency_s: npt.NDArray[np.float64]
    watchdog_stops: int
    frames_sent: int
    replies: int
    bytes_dropped: int
    bytes_corrupted: int
    bytes_cut: int
    watchdog_events: tuple[WatchdogStop, ...] = ()
    watchdog_stopped: npt.NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    watchdog_reports: int = 0
    chip_rx_dropped: int = 0
    chip_frame_errors: int = 0
    faults: WireFaults = field(default_factory=WireFaults)

    @property
    def watchdog_stopped_s(self) -> float:
        """Total time the watchdog held the motors stopped (s; a stop open at the end counts to the end)."""
        end = float(self.run.t_s[-1]) + self.run.dt_s if len(self.run) else 0.0
        return float(sum((e.end_s if e.end_s is not None else end) - e.start_s for e in self.watchdog_events))


def message_mode(controller: Controller, on_chip: bool | None) -> str:
    """``"on-chip"`` or ``"rates"`` for ``controller``; ValueError naming the choices otherwise."""
    name = str(controller.name)
    if on_chip is None:
        return "on-chip" if name in CHIP_CONTROLLERS else "rates"
    if on_chip and name not in CHIP_CONTROLLERS:
        raise ValueError(
            f"the chip does not run controller {name!r}; choose one of {', '.join(CHIP_CONTROLLERS)} "
            "or send its decisions as rate frames"
        )
    return "on-chip" if on_chip else "rates"


def firmware_label(firmware: str, target: str | None = None) -> str:
    """The loop's name in run labels: ``host``, ``gpsim`` (the 16F877A) or ``gpsim-18f4550``."""
    if firmware == "gpsim" and target is not None and get_target(target).name != "16f877a":
        return f"gpsim-{get_target(target).name}"
    return firmware


def _split(firmware: str) -> tuple[str, str | None]:
    """``"gpsim-18f4550"`` -> ``("gpsim", "18f4550")``; other names unchanged, no target."""
    head, sep, chip = firmware.partition("-")
    return (head, chip) if sep and head == "gpsim" else (firmware, None)


def check_firmware_choice(firmware: str, controllers: list[str], *, target: str | None = None) -> None:
    """Refuse, in one line naming what to install or choose, a firmware loop that cannot run.

    Raises
    ------
    ValueError
        Unknown back end or target, or a controller the chip does not run.
    OSError
        gpsim missing (:class:`fuzzytrack.pic.toolchain.ToolchainError`, naming the installer).
    """
    firmware, chip = _split(firmware)
    if firmware not in FIRMWARE_BACKENDS:
        raise ValueError(f"--firmware must be one of {', '.join(FIRMWARE_BACKENDS)}, got {firmware!r}")
    for t in (target, chip):
        if t is not None:
            get_target(t)
    if firmware == "gpsim":
        bad = [c for c in controllers if c not in CHIP_CONTROLLERS]
        if bad:
            raise ValueError(
                f"--firmware gpsim runs the chip's own controllers only ({', '.join(CHIP_CONTROLLERS)}); "
                f"the chip does not run {', '.join(bad)}"
            )
        find_gpsim()


def open_firmware(firmware: str, *, needs_tables: bool = False, target: str | None = None) -> FirmwareBackend:
    """The back end named ``firmware``, checked; ValueError/OSError in one line otherwise.

    ``needs_tables``: the run asks the chip's fuzzy controller, so the library must link
    the generated tables (``firmware/generated``), not the test double.  ``target``: the
    PIC of the gpsim loop (default 16f877a, or the one ``gpsim-CHIP`` names); its hex is
    built with SDCC when missing.
    """
    check_firmware_choice(firmware, [], target=target)
    firmware, chip = _split(firmware)
    if firmware == "gpsim":
        from fuzzytrack.robot.backends.gpsim import GpsimFirmware

        return GpsimFirmware(chip="pic" + get_target(target or chip or "16f877a").name)
    from fuzzytrack.robot.backends.host import HostFirmware

    fw = HostFirmware()
    if needs_tables and fw.fis_kind != "tables":
        raise ValueError(
            f"{fw.path} links no generated fuzzy tables (fis: {fw.fis_kind}); "
            "generate them with `fuzzytrack codegen` into firmware/generated and rebuild"
        )
    return fw


def _arc(pose: list[float], d_left_m: float, d_right_m: float, wheel_base_m: float) -> None:
    dth = (d_right_m - d_left_m) / wheel_base_m
    s = 0.5 * (d_left_m + d_right_m)
    h = 0.5 * dth
    chord = s * (1.0 - h * h / 6.0 if abs(h) < 1e-6 else math.sin(h) / h)
    mid = pose[2] + h
    pose[0] += chord * math.cos(mid)
    pose[1] += chord * math.sin(mid)
    pose[2] += dth


def simulate_firmware(
    scenario: Scenario,
    controller: Controller,
    firmware: FirmwareBackend,
    *,
    config: SimConfig | None = None,
    loop: FirmwareLoopConfig | None = None,
    sensor: Sensor | None = None,
    progress: Callable[[int], None] | None = None,
) -> FirmwareLoopRun:
    """Run ``scenario`` with ``firmware`` driving the wheels.

    Parameters
    ----------
    scenario : Scenario
        Ball motion, seed and duration (as for :func:`fuzzytrack.sim.run.simulate`).
    controller : fuzzy.Controller
        Decides on the host (rate frames), or names the chip's controller (on chip).
    firmware : FirmwareBackend
        The chip; it is reset first.
    config : SimConfig, optional
        Frame rate, drive geometry and camera (the drive's rate and ramp are the chip's).
    loop : FirmwareLoopConfig, optional
        Baud rate, message mode, wire faults (default: the scenario's ``faults``).
    sensor : Sensor, optional
        The camera's measurement model; the seeded geometric one by default.
    progress : callable, optional
        Called with the frame index after each frame.

    Returns
    -------
    FirmwareLoopRun
    """
    cfg = config if config is not None else SimConfig()
    lc = loop if loop is not None else FirmwareLoopConfig()
    mode = message_mode(controller, lc.on_chip)
    fuzzy_on_chip = CHIP_CONTROLLERS.get(str(controller.name), False)
    sig = scenario_signals(scenario, cfg.dt_s)
    t, bx, by, vis, light = sig.t_s, sig.ball_x_m, sig.ball_y_m, sig.visible, sig.lighting
    n = t.size
    if sensor is None:
        sensor = GeometricSensor(cfg.camera, n_frames=n, seed=scenario.seed, dropout=cfg.dropout)
    hz = int(firmware.tick_hz)
    byte_ticks = 10.0 * hz / lc.baud
    # A back end whose UART model shifts the bits itself (gpsim's usart module) is handed
    # each byte when its start bit goes out, and returns chip bytes once they have arrived.
    serialises = bool(getattr(firmware, "uart_serialises", False))
    rx_lead = byte_ticks if serialises else 0.0
    tx_line = 0.0 if serialises else byte_ticks
    chunk = max(1, round(lc.pose_step_s * hz))
    drive = cfg.drive
    mps = drive.metres_per_step
    faults = lc.faults if lc.faults is not None else (scenario.faults or WireFaults())
    # Seeded by the run (a family's scenario seed comes from (family, seed)) and the
    # faults' own stream tag, apart from the camera's draws; a zero rate draws nothing.
    rng = np.random.default_rng([scenario.seed, faults.seed])
    half = cfg.camera.width_px / 2.0

    firmware.reset()
    firmware.tx_read()
    parser = ReplyParser()
    chip_parser = ReplyParser()  # the chip's replies as sent, before the wire
    arrived_at: dict[int, float] = {}  # seq -> tick its message's last byte reaches the chip
    accepted: list[tuple[float, int, int]] = []  # (tick, seq, flags) of each frame the chip answered
    chip_counts = [0, 0, 0, 0]  # rx_dropped, frame_errors unwrapped; their last raw values
    reported: list[tuple[float, int]] = []  # (tick, seq) of each flagged reply the host received
    pose = [float(v) for v in scenario.robot_pose]
    last_pos = firmware.positions()
    now = 0  # chip ticks
    line_free = 0.0  # host -> chip line busy until this tick
    back_free = 0.0  # chip -> host line busy until this tick
    pending: list[tuple[int, int]] = []  # (arrival tick, byte) host -> chip
    inflight: list[tuple[float, int]] = []  # (arrival tick, byte) chip -> host
    sent_at: dict[int, int] = {}
    latencies: list[float] = []
    counters = {"dropped": 0, "corrupted": 0, "cut": 0}
    watchdog_reports = 0
    last_target = (0, 0)
    last_command = ""
    lat = cfg.camera.latency_frames
    delay: list[tuple[float, float, float]] = [(0.0, 0.0, 0.0)] * lat

    out = {k: np.zeros(n) for k in ("x", "y", "th", "lsps", "rsps", "found", "xo", "box", "lr", "rr")}
    steps = np.zeros((n, 2), dtype=np.int64)
    letters: list[str] = []

    scheduled = firmware if isinstance(firmware, ScheduledBackend) else None

    def run_to(target: int) -> None:
        nonlocal now, last_pos, back_free
        if scheduled is not None:
            run_scheduled(scheduled, target)
            return
        while now < target:
            nxt = min(target, now + chunk)
            if pending and pending[0][0] < nxt:
                nxt = max(now, pending[0][0])
            if nxt > now:
                firmware.advance_ticks(nxt - now)
                pos = firmware.positions()
                _arc(
                    pose,
                    (pos[0] - last_pos[0]) * mps,
                    (pos[1] - last_pos[1]) * mps,
                    drive.wheel_base_m,
                )
                last_pos = pos
                now = nxt
            while pending and pending[0][0] <= now:
                firmware.rx(bytes([pending.pop(0)[1]]))
            tx = firmware.tx_read()
            for reply in chip_parser.feed(tx):
                if isinstance(reply, StatusReply):
                    chip_answered(reply)
            for b in tx:
                back_free = max(back_free, float(now)) + tx_line
                if faults.cut(back_free / hz):
                    counters["cut"] += 1
                    continue
                inflight.append((back_free, b))
            if inflight and inflight[0][0] <= now:
                deliver()

    def run_scheduled(chip: ScheduledBackend, target: int) -> None:
        # The same run as above in one call: the bytes due before ``target`` handed over
        # at their ticks, the pose advanced over the same <= pose_step_s chunks from the
        # STEP edges' tick stamps, each chip byte put on the wire at its own tick.
        nonlocal now, last_pos, back_free
        if target <= now:
            return
        rx: list[tuple[int, int]] = []
        while pending and pending[0][0] < target:
            tick, b = pending.pop(0)
            rx.append((max(tick, now), b))
        done = chip.run_schedule(target, rx)
        pos = list(last_pos)
        i, edges = 0, done.steps
        edge = now
        while edge < target:
            edge = min(target, edge + chunk)
            while i < len(edges) and edges[i][0] < edge:
                pos[edges[i][1]] += edges[i][2]
                i += 1
            _arc(pose, (pos[0] - last_pos[0]) * mps, (pos[1] - last_pos[1]) * mps, drive.wheel_base_m)
            last_pos = (pos[0], pos[1])
        now = target
        for sent, b in done.tx:
            for reply in chip_parser.feed(bytes([b])):
                if isinstance(reply, StatusReply):
                    chip_answered(reply)
            back_free = max(back_free, sent) + tx_line
            if faults.cut(back_free / hz):
                counters["cut"] += 1
                continue
            inflight.append((back_free, b))
        if inflight and inflight[0][0] <= now:
            deliver()

    def chip_answered(reply: StatusReply) -> None:
        # Every frame the chip accepts it answers; the reply echoes the frame's seq.
        accepted.append((arrived_at.get(reply.seq, float(now)), reply.seq, reply.flags))
        for i, v in enumerate((reply.rx_dropped, reply.frame_errors)):
            chip_counts[i] += (v - chip_counts[2 + i]) & 0xFF
            chip_counts[2 + i] = v

    def deliver() -> None:
        # Reply bytes that have arrived by now, each at its own arrival tick.
        nonlocal watchdog_reports, last_target, last_command
        while inflight and inflight[0][0] <= now:
            arrived, b = inflight.pop(0)
            for reply in parser.feed(bytes([b])):
                if not isinstance(reply, StatusReply):
                    continue
                start = sent_at.pop(reply.seq, None)
                if start is not None:
                    latencies.append((arrived - start) / hz)
                if reply.flags & REPLY_FLAG_WATCHDOG:
                    watchdog_reports += 1
                    reported.append((arrived, reply.seq))
                last_target = (reply.left_rate_q, reply.right_rate_q)
                last_command = reply.command or ""

    for k in range(n):
        frame_tick = round(t[k] * hz)
        run_to(frame_tick)
        # Reply bytes still travelling are delivered at their own times on later frames.
        m = firmware.motors()
        steps[k] = m.position_steps
        out["x"][k], out["y"][k], out["th"][k] = pose
        out["lsps"][k] = DEFAULT_CONFIG.steps_per_s(m.rate_q[0])
        out["rsps"][k] = DEFAULT_CONFIG.steps_per_s(m.rate_q[1])
        now_meas = sensor.measure(
            k, (pose[0], pose[1], pose[2]), (float(bx[k]), float(by[k])), bool(vis[k]), float(light[k])
        )
        if lat:
            delay.append(now_meas)
            meas = delay.pop(0)
        else:
            meas = now_meas
        found = meas[0] > 0.5
        xo = min(half, max(-half, meas[1])) if found else 0.0
        box = max(0.0, meas[2]) if found else 0.0
        out["found"][k], out["xo"][k], out["box"][k] = float(found), meas[1], meas[2]
        seq = k & 0xFF
        if mode == "on-chip":
            message = encode_measurement(
                seq, found=found, fuzzy=fuzzy_on_chip, x_offset_px=xo, box_size_px=box
            )
        else:
            d = controller.decide(xo, box, found)
            if d.command is not None and controller.kind == "letters":
                message = encode_command(seq, d.command)
            else:
                message = encode_rates(seq, d.left_rate, d.right_rate)
            last_target = (round(d.left_rate * RATE_MAX_Q), round(d.right_rate * RATE_MAX_Q))
            last_command = d.command or ""
        sent_at[seq] = frame_tick
        start = max(float(frame_tick), line_free)
        for i, b in enumerate(message):
            arrive = start + (i + 1) * byte_ticks
            if faults.cut(arrive / hz):
                counters["cut"] += 1
                continue
            if faults.drop_rate and rng.random() < faults.drop_rate:
                counters["dropped"] += 1
                continue
            if faults.corrupt_rate and rng.random() < faults.corrupt_rate:
                b ^= 1 << int(rng.integers(0, 8))
                counters["corrupted"] += 1
            pending.append((math.ceil(arrive - rx_lead), b))
        line_free = start + len(message) * byte_ticks
        arrived_at[seq] = line_free
        out["lr"][k] = dequantise_rate(last_target[0])
        out["rr"][k] = dequantise_rate(last_target[1])
        letters.append(last_command if last_command in COMMAND_CODES else "")
        if progress is not None:
            progress(k)

    events = _watchdog_stops(accepted, reported, end_tick=now, hz=hz)
    stopped = np.zeros(n, dtype=bool)
    for e in events:
        stopped |= (t >= e.start_s) & (t < (e.end_s if e.end_s is not None else math.inf))
    proj = project_ball(cfg.camera, out["x"], out["y"], out["th"], bx, by)
    run = SimRun(
        scenario=scenario.name,
        controller=f"{controller.name}+{firmware.name}",
        seed=scenario.seed,
        dt_s=cfg.dt_s,
        t_s=t,
        x_m=out["x"],
        y_m=out["y"],
        theta_rad=out["th"],
        left_sps=out["lsps"],
        right_sps=out["rsps"],
        ball_x_m=bx,
        ball_y_m=by,
        ball_visible=vis,
        lighting=light,
        found=out["found"] > 0.5,
        x_offset_px=out["xo"],
        box_size_px=out["box"],
        left_rate=out["lr"],
        right_rate=out["rr"],
        command=np.array(letters, dtype="<U1"),
        true_found=proj.found & vis,
        true_x_offset_px=np.where(vis, proj.x_offset_px, 0.0),
        true_box_size_px=np.where(vis, proj.box_size_px, 0.0),
        vision=scenario.vision,
        config=cfg,
    )
    return FirmwareLoopRun(
        run=run,
        firmware=str(firmware.name),
        mode=mode,
        position_steps=steps,
        reply_latency_s=np.asarray(latencies, dtype=np.float64),
        watchdog_stops=len(events),
        frames_sent=n,
        replies=len(latencies),
        bytes_dropped=counters["dropped"],
        bytes_corrupted=counters["corrupted"],
        bytes_cut=counters["cut"],
        watchdog_events=events,
        watchdog_stopped=stopped,
        watchdog_reports=watchdog_reports,
        chip_rx_dropped=chip_counts[0],
        chip_frame_errors=chip_counts[1],
        faults=faults,
    )


def _watchdog_stops(
    accepted: list[tuple[float, int, int]], reported: list[tuple[float, int]], *, end_tick: float, hz: int
) -> tuple[WatchdogStop, ...]:
    """The watchdog's stops from the chip's answered frames ``(tick, seq, flags)``, in order.

    A reply with the watchdog flag ends a stop that began :data:`WATCHDOG_S` after the
    previous answered frame (or the reset); a silence longer than that at the end is a
    stop still open.  ``reported``: ``(tick, seq)`` of each flagged reply the host received,
    in order: the wire keeps the order and only loses bytes, so they are the chip's flagged
    replies less the lost ones, matched by their seq.
    """
    wd = WATCHDOG_S * hz
    out: list[WatchdogStop] = []
    prev = 0.0
    heard = list(reported)
    for tick, seq, flags in accepted:
        if flags & REPLY_FLAG_WATCHDOG:
            got = None
            if heard and heard[0][1] == seq:
                got = heard.pop(0)[0] / hz
            # The chip trips once per silence, never sooner than wd after its last frame.
            out.append(WatchdogStop(min(prev + wd, tick) / hz, tick / hz, got))
        prev = tick
    if end_tick - prev > wd:
        out.append(WatchdogStop((prev + wd) / hz, None, None))
    return tuple(out)


def save_firmware_run(fl: FirmwareLoopRun, path: str | Path, *, rule_file: str | None = None) -> Path:
    """Write a firmware-loop run as a run log (:func:`fuzzytrack.sim.run.save_run`) with its link state.

    Per frame, ``truth.extra`` adds ``watchdog_stopped`` (1 while the chip's watchdog holds
    the motors) and the chip's step counters ``left_steps``/``right_steps``; beside the
    wheel rates ``left_sps``/``right_sps`` that go to zero on a stop.  Event lines:
    ``link_cut`` / ``link_restored`` at the cut's ends, ``watchdog_stop`` when the chip
    stopped the motors, ``watchdog_rearmed`` when a frame reached it again and
    ``watchdog_reported`` when its flagged reply reached the host.  The header's ``extra``
    holds the firmware, the message mode, the faults and the link counters.
    """
    events: list[tuple[float, str, str]] = []
    f = fl.faults
    if f.cut_start_s is not None and f.cut_s > 0:
        events.append((f.cut_start_s, "link_cut", f"every byte lost both ways for {f.cut_s:g} s"))
        events.append((f.cut_start_s + f.cut_s, "link_restored", ""))
    for e in fl.watchdog_events:
        events.append(
            (e.start_s, "watchdog_stop", f"no valid frame for {WATCHDOG_S:g} s: both motors stopped")
        )
        if e.end_s is not None:
            events.append((e.end_s, "watchdog_rearmed", "a valid frame reached the chip"))
        if e.reported_s is not None:
            events.append((e.reported_s, "watchdog_reported", "reply with the watchdog flag received"))
    return save_run(
        fl.run,
        path,
        rule_file=rule_file,
        detector=f"simulated, firmware in the loop ({fl.firmware}, {fl.mode})",
        frame_extra={
            "watchdog_stopped": fl.watchdog_stopped,
            "left_steps": fl.position_steps[:, 0],
            "right_steps": fl.position_steps[:, 1],
        },
        events=events,
        header_extra={
            "firmware": fl.firmware,
            "mode": fl.mode,
            "faults": asdict(f),
            "link": {
                "frames_sent": fl.frames_sent,
                "replies": fl.replies,
                "watchdog_stops": fl.watchdog_stops,
                "watchdog_reports": fl.watchdog_reports,
                "watchdog_stopped_s": fl.watchdog_stopped_s,
                "bytes_dropped": fl.bytes_dropped,
                "bytes_corrupted": fl.bytes_corrupted,
                "bytes_cut": fl.bytes_cut,
                "chip_rx_dropped": fl.chip_rx_dropped,
                "chip_frame_errors": fl.chip_frame_errors,
            },
        },
    )
