"""Planner (seam px -> weld path mm) and the vision-only evaluation helper."""

import json

import numpy as np
import pytest

import pipeline
from pipeline.camera import CameraModel
from pipeline.evaluate import project_to_polyline
from pipeline.planner import plan_polyline
from bogie_sim.bench.synthetic import make_scene


def _tilted_camera_with_distortion():
    # 900 mm above the table, tilted 20 degrees about x, with barrel distortion.
    tilt = np.radians(20.0)
    R = np.array([[1, 0, 0], [0, -np.cos(tilt), -np.sin(tilt)], [0, np.sin(tilt), -np.cos(tilt)]])
    R = np.diag([1.0, 1.0, 1.0]) @ R
    centre = np.array([0.0, -0.3, 0.9])
    t = -R @ centre
    K = np.array([[1100.0, 0, 639.5], [0, 1100.0, 479.5], [0, 0, 1]])
    return CameraModel(1280, 960, K, np.array([-0.12, 0.05, 0.0, 0.0, 0.0]), R, t)


def test_plan_maps_through_distortion_and_resamples_at_the_step():
    camera = _tilted_camera_with_distortion()
    s = np.linspace(-0.15, 0.15, 301)
    world = np.column_stack([s, 0.02 + 4.0 * s ** 2 / 2, np.full_like(s, 0.01)])
    seam = pipeline.Seam(camera.project(world), np.full(len(s), 4.0))
    path = pipeline.plan(seam, camera, plane_z_m=0.01, step_mm=1.0, lead_in_mm=5.0, lead_out_mm=5.0)
    welding = path.points_mm[path.welding]
    dist, _, _ = project_to_polyline(welding, world[:, :2] * 1000)
    assert dist.max() < 0.01  # mm: undistortion and the plane intersection are exact
    steps = np.linalg.norm(np.diff(welding, axis=0), axis=1)
    assert np.allclose(steps[:-1], 1.0, atol=1e-3) and steps[-1] <= 1.0 + 1e-9
    assert path.z_mm == pytest.approx(10.0)
    # Lead-in and lead-out: 5 points each, 1 mm apart, straight along the end tangents, arc off.
    assert path.welding[:5].sum() == 0 and path.welding[-5:].sum() == 0 and path.welding[5:-5].all()
    lead_in = path.points_mm[:6]
    assert np.allclose(np.linalg.norm(np.diff(lead_in, axis=0), axis=1), 1.0, atol=1e-6)
    tangent = (world[1, :2] - world[0, :2]) / np.linalg.norm(world[1, :2] - world[0, :2])
    direction = (lead_in[-1] - lead_in[0]) / np.linalg.norm(lead_in[-1] - lead_in[0])
    assert np.dot(direction, tangent) > 0.999
    # A 4 px gap is 4 footprints wide (the footprint grows away from the image centre on a tilted camera).
    footprint_mm = camera.footprint_m(0.01) * 1000
    assert 3.5 * footprint_mm < np.median(path.gap_width_mm) < 5.0 * footprint_mm
    assert path.travel_speed_mm_s == 8.0


def test_plan_starts_at_the_end_nearest_start_near():
    camera = _tilted_camera_with_distortion()
    s = np.linspace(-0.1, 0.1, 101)
    world = np.column_stack([s, np.zeros_like(s), np.zeros_like(s)])
    seam = pipeline.Seam(camera.project(world), np.full(len(s), 3.0))
    forward = pipeline.plan(seam, camera, 0.0, lead_in_mm=0, lead_out_mm=0)
    backward = pipeline.plan(seam, camera, 0.0, lead_in_mm=0, lead_out_mm=0, start_near_mm=(150.0, 0.0))
    assert forward.points_mm[0, 0] == pytest.approx(-100.0, abs=0.01)
    assert backward.points_mm[0, 0] == pytest.approx(100.0, abs=0.01)
    assert backward.points_mm[-1, 0] == pytest.approx(-100.0, abs=0.01)


