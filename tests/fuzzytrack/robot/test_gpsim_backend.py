"""The gpsim back end's choice of hex: a hex older than its sources is rebuilt, not run."""

from __future__ import annotations

import os
from pathlib import Path

from fuzzytrack.robot.backends.gpsim import _is_current


def _tree(root: Path) -> Path:
    sources = ("src/control.c", "hal/pic/hal_pic.c", "include/hal.h", "generated/fuzzy_tables.c", "Makefile")
    for rel in sources:
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text("x\n", encoding="utf-8")
        os.utime(root / rel, (1_000, 1_000))
    hex_file = root / "build" / "16f877a" / "fw.hex"
    hex_file.parent.mkdir(parents=True)
    hex_file.write_text(":00000001FF\n", encoding="utf-8")
    os.utime(hex_file, (2_000, 2_000))
    return hex_file


def test_a_hex_newer_than_its_sources_is_used(tmp_path: Path) -> None:
    assert _is_current(_tree(tmp_path), tmp_path)


def test_a_hex_older_than_one_source_is_not(tmp_path: Path) -> None:
    hex_file = _tree(tmp_path)
    os.utime(tmp_path / "src" / "control.c", (3_000, 3_000))  # e.g. a protocol change pulled in
    assert not _is_current(hex_file, tmp_path)
    os.utime(tmp_path / "src" / "control.c", (1_000, 1_000))
    os.utime(tmp_path / "generated" / "fuzzy_tables.c", (3_000, 3_000))  # new tables
    assert not _is_current(hex_file, tmp_path)


def test_a_missing_hex_is_not_current(tmp_path: Path) -> None:
    assert not _is_current(tmp_path / "build" / "16f877a" / "fw.hex", tmp_path)
