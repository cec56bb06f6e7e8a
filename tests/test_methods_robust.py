"""The robust detector (pipeline.methods.robust) and its stages, on testbed renders and synthetic arrays.

Tolerances come from the pixel footprint: the default camera sees about
340 mm across, so at 640x480 a pixel is ~0.53 mm on the plates. The paper's
tests ask for 0.5 mm (about one pixel here) of vision cross-track error at
most, so a render must be found to within 1 px at every point (0.3 px RMS),
and its gap width (1.5-3 mm, 3-6 px) to within 0.6 px RMS (~0.3 mm).
"""


import numpy as np
import pytest

import pipeline
import pipeline.methods.robust  # noqa: F401  (registers "robust")
import pipeline.evaluate  # noqa: F401  (used as pipeline.evaluate below; not imported by pipeline itself)
from bogie_sim.world import render
from bogie_sim.world import scene
from bogie_sim.config import load_experiment, with_overrides
from bogie_sim.world.scene import LABELS
from pipeline.plane import seam_to_plane_mm
from pipeline.stages.gap_edges import locate_gap_edges, smooth_along
from pipeline.stages.spline import fit_spline_curve
from pipeline.stages.valley import hysteresis, ridge_thin, valley_response

EXAMPLES = "experiments/examples"
SIZE = {"camera.width": 640, "camera.height": 480}


def _render(name, overrides=None):
    config = with_overrides(load_experiment(f"{EXAMPLES}/{name}.toml"), {**SIZE, **(overrides or {})})
    with scene.build(config) as s:
        frame = render.capture(s, "fixed")
        return frame, s.truth


@pytest.fixture(scope="module")
def straight():
    return _render("straight")


@pytest.fixture(scope="module")
def parabolic():
    return _render("parabolic")


def _gap_width_px(frame, truth):
    """True gap width per centreline point, in px: the two top edges projected."""
    return np.linalg.norm(frame.camera.project(truth.core_edge_m) - frame.camera.project(truth.platband_edge_m), axis=1)


@pytest.mark.parametrize("which", ["straight", "parabolic"])
def test_robust_finds_the_seam_on_renders(which, request):
    frame, truth = request.getfixturevalue(which)
    detection = pipeline.detect(frame.rgb, method="robust")
    assert detection.found, detection.reason
    assert detection.method == "robust" and len(detection.seams) == 1
    seam = detection.seams[0]
    truth_px = frame.camera.project(truth.centreline_m)
    errors = pipeline.evaluate_seam(seam.points_px, truth_px, gap_width=seam.gap_width_px,
                                    truth_gap_width=_gap_width_px(frame, truth))
    assert errors["cte_max_px"] < 1.0, errors
    assert errors["cte_rmse_px"] < 0.3, errors
    assert errors["coverage"] > 0.9, errors
    assert errors["gap_err_rmse_px"] < 0.6, errors
    # The same in world millimetres on the plate plane (what the robot follows).
    xy_mm, gap_mm = seam_to_plane_mm(seam, frame.camera, truth.surface_z_m)
    mm = pipeline.evaluate_seam(xy_mm, truth.centreline_m[:, :2] * 1000.0, unit="mm")
    assert mm["cte_max_mm"] < 0.5, mm


def test_detection_contract_and_stage_images(parabolic):
    frame, _ = parabolic
    detection = pipeline.detect(frame.rgb, method="robust", keep_stages=True)
    seam = detection.seams[0]
    # Ordered start -> end: the start is the end with the smaller u.
    assert seam.points_px[0, 0] <= seam.points_px[-1, 0]
    assert len(seam.gap_width_px) == len(seam.points_px) and np.all(seam.gap_width_px > 0)
    assert np.all(np.linalg.norm(np.diff(seam.points_px, axis=0), axis=1) < 1.5)
    for key in ("grey", "valley", "hysteresis", "chains", "refine", "total"):
        assert key in detection.timings_ms
    names = sorted(detection.stages)
    assert names == ["01_grey", "02_valley", "03_hysteresis", "04_fit"]
    for image in detection.stages.values():
        assert image.dtype == np.uint8 and image.shape[:2] == frame.rgb.shape[:2]
    for key in ("likeness", "level_asymmetry", "depth_median", "width_median_px", "valid_fraction"):
        assert key in seam.info
    assert "noise_level" in detection.diagnostics and "params" in detection.diagnostics
    assert pipeline.detect(frame.rgb, method="robust").stages == {}


