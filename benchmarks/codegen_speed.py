"""Codegen speed: table generation on the host, and ``fis_eval`` cycles on the simulated PICs.

    .venv/bin/python benchmarks/codegen_speed.py [--rules FILE] [--repeat N] [--no-pic]

1. Generation: builds the default rule base's tables at 17x17 and 33x33 with each fit
   (``sample``, ``lsq``, ``minimax``) and emits the C, best of ``--repeat`` wall times,
   against the baseline of merely evaluating the rule base on all 65,536 code pairs
   (which every method needs) in the same run.  Target: 33x33 in under 2 s.
2. PIC cycles (needs the toolchain, ``bash firmware/toolchain/install.sh``): compiles
   the emitted ``fis_eval`` (both outputs) with SDCC for the PIC16F877A (the PIC18F4550:
   ``fuzzytrack firmware bench --target 18f4550``), runs it in gpsim on 8 input pairs
   and counts instruction cycles per call, against a naive baseline compiled in the same run: the same tables
   interpolated with C's ``*`` and ``/`` (``((16-fx)(16-fy) w00 + ...) / 256``),
   which SDCC turns into its generic multiply/divide routines.  Budget for the whole
   fuzzy control update: 1,500 cycles on the PIC16F877A.

(Not ``benchmarks/codegen.py``: run as a script, that name would shadow the package.)
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# Run as a script, sys.path[0] is benchmarks/, whose fuzzy.py would shadow the fuzzy package.
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]

from codegen.emit_c import emit_c, mirror_sources, write_c  # noqa: E402
from codegen.grid import parse_grid  # noqa: E402
from codegen.source import default_rules_file, load_rules  # noqa: E402
from codegen.tables import build_tables, sample_rule_base  # noqa: E402
from fuzzytrack.pic.gpsim import GpsimScript, parse_cycles, run_gpsim  # noqa: E402
from fuzzytrack.pic.toolchain import ToolchainError, find_toolchain  # noqa: E402

# The PIC18F4550 (budget 400) is measured by `fuzzytrack firmware bench --target 18f4550`
# on the real firmware; this bare harness's SDCC start-up code does not run in gpsim's 18F4550.
CHIPS = (("pic14", "16f877a", "pic16f877a.h", 1500),)
INPUTS = [(-128, 0), (-37, 133), (0, 136), (12, 60), (50, 200), (127, 255), (-90, 17), (88, 101)]

NAIVE = r"""
#include "fuzzy_tables.h"
/* The baseline: the same nodes, bilinear interpolation written with * and /.
 * di is the index step to the next node along x_offset (N1, or -N1 when the right
 * table is the left one mirrored in x_offset and read backwards). */
