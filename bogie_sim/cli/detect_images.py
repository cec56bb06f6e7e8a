"""`bogie-sim detect`: the pipeline on any image file, with optional camera and truth.

This command never builds a scene: it is the same path a user takes with a
photo from a real camera. With ``--truth`` (a ``truth.json`` from
``bogie-sim render``) it also prints the vision-only error.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bogie_sim.files import output_dir, output_file, write_json_atomic
from pipeline.units import MM

__all__ = ["detect_image", "detect_images", "image_inputs", "load_truth", "check_camera", "plane_warning"]


#: A camera farther than this from the table's origin has, most likely, ``t`` in millimetres.
FAR_CAMERA_M = 50.0


class TruthFileError(ValueError):
    """A truth.json is missing or malformed."""


def load_truth(path: Path) -> dict:
    """Read ``truth.json``; one-line :class:`TruthFileError` naming the file and field otherwise."""
    from pipeline.io import read_json

    data = read_json(path, "truth file", TruthFileError)
    seams = data.get("seams") if isinstance(data, dict) else None
    if not isinstance(seams, list):
        raise TruthFileError(f"{path}: field 'seams' must be a list (as written by `bogie-sim render`)")
    for i, seam in enumerate(seams):
        for key in ("points_mm", "points_px"):
            points = np.asarray(seam.get(key, []), dtype=float)
            if points.ndim != 2 or points.shape[0] < 2:
                raise TruthFileError(f"{path}: field 'seams[{i}].{key}' must be a list of at least 2 points")
    return data


def check_camera(camera, path: Path) -> None:
    """Refuse a camera whose intrinsics cannot map pixels: one :class:`CameraFileError` line naming the field.

    ``K`` must be ``[[fx, s, cx], [0, fy, cy], [0, 0, 1]]`` with ``fx, fy > 0``
    (a singular K has no inverse, and every pixel's ray would be NaN), and
    ``R`` a rotation (orthonormal, not only det 1).
    """
    from pipeline.camera import CameraFileError

    K = camera.K
    if not (K[0, 0] > 0 and K[1, 1] > 0 and K[1, 0] == 0 and np.allclose(K[2], [0.0, 0.0, 1.0])):
        raise CameraFileError(f"{path}: field 'K' must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0, "
                              f"got {K.tolist()}")
    if np.linalg.cond(K) > 1e12:
        raise CameraFileError(f"{path}: field 'K' is singular (condition number {np.linalg.cond(K):.3g}); "
                              f"use the camera.json written with this image")
    if not np.allclose(camera.R @ camera.R.T, np.eye(3), atol=1e-6):
        raise CameraFileError(f"{path}: field 'R' must be a rotation matrix (R R^T = I)")


def plane_warning(camera, plane_z_mm: float, camera_path: Path) -> str:
    """Why no pixel maps onto the plane ``Z = plane_z_mm``: one line for stderr."""
    centre_z_mm = float(camera.centre_world[2]) / MM
    axis_z = float(camera.R[2, 2])  # world z of the optical axis (R's third row is the axis in world)
    if centre_z_mm <= plane_z_mm:
        why = (f"the camera is at z = {centre_z_mm:.1f} mm, not above the plane z = {plane_z_mm:.1f} mm; "
               f"check 't' in {camera_path} (metres) or --plane-z-mm")
    elif axis_z >= 0:
        why = f"the camera looks away from the plane (optical axis z = {axis_z:+.3f}); check 'R' in {camera_path}"
    else:
        why = f"the seam's viewing rays do not meet the plane z = {plane_z_mm:.1f} mm in front of the camera"
    return f"warning: points_mm are null: {why}"


def detect_image(image_path: Path, out_path: Path, camera_path: Path | None = None, method: str | None = None,
                 params: dict | None = None, debug_dir: Path | None = None, truth_path: Path | None = None,
                 plane_z_mm: float | None = None, warn=None) -> str:
    """Detect seams in ``image_path``, write ``out_path``; return a one-paragraph summary (see :func:`_detect_to_file`)."""
    return _detect_to_file(image_path, out_path, camera_path, method, params, debug_dir, truth_path, plane_z_mm,
                           warn)[1]


def _method_params(method: str, params: dict | None):
    """The parameters of ``method`` with ``params`` applied; a wrong name or value is one ``UserError`` line."""
    import pipeline
    from pipeline.methods import get_method, make_params

    from bogie_sim.cli.errors import UserError

    try:
        # Only the module of this method loads (the registry loads the others to list them on a typo).
        info = get_method(method)
    except ValueError:
        raise UserError(f"--method {method!r}: expected one of {', '.join(pipeline.available_methods())}") from None
    try:
        return make_params(info, params or None)
    except ValueError as err:
        raise UserError(f"--param for method {method!r}: {err}") from None


def _detect_to_file(image_path: Path, out_path: Path, camera_path: Path | None = None, method: str | None = None,
                    params: dict | None = None, debug_dir: Path | None = None, truth_path: Path | None = None,
                    plane_z_mm: float | None = None, warn=None) -> tuple[dict, str]:
    """Detect seams in ``image_path``, write ``out_path`` (docs/conventions.md, 'File contracts').

    Returns ``(result, summary)``: what ``out_path`` holds and a one-paragraph summary.

    Every input is checked before the detector runs, and ``--out`` before
    anything is written: a wrong one is one line (``UserError`` and the file
    errors the CLI knows), and nothing is written. ``warn`` (default: stderr)
    gets one line per result that is written but says less than asked.
    """
    import sys

    import pipeline
    from pipeline.camera import CameraModel
    from pipeline.detect import MIN_IMAGE_SIDE
    from pipeline.plane import SeamPlane, detection_record

    from pipeline.methods import DEFAULT_METHOD

    from bogie_sim.cli.errors import UserError

    warn = warn or (lambda line: print(line, file=sys.stderr))
    method = method or DEFAULT_METHOD
    parameters = _method_params(method, params)
    if plane_z_mm is not None and not np.isfinite(plane_z_mm):
        raise UserError(f"--plane-z-mm {plane_z_mm}: expected a finite height in mm")
    output_file(out_path, "--out")
    if debug_dir is not None:
        output_dir(debug_dir, "--debug")
    notes: list[str] = []
    rgb = pipeline.read_image(image_path, notes=notes)
    if min(rgb.shape[:2]) < MIN_IMAGE_SIDE:
        raise UserError(f"{image_path}: image is {rgb.shape[1]}x{rgb.shape[0]} px; the detector needs at least "
                        f"{MIN_IMAGE_SIDE} px on each side")
    camera = CameraModel.load(camera_path) if camera_path else None
    if camera is not None:
        check_camera(camera, camera_path)
    truth = load_truth(truth_path) if truth_path else None
    if camera is not None and (camera.width, camera.height) != (rgb.shape[1], rgb.shape[0]):
        raise UserError(f"{camera_path}: camera is {camera.width}x{camera.height} but {image_path} is "
                        f"{rgb.shape[1]}x{rgb.shape[0]}; use the camera.json written with this image")
    if plane_z_mm is None:
        plane_z_mm = float(truth.get("surface_z_mm", 0.0)) if truth else 0.0

    for note in notes:  # how the file was read: a deep image's bit depth, a very dark picture
        warn(f"note: {image_path}: {note}")
    if camera is not None and np.linalg.norm(camera.centre_world) > FAR_CAMERA_M:
        warn(f"warning: {camera_path}: the camera is {np.linalg.norm(camera.centre_world):.0f} m from the table's "
             f"origin; camera.json is in metres (OpenCV's form): if 't' is in millimetres, add \"units\": \"mm\"")
    # With a camera the detector judges candidates in mm on the seam plane (a band wider than a gap is a face).
    plane = SeamPlane(camera, plane_z_mm * MM) if camera is not None else None
    detection = pipeline.detect(rgb, method=method, params=parameters, keep_stages=debug_dir is not None,
                                plane=plane)
    trimmed = detection.diagnostics.get("trimmed_outside_image", 0)  # pipeline.detect keeps seams inside the image
    if trimmed:
        warn(f"warning: {method}: {trimmed} seam point(s) outside the {rgb.shape[1]}x{rgb.shape[0]} image removed")
    result = detection_record(detection, camera, plane_z_mm * MM)
    if camera is not None:
        for seam in result["seams"]:
            if not np.isfinite(np.asarray(seam["points_mm"], float)).any():
                warn(plane_warning(camera, plane_z_mm, camera_path))
                break
    if truth is not None:
        result["vision_error"] = _vision_error(detection, truth, camera, plane_z_mm)
    write_json_atomic(out_path, result)
    if debug_dir is not None:
        pipeline.save_debug(detection, rgb, debug_dir)
        from bogie_sim.reports.stages_page import write_stages_page

        # index.html / index.md beside the images: what each stage is, under it.
        write_stages_page(debug_dir, f"{Path(image_path).name} ({method}): the detector's stages")

    if not detection.found:
        return result, (f"no seam found in {image_path}: {detection.reason} "
                        f"({detection.timings_ms.get('total', 0):.0f} ms)")
    lines = [f"{len(detection.seams)} seam(s) in {image_path} ({detection.timings_ms.get('total', 0):.0f} ms)"]
    for i, seam in enumerate(detection.seams):
        lines.append(f"  seam {i}: {len(seam.points_px)} points, {seam.length_px:.0f} px long, "
                     f"gap {np.median(seam.gap_width_px):.1f} px median")
    for key, err in (result.get("vision_error") or {}).items():
        shown = ", ".join(f"{k} {v:.3f}" for k, v in err.items() if isinstance(v, float))
        lines.append(f"  vision error ({key}): {shown}")
    return result, "\n".join(lines)


def _vision_error(detection, truth: dict, camera, plane_z_mm: float) -> dict:
    """Detected seam (the longest) against the truth seam in px and, with a camera, in mm."""
    import pipeline
    from pipeline.plane import seam_record

    if not truth["seams"]:
        # A seam-free scene's truth (`"seams": []`): whatever was found is a false seam.
        return {"seam_free": {"false_seams": float(len(detection.seams))}}
    if not detection.found:
        return {"px": {"coverage": 0.0}}
    seam = detection.seams[0]
    truth_seam = truth["seams"][0]
    errors = {"px": pipeline.evaluate_seam(seam.points_px, np.asarray(truth_seam["points_px"], float), unit="px")}
    if camera is not None:
        mapped = seam_record(seam, camera, plane_z_mm * MM)
        errors["mm"] = pipeline.evaluate_seam(
            np.asarray(mapped["points_mm"], float)[:, :2], np.asarray(truth_seam["points_mm"], float)[:, :2], unit="mm",
            gap_width=np.asarray(mapped["gap_width_mm"], float),
            truth_gap_width=np.asarray(truth_seam.get("gap_width_mm"), float) if truth_seam.get("gap_width_mm") else None)
    return errors


# Image files a folder is searched for (what OpenCV reads and shop cameras write).
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp")


def image_inputs(items: list[str]) -> list[Path]:
    """The images named by ``items``: files, folders (their images, sorted) or glob patterns, in order.

    Raises ``UserError`` for an item that names nothing, a folder without
    images, or two images of one name (their ``OUT/NAME.json`` would clash).
    """
    import glob

    from bogie_sim.cli.errors import UserError

    found: list[Path] = []
    for item in items:
        path = Path(item)
        if path.is_dir():
            inside = sorted(p for p in path.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)
            if not inside:
                raise UserError(f"{item}: no image files ({', '.join(IMAGE_SUFFIXES)}) in this folder")
            found += inside
        elif any(ch in item for ch in "*?[") and not path.exists():
            matches = sorted(Path(m) for m in glob.glob(item) if Path(m).is_file())
            if not matches:
                raise UserError(f"{item}: the pattern matches no file")
            found += matches
        else:
            found.append(path)  # read_image says so if it is missing or not an image
    stems: dict[str, Path] = {}
    for path in found:
        if path.stem in stems and stems[path.stem] != path:
            raise UserError(f"{stems[path.stem]} and {path}: two images named {path.stem!r} would both write "
                            f"{path.stem}.json; give them in separate runs")
        stems[path.stem] = path
    return list(dict.fromkeys(found))


#: Images a worker process of ``detect DIR`` should get at least: a forked worker loads numba's cached
#: kernels again (about two detections' time), which fewer images would not repay.
IMAGES_PER_WORKER = 10


def default_workers(images: int) -> int:
    """Worker processes for ``images`` images: one per CPU, each with at least :data:`IMAGES_PER_WORKER` images."""
    import os

    return max(1, min(os.cpu_count() or 1, images // IMAGES_PER_WORKER))


def _detect_one(job: tuple) -> tuple[dict, list[str]]:
    """One image of :func:`detect_images` (in a worker or not): its summary record and its warning lines."""
    from bogie_sim.cli.errors import UserError

    image, out_path, camera_path, method, params, debug_dir, plane_z_mm = job
    lines: list[str] = []
    try:
        result, _ = _detect_to_file(image, out_path, camera_path, method, params, debug_dir, None, plane_z_mm,
                                    lines.append)
    except (UserError, ValueError, OSError) as err:
        # One bad file is that file's result, not the end of a folder of photographs.
        lines.append(f"skipped: {err}")
        return {"image": str(image), "out": None, "found": False, "error": str(err)}, lines
    return {"image": str(image), "out": str(out_path), "found": bool(result["found"]),
            "seams": len(result["seams"]), "reason": result.get("reason", "")}, lines


def _pool(workers: int):
    """``workers`` processes that share this one's imported detector (forked where the OS can), or None for 1.

    Forked before any detection ran in this process: no OpenCV or numba
    thread exists yet whose state a child would inherit half-way.
    """
    if workers <= 1:
        return None
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
    return ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context(method))


def detect_images(images: list[Path], out_dir: Path, camera_path: Path | None = None, method: str | None = None,
                  params: dict | None = None, debug_dir: Path | None = None, plane_z_mm: float | None = None,
                  progress: bool = True, warn=None, workers: int | None = None) -> tuple[int, str]:
    """Detect seams in many images: ``out_dir/NAME.json`` each, and ``out_dir/summary.json``.

    The inputs common to all (method, parameters, folders) are checked
    once, before any image is read. An image that cannot be read, or that the
    camera does not fit, is skipped with one line and listed in the summary
    with its reason; the others are detected. ``workers`` processes share the
    images (default :func:`default_workers`); each image's result is the one
    a single process gives, and the summary lists them in the input order.
    Returns ``(exit code, summary line)``: 0 when every image was read, 2
    when some were skipped.
    """
    import sys

    from tqdm import tqdm

    from pipeline.methods import DEFAULT_METHOD

    warn = warn or (lambda line: print(line, file=sys.stderr))
    method = method or DEFAULT_METHOD
    # Here, once: a forked worker inherits the detector's modules instead of importing them.
    _method_params(method, params)
    out_dir = output_dir(out_dir, "--out")
    if debug_dir is not None:
        output_dir(debug_dir, "--debug")
    jobs = [(image, out_dir / f"{image.stem}.json", camera_path, method, params,
             debug_dir / image.stem if debug_dir is not None else None, plane_z_mm) for image in images]
    pool = _pool(default_workers(len(images)) if workers is None else workers)
    try:
        done = pool.map(_detect_one, jobs) if pool is not None else map(_detect_one, jobs)
        records, skipped = [], 0
        bar = tqdm(zip(images, done), total=len(images), desc="detect", unit="image", disable=not progress,
                   dynamic_ncols=True)
        for image, (record, lines) in bar:
            bar.set_postfix_str(image.name)
            for line in lines:
                warn(line)
            skipped += record["out"] is None
            records.append(record)
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)
    write_json_atomic(out_dir / "summary.json", {"images": records})
    with_seam = sum(r["found"] for r in records)
    line = (f"{len(records)} image(s): {with_seam} with a seam, {len(records) - with_seam - skipped} without, "
            f"{skipped} skipped; results in {out_dir} (summary.json)")
    return (2 if skipped else 0), line