def test_same_image_same_result(straight):
    frame, _ = straight
    a = pipeline.detect(frame.rgb, method="robust")
    b = pipeline.detect(frame.rgb.copy(), method="robust")
    np.testing.assert_array_equal(a.seams[0].points_px, b.seams[0].points_px)


def test_no_seam_on_blank_steel():
    # The table is 1.2 m x 0.9 m and the camera sees +-170 x +-125 mm about the
    # origin: a workpiece at (450, 300) mm is on the table but out of view.
    frame, _ = _render("straight", {"workpiece.centre_mm": [450, 300]})
    assert not np.isin(frame.labels, (LABELS["core"], LABELS["platband"], LABELS["gap"])).any()
    detection = pipeline.detect(frame.rgb, method="robust")
    assert not detection.found and detection.seams == [] and detection.reason


def test_no_seam_on_a_single_plate():
    # No gap: core and platband touch and read as one plate, whose outer edges
    # still cast their shadows (the decoys a seam detector must not take).
    frame, _ = _render("straight", {"workpiece.gap.min_mm": 0.0, "workpiece.gap.max_mm": 0.0})
    assert not (frame.labels == LABELS["gap"]).any()
    detection = pipeline.detect(frame.rgb, method="robust")
    assert not detection.found, [s.info for s in detection.seams]
    assert detection.reason


def test_robust_params_are_validated():
    with pytest.raises(ValueError, match="sigmas"):
        pipeline.detect(np.zeros((64, 64, 3), np.uint8), method="robust", params={"sigmas": (0.0,)})
    with pytest.raises(ValueError, match="unknown parameter"):
        pipeline.detect(np.zeros((64, 64, 3), np.uint8), method="robust", params={"sigma": 1.0})


# ----------------------------------------------------------------- synthetic stage tests
def _two_edge_profiles(centre, width, blur=0.8, floor=20.0, left=110.0, right=100.0, n=9, noise=0.0, seed=0):
    """Profiles across a gap: plate | floor | plate, steps at centre -+ width/2, blurred by a Gaussian."""
    from scipy.special import erf

    offsets = np.arange(-20.0, 20.0 + 1e-9, 0.5)

    def step(x):  # 0 -> 1 across x = 0, Gaussian edge
        return 0.5 * (1.0 + erf(x / (np.sqrt(2.0) * blur)))

    a, b = centre - width / 2, centre + width / 2
    profile = left + (floor - left) * step(offsets - a) + (right - floor) * step(offsets - b)
    rng = np.random.default_rng(seed)
    return offsets, np.tile(profile, (n, 1)) + rng.normal(0.0, noise, (n, len(offsets)))


@pytest.mark.parametrize("centre", [0.0, 0.37, -1.73, 2.5])
def test_subpixel_localiser_recovers_a_known_offset(centre):
    offsets, profiles = _two_edge_profiles(centre, 6.0)
    edges = locate_gap_edges(offsets, profiles, search_px=5.0, max_half_width_px=6.0)
    assert edges.valid.all()
    np.testing.assert_allclose(edges.centre, centre, atol=0.05)
    # With texture noise, averaged along the seam as the detector does.
    offsets, profiles = _two_edge_profiles(centre, 6.0, noise=4.0, n=41, seed=3)
    edges = locate_gap_edges(offsets, smooth_along(profiles, 7), search_px=5.0, max_half_width_px=6.0)
    assert abs(np.median(edges.centre) - centre) < 0.1


@pytest.mark.parametrize("width,tolerance", [(3.0, 0.4), (4.0, 0.15), (5.5, 0.1), (8.0, 0.1), (12.0, 0.1)])
def test_gap_width_from_the_two_edges(width, tolerance):
    # Blur sigma 1 px: a gap of 3 px never reaches its floor, and its width
    # comes out ~0.35 px wide (the half-way levels are taken from the
    # shallower floor seen); from 4 px on it is within 0.15 px.
    offsets, profiles = _two_edge_profiles(0.2, width, blur=1.0, left=95.0, right=120.0)
    edges = locate_gap_edges(offsets, profiles, search_px=3.0, max_half_width_px=0.5 * width + 3.0)
    np.testing.assert_allclose(edges.width, width, atol=tolerance)
    np.testing.assert_allclose(edges.left_level, 95.0, atol=1.0)
    np.testing.assert_allclose(edges.right_level, 120.0, atol=1.0)
    assert np.all(edges.depth > 40)


