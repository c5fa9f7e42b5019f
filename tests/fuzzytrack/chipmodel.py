"""A Python model of the chip side of ``firmware/PROTOCOL.md``, for the link and pty tests.

Written from PROTOCOL.md alone (not from the firmware's C), it implements protocol
version 2: the parser with the re-scan of rejected frames and the legacy gap rule, the
crisp on-chip rule, rate, command and hello frames, the status and identify replies,
framed-only mode, the counters, the 20 ms frame timeout and the 500 ms link watchdog.
It stands in for the chip where a test needs a responder whose behaviour it can change
(drop replies, answer late) and
is checked against ``firmware/protocol/vectors.txt`` like the firmware itself.  The
fuzzy on-chip controller is not modelled (it needs the generated tables): a fuzzy
measurement frame is answered with zero rates and the fuzzy flag set.
"""

from __future__ import annotations

from fuzzytrack.robot.backends import MotorState
from fuzzytrack.robot.protocol import (
    COMMAND_LEN,
    FRAME_SYNC,
    LEGACY_BYTES,
    MEASUREMENT_LEN,
    PROTOCOL_VERSION,
    RATE_LEN,
    REPLY_FLAG_BALL_FOUND,
    REPLY_FLAG_FUZZY,
    REPLY_FLAG_LEGACY,
    REPLY_FLAG_WATCHDOG,
    TYPE_COMMAND,
    TYPE_HELLO,
    TYPE_MEASUREMENT,
    TYPE_RATES,
    IdentifyReply,
    StatusReply,
    crc8,
    legacy_rates_q,
)

TICK_HZ = 10_000
FRAME_TIMEOUT_TICKS = TICK_HZ * 20 // 1000
WATCHDOG_TICKS = TICK_HZ * 500 // 1000
#: The gap rule: a legacy byte runs after >= 3 ms of idle line (the chip: never below 2 ms,
#: always from 4 ms; PROTOCOL.md).
LEGACY_GAP_TICKS = TICK_HZ * 3 // 1000
_FRAME_LEN = {
    TYPE_MEASUREMENT: MEASUREMENT_LEN,
    TYPE_RATES: RATE_LEN,
    TYPE_COMMAND: COMMAND_LEN,
    TYPE_HELLO: 5,
}
_LEGACY = {v: k for k, v in LEGACY_BYTES.items()}
_RATES = legacy_rates_q()


def _s8(b: int) -> int:
    return b - 256 if b > 127 else b


def crisp_q(x_offset_q: int, box_size_q: int) -> str:
    """PROTOCOL.md's crisp rule in codes."""
    if box_size_q < 10:
        return "P"
    if box_size_q > 230:
        return "B"
    if box_size_q >= 130:
        return "S"
    if abs(x_offset_q) <= 28:
        return "F"
    return "L" if x_offset_q < 0 else "R"


