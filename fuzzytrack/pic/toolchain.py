"""The PIC toolchain and the two chips: where the tools are, what each part offers.

The PIC toolchain (SDCC with the pic14/pic16 ports, gputils, gpsim) is installed
by ``bash firmware/toolchain/install.sh`` into ``/opt/fuzzytrack-pic`` (or
``$FUZZYTRACK_PIC_PREFIX``).  This module is the one home of the facts every
driver of it needs: the prefix (:func:`pic_prefix`), the tool lookup
(:func:`find_toolchain`, :func:`find_gpsim`), the error they raise when a tool
is missing (:class:`ToolchainError`, naming the install command), the supported
parts (:data:`TARGETS`, :data:`CHIPS`), the boards' clock and the UART line rate.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Final

__all__ = [
    "CHIPS",
    "CRYSTAL_HZ",
    "FCY_HZ",
    "FIRMWARE_DIR",
    "INSTALL_COMMAND",
    "TARGETS",
    "UART_BAUD",
    "UART_BYTE_CYCLES",
    "UART_BYTE_S",
    "Target",
    "Toolchain",
    "ToolchainError",
    "find_gpsim",
    "find_toolchain",
    "firmware_dir",
    "get_target",
    "pic_prefix",
]


def firmware_dir() -> Path:
    """The firmware source folder (with ``pic.mk`` and the ``Makefile``).

    ``$FUZZYTRACK_FIRMWARE_DIR`` when set; else ``firmware/`` of the checkout this package
    runs from; else the copy an installed wheel ships as ``fuzzytrack/_firmware`` (builds
    then write ``build/`` inside it: point ``FUZZYTRACK_FIRMWARE_DIR`` at a copy when the
    installation is read-only).  When none exists, the checkout's path is returned and
    the builds say what is missing.
    """
    env = os.environ.get("FUZZYTRACK_FIRMWARE_DIR")
    if env:
        return Path(env)
    package = Path(__file__).resolve().parents[1]
    checkout = package.parent / "firmware"
    shipped = package / "_firmware"
    if not (checkout / "pic.mk").is_file() and (shipped / "pic.mk").is_file():
        return shipped
    return checkout


#: The firmware sources: :func:`firmware_dir` when the package was imported.
FIRMWARE_DIR: Final = firmware_dir()
#: The command that installs the PIC toolchain (run from the repository root).
INSTALL_COMMAND: Final = "bash firmware/toolchain/install.sh"
#: Crystal of both boards (firmware/hal/pic/pic_board.h).
CRYSTAL_HZ: Final = 20_000_000
#: Instruction clock: Fosc / 4 per instruction cycle, 200 ns each.
FCY_HZ: Final = CRYSTAL_HZ // 4
#: The UART line rate of the firmware (firmware/PROTOCOL.md: 9600 8N1).
UART_BAUD: Final = 9600
#: One byte on the line: 10 bits of 8N1 (1.04 ms).
UART_BYTE_S: Final = 10 / UART_BAUD
#: One byte on the line in instruction cycles (5208 at 5 MHz).
UART_BYTE_CYCLES: Final = 10 * FCY_HZ // UART_BAUD


@dataclass(frozen=True, slots=True)
class Target:
    """One supported PIC.

    Parameters
    ----------
    name : str
        ``TARGET=`` value of the firmware Makefile, e.g. ``"16f877a"``.
    gpsim_processor : str
        gpsim's processor type, e.g. ``"p16f877a"``.
    gpr_ranges : tuple of (int, int)
        Inclusive data-memory address ranges of general-purpose RAM; linker
        sections outside them are special-function registers.
    output_register : str
        The register the firmware writes STEP/DIR through (``portb`` on the
        16F877A, ``latb`` on the PIC18).
    flash_budget_words, ram_budget_bytes, fuzzy_budget_cycles : int
        The project's budgets for this part.
    """

    name: str
    gpsim_processor: str
    gpr_ranges: tuple[tuple[int, int], ...]
    output_register: str
    flash_budget_words: int
    ram_budget_bytes: int
    fuzzy_budget_cycles: int

    @property
    def chip(self) -> str:
        """The part's name as users write it, e.g. ``"pic16f877a"``."""
        return f"pic{self.name}"