def test_a_floor_with_a_darker_line_along_one_wall_is_one_plateau_within_a_quarter_of_the_depth():
    # A close-up's wide gap (24 px, blur sigma 1 px): its floor at 35 with a 4 px darker line (20)
    # along its right wall, the plates at 90 and 140. Within a tenth of the depth (12 levels
    # here) the floor's plateau is the line alone, and its edges are taken for the gap's; within
    # a quarter, the whole floor between the plates' edges.
    import cv2

    offsets = np.arange(-30.0, 30.0 + 1e-9, 1.0)
    row = np.where(offsets < -12.0, 90.0, np.where(offsets > 12.0, 140.0, 35.0))
    row = np.where((offsets > 8.0) & (offsets <= 12.0), 20.0, row)
    row = cv2.GaussianBlur(row.reshape(1, -1), (0, 0), sigmaX=1.0).ravel()
    profiles = np.repeat(row[None, :], 5, axis=0)
    tenth = locate_gap_edges(offsets, profiles, search_px=14.0, max_half_width_px=6.0)
    quarter = locate_gap_edges(offsets, profiles, search_px=14.0, max_half_width_px=6.0, plateau_fraction=0.25)
    assert tenth.valid.all() and quarter.valid.all()
    # The right edge is its blur's half-way crossing; the left one's half-way level is taken
    # between its plate and the darkest floor (20), not the floor beside it (35): 55, on a step
    # from 35 to 90 where the blurred step's normal CDF is 20 / 55 = 0.36, 0.35 sigma (0.35 px)
    # into the gap.
    np.testing.assert_allclose(quarter.right, 12.5, atol=0.1)
    np.testing.assert_allclose(quarter.left, -12.5, atol=0.4)
    np.testing.assert_allclose(quarter.centre, 0.0, atol=0.25)
    assert np.all(tenth.centre > 5.0) and np.all(tenth.width < 10.0)
    with pytest.raises(ValueError, match="plateau_fraction"):
        locate_gap_edges(offsets, profiles, 14.0, 6.0, plateau_fraction=1.0)


def test_gap_edges_reject_a_step_and_check_inputs():
    offsets = np.arange(-10.0, 10.0 + 1e-9, 0.5)
    step = np.where(offsets < 0, 100.0, 30.0)[None, :]  # dark on one side only: no band
    assert not locate_gap_edges(offsets, step, 4.0, 6.0).valid.any()
    with pytest.raises(ValueError, match="uniformly spaced"):
        locate_gap_edges(offsets ** 3, step, 4.0, 6.0)
    with pytest.raises(ValueError, match="profiles must be"):
        locate_gap_edges(offsets, step[:, :-1], 4.0, 6.0)


def test_valley_filter_answers_a_bar_not_a_step():
    image = np.full((120, 160), 100.0, np.float32)
    image[:, 40:43] = 30.0            # a dark bar 3 px wide at u = 41
    image[:, 110:] = 40.0             # a step down at u = 110
    valley = valley_response(image.astype(np.uint8), sigmas=(1.0, 1.8))
    assert valley.response[60, 41] > 30.0
    assert valley.response[60, 100:120].max() < 3.0
    ridges = ridge_thin(valley)
    mask = hysteresis(ridges, 5.0, 20.0)
    cols = np.flatnonzero(mask[60] > 0)
    assert cols.tolist() == [41]
    assert abs(valley.nx[60, 41]) > 0.99


def test_spline_follows_a_parabola_through_outliers():
    rng = np.random.default_rng(1)
    s = np.arange(0.0, 800.0, 2.0)
    truth = np.column_stack([s + 100.0, 300.0 + 3e-4 * (s - 400.0) ** 2])
    points = truth + rng.normal(0.0, 0.3, truth.shape)
    points[100:110, 1] += 6.0          # a run of wrong points (rust on the edge)
    curve = fit_spline_curve(points, smoothing_px=48.0)
    sampled, _ = curve.sample(1.0)
    distance, _, _ = pipeline.evaluate.project_to_polyline(sampled, truth)
    assert distance.max() < 0.3
    assert np.all(curve.weights[102:108] == 0.0)
    with pytest.raises(ValueError, match="N >= 4"):
        fit_spline_curve(points[:3])