def test_plan_on_a_detected_synthetic_seam_within_a_footprint():
    # A gap of 1.5-2.5 mm (1.6-2.7 px): resolved along the whole seam, so the detector reaches both ends.
    scene = make_scene(width=640, height=480, profile="parabolic", yaw_deg=25.0, seed=13, gap_min_mm=1.5,
                       gap_max_mm=2.5)
    detection = pipeline.detect(scene.rgb)
    assert detection.found, detection.reason
    path = pipeline.plan(detection.seams[0], scene.camera, scene.plane_z_m, step_mm=2.0,
                         start_near_mm=tuple(scene.truth_mm[0]))
    welding = path.points_mm[path.welding]
    errors = pipeline.evaluate_seam(welding, scene.truth_mm, unit="mm", gap_width=path.gap_width_mm[path.welding],
                                    truth_gap_width=scene.gap_width_mm)
    assert errors["cte_rmse_mm"] < 0.5 * scene.footprint_mm
    assert errors["cte_max_mm"] < 2.0 * scene.footprint_mm
    assert errors["coverage"] > 0.95
    assert abs(errors["gap_err_mean_mm"]) < scene.footprint_mm
    assert np.linalg.norm(welding[0] - scene.truth_mm[0]) < 10.0  # started at the truth's start


def test_weld_path_json_and_csv(tmp_path):
    path = pipeline.WeldPath(points_mm=[[0, 0], [1, 0], [2, 0]], z_mm=10.0, gap_width_mm=[1.0, 1.1, 1.2],
                             welding=[False, True, False], travel_speed_mm_s=6.0)
    path.save_json(tmp_path / "p.json")
    back = pipeline.WeldPath.load_json(tmp_path / "p.json")
    np.testing.assert_allclose(back.points_mm, path.points_mm)
    np.testing.assert_array_equal(back.welding, path.welding)
    assert back.z_mm == 10.0 and back.travel_speed_mm_s == 6.0
    assert set(json.loads((tmp_path / "p.json").read_text())) >= {"points_mm", "z_mm", "gap_width_mm", "welding",
                                                                   "travel_speed_mm_s"}
    path.save_csv(tmp_path / "p.csv")
    lines = (tmp_path / "p.csv").read_text().splitlines()
    assert lines[0] == "x_mm,y_mm,z_mm,gap_width_mm,welding,travel_speed_mm_s" and len(lines) == 4
    with pytest.raises(ValueError, match="missing.json"):
        pipeline.WeldPath.load_json(tmp_path / "missing.json")


def test_plan_input_errors():
    camera = _tilted_camera_with_distortion()
    seam = pipeline.Seam([[600.0, 400.0], [700.0, 410.0]], [2.0, 2.0])
    with pytest.raises(ValueError, match="step_mm"):
        pipeline.plan(seam, camera, 0.0, step_mm=0)
    with pytest.raises(TypeError, match="Seam"):
        pipeline.plan([[0, 0], [1, 1]], camera, 0.0)
    with pytest.raises(ValueError, match="at least 2"):
        pipeline.plan(pipeline.Seam([[600.0, 400.0]], [2.0]), camera, 0.0)


def test_evaluate_seam_known_offsets_and_coverage():
    truth = np.column_stack([np.linspace(0, 100, 101), np.zeros(101)])
    shifted = truth[:51] + [0.0, 2.0]  # first half, 2 units off
    e = pipeline.evaluate_seam(shifted, truth, unit="mm")
    assert e["cte_rmse_mm"] == pytest.approx(2.0) and e["cte_max_mm"] == pytest.approx(2.0)
    assert e["coverage"] == pytest.approx(0.5)
    assert e["y_err_rmse_mm"] == pytest.approx(2.0) and e["x_err_rmse_mm"] == pytest.approx(0.0)
    # Oscillating back does not count twice; a reversed seam reads in its own direction.
    wobble = np.concatenate([truth[:40], truth[20:30][::-1], truth[30:60]])
    assert pipeline.evaluate_seam(wobble, truth)["coverage"] == pytest.approx(0.59)
    assert pipeline.evaluate_seam(truth[::-1], truth)["coverage"] == pytest.approx(1.0)
    # Far points do not count as reaching the seam.
    far = truth + [0.0, 50.0]
    assert pipeline.evaluate_seam(far, truth, max_cte=5.0)["coverage"] == 0.0
    empty = pipeline.evaluate_seam(np.zeros((0, 2)), truth)
    assert empty["coverage"] == 0.0 and np.isnan(empty["cte_rmse_px"])


