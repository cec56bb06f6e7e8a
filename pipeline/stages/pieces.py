"""Pieces of one seam: two polylines that continue one another across a break.

A gap's band can break where rust crosses it, where a lit strip takes over one wall
or where the gap narrows below the blur for a stretch; each stretch is then found as
a seam of its own. Two pieces continue one another when one starts where the other's
line, carried on along its end tangent, arrives, heading the same way: the chord
across the break is within ``max_turn_deg`` of both ends' tangents (a smooth curve
turns through twice the chord's angle to either tangent, so the break turns the seam
by at most twice that).
"""

from __future__ import annotations

import numpy as np

__all__ = ["continuation", "end_tangents"]


def end_tangents(points: np.ndarray, reach_px: float) -> tuple[np.ndarray, np.ndarray]:
    """Unit tangents pointing out of a polyline's start and end, each over ``reach_px`` of its length.

    Parameters
    ----------
    points : ndarray, shape (N, 2)
        Ordered ``(u, v)`` pixels, N >= 2.
    reach_px : float
        Length along the polyline over which each end's direction is taken (its last
        pixels wander with the noise).

    Returns
    -------
    out_start, out_end : ndarray, shape (2,)
    """
    pts = np.asarray(points, np.float64)
    steps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    along = np.concatenate([[0.0], np.cumsum(steps)])
    reach = min(reach_px, 0.5 * along[-1])
    i = int(np.searchsorted(along, reach))
    j = int(np.searchsorted(along, along[-1] - reach))
    start = pts[0] - pts[min(max(i, 1), len(pts) - 1)]
    end = pts[-1] - pts[max(min(j, len(pts) - 2), 0)]
    return start / max(np.linalg.norm(start), 1e-12), end / max(np.linalg.norm(end), 1e-12)


def continuation(a: np.ndarray, b: np.ndarray, max_gap_px: float, max_turn_deg: float,
                 reach_px: float) -> tuple[float, bool, bool] | None:
    """Whether polyline ``b`` continues polyline ``a`` across a break, and how.

    Parameters
    ----------
    a, b : ndarray, shape (N, 2)
        Ordered ``(u, v)`` pixels of two pieces.
    max_gap_px : float
        Longest break (the distance between the two facing ends).
    max_turn_deg : float
        Largest angle between the chord across the break and either end's tangent.
    reach_px : float
        Length over which each end's tangent is taken (:func:`end_tangents`).

    Returns
    -------
    (gap_px, a_reversed, b_reversed) or None
        The break's length, and whether each piece is to be reversed so that ``a``
        runs into ``b`` (``a``'s end faces ``b``'s start); None where ``b`` does not
        continue ``a``.
    """
    if len(a) < 2 or len(b) < 2:
        return None
    ta, tb = end_tangents(a, reach_px), end_tangents(b, reach_px)
    ends_a, ends_b = (a[0], a[-1]), (b[0], b[-1])
    cos_turn = np.cos(np.radians(max_turn_deg))
    best = None
    for ia in (0, 1):
        for ib in (0, 1):
            chord = ends_b[ib] - ends_a[ia]
            gap = float(np.linalg.norm(chord))
            if gap > max_gap_px:
                continue
            if gap > 1e-6:
                direction = chord / gap
                # Out of a's end towards b, and into b's end against its outward tangent.
                if np.dot(direction, ta[ia]) < cos_turn or np.dot(-direction, tb[ib]) < cos_turn:
                    continue
            elif np.dot(ta[ia], -tb[ib]) < cos_turn:
                continue
            if best is None or gap < best[0]:
                best = (gap, ia == 0, ib == 1)
    return best
