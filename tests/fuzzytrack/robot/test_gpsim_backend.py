"""The gpsim back end: its choice of hex (a hex older than its sources is rebuilt, not run)
and its reset (the chip answers after a reset at any phase of its baud clock)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from fuzzytrack.robot.backends.gpsim import GpsimFirmware, _is_current
from fuzzytrack.robot.protocol import ReplyParser, StatusReply, encode_measurement


def _tree(root: Path) -> Path:
    sources = ("src/control.c", "hal/pic/hal_pic.c", "include/hal.h", "generated/fuzzy_tables.c", "Makefile")
    for rel in sources:
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text("x\n", encoding="utf-8")
        os.utime(root / rel, (1_000, 1_000))
    hex_file = root / "build" / "16f877a" / "fw.hex"
    hex_file.parent.mkdir(parents=True)
    hex_file.write_text(":00000001FF\n", encoding="utf-8")
    os.utime(hex_file, (2_000, 2_000))
    return hex_file


def test_a_hex_newer_than_its_sources_is_used(tmp_path: Path) -> None:
    assert _is_current(_tree(tmp_path), tmp_path)


def test_a_hex_older_than_one_source_is_not(tmp_path: Path) -> None:
    hex_file = _tree(tmp_path)
    os.utime(tmp_path / "src" / "control.c", (3_000, 3_000))  # e.g. a protocol change pulled in
    assert not _is_current(hex_file, tmp_path)
    os.utime(tmp_path / "src" / "control.c", (1_000, 1_000))
    os.utime(tmp_path / "generated" / "fuzzy_tables.c", (3_000, 3_000))  # new tables
    assert not _is_current(hex_file, tmp_path)


def test_a_missing_hex_is_not_current(tmp_path: Path) -> None:
    assert not _is_current(tmp_path / "build" / "16f877a" / "fw.hex", tmp_path)


#: The 16F877A's baud clock at 9,600 baud: (SPBRG 129 + 1) x 16 oscillator periods = 520 cycles.
BRG_PERIOD_CYCLES = 520


def _answers_one_frame(fw: GpsimFirmware, seq: int) -> list[StatusReply]:
    fw.rx(encode_measurement(seq, found=True, fuzzy=True, x_offset_px=40.0, box_size_px=60.0))
    fw.advance_ticks(150_000)  # 30 ms: the 7 bytes in, the 9-byte reply out
    return [r for r in ReplyParser().feed(fw.tx_read()) if isinstance(r, StatusReply)]


@pytest.mark.toolchain
@pytest.mark.slow
def test_the_chip_answers_after_a_reset_at_every_phase_of_its_baud_clock(pic_toolchain: Path) -> None:
    """A reset landing a few cycles before a baud clock edge once left gpsim's transmitter
    busy for good (TXSTA.TRMT clear), so the next run got no reply at all.

    gpsim is deterministic: the reset phase only moves with the cycles run before it, so
    the resets here step through one baud clock period in 24-cycle strides (the bad window
    was some 45 cycles wide), each followed by one measurement frame that must be answered.
    """
    fw = GpsimFirmware(chip="pic16f877a")
    try:
        for k, extra in enumerate(range(0, BRG_PERIOD_CYCLES, 24)):
            fw.advance_ticks(1_000 + extra)
            fw.reset()  # without `txsta = 0` first: OSError (transmitter stuck) at some phases
            replies = _answers_one_frame(fw, k)
            assert [r.seq for r in replies] == [k], f"reset {extra} cycles later: {replies}"
    finally:
        fw.close()


@pytest.mark.toolchain
@pytest.mark.slow
def test_the_chip_answers_after_a_reset_inside_its_interrupt_routine(pic_toolchain: Path) -> None:
    """A reset while the interrupt routine ran once left a chip that took no interrupt again
    (gpsim's own in-interrupt state survives its ``reset``): no steps, no bytes, no reply."""
    fw = GpsimFirmware(chip="pic16f877a")
    try:
        session = fw._session
        session.sync(["break e 4"])  # the PIC16's interrupt vector
        stopped = session.sync(["run", "pc"])
        assert any(line.strip() == "pc = 0x4" for line in stopped), stopped[-5:]
        listed = session.sync(["break"])
        vector = [line.split(":")[0].strip() for line in listed if "(0x4)" in line]
        session.sync([f"clear {n}" for n in vector])
        fw.reset()
        assert [r.seq for r in _answers_one_frame(fw, 7)] == [7]
    finally:
        fw.close()
