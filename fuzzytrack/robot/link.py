"""The serial link to the PIC: pyserial, bounded waits, identify, reconnection, message accounting.

:class:`SerialLink` opens any pyserial URL (``/dev/ttyUSB0``, a pty path such as the
one ``fuzzytrack virtual-robot`` prints, ``loop://``) and exchanges the messages of
:mod:`fuzzytrack.robot.protocol`.  Every call takes a time budget and returns within it (plus one
read poll of a few milliseconds), so the tracking loop never waits longer than a frame
period for the robot.

**Identify.** On opening the port the link sends a hello frame and waits (bounded) for the
identify reply: it must name fuzzytrack firmware, protocol version
:data:`~fuzzytrack.robot.protocol.PROTOCOL_VERSION` and, when the caller says which tables
it expects, their hash; a reply that names anything else is a :class:`LinkError`.  A robot
that does not answer at all is not an error here (the loop's summary reports a robot that
never acknowledged anything).

**Reconnection.** When the port vanishes (unplugged, the virtual robot's pty closed) the
link says so on stderr and through ``on_event``, then tries to reopen the same URL with
exponential backoff; each attempt is a single non-blocking ``open``.  An opened port is
only a candidate: the link sends a hello and declares the link restored only when a
valid identify reply names the same firmware, protocol version and tables as the first
identify of the run (or the expected tables).  A path that now leads to another program
(a freed ``/dev/pts/N`` handed to someone else, a dangling symlink re-pointed) never
answers that, so nothing is sent there: after ``identify_timeout_s`` the candidate is
closed and the backoff goes on.

Accounting (:class:`LinkCounters`): every message written is ``sent``; the chip
answers each accepted message with a status reply echoing its ``seq`` (or the legacy
byte), and replies come back in order, so a reply acknowledges the oldest outstanding
message with that key and marks any older outstanding messages ``lost``; a message with
no reply within ``ack_timeout_s`` is ``lost`` too, until its reply arrives after all:
the last expired messages are kept, matched by sequence like outstanding ones, and a
late reply moves its message from ``lost`` to ``acked`` (counted in ``late``), so a slow
reply is never counted twice (lost and unmatched).  Replies with a bad CRC are
``corrupt``; messages that could not be written because the port was down are
``unsent``.  The default ``ack_timeout_s`` comes from the baud rate and the frame sizes
(:func:`default_ack_timeout_s`).
"""

from __future__ import annotations

import os
import select
import sys
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any, TextIO

from fuzzytrack.robot.protocol import (
    FIRMWARE_IDS,
    IDENTIFY_LEN,
    MEASUREMENT_LEN,
    PROTOCOL_VERSION,
    IdentifyReply,
    Reply,
    ReplyParser,
    StatusReply,
    encode_hello,
    expected_reply_key,
)
from fuzzytrack.runlog import LinkRecord, LinkTotals

__all__ = ["LinkCounters", "LinkError", "SerialLink", "default_ack_timeout_s"]

#: One byte at 9600 8N1 takes 10 bits: 1.04 ms.
BYTE_TIME_9600_S = 10 / 9600
#: Messages kept after they expired, so that a late reply still finds its message.
_LATE_KEEP = 64


def default_ack_timeout_s(baudrate: int) -> float:
    """How long a status reply may take at ``baudrate`` before its message counts as lost.

    A reply is due after the message's last byte, the chip's update and its own bytes; the
    chip may still be sending the reply to the previous message (at most an identify reply)
    when the message arrives.  So the line needs at most ``7 + 11 + 11 = 29`` byte times
    (the longest message and two of the longest replies), 30.2 ms at 9600 baud.  Four
    times that covers a USB-serial adapter's latency timer (16 ms on FTDI parts) and a busy
    host, plus 200 ms for scheduling on a loaded machine: 0.32 s at 9600 baud, 0.21 s at
    115,200.

    Raises
    ------
    ValueError
        When ``baudrate`` is not positive.
    """
    if baudrate <= 0:
        raise ValueError(f"baud rate must be positive, got {baudrate}")
    line_s = (MEASUREMENT_LEN + 2 * IDENTIFY_LEN) * 10 / baudrate
    return 4 * line_s + 0.2


class LinkError(OSError):
    """The port could not be opened, or the device on it is not the expected fuzzytrack firmware."""


