"""OpenCV, typed loosely, and the pixel array types the stages pass around.

OpenCV 5 ships type stubs that reject arguments its functions accept (a Python scalar
as ``cv2.compare``'s second operand, ``None`` as a morphology kernel) and return
``Mat | ndarray`` unions; ``vision`` checks its own array shapes and dtypes instead.
"""

from typing import Any

import cv2 as _cv2
import numpy as np
import numpy.typing as npt

__all__ = ["F32", "U8", "cv2"]

cv2: Any = _cv2

#: An 8-bit image: a BGR frame ``(H, W, 3)`` or a mask ``(H, W)`` of 0 and 255.
U8 = npt.NDArray[np.uint8]
#: A float32 image, e.g. the green emphasis ``E`` or squared distances.
F32 = npt.NDArray[np.float32]
