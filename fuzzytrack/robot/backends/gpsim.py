"""The gpsim back end: the real PIC hex running in gpsim, its UART bridged to the pty.

The image is the SDCC build of ``firmware/`` (:func:`fuzzytrack.pic.build.build`);
gpsim runs as one :class:`fuzzytrack.pic.gpsim.GpsimSession`.

The wheels are observed on the pins: gpsim logs every write to the STEP/DIR port
(``log w portb`` / ``latb``) with its cycle stamp, and each STEP rising edge counts one
step in the direction the DIR bit of the same write gives (firmware/hal/pic/pic_board.h:
STEP bits 0 and 2, DIR bits 1 and 3, DIR high = forward).  The firmware keeps no step
counter of its own, so the pins are the only record of how far the motors went.

The firmware loop drives it through :meth:`GpsimFirmware.run_schedule`: a whole camera
frame in one command batch and one round trip (cycle breakpoints at each byte's hand-over,
``U1.tx`` in between, the rate registers read at the end), the STEP edges and the bytes
the chip wrote to TXREG read back from the cycle-stamped log.  Each gpsim command costs
gpsim a fixed ~0.25 ms (and each round trip ~0.8 ms) besides the simulation itself, so
per-2-ms-chunk commands cost more than the chip: see benchmarks/firmware_loop.py.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from pathlib import Path

from fuzzytrack.pic.bench import TICK_PERIOD_CYCLES
from fuzzytrack.pic.build import build
from fuzzytrack.pic.gpsim import GpsimScript, GpsimSession, parse_cycles, parse_uart_bytes
from fuzzytrack.pic.toolchain import (
    CHIPS,
    CRYSTAL_HZ,
    FCY_HZ,
    FIRMWARE_DIR,
    UART_BAUD,
    find_gpsim,
    get_target,
)
from fuzzytrack.robot.backends import MotorState, ScheduledRun

__all__ = ["DIR_BITS", "STEP_BITS", "GpsimFirmware"]

#: STEP and DIR bits (left, right) of the output port (firmware/hal/pic/pic_board.h).
STEP_BITS: tuple[int, int] = (0, 2)
DIR_BITS: tuple[int, int] = (1, 3)

# gpsim's ``log on`` file: an instruction line led by the 64-bit cycle counter, then
# ``Wrote: 0xVV to NAME(0xADDR) was 0xWW`` for each logged write it made.
_LOG_WRITE = rb"Wrote: 0x([0-9A-Fa-f]+) to [^(\n]*\((?:%b\) was 0x(?!\1\b)|(?P<tx>%b)\))"
#: Data address of the STEP/DIR output register (datasheets: PORTB 0x06 on the 16F877A,
#: LATB 0xF8A on the 18F4550); matched by address since gpsim prints the name the
#: symbols give it (``_PORTBbits`` with the .cod loaded).
_PORT_ADDRESS = {"16f877a": 0x006, "18f4550": 0xF8A}
#: Data address of the UART's TXREG (datasheets: 0x19 on the 16F877A, 0xFAD on the 18F4550).
_TXREG_ADDRESS = {"16f877a": 0x019, "18f4550": 0xFAD}
#: The stepper's RAM holding the applied rates (magnitude and sign per motor, stepper.h).
_RATE_SYMBOLS: tuple[str, ...] = ("_step_mag_l", "_step_neg_l", "_step_mag_r", "_step_neg_r")
#: After ``break c X`` + ``run`` gpsim stands at cycle X + 1 (X + 2 within a two-cycle
#: instruction); a breakpoint at or before the current cycle is ignored ("has already gone
#: by") and ``run`` would never stop, so a hand-over this close to the last stop goes at it.
_BREAK_MARGIN_CYCLES = 2
#: The usart module queues the bytes it is given and shifts them out back to back on its
#: own bit clock (int(20 MHz / 4 / 9600) = 520 cycles a bit, 5,200 a byte, against the
#: line's 5,208.3), so a byte due within this many cycles of the end of the queue ahead of
#: it is queued with it: the k-th byte of a message then starts 8k cycles (1.7 us per byte)
#: early, and the loop needs one stop per message instead of one per byte.
_QUEUE_SLACK_CYCLES = 16
_SYMBOL_VALUE = re.compile(r"^(_\w+) = 0x([0-9A-Fa-f]+)\s*$")
#: ``txsta`` as gpsim prints it (``_TXSTAbits = 0x26`` with the .cod symbols, else ``txsta = 0x26``).
_TXSTA_VALUE = re.compile(r"^_?txsta\w* = 0x([0-9A-Fa-f]+)\s*$", re.IGNORECASE)
#: A line of gpsim's breakpoint listing: ``2: p16f877a Execution at ...``, ``3: cycle ...``.
_BREAK_NUMBER = re.compile(r"^(\d+): ")
#: TXSTA bit 1, TRMT: the transmit shift register is empty (PIC16F87XA / PIC18F4550 datasheets).
_TXSTA_TRMT = 0x02


#: What the PIC image is built from, below the firmware folder.
_IMAGE_SOURCES: tuple[str, ...] = ("src", "hal/pic", "include", "generated", "Makefile", "pic.mk")


def _is_current(hex_file: Path, firmware_dir: Path = FIRMWARE_DIR) -> bool:
    """Whether ``hex_file`` exists and is newer than every file it is built from.

    A hex left over from older sources (a checkout moved on, a protocol change) would
    otherwise be run as if it were the current firmware.
    """
    if not hex_file.is_file():
        return False
    built = hex_file.stat().st_mtime
    for name in _IMAGE_SOURCES:
        root = firmware_dir / name
        files = [root] if root.is_file() else [f for f in root.rglob("*") if f.is_file()]
        if any(f.stat().st_mtime > built for f in files):
            return False
    return True


class GpsimFirmware:
    """The real PIC hex running in gpsim, driven through gpsim's interactive command line.

    gpsim's ``usart`` module is wired to the chip's UART pins, both at 9600 baud of
    simulated time (as in ``firmware/gpsim/uart_session.stc``): host -> chip bytes are
    queued with ``U1.tx = 0x..`` and shifted into RC7; what the chip shifts out of RC6
    the module receives and prints as ``<XX>`` (console on, hex mode), which is parsed
    from gpsim's output.  Time advances with ``step N`` (:meth:`advance_ticks`, for the
    virtual robot) or to exact cycles in one batch per call (:meth:`run_schedule`, for the
    firmware loop): instruction cycles, 5 per microsecond at 20 MHz;
    :meth:`GpsimSession.sync` tells when gpsim is done.

    Parameters
    ----------
    chip : {'pic16f877a', 'pic18f4550'}
    hex_path : path, optional
        The firmware hex; default ``firmware/build/<target>/fw.hex``, built when missing or
        older than any of its sources.
    reply_timeout_s : float
        Longest wait for gpsim to acknowledge one command batch.
    boot_s : float
        Simulated seconds run at start-up before the pty is served: the firmware blinks
        its LEDs before it reads the UART (the paper's Fig. 9 flow), which would
        otherwise look like a dead link for the first seconds.

    Raises
    ------
    ToolchainError
        gpsim (or, to build the hex, SDCC) is not installed.
    """

    name = "gpsim"
    tick_hz = FCY_HZ
    #: gpsim's ``usart`` module shifts each queued byte out at the line rate itself, so a
    #: byte handed to :meth:`rx` reaches the chip one byte time (10 bits) later, and a
    #: byte :meth:`tx_read` returns has already crossed the line.
    uart_serialises = True

    def __init__(
        self,
        *,
        chip: str = "pic16f877a",
        hex_path: str | Path | None = None,
        reply_timeout_s: float = 10.0,
        boot_s: float = 3.0,
    ) -> None:
        chip = chip.lower()
        if chip not in CHIPS:
            raise ValueError(f"chip must be {' or '.join(CHIPS)}, got {chip!r}")
        target = get_target(chip)
        find_gpsim()  # say what is missing before any build
        if hex_path is None:
            default = FIRMWARE_DIR / "build" / target.name / "fw.hex"
            hex_file = default if _is_current(default) else build(target.name).hex_path
        else:
            hex_file = Path(hex_path)
        if not hex_file.is_file():
            raise OSError(f"firmware hex {hex_file} does not exist")
        self.chip = chip
        self.hex_path = hex_file
        self.reply_timeout_s = reply_timeout_s
        # The .cod file beside the hex is the same image with its symbols: with it the
        # boot ends exactly where the firmware starts serving (_pic_ready) and the
        # stepper state reads by name.
        cod = hex_file.with_suffix(".cod")
        self._symbols = cod.is_file()
        program = cod if self._symbols else hex_file
        self._port_address = _PORT_ADDRESS[target.name]
        self._txreg_address = _TXREG_ADDRESS[target.name]
        port_hex, txreg_hex = (b"0x%04X" % a for a in (self._port_address, self._txreg_address))
        self._log_event = re.compile(_LOG_WRITE % (port_hex, txreg_hex))
        self._port_mark = b"(" + port_hex + b") was"
        #: Instruction cycles one byte (start, 8 data, stop bits) takes on the line.
        self._byte_cycles = 10.0 * FCY_HZ / UART_BAUD
        # The usart module drives RC7 (chip RX) and listens on RC6 (chip TX); the
        # processor clock is the board's 20 MHz crystal.
        script = GpsimScript(target.name).usart(baud=UART_BAUD, qualified=True).frequency(CRYSTAL_HZ)
        if self._symbols:
            script.break_exec("_pic_ready")
        self._session = GpsimSession(program, script, reply_timeout_s=reply_timeout_s)
        # The port log lives in the session's folder, so it goes with the session, even
        # after a kill -9 (clean_stale_sessions).
        self._log = self._session.workdir / "port.log"
        self._log.touch()
        self._from_chip = bytearray()
        self._pending_cmds: list[str] = [f"log on {self._log}", f"log w {target.output_register}"]
        self._pending_cmds.append("log w txreg")
        self._log_offset = 0
        self._log_tail = b""
        self._log_stamp = b""  # hex cycle stamp of the logged instruction the next writes belong to
        self._port_write_cycle = -1  # the last STEP/DIR port write's
        # The tick clock: tick 0 is the cycle the boot ended at; the cycle gpsim stands at.
        self._cycle0 = 0
        self._cycle = 0
        self._tick = 0
        # What run_schedule collects from the log (off otherwise: the virtual robot's long
        # sessions would only pile them up): STEP edges and TXREG writes, cycle-stamped.
        self._recording = False
        self._edges: list[tuple[int, int, int]] = []
        self._tx_writes: list[tuple[int, int]] = []
        self._tx_line_free = 0.0  # cycle the chip's TX line is free from
        self._motors_cache: tuple[int, MotorState] | None = None  # (tick, state) at a run's end
        # stepper_init: STEP low, DIR forward.
        self._port = (1 << DIR_BITS[0]) | (1 << DIR_BITS[1])
        self._pos = [0, 0]
        self._pulses = [0, 0]
        self._sync()  # gpsim has loaded the image and the script
        self._boot(boot_s)
        self.boot_output = self.tx_read()

    def _boot(self, boot_s: float) -> None:
        """Run the firmware's start-up (LED blink) and zero the step counts.

        Raises
        ------
        OSError
            The chip's UART transmitter is busy although the firmware has sent nothing
            yet: it would never answer (see :meth:`reset`).
        """
        if self._symbols:
            self._pending_cmds.append("run")  # to the _pic_ready breakpoint
        else:
            self._pending_cmds.append(f"step {int(boot_s * self.tick_hz)}")
        self._pending_cmds.append("txsta")
        lines = self._sync()
        txsta = [int(m.group(1), 16) for line in lines if (m := _TXSTA_VALUE.match(line.strip()))]
        if not txsta or not txsta[-1] & _TXSTA_TRMT:
            shown = f"0x{txsta[-1]:02X}" if txsta else "unreadable"
            raise OSError(
                f"gpsim: the chip's UART transmitter is stuck after start-up (TXSTA {shown}, TRMT clear "
                f"with nothing sent); gpsim's last errors: {self.transcript[-3:]}"
            )
        self._pos = [0, 0]
        self._pulses = [0, 0]
        self._cycle0 = self._cycle
        self._tick = 0
        self._tx_line_free = float(self._cycle)
        self._edges.clear()
        self._tx_writes.clear()
        self._motors_cache = None

    @property
    def gpsim_pid(self) -> int:
        """The gpsim process's id."""
        return self._session.pid

    @property
    def transcript(self) -> list[str]:
        """gpsim's last error lines."""
        return self._session.transcript

    def _sync(self) -> list[str]:
        """Send the queued commands and collect the chip's bytes gpsim printed meanwhile.

        Ends with ``cycles``, so the cycle gpsim stands at is always known.
        """
        lines = self._session.sync([*self._pending_cmds, "cycles"])
        self._pending_cmds.clear()
        self._from_chip += parse_uart_bytes("\n".join(line for line in lines if "<" in line))
        cycles = parse_cycles("\n".join(lines[-3:]))
        if cycles:
            self._cycle = cycles[-1]
        self._read_pins()
        return lines

    def _read_pins(self) -> None:
        """Count the STEP edges gpsim logged since the last read (whole lines only).

        While recording (:meth:`run_schedule`) the edges and the TXREG writes are also kept
        with the cycle stamp of the instruction that made them.
        """
        with open(self._log, "rb") as f:
            f.seek(self._log_offset)
            data = f.read()
        self._log_offset += len(data)
        data = self._log_tail + data
        cut = data.rfind(b"\n") + 1
        self._log_tail = data[cut:]
        # One pass in C over the new whole lines, for the writes that matter: the STEP/DIR
        # port's that change it (the stepper rewrites it every tick, mostly unchanged: gpsim
        # prints the old value beside the new) and every TXREG write; each takes the cycle
        # stamp of the instruction line above it (logged instructions only).
        text = b"\n" + self._log_stamp + b"\n" + data[:cut]
        port = self._port
        for ev in self._log_event.finditer(text):
            at = text.rfind(b"\n0x", 0, ev.start())
            if at < 0 or not text[at + 3 : at + 19].strip():
                continue  # a write before any instruction line: not one gpsim logs
            cycle = int(text[at + 3 : at + 19], 16)
            new = int(ev.group(1), 16)
            if ev.group("tx") is not None:
                if self._recording:
                    self._tx_writes.append((cycle, new))
                continue
            for m in (0, 1):
                if (new >> STEP_BITS[m]) & 1 and not (port >> STEP_BITS[m]) & 1:
                    step = 1 if (new >> DIR_BITS[m]) & 1 else -1
                    self._pulses[m] += 1
                    self._pos[m] += step
                    if self._recording:
                        self._edges.append((cycle, m, step))
            port = new
        self._port = port
        last = text.rfind(b"\n0x")
        if last >= 0:
            self._log_stamp = text[last + 1 : last + 19]
        write = text.rfind(self._port_mark)
        if write >= 0:
            at = text.rfind(b"\n0x", 0, write)
            if at >= 0 and text[at + 3 : at + 19].strip():
                self._port_write_cycle = int(text[at + 3 : at + 19], 16)

    def reset(self) -> None:
        """Processor reset (``reset`` command): the firmware restarts from its reset vector.

        The transmitter is switched off first (``txsta = 0``): gpsim 0.31's reset writes
        TXREG's reset value while TXEN is still set, which starts a phantom transmission
        timed by the baud-rate generator; the reset then stops that generator, and when
        the phantom's next bit falls due before the firmware has restarted it (a reset
        within about 45 cycles before a baud clock edge on the 16F877A: 1 in 12 phases),
        gpsim schedules the bit at a cycle already gone by ("Cycle break point was
        ignored"), the shift register never empties, TXSTA.TRMT stays 0 and the chip never
        transmits again.  Clearing TXEN first ends any transmission (gpsim's
        ``stop_transmitting``), as the real chip's reset does, and the phantom never starts.
        """
        self._leave_interrupt()
        self._pending_cmds += ["txsta = 0", "reset"]
        self._sync()
        self._boot(0.0 if self._symbols else 3.0)

    def _breakpoints(self, lines: list[str] | None = None) -> set[int]:
        """Numbers of the breakpoints gpsim lists (``break``: ``N: what``)."""
        listing = self._session.sync(["break"]) if lines is None else lines
        return {int(m.group(1)) for line in listing if (m := _BREAK_NUMBER.match(line.strip()))}

    def _leave_interrupt(self) -> None:
        """Run on to the main loop's ``_app_poll``, out of the interrupt routine.

        gpsim 0.31 keeps its own "in the interrupt routine" state, which only ``retfie``
        clears and its ``reset`` does not: a reset while the Timer2 interrupt runs (a few
        hundred of every 1,000 cycles) left a chip that never took another interrupt, so it
        stepped no motor, lost the bytes it was sent (the 2-byte FIFO overran) and answered
        nothing.  Reset from the main loop, the chip restarts whole.  The main loop passes
        ``_app_poll`` every few hundred cycles (a fuzzy update, the longest, takes about
        2,000); a firmware stuck elsewhere shows as gpsim not answering.  Without the
        image's symbols there is no address to stop at, and nothing is done.

        No cycle limit rides along: gpsim's ``clear`` removes a cycle breakpoint from its
        list but not from its cycle queue, which still halts a later run there.
        """
        if not self._symbols:
            return
        before = self._breakpoints()
        ours = self._breakpoints(self._session.sync(["break e _app_poll", "break"])) - before
        self._pending_cmds += ["run", *(f"clear {n}" for n in sorted(ours))]
        self._sync()

    def rx(self, data: bytes) -> None:
        """Queue bytes for the usart module to shift into the chip (sent with the next step)."""
        self._pending_cmds.extend(f"U1.tx = 0x{b:02X}" for b in data)

    def advance_ticks(self, ticks: int) -> None:
        """Simulate ``ticks`` instruction cycles (``step``: gpsim may fall a few short per
        thousand; :meth:`run_schedule` runs to exact cycles)."""
        if ticks > 0:
            self._pending_cmds.append(f"step {int(ticks)}")
            self._tick += int(ticks)
        if self._pending_cmds:
            self._sync()

    def tx_read(self) -> bytes:
        """Bytes the chip sent (received by the usart module) since the last call."""
        if self._pending_cmds:
            self._sync()
        out = bytes(self._from_chip)
        self._from_chip.clear()
        return out

    def motors(self) -> MotorState:
        """Step counts and pulses from the pins; applied rates read from the stepper's RAM by symbol.

        Raises
        ------
        OSError
            The image was loaded without its ``.cod`` symbols (the rates are then unknown).
        """
        cached = self._motors_cache
        if cached is not None and cached[0] == self._tick and not self._pending_cmds:
            return cached[1]  # read at the end of the last run_schedule, nothing since
        self._require_symbols()
        self._pending_cmds.extend(_RATE_SYMBOLS)
        return self._motor_state(self._sync())

    def _require_symbols(self) -> None:
        if not self._symbols:
            raise OSError(f"applied rates need the symbols of {self.hex_path.with_suffix('.cod')}")

    def _motor_state(self, lines: list[str]) -> MotorState:
        """The motors now: counts from the pins, rates from the ``_RATE_SYMBOLS`` in ``lines``."""
        values: dict[str, int] = {}
        for line in lines:
            m = _SYMBOL_VALUE.match(line.strip())
            if m is not None:
                values[m.group(1)] = int(m.group(2), 16)
        missing = [n for n in _RATE_SYMBOLS if n not in values]
        if missing:
            raise OSError(f"gpsim printed no value for {', '.join(missing)}")
        rate = tuple(
            -values[f"_step_mag_{s}"] if values[f"_step_neg_{s}"] else values[f"_step_mag_{s}"] for s in "lr"
        )
        return MotorState(
            position_steps=(self._pos[0], self._pos[1]),
            pulses=(self._pulses[0], self._pulses[1]),
            rate_q=(int(rate[0]), int(rate[1])),
        )

    def run_schedule(self, until_tick: int, rx: Sequence[tuple[int, int]]) -> ScheduledRun:
        """Run to ``until_tick`` (instruction cycles since reset) in one command batch.

        Each ``(tick, byte)`` of ``rx`` is handed to the usart module (``U1.tx``) when the
        chip reaches that cycle (``break c`` + ``run``; a hand-over within two cycles of the
        previous stop goes at it), so the module starts shifting it in then; bytes back to
        back on the line (a message's) go into the module's queue together, at the first
        one's tick (``_QUEUE_SLACK_CYCLES``).  The rate registers are read at the end.  One
        write to gpsim's input, one round trip.

        The chip's bytes come from its TXREG writes in the log, not from the module's
        printout (which carries no time): a byte written at cycle ``w`` leaves the shift
        register after the one before it, so its stop bit ends at
        ``max(w, end of the previous byte) + 10 bit times``.  gpsim starts each byte on
        the next baud clock edge, so a byte may end up to one bit time (0.1 ms) later
        than this; its value is what the module then receives.

        Returns
        -------
        ScheduledRun
            STEP edges and chip bytes stamped in ticks since reset; the motors at the end.
            Bytes the module printed meanwhile are the same bytes and are not returned
            again by :meth:`tx_read`.

        Raises
        ------
        OSError
            Without the ``.cod`` symbols (no rates), or gpsim failed; or no STEP/DIR port
            write was logged over more than two timer ticks (the stepper writes it every
            tick from the interrupt: the chip's interrupts are dead or the log is behind).
        """
        self._require_symbols()
        if self._pending_cmds:
            self._sync()
        start_cycle = self._cycle
        stop = self._cycle  # where gpsim will stand
        cmds: list[str] = []

        def run_to(cycle: int) -> None:
            nonlocal stop
            if cycle > stop + _BREAK_MARGIN_CYCLES:
                cmds.extend((f"break c {cycle}", "run"))
                stop = cycle + 1

        queued_until = -math.inf  # cycle the module's queue will have shifted out by
        for tick, byte in rx:
            cycle = self._cycle0 + int(tick)
            # A byte due once the module has shifted out those queued before it (back to
            # back on the line: a message's bytes) is queued with them, in the same stop.
            if cycle > queued_until + _QUEUE_SLACK_CYCLES:
                run_to(cycle)
                queued_until = float(cycle)
            queued_until += self._byte_cycles
            cmds.append(f"U1.tx = 0x{byte & 0xFF:02X}")
        run_to(self._cycle0 + int(until_tick))
        cmds.extend(_RATE_SYMBOLS)
        self._pending_cmds.extend(cmds)
        self._recording = True
        try:
            lines = self._sync()
        finally:
            self._recording = False
        motors = self._motor_state(lines)
        self._from_chip.clear()  # the same bytes as the TXREG writes, without their times
        self._tick = int(until_tick)
        self._motors_cache = (self._tick, motors)
        c0 = self._cycle0
        steps = tuple((c - c0, m, d) for c, m, d in self._edges)
        tx: list[tuple[float, int]] = []
        for cycle, byte in self._tx_writes:
            self._tx_line_free = max(float(cycle), self._tx_line_free) + self._byte_cycles
            tx.append((self._tx_line_free - c0, byte))
        self._edges.clear()
        self._tx_writes.clear()
        quiet = 2 * TICK_PERIOD_CYCLES
        if self._cycle - start_cycle > quiet and self._port_write_cycle < self._cycle - quiet:
            raise OSError(
                f"gpsim: no write to the STEP/DIR port logged since cycle {self._port_write_cycle} "
                f"(now {self._cycle}): the chip's timer interrupt no longer runs"
            )
        return ScheduledRun(steps=steps, tx=tuple(tx), motors=motors)

    def positions(self) -> tuple[int, int]:
        """Signed step counts (left, right) since reset, counted from the STEP/DIR pin writes."""
        if self._pending_cmds:
            self._sync()
        return (self._pos[0], self._pos[1])

    def close(self) -> None:
        """Quit gpsim and remove its temporary files (idempotent)."""
        self._session.close()
