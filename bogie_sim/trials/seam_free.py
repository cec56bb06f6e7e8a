"""Seam-free scenes: a single plate or the blank table, where the only right answer is "no seam".

A scene whose ``workpiece.kind`` is ``"plate"`` (the core alone, its edges
beside the table) or ``"none"`` (the table only) holds no seam
(:mod:`bogie_sim.world.workpiece`, "Seam-free scenes"). A trial on it runs
the detector and nothing else (nothing is welded): every seam it reports is
a false seam. Its record says so (:func:`seam_free_fields`), a sweep counts
it a success exactly when no seam was reported
(:func:`bogie_sim.reports.sweep_report.succeeded`), and
:func:`false_seam_counts` tallies the false seams per method and per kind
of scene, for the sweep's report and its ``false_seams.json``.
"""

from __future__ import annotations

from pathlib import Path

from bogie_sim.config import ExperimentConfig

__all__ = ["is_seam_free", "scene_kind", "seam_free_fields", "false_seam_metrics", "is_seam_free_row",
           "false_seam_counts", "write_false_seams", "FALSE_SEAMS_FILE", "EDGE_MM"]

#: The sweep's summary of false seams, beside ``results.csv``.
FALSE_SEAMS_FILE = "false_seams.json"


def is_seam_free(config: ExperimentConfig) -> bool:
    """Whether the scene holds no seam (``workpiece.kind`` ``"plate"`` or ``"none"``)."""
    return config.workpiece.kind != "joint"


def scene_kind(config: ExperimentConfig) -> str:
    """The kind of a seam-free scene, as the report groups them: ``blank table`` or ``plate (FINISH)``.

    A plate's finish is the core's (``surface.core``, else ``surface.plate``):
    the one plate on the table is the core.
    """
    from bogie_sim.world.surface import part_finish

    if config.workpiece.kind == "none":
        return "blank table"
    return f"plate ({part_finish(config.surface, 'core').type})"


def seam_free_fields(config: ExperimentConfig) -> dict:
    """The keys of a trial record that a seam-free scene sets (``{}`` for a joint).

    ``seam_free`` and ``scene_kind``, and ``joint`` / ``joint_type`` as
    ``"none"`` (they name a seam's profile and joint, and there is none), so
    that nothing that groups trials by joint counts these as butt joints.
    """
    if not is_seam_free(config):
        return {}
    return {"joint": "none", "joint_type": "none", "seam_free": True, "scene_kind": scene_kind(config)}


def false_seam_metrics(detection, frame=None, plane_z_m: float = 0.0) -> dict:
    """A seam-free trial's metrics: the seams reported (all false), how many follow a plate's edge, and the
    most confident one's confidence.

    Parameters
    ----------
    detection : pipeline.Detection
    frame : bogie_sim.world.render.Frame, optional
        Its labels tell where the plate's outline is: a false seam whose
        points lie, at the median, within :data:`EDGE_MM` of it (on the
        plane ``plane_z_m``) follows the plate's edge
        (``false_seams_on_plate_edge``); the others lie on the plate's or
        the table's surface (scratches, markers, texture).
    plane_z_m : float
        The plates' top, where a pixel's size is measured.

    The confidence goes where a seam trial's does, so that the sweep's
    reliability table holds the false seams too (confident and wrong).
    """
    metrics = {"false_seams": float(len(detection.seams))}
    if frame is not None:
        metrics["false_seams_on_plate_edge"] = float(sum(_on_plate_edge(s.points_px, frame, plane_z_m)
                                                         for s in detection.seams))
    confidences = [s.confidence for s in detection.seams if s.confidence is not None]
    if confidences:
        metrics["confidence"] = float(max(confidences))
    return metrics


#: A false seam within this of a plate's outline (median over its points, on the plates' plane) follows the edge.
EDGE_MM = 2.0


def _on_plate_edge(points_px, frame, plane_z_m: float) -> bool:
    """Whether a seam's points lie, at the median, within :data:`EDGE_MM` of the plate's outline in the image."""
    import cv2
    import numpy as np

    from bogie_sim.world.scene import LABELS

    plate = (frame.labels == LABELS["core"]).astype(np.uint8)
    if not plate.any():
        return False
    # The outline: plate pixels with a non-plate neighbour, and their neighbours outside.
    kernel = np.ones((3, 3), np.uint8)
    outline = cv2.dilate(plate, kernel) != cv2.erode(plate, kernel)
    distance = cv2.distanceTransform((~outline).astype(np.uint8), cv2.DIST_L2, 5)
    h, w = distance.shape
    uv = np.rint(np.asarray(points_px, float)).astype(np.int64)
    inside = (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
    if not inside.any():
        return False
    pixel_mm = 1000.0 * frame.camera.footprint_m(plane_z_m)
    return bool(np.median(distance[uv[inside, 1], uv[inside, 0]]) * pixel_mm <= EDGE_MM)


def is_seam_free_row(row: dict) -> bool:
    """Whether a stored sweep row (``ResultStore.rows``) is of a seam-free scene."""
    return bool(row.get("record", {}).get("seam_free"))


def false_seam_counts(rows: list[dict]) -> list[dict]:
    """Per method and scene kind (and ``all``): scenes, scenes with a false seam, seams reported, errors.

    Parameters
    ----------
    rows : list of dict
        Stored sweep rows; only the seam-free ones count.

    Returns
    -------
    list of dict
        ``method``, ``scene_kind``, ``scenes``, ``false_seam_scenes`` (scenes
        where at least one seam was reported), ``false_seams`` (seams
        reported in all), ``on_plate_edge`` (of those, the ones along a
        plate's outline; the rest lie on a surface), ``errors`` (scenes that could not be built or
        detected on: neither right nor wrong), sorted by method, then
        ``all`` first and the kinds by name.
    """
    free = [r for r in rows if is_seam_free_row(r)]
    out = []
    for method in sorted({r["method"] for r in free}):
        mine = [r for r in free if r["method"] == method]
        kinds = sorted({r["record"]["scene_kind"] for r in mine})
        for kind in ["all"] + kinds:
            group = [r for r in mine if kind == "all" or r["record"]["scene_kind"] == kind]
            errors = [r for r in group if r["record"].get("error")]
            out.append({"method": method, "scene_kind": kind, "scenes": len(group),
                        "false_seam_scenes": sum(bool(r["found"]) for r in group if not r["record"].get("error")),
                        "false_seams": int(sum(r["metrics"].get("false_seams", 0.0) for r in group)),
                        "on_plate_edge": int(sum(r["metrics"].get("false_seams_on_plate_edge", 0.0) for r in group)),
                        "errors": len(errors)})
    return out


def write_false_seams(rows: list[dict], out_dir: str | Path, source: str = "") -> Path | None:
    """Write ``out_dir/false_seams.json`` (:func:`false_seam_counts` and the scenes with one), atomically.

    Nothing is written (None) when no row is of a seam-free scene. The
    trials listed are sorted, so the same results give the same bytes.
    """
    from bogie_sim.files import write_json_atomic

    counts = false_seam_counts(rows)
    if not counts:
        return None
    flagged = sorted((r["trial_id"], r["method"], r["record"]["scene_kind"], int(r["metrics"].get("false_seams", 0)),
                      r["record"].get("reason", "")) for r in rows if is_seam_free_row(r) and r["found"])
    return write_json_atomic(Path(out_dir) / FALSE_SEAMS_FILE, {
        "sweep": source, "counts": counts,
        "false_seam_trials": [{"trial": t, "method": m, "scene_kind": k, "seams": n, "reason": why}
                              for t, m, k, n, why in flagged]})
