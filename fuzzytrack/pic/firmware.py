"""Build the PIC firmware with SDCC and measure it in gpsim.

The PIC toolchain (SDCC with the pic14/pic16 ports, gputils, gpsim) is installed
by ``bash firmware/toolchain/install.sh`` into ``/opt/fuzzytrack-pic`` (or
``$FUZZYTRACK_PIC_PREFIX``).  This module drives it:

* :func:`build` runs ``make -C firmware TARGET=<target>`` and reads the linker
  map (:func:`parse_map`) for flash words and data RAM bytes;
* :func:`bench` builds the cycle-count bench firmware
  (``firmware/hal/pic/bench_pic.c``), runs it headless in gpsim with breakpoints
  on its marker functions and reads gpsim's instruction-cycle counter;
* :class:`GpsimScript`, :func:`run_gpsim` and the parsers below are the small
  gpsim toolkit the firmware tests use (UART bytes through gpsim's ``usart``
  module, cycle-stamped register-write logs of the STEP/DIR port).

Every function that needs a tool raises :class:`ToolchainError` naming the
missing tool and the install command when it is absent.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Final

__all__ = [
    "FIRMWARE_DIR",
    "INSTALL_COMMAND",
    "TARGETS",
    "BenchResult",
    "BuildError",
    "BuildResult",
    "CycleStat",
    "GpsimScript",
    "MapUsage",
    "RegisterWrite",
    "Target",
    "Toolchain",
    "ToolchainError",
    "bench",
    "build",
    "find_toolchain",
    "parse_breaks",
    "parse_cycles",
    "parse_map",
    "parse_map_symbols",
    "parse_register_log",
    "parse_uart_bytes",
    "pic_prefix",
    "run_gpsim",
]

#: The firmware sources beside the ``robot`` package in a checkout.
FIRMWARE_DIR: Final = Path(__file__).resolve().parents[2] / "firmware"
#: The command that installs the PIC toolchain (run from the repository root).
INSTALL_COMMAND: Final = "bash firmware/toolchain/install.sh"
#: Instruction clock of both boards: 20 MHz crystal / 4.
FCY_HZ: Final = 5_000_000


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


#: The two boards: a PIC16F877A (SDCC pic14) and a PIC18F4550 (SDCC pic16).
TARGETS: Final[dict[str, Target]] = {
    "16f877a": Target(
        name="16f877a",
        gpsim_processor="p16f877a",
        # Banks 0..3 general-purpose registers (0x70-0x7F is shared by all banks).
        gpr_ranges=((0x020, 0x07F), (0x0A0, 0x0EF), (0x110, 0x16F), (0x190, 0x1EF)),
        output_register="portb",
        flash_budget_words=2048,
        ram_budget_bytes=128,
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


class ToolchainError(OSError):
    """A PIC tool is missing; the message names it and the install command."""


class BuildError(OSError):
    """``make`` failed; the message carries the command and the end of its output."""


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
    gpsim: Path | None = None
    if need_gpsim:
        g = prefix / "bin" / "gpsim"
        gp = str(g) if g.is_file() else shutil.which("gpsim")
        if gp is None:
            raise _missing("gpsim", f"looked in {prefix / 'bin'} and PATH")
        gpsim = Path(gp)
    return Toolchain(sdcc=sdcc, gplink=Path(gplink), gpsim=gpsim)


def _sdcc_has_pic(sdcc: Path) -> bool:
    try:
        r = subprocess.run([str(sdcc), "--version"], capture_output=True, text=True, timeout=20, check=False)
    except OSError:
        return False
    return "pic14" in r.stdout + r.stderr


def _target(name: str) -> Target:
    key = name.lower().removeprefix("pic")
    if key not in TARGETS:
        raise ValueError(f"target must be one of {', '.join(TARGETS)}, got {name!r}")
    return TARGETS[key]


# ---------------------------------------------------------------------------
# Linker map
# ---------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class MapUsage:
    """Memory used by one linked image.

    Parameters
    ----------
    flash_words : int
        Program-memory words of code and constant data (configuration words
        and ID locations excluded).
    ram_bytes : int
        General-purpose RAM bytes reserved by the image: variables, compiler
        temporaries, SDCC's shared pseudo-registers and (PIC18) the software
        stack section.
    ram_by_section : dict of str to int
        The RAM bytes per linker section, for reports.
    """

    flash_words: int
    ram_bytes: int
    ram_by_section: dict[str, int] = field(default_factory=dict)


_SECTION_ROW = re.compile(
    r"^\s*(\S+)\s+(code|romdata|udata|idata|udata_ovr|udata_shr|udata_acs)"
    r"\s+(0x[0-9a-fA-F]+)\s+(program|data)\s+(0x[0-9a-fA-F]+)\s*$"
)


def parse_map(map_path: str | Path, target: str) -> MapUsage:
    """Flash words and RAM bytes from a gplink map file (``-Wl,-m``).

    gplink lists every section with its type, start address, memory and size
    in bytes.  Program-memory words are 2 bytes on both cores (14-bit words on
    pic14 are stored as 2 bytes); sections at or above the configuration area
    (0x2000 words on pic14, 0x200000 bytes on pic16) are not flash.  Data
    sections count when they start in general-purpose RAM
    (:attr:`Target.gpr_ranges`); the device library's absolute sections for
    special-function registers do not.

    Parameters
    ----------
    map_path : path
        The ``.map`` file.
    target : str
        ``"16f877a"`` or ``"18f4550"``.

    Returns
    -------
    MapUsage

    Raises
    ------
    ValueError
        The file has no section table (not a gplink map).
    """
    t = _target(target)
    text = Path(map_path).read_text(encoding="utf-8", errors="replace")
    head = text.split("Symbols - Sorted by Name")[0]
    config_start = 0x2000 if t.name.startswith("16") else 0x200000
    flash_bytes = 0
    ram: dict[str, int] = {}
    rows = 0
    for line in head.splitlines():
        m = _SECTION_ROW.match(line)
        if m is None:
            continue
        rows += 1
        name, _kind, addr_s, where, size_s = m.groups()
        addr, size = int(addr_s, 16), int(size_s, 16)
        if where == "program":
            if addr < config_start:
                flash_bytes += size
        elif any(lo <= addr <= hi for lo, hi in t.gpr_ranges):
            ram[name] = ram.get(name, 0) + size
    if rows == 0:
        raise ValueError(f"{map_path}: no section table found (expected a gplink map written with -Wl,-m)")
    return MapUsage(flash_words=flash_bytes // 2, ram_bytes=sum(ram.values()), ram_by_section=ram)


_SYMBOL_ROW = re.compile(r"^\s*(\S+)\s+(0x[0-9a-fA-F]+)\s+(program|data)\s+(?:extern|static)\b")


def parse_map_symbols(map_path: str | Path, *, memory: str = "program") -> dict[str, int]:
    """Symbol addresses from a gplink map (e.g. ``{"_main": 0x123}``).

    gpsim reports a breakpoint by program address; these addresses tell which
    symbol was hit.  On pic16 the program addresses are byte addresses, as
    gpsim prints them.

    Parameters
    ----------
    map_path : path
        The ``.map`` file.
    memory : {'program', 'data'}
        Which address space.
    """
    if memory not in ("program", "data"):
        raise ValueError(f"memory must be 'program' or 'data', got {memory!r}")
    text = Path(map_path).read_text(encoding="utf-8", errors="replace")
    out: dict[str, int] = {}
    for line in text.split("Symbols - Sorted by Name", 1)[-1].splitlines():
        m = _SYMBOL_ROW.match(line)
        if m is not None and m.group(3) == memory:
            out.setdefault(m.group(1), int(m.group(2), 16))
    return out


# ---------------------------------------------------------------------------
# Build
# ---------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class BuildResult:
    """One PIC build.

    Parameters
    ----------
    target : str
        ``"16f877a"`` or ``"18f4550"``.
    flash_words : int
        Program memory used (see :func:`parse_map`).
    ram_bytes : int
        General-purpose RAM reserved.
    hex_path, map_path, cod_path : Path
        ``fw.hex`` (Intel hex), ``fw.map`` (gplink map), ``fw.cod`` (gpsim symbols).
    tables_dir : Path
        Where ``fuzzy_tables.c`` came from.
    ram_by_section : dict of str to int
        RAM per linker section.
    """

    target: str
    flash_words: int
    ram_bytes: int
    hex_path: Path
    map_path: Path
    cod_path: Path
    tables_dir: Path
    ram_by_section: dict[str, int] = field(default_factory=dict)

    @property
    def budget(self) -> Target:
        """The target's budgets."""
        return TARGETS[self.target]


