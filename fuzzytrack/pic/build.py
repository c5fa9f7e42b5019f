"""Builds of ``firmware/``: the PIC image with SDCC and the host library with gcc.

Both run the firmware's Makefile through one runner (:func:`run_make`):

* :func:`build` runs ``make -C firmware TARGET=<target> TABLES=<dir> pic`` with
  the toolchain's SDCC and reads the linker map (:func:`parse_map`) for flash
  words and data RAM bytes, and measures the worst-case hardware stack depth from the
  call graph of the generated assembly (:func:`stack_depth`; the build fails above
  :data:`STACK_LIMIT`): this is where a table becomes a PIC image;
* :func:`build_host_lib` runs ``make -C firmware host-lib``: the firmware's
  portable logic as ``libfwhost.so`` for the virtual robot's host back end.
"""

from __future__ import annotations

import os
import re
import subprocess
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Final

from fuzzytrack.pic.toolchain import FIRMWARE_DIR, TARGETS, Target, find_toolchain, get_target

__all__ = [
    "HOST_LIB",
    "STACK_LIMIT",
    "BuildError",
    "BuildResult",
    "MapUsage",
    "StackDepth",
    "asm_call_graph",
    "build",
    "build_host_lib",
    "check_tables",
    "parse_map",
    "parse_map_symbols",
    "run_make",
    "stack_depth",
]

#: Where ``make -C firmware host-lib`` puts the host build of the firmware logic.
HOST_LIB: Final = FIRMWARE_DIR / "build" / "host" / "libfwhost.so"


class BuildError(OSError):
    """``make`` failed; the message carries the command and the end of its output."""


def run_make(
    args: Sequence[str],
    *,
    firmware_dir: str | Path = FIRMWARE_DIR,
    timeout_s: float = 900.0,
    env: Mapping[str, str] | None = None,
) -> subprocess.CompletedProcess[str]:
    """Run ``make -C <firmware_dir> <args...>`` and return the finished process.

    Parameters
    ----------
    args : sequence of str
        Goals and ``VAR=value`` assignments.
    firmware_dir : path
        The firmware source folder; default the checkout's ``firmware/``.
    timeout_s : float
        Limit for the whole ``make``.
    env : mapping, optional
        The environment; default this process's.

    Returns
    -------
    subprocess.CompletedProcess
        With ``stdout``/``stderr`` as text; the caller judges the exit code.

    Raises
    ------
    BuildError
        ``make`` did not finish in time.
    """
    cmd = ["make", "-C", str(firmware_dir), *args]
    try:
        return subprocess.run(
            cmd,
            capture_output=True,
            text=True,
            timeout=timeout_s,
            check=False,
            env=None if env is None else dict(env),
        )
    except subprocess.TimeoutExpired as exc:
        raise BuildError(f"`{' '.join(cmd)}` did not finish within {timeout_s:g} s") from exc


def _failure(r: subprocess.CompletedProcess[str], lines: int) -> str:
    tail = "\n".join((r.stdout + r.stderr).strip().splitlines()[-lines:])
    return f"`{' '.join(r.args)}` failed (exit {r.returncode}):\n{tail}"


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
    t = get_target(target)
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
# Hardware stack depth from the call graph
# ---------------------------------------------------------------------------

#: Most hardware stack levels a build may use: the 16F877A has 8 and no overflow detection
#: (the ninth return address silently overwrites the first), so one level stays spare for
#: a change that adds a call; the 18F4550 has 31 (and STVREN resets on overflow).
STACK_LIMIT: Final[dict[str, int]] = {"16f877a": 7, "18f4550": 30}

_FUNC = re.compile(r"^(_[A-Za-z0-9_]+):\s*$")
_CALL = re.compile(r"^\s+R?CALL\s+(_{1,2}[A-Za-z0-9_]+)", re.IGNORECASE)
_LOCAL_LABEL = re.compile(r"^_\d+_DS_$")  # SDCC's labels inside a function


def asm_call_graph(obj_dir: str | Path) -> dict[str, set[str]]:
    """Who calls whom in SDCC's generated assembly (``obj/*.asm`` of a PIC build).

    Keys are the functions defined there (assembly names, ``_main``); values the routines
    each one CALLs (library helpers such as ``__gptrget1`` appear only as callees).
    """
    calls: dict[str, set[str]] = {}
    for asm in sorted(Path(obj_dir).glob("*.asm")):
        fn: str | None = None
        for line in asm.read_text(encoding="utf-8", errors="replace").splitlines():
            code = line.split(";", 1)[0]
            m = _FUNC.match(code)
            if m is not None and _LOCAL_LABEL.match(m.group(1)) is None:
                fn = m.group(1)
                calls.setdefault(fn, set())
                continue
            if fn is None:
                continue
            c = _CALL.match(code)
            if c is not None:
                calls[fn].add(c.group(1))
    return calls


