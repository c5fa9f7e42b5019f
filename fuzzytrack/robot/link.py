"""The serial link to the PIC: pyserial, bounded waits, reconnection, message accounting.

:class:`SerialLink` opens any pyserial URL (``/dev/ttyUSB0``, a pty path such as the
one ``fuzzytrack virtual-robot`` prints, ``loop://``) and exchanges the messages of
:mod:`fuzzytrack.robot.protocol`.  Every call takes a time budget and returns within it (plus one
read poll of a few milliseconds), so the tracking loop never waits longer than a frame
period for the robot.  When the port vanishes (unplugged, the virtual robot's pty
closed) the link says so on stderr and through ``on_event``, then tries to reopen the
same URL with exponential backoff; each attempt is a single non-blocking ``open``.

Accounting (:class:`LinkCounters`): every message written is ``sent``; the chip
answers each accepted message with a status reply echoing its ``seq`` (or the legacy
byte), and replies come back in order, so a reply acknowledges the oldest outstanding
message with that key and marks any older outstanding messages ``lost``; a message with
no reply within ``ack_timeout_s`` is ``lost`` too.  Replies with a bad CRC are
``corrupt``; messages that could not be written because the port was down are
``unsent``.
"""

from __future__ import annotations

import sys
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any, TextIO

from fuzzytrack.robot.protocol import ReplyParser, StatusReply, expected_reply_key
from fuzzytrack.runlog import LinkRecord, LinkTotals

__all__ = ["LinkCounters", "LinkError", "SerialLink"]

#: One byte at 9600 8N1 takes 10 bits: 1.04 ms.
BYTE_TIME_9600_S = 10 / 9600


class LinkError(OSError):
    """The port could not be opened at all (bad URL, no such device) on the first try."""


@dataclass(slots=True, kw_only=True)
class LinkCounters(LinkTotals):
    """Running totals of one link (see the module docstring for the definitions).

    The logged totals (``sent`` ... ``reconnects``) are :class:`fuzzytrack.runlog.LinkTotals`;
    these are the ones only the link keeps.
    """

    disconnects: int = 0
    unmatched: int = 0
    garbage_bytes: int = 0

    @property
    def errors(self) -> int:
        """Link errors of every kind: corrupt + lost + unsent + disconnects + unmatched replies."""
        return self.corrupt + self.lost + self.unsent + self.disconnects + self.unmatched


@dataclass(slots=True, eq=False)  # identity comparison: two messages may share a key
class _Pending:
    key: int
    sent_at: float