def build(
    target: str,
    tables_dir: str | Path | None = None,
    *,
    bench: bool = False,
    firmware_dir: str | Path | None = None,
    extra_cflags: str = "",
    timeout_s: float = 900.0,
) -> BuildResult:
    """Build the firmware for one PIC with SDCC and read its memory use.

    Runs ``make -C firmware TARGET=<target> TABLES=<tables_dir> [BENCH=1]``
    with the toolchain's SDCC and parses the linker map.

    Parameters
    ----------
    target : {'16f877a', '18f4550'}
    tables_dir : path, optional
        Folder with ``fuzzy_tables.c``/``.h``; default ``firmware/generated``.
    bench : bool
        Build the cycle-count bench (``build/<target>-bench/``) instead.
    firmware_dir : path, optional
        The firmware source folder; default the checkout's ``firmware/``.
    extra_cflags : str
        Extra SDCC flags (``PIC_EXTRA_CFLAGS``).
    timeout_s : float
        Limit for the whole ``make``.

    Returns
    -------
    BuildResult

    Raises
    ------
    ToolchainError
        SDCC or gputils is missing.
    BuildError
        The build failed.
    ValueError
        Unknown target.
    """
    t = _target(target)
    tools = find_toolchain()
    fw = Path(firmware_dir) if firmware_dir is not None else FIRMWARE_DIR
    if not (fw / "pic.mk").is_file():
        raise BuildError(f"{fw / 'pic.mk'} not found: build() needs the fuzzytrack source checkout")
    tables = Path(tables_dir).resolve() if tables_dir is not None else (fw / "generated").resolve()
    if not (tables / "fuzzy_tables.c").is_file():
        raise BuildError(
            f"{tables / 'fuzzy_tables.c'} not found: generate the tables first "
            f"(fuzzytrack codegen --out {tables}) or pass another tables folder"
        )
    cmd = [
        "make",
        "-C",
        str(fw),
        f"TARGET={t.name}",
        f"TABLES={tables}",
        f"BENCH={1 if bench else 0}",
        f"SDCC={tools.sdcc}",
        "pic",
    ]
    if extra_cflags:
        cmd.append(f"PIC_EXTRA_CFLAGS={extra_cflags}")
    env = dict(os.environ)
    env["PATH"] = f"{tools.sdcc.parent}{os.pathsep}{env.get('PATH', '')}"
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s, check=False, env=env)
    except subprocess.TimeoutExpired as exc:
        raise BuildError(f"`{' '.join(cmd)}` did not finish within {timeout_s:g} s") from exc
    out_dir = fw / "build" / (f"{t.name}-bench" if bench else t.name)
    hex_path, map_path, cod_path = out_dir / "fw.hex", out_dir / "fw.map", out_dir / "fw.cod"
    if r.returncode != 0 or not hex_path.is_file() or not map_path.is_file():
        tail = "\n".join((r.stdout + r.stderr).strip().splitlines()[-25:])
        raise BuildError(f"`{' '.join(cmd)}` failed (exit {r.returncode}):\n{tail}")
    usage = parse_map(map_path, t.name)
    return BuildResult(
        target=t.name,
        flash_words=usage.flash_words,
        ram_bytes=usage.ram_bytes,
        hex_path=hex_path,
        map_path=map_path,
        cod_path=cod_path,
        tables_dir=tables,
        ram_by_section=usage.ram_by_section,
    )


