"""Markdown to one self-contained HTML file: markdown-it-py, images embedded as data URIs.

Every report of fuzzytrack (``demo``, ``compare``, experiments) writes Markdown beside
its PNG plots and turns it into HTML here, so that the HTML file alone can be mailed or
attached to a lab notebook: relative image links are read and inlined as
``data:image/png;base64,...``. The parser is markdown-it-py's CommonMark with GFM tables.
"""

from __future__ import annotations

import base64
import html
import math
import mimetypes
from collections.abc import Sequence
from pathlib import Path

__all__ = [
    "REPORT_STYLE",
    "embed_image",
    "format_p_value",
    "markdown_table",
    "markdown_to_html",
    "write_html",
]

#: The stylesheet every report page carries (inline: the file stands alone).
REPORT_STYLE = (
    "body{font-family:system-ui,sans-serif;max-width:1100px;margin:auto;padding:0 1em;line-height:1.4}"
    "table{border-collapse:collapse;font-size:13px;margin:0.5em 0}"
    "td,th{border:1px solid #bbb;padding:2px 6px;text-align:right}"
    "td:first-child,th:first-child,td:nth-child(2),th:nth-child(2){text-align:left}"
    "th{background:#eee}img{max-width:100%}code{background:#f4f4f4;padding:0 2px}"
)


def markdown_table(headers: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A GFM pipe table: one header row, the delimiter row, then ``rows``.

    A ``|`` inside a cell is escaped so that it cannot split the cell (GFM's rule).
    """

    def line(cells: Sequence[str]) -> str:
        return "| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |"

    return "\n".join([line(headers), "|" + "|".join("---" for _ in headers) + "|", *(line(r) for r in rows)])


def format_p_value(p: float) -> str:
    """A p-value for a report cell: two significant digits, ``<1e-4`` below that, ``-`` when undefined."""
    if not math.isfinite(p):
        return "-"
    return f"{p:.2g}" if p >= 1e-4 else "<1e-4"


def embed_image(path: str | Path) -> str:
    """The file at ``path`` as a ``data:`` URI (media type from its suffix).

    Raises
    ------
    OSError
        When the file cannot be read (the message names it).
    """
    p = Path(path)
    kind = mimetypes.guess_type(p.name)[0] or "application/octet-stream"
    data = base64.b64encode(p.read_bytes()).decode("ascii")
    return f"data:{kind};base64,{data}"


def _is_relative(src: str) -> bool:
    return bool(src) and ":" not in src.split("/", 1)[0] and not src.startswith(("/", "#"))


def markdown_to_html(
    markdown: str, *, title: str, base_dir: str | Path | None = None, embed_images: bool = True
) -> str:
    """Render Markdown as a complete HTML page.

    Parameters
    ----------
    markdown : str
        CommonMark with GFM pipe tables.
    title : str
        The page's ``<title>``.
    base_dir : path, optional
        Folder relative image links are resolved against (default: the current folder).
    embed_images : bool
        Inline every relative image as a data URI (default), so the page needs no other
        file; a missing image raises instead of leaving a broken link.

    Returns
    -------
    str
        ``<!DOCTYPE html>`` page with an inline stylesheet.

    Raises
    ------
    FileNotFoundError
        When ``embed_images`` is set and an image file is missing (named in the message).
    """
    from markdown_it import MarkdownIt

    md = MarkdownIt("commonmark", {"html": False}).enable("table")
    tokens = md.parse(markdown)
    if embed_images:
        base = Path(base_dir) if base_dir is not None else Path.cwd()
        for tok in tokens:
            for child in tok.children or ():
                if child.type != "image":
                    continue
                src = str(child.attrGet("src") or "")
                if _is_relative(src):
                    target = base / src
                    if not target.is_file():
                        raise FileNotFoundError(f"{target}: image linked from the report is missing")
                    child.attrSet("src", embed_image(target))
    body = md.renderer.render(tokens, md.options, {})
    return (
        f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f'<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{html.escape(title)}</title><style>{REPORT_STYLE}</style></head><body>\n"
        f"{body}</body></html>\n"
    )


def write_html(markdown: str, path: str | Path, *, title: str, embed_images: bool = True) -> Path:
    """Write :func:`markdown_to_html` of ``markdown`` to ``path``; images resolve beside it.

    Returns
    -------
    Path
        ``path``.
    """
    from fuzzy.atomic import write_text_atomic

    out = Path(path)
    write_text_atomic(
        out, markdown_to_html(markdown, title=title, base_dir=out.parent, embed_images=embed_images)
    )
    return out
