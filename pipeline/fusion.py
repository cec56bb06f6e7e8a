"""One seam from several views: per-view seams in table millimetres fused along a coarse path.

A seam longer than one camera view is scanned: the camera stops along a
coarse path (a wide view's detection, or the drawing's nominal path), the
seam is detected in each close-up and mapped to the table plane
(:func:`pipeline.plane.seam_to_plane_mm`), and :func:`fuse_views` joins the
pieces into one path:

1. every view's points are written as ``(s, d)``: arc length along the
   coarse path and signed offset across it (left of travel positive), so
   that views are ordered and compared at the same stations whatever the
   seam's shape;
2. ends cut by the frame (``truncated``) lose ``end_trim_mm``: the detector
   reads only one flank of the gap there;
3. outlier views are rejected: two views that overlap by at least
   ``min_overlap_mm`` disagree when their median offset difference there
   exceeds ``outlier_mm``; the view with the most disagreements (net of
   agreements; ties: the one farther from the coarse path) is dropped,
   until no two kept views disagree;
4. an end of a kept view that other views reach beyond is not the seam's
   real end (the detector lost the seam there, behind the torch or in the
   frame's corner): it is trimmed as well;
5. on a grid of ``step_mm`` over the kept views' union, the offsets and gap
   widths are averaged with weights that ramp up over ``blend_mm`` from a
   view's trimmed ends (a smooth hand-over, no step where a view stops);
   where three or more views cover a station, those farther than
   ``outlier_mm`` from their median are left out there;
6. stretches no view covers are bridged linearly and reported
   (``holes_mm``): the path is one piece, and the record says where it
   was not seen.

Image-free and simulator-free: numpy only.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["ViewSeam", "FusedSeam", "fuse_views", "PolylineFrame"]


@dataclass
class ViewSeam:
    """The seam one view found, on the table plane.

    Attributes
    ----------
    points_mm : ndarray, shape (N, 2), float64
        Table (x, y), mm, in the detector's order.
    gap_mm : ndarray, shape (N,), float64
        Gap width at each point, mm.
    truncated : (bool, bool)
        Whether the first and last point are cut by the image border.
    view : int
        Index of the view (its stop along the scan).
    """

    points_mm: np.ndarray
    gap_mm: np.ndarray
    truncated: tuple[bool, bool] = (False, False)
    view: int = 0

    def __post_init__(self):
        self.points_mm = np.asarray(self.points_mm, dtype=np.float64).reshape(-1, 2)
        self.gap_mm = np.asarray(self.gap_mm, dtype=np.float64).reshape(-1)
        if len(self.gap_mm) != len(self.points_mm):
            raise ValueError(f"ViewSeam: {len(self.points_mm)} points but {len(self.gap_mm)} gap widths")
        self.truncated = (bool(self.truncated[0]), bool(self.truncated[1]))


@dataclass
class FusedSeam:
    """The fused seam and what became of each view.

    Attributes
    ----------
    points_mm : ndarray, shape (K, 2)
        The seam, ``step_mm`` apart along the coarse path, in its direction.
    gap_mm : ndarray, shape (K,)
    arc_mm : ndarray, shape (K,)
        Each point's arc length along the coarse path (0 at its first point;
        negative before it), increasing.
    views_per_station : ndarray, shape (K,), int
        How many kept views measured each station (0 inside a hole).
    kept : list of int
        Views used, by ``ViewSeam.view``.
    rejected : dict of int -> str
        Views left out and why.
    spans_mm : dict of int -> (float, float)
        Arc-length stretch each kept view contributed (after trimming).
    holes_mm : list of (float, float)
        Stretches between the first and last station that no view covered.
    """

    points_mm: np.ndarray
    gap_mm: np.ndarray
    arc_mm: np.ndarray
    views_per_station: np.ndarray
    kept: list = field(default_factory=list)
    rejected: dict = field(default_factory=dict)
    spans_mm: dict = field(default_factory=dict)
    holes_mm: list = field(default_factory=list)

    @property
    def missing_mm(self) -> float:
        """Total length of the holes."""
        return float(sum(b - a for a, b in self.holes_mm))


class PolylineFrame:
    """Arc length and signed offset along a polyline, extended straight beyond both ends.

    Parameters
    ----------
    points : ndarray, shape (M, 2)
        The coarse path, mm; consecutive points distinct.
    extend_mm : float
        Length of the straight extensions along the end tangents, so that
        points beyond an end get an arc length below 0 or above the length.
    """

    def __init__(self, points, extend_mm: float):
        points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        keep = np.concatenate([[True], np.linalg.norm(np.diff(points, axis=0), axis=1) > 1e-9])
        points = points[keep]
        if len(points) < 2:
            raise ValueError("PolylineFrame: the coarse path needs at least 2 distinct points")
        start_dir = _unit(points[0] - points[1])
        end_dir = _unit(points[-1] - points[-2])
        self.vertices = np.vstack([points[0] + extend_mm * start_dir, points, points[-1] + extend_mm * end_dir])
        segments = np.diff(self.vertices, axis=0)
        self.lengths = np.linalg.norm(segments, axis=1)
        self.tangents = segments / self.lengths[:, None]
        self.normals = np.column_stack([-self.tangents[:, 1], self.tangents[:, 0]])
        self.arc = np.concatenate([[0.0], np.cumsum(self.lengths)]) - extend_mm  # 0 at the path's first point
        self.length_mm = float(self.arc[-2])  # of the path itself, without the extensions

    def to_arc(self, points) -> tuple[np.ndarray, np.ndarray]:
        """``(s, d)`` of each point: arc length at its nearest point on the polyline and signed offset."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        rel = points[:, None, :] - self.vertices[None, :-1, :]
        along = np.clip(np.einsum("psk,sk->ps", rel, self.tangents), 0.0, self.lengths[None, :])
        foot = self.vertices[None, :-1, :] + along[..., None] * self.tangents[None]
        dist = np.linalg.norm(points[:, None, :] - foot, axis=2)
        seg = np.argmin(dist, axis=1)
        rows = np.arange(len(points))
        s = self.arc[seg] + along[rows, seg]
        d = np.einsum("pk,pk->p", rel[rows, seg], self.normals[seg])
        return s, d

    def from_arc(self, s, d) -> np.ndarray:
        """Table points at arc length ``s`` and offset ``d`` (the inverse of :meth:`to_arc`)."""
        s = np.asarray(s, dtype=np.float64).reshape(-1)
        seg = np.clip(np.searchsorted(self.arc, s, side="right") - 1, 0, len(self.lengths) - 1)
        base = self.vertices[seg] + (s - self.arc[seg])[:, None] * self.tangents[seg]
        return base + np.asarray(d, dtype=np.float64).reshape(-1)[:, None] * self.normals[seg]