def _longest_chain(calls: dict[str, set[str]], f: str, stack: tuple[str, ...] = ()) -> tuple[str, ...]:
    """The longest call chain from ``f`` (``f`` first); routines without assembly here are leaves."""
    if f in stack:
        raise BuildError(f"recursion through {f} ({' -> '.join((*stack, f))}): the stack depth is unbounded")
    best: tuple[str, ...] = ()
    for g in sorted(calls.get(f, set())):
        sub = _longest_chain(calls, g, (*stack, f)) if g in calls else (g,)
        if len(sub) > len(best):
            best = sub
    return (f, *best)


@dataclass(frozen=True, slots=True)
class StackDepth:
    """Worst-case hardware stack use of one build.

    Parameters
    ----------
    levels : int
        Return addresses on the stack at the deepest point: each CALL below ``main`` takes
        one (``main`` itself is reached by a GOTO), the interrupt's entry one, and each CALL
        inside the interrupt one more, since the interrupt may land at main's deepest point.
    main_chain, isr_chain : tuple of str
        The deepest call chains from ``_main`` and from the interrupt routine.

    Notes
    -----
    Library routines (``__gptrget1``, ``__mulchar``, ...) have no assembly in the build and
    count as leaves (one level): SDCC's pic14 library helpers call nothing further.
    """

    levels: int
    main_chain: tuple[str, ...]
    isr_chain: tuple[str, ...]

    def describe(self) -> str:
        """One line: the two chains."""
        return f"main {' -> '.join(self.main_chain)}, interrupted by {' -> '.join(self.isr_chain)}"


def stack_depth(obj_dir: str | Path, *, isr: str = "_pic_isr") -> StackDepth:
    """Worst-case hardware stack depth of a PIC build from its call graph (:class:`StackDepth`).

    Raises
    ------
    BuildError
        When ``_main`` or the interrupt routine is missing, or a call chain recurses.
    """
    calls = asm_call_graph(obj_dir)
    for root in ("_main", isr):
        if root not in calls:
            raise BuildError(f"{obj_dir}: no {root} in the generated assembly: cannot measure the stack")
    main_chain, isr_chain = _longest_chain(calls, "_main"), _longest_chain(calls, isr)
    return StackDepth(
        levels=(len(main_chain) - 1) + len(isr_chain), main_chain=main_chain, isr_chain=isr_chain
    )


# ---------------------------------------------------------------------------
# Builds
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
    stack : StackDepth or None
        Worst-case hardware stack use (:func:`stack_depth`).
    """

    target: str
    flash_words: int
    ram_bytes: int
    hex_path: Path
    map_path: Path
    cod_path: Path
    tables_dir: Path
    ram_by_section: dict[str, int] = field(default_factory=dict)
    stack: StackDepth | None = None

    @property
    def stack_levels(self) -> int | None:
        """Hardware stack levels used at the deepest point (None when not measured)."""
        return self.stack.levels if self.stack is not None else None

    @property
    def budget(self) -> Target:
        """The target's budgets."""
        return TARGETS[self.target]


def check_tables(tables_dir: str | Path) -> None:
    """Refuse generated tables whose interface is not the one the firmware is written for.

    The firmware calls ``fis_eval_q(x_offset_q, box_size_q)`` and reads ``fis_out_q[]`` at
    ``FIS_OUT_LEFT_RATE``/``FIS_OUT_RIGHT_RATE`` with the wire's Q formats
    (:func:`codegen.fixedpoint.ball_quantisation`); tables of another rule base (MATLAB's
    one-output tipper, say) compile but read past the end of ``fis_out_q``.  The header's
    banner must be codegen's, its entry point, output count and indices, and every input's
    and output's Q-format line must be the firmware's.

    Raises
    ------
    BuildError
        One line naming the header, what it declares and what the firmware needs.
    """
    from codegen.fixedpoint import ball_quantisation

    header = Path(tables_dir) / "fuzzy_tables.h"
    try:
        text = header.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise BuildError(f"{header}: {exc.strerror or exc}") from None
    q = ball_quantisation()
    params = ", ".join(f"{qi.c_type} {qi.c_name}" for qi in q.inputs)
    outs = [qo.c_name[:-2].upper() for qo in q.outputs]
    needs = f"fis_eval_q({params}) with {len(outs)} outputs {', '.join(o.lower() for o in outs)}"
    version = re.search(r"Generated by (fuzzytrack \S+) \(codegen\.emit_c\)", text)
    entry = re.search(r"^void fis_eval_q\((.*?)\);", text, flags=re.M)
    count = re.search(r"^#define FIS_N_OUTPUTS (\d+)u", text, flags=re.M)
    indices = dict(re.findall(r"^#define FIS_OUT_(\w+) (\d+)u", text, flags=re.M))
    if version is None or entry is None or count is None:
        raise BuildError(f"{header}: not a header written by fuzzytrack codegen; the firmware needs {needs}")
    found = (
        f"fis_eval_q({entry.group(1)}) with {count.group(1)} outputs {', '.join(k.lower() for k in indices)}"
    )
    same = (
        entry.group(1) == params
        and int(count.group(1)) == len(outs)
        and indices == {name: str(k) for k, name in enumerate(outs)}
        and all(
            f" *   {line}\n" in text
            for line in (*(qi.describe() for qi in q.inputs), *(qo.describe() for qo in q.outputs))
        )
    )
    if not same:
        raise BuildError(
            f"{header} ({version.group(1)}): declares {found} or other Q formats, "
            f"but the firmware needs {needs}; regenerate it with fuzzytrack codegen"
        )