def test_starting_at_the_far_end_reverses_the_gap_with_the_points():
    # A gap widening from 1 px to 4 px along +x: planned from the +x end, the widths must come
    # reversed with the points (a path with its widths left in the old order survived mutation
    # testing; issue 18). Each welding point keeps the width measured where it lies.
    camera = _tilted_camera_with_distortion()
    s = np.linspace(-0.15, 0.15, 301)
    world = np.column_stack([s, np.full_like(s, 0.02), np.full_like(s, 0.01)])
    width_px = np.linspace(1.0, 4.0, len(s))
    seam = pipeline.Seam(camera.project(world), width_px)
    forward = pipeline.plan(seam, camera, plane_z_m=0.01, start_near_mm=(-1000.0, 0.0))
    backward = pipeline.plan(seam, camera, plane_z_m=0.01, start_near_mm=(1000.0, 0.0))
    f_xy, b_xy = forward.points_mm[forward.welding], backward.points_mm[backward.welding]
    assert f_xy[0, 0] < f_xy[-1, 0] and b_xy[0, 0] > b_xy[-1, 0]
    f_gap, b_gap = forward.gap_width_mm[forward.welding], backward.gap_width_mm[backward.welding]
    assert f_gap[0] < f_gap[-1] and b_gap[0] > b_gap[-1]
    # The same width at the same place whichever way the path runs (the widths interpolate
    # linearly along x here, so within a step's share of the 3 px change).
    np.testing.assert_allclose(np.interp(b_xy[::-1, 0], f_xy[:, 0], f_gap), b_gap[::-1], atol=0.05)


# ---------------------------------------------------------------- plan_polyline on the plane (issue 18)
STRAIGHT_3 = [[0.0, 0.0], [40.0, 0.0], [100.0, 0.0]]
FOLDED_3 = [[0.0, 0.0], [50.0, 0.0], [20.0, 10.0]]


@pytest.mark.parametrize("xy, start, first", [(STRAIGHT_3, (100.0, 10.0), (100.0, 0.0)),
                                              (STRAIGHT_3, (30.0, 0.0), (0.0, 0.0)),
                                              (FOLDED_3, (5.0, 0.0), (0.0, 0.0)),
                                              (FOLDED_3, (25.0, 12.0), (20.0, 10.0))])
def test_plan_polyline_begins_at_the_end_nearest_the_start(xy, start, first):
    # Nearest of the two *ends* (not of any point): distances to the first and last point only.
    path = plan_polyline(np.array(xy), np.ones(3), 0.0, lead_in_mm=0, lead_out_mm=0, start_near_mm=start)
    np.testing.assert_allclose(path.points_mm[0], first, atol=1e-9)


def test_plan_polyline_two_points_step_leads_and_speed():
    path = plan_polyline(np.array([[10.0, 5.0], [10.0, 25.0]]), np.array([1.0, 3.0]), 0.004,
                                  step_mm=2.0, lead_in_mm=4.0, lead_out_mm=6.0, travel_speed_mm_s=5.0)
    # Lead-in 2 steps before the start along -y, the seam every 2 mm, lead-out 3 steps past its end.
    expected_y = np.concatenate([[1.0, 3.0], np.arange(5.0, 25.0 + 1e-9, 2.0), [27.0, 29.0, 31.0]])
    np.testing.assert_allclose(path.points_mm, np.column_stack([np.full(len(expected_y), 10.0), expected_y]),
                               atol=1e-9)
    np.testing.assert_array_equal(path.welding, [False] * 2 + [True] * 11 + [False] * 3)
    assert path.welding.dtype == bool and path.step_mm == 2.0 and path.z_mm == pytest.approx(4.0)
    # Gap widths interpolated along the seam, the ends' carried onto the leads.
    np.testing.assert_allclose(path.gap_width_mm, np.concatenate([[1.0, 1.0], np.linspace(1.0, 3.0, 11),
                                                                  [3.0, 3.0, 3.0]]), atol=1e-9)
    assert path.travel_speed_mm_s == 5.0 and np.all(path.speeds() == 5.0)


