"""The PIC toolchain driver without the firmware: gpsim output and map parsers, missing tools."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from fuzzytrack.pic.bench import bench
from fuzzytrack.pic.build import build, parse_map, parse_map_symbols
from fuzzytrack.pic.gpsim import (
    RegisterWrite,
    parse_breaks,
    parse_cycles,
    parse_register_log,
    parse_uart_bytes,
)
from fuzzytrack.pic.toolchain import INSTALL_COMMAND, ToolchainError

_GPSIM_OUTPUT = """**gpsim> running...
Hit a Breakpoint!
0: p16f877a Execution at line_0bf8(0xbf8)
  BREAK: #150994944
0x000000000001C988 p16f877a 0x04E5 0x23F8 call\t0x03f8
372: **gpsim> 117130 = 0x0001C98A
running...
<5A><46><46><59>cycle break: 0x7a1200 = 8000000
**gpsim> 8000001 = 0x007A1201
"""

_GPSIM_LOG = """0x00000000002DE0BF p16f877a 0x0421 0x1486 bsf\t_PORTBbits,1
782:   Wrote: 0x0002 to _PORTBbits(0x0006) was 0x0000
0x00000000002DF008 p16f877a 0x0441 0x1406 bsf\t_PORTBbits,0
835:   Wrote: 0x0003 to _PORTBbits(0x0006) was 0x0002
  Read: 0x00C0 from _INTCONbits(0x000B)
  Wrote: 0x00C2 to _INTCONbits(0x000B) was 0x00C0
0x00000000002DCC7C p16f877a 0x00BC 0x03EB decf\t_step_ramp_div,f
  Wrote: 0x0009 to _step_ramp_div(0x00EB) was 0x000A
"""

_MAP = """                                 Section Info
                  Section       Type    Address   Location Size(Bytes)
                ---------  ---------  ---------  ---------  ---------
                  STARTUP       code   0x000000    program   0x000008
              c_interrupt       code   0x000004    program   0x00017c
.config_2007_BUILD/16F877A/OBJ/MAIN_PIC.O       code   0x002007    program   0x000002
   UD_abs_pic16f877a_0006      udata   0x000006       data   0x000001
            UDL_hal_pic_0      udata   0x000020       data   0x000018
                sharebank      udata   0x000070       data   0x000010
                UDL_app_0      udata   0x0000a0       data   0x00000a

                              Symbols - Sorted by Name
                     Name    Address   Location    Storage File
                ---------  ---------  ---------  --------- ---------
             _bench_begin   0x000bf8    program     extern build/16f877a-bench/obj/bench_pic.asm
           _step_ramp_div   0x0000d8       data     extern build/16f877a/obj/stepper.asm
"""


def test_gpsim_output_parsers() -> None:
    """UART bytes, cycle counts and breakpoint addresses from gpsim's console output."""
    assert parse_uart_bytes(_GPSIM_OUTPUT) == bytes([0x5A, 0x46, 0x46, 0x59])
    assert parse_cycles(_GPSIM_OUTPUT) == [117130, 8000001]
    assert parse_breaks(_GPSIM_OUTPUT) == [0xBF8]


def test_register_log_parser(tmp_path: Path) -> None:
    """Writes take the cycle of the instruction line above them; filter by address or name."""
    log = tmp_path / "gpsim.log"
    log.write_text(_GPSIM_LOG, encoding="utf-8")
    assert parse_register_log(log, 0x006) == [RegisterWrite(0x2DE0BF, 2), RegisterWrite(0x2DF008, 3)]
    assert parse_register_log(log, "_INTCONbits") == [RegisterWrite(0x2DF008, 0xC2)]
    assert parse_register_log(log, "_step_ramp_div") == [RegisterWrite(0x2DCC7C, 9)]


def test_map_parser(tmp_path: Path) -> None:
    """Flash words exclude the config word; RAM counts GPR sections only (not the SFR at 0x06)."""
    m = tmp_path / "fw.map"
    m.write_text(_MAP, encoding="utf-8")
    usage = parse_map(m, "16f877a")
    assert usage.flash_words == (0x8 + 0x17C) // 2
    assert usage.ram_bytes == 0x18 + 0x10 + 0x0A
    assert parse_map_symbols(m) == {"_bench_begin": 0xBF8}
    assert parse_map_symbols(m, memory="data") == {"_step_ramp_div": 0xD8}
    (tmp_path / "empty.map").write_text("not a map\n", encoding="utf-8")
    with pytest.raises(ValueError, match="no section table"):
        parse_map(tmp_path / "empty.map", "16f877a")


def test_missing_toolchain_names_the_install_command(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """Without SDCC the API and the CLI say which tool is missing and how to install it."""
    monkeypatch.setenv("FUZZYTRACK_PIC_PREFIX", str(tmp_path / "nowhere"))
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(ToolchainError, match=re.escape(INSTALL_COMMAND)):
        build("16f877a")
    with pytest.raises(ToolchainError, match=r"gpsim|sdcc"):
        bench("18f4550")
    from fuzzytrack.cli import main

    assert main(["firmware", "build", "--target", "16f877a"]) == 1
    err = capsys.readouterr().err
    assert "sdcc" in err and INSTALL_COMMAND in err
    assert err.count("\n") == 1  # one line, no traceback
