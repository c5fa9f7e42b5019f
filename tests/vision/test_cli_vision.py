"""``fuzzytrack detect``, ``vision-eval`` and ``vision-fit``: JSON schema, annotation, bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from fuzzytrack.cli import main
from tests.vision.scenes import clutter, draw_ball

FUZZYTRACK = [sys.executable, "-m", "fuzzytrack.cli"]
KEYS = {"frame", "source", "found", "cx_px", "cy_px", "radius_px", "bbox", "box_size_px", "x_offset_px"}


def _folder(root: Path) -> Path:
    d = root / "frames"
    d.mkdir()
    cv2.imwrite(str(d / "1.png"), draw_ball(clutter(seed=1), 320.0, 200.0, 30.0))
    cv2.imwrite(str(d / "2.png"), clutter(seed=2))
    return d


@pytest.mark.parametrize("detector", ["paper", "fast", "hsv"])
def test_detect_json_schema(tmp_path: Path, capsys: pytest.CaptureFixture[str], detector: str) -> None:
    d = _folder(tmp_path)
    assert main(["detect", str(d), "--json", "--quiet", "--detector", detector]) == 0
    lines = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    assert len(lines) == 2
    for rec in lines:
        assert set(rec) == KEYS
    hit, miss = lines
    assert hit["frame"] == 0 and hit["source"].endswith("1.png") and hit["found"] is True
    assert hit["cx_px"] == pytest.approx(320.0, abs=1.0) and hit["cy_px"] == pytest.approx(200.0, abs=1.0)
    assert len(hit["bbox"]) == 4 and hit["box_size_px"] == hit["bbox"][2]
    assert hit["x_offset_px"] == pytest.approx(hit["cx_px"] - 320.0)
    if detector != "hsv":  # the baseline may find a ball-coloured patch in plain clutter
        assert miss["found"] is False
        assert all(miss[k] is None for k in KEYS - {"frame", "source", "found"})


def test_detect_annotates_images_and_video(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    d = _folder(tmp_path)
    out = tmp_path / "drawn"
    assert main(["detect", str(d), "--annotate", str(out), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "frame 0" in text and "ball at (" in text and "no ball" in text
    drawn = cv2.imread(str(out / "1.png"))
    assert drawn is not None and drawn.shape == (480, 640, 3)
    assert not np.array_equal(drawn, cv2.imread(str(d / "1.png")))
    video = tmp_path / "drawn.avi"
    assert main(["detect", str(d), "--annotate", str(video), "--quiet", "--json"]) == 0
    cap = cv2.VideoCapture(str(video))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 2
    cap.release()
    single = tmp_path / "one.jpg"
    assert main(["detect", str(d / "1.png"), "--annotate", str(single), "--quiet"]) == 0
    assert cv2.imread(str(single)) is not None


def test_vision_eval_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    d = _folder(tmp_path)
    (d / "labels.csv").write_text(
        "filename,width,height,xmin,ymin,xmax,ymax\n1.png,640,480,290,170,351,231\n"
    )
    assert main(["vision-eval", str(d / "labels.csv"), "--json", "--quiet", "--detector", "paper"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["detector"] == "paper" and res["images"] == 1 and res["recall_iou50"] == 1.0
    assert res["negatives"] == 1 and res["false_positives"] == 0
    assert (
        main(["vision-eval", str(d / "labels.csv"), "--quiet", "--detector", "fast", "--detector", "hsv"])
        == 0
    )
    text = capsys.readouterr().out
    assert text.count("recall at IoU >= 0.5") == 2


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*FUZZYTRACK, *args], capture_output=True, text=True, timeout=120, check=False)


def test_bad_input_is_one_line(tmp_path: Path) -> None:
    r = _run("detect", str(tmp_path / "missing.mp4"))
    assert r.returncode == 1
    assert r.stderr.strip().splitlines() == [
        f"fuzzytrack detect: error: {tmp_path / 'missing.mp4'}: no such file, folder or camera index"
    ]
    bad = tmp_path / "labels.csv"
    bad.write_text("filename,width\n")
    r = _run("vision-eval", str(bad))
    assert r.returncode == 1 and len(r.stderr.strip().splitlines()) == 1 and "missing column" in r.stderr
    r = _run("detect", str(tmp_path), "--detector", "hough")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    r = _run("detect", str(tmp_path), "--max-frames", "0")
    assert r.returncode == 2 and "--max-frames: must be at least 1" in r.stderr


def test_ball_free_with_labels_is_a_usage_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    labels = tmp_path / "labels.csv"
    labels.write_text("filename,width,height,xmin,ymin,xmax,ymax\n")
    assert main(["vision-eval", str(labels), "--ball-free", "x.json"]) == 2
    assert "--ball-free applies to a video" in capsys.readouterr().err


def test_help_lists_the_vision_commands() -> None:
    r = _run("--help")
    assert (
        r.returncode == 0 and "detect" in r.stdout and "vision-eval" in r.stdout and "vision-fit" in r.stdout
    )


def _labelled(root: Path) -> Path:
    """Six photos of one textured ball r=30 each, with a ball-coloured bar in the ball-free strip."""
    rows = []
    for i in range(6):
        img = draw_ball(clutter(seed=40 + i), 440.0, 240.0, 30.0)
        cv2.rectangle(img, (40, 100 + 30 * i), (300, 130 + 30 * i), (60, 215, 200), -1)
        cv2.imwrite(str(root / f"q{i}.png"), img)
        rows.append(f"q{i}.png,640,480,410,210,471,271")
    labels = root / "labels.csv"
    labels.write_text("filename,width,height,xmin,ymin,xmax,ymax\n" + "\n".join(rows) + "\n")
    return labels


def test_vision_fit_writes_a_model_the_other_commands_use(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    labels = _labelled(tmp_path)
    out = tmp_path / "model.json"
    args = ["vision-fit", str(labels), "--out", str(out), "--cv", "3", "--repeats", "1", "--json", "--quiet"]
    assert main(args) == 0
    rec = json.loads(capsys.readouterr().out)
    assert rec["photos"] == 6 and rec["ball_candidates"] == 6
    assert rec["training_recall_iou50"] == 1.0 and rec["training_false_positive_rate"] == 0.0
    assert rec["mean_held_out_recall_iou50"] == 1.0 and rec["cv_folds"] == 3
    model = json.loads(out.read_text())
    assert model["format"] == "fuzzytrack-ball-model/1" and model["provenance"]["photos"] == 6
    assert main(["vision-eval", str(labels), "--ball-model", str(out), "--json", "--quiet"]) == 0
    ev = json.loads(capsys.readouterr().out)
    assert ev["recall_iou50"] == 1.0 and ev["false_positives"] == 0
    assert main(["detect", str(tmp_path / "q0.png"), "--ball-model", str(out), "--json", "--quiet"]) == 0
    assert json.loads(capsys.readouterr().out)["found"] is True


def test_vision_fit_and_ball_model_bad_input(tmp_path: Path) -> None:
    r = _run("vision-fit", str(tmp_path / "none.csv"))
    assert r.returncode == 1 and r.stderr.strip().splitlines() == [
        f"fuzzytrack vision-fit: error: {tmp_path / 'none.csv'}: no such file"
    ]
    r = _run("vision-fit", str(tmp_path / "none.csv"), "--max-false-positives", "1.5")
    assert r.returncode == 2 and "--max-false-positives must be in [0, 1)" in r.stderr
    bad = tmp_path / "model.json"
    bad.write_text('{"format": "fuzzytrack-ball-model/1", "features": []}')
    r = _run("detect", str(tmp_path), "--ball-model", str(bad))
    assert r.returncode == 1 and len(r.stderr.strip().splitlines()) == 1
    assert str(bad) in r.stderr and "field 'features'" in r.stderr and "Traceback" not in r.stderr
