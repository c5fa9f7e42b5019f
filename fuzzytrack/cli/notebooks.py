"""``fuzzytrack notebooks``: open the checkout's notebooks in JupyterLab.

Runs ``jupyter lab notebooks/`` with the interpreter that runs ``fuzzytrack`` (so the
kernel sees the installed packages).  JupyterLab is in the ``dev`` extra only; without
it the command stops with one line naming ``pip install 'fuzzytrack[dev]'``.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

__all__ = ["INSTALL_HINT", "NOTEBOOK_NAMES", "default_notebook_dir", "jupyter_command", "register", "run"]

#: What to install when JupyterLab is missing.
INSTALL_HINT = "pip install 'fuzzytrack[dev]'"

#: The notebooks the folder must hold, in reading order.
NOTEBOOK_NAMES: tuple[str, ...] = (
    "01_design_rules.ipynb",
    "02_generate_pic_tables.ipynb",
    "03_compare_crisp_fuzzy.ipynb",
)


def default_notebook_dir() -> Path:
    """``notebooks/`` of the source checkout this package runs from."""
    return Path(__file__).resolve().parents[2] / "notebooks"


def jupyter_command(notebook_dir: Path, *, extra: list[str] | None = None) -> list[str]:
    """The command line that starts JupyterLab on ``notebook_dir`` (``python -m jupyterlab DIR ...``)."""
    import sys

    return [sys.executable, "-m", "jupyterlab", str(notebook_dir), *(extra or [])]


def register(sub: Any) -> None:
    """Add the ``notebooks`` subcommand."""
    p = sub.add_parser(
        "notebooks",
        help="open the design, table-generation and comparison notebooks in JupyterLab",
        description=(
            "Start JupyterLab on the checkout's notebooks/ folder (needs the dev extra: "
            f"{INSTALL_HINT}). Arguments after -- go to jupyter lab."
        ),
    )
    p.add_argument(
        "--dir",
        metavar="DIR",
        type=Path,
        default=None,
        help="folder with the notebooks (default: notebooks/ of this checkout)",
    )
    p.add_argument("--no-browser", action="store_true", help="do not open a browser (print the URL only)")
    p.add_argument(
        "--print-command",
        action="store_true",
        help="print the jupyter command line instead of running it",
    )
    p.add_argument("jupyter_args", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Handle ``fuzzytrack notebooks``."""
    import importlib.util
    import os
    import shlex
    import signal
    import subprocess

    from fuzzytrack.cli import CliError

    folder: Path = args.dir if args.dir is not None else default_notebook_dir()
    missing = [n for n in NOTEBOOK_NAMES if not (folder / n).is_file()]
    if not folder.is_dir() or len(missing) == len(NOTEBOOK_NAMES):
        raise CliError(
            f"{folder}: no fuzzytrack notebooks there (expected {', '.join(NOTEBOOK_NAMES)}); "
            "run from a source checkout or pass --dir"
        )
    extra = [a for a in args.jupyter_args if a != "--"]
    if args.no_browser:
        extra.append("--no-browser")
    if hasattr(os, "geteuid") and os.geteuid() == 0 and "--allow-root" not in extra:
        # Jupyter refuses to start as root without it; containers and CI machines often are root.
        extra.append("--allow-root")
    cmd = jupyter_command(folder, extra=extra)
    if args.print_command:
        print(shlex.join(cmd))
        return 0
    if importlib.util.find_spec("jupyterlab") is None:
        raise CliError(f"JupyterLab is not installed; install it with: {INSTALL_HINT}")
    # Ctrl-C belongs to Jupyter (it asks before shutting down), so this process only
    # waits for it.  A Python handler, not SIG_IGN: exec resets caught signals to the
    # default in the child, whereas an ignored one would stay ignored there.
    previous = signal.signal(signal.SIGINT, lambda signum, frame: None)
    try:
        with subprocess.Popen(cmd, cwd=folder) as proc:
            return proc.wait()
    finally:
        signal.signal(signal.SIGINT, previous)
