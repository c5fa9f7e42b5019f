"""The real-time tracking loop: frame -> detector -> controller -> serial link -> PIC, logged.

One iteration per frame:

1. take the next frame from the source (a failing source ends the run cleanly);
2. detect the ball (:class:`vision.Detection`);
3. decide (:class:`fuzzy.Decision`) with the host controller;
4. send one message, chosen by the :data:`MODES` entry:

   * ``command`` (the default for the crisp controller): the paper's command letter inside a
     CRC'd command frame, so line noise cannot drive the motors;
   * ``legacy``: the paper's single command byte, unchecked (asked for explicitly);
   * ``rates``: a rate frame with the host's quantised wheel rates (fuzzy on the host);
   * ``on-chip``: a measurement frame; the PIC runs its own crisp rule or fuzzy tables
     (the host decision is still logged, the chip's is in the link record);

   and wait for the status reply at most ``ack_wait_s`` (never more than one frame
   period; a late reply is matched on a later frame);
5. write one :class:`fuzzytrack.runlog.FrameRecord`, flushed.

At the end of the source, on Ctrl-C, SIGTERM or SIGHUP (handled alike while the loop
runs in the main thread) or on a failure, the loop sends ``S`` (a command frame; the legacy
byte in ``legacy`` mode) until the chip confirms zero rates (a bounded number of tries),
waits for outstanding replies, writes a ``stop`` event and returns a :class:`TrackSummary`,
whose :meth:`TrackSummary.problem` says when the run must count as failed (the robot never
acknowledged, was lost most of the run, or did not confirm the stop).
"""

from __future__ import annotations

import dataclasses
import hashlib
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final, Literal, Protocol, TextIO

from fuzzy.controller import Controller, ControllerKind
from fuzzy.decision import Decision
from fuzzytrack.robot.link import SerialLink
from fuzzytrack.robot.protocol import encode_command, encode_legacy, encode_measurement, encode_rates
from fuzzytrack.runlog import FrameRecord, RunHeader, RunLogWriter
from vision.detection import Detection

__all__ = [
    "MODES",
    "FrameLike",
    "Mode",
    "TrackSummary",
    "default_mode",
    "message_for",
    "run_track",
    "sha256_of",
]

Mode = Literal["command", "legacy", "rates", "on-chip"]
#: How decisions reach the chip (see the module docstring).
MODES: Final[tuple[Mode, ...]] = ("command", "legacy", "rates", "on-chip")
#: Signals that stop a run like Ctrl-C (motors stopped, log closed, summary).
STOP_SIGNALS: Final[tuple[signal.Signals, ...]] = (signal.SIGTERM, signal.SIGHUP)
#: A run in which the link was down for more than this share of the frames failed.
LOST_SHARE_LIMIT: Final = 0.5


