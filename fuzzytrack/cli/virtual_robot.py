"""``fuzzytrack virtual-robot``: a pty that answers as the PIC firmware does."""

from __future__ import annotations

import argparse
from typing import Any

from fuzzytrack.cli._options import positive_float


def register(sub: Any) -> None:
    """Add the ``virtual-robot`` subcommand."""
    p = sub.add_parser(
        "virtual-robot",
        help="open a pty that answers as the robot's PIC firmware does (prints its path)",
        description=(
            "Open a pseudo-terminal, print its path on stdout, and answer the serial protocol "
            "(firmware/PROTOCOL.md) as the PIC does, until Ctrl-C or SIGTERM. Default back end: "
            "the firmware's portable logic built for the host (libfwhost.so, built with "
            "`make -C firmware host-lib` when missing); --gpsim runs the real hex in gpsim."
        ),
    )
    p.add_argument("--gpsim", action="store_true", help="run the real PIC hex in gpsim (needs the toolchain)")
    p.add_argument("--chip", default="pic16f877a", help="PIC for --gpsim (default pic16f877a)")
    p.add_argument("--hex", metavar="FILE", help="firmware hex for --gpsim (default: build it)")
    p.add_argument(
        "--lib", metavar="FILE", help="host firmware library (default firmware/build/host/libfwhost.so)"
    )
    p.add_argument("--link", metavar="PATH", help="also make a symlink PATH to the pty device")
    p.add_argument(
        "--duration",
        type=positive_float,
        metavar="S",
        help="stop after S seconds (default: run until interrupted)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Handle ``fuzzytrack virtual-robot``."""
    import signal
    import sys
    import time

    from fuzzytrack.cli import CliError
    from fuzzytrack.robot.backends import FirmwareBackend
    from fuzzytrack.robot.backends.host import HostFirmware
    from fuzzytrack.robot.virtual import VirtualRobot

    backend: FirmwareBackend
    if args.gpsim:
        from fuzzytrack.robot.backends.gpsim import GpsimFirmware

        # ToolchainError is an OSError: one line naming the install command, exit 1.
        backend = GpsimFirmware(chip=args.chip, hex_path=args.hex)
    else:
        backend = HostFirmware(args.lib)

    def on_term(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, on_term)
    robot = VirtualRobot(backend, link_path=args.link)
    try:
        path = robot.start()
        print(path, flush=True)
        print(
            f"fuzzytrack virtual-robot: {backend.name} firmware on {robot.device}"
            + (f" (link {args.link})" if args.link else "")
            + "; Ctrl-C to stop",
            file=sys.stderr,
            flush=True,
        )
        deadline = time.monotonic() + args.duration if args.duration is not None else None
        while deadline is None or time.monotonic() < deadline:
            time.sleep(0.2)
            if robot.error is not None:
                raise CliError(f"virtual robot failed: {robot.error}")
    except KeyboardInterrupt:
        pass
    finally:
        robot.stop()
        backend.close()
    print(
        f"fuzzytrack virtual-robot: stopped ({robot.rx_bytes} bytes received, {robot.tx_bytes} sent)",
        file=sys.stderr,
    )
    return 0
