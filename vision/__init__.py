"""Frame sources, ball detection and detector evaluation (upstream end of the data flow).

``vision`` imports nothing from ``fuzzy``, ``codegen`` or ``fuzzytrack``.

The names below load on first use (PEP 562), so that ``vision.registry``'s
:data:`DETECTOR_NAMES` can feed the command line's ``--help`` without loading OpenCV.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from vision.baseline import HsvDetector
    from vision.circle import CircleCandidate
    from vision.detection import BBox, Detection
    from vision.detector import Detector, check_frame
    from vision.fast import FastDetector
    from vision.paper import PaperDetector, PaperStages
    from vision.params import PaperParams
    from vision.registry import DETECTOR_NAMES, make_detector
    from vision.sources import Frame, FrameSource, open_source

#: Where each public name lives.
_HOMES: dict[str, str] = {
    "DETECTOR_NAMES": "vision.registry",
    "BBox": "vision.detection",
    "CircleCandidate": "vision.circle",
    "Detection": "vision.detection",
    "Detector": "vision.detector",
    "FastDetector": "vision.fast",
    "Frame": "vision.sources",
    "FrameSource": "vision.sources",
    "HsvDetector": "vision.baseline",
    "PaperDetector": "vision.paper",
    "PaperParams": "vision.params",
    "PaperStages": "vision.paper",
    "check_frame": "vision.detector",
    "make_detector": "vision.registry",
    "open_source": "vision.sources",
}

__all__ = [
    "DETECTOR_NAMES",
    "BBox",
    "CircleCandidate",
    "Detection",
    "Detector",
    "FastDetector",
    "Frame",
    "FrameSource",
    "HsvDetector",
    "PaperDetector",
    "PaperParams",
    "PaperStages",
    "check_frame",
    "make_detector",
    "open_source",
]


def __getattr__(name: str) -> Any:
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module 'vision' has no attribute {name!r}")
    value = getattr(importlib.import_module(home), name)
    globals()[name] = value  # once loaded, a plain module attribute
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