class _StopSignal(BaseException):
    """Raised in the loop by a stop signal's handler (a BaseException, like KeyboardInterrupt)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.name = signal.Signals(signum).name


class FrameLike(Protocol):
    """What the loop needs of a frame (:class:`vision.sources.Frame`)."""

    @property
    def index(self) -> int: ...

    @property
    def timestamp_s(self) -> float: ...

    @property
    def image(self) -> Any: ...


class DetectorLike(Protocol):
    """What the loop needs of a detector (:class:`vision.detector.Detector`)."""

    @property
    def name(self) -> str: ...

    def detect(self, image: Any) -> Detection: ...


def default_mode(
    kind: ControllerKind, *, on_chip: bool, legacy: bool = False, chip_letter_rates: bool = True
) -> Mode:
    """``on-chip`` when asked; else ``command`` for letters (``legacy`` when asked), ``rates`` for rates.

    ``kind`` is the controller's :attr:`fuzzy.controller.Controller.kind`: the crisp
    controller decides command letters, the fuzzy ones wheel rates.  A letter controller
    whose letter rates are not the chip's own (``chip_letter_rates=False``, e.g.
    ``crisp-tuned``) sends its rates: a letter would make the chip drive its shipped rates.

    Raises
    ------
    ValueError
        For ``legacy`` with letter rates that are not the chip's (the paper's bytes carry no rates).
    """
    if on_chip:
        return "on-chip"
    if kind == "letters" and chip_letter_rates:
        return "legacy" if legacy else "command"
    if legacy:
        raise ValueError("legacy bytes carry only a letter: these letter rates are not the chip's")
    return "rates"


def message_for(
    mode: Mode, seq: int, decision: Decision, detection: Detection, *, fuzzy_on_chip: bool
) -> bytes:
    """The protocol message of one frame.

    Parameters
    ----------
    mode : {'command', 'legacy', 'rates', 'on-chip'}
    seq : int
        Frame sequence number (mod 256) for frames; unused by legacy bytes.
    decision : Decision
        The host controller's decision (``command`` and ``legacy`` need a command letter).
    detection : Detection
        The measurement (``on-chip``).
    fuzzy_on_chip : bool
        For ``on-chip``: ask the chip's fuzzy controller rather than its crisp rule.
    """
    if mode in ("command", "legacy"):
        if decision.command is None:
            raise ValueError(f"mode {mode!r} needs a controller that decides command letters (crisp)")
        return encode_legacy(decision.command) if mode == "legacy" else encode_command(seq, decision.command)
    if mode == "rates":
        return encode_rates(seq, decision.left_rate, decision.right_rate)
    if mode == "on-chip":
        return encode_measurement(
            seq,
            found=detection.found,
            fuzzy=fuzzy_on_chip,
            x_offset_px=detection.x_offset_px,
            box_size_px=detection.box_size_px,
        )
    raise ValueError(f"unknown mode {mode!r}; expected one of {', '.join(MODES)}")


def sha256_of(path: str | Path) -> str:
    """Hex sha256 of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@dataclass(frozen=True, slots=True)
