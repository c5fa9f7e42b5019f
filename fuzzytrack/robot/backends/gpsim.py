"""The gpsim back end: the real PIC hex running in gpsim, its UART bridged to the pty.

The image is the SDCC build of ``firmware/`` (:func:`fuzzytrack.pic.build.build`);
gpsim runs as one :class:`fuzzytrack.pic.gpsim.GpsimSession`.
"""

from __future__ import annotations

from pathlib import Path

from fuzzytrack.pic.build import build
from fuzzytrack.pic.gpsim import GpsimScript, GpsimSession, parse_uart_bytes
from fuzzytrack.pic.toolchain import (
    CHIPS,
    CRYSTAL_HZ,
    FCY_HZ,
    FIRMWARE_DIR,
    UART_BAUD,
    find_gpsim,
    get_target,
)
from fuzzytrack.robot.backends import MotorState

__all__ = ["GpsimFirmware"]


class GpsimFirmware:
    """The real PIC hex running in gpsim, driven through gpsim's interactive command line.

    gpsim's ``usart`` module is wired to the chip's UART pins, both at 9600 baud of
    simulated time (as in ``firmware/gpsim/uart_session.stc``): host -> chip bytes are
    queued with ``U1.tx = 0x..`` and shifted into RC7; what the chip shifts out of RC6
    the module receives and prints as ``<XX>`` (console on, hex mode), which is parsed
    from gpsim's output.  Time advances with ``step N`` (instruction cycles, 5 per
    microsecond at 20 MHz); :meth:`GpsimSession.sync` tells when gpsim is done.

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
    ToolchainError
        gpsim (or, to build the hex, SDCC) is not installed.
    """

    name = "gpsim"
    tick_hz = FCY_HZ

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
            hex_file = default if default.is_file() else build(target.name).hex_path
        else:
            hex_file = Path(hex_path)
        if not hex_file.is_file():
            raise OSError(f"firmware hex {hex_file} does not exist")
        self.chip = chip
        self.hex_path = hex_file
        self.reply_timeout_s = reply_timeout_s
        # The usart module drives RC7 (chip RX) and listens on RC6 (chip TX); the
        # processor clock is the board's 20 MHz crystal.
        script = GpsimScript(target.name).usart(baud=UART_BAUD, qualified=True).frequency(CRYSTAL_HZ)
        self._session = GpsimSession(hex_file, script, reply_timeout_s=reply_timeout_s)
        self._from_chip = bytearray()
        self._pending_cmds: list[str] = []
        self._sync()  # gpsim has loaded the hex and the script
        self.advance_ticks(int(boot_s * self.tick_hz))
        self.boot_output = self.tx_read()

    @property
    def transcript(self) -> list[str]:
        """gpsim's last error lines."""
        return self._session.transcript

    def _sync(self) -> None:
        """Send the queued commands and collect the chip's bytes gpsim printed meanwhile."""
        lines = self._session.sync(self._pending_cmds)
        self._pending_cmds.clear()
        self._from_chip += parse_uart_bytes("\n".join(line for line in lines if "<" in line))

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

    def positions(self) -> tuple[int, int]:
        """Not observable through the usart bridge."""
        raise OSError("motor positions are not available from the gpsim back end")

    def close(self) -> None:
        """Quit gpsim and remove its temporary files (idempotent)."""
        self._session.close()
