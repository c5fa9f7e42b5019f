"""Stages 1-4 of the paper pipeline: the colour stages that make the ball mask.

Green emphasis (eq. 1) and the dark/unsaturated threshold, folded into exact look-up
tables (:func:`emphasis_masks`); hysteresis (:func:`hysteresis`); the mean filter
(:func:`mean_filter`); and the over-exposed pixels whose colour is unknown
(:func:`overexposed`).  See :mod:`vision.paper` for the whole pipeline.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from vision._cv import F32, U8, cv2

__all__ = [
    "CLIP_LEVEL",
    "Planes",
    "colour_planes",
    "drop_dark_and_unsaturated",
    "emphasis_masks",
    "green_emphasis",
    "hysteresis",
    "mean_filter",
    "overexposed",
]


_GPRIME = np.array([[-1.0, 2.0, -1.0]], dtype=np.float32)  # BGR weights of G' = 2G - R - B
_SUM = np.array([[1.0, 1.0, 1.0]], dtype=np.float32)


def green_emphasis(image: U8) -> F32:
    """Normalised green emphasis ``E = max(0, (G - R) + (G - B)) / (R + G + B)``.

    Parameters
    ----------
    image : ndarray, shape (H, W, 3), uint8
        BGR frame.

    Returns
    -------
    ndarray, shape (H, W), float32
        ``E`` in 0..2: 0 for grey, white, black and colours with no green excess,
        2 for pure green.
    """
    f = image.astype(np.float32)
    gprime = cv2.transform(f, _GPRIME)
    total = cv2.transform(f, _SUM)
    e = cv2.divide(gprime, total + 1.0)  # +1: a black pixel gives 0, not 0/0
    return np.maximum(e, 0.0, out=e)


@dataclass(frozen=True, slots=True)
class Planes:
    """The colour planes of one BGR frame, split once and shared by the colour stages.

    Parameters
    ----------
    g : ndarray, shape (H, W), uint8
        Green.
    rb : ndarray, shape (H, W), int16
        ``R + B``.
    """

    g: U8
    rb: npt.NDArray[np.int16]


def colour_planes(image: U8) -> Planes:
    """Split a BGR frame into the planes the colour stages use.

    Parameters
    ----------
    image : ndarray, shape (H, W, 3), uint8
        BGR frame.
    """
    b, g, r = cv2.split(image)
    return Planes(g=g, rb=cv2.add(r, b, dtype=cv2.CV_16S))


@functools.lru_cache(maxsize=64)
def _rb_bound(*, level: float | None, min_value: int, min_saturation: float) -> npt.NDArray[np.int16]:
    """Table over ``G`` of the largest ``R + B`` a kept pixel may have (-1: none).

    Every condition on a pixel is an upper bound on the integer ``R + B`` given ``G``:

    * ``E >= t``  <=>  ``2G - R - B >= t (R + G + B + 1)``  <=>
      ``R + B <= ((2 - t) G - t) / (1 + t)``;
    * not white or unsaturated: ``(R + B) / 2 <= (1 - min_saturation) G``;
    * not dark: ``G >= min_value`` (else no ``R + B`` will do).

    The table holds the floor of the smallest bound, so ``R + B <= table[G]`` decides
    all of them exactly.
    """
    g = np.arange(256, dtype=np.float64)
    bound = np.floor(2.0 * (1.0 - min_saturation) * g + 1e-9)
    if level is not None:
        bound = np.minimum(bound, np.floor(((2.0 - level) * g - level) / (1.0 + level) + 1e-9))
    bound[g < min_value] = -1
    table = np.clip(bound, -1, 32767).astype(np.int16).reshape(1, 256)
    table.flags.writeable = False  # shared by every call with the same settings
    return table


def drop_dark_and_unsaturated(planes: Planes, *, min_value: int, min_saturation: float) -> U8:
    """Mask of the pixels that keep their colour: bright enough and saturated enough.

    The paper's "minimum pixel value" applies to the green channel the filter keeps
    (RoboRealm's RGB filter zeroes the others): a pixel with ``G < min_value`` is dark.
    A pixel is white or unsaturated when red and blue come close to green,
    ``(R + B) / 2 > (1 - min_saturation) G``.

    Parameters
    ----------
    planes : Planes
        From :func:`colour_planes`.
    min_value : int, keyword-only
        Least green value of a kept pixel (0..255).
    min_saturation : float, keyword-only
        Least ``1 - (R + B) / (2 G)`` of a kept pixel (0..1).

    Returns
    -------
    ndarray, shape (H, W), uint8
        255 where the pixel is kept, 0 where dropped.
    """
    table = _rb_bound(level=None, min_value=min_value, min_saturation=min_saturation)
    return cv2.compare(cv2.LUT(planes.g, table), planes.rb, cv2.CMP_GE)


def emphasis_masks(
    planes: Planes, *, high: float, low: float, min_value: int, min_saturation: float
) -> tuple[U8, U8]:
    """Masks of the kept pixels (:func:`drop_dark_and_unsaturated`) with ``E >= high`` and ``E >= low``.

    Stages 1 and 2 in one look-up table per level (see ``_rb_bound``): the result equals
    thresholding :func:`green_emphasis` and intersecting with the stage-2 mask, without
    dividing or even computing ``E``.

    Parameters
    ----------
    planes : Planes
        From :func:`colour_planes`.
    high, low : float, keyword-only
        The hysteresis levels.
    min_value, min_saturation : keyword-only
        As in :func:`drop_dark_and_unsaturated`.

    Returns
    -------
    seeds, grow : ndarray, shape (H, W), uint8
        255 on kept pixels with ``E >= high`` and with ``E >= low``.
    """
    out = []
    for t in (high, low):
        table = _rb_bound(level=t, min_value=min_value, min_saturation=min_saturation)
        out.append(cv2.compare(cv2.LUT(planes.g, table), planes.rb, cv2.CMP_GE))
    return out[0], out[1]


#: An 8-bit sensor channel at or above this value is clipped: the pixel's colour is unknown.
CLIP_LEVEL = 250


def overexposed(image: U8) -> U8:
    """Mask of over-exposed pixels, whose brightest channel is clipped (>= ``CLIP_LEVEL``).

    A tennis ball's specular highlight is such a patch: white in the picture, though the
    surface is yellow-green.  The circle check treats these pixels as unknown.

    Parameters
    ----------
    image : ndarray, shape (H, W, 3), uint8
        BGR pixels (a frame or a window of one).

    Returns
    -------
    ndarray, shape (H, W), uint8
        255 where over-exposed.
    """
    # Each channel to 0/255 at the clip level; the grey conversion's weights are all
    # positive, so a pixel is non-zero exactly when one of its channels is clipped.
    _, hot = cv2.threshold(image, CLIP_LEVEL - 1, 255, cv2.THRESH_BINARY)
    return cv2.compare(cv2.cvtColor(hot, cv2.COLOR_BGR2GRAY), 0, cv2.CMP_GT)


def hysteresis(seeds: U8, grow: U8) -> U8:
    """Hysteresis threshold: 8-connected regions of the growth mask that hold a seed.

    Parameters
    ----------
    seeds : ndarray, shape (H, W), uint8
        255 where ``E >= emphasis_high`` (:func:`emphasis_masks`).
    grow : ndarray, shape (H, W), uint8
        255 where ``E >= emphasis_low``; not modified.

    Returns
    -------
    ndarray, shape (H, W), uint8
        255 on the kept object pixels.
    """
    region = grow.copy()
    seeds = cv2.bitwise_and(seeds, region)
    contours, _ = cv2.findContours(seeds, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    # Flood each seed's region with 128 (a region already flooded from another seed is
    # skipped); what is 128 afterwards is the hysteresis result.
    for c in contours:
        x, y = (int(v) for v in c[0, 0])
        if region[y, x] == 255:
            cv2.floodFill(region, None, (x, y), 128, 0, 0, 8)
    return cv2.compare(region, 128, cv2.CMP_EQ)


def mean_filter(mask: U8, *, kernel: int) -> U8:
    """Mean filter over ``kernel`` x ``kernel`` pixels, back to binary at half height (majority vote).

    Parameters
    ----------
    mask : ndarray, shape (H, W), uint8
        Binary mask (0 or 255).
    kernel : int, keyword-only
        Odd window side in pixels; 1 leaves the mask as it is.

    Returns
    -------
    ndarray, shape (H, W), uint8
        0 or 255.
    """
    if kernel <= 1:
        return mask.copy()
    smooth = cv2.blur(mask, (kernel, kernel), borderType=cv2.BORDER_REPLICATE)
    return cv2.compare(smooth, 127, cv2.CMP_GT)
