"""The default detector (robust) under the conditions of issue 10, on synthetic scenes (no simulator).

Every scene is drawn by :mod:`bogie_sim.bench.synthetic`, whose analytic geometry is
the ground truth. Tolerances come from the pixel footprint: a view 360 mm
across on 640 px is 0.56 mm a pixel, so the paper's 0.5 mm bound on the
cross-track error is about one pixel; coverage is asked to 0.9 of the seam
in view (the last profiles at each end straddle the plates' ends).
"""

import numpy as np
import pytest

import pipeline
from bogie_sim.bench.synthetic import make_scene
from pipeline.types import Seam, ends_at_border

# A resolvable gap: 1.5-3 mm on 0.56 mm pixels is 2.7-5.4 px.
RESOLVED = dict(view_mm=360.0, gap_min_mm=1.5, gap_max_mm=3.0)


def _in_view(truth_px, size):
    w, h = size
    inside = (truth_px[:, 0] >= 0) & (truth_px[:, 0] <= w - 1) & (truth_px[:, 1] >= 0) & (truth_px[:, 1] <= h - 1)
    return truth_px[inside]


def _errors(scene, detection):
    assert detection.found, detection.reason
    seam = detection.seams[0]
    return pipeline.evaluate_seam(seam.points_px, _in_view(scene.truth_px, detection.image_size))


@pytest.mark.parametrize("core_grey, platband_grey", [(0.2, 0.6), (0.6, 0.2)])
@pytest.mark.parametrize("yaw_deg", [3.0, 30.0])
def test_butt_seam_between_plates_three_times_apart_in_brightness(core_grey, platband_grey, yaw_deg):
    # Plates of different finish: one reflects three times what the other does. The gap is a
    # slot 10 mm deep and 1.5-3 mm wide, its floor in the lamp's shadow: near black. (A gap whose
    # floor is lit to more than a tenth of the darker plate is taken for a cast shadow; see
    # RobustParams.unequal_min_contrast and docs/detectors.md.)
    scene = make_scene(**RESOLVED, plate_grey=core_grey, plate_grey_delta=platband_grey - core_grey, gap_grey=0.004,
                       yaw_deg=yaw_deg)
    errors = _errors(scene, pipeline.detect(scene.rgb, method="robust"))
    one_mm_px = 1.0 / scene.footprint_mm
    assert errors["cte_max_px"] < 0.5 * one_mm_px, errors
    assert errors["coverage"] > 0.9, errors


def test_close_up_with_no_table_and_the_seam_leaving_the_frame():
    # 80 mm across: the plates fill the view and the seam runs out of both sides.
    scene = make_scene(view_mm=80.0, length_mm=300.0, gap_min_mm=1.0, gap_max_mm=1.6, plate_grey=0.25,
                       plate_grey_delta=0.35, gap_grey=0.004)
    assert not (scene.labels == 1).any(), "the close-up must show no table"
    detection = pipeline.detect(scene.rgb, method="robust")
    errors = _errors(scene, detection)
    seam = detection.seams[0]
    assert errors["cte_max_px"] < 0.5 / scene.footprint_mm, errors
    assert errors["coverage"] > 0.95, errors
    assert seam.truncated == (True, True)
    w, h = detection.image_size
    # Never past the border.
    assert seam.points_px[:, 0].min() >= 0 and seam.points_px[:, 0].max() <= w - 1
    assert seam.points_px[:, 1].min() >= 0 and seam.points_px[:, 1].max() <= h - 1


def test_a_seam_ending_in_view_is_not_truncated_and_is_found_to_its_ends():
    scene = make_scene(**RESOLVED)
    detection = pipeline.detect(scene.rgb, method="robust")
    errors = _errors(scene, detection)
    assert errors["coverage"] > 0.95, errors
    assert detection.seams[0].truncated == (False, False)