# ---------------------------------------------------------------------------
# gpsim
# ---------------------------------------------------------------------------


class GpsimScript:
    """A gpsim command script, built up line by line.

    gpsim runs it with ``gpsim -i -s fw.cod -c script``; it does not exit when
    its input ends, so :meth:`text` always ends with ``quit``, and
    :func:`run_gpsim` runs it under a timeout.

    Parameters
    ----------
    target : str
        ``"16f877a"`` or ``"18f4550"``.
    """

    def __init__(self, target: str) -> None:
        self.target = _target(target)
        self.lines: list[str] = []
        if self.target.name == "18f4550":
            # SDCC's pic16 start-up code clears RAM up to 0xEFF, past the
            # implemented 2 KiB; gpsim would stop on each such write.
            self.lines.append("BreakOnInvalidRegisterWrite = false")

    def add(self, *lines: str) -> GpsimScript:
        """Append raw commands."""
        self.lines.extend(lines)
        return self

    def usart(self, *, baud: int = 9600) -> GpsimScript:
        """Attach gpsim's ``usart`` module ``U1`` to RC6 (chip TX) and RC7 (chip RX).

        Bytes the chip sends are printed as ``<XX>`` (``U1.console``/``U1.hex``).
        """
        return self.add(
            "module library libgpsim_modules",
            "module load usart U1",
            "node chip_tx",
            "node chip_rx",
            "attach chip_tx portc6 U1.RXPIN",
            "attach chip_rx portc7 U1.TXPIN",
            f"U1.txbaud = {baud}",
            f"U1.rxbaud = {baud}",
            "U1.console = true",
            "U1.hex = true",
        )

    def break_exec(self, symbol: str) -> GpsimScript:
        """Break when the instruction at ``symbol`` is about to execute."""
        return self.add(f"break e {symbol}")

    def break_cycle(self, cycle: int) -> GpsimScript:
        """Break when the cycle counter reaches ``cycle`` (absolute)."""
        return self.add(f"break c {int(cycle)}")

    def run(self) -> GpsimScript:
        """Run until a breakpoint."""
        return self.add("run")

    def run_until(self, cycle: int) -> GpsimScript:
        """Run until the absolute cycle ``cycle`` (a cycle breakpoint plus ``run``)."""
        return self.break_cycle(cycle).run()

    def print_cycles(self) -> GpsimScript:
        """Print the cycle counter (``cycles``)."""
        return self.add("cycles")

    def send(self, data: bytes | Iterable[int]) -> GpsimScript:
        """Queue bytes for ``U1`` to shift into the chip at the line rate."""
        return self.add(*(f"U1.tx = 0x{b & 0xFF:02X}" for b in data))

    def log_writes(self, path: str | Path, register: str) -> GpsimScript:
        """Log every write to ``register`` with its cycle stamp into ``path``."""
        return self.add(f"log on {path}", f"log w {register}")

    def text(self) -> str:
        """The script, ending with ``quit``."""
        lines = list(self.lines)
        if not lines or lines[-1] != "quit":
            lines.append("quit")
        return "\n".join(lines) + "\n"


