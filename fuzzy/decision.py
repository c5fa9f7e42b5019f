"""What a controller decides for one frame (or for arrays of frames), and the rates of the command letters.

:class:`CommandRates` lives here, not with the crisp controller, because every part that
speaks command letters needs it: the crisp rule, the search of the fuzzy controllers and
the wire's legacy-rate table (:mod:`fuzzytrack.robot.protocol`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final, Literal

import numpy as np
import numpy.typing as npt

__all__ = ["COMMANDS", "Command", "CommandRates", "Decision", "DecisionArray"]

Command = Literal["P", "F", "S", "B", "L", "R"]

#: The paper's six single-byte commands: search, forward, stop, back, left, right.
COMMANDS: Final[tuple[Command, ...]] = ("P", "F", "S", "B", "L", "R")


def _check_rate(name: str, value: float) -> None:
    if not (-1.0 <= value <= 1.0) or value != value:
        raise ValueError(f"Decision.{name} must be in [-1, 1], got {value!r}")


@dataclass(frozen=True, slots=True)
class CommandRates:
    """Wheel rates ``(left_rate, right_rate)`` for each command letter, fractions of the maximum step rate.

    Defaults: ``F`` both wheels forward at 0.7; ``L`` and ``R`` turn in place toward
    the ball at 0.4 (left turn: left wheel back, right wheel forward); ``P`` spins in
    place clockwise at 0.3 (slow enough that a 30 Hz camera sees the ball pass);
    ``S`` holds; ``B`` both wheels back at 0.5.
    """

    P: tuple[float, float] = (0.3, -0.3)
    F: tuple[float, float] = (0.7, 0.7)
    S: tuple[float, float] = (0.0, 0.0)
    B: tuple[float, float] = (-0.5, -0.5)
    L: tuple[float, float] = (-0.4, 0.4)
    R: tuple[float, float] = (0.4, -0.4)

    def __post_init__(self) -> None:
        for letter in "PFSBLR":
            pair = getattr(self, letter)
            if len(pair) != 2 or not all(-1.0 <= float(v) <= 1.0 for v in pair):
                raise ValueError(f"CommandRates.{letter} must be two rates in [-1, 1], got {pair!r}")

    def of(self, command: Command) -> tuple[float, float]:
        """The ``(left_rate, right_rate)`` pair of one command letter."""
        pair: tuple[float, float] = getattr(self, command)
        return pair


@dataclass(frozen=True, slots=True)
class Decision:
    """One control decision.

    Parameters
    ----------
    command : {'P', 'F', 'S', 'B', 'L', 'R'} or None
        The paper's command letter, or None for a continuous controller whose
        output is only the wheel rates.
    left_rate, right_rate : float
        Wheel step rates as fractions of the maximum step rate, in [-1, 1];
        positive drives the robot forward.
    """

    command: Command | None
    left_rate: float
    right_rate: float

    def __post_init__(self) -> None:
        if self.command is not None and self.command not in COMMANDS:
            raise ValueError(f"Decision.command must be one of {COMMANDS} or None, got {self.command!r}")
        _check_rate("left_rate", self.left_rate)
        _check_rate("right_rate", self.right_rate)


@dataclass(frozen=True, slots=True)
class DecisionArray:
    """Decisions for arrays of inputs, all of one shape.

    Parameters
    ----------
    command : ndarray of str, shape (...)
        Command letters; the empty string where the controller gives none.
    left_rate, right_rate : ndarray of float, shape (...)
        Wheel rates in [-1, 1].
    """

    command: npt.NDArray[np.str_]
    left_rate: npt.NDArray[np.float64]
    right_rate: npt.NDArray[np.float64]

    def __post_init__(self) -> None:
        shapes = {self.command.shape, self.left_rate.shape, self.right_rate.shape}
        if len(shapes) != 1:
            raise ValueError(f"DecisionArray: fields differ in shape: {sorted(shapes)}")

    @property
    def shape(self) -> tuple[int, ...]:
        """The common shape of the fields."""
        return tuple(self.left_rate.shape)

    def __len__(self) -> int:
        return int(self.left_rate.shape[0]) if self.left_rate.ndim else 1

    def __getitem__(self, index: int) -> Decision:
        cmd = str(self.command[index])
        return Decision(
            command=cmd if cmd else None,  # type: ignore[arg-type]
            left_rate=float(self.left_rate[index]),
            right_rate=float(self.right_rate[index]),
        )
