"""Calibration in the testbed: rendered boards give back the scene's camera, hand-eye recovers the camera on the torch.

Renders are small and few (640x480, MuJoCo's classic renderer without ambient
occlusion and one lamp without shadows: the board is lit by MuJoCo's own pass
in either backend, so its corners are the same), so the module stays short.
"""

from __future__ import annotations

import numpy as np
import pytest

from bogie_sim.cli.main import main
from bogie_sim.config import load_experiment, with_overrides
from bogie_sim.resources import experiments_dir

PAPER = experiments_dir() / "paper" / "straight_1.toml"
FAST = {"camera.width": 640, "camera.height": 480, "render.backend": "classic", "render.ambient_occlusion": False,
        # One lamp without a shadow map: a shadow pass per lamp is most of a software-GL render.
        "lighting.preset": "custom", "lighting.ambient": [0.3, 0.3, 0.3],
        "lighting.lights": [{"pos_mm": [0.0, -300.0, 1500.0], "dir": [0.0, 0.2, -1.0], "castshadow": False,
                             "diffuse": [0.6, 0.6, 0.6], "cutoff_deg": 60.0, "spot_exponent": 1.0}]}
VIEWS = 8


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    """The fixed camera calibrated through the cache (as ``camera_model = "calibrated"`` does), cache in a tmp dir."""
    from bogie_sim.calibration import cache

    folder = tmp_path_factory.mktemp("calibration-cache")
    config = with_overrides(load_experiment(PAPER), {**FAST, "pipeline.camera_model": "calibrated",
                                                     "pipeline.calibration_views": VIEWS})
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv(cache.CACHE_ENV, str(folder))
        patch.setattr(cache, "_MEMORY", {})
        camera, record = cache.calibrated_camera(config)
        yield config, camera, record, folder


def test_intrinsics_recover_the_scene_camera(calibrated):
    _, camera, record, _ = calibrated
    assert record["views_used"] == VIEWS
    # The goals (stated for 20 views at 1280x960); measured here with 8 views at 640x480:
    # RMS 0.06 px, fx/fy 0.06 %, cx/cy 0.32 px.
    assert record["rms_px"] <= 0.1
    e = record["errors"]
    assert max(abs(e["fx_pct"]), abs(e["fy_pct"])) <= 0.2
    assert max(abs(e["cx_px"]), abs(e["cy_px"])) <= 1.0
    # The true lens is a pinhole: the fitted distortion moves no pixel by more than a quarter pixel (measured 0.11).
    assert np.allclose(record["dist_true"], 0.0) and e["distortion_max_px"] <= 0.25
    assert np.allclose(camera.K, record["K"]) and camera.width == 640


def test_the_registered_camera_maps_the_table_to_a_fraction_of_a_pixel(calibrated):
    _, camera, record, _ = calibrated
    registration = record["registration"]
    truth_K = np.array(record["K_true"])
    # One pixel on the seam plane (~0.53 mm at 640x480 from 790 mm): the calibrated camera must map every pixel
    # to within a quarter of that (measured: 0.055 mm max), else the planner's path moves with it.
    footprint_mm = (800.0 - registration["plane_z_mm"]) / truth_K[0, 0]
    assert registration["table_max_mm"] <= 0.25 * footprint_mm
    assert registration["corners"] >= 40


def test_a_cached_calibration_is_the_same_camera(calibrated, monkeypatch):
    from bogie_sim.calibration import cache

    config, camera, _, folder = calibrated
    files = list(folder.glob("fixed-*.json"))
    assert len(files) == 1
    monkeypatch.setenv(cache.CACHE_ENV, str(folder))
    monkeypatch.setattr(cache, "_MEMORY", {})
    again, _ = cache.calibrated_camera(config)  # from the file, no render
    assert again.to_dict() == camera.to_dict()
    # Another workpiece is the same camera configuration: the same calibration; another lens is not.
    other = with_overrides(config, {"workpiece.profile": "parabolic"})
    assert cache.calibration_key(other, "fixed") == cache.calibration_key(config, "fixed")
    assert cache.calibration_key(with_overrides(config, {"camera.distortion.k1": 0.05}), "fixed") != \
        cache.calibration_key(config, "fixed")


def test_a_trial_with_the_calibrated_camera_splits_calibration_error(calibrated, monkeypatch):
    from bogie_sim.calibration import cache
    from bogie_sim.trials.experiment import run_trial, summary_record

    config, _, _, folder = calibrated
    monkeypatch.setenv(cache.CACHE_ENV, str(folder))
    # Plates brighter than the table, so the seam shows without shadows; the surface is not part of the
    # camera's configuration, so the cached calibration serves (calibration_key).
    result = run_trial(with_overrides(config, {"surface.contrast": 0.3}))
    m = summary_record(result)["metrics"]
    assert result.found
    # The calibrated camera maps the table within a quarter pixel: the planned paths agree as closely.
    assert 0.0 < m["calibration_max_mm"] <= 0.15
    assert m["cte_max_mm"] <= 0.5
    assert m["time_calibrate_s"] < 1.0  # the cached calibration, not a new one