def test_confidence_is_a_product_of_its_evidence_in_0_1():
    clean = make_scene(**RESOLVED)
    noisy = make_scene(**RESOLVED, noise_sigma=0.05, blur_px=1.2, brightness=0.6)
    a = pipeline.detect(clean.rgb, method="robust").seams[0]
    b = pipeline.detect(noisy.rgb, method="robust")
    for seam in [a] + b.seams:
        evidence = seam.info["evidence"]
        assert all(0.0 <= v <= 1.0 for v in evidence.values()), evidence
        assert seam.confidence == pytest.approx(float(np.prod(list(evidence.values()))))
    if b.found:
        assert b.seams[0].confidence <= a.confidence
    out = a.to_dict()
    assert out["confidence"] == a.confidence and out["truncated"] == [False, False]


def test_a_large_noisy_jpeg_photograph_is_located_at_its_own_scale():
    # 2000 px wide: located on a reduced image, the result mapped back to the photo's pixels.
    scene = make_scene(**RESOLVED, width=2000, height=1500, blur_px=2.0, noise_sigma=0.02, jpeg_quality=80,
                       brightness=0.7)
    detection = pipeline.detect(scene.rgb, method="robust")
    errors = _errors(scene, detection)
    assert detection.image_size == (2000, 1500)
    assert errors["cte_max_px"] < 0.5 / scene.footprint_mm, errors
    assert errors["coverage"] > 0.9, errors
    median_gap = float(np.median(detection.seams[0].gap_width_px))
    assert median_gap == pytest.approx(float(np.median(scene.gap_width_px)), abs=0.3 / scene.footprint_mm)


@pytest.mark.parametrize("overrides", [
    dict(profile="none"),
    dict(profile="none", noise_sigma=0.03, scratches=200),
    dict(gap_min_mm=0.0, gap_max_mm=0.0),
    dict(gap_min_mm=0.0, gap_max_mm=0.0, plate_grey=0.2, plate_grey_delta=0.4),
], ids=["blank", "blank-noisy-scratched", "single-plate", "two-plates-touching-3x"])
def test_no_seam_where_there_is_none(overrides):
    scene = make_scene(**{**RESOLVED, **overrides})
    detection = pipeline.detect(scene.rgb, method="robust")
    assert not detection.found, [(s.confidence, s.info.get("sample_px")) for s in detection.seams]
    assert detection.reason


def test_ends_at_border():
    points = np.array([[0.5, 10.0], [50.0, 10.0], [98.0, 10.0]])
    assert ends_at_border(points, (100, 50), 2.0) == (True, True)
    assert ends_at_border(points, (200, 50), 2.0) == (True, False)
    assert ends_at_border(points[::-1], (200, 50), 2.0) == (False, True)
    with pytest.raises(ValueError, match="confidence"):
        Seam(points, np.ones(3), confidence=1.5)


@pytest.mark.parametrize("core_grey, platband_grey", [(0.2, 0.6), (0.6, 0.2)])
def test_a_gap_lit_to_a_third_of_the_darker_plate_between_plates_three_times_apart(core_grey, platband_grey):
    # Diffuse light reaches the floor of a wide gap: its floor is only ~65 % below the darker plate,
    # as deep as a plate's cast shadow on the table. Both its edges are cut steel, which is what
    # tells it from a shadow (RobustParams.max_sharpness_ratio), not how dark it is.
    darker = min(core_grey, platband_grey)
    scene = make_scene(**RESOLVED, plate_grey=core_grey, plate_grey_delta=platband_grey - core_grey,
                       gap_grey=0.35 * darker, yaw_deg=7.0)
    errors = _errors(scene, pipeline.detect(scene.rgb, method="robust"))
    assert errors["cte_max_px"] < 0.5 / scene.footprint_mm, errors
    assert errors["coverage"] > 0.9, errors


