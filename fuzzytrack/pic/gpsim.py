"""Running gpsim: command scripts, a batch run, an interactive session, output parsers.

* :class:`GpsimScript` builds a gpsim command script line by line (UART through
  gpsim's ``usart`` module, breakpoints, register-write logs);
* :func:`run_gpsim` runs one script headless to its end (the firmware tests and
  the cycle bench);
* :class:`GpsimSession` keeps one gpsim running and talks to its command line
  (the virtual robot's gpsim back end);
* :func:`parse_uart_bytes`, :func:`parse_cycles`, :func:`parse_breaks` and
  :func:`parse_register_log` read what gpsim printed or logged.

Every function that needs gpsim raises :class:`~fuzzytrack.pic.toolchain.ToolchainError`
naming the install command when it is absent.
"""

from __future__ import annotations

import ctypes
import os
import queue
import re
import shutil
import signal
import subprocess
import tempfile
import threading
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from fuzzytrack.pic.toolchain import UART_BAUD, find_gpsim, get_target

__all__ = [
    "GpsimScript",
    "GpsimSession",
    "RegisterWrite",
    "clean_stale_sessions",
    "parse_breaks",
    "parse_cycles",
    "parse_register_log",
    "parse_uart_bytes",
    "run_gpsim",
]


class GpsimScript:
    """A gpsim command script, built up line by line.

    gpsim runs it with ``gpsim -i -s fw.cod -c script``; it does not exit when
    its input ends, so :meth:`text` ends with ``quit`` unless asked not to, and
    :func:`run_gpsim` runs it under a timeout.

    Parameters
    ----------
    target : str
        ``"16f877a"`` or ``"18f4550"`` (also with the ``pic`` prefix).
    """

    def __init__(self, target: str) -> None:
        self.target = get_target(target)
        self.lines: list[str] = []
        if self.target.name == "18f4550":
            # SDCC's pic16 start-up code clears RAM up to 0xEFF, past the
            # implemented 2 KiB; gpsim would stop on each such write.
            self.lines.append("BreakOnInvalidRegisterWrite = false")

    def add(self, *lines: str) -> GpsimScript:
        """Append raw commands."""
        self.lines.extend(lines)
        return self

    def usart(self, *, baud: int = UART_BAUD, qualified: bool = False) -> GpsimScript:
        """Attach gpsim's ``usart`` module ``U1`` to RC6 (chip TX) and RC7 (chip RX).

        Bytes the chip sends are printed as ``<XX>`` (``U1.console``/``U1.hex``).

        Parameters
        ----------
        baud : int
            Line rate of both directions, in simulated time.
        qualified : bool
            Name the pins with the processor instance (``p16f877a.portc6``), as
            needed when the processor is loaded with ``-p`` and a hex file.
        """
        pin = f"{self.target.gpsim_processor}." if qualified else ""
        return self.add(
            "module library libgpsim_modules",
            "module load usart U1",
            "node chip_tx",
            "node chip_rx",
            f"attach chip_tx {pin}portc6 U1.RXPIN",
            f"attach chip_rx {pin}portc7 U1.TXPIN",
            f"U1.txbaud = {baud}",
            f"U1.rxbaud = {baud}",
            "U1.console = true",
            "U1.hex = true",
        )

    def frequency(self, hz: int) -> GpsimScript:
        """Set the processor's oscillator frequency (instruction clock = ``hz`` / 4)."""
        return self.add(f"{self.target.gpsim_processor}.frequency = {int(hz)}")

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

    def text(self, *, quit: bool = True) -> str:
        """The script, ending with ``quit`` (unless ``quit`` is False: an interactive session)."""
        lines = list(self.lines)
        if quit and (not lines or lines[-1] != "quit"):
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
    gpsim = find_gpsim()
    text = script.text() if isinstance(script, GpsimScript) else script
    with tempfile.TemporaryDirectory(prefix="fuzzytrack_gpsim_") as tmp:
        stc = Path(workdir or tmp) / "script.stc"
        stc.write_text(text, encoding="utf-8")
        cmd = [str(gpsim), "-i", "-s", str(cod_path), "-c", str(stc)]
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


#: Temporary folders of interactive sessions: ``fuzzytrack_gpsim_*`` with the owner's pid.
_SESSION_PREFIX = "fuzzytrack_gpsim_"
_OWNER_FILE = "owner.pid"
#: prctl(2) option: the signal the kernel sends the child when its parent thread dies.
_PR_SET_PDEATHSIG = 1


