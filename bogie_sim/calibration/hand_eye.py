"""Hand-eye calibration of the camera on the torch carriage: camera -> torch, from robot poses over a board.

The robot moves the hand-eye camera to N poses over a board lying on the
workpiece; at each the controller reports the torch's pose (its forward
kinematics, here MuJoCo's ``torch_tip`` site) and ``cv2.solvePnP`` the
board's pose in the camera. Two solutions are written:

- ``cv2.calibrateHandEye`` with Tsai, Park and Daniilidis (the classic
  ``AX = XB`` solvers). They take the rotation from the *rotation axes* of
  the relative motions. The testbed's robots move in a plane: the gantry
  only translates (no rotation at all: the rotation, then the translation,
  are undetermined), the arm turns about parallel vertical axes (the
  rotation about that axis and the translation along it are undetermined).
  Their results are reported with that diagnosis, not used.
- ``planar``: what is observable, solved jointly. Unknowns: the camera in
  the torch frame (6) and the board's place on the table (x, y, yaw); the
  board lies flat on the workpiece of known thickness, so its height and
  tilt are known, which fixes the component along the vertical that no
  planar motion can show. Pure translations fix the rotation (the camera's
  displacement is the torch's, turned); yaws fix the horizontal offset. The
  gantry cannot tell its horizontal offset from the board's place, so the
  board's origin corner is touched off with the torch tip (a reading good to
  :data:`TOUCH_SIGMA_MM`) as a shop does. A bundle adjustment over every
  corner of every view (``scipy.optimize.least_squares``) gives the answer,
  and the Jacobian's null space names anything still unobservable.
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy.optimize import least_squares

from pipeline.units import MM

__all__ = ["calibrate_hand_eye", "motion_diagnosis", "solve_planar", "transform_errors", "CLASSIC_METHODS",
           "HAND_EYE_GOALS"]

CLASSIC_METHODS = {"tsai": cv2.CALIB_HAND_EYE_TSAI, "park": cv2.CALIB_HAND_EYE_PARK,
                   "daniilidis": cv2.CALIB_HAND_EYE_DANIILIDIS}
#: Issue 11's goals for the recovered camera -> torch transform.
HAND_EYE_GOALS = {"translation_mm": 0.2, "rotation_deg": 0.05}
#: 1-sigma error of touching the torch tip to the board's origin corner (x and y).
TOUCH_SIGMA_MM = 0.02
# 1-sigma corner position error assumed for weighting (the intrinsic RMS is of this order).
CORNER_SIGMA_PX = 0.05
# Robot moves over the board: the camera's offsets from the board's centre, as fractions of the free view.
OFFSET_FRACTION = 0.8
PARAMETER_NAMES = ("camera_rx", "camera_ry", "camera_rz", "camera_tx", "camera_ty", "camera_tz",
                   "board_x", "board_y", "board_yaw")
# Singular values below this fraction of the largest mark an unobservable direction.
NULL_FRACTION = 1e-6
PARALLEL_AXES_DEG = 1.0
MIN_POSES = 3


def _homogeneous(R, t) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, np.ravel(t)
    return T


def _inverse(T) -> np.ndarray:
    R, t = T[:3, :3], T[:3, 3]
    return _homogeneous(R.T, -R.T @ t)


def transform_errors(T, T_true) -> dict:
    """Translation (mm) and rotation (deg) between two 4x4 transforms."""
    turn = T[:3, :3] @ T_true[:3, :3].T
    angle = np.degrees(np.arccos(np.clip((np.trace(turn) - 1.0) / 2.0, -1.0, 1.0)))
    delta = (T[:3, 3] - T_true[:3, 3]) / MM
    return {"translation_mm": float(np.linalg.norm(delta)), "translation_xyz_mm": delta.tolist(),
            "rotation_deg": float(angle)}


def motion_diagnosis(torch_poses: list[np.ndarray]) -> dict:
    """Whether the robot's relative motions determine ``AX = XB`` for rotation-axis methods.

    Returns the largest relative rotation, the largest angle between the
    rotation axes of the motions that rotate, and a sentence saying what is
    undetermined (empty when nothing is).
    """
    axes, angles = [], []
    for a in range(len(torch_poses)):
        for b in range(a + 1, len(torch_poses)):
            motion = _inverse(torch_poses[a]) @ torch_poses[b]
            rvec = cv2.Rodrigues(motion[:3, :3])[0].ravel()
            angle = float(np.linalg.norm(rvec))
            angles.append(np.degrees(angle))
            if np.degrees(angle) > 0.5:
                axes.append(rvec / angle)
    spread = 0.0
    for i in range(len(axes)):
        for j in range(i + 1, len(axes)):
            spread = max(spread, float(np.degrees(np.arccos(np.clip(abs(axes[i] @ axes[j]), -1.0, 1.0)))))
    largest = max(angles, default=0.0)
    if not axes:
        reason = ("degenerate: the torch only translates (largest relative rotation {:.2g} deg), so rotation-axis "
                  "methods (Tsai, Park, Daniilidis) have no axis to align; the translation of camera -> torch is "
                  "not observable from the motions at all").format(largest)
    elif spread < PARALLEL_AXES_DEG:
        reason = (f"degenerate: every rotation is about parallel axes (spread {spread:.2g} deg; a planar robot "
                  "yaws about the vertical), so the rotation about that axis and the translation along it are not "
                  "determined by rotation-axis methods (Tsai, Park, Daniilidis)")
    else:
        reason = ""
    return {"largest_rotation_deg": largest, "axis_spread_deg": spread, "degenerate": bool(reason),
            "reason": reason}


def _classic(torch_poses, board_in_camera) -> dict:
    """``cv2.calibrateHandEye`` with each of :data:`CLASSIC_METHODS`: 4x4 camera -> torch (or the error)."""
    R_g = [T[:3, :3] for T in torch_poses]
    t_g = [T[:3, 3].reshape(3, 1) for T in torch_poses]
    R_c = [T[:3, :3] for T in board_in_camera]
    t_c = [T[:3, 3].reshape(3, 1) for T in board_in_camera]
    out = {}
    # OpenCV logs its own refusal of degenerate motions; the record says why instead (motion_diagnosis).
    level = cv2.utils.logging.getLogLevel()
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
    try:
        for name, flag in CLASSIC_METHODS.items():
            try:
                R, t = cv2.calibrateHandEye(R_g, t_g, R_c, t_c, method=flag)
                T = _homogeneous(R, t)
                out[name] = T if np.all(np.isfinite(T)) and abs(np.linalg.det(R) - 1.0) < 1e-3 else None
            except cv2.error:
                out[name] = None
    finally:
        cv2.utils.logging.setLogLevel(level)
    return out


def _board_pose(params, board_z, flip) -> np.ndarray:
    x, y, yaw = params[6:9]
    c, s = np.cos(yaw), np.sin(yaw)
    return _homogeneous(np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ flip, [x, y, board_z])


def _camera_pose(params) -> np.ndarray:
    return _homogeneous(cv2.Rodrigues(np.asarray(params[:3], float))[0], params[3:6])


def solve_planar(torch_poses, views, K, dist, board_z: float, touched_xy, initial_yaw: float = 0.0) -> dict:
    """The bundle adjustment of the module docstring.

    Parameters
    ----------
    torch_poses : list of ndarray, shape (4, 4)
        Torch -> base (world) per pose.
    views : list of BoardView
        The board's corners found at each pose.
    K, dist : ndarray
        The hand-eye camera's calibrated intrinsics.
    board_z : float
        Height of the board's print (metres), known from what it lies on.
    touched_xy : array_like, shape (2,)
        The board's origin corner as read by the robot when its tip touched it (metres).
    initial_yaw : float
        Starting yaw of the board (radians; it is laid square to the table).

    Returns
    -------
    dict
        ``camera_to_torch`` (4x4), ``board_in_world`` (4x4), ``rms_px``,
        ``unobservable`` (named null directions, empty when none).
    """
    from bogie_sim.calibration.intrinsics import board_pose

    flip = np.diag([1.0, -1.0, -1.0])  # the print faces up: board z into the plate is world -z
    touched = np.asarray(touched_xy, dtype=float)
    used = [(T, v) for T, v in zip(torch_poses, views) if len(v) >= 6]
    if len(used) < MIN_POSES:
        raise ValueError(f"the board was found in {len(used)} of {len(views)} hand-eye poses; the solve needs "
                         f"{MIN_POSES}: give more --poses")
    # Start: the board where it was touched, and the camera from the first view's board pose.
    start = np.zeros(9)
    start[6:8], start[8] = touched, initial_yaw
    T0, v0 = used[0]
    board_cam = _homogeneous(*board_pose(v0, K, dist)[:2])
    X0 = _inverse(T0) @ _board_pose(start, board_z, flip) @ _inverse(board_cam)
    start[:3] = cv2.Rodrigues(X0[:3, :3])[0].ravel()
    start[3:6] = X0[:3, 3]
    objects = [np.column_stack([v.object_points.astype(float), np.ones(len(v))]) for _, v in used]
    inverse_torch = [_inverse(T) for T, _ in used]

    def residuals(params, with_touch=True):
        X_inv = _inverse(_camera_pose(params))
        board = _board_pose(params, board_z, flip)
        out = []
        for T_inv, points, (_, view) in zip(inverse_torch, objects, used):
            camera = (X_inv @ T_inv @ board @ points.T).T[:, :3]
            uv = cv2.projectPoints(camera, np.zeros(3), np.zeros(3), K, dist)[0].reshape(-1, 2)
            out.append(((uv - view.image_points) / CORNER_SIGMA_PX).ravel())
        if with_touch:
            out.append((params[6:8] - touched) / (TOUCH_SIGMA_MM * MM))
        return np.concatenate(out)

    fit = least_squares(residuals, start, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=2000)
    # Directions the views alone leave free (the touch-off is what pins them).
    jacobian = least_squares(lambda p: residuals(p, with_touch=False), fit.x, max_nfev=1).jac
    _, singular, vt = np.linalg.svd(jacobian, full_matrices=False)
    free = []
    for value, direction in zip(singular, vt):
        if value < NULL_FRACTION * singular[0]:
            parts = np.argsort(-np.abs(direction))[:2]
            free.append(" with ".join(sorted(PARAMETER_NAMES[p] for p in parts if abs(direction[p]) > 0.2)))
    image_residuals = residuals(fit.x, with_touch=False) * CORNER_SIGMA_PX
    return {"camera_to_torch": _camera_pose(fit.x), "board_in_world": _board_pose(fit.x, board_z, flip),
            "rms_px": float(np.sqrt(np.mean(image_residuals.reshape(-1, 2) ** 2) * 2)), "poses_used": len(used),
            "unobservable_from_views": free}


def _tip_targets(count: int, centre_xy, offset, rng) -> np.ndarray:
    """Camera centres over the board: a ring and its centre, jittered, so both axes are moved along."""
    angles = 2 * np.pi * np.arange(count) / count
    radius = np.where(np.arange(count) % 3 == 0, 0.3, 1.0)
    points = np.column_stack([np.cos(angles), np.sin(angles)]) * radius[:, None] * offset
    return np.asarray(centre_xy) + points + rng.normal(0.0, 0.05, (count, 2)) * offset


def calibrate_hand_eye(config, poses: int = 12, views: int = 12, target: str = "charuco",
                       progress: bool = False, intrinsics: dict | None = None) -> dict:
    """Calibrate the hand-eye camera's intrinsics, then camera -> torch from ``poses`` robot poses.

    ``intrinsics``, a record of :func:`bogie_sim.calibration.intrinsics.calibrate_camera`
    of the hand-eye camera, is used instead of calibrating them again.

    Returns
    -------
    dict
        The ``calibration.json`` record: the intrinsic calibration's fields,
        and under ``hand_eye`` the true and recovered transforms (4x4,
        metres), each solver's errors in mm and degrees, the motion
        diagnosis and what was observable.
    """
    import mujoco
    from tqdm import tqdm

    from bogie_sim.calibration.intrinsics import board_pose, calibrate_camera
    from bogie_sim.calibration.setup import CALIBRATION_SEED, open_bench, table_top_z
    from bogie_sim.calibration.targets import BACKING_THICKNESS_M, PRINT_OFFSET_M
    from bogie_sim.calibration.views import flat_pose, render_view
    from bogie_sim.reports.render_files import place_tip
    from bogie_sim.robot.kinematics import kinematics_from_model

    if poses < MIN_POSES:
        raise ValueError(f"--poses {poses}: a hand-eye calibration needs at least {MIN_POSES} poses")
    if not config.hand_eye.enabled:
        raise ValueError("hand-eye calibration needs hand_eye.enabled = true in the experiment")
    if intrinsics is None:
        intrinsics = calibrate_camera(config, "hand_eye", views=views, target=target, progress=progress).record
    record = dict(intrinsics)
    K, dist = np.array(record["K"]), np.array(record["dist"])
    rng = np.random.default_rng(np.random.SeedSequence([CALIBRATION_SEED, 0x4E1]))
    with open_bench(config, "hand_eye", target) as bench:
        scene, board, data = bench.scene, bench.board, bench.data
        kin = kinematics_from_model(scene.model, config.robot.model)
        z = table_top_z(scene) + BACKING_THICKNESS_M + PRINT_OFFSET_M
        yaw = np.deg2rad(rng.uniform(-3.0, 3.0))  # laid square to the table by eye
        pose = flat_pose(board, (0.0, 0.0), z, yaw)
        model, site = scene.model, scene.model.site("torch_tip").id
        truth = bench.true_camera()
        camera_offset = truth.centre_world[:2] - data.site_xpos[site][:2]
        view_m = (truth.centre_world[2] - z) * np.array([truth.width / truth.K[0, 0], truth.height / truth.K[1, 1]])
        free = np.maximum(view_m - np.array(board.size_m), 0.0) / 2 * OFFSET_FRACTION
        torch_poses, board_in_camera, found, true_X = [], [], [], []
        for target_xy in tqdm(_tip_targets(poses, (0.0, 0.0), free.min(), rng), desc="hand-eye poses", unit="pose",
                              disable=not progress, dynamic_ncols=True):
            place_tip(scene, data, kin, target_xy - camera_offset)
            frame, view = render_view(scene, "hand_eye", data, bench.mocap, pose, board)
            mujoco.mj_forward(model, data)
            T_torch = _homogeneous(data.site_xmat[site].reshape(3, 3), data.site_xpos[site])
            T_cam = _inverse(_homogeneous(frame.camera.R, frame.camera.t))
            true_X.append(_inverse(T_torch) @ T_cam)
            if len(view) < 6:
                continue
            R, t, keep = board_pose(view, K, dist)
            torch_poses.append(T_torch)
            board_in_camera.append(_homogeneous(R, t))
            found.append(view.subset(keep))
        X_true = true_X[0]
        # The tip touched to the board's origin corner: the robot's reading of where it is.
        touched = pose.origin_m[:2] + rng.normal(0.0, TOUCH_SIGMA_MM * MM, 2)
        planar = solve_planar(torch_poses, found, K, dist, z, touched)
    diagnosis = motion_diagnosis(torch_poses)
    classic = _classic(torch_poses, board_in_camera)
    errors = {"planar": transform_errors(planar["camera_to_torch"], X_true)}
    for name, T in classic.items():
        errors[name] = transform_errors(T, X_true) if T is not None else None
    best = errors["planar"]
    record["hand_eye"] = {
        "robot": config.robot.model, "poses": poses, "poses_used": planar["poses_used"],
        "camera_to_torch_true": X_true.tolist(),
        "camera_to_torch": planar["camera_to_torch"].tolist(),
        "method": "planar",
        "classic": {name: (T.tolist() if T is not None else None) for name, T in classic.items()},
        "errors": errors,
        "goals": {"translation_mm": bool(best["translation_mm"] <= HAND_EYE_GOALS["translation_mm"]),
                  "rotation_deg": bool(best["rotation_deg"] <= HAND_EYE_GOALS["rotation_deg"])},
        "goal_values": HAND_EYE_GOALS,
        "motions": diagnosis,
        "observability": (
            "the board lies flat at a known height: its tilt and height are known, which fixes the camera's "
            "offset along the vertical that no planar motion shows; the board's origin corner was touched off "
            f"with the torch tip (sigma {TOUCH_SIGMA_MM} mm): it fixes what the views leave free"),
        "unobservable_from_views": planar["unobservable_from_views"],
        "board_touch_mm": (touched / MM).tolist(),
        "reprojection_rms_px": planar["rms_px"],
    }
    return record
