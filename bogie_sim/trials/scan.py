"""Scanning a long seam with the hand-eye camera: coarse path -> stops -> views -> fused path -> weld path.

With ``[scan] enabled = true`` a trial (:mod:`bogie_sim.trials.experiment`)
plans from a scan instead of one image:

1. the coarse path: the seam the fixed camera found (mapped to the table
   plane), or ``scan.nominal_path_mm``;
2. the stops: along the coarse path, from ``end_margin_mm`` before its start
   (default 0: the start at the first view's centre) to as far beyond its end, spaced by the hand-eye view's footprint along
   the path (measured through the camera model at each stop) times
   ``1 - overlap``;
3. at each stop the robot points the hand-eye camera at the stop
   (:func:`bogie_sim.reports.render_files.hand_eye_data`), a view is
   rendered through the sensor model and searched with the experiment's
   detector; the seam nearest the coarse path is mapped to the table plane
   through that view's camera model;
4. :func:`pipeline.fusion.fuse_views` joins the views' seams (overlaps
   averaged, outlier views rejected, cut ends trimmed), and
   :func:`pipeline.planner.plan_polyline` plans the weld along it.

Every view's figures (where it looked, whether it found the seam, how many
points, its render and detection time, and what fusion made of it) go into
the trial's record.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from pipeline.fusion import FusedSeam, PolylineFrame, ViewSeam, fuse_views
from pipeline.plane import SeamPlane, seam_to_plane_mm
from pipeline.planner import resample_polyline
from pipeline.units import MM

__all__ = ["ScanResult", "scan_seam", "coarse_path", "plan_stops", "footprint_along_mm", "scan_metrics"]

# Share of the footprint along the path cut from each end of a view that is not a real seam end.
END_TRIM_FRACTION = 0.05
# Spacing of the coarse path's vertices: it is only the frame the views are ordered and compared
# in (their offsets from it are kept), so a few mm is plenty, and it keeps projecting cheap.
COARSE_STEP_MM = 5.0
# A view's footprint is measured to this share of the image's border (not to its last pixel).
FOOTPRINT_INSET_PX = 2.0


@dataclass
class ScanResult:
    """What a scan produced.

    Attributes
    ----------
    coarse_mm : ndarray, shape (M, 2)
        The path the stops were placed along, in travel order.
    source : str
        ``"fixed"`` (the fixed camera's detection) or ``"nominal"`` (``scan.nominal_path_mm``).
    stops_mm : ndarray, shape (V, 2)
        Where each view looked (the table point at its image centre).
    views : list of dict
        One record per view (``view``, ``look_at_mm``, ``found``, ``points``,
        ``truncated``, ``render_s``, ``detect_s``, ``status``).
    fused : FusedSeam or None
    path : WeldPath or None
        The planned weld, None when the scan found nothing to weld.
    reason : str
        Why there is no path ("" when there is one).
    timings_s : dict
        ``scan_s`` (all views), ``fuse_s``.
    frames : list of Frame
        The views, kept in memory for figures.
    """

    coarse_mm: np.ndarray
    source: str
    stops_mm: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    views: list = field(default_factory=list)
    fused: FusedSeam | None = None
    path: object = None
    reason: str = ""
    timings_s: dict = field(default_factory=dict)
    frames: list = field(default_factory=list, repr=False)

    def record(self) -> dict:
        """The scan's part of ``record.json``: coarse path, stops, per-view figures, fusion."""
        out = {"source": self.source, "coarse_mm": np.round(self.coarse_mm, 3).tolist(),
               "views": self.views, "reason": self.reason,
               "timings_s": {k: round(v, 4) for k, v in self.timings_s.items()}}
        if self.fused is not None:
            out["fusion"] = {"kept": self.fused.kept, "rejected": {str(k): v for k, v in self.fused.rejected.items()},
                             "holes_mm": [[round(a, 3), round(b, 3)] for a, b in self.fused.holes_mm],
                             "missing_mm": round(self.fused.missing_mm, 3),
                             "length_mm": round(float(self.fused.arc_mm[-1] - self.fused.arc_mm[0]), 3)}
        return out


def coarse_path(config, frame, detection, plane_z_m: float, start_near_mm) -> tuple[np.ndarray, str]:
    """The path to scan along: ``scan.nominal_path_mm``, else the fixed camera's seam on the table plane.

    Returns
    -------
    (ndarray of shape (M, 2), str)
        The path in mm, starting at the end nearest ``start_near_mm``, and its source.

    Raises
    ------
    ValueError
        No nominal path and no seam in the fixed camera's image.
    """
    if config.scan.nominal_path_mm is not None:
        path = np.asarray(config.scan.nominal_path_mm, dtype=float)
        source = "nominal"
    else:
        if not detection.found:
            raise ValueError(f"no coarse seam to scan along: the fixed camera found none ({detection.reason}); "
                             "set scan.nominal_path_mm")
        from bogie_sim.trials.experiment import _seam_to_follow

        xy, _ = seam_to_plane_mm(_seam_to_follow(detection), frame.camera, plane_z_m)
        path = xy[np.isfinite(xy).all(axis=1)]
        if len(path) < 2:
            raise ValueError("no coarse seam to scan along: the fixed camera's seam misses the table plane; "
                             "set scan.nominal_path_mm")
        source = "fixed"
    start = np.asarray(start_near_mm, dtype=float)
    if np.linalg.norm(path[-1] - start) < np.linalg.norm(path[0] - start):
        path = path[::-1]
    if source == "fixed":
        path, _ = resample_polyline(path, COARSE_STEP_MM)
    return path, source


def _hand_eye_at(scene, look_at_mm):
    """(MjData, CameraModel) of the hand-eye camera pointed at a table point."""
    from bogie_sim.reports.render_files import hand_eye_data
    from bogie_sim.world.cameras import pose_from_data

    data = hand_eye_data(scene, look_at_mm)
    camera = scene.scene_cameras["hand_eye"].at(*pose_from_data(scene.model, data, "hand_eye"))
    return data, camera


def footprint_along_mm(camera, centre_mm, direction, plane_z_m: float) -> float:
    """Length of the line through ``centre_mm`` along ``direction`` that a view shows on the plane, mm.

    Found by bisection on each side: the farthest table point along the line
    whose projection stays inside the image (:data:`FOOTPRINT_INSET_PX` in).
    """
    direction = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    centre = np.asarray(centre_mm, dtype=float)

    def inside(reach_mm: float) -> bool:
        point = np.append((centre + reach_mm * direction) * MM, plane_z_m)[None]
        in_front = (point @ camera.R.T + camera.t)[0, 2] > 0
        u, v = camera.project(point)[0]
        inset = FOOTPRINT_INSET_PX
        return bool(in_front and inset <= u <= camera.width - 1 - inset and inset <= v <= camera.height - 1 - inset)

    total = 0.0
    for sign in (1.0, -1.0):
        lo, hi = 0.0, 1.0
        while inside(sign * hi) and hi < 1e5:
            lo, hi = hi, 2.0 * hi
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if inside(sign * mid) else (lo, mid)
        total += lo
    return total


def plan_stops(scene, coarse_mm: np.ndarray, scan) -> tuple[np.ndarray, float]:
    """Where the views look: along the coarse path (extended past both ends), one footprint x (1 - overlap) apart.

    Returns
    -------
    stops_mm : ndarray, shape (V, 2)
    footprint_mm : float
        The view's footprint along the path at the first stop (for the default trims).
    """
    plane_z = scene.truth.surface_z_m
    frame = PolylineFrame(coarse_mm, extend_mm=1e4)
    length = frame.length_mm

    def tangent(s: float) -> np.ndarray:
        a, b = frame.from_arc([s - 1.0, s + 1.0], [0.0, 0.0])
        return b - a

    def footprint(s: float, fallback: float | None = None) -> float:
        centre = frame.from_arc([s], [0.0])[0]
        try:
            camera = _hand_eye_at(scene, centre)[1]
        except ValueError:  # beyond the robot's travel: the view is refused when it is taken
            if fallback is None:
                raise
            return fallback
        return footprint_along_mm(camera, centre, tangent(s), plane_z)

    first = footprint(0.0)
    s, end = -scan.end_margin_mm, length + scan.end_margin_mm
    stations = [s]
    while s < end:
        spacing = (scan.view_spacing_mm if scan.view_spacing_mm is not None
                   else footprint(s, fallback=first) * (1.0 - scan.overlap))
        s = min(s + max(spacing, 1.0), end)
        stations.append(s)
    return frame.from_arc(stations, np.zeros(len(stations))), first


def _nearest_seam(detection, camera, plane_z_m, coarse: PolylineFrame, search_mm: float):
    """The detected seam closest (median offset) to the coarse path, on the table plane, if within ``search_mm``."""
    best = None
    for seam in detection.seams:
        xy, gap = seam_to_plane_mm(seam, camera, plane_z_m)
        good = np.isfinite(xy).all(axis=1)
        if good.sum() < 2:
            continue
        offset = float(np.median(np.abs(coarse.to_arc(xy[good])[1])))
        if offset <= search_mm and (best is None or offset < best[0]):
            best = (offset, seam, xy, gap)
    return best


def scan_seam(scene, config, frame, detection, start_near_mm, keep_frames: bool = False) -> ScanResult:
    """Scan the seam along its coarse path with the hand-eye camera and plan the weld from the fused views.

    Parameters
    ----------
    scene : Scene
    config : ExperimentConfig
        ``scan``, ``pipeline`` (detector, step and leads) and ``robot.travel_speed_mm_s``.
    frame, detection
        The fixed camera's frame and its detection (the coarse path, unless
        ``scan.nominal_path_mm`` is given).
    start_near_mm : (float, float)
        The weld starts at the seam end nearest this point.
    keep_frames : bool
        Keep every view's Frame in :attr:`ScanResult.frames`.

    Returns
    -------
    ScanResult
        ``path`` is None (with a ``reason``) when there is no coarse path or
        no view found the seam.
    """
    import pipeline
    from bogie_sim.world import render
    from pipeline.planner import plan_polyline

    plane_z = scene.truth.surface_z_m
    scan = config.scan
    try:
        coarse, source = coarse_path(config, frame, detection, plane_z, start_near_mm)
    except ValueError as err:
        return ScanResult(coarse_mm=np.zeros((0, 2)), source="none", reason=str(err))
    result = ScanResult(coarse_mm=coarse, source=source)
    tic_scan = time.perf_counter()
    try:
        stops, footprint = plan_stops(scene, coarse, scan)
    except ValueError as err:  # the robot cannot point the camera at the path's start
        result.reason = f"scan: {err}"
        return result
    result.stops_mm = stops
    along = PolylineFrame(coarse, extend_mm=1e4)
    detector = config.pipeline.detector
    pieces = []
    for index, stop in enumerate(stops):
        tic = time.perf_counter()
        try:
            data, _ = _hand_eye_at(scene, stop)
        except ValueError as err:  # a stop beyond the robot's travel (a long end_margin_mm)
            result.views.append({"view": index, "look_at_mm": np.round(stop, 3).tolist(), "found": False,
                                 "points": 0, "truncated": [False, False], "render_s": 0.0, "detect_s": 0.0,
                                 "status": f"unreachable: {err}"})
            continue
        view = render.capture(scene, "hand_eye", data)
        render_s = time.perf_counter() - tic
        tic = time.perf_counter()
        # The view's camera and the plates' plane, as for the trial's own image: candidates judged in mm.
        found = pipeline.detect(view.rgb, method=detector.method, params=detector.params(),
                                plane=SeamPlane(view.camera, plane_z))
        detect_s = time.perf_counter() - tic
        record = {"view": index, "look_at_mm": np.round(stop, 3).tolist(), "found": bool(found.found), "points": 0,
                  "truncated": [False, False], "render_s": round(render_s, 4), "detect_s": round(detect_s, 4),
                  "status": "no seam" + (f" ({found.reason})" if found.reason else "")}
        nearest = _nearest_seam(found, view.camera, plane_z, along, scan.search_mm) if found.found else None
        if found.found and nearest is None:
            record["status"] = f"no seam within search_mm {scan.search_mm:g} of the coarse path"
        if nearest is not None:
            _, seam, xy, gap = nearest
            good = np.isfinite(xy).all(axis=1)
            pieces.append(ViewSeam(xy[good], gap[good], truncated=seam.truncated or (False, False), view=index))
            record.update(points=int(good.sum()), truncated=list(seam.truncated or (False, False)), status="kept")
        result.views.append(record)
        if keep_frames:
            result.frames.append(view)
    result.timings_s["scan_s"] = time.perf_counter() - tic_scan

    tic = time.perf_counter()
    trim = scan.end_trim_mm if scan.end_trim_mm is not None else END_TRIM_FRACTION * footprint
    try:
        fused = fuse_views(pieces, coarse, step_mm=config.pipeline.step_mm, outlier_mm=scan.outlier_mm,
                           end_trim_mm=trim, blend_mm=2.0 * trim)
    except ValueError as err:
        result.reason = f"scan: {err}" if pieces else f"scan: no view found the seam ({len(stops)} views)"
        result.timings_s["fuse_s"] = time.perf_counter() - tic
        return result
    for record in result.views:
        if record["view"] in fused.rejected:
            record["status"] = "rejected: " + fused.rejected[record["view"]]
    result.fused = fused
    result.path = plan_polyline(fused.points_mm, fused.gap_mm, plane_z, step_mm=config.pipeline.step_mm,
                                lead_in_mm=config.pipeline.lead_in_mm, lead_out_mm=config.pipeline.lead_out_mm,
                                travel_speed_mm_s=config.robot.travel_speed_mm_s, start_near_mm=start_near_mm)
    result.timings_s["fuse_s"] = time.perf_counter() - tic
    return result


def scan_metrics(result: ScanResult) -> dict[str, float]:
    """The scan's figures as flat floats for ``summary.json``'s metrics."""
    views = result.views
    per_view = [v["render_s"] + v["detect_s"] for v in views if v["render_s"] > 0]  # taken, not refused
    out = {
        "scan_views": float(len(views)),
        "scan_views_found": float(sum(v["points"] > 0 for v in views)),
        "scan_views_rejected": float(len(result.fused.rejected) if result.fused is not None else 0),
        "scan_time_per_view_s": float(np.mean(per_view)) if per_view else 0.0,
        "scan_time_per_view_max_s": float(np.max(per_view)) if per_view else 0.0,
        "scan_time_s": float(result.timings_s.get("scan_s", 0.0)),
    }
    if result.fused is not None:
        out["scan_missing_mm"] = result.fused.missing_mm
    return out
