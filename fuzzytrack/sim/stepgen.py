"""Step-for-step Python model of the firmware's step-rate generator and link watchdog.

It mirrors ``firmware/src/stepper.h`` (``STEPPER_TICK``), the time base of
``app_tick`` in ``firmware/src/app.c`` and ``firmware/src/watchdog.h`` tick for
tick, so that it predicts exactly the STEP pulses and DIR levels the chip
produces (the gpsim tests compare pin logs with it; ``tests/firmware/test_host.py``
compares it with the host-built C on random inputs).

One tick (``1 / tick_hz`` s) does, in this order:

1. each STEP output goes low (a pulse lasts exactly one tick);
2. the ramp divider counts down; on every ``ramp_ticks``-th tick ("ramp tick")
   each motor's applied rate moves one code toward its target (through 0 when
   the sign changes). Starting from 0 it sets DIR (1 = forward) and clears the
   phase;
3. each motor adds ``|rate|`` to its phase; reaching ``modulus`` subtracts it
   and raises STEP (one pulse, counted with the sign of DIR);
4. on a ramp tick the watchdog counts; on its ``watchdog_ramp_ticks``-th ramp
   tick without a kick both targets become 0.

A valid input byte or frame (between two ticks) kicks the watchdog and writes
new targets: :meth:`StepGen.command`. The rate at code ``q`` is
``q * tick_hz / modulus`` steps/s (1000 steps/s at 127 by default).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

__all__ = ["DEFAULT_CONFIG", "MotorState", "StepGen", "StepGenConfig", "TimedTargets", "simulate"]

RATE_MAX_Q = 127


@dataclass(frozen=True, slots=True)
class StepGenConfig:
    """The firmware's timing constants (``firmware/src/config.h``).

    Parameters
    ----------
    tick_hz : int
        Timer interrupt rate ``APP_TICK_HZ``.
    max_step_hz : int
        ``STEP_MAX_HZ``: steps/s asked for at rate code 127.
    ramp_ticks : int
        ``STEP_RAMP_TICKS``: ticks per one-code change of the applied rate.
    watchdog_ramp_ticks : int
        ``WATCHDOG_RAMP_TICKS``: ramp ticks without a valid input before the stop.
    frame_timeout_ramp_ticks : int
        ``FRAME_TIMEOUT_RAMP_TICKS``: ramp ticks after a sync byte before an
        unfinished frame is abandoned (the parser's timer; not modelled here).
    """

    tick_hz: int = 5000
    max_step_hz: int = 1000
    ramp_ticks: int = 10
    watchdog_ramp_ticks: int = 251
    frame_timeout_ramp_ticks: int = 11

    def __post_init__(self) -> None:
        for name in (
            "tick_hz",
            "max_step_hz",
            "ramp_ticks",
            "watchdog_ramp_ticks",
            "frame_timeout_ramp_ticks",
        ):
            value = getattr(self, name)
            if not isinstance(value, int) or value <= 0:
                raise ValueError(f"StepGenConfig.{name} must be a positive int, got {value!r}")
        if self.ramp_ticks > 255 or self.watchdog_ramp_ticks > 255 or self.frame_timeout_ramp_ticks > 255:
            raise ValueError(
                "StepGenConfig: the firmware keeps ramp and timeout counters in one byte (<= 255)"
            )
        if not 2 * RATE_MAX_Q <= self.modulus <= 32767:
            raise ValueError(
                f"StepGenConfig: modulus {self.modulus} must lie in 254..32767 "
                f"(max_step_hz <= tick_hz / 2 keeps a low tick between pulses)"
            )

    @property
    def modulus(self) -> int:
        """``STEP_MODULUS = round(127 * tick_hz / max_step_hz)``: the phase that makes one step."""
        return (RATE_MAX_Q * self.tick_hz + self.max_step_hz // 2) // self.max_step_hz

    @property
    def max_rate_steps_per_s(self) -> float:
        """Steps/s actually produced at code 127: ``127 * tick_hz / modulus``."""
        return RATE_MAX_Q * self.tick_hz / self.modulus

    @property
    def accel_steps_per_s2(self) -> float:
        """The acceleration limit: one code per ramp tick, in steps/s^2."""
        return self.tick_hz / self.modulus * self.tick_hz / self.ramp_ticks

    @property
    def watchdog_s(self) -> tuple[float, float]:
        """Earliest and latest stop after the last valid input, seconds (ramp-tick resolution)."""
        ramp_s = self.ramp_ticks / self.tick_hz
        return ((self.watchdog_ramp_ticks - 1) * ramp_s, self.watchdog_ramp_ticks * ramp_s)

    def steps_per_s(self, rate_q: int) -> float:
        """Steady step rate at rate code ``rate_q`` (-127..127; -128 counts as -127), signed."""
        q = max(-RATE_MAX_Q, min(RATE_MAX_Q, int(rate_q)))
        return q * self.tick_hz / self.modulus


#: The firmware's defaults.
DEFAULT_CONFIG = StepGenConfig()


@dataclass(slots=True)
class MotorState:
    """One motor's generator state and pin log.

    Attributes
    ----------
    mag : int
        ``|applied rate|``, 0..127.
    neg : bool
        Applied rate is negative (running backward).
    phase : int
        Accumulator, ``0 <= phase < modulus``.
    target_q : int
        Target rate code, -127..127.
    step : int
        STEP pin level (1 only on the tick a step was made).
    dir : int
        DIR pin level (1 = forward).
    pulses : int
        STEP rising edges since reset.
    position : int
        Net steps (+1 per pulse with DIR 1, -1 with DIR 0).
    """

    mag: int = 0
    neg: bool = False
    phase: int = 0
    target_q: int = 0
    step: int = 0
    dir: int = 1
    pulses: int = 0
    position: int = 0

    @property
    def rate_q(self) -> int:
        """The applied (ramped) rate code, signed."""
        return -self.mag if self.neg else self.mag


@dataclass(frozen=True, slots=True)
class TimedTargets:
    """A valid input applied just before tick number ``tick`` (0 = before the first tick).

    ``left_rate_q``/``right_rate_q`` are the targets it sets (the status reply's rates).
    """

    tick: int
    left_rate_q: int
    right_rate_q: int


def _clamp_q(q: int) -> int:
    q = int(q)
    if not -128 <= q <= RATE_MAX_Q:
        raise ValueError(f"rate code must be in -128..127, got {q}")
    return max(q, -RATE_MAX_Q)


@dataclass(slots=True)
class StepGen:
    """The two-motor generator plus watchdog, as the chip runs it from reset.

    Parameters
    ----------
    config : StepGenConfig
        Timing constants; the firmware's defaults unless given.
    """

    config: StepGenConfig = DEFAULT_CONFIG
    motors: tuple[MotorState, MotorState] = field(default_factory=lambda: (MotorState(), MotorState()))
    ticks: int = 0
    watchdog_events: int = 0
    _ramp_div: int = 0
    _wd_count: int = 0

    def __post_init__(self) -> None:
        self._ramp_div = self.config.ramp_ticks

    def reset(self) -> None:
        """Back to the state after ``app_init``: stopped, DIR forward, counters zero."""
        self.motors = (MotorState(), MotorState())
        self.ticks = 0
        self.watchdog_events = 0
        self._ramp_div = self.config.ramp_ticks
        self._wd_count = 0

    def command(self, left_rate_q: int, right_rate_q: int) -> None:
        """A valid legacy byte or frame: kick the watchdog, set the targets (-128 -> -127)."""
        left, right = _clamp_q(left_rate_q), _clamp_q(right_rate_q)
        self._wd_count = 0
        self.motors[0].target_q = left
        self.motors[1].target_q = right

    def _motor_tick(self, m: MotorState, ramp: bool) -> None:
        m.step = 0
        if ramp:
            t = m.target_q
            tneg = t < 0
            tm = -t if tneg else t
            if m.mag == 0:
                m.neg = tneg
                if tm != 0:
                    m.phase = 0
                    m.mag = 1
                    m.dir = 0 if tneg else 1
            else:
                if tneg != m.neg:
                    tm = 0  # wrong way: slow down to 0 first
                if m.mag < tm:
                    m.mag += 1
                elif m.mag != tm:
                    m.mag -= 1
        m.phase += m.mag
        if m.phase >= self.config.modulus:
            m.phase -= self.config.modulus
            m.step = 1
            m.pulses += 1
            m.position += 1 if m.dir else -1

    def tick(self) -> None:
        """One timer interrupt."""
        self.ticks += 1
        self._ramp_div -= 1
        ramp = self._ramp_div == 0
        self._motor_tick(self.motors[0], ramp)
        self._motor_tick(self.motors[1], ramp)
        if ramp:
            self._ramp_div = self.config.ramp_ticks
            if self._wd_count != self.config.watchdog_ramp_ticks:
                self._wd_count += 1
                if self._wd_count == self.config.watchdog_ramp_ticks:
                    self.motors[0].target_q = 0
                    self.motors[1].target_q = 0
                    self.watchdog_events += 1

    def _steady(self) -> bool:
        for m in self.motors:
            tneg = m.target_q < 0
            tm = abs(m.target_q)
            if m.mag != tm or (m.mag != 0 and m.neg != tneg):
                return False
        return True

    def advance(self, ticks: int) -> None:
        """``ticks`` timer interrupts; long steady stretches are computed in closed form.

        Exactly equivalent to calling :meth:`tick` ``ticks`` times (tested).
        """
        n = int(ticks)
        if n < 0:
            raise ValueError(f"ticks must be >= 0, got {ticks}")
        cfg = self.config
        while n > 0:
            if not self._steady() or n < 2 * cfg.ramp_ticks:
                self.tick()
                n -= 1
                continue
            # Steady: ramp ticks change nothing but the watchdog count. Skip up to
            # (but not including) the tick on which the watchdog would trip.
            ramps_left = cfg.watchdog_ramp_ticks - self._wd_count  # 0 once tripped
            k = n
            if ramps_left > 0:
                ticks_to_trip = self._ramp_div + (ramps_left - 1) * cfg.ramp_ticks
                k = min(k, ticks_to_trip - 1)
            if k <= 0:
                self.tick()
                n -= 1
                continue
            self._skip_steady(k)
            n -= k

    def _skip_steady(self, k: int) -> None:
        cfg = self.config
        ramps = 0 if k < self._ramp_div else 1 + (k - self._ramp_div) // cfg.ramp_ticks
        self._ramp_div = (
            cfg.ramp_ticks - (k - self._ramp_div) % cfg.ramp_ticks if ramps else self._ramp_div - k
        )
        if self._wd_count != cfg.watchdog_ramp_ticks:
            self._wd_count += ramps
        for m in self.motors:
            if ramps and m.mag == 0:
                m.neg = m.target_q < 0  # what a ramp tick at standstill does
            total = m.phase + k * m.mag
            steps = total // cfg.modulus
            # STEP is high after the last tick iff that tick crossed a multiple of modulus.
            before_last = m.phase + (k - 1) * m.mag
            m.step = 1 if m.mag and total // cfg.modulus != before_last // cfg.modulus else 0
            m.phase = total % cfg.modulus
            m.pulses += steps
            m.position += steps if m.dir else -steps
        self.ticks += k


def simulate(
    inputs: Iterable[TimedTargets], ticks: int, *, config: StepGenConfig = DEFAULT_CONFIG
) -> StepGen:
    """Run the generator from reset through timed inputs for ``ticks`` ticks.

    Parameters
    ----------
    inputs : iterable of TimedTargets
        Valid inputs, in order of ``tick`` (each applied before that tick runs).
    ticks : int
        Total ticks to run.
    config : StepGenConfig

    Returns
    -------
    StepGen
        The final state: ``motors[i].pulses``, ``.position``, ``.dir``, ``watchdog_events``.
    """
    gen = StepGen(config)
    for ev in sorted(inputs, key=lambda e: e.tick):
        if ev.tick > ticks:
            raise ValueError(f"input at tick {ev.tick} lies after the end ({ticks})")
        gen.advance(ev.tick - gen.ticks)
        gen.command(ev.left_rate_q, ev.right_rate_q)
    gen.advance(ticks - gen.ticks)
    return gen