def build(
    target: str,
    tables_dir: str | Path | None = None,
    *,
    bench: bool = False,
    framed_only: bool = False,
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
        Also accepted with the ``pic`` prefix.
    tables_dir : path, optional
        Folder with ``fuzzy_tables.c``/``.h``; default ``firmware/generated``.
    bench : bool
        Build the cycle-count bench (``build/<target>-bench/``) instead.
    framed_only : bool
        Build a chip that ignores the paper's single bytes from reset (``FRAMED_ONLY=1``,
        ``build/<target>-framed/``; firmware/PROTOCOL.md).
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
        The build failed, or (not for the bench) its worst-case stack depth is above
        :data:`STACK_LIMIT`.
    ValueError
        Unknown target.
    """
    t = get_target(target)
    fw = Path(firmware_dir) if firmware_dir is not None else FIRMWARE_DIR
    if not (fw / "pic.mk").is_file():
        raise BuildError(f"{fw / 'pic.mk'} not found: build() needs the fuzzytrack source checkout")
    tables = Path(tables_dir).resolve() if tables_dir is not None else (fw / "generated").resolve()
    if not (tables / "fuzzy_tables.c").is_file():
        raise BuildError(
            f"{tables / 'fuzzy_tables.c'} not found: generate the tables first "
            f"(fuzzytrack codegen --out {tables}) or pass another tables folder"
        )
    check_tables(tables)
    tools = find_toolchain()
    args = [f"TARGET={t.name}", f"TABLES={tables}", f"BENCH={1 if bench else 0}", f"SDCC={tools.sdcc}"]
    args += [f"FRAMED_ONLY={1 if framed_only else 0}", "pic"]
    if extra_cflags:
        args.append(f"PIC_EXTRA_CFLAGS={extra_cflags}")
    env = dict(os.environ)
    env["PATH"] = f"{tools.sdcc.parent}{os.pathsep}{env.get('PATH', '')}"
    r = run_make(args, firmware_dir=fw, timeout_s=timeout_s, env=env)
    out_dir = fw / "build" / (t.name + ("-bench" if bench else "") + ("-framed" if framed_only else ""))
    hex_path, map_path, cod_path = out_dir / "fw.hex", out_dir / "fw.map", out_dir / "fw.cod"
    if r.returncode != 0 or not hex_path.is_file() or not map_path.is_file():
        raise BuildError(_failure(r, 25))
    usage = parse_map(map_path, t.name)
    stack = stack_depth(out_dir / "obj")
    limit = STACK_LIMIT[t.name]
    # The bench image runs its measurements with interrupts off (hal/pic/bench_pic.c), so only
    # the flight image is held to the limit.
    if stack.levels > limit and not bench:
        raise BuildError(
            f"{out_dir}: worst-case hardware stack depth {stack.levels} levels > {limit} allowed on the "
            f"{t.name} ({stack.describe()}): move a call inline or out of that chain"
        )
    return BuildResult(
        target=t.name,
        flash_words=usage.flash_words,
        ram_bytes=usage.ram_bytes,
        hex_path=hex_path,
        map_path=map_path,
        cod_path=cod_path,
        tables_dir=tables,
        ram_by_section=usage.ram_by_section,
        stack=stack,
    )


def build_host_lib(*, firmware_dir: str | Path = FIRMWARE_DIR, timeout_s: float = 300.0) -> Path:
    """Build ``libfwhost.so`` with ``make -C firmware host-lib`` (incremental) and return its path.

    Parameters
    ----------
    firmware_dir : path
        The firmware source folder; default the checkout's ``firmware/``.
    timeout_s : float
        Limit for the whole ``make``.

    Raises
    ------
    BuildError
        When the firmware sources are absent or the build fails (the message holds make's output).
    """
    fw = Path(firmware_dir)
    lib = fw / "build" / "host" / "libfwhost.so"
    if not (fw / "Makefile").is_file():
        raise BuildError(
            f"cannot build the host firmware library: no {fw / 'Makefile'} "
            "(the virtual robot needs a fuzzytrack source checkout)"
        )
    r = run_make(["host-lib"], firmware_dir=fw, timeout_s=timeout_s)
    if r.returncode != 0 or not lib.is_file():
        raise BuildError(_failure(r, 15))
    return lib
