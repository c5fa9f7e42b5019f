"""The tracking loop end to end: video -> detector -> controller -> pty -> firmware, and its faults."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import warnings
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import pytest

from fuzzytrack.cli import main
from fuzzytrack.pic.toolchain import FIRMWARE_DIR
from fuzzytrack.robot import protocol as P
from fuzzytrack.robot.backends.gpsim import GpsimFirmware
from fuzzytrack.robot.backends.host import HostFirmware
from fuzzytrack.robot.controllers import make_controller
from fuzzytrack.robot.link import SerialLink
from fuzzytrack.robot.track import TrackSummary, run_track
from fuzzytrack.robot.virtual import VirtualRobot
from fuzzytrack.runlog import FrameRecord, TruncatedRunLogWarning, read_runlog
from tests.fuzzytrack.chipmodel import crisp_q
from tests.fuzzytrack.helpers import SyntheticFrame, ball_image, synthetic_frames
from tests.tolerances import GPSIM_TRACK_ACK_TIMEOUT_S
from vision import PaperDetector, open_source

VIDEO = "data/video/green-ball-640x480.mp4"
#: /work/shared/README.md: the video has 1004 frames.
VIDEO_FRAMES = 1004
FUZZYTRACK = str(Path(sys.executable).parent / "fuzzytrack")


def _controller(name: str) -> object:
    try:
        return make_controller(name)
    except ModuleNotFoundError as exc:
        pytest.skip(f"the {name} controller is not in this checkout yet ({exc})")


@pytest.mark.slow
@pytest.mark.parametrize(
    ("controller", "extra", "mode"),
    [
        ("crisp", [], "command"),
        ("crisp", ["--legacy"], "legacy"),
        ("fuzzy", [], "rates"),
        ("crisp", ["--on-chip"], "on-chip"),
        ("fuzzy", ["--on-chip"], "on-chip"),
    ],
)
def test_track_whole_video_against_virtual_robot(
    shared: Path,
    host_lib: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    controller: str,
    extra: list[str],
    mode: str,
) -> None:
    """Every frame of the shared video logged and every message acknowledged (issue 7 target)."""
    _controller(controller)
    log = tmp_path / "run.jsonl"
    args = ["track", "--source", str(shared / VIDEO), "--port", "virtual", "--controller", controller]
    code = main([*args, *extra, "--log", str(log), "--json"])
    out = capsys.readouterr().out
    assert code == 0, out
    summary = json.loads(out.strip().splitlines()[-1])
    run = read_runlog(log)
    assert run.header.mode == mode and run.header.frame_width == 640 and run.header.frame_height == 480
    assert str(run.header.extra["robot"]).startswith("fuzzytrack-host, protocol 2, tables ")
    assert [r.frame_index for r in run.records] == list(range(VIDEO_FRAMES))
    # A reply normally arrives within its own frame (the emulated 9600-baud line takes 10-17 ms
    # of the 33 ms wait); on a loaded machine some come after the frame's wait and are matched
    # on a later frame: still acknowledged, never lost (checked below). How many is timing,
    # not behaviour, so it is not bounded here beyond leaving frames for the per-frame checks.
    own_frames = sum(bool(r.link and r.link.acked_this_frame) for r in run.records)
    assert own_frames > VIDEO_FRAMES // 2
    assert summary["frames"] == VIDEO_FRAMES and summary["stop_reason"] == "end of source"
    # One message per frame plus the final stop, every one acknowledged.
    assert summary["commands_sent"] == VIDEO_FRAMES + 1 == summary["acked"]
    assert summary["lost"] == summary["corrupt"] == summary["unsent"] == summary["link_errors"] == 0
    assert summary["motors_stopped"] is True
    assert 0 < summary["detections"] < VIDEO_FRAMES  # the video has ball-free stretches
    assert run.events[-1].event == "stop"
    # A frame's chip_* fields are its own reply's when it was acknowledged within the frame.
    own = [r for r in run.records if r.link and r.link.acked_this_frame]
    if mode in ("legacy", "command"):
        # The chip applied exactly the host's command letter.
        assert all(r.link and r.link.chip_command == r.command for r in own)
    if mode == "rates":
        for r in own:
            assert r.link is not None
            expected = (P.quantise_rate(r.left_rate), P.quantise_rate(r.right_rate))
            assert (r.link.chip_left_rate_q, r.link.chip_right_rate_q) == expected, r.frame_index
    if mode == "on-chip" and controller == "fuzzy":
        _check_fis_on_chip(own)
    if mode == "on-chip" and controller == "crisp":
        # The chip's crisp rule in codes (PROTOCOL.md) on the quantised measurement.
        for r in own:
            assert r.link is not None
            if not r.found:
                expected = "P"
            else:
                assert r.x_offset_px is not None and r.box_size_px is not None
                expected = crisp_q(P.quantise_x_offset(r.x_offset_px), P.quantise_box_size(r.box_size_px))
            assert r.link.chip_command == expected, r.frame_index


def _check_fis_on_chip(records: list[FrameRecord]) -> None:
    """The chip's fis_eval, reached through the protocol, is bit-exact with codegen's model."""
    kind = (FIRMWARE_DIR / "build" / "host" / "libfwhost.fis").read_text().strip()
    if kind != "tables":
        pytest.skip("libfwhost.so links the fis_eval test double (no firmware/generated/fuzzy_tables.c)")
    from codegen.controller import FixedPointController

    model = FixedPointController.from_rules()
    for r in records:
        assert r.link is not None
        d = model.decide(r.x_offset_px or 0.0, r.box_size_px or 0.0, r.found)
        expected = (P.quantise_rate(d.left_rate), P.quantise_rate(d.right_rate))
        assert (r.link.chip_left_rate_q, r.link.chip_right_rate_q) == expected, r.frame_index
        assert r.link.chip_command == ("P" if not r.found else None), r.frame_index


@pytest.mark.slow
@pytest.mark.toolchain
def test_track_against_gpsim_for_a_short_stretch(shared: Path, pic_hex: Path, tmp_path: Path) -> None:
    """The real hex in gpsim, at 9600 baud in simulated time, answers each of 48 frames at 24 fps.

    gpsim runs below real time on a loaded machine, so a reply may come frames late: every
    message must be acknowledged (matched by its key, within a generous timeout), none lost,
    and the stop sent once and confirmed.
    """
    fw = GpsimFirmware(hex_path=pic_hex)
    source = open_source(shared / VIDEO)
    try:
        with (
            VirtualRobot(fw) as robot,
            SerialLink(robot.path, stderr=None, ack_timeout_s=GPSIM_TRACK_ACK_TIMEOUT_S) as link,
        ):
            summary = run_track(
                source,
                detector=PaperDetector(),
                controller=make_controller("crisp"),
                link=link,
                log_path=tmp_path / "gpsim.jsonl",
                mode="legacy",
                source_name=source.name,
                frame_period_s=1 / 23.98,
                max_frames=48,
            )
    finally:
        fw.close()
    run = read_runlog(tmp_path / "gpsim.jsonl")
    assert len(run.records) == 48 == summary.frames
    assert summary.commands_sent == summary.acked == 49 and summary.link_errors == 0
    assert summary.motors_stopped
    commands = [r.command for r in run.records]
    for i, r in enumerate(run.records):
        assert r.link is not None
        # The latest reply: this frame's own when it came within the frame, else an earlier
        # frame's (still on its way, or late) or none yet.
        if r.link.acked_this_frame:
            assert r.link.chip_command == r.command, i
        else:
            assert r.link.chip_command is None or r.link.chip_command in commands[:i], i


# --- faults ------------------------------------------------------------------------------------


def _run(frames: object, robot: VirtualRobot, log: Path, **kw: object) -> TrackSummary:
    with SerialLink(robot.path, backoff_initial_s=0.02, stderr=None) as link:
        return run_track(
            frames,  # type: ignore[arg-type]
            detector=PaperDetector(),
            controller=make_controller("crisp"),
            link=link,
            log_path=log,
            mode="legacy",
            source_name="synthetic",
            **kw,  # type: ignore[arg-type]
        )


def test_pty_closed_and_reopened_mid_run(host_firmware: HostFirmware, tmp_path: Path) -> None:
    with VirtualRobot(host_firmware, link_path=tmp_path / "robot") as robot:

        def frames() -> Iterator[SyntheticFrame]:
            for f in synthetic_frames(90):
                if f.index == 30:
                    robot.close_pty()  # cable out
                if f.index == 45:
                    robot.open_pty()  # cable back in
                time.sleep(1 / 100)  # a camera's pace, so the reconnect backoff can elapse
                yield f

        summary = _run(frames(), robot, tmp_path / "gap.jsonl")
    run = read_runlog(tmp_path / "gap.jsonl")
    assert [r.frame_index for r in run.records] == list(range(90))
    connected = [r.link.connected for r in run.records if r.link]
    gap = [i for i, c in enumerate(connected) if not c]
    # The log shows the gap: from the pull (frame 30) until the backoff's next try after
    # the re-plug (frame 45; tries 20, 40, 80, 160 ms apart), then connected to the end.
    assert gap and 30 <= gap[0] and gap[-1] < 85, gap
    assert gap == list(range(gap[0], gap[-1] + 1))
    assert all(connected[:30]) and all(connected[gap[-1] + 1 :])
    kinds = [e.event for e in run.events]
    assert kinds[:2] == ["link_lost", "link_restored"] and kinds[-1] == "stop"
    lost_at = run.events[0].frame_index
    assert lost_at is not None and 30 <= lost_at <= 31
    after = run.records[gap[-1] + 1 :]
    # Every message after the reconnection is acknowledged (within its frame or, on a loaded
    # machine, on a later one).
    assert after and after[0].link is not None and after[-1].link is not None
    assert after[-1].link.acked - after[0].link.acked == after[-1].link.sent - after[0].link.sent
    assert summary.reconnects == 1 and summary.unsent > 0 and summary.motors_stopped
    assert summary.lost <= 1  # at most the message in flight when the cable came out


def test_random_garbage_on_the_line_is_counted_and_the_loop_goes_on(
    host_firmware: HostFirmware, tmp_path: Path
) -> None:
    rng = np.random.default_rng(2026)
    with VirtualRobot(host_firmware) as robot:

        def frames() -> Iterator[SyntheticFrame]:
            for f in synthetic_frames(80):
                if f.index % 10 == 5:
                    noise = rng.integers(0, 256, 24, dtype=np.uint8).tobytes()
                    robot.inject(noise)  # chip -> host noise
                    with robot._lock:  # host -> chip noise, straight into the chip's UART
                        host_firmware.rx(noise[::-1])
                yield f

        summary = _run(frames(), robot, tmp_path / "noise.jsonl")
    run = read_runlog(tmp_path / "noise.jsonl")
    assert [r.frame_index for r in run.records] == list(range(80)) and summary.frames == 80
    assert summary.link_errors > 0 and (summary.corrupt > 0 or run.records[-1].link.corrupt > 0)  # type: ignore[union-attr]
    # Noise may cost the odd message (a stray 0xA5 swallows the next legacy byte), never the run.
    acked = sum(bool(r.link and r.link.acked_this_frame) for r in run.records)
    assert acked >= 80 - 2 * 8
    assert summary.motors_stopped


def test_source_failing_stops_cleanly_with_motors_stopped(
    host_firmware: HostFirmware, tmp_path: Path
) -> None:
    with VirtualRobot(host_firmware) as robot:
        summary = _run(synthetic_frames(40, fail_at=20), robot, tmp_path / "fail.jsonl", stderr=None)
        time.sleep(0.6)  # the acceleration-limited ramp down to standstill
        motors = robot.motors()
    assert summary.stop_reason.startswith("source failed: camera 0: read failed") and summary.failed
    assert summary.frames == 20 and summary.motors_stopped is True
    assert motors.rate_q == (0, 0)
    run = read_runlog(tmp_path / "fail.jsonl")
    assert len(run.records) == 20
    assert [e.event for e in run.events] == ["source_failed", "stop"]
    last = run.records[-1].link
    assert last is not None and last.acked == 20


def test_ctrl_c_stops_motors_and_closes_log(host_firmware: HostFirmware, tmp_path: Path) -> None:
    def frames() -> Iterator[SyntheticFrame]:
        yield from synthetic_frames(12)
        raise KeyboardInterrupt

    with VirtualRobot(host_firmware) as robot:
        summary = _run(frames(), robot, tmp_path / "int.jsonl")
    assert summary.stop_reason == "interrupted" and not summary.failed and summary.motors_stopped
    assert summary.commands_sent == summary.acked == 13
    assert read_runlog(tmp_path / "int.jsonl").events[-1].detail.startswith("interrupted")


def test_no_wait_matches_each_reply_later_and_loses_none(host_firmware: HostFirmware, tmp_path: Path) -> None:
    def paced() -> Iterator[SyntheticFrame]:
        for f in synthetic_frames(40):
            time.sleep(1 / 100)  # a camera's pace: replies have time to arrive between frames
            yield f

    with VirtualRobot(host_firmware) as robot:
        summary = _run(paced(), robot, tmp_path / "nowait.jsonl", ack_wait_s=0.0)
    assert summary.acked_in_frame == 0  # nothing waited for within a frame
    assert summary.commands_sent == summary.acked == 41 and summary.lost == 0 and summary.motors_stopped
    acked = [r.link.acked for r in read_runlog(tmp_path / "nowait.jsonl").records if r.link]
    # Replies are matched on later frames as they come; how many by the last frame depends on
    # scheduling on a loaded machine, so only ask that matching happened during the run.
    assert acked == sorted(acked) and acked[-1] >= 10


def test_realtime_paces_a_recorded_source(tmp_path: Path) -> None:
    t0 = time.monotonic()
    summary = run_track(
        synthetic_frames(11, fps=50.0),
        detector=PaperDetector(),
        controller=make_controller("crisp"),
        link=None,
        log_path=tmp_path / "paced.jsonl",
        mode="legacy",
        source_name="synthetic",
        realtime=True,
    )
    # Frame 10 is stamped 0.2 s after frame 0: the run cannot end sooner.
    assert time.monotonic() - t0 >= 0.2 and summary.frames == 11
    ts = [r.t_s for r in read_runlog(tmp_path / "paced.jsonl").records]
    assert ts[-1] - ts[0] >= 0.2 - 1e-3


# --- CLI ----------------------------------------------------------------------------------------


def _image_folder(folder: Path, n: int) -> Path:
    folder.mkdir()
    for f in synthetic_frames(n):
        cv2.imwrite(str(folder / f"{f.index:04d}.png"), f.image)
    return folder


def test_cli_track_without_robot_prints_summary(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder = _image_folder(tmp_path / "frames", 8)
    log = tmp_path / "none.jsonl"
    assert main(["track", "--source", str(folder), "--port", "none", "--log", str(log)]) == 0
    out = capsys.readouterr().out
    assert "frames: 8" in out and "motors stopped: no link" in out and "mean loop time" in out
    run = read_runlog(log)
    assert len(run.records) == 8 and run.records[0].link is None and run.header.port is None


def test_cli_track_errors_are_one_line(tmp_path: Path) -> None:
    folder = _image_folder(tmp_path / "frames", 2)
    base = [FUZZYTRACK, "track", "--source", str(folder), "--log", str(tmp_path / "x.jsonl")]
    cases = [  # options that do not go together are usage errors (2), the rest failed work (1)
        (["--port", "none", "--rules", "x.fis"], "--rules applies only", 2),
        (["--port", "/dev/no-such-tty"], "/dev/no-such-tty", 1),
        (["--port", "none", "--display"], "--display needs OpenCV with GUI", 1),
    ]
    for extra, message, code in cases:
        r = subprocess.run([*base, *extra], capture_output=True, text=True, timeout=120, check=False)
        assert r.returncode == code, (extra, r.stderr)
        assert message in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    missing = subprocess.run(
        [FUZZYTRACK, "track", "--source", str(tmp_path / "nope.mp4"), "--port", "none", "--log", "x.jsonl"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert missing.returncode == 1 and "nope.mp4" in missing.stderr and "Traceback" not in missing.stderr


def test_track_process_killed_mid_run_leaves_every_completed_line(tmp_path: Path) -> None:
    """SIGKILL the real ``fuzzytrack track`` writer: the log up to the kill stays readable."""
    folder = tmp_path / "frames"
    folder.mkdir()
    img = ball_image(320, 40)
    for i in range(400):
        cv2.imwrite(str(folder / f"{i:04d}.png"), img)
    log = tmp_path / "killed.jsonl"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [FUZZYTRACK, "track", "--source", str(folder), "--port", "none", "--log", str(log)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=env,
    )
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            if log.exists() and log.read_bytes().count(b"\n") > 40:
                break
            time.sleep(0.01)
        assert proc.poll() is None, "track finished before it could be killed"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    data = log.read_bytes()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncatedRunLogWarning)
        run = read_runlog(log)
    assert len(run.records) == data.count(b"\n") - 1 - len(run.events)
    assert [r.frame_index for r in run.records] == list(range(len(run.records)))
    assert all(r.found for r in run.records)


# --- issue 16: stopping, exit status, never destroying input ---------------------------------

REPO_ROOT = Path(__file__).resolve().parents[3]


def _ball_folder(folder: Path, n: int) -> Path:
    folder.mkdir()
    img = ball_image(320, 40)
    for i in range(n):
        cv2.imwrite(str(folder / f"{i:04d}.png"), img)
    return folder


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP])
def test_sigterm_and_sighup_stop_the_motors_like_ctrl_c(tmp_path: Path, signum: int, host_lib: Path) -> None:
    """The real ``fuzzytrack track`` gets the signal mid-run: stop sent and confirmed, log closed."""
    folder = _ball_folder(tmp_path / "frames", 400)
    log = tmp_path / "signal.jsonl"
    command = [sys.executable, "-m", "fuzzytrack", "track", "--source", str(folder), "--port", "virtual"]
    proc = subprocess.Popen(
        [*command, "--log", str(log), "--realtime", "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO_ROOT,
    )
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            if log.exists() and log.read_bytes().count(b"\n") > 20:
                break
            time.sleep(0.01)
        assert proc.poll() is None, "track finished before the signal"
        proc.send_signal(signum)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    name = signal.Signals(signum).name
    summary = json.loads(out.strip().splitlines()[-1])
    assert summary["stop_reason"] == f"interrupted ({name})" and summary["motors_stopped"] is True
    run = read_runlog(log)
    assert (
        run.events[-1].event == "stop"
        and f"interrupted ({name}); motors stopped: True" in run.events[-1].detail
    )
    assert 20 <= len(run.records) < 400


def test_cli_exits_nonzero_when_the_robot_never_acknowledged(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = _image_folder(tmp_path / "frames", 6)
    code = main(["track", "--source", str(folder), "--port", "loop://", "--log", str(tmp_path / "l.jsonl")])
    err = capsys.readouterr().err
    assert code == 1 and "never acknowledged a message (0 of" in err


def test_stop_not_confirmed_and_lost_link_are_failures(host_firmware: HostFirmware, tmp_path: Path) -> None:
    from tests.fuzzytrack.chipmodel import ChipModel

    chip = ChipModel()
    with VirtualRobot(chip) as robot:

        def silent_at_the_end() -> Iterator[SyntheticFrame]:
            for f in synthetic_frames(12):
                if f.index == 10:
                    chip.answer = False  # the robot stops answering before the stop command
                yield f

        summary = _run(silent_at_the_end(), robot, tmp_path / "silent.jsonl")
    assert summary.motors_stopped is False and summary.acked > 0
    problem = summary.problem()
    assert problem is not None and "motors stopped: NOT CONFIRMED" in problem
    with VirtualRobot(host_firmware, link_path=tmp_path / "gone") as robot:

        def cable_out() -> Iterator[SyntheticFrame]:
            for f in synthetic_frames(20):
                if f.index == 3:
                    robot.close_pty()  # and it never comes back
                yield f

        summary = _run(cable_out(), robot, tmp_path / "gone.jsonl", stop_tries=1)
    problem = summary.problem()
    assert summary.frames_disconnected >= 16 and problem is not None and "down for" in problem


def test_log_that_is_an_input_or_exists_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = _image_folder(tmp_path / "frames", 3)
    video = tmp_path / "clip.png"
    cv2.imwrite(str(video), ball_image(320, 40))
    before = video.read_bytes()
    code = main(["track", "--source", str(video), "--port", "none", "--log", str(video)])
    assert code == 1 and "is the --source input" in capsys.readouterr().err
    assert video.read_bytes() == before  # not truncated
    log = tmp_path / "run.jsonl"
    log.write_text("precious\n")
    code = main(["track", "--source", str(folder), "--port", "none", "--log", str(log)])
    assert code == 1 and "exists: pass --overwrite" in capsys.readouterr().err
    assert log.read_text() == "precious\n"
    assert main(["track", "--source", str(folder), "--port", "none", "--log", str(log), "--overwrite"]) == 0
    assert len(read_runlog(log).records) == 3


def test_noise_on_the_chip_line_never_drives_the_motors(host_firmware: HostFirmware) -> None:
    """100 kB of random bytes at the line rate into the firmware: no legacy byte runs (the gap
    rule); the few frames that pass the CRC by chance are counted. Issue 16 item 2 measured 2,383
    commands on the paper's protocol."""
    rng = np.random.default_rng(16)
    noise = rng.integers(0, 256, 100_000, dtype=np.uint8).tobytes()
    host_firmware.reset()
    host_firmware.rx(P.encode_command(1, "S"))  # a running link: the noise follows a valid message
    replies = bytearray(host_firmware.tx_read()[P.REPLY_LEN :])
    byte_ticks = host_firmware.tick_hz * 10 // 9600  # one byte time at 9600 baud (5 ticks)
    for i in range(len(noise)):
        host_firmware.rx(noise[i : i + 1])
        host_firmware.advance_ticks(byte_ticks)
        if i % 1000 == 999:
            replies += host_firmware.tx_read()
    parser = P.ReplyParser()
    got = parser.feed(bytes(replies))
    legacy = [r for r in got if isinstance(r, P.StatusReply) and r.legacy]
    assert legacy == []
    assert len(got) <= 3, got  # a 1-in-65,536 chance per sync byte of a valid type and CRC
