"""Describing-function analysis of the yaw loop: does the crisp controller limit-cycle, and where?

**Linear part.**  Linearised about the ball straight ahead at distance ``D``, robot
turning in place: the turn command ``u = (left_rate - right_rate) / 2`` (turn right,
fraction of full scale) turns the robot at ``2 u v_max / b`` (``v_max`` rim speed at
rate 1, ``b`` wheel base), and a ball at bearing ``beta`` appears at
``x_offset_px ≈ -f beta (1 + c / D)`` (``f`` focal length, ``c`` the camera's distance
ahead of the axle), so with ``e = x_offset_px``

    de/dt = -K u,   K = f (1 + c / D) 2 v_max / b   [px/s per unit turn].

Between the measurement and the wheels sit the camera latency ``L`` frames and the
zero-order hold of one frame (mean delay ``dt / 2``): ``H(s) = K e^{-s tau0} / s`` with
``tau0 = L dt + dt / 2``, in negative feedback with the controller.

**Nonlinearity: relay, then rate limit.**  The controller maps ``e`` to wheel-rate
targets; each wheel's step rate then slews toward its target at no more than
``rho = a / r_max`` full scale per second (the firmware's acceleration ramp, ``a`` in
steps/s^2, :class:`fuzzytrack.sim.plant.DriveParams`).  The rate limiter's effect
depends on the amplitude *and* the frequency of ``e``, so the describing function of the
combined nonlinearity is ``N(A, w)``.  For ``e = A sin(theta)``, ``theta = w t``, the
targets are piecewise constant in ``theta`` between the angles where ``e`` crosses one of
the controller's thresholds (``theta_i = asin(e_i / A)`` and ``pi - theta_i``; the crisp
rule's one threshold is its ±70 px dead zone; any other controller is sampled as a
staircase, :class:`RateLimitedStaircase`); on each piece a wheel moves toward its
target ``T`` at slope ``s = rho / w`` per radian until it gets there, so the wheel rate is
piecewise linear and its Fourier integrals are closed-form:

    int_a^g y sin = y_a (cos a - cos g) + (y_g - y_a) (cos m sinc(h/2) - cos g)
    int_a^g y cos = y_a (sin g - sin a) + (y_g - y_a) (sin g - sin m sinc(h/2))

on a linear stretch from ``(a, y_a)`` to ``(g, y_g)`` (``h = g - a``, ``m = (a + g) / 2``,
``sinc(x) = sin x / x``), and ``T (cos g - cos b)``, ``T (sin b - sin g)`` on a held one.
The periodic steady state is half-wave symmetric for a mirror-symmetric controller
(``e -> -e`` swaps the wheels: ``(l, r)(theta + pi) = (r, l)(theta)``), so the wheel rates
at ``theta = 0`` are the fixed point of the half-period map "run ``[0, pi]``, swap the
wheels".  That map is non-expansive (each piece is ``y -> y + clip(T - y, ±s h)``, slope 0
or 1), so its fixed point is found by two plain iterations (exact once a wheel catches its
target) followed by Krasnosel'skii-Mann averaging (exact in one step while no wheel does).
Then

    N(A, w) = 2 / (pi A) int_0^pi u(theta) (sin theta + j cos theta) d theta.

Two closed forms check it (tests): without a ramp it is the dead-zone relay's
``4 M / (pi A) sqrt(1 - (delta / A)^2)`` (Gelb and Vander Velde 1968); when the wheels
never reach ``M`` the turn command is a triangle wave of peak ``s pi / 2`` that turns
around where ``e`` re-enters the dead zone (``theta = pi - theta_1``), so

    N(A, w) = 4 rho / (pi w A) e^{-j (pi/2 - theta_1)},   theta_1 = asin(delta / A),

independent of ``M``.  With ``H`` this balances (``N H = -1``) at ``theta_1 = w tau0``,
``A = 4 rho K / (pi w^2)``: the fully rate-limited cycle, 158 px at 1.46 Hz for the
default robot, whatever the turn rate as long as ``M > rho pi / (2 w)`` (0.67).

**Harmonic balance.**  :func:`harmonic_balance` solves ``1 + N(A, w) H(j w) = 0`` for
``(A, w)``: on a grid it finds the cells where both the real and the imaginary part
change sign and refines each with :func:`scipy.optimize.fsolve`.  A cycle is stable by
Loeb's criterion when ``dU/dA dV/dw - dU/dw dV/dA > 0`` (``U + jV = 1 + N H``; Gelb and
Vander Velde ch. 4), which for a frequency-independent ``N`` reduces to "the larger of a
dead-zone relay's two amplitudes" (tested).  The older model lumped the ramp into the
dead time (``tau = tau0 + M r_max / (2 a)``, :func:`predict_limit_cycle` with python-control's
:func:`control.describing_function_response`); it predicts one cycle growing with ``M``.

**Simulation.**  The same controller (drive part removed, :class:`YawOnly`) in the
closed-loop simulator with the ramp plant, a noise-free camera and a static ball, from
several starting bearings (the loop has several attractors); the steady-state window is
labelled ``lost`` when the ball was out of view in any of its frames (the crisp rule then
spins searching), ``limit cycle`` when the turn command keeps switching, else ``settles``.

A second loop, *driving*, is the whole controller heading for a far ball: the crisp rule
then switches between ``F`` and ``L``/``R``, one wheel's target jumps by 1.1 of full scale
and the other by 0.3, each wheel slewing on its own (:func:`simulate_drive` checks it).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import control as ct
import numpy as np
import numpy.typing as npt

from fuzzy.controller import Controller, ControllerKind
from fuzzy.crisp import CrispController
from fuzzy.decision import CommandRates, Decision, DecisionArray
from fuzzytrack.sim.run import SimConfig, SimRun, simulate
from fuzzytrack.sim.scenarios import Scenario

__all__ = [
    "SIM_LABELS",
    "CameraMap",
    "DeadZoneRelay",
    "LimitCycleAnalysis",
    "LimitCyclePrediction",
    "PredictedCycle",
    "RateLimitedStaircase",
    "SimulatedOscillation",
    "SweepPoint",
    "YawLoopModel",
    "YawOnly",
    "analyse_yaw_loop",
    "harmonic_balance",
    "predict_limit_cycle",
    "ramp_slew_per_s",
    "simulate_drive",
    "simulate_yaw",
    "tabulated_turn_nonlinearity",
    "turn_nonlinearity",
    "yaw_loop_model",
]

#: How a simulated steady-state window is labelled (see :class:`SimulatedOscillation`).
SIM_LABELS: tuple[str, ...] = ("settles", "limit cycle", "lost")

#: Largest relative amplitude error of a prediction the report counts as a match (issue 15's target).
MATCH_TOLERANCE = 0.25


@dataclass(frozen=True, slots=True)
class YawLoopModel:
    """``H(s) = gain e^{-s delay} / s`` (see the module notes); ``gain`` in px/s per unit turn."""

    gain_px_per_s: float
    delay_s: float
    pade_order: int = 8

    def transfer_function(self) -> Any:
        """``H`` as a :class:`control.TransferFunction` (delay by a Padé approximant)."""
        num, den = ct.pade(self.delay_s, self.pade_order)
        return ct.tf([self.gain_px_per_s], [1.0, 0.0]) * ct.tf(num, den)

    def frequency_response(self, omega_rad_s: npt.ArrayLike) -> npt.NDArray[np.complex128]:
        """``H(j w)`` exactly (no Padé approximant), any array shape of ``omega_rad_s``."""
        w = np.asarray(omega_rad_s, dtype=float)
        return np.asarray(self.gain_px_per_s * np.exp(-1j * w * self.delay_s) / (1j * w))


def yaw_loop_model(
    config: SimConfig, *, turn_rate: float, distance_m: float = 2.0, ramp_change: float | None = None
) -> YawLoopModel:
    """The linear part of the yaw loop for the simulator's robot and camera and a turn rate ``M``.

    ``ramp_change`` is the change of one wheel's rate (fraction of full scale) whose ramp
    is lumped into the dead time as half its duration ``ramp_change * r_max / a``: the
    older dead-time model, whose default is ``M`` (turning in place from rest).  Pass 0
    when the ramp is modelled as what it is, a rate limit in the nonlinearity
    (:class:`RateLimitedStaircase`): the delay is then the latency and the hold only.
    """
    d, c = config.drive, config.camera
    gain = c.focal_px * (1.0 + c.forward_m / distance_m) * 2.0 * d.max_speed_mps / d.wheel_base_m
    change = abs(turn_rate) if ramp_change is None else abs(ramp_change)
    ramp = change * d.max_step_rate_sps / d.accel_sps2 if math.isfinite(d.accel_sps2) else 0.0
    delay = c.latency_frames * config.dt_s + config.dt_s / 2.0 + ramp / 2.0
    return YawLoopModel(gain_px_per_s=gain, delay_s=delay)


def ramp_slew_per_s(config: SimConfig) -> float:
    """The acceleration ramp as a rate limit ``rho = a / r_max`` (full scale per second; inf: no ramp)."""
    d = config.drive
    return d.accel_sps2 / d.max_step_rate_sps if math.isfinite(d.accel_sps2) else math.inf


@dataclass(frozen=True)
class CameraMap:
    """The simulator's camera between the linear model's x-offset coordinate and the image.

    The linear model measures the ball's image offset as ``kappa beta`` (``kappa = f (1 + c / D)``,
    px per radian of heading error, :func:`yaw_loop_model`); the simulator's camera
    (:func:`fuzzytrack.sim.camera.project_ball`: pinhole, 20 deg tilt, the ball's extent)
    puts it at ``x(beta)``, which grows faster than ``kappa beta`` off-centre.  A controller
    threshold at image offset ``e`` sits at ``kappa x^-1(e)`` in the model's coordinate, and a
    predicted amplitude ``A`` appears as ``x(A / kappa)`` (``inf`` where the ball is out of view).
    """

    kappa_px_per_rad: float
    bearings_rad: tuple[float, ...]
    image_px: tuple[float, ...]

    @classmethod
    def of(cls, config: SimConfig, *, distance_m: float) -> CameraMap:
        """Tabulate ``x(beta)`` for a static ball ``distance_m`` ahead while the robot turns in place."""
        from fuzzytrack.sim.camera import project_ball

        c = config.camera
        b = np.linspace(0.0, math.radians(c.hfov_deg), 4001)
        proj = project_ball(c, 0.0, 0.0, b, distance_m, 0.0)
        x = np.abs(np.asarray(proj.x_offset_px))
        ok = np.asarray(proj.found) & np.concatenate([[True], np.diff(x) > 0])
        n = int(np.argmin(ok)) if not ok.all() else ok.size
        return cls(c.focal_px * (1.0 + c.forward_m / distance_m), tuple(b[:n]), tuple(x[:n]))

    def to_image(self, linear_px: float) -> float:
        """Image offset (px) of the model's offset ``linear_px`` (``inf`` beyond the view)."""
        beta = abs(linear_px) / self.kappa_px_per_rad
        if beta > self.bearings_rad[-1]:
            return math.inf
        return math.copysign(float(np.interp(beta, self.bearings_rad, self.image_px)), linear_px)

    def to_linear(self, image_px: float) -> float:
        """The model's offset of an image offset (px; clamped to the view's edge)."""
        beta = float(np.interp(abs(image_px), self.image_px, self.bearings_rad))
        return math.copysign(self.kappa_px_per_rad * beta, image_px)


class DeadZoneRelay(ct.DescribingFunctionNonlinearity):  # type: ignore[misc, unused-ignore]
    """Relay of height ``M`` outside a dead zone ``|e| <= delta`` (the crisp L/F/R rule as a turn command).

    Parameters
    ----------
    height : float
        Turn command ``M`` outside the dead zone.
    delta : float
        Half-width of the dead zone (px).
    """

    def __init__(self, height: float, delta: float) -> None:
        super().__init__()
        self.height = float(height)
        self.delta = float(delta)

    def __call__(self, x: float) -> float:
        return 0.0 if abs(x) <= self.delta else math.copysign(self.height, x)

    def _isstatic(self) -> bool:
        return True

    def describing_function(self, A: float) -> complex:
        """``4 M / (pi A) sqrt(1 - (delta / A)^2)`` for ``A > delta``, else 0.

        Gelb and Vander Velde, *Multiple-Input Describing Functions*, 1968.
        """
        if A <= self.delta:
            return 0j
        return complex(4 * self.height / (math.pi * A) * math.sqrt(1 - (self.delta / A) ** 2))


@dataclass(frozen=True)
class RateLimitedStaircase:
    """Wheel-rate targets piecewise constant in the x-offset, each wheel then rate-limited.

    For ``e >= 0`` the targets are ``targets[0]`` below ``thresholds_px[0]``,
    ``targets[i]`` from ``thresholds_px[i - 1]``, and the last pair from the last
    threshold up; for ``e < 0`` the mirror image (the pair swapped).  Each wheel slews
    toward its target at ``slew_per_s`` full scale per second (``math.inf``: no ramp).
    :meth:`describing_function` is the module notes' ``N(A, w)`` of the turn command
    ``(left - right) / 2``.

    Parameters
    ----------
    thresholds_px : tuple of float
        Increasing x-offsets (px, > 0) where the targets change.
    targets : tuple of (float, float)
        ``(left_rate, right_rate)`` per band, one more than thresholds.
    slew_per_s : float
        Rate limit of each wheel (full scale per second).
    """

    thresholds_px: tuple[float, ...]
    targets: tuple[tuple[float, float], ...]
    slew_per_s: float

    def __post_init__(self) -> None:
        t = np.asarray(self.thresholds_px, dtype=float)
        if t.size == 0 or not (np.all(t > 0) and np.all(np.diff(t) > 0)):
            raise ValueError(f"RateLimitedStaircase.thresholds_px must be increasing and > 0, got {t}")
        if len(self.targets) != t.size + 1:
            raise ValueError(
                f"RateLimitedStaircase.targets must hold {t.size + 1} pairs (one per band), got "
                f"{len(self.targets)}"
            )
        if not self.slew_per_s > 0:
            raise ValueError(f"RateLimitedStaircase.slew_per_s must be > 0, got {self.slew_per_s!r}")

    @classmethod
    def from_controller(
        cls,
        controller: Controller,
        *,
        slew_per_s: float,
        box_size_px: float = 60.0,
        thresholds_px: Sequence[float] | None = None,
        step_px: float = 8.0,
        frame_width: int = 640,
    ) -> RateLimitedStaircase:
        """A controller's wheel targets at a fixed box size as a staircase in ``e``.

        With ``thresholds_px`` (a crisp rule's exact switching points, e.g. its dead zone)
        each band's targets are the decision at the band's middle; otherwise the decision is
        sampled every ``step_px`` from 0 to the frame's edge, each sample holding half a step
        either side.  Wrap the controller in :class:`YawOnly` for the turn-in-place loop.
        """
        half = frame_width / 2.0
        if thresholds_px is not None:
            edges = np.asarray(sorted(float(v) for v in thresholds_px), dtype=float)
            bounds = np.concatenate([[0.0], edges, [max(half, edges[-1] + 1.0)]])
            xs = 0.5 * (bounds[:-1] + bounds[1:])
        else:
            xs = np.arange(0.0, half + step_px / 2, step_px)
            edges = 0.5 * (xs[:-1] + xs[1:])
        d = controller.decide_array(xs, np.full(xs.shape, box_size_px), True)
        pairs = tuple(
            (float(a), float(b))
            for a, b in zip(np.asarray(d.left_rate), np.asarray(d.right_rate), strict=True)
        )
        return cls(tuple(float(v) for v in edges), pairs, float(slew_per_s))

    def in_coordinate(self, convert: Callable[[float], float]) -> RateLimitedStaircase:
        """The same staircase with each threshold mapped by ``convert`` (e.g. :meth:`CameraMap.to_linear`)."""
        return replace(self, thresholds_px=tuple(convert(t) for t in self.thresholds_px))

    def targets_at(
        self, x_offset_px: npt.ArrayLike
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """The static part: ``(left_rate, right_rate)`` targets at each x-offset (any shape)."""
        e = np.asarray(x_offset_px, dtype=float)
        band = np.searchsorted(np.asarray(self.thresholds_px), np.abs(e), side="right")
        pairs = np.asarray(self.targets, dtype=float)[band]
        left, right = pairs[..., 0], pairs[..., 1]
        return np.where(e >= 0, left, right), np.where(e >= 0, right, left)

    def describing_function(
        self, amplitude_px: npt.ArrayLike, omega_rad_s: npt.ArrayLike
    ) -> npt.NDArray[np.complex128]:
        """``N(A, w)`` of the turn command for input ``A sin(w t)`` (broadcast shapes; 0 for ``A = 0``)."""
        a, w = np.broadcast_arrays(
            np.asarray(amplitude_px, dtype=float), np.asarray(omega_rad_s, dtype=float)
        )
        shape = a.shape
        a, w = a.ravel(), w.ravel()
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(w)) and np.all(a >= 0) and np.all(w > 0)):
            raise ValueError("describing_function needs finite amplitudes >= 0 and frequencies > 0")
        # Radians of theta the wheel needs per unit of rate: w / rho (0: no ramp).
        tau = w / self.slew_per_s if math.isfinite(self.slew_per_s) else np.zeros_like(w)
        k = len(self.thresholds_px)
        with np.errstate(divide="ignore"):
            ratio = np.asarray(self.thresholds_px)[None, :] / a[:, None]
        up = np.arcsin(np.minimum(ratio, 1.0))  # (B, k), pi/2 where e never gets there
        half = np.concatenate([np.zeros((a.size, 1)), up, np.pi - up[:, ::-1]], axis=1)
        edges = np.concatenate([half, np.pi + half, np.full((a.size, 1), 2 * np.pi)], axis=1)
        bands = [*range(k + 1), *range(k - 1, -1, -1)]  # bands visited over [0, pi]; again over [pi, 2 pi]
        table = np.asarray(self.targets, dtype=float)
        pairs = np.concatenate([table[bands], table[bands][:, ::-1]])  # (4k + 2, 2): e < 0 swaps the wheels
        y0 = _periodic_state(edges, pairs, tau)
        s, c = _period_integrals(edges, pairs, tau, y0)
        turn = 0.5 * ((s[:, 0] - s[:, 1]) + 1j * (c[:, 0] - c[:, 1]))
        with np.errstate(divide="ignore", invalid="ignore"):
            n = np.where(a > 0, turn / (math.pi * a), 0.0)
        return np.asarray(n.reshape(shape))


