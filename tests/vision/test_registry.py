"""The detector registry (vision.registry): the one list of detector names, cheap to import."""

from __future__ import annotations

import subprocess
import sys

import pytest

from fuzzytrack.cli._options import DETECTOR_CHOICES
from vision import FastDetector, HsvDetector, PaperDetector
from vision.registry import DETECTOR_NAMES, make_detector


def test_every_name_makes_its_detector() -> None:
    made = {name: make_detector(name) for name in DETECTOR_NAMES}
    assert isinstance(made["paper"], PaperDetector)
    assert isinstance(made["fast"], FastDetector)
    assert isinstance(made["hsv"], HsvDetector)
    assert all(d.name == n for n, d in made.items())
    with pytest.raises(ValueError, match="choose one of paper, fast, hsv"):
        make_detector("sobel")


def test_the_command_line_takes_its_choices_from_the_registry() -> None:
    # One home for the names (issue 13): the CLI's --detector choices are the registry's tuple.
    assert DETECTOR_CHOICES is DETECTOR_NAMES


def test_the_names_load_without_opencv() -> None:
    # `fuzzytrack --help` reads the names; loading OpenCV (about 0.1 s) must wait for a detector.
    code = (
        "import sys, vision.registry, vision\n"
        "assert 'cv2' not in sys.modules, 'cv2 loaded'\n"
        "assert vision.PaperDetector.name == 'paper' and 'cv2' in sys.modules\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=False)
    assert r.returncode == 0, r.stderr
