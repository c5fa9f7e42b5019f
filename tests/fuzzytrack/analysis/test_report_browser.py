"""report.html in a real browser: headless Chromium (Debian's ``chromium``) loads every image.

The report is copied alone into another folder first, so the check also proves that it
needs no file beside it (plots are data URIs).  Skips with a message where chromium is
not installed (``bash scripts/setup.sh --with-toolchain`` installs it).
"""

from __future__ import annotations

import math
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from fuzzytrack.analysis.compare import Comparison, RunSummary, Trace
from fuzzytrack.analysis.report import write_report
from fuzzytrack.sim.metrics import RunMetrics

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(
    CHROMIUM is None,
    reason="needs headless Chromium (apt-get install chromium; scripts/setup.sh --with-toolchain)",
)

#: Marks the page with "loaded/total" images once everything has loaded.
_IMAGE_CHECK = """<script>
window.addEventListener("load", () => {
  const imgs = Array.from(document.images);
  const ok = imgs.filter((i) => i.complete && i.naturalWidth > 0).length;
  document.body.setAttribute("data-images", `${ok}/${imgs.length}`);
});
</script>"""


def _chromium(tmp: Path, *args: str) -> subprocess.CompletedProcess[str]:
    assert CHROMIUM is not None
    flags = [
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        f"--user-data-dir={tmp / 'profile'}",
        "--run-all-compositor-stages-before-draw",
        "--virtual-time-budget=10000",
    ]
    return subprocess.run([CHROMIUM, *flags, *args], capture_output=True, text=True, timeout=180, check=False)


def _images_loaded(page: Path, tmp: Path) -> str:
    probe = page.with_name(page.stem + "-probe.html")
    probe.write_text(page.read_text(encoding="utf-8").replace("</body>", _IMAGE_CHECK + "</body>"))
    r = _chromium(tmp, "--dump-dom", probe.as_uri())
    m = re.search(r'data-images="(\d+)/(\d+)"', r.stdout)
    assert m is not None, f"chromium gave no result (exit {r.returncode}): {r.stderr[-800:]}"
    return f"{m.group(1)}/{m.group(2)}"


def _comparison() -> Comparison:
    t = np.arange(90) / 30
    runs, traces = [], []
    for k, name in enumerate(("crisp", "fuzzy", "fuzzy-fixed")):
        x = 100 * np.exp(-t) * (1 + 0.1 * k)
        traces.append(
            Trace(
                "demo",
                name,
                t,
                t * 0.1,
                0 * t,
                0 * t + 1.0,
                0 * t,
                np.ones_like(t, bool),
                x,
                60 + 20 * t,
                0 * t + 0.5,
                0 * t + 0.4,
                np.full(t.shape, "F"),
                True,
            )
        )
        runs.append(
            RunSummary(
                "demo",
                name,
                RunMetrics(
                    time_to_acquire_s=math.nan if name == "crisp" else 1.0,
                    rms_x_offset_px=math.nan if name == "crisp" else 5.0,
                    rms_box_error_px=3.0,
                    rms_x_in_view_px=20.0,
                    switches_per_s=1.0,
                    letter_switches_per_s=math.nan,
                    turn_reversals_per_s=0.1,
                    rate_tv_per_s=0.5,
                    min_distance_m=0.3,
                    collision=False,
                    lost_s=0.0,
                    duration_s=3.0,
                ),
            )
        )
    return Comparison(runs=runs, claims=[], replays=[], traces=traces)


def test_report_opens_in_chromium_with_every_image(tmp_path: Path) -> None:
    files = write_report(_comparison(), tmp_path / "report")
    alone = tmp_path / "mailed"
    alone.mkdir()
    page = alone / "report.html"
    shutil.copy(files.html, page)  # without the PNG files beside it
    n_plots = len(files.plots)
    assert n_plots >= 3
    assert _images_loaded(page, tmp_path) == f"{n_plots}/{n_plots}"
    shot = tmp_path / "shot.png"
    r = _chromium(tmp_path, f"--screenshot={shot}", "--window-size=1200,1600", page.as_uri())
    assert shot.is_file(), r.stderr[-800:]
    from PIL import Image

    pixels = np.asarray(Image.open(shot).convert("L"), dtype=float)
    assert pixels.shape == (1600, 1200) and pixels.std() > 5  # not a blank page
    text = page.read_text()
    assert "never" in text and ">nan<" not in text


def test_the_image_check_sees_a_broken_image(tmp_path: Path) -> None:
    """The probe itself: a page linking a missing file reports it as not loaded."""
    page = tmp_path / "broken.html"
    page.write_text('<!DOCTYPE html><html><body><img src="missing.png"></body></html>')
    assert _images_loaded(page, tmp_path) == "0/1"
