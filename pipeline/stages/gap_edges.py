"""Sub-pixel gap centre and width from the two edges of the dark band across a seam.

The gap is bounded by two plate edges: going across the seam, the image
steps down from the first plate to the gap floor and up again to the second
plate. The optics blur each step symmetrically, so the point where a
blurred step crosses half-way between its two levels is the edge itself, at
any blur narrower than the gap. Hence, per profile across the seam:

1. the floor: the darkest sample near the predicted centre, and the plateau
   about it (a wide gap's floor is flat black where no light reaches: within
   ``plateau_fraction`` of the range to the plates);
2. each edge first at the steepest descent (left) and ascent (right) within
   ``max_half_width_px`` beyond the plateau's ends, to sub-pixel by a
   parabola through the derivative;
3. each plate level: the median of the profile just beyond that edge;
4. each edge again where the profile crosses half-way between its plate
   level and the floor (linear interpolation between samples);
5. centre ``(left + right) / 2``, width ``right - left``.

The centre is not pulled by a gap floor that is brighter on one side (a lit
wall) the way a darkness-weighted centroid is, and the width is not the
band's full width at half depth of a blurred profile but the distance
between the two steps. A gap narrower than about three blur sigmas never
reaches its floor: the half-way levels are then taken from the shallower
floor seen and the width comes out too large (by ~0.35 px for 3 px at a
blur sigma of 1 px); the centre stays unbiased.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kernels import native

__all__ = ["GapEdges", "locate_gap_edges", "smooth_along"]


@dataclass
class GapEdges:
    """Per-profile result of :func:`locate_gap_edges`, each shape (N,).

    Attributes
    ----------
    centre, left, right : ndarray, float64
        Offsets along the normal (px) of the gap centre and of its two edges
        (``left < right``); NaN where not valid.
    width : ndarray, float64
        ``right - left`` (px).
    floor : ndarray, float64
        Grey level of the gap floor.
    left_level, right_level : ndarray, float64
        Grey levels of the plates beyond each edge.
    depth : ndarray, float64
        ``min(left_level, right_level) - floor``.
    valid : ndarray, bool
        Both edges found and the band darker than both sides.
    left_spread, right_spread : ndarray, float64
        Width of each edge's step (its height over its steepest slope, px):
        about 1 px for a plate's cut edge, more for a shadow's border.
    """

    centre: np.ndarray
    left: np.ndarray
    right: np.ndarray
    width: np.ndarray
    floor: np.ndarray
    left_level: np.ndarray
    right_level: np.ndarray
    depth: np.ndarray
    valid: np.ndarray
    left_spread: np.ndarray
    right_spread: np.ndarray


def locate_gap_edges(offsets: np.ndarray, profiles: np.ndarray, search_px: float, max_half_width_px: float,
                     side_px: float = 4.0, plateau_fraction: float = 0.1) -> GapEdges:
    """Gap edges, centre and width on each profile across a seam.

    Parameters
    ----------
    offsets : ndarray, shape (K,)
        Uniformly spaced offsets along the normal (px), symmetric about 0
        (from :func:`pipeline.stages.profile.normal_profiles`).
    profiles : ndarray, shape (N, K)
        Intensities, one profile per seam point (already averaged along the
        seam where texture is strong, see :func:`smooth_along`).
    search_px : float
        The floor is searched within ``|offset| <= search_px``.
    max_half_width_px : float
        Each edge is searched within this distance of the floor.
    side_px : float
        Width of the window beyond each edge whose median is the plate level.
    plateau_fraction : float
        The floor's plateau (step 1) is the run about the darkest sample within this fraction
        of the range up to the plates' level (0 < f < 1): a tenth, a wide gap's floor flat
        black; more where a floor holds a darker line along one wall.

    Returns
    -------
    GapEdges
    """
    offsets = np.asarray(offsets, dtype=np.float64)
    profiles = np.ascontiguousarray(profiles, dtype=np.float64)
    if profiles.ndim != 2 or profiles.shape[1] != len(offsets):
        raise ValueError(f"profiles must be (N, {len(offsets)}) for {len(offsets)} offsets, got {profiles.shape}")
    if len(offsets) < 5:
        raise ValueError(f"locate_gap_edges needs at least 5 samples across, got {len(offsets)}")
    steps = np.diff(offsets)
    # np.allclose(steps, steps[0]) written out (its generality costs more than the location itself).
    if not (np.abs(steps - steps[0]) <= 1e-8 + 1e-5 * abs(steps[0])).all() or steps[0] <= 0:
        raise ValueError("offsets must be increasing and uniformly spaced")
    if search_px <= 0 or max_half_width_px <= 0 or side_px <= 0:
        raise ValueError("search_px, max_half_width_px and side_px must be > 0")
    if not 0.0 < plateau_fraction < 1.0:
        raise ValueError(f"plateau_fraction must be in (0, 1), got {plateau_fraction!r}")
    out = np.full((len(profiles), 7), np.nan)
    if len(profiles):
        # Steps 1-5 of the module's docstring per profile (pipeline/_native.c, locate).
        native.locate(np.ascontiguousarray(offsets, np.float64), profiles, float(search_px),
                      float(max_half_width_px), float(side_px), out, float(plateau_fraction))
    left, right, floor, left_level, right_level, left_spread, right_spread = out.T
    valid = np.isfinite(left)
    depth = np.minimum(left_level, right_level) - floor
    return GapEdges(centre=0.5 * (left + right), left=left, right=right, width=right - left, floor=floor,
                    left_level=left_level, right_level=right_level, depth=depth, valid=valid,
                    left_spread=left_spread, right_spread=right_spread)


def smooth_along(profiles: np.ndarray, window: int) -> np.ndarray:
    """Running mean of consecutive profiles along the seam (``window`` odd, edges replicated).

    Texture is independent from one point of the seam to the next while the
    gap goes on, so averaging a few neighbours beats the texture down.

    Parameters
    ----------
    profiles : ndarray, shape (N, K)
    window : int
        Number of profiles averaged (odd; 1 returns a copy).

    Returns
    -------
    ndarray, shape (N, K), float64
    """
    profiles = np.asarray(profiles)
    if profiles.dtype != np.float32:
        profiles = profiles.astype(np.float64, copy=False)
    window = max(1, int(window) | 1)
    if window == 1 or len(profiles) < 2:
        return profiles.astype(np.float64)
    # The cumulative sums over the rows, padded with the end rows, in C (pipeline/_native.c, smooth_rows): the
    # same additions as np.cumsum of np.pad(profiles, mode="edge") (tests/test_native_kernels.py).
    return native.smooth_rows(np.ascontiguousarray(profiles), window)
