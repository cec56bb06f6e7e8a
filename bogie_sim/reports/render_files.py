"""`bogie-sim render`: the files of docs/conventions.md, 'File contracts' for each camera of a scene."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bogie_sim.config import ExperimentConfig, resolved_toml
from bogie_sim.files import output_dir, write_json_atomic, write_png_atomic, write_text_atomic
from pipeline.units import MM

__all__ = ["write_render", "truth_record", "label_preview", "hand_eye_data", "place_tip"]

# A colour per label for the human-readable preview (labels.png holds the integers).
_PREVIEW_COLOURS = np.array(
    [[0, 0, 0], [90, 90, 90], [60, 120, 200], [200, 140, 50], [255, 40, 40], [60, 200, 60]], dtype=np.uint8
)


# The label names in id order (bogie_sim.world.scene.LABELS), for the preview's colour key.
_LABEL_NAMES = ("background", "table", "core", "platband", "gap", "robot")


def label_preview(labels: np.ndarray, legend: bool = True) -> np.ndarray:
    """Colour an integer label image (HxW uint8) for people; unknown labels are white.

    With ``legend``, a strip under the image names each colour (a swatch and
    the label's name and id), so the picture reads without the README.
    """
    colours = np.vstack([_PREVIEW_COLOURS, np.full((256 - len(_PREVIEW_COLOURS), 3), 255, np.uint8)])
    image = colours[labels]
    return _with_legend(image) if legend else image


def _with_legend(image: np.ndarray) -> np.ndarray:
    import cv2

    width = image.shape[1]
    per_row = 3 if width < 560 else len(_LABEL_NAMES)
    rows = -(-len(_LABEL_NAMES) // per_row)
    scale = float(np.clip(width / 900.0, 0.35, 0.8))
    line = int(round(34 * scale / 0.5))
    strip = np.full((rows * line + 10, width, 3), 255, np.uint8)
    cell = width // per_row
    for index, name in enumerate(_LABEL_NAMES):
        row, column = divmod(index, per_row)
        x0, y0 = column * cell + 6, row * line + 4
        swatch = max(8, line - 12)
        cv2.rectangle(strip, (x0, y0 + 3), (x0 + swatch, y0 + 3 + swatch),
                      tuple(int(c) for c in _PREVIEW_COLOURS[index]), -1)
        cv2.rectangle(strip, (x0, y0 + 3), (x0 + swatch, y0 + 3 + swatch), (0, 0, 0), 1)
        cv2.putText(strip, f"{index} {name}", (x0 + swatch + 5, y0 + 3 + swatch - 3), cv2.FONT_HERSHEY_SIMPLEX,
                    scale, (0, 0, 0), 1, cv2.LINE_AA)
    return np.vstack([image, strip])


def truth_record(truth, camera, contrast: dict, in_view=None, surface_z_m: float = 0.0) -> dict:
    """``truth.json``: the seam in mm, its gap, and its projection through ``camera.json``.

    A seam-free scene (``truth`` None) has ``"seams": []`` and its plates'
    top (``surface_z_m``) as ``surface_z_mm``: the plane a detector is told.
    """
    if truth is None:
        return {"seams": [], "surface_z_mm": surface_z_m / MM, "contrast": contrast}
    record = truth.to_dict()
    points_px = camera.project(truth.centreline_m)
    seam = {
        "joint": truth.profile,
        "joint_type": truth.joint,
        "points_mm": (truth.centreline_m / MM).tolist(),
        "points_px": points_px.tolist(),
        "gap_width_mm": (truth.gap_width_m / MM).tolist(),
    }
    if in_view is not None:
        # Which stations this image shows (inside the frame, not hidden): a
        # close-up or an oblique view holds part of the seam.
        seam["in_view"] = [bool(v) for v in in_view]
    extra = {k: v for k, v in record.items() if k not in ("points_mm", "gap_width_mm", "joint", "profile")}
    return {"seams": [seam], "surface_z_mm": truth.surface_z_m / MM, "contrast": contrast, **extra}


def hand_eye_data(scene, look_at_mm=None):
    """MjData with the torch placed so that the hand-eye camera looks at a table point.

    The point is ``look_at_mm``, else ``hand_eye.look_at_mm``, else the
    seam's midpoint (``workpiece.centre_mm`` in a seam-free scene). The
    camera sits beside the torch on the carriage (or the arm's wrist), so
    the tip goes over the point, the camera's optical axis is followed to
    the seam plane, and the tip moves by the miss; two passes settle it for
    the arm, whose wrist turns with the joints.
    """
    import mujoco

    from bogie_sim.robot.kinematics import kinematics_from_model

    robot = scene.config.robot
    kin = kinematics_from_model(scene.model, robot.model)
    chosen = look_at_mm if look_at_mm is not None else scene.config.hand_eye.look_at_mm
    if chosen is not None:
        target = np.asarray(chosen, dtype=float) * MM
    elif scene.truth is None:
        target = np.asarray(scene.config.workpiece.centre_mm, dtype=float) * MM  # seam-free: the plate's middle
    else:
        centre = scene.truth.centreline_m
        target = centre[len(centre) // 2, :2]
    data = scene.new_data()
    camera_id = mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_CAMERA, "hand_eye")
    z = scene.workpiece.surface_z_m
    tip = target.copy()
    for _ in range(3):
        place_tip(scene, data, kin, tip)
        position, axis = data.cam_xpos[camera_id], -data.cam_xmat[camera_id].reshape(3, 3)[:, 2]
        if abs(axis[2]) < 1e-9:
            break  # a camera looking sideways never meets the plane
        seen = position[:2] + axis[:2] * (z - position[2]) / axis[2]
        tip = tip + (target - seen)
    return data


def place_tip(scene, data, kin, tip_m) -> None:
    """Set the robot's joints (and their motor sides) so that the torch tip is over ``tip_m`` (x, y, metres)."""
    import mujoco

    robot = scene.config.robot
    tip = np.asarray(tip_m, dtype=float)[None, :2]
    q = kin.ik(tip, elbow=robot.elbow)[0] if robot.model == "arm" else kin.ik(tip)[0]
    for name, value in zip(kin.joints, q):
        for joint in (name, f"{name}_motor"):
            jid = mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_JOINT, joint)
            if jid >= 0:
                data.qpos[scene.model.jnt_qposadr[jid]] = value
    mujoco.mj_forward(scene.model, data)


def write_render(config: ExperimentConfig, out_dir: Path) -> list[Path]:
    """Build the scene, capture every camera and write its files; returns the paths written."""
    from bogie_sim.world import render
    from bogie_sim.world import scene as scene_mod
    from bogie_sim.world.contrast import measure_contrast

    with scene_mod.build(config) as scene:
        return _write_cameras(scene, config, out_dir, render, measure_contrast)


def _write_cameras(scene, config, out_dir, render, measure_contrast) -> list[Path]:
    written: list[Path] = []
    several = len(scene.cameras) > 1
    for name in scene.cameras:
        # The fixed camera sees the whole workpiece with the robot parked out
        # of view; the hand-eye camera looks at the seam from above the torch.
        frame = render.capture(scene, name, data=hand_eye_data(scene) if name == "hand_eye" else None)
        folder = output_dir(out_dir / name if several else out_dir)
        written.append(write_png_atomic(folder / "image.png", frame.rgb))
        written.append(write_png_atomic(folder / "labels.png", frame.labels))
        write_png_atomic(folder / "labels_preview.png", label_preview(frame.labels))
        frame.camera.save(folder / "camera.json")
        written.append(folder / "camera.json")
        written.append(write_json_atomic(folder / "truth.json", truth_record(
            scene.truth, frame.camera, measure_contrast(frame), frame.seam_in_view, scene.workpiece.surface_z_m)))
        written.append(write_text_atomic(folder / "config.toml", resolved_toml(config)))
    return written