def test_oriented_hough_finds_a_broken_faint_line_among_texture():
    from pipeline.stages.lines import hough_peaks, line_run, oriented_hough

    rng = np.random.default_rng(4)
    h, w = 240, 320
    ridges = np.zeros((h, w), np.float32)
    nx = np.zeros((h, w), np.float32)
    ny = np.zeros((h, w), np.float32)
    # Texture: strong ridge pixels everywhere, normals at random.
    vs, us = rng.integers(0, h, 4000), rng.integers(0, w, 4000)
    angles = rng.uniform(0, np.pi, 4000)
    ridges[vs, us] = rng.uniform(1.0, 8.0, 4000)
    nx[vs, us], ny[vs, us] = np.cos(angles), np.sin(angles)
    # A faint line v = 0.3 u + 60 broken into short pieces, its normals across it.
    normal = np.array([-0.3, 1.0]) / np.hypot(0.3, 1.0)
    for u in range(20, 300):
        if (u // 12) % 3 == 2:
            continue
        v = int(round(0.3 * u + 60))
        ridges[v, u], nx[v, u], ny[v, u] = 2.0, normal[0], normal[1]
    acc, thetas, rhos = oriented_hough(ridges, nx, ny, weight_cap=3.0)
    # Texture votes evenly over directions and lines: divide each direction by its typical line.
    background = np.array([np.median(row[row > 0]) for row in acc])
    (k, r), = hough_peaks(acc / background[:, None], 1)
    expected_theta = np.arctan2(normal[1], normal[0]) % np.pi
    assert abs(thetas[k] - expected_theta) < np.deg2rad(2.0)
    run = line_run(ridges, nx, ny, thetas[k], rhos[r], 2.0, 15.0, 20.0)
    assert run[:, 0].min() < 40 and run[:, 0].max() > 280
    assert np.all(np.diff(run[:, 0]) <= 0) or np.all(np.diff(run[:, 0]) >= 0)  # in order along the line
    # All but the odd texture pixel that lies on the line with a matching normal.
    assert np.mean(np.abs(run[:, 1] - (0.3 * run[:, 0] + 60)) <= 1.0) > 0.9


def test_a_curve_that_doubles_back_is_cut_at_the_cusp():
    from pipeline.methods.robust import _longest_without_cusp

    out = np.column_stack([np.arange(0.0, 300.0), np.full(300, 50.0)])
    back = np.column_stack([np.arange(299.0, 99.0, -1.0), np.full(200, 50.5)])
    folded = np.vstack([out, back])
    kept = folded[_longest_without_cusp(folded)]
    # The longer leg, once: no x visited twice, and it spans (almost) the whole 300 px.
    assert np.all(np.diff(kept[:, 0]) > 0) and kept[-1, 0] - kept[0, 0] > 280
    smooth = np.column_stack([np.arange(0.0, 300.0), 0.002 * (np.arange(300.0) - 150) ** 2])
    assert smooth[_longest_without_cusp(smooth)].shape == smooth.shape


def test_running_median_and_overlap_are_scipys():
    # NumPy versions (no SciPy on the default method's path, for start-up) of ndimage's median
    # filter with its ends repeated, and of "within tol of a k-d tree's nearest point".
    from scipy import ndimage
    from scipy.spatial import cKDTree

    from pipeline.methods.robust import _overlap, _running_median

    rng = np.random.default_rng(4)
    values = rng.normal(size=301).cumsum()
    for window in (1, 2, 9, 15, 41, 301, 999):
        expected = values if (window | 1) == 1 else ndimage.median_filter(values, size=window | 1, mode="nearest")
        np.testing.assert_array_equal(_running_median(values, window), expected)
    # Ties (widths on a half-pixel grid), zeros of both signs and a NaN (the sliding window's cases)
    # against np.median of each window: NaN where a window holds one (np.median's rule, not ndimage's).
    for steps in (np.round(rng.normal(size=400) * 4) / 2, np.array([0.0, -0.0, 1.0, 0.0, 2.0] * 20),
                  np.where(np.arange(200) == 50, np.nan, rng.normal(size=200))):
        for window in (3, 15, 41):
            padded = np.pad(steps, window // 2, mode="edge")
            expected = np.median(np.lib.stride_tricks.sliding_window_view(padded, window), axis=1)
            np.testing.assert_array_equal(_running_median(steps, window), expected)
    t = np.linspace(0.0, 1.0, 700)
    b = np.column_stack([600 * t, 200 + 80 * np.sin(6 * t)])
    for a, tol in [(b[::3] + rng.normal(0, 2.0, b[::3].shape), 2.0), (b[:200] + [0.0, 3.5], 3.0),
                   (rng.uniform(0, 600, (500, 2)), 10.0), (b + [0.0, 500.0], 2.0)]:
        d, _ = cKDTree(b).query(a, k=1)
        assert _overlap(a, b, tol) == pytest.approx(float(np.mean(d <= tol)), abs=0.5 / len(a))
    assert _overlap(np.zeros((0, 2)), b, 2.0) == 0.0
    # Inside b's box but near none of its points (an L's inner corner).
    corner = np.concatenate([np.column_stack([t * 100, 0 * t]), np.column_stack([0 * t, t * 100])])
    assert _overlap(np.array([[90.0, 90.0]]), corner, 2.0) == 0.0



def test_nearest_points_are_the_k_d_trees():
    # native.nearest (two bands joined, _lies_along) against cKDTree: the same distances to the bit,
    # the same indices wherever the nearest point is unique (ties go to the lowest index).
    from scipy.spatial import cKDTree

    from pipeline.kernels import native

    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 1.0, 600)
    curve = np.column_stack([500 * t, 200 + 60 * np.sin(5 * t)])
    cases = [(curve, curve[::4] + rng.normal(0, 1.5, curve[::4].shape)), (curve[:1], rng.uniform(0, 500, (50, 2))),
             (rng.uniform(0, 300, (400, 2)), rng.uniform(0, 300, (300, 2))), (curve, np.zeros((0, 2)))]
    for points, queries in cases:
        dist, index = native.nearest(points, queries)
        expected_dist, expected_index = cKDTree(points).query(queries)
        np.testing.assert_array_equal(dist, expected_dist)
        np.testing.assert_array_equal(index, expected_index)
    # Exact ties: the lowest index, at the same distance.
    dist, index = native.nearest(np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 0.0]]), np.array([[1.0, 1.0], [1.0, 0.0]]))
    np.testing.assert_array_equal(index, [2, 2])
    np.testing.assert_array_equal(dist, [1.0, 0.0])
    dist, index = native.nearest(np.array([[0.0, 0.0], [2.0, 0.0]]), np.array([[1.0, 0.0]]))
    assert index.tolist() == [0] and dist.tolist() == [1.0]
    with pytest.raises(ValueError, match="no points"):
        native.nearest(np.zeros((0, 2)), curve)


