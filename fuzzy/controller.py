"""The protocol every ball-following controller implements, and the helpers they share.

Implementations: :class:`fuzzy.crisp.CrispController` (kind ``"letters"``),
:class:`fuzzy.fuzzycontroller.FuzzyController` and
:class:`codegen.controller.FixedPointController` (kind ``"rates"``); the registry that
builds them by name is :mod:`fuzzytrack.robot.controllers`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Final, Literal, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from fuzzy.decision import Decision, DecisionArray

__all__ = ["CONTROLLER_KINDS", "Controller", "ControllerKind", "broadcast_inputs", "decide_rates_array"]

#: ``"letters"``: the controller decides the paper's command letters (every decision
#: carries one, so the wire can send it as the legacy byte and a chip can run the same
#: rule itself); ``"rates"``: it decides continuous wheel rates (no letter while a ball is
#: in view; the search command ``P`` without one).
ControllerKind = Literal["letters", "rates"]
CONTROLLER_KINDS: Final[tuple[ControllerKind, ...]] = ("letters", "rates")

FloatArray = npt.NDArray[np.float64]


@runtime_checkable
class Controller(Protocol):
    """A map from one frame's measurement to wheel commands.

    Inputs are named once for the whole project: ``x_offset_px`` is the ball
    centre's offset from the middle column (positive right of centre, pixels),
    ``box_size_px`` the width of its bounding box (pixels), ``found`` whether a
    ball was detected at all.  When ``found`` is False the other two are ignored.
    """

    @property
    def name(self) -> str:
        """Short name used in logs and on the command line, e.g. ``"crisp"``."""
        ...

    @property
    def kind(self) -> ControllerKind:
        """What it decides: command ``"letters"`` or wheel ``"rates"`` (:data:`ControllerKind`)."""
        ...

    def decide(self, x_offset_px: float, box_size_px: float, found: bool) -> Decision:
        """Decide for one frame."""
        ...

    def decide_array(
        self,
        x_offset_px: npt.ArrayLike,
        box_size_px: npt.ArrayLike,
        found: npt.ArrayLike = True,
    ) -> DecisionArray:
        """Decide for arrays of frames at once (broadcast together), for analysis and plots."""
        ...


def broadcast_inputs(
    x_offset_px: npt.ArrayLike, box_size_px: npt.ArrayLike, found: npt.ArrayLike = True
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.bool_]]:
    """The three controller inputs as arrays of one broadcast shape (float, float, bool).

    The common first step of every :meth:`Controller.decide_array`.
    """
    x, box, ok = np.broadcast_arrays(
        np.asarray(x_offset_px, dtype=float),
        np.asarray(box_size_px, dtype=float),
        np.asarray(found, dtype=bool),
    )
    return x, box, ok


def decide_rates_array(
    x_offset_px: npt.ArrayLike,
    box_size_px: npt.ArrayLike,
    found: npt.ArrayLike,
    *,
    rates: Callable[[FloatArray, FloatArray], tuple[npt.ArrayLike, npt.ArrayLike]],
    search_rates: tuple[float, float],
) -> DecisionArray:
    """The :meth:`Controller.decide_array` of a rate controller, with its no-ball masking.

    Where a ball was found the decision is ``rates(x_offset_px, box_size_px)`` with no
    letter (``command`` ``""``); elsewhere it is the search command ``"P"`` with
    ``search_rates`` (the chip searches whatever the controller, ``firmware/PROTOCOL.md``).

    Parameters
    ----------
    x_offset_px, box_size_px, found : array_like
        The controller inputs, broadcast together to shape (...).
    rates : callable
        ``(x_offset_px, box_size_px) -> (left_rate, right_rate)`` on flat-or-shaped float
        arrays of shape (...); where no ball was found it is given 0 for both inputs (the
        measurement is ignored there), so it may check its inputs strictly.
    search_rates : tuple of float
        ``(left_rate, right_rate)`` of the search.

    Returns
    -------
    DecisionArray, shape (...)
    """
    x, box, ok = broadcast_inputs(x_offset_px, box_size_px, found)
    left, right = rates(np.where(ok, x, 0.0), np.where(ok, box, 0.0))
    command = np.where(ok, "", "P").astype("<U1")
    return DecisionArray(
        command,
        np.asarray(np.where(ok, left, search_rates[0]), dtype=np.float64),
        np.asarray(np.where(ok, right, search_rates[1]), dtype=np.float64),
    )
