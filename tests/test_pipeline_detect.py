"""pipeline.detect end to end on synthetic scenes (bogie_sim.bench.synthetic) with paper_plus (the paper's method and its additions), plus its contract and errors.

Tolerances come from the pixel footprint: on a 640x480 view of 600 mm a pixel
is ~0.94 mm, and the detector should find the gap's centre line to well
under half a pixel on average.
"""

import json

import numpy as np
import pytest

import pipeline
from bogie_sim.bench.synthetic import make_scene
from pipeline.plane import detection_record


def _check_seam(scene, detection, rmse_px=0.5, max_px=2.0, coverage=0.95):
    assert detection.found, detection.reason
    seam = detection.seams[0]
    errors = pipeline.evaluate_seam(seam.points_px, scene.truth_px)
    assert errors["cte_rmse_px"] < rmse_px, errors
    assert errors["cte_max_px"] < max_px, errors
    assert errors["coverage"] > coverage, errors
    # Half a pixel RMS is half the footprint in mm.
    assert errors["cte_rmse_px"] * scene.footprint_mm < 0.5 * max(scene.footprint_mm, 1.0)
    return seam, errors


@pytest.mark.parametrize("profile,yaw", [("straight", 0.0), ("straight", -35.0), ("parabolic", 20.0),
                                         ("parabolic", 90.0)])
def test_detects_synthetic_seam_640(profile, yaw):
    scene = make_scene(width=640, height=480, profile=profile, yaw_deg=yaw, seed=11)
    detection = pipeline.detect(scene.rgb, method="paper_plus")
    seam, _ = _check_seam(scene, detection)
    assert len(detection.seams) == 1
    # Ordered: the start is the end with the smaller u.
    assert seam.points_px[0, 0] <= seam.points_px[-1, 0]
    spacing = np.linalg.norm(np.diff(seam.points_px, axis=0), axis=1)
    assert np.all(spacing < 2.5)


def test_detects_parabolic_seam_and_gap_width_at_1280():
    scene = make_scene(width=1280, height=960, profile="parabolic", yaw_deg=15.0, seed=5)
    detection = pipeline.detect(scene.rgb, method="paper_plus")
    seam, errors = _check_seam(scene, detection, rmse_px=0.3, max_px=1.5, coverage=0.97)
    gap = pipeline.evaluate_seam(seam.points_px, scene.truth_px, gap_width=seam.gap_width_px,
                                 truth_gap_width=scene.gap_width_px)
    # Gaps of 1.7-4.3 px: measured to within half a pixel on average.
    assert abs(gap["gap_err_mean_px"]) < 0.5, gap
    assert gap["gap_err_rmse_px"] < 0.8, gap
    assert seam.info["degree"] >= 2


