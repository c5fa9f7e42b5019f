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