def _shadow_band(outer_sigma_px, size=(480, 640), seed=3):
    """A plate (grey 150) on a table (140) and the plate's shadow on the table: a band 8 px wide, 40 grey.

    Its inner border is the plate's cut edge (blur 0.8 px); its outer border is the penumbra of the lamp,
    a step blurred by ``outer_sigma_px``.
    """
    from scipy.special import erf

    h, w = size
    x = np.arange(w, dtype=float)[None, :] * np.ones((h, 1))
    edge, width = 300.0, 8.0
    plate = 0.5 * (1 - erf((x - edge) / (np.sqrt(2) * 0.8)))
    lit = 0.5 * (1 + erf((x - edge - width) / (np.sqrt(2) * outer_sigma_px)))
    image = 150.0 * plate + (1 - plate) * (40.0 + 100.0 * lit)
    rng = np.random.default_rng(seed)
    image += rng.normal(0.0, 2.0, image.shape)
    return np.repeat(np.clip(image, 0, 255).astype(np.uint8)[:, :, None], 3, axis=2)


def test_a_shadow_with_a_penumbra_beside_a_cut_edge_is_not_a_seam():
    # A hand lamp 300 mm away with a 50 mm reflector: a 10 mm plate's shadow border is ~3 mm of
    # penumbra, 5 px at 0.56 mm a pixel, against the cut edge's optical blur (< 1 px).
    soft = pipeline.detect(_shadow_band(outer_sigma_px=3.0), method="robust")
    assert not soft.found, [s.info.get("edge_spread_px") for s in soft.seams]
    assert any("as soft as the other" in r["reason"] for r in soft.diagnostics["rejected"]), soft.reason
    # The same band with two cut edges is a gap between plates of different finish: the border's
    # softness, not the band's depth, is what rejects the shadow.
    sharp = pipeline.detect(_shadow_band(outer_sigma_px=0.8), method="robust")
    assert sharp.found, sharp.reason
    assert abs(np.median(sharp.seams[0].points_px[:, 0]) - 304.0) < 1.0


def test_with_the_camera_a_band_wider_than_a_gap_is_a_face_not_a_seam():
    from pipeline.plane import SeamPlane

    # 9 mm wide (16 px at 0.56 mm/px): as wide as a plate's face seen obliquely or its shadow.
    wide = make_scene(view_mm=360.0, gap_min_mm=9.0, gap_max_mm=9.0, gap_grey=0.004)
    plane = SeamPlane(wide.camera, wide.plane_z_m)
    # In pixels alone it is a dark band like any gap (the band's width against its length, seen
    # whole, is the camera-free test: off here, see the next test).
    without = pipeline.detect(wide.rgb, method="robust", params={"blind_max_width_ratio": 0.0})
    assert without.found, without.reason
    with_plane = pipeline.detect(wide.rgb, method="robust", plane=plane)
    assert not with_plane.found
    widths = [r.get("width_median_mm") for r in with_plane.diagnostics["rejected"] if "mm wide" in r["reason"]]
    # Measured on the plane to within a pixel's footprint of the drawn 9 mm.
    assert widths and abs(widths[0] - 9.0) < 2 * wide.footprint_mm, with_plane.reason
    # A gap of 1.5-3 mm is found the same with the camera as without it.
    gap = make_scene(**RESOLVED)
    found = pipeline.detect(gap.rgb, method="robust", plane=SeamPlane(gap.camera, gap.plane_z_m))
    errors = _errors(gap, found)
    assert errors["cte_max_px"] < 0.5 / gap.footprint_mm and errors["coverage"] > 0.9, errors
    assert 1.5 - 2 * gap.footprint_mm < found.seams[0].info["width_median_mm"] < 3.0 + 2 * gap.footprint_mm


