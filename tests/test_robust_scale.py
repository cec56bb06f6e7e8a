"""The likeness's pixel tolerances follow the image's blur: a photograph at twice the pixels, as soft.

A shop camera's frame may be 640x480 or 4000x3000, sharp or defocused; the
same scene at twice the pixels has every edge twice as wide and wandering twice
as far in pixels. The tolerances stated in pixels (the straighter edge's, the
centre line's, the roughness floor) hold for a blur of 1 px sigma and are
scaled by the image's measured blur (:func:`pipeline.stages.blur.edge_step_width`)
beyond it.
"""

import cv2
import numpy as np
import pytest

import pipeline
from dev_scenes import dev_scenes_fixture
from pipeline.methods.robust import RobustParams
from pipeline.stages.blur import edge_step_width
from test_robust_straight_edge import _band

scenes = dev_scenes_fixture("p0000-s71000", "p0006-s71000")


def _steps(sigma: float, size=(480, 640)) -> np.ndarray:
    img = np.zeros(size, np.float32)
    img[:, size[1] // 2:] = 100.0
    img[size[0] // 2:, :] += 50.0
    img = cv2.GaussianBlur(img, (0, 0), sigma)
    return img + np.random.default_rng(0).normal(0.0, 1.0, size).astype(np.float32)


@pytest.mark.parametrize("sigma", [1.0, 2.0, 3.0])
def test_edge_step_width_is_a_blurred_steps_height_over_its_slope(sigma):
    # A Gaussian-blurred step is sqrt(2 pi) sigma wide (height over steepest slope); measured
    # on the full image from edges found on a half-size copy, as the detector does.
    img = _steps(sigma, (960, 1280))
    small = cv2.resize(img, (640, 480), interpolation=cv2.INTER_AREA)
    assert edge_step_width(small, img, 2) == pytest.approx(np.sqrt(2.0 * np.pi) * sigma, rel=0.1)
    assert edge_step_width(img) == pytest.approx(np.sqrt(2.0 * np.pi) * sigma, rel=0.1)


def test_edge_step_width_of_a_frame_with_no_edge_or_one_clean_step():
    # Nothing to measure: NaN (the detector then keeps its tolerances as they are).
    assert np.isnan(edge_step_width(np.full((480, 640), 90.0, np.float32)))
    assert np.isnan(edge_step_width(np.zeros((5, 5), np.float32)))
    # One noiseless step in a flat frame (fewer edge pixels than the fraction measured): still
    # measured, on those pixels (a sharp step is about a pixel wide).
    step = np.zeros((480, 640), np.float32)
    step[:, 320:] = 100.0
    assert 0.5 < edge_step_width(step) < 1.5
    with pytest.raises(ValueError, match="grey images expected"):
        edge_step_width(np.zeros((48, 64, 3), np.float32))


def _upsampled(rgb: np.ndarray, k: int = 2) -> np.ndarray:
    return cv2.resize(rgb, None, fx=k, fy=k, interpolation=cv2.INTER_CUBIC)


def test_a_scene_at_twice_the_pixels_is_found_as_at_its_own(scenes):
    folder, records = scenes
    lost_unscaled = 0
    for record in records:
        rgb = cv2.cvtColor(cv2.imread(str(folder / record["file_name"])), cv2.COLOR_BGR2RGB)
        truth = np.asarray(record["seam"]["polyline"], float)[np.asarray(record["seam"]["in_view"], bool)]
        big = _upsampled(rgb)
        det = pipeline.detect(big, method="robust")
        assert det.found, (record["id"], det.reason)
        # On the seam to within 2 px of the original frame (4 of the upsampled), over 90 % of it.
        errors = pipeline.evaluate_seam(det.seams[0].points_px / 2.0, truth, unit="px", max_cte=2.0)
        assert errors["cte_max_px"] < 2.0 and errors["coverage"] > 0.9, (record["id"], errors)
        # The image's blur doubled with it: the tolerances scaled by it.
        assert det.diagnostics["edge_step_width_px"] > 1.6 * pipeline.detect(rgb, method="robust").diagnostics[
            "edge_step_width_px"]
        fixed = pipeline.detect(big, method="robust", params=RobustParams(blur_scaled_tolerances=False))
        lost_unscaled += not fixed.found
    # With the tolerances fixed in pixels the same scenes are lost: the scaling is what holds them.
    assert lost_unscaled >= 1


def test_a_streak_at_twice_the_pixels_is_still_not_a_seam():
    # Two ragged borders stay ragged when the image is scaled: still refused.
    streak = _upsampled(_band(2.0))
    det = pipeline.detect(streak, method="robust")
    assert not det.found and "not seam-like" in det.reason
    # ... by its straighter edge, as at its own size: without that feature it passes.
    assert pipeline.detect(streak, method="robust", params=RobustParams(straight_edge_scale_px=0.0)).found
