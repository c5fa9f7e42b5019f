"""The virtual robot: the host-built firmware through ctypes and a pty, gpsim, and the CLI."""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fuzzytrack.robot import protocol as P
from fuzzytrack.robot.backends.gpsim import GpsimFirmware
from fuzzytrack.robot.backends.host import HostFirmware
from fuzzytrack.robot.link import SerialLink
from fuzzytrack.robot.virtual import VirtualRobot
from tests.fuzzytrack.helpers import VECTOR_IDLE_S, VECTORS, RxVector, load_vectors

#: The installed console script, as users run it.
FUZZYTRACK = str(Path(sys.executable).parent / "fuzzytrack")


def _vectors() -> list[RxVector]:
    if not VECTORS.is_file():
        pytest.skip("firmware/protocol/vectors.txt is not written yet")
    return load_vectors(VECTORS)[1]


def test_host_firmware_answers_every_rx_vector(host_firmware: HostFirmware) -> None:
    """The ctypes binding delivers the bytes and reads the replies the vectors expect."""
    for v in _vectors():
        host_firmware.reset()
        for i, segment in enumerate(v.segments):
            if i:
                host_firmware.advance_ticks(round(VECTOR_IDLE_S * host_firmware.tick_hz))
            host_firmware.rx(segment)
        assert host_firmware.tx_read() == v.tx, f"vectors.txt:{v.line}: {v.rx.hex(' ')}"


def test_every_rx_vector_through_the_pty(host_firmware: HostFirmware) -> None:
    """Byte for byte through a real pty opened by pyserial, as the tracking loop sees it."""
    import serial

    with VirtualRobot(host_firmware) as robot:
        port = serial.serial_for_url(robot.path, baudrate=9600, timeout=0.5)
        try:
            for v in _vectors():
                time.sleep(0.02)  # the robot thread has read what was written (it polls every 2 ms)
                assert robot.wait_idle(2.0)  # and the previous vector's bytes are all through
                with robot._lock:  # reset between vectors, as the vectors file requires
                    host_firmware.reset()
                port.reset_input_buffer()
                for i, segment in enumerate(v.segments):
                    if i:
                        port.flush()
                        time.sleep(3 * VECTOR_IDLE_S)  # at least the vector's idle time
                    port.write(segment)
                got = port.read(len(v.tx)) if v.tx else b""
                time.sleep(0.005)
                got += port.read(port.in_waiting)
                assert got == v.tx, f"vectors.txt:{v.line}"
        finally:
            port.close()


