"""fuzzytrack.robot.protocol against firmware/PROTOCOL.md and the vectors in firmware/protocol/vectors.txt."""

from __future__ import annotations

import re

import numpy as np
import pytest

from fuzzy import CommandRates
from fuzzytrack.robot import protocol as P
from tests.fuzzytrack.chipmodel import ChipModel
from tests.fuzzytrack.helpers import REPO, VECTOR_IDLE_S, VECTORS, CrcVector, RxVector, load_vectors

PROTOCOL_MD = REPO / "firmware" / "PROTOCOL.md"


def test_crc8_check_value() -> None:
    # PROTOCOL.md and the CRC-8/SMBUS catalogue entry (reveng): check("123456789") = 0xF4.
    assert P.crc8(b"123456789") == 0xF4
    assert P.crc8(b"") == 0x00
    # A CRC appended to its data leaves a zero remainder (no reflection, no final XOR).
    for data in (b"\x01\x07\x00\x1c\x32", b"\x02\xff\x7f\x81", bytes(range(256))):
        assert P.crc8(data + bytes([P.crc8(data)])) == 0


def test_crc8_matches_bitwise_definition() -> None:
    # Straight from the polynomial x^8 + x^2 + x + 1, one bit at a time.
    def bitwise(data: bytes) -> int:
        crc = 0
        for byte in data:
            crc ^= byte
            for _ in range(8):
                crc = ((crc << 1) ^ 0x07) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        return crc

    rng = np.random.default_rng(7)
    for n in (1, 2, 5, 9, 64):
        data = rng.integers(0, 256, n, dtype=np.uint8).tobytes()
        assert P.crc8(data) == bitwise(data)


def _vectors() -> tuple[list[CrcVector], list[RxVector]]:
    if not VECTORS.is_file():
        pytest.skip(f"{VECTORS.relative_to(REPO)} is not written yet (firmware engineer)")
    return load_vectors(VECTORS)


def test_every_crc_vector() -> None:
    crcs, _ = _vectors()
    assert crcs, "vectors.txt holds no crc lines"
    for v in crcs:
        assert P.crc8(v.data) == v.crc, f"vectors.txt:{v.line}"


def test_every_rx_vector_host_side() -> None:
    """Each expected reply stream parses into valid replies, each frame sent re-encodes identically."""
    _, rxs = _vectors()
    assert rxs, "vectors.txt holds no rx lines"
    for v in rxs:
        parser = P.ReplyParser()
        replies = parser.feed(v.tx)
        where = f"vectors.txt:{v.line}"
        assert len(v.tx) == P.REPLY_LEN * len(replies), where
        assert parser.corrupt == 0 and parser.garbage_bytes == 0 and parser.pending == 0, where
        assert [r.encode() for r in replies] == [v.tx[i : i + 9] for i in range(0, len(v.tx), 9)], where
        # A single valid frame must be exactly what our encoder produces for its fields.
        rx = v.rx
        if len(rx) == P.RATE_LEN and rx[:2] == b"\xa5\x02" and P.crc8(rx[1:5]) == rx[5]:
            left, right = (b - 256 if b > 127 else b for b in rx[3:5])
            if -127 <= left and -127 <= right:
                assert P.encode_rates_q(rx[2], left, right) == rx, where
        if len(rx) == P.MEASUREMENT_LEN and rx[:2] == b"\xa5\x01" and P.crc8(rx[1:6]) == rx[6]:
            flags, xq, bq = rx[3], rx[4] - 256 if rx[4] > 127 else rx[4], rx[5]
            if flags & ~0x03 == 0:
                built = P.encode_measurement_q(
                    rx[2], found=bool(flags & 1), fuzzy=bool(flags & 2), x_offset_q=xq, box_size_q=bq
                )
                assert built == rx, where
        if len(rx) == 1 and chr(rx[0]) in "PFSBLR" and replies:
            assert replies[0].seq == rx[0] and replies[0].legacy, where


def test_rx_vectors_agree_with_the_protocol_model() -> None:
    """Our reading of PROTOCOL.md (tests/fuzzytrack/chipmodel.py) gives the firmware's reply streams.

    Vectors that need the on-chip fuzzy tables (a measurement frame with the fuzzy flag and a
    ball) are outside the model and skipped.
    """
    _, rxs = _vectors()
    checked = 0
    for v in rxs:
        if _needs_fis(v.rx):
            continue
        chip = ChipModel()
        for i, segment in enumerate(v.segments):
            if i:
                chip.advance_ticks(round(VECTOR_IDLE_S * chip.tick_hz))
            chip.rx(segment)
        assert chip.tx_read() == v.tx, f"vectors.txt:{v.line}: {v.rx.hex(' ')}"
        checked += 1
    assert checked > 0


def _needs_fis(stream: bytes) -> bool:
    i = stream.find(b"\xa5\x01")
    while i >= 0:
        if i + 3 < len(stream) and stream[i + 3] & 0x03 == 0x03:
            return True
        i = stream.find(b"\xa5\x01", i + 1)
    return False


def test_quantisers_round_half_away_from_zero() -> None:
    # PROTOCOL.md: round is round-half-away-from-zero (Python's round() is half-to-even).
    cases = {1.25: 1, 3.75: 2, 6.25: 3, -1.25: -1, -6.25: -3, 1.2: 0, -1.2: 0}
    for x_offset_px, expected in cases.items():
        assert P.quantise_x_offset(x_offset_px) == expected, x_offset_px
    assert P.quantise_box_size(0.5) == 1 and P.quantise_box_size(2.5) == 3
    with pytest.raises(ValueError, match="non-finite"):
        P.quantise_x_offset(float("nan"))


