"""The paper's detector on frames from the MuJoCo testbed (bogie_sim.world.scene.build + bogie_sim.world.render.capture).

The pipeline never imports the simulator; this test does, to check the two
end to end.
"""

import numpy as np
import pytest

import pipeline
from bogie_sim.world import render
from bogie_sim.world import scene as scene_mod
from bogie_sim.config import ExperimentConfig

PHOTO_LIKE = {"exposure": 0.45, "vignetting": 0.5, "jpeg_quality": 40,
              "noise": {"sigma": 0.02, "shot": 0.02}, "blur": {"defocus_px": 0.8}}


def _frame(profile, width, seed, camera_extra=None):
    camera = {"width": width, "height": width * 3 // 4, **(camera_extra or {})}
    config = ExperimentConfig.model_validate({"workpiece": {"profile": profile}, "camera": camera})
    with scene_mod.build(config, seed=seed) as scene:
        return scene.truth, render.capture(scene, "fixed")


def _check(truth, frame):
    truth_px = frame.camera.project(truth.centreline_m)
    detection = pipeline.detect(frame.rgb)  # the default detector
    assert detection.found, detection.reason
    seam = detection.seams[0]
    errors = pipeline.evaluate_seam(seam.points_px, truth_px)
    footprint_mm = frame.camera.footprint_m(truth.surface_z_m) * 1000
    # Measured on these six renders with robust (issue 18): vision RMS at most 0.86 px = 0.22 mm (the
    # parabolic ones; 0.02-0.07 mm straight), the planned path's RMS at most 0.23 mm, coverage at
    # least 0.966, the median gap 2.03-2.29 mm against a true gap of 1.5-3 mm (2.25 mm mid-range).
    # Bounds: 3x the worst RMS (the paper reached 2-3 mm max); the gap within the true range, which
    # is 3x the largest measured offset from its middle.
    assert errors["cte_rmse_px"] * footprint_mm < 0.7, errors
    assert errors["coverage"] > 0.9, errors
    path = pipeline.plan(seam, frame.camera, truth.surface_z_m)
    mm = pipeline.evaluate_seam(path.points_mm[path.welding], truth.centreline_m[:, :2] * 1000, unit="mm")
    assert mm["cte_rmse_mm"] < 0.7, mm
    gap_mm = np.median(path.gap_width_mm[path.welding])
    assert truth.gap_width_m.min() * 1000 <= gap_mm <= truth.gap_width_m.max() * 1000, gap_mm


@pytest.mark.slow
@pytest.mark.parametrize("profile,width,seed", [("straight", 640, 2), ("parabolic", 640, 1)])
def test_detects_the_rendered_seam(profile, width, seed):
    # At 1280x960 the default detector is held to its baseline on both joints by `make regress`
    # (CI's second step); the photo-like renders below are 1280x960 too.
    _check(*_frame(profile, width, seed))


@pytest.mark.slow
@pytest.mark.parametrize("profile,seed", [("straight", 7), ("parabolic", 8)])
def test_detects_the_seam_on_a_photo_like_degraded_render(profile, seed):
    # Dim, noisy, vignetted, slightly defocused and JPEG-compressed: a cheap workshop camera.
    truth, frame = _frame(profile, 1280, seed, PHOTO_LIKE)
    _check(truth, frame)