#: The two boards: a PIC16F877A (SDCC pic14) and a PIC18F4550 (SDCC pic16).
TARGETS: Final[dict[str, Target]] = {
    "16f877a": Target(
        name="16f877a",
        gpsim_processor="p16f877a",
        # Banks 0..3 general-purpose registers (0x70-0x7F is shared by all banks).
        gpr_ranges=((0x020, 0x07F), (0x0A0, 0x0EF), (0x110, 0x16F), (0x190, 0x1EF)),
        output_register="portb",
        # The whole part: 8,192 program words in four 2,048-word pages (SDCC's pic14 code
        # selects the page before every call, so code past page 0 costs no extra words)
        # and 368 bytes of RAM in four banks; firmware/README.md, "Resources".
        flash_budget_words=8192,
        ram_budget_bytes=368,
        fuzzy_budget_cycles=1500,
    ),
    "18f4550": Target(
        name="18f4550",
        gpsim_processor="p18f4550",
        # 2 KiB of GPR (0x400-0x7FF doubles as USB RAM, unused here); SFRs from 0xF60.
        gpr_ranges=((0x000, 0x7FF),),
        output_register="latb",
        flash_budget_words=16384,
        ram_budget_bytes=2048,
        fuzzy_budget_cycles=400,
    ),
}

#: The parts by their chip names (``--chip`` values): ``("pic16f877a", "pic18f4550")``.
CHIPS: Final[tuple[str, ...]] = tuple(t.chip for t in TARGETS.values())


class ToolchainError(OSError):
    """A PIC tool is missing; the message names it and the install command."""


def get_target(name: str) -> Target:
    """The part named ``name`` (``"16f877a"``, ``"pic16f877a"``, any case).

    Raises
    ------
    ValueError
        Not one of :data:`TARGETS`.
    """
    key = name.lower().removeprefix("pic")
    if key not in TARGETS:
        raise ValueError(f"target must be one of {', '.join(TARGETS)}, got {name!r}")
    return TARGETS[key]


def pic_prefix() -> Path:
    """The toolchain prefix: ``$FUZZYTRACK_PIC_PREFIX`` or ``/opt/fuzzytrack-pic``."""
    return Path(os.environ.get("FUZZYTRACK_PIC_PREFIX", "/opt/fuzzytrack-pic"))


@dataclass(frozen=True, slots=True)
class Toolchain:
    """Paths of the tools.

    Parameters
    ----------
    sdcc : Path
        SDCC with the pic14/pic16 ports.
    gplink : Path
        gputils' linker (SDCC calls it; it must be on ``PATH``).
    gpsim : Path or None
        The simulator, when it was asked for.
    """

    sdcc: Path
    gplink: Path
    gpsim: Path | None


def _missing(tool: str, detail: str) -> ToolchainError:
    return ToolchainError(f"{tool} not found ({detail}): install the PIC toolchain with `{INSTALL_COMMAND}`")


def find_gpsim() -> Path:
    """Locate gpsim: the prefix's ``bin/`` first, then ``PATH``.

    Raises
    ------
    ToolchainError
        gpsim is missing.
    """
    prefix = pic_prefix()
    g = prefix / "bin" / "gpsim"
    gp = str(g) if g.is_file() else shutil.which("gpsim")
    if gp is None:
        raise _missing("gpsim", f"looked in {prefix / 'bin'} and PATH")
    return Path(gp)


def find_toolchain(*, need_gpsim: bool = False) -> Toolchain:
    """Locate SDCC (prefix first, then ``PATH``), gplink and optionally gpsim.

    Parameters
    ----------
    need_gpsim : bool
        Also require gpsim.

    Returns
    -------
    Toolchain

    Raises
    ------
    ToolchainError
        A tool is missing.
    """
    prefix = pic_prefix()
    sdcc = prefix / "bin" / "sdcc"
    if not sdcc.is_file():
        found = shutil.which("sdcc")
        # Debian's own sdcc package lacks the PIC ports: only accept one that has them.
        if found is None or not _sdcc_has_pic(Path(found)):
            raise _missing("sdcc with the pic14/pic16 ports", f"looked in {prefix / 'bin'} and PATH")
        sdcc = Path(found)
    gplink = shutil.which("gplink")
    if gplink is None:
        raise _missing("gplink (gputils)", "not on PATH")
    return Toolchain(sdcc=sdcc, gplink=Path(gplink), gpsim=find_gpsim() if need_gpsim else None)


def _sdcc_has_pic(sdcc: Path) -> bool:
    try:
        r = subprocess.run([str(sdcc), "--version"], capture_output=True, text=True, timeout=20, check=False)
    except OSError:
        return False
    return "pic14" in r.stdout + r.stderr
