"""The evaluation on a tiny labelled set whose answers are known by construction."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.vision.scenes import TENNIS_BGR, clutter, draw_ball
from vision import Frame, PaperDetector
from vision.evaluate import evaluate_photos, evaluate_video

HEADER = "filename,width,height,xmin,ymin,xmax,ymax\n"


def _tiny_set(root: Path) -> Path:
    """Four photos: two balls to find, one ball too small to find, one green square as decoy.

    a.png: ball r=30 at (200, 150) -> hit, centre error 0.5 px by construction (see below)
    b.png: ball r=40 at (500, 300) labelled with a box shifted 20 px -> found, IoU < 0.5: a miss
    c.png: ball r=4 (below min_radius_px) -> not found
    d.png: ball r=25 at (100, 400); a ball-coloured disk in the ball-free crop -> false positive
    """
    rows = []
    a = draw_ball(clutter(seed=1), 200.0, 150.0, 30.0)
    cv2.imwrite(str(root / "a.png"), a)
    rows.append("a.png,640,480,170,120,231,181")  # pixels 170..230 -> corners 170..231
    b = draw_ball(clutter(seed=2), 500.0, 300.0, 40.0)
    cv2.imwrite(str(root / "b.png"), b)
    rows.append("b.png,640,480,480,280,561,361")
    c = draw_ball(clutter(seed=3), 320.0, 240.0, 4.0)
    cv2.imwrite(str(root / "c.png"), c)
    rows.append("c.png,640,480,316,236,325,245")
    d = draw_ball(clutter(seed=4), 100.0, 400.0, 25.0)
    draw_ball(d, 450.0, 200.0, 15.0, TENNIS_BGR)  # smaller unlabelled ball right of the box
    cv2.imwrite(str(root / "d.png"), d)
    rows.append("d.png,640,480,75,375,126,426")
    path = root / "labels.csv"
    path.write_text(HEADER + "\n".join(rows) + "\n")
    return path


def test_scores_on_the_tiny_set(tmp_path: Path) -> None:
    res = evaluate_photos(PaperDetector(), _tiny_set(tmp_path), progress=False)
    assert res.images == 4
    assert res.detected == 3  # a, b, d
    assert res.hits == 2  # a and d; b's box is shifted
    assert res.recall == pytest.approx(0.5)
    outcome = {o.filename: o for o in res.outcomes}
    assert outcome["a.png"].hit and not outcome["b.png"].hit and not outcome["c.png"].found
    assert 0.0 < outcome["b.png"].iou < 0.5
    # The centre of gravity of the disk is its centre; the box centre is 0.5 px right and
    # down of it in corner coordinates, exactly what the +0.5 pixel-centre shift removes.
    assert outcome["a.png"].centre_error_px == pytest.approx(0.0, abs=0.3)
    assert res.median_centre_error_px is not None and res.median_centre_error_px < 0.5
    # Negatives: d's largest ball-free strip holds the decoy; the others are clean.
    assert res.negatives == 4 and res.false_positives == 1
    assert outcome["d.png"].crop_found and outcome["d.png"].crop is not None
    assert res.false_positive_rate == pytest.approx(0.25)
    summary = res.summary()
    assert summary["recall_iou50"] == 0.5 and summary["false_positives"] == 1
    assert json.loads(json.dumps(res.to_dict()))["outcomes"][0]["filename"] == "a.png"
    assert "recall at IoU >= 0.5" in res.table()


def test_missing_image_and_wrong_size(tmp_path: Path) -> None:
    path = tmp_path / "labels.csv"
    path.write_text(HEADER + "gone.png,640,480,1,2,30,40\n")
    with pytest.raises(OSError, match=r"gone\.png: image named in the labels file does not exist"):
        evaluate_photos(PaperDetector(), path, progress=False)
    cv2.imwrite(str(tmp_path / "gone.png"), clutter(100, 100))
    with pytest.raises(ValueError, match=r"gone\.png is 100x100, the labels say 640x480"):
        evaluate_photos(PaperDetector(), path, progress=False)


def test_video_evaluation_on_constructed_frames(tmp_path: Path) -> None:
    frames = []
    for k in range(20):
        img = clutter(seed=5)
        if not 8 <= k <= 11:  # frames 8..11 are ball-free
            draw_ball(img, 100.0 + 10 * k, 240.0, 30.0)
        frames.append(Frame(k, k / 20.0, img, "constructed"))
    res = evaluate_video(PaperDetector(), frames, [(8, 11)], name="constructed", progress=False)
    assert res.frames == 20 and res.in_view_frames == 16 and res.ball_free_frames == 4
    assert res.in_view_detected == 16 and res.ball_free_detected == 0
    assert res.detection_rate == pytest.approx(0.8)
    assert res.stretches == [{"first": 8, "last": 11, "frames": 4, "detected": 0}]
    assert "ball-free frames 8..11: 0 detection(s)" in res.table()
    with pytest.raises(ValueError, match="starts after the video's last frame 19"):
        evaluate_video(PaperDetector(), frames, [(30, 40)], progress=False)


def test_detector_is_reset_between_photos(tmp_path: Path) -> None:
    path = _tiny_set(tmp_path)

    class Counting(PaperDetector):
        resets = 0

        def reset(self) -> None:
            Counting.resets += 1

    evaluate_photos(Counting(), path, progress=False)
    assert Counting.resets >= 8  # before each photo and each crop
    assert np.isfinite(Counting.resets)