def _unit(vector: np.ndarray) -> np.ndarray:
    return vector / np.linalg.norm(vector)


@dataclass
class _Piece:
    """One view in path coordinates: increasing ``s``, offsets ``d``, gap, and which ends are cut."""

    view: int
    s: np.ndarray
    d: np.ndarray
    gap: np.ndarray
    cut: list  # [start, end]: not a real seam end (trimmed, blended)

    def at(self, grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.interp(grid, self.s, self.d), np.interp(grid, self.s, self.gap)

    def trim(self, start_mm: float, end_mm: float) -> "_Piece":
        keep = (self.s >= self.s[0] + start_mm) & (self.s <= self.s[-1] - end_mm)
        return _Piece(self.view, self.s[keep], self.d[keep], self.gap[keep], list(self.cut))


def _piece(view: ViewSeam, frame: PolylineFrame) -> _Piece | None:
    good = np.isfinite(view.points_mm).all(axis=1)
    if good.sum() < 2:
        return None
    s, d = frame.to_arc(view.points_mm[good])
    gap = view.gap_mm[good]
    gap = np.where(np.isfinite(gap), gap, np.nanmedian(gap) if np.isfinite(gap).any() else 0.0)
    cut = list(view.truncated)
    if s[-1] < s[0]:  # detected against the path's direction
        s, d, gap, cut = s[::-1], d[::-1], gap[::-1], cut[::-1]
    # Keep the part that advances along the path: a point that doubles back
    # (a hook at a frame corner) would give a station two offsets.
    ahead = s > np.concatenate([[-np.inf], np.maximum.accumulate(s)[:-1]])
    s, d, gap = s[ahead], d[ahead], gap[ahead]
    return _Piece(view.view, s, d, gap, cut) if len(s) >= 2 else None


def _disagreement(a: _Piece, b: _Piece, step_mm: float, min_overlap_mm: float) -> float | None:
    """Median offset difference where two pieces overlap; None when they overlap too little."""
    lo, hi = max(a.s[0], b.s[0]), min(a.s[-1], b.s[-1])
    if hi - lo < min_overlap_mm:
        return None
    grid = np.arange(lo, hi, step_mm)
    return float(np.median(np.abs(a.at(grid)[0] - b.at(grid)[0])))


def _reject_outliers(pieces: list[_Piece], step_mm: float, outlier_mm: float, min_overlap_mm: float) -> dict:
    """Drop views that disagree with their overlapping neighbours; returns ``{view: reason}``."""
    rejected = {}
    pairs = {}
    for i, a in enumerate(pieces):
        for b in pieces[i + 1:]:
            value = _disagreement(a, b, step_mm, min_overlap_mm)
            if value is not None:
                pairs[(a.view, b.view)] = value
    while True:
        alive = [p for p in pieces if p.view not in rejected]
        score, worst = {}, {}
        for p in alive:
            mine = [(v, other) for (x, y), v in pairs.items() for me, other in ((x, y), (y, x))
                    if me == p.view and other not in rejected]
            bad = [v for v, _ in mine if v > outlier_mm]
            if bad:
                score[p.view] = (len(bad) - (len(mine) - len(bad)), float(np.median(np.abs(p.d))))
                worst[p.view] = max(bad)
        if not score:
            return rejected
        view = max(score, key=lambda v: score[v])
        rejected[view] = (f"disagrees with the views it overlaps by up to {worst[view]:.2f} mm "
                          f"(outlier_mm {outlier_mm:g})")


def _weights(piece: _Piece, grid: np.ndarray, blend_mm: float) -> np.ndarray:
    """1 inside, ramping down to a small floor over ``blend_mm`` towards each cut end."""
    w = np.ones_like(grid)
    if blend_mm > 0:
        if piece.cut[0]:
            w = np.minimum(w, (grid - piece.s[0]) / blend_mm)
        if piece.cut[1]:
            w = np.minimum(w, (piece.s[-1] - grid) / blend_mm)
    return np.clip(w, 1e-3, 1.0)


def fuse_views(views: list[ViewSeam], reference_mm, step_mm: float = 1.0, outlier_mm: float = 1.5,
               end_trim_mm: float = 5.0, blend_mm: float = 10.0, min_overlap_mm: float = 5.0) -> FusedSeam:
    """Fuse per-view seams into one seam along a coarse path.

    Parameters
    ----------
    views : list of ViewSeam
        The seam each view found, table mm (views that found none are left out).
    reference_mm : ndarray, shape (M, 2)
        The coarse path the views were taken along, in travel order, mm.
    step_mm : float
        Station spacing along the coarse path.
    outlier_mm : float
        Median offset difference over an overlap beyond which two views disagree.
    end_trim_mm : float
        Length cut from each end that is not a real seam end.
    blend_mm : float
        Length over which a view's weight ramps up from a cut end.
    min_overlap_mm : float
        Shortest overlap over which two views are compared.

    Returns
    -------
    FusedSeam

    Raises
    ------
    ValueError
        Bad arguments, or no view with at least 2 points left to fuse.
    """
    for name, value in (("step_mm", step_mm), ("outlier_mm", outlier_mm)):
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"fuse_views: {name} must be > 0, got {value!r}")
    for name, value in (("end_trim_mm", end_trim_mm), ("blend_mm", blend_mm), ("min_overlap_mm", min_overlap_mm)):
        if not (np.isfinite(value) and value >= 0):
            raise ValueError(f"fuse_views: {name} must be >= 0, got {value!r}")
    longest = max((np.linalg.norm(np.diff(v.points_mm, axis=0), axis=1).sum() for v in views
                   if len(v.points_mm) > 1), default=0.0)
    frame = PolylineFrame(reference_mm, extend_mm=longest + 10.0 * step_mm)
    rejected: dict = {}
    pieces = []
    for view in views:
        piece = _piece(view, frame)
        if piece is not None:
            # The frame cuts the detector's reading of a flank: those ends go first.
            piece = piece.trim(end_trim_mm if piece.cut[0] else 0.0, end_trim_mm if piece.cut[1] else 0.0)
        if piece is None or len(piece.s) < 2:
            rejected[view.view] = "fewer than 2 points on the path after trimming its cut ends"
            continue
        pieces.append(piece)
    rejected.update(_reject_outliers(pieces, step_mm, outlier_mm, min_overlap_mm))
    pieces = [p for p in pieces if p.view not in rejected]
    if not pieces:
        raise ValueError("fuse_views: no view left to fuse (" + "; ".join(f"view {k}: {v}" for k, v in
                                                                           sorted(rejected.items())) + ")")

    # An end another view reaches beyond is where this view lost the seam, not the seam's end.
    first, last = min(p.s[0] for p in pieces), max(p.s[-1] for p in pieces)
    trimmed = []
    for p in pieces:
        interior = [not p.cut[0] and p.s[0] > first + end_trim_mm, not p.cut[1] and p.s[-1] < last - end_trim_mm]
        q = p.trim(end_trim_mm if interior[0] else 0.0, end_trim_mm if interior[1] else 0.0)
        q.cut = [p.cut[0] or interior[0], p.cut[1] or interior[1]]
        if len(q.s) >= 2:
            trimmed.append(q)
        else:
            rejected[p.view] = "fewer than 2 points on the path after trimming its ends"
    pieces = trimmed
    if not pieces:
        raise ValueError("fuse_views: no view left to fuse after trimming")

    first, last = min(p.s[0] for p in pieces), max(p.s[-1] for p in pieces)
    grid = np.arange(first, last, step_mm)
    grid = np.append(grid, last) if last - grid[-1] > 1e-6 * step_mm else grid
    offsets = np.full((len(pieces), len(grid)), np.nan)
    gaps = np.full_like(offsets, np.nan)
    weights = np.zeros_like(offsets)
    for k, p in enumerate(pieces):
        inside = (grid >= p.s[0]) & (grid <= p.s[-1])
        offsets[k, inside], gaps[k, inside] = p.at(grid[inside])
        weights[k, inside] = _weights(p, grid[inside], blend_mm)
    count = (weights > 0).sum(axis=0)
    # Where three or more views meet, one that strays from their median there is left out.
    crowded = count >= 3
    if crowded.any():
        median = np.nanmedian(np.where(weights[:, crowded] > 0, offsets[:, crowded], np.nan), axis=0)
        stray = np.abs(np.nan_to_num(offsets[:, crowded]) - median[None, :]) > outlier_mm
        weights[:, crowded] = np.where(stray, 0.0, weights[:, crowded])
    total = weights.sum(axis=0)
    covered = total > 0
    with np.errstate(invalid="ignore", divide="ignore"):
        d = np.nansum(weights * np.nan_to_num(offsets), axis=0) / total
        gap = np.nansum(weights * np.nan_to_num(gaps), axis=0) / total
    d = np.interp(grid, grid[covered], d[covered])
    gap = np.interp(grid, grid[covered], gap[covered])

    holes = []
    padded = np.concatenate([[True], covered, [True]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    for a, b in zip(edges[::2], edges[1::2]):  # runs of uncovered stations, bounded by covered ones
        holes.append((float(grid[a - 1]), float(grid[b])))
    return FusedSeam(points_mm=frame.from_arc(grid, d), gap_mm=gap, arc_mm=grid,
                     views_per_station=(weights > 0).sum(axis=0).astype(int),
                     kept=[p.view for p in pieces], rejected=dict(sorted(rejected.items())),
                     spans_mm={p.view: (float(p.s[0]), float(p.s[-1])) for p in pieces}, holes_mm=holes)