@pytest.mark.parametrize("width", [320, 640, 1280])
@pytest.mark.parametrize("seed", [0, 1])
def test_blank_steel_is_not_found(width, seed):
    scene = make_scene(width=width, height=width * 3 // 4, profile="none", seed=seed)
    detection = pipeline.detect(scene.rgb, method="paper_plus")
    assert not detection.found
    assert detection.seams == []
    assert detection.reason


@pytest.mark.parametrize("effects", [
    {"noise_sigma": 0.04},
    {"vignetting": 0.5},
    {"jpeg_quality": 40},
    {"brightness": 0.4},
    {"blur_px": 1.2},
    {"vignetting": 0.4, "noise_sigma": 0.03, "jpeg_quality": 60, "brightness": 0.6},
])
def test_degraded_photos_still_found(effects):
    scene = make_scene(width=640, height=480, profile="parabolic", yaw_deg=15.0, seed=7, **effects)
    detection = pipeline.detect(scene.rgb, method="paper_plus")
    # Measured over these six effects on seeds 7, 8 and 9 (issue 18): RMS at most 0.22 px, max at most
    # 1.08 px (noise, seed 9), coverage at least 0.96 on this seed (0.88 on seed 9, vignetting). Bounds:
    # 3x the worst RMS and max; coverage the 0.9 the seam must reach to be followed end to end.
    _check_seam(scene, detection, rmse_px=0.65, max_px=3.25, coverage=0.9)


def test_other_sizes_and_aspects():
    for width, height in ((480, 480), (800, 400)):
        scene = make_scene(width=width, height=height, profile="parabolic", yaw_deg=10.0, seed=2, view_mm=500)
        detection = pipeline.detect(scene.rgb, method="paper_plus")
        assert detection.image_size == (width, height)
        _check_seam(scene, detection)


def test_detection_contract_and_debug_images(tmp_path):
    scene = make_scene(width=640, height=480, profile="straight", yaw_deg=10.0, seed=3)
    detection = pipeline.detect(scene.rgb, method="paper_plus", keep_stages=True)
    assert detection.method == "paper_plus"
    for key in ("grey", "median", "sobel", "threshold", "hough", "background", "skeleton", "fit", "total"):
        assert key in detection.timings_ms
    for key in ("grey", "median", "sobel", "binary", "hough", "mask", "skeleton", "fit"):
        assert key in detection.stages
        assert detection.stages[key].shape[:2] == (480, 640)
    assert detection.stages["hough"].ndim == 3
    written = pipeline.save_debug(detection, scene.rgb, tmp_path / "debug")
    assert len(written) >= 9 and all(p.suffix == ".png" and p.stat().st_size > 0 for p in written)
    out = detection_record(detection, scene.camera, scene.plane_z_m)
    text = json.dumps(out)
    assert json.loads(text)["image_size"] == [640, 480]
    seam = out["seams"][0]
    assert len(seam["points_px"]) == len(seam["gap_width_px"]) == len(seam["points_mm"])
    assert pipeline.detect(scene.rgb, method="paper_plus").stages == {}


def test_grey_and_rgba_inputs_are_accepted():
    scene = make_scene(width=640, height=480, profile="straight", seed=4)
    from pipeline.stages.grey import to_grey

    assert pipeline.detect(to_grey(scene.rgb), method="paper_plus").found
    rgba = np.dstack([scene.rgb, np.full(scene.rgb.shape[:2], 255, np.uint8)])
    assert pipeline.detect(rgba, method="paper_plus").found


def test_input_errors_say_what_was_expected():
    with pytest.raises(TypeError, match="uint8"):
        pipeline.detect(np.zeros((100, 100, 3), np.float32))
    with pytest.raises(ValueError, match="at least 32"):
        pipeline.detect(np.zeros((20, 100, 3), np.uint8))
    with pytest.raises(ValueError, match="shape"):
        pipeline.detect(np.zeros((100, 100, 5), np.uint8))
    with pytest.raises(ValueError, match="unknown detection method 'nope'.*paper"):
        pipeline.detect(np.zeros((100, 100, 3), np.uint8), method="nope")
    with pytest.raises(ValueError, match="unknown parameter 'hough_bta'.*hough_beta"):
        pipeline.detect(np.zeros((100, 100, 3), np.uint8), method="paper_plus", params={"hough_bta": 0.5})
    with pytest.raises(ValueError, match="hough_beta"):
        pipeline.PaperParams(hough_beta=1.5)


def test_params_dict_overrides_defaults():
    scene = make_scene(width=640, height=480, profile="parabolic", seed=9)
    detection = pipeline.detect(scene.rgb, method="paper_plus", params={"fit_degree": 2, "median_implementation": "fast"})
    assert detection.found and detection.seams[0].info["degree"] == 2
    assert detection.diagnostics["params"]["fit_degree"] == 2


def test_method_registry_takes_a_second_method(monkeypatch):
    from dataclasses import dataclass

    from pipeline import methods

    # Registered for this test only: other tests see the shipped methods (each needs a baseline).
    monkeypatch.setattr(methods, "_REGISTRY", dict(methods._REGISTRY))

    @dataclass
    class NothingParams:
        reason: str = "this method never finds anything"

    @pipeline.register_method("nothing_test", NothingParams, "for the test")
    def run(rgb, params, keep_stages):
        return pipeline.Detection(found=False, method="nothing_test", image_size=(rgb.shape[1], rgb.shape[0]),
                                  reason=params.reason)

    assert {"paper", "nothing_test"} <= set(pipeline.available_methods())
    detection = pipeline.detect(np.zeros((64, 64, 3), np.uint8), method="nothing_test", params={"reason": "x"})
    assert not detection.found and detection.reason == "x" and "total" in detection.timings_ms


def test_read_image_errors_are_one_line_and_name_the_file(tmp_path):
    missing = tmp_path / "missing.png"
    with pytest.raises(pipeline.ImageReadError) as err:
        pipeline.read_image(missing)
    assert str(missing) in str(err.value) and "\n" not in str(err.value)
    bogus = tmp_path / "bogus.png"
    bogus.write_bytes(b"not an image at all")
    with pytest.raises(pipeline.ImageReadError, match="bogus.png"):
        pipeline.read_image(bogus)
    empty = tmp_path / "empty.jpg"
    empty.write_bytes(b"")
    with pytest.raises(pipeline.ImageReadError, match="empty"):
        pipeline.read_image(empty)
    with pytest.raises(pipeline.ImageReadError, match="directory"):
        pipeline.read_image(tmp_path)


def test_read_image_round_trip(tmp_path):
    from pipeline.io import write_image

    scene = make_scene(width=64, height=48, profile="none", seed=1)
    write_image(tmp_path / "a.png", scene.rgb)
    np.testing.assert_array_equal(pipeline.read_image(tmp_path / "a.png"), scene.rgb)


def test_read_image_channels_and_the_dark_percentile(tmp_path):
    # Grey files become three equal channels, BGR files RGB; the "very dark" note's percentile
    # (from a histogram, for speed) is np.percentile's, on flat, random and nearly dark images.
    import cv2

    from pipeline.io import _percentile_99

    rng = np.random.default_rng(3)
    grey = rng.integers(0, 256, (31, 47), dtype=np.uint8)
    cv2.imwrite(str(tmp_path / "g.png"), grey)
    np.testing.assert_array_equal(pipeline.read_image(tmp_path / "g.png"), np.repeat(grey[:, :, None], 3, axis=2))
    bgr = rng.integers(0, 256, (31, 47, 3), dtype=np.uint8)
    cv2.imwrite(str(tmp_path / "c.png"), bgr)
    np.testing.assert_array_equal(pipeline.read_image(tmp_path / "c.png"), bgr[:, :, ::-1])
    for image in [bgr, np.full((5, 7, 3), 17, np.uint8), (rng.random((40, 30, 3)) * 45).astype(np.uint8),
                  rng.integers(0, 256, (1, 1, 3), dtype=np.uint8)]:
        assert _percentile_99(image) == float(np.percentile(image.max(axis=2), 99))


def test_values_at_ranks_are_the_sorted_values():
    # The histogram's order statistics (the dark note's percentile, the noise level's medians).
    from pipeline.ranks import values_at_ranks

    rng = np.random.default_rng(5)
    for values in [rng.integers(-300, 300, 1001), rng.integers(0, 256, 7).astype(np.uint8), np.array([4])]:
        ranks = np.arange(values.size)
        np.testing.assert_array_equal(values_at_ranks(values, ranks), np.sort(values).astype(np.float64))
