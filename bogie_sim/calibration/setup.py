"""The calibration scene: an experiment's cameras, light and sensor, a board, and the board's size.

A calibration depends on the camera, its lens and sensor, the light and the
renderer, not on the workpiece it will later look at: :func:`calibration_config`
keeps those sections of the experiment and resets the workpiece, surfaces and
pipeline to their defaults (they are only background behind the board), with
a fixed seed. So one camera configuration always gives the same calibration,
whichever experiment asks for it, and :mod:`bogie_sim.calibration.cache` can
key it on those sections alone (:data:`CAMERA_SECTIONS`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bogie_sim.calibration.targets import Board, add_board, board_for_view
from bogie_sim.config import ExperimentConfig, validate_dict

__all__ = ["CAMERA_SECTIONS", "CALIBRATION_SEED", "calibration_config", "CalibrationBench", "open_bench", "table_top_z"]

#: The experiment's sections a calibration depends on.
CAMERA_SECTIONS = ("camera", "hand_eye", "lighting", "render")
CALIBRATION_SEED = 0
# The board held this far from the camera, as a fraction of the distance to the table along the optical axis.
HOLD_FRACTION = 0.85
# Board width over the view's width at that distance.
BOARD_FILL = 0.6


def calibration_config(config: ExperimentConfig) -> ExperimentConfig:
    """The experiment's :data:`CAMERA_SECTIONS` and robot model, everything else at its default, seed fixed."""
    data = {key: config.model_dump(mode="json")[key] for key in CAMERA_SECTIONS}
    data.update(name=f"{config.name}-calibration", seed=CALIBRATION_SEED, robot={"model": config.robot.model})
    return validate_dict(data, source=f"{config.name} calibration")


@dataclass
class CalibrationBench:
    """A built calibration scene with its board, for one camera.

    Attributes
    ----------
    scene : bogie_sim.world.scene.Scene
    camera : str
        ``"fixed"`` or ``"hand_eye"``.
    board : Board
    mocap : int
        The board's mocap index.
    data : mujoco.MjData
        Robot state the views are rendered with (parked, or the hand-eye
        camera over the table's centre).
    distance_m : float
        Nominal distance of a held board from the camera.
    """

    scene: object
    camera: str
    board: Board
    mocap: int
    data: object
    distance_m: float

    def true_camera(self):
        """The camera model the scene renders with, at the bench's robot state (the truth)."""
        import mujoco

        from bogie_sim.world.cameras import pose_from_data

        mujoco.mj_forward(self.scene.model, self.data)
        return self.scene.scene_cameras[self.camera].at(*pose_from_data(self.scene.model, self.data, self.camera))

    def close(self) -> None:
        self.scene.close()

    def __enter__(self) -> "CalibrationBench":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def open_bench(config: ExperimentConfig, camera: str = "fixed", target: str = "charuco") -> CalibrationBench:
    """Build :func:`calibration_config` of ``config`` with a board sized for ``camera``'s view.

    Raises
    ------
    ValueError
        ``camera = "hand_eye"`` without ``hand_eye.enabled``, or a camera
        that does not look down at the table.
    """
    from bogie_sim.reports.render_files import hand_eye_data
    from bogie_sim.world import scene as scene_mod
    from bogie_sim.world.cameras import pose_from_data

    if camera == "hand_eye" and not config.hand_eye.enabled:
        raise ValueError("calibrating the hand-eye camera needs hand_eye.enabled = true in the experiment")
    scene = scene_mod.build(calibration_config(config))
    # The hand-eye camera over the table's centre (hand_eye_data runs the kinematics), the robot parked otherwise.
    data = hand_eye_data(scene, look_at_mm=(0.0, 0.0)) if camera == "hand_eye" else scene.new_data()
    model = scene.scene_cameras[camera].at(*pose_from_data(scene.model, data, camera))
    axis = model.R[2]  # optical axis in world coordinates
    if axis[2] > -1e-3:
        scene.close()
        raise ValueError(f"the {camera} camera does not look down at the table: it cannot see a board on it")
    distance = HOLD_FRACTION * model.centre_world[2] / -axis[2]
    view_width = distance * model.width / model.K[0, 0]
    board = board_for_view(target, view_width, BOARD_FILL)
    mocap = add_board(scene, board)
    # The board recompiled the model: a state of the new one, in the same pose.
    data = hand_eye_data(scene, look_at_mm=(0.0, 0.0)) if camera == "hand_eye" else scene.new_data()
    return CalibrationBench(scene=scene, camera=camera, board=board, mocap=mocap, data=data,
                            distance_m=float(distance))


def table_top_z(scene) -> float:
    """Height of the highest point of the workpiece (metres): where a board laid on it rests (the table: 0)."""
    return float(max((plate.vertices_m[:, 2].max() for plate in scene.workpiece.plates), default=0.0))

