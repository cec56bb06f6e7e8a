"""Step edges and the vertical faces above and below them: a tee's junction seen without a dark line.

Where a tee's wall (the platband standing on edge) meets its plate, the
camera sees a *step*: the lit plate on one side, the wall's face, at another
brightness, on the other. With no root gap, or one narrower than the blur,
there is no dark line for a valley filter to find. What makes the step a
junction and not any other edge is geometry: a wall stands on the plate, so
its top edge runs along the junction at one height all the way, and a
plate's outer edge has its side face hanging below it, as tall as the plate
is thick.

- :func:`step_edge_chains`: long chains of Canny edges, thresholds relative
  to the image's own gradient level (texture), not to a constant;
- :func:`locate_steps`: the step's sub-pixel position on each profile across
  it, or the centre of the notch a resolved root gap makes there;
- :func:`vertical_edge_share`: with a camera, how much of a line has a
  parallel edge at one height above (a wall's top) or below it (a hanging
  face's foot).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..kernels import native
from ..units import MM
from .edges import gradient_magnitude, pixel_gradient
from .skeleton import join_chains, skeleton_chains, split_at_corners

__all__ = ["StepEdges", "step_edge_chains", "StepProfile", "locate_steps", "vertical_edge_share", "vertical_edge_at"]


@dataclass
class StepEdges:
    """Edge chains of an image and its gradient level.

    Attributes
    ----------
    chains : list of ndarray, shape (N, 2)
        Ordered ``(u, v)`` chains, longest first.
    level : float
        Median gradient magnitude of the image (grey levels per pixel): the
        texture's, against which edges are judged.
    """

    chains: list
    level: float


def step_edge_chains(image: np.ndarray, min_length_px: float, max_gap_px: float, sigma_px: float = 1.0,
                     high_k: float = 6.0, low_k: float = 3.0, max_chains: int = 40) -> StepEdges:
    """Canny edges of ``image`` chained, joined across breaks, at least ``0.4 min_length_px`` long.

    Parameters
    ----------
    image : ndarray, shape (H, W)
    min_length_px : float
        The shortest seam; pieces shorter than a quarter of it are texture.
    max_gap_px : float
        Breaks up to this long are bridged (:func:`pipeline.stages.skeleton.join_chains`).
    sigma_px : float
        Gaussian smoothing before the derivatives.
    high_k, low_k : float
        Canny's hysteresis thresholds in units of the image's median gradient:
        texture's edges are at that level, a plate's or a wall's far above it.
    max_chains : int

    Returns
    -------
    StepEdges
    """
    smooth = cv2.GaussianBlur(np.asarray(image, np.float32), (0, 0), sigma_px)
    dx, dy = pixel_gradient(smooth)
    level = float(np.median(gradient_magnitude(dx, dy)))
    # Canny takes integer derivatives: a sixteenth of a grey level per pixel keeps the thresholds' precision.
    scale = 16.0
    ix, iy = (np.clip(np.rint(d * scale), -32767, 32767).astype(np.int16) for d in (dx, dy))
    edges = cv2.Canny(ix, iy, low_k * level * scale, high_k * level * scale, L2gradient=True)
    _, chains = skeleton_chains(edges, 0.5 * min_length_px, 0.25 * min_length_px, max_paths=max_chains)
    # An edge chain turns at a plate's or a wall's corner onto the next edge: cut there, so that
    # one line is one edge (join_chains joins only pieces that continue each other).
    chains = [piece for chain in chains for piece in split_at_corners(chain)]
    chains = join_chains(chains, max_gap_px)
    return StepEdges([c for c in chains if len(c) >= 0.4 * min_length_px], level)


@dataclass
class StepProfile:
    """A step located on each profile across a line (offsets along the normal, px).

    Attributes
    ----------
    centre : ndarray, shape (N,)
        The junction's offset: the step's half-level crossing, or the
        centre of the notch where a root gap is resolved (NaN: not found).
    step_centre : ndarray, shape (N,)
        The step's half-level crossing alone, the steepest where it crosses
        more than once (NaN: none).
    near_level, far_level : ndarray, shape (N,)
        Levels on the negative and the positive side (medians beyond the edge).
    step : ndarray, shape (N,)
        ``far_level - near_level``.
    notch : ndarray, shape (N,), bool
        A dark notch below both sides was found (a root gap wider than the blur).
    width : ndarray, shape (N,)
        The notch's width where found, else 0 (px).
    spread : ndarray, shape (N,)
        The step's width: its height over its steepest slope within ``+-side_px``
        (px; a blurred edge's is ``sqrt(2 pi)`` sigma, a shadow's penumbra wider).
    """

    centre: np.ndarray
    step_centre: np.ndarray
    near_level: np.ndarray
    far_level: np.ndarray
    step: np.ndarray
    notch: np.ndarray
    width: np.ndarray
    spread: np.ndarray


def _crossings(offsets: np.ndarray, sub: np.ndarray, level: np.ndarray) -> np.ndarray:
    """Offsets where each row of ``sub`` crosses its ``level`` between neighbouring samples (NaN: none there)."""
    a, b = sub[:, :-1], sub[:, 1:]
    lv = level[:, None]
    change = (a >= lv) != (b >= lv)
    with np.errstate(divide="ignore", invalid="ignore"):
        at = offsets[None, :-1] + (lv - a) / (b - a) * (offsets[1] - offsets[0])
    return np.where(change, at, np.nan)


def _row_median(values: np.ndarray) -> np.ndarray:
    """``np.median(values, axis=1)``, the same values, by one sort of the rows: a third of its time on
    rows of a few dozen samples (its partition per row costs more than sorting them). Rows with a
    NaN, and no columns, are left to ``np.median``."""
    n = values.shape[1]
    if n == 0 or np.isnan(values).any():
        return np.median(values, axis=1)
    ordered = np.sort(values, axis=1)
    # np.median takes the mean of the two middle values: (a + b) / 2, which is 0.5 (a + b) exactly.
    return ordered[:, n // 2] if n % 2 else 0.5 * (ordered[:, n // 2 - 1] + ordered[:, n // 2])


def _step_rows_numpy(offs: np.ndarray, sub: np.ndarray, near_level: np.ndarray, far_level: np.ndarray,
                     notch_depth: float):
    """:func:`locate_steps`' search along each profile in NumPy (``native.step_rows`` computes the same
    values; this is its reference, and the path for profiles with NaN):
    ``(centre, step_centre, notch, width, spread)``."""
    rows = np.arange(len(sub))
    k_min = np.argmin(sub, axis=1)
    floor = sub[rows, k_min]
    at_min = offs[k_min][:, None]
    mids = offs[None, :-1]
    with np.errstate(all="ignore"):
        # A root gap resolved: its two edges half-way between the floor and each side, the last
        # crossing before the floor and the first after it.
        left = _crossings(offs, sub, 0.5 * (near_level + floor))
        left = np.max(np.where((mids < at_min) & np.isfinite(left), left, -np.inf), axis=1)
        right = _crossings(offs, sub, 0.5 * (far_level + floor))
        right = np.min(np.where((mids >= at_min) & np.isfinite(right), right, np.inf), axis=1)
        # A bare step: where it crosses half-way most steeply (a wall's striped texture crosses the
        # half-level too, but in smaller steps; the crossing nearest the line would let it walk
        # into the texture).
        half = _crossings(offs, sub, 0.5 * (near_level + far_level))
    # The floor is reached in one descent from the plate's side: a dark streak of the wall's texture
    # beyond the step is reached only after the profile has risen back to the wall's level.
    # (From the notch's near edge, its half-level crossing, to the floor.)
    descent = (offs[None, :] >= left[:, None]) & (np.arange(sub.shape[1])[None, :] <= k_min[:, None])
    from_edge = np.where(descent, sub, np.inf)
    with np.errstate(invalid="ignore"):
        rise = np.where(descent, from_edge - np.minimum.accumulate(from_edge, axis=1), 0.0)
    one_descent = rise.max(axis=1) < notch_depth
    notch = ((floor <= np.minimum(near_level, far_level) - notch_depth) & np.isfinite(left) & np.isfinite(right)
             & one_descent)
    seen = np.isfinite(half).any(axis=1)
    steepness = np.abs(np.diff(sub, axis=1))
    steepest = np.argmax(np.where(np.isfinite(half), steepness, -1.0), axis=1)
    step_at = np.where(seen, half[rows, steepest], np.nan)
    with np.errstate(invalid="ignore"):
        centre = np.where(notch, 0.5 * (left + right), step_at)
        width = np.where(notch, right - left, 0.0)
    slope = np.abs(np.diff(sub, axis=1)).max(axis=1) / (offs[1] - offs[0])
    with np.errstate(divide="ignore", invalid="ignore"):
        spread = np.abs(far_level - near_level) / slope
    return centre, step_at, notch, width, spread


def locate_steps(offsets: np.ndarray, profiles: np.ndarray, side_px: float, notch_depth: float) -> StepProfile:
    """The step on each profile: its half-level crossing, or the notch's centre.

    Parameters
    ----------
    offsets : ndarray, shape (K,)
        Uniform offsets along the normal, symmetric about 0.
    profiles : ndarray, shape (N, K)
    side_px : float
        The levels are medians beyond ``+-side_px``; the step and the notch are
        looked for within ``+-side_px``.
    notch_depth : float
        A minimum at least this far below the darker side is a notch: a root
        gap wide enough to be seen dark between the plate's edge and the wall.

    Returns
    -------
    StepProfile
    """
    offsets = np.asarray(offsets, np.float64)
    profiles = np.asarray(profiles, np.float64).reshape(-1, len(offsets))
    near_level = _row_median(profiles[:, offsets <= -side_px])
    far_level = _row_median(profiles[:, offsets >= side_px])
    inner = np.abs(offsets) < side_px
    offs, sub = offsets[inner], profiles[:, inner]
    if len(offs) >= 2 and not (np.isnan(sub).any() or np.isnan(near_level).any() or np.isnan(far_level).any()):
        # Each profile's search in C (pipeline/_native.c, step_rows): _step_rows_numpy's values.
        out = np.empty((len(sub), 5))
        native.step_rows(np.ascontiguousarray(offs), np.ascontiguousarray(sub), near_level, far_level,
                         float(notch_depth), out)
        centre, step_at, notch, width, spread = out[:, 0], out[:, 1], out[:, 2] > 0.5, out[:, 3], out[:, 4]
    else:
        centre, step_at, notch, width, spread = _step_rows_numpy(offs, sub, near_level, far_level, notch_depth)
    return StepProfile(centre=centre, step_centre=step_at, near_level=near_level, far_level=far_level,
                       step=far_level - near_level, notch=notch, width=width, spread=spread)


def vertical_edge_share(grey: np.ndarray, plane, points: np.ndarray, heights_mm: np.ndarray, threshold: float,
                        clear_px: float, tolerance: float = 0.02, scale: float = 1.0,
                        peaks: bool = False) -> tuple[float, float]:
    """The height at which most of a line has a parallel edge along the vertical, and that share.

    Each point of the line (on the seam plane) is raised by every height in
    ``heights_mm`` (negative: lowered), projected, and the image read there;
    the derivative along that path, per pixel, is an edge where it exceeds
    ``threshold`` (with ``peaks``, only where it also peaks: a blurred step's
    tail falls away from it above the threshold for a few pixels, so an edge
    looked for that close to the line must be a peak of its own). A wall standing on the line has its top edge at one
    height everywhere; a face hanging from a plate's edge has its foot at the
    table. Edges closer than ``clear_px`` to the line (its own step) are not
    counted.

    Parameters
    ----------
    grey : ndarray, shape (H, W)
    plane : pipeline.plane.SeamPlane
    points : ndarray, shape (N, 2)
        Pixels of the line (of ``grey``, an image reduced by ``scale``).
    heights_mm : ndarray, shape (J,)
        Increasing heights to try, mm (all of one sign).
    threshold : float
        Least derivative of an edge, grey levels per pixel.
    clear_px : float
    tolerance : float
        Relative height tolerance: the edge counts at ``h`` if found within
        ``h (1 +- tolerance)`` (perspective and the plane's height are not exact).
    scale : float
        ``grey``'s reduction from the camera's image.
    peaks : bool

    Returns
    -------
    height_mm : float
        The height with the largest share (NaN if none).
    share : float
        Fraction of the points with an edge of one sign there.
    """
    pts = np.asarray(points, np.float64)
    heights = np.asarray(heights_mm, np.float64)
    if len(pts) == 0 or len(heights) < 2:
        return float("nan"), 0.0
    mids, edges, ok = _vertical_edges(grey, plane, pts, heights, threshold, clear_px, scale, peaks)
    lo = np.searchsorted(mids, np.minimum(mids * (1 - tolerance), mids * (1 + tolerance)), side="left")
    hi = np.searchsorted(mids, np.maximum(mids * (1 - tolerance), mids * (1 + tolerance)), side="right")
    # Only points whose path reaches that height inside the image vote there.
    cum_ok = np.concatenate([np.zeros((len(pts), 1)), np.cumsum(ok, axis=1)], axis=1)
    votes = ((cum_ok[:, hi] - cum_ok[:, lo]) > 0).sum(axis=0)
    best_h, best_share = float("nan"), 0.0
    for edge in edges:
        # An edge anywhere within the tolerance of a height counts there (a running "any" over the bins).
        cum = np.concatenate([np.zeros((len(pts), 1)), np.cumsum(edge, axis=1)], axis=1)
        near = (cum[:, hi] - cum[:, lo]) > 0
        share = np.where(votes >= 0.5 * len(pts), near.sum(axis=0) / np.maximum(votes, 1), 0.0)
        j = int(np.argmax(share))
        if share[j] > best_share:
            best_h, best_share = float(mids[j]), float(share[j])
    return best_h, best_share


def vertical_edge_at(grey: np.ndarray, plane, points: np.ndarray, height_mm: float, threshold: float,
                     clear_px: float, tolerance: float = 0.02, scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Per point of a line: whether an edge lies along its vertical at ``height_mm`` (within ``tolerance``).

    The test :func:`vertical_edge_share` counts over a line, point by point
    at one height: where a wall of that height stands on the line, its top
    edge is there. Arguments as there.

    Returns
    -------
    edge, seen : ndarray of bool, shape (N,)
        The edge found; the path at that height inside the image (where it is
        not, nothing is known).
    """
    pts = np.asarray(points, np.float64)
    if len(pts) == 0 or not np.isfinite(height_mm) or height_mm <= 0:
        return np.zeros(len(pts), bool), np.zeros(len(pts), bool)
    heights = np.linspace((1.0 - tolerance) * height_mm, (1.0 + tolerance) * height_mm, 6)
    _, edges, ok = _vertical_edges(grey, plane, pts, heights, threshold, clear_px, scale, False)
    return (edges[0] | edges[1]).any(axis=1), ok.all(axis=1)


def _vertical_edges(grey, plane, pts, heights, threshold, clear_px, scale, peaks):
    """Edges (derivative above ``threshold``, peaks only if ``peaks``) along each point's vertical, per sign:
    ``(mids, [rising, falling], ok)``."""
    if not (np.diff(heights) > 0).all():
        raise ValueError("heights_mm must be increasing")
    full = (pts + 0.5) * scale - 0.5
    world = plane.camera.pixel_to_plane(full, plane.z_m)
    raised = world[:, None, :] + heights[None, :, None] * np.array([0.0, 0.0, MM])
    uv = plane.camera.project(raised.reshape(-1, 3)).reshape(len(pts), len(heights), 2)
    uv = (uv + 0.5) / scale - 0.5
    h, w = grey.shape
    inside = (uv[..., 0] >= 0) & (uv[..., 0] <= w - 1) & (uv[..., 1] >= 0) & (uv[..., 1] <= h - 1)
    inside &= np.isfinite(world[:, :1])
    values = cv2.remap(np.asarray(grey, np.float32), np.nan_to_num(uv[..., 0]).astype(np.float32),
                       np.nan_to_num(uv[..., 1]).astype(np.float32), cv2.INTER_LINEAR,
                       borderMode=cv2.BORDER_REPLICATE).astype(np.float64)
    steps_px = np.linalg.norm(np.diff(uv, axis=1), axis=2)
    derivative = np.diff(values, axis=1) / np.maximum(steps_px, 1e-6)
    ok = inside[:, 1:] & inside[:, :-1] & (steps_px > 0)
    # Clear of the line's own step: farther from it than clear_px in the image.
    ok &= np.linalg.norm(0.5 * (uv[:, 1:] + uv[:, :-1]) - pts[:, None, :], axis=2) > clear_px
    pad = np.full((len(pts), 1), -np.inf)
    edges = []
    for sign in (1.0, -1.0):
        signed = sign * derivative
        edge = ok & (signed > threshold)
        if peaks:
            edge &= (signed >= np.hstack([pad, signed[:, :-1]])) & (signed >= np.hstack([signed[:, 1:], pad]))
        edges.append(edge)
    return 0.5 * (heights[1:] + heights[:-1]), edges, ok
