"""A virtual robot: a real pty that answers as the PIC firmware does.

:class:`VirtualRobot` opens a pseudo-terminal pair (``os.openpty``), puts it in raw
mode and serves the master side from a background thread: bytes the host writes to
the slave (the path it prints, e.g. ``/dev/pts/7``) go to a firmware back end, whose
transmitted bytes are written back.  The host side cannot tell it from the USB-serial
adapter of the real robot: it is opened by path through pyserial like any port.

Back ends (:class:`FirmwareBackend`):

* :class:`HostFirmware` (default): the firmware's portable logic (``firmware/src``:
  protocol parser, controller, motor state) built for the host as
  ``firmware/build/host/libfwhost.so`` (``make -C firmware host-lib``) and called
  through ctypes; its timer ticks are advanced by wall-clock time.
* :class:`GpsimFirmware` (``--gpsim``): the real PIC hex (SDCC build) running in
  gpsim, its UART bridged to the pty through gpsim's ``usart`` module.

``link_path`` makes a symlink to the current slave device; :meth:`VirtualRobot.reopen`
closes the pty and opens a fresh one behind the same symlink, which is how tests pull
the cable out and plug it back in.
"""

from __future__ import annotations

import ctypes
import os
import queue
import re
import select
import shutil
import subprocess
import tempfile
import threading
import time
import tty
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

__all__ = [
    "FIRMWARE_DIR",
    "GPSIM_INSTALL_HINT",
    "HOST_LIB",
    "FirmwareBackend",
    "GpsimFirmware",
    "GpsimUnavailable",
    "HostFirmware",
    "MotorState",
    "VirtualRobot",
    "build_host_lib",
]

#: The firmware sources beside the ``fuzzytrack`` package in a checkout.
FIRMWARE_DIR = Path(__file__).resolve().parents[2] / "firmware"
#: Where ``make -C firmware host-lib`` puts the host build of the firmware logic.
HOST_LIB = FIRMWARE_DIR / "build" / "host" / "libfwhost.so"


@dataclass(frozen=True, slots=True)
class MotorState:
    """The two steppers as the firmware drives them.

    Parameters
    ----------
    position_steps : tuple of int
        Signed step counts (left, right) since reset; positive is forward.
    pulses : tuple of int
        STEP pulses issued (left, right) since reset.
    rate_q : tuple of int
        Current (acceleration-limited) rates, int8 codes.
    """

    position_steps: tuple[int, int]
    pulses: tuple[int, int]
    rate_q: tuple[int, int]


class FirmwareBackend(Protocol):
    """What :class:`VirtualRobot` needs from a firmware implementation."""

    @property
    def name(self) -> str:
        """``"host"`` or ``"gpsim"``."""
        ...

    @property
    def tick_hz(self) -> int:
        """Firmware timer ticks per second."""
        ...

    def reset(self) -> None:
        """Power-on reset: counters zero, motors stopped."""
        ...

    def rx(self, data: bytes) -> None:
        """Bytes arriving on the chip's UART receiver."""
        ...

    def advance_ticks(self, ticks: int) -> None:
        """Let ``ticks`` timer ticks pass."""
        ...

    def tx_read(self) -> bytes:
        """Bytes the chip transmitted since the last call."""
        ...

    def motors(self) -> MotorState:
        """The motor state now."""
        ...

    def close(self) -> None:
        """Release the back end."""
        ...


def build_host_lib(*, firmware_dir: Path = FIRMWARE_DIR, timeout_s: float = 300.0) -> Path:
    """Build ``libfwhost.so`` with ``make -C firmware host-lib`` and return its path.

    Raises
    ------
    OSError
        When the firmware sources are absent or the build fails (the message holds make's output).
    """
    lib = firmware_dir / "build" / "host" / "libfwhost.so"
    if not (firmware_dir / "Makefile").is_file():
        raise OSError(
            f"cannot build the host firmware library: no {firmware_dir / 'Makefile'} "
            "(the virtual robot needs a fuzzytrack source checkout)"
        )
    r = subprocess.run(
        ["make", "-C", str(firmware_dir), "host-lib"],
        capture_output=True,
        text=True,
        timeout=timeout_s,
        check=False,
    )
    if r.returncode != 0 or not lib.is_file():
        tail = (r.stdout + r.stderr).strip().splitlines()[-15:]
        raise OSError(f"`make -C {firmware_dir} host-lib` failed:\n" + "\n".join(tail))
    return lib


