"""A Python model of the chip side of ``firmware/PROTOCOL.md``, for the link and pty tests.

Written from PROTOCOL.md alone (not from the firmware's C), it implements the
parser, the crisp on-chip rule, rate frames, the status reply, the counters, the
20 ms frame timeout and the 500 ms link watchdog.  It stands in for the chip where a
test needs a responder whose behaviour it can change (drop replies, answer late) and
is checked against ``firmware/protocol/vectors.txt`` like the firmware itself.  The
fuzzy on-chip controller is not modelled (it needs the generated tables): a fuzzy
measurement frame is answered with zero rates and the fuzzy flag set.
"""

from __future__ import annotations

from fuzzytrack.robot.backends import MotorState
from fuzzytrack.robot.protocol import (
    FRAME_SYNC,
    LEGACY_BYTES,
    MEASUREMENT_LEN,
    RATE_LEN,
    REPLY_FLAG_BALL_FOUND,
    REPLY_FLAG_FUZZY,
    REPLY_FLAG_LEGACY,
    REPLY_FLAG_WATCHDOG,
    TYPE_MEASUREMENT,
    TYPE_RATES,
    StatusReply,
    crc8,
    legacy_rates_q,
)

TICK_HZ = 10_000
FRAME_TIMEOUT_TICKS = TICK_HZ * 20 // 1000
WATCHDOG_TICKS = TICK_HZ * 500 // 1000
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

    def __init__(self) -> None:
        self.answer = True  # set False to simulate a chip that stops replying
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

    def _reject(self) -> None:
        assert self.frame is not None
        self.frame_errors += 1
        self.rx_dropped += len(self.frame)
        self.frame = None

    def _complete(self, frame: bytes) -> None:
        kind = frame[1]
        if crc8(frame[1:-1]) != frame[-1]:
            self._reject()
            return
        self.frame = None
        self.idle_ticks = 0
        if kind == TYPE_RATES:
            self.command = None
            self.rates = (max(_s8(frame[3]), -127), max(_s8(frame[4]), -127))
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
        for b in data:
            if self.frame is None:
                if b == FRAME_SYNC:
                    self.frame = bytearray([b])
                    self.frame_age = 0
                elif b in _LEGACY:
                    letter = _LEGACY[b]
                    self.command = letter
                    self.rates = _RATES[letter]
                    self.idle_ticks = 0
                    self._reply(b, REPLY_FLAG_LEGACY)
                else:
                    self.rx_dropped += 1
                continue
            self.frame.append(b)
            if len(self.frame) == 2 and b not in (TYPE_MEASUREMENT, TYPE_RATES):
                self._reject()
                continue
            need = MEASUREMENT_LEN if self.frame[1] == TYPE_MEASUREMENT else RATE_LEN
            if len(self.frame) == need:
                self._complete(bytes(self.frame))

    def advance_ticks(self, ticks: int) -> None:
        if self.frame is not None:
            self.frame_age += ticks
            if self.frame_age > FRAME_TIMEOUT_TICKS:
                self._reject()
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
