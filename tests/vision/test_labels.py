"""The ground truth (vision.labels): labels files, ball-free crops and video stretches."""

from __future__ import annotations

from pathlib import Path

import pytest

from vision.labels import ball_free_crop, box_iou, load_ball_free, load_labels

HEADER = "filename,width,height,xmin,ymin,xmax,ymax\n"


def test_damaged_rows_are_left_out_or_strict(tmp_path: Path) -> None:
    path = tmp_path / "labels.csv"
    rows = ["a.png,640,480,170,120,230,180", "b.png,640,480,10,10,50,50", "a.png,640,480,300,10,200,50"]
    path.write_text(HEADER + "\n".join(rows) + "\n")  # line 4: xmin > xmax, a.png left out
    ls = load_labels(path)
    assert [i.filename for i in ls.images] == ["b.png"]
    assert ls.damaged == ["labels.csv line 4: a.png: xmin 300.0 is not less than xmax 200.0"]
    with pytest.raises(ValueError, match=r"line 4: a\.png: xmin 300\.0"):
        load_labels(path, strict=True)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("filename,width,xmin\n", "missing column.s. height, ymin, xmax, ymax"),
        (HEADER + "a.png,640,480,1,2,x3,4\n", "line 2: xmax must be a number, got 'x3'"),
        (HEADER + "a.png,0,480,1,2,3,4\n", "line 2: width and height must be positive"),
        (HEADER, "no label rows"),
        (HEADER + ",640,480,1,2,3,4\n", "line 2: filename is empty"),
    ],
)
def test_malformed_labels_name_line_and_field(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "labels.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        load_labels(path)


def test_ball_free_crop_and_iou() -> None:
    assert ball_free_crop(640, 480, [(100, 100, 200, 200)]) == (204, 0, 640, 480)  # right strip
    assert ball_free_crop(640, 480, [(500, 100, 600, 200)]) == (0, 0, 496, 480)  # left strip
    assert ball_free_crop(100, 100, [(10, 10, 90, 90)]) is None  # no strip of 64 px
    assert box_iou((0, 0, 10, 10), (5, 0, 15, 10)) == pytest.approx(50 / 150)
    assert box_iou((0, 0, 10, 10), (20, 20, 30, 30)) == 0.0


def test_ball_free_files(tmp_path: Path) -> None:
    spans = load_ball_free()
    assert spans[0] == (0, 26) and all(a <= b for a, b in spans)
    bad = tmp_path / "free.json"
    bad.write_text('{"ball_free": [[5, 2]]}')
    with pytest.raises(ValueError, match=r"\[5, 2\] must have 0 <= first <= last"):
        load_ball_free(bad)
    bad.write_text('{"stretches": []}')
    with pytest.raises(ValueError, match="need"):
        load_ball_free(bad)
