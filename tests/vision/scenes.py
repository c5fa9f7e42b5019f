"""Constructed frames with known answers for the vision tests."""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

#: A tennis ball's felt, BGR, as measured on the shared photos (G about R, B low).
TENNIS_BGR = (60, 215, 200)


def clutter(height: int = 480, width: int = 640, *, seed: int = 0) -> npt.NDArray[np.uint8]:
    """Grey-brown noise with coloured rectangles (red, blue, orange, white): no green."""
    rng = np.random.default_rng(seed)
    base = rng.normal(110, 25, (max(1, height // 8), max(1, width // 8), 1)).clip(0, 255)
    tint = np.array([0.8, 0.9, 1.0])  # brownish grey
    img = cv2.resize((base * tint).astype(np.uint8), (width, height), interpolation=cv2.INTER_NEAREST)
    rw, rh = max(2, width // 6), max(2, height // 7)
    for colour in [(30, 30, 200), (200, 60, 30), (40, 140, 240), (235, 235, 235)]:
        x, y = int(rng.integers(0, width - rw)), int(rng.integers(0, height - rh))
        cv2.rectangle(img, (x, y), (x + rw, y + rh), colour, -1)
    return img


#: Standard deviation (grey levels, per channel) of the felt texture :func:`draw_ball` adds.
#: Felt and sensor noise give real balls a chromaticity spread of 0.025..0.15 (5th..95th
#: percentile over the shared photos' balls); 10 levels on (60, 215, 200) gives about 0.04.
#: The ball model (vision.evidence) has learnt that a perfectly flat colour is paint or
#: print more often than felt, so a flat disk scores lower than a textured one.
FELT_TEXTURE = 10.0


def draw_ball(
    img: npt.NDArray[np.uint8],
    cx: float,
    cy: float,
    r: float,
    colour: tuple[int, int, int] = TENNIS_BGR,
    *,
    texture: float = FELT_TEXTURE,
) -> npt.NDArray[np.uint8]:
    """Draw a disk with sub-pixel centre and radius and seeded felt texture (in place, returned).

    ``texture`` is the per-channel noise (0: a flat colour); the seed is the disk's
    geometry, so the same call paints the same pixels.
    """
    disk = disk_mask(img.shape[0], img.shape[1], cx, cy, r)
    if texture <= 0:
        img[disk] = colour
        return img
    rng = np.random.default_rng([round(cx * 16), round(cy * 16), round(r * 16)])
    noise = rng.normal(0.0, texture, (int(disk.sum()), 3))
    img[disk] = (np.array(colour, dtype=np.float64) + noise).clip(0, 255).astype(np.uint8)
    return img


def disk_mask(height: int, width: int, cx: float, cy: float, r: float) -> npt.NDArray[np.bool_]:
    """The pixels :func:`draw_ball` paints."""
    m = np.zeros((height, width), np.uint8)
    cv2.circle(m, (round(cx * 16), round(cy * 16)), round(r * 16), 255, -1, cv2.LINE_8, 4)
    return m > 0


def halftone_print(
    r: float = 30.0, ink: tuple[int, int, int] = (0, 230, 190), *, pitch: int = 3, tint: float = 0.45
) -> npt.NDArray[np.uint8]:
    """A printed yellow-green disk r at (320, 240) on white paper, as a halftone.

    Ink dots of radius about 1.3 px on a ``pitch`` px grid over a light tint of the ink
    (``tint`` of ink in the paper between the dots), with sharp edges: the fine,
    high-contrast detail of print, which no felt has (texture 0.56; the shared photos'
    balls reach 0.26).
    """
    rng = np.random.default_rng(11)
    img = (np.full((480, 640, 3), 235.0) + rng.normal(0.0, 2.0, (480, 640, 3))).clip(0, 255).astype(np.uint8)
    disk = disk_mask(480, 640, 320.0, 240.0, r)
    yy, xx = np.mgrid[0:480, 0:640]
    c = pitch / 2 - 0.5
    dots = ((xx % pitch) - c) ** 2 + ((yy % pitch) - c) ** 2 <= 1.6
    img[disk] = (img[disk] * (1.0 - tint) + np.array(ink) * tint).astype(np.uint8)
    img[disk & dots] = ink
    return img


def dim_light_pool(
    r: float = 15.0,
    *,
    surface_g: float = 28.0,
    peak: float = 2.2,
    tint: tuple[float, float, float] = (0.6, 1.0, 0.8),
    seed: int = 0,
) -> npt.NDArray[np.uint8]:
    """A dark olive surface under a soft pool of light centred at (320.3, 240.6), saved as JPEG.

    The surface's green is ``surface_g`` (below the detector's ``min_value`` of 40) times
    ``1 + (peak - 1) exp(-d^2 / 2 s^2)``, with ``s`` chosen so that the green crosses 40
    at ``d = r``: the darkness threshold cuts a round disk of radius ``r`` out of one
    surface, whose chromaticity (``tint``, BGR, green excess 0.25) is the same inside
    and outside the disk.  Webcam noise (3 grey levels) and JPEG at quality 90, as a
    photo of a dark scene.
    """
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:480, 0:640].astype(np.float64)
    d2 = (xx - 320.3) ** 2 + (yy - 240.6) ** 2
    s = r / np.sqrt(2.0 * np.log((peak - 1.0) / (40.0 / surface_g - 1.0)))
    g = surface_g * (1.0 + (peak - 1.0) * np.exp(-d2 / (2.0 * s * s)))
    img = np.stack([g * c for c in tint], axis=-1) + rng.normal(0.0, 3.0, (480, 640, 3))
    ok, buf = cv2.imencode(".jpg", img.clip(0, 255).astype(np.uint8), [cv2.IMWRITE_JPEG_QUALITY, 90])
    assert ok
    out: npt.NDArray[np.uint8] = cv2.imdecode(buf, cv2.IMREAD_COLOR)
    return out