def run_gpsim(
    cod_path: str | Path,
    script: GpsimScript | str,
    *,
    timeout_s: float = 120.0,
    workdir: str | Path | None = None,
) -> str:
    """Run gpsim headless on a ``.cod`` file with a script; return its output.

    Parameters
    ----------
    cod_path : path
        The firmware's ``fw.cod`` (program and symbols).
    script : GpsimScript or str
        Commands; a string must end with ``quit`` itself.
    timeout_s : float
        Wall-clock limit.
    workdir : path, optional
        Where the script file is written; default a temporary folder.

    Returns
    -------
    str
        gpsim's stdout and stderr.

    Raises
    ------
    ToolchainError
        gpsim is missing.
    OSError
        gpsim did not finish in time, or exited with an error.
    """
    tools = find_toolchain(need_gpsim=True)
    assert tools.gpsim is not None
    text = script.text() if isinstance(script, GpsimScript) else script
    with tempfile.TemporaryDirectory(prefix="fuzzytrack_gpsim_") as tmp:
        stc = Path(workdir or tmp) / "script.stc"
        stc.write_text(text, encoding="utf-8")
        cmd = [str(tools.gpsim), "-i", "-s", str(cod_path), "-c", str(stc)]
        try:
            r = subprocess.run(
                cmd, capture_output=True, text=True, timeout=timeout_s, check=False, stdin=subprocess.DEVNULL
            )
        except subprocess.TimeoutExpired as exc:
            raise OSError(f"gpsim did not finish within {timeout_s:g} s (`{' '.join(cmd)}`)") from exc
    out = r.stdout + r.stderr
    if r.returncode != 0:
        raise OSError(f"gpsim exited with {r.returncode}:\n" + "\n".join(out.splitlines()[-20:]))
    return out


