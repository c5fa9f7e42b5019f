"""The ``fuzzytrack`` command line.

Each subcommand lives in its own module under :mod:`fuzzytrack.cli` and exposes
``register(subparsers)``; the module imports only :mod:`argparse` at the top and
loads numpy, OpenCV, scikit-fuzzy and the rest inside its handler, so that
``fuzzytrack --help`` and ``fuzzytrack decide`` start fast.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import warnings
from collections.abc import Sequence
from typing import Any, NoReturn

__all__ = ["QUIET_OPENCV_ENV", "CliError", "describe_error", "main", "quiet_opencv"]

#: Subcommand modules of :mod:`fuzzytrack.cli`, in the order ``--help`` lists them.
COMMAND_MODULES: tuple[str, ...] = (
    "decide",
    "rules",
    "eval",
    "track",
    "virtual_robot",
    "compare",
    "demo",
    "describe",
    "experiment",
    "tune",
    "codegen",
    "firmware",
    "detect",
    "vision_eval",
    "vision_fit",
    "notebooks",
    "log",
)


class CliError(Exception):
    """A user-facing error: printed as one line, exit code 1 (or ``code``)."""

    def __init__(self, message: str, code: int = 1) -> None:
        super().__init__(message)
        self.code = code


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line on stderr and exit code 2.

    Its ``--help`` shows each option's default, and the command's example
    (:data:`fuzzytrack.cli._examples.EXAMPLES`) as the epilog.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        from fuzzytrack.cli._examples import EXAMPLES
        from fuzzytrack.cli._options import HelpFormatter

        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)
        command = self.prog.removeprefix("fuzzytrack").strip()
        if self.epilog is None and command in EXAMPLES:
            lines = EXAMPLES[command]
            self.epilog = "example:\n" + "\n".join(f"  {line}" for line in lines)

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def _version() -> str:
    from fuzzy.version import fuzzytrack_version

    return fuzzytrack_version()


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every registered subcommand."""
    parser = OneLineParser(
        prog="fuzzytrack",
        description="Fuzzy-logic control toolkit for the vision-guided ball-following robot.",
    )
    parser.add_argument("--version", action="version", version=f"fuzzytrack {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)
    sub.required = True
    for name in COMMAND_MODULES:
        module = importlib.import_module(f"fuzzytrack.cli.{name}")
        module.register(sub)
    return parser


def _note_printer(command: str, fallback: Any) -> Any:
    """``warnings.showwarning`` printing warnings of a ``one_line`` category as one line."""

    def show(message: Any, category: Any, *args: Any, **kwargs: Any) -> None:
        if getattr(category, "one_line", False):
            print(f"fuzzytrack {command}: warning: {message}", file=sys.stderr)
        else:
            fallback(message, category, *args, **kwargs)

    return show


#: Environment variables that quieten OpenCV's own logging (``[ WARN:0@...]`` lines from
#: its video back ends, FFmpeg's ``moov atom not found``): fuzzytrack reports those failures
#: itself in one line.  ``FUZZYTRACK_DEBUG`` set (to anything) keeps OpenCV's output.
QUIET_OPENCV_ENV: dict[str, str] = {"OPENCV_LOG_LEVEL": "OFF", "OPENCV_FFMPEG_LOGLEVEL": "-8"}


def quiet_opencv() -> None:
    """Silence OpenCV's log lines unless ``FUZZYTRACK_DEBUG`` is set (before cv2 is imported).

    Read by OpenCV when it loads; values the user set are kept.
    """
    if os.environ.get("FUZZYTRACK_DEBUG"):
        return
    for key, value in QUIET_OPENCV_ENV.items():
        os.environ.setdefault(key, value)
    cv2 = sys.modules.get("cv2")
    logging = getattr(getattr(cv2, "utils", None), "logging", None)
    if logging is not None:  # already loaded (a caller imported vision first)
        logging.setLogLevel(logging.LOG_LEVEL_SILENT)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the process exit code."""
    quiet_opencv()
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _note_printer(args.command, warnings.showwarning)
            code: int = args.func(args)
    except CliError as exc:
        print(f"fuzzytrack {args.command}: error: {exc}", file=sys.stderr)
        return exc.code
    except KeyboardInterrupt:
        print(f"fuzzytrack {args.command}: interrupted", file=sys.stderr)
        return 130
    except (ValueError, OSError, MemoryError, RecursionError) as exc:
        if os.environ.get("FUZZYTRACK_DEBUG"):
            raise
        print(f"fuzzytrack {args.command}: error: {describe_error(exc)}", file=sys.stderr)
        return 1
    return code


def describe_error(exc: BaseException) -> str:
    """One line for a user-facing error: ``PATH: reason`` for OS errors, never ``[Errno N]``.

    Parameters
    ----------
    exc : BaseException
        The error a command raised.
    """
    if isinstance(exc, OSError) and exc.strerror and not isinstance(exc.args[0], str):
        names = [str(f) for f in (exc.filename, exc.filename2) if f is not None]
        return f"{' -> '.join(names)}: {exc.strerror}" if names else exc.strerror
    if isinstance(exc, MemoryError):
        return "out of memory (the input asks for more than this machine has)"
    if isinstance(exc, RecursionError):
        return "input nested too deeply"
    text = str(exc).replace("\n", " ").strip()
    return text or type(exc).__name__
