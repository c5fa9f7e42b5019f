"""fuzzytrack.analysis.html: Markdown through markdown-it-py, images inlined as data URIs."""

from __future__ import annotations

import base64
import math
import re
from pathlib import Path

import pytest

from fuzzytrack.analysis.compare import Comparison, RunSummary
from fuzzytrack.analysis.html import embed_image, markdown_table, markdown_to_html, write_html
from fuzzytrack.analysis.report import write_report
from fuzzytrack.sim.metrics import RunMetrics

PNG_1PX = base64.b64decode(
    "iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR42mNk+M9QDwADhgGAWjR9awAAAABJRU5ErkJggg=="
)


def test_markdown_table_keeps_a_pipe_inside_a_cell() -> None:
    # The crisp window's "|x| <= 70 px" used to split its cell in two (GFM pipe tables).
    md = markdown_table(["rule", "value"], [["|x| <= 70 px", "F"], ["box > 230 px", "B"]])
    page = markdown_to_html(md, title="t", embed_images=False)
    assert page.count("<tr>") == 3
    assert page.count("<td>") + page.count("<td ") == 4
    assert "|x| &lt;= 70 px" in page


def test_tables_have_no_separator_row_and_cells_keep_their_text() -> None:
    md = "# T\n\n| a | b |\n|---|---|\n| 1 | `x` |\n| 2 | **y** |\n"
    page = markdown_to_html(md, title="t", embed_images=False)
    assert page.startswith("<!DOCTYPE html>") and "<title>t</title>" in page
    # Header row + two body rows; the project's old converter added a junk "---|---|" row.
    assert page.count("<tr>") == 3 and "---" not in page
    assert "<code>x</code>" in page and "<strong>y</strong>" in page


def test_images_are_embedded_and_raw_html_is_escaped(tmp_path: Path) -> None:
    (tmp_path / "plot.png").write_bytes(PNG_1PX)
    md = "![a plot](plot.png)\n\n<script>x</script>\n"
    page = write_html(md, tmp_path / "r.html", title="r").read_text()
    src = re.search(r'<img src="([^"]+)"', page)
    assert src is not None and src.group(1).startswith("data:image/png;base64,")
    assert base64.b64decode(src.group(1).split(",", 1)[1]) == PNG_1PX
    assert src.group(1) == embed_image(tmp_path / "plot.png")
    assert "<script>" not in page


def test_a_missing_image_is_an_error_naming_it(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match=r"gone\.png"):
        markdown_to_html("![x](gone.png)", title="t", base_dir=tmp_path)
    # Absolute URLs are left alone.
    assert 'src="https://example.org/a.png"' in markdown_to_html(
        "![x](https://example.org/a.png)", title="t", base_dir=tmp_path
    )


def _metrics(**kw: float) -> RunMetrics:
    base = dict(
        time_to_acquire_s=math.nan,
        rms_x_offset_px=math.nan,
        rms_box_error_px=math.nan,
        rms_x_in_view_px=12.0,
        switches_per_s=1.0,
        letter_switches_per_s=math.nan,
        turn_reversals_per_s=0.0,
        rate_tv_per_s=0.5,
        min_distance_m=0.4,
        collision=False,
        lost_s=0.0,
        duration_s=5.0,
    )
    base.update(kw)
    return RunMetrics(**base)  # type: ignore[arg-type]


def test_report_reads_never_and_na_not_nan(tmp_path: Path) -> None:
    runs = [RunSummary("s", "crisp", _metrics(), source="sim")]
    files = write_report(Comparison(runs=runs, claims=[], replays=[], traces=[]), tmp_path)
    md, page = files.markdown.read_text(), files.html.read_text()
    row = next(line for line in md.splitlines() if line.startswith("| s |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[2] == "never" and cells[3] == "n/a" and "nan" not in row
    assert "time to acquire (s)" in md and "<td>never</td>" in page