def test_host_firmware_moves_the_motors_and_its_watchdog_stops_them(host_firmware: HostFirmware) -> None:
    hz = host_firmware.tick_hz
    host_firmware.rx(P.encode_legacy("F"))
    host_firmware.tx_read()
    host_firmware.advance_ticks(hz // 5)  # 200 ms forward, below the 500 ms watchdog
    moving = host_firmware.motors()
    assert moving.position_steps[0] > 0 and moving.position_steps[0] == moving.position_steps[1]
    assert moving.rate_q[0] > 0
    host_firmware.advance_ticks(hz)  # 1 s with no byte: PROTOCOL.md's watchdog stops both motors
    assert host_firmware.motors().rate_q == (0, 0)
    host_firmware.rx(P.encode_legacy("S"))
    reply = P.StatusReply.decode(host_firmware.tx_read())
    assert reply.watchdog_stopped and reply.left_rate_q == 0


def test_link_over_host_virtual_robot(host_firmware: HostFirmware) -> None:
    with VirtualRobot(host_firmware) as robot, SerialLink(robot.path, stderr=None) as link:
        for i in range(100):
            assert link.exchange(P.encode_rates(i, 0.5, -0.5), timeout_s=0.5) is not None
        assert link.counters.acked == 100
        time.sleep(0.3)  # wall-clock ticks: the steppers ramp up and step (watchdog at 500 ms)
        assert robot.motors().position_steps[0] > 0 > robot.motors().position_steps[1]


class _SlowerThanRealTime:
    """The host build, computing at half real time: each simulated second costs two of wall time.

    It stands for gpsim on a loaded machine (0.2-0.8x real time measured on 2 cores), with a
    speed that does not depend on the load: the cost is a sleep, not work.
    """

    name = "slow-host"

    def __init__(self, fw: HostFirmware, speed: float = 0.5) -> None:
        self.fw = fw
        self.tick_hz = fw.tick_hz
        self.speed = speed
        self.steps: list[int] = []

    def advance_ticks(self, ticks: int) -> None:
        self.steps.append(ticks)
        time.sleep(ticks / self.tick_hz / self.speed)
        self.fw.advance_ticks(ticks)

    def __getattr__(self, name: str) -> object:  # rx, tx_read, reset, motors, positions, close
        return getattr(self.fw, name)


def test_a_back_end_slower_than_real_time_answers_every_message_in_bounded_steps(
    host_firmware: HostFirmware,
) -> None:
    """Each pass advances at most max_lag_s; the rest slips, so replies stay prompt.

    Before the limit the firmware's clock chased the wall clock: each step covered the wall
    time the previous one took, so at half speed the steps doubled (2 ms, 4 ms, ... 1 s within
    a second of serving) and the host's messages waited behind them, lost.
    """
    slow = _SlowerThanRealTime(host_firmware)
    with VirtualRobot(slow, max_lag_s=0.02) as robot, SerialLink(robot.path, stderr=None) as link:
        for _ in range(25):  # 1 s of a 24 fps camera
            link.exchange(P.encode_legacy("F"), timeout_s=0.04)
        link.drain(link.ack_timeout_s)
        assert link.counters.sent == link.counters.acked == 25
        assert link.counters.lost == 0 and link.counters.unmatched == 0
        assert robot.slipped_s > 0.25  # at half speed about half the wall time is given up
    assert max(slow.steps) <= round(0.02 * slow.tick_hz)
    with pytest.raises(ValueError, match="max_lag_s must be positive"):
        VirtualRobot(host_firmware, max_lag_s=0.0)


def _cli(*args: str, env: dict[str, str] | None = None) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [FUZZYTRACK, "virtual-robot", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, **(env or {})},
    )


def _read_path(proc: subprocess.Popen[str], timeout_s: float = 60.0) -> str:
    assert proc.stdout is not None
    ready, _, _ = select.select([proc.stdout], [], [], timeout_s)
    assert ready, "virtual-robot printed no path"
    return proc.stdout.readline().strip()


def test_cli_virtual_robot_prints_path_answers_and_stops(host_lib: Path, tmp_path: Path) -> None:
    link_path = tmp_path / "robot"
    proc = _cli("--link", str(link_path))
    try:
        path = _read_path(proc)
        assert path == str(link_path) and Path(os.path.realpath(path)).name.isdigit()
        with SerialLink(path, stderr=None) as link:
            reply = link.exchange(P.encode_legacy("L"), timeout_s=2.0)
            assert reply is not None and (reply.left_rate_q, reply.right_rate_q) == (-51, 51)
    finally:
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    assert "stopped" in err and not link_path.exists()


def test_cli_gpsim_without_toolchain_says_how_to_install(tmp_path: Path) -> None:
    # A PATH without gpsim and an empty toolchain prefix: the back end is unavailable.
    env = {"PATH": str(Path(sys.executable).parent), "FUZZYTRACK_PIC_PREFIX": str(tmp_path)}
    proc = _cli("--gpsim", env=env)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 1
    assert "bash firmware/toolchain/install.sh" in err and len(err.strip().splitlines()) == 1
    assert out == ""


@pytest.mark.toolchain
def test_gpsim_runs_the_real_hex_over_the_pty(pic_hex: Path) -> None:
    """The SDCC-built PIC16F877A hex in gpsim answers the shared vectors' legacy and crisp cases."""
    vectors = [
        v
        for v in _vectors()
        if v.tx and len(v.segments) == 1 and len(v.rx) in (1, P.MEASUREMENT_LEN, P.RATE_LEN)
    ][:12]
    fw = GpsimFirmware(hex_path=pic_hex)
    try:
        with VirtualRobot(fw) as robot, SerialLink(robot.path, stderr=None) as link:
            for v in vectors:
                reply = link.exchange(v.rx, timeout_s=1.0)
                assert reply is not None, f"vectors.txt:{v.line}: no reply from gpsim"
                expected = P.StatusReply.decode(v.tx[:9])
                # Counters and watchdog flag carry over between vectors here (no reset):
                # compare what the vector fixes about this one message.
                assert (reply.seq, reply.command, reply.left_rate_q, reply.right_rate_q) == (
                    expected.seq,
                    expected.command,
                    expected.left_rate_q,
                    expected.right_rate_q,
                ), f"vectors.txt:{v.line}"
            assert link.counters.acked == len(vectors) and link.counters.corrupt == 0
    finally:
        fw.close()