def test_score_split_measures_the_calibrated_path_against_the_true_one():
    from types import SimpleNamespace

    from bogie_sim.trials.metrics import score_split

    x = np.linspace(0.0, 100.0, 101)
    seam = SimpleNamespace(centreline_m=np.column_stack([x, np.zeros_like(x), np.zeros_like(x)]) * 1e-3,
                           gap_width_m=np.full(len(x), 2e-3))
    true_path = SimpleNamespace(points_mm=np.column_stack([x, np.full_like(x, 0.1)]), welding=np.ones(len(x), bool),
                                gap_width_mm=np.full(len(x), 2.0), travel_speed_mm_s=8.0)
    path = SimpleNamespace(points_mm=np.column_stack([x, np.full_like(x, 0.3)]), welding=np.ones(len(x), bool),
                           gap_width_mm=np.full(len(x), 2.0), travel_speed_mm_s=8.0)
    t = x / 8.0
    trace = SimpleNamespace(t=t, actual_mm=path.points_mm + [0.0, 0.05], commanded_mm=path.points_mm,
                            welding=np.ones(len(x), bool))
    m = score_split(trace, seam, path, true_path)
    assert m["vision_cte_max_mm"] == pytest.approx(0.1)
    assert m["calibration_max_mm"] == pytest.approx(0.2)
    assert m["tracking_cte_max_mm"] == pytest.approx(0.05)
    assert m["cte_max_mm"] == pytest.approx(0.35)


def test_hand_eye_recovers_the_camera_on_the_torch():
    from bogie_sim.calibration.hand_eye import HAND_EYE_GOALS, calibrate_hand_eye
    from bogie_sim.world.cameras import scene_cameras

    config = with_overrides(load_experiment(PAPER), {**FAST, "hand_eye.enabled": True})
    # The hand-eye solve alone: the intrinsics as the scene has them (test_intrinsics_* covers calibrating them).
    truth = scene_cameras(config)["hand_eye"]
    intrinsics = {"camera": "hand_eye", "K": truth.K.tolist(), "dist": truth.dist.tolist()}
    record = calibrate_hand_eye(config, poses=4, intrinsics=intrinsics)["hand_eye"]
    planar = record["errors"]["planar"]
    # The goals (measured: 0.07 mm and 0.021 deg from 4 poses; 0.09 mm, 0.008 deg from 12 at the default).
    assert planar["translation_mm"] <= HAND_EYE_GOALS["translation_mm"]
    assert planar["rotation_deg"] <= HAND_EYE_GOALS["rotation_deg"]
    true_offset = np.array(record["camera_to_torch_true"])[:3, 3]
    assert np.allclose(true_offset, [0.06, 0.0, 0.18], atol=1e-6)  # models/gantry.xml: camera beside the torch
    # The gantry only translates: rotation-axis methods are degenerate and the output says so.
    assert record["motions"]["degenerate"] and "only translates" in record["motions"]["reason"]
    # ... and what the views alone leave free is the camera's horizontal offset against the board's place.
    assert set(record["unobservable_from_views"]) == {"board_x with camera_tx", "board_y with camera_ty"}


@pytest.mark.parametrize("argv, needle", [
    (["calibrate", "intrinsics", str(PAPER), "--views", "2"], "--views 2: expected a whole number from 3"),
    (["calibrate", "hand-eye", str(PAPER)], "field 'hand_eye.enabled': expected true"),
    (["calibrate", "hand-eye", str(PAPER), "--set", "hand_eye.enabled=true", "--poses", "1"], "--poses 1"),
    (["calibrate", "intrinsics", "no_such.toml"], "no such experiment file"),
])
def test_bad_calibrate_input_is_one_line_and_writes_nothing(argv, needle, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(argv + ["--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not out.exists()


def test_calibrate_dry_run_estimates_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["calibrate", "intrinsics", str(PAPER), "--views", "20", "--out", str(out), "--dry-run"]) == 0
    assert capsys.readouterr().out.startswith("dry run:") and not out.exists()


def test_a_board_too_large_for_the_view_is_a_clear_error():
    from bogie_sim.calibration.targets import Board
    from bogie_sim.calibration.views import held_poses
    from bogie_sim.world.cameras import fixed_camera

    camera = fixed_camera(load_experiment(PAPER))
    board = Board("charuco", 9, 7, 0.1)  # 900 mm wide in a 340 mm view
    with pytest.raises(ValueError, match="keeps it in view"):
        held_poses(board, camera, 1, 0.7, np.random.default_rng(0))


@pytest.mark.parametrize("kind", ["charuco", "chessboard"])
def test_both_boards_are_found_where_their_print_puts_the_corners(kind):
    import cv2

    from bogie_sim.calibration.targets import TEXELS_PER_SQUARE, Board

    board = Board(kind, 9, 7, 0.02)
    border = 40
    # The print on white paper, a quarter of its texels per pixel (a corner spreads over a few pixels).
    image = cv2.copyMakeBorder(board.image(), border, border, border, border, cv2.BORDER_CONSTANT, value=255)
    scale = 0.25
    small = cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    view = board.detect(np.repeat(small[..., None], 3, axis=2))
    assert len(view) == board.corner_count
    # A corner at board (X, Y) is the texel boundary b = border + X / square * TEXELS_PER_SQUARE, at
    # coordinate b - 0.5 (pixel centres at integers); resizing maps x to (x + 0.5) * scale - 0.5.
    expected = (border + view.object_points[:, :2] / board.square_m * TEXELS_PER_SQUARE) * scale - 0.5
    nearest = np.linalg.norm(view.image_points[:, None] - expected[None], axis=2).min(axis=1)
    assert nearest.max() < 0.1  # px: the detectors' sub-pixel accuracy on a clean image