class HostFirmware:
    """The firmware's portable logic, built for the host, through ctypes.

    Parameters
    ----------
    lib_path : path, optional
        ``libfwhost.so``; default :data:`HOST_LIB`, built with :func:`build_host_lib`
        when missing (or older than the firmware sources when ``rebuild`` is True).
    rebuild : bool
        Run ``make`` (incremental) before loading even when the library exists.

    Notes
    -----
    The library holds one chip's state in file-scope statics, so one process serves one
    :class:`HostFirmware` at a time (a second one shares the same chip).
    """

    name = "host"

    def __init__(self, lib_path: str | Path | None = None, *, rebuild: bool = False) -> None:
        path = Path(lib_path) if lib_path is not None else HOST_LIB
        if lib_path is None and (rebuild or not path.is_file()):
            path = build_host_lib()
        if not path.is_file():
            raise OSError(f"host firmware library {path} does not exist (build: make -C firmware host-lib)")
        lib = ctypes.CDLL(str(path))
        u8p = ctypes.POINTER(ctypes.c_uint8)
        lib.fwhost_reset.argtypes = []
        lib.fwhost_reset.restype = None
        lib.fwhost_rx.argtypes = [u8p, ctypes.c_uint16]
        lib.fwhost_rx.restype = None
        lib.fwhost_advance_ticks.argtypes = [ctypes.c_uint32]
        lib.fwhost_advance_ticks.restype = None
        lib.fwhost_tick_hz.argtypes = []
        lib.fwhost_tick_hz.restype = ctypes.c_uint32
        lib.fwhost_tx_read.argtypes = [u8p, ctypes.c_uint16]
        lib.fwhost_tx_read.restype = ctypes.c_uint16
        lib.fwhost_position.argtypes = [ctypes.c_uint8]
        lib.fwhost_position.restype = ctypes.c_int32
        lib.fwhost_pulses.argtypes = [ctypes.c_uint8]
        lib.fwhost_pulses.restype = ctypes.c_uint32
        lib.fwhost_rate_q.argtypes = [ctypes.c_uint8]
        lib.fwhost_rate_q.restype = ctypes.c_int8
        self._lib = lib
        self.path = path
        kind_file = path.with_suffix(".fis")  # written by the Makefile: "tables" or "double"
        #: Which ``fis_eval`` the library links: ``"tables"`` (firmware/generated), ``"double"``
        #: (the test double, when no tables were generated), or ``"unknown"``.
        self.fis_kind = kind_file.read_text().strip() if kind_file.is_file() else "unknown"
        self._txbuf = (ctypes.c_uint8 * 1024)()
        self.tick_hz = int(lib.fwhost_tick_hz())
        lib.fwhost_reset()

    def reset(self) -> None:
        """Power-on reset."""
        self._lib.fwhost_reset()

    def rx(self, data: bytes) -> None:
        """Deliver received bytes to the firmware's UART handler."""
        for start in range(0, len(data), 0xFFFF):
            chunk = data[start : start + 0xFFFF]
            buf = (ctypes.c_uint8 * len(chunk)).from_buffer_copy(chunk)
            self._lib.fwhost_rx(buf, len(chunk))

    def advance_ticks(self, ticks: int) -> None:
        """Run the firmware's timer for ``ticks`` ticks."""
        while ticks > 0:
            step = min(ticks, 0xFFFFFFFF)
            self._lib.fwhost_advance_ticks(step)
            ticks -= step

    def tx_read(self) -> bytes:
        """Drain the firmware's transmit buffer."""
        out = bytearray()
        while True:
            n = int(self._lib.fwhost_tx_read(self._txbuf, len(self._txbuf)))
            out += bytes(self._txbuf[:n])
            if n < len(self._txbuf):
                return bytes(out)

    def motors(self) -> MotorState:
        """Positions, pulse counts and current rates of both motors."""
        lib = self._lib
        return MotorState(
            position_steps=(int(lib.fwhost_position(0)), int(lib.fwhost_position(1))),
            pulses=(int(lib.fwhost_pulses(0)), int(lib.fwhost_pulses(1))),
            rate_q=(int(lib.fwhost_rate_q(0)), int(lib.fwhost_rate_q(1))),
        )

    def close(self) -> None:
        """Nothing to release (the library stays loaded for the process)."""


