"""Describing-function analysis of the yaw loop: does the crisp controller limit-cycle, and where?

Model (linearised about the ball straight ahead at distance ``D``, robot turning in
place).  The controller's turn command ``u = (right_rate - left_rate) / 2`` turns the
robot at ``omega = 2 u v_max / b`` (``v_max`` rim speed at rate 1, ``b`` wheel base).
A ball at bearing ``beta`` appears at ``x_offset_px ≈ -f beta (1 + c / D)`` (``f`` focal
length, ``c`` the camera's distance ahead of the axle: turning about the axle also
swings the camera sideways), so with ``e = x_offset_px``

    de/dt = K u_turn_right,   K = f (1 + c / D) 2 v_max / b   [px/s per unit turn],

where ``u_turn_right = -u``.  Between the measurement and the wheels sit the camera
latency ``L`` frames, the zero-order hold of one frame (mean delay ``dt / 2``) and the
stepper's acceleration ramp to the turn rate ``M`` (``T_r = M r_max / a``, mean delay
``T_r / 2``), lumped into one dead time ``tau = L dt + dt / 2 + T_r / 2`` (an 8th-order
Padé approximant).  The linear part is ``H(s) = K e^{-s tau} / s`` with the static
nonlinearity ``F(e) = u_turn_right(e)`` in negative feedback.

The crisp rule's ``F`` is a relay of height ``M`` with a dead zone ``±70`` px, whose
describing function is ``N(A) = 4 M / (pi A) sqrt(1 - (70 / A)^2)`` for ``A > 70``
(:class:`DeadZoneRelay`); the fuzzy rule's ``F`` is sampled from the controller at a
fixed box size and its describing function computed numerically by
:func:`control.describing_function`.  :func:`control.describing_function_response`
finds the intersections of ``H(j w)`` with ``-1 / N(A)``; of the two a dead-zone relay
can have, the larger amplitude is the stable limit cycle.

The prediction is set beside the simulation: the same controller (drive part removed,
:class:`YawOnly`) in the closed-loop simulator with a noise-free camera and a static
ball, measuring whether the turn command keeps switching and the x-offset's amplitude
and frequency once transients have died out.

A second loop, *driving*, is the whole controller heading for a far ball: the crisp rule
then switches between ``F`` and ``L``/``R``, one wheel's rate jumps by 1.1 of full scale,
and the stepper ramp stretches that over 0.28 s, so ``T_r`` is that ramp's duration
(``yaw_loop_model(ramp_change=...)``).  That longer dead time is what makes the paper's
rule limit-cycle in the scenarios (:func:`simulate_drive` checks it), while turning in
place it does not.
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
    "DeadZoneRelay",
    "LimitCycleAnalysis",
    "LimitCyclePrediction",
    "SimulatedOscillation",
    "YawLoopModel",
    "YawOnly",
    "analyse_yaw_loop",
    "predict_limit_cycle",
    "simulate_yaw",
    "tabulated_turn_nonlinearity",
    "turn_nonlinearity",
    "yaw_loop_model",
]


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


def yaw_loop_model(
    config: SimConfig, *, turn_rate: float, distance_m: float = 2.0, ramp_change: float | None = None
) -> YawLoopModel:
    """The linear part of the yaw loop for the simulator's robot and camera and a turn rate ``M``.

    ``ramp_change`` is the largest change of one wheel's rate (fraction of full scale)
    when the command switches; the acceleration ramp takes ``ramp_change * r_max / a``
    for it.  Turning in place from rest it is ``M`` (the default); a crisp robot that
    drives forward between turns switches between ``F`` and ``L``/``R``, 1.1 with the
    default letters; 0 for a controller whose commands slew slower than the ramp.
    """
    d, c = config.drive, config.camera
    gain = c.focal_px * (1.0 + c.forward_m / distance_m) * 2.0 * d.max_speed_mps / d.wheel_base_m
    change = abs(turn_rate) if ramp_change is None else abs(ramp_change)
    ramp = change * d.max_step_rate_sps / d.accel_sps2 if math.isfinite(d.accel_sps2) else 0.0
    delay = c.latency_frames * config.dt_s + config.dt_s / 2.0 + ramp / 2.0
    return YawLoopModel(gain_px_per_s=gain, delay_s=delay)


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
class LimitCyclePrediction:
    """Describing-function prediction for one controller (amplitude in px, frequency in Hz; NaN if none).

    ``gain_margin`` is ``1 / (max_A N(A) |H(j w180)|)`` at the phase crossover ``w180``:
    the factor by which the nonlinearity could be scaled up before ``-1/N`` touches
    ``H`` (below 1: a limit cycle is predicted).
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


