"""`bogie-sim dataset-score`: detectors on a data set's split, scored in mm against its labels.

Vision only (no weld is run): the detected seam is mapped through the item's
camera onto the seam plane and compared with the true centre line over the
stations in view. An item succeeds as a sweep trial does (found, coverage of
the seam in view >= 95 %, maximum cross-track error within ``max_cte_mm``);
a seam-free item (no seam in its record) succeeds when no seam is reported,
and its ``found`` counts as a false seam (``false_seam_items``).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import cv2
import numpy as np

from bogie_sim.trials.dataset import split_files

__all__ = ["item_view", "score_item", "score_split"]


def item_view(data: Path, record: dict):
    """An item's ``(rgb, camera, plane_z_m)``: its image, its camera and the height of its seam's plane."""
    from pipeline.camera import CameraModel

    rgb = cv2.cvtColor(cv2.imread(str(data / record["file_name"]), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    camera = CameraModel.from_dict(json.loads((data / record["camera"]).read_text()))
    if record["seam"] is None:  # a seam-free item: the plates' top from its record
        return rgb, camera, float(record.get("surface_z_mm", 0.0)) * 1e-3
    return rgb, camera, float(np.mean(np.asarray(record["seam"]["points_mm"], float)[:, 2])) * 1e-3


def score_item(data: Path, record: dict, method: str, params: dict | None = None, camera_given: bool = True) -> dict:
    """One item's detection by ``method`` against its labels: found, CTE in px and mm, coverage, time.

    ``camera_given=False`` detects as on a photograph, without the camera and the seam plane; the
    seam found is still mapped through the item's camera to be scored in mm.
    """
    import pipeline
    from pipeline.plane import SeamPlane, seam_to_plane_mm

    rgb, camera, plane_z_m = item_view(data, record)
    seam = record["seam"]
    if seam is not None:
        in_view = np.asarray(seam["in_view"], bool)
        truth_mm = np.asarray(seam["points_mm"], float)
    start = time.perf_counter()
    # As in a trial: the detector knows the camera and the seam plane (a method that uses them judges in mm).
    plane = SeamPlane(camera, plane_z_m) if camera_given else None
    detection = pipeline.detect(rgb, method=method, params=params, plane=plane)
    ms = 1000.0 * (time.perf_counter() - start)
    out = {"id": record["id"], "method": method, "found": bool(detection.found), "ms": ms,
           "lighting": record["point"].get("lighting.preset"), "reason": detection.reason,
           # The first seam's (the one scored) confidence and its evidence: what a reliability table bins.
           "confidence": detection.seams[0].confidence if detection.seams else None,
           "evidence": detection.seams[0].info.get("evidence") if detection.seams else None}
    if seam is None:
        return out | {"seam_free": True, "false_seams": len(detection.seams), "cte_max_mm": float("nan"),
                      "coverage": 0.0}
    if not detection.found or in_view.sum() < 2:
        return out | {"cte_max_mm": float("nan"), "coverage": 0.0}
    truth_mm = truth_mm[in_view]
    xy_mm, _ = seam_to_plane_mm(detection.seams[0], camera, plane_z_m)
    ok = np.all(np.isfinite(xy_mm), axis=1)
    mm = pipeline.evaluate_seam(xy_mm[ok], truth_mm[:, :2], unit="mm", max_cte=2.0)
    px = pipeline.evaluate_seam(detection.seams[0].points_px, np.asarray(seam["polyline"], float)[in_view], unit="px")
    return out | {"cte_max_mm": mm["cte_max_mm"], "cte_rmse_mm": mm["cte_rmse_mm"], "coverage": mm["coverage"],
                  "cte_rmse_px": px["cte_rmse_px"]}


def score_split(data: str | Path, split: str, methods: list[str], max_cte_mm: float = 1.0, progress=None,
                params: dict | None = None, camera_given: bool = True) -> dict:
    """Every item of ``split`` (``"all"``: train, val and test) through every method: per-item rows and
    per-method summaries. ``"all"`` scores a data set that judges a network trained on another one;
    ``camera_given=False`` detects without the camera, as on photographs (:func:`score_item`)."""
    data = Path(data)
    records = [json.loads((data / "items" / f"{line.strip()}.json").read_text())
               for listed in split_files(data, split) for line in listed.read_text().splitlines() if line.strip()]
    rows = []
    for record in records:
        for method in methods:
            row = score_item(data, record, method, (params or {}).get(method), camera_given)
            # A seam-free item succeeds when nothing is reported (every seam there is false).
            row["success"] = (not row["found"] if row.get("seam_free") else
                              bool(row["found"] and row["coverage"] >= 0.95 and row["cte_max_mm"] <= max_cte_mm))
            rows.append(row)
            if progress is not None:
                progress(row)
    summary = {}
    for method in methods:
        mine = [r for r in rows if r["method"] == method]
        diffuse = [r for r in mine if r["lighting"] == "diffuse"]
        found = [r for r in mine if r["found"] and not r.get("seam_free")]
        free = [r for r in mine if r.get("seam_free")]
        summary[method] = {
            "items": len(mine), "success": sum(r["success"] for r in mine),
            "success_rate": sum(r["success"] for r in mine) / max(len(mine), 1),
            "found": len(found), "diffuse_items": len(diffuse),
            "diffuse_success": sum(r["success"] for r in diffuse),
            "median_cte_max_mm": float(np.median([r["cte_max_mm"] for r in found])) if found else float("nan"),
            "median_ms": float(np.median([r["ms"] for r in mine])) if mine else float("nan"),
            "seam_free_items": len(free), "false_seam_items": sum(r["found"] for r in free),
        }
    return {"data": str(data), "split": split, "max_cte_mm": max_cte_mm, "camera_given": camera_given,
            "summary": summary, "rows": rows}


def examples_figure(data: str | Path, ids: list[str], path: Path, title: str) -> Path:
    """Rows of (frame with the detected seam, the network's gap probability) for a few items."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import pipeline
    from bogie_sim.reports.trial_figures import save_figure
    from pipeline.methods.learned import segment

    data = Path(data)
    fig, axes = plt.subplots(len(ids), 2, figsize=(7.5, 2.9 * len(ids)), squeeze=False)
    for row, item in zip(axes, ids):
        record = json.loads((data / "items" / f"{item}.json").read_text())
        rgb = cv2.cvtColor(cv2.imread(str(data / record["file_name"])), cv2.COLOR_BGR2RGB)
        detection = pipeline.detect(rgb, method="learned")
        prob, _ = segment(rgb)
        row[0].imshow(rgb)
        truth = np.asarray(record["seam"]["polyline"])[np.asarray(record["seam"]["in_view"], bool)]
        row[0].plot(truth[:, 0], truth[:, 1], color="lime", lw=0.8, label="truth")
        if detection.found:
            s = detection.seams[0].points_px
            row[0].plot(s[:, 0], s[:, 1], color="red", lw=0.8, ls="--", label="learned")
        row[0].set_title(f"{item}: {record['point'].get('lighting.preset')}, {record['seam']['joint_type']}"
                         + ("" if detection.found else " (no seam found)"), fontsize=8)
        row[1].imshow(prob, cmap="magma", vmin=0, vmax=1)
        row[1].set_title("network: gap probability (320 px input)", fontsize=8)
        for ax in row:
            ax.set_axis_off()
    axes[0, 0].legend(fontsize=7, loc="lower right")
    fig.suptitle(title, fontsize=9)
    return save_figure(fig, path)
