"""The notebooks: stored without outputs, and each runs top to bottom without an error or a warning.

Each notebook is executed with nbclient in a kernel of this interpreter (ipykernel),
from ``notebooks/`` as Jupyter runs it, with headless matplotlib and its files written
to a temporary folder (``FUZZYTRACK_NOTEBOOK_OUT``).  Cells that need ``../shared`` or
the PIC toolchain print that they skip; the tests check that they do so exactly when the
material is missing.
"""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path
from typing import Any

import pytest

from fuzzytrack.cli.notebooks import NOTEBOOK_NAMES
from tests.conftest import REPO, shared_root

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOK_DIR = REPO / "notebooks"
#: Per-cell limit; all four notebooks together take well under the 3 minutes CI allows.
CELL_TIMEOUT_S = 120

#: Lines of a cell's text output that mean something went wrong without raising.
_BAD_OUTPUT = re.compile(r"Warning|Traceback|Error:", re.MULTILINE)


def _read(name: str) -> Any:
    return nbformat.read(NOTEBOOK_DIR / name, as_version=4)


@pytest.mark.parametrize("name", NOTEBOOK_NAMES)
def test_stored_without_outputs(name: str) -> None:
    nb = _read(name)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code, f"{name} has no code cells"
    for i, cell in enumerate(code):
        assert cell.get("outputs") == [], f"{name}: code cell {i} has stored outputs"
        assert cell.get("execution_count") is None, f"{name}: code cell {i} has an execution count"
    assert nb.metadata.get("kernelspec", {}).get("name") == "python3"


def _text_outputs(nb: Any) -> list[tuple[int, str, str]]:
    """(cell index, stream name or output type, text) of every text output."""
    out = []
    for i, cell in enumerate(nb.cells):
        for o in cell.get("outputs", []):
            if o.output_type == "stream":
                out.append((i, o.name, o.text))
            elif o.output_type in ("execute_result", "display_data") and "text/plain" in o.data:
                out.append((i, o.output_type, o.data["text/plain"]))
            elif o.output_type == "error":
                out.append((i, "error", f"{o.ename}: {o.evalue}"))
    return out


