"""The calibrated camera model of a camera configuration, made once and kept (``pipeline.camera_model = "calibrated"``).

A shop calibrates a camera once and welds many parts with it; so does the
testbed. :func:`calibrated_camera` keys a calibration on the experiment's
:data:`bogie_sim.calibration.setup.CAMERA_SECTIONS`, the robot model and
``pipeline.calibration_views`` (:func:`calibration_key`), and keeps it in
memory and as a JSON file under :func:`cache_dir`, so a sweep or the paper's
8 tests share one. The calibration itself is deterministic
(:func:`bogie_sim.calibration.setup.calibration_config`), so a cached model is
the one a fresh calibration would give: the same config and seed give the
same bytes either way.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np

from pipeline.camera import CameraModel

__all__ = ["CACHE_ENV", "CACHE_VERSION", "cache_dir", "calibration_key", "calibrated_camera"]

#: Environment variable naming the cache folder (default ``~/.cache/bogie-sim/calibration``).
CACHE_ENV = "BOGIE_SIM_CALIBRATION_CACHE"
#: Bumped when the calibration procedure changes, so older files are not reused.
CACHE_VERSION = 1
_MEMORY: dict[str, dict] = {}


def cache_dir() -> Path:
    """Where calibrations are kept: ``$BOGIE_SIM_CALIBRATION_CACHE``, else ``~/.cache/bogie-sim/calibration``."""
    return Path(os.environ.get(CACHE_ENV) or Path.home() / ".cache" / "bogie-sim" / "calibration")


def calibration_key(config, camera: str) -> str:
    """A short hash of everything the calibration of ``camera`` depends on."""
    from bogie_sim.calibration.setup import CAMERA_SECTIONS

    dumped = config.model_dump(mode="json")
    data = {key: dumped[key] for key in CAMERA_SECTIONS}
    data.update(robot=config.robot.model, camera_name=camera, views=config.pipeline.calibration_views,
                version=CACHE_VERSION)
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]


def _calibrate(config, camera: str) -> dict:
    from bogie_sim.calibration.hand_eye import calibrate_hand_eye
    from bogie_sim.calibration.intrinsics import calibrate_camera

    views = config.pipeline.calibration_views
    if camera == "fixed":
        result = calibrate_camera(config, "fixed", views=views)
        return {"record": result.record, "camera": result.camera.to_dict()}
    return {"record": calibrate_hand_eye(config, poses=views, views=views)}


def _load(config, camera: str) -> dict:
    from bogie_sim.files import output_dir, write_json_atomic

    key = calibration_key(config, camera)
    if key in _MEMORY:
        return _MEMORY[key]
    path = cache_dir() / f"{camera}-{key}.json"
    entry = None
    if path.is_file():
        try:
            entry = json.loads(path.read_text())
        except (OSError, ValueError):
            entry = None  # a damaged cache file is made again, not trusted
    if entry is None:
        entry = _calibrate(config, camera)
        output_dir(path.parent)
        write_json_atomic(path, entry)
        # Read back what was written, so a fresh calibration and a cached one are the same floats.
        entry = json.loads(path.read_text())
    _MEMORY[key] = entry
    return entry


def calibrated_camera(config, camera: str = "fixed", data=None, model=None) -> tuple[CameraModel, dict]:
    """The calibrated model of ``camera`` and its calibration record.

    Parameters
    ----------
    config : ExperimentConfig
    camera : {"fixed", "hand_eye"}
    data, model : mujoco.MjData, mujoco.MjModel
        For the hand-eye camera: the robot's state, whose torch pose (its
        forward kinematics) the calibrated camera -> torch transform is
        composed with.

    Returns
    -------
    (CameraModel, dict)
    """
    entry = _load(config, camera)
    record = entry["record"]
    if camera == "fixed":
        return CameraModel.from_dict(entry["camera"], source="calibration cache"), record
    site = model.site("torch_tip").id
    torch = np.eye(4)
    torch[:3, :3], torch[:3, 3] = data.site_xmat[site].reshape(3, 3), data.site_xpos[site]
    world_camera = torch @ np.asarray(record["hand_eye"]["camera_to_torch"], dtype=float)
    R = world_camera[:3, :3].T
    width, height = record["image_size"]
    return CameraModel(width=width, height=height, K=np.asarray(record["K"]), dist=np.asarray(record["dist"]), R=R,
                       t=-R @ world_camera[:3, 3]), record
