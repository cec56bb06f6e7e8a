"""Intrinsic calibration from rendered board views, the table registration, and their errors.

As in a shop: a board is held at :func:`bogie_sim.calibration.views.held_poses`
in front of the camera, every render goes through the sensor, OpenCV finds the
corners and ``cv2.calibrateCamera`` fits ``K`` and the distortion (``k1 k2 p1
p2``; ``k3`` fixed at 0, as for any lens without strong barrel distortion).
For the fixed camera, the board then lies flat on the workpiece at a known
place and ``cv2.solvePnP`` registers the camera to the table: the camera
model the pipeline uses (``camera.json``). Nothing here reads the true camera
except to score the result (``K_true``, ``dist_true`` and the errors).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from pipeline.camera import CameraModel
from pipeline.units import MM

__all__ = ["Calibration", "calibrate_views", "intrinsic_errors", "register_to_table", "registration_errors",
           "calibrate_camera", "board_pose", "GOALS"]

CALIBRATION_FLAGS = cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST
CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-12)
# Corners a view needs to constrain its own pose and more (OpenCV's ChArUco sample asks for 6).
MIN_CORNERS = 6
MIN_VIEWS = 3
# A corner farther than this from its reprojection, or OUTLIER_FACTOR times the median, is a false corner
# (a corner half hidden by the torch, or under a hard shadow edge): dropped, and the fit redone.
OUTLIER_PX = 0.3
OUTLIER_FACTOR = 4.0
# Pixels over the image on which two camera models are compared.
ERROR_GRID = (33, 25)
#: The goals of issue 11 for 20 views at 1280x960, checked in every record.
GOALS = {"rms_px": 0.1, "focal_pct": 0.2, "principal_px": 1.0}


@dataclass
class Calibration:
    """A calibration's record (``calibration.json``) and the calibrated camera (``camera.json``, or None)."""

    record: dict
    camera: CameraModel | None


def calibrate_views(views, width: int, height: int) -> tuple[np.ndarray, np.ndarray, float, int]:
    """``cv2.calibrateCamera`` over the views with at least :data:`MIN_CORNERS` corners.

    Returns
    -------
    K : ndarray, shape (3, 3)
    dist : ndarray, shape (5,)
    rms_px : float
        Reprojection RMS over every corner used.
    used : int
        Views used.

    Raises
    ------
    ValueError
        Fewer than :data:`MIN_VIEWS` usable views.
    """
    usable = [v for v in views if len(v) >= MIN_CORNERS]
    for _ in range(2):  # fit, drop the false corners, fit again
        if len(usable) < MIN_VIEWS:
            raise ValueError(f"the board was found in {len(usable)} of {len(views)} views (with at least "
                             f"{MIN_CORNERS} corners); a calibration needs {MIN_VIEWS}: give more --views, or "
                             f"check the light")
        rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(
            [v.object_points for v in usable], [v.image_points.reshape(-1, 1, 2) for v in usable],
            (width, height), None, None, flags=CALIBRATION_FLAGS, criteria=CRITERIA)
        residuals = [np.linalg.norm(cv2.projectPoints(v.object_points, r, t, K, dist)[0].reshape(-1, 2)
                                    - v.image_points, axis=1) for v, r, t in zip(usable, rvecs, tvecs)]
        limit = max(OUTLIER_PX, OUTLIER_FACTOR * float(np.median(np.concatenate(residuals))))
        if all(r.max() <= limit for r in residuals):
            break
        usable = [v.subset(r <= limit) for v, r in zip(usable, residuals)]
        usable = [v for v in usable if len(v) >= MIN_CORNERS]
    coefficients = np.zeros(5)
    coefficients[:dist.size] = dist.ravel()[:5]
    return K, coefficients, float(rms), len(usable)


def _grid(width: int, height: int) -> np.ndarray:
    u, v = np.meshgrid(np.linspace(0, width - 1, ERROR_GRID[0]), np.linspace(0, height - 1, ERROR_GRID[1]))
    return np.column_stack([u.ravel(), v.ravel()])


def _stats(diff: np.ndarray) -> tuple[float, float]:
    norm = np.linalg.norm(diff, axis=1)
    return float(np.sqrt(np.mean(norm**2))), float(norm.max())


