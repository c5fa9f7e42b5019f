"""The one driver of the PIC toolchain (SDCC, gputils, gpsim)."""

__all__: list[str] = []