def _children(pid: int) -> list[int]:
    out: list[int] = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            out += [int(c) for c in (task / "children").read_text().split()]
        except OSError:
            pass
    return out


@pytest.mark.toolchain
def test_gpsim_dies_with_a_killed_virtual_robot_and_leftovers_are_cleaned(
    pic_hex: Path, tmp_path: Path
) -> None:
    """``kill -9`` of ``virtual-robot --gpsim``: gpsim goes too; the next start removes the stale
    temporary folder and replaces the dangling --link symlink (issue 16 item 17)."""
    import tempfile

    repo = Path(__file__).resolve().parents[3]
    link_path = tmp_path / "robot"

    def start() -> subprocess.Popen[str]:
        command = [sys.executable, "-m", "fuzzytrack", "virtual-robot", "--gpsim", "--hex", str(pic_hex)]
        return subprocess.Popen(
            [*command, "--link", str(link_path)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=repo,
        )

    proc = start()
    try:
        assert _read_path(proc, 120) == str(link_path)
        gpsim = [c for c in _children(proc.pid) if "gpsim" in Path(f"/proc/{c}/cmdline").read_text()]
        assert len(gpsim) == 1, _children(proc.pid)
        folders = [
            f
            for f in Path(tempfile.gettempdir()).glob("fuzzytrack_gpsim_*")
            if (f / "owner.pid").is_file() and (f / "owner.pid").read_text().strip() == str(proc.pid)
        ]
        assert len(folders) == 1
        proc.send_signal(signal.SIGKILL)
        proc.communicate(timeout=10)  # reaps it and closes the pipes
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=10)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and Path(f"/proc/{gpsim[0]}").exists():
        status = Path(f"/proc/{gpsim[0]}/status").read_text() if Path(f"/proc/{gpsim[0]}").exists() else ""
        if "zombie" in status:
            break
        time.sleep(0.05)
    alive = Path(f"/proc/{gpsim[0]}/status")
    assert not alive.exists() or "zombie" in alive.read_text(), "gpsim outlived its killed parent"
    assert link_path.is_symlink() and folders[0].is_dir()  # what a kill -9 leaves behind
    again = start()
    try:
        assert _read_path(again, 120) == str(link_path)
        assert not folders[0].exists()  # the stale folder is gone
        assert Path(os.path.realpath(link_path)).exists()  # the link leads to the new pty
        with SerialLink(str(link_path), stderr=None, ack_timeout_s=2.0) as link:
            assert link.identity is not None and link.identity.firmware == "fuzzytrack-pic16f877a"
    finally:
        again.send_signal(signal.SIGTERM)
        again.communicate(timeout=60)


@pytest.mark.toolchain
def test_framed_only_pic_build_ignores_the_papers_bytes(pic_toolchain: Path) -> None:
    """``FRAMED_ONLY=1`` on the real hex in gpsim: identifies as built framed-only, a legacy
    F is ignored, a command frame works (issue 16 item 2)."""
    from fuzzytrack.pic.build import build

    hex_path = build("16f877a", framed_only=True).hex_path
    assert hex_path.parent.name == "16f877a-framed"
    fw = GpsimFirmware(hex_path=hex_path)
    try:
        with VirtualRobot(fw) as robot, SerialLink(robot.path, stderr=None, ack_timeout_s=2.0) as link:
            assert link.identity is not None and link.identity.firmware == "fuzzytrack-pic16f877a"
            assert link.identity.mode == 0x03  # framed-only now, and built so
            time.sleep(0.05)
            assert link.exchange(P.encode_legacy("F"), timeout_s=0.5) is None
            reply = link.exchange(P.encode_command(1, "F"), timeout_s=2.0)
            assert reply is not None and reply.command == "F" and not reply.legacy
    finally:
        fw.close()
