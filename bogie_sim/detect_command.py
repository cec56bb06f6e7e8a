"""`bogie-sim detect`: the pipeline on any image file, with optional camera and truth.

This command never builds a scene: it is the same path a user takes with a
photo from a real camera. With ``--truth`` (a ``truth.json`` from
``bogie-sim render``) it also prints the vision-only error.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bogie_sim.io import write_json_atomic

__all__ = ["detect_image", "load_truth"]


class TruthFileError(ValueError):
    """A truth.json is missing or malformed."""


def load_truth(path: Path) -> dict:
    """Read ``truth.json``; one-line :class:`TruthFileError` naming the file and field otherwise."""
    from pipeline.io import read_json

    data = read_json(path, "truth file", TruthFileError)
    seams = data.get("seams") if isinstance(data, dict) else None
    if not isinstance(seams, list) or not seams:
        raise TruthFileError(f"{path}: field 'seams' must be a non-empty list (as written by `bogie-sim render`)")
    for i, seam in enumerate(seams):
        for key in ("points_mm", "points_px"):
            points = np.asarray(seam.get(key, []), dtype=float)
            if points.ndim != 2 or points.shape[0] < 2:
                raise TruthFileError(f"{path}: field 'seams[{i}].{key}' must be a list of at least 2 points")
    return data


def detect_image(image_path: Path, out_path: Path, camera_path: Path | None = None, method: str = "robust",
                 debug_dir: Path | None = None, truth_path: Path | None = None,
                 plane_z_mm: float | None = None) -> str:
    """Detect seams in ``image_path``, write ``out_path`` (design.md section 6); return a one-paragraph summary."""
    import pipeline
    from pipeline.camera import CameraModel

    rgb = pipeline.read_image(image_path)
    camera = CameraModel.load(camera_path) if camera_path else None
    truth = load_truth(truth_path) if truth_path else None
    if method not in pipeline.available_methods():
        from bogie_sim.cli import UserError

        raise UserError(f"--method {method!r}: expected one of {', '.join(pipeline.available_methods())}")
    if camera is not None and (camera.width, camera.height) != (rgb.shape[1], rgb.shape[0]):
        from bogie_sim.cli import UserError

        raise UserError(f"{camera_path}: camera is {camera.width}x{camera.height} but {image_path} is "
                        f"{rgb.shape[1]}x{rgb.shape[0]}; use the camera.json written with this image")
    if plane_z_mm is None:
        plane_z_mm = float(truth.get("surface_z_mm", 0.0)) if truth else 0.0

    detection = pipeline.detect(rgb, method=method, keep_stages=debug_dir is not None)
    result = detection.to_dict(camera, plane_z_mm / 1000.0)
    if truth is not None:
        result["vision_error"] = _vision_error(detection, truth, camera, plane_z_mm)
    write_json_atomic(out_path, result)
    if debug_dir is not None:
        pipeline.save_debug(detection, rgb, debug_dir)

    if not detection.found:
        return f"no seam found in {image_path}: {detection.reason} ({detection.timings_ms.get('total', 0):.0f} ms)"
    lines = [f"{len(detection.seams)} seam(s) in {image_path} ({detection.timings_ms.get('total', 0):.0f} ms)"]
    for i, seam in enumerate(detection.seams):
        lines.append(f"  seam {i}: {len(seam.points_px)} points, {seam.length_px:.0f} px long, "
                     f"gap {np.median(seam.gap_width_px):.1f} px median")
    for key, err in (result.get("vision_error") or {}).items():
        shown = ", ".join(f"{k} {v:.3f}" for k, v in err.items() if isinstance(v, float))
        lines.append(f"  vision error ({key}): {shown}")
    return "\n".join(lines)


def _vision_error(detection, truth: dict, camera, plane_z_mm: float) -> dict:
    """Detected seam (the longest) against the truth seam in px and, with a camera, in mm."""
    import pipeline

    if not detection.found:
        return {"px": {"coverage": 0.0}}
    seam = detection.seams[0]
    truth_seam = truth["seams"][0]
    errors = {"px": pipeline.evaluate_seam(seam.points_px, np.asarray(truth_seam["points_px"], float), unit="px")}
    if camera is not None:
        mapped = seam.to_dict(camera, plane_z_mm / 1000.0)
        errors["mm"] = pipeline.evaluate_seam(
            np.asarray(mapped["points_mm"], float), np.asarray(truth_seam["points_mm"], float)[:, :2], unit="mm",
            gap_width=np.asarray(mapped["gap_width_mm"], float),
            truth_gap_width=np.asarray(truth_seam.get("gap_width_mm"), float) if truth_seam.get("gap_width_mm") else None)
    return errors
