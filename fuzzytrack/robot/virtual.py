"""A virtual robot: a real pty that answers as the PIC firmware does.

:class:`VirtualRobot` opens a pseudo-terminal pair (``os.openpty``), puts it in raw
mode and serves the master side from a background thread: bytes the host writes to
the slave (the path it prints, e.g. ``/dev/pts/7``) go to a firmware back end
(:mod:`fuzzytrack.robot.backends`: the host build through ctypes, or the PIC hex in
gpsim), whose transmitted bytes are written back.  The host side cannot tell it from
the USB-serial adapter of the real robot: it is opened by path through pyserial like
any port.

The line's timing is emulated by default (``line_baud``, 9600 like the PIC's UART): each
byte the host writes reaches the firmware one byte time (10 bits) after the previous one,
and the firmware's bytes go back to the host at the same pace, so replies come as late
as on the real cable (a 9-byte reply takes 9.4 ms) and the chip sees the gaps between
bytes that its gap rule (PROTOCOL.md) looks at.  The gpsim back end models its UART
itself, so it is served without this.

The firmware's clock follows the wall clock: each pass advances it by the wall time since
the last.  A back end slower than real time (gpsim on a loaded machine runs at 0.3-1.3x)
would then take ever longer steps, each covering the wall time the previous one took
(measured at load 11 on 2 cores: 60 ms of simulated time per step growing to 981 ms within
a second, the host's bytes waiting behind each step, so 28 of 53 messages went unanswered).
So a pass advances at most ``max_lag_s`` of simulated time and the rest is given up: the
chip's clock slips behind the wall clock (counted in :attr:`VirtualRobot.slipped_s`) and a
reply never waits longer than one bounded step.  Timing inside the chip (its UART, the
bytes' spacing as delivered, its watchdog) stays in simulated time.

``link_path`` makes a symlink to the current slave device; :meth:`VirtualRobot.reopen`
closes the pty and opens a fresh one behind the same symlink, which is how tests pull
the cable out and plug it back in.
"""

from __future__ import annotations

import os
import select
import threading
import time
import tty
from collections import deque
from pathlib import Path
from typing import Literal

from fuzzytrack.robot.backends import FirmwareBackend, MotorState

__all__ = ["VirtualRobot"]