def test_plan_polyline_fills_unmeasured_gap_widths():
    xy = np.column_stack([np.arange(0.0, 5.0), np.zeros(5)])
    some = plan_polyline(xy, np.array([1.0, np.nan, 2.0, np.nan, 4.0]), 0.0, lead_in_mm=0, lead_out_mm=0)
    np.testing.assert_allclose(some.gap_width_mm, [1.0, 2.0, 2.0, 2.0, 4.0])  # NaN: the median of the others
    none = plan_polyline(xy, np.full(5, np.nan), 0.0, lead_in_mm=0, lead_out_mm=0)
    np.testing.assert_array_equal(none.gap_width_mm, 0.0)


@pytest.mark.parametrize("kwargs, message", [({"lead_in_mm": -1.0}, "lead_in_mm and lead_out_mm must be >= 0"),
                                             ({"lead_out_mm": -1.0}, "lead_in_mm and lead_out_mm must be >= 0"),
                                             ({"travel_speed_mm_s": 0.0}, "travel_speed_mm_s must be > 0"),
                                             ({"step_mm": -1.0}, "step_mm must be > 0")])
def test_plan_polyline_refuses_bad_settings_naming_them(kwargs, message):
    with pytest.raises(ValueError, match=message):
        plan_polyline(np.array(STRAIGHT_3), np.ones(3), 0.0, **kwargs)


@pytest.mark.parametrize("xy, gap", [([[0.0, 0.0]], [1.0]), (STRAIGHT_3, [1.0, 1.0])])
def test_plan_polyline_needs_two_points_and_a_width_each(xy, gap):
    with pytest.raises(ValueError, match="at least 2 points and one gap width each"):
        plan_polyline(np.array(xy), np.array(gap), 0.0)


def test_plan_errors_name_the_cause():
    camera = _tilted_camera_with_distortion()
    with pytest.raises(TypeError, match="got list"):
        pipeline.plan([[0, 0], [1, 1]], camera, 0.0)
    with pytest.raises(TypeError, match="CameraModel, got dict"):
        pipeline.plan(pipeline.Seam([[600.0, 400.0], [700.0, 410.0]], [2.0, 2.0]), {}, 0.0)
    # Pixels above the horizon of a camera looking down at 20 degrees: their rays go up, never
    # reaching a plane below the camera... and a plane above the camera is behind every ray.
    seam = pipeline.Seam([[600.0, 400.0], [700.0, 410.0]], [2.0, 2.0])
    with pytest.raises(ValueError, match=r"^plan: the seam's viewing rays miss the plane Z = plane_z_m \(check"):
        pipeline.plan(seam, camera, plane_z_m=5.0)


