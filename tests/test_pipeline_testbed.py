"""The paper's detector on frames from the MuJoCo testbed (bogie_sim.scene.build + bogie_sim.render.capture).

The pipeline never imports the simulator; this test does, to check the two
end to end. It is skipped when the testbed or offscreen rendering is missing.
"""

import numpy as np
import pytest

bogie_sim = pytest.importorskip("bogie_sim")

import pipeline  # noqa: E402


def _frame(profile, width, seed):
    scene_mod = pytest.importorskip("bogie_sim.scene")
    render = pytest.importorskip("bogie_sim.render")
    from bogie_sim.config import ExperimentConfig

    if not hasattr(scene_mod, "build") or not hasattr(render, "capture"):
        pytest.skip("the testbed has no scene.build / render.capture yet")
    config = ExperimentConfig.model_validate({"workpiece": {"profile": profile},
                                              "camera": {"width": width, "height": width * 3 // 4}})
    try:
        scene = scene_mod.build(config, seed=seed)
        frame = render.capture(scene, "fixed")
    except Exception as err:  # no GL context on this machine, and the like
        pytest.skip(f"cannot render here: {err}")
    return scene, frame


@pytest.mark.slow
@pytest.mark.parametrize("profile,width,seed", [("straight", 640, 2), ("parabolic", 640, 1),
                                                ("straight", 1280, 5), ("parabolic", 1280, 3)])
def test_detects_the_rendered_seam(profile, width, seed):
    scene, frame = _frame(profile, width, seed)
    truth_px = frame.camera.project(scene.truth.centreline_m)
    detection = pipeline.detect(frame.rgb)
    assert detection.found, detection.reason
    seam = detection.seams[0]
    errors = pipeline.evaluate_seam(seam.points_px, truth_px)
    footprint_mm = frame.camera.footprint_m(scene.truth.surface_z_m) * 1000
    # The paper reached 2-3 mm; hold the vision part to 1 mm RMS, and to 4 px.
    assert errors["cte_rmse_px"] * footprint_mm < 1.0, errors
    assert errors["cte_rmse_px"] < 4.0, errors
    assert errors["coverage"] > 0.9, errors
    path = pipeline.plan(seam, frame.camera, scene.truth.surface_z_m)
    mm = pipeline.evaluate_seam(path.points_mm[path.welding], scene.truth.centreline_m[:, :2] * 1000, unit="mm")
    assert mm["cte_rmse_mm"] < 1.0, mm
    gap_mm = np.median(path.gap_width_mm[path.welding])
    assert 0.5 * scene.truth.gap_width_m.min() * 1000 < gap_mm < 2.0 * scene.truth.gap_width_m.max() * 1000
