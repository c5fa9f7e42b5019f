"""``fuzzytrack track``: the real-time loop camera/video -> detector -> controller -> PIC."""

from __future__ import annotations

import argparse
from typing import Any

from fuzzytrack.cli._options import (
    DETECTOR_CHOICES,
    RULES_HELP,
    add_engine_option,
    nonnegative_float,
    positive_float,
    positive_int,
)
from fuzzytrack.robot.controllers import CONTROLLER_NAMES


def register(sub: Any) -> None:
    """Add the ``track`` subcommand."""
    p = sub.add_parser(
        "track",
        help="run the tracking loop: frames -> detector -> controller -> serial -> PIC, logged",
        description=(
            "Run the real-time loop on a camera or a video and drive the robot over a serial port. "
            "Crisp sends the paper's command letters inside CRC'd command frames (--legacy: the "
            "paper's bare bytes), fuzzy sends rate frames; --on-chip sends measurement frames and "
            "lets the PIC decide. Ctrl-C, SIGTERM, SIGHUP or the end of the source stops the motors, "
            "closes the log and prints a summary. Exits 1 when the robot never acknowledged, was "
            "lost for most of the run or did not confirm the stop."
        ),
    )
    p.add_argument("--source", required=True, metavar="0|FILE", help="camera index, video, image or folder")
    p.add_argument(
        "--port",
        required=True,
        metavar="PORT",
        help="pyserial URL or device (/dev/ttyUSB0, a pty path, loop://); "
        "'virtual' starts the host virtual robot in-process; 'none' runs without a robot",
    )
    p.add_argument("--controller", choices=CONTROLLER_NAMES, default="crisp")
    p.add_argument("--rules", metavar="RULES", help=f"{RULES_HELP}, for --controller fuzzy or fuzzy-fixed")
    add_engine_option(p)
    p.add_argument("--on-chip", action="store_true", help="send measurement frames; the PIC decides")
    p.add_argument(
        "--legacy",
        action="store_true",
        help="crisp: send the paper's single command bytes (no check) instead of command frames",
    )
    p.add_argument(
        "--framed-only",
        action="store_true",
        help="ask the robot to ignore the paper's single bytes from now until its reset",
    )
    p.add_argument(
        "--expect-tables",
        metavar="FILE",
        help="fuzzy_tables.c the robot must run (checked against its identify reply; default: any, "
        "then the same after a reconnection)",
    )
    p.add_argument("--log", required=True, metavar="FILE", help="run log to write (JSON Lines)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --log file")
    p.add_argument("--display", action="store_true", help="show the frames with the detection (needs a GUI)")
    p.add_argument(
        "--detector",
        choices=DETECTOR_CHOICES,
        default="paper",
        help="ball detector (vision.make_detector; default: the paper's pipeline)",
    )
    p.add_argument(
        "--ball-model", metavar="JSON", help="ball model from `fuzzytrack vision-fit` (default: shipped)"
    )
    p.add_argument(
        "--frame-period-ms",
        type=positive_float,
        default=1000 / 30,
        metavar="MS",
        help="camera frame period; bounds each wait for the robot's reply (default 33.3)",
    )
    p.add_argument(
        "--ack-wait-ms",
        type=nonnegative_float,
        metavar="MS",
        help="longest wait for each status reply within its frame (default: the frame period; "
        "0: do not wait, match each reply on the next frame)",
    )
    p.add_argument(
        "--ack-timeout-ms",
        type=positive_float,
        metavar="MS",
        help="a message with no status reply after this long counts as lost (a later reply still "
        "counts, as late); default from the baud rate and frame sizes (320 ms at 9600 baud)",
    )
    p.add_argument("--max-frames", type=positive_int, metavar="N", help="stop after N frames")
    p.add_argument(
        "--realtime",
        action="store_true",
        help="play a video at its own frame rate (default: as fast as possible)",
    )
    p.add_argument("--baud", type=positive_int, default=9600, help="serial baud rate (default 9600)")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(func=run)


def _make_detector(name: str, ball_model: str | None) -> Any:
    from vision import make_detector

    return make_detector(name, ball_model=ball_model)


def _opencv_display() -> Any:
    import cv2

    from fuzzytrack.cli import CliError

    try:
        cv2.namedWindow("fuzzytrack", cv2.WINDOW_AUTOSIZE)
    except cv2.error as exc:
        raise CliError(
            "--display needs OpenCV with GUI support (pip install opencv-python) and a display: "
            + str(exc).strip().splitlines()[-1]
        ) from None

    def show(frame: Any, detection: Any, decision: Any) -> bool:
        img = frame.image.copy()
        if detection.bbox is not None:
            b = detection.bbox
            cv2.rectangle(img, (b.x, b.y), (b.x + b.w, b.y + b.h), (0, 0, 255), 2)
        label = f"{decision.command or '-'} L{decision.left_rate:+.2f} R{decision.right_rate:+.2f}"
        cv2.putText(img, label, (10, 25), cv2.FONT_HERSHEY_SIMPLEX, 0.8, (0, 255, 255), 2)
        cv2.imshow("fuzzytrack", img)
        return (cv2.waitKey(1) & 0xFF) not in (ord("q"), 27)

    return show


