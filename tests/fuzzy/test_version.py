"""The one version function (fuzzy/version.py) and its users."""

from __future__ import annotations


def test_one_version_for_logs_banners_and_cli() -> None:
    # The distribution's metadata is the source (pyproject.toml's version, via the editable install).
    from importlib.metadata import version

    from codegen.emit_c import generator_version
    from fuzzy.version import fuzzytrack_version

    assert fuzzytrack_version() == version("fuzzytrack")
    assert generator_version() == f"fuzzytrack {version('fuzzytrack')}"