class TrackSummary:
    """What a run did.

    Parameters
    ----------
    frames, detections : int
        Frames processed, and those in which the ball was found.
    commands_sent, acked, lost, corrupt, unsent, reconnects, link_errors : int
        The link's counters at the end (:class:`fuzzytrack.robot.link.LinkCounters`), the stop
        command included.
    late, unmatched, disconnects, garbage_bytes, chip_rx_dropped, chip_frame_errors : int
        More of the link's counters (the chip's unwrapped).
    frames_disconnected : int
        Frames at whose end the link was down.
    robot : str or None
        The robot's identify reply in words, when it answered one.
    acked_in_frame : int
        Frames whose own message was acknowledged before the next frame (the rest were
        acknowledged late, or lost).
    mean_loop_ms, max_loop_ms : float
        Wall time of one iteration (detection, decision, exchange, log write), ms.
    mean_detect_ms : float
        Of which detection, ms.
    mean_overhead_ms : float
        Everything but detection, ms.
    stop_reason : str
        ``"end of source"``, ``"interrupted"``, ``"source failed: ..."``, ``"error: ..."``.
    motors_stopped : bool or None
        The chip confirmed zero rates after the stop command (None without a link).
    log_path : str or None
    """

    frames: int
    detections: int
    commands_sent: int
    acked: int
    lost: int
    corrupt: int
    unsent: int
    reconnects: int
    link_errors: int
    acked_in_frame: int
    late: int
    unmatched: int
    disconnects: int
    garbage_bytes: int
    chip_rx_dropped: int
    chip_frame_errors: int
    frames_disconnected: int
    robot: str | None
    mean_loop_ms: float
    max_loop_ms: float
    mean_detect_ms: float
    mean_overhead_ms: float
    stop_reason: str
    motors_stopped: bool | None
    log_path: str | None

    @property
    def failed(self) -> bool:
        """The run ended because of a failure (not the end of the source, Ctrl-C or a stop signal)."""
        return self.stop_reason != "end of source" and not self.stop_reason.startswith("interrupted")

    def problem(self) -> str | None:
        """Why this run with a robot did not work although it ended normally (None: it did).

        The robot never acknowledged a message; or the link was down for most frames; or the
        chip did not confirm the stop command (its watchdog stops the motors 500 ms after the
        last valid message, but nothing confirmed that it heard the stop).
        """
        if self.motors_stopped is None:
            return None
        if self.commands_sent > 0 and self.acked == 0:
            return f"the robot never acknowledged a message (0 of {self.commands_sent} sent)"
        if self.frames and self.frames_disconnected > LOST_SHARE_LIMIT * self.frames:
            return f"the link to the robot was down for {self.frames_disconnected} of {self.frames} frames"
        if self.motors_stopped is False:
            return (
                "motors stopped: NOT CONFIRMED: the robot did not acknowledge the stop command "
                "(its link watchdog stops the motors 500 ms after the last valid message)"
            )
        return None

    def format(self) -> str:
        """Human-readable multi-line summary."""
        stopped = {True: "yes", False: "NOT CONFIRMED", None: "no link"}[self.motors_stopped]
        return "\n".join(
            [
                f"stopped: {self.stop_reason}; motors stopped: {stopped}",
                f"frames: {self.frames}  detections: {self.detections}",
                f"commands sent: {self.commands_sent}  acked: {self.acked}  lost: {self.lost}  "
                f"corrupt: {self.corrupt}  unsent: {self.unsent}  reconnects: {self.reconnects}",
                f"link errors: {self.link_errors}  frames acknowledged within the frame: "
                f"{self.acked_in_frame}  late replies: {self.late}  unmatched: {self.unmatched}  "
                f"disconnects: {self.disconnects} (down for {self.frames_disconnected} frames)",
                f"chip: rx_dropped {self.chip_rx_dropped}  frame_errors {self.chip_frame_errors}  "
                f"robot: {self.robot or 'not identified'}",
                f"mean loop time: {self.mean_loop_ms:.3f} ms (max {self.max_loop_ms:.3f}; "
                f"detection {self.mean_detect_ms:.3f}, everything else {self.mean_overhead_ms:.3f})",
                f"log: {self.log_path}",
            ]
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping."""
        return dataclasses.asdict(self)


def _params_of(detector: object) -> dict[str, Any]:
    params = getattr(detector, "params", None)
    if params is not None and dataclasses.is_dataclass(params) and not isinstance(params, type):
        return {k: v for k, v in dataclasses.asdict(params).items()}
    return {}


def _stop_motors(link: SerialLink, *, tries: int, wait_s: float, legacy: bool, seq: int) -> bool:
    """Send ``S`` until a reply confirms both target rates are zero; reconnects if needed.

    A command frame (a framed-only chip ignores the legacy byte); the paper's byte in legacy mode.
    """
    for i in range(tries):
        message = encode_legacy("S") if legacy else encode_command(seq + i, "S")
        reply = link.exchange(message, timeout_s=wait_s)
        if reply is not None and reply.left_rate_q == 0 and reply.right_rate_q == 0:
            return True
        if not link.connected:
            time.sleep(wait_s)  # give the reconnect backoff a chance
    return False


def run_track(
    frames: Iterable[FrameLike],
    *,
    detector: DetectorLike,
    controller: Controller,
    link: SerialLink | None,
    log_path: str | Path,
    mode: Mode,
    source_name: str,
    frame_period_s: float = 1 / 30,
    ack_wait_s: float | None = None,
    rule_file: str | Path | None = None,
    header_extra: dict[str, Any] | None = None,
    display: Callable[[FrameLike, Detection, Decision], bool] | None = None,
    max_frames: int | None = None,
    realtime: bool = False,
    stop_tries: int = 5,
    stderr: TextIO | None = sys.stderr,
    clock: Callable[[], float] = time.perf_counter,
) -> TrackSummary:
    """Run the tracking loop until the source ends, Ctrl-C, ``display`` says stop, or a failure.

    Parameters
    ----------
    frames : iterable of Frame
        The frame source (``vision.sources.open_source(...)``).
    detector : Detector
        ``detect(image) -> Detection``.
    controller : Controller
        The host controller (``fuzzytrack.robot.controllers.make_controller``).
    link : SerialLink or None
        The serial link; None runs without a robot (decisions are only logged).
    log_path : path
        Run log to write (JSON Lines, :mod:`fuzzytrack.runlog`); opened at the first frame,
        whose size goes into the header.
    mode : {'command', 'legacy', 'rates', 'on-chip'}
        What is sent per frame (:func:`default_mode`).
    source_name : str
        For the header.
    frame_period_s : float
        The camera's frame period; bounds the wait for each reply.
    ack_wait_s : float, optional
        Longest wait for a reply within one frame; default ``frame_period_s``.
    rule_file : path, optional
        The fuzzy controller's rule file, recorded with its sha256.
    header_extra : dict, optional
        Extra header fields (``RunHeader.extra``).
    display : callable(frame, detection, decision) -> bool, optional
        Called after each frame; returning False stops the run like Ctrl-C.
    max_frames : int, optional
        Stop after this many frames.
    realtime : bool
        Pace a recorded source by its timestamps (a video plays at its own frame rate);
        the wait is outside the timed loop. A camera paces itself.
    stop_tries : int
        Stop commands sent until one is confirmed, each waiting up to the link's
        ``ack_timeout_s``: a stop is unconfirmed only when its reply is lost by the link's
        own measure, not merely later than a frame (sending ``S`` again while the first
        reply is still on its way counts a confirmed stop as a failure on a slow robot).
    stderr : text stream or None
        Where the source failure is reported.

    Returns
    -------
    TrackSummary

    Raises
    ------
    Exception
        Anything the detector or controller raised, after the motors were stopped and
        the log closed (the log's last event says what happened).
    """
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}; expected one of {', '.join(MODES)}")
    wait_s = min(ack_wait_s if ack_wait_s is not None else frame_period_s, frame_period_s)
    fuzzy_on_chip = controller.kind != "letters"
    t_start = clock()
    iterator: Iterator[FrameLike] = iter(frames)
    writer: RunLogWriter | None = None
    pending_events: list[tuple[float, str, str]] = []
    frame_index: int | None = None

    def on_event(event: str, detail: str) -> None:
        t = clock() - t_start
        if writer is not None:
            writer.event(t, event, detail, frame_index)
        else:
            pending_events.append((t, event, detail))

    if link is not None:
        link.on_event = on_event

    # SIGTERM and SIGHUP stop the loop like Ctrl-C (only the main thread may set handlers).
    previous_handlers: dict[int, Any] = {}
    if threading.current_thread() is threading.main_thread():

        def on_signal(signum: int, _frame: object) -> None:
            raise _StopSignal(signum)

        for stop_signal in STOP_SIGNALS:
            previous_handlers[stop_signal] = signal.signal(stop_signal, on_signal)

    def open_log(width: int, height: int) -> RunLogWriter:
        rf = str(rule_file) if rule_file is not None else None
        header = RunHeader(
            controller=controller.name,
            source=source_name,
            frame_width=width,
            frame_height=height,
            detector=detector.name,
            detector_params=_params_of(detector),
            rule_file=rf,
            rule_sha256=sha256_of(rf) if rf is not None and Path(rf).is_file() else None,
            mode=mode,
            port=link.url if link is not None else None,
            extra={
                "frame_period_s": frame_period_s,
                "ack_wait_s": wait_s,
                # The robot's identify reply at the start (None: it did not answer one).
                "robot": link.identity.describe() if link is not None and link.identity is not None else None,
                **(header_extra or {}),
            },
        )
        w = RunLogWriter(log_path, header)
        for t, ev, detail in pending_events:
            w.event(t, ev, detail)
        pending_events.clear()
        return w

    frames_done = detections = acked_in_frame = frames_disconnected = 0
    loop_total = detect_total = 0.0
    loop_max = 0.0
    seq = 0
    first_ts: float | None = None
    wall0 = 0.0
    stop_reason = "end of source"
    failure: BaseException | None = None
    try:
        while max_frames is None or frames_done < max_frames:
            try:
                frame = next(iterator)
            except StopIteration:
                break
            except KeyboardInterrupt:
                raise
            except Exception as exc:
                stop_reason = f"source failed: {exc}"
                on_event("source_failed", str(exc))
                if stderr is not None:
                    print(f"fuzzytrack: frame source {source_name} failed: {exc}", file=stderr, flush=True)
                break
            if realtime:
                if first_ts is None:
                    first_ts, wall0 = frame.timestamp_s, clock()
                delay = wall0 + (frame.timestamp_s - first_ts) - clock()
                if delay > 0:
                    time.sleep(delay)
            t0 = clock()
            frame_index = frame.index
            detection = detector.detect(frame.image)
            t1 = clock()
            if writer is None:
                writer = open_log(detection.frame_width, detection.frame_height)
            found = detection.found
            x = detection.x_offset_px if found and detection.x_offset_px is not None else 0.0
            box = detection.box_size_px if found and detection.box_size_px is not None else 0.0
            decision = controller.decide(x, box, found)
            acked = False
            if link is not None:
                message = message_for(mode, seq, decision, detection, fuzzy_on_chip=fuzzy_on_chip)
                seq = (seq + 1) & 0xFF
                acked = link.exchange(message, timeout_s=wait_s) is not None
            bbox = detection.bbox.as_list() if detection.bbox is not None else None
            t2 = clock()
            writer.write(
                FrameRecord(
                    t_s=t0 - t_start,
                    frame_index=frame.index,
                    frame_timestamp_s=frame.timestamp_s,
                    found=found,
                    x_offset_px=detection.x_offset_px,
                    box_size_px=detection.box_size_px,
                    cx_px=detection.cx_px,
                    cy_px=detection.cy_px,
                    radius_px=detection.radius_px,
                    bbox=bbox,
                    command=decision.command,
                    left_rate=decision.left_rate,
                    right_rate=decision.right_rate,
                    detect_s=t1 - t0,
                    loop_s=t2 - t0,
                    link=link.status(acked_this_frame=acked) if link is not None else None,
                )
            )
            frames_done += 1
            detections += int(found)
            acked_in_frame += int(acked)
            frames_disconnected += int(link is not None and not link.connected)
            go_on = display(frame, detection, decision) if display is not None else True
            dt = clock() - t0  # the whole iteration, log write and display included
            loop_total += dt
            loop_max = max(loop_max, dt)
            detect_total += t1 - t0
            if not go_on:
                stop_reason = "interrupted"
                break
    except KeyboardInterrupt:
        stop_reason = "interrupted"
    except _StopSignal as stop:
        stop_reason = f"interrupted ({stop.name})"
    except BaseException as exc:
        stop_reason = f"error: {type(exc).__name__}: {exc}"
        failure = exc
    finally:
        if writer is None:
            writer = open_log(0, 0)
        motors_stopped: bool | None = None
        try:
            # A second signal while stopping must not cut the stop short: ignore them now.
            for signum in previous_handlers:
                signal.signal(signum, signal.SIG_IGN)
            if link is not None:
                motors_stopped = _stop_motors(
                    link,
                    tries=stop_tries,
                    wait_s=max(wait_s, link.ack_timeout_s),
                    legacy=mode == "legacy",
                    seq=seq,
                )
                link.drain(link.ack_timeout_s)
            writer.event(
                clock() - t_start,
                "stop",
                f"{stop_reason}; motors stopped: {motors_stopped}",
                frame_index,
            )
        finally:
            writer.close()
            for signum, handler in previous_handlers.items():
                signal.signal(signum, handler)
    if failure is not None:
        raise failure
    c = link.counters if link is not None else None
    n = max(frames_done, 1)
    return TrackSummary(
        frames=frames_done,
        detections=detections,
        commands_sent=c.sent if c else 0,
        acked=c.acked if c else 0,
        lost=c.lost if c else 0,
        corrupt=c.corrupt if c else 0,
        unsent=c.unsent if c else 0,
        reconnects=c.reconnects if c else 0,
        link_errors=c.errors if c else 0,
        acked_in_frame=acked_in_frame,
        late=c.late if c else 0,
        unmatched=c.unmatched if c else 0,
        disconnects=c.disconnects if c else 0,
        garbage_bytes=c.garbage_bytes if c else 0,
        chip_rx_dropped=c.chip_rx_dropped if c else 0,
        chip_frame_errors=c.chip_frame_errors if c else 0,
        frames_disconnected=frames_disconnected,
        robot=link.identity.describe() if link is not None and link.identity is not None else None,
        mean_loop_ms=loop_total / n * 1e3,
        max_loop_ms=loop_max * 1e3,
        mean_detect_ms=detect_total / n * 1e3,
        mean_overhead_ms=(loop_total - detect_total) / n * 1e3,
        stop_reason=stop_reason,
        motors_stopped=motors_stopped,
        log_path=str(log_path),
    )
