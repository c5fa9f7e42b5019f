"""Command-line option values shared by several ``fuzzytrack`` subcommands.

Kept free of heavy imports: command modules import this at ``--help`` time
(:mod:`vision.registry` loads no detector and no OpenCV).  Also the help formatter every
subcommand uses and the ``--out`` checks run before any work.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from vision.registry import DETECTOR_NAMES as DETECTOR_CHOICES

__all__ = [
    "DETECTOR_CHOICES",
    "ENGINE_CHOICES",
    "RULES_HELP",
    "HelpFormatter",
    "add_engine_option",
    "check_out_dir",
    "check_out_file",
    "finite_float",
    "nonnegative_float",
    "positive_float",
    "positive_int",
    "prepare_run_dir",
]

#: ``--engine`` choices: :data:`fuzzy.fuzzycontroller.ENGINES` (written out: no numpy at --help).
ENGINE_CHOICES: tuple[str, ...] = ("fuzzytrack", "skfuzzy")


def add_engine_option(p: argparse.ArgumentParser) -> None:
    """``--engine``: who evaluates the fuzzy controller's rule base."""
    p.add_argument(
        "--engine",
        choices=ENGINE_CHOICES,
        default="fuzzytrack",
        help="inference engine of the fuzzy controller: fuzzytrack's, or scikit-fuzzy's own "
        "compute() (slow, a cross-check; the controller is then named fuzzy-skfuzzy in logs and reports)",
    )


#: What every rule-base argument accepts: ``fuzzy.load`` reads all of it (``FILE.py:NAME``
#: runs the Python file and converts its ControlSystem ``NAME``; see :mod:`fuzzy.io`).
RULES_HELP = (
    "rule file (.fis/.fcl/.fll) or model.py:NAME, a Python file that builds a scikit-fuzzy "
    "ControlSystem as NAME (the file is run)"
)

#: Files a run folder of ``demo`` (and ``experiment``) holds that ``--clean`` may remove:
#: the run logs and the report files.  Anything else in the folder is never touched.
RUN_DIR_OWN_FILES: tuple[str, ...] = (
    "runs/*.jsonl",
    "report.md",
    "report.html",
    "metrics.csv",
    "paths.png",
    "signals.png",
    "rates.png",
    "metrics.png",
    "describing.png",
    "replay.png",
)


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """``--help`` with each option's default (argparse's defaults formatter) and the epilog's
    line breaks kept (the examples); options without a meaningful default (None, False) show none."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        default = action.default
        if "(default" in (action.help or ""):  # the help text already says it
            return action.help
        if default is None or default is False or (isinstance(default, list) and not default):
            return action.help
        return super()._get_help_string(action)


def check_out_file(path: str | Path) -> Path:
    """Refuse an output file path before any work: not a folder, its folder writable.

    The folder is created when missing.  Raises ValueError with one line naming the path.
    """
    p = Path(path)
    if p.is_dir():
        raise ValueError(f"{p}: is a folder; expected a file name")
    parent = p.parent if str(p.parent) else Path(".")
    _check_writable_dir(parent, what=f"{p}: cannot write into {parent}")
    return p


def check_out_dir(path: str | Path) -> Path:
    """Refuse an output folder before any work: not an existing file, writable (created if missing).

    Raises ValueError with one line naming the path.
    """
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ValueError(f"{p}: is a file; expected a folder (--out)")
    _check_writable_dir(p, what=f"{p}: cannot write into it")
    return p


def _check_writable_dir(folder: Path, *, what: str) -> None:
    for up in (folder, *folder.parents):
        if up.exists():
            if not up.is_dir():
                raise ValueError(f"{what}: {up} is a file")
            if not os.access(up, os.W_OK | os.X_OK):
                raise ValueError(f"{what}: permission denied")
            return


def prepare_run_dir(path: str | Path, *, clean: bool, command: str) -> Path:
    """Check a run folder before any work; refuse or clean older run logs in it.

    A folder whose ``runs/`` already holds run logs (``*.jsonl``) is refused, since new runs
    would mix with them in every later ``compare``; with ``clean`` those logs and the report
    files (:data:`RUN_DIR_OWN_FILES`) are removed first.  Other files are never touched.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        One line naming the folder and how many logs are there.
    """
    p = check_out_dir(path)
    old = sorted((p / "runs").glob("*.jsonl")) if (p / "runs").is_dir() else []
    if old and not clean:
        raise ValueError(
            f"{p / 'runs'} holds {len(old)} run log(s) of an earlier run; pass --clean to remove them "
            f"(and the old report) or choose another --out (fuzzytrack {command})"
        )
    if clean:
        for pattern in RUN_DIR_OWN_FILES:
            for f in p.glob(pattern):
                if f.is_file():
                    f.unlink()
    return p


# Option types: argparse turns their ArgumentTypeError into a one-line usage error, exit 2
# (the rule for every command: a bad option value is a usage error, exit 2; a bad file or
# failed work is exit 1).
def _number(text: str, kind: str) -> float:
    import math

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {kind}, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected {kind}, got {text!r}")
    return value


def finite_float(text: str) -> float:
    """A finite number (``nan`` and ``inf`` are refused)."""
    return _number(text, "a finite number")


def positive_float(text: str) -> float:
    """A finite number > 0 (``nan``, ``inf``, 0 and negatives are refused)."""
    value = _number(text, "a finite number > 0")
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
    return value


def nonnegative_float(text: str) -> float:
    """A finite number >= 0."""
    value = _number(text, "a finite number >= 0")
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """An integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}")
    return value
