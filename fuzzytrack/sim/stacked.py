"""Several controllers deciding for one batch of runs: each run is decided by its own controller.

:func:`fuzzytrack.sim.batch.simulate_batch` steps ``R`` runs through one controller's
``decide_array``.  To simulate many candidate controllers (a tuning generation) in one
batch, :class:`StackedController` gives run ``r`` the decision of
``controllers[owner[r]]``: the simulator's per-frame Python work (projection, drive,
bookkeeping) is then shared by all candidates instead of repeated per candidate.

Fixed-point tables (:class:`codegen.controller.FixedPointController`) with one input
quantisation are stacked into one ``(C, 256 * 256)`` array of rates per output, and a
frame's decisions are one gather at ``owner * 65536 + u0 * 256 + u1``: the same floats
as each controller's own ``decide_array``, which looks the same codes up in the same
model (``tests/fuzzytrack/sim/test_stacked.py``).  Any other mix asks each controller
for its rows.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, ClassVar

import numpy as np
import numpy.typing as npt

from fuzzy.controller import Controller, ControllerKind, broadcast_inputs
from fuzzy.decision import Decision, DecisionArray

if TYPE_CHECKING:
    from codegen.fixedpoint import InputQuant

__all__ = ["StackedController"]

#: ``(x_offset quantisation, box_size quantisation, left rates, right rates, search rates)``.
_Stacked = tuple[
    "InputQuant", "InputQuant", npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]
]

_CODES = 256


class StackedController:
    """Run ``r`` of a batch decided by ``controllers[owner[r]]``; a :class:`fuzzy.Controller` for batches.

    Parameters
    ----------
    controllers : sequence of Controller
        ``C`` controllers.  The stack's :attr:`kind` is theirs when they agree, else
        ``"rates"`` (not every decision then carries a letter).
    owner : array_like of int, shape (R,)
        The controller of each run, in ``0..C-1``.

    Raises
    ------
    ValueError
        No controllers, or an owner out of range.
    """

    name: ClassVar[str] = "stacked"

    def __init__(self, controllers: Sequence[Controller], owner: npt.ArrayLike) -> None:
        if not controllers:
            raise ValueError("StackedController: no controllers")
        kinds = {c.kind for c in controllers}
        self._kind: ControllerKind = kinds.pop() if len(kinds) == 1 else "rates"
        self.controllers = tuple(controllers)
        self.owner = np.asarray(owner, dtype=np.intp)
        if self.owner.ndim != 1 or np.any((self.owner < 0) | (self.owner >= len(self.controllers))):
            raise ValueError(
                f"StackedController: owner must be a 1-d array of 0..{len(self.controllers) - 1}"
            )
        self._rows = [np.flatnonzero(self.owner == c) for c in range(len(self.controllers))]
        self._tables = _stack_tables(self.controllers)
        if self._tables is not None:
            self._base = self.owner * (_CODES * _CODES)

    @property
    def kind(self) -> ControllerKind:
        """The controllers' common kind (``"rates"`` for a mix)."""
        return self._kind

    @property
    def stacked_tables(self) -> bool:
        """True when the decisions come from one gather in the stacked fixed-point tables."""
        return self._tables is not None

    def decide(self, x_offset_px: float, box_size_px: float, found: bool) -> Decision:
        """Not defined: a stacked controller decides for its batch's rows only."""
        raise TypeError("StackedController decides for a batch (decide_array), not for one frame")

    def decide_array(
        self,
        x_offset_px: npt.ArrayLike,
        box_size_px: npt.ArrayLike,
        found: npt.ArrayLike = True,
    ) -> DecisionArray:
        """Decisions of shape (R,): row ``r`` is ``controllers[owner[r]]``'s decision for row ``r``."""
        x, box, ok = broadcast_inputs(x_offset_px, box_size_px, found)
        if x.shape != self.owner.shape:
            raise ValueError(f"StackedController: inputs have shape {x.shape}, the batch {self.owner.shape}")
        if self._tables is not None:
            return self._gather(x, box, ok)
        command = np.empty(x.shape, dtype="<U1")
        left = np.empty(x.shape)
        right = np.empty(x.shape)
        for ctl, rows in zip(self.controllers, self._rows, strict=True):
            if rows.size:
                d = ctl.decide_array(x[rows], box[rows], ok[rows])
                command[rows], left[rows], right[rows] = d.command, d.left_rate, d.right_rate
        return DecisionArray(command, left, right)

    def _gather(
        self, x: npt.NDArray[np.float64], box: npt.NDArray[np.float64], ok: npt.NDArray[np.bool_]
    ) -> DecisionArray:
        # What FixedPointController.decide_array does, for every row's own tables at once.
        assert self._tables is not None
        q0, q1, left_all, right_all, search = self._tables
        u0 = q0.index(q0.quantise(np.where(ok, x, 0.0)))
        u1 = q1.index(q1.quantise(np.where(ok, box, 0.0)))
        flat = self._base + u0 * _CODES + u1
        sl, sr = search[self.owner, 0], search[self.owner, 1]
        return DecisionArray(
            np.where(ok, "", "P").astype("<U1"),
            np.asarray(np.where(ok, left_all.take(flat), sl), dtype=np.float64),
            np.asarray(np.where(ok, right_all.take(flat), sr), dtype=np.float64),
        )


def _stack_tables(controllers: Sequence[Controller]) -> _Stacked | None:
    """Flat rate tables ``(C * 65536,)`` per output and the search rates ``(C, 2)``, or None."""
    from codegen.controller import FixedPointController

    if not all(type(c) is FixedPointController for c in controllers):
        return None
    fixed = [c for c in controllers if isinstance(c, FixedPointController)]
    inputs = {c.tables.quant.inputs for c in fixed}
    if len(inputs) != 1:
        return None
    q0, q1 = inputs.pop()
    left = np.concatenate([c.rates_by_code[0].ravel() for c in fixed])
    right = np.concatenate([c.rates_by_code[1].ravel() for c in fixed])
    search = np.array([c.search_rates() for c in fixed], dtype=np.float64)
    return q0, q1, left, right, search