_UART_BYTE = re.compile(r"<([0-9A-Fa-f]{2})>")
# ``cycles`` prints "N = 0x..."; gpsim may put a source line number and its
# prompt in front ("372: **gpsim> 117130 = 0x0001C98A").
_CYCLES = re.compile(r"(?:^|\s)(\d+) = 0x[0-9A-Fa-f]+\s*$", re.MULTILINE)
_BREAK_AT = re.compile(r"Execution at \S*?\((0x[0-9A-Fa-f]+)\)")


def parse_uart_bytes(output: str) -> bytes:
    """Bytes the chip sent, as printed by ``U1`` in hex mode (``<5A><01>...``)."""
    return bytes(int(h, 16) for h in _UART_BYTE.findall(output))


def parse_cycles(output: str) -> list[int]:
    """Every value printed by the ``cycles`` command, in order."""
    return [int(v) for v in _CYCLES.findall(output)]


def parse_breaks(output: str) -> list[int]:
    """Program addresses of the execution breakpoints hit, in order."""
    return [int(a, 16) for a in _BREAK_AT.findall(output)]


@dataclass(frozen=True, slots=True)
class RegisterWrite:
    """One logged register write: cycle stamp and the new value."""

    cycle: int
    value: int


_LOG_INSN = re.compile(r"^0x([0-9A-Fa-f]{8,16})\s+\S+\s+0x[0-9A-Fa-f]+")
_LOG_WRITE = re.compile(r"Wrote: 0x([0-9A-Fa-f]+) to (\S+?)\((0x[0-9A-Fa-f]+)\)")


def parse_register_log(path: str | Path, register: int | str) -> list[RegisterWrite]:
    """Writes to one register from a gpsim ``log on`` file.

    gpsim's log prints each logged instruction as a line starting with the
    64-bit cycle counter, followed by ``Wrote: 0xVV to NAME(0xADDR) was ...``
    lines; the write takes the cycle of the instruction line above it.

    Parameters
    ----------
    path : path
        The log file.
    register : int or str
        The register's data address, or its name as gpsim prints it (e.g.
        ``"_step_ramp_div"``).
    """
    writes: list[RegisterWrite] = []
    cycle = -1
    for line in Path(path).read_text(encoding="utf-8", errors="replace").splitlines():
        m = _LOG_INSN.match(line)
        if m is not None:
            cycle = int(m.group(1), 16)
            continue
        w = _LOG_WRITE.search(line)
        if w is None or cycle < 0:
            continue
        hit = w.group(2) == register if isinstance(register, str) else int(w.group(3), 16) == register
        if hit:
            writes.append(RegisterWrite(cycle=cycle, value=int(w.group(1), 16)))
    return writes