def test_a_gap_closing_below_the_blur_is_followed_while_both_plates_go_on():
    # The gap narrows from 2 mm to 0.3 mm (0.4 px at 0.78 mm a pixel) between plates 20 % apart in
    # brightness. Below the blur its floor is seen only partly dark, in proportion to its width,
    # and the band held to 0.4 of the seam's median depth is lost where the gap closes; kept
    # fainter where both flanks are still the plates (faint_depth_fraction, off by default), the
    # seam reaches on towards its narrow end, and stays on it (sub-pixel: the band is still the
    # gap's, not a streak beside it). The default's other way there (the step between the plates
    # followed on, follow_plate_step) is off for both, so that the band alone is compared.
    scene = make_scene(view_mm=500.0, gap_min_mm=0.3, gap_max_mm=2.0, plate_grey_delta=0.2, seed=1)
    band_only = {"follow_plate_step": False}
    strict_seam = pipeline.detect(scene.rgb, method="robust", params=band_only)
    faint_seam = pipeline.detect(scene.rgb, method="robust", params={**band_only, "faint_depth_fraction": 0.2})
    strict, faint = _errors(scene, strict_seam), _errors(scene, faint_seam)
    assert faint["coverage"] > strict["coverage"] + 0.1, (strict, faint)
    assert faint["cte_max_px"] < 0.5, faint
    # The band's edges are judged where it is seen at full depth: the faint stretch (a smudge of
    # the blur's width, its edges noisy) carries the seam on without roughening them (it did by
    # 60 %, and lost seams whose likeness it dragged below the least).
    rough = [max(d.seams[0].info["edge_roughness_px"]) for d in (strict_seam, faint_seam)]
    assert rough[1] <= 1.25 * rough[0], rough
    # The default reaches as far along the step, and stays as close (within a pixel).
    default = _errors(scene, pipeline.detect(scene.rgb, method="robust"))
    assert default["coverage"] > strict["coverage"] + 0.1 and default["cte_max_px"] < 1.0, (strict, default)


def test_a_line_that_ends_on_the_plate_is_refused_when_ends_must_be_explained():
    # A dark painted stroke 3 mm wide ending 40 mm inside a plate at both ends: locally a gap.
    rng = np.random.default_rng(5)
    x = np.arange(640)[None, :] * np.ones((480, 1))
    y = np.arange(480)[:, None] * np.ones((1, 640))
    stroke = cv2_blur(((np.abs(y - 240.0) <= 2.5) & (x > 120) & (x < 520)).astype(float))
    image = 140.0 - 120.0 * stroke + rng.normal(0.0, 3.0, (480, 640))
    rgb = np.repeat(np.clip(image, 0, 255).astype(np.uint8)[:, :, None], 3, axis=2)
    strict = pipeline.detect(rgb, method="robust", params={"require_explained_end": True})
    assert not strict.found
    assert any("neither where the plates end" in r["reason"] for r in strict.diagnostics["rejected"]), strict.reason
    # A gap runs to where its plates end: with the same rule it is still found.
    scene = make_scene(**RESOLVED)
    found = pipeline.detect(scene.rgb, method="robust", params={"require_explained_end": True})
    assert found.found and any(found.seams[0].info["at_plate_end"]), found.reason


def cv2_blur(image):
    import cv2

    return cv2.GaussianBlur(image, (0, 0), 0.8)


@pytest.mark.parametrize("with_camera", [True, False])
@pytest.mark.parametrize("view_mm, gap_min_mm, gap_max_mm, width, height",
                         [(50.0, 2.5, 4.0, 640, 480), (40.0, 3.0, 5.0, 2000, 1500)])
