"""The linear baseline: saturated proportional steering and speed, the first thing a control engineer tries.

With a ball in view (``x_offset_px`` positive right of centre, ``box_size_px`` its width)::

    turn  = clip(k_turn * x_offset_px / 320, -turn_max, turn_max)
    speed = clip(k_speed * (target_box_px - box_size_px) / target_box_px, -back_max, forward_max)
    left_rate  = clip(speed + turn, -1, 1)
    right_rate = clip(speed - turn, -1, 1)

so a ball to the right speeds up the left wheel (the robot turns right, toward it), a
small box drives forward, a box larger than ``target_box_px`` backs off.  The default
gains are the crisp rule's rates read as a linear law: a ball at the frame's edge turns
at the crisp 0.4, the forward and back-off limits are crisp's ``F`` (0.7) and ``B``
(0.5), and the target is the paper's 136 px box.  With no ball it searches like every
controller (the ``P`` rates of :class:`fuzzy.CommandRates`).

:class:`LinearSurface` is the same law as a two-input "rule base" of the shape codegen
samples (inputs with ranges, outputs, a vectorised ``evaluate``), on the input ranges of
the protocol's measurement codes: codegen fits it into lookup tables in the fuzzy
tables' format, which the firmware runs unchanged (the ``linear-fixed`` controller).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt

from fuzzy.controller import ControllerKind, decide_rates_array
from fuzzy.decision import CommandRates, Decision, DecisionArray

__all__ = ["INPUT_RANGES", "LinearController", "LinearGains", "LinearSurface", "linear_rates"]

#: Half the frame width (px): the ``x_offset_px`` of a ball at the frame's edge.
_HALF_WIDTH_PX = 320.0

#: The inputs' ranges of the default rule base, whose quantisation is the protocol's
#: measurement codes (``firmware/PROTOCOL.md``: 2.5 px per x code, 1 px per box code up to
#: 255), so the linear tables have the fuzzy tables' Q formats.
INPUT_RANGES: tuple[tuple[str, tuple[float, float]], ...] = (
    ("x_offset_px", (-320.0, 320.0)),
    ("box_size_px", (0.0, 480.0)),
)
#: The outputs' range (rates, fractions of full speed).
OUTPUT_RANGE = (-1.0, 1.0)


@dataclass(frozen=True, slots=True)
class LinearGains:
    """Gains and limits of :class:`LinearController` (see the module docstring).

    Parameters
    ----------
    k_turn : float
        Turn rate per half frame width of offset (>= 0).
    turn_max : float
        Saturation of the turn term, in [0, 1].
    k_speed : float
        Speed per relative box-size error ``(target - box) / target`` (>= 0).
    forward_max, back_max : float
        Saturation of the speed term forward and backward, in [0, 1].
    target_box_px : float
        Box size (px) at which the speed term is 0 (> 0).
    """

    k_turn: float = 1.0
    turn_max: float = 0.4
    k_speed: float = 1.0
    forward_max: float = 0.7
    back_max: float = 0.5
    target_box_px: float = 136.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = float(getattr(self, f.name))
            object.__setattr__(self, f.name, v)
            if not np.isfinite(v) or v < 0:
                raise ValueError(f"LinearGains.{f.name} must be finite and >= 0, got {v!r}")
        for name in ("turn_max", "forward_max", "back_max"):
            if getattr(self, name) > 1.0:
                raise ValueError(f"LinearGains.{name} must be in [0, 1], got {getattr(self, name)!r}")
        if self.target_box_px <= 0:
            raise ValueError(f"LinearGains.target_box_px must be > 0, got {self.target_box_px!r}")

    @classmethod
    def from_mapping(cls, values: dict[str, Any], *, where: str = "gains") -> LinearGains:
        """Gains from a mapping of field names (unknown names are an error naming ``where``)."""
        known = {f.name for f in fields(cls)}
        extra = sorted(set(values) - known)
        if extra:
            raise ValueError(
                f"{where}: unknown linear gain {extra[0]!r} (expected {', '.join(sorted(known))})"
            )
        try:
            return cls(**{k: float(v) for k, v in values.items()})
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{where}: {exc}") from None

    def as_dict(self) -> dict[str, float]:
        """Field name to value."""
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}


def linear_rates(
    gains: LinearGains, x: npt.NDArray[np.float64], box: npt.NDArray[np.float64]
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """``(left_rate, right_rate)`` of the law (module docstring) at broadcast inputs."""
    g = gains
    if not np.all(np.isfinite(x)) or not np.all(np.isfinite(box)):
        raise ValueError("LinearController: x_offset_px and box_size_px must be finite")
    turn = np.clip(g.k_turn * x / _HALF_WIDTH_PX, -g.turn_max, g.turn_max)
    speed = np.clip(g.k_speed * (g.target_box_px - box) / g.target_box_px, -g.back_max, g.forward_max)
    return np.clip(speed + turn, -1.0, 1.0), np.clip(speed - turn, -1.0, 1.0)


@dataclass(frozen=True, slots=True)
class _Variable:
    name: str
    range: tuple[float, float]


@dataclass(frozen=True, slots=True)
class LinearSurface:
    """The linear law as a two-input surface for codegen (``codegen.source.RuleBase``).

    Inputs ``x_offset_px`` and ``box_size_px`` on :data:`INPUT_RANGES`, outputs
    ``left_rate`` and ``right_rate`` on [-1, 1].
    """

    gains: LinearGains = field(default_factory=LinearGains)
    name: str = "linear"

    @property
    def inputs(self) -> tuple[_Variable, ...]:
        """The two inputs with their ranges."""
        return tuple(_Variable(n, r) for n, r in INPUT_RANGES)

    @property
    def outputs(self) -> tuple[_Variable, ...]:
        """``left_rate`` and ``right_rate``."""
        return (_Variable("left_rate", OUTPUT_RANGE), _Variable("right_rate", OUTPUT_RANGE))

    def evaluate(self, **inputs: npt.ArrayLike) -> dict[str, npt.NDArray[np.float64]]:
        """Both rates at broadcast inputs ``x_offset_px``, ``box_size_px``."""
        names = [n for n, _ in INPUT_RANGES]
        if sorted(inputs) != sorted(names):
            raise ValueError(f"LinearSurface.evaluate needs inputs {names}, got {sorted(inputs)}")
        x, box = np.broadcast_arrays(*(np.asarray(inputs[n], dtype=float) for n in names))
        left, right = linear_rates(self.gains, x, box)
        return {"left_rate": left, "right_rate": right}


@dataclass(frozen=True, slots=True)
class LinearController:
    """Saturated proportional steering and speed; implements :class:`fuzzy.Controller` (kind ``"rates"``).

    Parameters
    ----------
    gains : LinearGains
    rates : CommandRates
        Only its ``P`` (search) rates are used, while no ball is in view.
    name : str
        ``"linear"``.
    """

    gains: LinearGains = field(default_factory=LinearGains)
    rates: CommandRates = field(default_factory=CommandRates)
    name: str = "linear"
    kind: ClassVar[ControllerKind] = "rates"

    def _rates(
        self, x: npt.NDArray[np.float64], box: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        return linear_rates(self.gains, x, box)

    def decide(self, x_offset_px: float, box_size_px: float, found: bool) -> Decision:
        """Decide for one frame; see :class:`fuzzy.Controller`."""
        if not found:
            left, right = self.rates.of("P")
            return Decision("P", left, right)
        left_a, right_a = self._rates(np.asarray(float(x_offset_px)), np.asarray(float(box_size_px)))
        return Decision(None, float(left_a), float(right_a))

    def decide_array(
        self,
        x_offset_px: npt.ArrayLike,
        box_size_px: npt.ArrayLike,
        found: npt.ArrayLike = True,
    ) -> DecisionArray:
        """Vectorised :meth:`decide` (``command`` ``"P"`` where no ball was found, ``""`` elsewhere)."""
        return decide_rates_array(
            x_offset_px, box_size_px, found, rates=self._rates, search_rates=self.rates.of("P")
        )
