"""Frames: labels against the ground truth, depth, determinism, lighting, distortion, contrast."""


import cv2
import mujoco
import numpy as np
import pytest

from bogie_sim.world import render

from bogie_sim.world import scene as scene_mod
from bogie_sim.config import ExperimentConfig
from bogie_sim.world.contrast import grey, measure_contrast
from bogie_sim.world.scene import LABELS

SMALL = {"width": 320, "height": 240}


def _config(camera=None, **sections) -> ExperimentConfig:
    return ExperimentConfig.model_validate({"camera": {**SMALL, **(camera or {})}, **sections})


def gantry_data(scene, x, y):
    """MjData with the gantry's torch tip at world (x, y), drive and load joints together."""
    data = scene.new_data()
    for joint, value in (("x", x), ("x_motor", x), ("y", y), ("y_motor", y)):
        data.qpos[scene.model.jnt_qposadr[scene.model.joint(joint).id]] = value
    mujoco.mj_forward(scene.model, data)
    return data


def visible_seam_pixels(frame, truth):
    """Projected centreline points (u, v) that lie in the image and that nothing hides."""
    points = truth.centreline_m
    uv = frame.camera.project(points)
    u, v = np.rint(uv).astype(int).T
    inside = (u >= 0) & (u < frame.camera.width) & (v >= 0) & (v < frame.camera.height)
    depth_of_point = (points @ frame.camera.R.T + frame.camera.t)[:, 2]
    seen = np.zeros(len(points), dtype=bool)
    seen[inside] = frame.depth[v[inside], u[inside]] > depth_of_point[inside] - render.OCCLUSION_TOLERANCE_M
    return uv[seen], u[seen], v[seen], int(inside.sum())


# ------------------------------------------------------------ frame basics
def test_frame_arrays_and_camera():
    scene = scene_mod.build(_config(workpiece={"profile": "parabolic"}))
    frame = render.capture(scene)
    assert frame.name == "fixed"
    assert frame.rgb.shape == frame.rgb_clean.shape == (240, 320, 3) and frame.rgb.dtype == np.uint8
    assert frame.depth.shape == frame.labels.shape == (240, 320)
    assert frame.depth.dtype == np.float32 and frame.labels.dtype == np.uint8
    assert (frame.camera.width, frame.camera.height) == (320, 240)
    present = set(np.unique(frame.labels))
    assert {LABELS["table"], LABELS["core"], LABELS["platband"], LABELS["gap"]} <= present
    assert LABELS["robot"] not in present  # parked out of view
    # Metric depth along the optical axis: the table 0.8 m below a camera looking straight down.
    table = frame.labels == LABELS["table"]
    assert np.allclose(frame.depth[table], 0.8, atol=2e-4)
    plate = np.isin(frame.labels, (LABELS["core"], LABELS["platband"]))
    assert np.median(frame.depth[plate]) == pytest.approx(0.8 - scene.truth.surface_z_m, abs=2e-4)


def test_renderer_is_reused_and_freed():
    scene = scene_mod.build(_config())
    render.capture(scene)
    render.capture(scene)
    assert len(scene._renderers) == 1
    scene.close()
    assert not scene._renderers
    render.capture(scene)  # a closed scene makes a new renderer


def test_one_frame_gives_the_segmentation_and_depth_passes():
    """The depth read behind the segmentation image is the depth pass's, to the bit (one frame drawn, not two)."""
    scene = scene_mod.build(_config(workpiece={"profile": "parabolic"}))
    renderer = render.renderer_for(scene, *scene.scene_cameras["fixed"].canvas_size)
    # The torch over the seam: robot, plates, table and the background's missed rays in one view.
    renderer.update_scene(gantry_data(scene, 0.0, 0.0), camera=scene.model.camera("fixed").id,
                          scene_option=render._render_option())
    renderer.enable_depth_rendering()
    depth = renderer.render()
    renderer.disable_depth_rendering()
    renderer.enable_segmentation_rendering()
    segmentation = renderer.render()
    renderer.disable_segmentation_rendering()
    one_segmentation, one_depth = renderer.segmentation_and_depth()
    assert len(np.unique(segmentation[..., 0])) > 3  # more than the table and the plates
    np.testing.assert_array_equal(one_segmentation, segmentation)
    assert one_depth.dtype == depth.dtype and one_depth.tobytes() == depth.tobytes()
    scene.close()


def test_unknown_camera_says_how_to_enable_it():
    scene = scene_mod.build(_config())
    with pytest.raises(ValueError, match="hand_eye.enabled"):
        render.capture(scene, "hand_eye")


