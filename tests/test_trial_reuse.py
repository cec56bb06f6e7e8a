"""Work kept between trials (issue 14): a taken-over GL context and a shared frame change no byte and no metric."""

import numpy as np

from bogie_sim.config import ExperimentConfig
from bogie_sim.trials.experiment import Views, run_trial, view_key
from bogie_sim.world import render, renderers
from bogie_sim.world import scene as scene_mod

SMALL = {"width": 320, "height": 240}


def _frames_equal(a, b) -> None:
    for name in ("rgb", "rgb_clean", "depth", "labels", "gap_coverage"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def _forget_everything() -> None:
    renderers.free_idle()
    scene_mod.clear_kept()


def test_a_reused_rendering_context_renders_the_bytes_of_a_fresh_one():
    first = ExperimentConfig.model_validate({"camera": SMALL, "workpiece": {"profile": "parabolic"}})
    # Another joint, light, finish and seed: other meshes, texture sizes and lamps in the same context layout.
    second = ExperimentConfig.model_validate({
        "camera": {**SMALL, "noise": {"sigma": 0.01}}, "workpiece": {"profile": "straight", "joint": "tee"},
        "lighting": {"preset": "low_angle"}, "surface": {"rust": {"coverage": 0.4}}, "seed": 5})
    # The same geometry under another light and finish: the height field and parking pose are kept too.
    third = second.model_copy(update={"lighting": second.lighting.model_copy(update={"preset": "diffuse"}),
                                      "surface": first.surface})
    # ... and under yet another light, the finish the same: its textures are kept as well.
    fourth = third.model_copy(update={"lighting": second.lighting})
    _forget_everything()
    with scene_mod.build(first, seed=1) as scene:
        render.capture(scene)
        context = next(iter(scene._renderers.values()))
        uploaded = (scene.model.tex_width.tolist(), scene.model.mesh_vertnum.tolist())
    reused = {}
    for name, config in (("second", second), ("third", third), ("fourth", fourth)):
        with scene_mod.build(config) as scene:
            if name == "fourth":
                assert all(scene_mod._LAST[kind] is textures[kind] for kind in textures), "a texture was drawn again"
            textures = {kind: scene_mod._LAST[kind] for kind in ("table_texture", "plate_textures")}
            if name == "second":
                assert (scene.model.tex_width.tolist(), scene.model.mesh_vertnum.tolist()) != uploaded
            reused[name] = render.capture(scene)
            assert next(iter(scene._renderers.values())) is context, "the idle context was not taken over"
            if name != "second":
                assert scene.height_field() is field, "the same geometry's height field was made again"
                # ... and what depends on the geometry and the view alone (the lit pixels' points, normals and
                # sky view factors, gap coverage, MuJoCo's depth and segmentation passes).
                assert all(scene_mod._LAST[kind] is kept[kind] for kind in kept), "a view's sky or coverage was made again"
            field = scene.height_field()
            kept = {kind: scene_mod._LAST[kind] for kind in ("deferred_surface", "gap_coverage", "depth_segmentation")}
    for name, config in (("second", second), ("third", third), ("fourth", fourth)):
        _forget_everything()
        with scene_mod.build(config) as scene:
            fresh = render.capture(scene)
            assert next(iter(scene._renderers.values())) is not context and scene.height_field() is not field
        _frames_equal(reused[name], fresh)
    assert not np.array_equal(reused["second"].rgb, reused["third"].rgb)


def test_a_robot_moved_into_view_is_rendered_again_not_taken_over():
    """The depth and segmentation are kept by what MuJoCo draws them from: a torch over the plates is a new pass."""
    import mujoco

    # Without the sky view factor, which is kept by the depth it sees anyway (and costs most of a first render).
    config = ExperimentConfig.model_validate({"camera": SMALL, "workpiece": {"profile": "straight"},
                                              "render": {"ambient_occlusion": False}})
    _forget_everything()
    with scene_mod.build(config) as scene:
        parked = render.capture(scene)
        kept = scene_mod._LAST["depth_segmentation"]
        data = scene.new_data()
        for joint, value in (("x", 0.0), ("x_motor", 0.0), ("y", 0.0), ("y_motor", 0.0)):
            data.qpos[scene.model.joint(joint).qposadr[0]] = value
        mujoco.mj_forward(scene.model, data)
        over = render.capture(scene, data=data)
        assert scene_mod._LAST["depth_segmentation"] is not kept
        assert (over.labels != parked.labels).any() and (over.depth < parked.depth).any()  # the torch is in view
    _forget_everything()
    with scene_mod.build(config) as scene:
        fresh = render.capture(scene, data=data)
    _frames_equal(over, fresh)


def test_methods_sharing_one_frame_give_the_metrics_of_their_own_trials():
    config = ExperimentConfig.model_validate({"camera": SMALL, "workpiece": {"profile": "straight"}, "seed": 2})
    with Views() as views:
        paper = run_trial(config, method="paper", views=views)
        shared = run_trial(config, method="robust", views=views)
        assert views.hits == 1 and shared.frame is paper.frame
    alone = run_trial(config, method="robust")
    _frames_equal(shared.frame, alone.frame)
    assert shared.found == alone.found
    drop = ("time_",)
    assert ({k: v for k, v in shared.metrics.items() if not k.startswith(drop)}
            == {k: v for k, v in alone.metrics.items() if not k.startswith(drop)})
    # The key ignores the detector and the name, nothing else.
    assert view_key(paper.config, 2) == view_key(shared.config, 2) != view_key(shared.config, 3)
    assert view_key(config, 2) != view_key(config.model_copy(update={"camera": config.camera.model_copy(
        update={"width": 322})}), 2)


def test_figures_drawn_in_the_background_are_the_bytes_drawn_inline(tmp_path):
    from bogie_sim.reports.figure_worker import FigureWriter
    from bogie_sim.reports.trial_figures import trial_figures

    from bogie_sim.trials.experiment import write_trial

    config = ExperimentConfig.model_validate({"camera": SMALL, "workpiece": {"profile": "parabolic"}, "seed": 1})
    result = run_trial(config, method="robust", out_dir=tmp_path / "inline", figures=False)
    assert result.trace is not None and result.detection.stages
    inline = trial_figures(result, tmp_path / "inline" / result.trial)
    with FigureWriter(background=True) as drawer:
        drawer.submit(result, tmp_path / "worker")
        # The trial's files with its image and stage images written by the worker too.
        write_trial(result, tmp_path / "worker", figures=False, writer=drawer)
        assert drawer._pool is not None or not drawer.background
    assert inline and all((tmp_path / "worker" / p.name).read_bytes() == p.read_bytes() for p in inline)
    images = sorted((tmp_path / "inline" / result.trial).rglob("*.png"))
    assert len(images) > len(inline) + 3  # the image and the stages
    for path in images:
        assert (tmp_path / "worker" / path.relative_to(tmp_path / "inline" / result.trial)).read_bytes() == \
            path.read_bytes(), path.name


def test_another_seed_of_the_same_geometry_takes_the_view_over():
    """The seed draws the finish and the noise, here not the geometry: the surface view is kept, the bytes fresh."""
    config = ExperimentConfig.model_validate({"camera": SMALL, "workpiece": {"profile": "parabolic"}})
    _forget_everything()
    with scene_mod.build(config, seed=0) as scene:
        render.capture(scene)
    kept = scene_mod._LAST["deferred_surface"]
    with scene_mod.build(config, seed=1) as scene:
        other = render.capture(scene)
        truth = scene.truth_key
    assert scene_mod._LAST["deferred_surface"] is kept
    _forget_everything()
    with scene_mod.build(config, seed=1) as scene:
        fresh = render.capture(scene)
        assert scene.truth_key == truth
    _frames_equal(other, fresh)


def test_the_images_of_a_scene_are_encoded_once_each_as_their_own_png(tmp_path, monkeypatch):
    import cv2

    from bogie_sim import files

    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)
    grey = rng.integers(0, 256, (48, 64), dtype=np.uint8)
    encoded_now = []
    encode = files.png_bytes
    monkeypatch.setattr(files, "png_bytes", lambda image, path="image": encoded_now.append(path) or encode(image, path))
    images = files.EncodedImages()
    images.write(tmp_path / "a.png", rgb)
    images.write(tmp_path / "b.png", rgb.copy())  # equal pixels in another array: the bytes written before
    images.write(tmp_path / "c.png", grey)
    images.write(tmp_path / "d.png", rgb.reshape(48, 192))  # the same bytes as another shape: its own image
    assert [p.name for p in encoded_now] == ["a.png", "c.png", "d.png"]
    # What the detector's own writer and write_png_atomic write for them.
    cv2.imwrite(str(tmp_path / "ref_rgb.png"), np.ascontiguousarray(rgb[:, :, ::-1]))
    cv2.imwrite(str(tmp_path / "ref_grey.png"), grey)
    for name, ref in (("a", "ref_rgb"), ("b", "ref_rgb"), ("c", "ref_grey")):
        assert (tmp_path / f"{name}.png").read_bytes() == (tmp_path / f"{ref}.png").read_bytes(), name
    assert np.array_equal(cv2.imread(str(tmp_path / "d.png"), cv2.IMREAD_UNCHANGED), rgb.reshape(48, 192))