def _die_with_parent(parent_pid: int) -> None:
    """In the child before exec: SIGKILL when the parent dies (Linux), own process group.

    ``PR_SET_PDEATHSIG`` fires when the thread that forked the child exits, so a
    ``kill -9`` of the parent takes gpsim with it instead of leaving it spinning; if the
    parent died already between fork and prctl, exit at once.
    """
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):  # not Linux: the stdin pipe's EOF is all there is
        pass
    if os.getppid() != parent_pid:
        os._exit(1)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process: alive
        return True
    return True


def clean_stale_sessions(tmp_root: str | Path | None = None) -> list[Path]:
    """Remove the temporary folders of interactive gpsim sessions whose owner process is gone.

    A ``kill -9`` of ``fuzzytrack virtual-robot --gpsim`` leaves its folder behind; the next
    session removes it. Returns the folders removed.
    """
    root = Path(tmp_root) if tmp_root is not None else Path(tempfile.gettempdir())
    removed = []
    for folder in root.glob(f"{_SESSION_PREFIX}*"):
        owner = folder / _OWNER_FILE
        try:
            pid = int(owner.read_text().strip())
        except (OSError, ValueError):
            continue  # a batch run's folder (no owner file) or not ours: leave it
        if not _pid_alive(pid):
            shutil.rmtree(folder, ignore_errors=True)
            removed.append(folder)
    return removed


class GpsimSession:
    """One gpsim process driven through its interactive command line.

    gpsim runs in its own process group and dies with this process (a parent-death
    signal, :func:`_die_with_parent`), so killing the session's owner, even with
    ``kill -9``, does not leave gpsim running; the temporary folder records its owner's
    pid, and a later session removes folders whose owner is gone (:func:`clean_stale_sessions`).

    gpsim loads ``hex_path`` as ``script.target``'s processor, runs the start-up
    ``script`` (without ``quit``), and then reads commands from a pipe.
    :meth:`sync` sends commands followed by an ``echo`` marker and collects what
    gpsim printed until the marker comes back, so the caller knows gpsim has
    done them.

    Parameters
    ----------
    hex_path : path
        The firmware image.
    script : GpsimScript
        Start-up commands (e.g. :meth:`GpsimScript.usart`).
    reply_timeout_s : float
        Longest wait for gpsim to acknowledge one :meth:`sync`.

    Raises
    ------
    ToolchainError
        gpsim is missing.
    """

    def __init__(self, hex_path: str | Path, script: GpsimScript, *, reply_timeout_s: float = 10.0) -> None:
        exe = find_gpsim()
        self.reply_timeout_s = reply_timeout_s
        clean_stale_sessions()
        self._tmp = tempfile.TemporaryDirectory(prefix=_SESSION_PREFIX)
        (Path(self._tmp.name) / _OWNER_FILE).write_text(f"{os.getpid()}\n")
        stc = Path(self._tmp.name) / "bridge.stc"
        stc.write_text(script.text(quit=False), encoding="utf-8")
        parent = os.getpid()
        self._proc = subprocess.Popen(
            [str(exe), "-i", "-p", script.target.gpsim_processor, "-c", str(stc), str(hex_path)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
            process_group=0,
            preexec_fn=lambda: _die_with_parent(parent),
        )
        self._lines: queue.Queue[str] = queue.Queue()
        self._reader = threading.Thread(target=self._read_stdout, name="gpsim-stdout", daemon=True)
        self._reader.start()
        self._marker = 0
        #: gpsim's error lines seen so far (the last ones; for messages).
        self.transcript: list[str] = []

    @property
    def workdir(self) -> Path:
        """The session's temporary folder (removed on :meth:`close`, or by a later session
        when this process died)."""
        return Path(self._tmp.name)

    @property
    def pid(self) -> int:
        """gpsim's process id (for CPU accounting: benchmarks/firmware_loop.py)."""
        return int(self._proc.pid)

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

    def sync(self, commands: Sequence[str] = ()) -> list[str]:
        """Send ``commands`` plus an ``echo`` marker; return gpsim's output lines up to the marker.

        Raises
        ------
        OSError
            gpsim exited or did not answer within ``reply_timeout_s``.
        """
        self._marker += 1
        mark = f"FTSYNC{self._marker}"
        self._send(*commands, f"echo {mark}")
        deadline = time.monotonic() + self.reply_timeout_s
        out: list[str] = []
        while True:
            try:
                line = self._lines.get(timeout=max(deadline - time.monotonic(), 0.001))
            except queue.Empty:
                raise OSError(f"gpsim did not answer within {self.reply_timeout_s} s") from None
            if line == "\x00EOF":
                raise OSError(f"gpsim exited; last output: {self.transcript[-5:]}")
            if "ERROR" in line:
                self.transcript.append(line)
            out.append(line)
            if line.strip().endswith(mark) and "echo" not in line:
                return out
            if len(self.transcript) > 200:
                del self.transcript[:100]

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
