"""The robot: a differential drive on two stepper motors, as a python-control discrete-time system.

State ``(x_m, y_m, theta_rad, left_sps, right_sps)``: the axle centre in the world
frame (x forward at the start, y to the left, theta counter-clockwise from +x) and
the two wheels' actual step rates (steps/s, positive drives forward).  Inputs
``(left_rate, right_rate)`` are the controller's commands as fractions of the
maximum step rate.

Per frame of length ``dt`` each wheel's step rate slews toward ``rate * max_step_rate``
by at most ``accel_sps2 * dt`` (the stepper rate generator's acceleration ramp; a
stepper that is asked to jump in rate would stall), so within the frame the rate
is piecewise linear in time.  The pose update integrates the unicycle exactly for
piecewise-constant wheel speeds on ``substeps`` equal sub-intervals, each at its
mean wheel speed (the ramp's mean where a wheel is accelerating): with wheel speeds
``v_l, v_r`` (m/s) the robot turns at
``omega = (v_r - v_l) / wheel_base_m`` and moves at ``v = (v_l + v_r) / 2``, so over
``h`` seconds

    x += v h sinc(omega h / 2) cos(theta + omega h / 2)
    y += v h sinc(omega h / 2) sin(theta + omega h / 2)
    theta += omega h

which is exact for an arc (and the straight line and the spin in place as its
limits); the only approximation is using the mean speed of a ramping wheel within a
sub-step, exact whenever no wheel is accelerating and for straight-line ramps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import control as ct
import numpy as np
import numpy.typing as npt

from fuzzytrack.sim.stepgen import DEFAULT_CONFIG, RATE_MAX_Q, StepGenConfig

__all__ = ["PLANT_INPUTS", "PLANT_STATES", "DriveParams", "make_plant"]

PLANT_STATES: tuple[str, ...] = ("x_m", "y_m", "theta_rad", "left_sps", "right_sps")
PLANT_INPUTS: tuple[str, ...] = ("left_rate", "right_rate")


@dataclass(frozen=True, slots=True)
class DriveParams:
    """Mechanics of the two-stepper differential drive (fuzzytrack's documented defaults).

    The step-rate numbers are the firmware's rate generator (:mod:`fuzzytrack.sim.stepgen`,
    ``firmware/src/config.h``): ``STEP_MAX_HZ = 1000`` steps/s at rate code 127, and the
    applied rate moving one code (1000 / 127 steps/s) every ``STEP_RAMP_TICKS = 10``
    ticks of the 5 kHz tick, i.e. ``1000 / 127 * 500 = 3937`` steps/s^2 (0 to full scale
    in 254 ms).  Rates are quantised to the protocol's int8 codes, ``round(rate * 127) / 127``.
    :meth:`from_stepgen` takes them from another :class:`fuzzytrack.sim.stepgen.StepGenConfig`.
    The ramp is modelled as continuous (the chip's is a staircase of 2 ms steps) and the
    steps as a continuous rate (the chip's pulses are at most one step, 0.5 mm, apart).

    Parameters
    ----------
    wheel_radius_m : float
        Wheel radius (3.2 cm).
    wheel_base_m : float
        Distance between the wheel contact points (22 cm).
    steps_per_rev : int
        Steps per wheel revolution: 400, a 1.8 degree stepper in the UCN5804B's
        half-step mode (one of the three modes its DIP switch selects in the paper);
        with the radius this gives 0.50 m/s at 1000 steps/s.
    max_step_rate_sps : float
        Step rate at ``rate = 1`` (the firmware's ``STEP_MAX_HZ``, 1000 steps/s).
    accel_sps2 : float
        Largest change of step rate per second (3937 steps/s^2, the firmware's ramp);
        ``math.inf`` for an ideal drive.
    rate_codes : int
        Rate quantisation: commands are rounded to multiples of ``1 / rate_codes``
        (127, the protocol's int8 codes); 0 for none.
    body_radius_m : float
        Radius of the circle that contains the robot's footprint, for collisions.
    substeps : int
        Sub-intervals per frame for the pose integration (see the module notes).
    """

    wheel_radius_m: float = 0.032
    wheel_base_m: float = 0.22
    steps_per_rev: int = 400
    max_step_rate_sps: float = DEFAULT_CONFIG.max_rate_steps_per_s
    accel_sps2: float = DEFAULT_CONFIG.accel_steps_per_s2
    rate_codes: int = RATE_MAX_Q
    body_radius_m: float = 0.13
    substeps: int = 4

    def __post_init__(self) -> None:
        for name in ("wheel_radius_m", "wheel_base_m", "max_step_rate_sps", "accel_sps2", "body_radius_m"):
            value = getattr(self, name)
            if not value > 0:
                raise ValueError(f"DriveParams.{name} must be > 0, got {value!r}")
        if self.rate_codes < 0:
            raise ValueError(f"DriveParams.rate_codes must be >= 0, got {self.rate_codes}")
        if self.steps_per_rev <= 0 or self.substeps <= 0:
            raise ValueError("DriveParams.steps_per_rev and substeps must be positive integers")

    @classmethod
    def from_stepgen(cls, config: StepGenConfig, **overrides: Any) -> DriveParams:
        """Drive parameters whose step rate and ramp are those of a firmware configuration."""
        base: dict[str, Any] = {
            "max_step_rate_sps": config.max_rate_steps_per_s,
            "accel_sps2": config.accel_steps_per_s2,
            "rate_codes": RATE_MAX_Q,
        }
        base.update(overrides)
        return cls(**base)

    @property
    def metres_per_step(self) -> float:
        """Distance a wheel rim travels per full step (m)."""
        return 2.0 * math.pi * self.wheel_radius_m / self.steps_per_rev

    @property
    def max_speed_mps(self) -> float:
        """Wheel rim speed at ``rate = 1`` (m/s)."""
        return self.max_step_rate_sps * self.metres_per_step


def _sinc_half(a: float) -> float:
    """``sin(a/2) / (a/2)``, 1 at ``a = 0``."""
    h = 0.5 * a
    return 1.0 - h * h / 6.0 if abs(h) < 1e-6 else math.sin(h) / h


def _advance(
    params: DriveParams, dt: float, state: npt.NDArray[np.float64], left_rate: float, right_rate: float
) -> list[float]:
    x, y, th, wl, wr = (float(v) for v in state)
    lr = max(-1.0, min(1.0, left_rate))
    rr = max(-1.0, min(1.0, right_rate))
    if params.rate_codes:
        q = params.rate_codes
        lr, rr = round(lr * q) / q, round(rr * q) / q
    target_l = lr * params.max_step_rate_sps
    target_r = rr * params.max_step_rate_sps
    n = params.substeps
    h = dt / n
    dmax = params.accel_sps2 * h
    mps = params.metres_per_step
    base = params.wheel_base_m
    accel = params.accel_sps2
    for _ in range(n):
        dl = max(-dmax, min(dmax, target_l - wl))
        dr = max(-dmax, min(dmax, target_r - wr))
        # Mean rate over the sub-step of a linear ramp by d lasting |d| / accel, then held.
        vl = (wl + dl - 0.5 * dl * (abs(dl) / accel) / h) * mps
        vr = (wr + dr - 0.5 * dr * (abs(dr) / accel) / h) * mps
        nl, nr = wl + dl, wr + dr
        v = 0.5 * (vl + vr)
        dth = (vr - vl) / base * h
        s = v * h * _sinc_half(dth)
        mid = th + 0.5 * dth
        x += s * math.cos(mid)
        y += s * math.sin(mid)
        th += dth
        wl, wr = nl, nr
    return [x, y, th, wl, wr]


def make_plant(params: DriveParams | None = None, *, dt: float = 1.0 / 30.0, name: str = "plant") -> Any:
    """The drive as a discrete-time :class:`control.NonlinearIOSystem`.

    Parameters
    ----------
    params : DriveParams, optional
        Mechanics; the defaults when omitted.
    dt : float
        Frame period (s); the camera rate is 30 Hz by default.
    name : str
        System name inside an interconnection.

    Returns
    -------
    control.NonlinearIOSystem
        States :data:`PLANT_STATES`, inputs :data:`PLANT_INPUTS`, outputs equal to the states.
        Simulate with :func:`control.input_output_response` on a time grid of step ``dt``.
    """
    p = params if params is not None else DriveParams()
    if not dt > 0:
        raise ValueError(f"dt must be > 0, got {dt!r}")

    def update(t: float, x: npt.NDArray[np.float64], u: npt.NDArray[np.float64], _: Any) -> list[float]:
        return _advance(p, dt, x, float(u[0]), float(u[1]))

    def output(t: float, x: npt.NDArray[np.float64], u: npt.NDArray[np.float64], _: Any) -> Any:
        return x

    return ct.nlsys(
        update,
        output,
        dt=dt,
        states=list(PLANT_STATES),
        inputs=list(PLANT_INPUTS),
        outputs=list(PLANT_STATES),
        name=name,
    )