@pytest.fixture(scope="module")
def executed(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """Each notebook, executed once, by name."""
    out_dir = tmp_path_factory.mktemp("notebook-out")
    env = {
        "MPLBACKEND": "Agg",
        "FUZZYTRACK_NOTEBOOK_OUT": str(out_dir),
        "PYTHONWARNINGS": "default",
        "TQDM_DISABLE": "1",
    }
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    results: dict[str, Any] = {}
    # jupyter_client starts the "python3" kernel with sys.executable: this interpreter and its packages
    try:
        for name in NOTEBOOK_NAMES:
            nb = _read(name)
            client = nbclient.NotebookClient(
                nb,
                timeout=CELL_TIMEOUT_S,
                kernel_name="python3",
                resources={"metadata": {"path": str(NOTEBOOK_DIR)}},
            )
            client.execute()
            results[name] = nb
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    results["_out"] = out_dir
    return results


@pytest.mark.slow
@pytest.mark.parametrize("name", NOTEBOOK_NAMES)
def test_runs_clean(executed: dict[str, Any], name: str) -> None:
    nb = executed[name]
    bad = [(i, kind, text) for i, kind, text in _text_outputs(nb) if _BAD_OUTPUT.search(text)]
    assert not bad, f"{name}: warnings or errors in the outputs: {bad}"


def _all_text(nb: Any) -> str:
    return "\n".join(text for _, _, text in _text_outputs(nb))


@pytest.mark.slow
@pytest.mark.parametrize("name", NOTEBOOK_NAMES)
def test_shared_cells_skip_exactly_when_absent(executed: dict[str, Any], name: str) -> None:
    text = _all_text(executed[name])
    skipped = "skipped: needs the shared" in text
    if name in ("02_generate_pic_tables.ipynb", "04_tune_rules.ipynb"):
        assert not skipped  # need no shared material
    else:
        assert skipped == (shared_root() is None), text[-2000:]


@pytest.mark.slow
def test_design_rules_saves_an_equal_rule_base(executed: dict[str, Any]) -> None:
    import fuzzy

    saved = executed["_out"] / "01_design_rules" / "ball_follow_gentle_approach.fis"
    assert saved.is_file()
    edited = fuzzy.load(saved)
    original = fuzzy.load(fuzzy.default_rules_path())
    # exactly one rule differs: centred and approaching, each wheel one output set slower
    differ = [i for i, (a, b) in enumerate(zip(original.rules, edited.rules, strict=True)) if a != b]
    assert len(differ) == 1
    old, new = original.rules[differ[0]], edited.rules[differ[0]]
    assert {p.variable: p.term for p in new.propositions()} == {
        "x_offset_px": "centre",
        "box_size_px": "approach",
    }
    for a, b in zip(old.consequents, new.consequents, strict=True):
        names = [t.name for t in original.output(a.variable).terms]
        assert names.index(b.term) == max(names.index(a.term) - 1, 0)
    assert "read back equal: True" in _all_text(executed["01_design_rules.ipynb"])


@pytest.mark.slow
def test_tables_written_and_firmware_cells(executed: dict[str, Any]) -> None:
    out = executed["_out"] / "02_generate_pic_tables"
    for f in ("fuzzy_tables.c", "fuzzy_tables.h", "report.json"):
        assert (out / "tables" / f).is_file(), f
    text = _all_text(executed["02_generate_pic_tables.ipynb"])
    from fuzzytrack.pic.toolchain import ToolchainError, find_toolchain

    try:
        find_toolchain(need_gpsim=True)
        have_toolchain = True
    except ToolchainError:
        have_toolchain = False
    assert ("skipped: needs the PIC toolchain" in text) == (not have_toolchain), text[-2000:]
    if have_toolchain:
        assert re.search(r"16f877a\s+flash \d+ words", text), text[-2000:]


@pytest.mark.slow
def test_comparison_writes_report_and_logs(executed: dict[str, Any]) -> None:
    out = executed["_out"] / "03_compare_crisp_fuzzy"
    assert (out / "report" / "report.md").is_file()
    logs = sorted((out / "runs").glob("*.jsonl"))
    assert len(logs) >= 2
    track_log = out / "track-video.jsonl"
    assert track_log.is_file() == (shared_root() is not None)


@pytest.mark.slow
def test_tune_rules_writes_a_tuned_rule_base_and_judges_it(executed: dict[str, Any]) -> None:
    import fuzzy
    from fuzzytrack.analysis.tuning import read_provenance

    out = executed["_out"] / "04_tune_rules"
    tuned = out / "tuned.fis"
    system = fuzzy.load(tuned)  # a standard .fis that loads
    assert [v.name for v in system.inputs] == ["x_offset_px", "box_size_px"]
    prov = read_provenance(tuned)
    start, best = (float(v) for v in re.findall(r"\d+\.\d+", prov["train objective"]))
    assert best <= start  # the best on train so far includes the start
    assert (out / "convergence.png").stat().st_size > 5_000
    text = _all_text(executed["04_tune_rules.ipynb"])
    assert re.search(
        r"On \d+ test runs (no difference in the objective is detectable|the tuned rule base is)", text
    )


# ---------------------------------------------------------------------------- fuzzytrack notebooks


def test_cli_lists_notebooks_command(capsys: pytest.CaptureFixture[str]) -> None:
    from fuzzytrack.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    assert "notebooks" in capsys.readouterr().out


def test_cli_prints_the_jupyter_command(capsys: pytest.CaptureFixture[str]) -> None:
    from fuzzytrack.cli import main

    assert main(["notebooks", "--print-command", "--no-browser"]) == 0
    out = capsys.readouterr().out
    root = ["--allow-root"] if os.geteuid() == 0 else []
    assert out.split() == [sys.executable, "-m", "jupyterlab", str(NOTEBOOK_DIR), "--no-browser", *root]


def test_cli_without_jupyterlab_names_the_notebooks_extra(capsys: pytest.CaptureFixture[str]) -> None:
    import importlib.util

    from fuzzytrack.cli import main

    if importlib.util.find_spec("jupyterlab") is not None:
        pytest.skip("jupyterlab is installed here (dev extra); the missing-jupyterlab message cannot show")
    assert main(["notebooks"]) == 1
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    assert "pip install 'fuzzytrack[notebooks]'" in lines[0]


def test_cli_folder_without_notebooks_is_a_one_line_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from fuzzytrack.cli import main

    assert main(["notebooks", "--dir", str(tmp_path)]) == 1
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and str(tmp_path) in lines[0], lines


@pytest.mark.slow
def test_design_rules_widgets_update_viewer_and_surface(executed: dict[str, Any]) -> None:
    """Notebook 01's sliders (ipywidgets) run headless: moving them redraws both panels."""
    text = _all_text(executed["01_design_rules.ipynb"])
    assert "viewer redrawn 2 times, surface redrawn 2 times" in text, text[-2000:]
    assert "rule viewer at x_offset_px = -150: 25 rule rows" in text
    m = re.search(r"left_rate goes (-?\d\.\d+) -> (-?\d\.\d+)", text)
    assert m is not None and m.group(1) != m.group(2)  # widening the centre set changed the surface
    widgets = [
        o
        for c in executed["01_design_rules.ipynb"].cells
        for o in c.get("outputs", [])
        if "application/vnd.jupyter.widget-view+json" in o.get("data", {})
    ]
    assert len(widgets) >= 4  # two slider rows and two output panels


def test_cli_html_exports_executed_notebooks(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``fuzzytrack notebooks --html DIR`` on a small notebook: executed, converted, listed."""
    pytest.importorskip("nbconvert")
    from fuzzytrack.cli.notebooks import export_html

    folder = tmp_path / "nbs"
    folder.mkdir()
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell("print(6 * 7)")]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nbformat.write(nb, folder / "a.ipynb")
    written = export_html(folder, tmp_path / "html", names=["a.ipynb"], progress=False)
    assert written == [tmp_path / "html" / "a.html"]
    page = written[0].read_text()
    assert page.lstrip().lower().startswith("<!doctype html") and "42" in page
    # The CLI checks --html before running anything: a file there is refused.
    from fuzzytrack.cli import main

    (tmp_path / "file").write_text("x")
    assert main(["notebooks", "--html", str(tmp_path / "file")]) == 1
    assert "is a file" in capsys.readouterr().err
