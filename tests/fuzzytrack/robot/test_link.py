"""fuzzytrack.robot.link on real ptys (pyserial) against a responder, and on pyserial's loop:// URL."""

from __future__ import annotations

import io
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from fuzzytrack.robot import protocol as P
from fuzzytrack.robot.link import LinkError, SerialLink
from fuzzytrack.robot.virtual import VirtualRobot
from tests.fuzzytrack.chipmodel import ChipModel


@pytest.fixture
def robot(tmp_path: Path) -> Iterator[VirtualRobot]:
    with VirtualRobot(ChipModel(), link_path=tmp_path / "robot0") as vr:
        yield vr


def _wait_for(cond: object, timeout_s: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():  # type: ignore[operator]
            return True
        time.sleep(0.01)
    return False


def test_bad_url_is_a_clear_error() -> None:
    with pytest.raises(LinkError, match="/dev/does-not-exist"):
        SerialLink("/dev/does-not-exist", stderr=None)


def test_loop_url_echo_is_not_an_ack() -> None:
    # pyserial's loop:// returns what is written: a legacy byte comes back as a stray byte,
    # never as a status reply, so it is counted as garbage and the message as lost.
    with SerialLink("loop://", ack_timeout_s=0.05, stderr=None) as link:
        assert link.exchange(P.encode_legacy("F"), timeout_s=0.02) is None
        link.poll(0.1)
        assert link.counters.sent == 1 and link.counters.acked == 0
        # The hello sent on opening came back too (5 bytes): no identify reply, no identity.
        assert link.counters.lost == 1 and link.counters.garbage_bytes == 1 + P.HELLO_LEN
        assert link.identity is None
        # A reply written into the loop is parsed and acknowledges the matching message.
        reply = P.StatusReply(
            seq=7, command=None, left_rate_q=1, right_rate_q=2, rx_dropped=0, frame_errors=0, flags=0
        )
        link.send(P.encode_rates_q(7, 1, 2))  # looped back: garbage (no 0x5A in it)
        link._port.write(reply.encode())
        link.poll(0.2)
        assert link.counters.acked == 1 and link.last_reply == reply


def test_every_message_acknowledged(robot: VirtualRobot) -> None:
    with SerialLink(robot.path, stderr=None) as link:
        for i in range(60):
            msg = (
                P.encode_legacy("PFSBLR"[i % 6]),
                P.encode_rates(i, 0.5, -0.25),
                P.encode_measurement(i, found=True, fuzzy=False, x_offset_px=-100.0, box_size_px=50.0),
            )[i % 3]
            reply = link.exchange(msg, timeout_s=0.5)
            assert reply is not None and reply.seq == P.expected_reply_key(msg)
        c = link.counters
        assert (c.sent, c.acked, c.lost, c.corrupt, c.unsent) == (60, 60, 0, 0, 0)
        status = link.status(acked_this_frame=True)
        assert status.connected and status.chip_command == "L" and status.chip_left_rate_q == -51


def test_silent_chip_counts_lost_and_never_blocks(robot: VirtualRobot) -> None:
    chip = robot.backend
    assert isinstance(chip, ChipModel)
    chip.answer = False
    with SerialLink(robot.path, ack_timeout_s=0.1, stderr=None) as link:
        t0 = time.monotonic()
        for _ in range(5):
            assert link.exchange(P.encode_legacy("F"), timeout_s=0.03) is None
        elapsed = time.monotonic() - t0
        # Each exchange returns after its 30 ms budget plus at most one 2 ms read poll
        # (generous margin for a loaded 2-core machine).
        assert elapsed < 5 * 0.03 + 1.0
        link.poll(0.2)
        assert link.counters.lost == 5 and link.counters.acked == 0
        chip.answer = True
        assert link.exchange(P.encode_legacy("S"), timeout_s=0.5) is not None


def test_garbage_on_the_line_is_counted_and_the_link_goes_on(robot: VirtualRobot) -> None:
    with SerialLink(robot.path, stderr=None) as link:
        assert link.exchange(P.encode_legacy("F"), timeout_s=0.5) is not None
        robot.inject(b"\x5a\x46\x46\x00\x13\x37garbage\xff\x5a")
        for _ in range(10):
            assert link.exchange(P.encode_legacy("F"), timeout_s=0.5) is not None
        c = link.counters
        assert c.acked == 11 and c.lost == 0
        assert c.corrupt >= 1 and c.garbage_bytes > 0


def test_port_vanishes_and_link_reconnects(robot: VirtualRobot) -> None:
    events: list[tuple[str, str]] = []
    err = io.StringIO()
    with SerialLink(
        robot.path, backoff_initial_s=0.02, on_event=lambda e, d: events.append((e, d)), stderr=err
    ) as link:
        assert link.exchange(P.encode_legacy("F"), timeout_s=0.5) is not None
        robot.close_pty()
        assert _wait_for(
            lambda: link.exchange(P.encode_legacy("F"), timeout_s=0.02) is None and not link.connected
        )
        assert events[0][0] == "link_lost" and "lost" in err.getvalue()
        for _ in range(5):  # port gone: messages are unsent, each call returns at once
            assert link.exchange(P.encode_legacy("F"), timeout_s=0.02) is None
        assert link.counters.unsent >= 5
        robot.open_pty()
        assert _wait_for(lambda: link.exchange(P.encode_legacy("F"), timeout_s=0.2) is not None)
        assert link.counters.reconnects == 1 and link.connected
        assert [e for e, _ in events] == ["link_lost", "link_restored"]
        assert "restored" in err.getvalue()


# --- issue 16: identify, reconnection onto another program, timing, counters ------------------


class _OtherProgram:
    """Another process's pty (a shell, a modem manager): it reads and never answers the protocol."""

    def __init__(self) -> None:
        import os
        import threading
        import tty

        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        self.path = os.ttyname(self.slave)
        self.received = bytearray()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        import os
        import select

        while not self._stop.is_set():
            ready, _, _ = select.select([self.master], [], [], 0.01)
            if ready:
                try:
                    data = os.read(self.master, 4096)
                except OSError:
                    return
                self.received += data
                os.write(self.master, b"$ ")  # a prompt, not a status reply

    def close(self) -> None:
        import os

        self._stop.set()
        self._thread.join(timeout=2)
        os.close(self.master)
        os.close(self.slave)


def test_reconnection_onto_another_program_is_not_restored(robot: VirtualRobot, tmp_path: Path) -> None:
    """The freed pty path leads to another program: nothing is restored and it is never driven."""
    assert robot.link_path is not None
    events: list[str] = []
    with SerialLink(
        robot.path, backoff_initial_s=0.02, on_event=lambda e, d: events.append(e), stderr=None
    ) as link:
        assert link.identity is not None and link.identity.protocol_version == P.PROTOCOL_VERSION
        assert link.exchange(P.encode_command(1, "F"), timeout_s=0.5) is not None
        robot.close_pty()
        other = _OtherProgram()
        try:
            robot.link_path.symlink_to(other.path)  # the dangling link now leads elsewhere
            t_end = time.monotonic() + 2.0
            while time.monotonic() < t_end:
                link.exchange(P.encode_command(2, "F"), timeout_s=0.03)
            assert not link.connected and link.counters.reconnects == 0
            assert link.counters.identify_failures >= 1 and "identify_failed" in events
            # The other program got hellos only, never a command frame or a legacy byte.
            got = bytes(other.received)
            assert got and all(got[i : i + 2] == b"\xa5\x04" for i in range(0, len(got), P.HELLO_LEN))
        finally:
            robot.link_path.unlink()
            other.close()
        robot.open_pty()  # the robot is back behind the link: restored after its identify
        assert _wait_for(lambda: link.exchange(P.encode_command(3, "F"), timeout_s=0.2) is not None)
        assert link.counters.reconnects == 1 and events.count("link_restored") == 1


def test_identify_names_firmware_version_and_tables(tmp_path: Path) -> None:
    chip = ChipModel(tables_hash=bytes.fromhex("01020304"))
    with VirtualRobot(chip, line_baud=None) as vr:
        with SerialLink(vr.path, stderr=None, expected_tables_hash=bytes.fromhex("01020304")) as link:
            assert link.identity is not None and link.identity.tables_hash == bytes.fromhex("01020304")
            assert link.identity.firmware == "fuzzytrack-host"
        with pytest.raises(LinkError, match="tables hash 01020304 is not the expected 0a0b0c0d"):
            SerialLink(vr.path, stderr=None, expected_tables_hash=bytes.fromhex("0a0b0c0d"))
    old = ChipModel()
    with VirtualRobot(old, line_baud=None) as vr:
        import tests.fuzzytrack.chipmodel as chipmodel

        old_version = chipmodel.PROTOCOL_VERSION
        try:
            chipmodel.PROTOCOL_VERSION = 1  # type: ignore[misc]
            with pytest.raises(LinkError, match="protocol version 1"):
                SerialLink(vr.path, stderr=None)
        finally:
            chipmodel.PROTOCOL_VERSION = old_version  # type: ignore[misc]


def test_framed_only_hello_switches_the_chip(robot: VirtualRobot) -> None:
    with SerialLink(robot.path, framed_only=True, stderr=None) as link:
        assert link.identity is not None and link.identity.framed_only
        time.sleep(0.01)
        assert link.exchange(P.encode_legacy("F"), timeout_s=0.1) is None  # ignored now
        assert link.exchange(P.encode_command(5, "F"), timeout_s=0.5) is not None


def test_default_ack_timeout_follows_the_baud_rate() -> None:
    from fuzzytrack.robot.link import default_ack_timeout_s

    # 29 byte times (7-byte message, two 11-byte replies) x 4 + 200 ms.
    assert default_ack_timeout_s(9600) == pytest.approx(4 * 29 * 10 / 9600 + 0.2)
    assert default_ack_timeout_s(115200) < default_ack_timeout_s(9600) < default_ack_timeout_s(1200)
    with pytest.raises(ValueError, match="baud"):
        default_ack_timeout_s(0)
    with SerialLink("loop://", baudrate=1200, stderr=None) as link:
        assert link.ack_timeout_s == pytest.approx(default_ack_timeout_s(1200))


class _SlowChip(ChipModel):
    """Answers, but its replies reach the host only ``delay_s`` later (a slow simulator)."""

    def __init__(self, delay_s: float) -> None:
        super().__init__()
        self.delay_s = delay_s
        self._held: list[tuple[float, bytes]] = []

    def tx_read(self) -> bytes:
        now = time.monotonic()
        out = super().tx_read()
        if out:
            self._held.append((now + self.delay_s, out))
        ready = b"".join(data for t, data in self._held if t <= now)
        self._held = [(t, data) for t, data in self._held if t > now]
        return ready


def test_late_reply_is_matched_by_sequence_not_counted_twice() -> None:
    chip = _SlowChip(0.3)
    with VirtualRobot(chip, line_baud=None) as vr:
        with SerialLink(vr.path, ack_timeout_s=0.1, identify=False, stderr=None) as link:
            assert link.exchange(P.encode_rates_q(7, 10, 10), timeout_s=0.02) is None
            link.poll(0.15)
            assert link.counters.lost == 1 and link.counters.acked == 0  # expired
            time.sleep(0.3)
            link.poll(0.05)
            c = link.counters
            assert (c.lost, c.acked, c.late, c.unmatched) == (0, 1, 1, 0)


def test_virtual_robot_emulates_the_line_byte_time(host_firmware: object) -> None:
    """A 7-byte frame and its 9-byte reply take 16 byte times at 9600 baud: >= 16.7 ms."""
    with VirtualRobot(host_firmware) as vr:  # type: ignore[arg-type]
        assert vr.line_baud == 9600
        with SerialLink(vr.path, stderr=None) as link:
            delays = []
            for i in range(5):
                t0 = time.monotonic()
                reply = link.exchange(
                    P.encode_measurement_q(i, found=False, fuzzy=False, x_offset_q=0, box_size_q=0),
                    timeout_s=0.5,
                )
                delays.append(time.monotonic() - t0)
                assert reply is not None
            assert min(delays) >= 16 * 10 / 9600


def test_chip_counters_are_unwrapped(robot: VirtualRobot) -> None:
    """Two bursts of 200 junk bytes wrap the chip's uint8 rx_dropped to 144; the link logs 400
    (exact while fewer than 256 bytes are dropped between two replies)."""
    with SerialLink(robot.path, stderr=None) as link:
        for seq in (1, 2):
            link._port.write(b"\x00" * 200)
            time.sleep(0.3)  # 200 bytes at 9600 baud: 208 ms on the emulated line
            reply = link.exchange(P.encode_command(seq, "S"), timeout_s=0.5)
            assert reply is not None
        assert reply.rx_dropped == 400 % 256
        status = link.status()
        assert status.chip_rx_dropped == 400 and status.chip_frame_errors == 0


def test_a_complete_write_is_sent_even_when_the_writer_was_descheduled(
    robot: VirtualRobot, monkeypatch: pytest.MonkeyPatch
) -> None:
    """pyserial 3.5 raises its write timeout after a complete write when the thread slept past
    it (a loaded machine): the message reached the chip, so it is sent, not unsent (issue 16
    item 7: the 1004-vs-1005 commands_sent flake)."""
    import os

    real_write = os.write

    def descheduled_write(fd: int, data: bytes | memoryview) -> int:
        n = real_write(fd, data)
        time.sleep(0.03)  # another process had the core
        return n

    with SerialLink(robot.path, write_timeout_s=0.01, stderr=None) as link:
        monkeypatch.setattr(os, "write", descheduled_write)
        reply = link.exchange(P.encode_command(9, "F"), timeout_s=0.5)
        monkeypatch.setattr(os, "write", real_write)
        c = link.counters
        assert reply is not None and (c.sent, c.acked, c.unsent, c.unmatched) == (1, 1, 0, 0)
