"""Detection dropouts: frames where a visible ball is not found, i.i.d. or in bursts.

Two models, each drawing a boolean mask (True = dropped) for ``n_frames`` frames from a
:class:`numpy.random.Generator`:

:class:`IidDropout`
    Each frame independently with probability ``prob`` (the simulator's default, 2 %).
:class:`GilbertElliott`
    A two-state Markov chain (Gilbert 1960, Elliott 1963): in state *good* a frame is
    dropped with probability ``loss_good``, in state *bad* with ``loss_bad``; per frame
    the chain moves good -> bad with ``p_good_to_bad`` and bad -> good with
    ``p_bad_to_good``.  Bursts in the bad state last ``1 / p_bad_to_good`` frames on
    average; the stationary share of bad frames is ``p_gb / (p_gb + p_bg)``.  The chain
    starts in its stationary distribution.

:func:`fit_gilbert_elliott` fits the *Gilbert* special case (``loss_good = 0``,
``loss_bad = 1``: every miss is a bad-state frame) to observed found/missed sequences by
maximum likelihood, which for a fully observed chain is the transition counts:
``p_gb = #(hit -> miss) / #(hit followed by a frame)``, ``p_bg = #(miss -> hit) /
#(miss followed by a frame)``.  :func:`fit_from_runlog` does so on a ``fuzzytrack track``
log, leaving out frames where the ball is known to be absent (the hand-marked ball-free
stretches of the shared video): a miss there is no dropout.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
import numpy.typing as npt

__all__ = [
    "DropoutFit",
    "DropoutModel",
    "GilbertElliott",
    "IidDropout",
    "fit_from_runlog",
    "fit_gilbert_elliott",
]


class DropoutModel(Protocol):
    """Anything that draws a dropout mask."""

    @property
    def name(self) -> str:
        """Short name for tables (``iid``, ``burst``)."""
        ...

    def sample(self, rng: np.random.Generator, n_frames: int) -> npt.NDArray[np.bool_]:
        """Mask of shape ``(n_frames,)``, True where the frame's detection is dropped."""
        ...


def _prob(owner: str, name: str, value: float) -> None:
    if not 0.0 <= value <= 1.0:
        raise ValueError(f"{owner}.{name} must be in [0, 1], got {value!r}")


@dataclass(frozen=True, slots=True)
class IidDropout:
    """Each frame dropped independently with probability ``prob``."""

    prob: float = 0.02
    name: str = "iid"

    def __post_init__(self) -> None:
        _prob("IidDropout", "prob", self.prob)

    def sample(self, rng: np.random.Generator, n_frames: int) -> npt.NDArray[np.bool_]:
        """One uniform draw per frame (the same draws as the simulator always made)."""
        return np.asarray(rng.random(n_frames) < self.prob)


@dataclass(frozen=True, slots=True)
class GilbertElliott:
    """Two-state bursty dropouts (see the module notes).

    Parameters
    ----------
    p_good_to_bad, p_bad_to_good : float
        Per-frame transition probabilities.
    loss_good, loss_bad : float
        Drop probability in each state.
    fitted_from : str
        Where the parameters came from (kept in reports).
    """

    p_good_to_bad: float
    p_bad_to_good: float
    loss_good: float = 0.0
    loss_bad: float = 1.0
    fitted_from: str = ""
    name: str = "burst"

    def __post_init__(self) -> None:
        for field in ("p_good_to_bad", "p_bad_to_good", "loss_good", "loss_bad"):
            _prob("GilbertElliott", field, getattr(self, field))
        if self.p_good_to_bad + self.p_bad_to_good == 0:
            raise ValueError("GilbertElliott: p_good_to_bad and p_bad_to_good cannot both be 0")

    @property
    def stationary_bad(self) -> float:
        """Long-run share of frames in the bad state."""
        return self.p_good_to_bad / (self.p_good_to_bad + self.p_bad_to_good)

    @property
    def loss_rate(self) -> float:
        """Long-run share of dropped frames."""
        b = self.stationary_bad
        return (1.0 - b) * self.loss_good + b * self.loss_bad

    @property
    def mean_burst_frames(self) -> float:
        """Mean stay in the bad state, frames (inf when it is absorbing)."""
        return 1.0 / self.p_bad_to_good if self.p_bad_to_good > 0 else float("inf")

    def at_frame_rate(self, from_hz: float, to_hz: float) -> GilbertElliott:
        """The same chain in continuous time, sampled at ``to_hz`` instead of ``from_hz``.

        Each transition probability ``p`` per frame is a rate ``-ln(1 - p) * from_hz``
        per second, so at the new rate ``p' = 1 - (1 - p) ** (from_hz / to_hz)``: bursts
        keep their length in seconds.
        """
        if not (from_hz > 0 and to_hz > 0):
            raise ValueError(f"frame rates must be > 0, got {from_hz} and {to_hz}")
        k = from_hz / to_hz

        def rescale(p: float) -> float:
            return 1.0 - (1.0 - p) ** k

        return GilbertElliott(
            rescale(self.p_good_to_bad),
            rescale(self.p_bad_to_good),
            self.loss_good,
            self.loss_bad,
            fitted_from=self.fitted_from,
        )

    def sample(self, rng: np.random.Generator, n_frames: int) -> npt.NDArray[np.bool_]:
        """Run the chain for ``n_frames`` frames.

        The chain's stays in each state are geometric (``P(stay = j) = (1 - p)^(j-1) p``
        with ``p`` the probability of leaving), so it is drawn as alternating stays,
        starting from a stationary draw of the first state, then one uniform per frame
        for the loss.
        """
        state = bool(rng.random() < self.stationary_bad)
        bad = np.empty(n_frames, dtype=bool)
        k = 0
        while k < n_frames:
            leave = self.p_bad_to_good if state else self.p_good_to_bad
            stay = n_frames - k if leave == 0 else int(rng.geometric(leave))
            bad[k : k + stay] = state
            k += stay
            state = not state
        loss = np.where(bad, self.loss_bad, self.loss_good)
        return np.asarray(rng.random(n_frames) < loss)


