"""Fixtures of the robot link tests: the host-built firmware and the PIC hex for gpsim."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest

from fuzzytrack.pic.build import build
from fuzzytrack.pic.toolchain import FIRMWARE_DIR
from fuzzytrack.robot.backends.gpsim import _is_current
from fuzzytrack.robot.backends.host import HostFirmware


@pytest.fixture(scope="session")
def host_lib() -> Path:
    """``libfwhost.so``, built with ``make -C firmware host-lib`` (incremental) for this session."""
    if not (FIRMWARE_DIR / "Makefile").is_file():
        pytest.skip("needs the firmware sources (firmware/Makefile) to build libfwhost.so")
    return HostFirmware(rebuild=True).path


@pytest.fixture
def host_firmware(host_lib: Path) -> Iterator[HostFirmware]:
    """The firmware's portable logic, freshly reset (one chip per process: see HostFirmware)."""
    fw = HostFirmware(host_lib)
    fw.reset()
    yield fw
    fw.close()


@pytest.fixture(scope="session")
def pic_hex(pic_toolchain: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A copy of the PIC16F877A hex and its ``.cod`` symbols, safe from rebuilds during the session.

    Built when missing or older than any of its sources (as the gpsim back end's default
    hex is), so a checkout that moved on never tests a stale image; the symbols come too,
    so the back end runs as it does on its default hex (boot, reset and rate readback).
    """
    hex_path = FIRMWARE_DIR / "build" / "16f877a" / "fw.hex"
    if not _is_current(hex_path):
        try:
            hex_path = build("16f877a").hex_path
        except OSError as exc:
            pytest.skip(f"cannot build the PIC hex here: {str(exc).splitlines()[-1]}")
    folder = tmp_path_factory.mktemp("pic")
    copy = folder / "fw16f877a.hex"
    shutil.copyfile(hex_path, copy)
    if hex_path.with_suffix(".cod").is_file():
        shutil.copyfile(hex_path.with_suffix(".cod"), copy.with_suffix(".cod"))
    return copy
