"""The fuzzytrack application: run logs, the PIC toolchain driver, the robot link and loop,
the simulator, the analysis and the command line.

``fuzzytrack`` sits at the downstream end: it may import ``vision``, ``fuzzy`` and ``codegen``.
"""

__all__: list[str] = []
