"""Stage 1: grey conversion (paper eq. 1)."""

from __future__ import annotations

import cv2
import numpy as np

from ..kernels import native

__all__ = ["PAPER_GREY_WEIGHTS", "to_grey"]

#: Paper eq. 1: ``I = 0.3 R + 0.6 G + 0.1 B``.
PAPER_GREY_WEIGHTS = (0.3, 0.6, 0.1)


def to_grey(rgb: np.ndarray, weights: tuple[float, float, float] = PAPER_GREY_WEIGHTS) -> np.ndarray:
    """Weighted grey image, paper eq. 1 ``I = 0.3 R + 0.6 G + 0.1 B``.

    Parameters
    ----------
    rgb : ndarray, shape (H, W, 3), uint8
        Colour image in R, G, B channel order. A grey image of shape (H, W)
        is returned unchanged (copied).
    weights : tuple of 3 float
        Weights of R, G and B; the paper's are (0.3, 0.6, 0.1). They should
        sum to 1 so that the result stays in 0..255.

    Returns
    -------
    ndarray, shape (H, W), uint8
        Grey levels rounded to the nearest integer (halves up) and saturated
        to 0..255. With the paper's weights the sum is computed exactly in
        integers as ``(3 R + 6 G + B + 5) // 10``.
    """
    rgb = np.asarray(rgb)
    if rgb.dtype != np.uint8:
        raise TypeError(f"to_grey expects a uint8 image, got dtype {rgb.dtype}")
    if rgb.ndim == 2:
        return rgb.copy()
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"to_grey expects shape (H, W, 3) or (H, W), got {rgb.shape}")
    if len(weights) != 3:
        raise ValueError(f"weights must be 3 numbers (R, G, B), got {weights!r}")
    if tuple(float(x) for x in weights) == PAPER_GREY_WEIGHTS:
        # (3 R + 6 G + B + 5) // 10 per pixel in integers (pipeline/_native.c, grey_paper).
        return native.grey_paper(np.ascontiguousarray(rgb, np.uint8))
    matrix = np.asarray(weights, dtype=np.float32).reshape(1, 3)
    # cv2.transform rounds and saturates to uint8 in one pass.
    return cv2.transform(np.ascontiguousarray(rgb), matrix).reshape(rgb.shape[:2])
