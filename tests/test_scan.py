"""Scanning a seam longer than one view with the hand-eye camera (bogie_sim.trials.scan), and [scan]'s checks."""

import json

import numpy as np
import pytest

from bogie_sim.config import ConfigError, load_experiment, validate_dict
from bogie_sim.trials import metrics
from bogie_sim.reports.scan_figure import write_scan_figure
from bogie_sim.trials.experiment import run_trial, write_trial
from bogie_sim.trials.scan import coarse_path
from bogie_sim.world import scene as scene_mod
from pipeline.fusion import PolylineFrame
from pipeline.units import MM

# 320x240 close-ups at 0.19 m: 0.74 mm per pixel on the seam plane.
HAND_EYE = {"enabled": True, "width": 320, "height": 240}
PIXEL_MM = 0.74
OVERLAP = 0.35


@pytest.fixture(scope="module")
def trial(tmp_path_factory):
    # A 250 mm parabolic seam, about three views long: the 320x240 view shows
    # 177 mm along it, of which the torch hides 30 mm, and the views overlap by
    # 0.35 (4 stops, the seam's ends at the first and last view's centre). The
    # coarse path is the fixed camera's detection (640x480: 0.5 mm per pixel).
    config = validate_dict({"name": "scan3", "workpiece": {"profile": "parabolic", "length_mm": 250,
                                                           "curvature_per_m": 2.0},
                            "camera": {"width": 640, "height": 480}, "robot": {"travel_speed_mm_s": 20.0},
                            # Fewer occlusion directions than the default 16: the views' shading, faster.
                            "render": {"occlusion_azimuths": 4},
                            "hand_eye": HAND_EYE, "scan": {"enabled": True, "overlap": OVERLAP}})
    out = tmp_path_factory.mktemp("scan") / "scan3"
    result = run_trial(config)  # no stage images: the files are written below
    write_trial(result, out, figures=False)
    write_scan_figure(result, out / "scan.png")
    return result, out


@pytest.fixture(scope="module")
def scanned(trial):
    result, _ = trial
    return result.scan, result.truth.centreline_m[:, :2] / MM


def test_a_seam_three_views_long_is_one_continuous_path_without_doubled_or_missing_stretch(scanned):
    result, truth = scanned
    assert result.path is not None, result.reason
    fused = result.fused
    assert len(result.views) >= 3 and len(fused.kept) >= 3
    assert all(v["found"] and v["points"] > 0 for v in result.views if v["view"] in fused.kept)
    # One station per step: monotonic along the path, none doubled, none skipped.
    assert np.all(np.diff(fused.arc_mm) > 0) and fused.holes_mm == []
    along_truth = metrics.project_to_polyline(fused.points_mm, truth, extend_ends=True)
    assert np.all(np.diff(along_truth.arc) > 0)
    # The fused length is the seam's: a doubled stretch would make it longer, a missing one shorter.
    seam_length = float(np.sum(np.linalg.norm(np.diff(truth, axis=0), axis=1)))
    fused_length = float(np.sum(np.linalg.norm(np.diff(fused.points_mm, axis=0), axis=1)))
    assert abs(fused_length - seam_length) < 0.03 * seam_length
    assert metrics.coverage(fused.points_mm, _truth(truth)) >= 0.97
    # On the seam to the detector's accuracy in one close-up: within a pixel (measured 0.3 mm).
    assert along_truth.distance.max() < PIXEL_MM
    # The planned weld follows it, in travel order from the robot's home side.
    welding = result.path.points_mm[result.path.welding]
    assert welding[0, 0] < welding[-1, 0]


def test_the_trial_welds_the_scan_and_records_every_view_with_its_time_and_points(trial, scanned):
    welded, folder = trial
    result, _ = scanned
    # Welded in physics and scored on the whole seam: the fused path's error (under a pixel, 0.4 mm
    # measured) plus 0.3 mm for the servo's following error at 20 mm/s (0.07 mm measured at 8 mm/s).
    assert welded.found and welded.metrics["coverage"] >= 0.97
    assert welded.metrics["cte_max_mm"] < PIXEL_MM + 0.3
    assert welded.metrics["scan_views"] == len(result.views) and welded.metrics["scan_time_s"] > 0
    record = json.loads((folder / "record.json").read_text())["scan"]
    assert (folder / "scan.png").stat().st_size > 0
    assert record["source"] == "fixed" and len(record["views"]) == len(result.views)
    for view in record["views"]:
        assert {"look_at_mm", "found", "points", "truncated", "render_s", "detect_s", "status"} <= set(view)
        assert view["render_s"] > 0 and view["detect_s"] > 0
    assert record["fusion"]["missing_mm"] == 0.0
    # Stops (1 - overlap) footprints apart along the path, from its start to its end: the
    # footprint is 177 mm along x less the 2 px kept from each border (174 mm), up to
    # 180 mm along the seam where it turns 14 deg from x.
    frame = PolylineFrame(np.asarray(result.coarse_mm), 1e4)
    s, _ = frame.to_arc(result.stops_mm)
    assert s[0] == pytest.approx(0.0, abs=1e-6) and s[-1] == pytest.approx(frame.length_mm, abs=1e-6)
    assert np.all(np.diff(s) > 0) and np.diff(s)[:-1].max() < (1 - OVERLAP) * 180.0 + 1.0
    assert np.diff(s)[:-1].min() > (1 - OVERLAP) * 174.0 - 1.0