def intrinsic_errors(K, dist, K_true, dist_true, width: int, height: int) -> dict:
    """The calibration's errors against the scene's camera.

    ``fx_pct``, ``fy_pct``, ``cx_pct``, ``cy_pct``: relative errors in %;
    ``cx_px``, ``cy_px``: the principal point's in pixels. Distortion is
    compared where it matters, in the image: each pixel of a grid over it is
    taken back to its ray through the true model and projected again with
    the true ``K`` and the calibrated ``dist`` (``distortion_*_px``: the lens
    alone) and with the calibrated ``K`` and ``dist`` (``model_*_px``: the
    whole intrinsic model).
    """
    K, K_true = np.asarray(K, float), np.asarray(K_true, float)
    uv = _grid(width, height)
    rays = cv2.undistortPoints(uv.reshape(-1, 1, 2), K_true, np.asarray(dist_true, float),
                               criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-12))
    points = np.column_stack([rays.reshape(-1, 2), np.ones(len(uv))])
    zero = np.zeros(3)
    lens_only = cv2.projectPoints(points, zero, zero, K_true, np.asarray(dist, float))[0].reshape(-1, 2)
    whole = cv2.projectPoints(points, zero, zero, K, np.asarray(dist, float))[0].reshape(-1, 2)
    distortion_rms, distortion_max = _stats(lens_only - uv)
    model_rms, model_max = _stats(whole - uv)
    return {
        "fx_pct": float(100.0 * (K[0, 0] - K_true[0, 0]) / K_true[0, 0]),
        "fy_pct": float(100.0 * (K[1, 1] - K_true[1, 1]) / K_true[1, 1]),
        "cx_pct": float(100.0 * (K[0, 2] - K_true[0, 2]) / K_true[0, 2]),
        "cy_pct": float(100.0 * (K[1, 2] - K_true[1, 2]) / K_true[1, 2]),
        "cx_px": float(K[0, 2] - K_true[0, 2]),
        "cy_px": float(K[1, 2] - K_true[1, 2]),
        "distortion_rms_px": distortion_rms,
        "distortion_max_px": distortion_max,
        "model_rms_px": model_rms,
        "model_max_px": model_max,
    }


def register_to_table(view, pose, board, K, dist, width: int, height: int) -> CameraModel:
    """The camera model from one view of the board lying at a known pose on the table (``cv2.solvePnP``).

    The corners' table coordinates are the board's known placement, so the
    model's world is the table's (z up from its top), as ``camera.json`` says.
    """
    if len(view) < MIN_CORNERS:
        raise ValueError(f"the board lying on the table was found with {len(view)} corners; registering the camera "
                         f"needs {MIN_CORNERS}: check that the camera sees the table's centre")
    world = (view.object_points.astype(np.float64) @ pose.rotation.T + pose.origin_m)
    R, t, _ = board_pose(view, K, dist, world)
    return CameraModel(width=width, height=height, K=K, dist=dist, R=R, t=t)


