"""Quantisation: the integer codes the PIC sees for each input and output.

Inputs
    An input value ``v`` (in its own units, e.g. pixels) becomes the 8-bit code
    ``q = clamp(round_half_away((v - offset) / scale), code_min, code_max)`` with
    ``code_min, code_max = -128, 127`` for a signed (``int8_t``) input and ``0, 255`` for an
    unsigned (``uint8_t``) one.  The code stands for ``offset + scale * q``.

Outputs
    An output ``y`` with range ``[lo, hi]`` becomes the signed Q7 code
    ``q = clamp(round_half_away((y - mid) / half * 127), -127, 127)`` with
    ``mid = (lo + hi) / 2`` and ``half = (hi - lo) / 2``; ``-127..127`` stands for
    ``lo..hi`` (``mid + half * q / 127``).  -128 is never produced.

This module is the one home of the wire's numbers: :mod:`fuzzytrack.robot.protocol`
quantises with :func:`ball_quantisation`.  Defaults for the ball controller
(``firmware/PROTOCOL.md``, "Numbers on the wire"):
``x_offset_px`` -> ``int8``, 2.5 px per code (the paper's 70 px band is 28 codes);
``box_size_px`` -> ``uint8``, 1 px per code, clipped at 255 px; ``left_rate`` and
``right_rate`` -> ``int8`` Q7, ``rate * 127``.

``round_half_away`` rounds halves away from zero (``2.5 -> 3``, ``-2.5 -> -3``), the
convention of the protocol; Python's ``round`` and numpy's ``rint`` round halves to even.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = [
    "BALL_INPUTS",
    "OUTPUT_FULL_SCALE",
    "X_OFFSET_PX_PER_CODE",
    "InputQuant",
    "OutputQuant",
    "Quantisation",
    "ball_quantisation",
    "c_identifier",
    "default_quantisation",
    "round_half_away",
    "round_half_away_one",
]

#: Output codes run from -OUTPUT_FULL_SCALE to +OUTPUT_FULL_SCALE (Q7 without -128).
OUTPUT_FULL_SCALE = 127

#: The ball controller's signal names (see README "Conventions").
BALL_INPUTS = ("x_offset_px", "box_size_px")

#: ``x_offset_q = round(x_offset_px / 2.5)``: the paper's 70 px band is 28 codes.
X_OFFSET_PX_PER_CODE = 2.5


def round_half_away(x: npt.ArrayLike) -> npt.NDArray[np.int64]:
    """Round to the nearest integer, halves away from zero.

    Parameters
    ----------
    x : array_like of float, shape (...)

    Returns
    -------
    ndarray of int64, shape (...)
    """
    a = np.asarray(x, dtype=float)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"cannot quantise non-finite values, got {a[~np.isfinite(a)].ravel()[:3]}")
    return (np.sign(a) * np.floor(np.abs(a) + 0.5)).astype(np.int64)


def round_half_away_one(x: float) -> int:
    """:func:`round_half_away` of one number, in plain Python (the wire's per-frame path, ~10x faster)."""
    if not math.isfinite(x):
        raise ValueError(f"cannot quantise a non-finite value {x!r}")
    return int(math.copysign(math.floor(abs(x) + 0.5), x))


def c_identifier(name: str) -> str:
    """The C name stem of a signal: its name without a unit suffix (``x_offset_px`` -> ``x_offset``)."""
    stem = name
    for suffix in ("_px", "_deg", "_rad", "_m", "_s"):
        if stem.endswith(suffix) and len(stem) > len(suffix):
            stem = stem[: -len(suffix)]
            break
    out = "".join(ch if (ch.isalnum() and ch.isascii()) or ch == "_" else "_" for ch in stem)
    if not out or out[0].isdigit():
        out = "v_" + out
    return out


@dataclass(frozen=True, slots=True)
class InputQuant:
    """How one input becomes an 8-bit code.

    Parameters
    ----------
    name : str
        The input's name in the rule base, e.g. ``"x_offset_px"``.
    signed : bool
        ``int8_t`` codes -128..127 when True, ``uint8_t`` codes 0..255 when False.
    scale : float
        Input units per code (> 0).
    offset : float
        The input value of code 0.
    """

    name: str
    signed: bool
    scale: float
    offset: float = 0.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.scale) and self.scale > 0):
            raise ValueError(f"InputQuant({self.name!r}).scale must be finite and > 0, got {self.scale!r}")
        if not np.isfinite(self.offset):
            raise ValueError(f"InputQuant({self.name!r}).offset must be finite, got {self.offset!r}")

    @property
    def code_min(self) -> int:
        """Smallest code (-128 or 0)."""
        return -128 if self.signed else 0

    @property
    def code_max(self) -> int:
        """Largest code (127 or 255)."""
        return 127 if self.signed else 255

    @property
    def c_type(self) -> str:
        """``int8_t`` or ``uint8_t``."""
        return "int8_t" if self.signed else "uint8_t"

    @property
    def c_name(self) -> str:
        """The C parameter name, e.g. ``x_offset_q``."""
        return c_identifier(self.name) + "_q"

    def codes(self) -> npt.NDArray[np.int64]:
        """Every code, ascending, shape (256,)."""
        return np.arange(self.code_min, self.code_max + 1, dtype=np.int64)

    def quantise(self, value: npt.ArrayLike) -> npt.NDArray[np.int64]:
        """Input values (shape (...)) to codes (shape (...)), rounded half away from zero, then clipped."""
        q = round_half_away((np.asarray(value, dtype=float) - self.offset) / self.scale)
        return np.clip(q, self.code_min, self.code_max)

    def quantise_one(self, value: float) -> int:
        """:meth:`quantise` of one number, in plain Python (same arithmetic, for per-frame use)."""
        q = round_half_away_one((float(value) - self.offset) / self.scale)
        return min(max(q, self.code_min), self.code_max)

    def dequantise(self, code: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Codes (shape (...)) to the input values they stand for (shape (...))."""
        return self.offset + self.scale * np.asarray(code, dtype=float)

    def index(self, code: npt.ArrayLike) -> npt.NDArray[np.int64]:
        """Codes to the unsigned table coordinate ``u = code - code_min`` in 0..255 (shape (...))."""
        c = np.asarray(code, dtype=np.int64)
        if np.any((c < self.code_min) | (c > self.code_max)):
            raise ValueError(f"{self.name} codes must lie in {self.code_min}..{self.code_max}")
        return c - self.code_min

    def describe(self) -> str:
        """One line for banners: the type and the mapping."""
        off = f"{self.offset:g} + " if self.offset else ""
        return (
            f"{self.c_name} {self.c_type} = clamp(round_half_away(({self.name} - {self.offset:g}) / "
            f"{self.scale:.10g}), {self.code_min}, {self.code_max}); stands for {off}{self.scale:.10g} * code"
        )


@dataclass(frozen=True, slots=True)
class OutputQuant:
    """How one output becomes a signed Q7 code.

    Parameters
    ----------
    name : str
        The output's name in the rule base, e.g. ``"left_rate"``.
    lo, hi : float
        The output range; -127 stands for ``lo`` and +127 for ``hi``.
    """

    name: str
    lo: float
    hi: float

    def __post_init__(self) -> None:
        if not (np.isfinite(self.lo) and np.isfinite(self.hi) and self.hi > self.lo):
            raise ValueError(
                f"OutputQuant({self.name!r}): need finite lo < hi, got lo={self.lo!r}, hi={self.hi!r}"
            )

    @property
    def c_name(self) -> str:
        """The C out-parameter name, e.g. ``left_rate_q``."""
        return c_identifier(self.name) + "_q"

    @property
    def span(self) -> float:
        """``hi - lo``, the range the percentages refer to."""
        return self.hi - self.lo

    @property
    def mid(self) -> float:
        """``(lo + hi) / 2``, the output value of code 0."""
        return (self.lo + self.hi) / 2.0

    @property
    def lsb(self) -> float:
        """Output units per code."""
        return self.span / (2 * OUTPUT_FULL_SCALE)

    def to_code_units(self, y: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Output values to (unrounded, unclipped) code units, shape (...)."""
        return (np.asarray(y, dtype=float) - self.mid) / (self.span / 2.0) * OUTPUT_FULL_SCALE

    def quantise(self, y: npt.ArrayLike) -> npt.NDArray[np.int64]:
        """Output values (shape (...)) to codes -127..127 (shape (...)), half away from zero."""
        return np.clip(round_half_away(self.to_code_units(y)), -OUTPUT_FULL_SCALE, OUTPUT_FULL_SCALE)

    def quantise_one(self, y: float) -> int:
        """:meth:`quantise` of one number, in plain Python (same arithmetic, for per-frame use)."""
        q = round_half_away_one((float(y) - self.mid) / (self.span / 2.0) * OUTPUT_FULL_SCALE)
        return min(max(q, -OUTPUT_FULL_SCALE), OUTPUT_FULL_SCALE)

    def dequantise_one(self, code: int) -> float:
        """:meth:`dequantise` of one code, in plain Python."""
        return self.mid + (self.span / 2.0) * float(code) / OUTPUT_FULL_SCALE

    def dequantise(self, code: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Codes (shape (...)) to output values (shape (...))."""
        return self.mid + (self.span / 2.0) * np.asarray(code, dtype=float) / OUTPUT_FULL_SCALE

    def describe(self) -> str:
        """One line for banners."""
        return (
            f"{self.c_name} int8_t Q7 = clamp(round_half_away(({self.name} - {self.mid:g}) / "
            f"{self.span / 2:g} * 127), -127, 127); range [{self.lo:g}, {self.hi:g}]"
        )


@dataclass(frozen=True, slots=True)
class Quantisation:
    """The quantisers of a two-input rule base: ``inputs`` (2) and ``outputs`` (1 or more)."""

    inputs: tuple[InputQuant, InputQuant]
    outputs: tuple[OutputQuant, ...]

    def __post_init__(self) -> None:
        if len(self.inputs) != 2:
            raise ValueError(f"Quantisation needs exactly two inputs, got {len(self.inputs)}")
        if not self.outputs:
            raise ValueError("Quantisation needs at least one output")
        names = [q.c_name for q in self.inputs] + [q.c_name for q in self.outputs]
        if len(set(names)) != len(names):
            raise ValueError(f"signal names collide in C: {names}")


def ball_quantisation(outputs: Sequence[str] = ("left_rate", "right_rate")) -> Quantisation:
    """The protocol's quantisation of the ball controller (``firmware/PROTOCOL.md``)."""
    return Quantisation(
        inputs=(
            InputQuant("x_offset_px", signed=True, scale=X_OFFSET_PX_PER_CODE),
            InputQuant("box_size_px", signed=False, scale=1.0),
        ),
        outputs=tuple(OutputQuant(name, -1.0, 1.0) for name in outputs),
    )


def default_quantisation(
    inputs: Sequence[tuple[str, tuple[float, float]]],
    outputs: Sequence[tuple[str, tuple[float, float]]],
) -> Quantisation:
    """Quantisation for a rule base given its ``(name, (lo, hi))`` inputs and outputs.

    The ball inputs (``x_offset_px``, ``box_size_px`` in that order) get the protocol's
    codes; any other input gets ``uint8`` codes spread over its range (code 0 = lo,
    255 = hi).  Every output gets Q7 over its range.
    """
    if len(inputs) != 2:
        raise ValueError(
            f"codegen needs a rule base with exactly two inputs, this one has {len(inputs)}: "
            f"{', '.join(n for n, _ in inputs) or 'none'}"
        )
    if not outputs:
        raise ValueError("codegen needs a rule base with at least one output, this one has none")
    outs = tuple(OutputQuant(n, float(r[0]), float(r[1])) for n, r in outputs)
    if tuple(n for n, _ in inputs) == BALL_INPUTS:
        return Quantisation(inputs=ball_quantisation().inputs, outputs=outs)
    ins = []
    for name, (lo, hi) in inputs:
        if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
            raise ValueError(f"input {name!r}: need a finite range lo < hi, got [{lo}, {hi}]")
        ins.append(InputQuant(name, signed=False, scale=(float(hi) - float(lo)) / 255.0, offset=float(lo)))
    return Quantisation(inputs=(ins[0], ins[1]), outputs=outs)