def _slew(
    y: npt.NDArray[np.float64],
    target: npt.NDArray[np.float64],
    length: npt.NDArray[np.float64],
    tau: npt.NDArray[np.float64],
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """One piece: the wheel moves from ``y`` toward ``target`` for ``length`` rad at ``1 / tau`` per rad.

    Returns the length of the moving stretch and the value at its end, which the wheel
    holds to the piece's end (both ``(B, 2)``).  ``tau = 0`` (no ramp) jumps.
    """
    d = target - y
    ad = np.abs(d)
    t = tau[:, None]
    moving = np.minimum(length, ad * t)
    # 1 / tau capped: a piece of zero length moves nothing even without a ramp.
    slope = 1.0 / np.maximum(t, 1e-12)
    return moving, y + np.sign(d) * np.minimum(ad, length * slope)


def _period_map(
    edges: npt.NDArray[np.float64],
    pairs: npt.NDArray[np.float64],
    tau: npt.NDArray[np.float64],
    y0: npt.NDArray[np.float64],
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.bool_]]:
    """Wheel rates at ``theta = 2 pi`` from ``y0`` at 0, and whether each wheel caught a target on the way."""
    y = y0
    caught = np.zeros(y0.shape, dtype=bool)
    for i in range(pairs.shape[0]):
        length = (edges[:, i + 1] - edges[:, i])[:, None]
        moving, y = _slew(y, np.broadcast_to(pairs[i], y.shape), length, tau)
        caught |= moving < length
    return y, caught