def test_weld_path_round_trips_its_speeds_and_step_and_defaults_them(tmp_path):
    path = pipeline.WeldPath(points_mm=[[0, 0], [2, 0], [4, 0]], z_mm=3, gap_width_mm=[1, 2, 3],
                             welding=[1, 1, 0], travel_speed_mm_s=6, step_mm=2.0, speed_mm_s=[5, 5, 7])
    assert path.gap_width_mm.dtype == np.float64 and path.welding.dtype == bool
    path.save_json(tmp_path / "p.json")
    back = pipeline.WeldPath.load_json(tmp_path / "p.json")
    assert back.step_mm == 2.0
    np.testing.assert_array_equal(back.speed_mm_s, [5.0, 5.0, 7.0])
    np.testing.assert_array_equal(back.speeds(), [5.0, 5.0, 7.0])
    # Integer input writes the same file as the same numbers in floats.
    same = pipeline.WeldPath(points_mm=[[0.0, 0.0], [2.0, 0.0], [4.0, 0.0]], z_mm=3.0, gap_width_mm=[1.0, 2.0, 3.0],
                             welding=[True, True, False], travel_speed_mm_s=6.0, step_mm=2.0,
                             speed_mm_s=[5.0, 5.0, 7.0])
    same.save_json(tmp_path / "q.json")
    assert (tmp_path / "p.json").read_bytes() == (tmp_path / "q.json").read_bytes()
    # A file without the optional fields: step 1 mm, one speed everywhere.
    data = json.loads((tmp_path / "p.json").read_text())
    del data["step_mm"], data["speed_mm_s"]
    (tmp_path / "r.json").write_text(json.dumps(data))
    plain = pipeline.WeldPath.load_json(tmp_path / "r.json")
    assert plain.step_mm == 1.0 and plain.speed_mm_s is None and np.all(plain.speeds() == 6.0)
    with pytest.raises(ValueError, match="3 points but 2 speeds"):
        pipeline.WeldPath(points_mm=[[0, 0], [1, 0], [2, 0]], z_mm=0, gap_width_mm=[1, 1, 1], welding=[1, 1, 1],
                          travel_speed_mm_s=1, speed_mm_s=[1.0, 1.0])
    with pytest.raises(ValueError, match="^WeldPath: speed_mm_s must be finite and > 0"):
        pipeline.WeldPath(points_mm=[[0, 0], [1, 0]], z_mm=0, gap_width_mm=[1, 1], welding=[1, 1],
                          travel_speed_mm_s=1, speed_mm_s=[1.0, 0.0])



def _circle_polygon(radius_mm, step_mm, count):
    """Vertices on a circle, consecutive ones exactly ``step_mm`` apart (so resampling at the step keeps them)."""
    angle = 2 * np.arcsin(step_mm / (2 * radius_mm)) * np.arange(count)
    return np.column_stack([radius_mm * np.sin(angle), radius_mm * (1 - np.cos(angle))])


@pytest.mark.parametrize("step", [1.0, 2.0])
def test_leads_leave_along_the_end_tangent_fitted_over_max_5mm_3_steps(step):
    # The points within `reach` of an end of a circular arc are symmetric about the bisector of
    # their chord, so their least-squares direction is that chord: from the end to the point
    # max(5 mm, 3 steps) along (1 mm: the 6th point; 2 mm: the 4th).
    xy = _circle_polygon(20.0, step, 30)
    path = plan_polyline(xy, np.ones(len(xy)), 0.0, step_mm=step, lead_in_mm=3 * step, lead_out_mm=2 * step)
    welding = path.points_mm[path.welding]
    np.testing.assert_allclose(welding, xy, atol=1e-9)
    k = int(round(max(5.0, 3 * step) / step))
    out_start = (xy[0] - xy[k]) / np.linalg.norm(xy[0] - xy[k])
    out_end = (xy[-1] - xy[-1 - k]) / np.linalg.norm(xy[-1] - xy[-1 - k])
    np.testing.assert_allclose(path.points_mm[:3], xy[0] + np.outer([3 * step, 2 * step, step], out_start), atol=1e-9)
    np.testing.assert_allclose(path.points_mm[-2:], xy[-1] + np.outer([step, 2 * step], out_end), atol=1e-9)


def test_plan_and_plan_polyline_defaults_and_speed():
    xy = np.column_stack([np.arange(0.0, 21.0), np.zeros(21)])
    path = plan_polyline(xy, np.ones(21), 0.0)
    # 5 mm leads at 1 mm steps, 8 mm/s (the documented defaults); a slow 0.5 mm/s is allowed.
    np.testing.assert_array_equal(path.welding, [False] * 5 + [True] * 21 + [False] * 5)
    assert path.travel_speed_mm_s == 8.0 and path.step_mm == 1.0
    assert plan_polyline(xy, np.ones(21), 0.0, travel_speed_mm_s=0.5).travel_speed_mm_s == 0.5
    camera = _tilted_camera_with_distortion()
    world = np.column_stack([np.linspace(-0.01, 0.01, 21), np.zeros(21), np.zeros(21)])
    seam = pipeline.Seam(camera.project(world), np.full(21, 3.0))
    planned = pipeline.plan(seam, camera, 0.0)
    assert planned.welding[:5].sum() == 0 and planned.welding[-5:].sum() == 0 and planned.welding[5:-5].all()
    assert pipeline.plan(seam, camera, 0.0, travel_speed_mm_s=5.0).travel_speed_mm_s == 5.0


