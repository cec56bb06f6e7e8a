"""Intensity profiles across a seam: the dark-band test and the gap width.

Not a stage the paper spells out, but two things it needs: a way to tell a
seam from a made-up line (the gap is a dark band *darker than both sides*),
and the gap width along the path, which the paper names as something the
vision system must measure.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..kernels import native
from ..ranks import values_at_ranks

__all__ = ["normals_of", "normal_profiles", "band_contrast", "gap_width", "noise_level"]


def normals_of(points: np.ndarray) -> np.ndarray:
    """Unit normals ``(-dv, du)`` of an ordered polyline, shape (N, 2) (central differences)."""
    points = np.asarray(points, dtype=np.float64)
    if len(points) < 2:
        return np.tile([0.0, 1.0], (len(points), 1))
    tangent = np.gradient(points, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-12)
    return np.column_stack([-tangent[:, 1], tangent[:, 0]])


def normal_profiles(image: np.ndarray, points: np.ndarray, normals: np.ndarray, half_width_px: float,
                    step_px: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Sample the image along the normal at each seam point (bilinear).

    Parameters
    ----------
    image : ndarray, shape (H, W), uint8 or float32
    points : ndarray, shape (N, 2)
        Seam points ``(u, v)``.
    normals : ndarray, shape (N, 2)
        Unit normals at the points.
    half_width_px : float
        Profiles run from ``-half_width_px`` to ``+half_width_px``.
    step_px : float
        Sample spacing along the normal.

    Returns
    -------
    offsets : ndarray, shape (K,), float64
    profiles : ndarray, shape (N, K), float32
        Intensities; samples outside the image repeat the border (reflect).
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    normals = np.asarray(normals, dtype=np.float64).reshape(-1, 2)
    if len(points) != len(normals):
        raise ValueError(f"points ({len(points)}) and normals ({len(normals)}) must have the same length")
    offsets = np.arange(-half_width_px, half_width_px + 1e-9, step_px)
    if len(points) == 0:
        return offsets, np.zeros((0, len(offsets)), np.float32)
    src = np.asarray(image, dtype=np.float32)
    # cv2.remap takes maps of fewer than 32767 rows: sample long curves in blocks.
    block = 30000
    profiles = np.empty((len(points), len(offsets)), np.float32)
    for a in range(0, len(points), block):
        b = min(a + block, len(points))
        # (points[:, 0:1] + offsets * normals[:, 0:1]).astype(np.float32), and for v, in C (pipeline/_native.c).
        map_u, map_v = native.profile_maps(np.ascontiguousarray(points[a:b]), np.ascontiguousarray(normals[a:b]),
                                           np.ascontiguousarray(offsets))
        profiles[a:b] = cv2.remap(src, map_u, map_v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
    return offsets, profiles


def noise_level(image: np.ndarray, mask: np.ndarray | None = None) -> float:
    """Robust std of pixel-to-pixel differences (``1.4826 MAD / sqrt 2``), in grey levels."""
    # Every third row is plenty for a median and a third of the cost.
    image = np.asarray(image)
    integer = image.dtype == np.uint8
    # The differences in one pass (8-bit: subtracted as int16 without an int16 copy of the rows first).
    rows = image[::3] if integer else np.asarray(image[::3], dtype=np.float32)
    diff = np.subtract(rows[:, 1:], rows[:, :-1], dtype=np.int16 if integer else np.float32)
    if mask is not None:
        mask = mask[::3]
        diff = diff[(mask[:, 1:] > 0) & (mask[:, :-1] > 0)]
    diff = diff.ravel()[::3]
    if diff.size == 0:
        return 0.0
    if integer:
        # 8-bit differences are integers: both medians by counting, exactly np.median's
        # values (the middle pair's mean), in a pass instead of two partitions.
        twice_median = int(2 * _median_of_integers(diff))
        mad = np.float32(_median_of_integers(np.abs(2 * diff.astype(np.int32) - twice_median)) / 2)
    else:
        mad = np.median(np.abs(diff - np.median(diff)))
    return float(1.4826 * mad / np.sqrt(2.0))


def _median_of_integers(values: np.ndarray) -> float:
    """``np.median`` of an integer array, from its histogram: the mean of its middle pair."""
    lo, hi = values_at_ranks(values, [(values.size - 1) // 2, values.size // 2])
    return float(lo + hi) / 2


def band_contrast(offsets: np.ndarray, profiles: np.ndarray, core_px: float, side_px: tuple[float, float],
                  percentile: float = 50.0):
    """How much darker the band at the seam is than *both* its sides.

    Parameters
    ----------
    offsets, profiles : from :func:`normal_profiles`
    core_px : float
        The band is the darkest sample within ``|offset| <= core_px``.
    side_px : (float, float)
        Each side's level is taken over ``side_px[0] <= |offset| <= side_px[1]``.
    percentile : float
        ... as this percentile of the samples there (50: the median; higher
        keeps the plate's level where a widening gap reaches into the range).

    Returns
    -------
    contrast : ndarray, shape (N,)
        ``min(left, right) - band`` (positive for a dark band between brighter sides).
    band, left, right : ndarray, shape (N,)
    """
    core = np.abs(offsets) <= core_px
    left_sel = (offsets <= -side_px[0]) & (offsets >= -side_px[1])
    right_sel = (offsets >= side_px[0]) & (offsets <= side_px[1])
    band = profiles[:, core].min(axis=1)
    left = np.percentile(profiles[:, left_sel], percentile, axis=1)
    right = np.percentile(profiles[:, right_sel], percentile, axis=1)
    return np.minimum(left, right) - band, band, left, right


def gap_width(offsets: np.ndarray, profiles: np.ndarray, side_px: tuple[float, float],
              along_px: int = 5) -> tuple[np.ndarray, dict]:
    """Gap width across the seam from the area of the dark band, in px.

    The optics blur the gap but keep its *area* below the plate level, so
    ``width = integral(side - I) / (side - floor)`` holds for gaps narrower
    than a pixel too, given the gap's true floor intensity. The floor is
    taken where the band is darkest along the seam (the 90th percentile of
    the band depth): where the gap is resolved there, the widths are
    unbiased; where it is nowhere resolved (about 1.5 px or less everywhere),
    the floor is too bright and the widths come out too large.

    Parameters
    ----------
    offsets, profiles : from :func:`normal_profiles` (along a seam, in order)
    side_px : (float, float)
        Range of ``|offset|`` that is plate on each side.
    along_px : int
        Profiles are averaged over this many neighbours along the seam
        first (odd), to beat texture noise down.

    Returns
    -------
    width : ndarray, shape (N,)
        Gap width in px.
    info : dict
        ``floor_depth`` (grey levels), ``fwhm_px`` (N,) full width at half
        depth for comparison.
    """
    n = len(profiles)
    if n == 0:
        return np.zeros(0), {"floor_depth": 0.0, "fwhm_px": np.zeros(0)}
    k = max(1, int(along_px) | 1)
    if k > 1 and n >= k:
        # Running mean along the seam (axis 0), edges repeated.
        padded = np.pad(np.asarray(profiles, np.float64), ((k // 2 + 1, k // 2), (0, 0)), mode="edge")
        padded[0] = 0.0
        csum = np.cumsum(padded, axis=0)
        profiles = (csum[k:] - csum[:-k]) / k
    step = float(offsets[1] - offsets[0]) if len(offsets) > 1 else 1.0
    side_sel = (np.abs(offsets) >= side_px[0]) & (np.abs(offsets) <= side_px[1])
    side = np.median(profiles[:, side_sel], axis=1)
    depth = side[:, None] - profiles
    inner = np.abs(offsets) < side_px[0]
    peak = depth[:, inner].max(axis=1)
    floor_depth = float(np.percentile(peak, 90))
    if floor_depth <= 0:
        return np.zeros(n), {"floor_depth": floor_depth, "fwhm_px": np.zeros(n)}
    width = depth[:, inner].sum(axis=1) * step / floor_depth
    half = depth[:, inner] >= (peak / 2)[:, None]
    fwhm = half.sum(axis=1) * step
    return np.clip(width, 0.0, None), {"floor_depth": floor_depth, "fwhm_px": fwhm}
