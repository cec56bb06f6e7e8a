"""The learned detector's input: the frame reduced to the network's scale and normalised.

One function for training (:mod:`bogie_sim.learned.train`) and inference
(:mod:`pipeline.methods.learned`), so the network sees the same numbers in both.
"""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["MULTIPLE", "net_scale", "reduce_image", "normalise", "pad_to_multiple"]

# Input sides must be multiples of this (2 ** halvings of the U-Net).
MULTIPLE = 16


def net_scale(image_size: tuple[int, int], side_px: int) -> float:
    """Factor from the frame to the network's image: its long side becomes ``side_px`` (never enlarged)."""
    return min(1.0, side_px / float(max(image_size)))


def reduce_image(rgb: np.ndarray, scale: float) -> np.ndarray:
    """Area-averaged reduction by ``scale`` (<= 1): every pixel of the frame counts, none aliases."""
    if scale >= 1.0:
        return rgb
    h, w = rgb.shape[:2]
    size = (max(1, int(round(w * scale))), max(1, int(round(h * scale))))
    return cv2.resize(rgb, size, interpolation=cv2.INTER_AREA)


def normalise(rgb: np.ndarray) -> np.ndarray:
    """``(3, H, W)`` float32: each channel less its mean, over its standard deviation.

    Over the whole image, so the network sees no exposure and no colour cast,
    only the pattern of light and dark (shop photographs vary most in those).
    """
    x = rgb.astype(np.float32) / 255.0
    mean = x.reshape(-1, 3).mean(axis=0)
    std = x.reshape(-1, 3).std(axis=0)
    return np.ascontiguousarray(((x - mean) / np.maximum(std, 1e-3)).transpose(2, 0, 1))


def pad_to_multiple(x: np.ndarray, multiple: int = MULTIPLE) -> np.ndarray:
    """Pad a ``(C, H, W)`` array at the bottom and right (edge values) to sides that are multiples of ``multiple``."""
    _, h, w = x.shape
    ph, pw = -h % multiple, -w % multiple
    if ph == 0 and pw == 0:
        return x
    return np.pad(x, ((0, 0), (0, ph), (0, pw)), mode="edge")