def _periodic_state(
    edges: npt.NDArray[np.float64],
    pairs: npt.NDArray[np.float64],
    tau: npt.NDArray[np.float64],
    *,
    tol: float = 1e-11,
) -> npt.NDArray[np.float64]:
    """Each wheel's rate at ``theta = 0`` in the periodic steady state.

    The period map ``P`` of one wheel is non-decreasing with slope 0 or 1 (each piece is
    ``y -> y + clip(T - y, ±h / tau)``), so ``P(y) - y`` is non-increasing and its zeros form
    an interval inside the targets' range: one point when the wheel catches a target
    during the period (``P`` is then locally constant, and a few plain periods find it);
    a whole interval when it never does (a triangle wave free to shift).  What the plain
    periods leave open is bisected for both ends of the interval, and its middle taken,
    which for a mirror-symmetric controller is the half-wave-symmetric steady state.
    """
    lo0, hi0 = pairs.min(axis=0), pairs.max(axis=0)
    y = np.broadcast_to(0.5 * (lo0 + hi0), (tau.size, 2)).copy()
    for _ in range(3):
        y, _ = _period_map(edges, pairs, tau, y)
    z, caught = _period_map(edges, pairs, tau, y)
    open_ = np.nonzero(~np.all(caught & (np.abs(z - y) < tol), axis=1))[0]
    if open_.size == 0:
        return y
    b = open_.size
    e2 = np.concatenate([edges[open_], edges[open_]])
    t2 = np.concatenate([tau[open_], tau[open_]])
    lo = np.broadcast_to(lo0, (2 * b, 2)).copy()
    hi = np.broadcast_to(hi0, (2 * b, 2)).copy()
    # Rows [:b] find the lower end (where P(y) - y stops being > 0), rows [b:] the upper end.
    lower = np.concatenate([np.ones((b, 2)), np.zeros((b, 2))]).astype(bool)
    for _ in range(max(1, math.ceil(math.log2(max(float(np.max(hi0 - lo0)), tol) / tol)))):
        mid = 0.5 * (lo + hi)
        gap = _period_map(e2, pairs, t2, mid)[0] - mid
        below = np.where(lower, gap > tol, gap >= -tol)
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
    ends = 0.5 * (lo + hi)
    y[open_] = 0.5 * (ends[:b] + ends[b:])
    return y