def board_pose(view, K, dist, points=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``cv2.solvePnP`` of one view, its false corners (see :data:`OUTLIER_PX`) dropped.

    Returns the rotation, the translation and which corners were kept.

    ``points`` (N, 3) replaces the view's board-frame corners (table
    coordinates of a board at a known place); the result maps them to the camera.
    """
    points = (view.object_points if points is None else points).astype(np.float64)
    image = view.image_points.astype(np.float64)
    keep = np.ones(len(view), bool)
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
    for _ in range(2):
        ok, rvec, tvec = cv2.solvePnP(points[keep], image[keep], K, dist, flags=cv2.SOLVEPNP_ITERATIVE)
        if not ok:
            raise ValueError("cv2.solvePnP found no pose of the board")
        rvec, tvec = cv2.solvePnPRefineLM(points[keep], image[keep], K, dist, rvec, tvec, criteria=criteria)
        residual = np.linalg.norm(cv2.projectPoints(points, rvec, tvec, K, dist)[0].reshape(-1, 2) - image, axis=1)
        limit = max(OUTLIER_PX, OUTLIER_FACTOR * float(np.median(residual)))
        if (residual[keep] <= limit).all() or (residual <= limit).sum() < MIN_CORNERS:
            break
        keep = residual <= limit
    return cv2.Rodrigues(rvec)[0], tvec.ravel(), keep


def registration_errors(camera: CameraModel, truth: CameraModel, plane_z_m: float) -> dict:
    """Pose errors of a registered camera and what they do on the table: pixels mapped to ``z = plane_z_m``."""
    turn = camera.R @ truth.R.T
    angle = np.degrees(np.arccos(np.clip((np.trace(turn) - 1.0) / 2.0, -1.0, 1.0)))
    uv = _grid(camera.width, camera.height)
    rms, worst = _stats((camera.pixel_to_plane(uv, plane_z_m) - truth.pixel_to_plane(uv, plane_z_m))[:, :2])
    return {"rotation_deg": float(angle),
            "centre_mm": float(np.linalg.norm(camera.centre_world - truth.centre_world) / MM),
            "table_rms_mm": rms / MM, "table_max_mm": worst / MM, "plane_z_mm": plane_z_m / MM}


def _goals(rms: float, errors: dict) -> dict:
    return {"rms_px": bool(rms <= GOALS["rms_px"]),
            "fx_fy": bool(max(abs(errors["fx_pct"]), abs(errors["fy_pct"])) <= GOALS["focal_pct"]),
            "cx_cy": bool(max(abs(errors["cx_px"]), abs(errors["cy_px"])) <= GOALS["principal_px"])}


def calibrate_camera(config, camera: str = "fixed", views: int = 20, target: str = "charuco",
                     progress: bool = False) -> Calibration:
    """Render ``views`` views of a board in front of ``camera``, calibrate it and (fixed camera) register it.

    Parameters
    ----------
    config : ExperimentConfig
        Its :data:`bogie_sim.calibration.setup.CAMERA_SECTIONS` make the camera.
    camera : {"fixed", "hand_eye"}
    views : int
        Board views rendered (at least :data:`MIN_VIEWS`).
    target : {"charuco", "chessboard"}
    progress : bool
        A progress bar on stderr.

    Returns
    -------
    Calibration
        ``record`` is ``calibration.json``; ``camera`` the registered camera
        (fixed camera), or None (the hand-eye camera moves with the robot:
        :mod:`bogie_sim.calibration.hand_eye` places it).
    """
    from tqdm import tqdm

    from bogie_sim.calibration.setup import CALIBRATION_SEED, open_bench, table_top_z
    from bogie_sim.calibration.targets import BACKING_THICKNESS_M, PRINT_OFFSET_M
    from bogie_sim.calibration.views import flat_pose, held_poses, render_view

    if views < MIN_VIEWS:
        raise ValueError(f"--views {views}: a calibration needs at least {MIN_VIEWS} views")
    rng = np.random.default_rng(np.random.SeedSequence([CALIBRATION_SEED, 0xCA1]))
    with open_bench(config, camera, target) as bench:
        truth = bench.true_camera()
        board = bench.board
        # Held above the workpiece, not through it.
        poses = held_poses(board, truth, views, bench.distance_m, rng, floor_z=table_top_z(bench.scene))
        found = []
        for pose in tqdm(poses, desc=f"calibrate {camera}", unit="view", disable=not progress, dynamic_ncols=True):
            found.append(render_view(bench.scene, camera, bench.data, bench.mocap, pose, board)[1])
        K, dist, rms, used = calibrate_views(found, truth.width, truth.height)
        errors = intrinsic_errors(K, dist, truth.K, truth.dist, truth.width, truth.height)
        record = {
            "camera": camera, "image_size": [truth.width, truth.height],
            "target": {"kind": board.kind, "columns": board.columns, "rows": board.rows,
                       "square_mm": board.square_m / MM, "marker_mm": board.marker_ratio * board.square_m / MM},
            "views": views, "views_used": used, "corners": int(sum(len(v) for v in found)),
            "K": K.tolist(), "dist": dist.tolist(), "rms_px": rms,
            "K_true": truth.K.tolist(), "dist_true": truth.dist.tolist(),
            "errors": errors, "goals": _goals(rms, errors), "goal_values": GOALS,
            "calibrate_flags": "CALIB_FIX_K3 (k1 k2 p1 p2 fitted)",
        }
        registered = None
        if camera == "fixed":
            # The board's back rests on the workpiece's top, centred under the camera's aim.
            z = table_top_z(bench.scene) + BACKING_THICKNESS_M + PRINT_OFFSET_M
            pose = flat_pose(board, np.asarray(config.camera.target_mm, float) * MM, z)
            view = render_view(bench.scene, camera, bench.data, bench.mocap, pose, board)[1]
            registered = register_to_table(view, pose, board, K, dist, truth.width, truth.height)
            record["registration"] = {"board_centre_mm": [float(v) for v in config.camera.target_mm],
                                      "board_z_mm": z / MM, "corners": len(view),
                                      **registration_errors(registered, truth, bench.scene.workpiece.surface_z_m)}
            record["camera_file"] = "camera.json"
    return Calibration(record=record, camera=registered)
