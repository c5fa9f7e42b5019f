"""The one version function of the project (run logs, generated-file banners, ``--version``)."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

__all__ = ["fuzzytrack_version"]


def fuzzytrack_version() -> str:
    """The installed distribution's version, ``0+unknown`` when running from an uninstalled tree."""
    try:
        return version("fuzzytrack")
    except PackageNotFoundError:
        return "0+unknown"