def test_a_nominal_path_is_scanned_as_drawn_from_the_end_nearest_the_robot():
    config = validate_dict({"hand_eye": HAND_EYE, "scan": {"enabled": True,
                                                           "nominal_path_mm": [[100.0, 5.0], [0.0, 0.0], [-100.0, 5.0]]}})
    path, source = coarse_path(config, frame=None, detection=None, plane_z_m=0.01, start_near_mm=(-1000.0, 0.0))
    assert source == "nominal"
    np.testing.assert_array_equal(path, [[-100.0, 5.0], [0.0, 0.0], [100.0, 5.0]])


def _truth(points_mm):
    class Truth:
        centreline_m = np.column_stack([points_mm * MM, np.zeros(len(points_mm))])
        gap_width_m = np.zeros(len(points_mm))
    return Truth()


@pytest.mark.parametrize("text, expected", [
    ("[scan]\nenabled = true\n", "scan.enabled = true needs hand_eye.enabled = true"),
    ("[hand_eye]\nenabled = true\n[pipeline]\ncamera = 'hand_eye'\n[scan]\nenabled = true\n",
     "set pipeline.camera = 'fixed'"),
    ("[hand_eye]\nenabled = true\n[pipeline]\ncamera_model = 'calibrated'\n[scan]\nenabled = true\n",
     "set pipeline.camera_model = 'true'"),
    ("[scan]\nnominal_path_mm = [[0.0, 0.0]]\n", "at least 2 points"),
    ("[scan]\nnominal_path_mm = [[0.0, 0.0], [0.0, 0.0]]\n", "consecutive points distinct"),
    ("[scan]\noverlap = 0.95\n", "scan.overlap"),
    ("[scan]\nview_spacing_mm = 0\n", "scan.view_spacing_mm"),
    ("[scan]\nenabeld = true\n", "unknown key"),
    ("[workpiece]\nlength_mm = 2500\n", "workpiece.length_mm"),
])
def test_scan_settings_that_cannot_work_are_one_line_errors(tmp_path, text, expected):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=expected) as info:
        load_experiment(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def _spec(robot: str = "scene.xml"):
    import mujoco

    return mujoco.MjSpec.from_file(str(scene_mod.MODELS_DIR / robot))


def test_the_table_and_gantry_grow_with_a_2_m_seam_and_the_torch_reaches_past_its_ends():
    from bogie_sim.robot.kinematics import kinematics_from_model
    from bogie_sim.world.workspace import WORKSPACE_MARGIN_M, fit_workspace

    spec = _spec()
    extent = (-1.0, -0.05, 1.0, 0.2)  # a 2 m seam, its plates and a bow
    assert fit_workspace(spec, extent)
    model = spec.compile()
    top = model.geom("table_top")
    assert top.size[0] == pytest.approx(1.0 + WORKSPACE_MARGIN_M) and top.size[1] >= 0.45
    # The rails stand outside the grown table; the torch reaches the table's edges.
    assert abs(model.geom("rail_px").pos[0]) > top.size[0]
    kin = kinematics_from_model(model, "gantry")
    edge = top.size[0] - 1e-3
    q = kin.ik(np.array([[-edge, 0.1], [edge, -0.1]]))
    np.testing.assert_allclose(kin.fk(q), [[-edge, 0.1], [edge, -0.1]], atol=1e-9)


def test_a_workpiece_that_fits_leaves_the_models_as_they_are():
    from bogie_sim.world.workspace import fit_workspace

    spec = _spec()
    before = spec.to_xml()
    assert not fit_workspace(spec, (-0.1, -0.05, 0.1, 0.05))
    assert spec.to_xml() == before
    # The arm's reach is its links': a seam beyond the table is refused, naming the fix.
    with pytest.raises(ValueError, match="robot.model = \"gantry\""):
        fit_workspace(_spec("scene_arm.xml"), (-1.0, -0.05, 1.0, 0.05))


def test_the_cost_estimate_counts_the_scans_views():
    from bogie_sim.trials.budget import SECONDS_PER_SCAN_VIEW, estimate_experiment, scan_views

    config = load_experiment(scene_mod.MODELS_DIR.parent / "experiments" / "examples" / "scan_parabolic_1500.toml")
    plain = config.model_copy(update={"scan": config.scan.model_copy(update={"enabled": False})})
    views = scan_views(config)
    # 1500 mm at half a footprint (2 x 190 mm x tan 25 deg = 177 mm) apart: 18 stops, as the example takes.
    assert 17 <= views <= 20 and scan_views(plain) == 0
    extra = estimate_experiment(config).trial_seconds - estimate_experiment(plain).trial_seconds
    assert extra >= views * SECONDS_PER_SCAN_VIEW
