"""The PIC firmware built with SDCC and run in gpsim, for both boards.

Each test needs the PIC toolchain and skips with the install command when it is
missing (fixture ``pic_toolchain``); CI installs it.  One scripted session per
target drives the real hex through gpsim's ``usart`` module and logs every write
to the STEP/DIR port, to the stepper targets and to the tick counter; the tests
compare

* the STEP pulses and DIR levels tick by tick with a step-for-step model of the
  rate generator documented in ``firmware/src/stepper.h`` (phase accumulator,
  acceleration ramp, DIR change at the 0 -> +-1 crossing),
* the status replies with PROTOCOL.md (CRC-8/SMBUS, counters, flags), the fuzzy
  rates with the interpolation that ``firmware/generated/fuzzy_tables.h``
  documents, evaluated on the node tables read from the generated C,
* the link watchdog's stop 500 ms after the last valid input,
* corrupt bytes counted in ``rx_dropped`` / ``frame_errors`` and survived.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import pytest

from fuzzytrack.pic.bench import bench
from fuzzytrack.pic.build import BuildResult, build, parse_map
from fuzzytrack.pic.gpsim import (
    GpsimScript,
    RegisterWrite,
    parse_cycles,
    parse_register_log,
    parse_uart_bytes,
    run_gpsim,
)
from fuzzytrack.pic.toolchain import FIRMWARE_DIR, TARGETS
from fuzzytrack.robot.protocol import (
    REPLY_FLAG_BALL_FOUND,
    REPLY_FLAG_FUZZY,
    REPLY_FLAG_LEGACY,
    REPLY_FLAG_WATCHDOG,
    REPLY_LEN,
    REPLY_SYNC,
    StatusReply,
    crc8,
    encode_measurement_q,
    encode_rates_q,
    legacy_rates_q,
)

CYCLES_PER_MS = 5_000  # 20 MHz crystal: 5 MHz instruction clock
TABLES = FIRMWARE_DIR / "generated"
CONFIG_H = FIRMWARE_DIR / "src" / "config.h"
#: The STEP/DIR port's data address: PORTB on the 16F877A, LATB on the 18F4550.
PORT_ADDRESS = {"16f877a": 0x006, "18f4550": 0xF8A}
#: PIR1: the ISR clears TMR2IF there once per tick (firmware/hal/pic/hal_pic.c).
PIR1_ADDRESS = {"16f877a": 0x00C, "18f4550": 0xF9E}
#: Bits on that port (firmware/hal/pic/pic_board.h).
STEP_BIT = (0, 2)
DIR_BIT = (1, 3)
#: The drivers' OUTPUT ENABLE (active low): RD2 (pic_board.h, PIC_OE_N_BIT), written through
#: PORTD on the 16F877A and LATD on the 18F4550; TRISD makes it an output.
OE_PORT = {"16f877a": ("portd", 0x008), "18f4550": ("latd", 0xF8C)}
OE_TRIS = {"16f877a": ("trisd", 0x088), "18f4550": ("trisd", 0xF95)}
OE_N_BIT = 2


# ---------------------------------------------------------------------------
# Reference models
# ---------------------------------------------------------------------------


def _target_symbols() -> tuple[str, str]:
    """The C names of the two stepper targets (the volatile int8_t externs of stepper.h)."""
    names = re.findall(
        r"extern\s+volatile\s+int8_t\s+(\w+)\s*;", (FIRMWARE_DIR / "src" / "stepper.h").read_text()
    )
    assert len(names) == 2, f"expected the two stepper targets in stepper.h, found {names}"
    left = [n for n in names if n.endswith("_l")]
    right = [n for n in names if n.endswith("_r")]
    assert left and right, names
    return left[0], right[0]


def _config() -> dict[str, int]:
    """The integer constants of firmware/src/config.h that the timing checks use."""
    text = CONFIG_H.read_text(encoding="utf-8")
    out: dict[str, int] = {}
    for name in ("APP_TICK_HZ", "STEP_RAMP_TICKS", "OE_IDLE_RAMP_TICKS"):
        m = re.search(rf"#define\s+{name}\s+(\d+)u?L?\b", text, flags=re.IGNORECASE)
        assert m is not None, f"{CONFIG_H}: #define {name} not found"
        out[name] = int(m.group(1))
    return out


def _table_nodes() -> tuple[int, int, list[int], list[int]]:
    """Grid size and the biased node tables from the generated C."""
    h = (TABLES / "fuzzy_tables.h").read_text(encoding="utf-8")
    c = (TABLES / "fuzzy_tables.c").read_text(encoding="utf-8")
    n0 = int(re.search(r"#define FIS_GRID_N0 (\d+)u", h).group(1))  # type: ignore[union-attr]
    n1 = int(re.search(r"#define FIS_GRID_N1 (\d+)u", h).group(1))  # type: ignore[union-attr]
    assert "uniform span" in h, "the reference below assumes a uniform power-of-two grid"
    tables = []
    for name in ("left_rate", "right_rate"):
        mirror = re.search(rf"{name} = (\w+) mirrored in x_offset_px \(exactly", h)
        if mirror is not None and name != mirror.group(1):
            # Stored once (codegen.emit_c.mirror_sources): node [i][j] is the source's [n0-1-i][j].
            src = tables[("left_rate", "right_rate").index(mirror.group(1))]
            tables.append([src[(n0 - 1 - i) * n1 + j] for i in range(n0) for j in range(n1)])
            continue
        m = re.search(rf"fis_{name}_nodes\[\d+\]\s*=\s*\{{(.*?)\}};", c, flags=re.S)
        assert m is not None, f"fis_{name}_nodes not found in fuzzy_tables.c"
        body = re.sub(r"/\*.*?\*/", "", m.group(1), flags=re.S)  # row comments hold numbers too
        tables.append([int(v) for v in re.findall(r"\d+", body)])
        assert len(tables[-1]) == n0 * n1
    return n0, n1, tables[0], tables[1]


def fis_reference(x_offset_q: int, box_size_q: int) -> tuple[int, int]:
    """fuzzy_tables.h's documented arithmetic: bilinear, 4-bit fractions, round half up."""
    n0, n1, left, right = _table_nodes()
    shift0 = (256 // (n0 - 1)).bit_length() - 1
    shift1 = (256 // (n1 - 1)).bit_length() - 1
    u0, u1 = (x_offset_q + 128) & 0xFF, box_size_q & 0xFF
    i, fx = u0 >> shift0, (u0 & ((1 << shift0) - 1)) << (4 - shift0)
    j, fy = u1 >> shift1, (u1 & ((1 << shift1) - 1)) << (4 - shift1)
    res = []
    for w in (left, right):
        w00, w01, w10, w11 = w[i * n1 + j], w[i * n1 + j + 1], w[(i + 1) * n1 + j], w[(i + 1) * n1 + j + 1]
        r0 = 16 * w00 + fy * (w01 - w00)
        r1 = 16 * w10 + fy * (w11 - w10)
        acc = 16 * r0 + fx * (r1 - r0)
        res.append(((acc + 128) >> 8) - 127)
    return res[0], res[1]


# ---------------------------------------------------------------------------
# One scripted gpsim session per target
# ---------------------------------------------------------------------------


@dataclass
class Session:
    target: str
    build: BuildResult
    ready_cycle: int
    output: str
    uart: bytes
    ticks: list[int]
    port: list[RegisterWrite]
    target_l: list[RegisterWrite]
    target_r: list[RegisterWrite]
    events: list[tuple[float, bytes]]
    #: Writes to the OE port and its TRIS register from reset on (the rest from ready on).
    oe_port: list[RegisterWrite]
    oe_tris: list[RegisterWrite]
    #: Writes to the applied rate magnitudes (stepper.h step_mag_l/_r).
    mag_l: list[RegisterWrite]
    mag_r: list[RegisterWrite]


def _events() -> list[tuple[float, bytes]]:
    """(ms after the firmware is ready, bytes sent); the session's script."""
    return [
        (5.0, b"F"),  # legacy forward: ramp 0 -> 89
        (300.0, b"B"),  # legacy back: ramp through 0 (DIR flips) to -64
        # crisp on-chip: x_offset_q -40 is left of the band: L
        (700.0, encode_measurement_q(0x11, found=True, fuzzy=False, x_offset_q=-40, box_size_q=60)),
        # fuzzy on-chip: fis_eval(37, 83)
        (800.0, encode_measurement_q(0x12, found=True, fuzzy=True, x_offset_q=37, box_size_q=83)),
        # no ball: search (P) whatever the controller
        (850.0, encode_measurement_q(0x13, found=False, fuzzy=True, x_offset_q=0, box_size_q=0)),
        # measurement frame (crisp, box 0x50 = 'P') with a bad CRC: +1 error; its sync and the 6
        # re-scanned bytes dropped (+7), its payload 'P' never executed
        (890.0, _bad_crc(encode_measurement_q(0x15, found=True, fuzzy=False, x_offset_q=0, box_size_q=0x50))),
        (900.0, bytes([0x00, 0xFF])),  # two unknown bytes: rx_dropped += 2
        (905.0, bytes([0xA5, 0x02, 0x01, 0x10, 0x10, 0x00])),  # rate frame, bad CRC: +1 error, +6 dropped
        (915.0, encode_rates_q(0x14, 50, -30)),  # valid rate frame, the last input before the silence
        # junk after the last valid input must not re-arm the watchdog (+3 dropped each)
        (1000.0, bytes([0x00, 0x13, 0x37])),
        (1300.0, bytes([0xFF, 0x00, 0x13])),
        (1600.0, b"S"),  # after > 500 ms without a valid input: reply flags the watchdog
        # Output enable: a start after the outputs were released (the watchdog stop), a stop,
        # then keep-alive stops (no watchdog) until the idle time releases the outputs.
        (1650.0, b"F"),
        (1750.0, b"S"),
        (1950.0, b"S"),
        (2150.0, b"S"),
        (2300.0, b"S"),
    ]


def _bad_crc(frame: bytes) -> bytes:
    """The frame with its CRC byte inverted."""
    return frame[:-1] + bytes([frame[-1] ^ 0xFF])


END_MS = 2450.0
#: The 'S' that reports the watchdog stop (the last event before the output-enable part).
WATCHDOG_S_MS = 1600.0


def _run_session(target: str, res: BuildResult, tmp: Path) -> Session:
    # Pass 1: the cycle at which the firmware is ready (after the LED blink).
    probe = GpsimScript(target).break_exec("_pic_ready").run().print_cycles()
    ready = parse_cycles(run_gpsim(res.cod_path, probe))[-1]
    log = tmp / f"{target}.log"
    events = _events()
    s = GpsimScript(target).usart()
    # The OE port and TRISD from reset on (pic_board_init runs before _pic_ready).
    s.log_writes(log, OE_PORT[target][0]).add(f"log w {OE_TRIS[target][0]}")
    s.break_exec("_pic_ready").run()
    tgt_l, tgt_r = _target_symbols()
    s.add(f"log w {TARGETS[target].output_register}", "log w pir1", f"log w _{tgt_l}", f"log w _{tgt_r}")
    s.add("log w _step_mag_l", "log w _step_mag_r")
    for t_ms, data in events:
        s.run_until(ready + int(t_ms * CYCLES_PER_MS)).send(data)
    s.run_until(ready + int(END_MS * CYCLES_PER_MS)).add("log off")
    out = run_gpsim(res.cod_path, s, timeout_s=300)
    assert "break cannot be set" not in out, out[:3000]
    # The ISR clears TMR2IF once per tick: one PIR1 write per tick. gpsim also logs the
    # UART's own TXIF update as a PIR1 write when it lands in the cycle of that BCF: count
    # one tick per instruction cycle.
    ticks = sorted({w.cycle for w in parse_register_log(log, PIR1_ADDRESS[target])})
    return Session(
        target=target,
        build=res,
        ready_cycle=ready,
        output=out,
        uart=parse_uart_bytes(out),
        ticks=ticks,
        port=parse_register_log(log, PORT_ADDRESS[target]),
        target_l=parse_register_log(log, f"_{tgt_l}"),
        target_r=parse_register_log(log, f"_{tgt_r}"),
        events=events,
        oe_port=parse_register_log(log, OE_PORT[target][1]),
        oe_tris=parse_register_log(log, OE_TRIS[target][1]),
        mag_l=parse_register_log(log, "_step_mag_l"),
        mag_r=parse_register_log(log, "_step_mag_r"),
    )


@pytest.fixture(scope="module", params=sorted(TARGETS))
def session(
    request: pytest.FixtureRequest, pic_toolchain: Path, tmp_path_factory: pytest.TempPathFactory
) -> Session:
    """Build the firmware for one target and run the scripted session in gpsim."""
    if not (TABLES / "fuzzy_tables.c").is_file():
        pytest.fail(
            f"{TABLES / 'fuzzy_tables.c'} missing: the generated tables are committed (fuzzytrack codegen)"
        )
    target = str(request.param)
    res = build(target)
    return _run_session(target, res, tmp_path_factory.mktemp(f"gpsim_{target}"))


def _replies(raw: bytes) -> list[StatusReply]:
    assert len(raw) % REPLY_LEN == 0, f"reply stream is not whole replies: {raw.hex(' ')}"
    out = []
    for k in range(0, len(raw), REPLY_LEN):
        chunk = raw[k : k + REPLY_LEN]
        assert chunk[0] == REPLY_SYNC, chunk.hex(" ")
        assert chunk[8] == crc8(chunk[1:8]), f"bad CRC in {chunk.hex(' ')}"
        out.append(StatusReply.decode(chunk))
    return out


# ---------------------------------------------------------------------------
# Tests
# ---------------------------------------------------------------------------


# ---------------------------------------------------------------------------
# Without the toolchain: parsers and the missing-tool message
# ---------------------------------------------------------------------------


def test_crc8_check_value() -> None:
    """PROTOCOL.md's CRC-8/SMBUS check value, so the reply checks below mean something."""
    assert crc8(b"123456789") == 0xF4


@pytest.mark.toolchain
def test_status_replies(session: Session) -> None:
    """Every accepted input gets one reply with the right content and a valid CRC-8."""
    replies = _replies(session.uart)
    legacy = legacy_rates_q()
    fz = fis_reference(37, 83)
    expected = [
        StatusReply(ord("F"), "F", *legacy["F"], 0, 0, REPLY_FLAG_LEGACY),
        StatusReply(ord("B"), "B", *legacy["B"], 0, 0, REPLY_FLAG_LEGACY),
        # x_offset_q -40 is outside the +-28 band, box 60 in 10..129: L.
        StatusReply(0x11, "L", *legacy["L"], 0, 0, REPLY_FLAG_BALL_FOUND),
        StatusReply(0x12, None, fz[0], fz[1], 0, 0, REPLY_FLAG_FUZZY | REPLY_FLAG_BALL_FOUND),
        # No ball: search (P) whatever the controller.
        StatusReply(0x13, "P", *legacy["P"], 0, 0, 0),
        # 7 bytes of the bad-CRC measurement frame, 2 unknown bytes, 6 of the bad-CRC rate
        # frame dropped; 2 frame errors.
        StatusReply(0x14, None, 50, -30, 15, 2, 0),
        # + 6 junk bytes after it.
        StatusReply(ord("S"), "S", *legacy["S"], 21, 2, REPLY_FLAG_LEGACY | REPLY_FLAG_WATCHDOG),
        StatusReply(ord("F"), "F", *legacy["F"], 21, 2, REPLY_FLAG_LEGACY),
        *[StatusReply(ord("S"), "S", *legacy["S"], 21, 2, REPLY_FLAG_LEGACY)] * 4,
    ]
    assert replies == expected


def _pic_motion(session: Session) -> list[tuple[int, int, int, int]]:
    """Per tick: (pulses left, pulses right, position left, position right) after the tick.

    A STEP rising edge written during tick i's interrupt (between the tick's PIR1 write
    and the next one) belongs to tick i; its direction is the DIR pin's level then.
    """
    ticks = session.ticks
    writes = session.port
    port_value = (1 << DIR_BIT[0]) | (1 << DIR_BIT[1])  # stepper_init: STEP low, DIR forward
    pulses = [0, 0]
    pos = [0, 0]
    out = []
    k = 0
    while k < len(writes) and writes[k].cycle < ticks[0]:
        port_value = writes[k].value
        k += 1
    for i in range(len(ticks)):
        nxt = ticks[i + 1] if i + 1 < len(ticks) else ticks[i] + 1_000_000
        while k < len(writes) and writes[k].cycle < nxt:
            new = writes[k].value
            for m in (0, 1):
                if (new >> STEP_BIT[m]) & 1 and not (port_value >> STEP_BIT[m]) & 1:
                    pulses[m] += 1
                    pos[m] += 1 if (new >> DIR_BIT[m]) & 1 else -1
            port_value = new
            k += 1
        out.append((pulses[0], pulses[1], pos[0], pos[1]))
    return out


def _deliveries(session: Session) -> list[tuple[int, bytes, bool]]:
    """(tick, bytes, valid) for every event: when the PIC acted on it, in ticks from the log start.

    A valid input takes effect before the first tick after the PIC wrote its stepper targets
    (the logged main-loop write right after the input's last byte); other bytes, which write
    no targets, before the first tick after their last bit arrived.
    """
    byte_cycles = 10 * 5_000_000 // 9600  # 10 bits of 8N1 at 9600 baud
    out = []
    for t_ms, data in session.events:
        sent = session.ready_cycle + int(t_ms * CYCLES_PER_MS)
        done = sent + len(data) * byte_cycles
        after = [
            w.cycle for w in session.target_l if done - byte_cycles < w.cycle < done + 10 * CYCLES_PER_MS
        ]
        at = after[0] if after else done
        out.append((sum(1 for c in session.ticks if c < at), data, bool(after)))
    return out


def _host_replay(session: Session) -> list[tuple[int, int, int, int]]:
    """The same inputs through the host build of the firmware logic, tick by tick.

    Each valid input is delivered before the first tick after the PIC wrote its stepper
    targets (the logged write), every other byte before the first tick after its last bit
    arrived; the host build (libfwhost.so, the same C compiled by gcc) then runs one
    app_tick per tick like the PIC's timer interrupt.
    """
    from fuzzytrack.pic.build import build_host_lib
    from fuzzytrack.robot.backends.host import HostFirmware

    host = HostFirmware(build_host_lib())
    host.reset()
    ticks = session.ticks
    deliveries = [(k, data) for k, data, _ in _deliveries(session)]
    out = []
    d = 0
    for i in range(len(ticks)):
        while d < len(deliveries) and deliveries[d][0] <= i:
            host.rx(deliveries[d][1])
            d += 1
        host.advance_ticks(1)
        m = host.motors()
        out.append((m.pulses[0], m.pulses[1], m.position_steps[0], m.position_steps[1]))
    host.close()
    return out


@pytest.mark.toolchain
def test_step_pulses_and_dir_match_the_host_build(session: Session) -> None:
    """STEP pulses and DIR on the pins equal, tick by tick, the host build of the same logic.

    This checks SDCC's code and the PIC HAL (pin map, tick timer, ISR) against gcc's build
    of firmware/src, which the host unit tests check against the rate generator's spec.
    """
    cfg = _config()
    assert abs(len(session.ticks) - END_MS * cfg["APP_TICK_HZ"] / 1000) < 3
    pic = _pic_motion(session)
    host = _host_replay(session)
    assert len(pic) == len(host)
    first_diff = next((i for i, (a, b) in enumerate(zip(pic, host, strict=True)) if a != b), None)
    assert first_diff is None, (
        f"tick {first_diff}: PIC (pulses L, R, position L, R) {pic[first_diff]} != host {host[first_diff]}"
    )
    # The session moved both motors forward and back, with many pulses.
    final_pulses = pic[-1][:2]
    assert min(final_pulses) > 300
    assert any(p[2] < pic[i - 1][2] for i, p in enumerate(pic[1:], 1))  # left stepped backward
    assert any(p[2] > pic[i - 1][2] for i, p in enumerate(pic[1:], 1))  # and forward


@pytest.mark.toolchain
def test_step_pulses_and_dir_match_stepgen(session: Session) -> None:
    """STEP pulses, positions and DIR levels on the pins equal fuzzytrack.sim.stepgen's, tick by tick.

    fuzzytrack/sim/stepgen.py is the step-for-step model of firmware/src/stepper.h and the
    watchdog; it gets each valid input's targets (the rates its status reply reports)
    before the tick after which the PIC applied them, and must predict every pulse.
    """
    from fuzzytrack.sim.stepgen import StepGen

    replies = _replies(session.uart)
    valid = [(k, data) for k, data, ok in _deliveries(session) if ok]
    assert len(valid) == len(replies), "one target write per answered input"
    gen = StepGen()
    pic = _pic_motion(session)
    dirs = _pic_dir_levels(session)
    j = 0
    for i in range(len(session.ticks)):
        while j < len(valid) and valid[j][0] <= i:
            gen.command(replies[j].left_rate_q, replies[j].right_rate_q)
            j += 1
        gen.tick()
        left, right = gen.motors
        model = (left.pulses, right.pulses, left.position, right.position)
        assert pic[i] == model, f"tick {i}: PIC (pulses L, R, position L, R) {pic[i]} != stepgen {model}"
        assert dirs[i] == (left.dir, right.dir), f"tick {i}: DIR pins {dirs[i]} != stepgen"
    assert gen.watchdog_events == 1


def _pic_dir_levels(session: Session) -> list[tuple[int, int]]:
    """The DIR pin levels (left, right) at the end of every tick."""
    level = (1 << DIR_BIT[0]) | (1 << DIR_BIT[1])  # stepper_init: forward
    out = []
    k = 0
    writes = session.port
    ticks = session.ticks
    for i in range(len(ticks)):
        nxt = ticks[i + 1] if i + 1 < len(ticks) else ticks[i] + 1_000_000
        while k < len(writes) and writes[k].cycle < nxt:
            level = writes[k].value
            k += 1
        out.append(((level >> DIR_BIT[0]) & 1, (level >> DIR_BIT[1]) & 1))
    return out


@pytest.mark.toolchain
def test_step_pulses_last_one_tick(session: Session) -> None:
    """Each STEP pulse lasts about one tick (200 us at 5 kHz), far above the UCN5804B's 3 us minimum."""
    tick_cycles = 5_000_000 // _config()["APP_TICK_HZ"]
    for m in (0, 1):
        bit = 1 << STEP_BIT[m]
        level = 0
        rise = -1
        widths = []
        for w in session.port:
            v = w.value & bit
            if v and not level:
                rise = w.cycle
            elif level and not v and rise >= 0:
                widths.append(w.cycle - rise)
            level = v
        assert len(widths) > 300
        # STEP rises late in one tick's interrupt and falls early in the next: one tick period
        # minus the interrupt's varying path length up to the rising edge.
        assert tick_cycles // 2 < min(widths) and max(widths) <= tick_cycles + 100
        assert min(widths) >= 15  # 3 us = 15 instruction cycles (UCN5804B data sheet)


@pytest.mark.toolchain
def test_watchdog_stops_both_motors_after_500_ms(session: Session) -> None:
    """Targets go to 0 in the ISR 500 ms after the last valid frame, and the pulses stop."""
    cfg = _config()
    s_time = session.ready_cycle + int(WATCHDOG_S_MS * CYCLES_PER_MS)
    last_input = max(w.cycle for w in session.target_l if w.value != 0 and w.cycle < s_time)
    zeroed = [w for w in session.target_l if last_input < w.cycle < s_time and w.value == 0]
    zeroed_r = [w for w in session.target_r if last_input < w.cycle < s_time and w.value == 0]
    assert zeroed and zeroed_r, "the watchdog never zeroed the targets"
    tick_cycles = 5_000_000 // cfg["APP_TICK_HZ"]
    delay = zeroed[0].cycle - last_input
    # PROTOCOL.md: no valid input for 500 ms stops the motors. The firmware counts 2 ms ramp
    # ticks, so the stop lands 500..502 ms after the input, plus the ISR's own latency.
    assert 500 * CYCLES_PER_MS <= delay <= 502 * CYCLES_PER_MS + tick_cycles, delay / CYCLES_PER_MS
    # Once the ramp has brought both rates to 0 (one code per STEP_RAMP_TICKS ticks from the
    # last targets), no STEP edge until the 'S'.
    last_codes = []
    for ws in (session.target_l, session.target_r):
        v = [w.value for w in ws if w.cycle <= last_input][-1]
        last_codes.append(abs(v - 256 if v > 127 else v))
    ramp_cycles = (max(last_codes) + 1) * cfg["STEP_RAMP_TICKS"] * tick_cycles
    quiet_from = zeroed[0].cycle + ramp_cycles
    assert quiet_from < s_time - 50 * CYCLES_PER_MS, "the quiet window would be empty"
    step_mask = (1 << STEP_BIT[0]) | (1 << STEP_BIT[1])
    rising = [
        b.cycle
        for a, b in zip(session.port, session.port[1:], strict=False)
        if (b.value & ~a.value & step_mask) and quiet_from < b.cycle < s_time
    ]
    assert rising == []


# ---------------------------------------------------------------------------
# Drivers' output enable (RD2, active low) on the pin, issue 16
# ---------------------------------------------------------------------------


def _oe_edges(session: Session) -> list[tuple[int, bool]]:
    """(cycle, active) at every change of the OE pin's level, from reset on (active = low)."""
    out: list[tuple[int, bool]] = []
    for w in session.oe_port:
        active = not (w.value >> OE_N_BIT) & 1
        if not out or out[-1][1] != active:
            out.append((w.cycle, active))
    return out


def _oe_active_at(edges: list[tuple[int, bool]], cycle: int) -> bool:
    level = False  # the board's pull-up: released until the first write
    for c, active in edges:
        if c > cycle:
            break
        level = active
    return level


def _step_rises(session: Session) -> list[int]:
    """Cycles of every STEP rising edge (either motor) from ready on."""
    mask = (1 << STEP_BIT[0]) | (1 << STEP_BIT[1])
    prev = 0
    out = []
    for w in session.port:
        if w.value & ~prev & mask:
            out.append(w.cycle)
        prev = w.value
    return out


def _standstill_after(session: Session, cycle: int) -> int:
    """The first cycle after ``cycle`` at which both applied rate magnitudes are 0."""
    mags = [0, 0]
    writes = sorted(
        [(w.cycle, 0, w.value) for w in session.mag_l] + [(w.cycle, 1, w.value) for w in session.mag_r]
    )
    for c, m, v in writes:
        mags[m] = v
        if c > cycle and mags == [0, 0]:
            return c
    raise AssertionError(f"the motors never came to a standstill after cycle {cycle}")


def _first_step_tick(cfg: dict[str, int]) -> int:
    """Ticks from a full-rate start (rate 1 code, phase 0) to its first step (stepper.h)."""
    text = CONFIG_H.read_text(encoding="utf-8")
    m = re.search(r"#define\s+STEP_MAX_HZ\s+(\d+)", text)
    assert m is not None
    max_hz = int(m.group(1))
    modulus = (127 * cfg["APP_TICK_HZ"] + max_hz // 2) // max_hz
    phase, mag, t = 0, 1, 0
    while True:
        if t and t % cfg["STEP_RAMP_TICKS"] == 0:
            mag += 1
        phase += mag
        if phase >= modulus:
            return t
        t += 1


def _event_cycle(session: Session, t_ms: float) -> int:
    return session.ready_cycle + int(t_ms * CYCLES_PER_MS)


@pytest.mark.toolchain
def test_output_enable_is_released_from_reset_and_enabled_before_each_start(session: Session) -> None:
    """RD2 is an output driven high (released) from the board init until the first start; it goes
    low (enabled) at the first ramp tick after a start command, 107 ticks (the ramp from 0) before
    that motor's first STEP pulse, and no STEP pulse ever comes while the outputs are released."""
    cfg = _config()
    tick = 5_000_000 // cfg["APP_TICK_HZ"]
    edges = _oe_edges(session)
    assert edges and edges[0][1] is False, f"first OE write is not 'released': {edges[:3]}"
    # TRISD bit 2 cleared (an output) from the board init on, before the first start.
    assert session.oe_tris and not (session.oe_tris[-1].value >> OE_N_BIT) & 1
    assert session.oe_tris[0].cycle < session.ready_cycle
    rises = _step_rises(session)
    assert rises
    starts = [_event_cycle(session, t) for t, data in session.events if data == b"F"]
    assert len(starts) == 2
    byte_cycles = 10 * 5_000_000 // 9600
    for k, start in enumerate(starts):
        # The command's targets are written when its byte has arrived.
        written = min(w.cycle for w in session.target_l if w.cycle > start and w.value != 0)
        assert not _oe_active_at(edges, written), f"start {k}: outputs already enabled before the command"
        on = min(c for c, active in edges if active and c > start)
        # Enabled on the first ramp tick (every STEP_RAMP_TICKS ticks) after the command.
        assert 0 < on - written <= cfg["STEP_RAMP_TICKS"] * tick + tick, (on - written) / tick
        first_step = min(c for c in rises if c > start)
        # The phase starts at 0 with the rate at 1 code and climbing one code per ramp tick,
        # so the first step is as early as a start can make it: exactly that many ticks.
        lead = (first_step - on) / tick
        assert abs(lead - _first_step_tick(cfg)) < 0.2, f"start {k}: first step {lead:.2f} ticks after OE"
        assert lead > 100
        assert start <= written <= start + 2 * byte_cycles
    # Never a step with the outputs released (a lost step on the real drivers).
    released = [c for c in rises if not _oe_active_at(edges, c)]
    assert released == [], f"{len(released)} STEP pulses while OE was released"


@pytest.mark.toolchain
def test_output_enable_is_released_at_standstill_after_a_watchdog_stop(session: Session) -> None:
    """After the watchdog's stop the outputs stay enabled while the motors decelerate (released at
    speed a stepper would coast) and are released in the very tick both stand still, not an idle
    time (0.5 s) later: the watchdog's own release."""
    tick = 5_000_000 // _config()["APP_TICK_HZ"]
    s_time = _event_cycle(session, WATCHDOG_S_MS)
    last_input = max(w.cycle for w in session.target_l if w.value != 0 and w.cycle < s_time)
    stop = min(w.cycle for w in session.target_l if last_input < w.cycle < s_time and w.value == 0)
    still = _standstill_after(session, stop)
    assert still - stop > 20 * tick, "no deceleration to watch"
    edges = _oe_edges(session)
    assert all(_oe_active_at(edges, c) for c in range(stop, still, tick)), "released while decelerating"
    off = [c for c, active in edges if not active and stop < c < s_time]
    assert len(off) == 1, off
    assert 0 <= off[0] - still < tick, f"released {(off[0] - still) / tick:.1f} ticks after the standstill"


@pytest.mark.toolchain
def test_output_enable_is_released_after_the_idle_time(session: Session) -> None:
    """With both targets zero and the link alive (keep-alive 'S' every 150..200 ms, so no
    watchdog stop), the outputs are released OE_IDLE_RAMP_TICKS ramp ticks after both motors
    stood still (config.h: 250 -> 498..500 ms), and not before."""
    cfg = _config()
    tick = 5_000_000 // cfg["APP_TICK_HZ"]
    ramp = cfg["STEP_RAMP_TICKS"] * tick
    stop_cmd = _event_cycle(session, 1750.0)
    stop = min(w.cycle for w in session.target_l if w.cycle > stop_cmd)
    still = _standstill_after(session, stop)
    edges = _oe_edges(session)
    assert _oe_active_at(edges, still), "outputs not enabled when the motors stopped"
    off = [c for c, active in edges if not active and c > stop]
    assert len(off) == 1, f"OE releases after the stop: {off}"
    # The ramp tick at the standstill counts the first of the OE_IDLE_RAMP_TICKS.
    expected = still + (cfg["OE_IDLE_RAMP_TICKS"] - 1) * ramp
    assert abs(off[0] - expected) < tick, (
        f"released {(off[0] - still) / CYCLES_PER_MS:.2f} ms after the standstill, expected "
        f"{(expected - still) / CYCLES_PER_MS:.2f} ms"
    )
    # The keep-alive stops kept the watchdog from tripping (it would release the outputs at
    # once): no reply after the one reporting the first stop flags it.
    assert not any(r.flags & REPLY_FLAG_WATCHDOG for r in _replies(session.uart)[-5:])
    assert off[0] < _event_cycle(session, END_MS)


@pytest.mark.toolchain
def test_memory_use_is_reported(session: Session) -> None:
    """The map parser finds code and RAM, within the parts' physical sizes."""
    usage = parse_map(session.build.map_path, session.target)
    assert usage.flash_words == session.build.flash_words
    physical = {"16f877a": (8192, 368), "18f4550": (16384, 2048)}[session.target]
    assert 500 < usage.flash_words <= physical[0]
    assert 50 < usage.ram_bytes <= physical[1]


# ---------------------------------------------------------------------------
# Interrupt safety of the pic14 build (static, on SDCC's assembly)
# ---------------------------------------------------------------------------

_FUNC = re.compile(r"^(_[A-Za-z0-9_]+):\s*$")
_CALL = re.compile(r"^\s+CALL\s+(_{1,2}[A-Za-z0-9_]+)", re.IGNORECASE)
_STK = re.compile(r"\bSTK(\d\d)\b")
_LOCAL_LABEL = re.compile(r"^_\d+_DS_$")  # SDCC's labels inside a function


def _asm_graph(obj_dir: Path) -> tuple[dict[str, set[str]], dict[str, set[int]]]:
    calls: dict[str, set[str]] = {}
    stk: dict[str, set[int]] = {}
    for asm in sorted(obj_dir.glob("*.asm")):
        fn: str | None = None
        for line in asm.read_text(encoding="utf-8", errors="replace").splitlines():
            code = line.split(";", 1)[0]
            m = _FUNC.match(code)
            if m is not None and _LOCAL_LABEL.match(m.group(1)) is None:
                fn = m.group(1)
                calls.setdefault(fn, set())
                stk.setdefault(fn, set())
                continue
            if fn is None:
                continue
            c = _CALL.match(code)
            if c is not None:
                calls[fn].add(c.group(1))
            stk[fn].update(
                int(n) for n in _STK.findall(code) if "extern" not in code and "global" not in code
            )
    return calls, stk


def _reach(calls: dict[str, set[str]], root: str) -> set[str]:
    seen: set[str] = set()
    todo = [root]
    while todo:
        f = todo.pop()
        if f in seen:
            continue
        seen.add(f)
        todo.extend(calls.get(f, set()))
    return seen


def _chain(calls: dict[str, set[str]], f: str, stack: tuple[str, ...] = ()) -> tuple[str, ...]:
    """The longest call chain from ``f`` (``f`` first); library helpers count as leaves."""
    assert f not in stack, f"recursion through {f}"
    best: tuple[str, ...] = ()
    for g in sorted(calls.get(f, set())):
        sub = _chain(calls, g, (*stack, f)) if g in calls else (g,)
        if len(sub) > len(best):
            best = sub
    return (f, *best)


@pytest.mark.toolchain
def test_pic14_interrupt_context_is_safe(pic_toolchain: Path) -> None:
    """The ISR saves exactly what the code it reaches uses, and the 8-level stack suffices.

    SDCC's pic14 ISR does not save the STK00..STK12 argument registers, so nothing
    reachable from the ISR may use them (hal_step/hal_dir are the pin macros of
    hal/pic/pic_pins.h; a function taking two arguments there would need STK00 saved).  Functions
    with static scratch must not be reachable from both contexts, except hal_step and
    hal_dir, which the main line calls only from stepper_init() before the interrupts
    are enabled.  Call depth: main's deepest chain plus the interrupt's (whose entry
    itself takes a level) must fit the 16F877A's 8-level hardware stack.
    """
    res = build("16f877a")
    calls, stk = _asm_graph(res.hex_path.parent / "obj")
    isr = "_pic_isr"
    assert isr in calls
    in_isr = _reach(calls, isr)
    in_main = _reach(calls, "_main")
    used = set().union(*(stk.get(f, set()) for f in in_isr))
    assert not used, f"code reachable from the ISR uses STK{sorted(used)}, which SDCC's ISR does not save"
    shared = (in_isr & in_main) - {"_hal_step", "_hal_dir"}
    assert shared == set(), f"reachable from both the ISR and main: {sorted(shared)}"
    # main itself takes no stack level; each call below it takes one. The interrupt's entry
    # takes one, and each call inside it another.
    main_chain, isr_chain = _chain(calls, "_main"), _chain(calls, isr)
    depth = (len(main_chain) - 1) + len(isr_chain)
    assert depth <= 8, (
        f"worst-case hardware stack depth {depth} > 8: main {' -> '.join(main_chain)} "
        f"interrupted at its deepest point by {' -> '.join(isr_chain)}"
    )


# ---------------------------------------------------------------------------
# Bench
# ---------------------------------------------------------------------------


@pytest.mark.toolchain
@pytest.mark.parametrize("target", sorted(TARGETS))
def test_bench_counts_cycles(target: str, pic_toolchain: Path) -> None:
    """The bench reads gpsim's cycle counter around each measured call.

    Its numbers are measurements, not pass/fail budgets (those are reported by
    ``fuzzytrack firmware bench``); here they must be consistent: the fuzzy
    controller costs at least fis_eval, a whole frame more than its controller
    share, and a tick less than its 1,000-cycle period.
    """
    r = bench(target)
    assert r.calibration_cycles > 0
    assert r.fis_eval.min > 20
    assert r.fuzzy_control is not None and r.crisp_control is not None
    assert r.fuzzy_control.min >= r.fis_eval.min
    assert r.fuzzy_frame.min > r.fuzzy_control.max
    assert r.crisp_frame.min > r.crisp_control.max
    assert 0 < r.tick.max < 5_000_000 // _config()["APP_TICK_HZ"]
    assert r.crc8_byte_cycles > 0
    # Issue 16 item 11: fis_eval timed on all 65,536 inputs; its worst input is the last bench
    # point, so the bench's maxima are the worst case over all inputs.
    w = r.fis_worst
    assert w is not None and 0 < w.best_cycles <= w.worst_cycles
    assert r.fis_eval.samples[-1] == r.fis_eval.max
    assert r.fuzzy_update_with_ticks_cycles >= r.fuzzy_update_cycles + r.tick.max
    # Measured with the tick interrupt stepping both motors at full rate: never cheaper than
    # without, and dearer whenever the update is longer than one 1,000-cycle tick period.
    assert r.fuzzy_control_with_ticks is not None and r.fuzzy_frame_with_ticks is not None
    assert r.fuzzy_control_with_ticks >= r.fuzzy_update_cycles
    assert r.fuzzy_frame_with_ticks > r.fuzzy_frame.max  # a frame spans > 1 tick on both parts
    if r.fuzzy_update_cycles > 5_000_000 // _config()["APP_TICK_HZ"]:
        assert r.fuzzy_control_with_ticks > r.fuzzy_update_cycles  # at least one tick inside
    # The budgets (firmware/README.md, Resources): the update itself, and as measured with the
    # tick interrupt at full rate, on both parts; on the 16F877A also the bound over the worst
    # app_tick, which the PIC18 misses by a few cycles (its figures and why: the README).
    assert r.within_budget, (r.fuzzy_update_cycles, r.budget_cycles)
    assert r.fuzzy_control_with_ticks <= r.budget_cycles
    if target == "16f877a":
        assert r.fuzzy_update_with_ticks_cycles <= r.budget_cycles


# ---------------------------------------------------------------------------
# Issue 16: stack depth from the build, brown-out reset, PORTB shadow, ring indices
# ---------------------------------------------------------------------------


def _hex_words(hex_path: Path) -> dict[int, int]:
    """Byte address -> byte of an Intel hex file (extended linear addresses included)."""
    out: dict[int, int] = {}
    base = 0
    for line in hex_path.read_text().splitlines():
        if not line.startswith(":"):
            continue
        raw = bytes.fromhex(line[1:])
        n, addr, kind, data = raw[0], (raw[1] << 8) | raw[2], raw[3], raw[4 : 4 + raw[0]]
        if kind == 4:
            base = ((data[0] << 8) | data[1]) << 16
        elif kind == 0:
            for i in range(n):
                out[base + addr + i] = data[i]
    return out


@pytest.mark.toolchain
def test_brown_out_reset_is_on(pic_toolchain: Path) -> None:
    """The motors share the supply: BOR holds the chip in reset through a sag (pic_config.h)."""
    b = _hex_words(build("16f877a").hex_path)
    config = b[0x2007 * 2] | (b[0x2007 * 2 + 1] << 8)  # word 0x2007 = bytes 0x400E/0x400F
    assert config & (1 << 6), f"16F877A config word 0x{config:04X}: BOREN (bit 6) is off"
    c2l = _hex_words(build("18f4550").hex_path)[0x300002]
    assert (c2l >> 1) & 0x3 == 0x3, f"18F4550 CONFIG2L 0x{c2l:02X}: BOR not enabled in hardware"
    assert (c2l >> 3) & 0x3 == 0x1, f"18F4550 CONFIG2L 0x{c2l:02X}: BORV is not 1 (4.33 V)"


@pytest.mark.toolchain
def test_build_reports_and_limits_the_stack_depth(
    pic_toolchain: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``stack_levels`` comes from the build's call graph; a build above the limit fails."""
    import fuzzytrack.pic.build as pic_build
    from fuzzytrack.cli import main

    res = build("16f877a")
    # main -> app_rx_byte -> ctl_measurement -> fis_eval_q -> its table read (4 calls) + the
    # interrupt (1: app_tick's body is expanded in the ISR) = 5 (firmware/README.md).
    assert res.stack is not None and res.stack_levels == 5
    assert res.stack.main_chain[:3] == ("_main", "_app_rx_byte", "_ctl_measurement")
    assert res.stack.isr_chain[0] == "_pic_isr"
    # The test's own walk of the assembly agrees.
    calls, _ = _asm_graph(res.hex_path.parent / "obj")
    assert (len(_chain(calls, "_main")) - 1) + len(_chain(calls, "_pic_isr")) == res.stack_levels
    monkeypatch.setitem(pic_build.STACK_LIMIT, "16f877a", 4)
    with pytest.raises(pic_build.BuildError, match=r"stack depth 5 levels > 4 allowed .*_fis_rd_k[ab]"):
        build("16f877a")
    monkeypatch.undo()
    assert main(["firmware", "build", "--target", "16f877a", "--json"]) == 0


@pytest.mark.toolchain
def test_portb_is_never_read_modify_written(pic_toolchain: Path) -> None:
    """On the 16F877A the STEP/DIR bits are set in a RAM shadow copied whole to PORTB:
    no BSF/BCF (read-modify-write of the pins) on PORTB anywhere."""
    obj = build("16f877a").hex_path.parent / "obj"
    rmw = re.compile(r"^\s*(BSF|BCF)\s+_PORTB(bits)?\b", re.IGNORECASE)
    hits = [
        f"{asm.name}: {line.strip()}"
        for asm in obj.glob("*.asm")
        for line in asm.read_text(errors="replace").splitlines()
        if rmw.match(line.split(";", 1)[0])
    ]
    assert hits == []
    writes = sum(
        1
        for asm in obj.glob("*.asm")
        for line in asm.read_text(errors="replace").splitlines()
        if re.match(r"^\s*MOVWF\s+_PORTB(bits)?\b", line, re.IGNORECASE)
    )
    assert writes > 0


@pytest.mark.toolchain
def test_ring_indices_are_stored_once(pic_toolchain: Path) -> None:
    """Each UART ring index is computed in W and stored once: never incremented or masked in
    place (the other context could read an index past the ring in between)."""
    asm = (build("16f877a").hex_path.parent / "obj" / "hal_pic.asm").read_text(errors="replace")
    in_place = re.compile(
        r"^\s*(INCF|ANDWF|DECF|IORWF)\s+_(tx_head|tx_tail|pic_rx_head|pic_rx_tail)\s*,\s*(F|1)\b",
        re.IGNORECASE,
    )
    assert [ln.strip() for ln in asm.splitlines() if in_place.match(ln.split(";", 1)[0])] == []


def test_isr_shared_state_is_volatile() -> None:
    """Variables the interrupt writes and the main loop reads (or the reverse) are volatile."""
    src = FIRMWARE_DIR / "src"
    text = "".join((src / name).read_text() for name in ("watchdog.h", "app.h", "stepper.h"))
    for name in ("wd_count", "wd_events", "app_frame_age", "app_rx_idle", "step_tgt_l", "step_tgt_r"):
        assert re.search(rf"extern\s+volatile\s+u?int8_t\s+{name}\s*;", text), name