@dataclass(frozen=True, slots=True)
class SimulatedOscillation:
    """The simulation's steady-state window (``oscillates``: the turn command keeps switching)."""

    controller: str
    turn_rate: float
    oscillates: bool
    amplitude_px: float
    frequency_hz: float
    switches: int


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
    """Intersections of ``H(jw)`` with ``-1/N(A)`` by :func:`control.describing_function_response`."""
    amps = np.asarray(
        amplitudes_px if amplitudes_px is not None else np.geomspace(71.0, 2000.0, 80), dtype=float
    )
    omega = np.logspace(-1, 2.5, 500)
    with warnings.catch_warnings():
        # python-control warns when its optimiser cannot refine an intersection; the coarse
        # estimate is kept, which is what we report.
        warnings.simplefilter("ignore")
        resp = ct.describing_function_response(model.transfer_function(), nonlinearity, amps, omega=omega)
    inter = tuple((float(a), float(w)) for a, w in resp.intersections if a > 0 and w > 0)
    margin = _gain_margin(model, np.asarray(resp.N_vals), omega)
    if inter:
        a, w = max(inter)
        return LimitCyclePrediction(
            name, turn_rate, True, a, w / (2 * math.pi), inter, model.delay_s, model.gain_px_per_s, margin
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
    return simulate(sc, controller, config=replace(config, camera=cam))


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
    """Simulate the yaw loop (noise-free camera, static ball) and measure the steady-state oscillation."""
    run = _static_ball_run(
        YawOnly(controller),
        config=config,
        name="yaw_loop",
        description="static ball for the describing-function check",
        distance_m=distance_m,
        bearing_deg=bearing_deg,
        duration_s=duration_s,
    )
    return _oscillation(run, run.t_s >= run.t_s[-1] - window_s, window_s, str(controller.name), turn_rate)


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
    run = _static_ball_run(
        controller,
        config=config,
        name="drive_loop",
        description="far static ball for the describing-function check",
        distance_m=distance_m,
        bearing_deg=bearing_deg,
        duration_s=window[1] + config.dt_s,
    )
    win = (run.t_s >= window[0]) & (run.t_s < window[1])
    return _oscillation(run, win, window[1] - window[0], str(controller.name), turn_rate)


def _oscillation(
    run: Any, win: npt.NDArray[np.bool_], window_s: float, name: str, turn_rate: float
) -> SimulatedOscillation:
    x = run.true_x_offset_px[win]
    turn = 0.5 * (run.left_rate[win] - run.right_rate[win])
    sign = np.sign(np.where(np.abs(turn) > 0.02, turn, 0.0))
    switches = int(np.count_nonzero(np.diff(sign)))
    centred = x - x.mean()
    crossings = int(np.count_nonzero(np.diff(np.sign(centred)) != 0))
    osc = switches >= 4
    amp = float((x.max() - x.min()) / 2) if osc else 0.0
    freq = crossings / (2 * window_s) if osc else 0.0
    return SimulatedOscillation(name, turn_rate, osc, amp, freq, switches)


@dataclass
class LimitCycleAnalysis:
    """Predictions and simulations for the demo's controllers and a sweep of the crisp turn rate."""

    predictions: list[LimitCyclePrediction]
    simulations: list[SimulatedOscillation]
    sweep: list[tuple[LimitCyclePrediction, SimulatedOscillation]]
    driving: list[tuple[LimitCyclePrediction, SimulatedOscillation]]
    distance_m: float
    box_size_px: float
    notes: list[str] = field(default_factory=list)

    def markdown(self) -> str:
        """The report section."""

        def pred(p: LimitCyclePrediction) -> str:
            if not p.limit_cycle:
                return "none"
            beyond = " (beyond the frame: ball lost)" if p.amplitude_px > 320 else ""
            return f"±{p.amplitude_px:.0f} px at {p.frequency_hz:.2f} Hz{beyond}"

        def sim(s: SimulatedOscillation) -> str:
            return f"±{s.amplitude_px:.0f} px at {s.frequency_hz:.2f} Hz" if s.oscillates else "settles"

        lines = [
            "## Describing-function analysis of the yaw loop",
            "",
            "Linear part `H(s) = K e^(-s tau) / s` (python-control, Padé order 8) for the simulated robot, "
            f"ball "
            f"{self.distance_m:g} m ahead; crisp turn rule as a relay with a ±70 px dead zone, "
            "fuzzy turn rule "
            f"sampled at box {self.box_size_px:g} px. Simulation: yaw-only closed loop, noise-free camera, "
            "static ball 15 deg right, last 4 s of 8 s.",
            "",
            "| controller | turn rate M | K px/s | tau s | gain margin | predicted limit cycle "
            "| simulation |",
            "|---|---|---|---|---|---|---|",
        ]
        for p, s in zip(self.predictions, self.simulations, strict=True):
            lines.append(
                f"| {p.controller} | {p.turn_rate:.3g} | {p.gain_px_per_s:.0f} | {p.delay_s:.3f} "
                f"| {p.gain_margin:.2f} | {pred(p)} | {sim(s)} |"
            )
        lines += [
            "",
            "Crisp turn rate swept (L/R wheel rates ±M):",
            "",
            "| M | tau s | gain margin | predicted | simulation | agree |",
            "|---|---|---|---|---|---|",
        ]
        for p, s in self.sweep:
            lines.append(
                f"| {p.turn_rate:g} | {p.delay_s:.3f} | {p.gain_margin:.2f} | {pred(p)} | {sim(s)} "
                f"| {'yes' if p.limit_cycle == s.oscillates else 'no'} |"
            )
        agree = sum(p.limit_cycle == s.oscillates for p, s in self.sweep)
        lines += [
            "",
            "Prediction and simulation agree on whether crisp limit-cycles for "
            f"{agree} of {len(self.sweep)} turn rates.",
        ]
        lines += [
            "",
            "Driving toward a far ball (whole controller; ball 3 m ahead, 15 deg right; window 2..6 s). "
            "A crisp robot switches between F (0.7, 0.7) and L/R (∓0.4, ±0.4): one wheel's rate changes by "
            "1.1 of full scale, which the stepper ramp (0.254 s per full scale) stretches over 0.28 s, so "
            "the loop's dead time grows to about 0.19 s; the fuzzy rates slew slower than the ramp "
            "(no ramp lag assumed):",
            "",
            "| controller | tau s | gain margin | predicted | simulation |",
            "|---|---|---|---|---|",
        ]
        for p, s in self.driving:
            lines.append(f"| {p.controller} | {p.delay_s:.3f} | {p.gain_margin:.2f} | {pred(p)} | {sim(s)} |")
        lines += [
            "",
            "*Gain margin*: how many times larger the nonlinearity's peak describing function "
            "could be before `-1/N(A)` reaches `H(jw)` at its phase crossover (below 1: a limit "
            "cycle is predicted). A fuzzy turn surface with a margin well above 1 has room for a "
            "steeper turn response.",
        ]
        lines += [f"- {n}" for n in self.notes]
        return "\n".join(lines)

    def plot(self, path: str | Path) -> Path:
        """Sweep plot: predicted and simulated oscillation amplitude against the crisp turn rate."""
        from matplotlib.figure import Figure

        out = Path(path)
        # A bare Figure, not pyplot: nothing is registered with the user's backend.
        fig = Figure(figsize=(11, 4))
        ax = fig.subplots(1, 2)
        m = [p.turn_rate for p, _ in self.sweep]
        panels = (
            ("amplitude_px", "x-offset amplitude (px), 0 = none"),
            ("frequency_hz", "frequency (Hz), 0 = none"),
        )
        for a, (attr, ylabel) in zip(ax, panels, strict=True):
            a.plot(
                m,
                [getattr(p, attr) if p.limit_cycle else 0.0 for p, _ in self.sweep],
                "o-",
                label="describing function",
            )
            a.plot(m, [getattr(s, attr) for _, s in self.sweep], "s--", label="simulation")
            a.set_xlabel("crisp turn rate M")
            a.set_ylabel(ylabel)
            a.grid(alpha=0.3)
            a.legend()
        fig.suptitle("Crisp yaw loop: limit cycle predicted by the describing function vs simulated")
        fig.subplots_adjust(left=0.07, right=0.98, bottom=0.13, top=0.88, wspace=0.25)
        from fuzzy.atomic import atomic_output

        with atomic_output(out) as tmp:
            fig.savefig(tmp, dpi=80)
        return out


def _turn_rate_of(controller: Controller, box_size_px: float) -> float:
    """Largest turn command of the controller over the x-offset range (the relay height for crisp)."""
    f = turn_nonlinearity(controller, box_size_px=box_size_px)
    return max(abs(f(x)) for x in np.linspace(-320, 320, 65))


def analyse_yaw_loop(
    controllers: Sequence[Controller],
    *,
    config: SimConfig | None = None,
    runs: Any = None,
    distance_m: float = 2.0,
    box_size_px: float = 60.0,
    sweep_turn_rates: Sequence[float] = (0.2, 0.4, 0.6, 0.8, 1.0),
) -> LimitCycleAnalysis:
    """Predict and simulate the yaw-loop limit cycle of each controller and of crisp at several turn rates."""
    cfg = config if config is not None else SimConfig()
    preds, sims = [], []
    for c in controllers:
        m = _turn_rate_of(c, box_size_px)
        model = yaw_loop_model(cfg, turn_rate=m, distance_m=distance_m)
        if isinstance(c, CrispController):
            nl: Callable[[float], float] = DeadZoneRelay(m, c.centre_band_px)
            amps = np.geomspace(c.centre_band_px + 1.0, 2000.0, 80)
        else:
            nl = tabulated_turn_nonlinearity(c, box_size_px=box_size_px)
            amps = np.linspace(5.0, 320.0, 40)
        preds.append(predict_limit_cycle(nl, model, name=str(c.name), turn_rate=m, amplitudes_px=amps))
        sims.append(simulate_yaw(c, config=cfg, turn_rate=m, distance_m=distance_m))
    sweep = []
    for m in sweep_turn_rates:
        crisp = CrispController(rates=CommandRates(L=(-m, m), R=(m, -m)))
        model = yaw_loop_model(cfg, turn_rate=m, distance_m=distance_m)
        p = predict_limit_cycle(DeadZoneRelay(m, crisp.centre_band_px), model, name="crisp", turn_rate=m)
        sweep.append((p, simulate_yaw(crisp, config=cfg, turn_rate=m, distance_m=distance_m)))
    driving = []
    for c in controllers:
        m = _turn_rate_of(c, box_size_px)
        if isinstance(c, CrispController):
            f_rates = c.rates.of("F")
            change = max(abs(f_rates[i] - c.rates.of(t)[i]) for t in ("L", "R") for i in (0, 1))
            nl = DeadZoneRelay(m, c.centre_band_px)
            amps = np.geomspace(c.centre_band_px + 1.0, 2000.0, 80)
        else:
            change = 0.0
            nl = tabulated_turn_nonlinearity(c, box_size_px=box_size_px)
            amps = np.linspace(5.0, 320.0, 40)
        model = yaw_loop_model(cfg, turn_rate=m, distance_m=3.0, ramp_change=change)
        p = predict_limit_cycle(nl, model, name=str(c.name), turn_rate=m, amplitudes_px=amps)
        driving.append((p, simulate_drive(c, config=cfg, turn_rate=m)))
    return LimitCycleAnalysis(preds, sims, sweep, driving, distance_m, box_size_px)
