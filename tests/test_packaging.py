"""Install like a library: build the sdist and the wheel, install the wheel into a fresh venv
outside the checkout, and run commands from the installed copy.

``python -m build`` makes the sdist and then the wheel *from the sdist*, so a file the sdist
forgets is missing from the wheel too.  The fresh venv gets the wheel without its
dependencies (``--no-deps``); those come from this interpreter's site-packages through a
``.pth`` line (the effect of ``--system-site-packages``, without a network), and that
folder's own ``.pth`` files (the checkout's editable install) are not processed, so
``fuzzytrack`` is imported from the wheel only.  About a minute on a shared 2-core machine,
plus the demo (measured: 2.8-4 min for the whole file on the loaded shared machine).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import sysconfig
import tarfile
import zipfile
from pathlib import Path

import pytest

from tests.conftest import PIC_PREFIX, REPO

pytest.importorskip("build")

pytestmark = pytest.mark.slow


def _run(cmd: list[str], *, cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["TQDM_DISABLE"] = "1"
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout, check=False)


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The venv's bin folder, with the freshly built wheel installed."""
    tmp = tmp_path_factory.mktemp("wheel")
    dist = tmp / "dist"
    r = _run([sys.executable, "-m", "build", "--outdir", str(dist), str(REPO)], cwd=tmp, timeout=900)
    if r.returncode != 0 and "Could not find a version" in r.stderr + r.stdout:
        pytest.skip("python -m build needs setuptools from PyPI (offline?): " + r.stderr.strip()[-300:])
    assert r.returncode == 0, (r.stdout[-2000:], r.stderr[-2000:])
    (sdist,) = dist.glob("fuzzytrack-*.tar.gz")
    (wheel,) = dist.glob("fuzzytrack-*.whl")
    with tarfile.open(sdist) as tf:
        names = {n.split("/", 1)[1] for n in tf.getnames() if "/" in n}
    assert {"firmware/pic.mk", "firmware/Makefile", "notebooks/01_design_rules.ipynb", "setup.py"} <= names
    assert not any(n.startswith("firmware/build/") for n in names)
    with zipfile.ZipFile(wheel) as zf:
        files = set(zf.namelist())
    for f in (
        "fuzzytrack/_firmware/pic.mk",
        "fuzzytrack/_firmware/generated/fuzzy_tables.c",
        "fuzzytrack/_notebooks/03_compare_crisp_fuzzy.ipynb",
        "fuzzy/data/ball_follow.fis",
        "fuzzy/data/ball_follow_hand.fis",
        "vision/data/ball_model.json",
        "fuzzytrack/sim/data/scenarios.json",
    ):
        assert f in files, f
    venv = tmp / "venv"
    r = _run([sys.executable, "-m", "venv", str(venv)], cwd=tmp)
    assert r.returncode == 0, r.stderr
    py = venv / "bin" / "python"
    r = _run([str(py), "-m", "pip", "install", "-q", "--no-deps", "--no-index", str(wheel)], cwd=tmp)
    assert r.returncode == 0, r.stderr
    purelib = _run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], cwd=tmp)
    deps = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    Path(purelib.stdout.strip(), "_fuzzytrack_test_deps.pth").write_text("\n".join(sorted(deps)) + "\n")
    return venv / "bin"


def test_imports_come_from_the_wheel(installed: Path, tmp_path: Path) -> None:
    code = "import fuzzy, fuzzytrack, vision, codegen; print(fuzzytrack.__file__); print(fuzzy.__file__)"
    r = _run([str(installed / "python"), "-c", code], cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    for line in r.stdout.split():
        assert line.startswith(str(installed.parent)), line


def test_installed_demo_runs(installed: Path, tmp_path: Path) -> None:
    r = _run([str(installed / "fuzzytrack"), "demo", "--quiet", "--out", "demo"], cwd=tmp_path, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip().splitlines()[-1] == str(Path("demo") / "report.md")
    assert (tmp_path / "demo" / "report.html").stat().st_size > 10_000
    assert r.stdout.startswith("scenario") and "wrote demo/report.html" in r.stdout
    assert len(list((tmp_path / "demo" / "runs").glob("*.jsonl"))) >= 14  # every scenario, 2+ controllers


def test_installed_notebooks_are_found(installed: Path, tmp_path: Path) -> None:
    r = _run([str(installed / "fuzzytrack"), "notebooks", "--print-command"], cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert str(installed.parent) in r.stdout and "_notebooks" in r.stdout


def test_installed_firmware_build(installed: Path, tmp_path: Path) -> None:
    if not (PIC_PREFIX / "bin" / "sdcc").is_file():
        pytest.skip(f"needs the PIC toolchain in {PIC_PREFIX} (bash firmware/toolchain/install.sh)")
    r = _run(
        [str(installed / "fuzzytrack"), "firmware", "build", "--target", "16f877a", "--json"],
        cwd=tmp_path,
        timeout=900,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    result = json.loads(r.stdout)
    assert result["flash_words"] > 500 and str(installed.parent) in result["hex"]