def test_close_runs_and_median_are_their_loop_and_numpy_forms():
    # The run filling is vectorised and the median taken in C: against the run-by-run loop and np.median.
    from pipeline.methods.robust import _close_runs, _median, _runs

    def by_loop(mask, gap, grow):
        out = mask.copy()
        for a, b in _runs(~mask):
            if a > 0 and b < len(mask) and b - a <= gap:
                out[a:b] = True
        if grow > 0 and out.any():
            out = np.convolve(out.astype(np.int32), np.ones(2 * grow + 1, np.int32), mode="same") > 0
        return out

    rng = np.random.default_rng(7)
    for _ in range(300):
        mask = rng.random(int(rng.integers(0, 150))) < rng.random()
        gap, grow = int(rng.integers(0, 40)), int(rng.choice([0, 15]))
        np.testing.assert_array_equal(_close_runs(mask, gap, grow), by_loop(mask, gap, grow))
    for values in (rng.normal(size=301), np.round(rng.normal(size=200)), np.array([np.nan, 1.0]),
                   np.arange(5, dtype=np.float32) / 3):
        assert _median(values) == float(np.median(values)) or np.isnan(_median(values))


def test_hough_peaks_sort_only_the_positive_cells_and_give_the_full_sorts_peaks():
    # The peak search walks the cells in np.argsort(acc, axis=None)[::-1] order; sorting only the positive
    # cells gives the same walk, and at a tie between cells it reaches it falls back to the full sort.
    from pipeline.stages.lines import _peaks_in_order, hough_peaks

    rng = np.random.default_rng(8)
    for trial in range(60):
        acc = np.where(rng.random((90, 200)) < rng.random() * 0.3, rng.random((90, 200)) * 10, 0.0)
        if trial % 3 == 0:
            acc = np.round(acc, 1)  # ties
        count = int(rng.integers(1, 8))
        full = np.argsort(acc, axis=None)[::-1][: 50 * count + 1000]
        assert hough_peaks(acc, count) == _peaks_in_order(acc, full, count, 3, 8, None)