@dataclass(slots=True, kw_only=True)
class LinkCounters(LinkTotals):
    """Running totals of one link (see the module docstring for the definitions).

    The logged totals are :class:`fuzzytrack.runlog.LinkTotals` (``late`` counts replies
    that arrived after their message had expired, already moved from ``lost`` to
    ``acked``; ``chip_rx_dropped`` and ``chip_frame_errors`` are the chip's wrapping uint8
    counters unwrapped); ``identify_failures``, reconnection candidates that did not
    identify as the expected firmware, is kept by the link only.
    """

    identify_failures: int = 0

    @property
    def errors(self) -> int:
        """Link errors of every kind: corrupt + lost + unsent + disconnects + unmatched replies."""
        return self.corrupt + self.lost + self.unsent + self.disconnects + self.unmatched


@dataclass(slots=True, eq=False)  # identity comparison: two messages may share a key
class _Pending:
    key: int
    sent_at: float
    expired: bool = False


class SerialLink:
    """A pyserial link to the robot's PIC.

    Parameters
    ----------
    url : str
        Any ``serial.serial_for_url`` URL or device path.
    baudrate : int
        9600 for the PIC (PROTOCOL.md); ptys and ``loop://`` ignore it, but it sets the
        default acknowledgement timeout.
    poll_s : float
        Longest single blocking read; bounds how far a wait can overshoot its budget.
    write_timeout_s : float
        pyserial write timeout; a write that cannot complete in time counts as unsent.
    ack_timeout_s : float, optional
        A message with no reply after this long counts as lost (until a late reply comes);
        default :func:`default_ack_timeout_s` of ``baudrate``.
    identify : bool
        Send a hello and check the identify reply on opening and on every reconnection
        (True); False trusts the port as it is (for raw tests of the line only).
    identify_timeout_s : float, optional
        Longest wait for the identify reply; default twice ``ack_timeout_s``.
    expected_tables_hash : bytes, optional
        The 4-byte tables hash (:func:`fuzzytrack.robot.protocol.tables_hash`) the chip must
        report; None accepts any tables at the first identify and then requires the same.
    framed_only : bool
        Ask the chip in the hello to ignore legacy bytes from now on.
    backoff_initial_s, backoff_max_s : float
        Reconnection attempts start this far apart and double up to the maximum.
    on_event : callable(event, detail), optional
        Called with ``("link_lost", why)``, ``("link_restored", url)`` and
        ``("identify_failed", why)``.
    stderr : text stream, optional
        Where loss and reconnection are announced (default ``sys.stderr``; None: silent).
    clock : callable, optional
        Monotonic clock in seconds (``time.monotonic``).

    Raises
    ------
    LinkError
        When the port cannot be opened at construction, or the device on it identifies as
        something other than the expected fuzzytrack firmware.
    """

    def __init__(
        self,
        url: str,
        *,
        baudrate: int = 9600,
        poll_s: float = 0.002,
        write_timeout_s: float = 0.05,
        ack_timeout_s: float | None = None,
        identify: bool = True,
        identify_timeout_s: float | None = None,
        expected_tables_hash: bytes | None = None,
        framed_only: bool = False,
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
        self.ack_timeout_s = ack_timeout_s if ack_timeout_s is not None else default_ack_timeout_s(baudrate)
        self.identify = identify
        self.identify_timeout_s = (
            identify_timeout_s if identify_timeout_s is not None else 2 * self.ack_timeout_s
        )
        self.expected_tables_hash = expected_tables_hash
        self.framed_only = framed_only
        self.backoff_initial_s = backoff_initial_s
        self.backoff_max_s = backoff_max_s
        self.on_event = on_event
        self.stderr = stderr
        self.clock = clock
        self.counters = LinkCounters()
        self.parser = ReplyParser()
        self.last_reply: StatusReply | None = None
        #: The first valid identify reply of this link (None while the robot has not answered one).
        self.identity: IdentifyReply | None = None
        self._pending: deque[_Pending] = deque()
        self._expired: deque[_Pending] = deque(maxlen=_LATE_KEEP)
        self._last_acked: _Pending | None = None
        self._port: Any = None
        self._candidate: Any = None  # a reopened port waiting for its identify reply
        self._candidate_deadline = 0.0
        self._hello_seq = 0
        self._last_identify: IdentifyReply | None = None
        self._backoff_s = backoff_initial_s
        self._next_attempt = 0.0
        self._chip_seen: tuple[int, int] | None = None
        try:
            port = self._open()
        except Exception as exc:
            raise LinkError(f"cannot open serial port {url!r}: {exc}") from None
        if not identify:
            self._port = port
            return
        reply = self._identify_on(port, deadline=self.clock() + self.identify_timeout_s)
        if reply is not None:
            problem = self._identity_problem(reply)
            if problem is not None:
                port.close()
                raise LinkError(f"serial port {url!r}: {problem}")
            self.identity = reply
        self._port = port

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
        """Whether the port is open and (with ``identify``) its device identified."""
        return self._port is not None

    def _say(self, message: str) -> None:
        if self.stderr is not None:
            print(f"fuzzytrack: {message}", file=self.stderr, flush=True)

    def _emit(self, event: str, detail: str) -> None:
        if self.on_event is not None:
            self.on_event(event, detail)

    def _hello(self) -> bytes:
        self._hello_seq = (self._hello_seq + 1) & 0xFF
        return encode_hello(self._hello_seq, framed_only=self.framed_only)

    def _identity_problem(self, reply: IdentifyReply) -> str | None:
        """Why ``reply`` is not the robot this link expects (None: it is)."""
        if reply.firmware_id not in FIRMWARE_IDS:
            return f"the device identifies as unknown firmware 0x{reply.firmware_id:02X}, not fuzzytrack"
        if reply.protocol_version != PROTOCOL_VERSION:
            return (
                f"the robot speaks protocol version {reply.protocol_version}, this host speaks "
                f"{PROTOCOL_VERSION} (update the firmware)"
            )
        want = self.expected_tables_hash
        if want is not None and reply.tables_hash != want:
            return (
                f"the robot's tables hash {reply.tables_hash.hex()} is not the expected {want.hex()} "
                "(flash firmware built from these tables)"
            )
        first = self.identity
        if first is not None and (first.firmware_id, first.tables_hash) != (
            reply.firmware_id,
            reply.tables_hash,
        ):
            return f"a different device answered ({reply.describe()}; the run began with {first.describe()})"
        return None

    def _feed(self, data: bytes) -> list[Reply]:
        corrupt0, garbage0 = self.parser.corrupt, self.parser.garbage_bytes
        replies = self.parser.feed(data)
        self.counters.corrupt += self.parser.corrupt - corrupt0
        self.counters.garbage_bytes += self.parser.garbage_bytes - garbage0
        return replies

    def _identify_on(self, port: Any, *, deadline: float) -> IdentifyReply | None:
        """Send a hello on ``port`` and wait until ``deadline`` for its identify reply."""
        hello = self._hello()
        seq = hello[2]
        try:
            port.write(hello)
        except Exception:
            return None
        while self.clock() < deadline:
            try:
                data = port.read(max(port.in_waiting, 1))
            except Exception:
                return None
            for reply in self._feed(data) if data else []:
                if isinstance(reply, IdentifyReply) and reply.seq == seq:
                    self._last_identify = reply
                    return reply
        return None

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
        self._expired.clear()
        self.parser.reset()
        self._chip_seen = None
        self._backoff_s = self.backoff_initial_s
        self._next_attempt = self.clock() + self._backoff_s
        self._say(f"serial link {self.url} lost ({why}); reconnecting with backoff")
        self._emit("link_lost", why)

    def _back_off(self, now: float) -> None:
        self._backoff_s = min(self._backoff_s * 2.0, self.backoff_max_s)
        self._next_attempt = now + self._backoff_s

    def _reject_candidate(self, why: str) -> None:
        port, self._candidate = self._candidate, None
        try:
            port.close()
        except Exception:
            pass
        self.parser.reset()
        self.counters.identify_failures += 1
        self._back_off(self.clock())
        self._say(f"serial link {self.url}: not restored: {why}")
        self._emit("identify_failed", why)

    def _restore(self, port: Any, reply: IdentifyReply | None) -> None:
        self._candidate = None
        self._port = port
        if reply is not None and self.identity is None:
            self.identity = reply
        self.counters.reconnects += 1
        self._backoff_s = self.backoff_initial_s
        what = f" ({reply.describe()})" if reply is not None else ""
        self._say(f"serial link {self.url} restored{what}")
        self._emit("link_restored", self.url)

    def _maybe_reconnect(self) -> bool:
        if self._port is not None:
            return True
        now = self.clock()
        if self._candidate is not None:
            self._check_candidate(now)
            return self._port is not None
        if now < self._next_attempt:
            return False
        try:
            port = self._open()
        except Exception:
            self._back_off(now)
            return False
        if not self.identify:
            self._restore(port, None)
            return True
        try:
            port.write(self._hello())
        except Exception:
            try:
                port.close()
            except Exception:
                pass
            self._back_off(now)
            return False
        self._candidate = port
        self._candidate_deadline = now + self.identify_timeout_s
        self._check_candidate(now)
        return self._port is not None

    def _check_candidate(self, now: float) -> None:
        """Read what the candidate port sent; restore on the right identify, reject otherwise."""
        port = self._candidate
        try:
            waiting = port.in_waiting
            data = port.read(waiting) if waiting else b""
        except Exception as exc:
            self._reject_candidate(f"read failed: {exc}")
            return
        for reply in self._feed(data) if data else []:
            if isinstance(reply, IdentifyReply) and reply.seq == self._hello_seq:
                problem = self._identity_problem(reply)
                if problem is not None:
                    self._reject_candidate(problem)
                else:
                    self._restore(port, reply)
                return
        if now >= self._candidate_deadline:
            self._reject_candidate(f"no identify reply within {self.identify_timeout_s * 1e3:.0f} ms")

    def close(self) -> None:
        """Close the port (idempotent); outstanding messages stay counted as they are."""
        port, self._port = self._port, None
        if port is not None:
            port.close()
        cand, self._candidate = self._candidate, None
        if cand is not None:
            cand.close()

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
            written = self._write(message)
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

    def _write(self, message: bytes) -> int | None:
        """Write ``message`` within ``write_timeout_s``; the number of bytes written.

        On a device with a file descriptor (a tty, a pty) the bytes go out with ``os.write``
        and the deadline is checked only while bytes remain: pyserial 3.5's ``write`` raises
        its write timeout after a complete write when the thread was descheduled for longer
        than the timeout (a loaded machine), which would count a message the chip received
        as unsent and its reply as unmatched. Other URLs (``loop://``) use pyserial's write.
        """
        port = self._port
        try:
            fd = port.fileno()
        except Exception:  # no descriptor: a pyserial URL handler
            return port.write(message)
        view = memoryview(message)
        deadline = self.clock() + self.write_timeout_s
        while view:
            try:
                n = os.write(fd, view)
            except BlockingIOError:
                n = 0
            view = view[n:]
            if view:
                left = deadline - self.clock()
                if left <= 0:
                    break
                select.select([], [fd], [], left)
        return len(message) - len(view)

    def _read_available(self, block: bool) -> list[Reply]:
        if not self._maybe_reconnect():
            if block:
                time.sleep(self.poll_s)  # a wait must not spin while the port is down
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
        replies = self._feed(data)
        for reply in replies:
            self._match(reply)
        return replies

    def _count_chip(self, reply: StatusReply) -> None:
        """Unwrap the chip's uint8 counters: add their change since the previous reply."""
        now = (reply.rx_dropped, reply.frame_errors)
        before = self._chip_seen if self._chip_seen is not None else (0, 0)
        self.counters.chip_rx_dropped += (now[0] - before[0]) % 256
        self.counters.chip_frame_errors += (now[1] - before[1]) % 256
        self._chip_seen = now

    def _match(self, reply: Reply) -> None:
        if isinstance(reply, StatusReply):
            self.last_reply = reply
            self._count_chip(reply)
        else:
            self._last_identify = reply
        for i, pending in enumerate(self._pending):
            if pending.key == reply.seq:
                # Replies come in order: anything sent before this one was never answered.
                for _ in range(i):
                    self._expired.append(self._pending.popleft())
                    self.counters.lost += 1
                self._pending.popleft()
                self.counters.acked += 1
                self._last_acked = pending
                return
        # A late reply: its message expired (counted lost); replies come in order, so the
        # newest expired message with this key is the one, and those before it stay lost.
        for i in range(len(self._expired) - 1, -1, -1):
            pending = self._expired[i]
            if pending.key == reply.seq:
                for _ in range(i + 1):
                    self._expired.popleft()
                self.counters.lost -= 1
                self.counters.acked += 1
                self.counters.late += 1
                return
        if isinstance(reply, StatusReply):
            self.counters.unmatched += 1

    def _expire(self) -> None:
        limit = self.clock() - self.ack_timeout_s
        while self._pending and self._pending[0].sent_at < limit:
            self._expired.append(self._pending.popleft())
            self.counters.lost += 1

    @property
    def outstanding(self) -> int:
        """Messages sent and not yet acknowledged or given up on."""
        return len(self._pending)

    def poll(self, timeout_s: float = 0.0) -> list[Reply]:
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
        self._expire()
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
