"""Command-line option values shared by several ``fuzzytrack`` subcommands.

Kept free of heavy imports: command modules import this at ``--help`` time.
"""

from __future__ import annotations

__all__ = ["DETECTOR_CHOICES"]

#: ``--detector`` choices: :data:`vision.DETECTOR_NAMES`, written out because importing
#: :mod:`vision` loads OpenCV, which ``fuzzytrack --help`` must not wait for.
DETECTOR_CHOICES: tuple[str, ...] = ("paper", "fast", "hsv")
