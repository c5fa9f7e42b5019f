"""The cycle bench: instruction cycles of the control update, counted in gpsim.

:func:`bench` builds the cycle-count bench firmware (``firmware/hal/pic/bench_pic.c``,
:func:`~fuzzytrack.pic.build.build` with ``bench=True``), runs it headless in gpsim
with breakpoints on its marker functions and reads gpsim's instruction-cycle counter
at each (``fuzzytrack firmware bench``).
"""

from __future__ import annotations

import math
import re
import subprocess
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final

from fuzzytrack.pic.build import build, parse_map_symbols
from fuzzytrack.pic.gpsim import GpsimScript, parse_breaks, parse_cycles, run_gpsim
from fuzzytrack.pic.toolchain import FCY_HZ, FIRMWARE_DIR, find_toolchain, get_target

__all__ = ["BENCH_POINTS", "BenchResult", "CycleStat", "FisWorstCase", "bench", "fis_worst_case"]

#: Instruction cycles per timer tick (5 MHz / APP_TICK_HZ 5000, firmware/src/config.h).
TICK_PERIOD_CYCLES: Final = 1000

#: Inputs of ``bench_pic.c`` (``bench_x``/``bench_box``), in order; the last one is replaced by
#: the worst case of ``fis_eval_q`` over all inputs (:func:`fis_worst_case`).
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
    (-113, 15),
)
_BENCH_TICKS = 16


@dataclass(frozen=True, slots=True)
class FisWorstCase:
    """``fis_eval_q`` timed on every one of the 65,536 input pairs (Timer1 in gpsim).

    Parameters
    ----------
    worst_cycles, best_cycles : int
        Largest and smallest cost of one call, argument passing included.
    worst_x_offset_q, worst_box_size_q : int
        The first input pair (x_offset_q major) with the largest cost.
    """

    worst_cycles: int
    best_cycles: int
    worst_x_offset_q: int
    worst_box_size_q: int


