"""The image's blur: the step width of its strongest edges, in pixels.

A quantity judged in pixels on an edge (how far it wanders) means something
else on a sharp 640x480 render than on a defocused 4000x3000 photograph, or on
the same scene upsampled: there every edge is wider, and wanders farther, in
proportion. The strongest edges of a frame are its cut steel (plate and gap
borders, a wall's top): their step width is the optics' blur, what a
pixel-scale tolerance is set from.
"""

from __future__ import annotations

import cv2
import numpy as np

from .edges import gradient_magnitude, pixel_gradient

__all__ = ["edge_step_width"]


def edge_step_width(small: np.ndarray, grey: np.ndarray | None = None, factor: int = 1,
                    top_fraction: float = 0.005, reach_px: float = 8.0, max_edges: int = 4000) -> float:
    """Median step width (``grey`` px) over the image's strongest edges: each one's height over its slope.

    A step of height ``A`` blurred by a Gaussian of ``sigma`` has a steepest
    slope ``A / (sqrt(2 pi) sigma)``: its width, height over slope, is
    ``sqrt(2 pi) sigma`` (a sharp edge's is about a pixel: the pixel's own
    footprint). The edges are found on ``small`` (the strongest ``top_fraction``
    of its Sobel gradients, at most ``max_edges`` in raster order) and measured
    on ``grey`` (``factor`` times as large; ``small`` itself by default) along
    the gradient's direction: the range of the levels within ``reach_px``
    either side over the steepest rise between samples half a pixel apart.

    Parameters
    ----------
    small : ndarray, shape (h, w)
    grey : ndarray, shape (H, W), optional
    factor : int
        ``grey``'s pixels per ``small``'s.
    top_fraction, reach_px, max_edges : float, float, int

    Returns
    -------
    float
        The median width, ``grey`` px (NaN on an image without an edge).
    """
    small = np.asarray(small, dtype=np.float32)
    grey = small if grey is None else np.asarray(grey, dtype=np.float32)
    if small.ndim != 2 or grey.ndim != 2:
        raise ValueError(f"edge_step_width: grey images expected, got shapes {small.shape} and {grey.shape}")
    gx, gy = pixel_gradient(small)
    magnitude = gradient_magnitude(gx, gy)
    border = int(np.ceil(reach_px / factor)) + 1
    inner = magnitude[border:-border, border:-border]
    if inner.size == 0:
        return float("nan")
    sample = np.ascontiguousarray(inner[::2, ::2]).ravel()
    k = max(1, int(round(top_fraction * sample.size)))
    cut = float(np.partition(sample, sample.size - k)[sample.size - k])
    # Fewer edge pixels than the fraction (one clean step in a flat frame): all of them.
    top = np.flatnonzero(inner >= cut) if cut > 0 else np.flatnonzero(inner > 0)
    if len(top) == 0:
        return float("nan")
    top = top[np.linspace(0, len(top) - 1, min(len(top), max_edges)).astype(np.int64)]
    rows, cols = np.divmod(top, inner.shape[1])
    rows, cols = rows + border, cols + border
    strength = magnitude[rows, cols]
    nx, ny = gx[rows, cols] / strength, gy[rows, cols] / strength
    # The edge's pixel centre in grey's pixels (area reduction: small's pixel i covers grey's
    # factor * i .. factor * (i + 1) - 1).
    u, v = (cols + 0.5) * factor - 0.5, (rows + 0.5) * factor - 0.5
    step = 0.5
    offsets = np.arange(-reach_px, reach_px + 0.5 * step, step, dtype=np.float32)
    map_x = (u[:, None] + offsets[None, :] * nx[:, None]).astype(np.float32)
    map_y = (v[:, None] + offsets[None, :] * ny[:, None]).astype(np.float32)
    profiles = cv2.remap(grey, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    height = profiles.max(axis=1) - profiles.min(axis=1)
    slope = np.abs(np.diff(profiles, axis=1)).max(axis=1) / step
    ok = slope > 0
    if not ok.any():
        return float("nan")
    return float(np.median(height[ok] / slope[ok]))
