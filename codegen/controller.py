"""``FixedPointController``: the fuzzy controller exactly as the PIC runs it.

``decide`` quantises the measurement with the protocol's codes, runs the fixed-point
model of the generated tables (:mod:`codegen.model`, bit-exact with ``fis_eval`` in
``firmware/generated/fuzzy_tables.c``) and dequantises the rates (``q / 127``).  With no
ball the chip searches whatever the controller (``firmware/PROTOCOL.md``): the ``P``
rates of :class:`fuzzy.CommandRates`, quantised like every rate on the wire.

The linear baseline runs the same way (``linear-fixed``): :func:`linear_tables` fits its
law (:class:`fuzzy.linear.LinearSurface`) into tables of the same grid and Q formats.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np
import numpy.typing as npt

from codegen.fit import FitMethod
from codegen.grid import parse_grid
from codegen.source import default_rules_file
from codegen.tables import RuleSource, TableSet, build_tables
from fuzzy.controller import ControllerKind, decide_rates_array
from fuzzy.decision import CommandRates, Decision, DecisionArray
from fuzzy.linear import LinearGains

__all__ = ["DEFAULT_GRID", "FixedPointController", "linear_tables", "tables_for"]

#: The grid of the committed firmware tables.
DEFAULT_GRID = "17x17"

_INPUTS = ("x_offset_px", "box_size_px")
_OUTPUTS = ("left_rate", "right_rate")


@functools.lru_cache(maxsize=8)
def _cached_tables(path: str, sha256: str, grid: str, method: FitMethod) -> TableSet:
    from codegen.source import load_rules

    source = RuleSource.of_file(path)
    return build_tables(load_rules(path), parse_grid(grid), method=method, source=source)


def tables_for(
    rules: str | Path | None = None, *, grid: str = DEFAULT_GRID, method: FitMethod = "minimax"
) -> TableSet:
    """The tables ``fuzzytrack codegen`` generates for a rule file (default rule base when None), cached."""
    from fuzzy.io import split_spec

    file, name = split_spec(rules if rules is not None else default_rules_file())
    if not file.is_file():
        raise FileNotFoundError(f"{file}: no such rule file")
    spec = str(file.resolve()) + (f":{name}" if name is not None else "")
    return _cached_tables(spec, RuleSource.of_file(spec).sha256, grid, method)


@functools.lru_cache(maxsize=8)
def linear_tables(
    gains: LinearGains | None = None,
    *,
    grid: str = DEFAULT_GRID,
    method: FitMethod = "minimax",
    source: RuleSource | None = None,
) -> TableSet:
    """The tables of the linear law with ``gains`` (defaults when None), cached.

    The same quantisation as the fuzzy tables (:data:`fuzzy.linear.INPUT_RANGES`), so the
    firmware runs them unchanged; ``source`` names the parameter file in the banner.
    """
    from fuzzy.linear import LinearSurface

    return build_tables(LinearSurface(gains or LinearGains()), parse_grid(grid), method=method, source=source)


@dataclass(frozen=True)
class FixedPointController:
    """The fuzzy controller in the PIC's fixed point; implements :class:`fuzzy.Controller`.

    Parameters
    ----------
    tables : TableSet
        Tables of a rule base with inputs ``x_offset_px``, ``box_size_px`` and outputs
        ``left_rate``, ``right_rate`` (e.g. :func:`tables_for`).
    rates : CommandRates
        Rates of the search command ``P`` used when no ball is found.
    name : str
        ``"fuzzy-fixed"`` (``"linear-fixed"`` for :func:`linear_tables`).
    """

    tables: TableSet
    rates: CommandRates = field(default_factory=CommandRates)
    name: str = "fuzzy-fixed"
    kind: ClassVar[ControllerKind] = "rates"

    def __post_init__(self) -> None:
        q = self.tables.quant
        ins = tuple(i.name for i in q.inputs)
        outs = tuple(o.name for o in q.outputs)
        if ins != _INPUTS or outs != _OUTPUTS:
            raise ValueError(
                f"FixedPointController needs inputs {_INPUTS} and outputs {_OUTPUTS}, "
                f"the tables have inputs {ins} and outputs {outs}"
            )

    @classmethod
    def from_rules(
        cls, rules: str | Path | None = None, *, grid: str = DEFAULT_GRID, method: FitMethod = "minimax"
    ) -> FixedPointController:
        """Generate (or reuse) the tables of a rule file; the default rule base when ``rules`` is None."""
        return cls(tables_for(rules, grid=grid, method=method))

    def _search_rates(self) -> tuple[float, float]:
        left_q, right_q = self.tables.quant.outputs
        left, right = self.rates.of("P")
        return (
            float(left_q.dequantise(left_q.quantise(left))),
            float(right_q.dequantise(right_q.quantise(right))),
        )

    def decide(self, x_offset_px: float, box_size_px: float, found: bool) -> Decision:
        """Decide for one frame; see :class:`fuzzy.Controller`."""
        if not found:
            left, right = self._search_rates()
            return Decision("P", left, right)
        qi = self.tables.quant.inputs
        u0 = int(qi[0].index(qi[0].quantise(x_offset_px)))
        u1 = int(qi[1].index(qi[1].quantise(box_size_px)))
        left_by_code, right_by_code = self._rates_by_code
        return Decision(None, float(left_by_code[u0, u1]), float(right_by_code[u0, u1]))

    @functools.cached_property
    def _rates_by_code(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        # The model on all 65,536 code pairs, dequantised once: a per-frame decide is then an
        # index instead of a bilinear interpolation in numpy (about 3x faster), and stays
        # bit-exact with the model because it *is* the model's output.
        codes = self.tables.all_codes()
        outs = {o.name: o for o in self.tables.quant.outputs}
        left = np.asarray(outs["left_rate"].dequantise(codes["left_rate"]), dtype=float)
        right = np.asarray(outs["right_rate"].dequantise(codes["right_rate"]), dtype=float)
        return left, right

    def search_rates(self) -> tuple[float, float]:
        """``(left_rate, right_rate)`` of the search ``P`` as the wire carries them (quantised)."""
        return self._search_rates()

    @property
    def rates_by_code(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """``(left_rate, right_rate)`` of the model at every code pair ``[u0, u1]``, shape (256, 256) each."""
        return self._rates_by_code

    def decide_array(
        self,
        x_offset_px: npt.ArrayLike,
        box_size_px: npt.ArrayLike,
        found: npt.ArrayLike = True,
    ) -> DecisionArray:
        """Vectorised :meth:`decide` over broadcast arrays.

        ``command`` is ``"P"`` where no ball was found and ``""`` elsewhere.
        """
        return decide_rates_array(
            x_offset_px, box_size_px, found, rates=self._rates, search_rates=self._search_rates()
        )

    def _rates(
        self, x: npt.NDArray[np.float64], box: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        out = self.tables.evaluate(x, box)
        return out["left_rate"], out["right_rate"]
