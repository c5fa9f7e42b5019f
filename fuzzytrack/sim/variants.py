"""Plant variants an experiment can select: the drive with the firmware's acceleration ramp or without.

``ramp``
    :class:`fuzzytrack.sim.plant.DriveParams` defaults: each wheel's step rate slews at
    most 3937 steps/s^2 (the firmware's ``STEP_RAMP_TICKS``), as the chip does today.
``no-ramp``
    The same drive with an unbounded slew (``accel_sps2 = inf``): a wheel reaches its
    commanded rate within the frame, as with a firmware without the ramp.

Both keep the int8 rate quantisation of the protocol.
"""

from __future__ import annotations

import math

from fuzzytrack.sim.dropout import DropoutModel
from fuzzytrack.sim.plant import DriveParams
from fuzzytrack.sim.run import SimConfig

__all__ = ["PLANT_VARIANTS", "drive_for", "sim_config"]

#: Plant variant names and their drives.
PLANT_VARIANTS: dict[str, DriveParams] = {
    "ramp": DriveParams(),
    "no-ramp": DriveParams(accel_sps2=math.inf),
}


def drive_for(variant: str) -> DriveParams:
    """The drive of a plant variant name (one of :data:`PLANT_VARIANTS`)."""
    try:
        return PLANT_VARIANTS[variant]
    except KeyError:
        raise ValueError(
            f"unknown plant variant {variant!r}; expected one of {', '.join(PLANT_VARIANTS)}"
        ) from None


def sim_config(plant: str = "ramp", dropout: DropoutModel | None = None) -> SimConfig:
    """The simulator configuration of one (plant variant, dropout model) pair."""
    return SimConfig(drive=drive_for(plant), dropout=dropout)
