"""``fuzzytrack firmware``: build the PIC firmware with SDCC, count its cycles in gpsim."""

from __future__ import annotations

import argparse
import json
from typing import Any

from fuzzytrack.pic.toolchain import TARGETS

TARGET_CHOICES = tuple(TARGETS)


def register(sub: Any) -> None:
    """Add the ``firmware`` subcommand with ``build`` and ``bench``."""
    p = sub.add_parser(
        "firmware",
        help="build the PIC firmware (SDCC) and measure it in gpsim",
        description=(
            "Build the PIC firmware with the fuzzytrack PIC toolchain (install it with "
            "`bash firmware/toolchain/install.sh`) and report its flash and RAM use, or count "
            "the instruction cycles of the control update in gpsim."
        ),
    )
    fsub = p.add_subparsers(dest="firmware_command", metavar="ACTION")
    fsub.required = True

    b = fsub.add_parser(
        "build",
        help="build firmware/build/<target>/fw.hex and report flash words and RAM bytes",
        description="Run `make -C firmware TARGET=<target>` and read the linker map.",
    )
    _common(b)
    b.set_defaults(func=run_build)

    m = fsub.add_parser(
        "bench",
        help="count instruction cycles of one control update and of fis_eval in gpsim",
        description=(
            "Build the bench firmware (firmware/hal/pic/bench_pic.c), run it headless in gpsim "
            "and report instruction cycles (5 per microsecond at 20 MHz): fis_eval alone, the "
            "controller's share of a measurement frame (crisp and fuzzy), the whole frame "
            "(last byte in, controller, reply queued) and one timer tick."
        ),
    )
    _common(m)
    m.set_defaults(func=run_bench)


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--target", required=True, choices=TARGET_CHOICES, help="the PIC")
    p.add_argument(
        "--tables",
        metavar="DIR",
        help="folder with the generated fuzzy_tables.c/.h (default firmware/generated)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")


def _cli_errors() -> tuple[type[Exception], ...]:
    from fuzzytrack.pic.build import BuildError
    from fuzzytrack.pic.toolchain import ToolchainError

    return (ToolchainError, BuildError)


def run_build(args: argparse.Namespace) -> int:
    """Handle ``fuzzytrack firmware build``."""
    from fuzzytrack.cli import CliError
    from fuzzytrack.pic.build import STACK_LIMIT, build

    try:
        res = build(args.target, args.tables)
    except _cli_errors() as exc:
        raise CliError(str(exc)) from exc
    t = res.budget
    out: dict[str, Any] = {
        "target": res.target,
        "flash_words": res.flash_words,
        "flash_budget_words": t.flash_budget_words,
        "ram_bytes": res.ram_bytes,
        "ram_budget_bytes": t.ram_budget_bytes,
        "stack_levels": res.stack_levels,
        "stack_limit": STACK_LIMIT[res.target],
        "stack_chain": res.stack.describe() if res.stack is not None else None,
        "hex": str(res.hex_path),
        "map": str(res.map_path),
        "cod": str(res.cod_path),
        "tables": str(res.tables_dir),
    }
    if args.json:
        print(json.dumps(out))
    else:
        print(f"PIC{res.target.upper()}: {res.hex_path}")
        print(f"  flash {res.flash_words} words (budget {t.flash_budget_words})")
        print(f"  RAM   {res.ram_bytes} bytes (budget {t.ram_budget_bytes})")
        if res.stack is not None:
            print(
                f"  stack {res.stack.levels} levels (limit {STACK_LIMIT[res.target]}): {res.stack.describe()}"
            )
        print(f"  map   {res.map_path}")
    return 0


def run_bench(args: argparse.Namespace) -> int:
    """Handle ``fuzzytrack firmware bench``."""
    from fuzzytrack.cli import CliError
    from fuzzytrack.pic.bench import CycleStat, bench

    try:
        res = bench(args.target, args.tables)
    except _cli_errors() as exc:
        raise CliError(str(exc)) from exc

    def stat(s: CycleStat | None) -> dict[str, Any] | None:
        if s is None:
            return None
        return {"min": s.min, "mean": round(s.mean, 1), "max": s.max}

    rows: list[tuple[str, CycleStat | None]] = [
        ("fis_eval", res.fis_eval),
        ("crisp_control", res.crisp_control),
        ("fuzzy_control", res.fuzzy_control),
        ("crisp_frame", res.crisp_frame),
        ("fuzzy_frame", res.fuzzy_frame),
        ("rate_frame", res.rate_frame),
        ("tick", res.tick),
    ]
    out: dict[str, Any] = {"target": res.target}
    out.update({name: stat(s) for name, s in rows})
    out["crc8_byte_cycles"] = res.crc8_byte_cycles
    out["calibration_cycles"] = res.calibration_cycles
    out["fuzzy_update_cycles"] = res.fuzzy_update_cycles
    out["fuzzy_update_with_ticks_cycles"] = res.fuzzy_update_with_ticks_cycles
    out["fuzzy_control_with_ticks_measured"] = res.fuzzy_control_with_ticks
    out["fuzzy_frame_with_ticks_measured"] = res.fuzzy_frame_with_ticks
    w = res.fis_worst
    out["fis_eval_all_inputs"] = (
        {
            "worst_cycles": w.worst_cycles,
            "best_cycles": w.best_cycles,
            "worst_x_offset_q": w.worst_x_offset_q,
            "worst_box_size_q": w.worst_box_size_q,
        }
        if w is not None
        else None
    )
    out["budget_cycles"] = res.budget_cycles
    out["within_budget"] = res.within_budget
    if args.json:
        print(json.dumps(out))
    else:
        print(f"PIC{res.target.upper()} instruction cycles (200 ns each at 20 MHz), min / mean / max:")
        for name, s in rows:
            if s is not None:
                print(f"  {name:<14} {s.min:>6} {s.mean:>9.1f} {s.max:>6}   ({s.micros():.0f} us max)")
        print(f"  {'crc8 / byte':<14} {res.crc8_byte_cycles:>6}")
        if w is not None:
            print(
                f"  fis_eval on all 65,536 inputs: {w.best_cycles}..{w.worst_cycles} cycles with the call, "
                f"worst at x_offset_q {w.worst_x_offset_q}, box_size_q {w.worst_box_size_q} (a bench point)"
            )
        print(
            f"  fuzzy update with the tick interrupt at the maximum step rate: measured "
            f"{res.fuzzy_control_with_ticks} cycles elapsed (whole frame {res.fuzzy_frame_with_ticks}); "
            f"bound <= {res.fuzzy_update_with_ticks_cycles} without the context save"
        )
        verdict = "within" if res.within_budget else "OVER"
        print(
            f"  fuzzy control update {res.fuzzy_update_cycles} cycles: "
            f"{verdict} the budget of {res.budget_cycles}"
        )
    return 0