def fis_worst_case(
    target: str, tables_dir: str | Path | None = None, *, timeout_s: float = 900.0
) -> FisWorstCase:
    """Build ``firmware/tests/fis_worst_pic.c`` with the tables and run it in gpsim over all inputs.

    Raises
    ------
    ToolchainError
        SDCC, gputils or gpsim is missing.
    OSError
        The harness did not build, or gpsim did not report the result.
    """
    t = get_target(target)
    tools = find_toolchain(need_gpsim=True)
    tables = Path(tables_dir) if tables_dir is not None else FIRMWARE_DIR / "generated"
    port = "-mpic14" if t.name == "16f877a" else "-mpic16"
    arch = [port, f"-p{t.name}", "--use-non-free", "--std-c99"]
    inc = [f"-I{tables}", f"-I{FIRMWARE_DIR / 'hal' / 'pic'}", f"-I{FIRMWARE_DIR / 'src'}"]
    inc.append(f"-I{FIRMWARE_DIR / 'include'}")
    fis_flags = ["-DFIS_EVAL_Q_ONLY", "--include", str(FIRMWARE_DIR / "hal" / "pic" / "pic_fis_ram.h")]
    sdcc = str(tools.sdcc)
    with tempfile.TemporaryDirectory(prefix="fuzzytrack_fisworst_") as tmp:
        steps = [
            [sdcc, *arch, *fis_flags, *inc, "-c", str(tables / "fuzzy_tables.c"), "-o", "ft.o"],
            [sdcc, *arch, *inc, "-c", str(FIRMWARE_DIR / "tests" / "fis_worst_pic.c"), "-o", "w.o"],
            [sdcc, *arch[:3], "-o", "w.hex", "w.o", "ft.o"],
        ]
        for cmd in steps:
            r = subprocess.run(cmd, cwd=tmp, capture_output=True, text=True, check=False, timeout=300)
            if r.returncode != 0:
                raise OSError(f"`{' '.join(cmd)}` failed:\n{(r.stdout + r.stderr)[-2000:]}")
        names = ("worst_lo", "worst_hi", "worst_x", "worst_box", "best_lo", "best_hi", "cal_lo")
        script = GpsimScript(t.name).break_exec("_done").run().add(*(f"_{n}" for n in names))
        out = run_gpsim(Path(tmp) / "w.cod", script, timeout_s=timeout_s)
    got = {m.group(1): int(m.group(2), 16) for m in re.finditer(r"_(\w+) = 0x([0-9A-Fa-f]+)", out)}
    if not all(n in got for n in names):
        raise OSError(f"fis_worst_pic: gpsim did not report {names}:\n{out[-1500:]}")
    cal = got["cal_lo"]
    x = got["worst_x"]
    return FisWorstCase(
        worst_cycles=(got["worst_hi"] << 8 | got["worst_lo"]) - cal,
        best_cycles=(got["best_hi"] << 8 | got["best_lo"]) - cal,
        worst_x_offset_q=x - 256 if x > 127 else x,
        worst_box_size_q=got["worst_box"],
    )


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
    fis_worst : FisWorstCase or None
        ``fis_eval_q`` over all inputs; its worst input is the last bench point, so
        ``fis_eval.max`` and the fuzzy maxima include the worst case.
    fuzzy_frame_with_ticks, fuzzy_control_with_ticks : int or None
        Measured, not bounded: the whole fuzzy frame and its controller share on the worst
        input with the timer interrupt running and both motors stepping at full rate
        (elapsed cycles, every interrupt that landed in it included, context save too).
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
    fis_worst: FisWorstCase | None = None
    fuzzy_frame_with_ticks: int | None = None
    fuzzy_control_with_ticks: int | None = None

    @property
    def fuzzy_update_cycles(self) -> int:
        """Worst fuzzy control update (controller share when measured, else the whole frame)."""
        return (self.fuzzy_control or self.fuzzy_frame).max

    @property
    def fuzzy_update_with_ticks_cycles(self) -> int:
        """Elapsed cycles of the worst fuzzy update with the timer interrupt running at the
        maximum step rate: the smallest ``T`` with ``T >= U + ceil(T / 1000) * tick.max``
        (``U`` the update, one tick per 1,000 cycles, each costing at most the worst measured
        ``app_tick`` with both motors stepping at full rate). The interrupt's own entry and
        exit (context save) are not in ``tick`` and not in this figure."""
        u, k = self.fuzzy_update_cycles, self.tick.max
        total = u
        for _ in range(100):
            nxt = u + math.ceil(total / TICK_PERIOD_CYCLES) * k
            if nxt == total:
                break
            total = nxt
        return total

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
    t = get_target(target)
    find_toolchain(need_gpsim=True)
    worst = fis_worst_case(t.name, tables_dir)
    flags = (
        f"-DBENCH_WORST_X={worst.worst_x_offset_q} -DBENCH_WORST_BOX={worst.worst_box_size_q}u {extra_cflags}"
    )
    res = build(t.name, tables_dir, bench=True, firmware_dir=firmware_dir, extra_cflags=flags.strip())
    symbols = parse_map_symbols(res.map_path)
    try:
        begin, end, done = symbols["_bench_begin"], symbols["_bench_end"], symbols["_bench_done"]
    except KeyError as exc:
        raise OSError(f"{res.map_path}: bench marker {exc} missing") from exc
    ctl = symbols.get("_ctl_measurement")
    targets = symbols.get("_stepper_set_targets")
    n = len(BENCH_POINTS)
    n_pairs = 1 + 3 * n + 1 + _BENCH_TICKS + 1 + 1
    script = GpsimScript(t.name).add("break e _bench_begin", "break e _bench_end", "break e _bench_done")
    extra = 0
    if ctl is not None and targets is not None:
        script.add("break e _ctl_measurement", "break e _stepper_set_targets")
        # per measurement frame both (the last one with interrupts on too), per rate frame
        # set_targets, and the full-rate rate frame fed before the interrupts start
        extra = 2 * (2 * n + 1) + 1 + 1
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
        fis_worst=worst,
        fuzzy_frame_with_ticks=net[3 * n + 2 + _BENCH_TICKS],
        fuzzy_control_with_ticks=(
            share.max if (share := control_share([frames[3 * n + 2 + _BENCH_TICKS]])) else None
        ),
    )
