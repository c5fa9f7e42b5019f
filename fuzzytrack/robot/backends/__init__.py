"""Firmware back ends of the virtual robot: what runs behind the pty.

* :class:`~fuzzytrack.robot.backends.host.HostFirmware`: the firmware's portable
  logic built for the host (``libfwhost.so``), through ctypes;
* :class:`~fuzzytrack.robot.backends.gpsim.GpsimFirmware`: the real PIC hex (SDCC
  build) running in gpsim.

Both satisfy :class:`FirmwareBackend`, which
:class:`~fuzzytrack.robot.virtual.VirtualRobot` serves.  The gpsim one is also a
:class:`ScheduledBackend`: it runs a whole stretch of time, bytes handed in at given ticks,
in one round trip, and reports what happened with tick stamps (the firmware loop's fast path).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

__all__ = ["FirmwareBackend", "MotorState", "ScheduledBackend", "ScheduledRun"]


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


@dataclass(frozen=True, slots=True)
class ScheduledRun:
    """What the chip did during one :meth:`ScheduledBackend.run_schedule`.

    Attributes
    ----------
    steps : tuple of (int, int, int)
        Each STEP rising edge: ``(tick, motor, +1 or -1)``, tick since reset, motor 0 left,
        the sign from the DIR line (+1 forward); in tick order.
    tx : tuple of (float, int)
        Each byte the chip sent: ``(tick its stop bit ends on the line, byte)``, in order.
    motors : MotorState
        The motors at the end of the run.
    """

    steps: tuple[tuple[int, int, int], ...]
    tx: tuple[tuple[float, int], ...]
    motors: MotorState


@runtime_checkable
class ScheduledBackend(FirmwareBackend, Protocol):
    """A back end that runs a stretch of time with its input bytes in one go."""

    def run_schedule(self, until_tick: int, rx: Sequence[tuple[int, int]]) -> ScheduledRun:
        """Run to ``until_tick`` (ticks since reset), handing each ``(tick, byte)`` of ``rx``
        (in order, ticks within the run) to the UART at its tick."""
        ...