@dataclass(frozen=True, slots=True)
class DropoutFit:
    """A Gilbert fit and the counts behind it."""

    model: GilbertElliott
    frames: int
    misses: int
    bursts: int
    burst_lengths: tuple[int, ...]
    frame_rate_hz: float | None = None


def fit_gilbert_elliott(segments: Iterable[Sequence[bool]], *, fitted_from: str = "") -> DropoutFit:
    """Maximum-likelihood Gilbert model of found (True) / missed (False) sequences.

    Parameters
    ----------
    segments : iterable of sequences of bool
        Contiguous stretches of frames with the ball in view; transitions are counted
        inside each stretch only.

    Raises
    ------
    ValueError
        With no frame, or no hit-to-any / miss-to-any transition to estimate from.
    """
    hit_next = hit_to_miss = miss_next = miss_to_hit = frames = misses = 0
    lengths: list[int] = []
    for seg in segments:
        found = [bool(v) for v in seg]
        frames += len(found)
        misses += found.count(False)
        for a, b in itertools.pairwise(found):
            if a:
                hit_next += 1
                hit_to_miss += not b
            else:
                miss_next += 1
                miss_to_hit += b
        lengths += [len(list(g)) for v, g in itertools.groupby(found) if not v]
    if frames == 0:
        raise ValueError("fit_gilbert_elliott: no frames to fit")
    if hit_next == 0:
        raise ValueError("fit_gilbert_elliott: no found frame followed by another; cannot fit p_good_to_bad")
    if misses == 0:
        model = GilbertElliott(0.0, 1.0, fitted_from=fitted_from)
    else:
        if miss_next == 0:
            raise ValueError("fit_gilbert_elliott: no missed frame followed by another; cannot fit bursts")
        model = GilbertElliott(hit_to_miss / hit_next, miss_to_hit / miss_next, fitted_from=fitted_from)
    return DropoutFit(model, frames, misses, len(lengths), tuple(lengths))


def fit_from_runlog(
    path: str | Path, *, absent: Sequence[tuple[int, int]] = (), fitted_from: str | None = None
) -> DropoutFit:
    """Fit the Gilbert model to a run log's detections (``fuzzytrack track --log``).

    Parameters
    ----------
    path : path
        The run log.
    absent : sequence of (first, last)
        Source frame indices (inclusive) where the ball is not in view; left out, and the
        sequence is cut there.
    fitted_from : str, optional
        Provenance text; by default the log's path and source.
    """
    from fuzzytrack.runlog import read_runlog

    log = read_runlog(path)
    if not log.records:
        raise ValueError(f"{path}: run log has no frames to fit dropouts on")

    def is_absent(i: int) -> bool:
        return any(a <= i <= b for a, b in absent)

    segments: list[list[bool]] = [[]]
    for rec in log.records:
        if is_absent(rec.frame_index):
            if segments[-1]:
                segments.append([])
            continue
        segments[-1].append(bool(rec.found))
    where = fitted_from if fitted_from is not None else f"{Path(path).name} (source {log.header.source})"
    try:
        fit = fit_gilbert_elliott([s for s in segments if s], fitted_from=where)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
    stamps = [r.frame_timestamp_s for r in log.records if r.frame_timestamp_s is not None]
    steps = np.diff(np.asarray(stamps, dtype=float)) if len(stamps) > 2 else np.zeros(0)
    steps = steps[steps > 0]
    rate = float(1.0 / np.median(steps)) if steps.size else None
    return DropoutFit(fit.model, fit.frames, fit.misses, fit.bursts, fit.burst_lengths, rate)