class ChipModel:
    """PROTOCOL.md's chip behaviour; a :class:`fuzzytrack.robot.backends.FirmwareBackend`."""

    name = "model"
    tick_hz = TICK_HZ

    def __init__(self, *, firmware_id: int = 0xF0, tables_hash: bytes = bytes(4)) -> None:
        self.answer = True  # set False to simulate a chip that stops replying
        self.firmware_id = firmware_id
        self.tables_hash = tables_hash
        self.reset()

    def reset(self) -> None:
        self.rx_dropped = 0
        self.frame_errors = 0
        self.command: str | None = "S"
        self.rates = (0, 0)
        self.watchdog_flag = False
        self.idle_ticks = 0
        self.frame: bytearray | None = None
        self.frame_age = 0
        self.since_byte = LEGACY_GAP_TICKS  # ticks since the last received byte
        self.legacy_ok = False
        self.framed_only = False
        self.tx = bytearray()
        self.messages = 0

    def _reply(self, seq: int, flags: int) -> None:
        if self.watchdog_flag:
            flags |= REPLY_FLAG_WATCHDOG
            self.watchdog_flag = False
        self.messages += 1
        if not self.answer:
            return
        self.tx += StatusReply(
            seq=seq,
            command=self.command,
            left_rate_q=self.rates[0],
            right_rate_q=self.rates[1],
            rx_dropped=self.rx_dropped & 0xFF,
            frame_errors=self.frame_errors & 0xFF,
            flags=flags,
        ).encode()

    def _complete(self, frame: bytes) -> None:
        kind = frame[1]
        self.idle_ticks = 0
        if kind == TYPE_HELLO:
            if frame[3] & 0x01:
                self.framed_only = True
            self.messages += 1
            if self.answer:
                mode = 0x01 if self.framed_only else 0
                self.tx += IdentifyReply(
                    frame[2], self.firmware_id, PROTOCOL_VERSION, mode, self.tables_hash
                ).encode()
            return
        if kind == TYPE_RATES:
            self.command = None
            self.rates = (max(_s8(frame[3]), -127), max(_s8(frame[4]), -127))
            self._reply(frame[2], 0)
            return
        if kind == TYPE_COMMAND:
            letter = _LEGACY[frame[3]]
            self.command = letter
            self.rates = _RATES[letter]
            self._reply(frame[2], 0)
            return
        flags = frame[3]
        found, fuzzy = bool(flags & 1), bool(flags & 2)
        out = REPLY_FLAG_BALL_FOUND if found else 0
        if not found:
            self.command = "P"
            self.rates = _RATES["P"]
        elif fuzzy:
            self.command = None
            self.rates = (0, 0)
            out |= REPLY_FLAG_FUZZY
        else:
            letter = crisp_q(_s8(frame[4]), frame[5])
            self.command = letter
            self.rates = _RATES[letter]  # type: ignore[index]
        self._reply(frame[2], out)

    def rx(self, data: bytes) -> None:
        """Bytes arriving back to back (no time between them)."""
        for b in data:
            if self.since_byte >= LEGACY_GAP_TICKS:
                self.legacy_ok = True
            self.since_byte = 0
            if self.frame is not None and self.frame_age > FRAME_TIMEOUT_TICKS:
                self._timeout()
            queue = [b]
            while queue:
                x = queue.pop(0)
                if self.frame is None:
                    if x == FRAME_SYNC:
                        self.frame = bytearray([x])
                        self.frame_age = 0
                        self.legacy_ok = False
                    elif x in _LEGACY and self.legacy_ok and not self.framed_only:
                        letter = _LEGACY[x]
                        self.command = letter
                        self.rates = _RATES[letter]
                        self.idle_ticks = 0
                        self._reply(x, REPLY_FLAG_LEGACY)
                    else:
                        self.rx_dropped += 1
                        self.legacy_ok = False
                    continue
                self.frame.append(x)
                self.legacy_ok = False
                need = _FRAME_LEN.get(self.frame[1], 0)
                if need and len(self.frame) < need:
                    continue
                frame = bytes(self.frame)
                if need and crc8(frame[1:-1]) == frame[-1]:
                    self.frame = None
                    if frame[1] == TYPE_COMMAND and frame[3] not in _LEGACY:
                        self.rx_dropped += COMMAND_LEN
                        self.frame_errors += 1
                        continue
                    self._complete(frame)
                    continue
                # Rejected: the sync is dropped, the rest re-scanned before anything else.
                self.frame_errors += 1
                self.rx_dropped += 1
                self.frame = None
                queue[:0] = list(frame[1:])

    def _timeout(self) -> None:
        assert self.frame is not None
        self.frame_errors += 1
        self.rx_dropped += len(self.frame)
        self.frame = None

    def advance_ticks(self, ticks: int) -> None:
        self.since_byte += ticks
        if self.frame is not None:
            self.frame_age += ticks
            if self.frame_age > FRAME_TIMEOUT_TICKS:
                self._timeout()
        before = self.idle_ticks
        self.idle_ticks += ticks
        if before < WATCHDOG_TICKS <= self.idle_ticks and self.rates != (0, 0):
            self.rates = (0, 0)
            self.command = "S"
            self.watchdog_flag = True

    def tx_read(self) -> bytes:
        out = bytes(self.tx)
        self.tx.clear()
        return out

    def motors(self) -> MotorState:
        return MotorState(position_steps=(0, 0), pulses=(0, 0), rate_q=self.rates)

    def close(self) -> None:
        pass