def test_a_close_up_whose_gap_fills_a_tenth_of_the_frame_is_found(view_mm, gap_min_mm, gap_max_mm, width, height,
                                                                  with_camera):
    # A close-up of a wide root gap: 6-10 % of the frame across, its floor flat black and noisy. With
    # the camera the widest band sought is the widest gap a weld bridges (max_gap_width_mm) in the
    # frame's pixels; without one (a photograph), a frame whose first pass finds nothing is searched
    # again for that gap in the narrowest view a seam camera is set to (close_up_view_mm). Either way
    # the edge pair is found across the whole floor. The seam leaves both sides of the frame, where
    # the last profiles lose a flank: the worst point is asked to the paper's 0.5 mm, the seam as a
    # whole to a pixel RMS.
    from pipeline.plane import SeamPlane

    scene = make_scene(view_mm=view_mm, length_mm=300.0, gap_min_mm=gap_min_mm, gap_max_mm=gap_max_mm,
                       plate_grey=0.25, plate_grey_delta=0.35, gap_grey=0.004, width=width, height=height,
                       blur_px=width / 640, noise_sigma=0.01)
    plane = SeamPlane(scene.camera, scene.plane_z_m) if with_camera else None
    detection = pipeline.detect(scene.rgb, method="robust", plane=plane)
    errors = _errors(scene, detection)
    assert errors["cte_max_px"] * scene.footprint_mm < 0.5, errors
    assert errors["cte_rmse_px"] < max(1.0, 0.02 * np.median(scene.gap_width_px)), errors
    assert errors["coverage"] > 0.95, errors
    assert np.median(detection.seams[0].gap_width_px) == pytest.approx(np.median(scene.gap_width_px), rel=0.05)


def test_without_the_camera_a_band_seen_whole_is_a_gap_only_if_narrow_for_its_length():
    from pipeline.methods.robust import RobustParams

    ratio = RobustParams().blind_max_width_ratio
    # The seam's 200 mm, seen whole at 0.56 mm/px: a 2 mm gap is far narrower than the ratio
    # allows, a 9 mm band (a plate's face seen from the front) wider.
    for gap_mm, is_gap in ((2.0, True), (9.0, False)):
        scene = make_scene(view_mm=360.0, gap_min_mm=gap_mm, gap_max_mm=gap_mm, gap_grey=0.004)
        assert (gap_mm / scene.spec.length_mm < ratio) == is_gap
        detection = pipeline.detect(scene.rgb, method="robust")
        assert detection.found == is_gap, detection.reason
        if not is_gap:
            assert "plate's side face" in detection.reason and "without a camera" in detection.reason
    # The same wide band crossing the frame is longer than it is seen: not judged by its length.
    crossing = make_scene(view_mm=120.0, gap_min_mm=9.0, gap_max_mm=9.0, gap_grey=0.004)
    detection = pipeline.detect(crossing.rgb, method="robust")
    assert detection.found and all(detection.seams[0].truncated), detection.reason


def test_a_band_fading_before_its_plates_end_is_refined_again_with_the_fainter_band():
    # Two plates of one finish (no step between them to follow), the gap narrowing from 2 mm to
    # 0.4 mm (0.5 px at 0.78 mm a pixel): below the blur the floor darkens in proportion to the
    # width, and the band held to 0.4 of the seam's depth stops short of the narrow end, in view
    # where no plate ends. Refined again with the fainter band kept (faint_retry_depth_fraction),
    # the seam reaches the plates' end; the second result is taken only where it explains that
    # end, so over five noise seeds the coverage never falls, rises on average, and the line
    # stays on the gap (within half a pixel).
    off, on = [], []
    for seed in range(1, 6):
        scene = make_scene(view_mm=500.0, gap_min_mm=0.4, gap_max_mm=2.0, plate_grey_delta=0.0, seed=seed)
        without = pipeline.detect(scene.rgb, method="robust", params={"faint_retry_depth_fraction": 0.0})
        with_retry = pipeline.detect(scene.rgb, method="robust")
        assert without.found and with_retry.found, (seed, without.reason, with_retry.reason)
        off.append(_errors(scene, without))
        on.append(_errors(scene, with_retry))
        assert on[-1]["coverage"] >= off[-1]["coverage"] - 1e-9, (seed, off[-1], on[-1])
        assert on[-1]["cte_max_px"] < 0.5, (seed, on[-1])
        if with_retry.seams[0].info.get("faint_retry"):
            assert with_retry.seams[0].info["ends_explained"] > 0
    mean = [float(np.mean([e["coverage"] for e in errors])) for errors in (off, on)]
    assert mean[1] > mean[0] + 0.1, mean