# ---------------------------------------------------------------------------
# Bench
# ---------------------------------------------------------------------------

#: Inputs of ``bench_pic.c`` (``bench_x``/``bench_box``), in order.
BENCH_POINTS: Final[tuple[tuple[int, int], ...]] = (
    (0, 60),
    (28, 60),
    (-28, 60),
    (100, 40),
    (-100, 100),
    (10, 150),
    (-60, 240),
    (127, 5),
    (-128, 255),
)
_BENCH_TICKS = 16


@dataclass(frozen=True, slots=True)
class CycleStat:
    """Instruction cycles of one measured operation over several inputs."""

    min: int
    mean: float
    max: int
    samples: tuple[int, ...]

    @classmethod
    def of(cls, samples: Sequence[int]) -> CycleStat:
        """Summarise ``samples`` (at least one)."""
        vals = tuple(samples)
        return cls(min=min(vals), mean=sum(vals) / len(vals), max=max(vals), samples=vals)

    def micros(self) -> float:
        """The maximum in microseconds at 5 MHz instruction clock."""
        return self.max / FCY_HZ * 1e6


@dataclass(frozen=True, slots=True)
class BenchResult:
    """Instruction cycles measured in gpsim on the bench firmware.

    Parameters
    ----------
    target : str
    fis_eval : CycleStat
        ``fis_eval_q()`` (the generated interpolation) alone, over :data:`BENCH_POINTS`.
    crisp_control, fuzzy_control : CycleStat or None
        The controller's share of a measurement frame: from the entry of
        ``ctl_measurement()`` to the entry of ``stepper_set_targets()``
        (crisp rule resp. ``fis_eval`` plus the flag handling); None when the
        firmware has no such symbols.
    crisp_frame, fuzzy_frame : CycleStat
        One measurement frame's whole control update: the frame's last (CRC)
        byte through ``app_rx_byte()`` plus the ``app_poll()`` that runs the
        controller, sets the stepper targets and queues the CRC'd 9-byte reply.
    rate_frame : CycleStat
        The same for a rate frame (host-side fuzzy).
    tick : CycleStat
        ``app_tick()`` (the timer interrupt's work without the context save).
    crc8_byte_cycles : int
        One ``proto_crc_byte()`` call: the per-byte CRC cost.
    calibration_cycles : int
        Cost of an empty ``bench_begin(); bench_end();`` pair, subtracted.
    budget_cycles : int
        The fuzzy control update budget for this target.
    """

    target: str
    fis_eval: CycleStat
    crisp_control: CycleStat | None
    fuzzy_control: CycleStat | None
    crisp_frame: CycleStat
    fuzzy_frame: CycleStat
    rate_frame: CycleStat
    tick: CycleStat
    crc8_byte_cycles: int
    calibration_cycles: int
    budget_cycles: int

    @property
    def fuzzy_update_cycles(self) -> int:
        """Worst fuzzy control update (controller share when measured, else the whole frame)."""
        return (self.fuzzy_control or self.fuzzy_frame).max

    @property
    def within_budget(self) -> bool:
        """Worst fuzzy control update within the target's budget."""
        return self.fuzzy_update_cycles <= self.budget_cycles


