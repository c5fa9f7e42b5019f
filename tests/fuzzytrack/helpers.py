"""Test helpers for the robot link tests: the shared protocol vectors and synthetic frames."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt

from tests.vision.scenes import FELT_TEXTURE

REPO = Path(__file__).resolve().parents[2]
#: The protocol test vectors shared with the firmware's host tests (firmware/PROTOCOL.md).
VECTORS = REPO / "firmware" / "protocol" / "vectors.txt"


@dataclass(frozen=True)
class CrcVector:
    line: int
    data: bytes
    crc: int


#: What ``..`` on the left of an rx vector stands for: the line idles this long.
VECTOR_IDLE_S = 0.010


@dataclass(frozen=True)
class RxVector:
    """One ``rx`` line: ``segments`` are the byte runs between ``..`` (10 ms idle) tokens."""

    line: int
    segments: tuple[bytes, ...]
    tx: bytes

    @property
    def rx(self) -> bytes:
        """All bytes sent, without the idle times."""
        return b"".join(self.segments)


def _hex(tokens: list[str], where: str) -> bytes:
    bad = [t for t in tokens if len(t) != 2 or any(c not in "0123456789abcdefABCDEF" for c in t)]
    if bad:
        raise ValueError(f"{where}: bytes must be two-digit hex, got {bad[0]!r}")
    return bytes(int(t, 16) for t in tokens)


def load_vectors(path: Path = VECTORS) -> tuple[list[CrcVector], list[RxVector]]:
    """Parse ``vectors.txt``: ``crc <bytes> = <crc>`` and ``rx <bytes> = <bytes>`` lines."""
    crcs: list[CrcVector] = []
    rxs: list[RxVector] = []
    for number, raw in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        text = raw.split("#", 1)[0].strip()
        if not text:
            continue
        where = f"{path}:{number}"
        kind, _, rest = text.partition(" ")
        if "=" not in rest:
            raise ValueError(f"{where}: expected '{kind} <bytes> = <bytes>'")
        left, right = (part.split() for part in rest.split("=", 1))
        if kind == "crc":
            value = _hex(right, where)
            if len(value) != 1:
                raise ValueError(f"{where}: a crc line has exactly one byte after '='")
            crcs.append(CrcVector(number, _hex(left, where), value[0]))
        elif kind == "rx":
            segments: list[list[str]] = [[]]
            for token in left:
                if token == "..":
                    segments.append([])
                else:
                    segments[-1].append(token)
            runs = tuple(_hex(seg, where) for seg in segments)
            rxs.append(RxVector(number, runs, _hex(right, where)))
        else:
            raise ValueError(f"{where}: unknown vector kind {kind!r} (expected crc or rx)")
    return crcs, rxs


@dataclass(frozen=True)
class SyntheticFrame:
    index: int
    timestamp_s: float
    image: npt.NDArray[np.uint8]
    source: str = "synthetic"


def ball_image(x_px: int, radius_px: int, *, width: int = 640, height: int = 480) -> npt.NDArray[np.uint8]:
    """A grey 640x480 BGR frame with a filled tennis-ball disc (one the paper's detector finds)."""
    img = np.full((height, width, 3), 200, np.uint8)
    if radius_px > 0:
        # BGR of a yellow-green tennis ball (R 160, G 230, B 80), what vision's detectors look
        # for, with the felt texture of tests.vision.scenes.FELT_TEXTURE (see there why).
        disk = np.zeros((height, width), np.uint8)
        cv2.circle(disk, (x_px, height // 2), radius_px, 255, -1)
        inside = disk > 0
        rng = np.random.default_rng([x_px, radius_px])
        felt = np.array([80.0, 230.0, 160.0]) + rng.normal(0.0, FELT_TEXTURE, (int(inside.sum()), 3))
        img[inside] = felt.clip(0, 255).astype(np.uint8)
    return img


def synthetic_frames(n: int, *, fail_at: int | None = None, fps: float = 30.0) -> Iterator[SyntheticFrame]:
    """``n`` frames of a ball sweeping left to right and growing, every 10th frame empty.

    With ``fail_at``, raises OSError instead of yielding that frame (a camera unplugged).
    """
    for i in range(n):
        if fail_at is not None and i == fail_at:
            raise OSError("camera 0: read failed (device unplugged)")
        x = 60 + (520 * i) // max(n - 1, 1)
        r = 0 if i % 10 == 9 else 8 + (i % 40) * 3
        yield SyntheticFrame(i, i / fps, ball_image(x, r))