#: The command that installs SDCC and gpsim (DEVELOPERS.md).
GPSIM_INSTALL_HINT = "run `bash firmware/toolchain/install.sh`"
PIC_PREFIX = Path(os.environ.get("FUZZYTRACK_PIC_PREFIX", "/opt/fuzzytrack-pic"))
#: 20 MHz crystal, Fosc/4 per instruction (firmware/hal/pic/pic_board.h).
PIC_INSTRUCTION_HZ = 5_000_000
#: A byte the usart module received from the chip, printed in hex mode.
_UART_BYTE = re.compile(r"<([0-9A-Fa-f]{2})>")


class GpsimUnavailable(OSError):
    """gpsim or the PIC toolchain is missing; the message says how to install it."""


def _gpsim_executable() -> str | None:
    for candidate in (PIC_PREFIX / "bin" / "gpsim", shutil.which("gpsim")):
        if candidate is not None and Path(candidate).is_file():
            return str(candidate)
    return None


def build_pic_hex(target: str, *, firmware_dir: Path = FIRMWARE_DIR, timeout_s: float = 600.0) -> Path:
    """Build ``firmware/build/<target>/fw.hex`` with SDCC (``make -C firmware TARGET=<target>``)."""
    if not (PIC_PREFIX / "bin" / "sdcc").exists() and shutil.which("sdcc") is None:
        raise GpsimUnavailable(f"building the PIC hex needs SDCC: {GPSIM_INSTALL_HINT}")
    r = subprocess.run(
        ["make", "-C", str(firmware_dir), f"TARGET={target}"],
        capture_output=True,
        text=True,
        timeout=timeout_s,
        check=False,
    )
    hex_path = firmware_dir / "build" / target / "fw.hex"
    if r.returncode != 0 or not hex_path.is_file():
        tail = (r.stdout + r.stderr).strip().splitlines()[-15:]
        raise OSError(f"`make -C {firmware_dir} TARGET={target}` failed:\n" + "\n".join(tail))
    return hex_path


