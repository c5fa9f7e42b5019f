"""The host back end: the firmware's portable logic, built by gcc, called through ctypes.

``firmware/src`` (protocol parser, controller, motor state) built for the host as
``firmware/build/host/libfwhost.so`` (``make -C firmware host-lib``,
:func:`fuzzytrack.pic.build.build_host_lib`); the virtual robot advances its timer
ticks by wall-clock time.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

from fuzzytrack.pic.build import HOST_LIB, build_host_lib
from fuzzytrack.robot.backends import MotorState

__all__ = ["HostFirmware"]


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

    def positions(self) -> tuple[int, int]:
        """Signed step counts (left, right) since reset."""
        pos = self._lib.fwhost_position
        return (int(pos(0)), int(pos(1)))

    def close(self) -> None:
        """Nothing to release (the library stays loaded for the process)."""
