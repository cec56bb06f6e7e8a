"""Board poses in front of a camera, and the rendered views of them.

A calibration is only as good as its views: :func:`held_poses` spreads the
board's centre over the image, varies its distance, and tilts it by 20 to 40
deg about axes that turn round the views (so the focal length is not
confounded with the distance, and the principal point with a tilt), as the
OpenCV guides ask of a person waving a board at a camera. Every pose keeps
the whole print in front of the camera, most of its corners in the image,
and the board above the table.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from bogie_sim.calibration.targets import Board, set_board_pose

__all__ = ["BoardPose", "held_poses", "flat_pose", "camera_axes", "render_view"]

# Share of the board's inner corners that must fall inside the image
# (ChArUco gives the corners it sees; a chessboard needs them all).
MIN_CORNERS_IN_VIEW = {"charuco": 0.7, "chessboard": 1.0}
# Pixels kept clear at the image border.
BORDER_PX = 6
# The board's lowest point stays this far above the table (metres).
FLOOR_CLEARANCE_M = 0.005
TILT_DEG = (20.0, 40.0)
IN_PLANE_DEG = 20.0
# Distance of the board, as a fraction of the nominal one.
DISTANCE_RANGE = (0.8, 1.0)
DRAWS_PER_POSE = 400


@dataclass(frozen=True)
class BoardPose:
    """Board frame -> world: ``X_world = rotation @ X_board + origin_m``."""

    rotation: np.ndarray
    origin_m: np.ndarray

    def corners_world(self, board: Board) -> np.ndarray:
        return board.object_points().astype(np.float64) @ self.rotation.T + self.origin_m

    def outline_world(self, board: Board) -> np.ndarray:
        w, h = board.size_m
        outline = np.array([[0, 0, 0], [w, 0, 0], [w, h, 0], [0, h, 0]], dtype=np.float64)
        return outline @ self.rotation.T + self.origin_m


def camera_axes(camera) -> np.ndarray:
    """OpenCV camera axes (x right, y down, z forward) in world coordinates, as columns."""
    return np.asarray(camera.R, dtype=np.float64).T


def _acceptable(pose: BoardPose, board: Board, camera, floor_z: float) -> bool:
    outline = pose.outline_world(board)
    if outline[:, 2].min() < floor_z + FLOOR_CLEARANCE_M:
        return False
    corners = pose.corners_world(board)
    depth = (np.vstack([outline, corners]) @ camera.R.T + camera.t)[:, 2]
    if depth.min() <= 0.05 * depth.max():
        return False
    uv = camera.project(corners)
    inside = ((uv[:, 0] >= BORDER_PX) & (uv[:, 0] <= camera.width - 1 - BORDER_PX)
              & (uv[:, 1] >= BORDER_PX) & (uv[:, 1] <= camera.height - 1 - BORDER_PX))
    return inside.mean() >= MIN_CORNERS_IN_VIEW[board.kind]


def held_poses(board: Board, camera, count: int, distance_m: float, rng: np.random.Generator,
               floor_z: float = 0.0) -> list[BoardPose]:
    """``count`` board poses held in front of ``camera`` (a :class:`pipeline.camera.CameraModel`).

    View ``k`` tilts the board about an axis at ``180 k / count`` deg in the
    board's plane (alternating sign), by an angle drawn in :data:`TILT_DEG`;
    its centre is aimed at a point drawn over the middle 60 % of the image,
    at a distance drawn in :data:`DISTANCE_RANGE` of ``distance_m``.

    Raises
    ------
    ValueError
        When no acceptable pose is found for a view (the board does not fit
        the view at that distance: the message says so).
    """
    axes = camera_axes(camera)
    centre = camera.centre_world
    w, h = board.size_m
    K = camera.K
    poses = []
    for k in range(count):
        for _ in range(DRAWS_PER_POSE):
            turn = np.pi * k / max(count, 1) + rng.normal(0.0, 0.1)
            sign = 1.0 if k % 2 == 0 else -1.0
            tilt = sign * np.deg2rad(rng.uniform(*TILT_DEG))
            axis = np.array([np.cos(turn), np.sin(turn), 0.0])
            spin = np.deg2rad(rng.uniform(-IN_PLANE_DEG, IN_PLANE_DEG))
            local = cv2.Rodrigues(axis * tilt)[0] @ cv2.Rodrigues(np.array([0.0, 0.0, spin]))[0]
            rotation = axes @ local
            distance = distance_m * rng.uniform(*DISTANCE_RANGE)
            u = rng.uniform(0.2, 0.8) * (camera.width - 1)
            v = rng.uniform(0.2, 0.8) * (camera.height - 1)
            ray = np.array([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], 1.0])
            middle = centre + axes @ (ray * distance)
            pose = BoardPose(rotation, middle - rotation @ np.array([w / 2, h / 2, 0.0]))
            if _acceptable(pose, board, camera, floor_z):
                poses.append(pose)
                break
        else:
            raise ValueError(f"no pose of a {w * 1e3:.0f} x {h * 1e3:.0f} mm board keeps it in view of the "
                             f"{camera.width}x{camera.height} camera at {distance_m * 1e3:.0f} mm (view {k + 1})")
    return poses


def flat_pose(board: Board, centre_xy_m, z_m: float, yaw_rad: float = 0.0) -> BoardPose:
    """The board lying print up, its centre at ``centre_xy_m``, its print at height ``z_m``.

    At ``yaw_rad = 0`` its x runs along world +x and its rows down world -y,
    so a camera whose image up is +y sees the print upright.
    """
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.diag([1.0, -1.0, -1.0])
    w, h = board.size_m
    middle = np.array([centre_xy_m[0], centre_xy_m[1], z_m], dtype=np.float64)
    return BoardPose(rotation, middle - rotation @ np.array([w / 2, h / 2, 0.0]))


def render_view(scene, camera: str, data, mocap: int, pose: BoardPose, board: Board):
    """Place the board, render ``camera`` (sensor effects and all) and detect it: ``(frame, BoardView)``."""
    from bogie_sim.world import render

    set_board_pose(data, mocap, pose.rotation, pose.origin_m)
    frame = render.capture(scene, camera, data)
    return frame, board.detect(frame.rgb)

