"""Torch traces and detected seams versus the ground-truth seam (docs/conventions.md, 'Metrics').

Every distance is measured to the *polyline* through the ground-truth
centreline samples, exactly (point to segment), not to its nearest vertex: a
cKDTree on the polyline, subdivided to at most :data:`SUBDIVIDE_MM` (which
leaves the polyline's shape unchanged), picks candidate vertices and the
segments either side of them are projected onto. Everything is in the table
plane, millimetres.

Cross-track means *across* the seam: for the metrics the seam is extended
along its end tangents, so a torch that is on the seam's line but 0.3 mm
short of its start (the servo's lag when the arc strikes) has no cross-track
error. How far welding ran past either end along the seam is reported
separately as ``overrun_mm``; how much of the seam was missed is
``coverage``.

What is measured, and on which samples:

- ``cte_*``: cross-track error of the torch while welding, to the true seam;
- ``x_err_*``, ``y_err_*``: the paper's "error in two dimensions", the signed
  world x and y components of (torch - closest true seam point);
- ``coverage``: fraction of the true seam length welded (see :func:`coverage`);
- ``overrun_mm``: how far welding ran beyond the seam's ends, along it;
- ``speed_*``: mean torch speed while welding against the commanded speed;
- ``gap_err_*``: planned gap width against the true gap at the nearest true
  point (welding waypoints only: lead-in and lead-out lie off the seam);
- ``vision_*``: detected seam points against the true seam, so the camera and
  detector error can be told from the robot's;
- ``tracking_cte_*``: the torch against the *planned* path (the robot's own
  following error, whatever the vision did).

A statistic with no samples to measure is NaN (``null`` in JSON).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

__all__ = [
    "Projection",
    "project_to_polyline",
    "cross_track_error",
    "error_profile",
    "coverage",
    "mean_speed",
    "score_trial",
    "score_split",
    "COVERAGE_TOLERANCE_MM",
    "SUBDIVIDE_MM",
]

# A welding sample counts towards coverage when it is within this of the seam:
# half of a typical 6 mm weld bead, so the bead still lands on the joint.
COVERAGE_TOLERANCE_MM = 3.0
# Longest piece of the subdivided polyline in the KD-tree: short enough that
# the nearest vertex is always next to the nearest segment on a seam whose
# radius of curvature is above a few mm.
SUBDIVIDE_MM = 0.5
# Candidate vertices per query point (each brings the two segments beside it).
_CANDIDATES = 4


@dataclass
class Projection:
    """Closest points of query points on a polyline.

    Attributes
    ----------
    distance : ndarray, shape (M,)
        Unsigned distance to the polyline.
    signed : ndarray, shape (M,)
        Distance, positive when the point is left of the polyline's direction
        (counter-clockwise side seen from +z).
    closest : ndarray, shape (M, 2)
        The closest point on the polyline.
    arc : ndarray, shape (M,)
        Arc length of the closest point from the polyline's first vertex
        (below 0 or above the length on the extended ends).
    """

    distance: np.ndarray
    signed: np.ndarray
    closest: np.ndarray
    arc: np.ndarray


def _points(values, name: str) -> np.ndarray:
    array = np.asarray(values, dtype=np.float64)
    if array.ndim == 2 and array.shape[1] == 3:
        array = array[:, :2]
    if array.ndim != 2 or array.shape[1] != 2:
        raise ValueError(f"{name}: expected shape (N, 2) (x, y), got {array.shape}")
    return array


class _Polyline:
    """A polyline prepared for repeated projections (KD-tree on a subdivision)."""

    def __init__(self, vertices, subdivide: float = SUBDIVIDE_MM):
        vertices = _points(vertices, "polyline")
        if len(vertices) < 2:
            raise ValueError(f"polyline: expected at least 2 vertices, got {len(vertices)}")
        step = np.hypot(*np.diff(vertices, axis=0).T)
        keep = np.concatenate([[True], step > 0.0])
        vertices, step = vertices[keep], step[keep[1:]]
        if len(vertices) < 2:
            raise ValueError("polyline: all vertices coincide")
        self.vertex_arc = np.concatenate([[0.0], np.cumsum(step)])
        self.length = float(self.vertex_arc[-1])
        # Subdivide each segment into equal pieces <= subdivide (same shape).
        pieces = np.maximum(1, np.ceil(step / subdivide).astype(int))
        seg = np.repeat(np.arange(len(step)), pieces)
        frac = np.concatenate([np.arange(n) / n for n in pieces])
        dense = vertices[seg] + frac[:, None] * (vertices[seg + 1] - vertices[seg])
        self.dense = np.vstack([dense, vertices[-1:]])
        self.dense_arc = np.concatenate([self.vertex_arc[seg] + frac * step[seg], [self.length]])
        self.tree = cKDTree(self.dense)

    def project(self, points, extend_ends: bool = False) -> Projection:
        """Closest points; with ``extend_ends`` the end segments are lines beyond the ends."""
        points = _points(points, "points")
        if len(points) == 0:
            empty = np.empty(0)
            return Projection(empty, empty, np.empty((0, 2)), empty)
        k = min(_CANDIDATES, len(self.dense))
        _, near = self.tree.query(points, k=k)
        near = near.reshape(len(points), k)
        last = len(self.dense) - 2
        seg = np.concatenate([np.clip(near - 1, 0, last), np.clip(near, 0, last)], axis=1)
        a, b = self.dense[seg], self.dense[seg + 1]
        d = b - a
        rel = points[:, None, :] - a
        t = np.einsum("mkj,mkj->mk", rel, d) / np.einsum("mkj,mkj->mk", d, d)
        low = np.where(extend_ends & (seg == 0), -np.inf, 0.0)
        high = np.where(extend_ends & (seg == last), np.inf, 1.0)
        t = np.clip(t, low, high)
        closest = a + t[..., None] * d
        dist2 = np.einsum("mkj,mkj->mk", points[:, None, :] - closest, points[:, None, :] - closest)
        best = np.argmin(dist2, axis=1)
        rows = np.arange(len(points))
        s, tb, db = seg[rows, best], t[rows, best], d[rows, best]
        cross = db[:, 0] * rel[rows, best, 1] - db[:, 1] * rel[rows, best, 0]
        distance = np.sqrt(dist2[rows, best])
        arc = self.dense_arc[s] + tb * (self.dense_arc[s + 1] - self.dense_arc[s])
        return Projection(distance=distance, signed=np.where(cross < 0.0, -distance, distance),
                          closest=closest[rows, best], arc=arc)


def project_to_polyline(points, polyline, extend_ends: bool = False) -> Projection:
    """Exact closest points of ``points`` (M, 2) on ``polyline`` (N, 2), same units.

    With ``extend_ends`` the first and last segments continue as lines beyond
    the polyline's ends (distance across the seam, see the module docstring).
    """
    return _Polyline(polyline).project(points, extend_ends)


def cross_track_error(points, polyline, extend_ends: bool = True) -> np.ndarray:
    """Distance across the polyline (N, 2) of each point (M, 2), shape (M,), same units.

    Works in any planar unit: mm on the table, or px for detected points
    against the truth projected into the image. ``extend_ends=False`` gives the
    plain distance to the polyline (to its end points beyond its ends).
    """
    return _Polyline(polyline).project(points, extend_ends).distance


def _truth_mm(truth):
    """Centreline (N, 2) and gap width (N,) of a GroundTruth-like, in mm.

    A plain array is taken as the centreline in mm, with no gap.
    """
    if hasattr(truth, "centreline_m"):
        line = _points(truth.centreline_m, "truth.centreline_m") * 1e3
        gap = getattr(truth, "gap_width_m", None)
        gap = None if gap is None else np.asarray(gap, dtype=np.float64) * 1e3
        if gap is not None and gap.shape != (len(line),):
            raise ValueError(f"truth.gap_width_m: expected shape ({len(line)},), got {gap.shape}")
        return line, gap
    return _points(truth, "truth"), None


@dataclass(frozen=True)
class SeamStretch:
    """The part of a ground-truth seam that a camera sees (GroundTruth-like for :func:`score_trial`)."""

    centreline_m: np.ndarray
    gap_width_m: np.ndarray
    first: int
    last: int


def in_view(truth, visible: np.ndarray | None):
    """The longest stretch of the seam that the image shows, to score a view that holds only part of it.

    A close-up or an oblique view cuts the seam at the frame or hides part
    of it behind a standing platband; the detector can only be asked for
    what it sees, so coverage and errors are measured on the longest run of
    visible stations (``Frame.seam_in_view``).

    Parameters
    ----------
    truth : GroundTruth
    visible : ndarray of bool, shape (N,), or None
        Per centreline station; ``None`` or all true returns ``truth``.

    Returns
    -------
    GroundTruth or SeamStretch
        ``None`` when no station is visible.
    """
    if visible is None or np.all(visible):
        return truth
    visible = np.asarray(visible, dtype=bool)
    if not visible.any():
        return None
    padded = np.concatenate([[False], visible, [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    starts, ends = edges[::2], edges[1::2]
    k = int(np.argmax(ends - starts))
    first, last = int(starts[k]), int(ends[k])
    return SeamStretch(np.asarray(truth.centreline_m)[first:last], np.asarray(truth.gap_width_m)[first:last],
                       first, last - 1)


def _welding_points(trace_or_points):
    """(points_mm, t or None) of the welding samples of a Trace, or the points given."""
    if hasattr(trace_or_points, "actual_mm"):
        welding = np.asarray(trace_or_points.welding, dtype=bool)
        return (_points(trace_or_points.actual_mm, "trace.actual_mm")[welding],
                np.asarray(trace_or_points.t, dtype=np.float64)[welding])
    return _points(trace_or_points, "points"), None


def error_profile(trace_or_points, truth) -> dict[str, np.ndarray]:
    """Per-sample errors along the true seam, for the paper's Fig. 12/13 plots.

    Parameters
    ----------
    trace_or_points : Trace or ndarray, shape (M, 2)
        A :class:`bogie_sim.robot.servo.Trace` (its welding samples are used) or
        world points in mm (torch samples, detected seam points...).
    truth : GroundTruth-like or ndarray, shape (N, 2)
        ``centreline_m`` (N, 3) metres, or a centreline in mm.

    Returns
    -------
    dict of ndarray, each shape (M,)
        ``arc_mm`` arc length of the closest true point from the seam start
        (negative / beyond the length before / after the seam's ends),
        ``x_err_mm`` and ``y_err_mm`` signed world components of point minus
        closest true point, ``cte_mm`` signed cross-track error (positive on
        the left of the seam direction), and ``t_s`` for a Trace.
    """
    points, t = _welding_points(trace_or_points)
    line, _ = _truth_mm(truth)
    proj = _Polyline(line).project(points, extend_ends=True)
    error = points - proj.closest
    profile = {"arc_mm": proj.arc, "x_err_mm": error[:, 0], "y_err_mm": error[:, 1], "cte_mm": proj.signed}
    if t is not None:
        profile["t_s"] = t
    return profile


def _covered_length(arc, valid, max_step) -> float:
    """Length of the union of [arc_i, arc_i+1] over consecutive valid pairs."""
    pair = valid[:-1] & valid[1:] & (np.abs(np.diff(arc)) <= max_step)
    if not pair.any():
        return 0.0
    start = np.minimum(arc[:-1], arc[1:])[pair]
    end = np.maximum(arc[:-1], arc[1:])[pair]
    order = np.argsort(start, kind="stable")
    start, end = start[order], end[order]
    reach = np.maximum.accumulate(end)
    # A new run starts where an interval begins after everything before it ends.
    new = np.concatenate([[True], start[1:] > reach[:-1]])
    run = np.cumsum(new) - 1
    run_start = start[new]
    run_end = np.zeros(run[-1] + 1)
    np.maximum.at(run_end, run, end)
    return float(np.sum(run_end - run_start))


def coverage(trace_or_points, truth, tolerance_mm: float = COVERAGE_TOLERANCE_MM,
             max_step_mm: float | None = None) -> float:
    """Fraction of the true seam's length that the weld covered, in [0, 1].

    Each welding sample within ``tolerance_mm`` of the seam is projected onto
    it; consecutive such samples sweep the arc-length interval between their
    projections, and the covered length is the *union* of those intervals.
    A stretch welded twice (back and forth) therefore counts once: for a weld
    that starts at the seam start this is the farthest arc length reached in
    the forward direction (docs/conventions.md, 'Metrics'), and it stays right for a
    weld that starts late (the missed start is not covered) or that runs
    from the seam's end to its start.

    Parameters
    ----------
    trace_or_points : Trace or ndarray, shape (M, 2)
        Samples in travel order, mm (a Trace's welding samples, in order).
    truth : GroundTruth-like or ndarray, shape (N, 2)
    tolerance_mm : float
        How far from the seam a sample may be and still weld it.
    max_step_mm : float, optional
        Consecutive samples whose projections are farther apart than this do
        not sweep the stretch between them (the arc was off there, or the
        torch jumped); defaults to ``tolerance_mm``.
    """
    if hasattr(trace_or_points, "actual_mm"):
        points = _points(trace_or_points.actual_mm, "trace.actual_mm")
        welding = np.asarray(trace_or_points.welding, dtype=bool)
    else:
        points = _points(trace_or_points, "points")
        welding = np.ones(len(points), bool)
    line, _ = _truth_mm(truth)
    return _coverage(points, welding, _Polyline(line), tolerance_mm, max_step_mm)


def _coverage(points, welding, polyline: _Polyline, tolerance_mm: float, max_step_mm: float | None) -> float:
    """:func:`coverage` of ``points`` (M, 2) with their ``welding`` flags against a prepared polyline."""
    if len(points) < 2:
        return 0.0
    # Only welding samples can cover: the others (approach, retract) are not projected.
    arc = np.full(len(points), np.nan)
    distance = np.full(len(points), np.inf)
    proj = polyline.project(points[welding])
    arc[welding], distance[welding] = proj.arc, proj.distance
    valid = welding & (distance <= tolerance_mm)
    step = tolerance_mm if max_step_mm is None else max_step_mm
    return min(1.0, _covered_length(arc, valid, step) / polyline.length)


def _overrun(arc: np.ndarray, length: float) -> float:
    """How far beyond the seam's ends the arcs reach (0 when none)."""
    if arc.size == 0:
        return float("nan")
    return float(max(0.0, -arc.min(), arc.max() - length))


def mean_speed(t, points, mask=None) -> float:
    """Distance travelled over time taken, on consecutive samples both in ``mask``.

    Parameters
    ----------
    t : ndarray, shape (M,)
        Seconds.
    points : ndarray, shape (M, 2)
        Positions, mm.
    mask : ndarray, shape (M,), bool, optional
        Samples to use (e.g. welding); pairs across a gap in the mask are skipped.

    Returns
    -------
    float
        mm/s, NaN without a pair of samples.
    """
    t = np.asarray(t, dtype=np.float64)
    points = _points(points, "points")
    mask = np.ones(len(t), bool) if mask is None else np.asarray(mask, dtype=bool)
    pair = mask[:-1] & mask[1:]
    duration = float(np.sum(np.diff(t)[pair]))
    if not pair.any() or duration <= 0.0:
        return float("nan")
    return float(np.sum(np.hypot(*np.diff(points, axis=0)[pair].T)) / duration)


def _stats(prefix: str, values, signed: bool = False) -> dict[str, float]:
    """``{prefix}_rmse/p95/max[/mean]_mm`` of ``values`` (NaN when empty)."""
    values = np.asarray(values, dtype=np.float64)
    keys = ("rms", "max", "mean") if signed else ("rmse", "p95", "max", "mean")
    if values.size == 0:
        return {f"{prefix}_{k}_mm": float("nan") for k in keys}
    if signed:
        return {f"{prefix}_rms_mm": float(np.sqrt(np.mean(values ** 2))),
                f"{prefix}_max_mm": float(np.max(np.abs(values))),
                f"{prefix}_mean_mm": float(np.mean(values))}
    return {f"{prefix}_rmse_mm": float(np.sqrt(np.mean(values ** 2))),
            f"{prefix}_p95_mm": float(np.percentile(values, 95)),
            f"{prefix}_max_mm": float(np.max(values)),
            f"{prefix}_mean_mm": float(np.mean(values))}


def _gap_stats(prefix: str, points, gap_mm, polyline: _Polyline, truth_line, truth_gap) -> dict[str, float]:
    keys = (f"{prefix}_rmse_mm", f"{prefix}_mean_mm", f"{prefix}_max_mm")
    if gap_mm is None or truth_gap is None or len(points) == 0:
        return dict.fromkeys(keys, float("nan"))
    gap_mm = np.asarray(gap_mm, dtype=np.float64)
    if gap_mm.shape != (len(points),):
        raise ValueError(f"{prefix}: expected one gap width per point, shape ({len(points)},), "
                         f"got {gap_mm.shape}")
    # The truth samples are equally spaced in arc length: interpolate the gap there.
    true_gap = np.interp(polyline.project(points).arc, polyline.vertex_arc, truth_gap[_kept(truth_line)])
    error = gap_mm - true_gap
    return {keys[0]: float(np.sqrt(np.mean(error ** 2))), keys[1]: float(np.mean(error)),
            keys[2]: float(np.max(np.abs(error)))}


def _kept(line) -> np.ndarray:
    """Vertices :class:`_Polyline` keeps (it drops consecutive duplicates)."""
    return np.concatenate([[True], np.hypot(*np.diff(line, axis=0).T) > 0.0])


def score_trial(trace, truth, path=None, detected_mm=None, detected_gap_mm=None,
             tolerance_mm: float = COVERAGE_TOLERANCE_MM) -> dict[str, float]:
    """All metrics of one trial as a flat dict of floats (docs/contracts.md).

    Parameters
    ----------
    trace : Trace
        ``t`` (M,), ``actual_mm`` (M, 2), ``commanded_mm`` (M, 2), ``welding`` (M,).
    truth : GroundTruth-like
        ``centreline_m`` (N, 3) and ``gap_width_m`` (N,), metres.
    path : WeldPath-like, optional
        ``points_mm`` (K, 2), ``welding`` (K,), ``gap_width_mm`` (K,),
        ``travel_speed_mm_s``: enables ``tracking_cte_*`` and ``gap_err_*``,
        and gives the commanded speed.
    detected_mm : ndarray, shape (D, 2), optional
        Detected seam points on the table plane, mm: ``vision_*``.
    detected_gap_mm : ndarray, shape (D,), optional
        Gap width measured at each detected point: ``vision_gap_err_*``.
    tolerance_mm : float
        Coverage tolerance (see :func:`coverage`).

    Returns
    -------
    dict
        ``cte_{rmse,p95,max,mean}_mm``, ``x_err_{rms,max,mean}_mm``,
        ``y_err_{rms,max,mean}_mm``, ``coverage``, ``overrun_mm``, ``speed_mean_mm_s``,
        ``speed_cmd_mm_s``, ``speed_err_mm_s``, ``speed_err_pct``,
        ``welding_time_s``, ``gap_err_{rmse,mean,max}_mm``,
        ``tracking_cte_{rmse,p95,max,mean}_mm``,
        ``vision_cte_{rmse,p95,max,mean}_mm``, ``vision_overrun_mm``, ``vision_coverage``,
        ``vision_gap_err_{rmse,mean,max}_mm``. NaN where not measurable.
    """
    line, truth_gap = _truth_mm(truth)
    polyline = _Polyline(line)
    welding = np.asarray(trace.welding, dtype=bool)
    t = np.asarray(trace.t, dtype=np.float64)
    actual = _points(trace.actual_mm, "trace.actual_mm")
    if not (len(t) == len(actual) == len(welding)):
        raise ValueError(f"trace: t, actual_mm and welding must have one row per sample, got "
                         f"{len(t)}, {len(actual)}, {len(welding)}")
    torch = actual[welding]
    proj = polyline.project(torch, extend_ends=True)
    out: dict[str, float] = {}
    out.update(_stats("cte", proj.distance))
    error = torch - proj.closest
    out.update(_stats("x_err", error[:, 0], signed=True))
    out.update(_stats("y_err", error[:, 1], signed=True))
    out["coverage"] = _coverage(actual, welding, polyline, tolerance_mm, None) if len(actual) >= 2 else 0.0
    out["overrun_mm"] = _overrun(proj.arc, polyline.length)

    pair = welding[:-1] & welding[1:]
    out["welding_time_s"] = float(np.sum(np.diff(t)[pair]))
    speed = mean_speed(t, actual, welding)
    if path is not None and getattr(path, "travel_speed_mm_s", None) is not None:
        commanded = float(path.travel_speed_mm_s)
    else:
        commanded = mean_speed(t, _points(trace.commanded_mm, "trace.commanded_mm"), welding)
    out["speed_mean_mm_s"] = speed
    out["speed_cmd_mm_s"] = commanded
    out["speed_err_mm_s"] = speed - commanded
    out["speed_err_pct"] = 100.0 * (speed - commanded) / commanded if commanded > 0 else float("nan")

    if path is not None:
        planned = _points(path.points_mm, "path.points_mm")
        out.update(_stats("tracking_cte", cross_track_error(torch, planned) if len(torch) else []))
        on = np.asarray(getattr(path, "welding", np.ones(len(planned), bool)), dtype=bool)
        gap = getattr(path, "gap_width_mm", None)
        out.update(_gap_stats("gap_err", planned[on], None if gap is None else np.asarray(gap)[on],
                              polyline, line, truth_gap))
    else:
        out.update(_stats("tracking_cte", []))
        out.update(_gap_stats("gap_err", np.empty((0, 2)), None, polyline, line, truth_gap))

    if detected_mm is not None and len(detected_mm):
        detected = _points(detected_mm, "detected_mm")
        detected_proj = polyline.project(detected, extend_ends=True)
        out.update(_stats("vision_cte", detected_proj.distance))
        out["vision_overrun_mm"] = _overrun(detected_proj.arc, polyline.length)
        out["vision_coverage"] = coverage(detected, line, tolerance_mm) if len(detected) >= 2 else 0.0
        out.update(_gap_stats("vision_gap_err", detected, detected_gap_mm, polyline, line, truth_gap))
    else:
        out.update(_stats("vision_cte", []))
        out["vision_overrun_mm"] = float("nan")
        out["vision_coverage"] = float("nan")
        out.update(_gap_stats("vision_gap_err", np.empty((0, 2)), None, polyline, line, truth_gap))
    return out


def score_split(trace, truth, path, true_path) -> dict[str, float]:
    """:func:`score_trial` of a torch that followed ``path``, planned with a camera model that is not the scene's.

    The error split of ``reproduce --realistic`` and ``pipeline.camera_model = "calibrated"``:
    ``vision_*`` is ``true_path`` (the same seam planned with the *true*
    camera) against the seam, what the detector got wrong;
    ``calibration_{rmse,p95,max,mean}_mm`` is ``path`` against ``true_path``,
    what the camera model got wrong; ``tracking_*`` is the torch against
    ``path``; the totals are the torch against the seam.
    """
    on, true_on = np.asarray(path.welding, bool), np.asarray(true_path.welding, bool)
    out = score_trial(trace, truth, path, detected_mm=np.asarray(true_path.points_mm)[true_on],
                      detected_gap_mm=np.asarray(true_path.gap_width_mm)[true_on])
    out.update(_stats("calibration", cross_track_error(np.asarray(path.points_mm)[on],
                                                       np.asarray(true_path.points_mm)[true_on])))
    return out
