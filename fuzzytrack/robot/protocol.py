"""Host side of the serial protocol in ``firmware/PROTOCOL.md`` (host <-> PIC, 9600 8N1).

Protocol version 2 (:data:`PROTOCOL_VERSION`). Host -> chip:

* legacy command bytes ``P F S B L R`` (the paper's protocol, no check), :func:`encode_legacy`;
* command frames ``A5 03 seq letter crc``: the same letters inside a CRC'd frame (the host's
  default for the crisp controller), :func:`encode_command`;
* measurement frames ``A5 01 seq flags x_offset_q box_size_q crc`` (the chip decides),
  :func:`encode_measurement`;
* rate frames ``A5 02 seq left_rate_q right_rate_q crc`` (the host decided),
  :func:`encode_rates`;
* hello frames ``A5 04 seq mode crc`` (identify; mode bit 0 switches the chip to framed-only),
  :func:`encode_hello`.

Chip -> host: 9-byte status replies ``5A seq command left right rx_dropped
frame_errors flags crc`` and, to a hello, an 11-byte identify reply ``5A seq 'I' firmware_id
version mode hash[4] crc`` (:class:`IdentifyReply`), parsed incrementally by
:class:`ReplyParser`.

The CRC is CRC-8/SMBUS (polynomial 0x07, init 0, no reflection, no final XOR) over
every byte after the sync byte and before the CRC; ``crc8(b"123456789") == 0xF4``.
Quantisers round half away from zero (PROTOCOL.md, "Numbers on the wire"); the numbers
themselves have one home, :func:`codegen.fixedpoint.ball_quantisation`, shared with the
generated tables.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Final, TypeAlias

from codegen.fixedpoint import OUTPUT_FULL_SCALE, ball_quantisation
from fuzzy.decision import COMMANDS, Command, CommandRates

__all__ = [
    "BOX_SIZE_MAX_Q",
    "COMMAND_LEN",
    "FIRMWARE_IDS",
    "FRAME_SYNC",
    "HELLO_LEN",
    "IDENTIFY_LEN",
    "LEGACY_BYTES",
    "MEASUREMENT_LEN",
    "PROTOCOL_VERSION",
    "RATE_LEN",
    "RATE_SCALE",
    "REPLY_FLAG_BALL_FOUND",
    "REPLY_FLAG_FUZZY",
    "REPLY_FLAG_LEGACY",
    "REPLY_FLAG_WATCHDOG",
    "REPLY_LEN",
    "REPLY_SYNC",
    "TYPE_COMMAND",
    "TYPE_HELLO",
    "TYPE_MEASUREMENT",
    "TYPE_RATES",
    "IdentifyReply",
    "Reply",
    "ReplyParser",
    "StatusReply",
    "crc8",
    "dequantise_rate",
    "encode_command",
    "encode_hello",
    "encode_legacy",
    "encode_measurement",
    "encode_measurement_q",
    "encode_rates",
    "encode_rates_q",
    "expected_reply_key",
    "legacy_rates_q",
    "quantise_box_size",
    "quantise_rate",
    "quantise_x_offset",
    "tables_hash",
]

FRAME_SYNC: Final = 0xA5
REPLY_SYNC: Final = 0x5A
TYPE_MEASUREMENT: Final = 0x01
TYPE_RATES: Final = 0x02
TYPE_COMMAND: Final = 0x03
TYPE_HELLO: Final = 0x04
MEASUREMENT_LEN: Final = 7
RATE_LEN: Final = 6
COMMAND_LEN: Final = 5
HELLO_LEN: Final = 5
REPLY_LEN: Final = 9
IDENTIFY_LEN: Final = 11
#: What the identify reply names; the host refuses a chip with another version.
PROTOCOL_VERSION: Final = 2
#: Byte 2 of an identify reply (never a command letter or 0, unlike a status reply's).
IDENTIFY_MARK: Final = 0x49
#: Firmware ids of the identify reply (``firmware/src/protocol.h``).
FIRMWARE_IDS: Final[dict[int, str]] = {
    0xF0: "fuzzytrack-host",
    0xF1: "fuzzytrack-pic16f877a",
    0xF2: "fuzzytrack-pic18f4550",
}
HELLO_FRAMED_ONLY: Final = 0x01
MODE_FRAMED_ONLY: Final = 0x01
MODE_BUILT_FRAMED: Final = 0x02

_BALL: Final = ball_quantisation()
_X_Q, _BOX_Q = _BALL.inputs
_RATE_Q = _BALL.outputs[0]
BOX_SIZE_MAX_Q: Final = _BOX_Q.code_max
#: ``rate_q = round(rate * 127)``; -128 on the wire is read as -127.
RATE_SCALE: Final = OUTPUT_FULL_SCALE

REPLY_FLAG_WATCHDOG: Final = 0x01
REPLY_FLAG_FUZZY: Final = 0x02
REPLY_FLAG_BALL_FOUND: Final = 0x04
REPLY_FLAG_LEGACY: Final = 0x08

MEAS_FLAG_FOUND: Final = 0x01
MEAS_FLAG_FUZZY: Final = 0x02

#: The paper's single command bytes are the ASCII letters.
LEGACY_BYTES: Final[dict[Command, int]] = {c: ord(c) for c in COMMANDS}
_LEGACY_BY_BYTE: Final[dict[int, Command]] = {v: k for k, v in LEGACY_BYTES.items()}


def _crc_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x07) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return tuple(table)


_CRC_TABLE: Final = _crc_table()


def crc8(data: bytes | bytearray | memoryview) -> int:
    """CRC-8/SMBUS of ``data``: polynomial 0x07, init 0x00, no reflection, no final XOR."""
    crc = 0
    for byte in bytes(data):
        crc = _CRC_TABLE[crc ^ byte]
    return crc


def quantise_x_offset(x_offset_px: float) -> int:
    """``x_offset_q = clamp(round(x_offset_px / 2.5), -128, 127)`` (int8)."""
    return _X_Q.quantise_one(x_offset_px)


def quantise_box_size(box_size_px: float) -> int:
    """``box_size_q = clamp(round(box_size_px), 0, 255)`` (uint8)."""
    return _BOX_Q.quantise_one(box_size_px)


def quantise_rate(rate: float) -> int:
    """``rate_q = clamp(round(rate * 127), -127, 127)`` (int8; -128 is never sent)."""
    return _RATE_Q.quantise_one(rate)


def dequantise_rate(rate_q: int) -> float:
    """The rate fraction of a wire code; -128 counts as -127 (PROTOCOL.md)."""
    return _RATE_Q.dequantise_one(max(int(rate_q), -RATE_SCALE))


def legacy_rates_q(rates: CommandRates | None = None) -> dict[Command, tuple[int, int]]:
    """Quantised ``(left_rate_q, right_rate_q)`` of every legacy command.

    With the defaults of :class:`fuzzy.CommandRates` this is PROTOCOL.md's legacy-rate
    table (the firmware's fixed rates).
    """
    r = rates if rates is not None else CommandRates()
    return {c: (quantise_rate(r.of(c)[0]), quantise_rate(r.of(c)[1])) for c in COMMANDS}


def _s8(value: int) -> int:
    """Two's-complement byte of an int8 value."""
    if not -128 <= value <= 127:
        raise ValueError(f"int8 field out of range: {value}")
    return value & 0xFF


def _frame(body: bytes) -> bytes:
    return bytes([FRAME_SYNC]) + body + bytes([crc8(body)])


def encode_legacy(command: Command | str) -> bytes:
    """The single byte of one of the paper's commands ``P F S B L R``."""
    try:
        return bytes([LEGACY_BYTES[command]])  # type: ignore[index]
    except KeyError:
        raise ValueError(f"unknown legacy command {command!r}; expected one of {''.join(COMMANDS)}") from None


def encode_command(seq: int, command: Command | str) -> bytes:
    """A 5-byte command frame: one of the paper's letters inside a CRC'd frame (with ``seq``)."""
    try:
        letter = LEGACY_BYTES[command]  # type: ignore[index]
    except KeyError:
        raise ValueError(f"unknown command {command!r}; expected one of {''.join(COMMANDS)}") from None
    return _frame(bytes([TYPE_COMMAND, seq & 0xFF, letter]))


def encode_hello(seq: int, *, framed_only: bool = False) -> bytes:
    """A 5-byte hello frame; the chip answers with an :class:`IdentifyReply`.

    ``framed_only`` switches the chip to framed-only mode (legacy bytes ignored until reset).
    """
    return _frame(bytes([TYPE_HELLO, seq & 0xFF, HELLO_FRAMED_ONLY if framed_only else 0]))


def tables_hash(path: str | Path) -> bytes:
    """The 4 bytes an identify reply carries for these tables: sha256 of ``fuzzy_tables.c``, first 4."""
    return hashlib.sha256(Path(path).read_bytes()).digest()[:4]


def encode_measurement_q(seq: int, *, found: bool, fuzzy: bool, x_offset_q: int, box_size_q: int) -> bytes:
    """A 7-byte measurement frame from wire codes (``x_offset_q`` int8, ``box_size_q`` uint8)."""
    if not 0 <= box_size_q <= 255:
        raise ValueError(f"box_size_q must be 0..255, got {box_size_q}")
    flags = (MEAS_FLAG_FOUND if found else 0) | (MEAS_FLAG_FUZZY if fuzzy else 0)
    return _frame(bytes([TYPE_MEASUREMENT, seq & 0xFF, flags, _s8(x_offset_q), box_size_q]))


def encode_measurement(
    seq: int, *, found: bool, fuzzy: bool, x_offset_px: float | None, box_size_px: float | None
) -> bytes:
    """A 7-byte measurement frame: the chip runs its own controller on the ball measurement.

    Parameters
    ----------
    seq : int
        Sequence number (taken modulo 256); the reply echoes it.
    found : bool
        Whether a ball was detected; without one the chip searches and the offsets are sent as 0.
    fuzzy : bool
        Select the chip's fuzzy controller (else its crisp rule).
    x_offset_px, box_size_px : float or None
        The measurement in pixels (ignored, may be None, when not found).
    """
    if found and (x_offset_px is None or box_size_px is None):
        raise ValueError("encode_measurement: found=True needs x_offset_px and box_size_px")
    xq = quantise_x_offset(x_offset_px) if found and x_offset_px is not None else 0
    bq = quantise_box_size(box_size_px) if found and box_size_px is not None else 0
    return encode_measurement_q(seq, found=found, fuzzy=fuzzy, x_offset_q=xq, box_size_q=bq)


def encode_rates_q(seq: int, left_rate_q: int, right_rate_q: int) -> bytes:
    """A 6-byte rate frame from int8 wire codes."""
    return _frame(bytes([TYPE_RATES, seq & 0xFF, _s8(left_rate_q), _s8(right_rate_q)]))


def encode_rates(seq: int, left_rate: float, right_rate: float) -> bytes:
    """A 6-byte rate frame: the host's decision as wheel rates in [-1, 1]."""
    return encode_rates_q(seq, quantise_rate(left_rate), quantise_rate(right_rate))


def expected_reply_key(message: bytes) -> int:
    """The ``seq`` byte the chip's reply to ``message`` will carry.

    For a frame it is the frame's ``seq``; for a legacy byte, the byte itself.
    """
    if len(message) == 1 and message[0] in _LEGACY_BY_BYTE:
        return message[0]
    if len(message) in (MEASUREMENT_LEN, RATE_LEN, COMMAND_LEN) and message[0] == FRAME_SYNC:
        return message[2]
    raise ValueError(f"not a protocol message: {message.hex(' ')}")


@dataclass(frozen=True, slots=True)
class StatusReply:
    """One 9-byte status reply from the chip.

    Parameters
    ----------
    seq : int
        Echo of the frame's ``seq``, or of the legacy byte.
    command : str or None
        The applied command letter, or None when rates came from ``fis_eval`` or a rate frame.
    left_rate_q, right_rate_q : int
        Target rates now applied (int8 codes, -127..127 = -1..+1 of the maximum step rate).
    rx_dropped, frame_errors : int
        The chip's wrapping uint8 counters since reset.
    flags : int
        Bit 0 watchdog stopped the motors; bit 1 fuzzy ran; bit 2 ball found; bit 3 legacy.
    """

    seq: int
    command: str | None
    left_rate_q: int
    right_rate_q: int
    rx_dropped: int
    frame_errors: int
    flags: int

    @property
    def watchdog_stopped(self) -> bool:
        """The link watchdog stopped the motors since the previous reply."""
        return bool(self.flags & REPLY_FLAG_WATCHDOG)

    @property
    def fuzzy_ran(self) -> bool:
        """The chip's fuzzy controller produced these rates."""
        return bool(self.flags & REPLY_FLAG_FUZZY)

    @property
    def ball_found(self) -> bool:
        """Echo of the measurement's ball-found flag."""
        return bool(self.flags & REPLY_FLAG_BALL_FOUND)

    @property
    def legacy(self) -> bool:
        """This replies to a legacy command byte."""
        return bool(self.flags & REPLY_FLAG_LEGACY)

    @property
    def left_rate(self) -> float:
        """``left_rate_q`` as a fraction of the maximum step rate."""
        return dequantise_rate(self.left_rate_q)

    @property
    def right_rate(self) -> float:
        """``right_rate_q`` as a fraction of the maximum step rate."""
        return dequantise_rate(self.right_rate_q)

    @classmethod
    def decode(cls, raw: bytes) -> StatusReply:
        """Decode one complete reply; ValueError naming the defect when it is not valid."""
        if len(raw) != REPLY_LEN:
            raise ValueError(f"status reply must be {REPLY_LEN} bytes, got {len(raw)}: {raw.hex(' ')}")
        if raw[0] != REPLY_SYNC:
            raise ValueError(f"status reply must start with 0x{REPLY_SYNC:02X}, got 0x{raw[0]:02X}")
        if crc8(raw[1:8]) != raw[8]:
            raise ValueError(f"status reply CRC 0x{raw[8]:02X} != 0x{crc8(raw[1:8]):02X}: {raw.hex(' ')}")
        letter = raw[2]
        if letter != 0 and letter not in _LEGACY_BY_BYTE:
            raise ValueError(f"status reply command byte 0x{letter:02X} is not a command letter or 0")
        return cls(
            seq=raw[1],
            command=chr(letter) if letter else None,
            left_rate_q=raw[3] - 256 if raw[3] > 127 else raw[3],
            right_rate_q=raw[4] - 256 if raw[4] > 127 else raw[4],
            rx_dropped=raw[5],
            frame_errors=raw[6],
            flags=raw[7],
        )

    def encode(self) -> bytes:
        """The 9 wire bytes of this reply (used by tests and the virtual robot's checks)."""
        letter = ord(self.command) if self.command else 0
        body = bytes(
            [
                self.seq & 0xFF,
                letter,
                _s8(self.left_rate_q),
                _s8(self.right_rate_q),
                self.rx_dropped & 0xFF,
                self.frame_errors & 0xFF,
                self.flags & 0xFF,
            ]
        )
        return bytes([REPLY_SYNC]) + body + bytes([crc8(body)])


@dataclass(frozen=True, slots=True)
class IdentifyReply:
    """The chip's answer to a hello frame (PROTOCOL.md, "Identify reply").

    Parameters
    ----------
    seq : int
        Echo of the hello's ``seq``.
    firmware_id : int
        0xF0 host build, 0xF1 PIC16F877A, 0xF2 PIC18F4550 (:data:`FIRMWARE_IDS`).
    protocol_version : int
        The chip's protocol version (:data:`PROTOCOL_VERSION` here).
    mode : int
        Bit 0: legacy bytes are ignored now (framed-only); bit 1: built framed-only.
    tables_hash : bytes
        The first 4 bytes of the sha256 of the ``fuzzy_tables.c`` the image was built with.
    """

    seq: int
    firmware_id: int
    protocol_version: int
    mode: int
    tables_hash: bytes

    @property
    def firmware(self) -> str:
        """The firmware's name, e.g. ``fuzzytrack-pic16f877a`` (``unknown-0x..`` for another id)."""
        return FIRMWARE_IDS.get(self.firmware_id, f"unknown-0x{self.firmware_id:02X}")

    @property
    def framed_only(self) -> bool:
        """Legacy bytes are ignored by the chip now."""
        return bool(self.mode & MODE_FRAMED_ONLY)

    @classmethod
    def decode(cls, raw: bytes) -> IdentifyReply:
        """Decode one complete identify reply; ValueError naming the defect when it is not valid."""
        if len(raw) != IDENTIFY_LEN or raw[0] != REPLY_SYNC or raw[2] != IDENTIFY_MARK:
            raise ValueError(f"not an identify reply: {raw.hex(' ')}")
        if crc8(raw[1:-1]) != raw[-1]:
            raise ValueError(f"identify reply CRC 0x{raw[-1]:02X} != 0x{crc8(raw[1:-1]):02X}: {raw.hex(' ')}")
        return cls(
            seq=raw[1], firmware_id=raw[3], protocol_version=raw[4], mode=raw[5], tables_hash=bytes(raw[6:10])
        )

    def encode(self) -> bytes:
        """The 11 wire bytes of this reply."""
        if len(self.tables_hash) != 4:
            raise ValueError("tables_hash must be 4 bytes")
        body = bytes([self.seq & 0xFF, IDENTIFY_MARK, self.firmware_id, self.protocol_version, self.mode])
        body += self.tables_hash
        return bytes([REPLY_SYNC]) + body + bytes([crc8(body)])

    def describe(self) -> str:
        """One line: firmware, protocol version, tables hash, mode."""
        mode = "framed-only" if self.framed_only else "legacy bytes accepted"
        return f"{self.firmware}, protocol {self.protocol_version}, tables {self.tables_hash.hex()}, {mode}"


#: What the chip sends: a status reply, or an identify reply to a hello.
Reply: TypeAlias = StatusReply | IdentifyReply


class ReplyParser:
    """Incremental parser of the chip -> host byte stream.

    Feed it whatever the port returned; it yields every complete valid reply (status replies
    and identify replies, told apart by byte 2: ``'I'`` only in an identify reply).  Bytes
    that cannot start a reply are counted in :attr:`garbage_bytes`.  A candidate whose
    CRC (or command byte) is wrong counts in :attr:`corrupt`; the parser then drops only
    its sync byte and rescans the rest, so a garbage ``0x5A`` cannot swallow the real
    reply that follows it (the host keeps its buffer, unlike the chip).
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self.corrupt = 0
        self.garbage_bytes = 0
        self.replies = 0

    def feed(self, data: bytes) -> list[Reply]:
        """Add received bytes; return the replies completed by them, in order."""
        buf = self._buf
        buf.extend(data)
        out: list[Reply] = []
        while buf:
            start = buf.find(REPLY_SYNC)
            if start < 0:
                self.garbage_bytes += len(buf)
                buf.clear()
                break
            if start:
                self.garbage_bytes += start
                del buf[:start]
            if len(buf) < 3:
                break
            size = IDENTIFY_LEN if buf[2] == IDENTIFY_MARK else REPLY_LEN
            if len(buf) < size:
                break
            reply: Reply
            try:
                raw = bytes(buf[:size])
                reply = IdentifyReply.decode(raw) if size == IDENTIFY_LEN else StatusReply.decode(raw)
            except ValueError:
                self.corrupt += 1
                self.garbage_bytes += 1
                del buf[:1]
                continue
            del buf[:size]
            self.replies += 1
            out.append(reply)
        return out

    @property
    def pending(self) -> int:
        """Bytes held while waiting for the rest of a reply."""
        return len(self._buf)

    def reset(self) -> None:
        """Forget buffered bytes (after a reconnect); the counters stay."""
        self._buf.clear()