def bench(
    target: str,
    tables_dir: str | Path | None = None,
    *,
    firmware_dir: str | Path | None = None,
    extra_cflags: str = "",
    timeout_s: float = 120.0,
) -> BenchResult:
    """Count instruction cycles of the control update and of ``fis_eval`` in gpsim.

    Builds the bench firmware (:func:`build` with ``bench=True``), breaks on
    ``_bench_begin`` / ``_bench_end`` (and, inside the frame measurements, on
    ``_ctl_measurement`` / ``_stepper_set_targets``) and reads gpsim's cycle
    counter at each; a bracketed measurement is the difference minus the
    empty-bracket calibration.  The firmware runs with interrupts off, so no
    timer tick lands inside a measurement.

    Parameters
    ----------
    target : {'16f877a', '18f4550'}
    tables_dir : path, optional
        Folder with the generated tables; default ``firmware/generated``.
    firmware_dir : path, optional
        The firmware source folder.
    extra_cflags : str
        Extra SDCC flags for the bench build (e.g. optimisation options to compare).
    timeout_s : float
        Limit for the gpsim run.

    Returns
    -------
    BenchResult

    Raises
    ------
    ToolchainError
        SDCC, gputils or gpsim is missing.
    BuildError
        The bench firmware did not build.
    OSError
        gpsim failed or the marker sequence was not as expected.
    """
    t = _target(target)
    find_toolchain(need_gpsim=True)
    res = build(t.name, tables_dir, bench=True, firmware_dir=firmware_dir, extra_cflags=extra_cflags)
    symbols = parse_map_symbols(res.map_path)
    try:
        begin, end, done = symbols["_bench_begin"], symbols["_bench_end"], symbols["_bench_done"]
    except KeyError as exc:
        raise OSError(f"{res.map_path}: bench marker {exc} missing") from exc
    ctl = symbols.get("_ctl_measurement")
    targets = symbols.get("_stepper_set_targets")
    n = len(BENCH_POINTS)
    n_pairs = 1 + 3 * n + 1 + _BENCH_TICKS + 1
    script = GpsimScript(t.name).add("break e _bench_begin", "break e _bench_end", "break e _bench_done")
    extra = 0
    if ctl is not None and targets is not None:
        script.add("break e _ctl_measurement", "break e _stepper_set_targets")
        extra = 2 * (2 * n) + 1  # per measurement frame both, per rate frame set_targets
    script.break_cycle(200_000_000)  # safety stop, far beyond the run
    for _ in range(2 * n_pairs + extra + 4):
        script.run().print_cycles()
    out = run_gpsim(res.cod_path, script, timeout_s=timeout_s)
    hits = list(zip(parse_breaks(out), parse_cycles(out), strict=False))
    # Split the hit stream into begin..end segments until bench_done.
    segments: list[list[tuple[int, int]]] = []
    current: list[tuple[int, int]] | None = None
    for addr, cyc in hits:
        if addr == done:
            break
        if addr == begin:
            current = [(addr, cyc)]
        elif current is not None:
            current.append((addr, cyc))
            if addr == end:
                segments.append(current)
                current = None
    if len(segments) != n_pairs:
        raise OSError(f"bench: expected {n_pairs} begin/end pairs, got {len(segments)}:\n{out[-2000:]}")
    spans = [seg[-1][1] - seg[0][1] for seg in segments]
    cal = spans[0]
    net = [s - cal for s in spans[1:]]

    def control_share(segs: list[list[tuple[int, int]]]) -> CycleStat | None:
        if ctl is None or targets is None:
            return None
        vals: list[int] = []
        for seg in segs:
            at = {a: c for a, c in seg}
            if ctl not in at or targets not in at:
                raise OSError("bench: ctl_measurement/stepper_set_targets not hit inside a frame measurement")
            vals.append(at[targets] - at[ctl])
        return CycleStat.of(vals)

    frames = segments[1:]
    return BenchResult(
        target=t.name,
        fis_eval=CycleStat.of(net[0:n]),
        crisp_control=control_share(frames[n : 2 * n]),
        fuzzy_control=control_share(frames[2 * n : 3 * n]),
        crisp_frame=CycleStat.of(net[n : 2 * n]),
        fuzzy_frame=CycleStat.of(net[2 * n : 3 * n]),
        rate_frame=CycleStat.of(net[3 * n : 3 * n + 1]),
        tick=CycleStat.of(net[3 * n + 1 : 3 * n + 1 + _BENCH_TICKS]),
        crc8_byte_cycles=net[3 * n + 1 + _BENCH_TICKS],
        calibration_cycles=cal,
        budget_cycles=t.fuzzy_budget_cycles,
    )
