"""Detectors by name, for the command line and the evaluation."""

from __future__ import annotations

from pathlib import Path

from vision.baseline import HsvDetector
from vision.detector import Detector
from vision.evidence import BallModel
from vision.fast import FastDetector
from vision.paper import PaperDetector
from vision.stages import PaperParams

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
    model = BallModel.load(ball_model) if isinstance(ball_model, (str, Path)) else ball_model
    params = PaperParams(model=model)
    if name == "paper":
        return PaperDetector(params=params)
    if name == "fast":
        return FastDetector(params=params)
    if name == "hsv":
        return HsvDetector()
    raise ValueError(f"unknown detector {name!r}; choose one of {', '.join(DETECTOR_NAMES)}")