class SerialLink:
    """A pyserial link to the robot's PIC.

    Parameters
    ----------
    url : str
        Any ``serial.serial_for_url`` URL or device path.
    baudrate : int
        9600 for the PIC (PROTOCOL.md); ignored by ptys and ``loop://``.
    poll_s : float
        Longest single blocking read; bounds how far a wait can overshoot its budget.
    write_timeout_s : float
        pyserial write timeout; a write that cannot complete in time counts as unsent.
    ack_timeout_s : float
        A message with no reply after this long counts as lost.
    backoff_initial_s, backoff_max_s : float
        Reconnection attempts start this far apart and double up to the maximum.
    on_event : callable(event, detail), optional
        Called with ``("link_lost", why)`` and ``("link_restored", url)``.
    stderr : text stream, optional
        Where loss and reconnection are announced (default ``sys.stderr``; None: silent).
    clock : callable, optional
        Monotonic clock in seconds (``time.monotonic``).

    Raises
    ------
    LinkError
        When the port cannot be opened at construction.
    """

    def __init__(
        self,
        url: str,
        *,
        baudrate: int = 9600,
        poll_s: float = 0.002,
        write_timeout_s: float = 0.05,
        ack_timeout_s: float = 0.25,
        backoff_initial_s: float = 0.05,
        backoff_max_s: float = 2.0,
        on_event: Callable[[str, str], None] | None = None,
        stderr: TextIO | None = sys.stderr,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.url = url
        self.baudrate = baudrate
        self.poll_s = poll_s
        self.write_timeout_s = write_timeout_s
        self.ack_timeout_s = ack_timeout_s
        self.backoff_initial_s = backoff_initial_s
        self.backoff_max_s = backoff_max_s
        self.on_event = on_event
        self.stderr = stderr
        self.clock = clock
        self.counters = LinkCounters()
        self.parser = ReplyParser()
        self.last_reply: StatusReply | None = None
        self._pending: deque[_Pending] = deque()
        self._last_acked: _Pending | None = None
        self._port: Any = None
        self._backoff_s = backoff_initial_s
        self._next_attempt = 0.0
        try:
            self._port = self._open()
        except Exception as exc:
            raise LinkError(f"cannot open serial port {url!r}: {exc}") from None

    # --- port handling ---------------------------------------------------------------------------

    def _open(self) -> Any:
        import serial

        port = serial.serial_for_url(
            self.url, baudrate=self.baudrate, timeout=self.poll_s, write_timeout=self.write_timeout_s
        )
        # Bytes queued before this connection answer nobody's message: drop them.
        port.reset_input_buffer()
        return port

    @property
    def connected(self) -> bool:
        """Whether the port is open now."""
        return self._port is not None

    def _say(self, message: str) -> None:
        if self.stderr is not None:
            print(f"fuzzytrack: {message}", file=self.stderr, flush=True)

    def _drop(self, why: str) -> None:
        port, self._port = self._port, None
        if port is not None:
            try:
                port.close()
            except Exception:  # closing a vanished device may fail again; it is gone either way
                pass
        self.counters.disconnects += 1
        # Outstanding messages will never be answered on the old connection.
        self.counters.lost += len(self._pending)
        self._pending.clear()
        self.parser.reset()
        self._backoff_s = self.backoff_initial_s
        self._next_attempt = self.clock() + self._backoff_s
        self._say(f"serial link {self.url} lost ({why}); reconnecting with backoff")
        if self.on_event is not None:
            self.on_event("link_lost", why)

    def _maybe_reconnect(self) -> bool:
        if self._port is not None:
            return True
        now = self.clock()
        if now < self._next_attempt:
            return False
        try:
            self._port = self._open()
        except Exception:
            self._backoff_s = min(self._backoff_s * 2.0, self.backoff_max_s)
            self._next_attempt = now + self._backoff_s
            return False
        self.counters.reconnects += 1
        self._backoff_s = self.backoff_initial_s
        self._say(f"serial link {self.url} restored")
        if self.on_event is not None:
            self.on_event("link_restored", self.url)
        return True

    def close(self) -> None:
        """Close the port (idempotent); outstanding messages stay counted as they are."""
        port, self._port = self._port, None
        if port is not None:
            port.close()

    def __enter__(self) -> SerialLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- messages --------------------------------------------------------------------------------

    def send(self, message: bytes) -> bool:
        """Write one protocol message; False (counted ``unsent``) when the port is down.

        Never blocks longer than ``write_timeout_s``.
        """
        key = expected_reply_key(message)
        if not self._maybe_reconnect():
            self.counters.unsent += 1
            return False
        try:
            written = self._port.write(message)
        except Exception as exc:
            if type(exc).__name__ == "SerialTimeoutException":
                self.counters.unsent += 1
                return False
            self.counters.unsent += 1
            self._drop(f"write failed: {exc}")
            return False
        if written is not None and written != len(message):
            self.counters.unsent += 1
            return False
        self.counters.sent += 1
        self._pending.append(_Pending(key, self.clock()))
        return True

    def _read_available(self, block: bool) -> list[StatusReply]:
        if not self._maybe_reconnect():
            return []
        port = self._port
        try:
            waiting = port.in_waiting
            if waiting:
                data = port.read(waiting)
            elif block:
                data = port.read(1)  # waits at most poll_s
                if data and port.in_waiting:
                    data += port.read(port.in_waiting)
            else:
                return []
        except Exception as exc:
            self._drop(f"read failed: {exc}")
            return []
        if not data:
            return []
        corrupt0, garbage0 = self.parser.corrupt, self.parser.garbage_bytes
        replies = self.parser.feed(data)
        self.counters.corrupt += self.parser.corrupt - corrupt0
        self.counters.garbage_bytes += self.parser.garbage_bytes - garbage0
        for reply in replies:
            self._match(reply)
        return replies

    def _match(self, reply: StatusReply) -> None:
        self.last_reply = reply
        for i, pending in enumerate(self._pending):
            if pending.key == reply.seq:
                # Replies come in order: anything sent before this one was never answered.
                for _ in range(i):
                    self._pending.popleft()
                    self.counters.lost += 1
                self._pending.popleft()
                self.counters.acked += 1
                self._last_acked = pending
                return
        self.counters.unmatched += 1

    def _expire(self) -> None:
        limit = self.clock() - self.ack_timeout_s
        while self._pending and self._pending[0].sent_at < limit:
            self._pending.popleft()
            self.counters.lost += 1

    @property
    def outstanding(self) -> int:
        """Messages sent and not yet acknowledged or given up on."""
        return len(self._pending)

    def poll(self, timeout_s: float = 0.0) -> list[StatusReply]:
        """Read replies for up to ``timeout_s`` (0: only what has arrived), stopping early
        once nothing is outstanding."""
        deadline = self.clock() + timeout_s
        out = self._read_available(block=False)
        while self._pending and self.clock() < deadline:
            out += self._read_available(block=True)
            if self._port is None:
                break
        self._expire()
        return out

    def exchange(self, message: bytes, *, timeout_s: float) -> StatusReply | None:
        """Send ``message`` and wait up to ``timeout_s`` for its own reply.

        Returns the reply, or None when it did not come in time (it may still be matched
        later by :meth:`poll`, or expire as lost), or the port was down.
        """
        deadline = self.clock() + timeout_s
        self._read_available(block=False)  # late replies to earlier frames first
        if not self.send(message):
            return None
        mine = self._pending[-1]
        while self.clock() < deadline:
            self._read_available(block=True)
            if self._last_acked is mine and self.last_reply is not None:
                # mine is the newest message, so the reply that acknowledged it is the latest.
                return self.last_reply
            if self._port is None:
                return None
        self._expire()
        return None

    def drain(self, timeout_s: float) -> None:
        """Wait up to ``timeout_s`` for every outstanding reply (at the end of a run)."""
        self.poll(timeout_s)

    def status(self, *, acked_this_frame: bool = False) -> LinkRecord:
        """The link state for a run-log frame record."""
        c = self.counters
        r = self.last_reply
        return LinkRecord(
            connected=self.connected,
            **{f.name: getattr(c, f.name) for f in fields(LinkTotals)},
            acked_this_frame=acked_this_frame,
            chip_command=r.command if r is not None else None,
            chip_left_rate_q=r.left_rate_q if r is not None else None,
            chip_right_rate_q=r.right_rate_q if r is not None else None,
            chip_flags=r.flags if r is not None else None,
        )
