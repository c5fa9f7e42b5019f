"""Detectors by name, for the command line and the evaluation: the one list of their names.

Importing this module loads no detector (nor OpenCV): the command line reads
:data:`DETECTOR_NAMES` for its ``--detector`` choices at ``--help`` time.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from vision.detector import Detector
    from vision.evidence import BallModel

__all__ = ["DETECTOR_NAMES", "make_detector"]

#: Names accepted by :func:`make_detector` (``--detector`` on the command line).
DETECTOR_NAMES: tuple[str, ...] = ("paper", "fast", "hsv")


def make_detector(name: str, *, ball_model: str | Path | BallModel | None = None) -> Detector:
    """A new detector with default settings: ``paper``, ``fast`` or ``hsv`` (the tutorial baseline).

    Parameters
    ----------
    name : str
        One of :data:`DETECTOR_NAMES`.
    ball_model : str, Path or BallModel, keyword-only
        The ball model of ``paper`` and ``fast`` (a file from ``fuzzytrack vision-fit``);
        None is the shipped one.  The HSV baseline has none and ignores it.

    Raises
    ------
    ValueError
        For an unknown name, listing the known ones.
    vision.evidence.BallModelError
        For a model file that cannot be read, naming it.
    """
    from vision.baseline import HsvDetector
    from vision.evidence import BallModel
    from vision.fast import FastDetector
    from vision.paper import PaperDetector
    from vision.params import PaperParams

    model = BallModel.load(ball_model) if isinstance(ball_model, (str, Path)) else ball_model
    params = PaperParams(model=model)
    if name == "paper":
        return PaperDetector(params=params)
    if name == "fast":
        return FastDetector(params=params)
    if name == "hsv":
        return HsvDetector()
    raise ValueError(f"unknown detector {name!r}; choose one of {', '.join(DETECTOR_NAMES)}")
