"""Fixtures of the robot link tests: the host-built firmware and the PIC hex for gpsim."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest

from fuzzytrack.pic.build import build
from fuzzytrack.pic.toolchain import FIRMWARE_DIR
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
    """A copy of the PIC16F877A hex (built when missing), safe from rebuilds during the session."""
    hex_path = FIRMWARE_DIR / "build" / "16f877a" / "fw.hex"
    if not hex_path.is_file():
        try:
            hex_path = build("16f877a").hex_path
        except OSError as exc:
            pytest.skip(f"cannot build the PIC hex here: {str(exc).splitlines()[-1]}")
    copy = tmp_path_factory.mktemp("pic") / "fw16f877a.hex"
    shutil.copyfile(hex_path, copy)
    return copy