# ------------------------------------------------------ labels vs truth
@pytest.mark.parametrize("distortion", [{}, {"k1": -0.25, "k2": 0.05}], ids=["pinhole", "distorted"])
@pytest.mark.parametrize("profile", ["straight", "parabolic"])
def test_fixed_camera_seam_projects_onto_gap_labels(profile, distortion):
    scene = scene_mod.build(_config({"distortion": distortion}, workpiece={"profile": profile}))
    frame = render.capture(scene)
    uv, u, v, inside = visible_seam_pixels(frame, scene.truth)
    assert len(uv) == inside == len(scene.truth.centreline_m)  # all of it in view, nothing hides it
    # The pixel each ground-truth point falls in is labelled gap.
    assert np.all(frame.labels[v, u] == LABELS["gap"])
    # And the render, made without the labels, shows a gap there: far darker than the plates
    # (light reaches a 1.5-3 mm slot's floor through its opening only; the plates see the lamp).
    grey = frame.rgb_clean.astype(float).mean(axis=2)
    plates = np.isin(frame.labels, (LABELS["core"], LABELS["platband"]))
    assert np.median(grey[v, u]) < 0.5 * np.median(grey[plates])


@pytest.mark.parametrize("distortion", [{}, {"k1": -0.2, "k2": 0.05}], ids=["pinhole", "distorted"])
def test_hand_eye_seam_projects_onto_gap_labels(distortion):
    config = _config({"distortion": distortion}, hand_eye={"enabled": True, "width": 320, "height": 240})
    scene = scene_mod.build(config)
    # The camera sits 60 mm along +x from the torch: put it over the seam's middle.
    data = gantry_data(scene, -0.06, 0.0)
    frame = render.capture(scene, "hand_eye", data=data)
    uv, u, v, inside = visible_seam_pixels(frame, scene.truth)
    assert inside > 100 and len(uv) > 100
    assert np.all(frame.labels[v, u] == LABELS["gap"])
    # The torch is in the picture and hides part of the seam.
    assert (frame.labels == LABELS["robot"]).any()