def test_resample_keeps_no_sliver_step_and_a_point_polyline():
    from pipeline.planner import resample_polyline

    # A length of 3 mm (to float rounding): 0, 1, 2, 3; no fifth point a hair beyond the fourth.
    out, _ = resample_polyline(np.array([[0.0, 0.0], [3.0 + 1e-9, 0.0]]), 1.0)
    np.testing.assert_allclose(out[:, 0], [0.0, 1.0, 2.0, 3.0], atol=1e-6)
    # 3.5 mm: the last step is the short one.
    out, vals = resample_polyline(np.array([[0.0, 0.0], [3.5, 0.0]]), 1.0, np.array([1.0, 8.0]))
    np.testing.assert_allclose(out[:, 0], [0.0, 1.0, 2.0, 3.0, 3.5])
    np.testing.assert_allclose(vals, [1.0, 3.0, 5.0, 7.0, 8.0])
    # Zero length: the one point.
    out, _ = resample_polyline(np.array([[1.0, 2.0], [1.0, 2.0]]), 1.0)
    np.testing.assert_allclose(out, [[1.0, 2.0]])


def test_weld_path_flattens_columns_and_names_a_length_mismatch(tmp_path):
    path = pipeline.WeldPath(points_mm=[0, 0, 1, 0, 2, 0], z_mm=0, gap_width_mm=[[1], [2], [3]],
                             welding=[[1], [1], [0]], travel_speed_mm_s=1)
    assert path.points_mm.shape == (3, 2) and path.gap_width_mm.shape == (3,) and path.welding.shape == (3,)
    with pytest.raises(ValueError, match="^WeldPath: 3 points but 2 gap widths and 3 welding flags"):
        pipeline.WeldPath(points_mm=[[0, 0], [1, 0], [2, 0]], z_mm=0, gap_width_mm=[1, 1], welding=[1, 1, 1],
                          travel_speed_mm_s=1)
    with pytest.raises(ValueError, match="3 points but 3 gap widths and 2 welding flags"):
        pipeline.WeldPath(points_mm=[[0, 0], [1, 0], [2, 0]], z_mm=0, gap_width_mm=[1, 1, 1], welding=[1, 1],
                          travel_speed_mm_s=1)
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(ValueError, match=r"bad.json: not a readable JSON weld path file"):
        pipeline.WeldPath.load_json(tmp_path / "bad.json")


def test_a_start_equally_far_from_both_ends_keeps_the_seams_order_and_files_name_a_missing_field(tmp_path):
    path = plan_polyline(np.array(STRAIGHT_3), np.ones(3), 0.0, lead_in_mm=0, lead_out_mm=0, start_near_mm=(50.0, 30.0))
    np.testing.assert_allclose(path.points_mm[0], [0.0, 0.0])  # reversed only when the far end is strictly nearer
    speeds = pipeline.WeldPath(points_mm=[[0, 0], [1, 0]], z_mm=0, gap_width_mm=[1, 1], welding=[1, 1],
                               travel_speed_mm_s=1, speed_mm_s=[[2.0], [3.0]])
    assert speeds.speed_mm_s.shape == (2,)
    data = pipeline.WeldPath(points_mm=[[0, 0], [1, 0]], z_mm=0, gap_width_mm=[1, 1], welding=[1, 1],
                             travel_speed_mm_s=1).to_dict()
    del data["z_mm"]
    (tmp_path / "p.json").write_text(json.dumps(data))
    with pytest.raises(ValueError, match="p.json: missing field 'z_mm'"):
        pipeline.WeldPath.load_json(tmp_path / "p.json")
