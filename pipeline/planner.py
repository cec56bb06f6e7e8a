"""The path planner: a seam in pixels -> a weld path on the table plane in mm.

``plan`` maps the seam's pixels through the camera (undistortion included) to
the horizontal plane of the seam, resamples it at a fixed arc-length step,
picks the travel direction, adds lead-in and lead-out along the end tangents
(arc off) and carries the gap width to every waypoint.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .camera import CameraModel
from .io import read_json
from .plane import seam_to_plane_mm
from .types import Seam
from .units import MM

__all__ = ["WeldPath", "plan", "plan_polyline", "resample_polyline"]


@dataclass
class WeldPath:
    """Waypoints of one weld, in travel order (docs/contracts.md).

    Attributes
    ----------
    points_mm : ndarray, shape (N, 2), float64
        World x, y in mm, ``step_mm`` apart (the last welding step may be shorter).
    z_mm : float
        Height of the seam plane, mm.
    gap_width_mm : ndarray, shape (N,)
        Gap width at each waypoint, mm (lead points repeat the end value).
    welding : ndarray, shape (N,), bool
        False on lead-in and lead-out.
    travel_speed_mm_s : float
        Torch speed along the path while welding.
    step_mm : float
        Nominal spacing of the waypoints.
    speed_mm_s : ndarray, shape (N,), optional
        Speed of the move arriving at each waypoint (index 0 repeats index 1),
        when it varies along the weld (a gap-adaptive program read back by
        ``pipeline.export``); None: ``travel_speed_mm_s`` everywhere.
    """

    points_mm: np.ndarray
    z_mm: float
    gap_width_mm: np.ndarray
    welding: np.ndarray
    travel_speed_mm_s: float
    step_mm: float = 1.0
    speed_mm_s: np.ndarray | None = None

    def __post_init__(self):
        self.points_mm = np.asarray(self.points_mm, dtype=np.float64).reshape(-1, 2)
        self.gap_width_mm = np.asarray(self.gap_width_mm, dtype=np.float64).reshape(-1)
        self.welding = np.asarray(self.welding, dtype=bool).reshape(-1)
        n = len(self.points_mm)
        if len(self.gap_width_mm) != n or len(self.welding) != n:
            raise ValueError(f"WeldPath: {n} points but {len(self.gap_width_mm)} gap widths and {len(self.welding)} welding flags")
        self.z_mm = float(self.z_mm)
        self.travel_speed_mm_s = float(self.travel_speed_mm_s)
        if self.speed_mm_s is not None:
            self.speed_mm_s = np.asarray(self.speed_mm_s, dtype=np.float64).reshape(-1)
            if len(self.speed_mm_s) != n:
                raise ValueError(f"WeldPath: {n} points but {len(self.speed_mm_s)} speeds")
            if not np.all(np.isfinite(self.speed_mm_s) & (self.speed_mm_s > 0)):
                raise ValueError("WeldPath: speed_mm_s must be finite and > 0 at every waypoint")

    def speeds(self) -> np.ndarray:
        """Speed of the move arriving at each waypoint, shape (N,)."""
        if self.speed_mm_s is not None:
            return self.speed_mm_s
        return np.full(len(self.points_mm), self.travel_speed_mm_s)

    @property
    def length_mm(self) -> float:
        """Arc length of the welding part."""
        pts = self.points_mm[self.welding]
        return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()) if len(pts) > 1 else 0.0

    def to_dict(self) -> dict:
        return {
            "points_mm": self.points_mm.tolist(),
            "z_mm": self.z_mm,
            "gap_width_mm": self.gap_width_mm.tolist(),
            "welding": self.welding.tolist(),
            "travel_speed_mm_s": self.travel_speed_mm_s,
            "step_mm": self.step_mm,
            **({"speed_mm_s": self.speed_mm_s.tolist()} if self.speed_mm_s is not None else {}),
        }

    def save_json(self, path: str | Path) -> None:
        """Write the path as JSON (the :meth:`to_dict` fields)."""
        Path(path).write_text(json.dumps(self.to_dict(), indent=1))

    def save_csv(self, path: str | Path) -> None:
        """Write one waypoint per row: ``x_mm, y_mm, z_mm, gap_width_mm, welding, travel_speed_mm_s``."""
        with open(path, "w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(["x_mm", "y_mm", "z_mm", "gap_width_mm", "welding", "travel_speed_mm_s"])
            for (x, y), g, wlt, v in zip(self.points_mm, self.gap_width_mm, self.welding, self.speeds()):
                writer.writerow([f"{x:.4f}", f"{y:.4f}", f"{self.z_mm:.4f}", f"{g:.4f}", int(wlt), f"{v:.4f}"])

    @classmethod
    def load_json(cls, path: str | Path) -> "WeldPath":
        """Read a path written by :meth:`save_json`; a bad file raises ``ValueError`` naming it."""
        data = read_json(path, "weld path file")
        missing = [k for k in ("points_mm", "z_mm", "gap_width_mm", "welding", "travel_speed_mm_s") if k not in data]
        if missing:
            raise ValueError(f"{path}: missing field '{missing[0]}'")
        return cls(points_mm=np.asarray(data["points_mm"], dtype=np.float64).reshape(-1, 2), z_mm=data["z_mm"],
                   gap_width_mm=data["gap_width_mm"], welding=data["welding"],
                   travel_speed_mm_s=data["travel_speed_mm_s"], step_mm=data.get("step_mm", 1.0),
                   speed_mm_s=data.get("speed_mm_s"))


def resample_polyline(points: np.ndarray, step: float, values: np.ndarray | None = None):
    """Points at fixed arc-length ``step`` along a polyline, first to last (last step shorter).

    Parameters
    ----------
    points : ndarray, shape (N, 2)
    step : float
    values : ndarray, shape (N,), optional
        Interpolated at the new points too.

    Returns
    -------
    resampled : ndarray, shape (K, 2)
    resampled_values : ndarray, shape (K,) or None
    """
    points = np.asarray(points, dtype=np.float64)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    targets = np.arange(0.0, arc[-1], step)
    if arc[-1] - (targets[-1] if len(targets) else 0.0) > 1e-6 * step or len(targets) == 0:
        targets = np.append(targets, arc[-1])
    out = np.column_stack([np.interp(targets, arc, points[:, 0]), np.interp(targets, arc, points[:, 1])])
    vals = None if values is None else np.interp(targets, arc, np.asarray(values, dtype=np.float64))
    return out, vals


def _end_tangent(points: np.ndarray, reach: float) -> np.ndarray:
    """Unit direction leaving the polyline at its first point, fitted over ``reach`` of arc."""
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    near = points[arc <= max(reach, arc[min(1, len(arc) - 1)])]
    if len(near) < 2:
        near = points[:2]
    # Least-squares direction through the end points (robust to pixel noise).
    centred = near - near.mean(axis=0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    direction = vt[0]
    if np.dot(direction, near[-1] - near[0]) > 0:
        direction = -direction
    return direction / np.linalg.norm(direction)


def plan(seam: Seam, camera: CameraModel, plane_z_m: float, step_mm: float = 1.0, lead_in_mm: float = 5.0,
         lead_out_mm: float = 5.0, travel_speed_mm_s: float = 8.0,
         start_near_mm: tuple[float, float] | None = None) -> WeldPath:
    """Plan a weld path along a detected seam.

    Parameters
    ----------
    seam : Seam
        From ``detect(...).seams``, pixels of the image ``camera`` took.
    camera : CameraModel
    plane_z_m : float
        Height of the seam plane (plate top surface), metres.
    step_mm : float
        Arc-length spacing of the waypoints.
    lead_in_mm, lead_out_mm : float
        Straight extensions before the start and after the end, along the
        end tangents (fitted over 5 mm of seam), ``welding=False``; their
        length is rounded to whole steps.
    travel_speed_mm_s : float
    start_near_mm : (float, float), optional
        World (x, y) the torch starts from: the weld begins at the seam end
        nearest to it. None keeps the seam's own order.

    Returns
    -------
    WeldPath
    """
    if not isinstance(seam, Seam):
        raise TypeError(f"plan expects a pipeline.Seam, got {type(seam).__name__}")
    if not isinstance(camera, CameraModel):
        raise TypeError(f"plan expects a pipeline.CameraModel, got {type(camera).__name__}")
    if len(seam.points_px) < 2:
        raise ValueError(f"plan needs a seam of at least 2 points, got {len(seam.points_px)}")
    xy, gap = seam_to_plane_mm(seam, camera, plane_z_m)
    good = np.all(np.isfinite(xy), axis=1)
    if good.sum() < 2:
        raise ValueError("plan: the seam's viewing rays miss the plane Z = plane_z_m (check the camera pose and plane_z_m)")
    return plan_polyline(xy[good], gap[good], plane_z_m, step_mm=step_mm, lead_in_mm=lead_in_mm,
                         lead_out_mm=lead_out_mm, travel_speed_mm_s=travel_speed_mm_s, start_near_mm=start_near_mm)


def plan_polyline(xy_mm: np.ndarray, gap_mm: np.ndarray, plane_z_m: float, step_mm: float = 1.0,
                  lead_in_mm: float = 5.0, lead_out_mm: float = 5.0, travel_speed_mm_s: float = 8.0,
                  start_near_mm: tuple[float, float] | None = None) -> WeldPath:
    """Plan a weld path along a seam already on the table plane (:func:`plan` from a seam's pixels).

    Parameters
    ----------
    xy_mm : ndarray, shape (N, 2)
        The seam, table mm, in order (a fused scan: :func:`pipeline.fusion.fuse_views`).
    gap_mm : ndarray, shape (N,)
        Gap width at each point, mm (NaN: the median of the others).
    plane_z_m, step_mm, lead_in_mm, lead_out_mm, travel_speed_mm_s, start_near_mm
        As for :func:`plan`.

    Returns
    -------
    WeldPath
    """
    if not step_mm > 0:
        raise ValueError(f"step_mm must be > 0, got {step_mm!r}")
    if lead_in_mm < 0 or lead_out_mm < 0:
        raise ValueError(f"lead_in_mm and lead_out_mm must be >= 0, got {lead_in_mm!r}, {lead_out_mm!r}")
    if not travel_speed_mm_s > 0:
        raise ValueError(f"travel_speed_mm_s must be > 0, got {travel_speed_mm_s!r}")
    xy = np.asarray(xy_mm, dtype=np.float64).reshape(-1, 2)
    gap = np.asarray(gap_mm, dtype=np.float64).reshape(-1)
    if len(xy) < 2 or len(gap) != len(xy):
        raise ValueError(f"plan_polyline needs at least 2 points and one gap width each, got {len(xy)} and {len(gap)}")
    gap = np.where(np.isfinite(gap), gap, np.nanmedian(gap) if np.isfinite(gap).any() else 0.0)
    if start_near_mm is not None:
        start = np.asarray(start_near_mm, dtype=np.float64).reshape(2)
        if np.linalg.norm(xy[-1] - start) < np.linalg.norm(xy[0] - start):
            xy, gap = xy[::-1], gap[::-1]
    path, path_gap = resample_polyline(xy, step_mm, gap)
    reach = max(5.0, 3 * step_mm)
    out_dir_start = _end_tangent(path, reach)
    out_dir_end = _end_tangent(path[::-1], reach)
    n_in = int(round(lead_in_mm / step_mm))
    n_out = int(round(lead_out_mm / step_mm))
    lead_in = path[0] + np.outer(np.arange(n_in, 0, -1) * step_mm, out_dir_start)
    lead_out = path[-1] + np.outer(np.arange(1, n_out + 1) * step_mm, out_dir_end)
    points = np.vstack([lead_in.reshape(-1, 2), path, lead_out.reshape(-1, 2)])
    gaps = np.concatenate([np.full(n_in, path_gap[0]), path_gap, np.full(n_out, path_gap[-1])])
    welding = np.concatenate([np.zeros(n_in, bool), np.ones(len(path), bool), np.zeros(n_out, bool)])
    return WeldPath(points_mm=points, z_mm=plane_z_m / MM, gap_width_mm=gaps, welding=welding,
                    travel_speed_mm_s=travel_speed_mm_s, step_mm=step_mm)