class VirtualRobot:
    """Serve a firmware back end on a real pty.

    Parameters
    ----------
    backend : FirmwareBackend
        The chip (:class:`HostFirmware` or :class:`GpsimFirmware`).
    link_path : path, optional
        Keep a symlink here pointing at the current slave device, so a client can
        reconnect after :meth:`reopen`.
    poll_s : float
        Longest wait for host bytes before the firmware's clock is advanced again.
    line_baud : int, None or 'auto'
        Emulate a UART line at this baud rate (8N1: 10 bits a byte) in both directions;
        None delivers bytes as they come. ``'auto'``: 9600, except for a back end that
        models its UART itself (gpsim).
    max_lag_s : float, None or 'auto'
        Most simulated time one pass advances the firmware; when the wall clock has run
        further ahead, the firmware's clock slips (see the module docstring).  None: the
        firmware always catches up with the wall clock.  ``'auto'``: 20 ms (about two
        status replies' byte time at 9600 baud) for gpsim; None for the host build, which
        runs thousands of times faster than real time, so that its simulated time (e.g.
        the 500 ms watchdog) stays the wall clock's.

    Examples
    --------
    >>> with VirtualRobot(HostFirmware()) as robot:  # doctest: +SKIP
    ...     link = SerialLink(robot.path)
    """

    def __init__(
        self,
        backend: FirmwareBackend,
        *,
        link_path: str | Path | None = None,
        poll_s: float = 0.002,
        line_baud: int | Literal["auto"] | None = "auto",
        max_lag_s: float | Literal["auto"] | None = "auto",
    ) -> None:
        self.backend = backend
        self.link_path = Path(link_path) if link_path is not None else None
        self.poll_s = poll_s
        if line_baud == "auto":
            line_baud = None if backend.name == "gpsim" else 9600
        if line_baud is not None and line_baud <= 0:
            raise ValueError(f"line_baud must be positive, got {line_baud}")
        #: The emulated line's baud rate (None: no line timing).
        self.line_baud: int | None = line_baud
        if max_lag_s == "auto":
            max_lag_s = 0.02 if backend.name == "gpsim" else None
        if max_lag_s is not None and not max_lag_s > 0:
            raise ValueError(f"max_lag_s must be positive, got {max_lag_s}")
        #: Most simulated seconds one pass advances the firmware (None: no limit).
        self.max_lag_s: float | None = max_lag_s
        #: Simulated seconds given up so far because the back end was slower than real time.
        self.slipped_s = 0.0
        self._rx_line: deque[tuple[float, int]] = deque()
        self._tx_line: deque[tuple[float, int]] = deque()
        self._lock = threading.Lock()
        self._master: int | None = None
        self._slave: int | None = None
        self._device = ""
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._inject = bytearray()
        self.rx_bytes = 0
        self.tx_bytes = 0
        self.error: BaseException | None = None

    # --- pty -------------------------------------------------------------------------------------

    def _open_pty(self) -> None:
        master, slave = os.openpty()
        # Raw mode on the slave: no echo, no line editing, no CR/LF translation, 8-bit clean.
        tty.setraw(slave)
        os.set_blocking(master, False)
        self._master, self._slave = master, slave
        self._device = os.ttyname(slave)
        if self.link_path is not None:
            # A link left by a killed run (dangling) is replaced; anything but a symlink is not ours.
            if self.link_path.exists() and not self.link_path.is_symlink():
                os.close(master)
                os.close(slave)
                self._master = self._slave = None
                raise FileExistsError(f"--link {self.link_path} exists and is not a symlink: not replacing")
            tmp = self.link_path.with_name(self.link_path.name + ".tmp")
            tmp.unlink(missing_ok=True)
            tmp.symlink_to(self._device)
            tmp.replace(self.link_path)  # atomic: a client never sees a missing link mid-swap

    def _close_pty(self) -> None:
        for fd in (self._master, self._slave):
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._master = self._slave = None

    @property
    def device(self) -> str:
        """The current slave device, e.g. ``/dev/pts/7``."""
        return self._device

    @property
    def path(self) -> str:
        """What a client should open: ``link_path`` if set, else :attr:`device`."""
        return str(self.link_path) if self.link_path is not None else self._device

    def start(self) -> str:
        """Open the pty, start serving, and return :attr:`path`."""
        if self._thread is not None:
            raise RuntimeError("VirtualRobot already started")
        self._open_pty()
        self._stop.clear()
        self._thread = threading.Thread(target=self._serve, name="virtual-robot", daemon=True)
        self._thread.start()
        return self.path

    def stop(self) -> None:
        """Stop serving and close the pty (idempotent)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        with self._lock:
            self._close_pty()
        if self.link_path is not None and self.link_path.is_symlink():
            self.link_path.unlink(missing_ok=True)

    def close_pty(self) -> None:
        """Close the pty while keeping the firmware running (the cable is pulled out).

        The symlink goes too: the freed ``/dev/pts/N`` may be handed to another process.
        """
        with self._lock:
            self._close_pty()
            if self.link_path is not None and self.link_path.is_symlink():
                self.link_path.unlink(missing_ok=True)

    def open_pty(self) -> str:
        """Open a fresh pty (behind ``link_path``, if set) after :meth:`close_pty`."""
        with self._lock:
            if self._master is None:
                self._open_pty()
        return self.path

    def reopen(self, *, gap_s: float = 0.0) -> str:
        """Close the pty, wait ``gap_s``, open a new one; returns the new :attr:`path`."""
        self.close_pty()
        if gap_s > 0:
            time.sleep(gap_s)
        return self.open_pty()

    def inject(self, data: bytes) -> None:
        """Send raw bytes to the host as if the chip had transmitted them (line noise)."""
        with self._lock:
            self._inject += data

    def wait_idle(self, timeout_s: float = 1.0) -> bool:
        """Wait until no byte is on the emulated line either way; False on timeout."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self._lock:
                if not self._rx_line and not self._tx_line:
                    return True
            time.sleep(self.poll_s)
        return False

    def motors(self) -> MotorState:
        """The back end's motor state (thread-safe)."""
        with self._lock:
            return self.backend.motors()

    def __enter__(self) -> VirtualRobot:
        if self._thread is None:
            self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # --- serving ---------------------------------------------------------------------------------

    def _serve(self) -> None:
        try:
            self._serve_loop()
        except BaseException as exc:  # reported through .error; the thread must not die silently
            self.error = exc
            raise

    def _serve_loop(self) -> None:
        hz = self.backend.tick_hz
        # Firmware ticks per byte on the emulated line (0: bytes go through at once).
        byte_ticks = hz * 10 / self.line_baud if self.line_baud is not None else 0.0
        max_lag = round(self.max_lag_s * hz) if self.max_lag_s is not None else None
        start = time.monotonic()
        done = 0  # firmware ticks run so far
        rx_queue = self._rx_line  # (tick its last bit arrives, byte)
        tx_queue = self._tx_line  # (tick its last bit has gone out, byte)
        rx_free = tx_free = 0.0  # when the line is free for the next byte, in ticks
        while not self._stop.is_set():
            master = self._master
            data = b""
            if master is None:
                time.sleep(self.poll_s)
            else:
                try:
                    ready, _, _ = select.select([master], [], [], self.poll_s)
                except (OSError, ValueError):  # closed under us by close_pty
                    ready = []
                if ready:
                    try:
                        data = os.read(master, 4096)
                    except (BlockingIOError, InterruptedError):
                        data = b""
                    except OSError:  # EIO: no client has the slave open; nothing to read
                        data = b""
            with self._lock:
                # Wall-clock ticks since start (no time is lost to rounding).
                now = int((time.monotonic() - start) * hz)
                if max_lag is not None and now - done > max_lag:
                    # Behind by more than one bounded step: give the excess up (start moves
                    # on by it), so the next pass does not try to catch up either.
                    slip = now - done - max_lag
                    start += slip / hz
                    self.slipped_s += slip / hz
                    now -= slip
                if data:
                    self.rx_bytes += len(data)
                    for b in data:
                        # The host wrote these bytes between the last pass (``done``) and
                        # this one (``now``); their first bit cannot have left before they
                        # were written, so the line starts them at ``now`` (at most one
                        # poll late).  Starting at ``done`` made a frame and its reply up to
                        # a poll interval shorter than the real line's 16 byte times.
                        rx_free = max(rx_free, float(now)) + byte_ticks
                        rx_queue.append((rx_free, b))
                while True:
                    due = int(rx_queue[0][0]) if rx_queue else None
                    upto = min(due, now) if due is not None else now
                    if upto > done:
                        self.backend.advance_ticks(upto - done)
                        done = upto
                    if due is None or due > now:
                        break
                    burst = bytearray()
                    while rx_queue and int(rx_queue[0][0]) <= done:
                        burst.append(rx_queue.popleft()[1])
                    self.backend.rx(bytes(burst))
                    for b in self.backend.tx_read():
                        tx_free = max(tx_free, float(done)) + byte_ticks
                        tx_queue.append((tx_free, b))
                for b in self.backend.tx_read():
                    tx_free = max(tx_free, float(done)) + byte_ticks
                    tx_queue.append((tx_free, b))
                out = bytearray(self._inject)
                self._inject.clear()
                while tx_queue and tx_queue[0][0] <= done:
                    out.append(tx_queue.popleft()[1])
                if out and self._master is not None:
                    self._write_all(self._master, bytes(out))

    def _write_all(self, fd: int, data: bytes) -> None:
        view = memoryview(data)
        deadline = time.monotonic() + 0.1
        while view and time.monotonic() < deadline:
            try:
                n = os.write(fd, view)
            except BlockingIOError:
                time.sleep(0.0005)
                continue
            except OSError:
                return  # pty going away; the chip's bytes are lost like on a cut cable
            self.tx_bytes += n
            view = view[n:]