def test_gap_labels_agree_with_rendered_depth():
    """Not circular: the gap's labels come from the CameraModel, the depth from MuJoCo's rasteriser."""
    config = _config({"fovy_deg": 12.0}, workpiece={"gap": {"mode": "constant", "min_mm": 3.0, "max_mm": 3.0}})
    scene = scene_mod.build(config)
    frame = render.capture(scene)
    cam, z = frame.camera, scene.truth.surface_z_m
    vs, us = np.mgrid[: cam.height, : cam.width]
    on_plane = cam.pixel_to_plane(np.column_stack([us.ravel(), vs.ravel()]).astype(float), z)
    opening = (on_plane @ cam.R.T + cam.t)[:, 2].reshape(cam.height, cam.width)
    inside = frame.gap_coverage == 1.0
    assert inside.sum() > 200
    # Rays fully inside the opening see below the plate top (walls or table).
    assert np.all(frame.depth[inside] > opening[inside] + 0.5e-3)
    # Plate pixels next to the gap but untouched by it see the plate top.
    near = cv2.dilate((frame.labels == LABELS["gap"]).astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    plate_next = near & np.isin(frame.labels, (LABELS["core"], LABELS["platband"]))
    assert plate_next.sum() > 200
    assert np.all(np.abs(frame.depth[plate_next] - opening[plate_next]) < 0.3e-3)


def test_gap_coverage_sums_to_the_gap_area():
    config = _config(workpiece={"gap": {"mode": "constant", "min_mm": 1.5, "max_mm": 1.5}})
    scene = scene_mod.build(config)
    frame = render.capture(scene)
    truth = scene.truth
    lengths = np.linalg.norm(np.diff(truth.centreline_m, axis=0), axis=1)
    area_m2 = float(np.sum(lengths * 0.5 * (truth.gap_width_m[1:] + truth.gap_width_m[:-1])))
    # Each pixel's own area on the seam plane (it grows away from the optical axis).
    vs, us = np.nonzero(frame.gap_coverage)
    corners = [frame.camera.pixel_to_plane(np.column_stack([us + du, vs + dv]).astype(float), truth.surface_z_m)
               for du, dv in ((-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5))]
    x = np.stack([c[:, 0] for c in corners], axis=1)
    y = np.stack([c[:, 1] for c in corners], axis=1)
    pixel_area = 0.5 * np.abs(np.sum(x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y, axis=1))
    assert np.sum(frame.gap_coverage[vs, us] * pixel_area) == pytest.approx(area_m2, rel=0.003)


# ------------------------------------------------------------ determinism
def _png(array):
    ok, data = cv2.imencode(".png", array)
    assert ok
    return data.tobytes()


def test_same_config_and_seed_give_identical_bytes():
    config = _config({"noise": {"sigma": 0.01, "shot": 0.01}}, workpiece={"profile": "parabolic"})
    first = render.capture(scene_mod.build(config, seed=3))
    second = render.capture(scene_mod.build(config, seed=3))
    assert _png(first.rgb) == _png(second.rgb)
    assert _png(first.labels) == _png(second.labels)
    other = render.capture(scene_mod.build(config, seed=4))
    assert _png(other.rgb) != _png(first.rgb)
    # The seed changes the textures too, not only the noise.
    assert _png(other.rgb_clean) != _png(first.rgb_clean)


def test_seed_defaults_to_the_config_seed():
    config = _config(seed=11)
    assert scene_mod.build(config).seed == 11
    assert np.array_equal(render.capture(scene_mod.build(config)).rgb, render.capture(scene_mod.build(config, 11)).rgb)


# ---------------------------------------------------------------- lighting
def test_lighting_presets_differ():
    frames = {p: render.capture(scene_mod.build(_config(lighting={"preset": p}))) for p in ("workshop", "diffuse", "low_angle")}
    images = {p: grey(f.rgb) for p, f in frames.items()}
    for a in images:
        for b in images:
            if a < b:
                assert np.abs(images[a] - images[b]).mean() > 5.0, (a, b)
    # Diffuse light is even: the slow brightness trend across the table is the weakest.
    def unevenness(name):
        table = frames[name].labels == LABELS["table"]
        smooth = cv2.GaussianBlur(images[name], (0, 0), 25)
        return smooth[table].std() / smooth[table].mean()

    assert unevenness("diffuse") < unevenness("workshop")


def test_explicit_lights_override_the_preset():
    lamp = {"pos_mm": [0.0, 0.0, 1500.0], "dir": [0.0, 0.0, -1.0], "diffuse": [0.2, 0.2, 0.2], "castshadow": False}
    dim = render.capture(scene_mod.build(_config(lighting={"preset": "workshop", "lights": [lamp], "ambient": [0.1, 0.1, 0.1]})))
    default = render.capture(scene_mod.build(_config(lighting={"preset": "workshop"})))
    assert grey(dim.rgb).mean() < 0.8 * grey(default.rgb).mean()


# ------------------------------------------------------------- distortion
def test_distortion_changes_image_and_labels_together():
    plain = render.capture(scene_mod.build(_config(workpiece={"profile": "parabolic"})))
    bent = render.capture(scene_mod.build(_config({"distortion": {"k1": -0.3}}, workpiece={"profile": "parabolic"})))
    assert np.abs(plain.rgb.astype(int) - bent.rgb).mean() > 2.0
    # Barrel distortion squeezes the periphery: the workpiece covers fewer pixels.
    plates = (LABELS["core"], LABELS["platband"])
    assert np.isin(bent.labels, plates).sum() < 0.995 * np.isin(plain.labels, plates).sum()
    assert np.allclose(bent.camera.dist, [-0.3, 0, 0, 0, 0])


def test_sensor_effects_apply_after_the_clean_render():
    noisy = render.capture(scene_mod.build(_config({"noise": {"sigma": 0.03}, "jpeg_quality": 70})))
    assert not np.array_equal(noisy.rgb, noisy.rgb_clean)
    clean = render.capture(scene_mod.build(_config()))
    assert np.array_equal(clean.rgb, clean.rgb_clean)
    assert np.array_equal(noisy.rgb_clean, clean.rgb_clean)


# --------------------------------------------------------------- contrast
def test_contrast_parameter_moves_measured_contrast_monotonically():
    measured = []
    for contrast in (0.0, 0.08, 0.16, 0.3):
        frame = render.capture(scene_mod.build(_config(surface={"contrast": contrast})))
        measured.append(measure_contrast(frame))
    michelson = [m["plate_table_michelson"] for m in measured]
    rms = [m["plate_table_rms"] for m in measured]
    assert all(a < b for a, b in zip(michelson, michelson[1:])), michelson
    assert all(a < b for a, b in zip(rms, rms[1:])), rms
    assert michelson[0] < 0.06  # same grey: only lighting (the plates' shadows) and texture differ
    # The gap is darker than the plates beside it.
    assert all(m["seam_plate_mean_grey"][0] < m["seam_plate_mean_grey"][1] for m in measured)


def test_contrast_of_a_synthetic_frame():
    labels = np.full((40, 80), LABELS["table"], np.uint8)
    labels[:, 40:] = LABELS["core"]
    rgb = np.where(labels[..., None] == LABELS["core"], 120, 80).astype(np.uint8).repeat(3, axis=2)
    frame = type("F", (), {"rgb": rgb, "labels": labels})()
    result = measure_contrast(frame)
    assert result["plate_table_michelson"] == pytest.approx(40 / 200)
    assert result["plate_table_mean_grey"] == pytest.approx([120.0, 80.0])
    assert result["seam_plate_michelson"] is None
