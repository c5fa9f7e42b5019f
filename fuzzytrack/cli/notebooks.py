"""``fuzzytrack notebooks``: open the notebooks in JupyterLab, or publish them as HTML.

Runs ``jupyter lab notebooks/`` with the interpreter that runs ``fuzzytrack`` (so the
kernel sees the installed packages).  JupyterLab is in the ``notebooks`` extra (and
``dev``); without it the command stops with one line naming the install command.
``--html DIR`` executes every notebook headless (nbclient, matplotlib Agg; widgets keep
their last state) and writes ``DIR/NAME.html`` with nbconvert, plots embedded, so the
notebooks can be read without Jupyter.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

__all__ = [
    "INSTALL_HINT",
    "NOTEBOOK_NAMES",
    "default_notebook_dir",
    "export_html",
    "jupyter_command",
    "register",
    "run",
]

#: What to install when JupyterLab, nbconvert or ipywidgets are missing.
INSTALL_HINT = "pip install 'fuzzytrack[notebooks]'"

#: Per-cell limit when executing for ``--html`` (the slowest cell takes about 20 s).
CELL_TIMEOUT_S = 300

#: The notebooks the folder must hold, in reading order.
NOTEBOOK_NAMES: tuple[str, ...] = (
    "01_design_rules.ipynb",
    "02_generate_pic_tables.ipynb",
    "03_compare_crisp_fuzzy.ipynb",
    "04_tune_rules.ipynb",
)


def default_notebook_dir() -> Path:
    """``notebooks/`` of the source checkout this package runs from, else the copy an
    installed wheel ships as ``fuzzytrack/_notebooks``."""
    package = Path(__file__).resolve().parents[1]
    checkout = package.parent / "notebooks"
    shipped = package / "_notebooks"
    if not (checkout / NOTEBOOK_NAMES[0]).is_file() and (shipped / NOTEBOOK_NAMES[0]).is_file():
        return shipped
    return checkout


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
    p.add_argument(
        "--html",
        metavar="DIR",
        type=Path,
        default=None,
        help="execute every notebook headless and write DIR/NAME.html (nbconvert) instead",
    )
    p.add_argument("--json", action="store_true", help="with --html: the written files as a JSON list")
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
    if args.html is not None:
        import json

        from fuzzytrack.cli._options import check_out_dir

        check_out_dir(args.html)
        for module in ("nbclient", "nbconvert", "nbformat", "ipykernel"):
            if importlib.util.find_spec(module) is None:
                raise CliError(f"{module} is not installed; install it with: {INSTALL_HINT}")
        written = export_html(folder, args.html, names=[n for n in NOTEBOOK_NAMES if n not in missing])
        if args.json:
            print(json.dumps([str(p) for p in written]))
        else:
            for path in written:
                print(f"wrote {path}")
        return 0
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


def export_html(folder: Path, out_dir: Path, *, names: list[str], progress: bool = True) -> list[Path]:
    """Execute each notebook of ``folder`` in a fresh kernel and write ``out_dir/NAME.html``.

    Files the notebooks write go to ``out_dir/files`` (``FUZZYTRACK_NOTEBOOK_OUT``).
    Returns the HTML paths, in ``names`` order.  A cell that raises stops with a
    ValueError naming the notebook and the cell.
    """
    import os

    import nbclient
    import nbformat
    from nbconvert import HTMLExporter
    from tqdm import tqdm

    out_dir.mkdir(parents=True, exist_ok=True)
    env = {"MPLBACKEND": "Agg", "FUZZYTRACK_NOTEBOOK_OUT": str(out_dir / "files"), "TQDM_DISABLE": "1"}
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    written: list[Path] = []
    try:
        for name in tqdm(names, desc="notebooks", unit="nb", disable=not progress):
            nb = nbformat.read(folder / name, as_version=4)
            client = nbclient.NotebookClient(
                nb,
                timeout=CELL_TIMEOUT_S,
                kernel_name="python3",
                resources={"metadata": {"path": str(folder)}},
                store_widget_state=True,
            )
            try:
                client.execute()
            except nbclient.exceptions.CellExecutionError as exc:
                first = str(exc).strip().splitlines()[-1] if str(exc).strip() else type(exc).__name__
                raise ValueError(f"{folder / name}: a cell failed: {first}") from None
            from fuzzy.atomic import write_text_atomic

            body, _ = HTMLExporter().from_notebook_node(nb)
            path = out_dir / (Path(name).stem + ".html")
            write_text_atomic(path, body)
            written.append(path)
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return written