def run(args: argparse.Namespace) -> int:
    """Handle ``fuzzytrack track``."""
    import json
    import sys
    from pathlib import Path

    from fuzzy.decision import CommandRates
    from fuzzytrack.cli import CliError
    from fuzzytrack.robot.backends.host import HostFirmware
    from fuzzytrack.robot.controllers import controller_spec, make_controller, with_engine
    from fuzzytrack.robot.link import SerialLink
    from fuzzytrack.robot.track import default_mode, run_track
    from fuzzytrack.robot.virtual import VirtualRobot
    from vision.sources import open_source

    try:
        args.controller = with_engine(args.controller, args.engine)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    if args.rules is not None and not controller_spec(args.controller).uses_rules:
        raise CliError(
            f"--rules applies only to controllers built from rules, not --controller {args.controller}",
            code=2,
        )
    if args.on_chip and args.port == "none":
        raise CliError("--on-chip needs a robot: the PIC decides, so --port none cannot run it", code=2)
    if args.legacy and args.on_chip:
        raise CliError("--legacy applies only without --on-chip (a crisp host controller)")
    _check_log_path(args)
    expected_hash = None
    if args.expect_tables is not None:
        from fuzzytrack.robot.protocol import tables_hash

        expected_hash = tables_hash(args.expect_tables)
    controller = make_controller(args.controller, rules=args.rules)
    if args.legacy and controller.kind != "letters":
        raise CliError(f"--legacy sends command letters: --controller {args.controller} decides wheel rates")
    rule_file = args.rules if args.rules is not None else getattr(controller, "rule_file", None)
    if rule_file is None and controller_spec(args.controller).packaged_rules:
        from fuzzy import default_rules_path

        rule_file = default_rules_path()  # the log names the packaged rule base and its sha256
    detector = _make_detector(args.detector, args.ball_model)
    source = open_source(args.source)
    display = _opencv_display() if args.display else None
    # The chip's letter rates are the shipped CommandRates (firmware/src, checked by the protocol tests).
    chip_rates = getattr(controller, "rates", CommandRates()) == CommandRates()
    if args.on_chip and controller.kind == "letters" and not chip_rates:
        raise CliError(
            f"--on-chip runs the chip's own crisp rule and letter rates: --controller {args.controller} "
            "has other rates (leave out --on-chip to send them as rate frames)"
        )
    try:
        mode = default_mode(
            controller.kind, on_chip=args.on_chip, legacy=args.legacy, chip_letter_rates=chip_rates
        )
    except ValueError as exc:
        raise CliError(f"--legacy: {exc}") from None
    Path(args.log).parent.mkdir(parents=True, exist_ok=True)

    robot: VirtualRobot | None = None
    link: SerialLink | None = None
    port = args.port
    try:
        if port == "virtual":
            firmware = HostFirmware()
            robot = VirtualRobot(firmware)
            port = robot.start()
            print(f"fuzzytrack track: virtual robot (host firmware) on {port}", file=sys.stderr)
            if args.on_chip and args.controller == "fuzzy" and firmware.fis_kind != "tables":
                print(
                    f"fuzzytrack track: warning: {firmware.path} links the fis_eval test double "
                    "(generate firmware/generated/fuzzy_tables.c and run make -C firmware host-lib)",
                    file=sys.stderr,
                )
        if port != "none":
            link = SerialLink(
                port,
                baudrate=args.baud,
                write_timeout_s=args.frame_period_ms / 1000,
                ack_timeout_s=args.ack_timeout_ms / 1000 if args.ack_timeout_ms is not None else None,
                expected_tables_hash=expected_hash,
                framed_only=args.framed_only,
            )
        summary = run_track(
            source,
            detector=detector,
            controller=controller,
            link=link,
            log_path=args.log,
            mode=mode,
            source_name=source.name,
            frame_period_s=args.frame_period_ms / 1000,
            ack_wait_s=args.ack_wait_ms / 1000 if args.ack_wait_ms is not None else None,
            rule_file=rule_file,
            header_extra={"virtual_robot": robot is not None},
            display=display,
            max_frames=args.max_frames,
            realtime=args.realtime,
        )
    finally:
        if link is not None:
            link.close()
        if robot is not None:
            robot.stop()
        source.close()
    if args.json:
        print(json.dumps({**summary.to_dict(), "wrote": [str(args.log)]}))
    else:
        print(summary.format())
        print(f"wrote {args.log}")
    if summary.failed:
        raise CliError(f"stopped early: {summary.stop_reason}")
    problem = summary.problem()
    if problem is not None:
        raise CliError(problem)
    return 0


def _check_log_path(args: argparse.Namespace) -> None:
    """Refuse a ``--log`` that is one of the inputs, or that exists without ``--overwrite``."""
    import os
    from pathlib import Path

    from fuzzytrack.cli import CliError

    log = Path(args.log)
    inputs = {
        "--source": args.source,
        "--rules": args.rules,
        "--ball-model": args.ball_model,
        "--expect-tables": args.expect_tables,
    }
    for option, value in inputs.items():
        if value is None:
            continue
        other = Path(value)
        same = log.resolve() == other.resolve()
        if not same and log.exists() and other.exists():
            same = os.path.samefile(log, other)
        if same:
            raise CliError(f"--log {args.log} is the {option} input: choose another run log file")
    if log.exists() and not args.overwrite:
        raise CliError(f"--log {args.log} exists: pass --overwrite to replace it, or choose another file")
