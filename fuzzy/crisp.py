"""The paper's crisp decision rule, kept as the baseline every fuzzy design is compared with.

Abdullah et al., "Real-time Autonomous Robot for Object Tracking using Vision
System", section III: with the ball's centre ``x_offset_px`` from the middle
column x = 320 of a 640x480 frame and the bounding box size ``box_size_px``,

========================================  =======  ==========================
condition (checked top to bottom)         command  meaning
========================================  =======  ==========================
no ball, or ``box_size_px < 10``          ``P``    search: spin in place
``box_size_px > 230``                     ``B``    back off, ball too close
``130 <= box_size_px <= 230``             ``S``    stop (the paper aims at 136)
``|x_offset_px| <= 70``                   ``F``    forward
``x_offset_px < -70``                     ``L``    turn left, toward the ball
``x_offset_px > 70``                      ``R``    turn right, toward the ball
========================================  =======  ==========================

The box size is checked before the direction, the order of the paper's PIC
flowchart (Fig. 9): a ball that is close enough stops the robot even when it is
off centre.  The paper gives no wheel speeds; :class:`CommandRates` holds
fuzzytrack's documented defaults.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
import numpy.typing as npt

from fuzzy.controller import ControllerKind, broadcast_inputs
from fuzzy.decision import Command, CommandRates, Decision, DecisionArray

__all__ = ["CrispController"]


@dataclass(frozen=True, slots=True)
class CrispController:
    """The paper's threshold controller (see the module docstring for the rule table).

    Parameters
    ----------
    centre_band_px : float
        Half-width of the forward band around the centre column; ``|x_offset_px| <= 70``
        drives forward.
    stop_min_px, stop_max_px : float
        The stop band of box sizes, inclusive at both ends (paper: 130 to 130 + 100).
    min_box_px : float
        Boxes smaller than this count as no ball (paper: the box size range starts at 10).
    frame_width : int
        Frame width in pixels; the centre column is ``frame_width / 2``, and
        ``|x_offset_px|`` may not exceed it.
    rates : CommandRates
        Wheel rates of each letter.
    """

    centre_band_px: float = 70.0
    stop_min_px: float = 130.0
    stop_max_px: float = 230.0
    min_box_px: float = 10.0
    frame_width: int = 640
    rates: CommandRates = field(default_factory=CommandRates)
    name: str = "crisp"
    kind: ClassVar[ControllerKind] = "letters"

    def __post_init__(self) -> None:
        if not (0 <= self.min_box_px <= self.stop_min_px <= self.stop_max_px):
            raise ValueError(
                "CrispController: need 0 <= min_box_px <= stop_min_px <= stop_max_px, got "
                f"{self.min_box_px}, {self.stop_min_px}, {self.stop_max_px}"
            )
        if self.centre_band_px < 0 or self.frame_width <= 0:
            raise ValueError("CrispController: centre_band_px must be >= 0 and frame_width > 0")

    def command(self, x_offset_px: float, box_size_px: float, found: bool) -> Command:
        """The paper's command letter for one frame."""
        if not found or box_size_px < self.min_box_px:
            return "P"
        if box_size_px > self.stop_max_px:
            return "B"
        if box_size_px >= self.stop_min_px:
            return "S"
        if abs(x_offset_px) <= self.centre_band_px:
            return "F"
        return "L" if x_offset_px < 0 else "R"

    def decide(self, x_offset_px: float, box_size_px: float, found: bool) -> Decision:
        """Decide for one frame; see :class:`fuzzy.Controller`."""
        if found:
            self._check(np.asarray(x_offset_px, dtype=float), np.asarray(box_size_px, dtype=float))
        letter = self.command(x_offset_px, box_size_px, found)
        left, right = self.rates.of(letter)
        return Decision(letter, left, right)

    def decide_array(
        self,
        x_offset_px: npt.ArrayLike,
        box_size_px: npt.ArrayLike,
        found: npt.ArrayLike = True,
    ) -> DecisionArray:
        """Vectorised :meth:`decide` over broadcast arrays (same rule order)."""
        x, box, ok = broadcast_inputs(x_offset_px, box_size_px, found)
        self._check(np.where(ok, x, 0.0), np.where(ok, box, 0.0))
        conditions = [
            ~ok | (box < self.min_box_px),
            box > self.stop_max_px,
            box >= self.stop_min_px,
            np.abs(x) <= self.centre_band_px,
            x < 0,
        ]
        letters = np.select(conditions, ["P", "B", "S", "F", "L"], default="R")
        left = np.zeros(letters.shape)
        right = np.zeros(letters.shape)
        for letter in "PFSBLR":
            mask = letters == letter
            left[mask], right[mask] = self.rates.of(letter)  # type: ignore[arg-type]
        return DecisionArray(letters.astype("<U1"), left, right)

    def _check(self, x: npt.NDArray[np.float64], box: npt.NDArray[np.float64]) -> None:
        half = self.frame_width / 2.0
        if not np.all(np.isfinite(x)) or np.any(np.abs(x) > half):
            raise ValueError(
                f"x_offset_px must be finite and within [-{half:g}, {half:g}] for a "
                f"{self.frame_width} px wide frame, got {x[~np.isfinite(x) | (np.abs(x) > half)].ravel()[:3]}"
            )
        if not np.all(np.isfinite(box)) or np.any(box < 0):
            raise ValueError(
                f"box_size_px must be finite and >= 0, got {box[~np.isfinite(box) | (box < 0)].ravel()[:3]}"
            )