def test_wire_codes_are_the_tables_codes() -> None:
    # One home for the wire's numbers: the codes the host sends are the codes the generated
    # tables are indexed by (codegen.fixedpoint.ball_quantisation).
    from codegen.fixedpoint import ball_quantisation

    q = ball_quantisation()
    xs = np.arange(-400.0, 400.0, 0.25)
    np.testing.assert_array_equal([P.quantise_x_offset(v) for v in xs], q.inputs[0].quantise(xs))
    np.testing.assert_array_equal([P.quantise_box_size(v) for v in xs], q.inputs[1].quantise(xs))
    rates = np.linspace(-1.2, 1.2, 961)
    np.testing.assert_array_equal([P.quantise_rate(v) for v in rates], q.outputs[0].quantise(rates))


def test_quantisers_follow_protocol_table() -> None:
    # "Numbers on the wire": 2.5 px per x code, the paper's 70 px band is exactly 28 codes.
    assert P.quantise_x_offset(70.0) == 28 and P.quantise_x_offset(-70.0) == -28
    assert P.quantise_x_offset(71.0) == 28  # PROTOCOL.md: 71 px is code 28, still F on the chip
    assert P.quantise_x_offset(1.25) == 1 and P.quantise_x_offset(-1.25) == -1
    assert P.quantise_x_offset(-320.0) == -128 and P.quantise_x_offset(320.0) == 127
    assert P.quantise_box_size(136.4) == 136 and P.quantise_box_size(0.5) == 1
    assert P.quantise_box_size(-3) == 0 and P.quantise_box_size(480) == 255
    assert P.quantise_rate(1.0) == 127 and P.quantise_rate(-1.0) == -127
    assert P.quantise_rate(-0.5) == -64  # -63.5 rounds away from zero
    assert P.dequantise_rate(-128) == -1.0 and P.dequantise_rate(127) == 1.0


def _protocol_legacy_table() -> dict[str, tuple[int, int]]:
    rows = re.findall(
        r"^\| `([PFSBLR])` \| [^|]+\| (-?\d+) \| (-?\d+) \|$",
        PROTOCOL_MD.read_text(encoding="utf-8"),
        flags=re.M,
    )
    return {c: (int(a), int(b)) for c, a, b in rows}


def test_command_rates_defaults_quantise_to_legacy_table() -> None:
    table = _protocol_legacy_table()
    assert sorted(table) == sorted("PFSBLR"), "PROTOCOL.md's legacy-rate table changed shape"
    assert P.legacy_rates_q(CommandRates()) == table


def test_frames_layout() -> None:
    # Measurement frame, PROTOCOL.md (b): A5 01 seq flags x_offset_q box_size_q crc.
    m = P.encode_measurement(0x12, found=True, fuzzy=True, x_offset_px=-70.0, box_size_px=136.0)
    assert m[:6] == bytes([0xA5, 0x01, 0x12, 0x03, (-28) & 0xFF, 136])
    assert m[6] == P.crc8(m[1:6]) and len(m) == P.MEASUREMENT_LEN
    none = P.encode_measurement(300, found=False, fuzzy=False, x_offset_px=None, box_size_px=None)
    assert none[:6] == bytes([0xA5, 0x01, 300 & 0xFF, 0x00, 0, 0])
    r = P.encode_rates(0xFF, 0.7, -0.4)
    assert r == bytes([0xA5, 0x02, 0xFF, 89, (-51) & 0xFF, P.crc8(bytes([0x02, 0xFF, 89, (-51) & 0xFF]))])
    assert P.encode_legacy("F") == b"F"
    with pytest.raises(ValueError, match="legacy command"):
        P.encode_legacy("X")
    with pytest.raises(ValueError, match="found=True"):
        P.encode_measurement(0, found=True, fuzzy=False, x_offset_px=None, box_size_px=1.0)
    assert P.expected_reply_key(b"L") == ord("L")
    assert P.expected_reply_key(m) == 0x12 and P.expected_reply_key(r) == 0xFF


def test_reply_roundtrip_and_flags() -> None:
    reply = P.StatusReply(
        seq=7, command=None, left_rate_q=-127, right_rate_q=64, rx_dropped=3, frame_errors=1, flags=0x07
    )
    raw = reply.encode()
    assert raw[0] == 0x5A and len(raw) == 9 and raw[8] == P.crc8(raw[1:8])
    back = P.StatusReply.decode(raw)
    assert back == reply
    assert back.watchdog_stopped and back.fuzzy_ran and back.ball_found and not back.legacy
    assert back.left_rate == -1.0
    bad = raw[:8] + bytes([raw[8] ^ 1])
    with pytest.raises(ValueError, match="CRC"):
        P.StatusReply.decode(bad)


def test_parser_split_garbage_and_corruption() -> None:
    replies = [
        P.StatusReply(
            seq=i, command="F", left_rate_q=89, right_rate_q=89, rx_dropped=0, frame_errors=0, flags=8
        )
        for i in range(5)
    ]
    stream = b"\x00\x13" + replies[0].encode() + b"\x5a\x99garbage" + replies[1].encode()
    corrupted = bytearray(replies[2].encode())
    corrupted[4] ^= 0x40
    stream += bytes(corrupted) + replies[3].encode() + replies[4].encode()
    parser = P.ReplyParser()
    got = []
    for i in range(0, len(stream), 3):  # byte-dribbled, as a 9600-baud port delivers it
        got += parser.feed(stream[i : i + 3])
    assert [r.seq for r in got] == [0, 1, 3, 4]
    assert parser.corrupt >= 2  # the fake sync in the garbage and the flipped reply
    assert parser.pending == 0
