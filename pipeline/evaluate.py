"""Vision-only evaluation of a detected seam against a ground-truth centreline (pure numpy).

docs/conventions.md, 'Metrics': cross-track error (distance from each detected point to
the truth polyline) as RMSE / p95 / max, x and y error, and coverage (the
farthest arc length reached along the truth, forward, as a fraction of its
length). Works in any unit: pass pixels and truth in pixels, or mm and mm.
"""

from __future__ import annotations

import numpy as np

__all__ = ["project_to_polyline", "evaluate_seam"]


def project_to_polyline(points: np.ndarray, polyline: np.ndarray, chunk: int = 2048):
    """Closest point on a polyline for each point.

    Parameters
    ----------
    points : ndarray, shape (N, 2)
    polyline : ndarray, shape (M, 2), M >= 2
        Vertices in order.
    chunk : int
        Points processed per block (memory ``chunk * M``).

    Returns
    -------
    distance : ndarray, shape (N,)
        Distance to the polyline.
    arc : ndarray, shape (N,)
        Arc length along the polyline of the closest point.
    closest : ndarray, shape (N, 2)
        The closest points.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    poly = np.asarray(polyline, dtype=np.float64)[:, :2]
    if len(poly) < 2:
        raise ValueError(f"the truth polyline needs at least 2 points, got {len(poly)}")
    a, b = poly[:-1], poly[1:]
    ab = b - a
    seg_len2 = np.maximum((ab ** 2).sum(axis=1), 1e-18)
    seg_arc = np.concatenate([[0.0], np.cumsum(np.sqrt((ab ** 2).sum(axis=1)))])[:-1]
    distance = np.empty(len(points))
    arc = np.empty(len(points))
    closest = np.empty((len(points), 2))
    for start in range(0, len(points), chunk):
        p = points[start:start + chunk]
        t = np.clip(((p[:, None, :] - a[None]) * ab[None]).sum(axis=2) / seg_len2[None], 0.0, 1.0)
        q = a[None] + t[:, :, None] * ab[None]
        d2 = ((p[:, None, :] - q) ** 2).sum(axis=2)
        k = np.argmin(d2, axis=1)
        rows = np.arange(len(p))
        distance[start:start + chunk] = np.sqrt(d2[rows, k])
        arc[start:start + chunk] = seg_arc[k] + t[rows, k] * np.sqrt(seg_len2[k])
        closest[start:start + chunk] = q[rows, k]
    return distance, arc, closest


def evaluate_seam(points: np.ndarray, truth_points: np.ndarray, unit: str = "px",
                  max_cte: float = np.inf, gap_width: np.ndarray | None = None,
                  truth_gap_width: np.ndarray | None = None) -> dict[str, float]:
    """Cross-track error and coverage of a detected seam against the truth.

    Parameters
    ----------
    points : ndarray, shape (N, 2)
        Detected seam points (px or mm), in order along the seam.
    truth_points : ndarray, shape (M, 2) or (M, 3)
        Ground-truth centreline in the same unit, start -> end (z ignored).
    unit : str
        Suffix of the keys (``"px"`` or ``"mm"``).
    max_cte : float
        Points farther than this from the truth do not count as reaching it
        (coverage only).
    gap_width, truth_gap_width : ndarray, shape (N,) and (M,), optional
        Measured and true gap widths; adds ``gap_err_rmse_<unit>`` and
        ``gap_err_mean_<unit>`` (truth interpolated at each point's arc).

    Returns
    -------
    dict
        ``cte_rmse_<unit>``, ``cte_p95_<unit>``, ``cte_max_<unit>``,
        ``cte_mean_<unit>``, ``x_err_rmse_<unit>``, ``y_err_rmse_<unit>``,
        ``coverage`` (0..1), ``n_points``. No points give NaN errors and
        coverage 0.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    truth = np.asarray(truth_points, dtype=np.float64)
    if truth.ndim != 2 or truth.shape[1] not in (2, 3) or len(truth) < 2:
        raise ValueError(f"truth_points must be (M, 2) or (M, 3) with M >= 2, got shape {truth.shape}")
    truth = truth[:, :2]
    out = {f"cte_{k}_{unit}": float("nan") for k in ("rmse", "p95", "max", "mean")}
    out.update({f"x_err_rmse_{unit}": float("nan"), f"y_err_rmse_{unit}": float("nan"),
                "coverage": 0.0, "n_points": int(len(points))})
    if len(points) == 0:
        return out
    dist, arc, closest = project_to_polyline(points, truth)
    err = points - closest
    length = float(np.linalg.norm(np.diff(truth, axis=0), axis=1).sum())
    out.update({
        f"cte_rmse_{unit}": float(np.sqrt(np.mean(dist ** 2))),
        f"cte_p95_{unit}": float(np.percentile(dist, 95)),
        f"cte_max_{unit}": float(dist.max()),
        f"cte_mean_{unit}": float(dist.mean()),
        f"x_err_rmse_{unit}": float(np.sqrt(np.mean(err[:, 0] ** 2))),
        f"y_err_rmse_{unit}": float(np.sqrt(np.mean(err[:, 1] ** 2))),
    })
    valid = arc[dist <= max_cte]
    if len(valid) and length > 0:
        # Forward from where it starts: oscillating back does not count twice;
        # a seam detected end to start is read in its own direction.
        forward = (valid.max() - valid[0]) if valid[-1] >= valid[0] else (valid[0] - valid.min())
        out["coverage"] = float(np.clip(forward / length, 0.0, 1.0))
    if gap_width is not None and truth_gap_width is not None:
        truth_arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(truth, axis=0), axis=1))])
        expected = np.interp(arc, truth_arc, np.asarray(truth_gap_width, dtype=np.float64))
        gerr = np.asarray(gap_width, dtype=np.float64) - expected
        out[f"gap_err_rmse_{unit}"] = float(np.sqrt(np.mean(gerr ** 2)))
        out[f"gap_err_mean_{unit}"] = float(np.mean(gerr))
    return out