def _period_integrals(
    edges: npt.NDArray[np.float64],
    pairs: npt.NDArray[np.float64],
    tau: npt.NDArray[np.float64],
    y0: npt.NDArray[np.float64],
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """``int_0^2pi y sin`` and ``int_0^2pi y cos`` of each wheel's rate (closed form per piece)."""
    y = y0
    s_int = np.zeros_like(y0)
    c_int = np.zeros_like(y0)
    for i in range(pairs.shape[0]):
        a = edges[:, i][:, None]
        b = edges[:, i + 1][:, None]
        moving, yg = _slew(y, np.broadcast_to(pairs[i], y.shape), b - a, tau)
        g = a + moving
        m = 0.5 * (a + g)
        sinc = np.sinc(moving / (2.0 * math.pi))  # sin(h/2) / (h/2)
        s_int += y * (np.cos(a) - np.cos(g)) + (yg - y) * (np.cos(m) * sinc - np.cos(g))
        c_int += y * (np.sin(g) - np.sin(a)) + (yg - y) * (np.sin(g) - np.sin(m) * sinc)
        s_int += yg * (np.cos(g) - np.cos(b))
        c_int += yg * (np.sin(b) - np.sin(g))
        y = yg
    return s_int, c_int


def tabulated_turn_nonlinearity(
    controller: Controller, *, box_size_px: float = 60.0, frame_width: int = 640, step_px: float = 0.5
) -> Callable[[float], float]:
    """:func:`turn_nonlinearity` sampled once every ``step_px`` by ``decide_array`` and interpolated.

    The numerical describing function evaluates ``F`` thousands of times; a rule base's
    surface is smooth, so linear interpolation on a half-pixel grid changes nothing
    visible and costs one vectorised call.
    """
    half = frame_width / 2.0
    xs = np.arange(-half, half + step_px / 2, step_px)
    d = controller.decide_array(xs, np.full(xs.shape, box_size_px), True)
    ys = 0.5 * (np.asarray(d.left_rate) - np.asarray(d.right_rate))

    def f(x: float) -> float:
        return float(np.interp(x, xs, ys))

    return f


def turn_nonlinearity(
    controller: Controller, *, box_size_px: float = 60.0, frame_width: int = 640
) -> Callable[[float], float]:
    """``F(e)``: the turn-right command ``(left_rate - right_rate) / 2`` at x-offset ``e``, box fixed."""
    half = frame_width / 2.0

    def f(x: float) -> float:
        d = controller.decide(min(half, max(-half, float(x))), box_size_px, True)
        return 0.5 * (d.left_rate - d.right_rate)

    return f


@dataclass(frozen=True, slots=True)
class PredictedCycle:
    """One solution of the harmonic balance (amplitude px, frequency Hz; ``stable`` by Loeb's criterion)."""

    amplitude_px: float
    frequency_hz: float
    stable: bool


@dataclass(frozen=True, slots=True)
class LimitCyclePrediction:
    """Describing-function prediction for one controller (amplitude in px, frequency in Hz; NaN if none).

    ``amplitude_px``/``frequency_hz`` are the largest stable cycle's; ``intersections`` the
    solutions' ``(A, w)`` (px in the linear model's coordinate, rad/s); ``cycles`` every
    solution found (:func:`harmonic_balance`; the dead-time model's :func:`predict_limit_cycle`
    reports its intersections there, the larger one stable).  ``gain_margin`` is ``1 / max_A
    |N(A, w180) H(j w180)|`` along the phase crossover ``w180(A)``: the factor by which the
    nonlinearity could be scaled up before a cycle appears (below 1: one is predicted).
    """

    controller: str
    turn_rate: float
    limit_cycle: bool
    amplitude_px: float
    frequency_hz: float
    intersections: tuple[tuple[float, float], ...]
    delay_s: float
    gain_px_per_s: float
    gain_margin: float = math.nan
    cycles: tuple[PredictedCycle, ...] = ()

    def nearest(self, amplitude_px: float) -> PredictedCycle | None:
        """The predicted cycle closest in amplitude (by ratio) to a simulated one, or None."""
        if not self.cycles or not amplitude_px > 0:
            return None
        return min(self.cycles, key=lambda c: abs(math.log(c.amplitude_px / amplitude_px)))


@dataclass(frozen=True, slots=True)
class SimulatedOscillation:
    """The simulation's steady-state window.

    ``label`` is ``"lost"`` when the ball was out of view in any frame of the window,
    ``"limit cycle"`` when the turn command keeps switching (at least 4 sign changes),
    else ``"settles"``.  ``amplitude_px`` is half the peak-to-peak true x-offset,
    ``fundamental_px`` the amplitude of its first harmonic (what a describing function
    predicts: a relay loop's x-offset is close to a triangle wave, whose peak is
    ``pi^2 / 8 = 1.23`` times its fundamental), ``frequency_hz`` from the upward crossings
    of its mean; all 0 unless it is a limit cycle.
    """

    controller: str
    turn_rate: float
    label: str
    amplitude_px: float
    frequency_hz: float
    switches: int
    bearing_deg: float = math.nan
    fundamental_px: float = 0.0

    @property
    def oscillates(self) -> bool:
        """True for a limit cycle."""
        return self.label == "limit cycle"

    def describe(self) -> str:
        """``±peak px (fundamental F) at f Hz``, or the label."""
        if not self.oscillates:
            return self.label
        fund = f"(fundamental {self.fundamental_px:.0f})"
        return f"±{self.amplitude_px:.0f} px {fund} at {self.frequency_hz:.2f} Hz"


class YawOnly:
    """Wrap a controller so that only its turning part drives the wheels: ``(l, r) -> (l - r, r - l) / 2``."""

    def __init__(self, inner: Controller) -> None:
        self.inner = inner

    @property
    def name(self) -> str:
        """The wrapped controller's name."""
        return str(self.inner.name)

    @property
    def kind(self) -> ControllerKind:
        """The wrapped controller's kind."""
        return self.inner.kind

    def decide(self, x_offset_px: float, box_size_px: float, found: bool) -> Decision:
        """The inner decision with its drive part removed."""
        d = self.inner.decide(x_offset_px, box_size_px, found)
        t = 0.5 * (d.left_rate - d.right_rate)
        return Decision(d.command, t, -t)

    def decide_array(
        self, x_offset_px: npt.ArrayLike, box_size_px: npt.ArrayLike, found: npt.ArrayLike = True
    ) -> DecisionArray:
        """Vectorised :meth:`decide`."""
        d = self.inner.decide_array(x_offset_px, box_size_px, found)
        t = 0.5 * (d.left_rate - d.right_rate)
        return DecisionArray(d.command, t, -t)


def predict_limit_cycle(
    nonlinearity: Callable[[float], float],
    model: YawLoopModel,
    *,
    name: str,
    turn_rate: float,
    amplitudes_px: npt.ArrayLike | None = None,
) -> LimitCyclePrediction:
    """A static nonlinearity's cycles: ``H(jw)`` against ``-1/N(A)`` (python-control).

    :func:`control.describing_function_response` finds the intersections.

    The dead-time model (a frequency-independent ``N``); the larger intersection is the
    stable one, as for a dead-zone relay.
    """
    amps = np.asarray(
        amplitudes_px if amplitudes_px is not None else np.geomspace(71.0, 2000.0, 80), dtype=float
    )
    omega = np.logspace(-1, 2.5, 500)
    with warnings.catch_warnings():
        # python-control warns when its optimiser cannot refine an intersection; the coarse
        # estimate is kept, which is what we report.
        warnings.simplefilter("ignore")
        resp = ct.describing_function_response(model.transfer_function(), nonlinearity, amps, omega=omega)
    inter = tuple(sorted((float(a), float(w)) for a, w in resp.intersections if a > 0 and w > 0))
    margin = _gain_margin(model, np.asarray(resp.N_vals), omega)
    if inter:
        a, w = inter[-1]
        cycles = tuple(PredictedCycle(x, v / (2 * math.pi), x == a) for x, v in inter)
        return LimitCyclePrediction(
            name,
            turn_rate,
            True,
            a,
            w / (2 * math.pi),
            inter,
            model.delay_s,
            model.gain_px_per_s,
            margin,
            cycles,
        )
    return LimitCyclePrediction(
        name, turn_rate, False, math.nan, math.nan, (), model.delay_s, model.gain_px_per_s, margin
    )


def _gain_margin(
    model: YawLoopModel, minus_inv_n: npt.NDArray[np.complex128], omega: npt.NDArray[np.float64]
) -> float:
    """``1 / (max_A |N(A)| |H(j w180)|)`` from the ``-1/N`` values python-control returns."""
    resp = np.asarray(model.transfer_function()(1j * omega))
    phase = np.unwrap(np.angle(resp))
    below = np.nonzero(phase <= -np.pi)[0]
    finite = np.isfinite(minus_inv_n) & (minus_inv_n != 0)
    if below.size == 0 or not finite.any():
        return math.inf
    n_max = float(np.max(np.abs(1.0 / minus_inv_n[finite])))
    return 1.0 / (n_max * float(abs(resp[below[0]])))


def harmonic_balance(
    nonlinearity: RateLimitedStaircase,
    model: YawLoopModel,
    *,
    name: str,
    turn_rate: float,
    amplitudes_px: npt.ArrayLike | None = None,
    omegas_rad_s: npt.ArrayLike | None = None,
    camera: CameraMap | None = None,
) -> LimitCyclePrediction:
    """Solve ``1 + N(A, w) H(j w) = 0`` for the limit cycles of a rate-limited nonlinearity.

    Parameters
    ----------
    nonlinearity : RateLimitedStaircase
        The controller's targets and the ramp.
    model : YawLoopModel
        The linear part; its delay should not include the ramp (``ramp_change=0``).
    name, turn_rate : str, float
        Labels of the result.
    amplitudes_px, omegas_rad_s : array_like, optional
        Search grid (default: 100 amplitudes from the first threshold to 1000 px, 120
        frequencies from 0.3 to 60 rad/s, both geometric, in the model's coordinate; half as
        many each way for a staircase of more than 4 steps, whose cost grows with the steps).
    camera : CameraMap, optional
        The thresholds are image offsets: solve in the model's coordinate (thresholds by
        :meth:`CameraMap.to_linear`) and report amplitudes in the image (:meth:`CameraMap.to_image`).

    Returns
    -------
    LimitCyclePrediction
        Every solution in ``cycles`` (Loeb's criterion for stability, module notes).
    """
    from scipy.optimize import fsolve

    if camera is not None:
        nonlinearity = nonlinearity.in_coordinate(camera.to_linear)
    lo = nonlinearity.thresholds_px[0] * (1.0 + 1e-6)
    amps = np.asarray(
        amplitudes_px if amplitudes_px is not None else np.geomspace(lo, 1000.0, 100), dtype=float
    )
    omegas = np.asarray(
        omegas_rad_s if omegas_rad_s is not None else np.geomspace(0.3, 60.0, 120), dtype=float
    )
    h = model.frequency_response(omegas)[None, :]
    loop = nonlinearity.describing_function(amps[:, None], omegas[None, :]) * h
    f = 1.0 + loop

    def residual(x: npt.NDArray[np.float64]) -> list[float]:
        if not np.all(np.abs(x) < 50.0):  # fsolve wandered off: far from any root
            return [1e6, 1e6]
        a, w = math.exp(x[0]), math.exp(x[1])
        v = complex(nonlinearity.describing_function(a, w) * model.frequency_response(w)) + 1.0
        return [v.real, v.imag]

    def changes(z: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
        corners = np.stack([z[:-1, :-1], z[1:, :-1], z[:-1, 1:], z[1:, 1:]])
        return np.asarray((corners.min(axis=0) <= 0) & (corners.max(axis=0) >= 0))

    from scipy.ndimage import label

    found: list[tuple[float, float]] = []
    # One start per connected patch of candidate cells: its cell with the smallest |1 + N H|.
    patches, n_patches = label(changes(f.real) & changes(f.imag))
    size = np.abs(f[:-1, :-1])
    for p in range(1, n_patches + 1):
        cells = np.argwhere(patches == p)
        i, j = cells[int(np.argmin(size[cells[:, 0], cells[:, 1]]))]
        x0 = [0.5 * math.log(amps[i] * amps[i + 1]), 0.5 * math.log(omegas[j] * omegas[j + 1])]
        x, _, ok, _ = fsolve(residual, x0, full_output=True, xtol=1e-10)
        a, w = math.exp(x[0]), math.exp(x[1])
        if ok != 1 or not (amps[0] <= a <= amps[-1] and omegas[0] <= w <= omegas[-1]):
            continue
        if max(abs(v) for v in residual(x)) > 1e-6:
            continue
        if not any(abs(a / a2 - 1) < 1e-3 and abs(w / w2 - 1) < 1e-3 for a2, w2 in found):
            found.append((a, w))
    image = camera.to_image if camera is not None else float
    cycles = tuple(
        PredictedCycle(image(a), w / (2 * math.pi), _loeb_stable(residual, a, w)) for a, w in sorted(found)
    )
    stable = [c for c in cycles if c.stable]
    margin = _phase_crossover_margin(loop)
    inter = tuple(sorted(found))  # (A, w) in the model's coordinate, rad/s
    if stable:
        best = stable[-1]
        return LimitCyclePrediction(
            name,
            turn_rate,
            True,
            best.amplitude_px,
            best.frequency_hz,
            inter,
            model.delay_s,
            model.gain_px_per_s,
            margin,
            cycles,
        )
    return LimitCyclePrediction(
        name, turn_rate, False, math.nan, math.nan, inter, model.delay_s, model.gain_px_per_s, margin, cycles
    )


def _loeb_stable(residual: Callable[[npt.NDArray[np.float64]], list[float]], a: float, w: float) -> bool:
    """Loeb's criterion ``U_A V_w - U_w V_A > 0`` by central differences (in log A, log w: same sign)."""
    x = np.array([math.log(a), math.log(w)])
    step = 1e-5
    du = [np.subtract(residual(x + step * e), residual(x - step * e)) / (2 * step) for e in np.eye(2)]
    (u_a, v_a), (u_w, v_w) = du
    return bool(u_a * v_w - u_w * v_a > 0)


def _phase_crossover_margin(loop: npt.NDArray[np.complex128]) -> float:
    """``1 / max_A |N H|`` at each amplitude's first phase crossover (Im from - to + with Re < 0)."""
    best = 0.0
    for row in loop:
        im, re = row.imag, row.real
        idx = np.nonzero((im[:-1] < 0) & (im[1:] >= 0) & (re[:-1] < 0))[0]
        if idx.size:
            j = int(idx[0])
            t = im[j] / (im[j] - im[j + 1])
            best = max(best, -float(re[j] + t * (re[j + 1] - re[j])))
    return 1.0 / best if best > 0 else math.inf


def _static_ball_run(
    controller: Controller,
    *,
    config: SimConfig,
    name: str,
    description: str,
    distance_m: float,
    bearing_deg: float,
    duration_s: float,
) -> SimRun:
    """A closed-loop run with a noise-free camera toward a static ball at ``distance_m``, ``bearing_deg``."""
    cam = replace(config.camera, noise_x_px=0.0, noise_box_px=0.0, dropout_prob=0.0)
    b = math.radians(bearing_deg)
    sc = Scenario(
        name=name,
        description=description,
        duration_s=duration_s,
        seed=0,
        ball={"type": "static", "x_m": distance_m * math.cos(b), "y_m": distance_m * math.sin(b)},
    )
    return simulate(sc, controller, config=replace(config, camera=cam, dropout=None))


def simulate_yaw(
    controller: Controller,
    *,
    config: SimConfig,
    turn_rate: float,
    distance_m: float = 2.0,
    bearing_deg: float = -15.0,
    duration_s: float = 8.0,
    window_s: float = 4.0,
) -> SimulatedOscillation:
    """Simulate the yaw loop (noise-free camera, static ball) and label its last ``window_s`` seconds."""
    run = _static_ball_run(
        YawOnly(controller),
        config=config,
        name="yaw_loop",
        description="static ball for the describing-function check",
        distance_m=distance_m,
        bearing_deg=bearing_deg,
        duration_s=duration_s,
    )
    win = run.t_s >= run.t_s[-1] - window_s
    return _oscillation(run, win, str(controller.name), turn_rate, bearing_deg)


def simulate_drive(
    controller: Controller,
    *,
    config: SimConfig,
    turn_rate: float,
    distance_m: float = 3.0,
    bearing_deg: float = -15.0,
    window: tuple[float, float] = (2.0, 6.0),
) -> SimulatedOscillation:
    """The whole controller (turning and driving) toward a far static ball; oscillation in ``window`` (s).

    The ball starts 3 m away, so the robot is still far from it (box < 30 px) during
    the window: the forward band and the turns are exercised, the stop band is not.
    """
    run = _drive_run(controller, config=config, distance_m=distance_m, bearing_deg=bearing_deg, window=window)
    win = (run.t_s >= window[0]) & (run.t_s < window[1])
    return _oscillation(run, win, str(controller.name), turn_rate, bearing_deg)


def _drive_run(
    controller: Controller,
    *,
    config: SimConfig,
    distance_m: float,
    bearing_deg: float,
    window: tuple[float, float],
) -> SimRun:
    return _static_ball_run(
        controller,
        config=config,
        name="drive_loop",
        description="far static ball for the describing-function check",
        distance_m=distance_m,
        bearing_deg=bearing_deg,
        duration_s=window[1] + config.dt_s,
    )


def _oscillation(
    run: SimRun, win: npt.NDArray[np.bool_], name: str, turn_rate: float, bearing_deg: float
) -> SimulatedOscillation:
    turn = 0.5 * (run.left_rate[win] - run.right_rate[win])
    sign = np.sign(np.where(np.abs(turn) > 0.02, turn, 0.0))
    switches = int(np.count_nonzero(np.diff(sign)))
    if not bool(np.all(run.true_found[win])):
        return SimulatedOscillation(name, turn_rate, "lost", 0.0, 0.0, switches, bearing_deg)
    if switches < 4:
        return SimulatedOscillation(name, turn_rate, "settles", 0.0, 0.0, switches, bearing_deg)
    x = run.true_x_offset_px[win]
    t = run.t_s[win]
    centred = x - x.mean()
    # Upward crossings of the mean, interpolated between frames: the period is their spacing.
    k = np.nonzero((centred[:-1] < 0) & (centred[1:] >= 0))[0]
    ups = t[k] + (t[k + 1] - t[k]) * (-centred[k] / (centred[k + 1] - centred[k]))
    freq = (ups.size - 1) / float(ups[-1] - ups[0]) if ups.size >= 2 else 0.0
    fundamental = 0.0
    if freq > 0:
        # First harmonic over the whole periods between the first and the last upward crossing:
        # what a describing function predicts (the peak also holds the higher harmonics).
        whole = (t >= ups[0]) & (t < ups[-1])
        phase = np.exp(-2j * math.pi * freq * t[whole])
        fundamental = float(2 * abs(np.sum(centred[whole] * phase)) / np.count_nonzero(whole))
    return SimulatedOscillation(
        name,
        turn_rate,
        "limit cycle",
        float((x.max() - x.min()) / 2),
        freq,
        switches,
        bearing_deg,
        fundamental,
    )


@dataclass(frozen=True)
class SweepPoint:
    """One crisp turn rate ``M``: the rate-limit prediction, the dead-time model's, and simulations.

    ``simulations`` holds one yaw-loop run per starting bearing (the loop has several
    attractors, so which cycle a run reaches depends on where it starts).
    """

    turn_rate: float
    prediction: LimitCyclePrediction
    dead_time: LimitCyclePrediction
    simulations: tuple[SimulatedOscillation, ...]

    def errors(self) -> list[tuple[SimulatedOscillation, PredictedCycle | None, float]]:
        """Each simulated limit cycle, the nearest predicted cycle, the amplitude error (NaN: none)."""
        out = []
        for s in self.simulations:
            if s.oscillates:
                c = self.prediction.nearest(s.fundamental_px)
                err = (c.amplitude_px - s.fundamental_px) / s.fundamental_px if c is not None else math.nan
                out.append((s, c, err))
        return out


def _describe_prediction(p: LimitCyclePrediction, *, all_cycles: bool = True) -> str:
    cycles = p.cycles if all_cycles else tuple(c for c in p.cycles if c.stable)
    if not cycles:
        return "none"
    parts = []
    for c in cycles:
        tag = "" if not all_cycles else (" stable" if c.stable else " unstable")
        if math.isfinite(c.amplitude_px):
            parts.append(f"±{c.amplitude_px:.0f} px at {c.frequency_hz:.2f} Hz{tag}")
        else:
            parts.append(f"beyond the frame (ball lost) at {c.frequency_hz:.2f} Hz{tag}")
    return "; ".join(parts)


def _percent(x: float) -> str:
    return "n/a" if not math.isfinite(x) else f"{100 * x:+.0f} %"


@dataclass
class LimitCycleAnalysis:
    """Predictions and simulations for the demo's controllers and a sweep of the crisp turn rate."""

    predictions: list[LimitCyclePrediction]
    simulations: list[SimulatedOscillation]
    points: list[SweepPoint]
    driving: list[tuple[LimitCyclePrediction, SimulatedOscillation]]
    distance_m: float
    box_size_px: float
    slew_per_s: float = math.nan
    dt_s: float = 1.0 / 30.0
    notes: list[str] = field(default_factory=list)

    @property
    def sweep(self) -> list[tuple[LimitCyclePrediction, SimulatedOscillation]]:
        """``(rate-limit prediction, simulation from the first starting bearing)`` per turn rate."""
        return [(p.prediction, p.simulations[0]) for p in self.points]

    def matched(self) -> tuple[int, int]:
        """Simulated limit cycles within :data:`MATCH_TOLERANCE` of the nearest prediction, of all."""
        errs = [e for p in self.points for _, _, e in p.errors()]
        return sum(math.isfinite(e) and abs(e) <= MATCH_TOLERANCE for e in errs), len(errs)

    def failures(self) -> list[str]:
        """Where the prediction misses a simulated cycle by more than the tolerance, and why (as measured)."""
        out = []
        for p in self.points:
            for s, c, e in p.errors():
                if math.isfinite(e) and abs(e) <= MATCH_TOLERANCE:
                    continue
                where = f"M = {p.turn_rate:g} from {abs(s.bearing_deg):g} deg: simulated {s.describe()}"
                if c is None:
                    out.append(
                        f"{where}, no cycle predicted: the largest loop gain along the phase crossover is "
                        f"{1 / p.prediction.gain_margin:.2f} < 1 (gain margin {p.prediction.gain_margin:.2f})"
                    )
                else:
                    out.append(f"{where}, nearest prediction ±{c.amplitude_px:.0f} px ({_percent(e)})")
        return out

    def markdown(self) -> str:
        """The report section."""
        lines = [
            "## Describing-function analysis of the yaw loop",
            "",
            "Linear part `H(s) = K e^(-s tau0) / s` for the simulated robot (camera latency and frame hold, "
            f"`tau0`), ball {self.distance_m:g} m ahead. Nonlinearity: the controller's wheel targets, then "
            "each "
            f"wheel rate-limited by the stepper ramp ({self.slew_per_s:.2f} full scale/s); its describing "
            "function `N(A, w)` in closed form on the rate-limited waveform and `1 + N H = 0` solved for "
            "amplitude and frequency (`fuzzytrack.analysis.describing`, module notes; stability by Loeb's "
            f"criterion); the fuzzy targets sampled at box {self.box_size_px:g} px. Simulation: yaw-only "
            "closed "
            "loop with the ramp plant, noise-free camera, static ball; the last 4 s labelled *lost* (ball "
            "out "
            "of view in some frame), *limit cycle* (the turn command keeps switching) or *settles*.",
            "",
            "| controller | turn rate M | K px/s | tau0 s | gain margin | predicted limit cycles | "
            "simulation |",
            "|---|---|---|---|---|---|---|",
        ]
        for p, s in zip(self.predictions, self.simulations, strict=True):
            lines.append(
                f"| {p.controller} | {p.turn_rate:.3g} | {p.gain_px_per_s:.0f} | {p.delay_s:.3f} "
                f"| {p.gain_margin:.2f} | {_describe_prediction(p)} | {s.describe()} |"
            )
        if self.points:
            starts = [abs(s.bearing_deg) for s in self.points[0].simulations]
            head = " | ".join(f"simulated from {b:g} deg" for b in starts)
            lines += [
                "",
                "Crisp turn rate swept (L/R wheel rates ±M). *Error*: amplitude of the nearest predicted "
                "cycle "
                "against each simulated limit cycle; *dead-time model*: the older prediction with the ramp "
                "lumped into the dead time (`tau0 + M r_max / 2a`), its error against the first simulation.",
                "",
                f"| M | predicted (rate limit) | gain margin | {head} | error | dead-time model | its error "
                "|",
                "|---|---|---|" + "---|" * len(starts) + "---|---|---|",
            ]
            for pt in self.points:
                sims = " | ".join(s.describe() for s in pt.simulations)
                errs = ", ".join(_percent(e) for _, _, e in pt.errors()) or "-"
                first = pt.simulations[0]
                dt_err = (
                    _percent((pt.dead_time.amplitude_px - first.fundamental_px) / first.fundamental_px)
                    if first.oscillates and pt.dead_time.limit_cycle
                    else "-"
                )
                lines.append(
                    f"| {pt.turn_rate:g} | {_describe_prediction(pt.prediction)} | "
                    f"{pt.prediction.gain_margin:.2f} "
                    f"| {sims} | {errs} | {_describe_prediction(pt.dead_time, all_cycles=False)} | {dt_err} |"
                )
            ok, n = self.matched()
            lines += [
                "",
                f"{ok} of {n} simulated limit cycles are within {100 * MATCH_TOLERANCE:.0f} % of the "
                "amplitude of "
                "the nearest predicted cycle.",
            ]
            fails = self.failures()
            if fails:
                lines += ["", "Where the prediction fails:", ""] + [f"- {f}" for f in fails]
            lines += self._stability_notes()
        if self.driving:
            lines += [
                "",
                "Driving toward a far ball (whole controller; ball 3 m ahead, 15 deg right; window 2..6 s). "
                "A crisp robot switches between F and L/R: each wheel's target jumps (by 1.1 and 0.3 of full "
                "scale with the default letters) and slews on its own; the describing function is that of "
                "the "
                "per-wheel rate-limited targets at the window's mean box size:",
                "",
                "| controller | tau0 s | gain margin | predicted limit cycles | simulation | error |",
                "|---|---|---|---|---|---|",
            ]
            for p, s in self.driving:
                c = p.nearest(s.fundamental_px) if s.oscillates else None
                err = (
                    _percent((c.amplitude_px - s.fundamental_px) / s.fundamental_px) if c is not None else "-"
                )
                lines.append(
                    f"| {p.controller} | {p.delay_s:.3f} | {p.gain_margin:.2f} | {_describe_prediction(p)} "
                    f"| {s.describe()} | {err} |"
                )
        lines += [
            "",
            "*Gain margin*: how many times larger the loop gain `|N H|` could be along the phase crossover "
            "before a cycle appears (below 1: one is predicted). A fuzzy turn surface with a margin well "
            "above "
            "1 has room for a steeper turn response.",
        ]
        lines += [f"- {n}" for n in self.notes]
        return "\n".join(lines)

    def _stability_notes(self) -> list[str]:
        """Say where a simulation sits on a cycle Loeb's criterion calls unstable (as measured)."""
        hits = sorted(
            {
                p.turn_rate
                for p in self.points
                for _, c, e in p.errors()
                if c is not None and not c.stable and abs(e) <= MATCH_TOLERANCE
            }
        )
        if not hits:
            return []
        return [
            "",
            "At M = " + ", ".join(f"{m:g}" for m in hits) + " a simulation stays on a cycle that Loeb's "
            "(continuous-time) criterion calls unstable: the fully rate-limited one, whose wheels never "
            f"reach M. The loop switches only at frames (every {1000 * self.dt_s:.0f} ms), which can lock "
            "that cycle's period to a whole number of frames; the describing function's stability verdict "
            "is for continuous time (README, describing functions: with a 120 Hz camera and the same dead "
            "time the simulation leaves this cycle for the stable one).",
        ]

    def plot(self, path: str | Path) -> Path:
        """Sweep plot: predicted cycles, dead-time model and simulations against the crisp turn rate.

        Amplitudes are first harmonics (what the describing function predicts); a run that
        settles sits at 0, a lost run and a cycle predicted beyond the frame at the top.
        """
        from matplotlib.figure import Figure

        out = Path(path)
        # A bare Figure, not pyplot: nothing is registered with the user's backend.
        fig = Figure(figsize=(11, 4.4))
        ax = fig.subplots(1, 2)
        top = 340.0  # where "beyond the frame" and "lost" are drawn
        markers = ("s", "^", "v", "D", "P")
        for a, attr in zip(ax, ("amplitude_px", "frequency_hz"), strict=True):
            amp = attr == "amplitude_px"
            for stable in (True, False):
                cyc = [
                    (pt.turn_rate, c)
                    for pt in self.points
                    for c in pt.prediction.cycles
                    if c.stable is stable
                ]
                seen = [(m, getattr(c, attr)) for m, c in cyc if math.isfinite(c.amplitude_px)]
                if seen:
                    a.plot(
                        *zip(*seen, strict=True),
                        "o",
                        color="tab:blue",
                        mfc="tab:blue" if stable else "none",
                        ms=8,
                        label=f"rate-limit DF, {'stable' if stable else 'unstable'}",
                    )
                beyond = [
                    (m, top if amp else c.frequency_hz) for m, c in cyc if not math.isfinite(c.amplitude_px)
                ]
                if beyond:
                    a.plot(
                        *zip(*beyond, strict=True), "^", color="tab:blue", ms=8, label="DF: beyond the frame"
                    )
            dt = [
                (pt.turn_rate, getattr(pt.dead_time, attr)) for pt in self.points if pt.dead_time.limit_cycle
            ]
            if dt:
                a.plot(*zip(*dt, strict=True), "--", color="0.5", label="dead-time model")
            for k in range(len(self.points[0].simulations) if self.points else 0):
                sims = [pt.simulations[k] for pt in self.points]
                b = abs(sims[0].bearing_deg)
                cyc_s = [
                    (s.turn_rate, s.fundamental_px if amp else s.frequency_hz) for s in sims if s.oscillates
                ]
                if cyc_s:
                    a.plot(
                        *zip(*cyc_s, strict=True),
                        markers[k % len(markers)],
                        color="tab:orange",
                        mfc="none",
                        ms=6 + 2 * k,
                        label=f"simulated from {b:g} deg",
                    )
                if amp:
                    for label, y, style, colour in (
                        ("lost", top, "x", "tab:red"),
                        ("settles", 0.0, ".", "0.4"),
                    ):
                        ms = [s.turn_rate for s in sims if s.label == label]
                        if ms:
                            a.plot(
                                ms,
                                [y] * len(ms),
                                style,
                                color=colour,
                                ms=7 + 2 * k,
                                label=f"{label} ({b:g} deg)",
                            )
            if amp:
                a.axhline(320, color="tab:red", lw=0.6, alpha=0.5)
                a.text(
                    0.01, 322, "frame edge", color="tab:red", fontsize=7, transform=a.get_yaxis_transform()
                )
            a.set_xlabel("crisp turn rate M")
            a.set_ylabel("x-offset amplitude, first harmonic (px)" if amp else "frequency (Hz)")
            a.grid(alpha=0.3)
        ax[0].legend(fontsize=7, loc="center left")
        fig.suptitle("Crisp yaw loop with the ramp as a rate limit: predicted limit cycles vs simulated")
        fig.subplots_adjust(left=0.07, right=0.98, bottom=0.12, top=0.9, wspace=0.22)
        from fuzzy.atomic import atomic_output

        with atomic_output(out) as tmp:
            fig.savefig(tmp, dpi=80)
        return out


def _turn_rate_of(controller: Controller, box_size_px: float) -> float:
    """Largest turn command of the controller over the x-offset range (the relay height for crisp)."""
    f = turn_nonlinearity(controller, box_size_px=box_size_px)
    return max(abs(f(x)) for x in np.linspace(-320, 320, 65))


def _staircase(
    controller: Controller, *, slew: float, box_size_px: float, yaw_only: bool
) -> RateLimitedStaircase:
    """The controller's targets as a staircase: the crisp rule by its exact dead zone, others sampled."""
    c: Controller = YawOnly(controller) if yaw_only else controller
    thresholds = (controller.centre_band_px,) if isinstance(controller, CrispController) else None
    return RateLimitedStaircase.from_controller(
        c, slew_per_s=slew, box_size_px=box_size_px, thresholds_px=thresholds
    )


def analyse_yaw_loop(
    controllers: Sequence[Controller],
    *,
    config: SimConfig | None = None,
    runs: Any = None,
    distance_m: float = 2.0,
    box_size_px: float = 60.0,
    sweep_turn_rates: Sequence[float] = (0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0),
    sweep_bearings_deg: Sequence[float] = (-15.0, -28.0),
) -> LimitCycleAnalysis:
    """Predict and simulate the yaw-loop limit cycles of each controller and of crisp at several turn rates.

    Parameters
    ----------
    controllers : sequence of Controller
        Analysed turning in place and driving.
    config : SimConfig, optional
        Robot, camera, ramp (the defaults when omitted).
    runs : any
        Unused (the demo passes its runs; kept for that call).
    distance_m, box_size_px : float
        Ball distance of the linear model, box size at which the targets are sampled.
    sweep_turn_rates : sequence of float
        Crisp turn rates ``M`` swept (L/R wheel rates ``±M``).
    sweep_bearings_deg : sequence of float
        Starting bearings of the sweep's simulations (the first is the reference run).
    """
    cfg = config if config is not None else SimConfig()
    if not sweep_bearings_deg:
        raise ValueError("analyse_yaw_loop: sweep_bearings_deg must name at least one starting bearing")
    slew = ramp_slew_per_s(cfg)
    model = yaw_loop_model(cfg, turn_rate=0.0, distance_m=distance_m, ramp_change=0.0)
    camera = CameraMap.of(cfg, distance_m=distance_m)
    preds, sims = [], []
    for c in controllers:
        m = _turn_rate_of(c, box_size_px)
        nl = _staircase(c, slew=slew, box_size_px=box_size_px, yaw_only=True)
        preds.append(harmonic_balance(nl, model, name=str(c.name), turn_rate=m, camera=camera))
        sims.append(simulate_yaw(c, config=cfg, turn_rate=m, distance_m=distance_m))
    points = []
    for m in sweep_turn_rates:
        crisp = CrispController(rates=CommandRates(L=(-m, m), R=(m, -m)))
        nl = _staircase(crisp, slew=slew, box_size_px=box_size_px, yaw_only=True)
        pred = harmonic_balance(nl, model, name="crisp", turn_rate=m, camera=camera)
        lumped = predict_limit_cycle(
            DeadZoneRelay(m, crisp.centre_band_px),
            yaw_loop_model(cfg, turn_rate=m, distance_m=distance_m),
            name="crisp",
            turn_rate=m,
        )
        runs_m = tuple(
            simulate_yaw(
                crisp, config=cfg, turn_rate=m, distance_m=distance_m, bearing_deg=b, duration_s=10.0
            )
            for b in sweep_bearings_deg
        )
        points.append(SweepPoint(m, pred, lumped, runs_m))
    driving = []
    for c in controllers:
        m = _turn_rate_of(c, box_size_px)
        window = (2.0, 6.0)
        run = _drive_run(c, config=cfg, distance_m=3.0, bearing_deg=-15.0, window=window)
        win = (run.t_s >= window[0]) & (run.t_s < window[1])
        # The robot closes in during the window: the model and the targets at its means.
        box = float(np.mean(run.true_box_size_px[win]))
        dist = float(np.mean(run.ball_distance_m[win]))
        nl = _staircase(c, slew=slew, box_size_px=box, yaw_only=False)
        drive_model = yaw_loop_model(cfg, turn_rate=0.0, distance_m=dist, ramp_change=0.0)
        p = harmonic_balance(
            nl, drive_model, name=str(c.name), turn_rate=m, camera=CameraMap.of(cfg, distance_m=dist)
        )
        driving.append((p, _oscillation(run, win, str(c.name), m, -15.0)))
    return LimitCycleAnalysis(preds, sims, points, driving, distance_m, box_size_px, slew, cfg.dt_s)
