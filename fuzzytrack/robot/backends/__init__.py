"""Firmware back ends of the virtual robot: what runs behind the pty.

* :class:`~fuzzytrack.robot.backends.host.HostFirmware`: the firmware's portable
  logic built for the host (``libfwhost.so``), through ctypes;
* :class:`~fuzzytrack.robot.backends.gpsim.GpsimFirmware`: the real PIC hex (SDCC
  build) running in gpsim.

Both satisfy :class:`FirmwareBackend`, which
:class:`~fuzzytrack.robot.virtual.VirtualRobot` serves.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

__all__ = ["FirmwareBackend", "MotorState"]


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

    def positions(self) -> tuple[int, int]:
        """Signed step counts (left, right) now: ``motors().position_steps``, cheaper."""
        ...

    def close(self) -> None:
        """Release the back end."""
        ...