extern const uint8_t NODES_L[];
#ifndef NODES_R_MIRRORED
extern const uint8_t NODES_R[];
#endif
static int8_t naive(const uint8_t *t, uint16_t k, int16_t di, uint8_t fx, uint8_t fy)
{
    int32_t acc;
    acc = (int32_t)(16 - fx) * (16 - fy) * t[k] + (int32_t)(16 - fx) * fy * t[k + 1]
        + (int32_t)fx * (16 - fy) * t[k + di] + (int32_t)fx * fy * t[k + di + 1];
    return (int8_t)((acc + 128) / 256 - 127);
}
void naive_eval(int8_t x, uint8_t b, int8_t *l, int8_t *r)
{
    uint8_t u = (uint8_t)((uint8_t)x ^ 0x80u);
    uint8_t i = (uint8_t)(u / 16), j = (uint8_t)(b / 16), fx = (uint8_t)(u % 16), fy = (uint8_t)(b % 16);
    *l = naive(NODES_L, (uint16_t)(i * N1 + j), N1, fx, fy);
#ifdef NODES_R_MIRRORED
    *r = naive(NODES_L, (uint16_t)((N0 - 1 - i) * N1 + j), -N1, fx, fy);
#else
    *r = naive(NODES_R, (uint16_t)(i * N1 + j), N1, fx, fy);
#endif
}
"""

MAIN = r"""
#include <{device}>
#include <stdint.h>
{config}
#include "fuzzy_tables.h"
void naive_eval(int8_t x, uint8_t b, int8_t *l, int8_t *r);
static const int8_t xs[8] = {{ {xs} }};
static const uint8_t bs[8] = {{ {bs} }};
volatile int8_t sink;
void main(void)
{{
    uint8_t n;
    int8_t a;
    int8_t b;
    TRISB = 0;
    for (n = 0u; n < 8u; n++) {{
        PORTB = 1;
        {call}(xs[n], bs[n], &a, &b);
        PORTB = 2;
        sink = (int8_t)(a + b);
    }}
    while (1) {{
    }}
}}
"""


def _best(fn: object, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()  # type: ignore[operator]
        best = min(best, time.perf_counter() - t0)
    return best


def bench_generation(rules: Path, repeat: int) -> None:
    system = load_rules(rules)
    base = _best(lambda: sample_rule_base(system), repeat)
    print(f"rule base on all 65,536 code pairs (baseline): {base * 1e3:8.1f} ms")
    with tempfile.TemporaryDirectory() as tmp:
        for grid in ("17x17", "33x33"):
            for method in ("sample", "lsq", "minimax"):

                def run(grid: str = grid, method: str = method) -> None:
                    t = build_tables(system, parse_grid(grid), method=method)  # type: ignore[arg-type]
                    write_c(emit_c(t), tmp)

                dt = _best(run, repeat)
                print(f"{grid} {method:<8} generate + emit: {dt * 1e3:8.1f} ms = {dt / base:6.1f} x baseline")


def _cycles(work: Path, sdcc: str, port: str, chip: str, device: str, call: str) -> list[int]:
    config = "#pragma config XINST = OFF" if port == "pic16" else ""
    xs = ", ".join(str(x) for x, _ in INPUTS)
    bs = ", ".join(str(b) for _, b in INPUTS)
    (work / "main.c").write_text(
        MAIN.format(device=device, xs=xs, bs=bs, call=call, config=config), encoding="utf-8"
    )
    objs = []
    for name in ("fuzzy_tables.c", "naive.c", "main.c"):
        subprocess.run(
            [sdcc, f"-m{port}", f"-p{chip}", "--use-non-free", "-c", name],
            cwd=work,
            check=True,
            capture_output=True,
        )
        objs.append(name[:-2] + ".o")
    subprocess.run(
        [sdcc, f"-m{port}", f"-p{chip}", "--use-non-free", "-o", "main.hex", *objs],
        cwd=work,
        check=True,
        capture_output=True,
    )
    port_reg = "portb" if port == "pic14" else "0xf81"
    script = GpsimScript(chip).add(f"break w {port_reg}")
    for _ in range(16):
        script.run().print_cycles()
    out = run_gpsim(work / "main.cod", script, timeout_s=300)
    counts = parse_cycles(out)
    if len(counts) < 16:
        raise SystemExit(f"gpsim gave {len(counts)} cycle counts, expected 16:\n{out[-2000:]}")
    # each call sits between a PORTB=1 and a PORTB=2 write; subtract the write itself
    return [counts[2 * k + 1] - counts[2 * k] for k in range(8)]


def bench_pic(rules: Path) -> None:
    try:
        sdcc = str(find_toolchain(need_gpsim=True).sdcc)
    except ToolchainError as exc:
        print(f"PIC cycles: skipped ({exc})")
        return
    tables = build_tables(load_rules(rules), parse_grid("17x17"))
    src = emit_c(tables)
    names = [f"fis_{o.c_name[:-2]}_nodes" for o in tables.quant.outputs]
    for port, chip, device, budget in CHIPS:
        with tempfile.TemporaryDirectory() as tmp:
            work = Path(tmp)
            # the naive baseline reads the same node arrays, made visible under fixed names
            source = src.source
            for name, alias in zip(names, ("NODES_L", "NODES_R"), strict=True):
                source = source.replace(f"static const uint8_t {name}[", f"const uint8_t {alias}[")
                source = source.replace(f"{name}[", f"{alias}[")
            write_c(type(src)(src.header_name, src.header, src.source_name, source), work)
            mirrored = "#define NODES_R_MIRRORED 1\n" if mirror_sources(tables) else ""
            (work / "naive.c").write_text(
                "#define N0 17\n#define N1 17\n" + mirrored + NAIVE, encoding="utf-8"
            )
            fast = _cycles(work, sdcc, port, chip, device, "fis_eval")
            slow = _cycles(work, sdcc, port, chip, device, "naive_eval")
        print(
            f"PIC{chip.upper()} fis_eval (2 outputs, 17x17): mean {sum(fast) / 8:7.0f} cycles, "
            f"max {max(fast):5d} (budget {budget} for the whole update); naive * and /: mean "
            f"{sum(slow) / 8:7.0f}, max {max(slow):5d}; speed-up {sum(slow) / sum(fast):5.1f} x"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rules", type=Path, default=None, help="rule file (default: the packaged rule base)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-pic", action="store_true", help="skip the SDCC/gpsim cycle counts")
    args = ap.parse_args()
    rules = args.rules or default_rules_file()
    bench_generation(rules, args.repeat)
    if not args.no_pic:
        bench_pic(rules)


if __name__ == "__main__":
    main()