class GpsimFirmware:
    """The real PIC hex running in gpsim, driven through gpsim's interactive command line.

    gpsim's ``usart`` module is wired to the chip's UART pins, both at 9600 baud of
    simulated time (as in ``firmware/gpsim/uart_session.stc``): host -> chip bytes are
    queued with ``U1.tx = 0x..`` and shifted into RC7; what the chip shifts out of RC6
    the module receives and prints as ``<XX>`` (console on, hex mode), which is parsed
    from gpsim's output.  Time advances with ``step N`` (instruction cycles, 5 per
    microsecond at 20 MHz); an ``echo`` marker after each batch tells when gpsim is done.

    Parameters
    ----------
    chip : {'pic16f877a', 'pic18f4550'}
    hex_path : path, optional
        The firmware hex; default ``firmware/build/<target>/fw.hex``, built when missing.
    reply_timeout_s : float
        Longest wait for gpsim to acknowledge one command batch.
    boot_s : float
        Simulated seconds run at start-up before the pty is served: the firmware blinks
        its LEDs before it reads the UART (the paper's Fig. 9 flow), which would
        otherwise look like a dead link for the first seconds.

    Raises
    ------
    GpsimUnavailable
        gpsim (or, to build the hex, SDCC) is not installed.
    """

    name = "gpsim"
    tick_hz = PIC_INSTRUCTION_HZ

    def __init__(
        self,
        *,
        chip: str = "pic16f877a",
        hex_path: str | Path | None = None,
        reply_timeout_s: float = 10.0,
        boot_s: float = 3.0,
    ) -> None:
        chip = chip.lower()
        if chip not in ("pic16f877a", "pic18f4550"):
            raise ValueError(f"chip must be pic16f877a or pic18f4550, got {chip!r}")
        exe = _gpsim_executable()
        if exe is None:
            raise GpsimUnavailable(f"the gpsim back end needs gpsim: {GPSIM_INSTALL_HINT}")
        target = chip.removeprefix("pic")
        proc_name = f"p{target}"  # gpsim's processor type and instance name, e.g. p16f877a
        if hex_path is None:
            default = FIRMWARE_DIR / "build" / target / "fw.hex"
            hex_file = default if default.is_file() else build_pic_hex(target)
        else:
            hex_file = Path(hex_path)
        if not hex_file.is_file():
            raise OSError(f"firmware hex {hex_file} does not exist")
        self.chip = chip
        self.hex_path = hex_file
        self.reply_timeout_s = reply_timeout_s
        self._tmp = tempfile.TemporaryDirectory(prefix="fuzzytrack_gpsim_")
        script = Path(self._tmp.name) / "bridge.stc"
        # The usart module drives RC7 (chip RX) and listens on RC6 (chip TX), both 9600 baud;
        # the processor clock is the board's 20 MHz crystal.
        # SDCC's pic16 start-up code clears RAM beyond the 18F4550's 2 KiB, which gpsim would
        # stop on (firmware/gpsim/README.md).
        prelude = ["BreakOnInvalidRegisterWrite = false"] if target == "18f4550" else []
        script.write_text(
            "\n".join(
                [
                    *prelude,
                    "module library libgpsim_modules",
                    "module load usart U1",
                    "node host_rx",
                    f"attach host_rx {proc_name}.portc6 U1.RXPIN",
                    "node host_tx",
                    f"attach host_tx {proc_name}.portc7 U1.TXPIN",
                    "U1.txbaud = 9600",
                    "U1.rxbaud = 9600",
                    "U1.console = true",
                    "U1.hex = true",
                    f"{proc_name}.frequency = 20000000",
                    "",
                ]
            ),
            encoding="utf-8",
        )
        self._proc = subprocess.Popen(
            [exe, "-i", "-p", proc_name, "-c", str(script), str(hex_file)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
        )
        self._lines: queue.Queue[str] = queue.Queue()
        self._reader = threading.Thread(target=self._read_stdout, name="gpsim-stdout", daemon=True)
        self._reader.start()
        self._marker = 0
        self._from_chip = bytearray()
        self._pending_cmds: list[str] = []
        self.transcript: list[str] = []
        self._sync()  # gpsim has loaded the hex and the script
        self.advance_ticks(int(boot_s * self.tick_hz))
        self.boot_output = self.tx_read()

    def _read_stdout(self) -> None:
        assert self._proc.stdout is not None
        for line in self._proc.stdout:
            self._lines.put(line.rstrip("\n"))
        self._lines.put("\x00EOF")

    def _send(self, *commands: str) -> None:
        if self._proc.poll() is not None or self._proc.stdin is None:
            raise OSError(f"gpsim exited (code {self._proc.returncode}); last output: {self.transcript[-5:]}")
        self._proc.stdin.write("".join(c + "\n" for c in commands))
        self._proc.stdin.flush()

    def _sync(self) -> None:
        """Send queued commands plus an ``echo`` marker and wait until gpsim has printed it."""
        self._marker += 1
        mark = f"FTSYNC{self._marker}"
        self._send(*self._pending_cmds, f"echo {mark}")
        self._pending_cmds.clear()
        deadline = time.monotonic() + self.reply_timeout_s
        while True:
            try:
                line = self._lines.get(timeout=max(deadline - time.monotonic(), 0.001))
            except queue.Empty:
                raise OSError(f"gpsim did not answer within {self.reply_timeout_s} s") from None
            if line == "\x00EOF":
                raise OSError(f"gpsim exited; last output: {self.transcript[-5:]}")
            if "ERROR" in line:
                self.transcript.append(line)
            if "<" in line:
                self._from_chip += bytes(int(h, 16) for h in _UART_BYTE.findall(line))
            if line.strip().endswith(mark) and "echo" not in line:
                return
            if len(self.transcript) > 200:
                del self.transcript[:100]

    def reset(self) -> None:
        """Processor reset (``reset`` command): the firmware restarts from its reset vector."""
        self._pending_cmds.append("reset")
        self._sync()

    def rx(self, data: bytes) -> None:
        """Queue bytes for the usart module to shift into the chip (sent with the next step)."""
        self._pending_cmds.extend(f"U1.tx = 0x{b:02X}" for b in data)

    def advance_ticks(self, ticks: int) -> None:
        """Simulate ``ticks`` instruction cycles."""
        if ticks > 0:
            self._pending_cmds.append(f"step {int(ticks)}")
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
        """Not observable through the usart bridge."""
        raise OSError("motor state is not available from the gpsim back end")

    def close(self) -> None:
        """Quit gpsim and remove its temporary files (idempotent)."""
        proc = self._proc
        if proc.poll() is None:
            try:
                self._send("quit")
                proc.wait(timeout=5)
            except (OSError, subprocess.TimeoutExpired):
                proc.kill()
                proc.wait(timeout=5)
        self._reader.join(timeout=5)  # reads to EOF once gpsim has exited
        for stream in (proc.stdin, proc.stdout):
            if stream is not None:
                try:
                    stream.close()
                except OSError:  # a broken pipe to a killed gpsim
                    pass
        self._tmp.cleanup()


class VirtualRobot:
    """Serve a firmware back end on a real pty.

    Parameters
    ----------
    backend : FirmwareBackend
        The chip (:class:`HostFirmware` or :class:`GpsimFirmware`).
    link_path : path, optional
        Keep a symlink here pointing at the current slave device, so a client can
        reconnect after :meth:`reopen`.
    poll_s : float
        Longest wait for host bytes before the firmware's clock is advanced again.

    Examples
    --------
    >>> with VirtualRobot(HostFirmware()) as robot:  # doctest: +SKIP
    ...     link = SerialLink(robot.path)
    """

    def __init__(
        self, backend: FirmwareBackend, *, link_path: str | Path | None = None, poll_s: float = 0.002
    ) -> None:
        self.backend = backend
        self.link_path = Path(link_path) if link_path is not None else None
        self.poll_s = poll_s
        self._lock = threading.Lock()
        self._master: int | None = None
        self._slave: int | None = None
        self._device = ""
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._inject = bytearray()
        self.rx_bytes = 0
        self.tx_bytes = 0
        self.error: BaseException | None = None

    # --- pty -------------------------------------------------------------------------------------

    def _open_pty(self) -> None:
        master, slave = os.openpty()
        # Raw mode on the slave: no echo, no line editing, no CR/LF translation, 8-bit clean.
        tty.setraw(slave)
        os.set_blocking(master, False)
        self._master, self._slave = master, slave
        self._device = os.ttyname(slave)
        if self.link_path is not None:
            tmp = self.link_path.with_name(self.link_path.name + ".tmp")
            tmp.unlink(missing_ok=True)
            tmp.symlink_to(self._device)
            tmp.replace(self.link_path)  # atomic: a client never sees a missing link mid-swap

    def _close_pty(self) -> None:
        for fd in (self._master, self._slave):
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._master = self._slave = None

    @property
    def device(self) -> str:
        """The current slave device, e.g. ``/dev/pts/7``."""
        return self._device

    @property
    def path(self) -> str:
        """What a client should open: ``link_path`` if set, else :attr:`device`."""
        return str(self.link_path) if self.link_path is not None else self._device

    def start(self) -> str:
        """Open the pty, start serving, and return :attr:`path`."""
        if self._thread is not None:
            raise RuntimeError("VirtualRobot already started")
        self._open_pty()
        self._stop.clear()
        self._thread = threading.Thread(target=self._serve, name="virtual-robot", daemon=True)
        self._thread.start()
        return self.path

    def stop(self) -> None:
        """Stop serving and close the pty (idempotent)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        with self._lock:
            self._close_pty()
        if self.link_path is not None and self.link_path.is_symlink():
            self.link_path.unlink(missing_ok=True)

    def close_pty(self) -> None:
        """Close the pty while keeping the firmware running (the cable is pulled out).

        The symlink goes too: the freed ``/dev/pts/N`` may be handed to another process.
        """
        with self._lock:
            self._close_pty()
            if self.link_path is not None and self.link_path.is_symlink():
                self.link_path.unlink(missing_ok=True)

    def open_pty(self) -> str:
        """Open a fresh pty (behind ``link_path``, if set) after :meth:`close_pty`."""
        with self._lock:
            if self._master is None:
                self._open_pty()
        return self.path

    def reopen(self, *, gap_s: float = 0.0) -> str:
        """Close the pty, wait ``gap_s``, open a new one; returns the new :attr:`path`."""
        self.close_pty()
        if gap_s > 0:
            time.sleep(gap_s)
        return self.open_pty()

    def inject(self, data: bytes) -> None:
        """Send raw bytes to the host as if the chip had transmitted them (line noise)."""
        with self._lock:
            self._inject += data

    def motors(self) -> MotorState:
        """The back end's motor state (thread-safe)."""
        with self._lock:
            return self.backend.motors()

    def __enter__(self) -> VirtualRobot:
        if self._thread is None:
            self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # --- serving ---------------------------------------------------------------------------------

    def _serve(self) -> None:
        try:
            self._serve_loop()
        except BaseException as exc:  # reported through .error; the thread must not die silently
            self.error = exc
            raise

    def _serve_loop(self) -> None:
        hz = self.backend.tick_hz
        last = time.monotonic()
        carry = 0.0
        while not self._stop.is_set():
            master = self._master
            data = b""
            if master is None:
                time.sleep(self.poll_s)
            else:
                try:
                    ready, _, _ = select.select([master], [], [], self.poll_s)
                except (OSError, ValueError):  # closed under us by close_pty
                    ready = []
                if ready:
                    try:
                        data = os.read(master, 4096)
                    except (BlockingIOError, InterruptedError):
                        data = b""
                    except OSError:  # EIO: no client has the slave open; nothing to read
                        data = b""
            with self._lock:
                now = time.monotonic()
                # Wall-clock ticks, keeping the fraction so no time is lost to rounding.
                carry += (now - last) * hz
                last = now
                ticks = int(carry)
                carry -= ticks
                if ticks:
                    self.backend.advance_ticks(ticks)
                if data:
                    self.rx_bytes += len(data)
                    self.backend.rx(data)
                out = bytes(self._inject) + self.backend.tx_read()
                self._inject.clear()
                if out and self._master is not None:
                    self._write_all(self._master, out)

    def _write_all(self, fd: int, data: bytes) -> None:
        view = memoryview(data)
        deadline = time.monotonic() + 0.1
        while view and time.monotonic() < deadline:
            try:
                n = os.write(fd, view)
            except BlockingIOError:
                time.sleep(0.0005)
                continue
            except OSError:
                return  # pty going away; the chip's bytes are lost like on a cut cable
            self.tx_bytes += n
            view = view[n:]
