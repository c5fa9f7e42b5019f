"""The PIC builds of the generated ``fis_eval_q`` equal the codegen model on every input pair.

The host tests compile the emitted C with gcc; on the PICs the code differs (the pic14
shift-add variant at fixed RAM addresses, the PIC18's inline assembly), so here the
committed ``firmware/generated/fuzzy_tables.c`` is built with SDCC for each target with
the firmware's flags and run in gpsim over all 65,536 input pairs
(``firmware/tests/fis_sum_pic.c``); the Fletcher-16 checksum of its 131,072 output
bytes must equal the one of :meth:`codegen.tables.TableSet.all_codes` for the committed
rule file and grid.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from codegen.grid import Axis, Grid
from codegen.tables import TableSet
from fuzzytrack.pic.gpsim import GpsimScript, run_gpsim
from fuzzytrack.pic.toolchain import FIRMWARE_DIR

TABLES = FIRMWARE_DIR / "generated"
PORTS = {"16f877a": "-mpic14", "18f4550": "-mpic16"}


def _model_checksum(tables: TableSet | None = None) -> tuple[int, int]:
    """Fletcher-16 of the model's codes: of ``tables``, or of the committed tables' rule file and grid."""
    import fuzzy
    from codegen.grid import parse_grid
    from codegen.tables import build_tables

    if tables is None:
        head = (TABLES / "fuzzy_tables.c").read_text(encoding="utf-8").split("*/")[0]
        rules = re.search(r"Rule file: (\S+)", head)
        grid = re.search(r"Grid: (\S+),", head)
        assert rules is not None and grid is not None, "banner without rule file or grid"
        tables = build_tables(fuzzy.load(FIRMWARE_DIR.parent / rules.group(1)), parse_grid(grid.group(1)))
    codes = tables.all_codes()
    names = [o.name for o in tables.quant.outputs]
    stream = np.stack([codes[n] for n in names], axis=-1).astype(np.int64).ravel() & 0xFF
    s1 = s2 = 0
    for v in stream.tolist():
        s1 = (s1 + v) & 0xFFFF
        s2 = (s2 + s1) & 0xFFFF
    return s1, s2


def _pic_checksum(target: str, pic_toolchain: Path, tables_dir: Path, tmp_path: Path) -> tuple[int, int]:
    """Build fis_sum_pic.c with the tables in ``tables_dir`` and run it in gpsim: its checksum."""
    sdcc = str(pic_toolchain / "bin" / "sdcc")
    arch = [PORTS[target], f"-p{target}", "--use-non-free", "--std-c99"]
    inc = [f"-I{tables_dir}", f"-I{FIRMWARE_DIR / 'hal' / 'pic'}", f"-I{FIRMWARE_DIR / 'src'}"]
    inc.append(f"-I{FIRMWARE_DIR / 'include'}")
    fis_flags = ["-DFIS_EVAL_Q_ONLY", "--include", str(FIRMWARE_DIR / "hal" / "pic" / "pic_fis_ram.h")]
    steps = [
        [sdcc, *arch, *fis_flags, *inc, "-c", str(tables_dir / "fuzzy_tables.c"), "-o", "ft.o"],
        [sdcc, *arch, *inc, "-c", str(FIRMWARE_DIR / "tests" / "fis_sum_pic.c"), "-o", "sum.o"],
        [sdcc, *arch[:3], "-o", "sum.hex", "sum.o", "ft.o"],
    ]
    for cmd in steps:
        r = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, check=False, timeout=300)
        assert r.returncode == 0, f"{' '.join(cmd)}:\n{r.stdout}{r.stderr}"
    script = GpsimScript(target).break_exec("_done").run().add("_sum_a", "_sum_ah", "_sum_b", "_sum_bh")
    out = run_gpsim(tmp_path / "sum.cod", script, timeout_s=600)
    got = {m.group(1): int(m.group(2), 16) for m in re.finditer(r"_(sum_\w+) = 0x([0-9A-Fa-f]+)", out)}
    assert set(got) == {"sum_a", "sum_ah", "sum_b", "sum_bh"}, out[-1500:]
    return got["sum_ah"] << 8 | got["sum_a"], got["sum_bh"] << 8 | got["sum_b"]


@pytest.mark.toolchain
@pytest.mark.parametrize("target", sorted(PORTS))
def test_pic_fis_eval_q_equals_model_on_every_input(target: str, pic_toolchain: Path, tmp_path: Path) -> None:
    assert _pic_checksum(target, pic_toolchain, TABLES, tmp_path) == _model_checksum()


#: Other grids than the committed 17x17: the pic14 assembly with another row stride and
#: non-uniform cells, and on the PIC18 the C with per-row assembly (the whole-assembly
#: fis_eval_q is for 17-node axes only).
OTHER_GRIDS = {
    "33x33": Grid.uniform(33, 33),
    "blocks_x17": Grid((Axis.from_block_shifts([5, 4, 3, 2, 2, 3, 4, 5]), Axis.uniform(17))),
}


@pytest.mark.slow
@pytest.mark.toolchain
@pytest.mark.parametrize("grid", sorted(OTHER_GRIDS))
@pytest.mark.parametrize("target", sorted(PORTS))
def test_pic_fis_eval_q_equals_model_on_other_grids(
    target: str, grid: str, pic_toolchain: Path, tmp_path: Path, repo_root: Path
) -> None:
    from codegen.generate import generate

    tables_dir = tmp_path / "tables"
    gen = generate(
        repo_root / "fuzzy" / "data" / "ball_follow.fis", tables_dir, grid=OTHER_GRIDS[grid], progress=False
    )
    got = _pic_checksum(target, pic_toolchain, tables_dir, tmp_path)
    assert got == _model_checksum(gen.tables)
