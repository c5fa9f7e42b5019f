"""Faults on the simulated serial wire of the firmware loop, as data: rates and a link cut.

A scenario (``fuzzytrack/sim/data/scenarios.json``) or an experiment family / spec
(``experiment.toml``) may carry a ``faults`` object; the firmware loop
(:mod:`fuzzytrack.sim.firmware_loop`) applies it, the Python loop has no wire and ignores
it.  The object, in JSON (TOML: the same keys as an inline table)::

    "faults": {"drop_rate": 0.01,       # each host byte lost with this probability
               "corrupt_rate": 0.0,     # each host byte arrives with one random bit flipped
               "link_cut": {"start_s": 5.0, "duration_s": 1.0}}   # every byte, both ways, lost

All keys are optional (a missing rate is 0, a missing ``link_cut`` none).  Rates lie in
0..1, ``start_s >= 0``, ``duration_s > 0``, and the cut ends by the run's end.  The fault
draws are seeded by the run: :class:`numpy.random.Generator` over
``[scenario seed, WireFaults.seed]``, and a family's scenario seed is derived from
(family, seed) (:meth:`fuzzytrack.sim.families.Family.noise_seed`), so a run's faults are
reproducible from (family, seed) and a resumed experiment draws the same ones.  A rate of
0 draws nothing: such a run is the fault-free run, bit for bit.

:class:`FaultOverrides` are the command line's ``--wire-drop``, ``--wire-corrupt`` and
``--link-cut``: each given option replaces that field of every run's faults.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

__all__ = ["FAULT_FIELDS", "FaultOverrides", "WireFaults", "parse_faults"]

#: Keys of a ``faults`` object, and of its ``link_cut``.
FAULT_FIELDS: tuple[str, ...] = ("drop_rate", "corrupt_rate", "link_cut")
_CUT_FIELDS: tuple[str, ...] = ("start_s", "duration_s")


@dataclass(frozen=True, slots=True)
class WireFaults:
    """Faults on the simulated host <-> chip wire.

    Parameters
    ----------
    drop_rate : float
        Probability that a host byte never reaches the chip.
    corrupt_rate : float
        Probability that a host byte arrives with one random bit flipped.
    cut_start_s : float or None
        Start of a link cut (s of scenario time); None for none.
    cut_s : float
        Length of the cut: every byte either way that would arrive within it is lost.
    seed : int
        Stream tag of the fault draws: the generator is seeded with
        ``[scenario.seed, seed]``, independent of the camera's draws.
    """

    drop_rate: float = 0.0
    corrupt_rate: float = 0.0
    cut_start_s: float | None = None
    cut_s: float = 0.0
    seed: int = 7919

    def __post_init__(self) -> None:
        for name in ("drop_rate", "corrupt_rate"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"WireFaults.{name} must lie in 0..1, got {v!r}")
        if self.cut_s < 0.0:
            raise ValueError(f"WireFaults.cut_s must be >= 0, got {self.cut_s!r}")
        if self.cut_start_s is not None and self.cut_start_s < 0.0:
            raise ValueError(f"WireFaults.cut_start_s must be >= 0, got {self.cut_start_s!r}")

    def cut(self, t_s: float) -> bool:
        """Whether the link is cut at ``t_s``."""
        return self.cut_start_s is not None and self.cut_start_s <= t_s < self.cut_start_s + self.cut_s

    @property
    def active(self) -> bool:
        """Whether any fault can happen (a zero rate and no cut: the fault-free wire)."""
        cut = self.cut_start_s is not None and self.cut_s > 0
        return self.drop_rate > 0 or self.corrupt_rate > 0 or cut

    @property
    def cut_end_s(self) -> float | None:
        """End of the link cut (s), None without one."""
        return None if self.cut_start_s is None else self.cut_start_s + self.cut_s

    def check_duration(self, duration_s: float, where: str) -> None:
        """ValueError naming ``where`` when the cut ends after a run of ``duration_s``."""
        end = self.cut_end_s
        if end is not None and end > duration_s + 1e-9:
            raise ValueError(
                f"{where}: the link cut ends at {end:g} s, past the end of the run ({duration_s:g} s)"
            )

    def describe(self) -> str:
        """One line for reports: ``drop 1 %, corrupt 0 %, link cut 5-6 s``."""
        parts = [f"drop {100 * self.drop_rate:g} %", f"corrupt {100 * self.corrupt_rate:g} %"]
        if self.cut_start_s is not None:
            parts.append(f"link cut {self.cut_start_s:g}-{self.cut_start_s + self.cut_s:g} s")
        return ", ".join(parts)


def _rate(where: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ValueError(f"{where}: must be a number in 0..1, got {v!r}")
    if not 0.0 <= v <= 1.0:
        raise ValueError(f"{where}: must lie in 0..1, got {v!r}")
    return float(v)


def _time(where: str, v: Any, *, positive: bool) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ValueError(f"{where}: must be a finite number of seconds, got {v!r}")
    if positive and v <= 0:
        raise ValueError(f"{where}: must be > 0 s, got {v!r}")
    if v < 0:
        raise ValueError(f"{where}: must be >= 0 s, got {v!r}")
    return float(v)


def parse_faults(where: str, v: Any, *, duration_s: float | None = None) -> WireFaults:
    """A ``faults`` object (see the module notes) as :class:`WireFaults`.

    Parameters
    ----------
    where : str
        Names the file and the object, e.g. ``"scenarios.json: scenario 2 (cut).faults"``;
        every error starts with it and names the field.
    v : mapping
        The parsed JSON / TOML value.
    duration_s : float, optional
        The run's length: a cut must end by then.

    Raises
    ------
    ValueError
        One line naming ``where`` and the field at fault.
    """
    if not isinstance(v, Mapping):
        raise ValueError(f"{where}: must be an object with {', '.join(FAULT_FIELDS)}")
    extra = sorted(set(v) - set(FAULT_FIELDS))
    if extra:
        raise ValueError(f"{where}.{extra[0]}: unknown field (expected {', '.join(FAULT_FIELDS)})")
    drop = _rate(f"{where}.drop_rate", v.get("drop_rate", 0.0))
    corrupt = _rate(f"{where}.corrupt_rate", v.get("corrupt_rate", 0.0))
    start: float | None = None
    length = 0.0
    if "link_cut" in v:
        cut = v["link_cut"]
        w = f"{where}.link_cut"
        if not isinstance(cut, Mapping):
            raise ValueError(f"{w}: must be an object {{start_s, duration_s}}")
        bad = sorted(set(cut) - set(_CUT_FIELDS))
        if bad:
            raise ValueError(f"{w}.{bad[0]}: unknown field (expected start_s, duration_s)")
        for key in _CUT_FIELDS:
            if key not in cut:
                raise ValueError(f"{w}.{key}: missing")
        start = _time(f"{w}.start_s", cut["start_s"], positive=False)
        length = _time(f"{w}.duration_s", cut["duration_s"], positive=True)
    faults = WireFaults(drop_rate=drop, corrupt_rate=corrupt, cut_start_s=start, cut_s=length)
    if duration_s is not None:
        faults.check_duration(duration_s, f"{where}.link_cut")
    return faults


@dataclass(frozen=True, slots=True)
class FaultOverrides:
    """Command-line replacements for fields of every run's faults (None: keep the run's own).

    ``link_cut`` is ``(start_s, duration_s)``; ``no_link_cut`` removes the runs' own cut.
    """

    drop_rate: float | None = None
    corrupt_rate: float | None = None
    link_cut: tuple[float, float] | None = None
    no_link_cut: bool = False

    def __post_init__(self) -> None:
        # The same checks as a file's fields, naming the options.
        if self.drop_rate is not None:
            _rate("--wire-drop", self.drop_rate)
        if self.corrupt_rate is not None:
            _rate("--wire-corrupt", self.corrupt_rate)
        if self.link_cut is not None:
            _time("--link-cut START_S", self.link_cut[0], positive=False)
            _time("--link-cut LEN_S", self.link_cut[1], positive=True)

    @property
    def empty(self) -> bool:
        """No option given."""
        return self == FaultOverrides()

    def apply(self, faults: WireFaults | None) -> WireFaults:
        """``faults`` (none: the fault-free wire) with the given fields replaced."""
        out = faults if faults is not None else WireFaults()
        if self.drop_rate is not None:
            out = replace(out, drop_rate=self.drop_rate)
        if self.corrupt_rate is not None:
            out = replace(out, corrupt_rate=self.corrupt_rate)
        if self.no_link_cut:
            out = replace(out, cut_start_s=None, cut_s=0.0)
        elif self.link_cut is not None:
            out = replace(out, cut_start_s=self.link_cut[0], cut_s=self.link_cut[1])
        return out

    def describe(self) -> str:
        """The options as given, for the experiment's set-up."""
        parts = []
        if self.drop_rate is not None:
            parts.append(f"--wire-drop {self.drop_rate:g}")
        if self.corrupt_rate is not None:
            parts.append(f"--wire-corrupt {self.corrupt_rate:g}")
        if self.no_link_cut:
            parts.append("--link-cut none")
        elif self.link_cut is not None:
            parts.append(f"--link-cut {self.link_cut[0]:g}:{self.link_cut[1]:g}")
        return " ".join(parts)
