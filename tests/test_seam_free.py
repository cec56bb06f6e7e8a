"""Seam-free scenes (issue 10's "no false seam"): a single plate or the blank table, whose truth holds no seam."""

import json

import numpy as np
import pytest

from bogie_sim.config import ConfigError, ExperimentConfig, with_overrides
from bogie_sim.world.scene import LABELS
from bogie_sim.world.workpiece import build_workpiece

TINY = {"camera.width": 160, "camera.height": 120}


def _config(kind: str, **overrides) -> ExperimentConfig:
    return with_overrides(ExperimentConfig(), {"workpiece.kind": kind, **TINY, **overrides})


def test_a_single_plate_is_the_joints_core_alone_and_no_workpiece_is_nothing():
    joint = build_workpiece(_config("joint", **{"workpiece.profile": "parabolic"}).workpiece, np.random.default_rng(0))
    plate = build_workpiece(_config("plate", **{"workpiece.profile": "parabolic"}).workpiece, np.random.default_rng(0))
    assert [p.name for p in plate.plates] == ["core"] and plate.truth is None
    # The very core of the joint (same cut edge, chamfer and back edge), at the seam plane's height.
    np.testing.assert_array_equal(plate.plates[0].vertices_m, joint.plates[0].vertices_m)
    np.testing.assert_array_equal(plate.plates[0].faces, joint.plates[0].faces)
    assert plate.surface_z_m == pytest.approx(joint.truth.surface_z_m) == pytest.approx(0.010)
    core = joint.plates[0].vertices_m
    assert plate.extent_m == pytest.approx((core[:, 0].min(), core[:, 1].min(), core[:, 0].max(), core[:, 1].max()))
    blank = build_workpiece(_config("none", **{"workpiece.centre_mm": [30.0, -20.0]}).workpiece,
                            np.random.default_rng(0))
    assert blank.plates == [] and blank.truth is None and blank.surface_z_m == 0.0
    assert blank.extent_m == pytest.approx((0.03, -0.02, 0.03, -0.02))


def test_a_scan_of_a_scene_without_a_seam_is_refused_in_one_line():
    from bogie_sim.config import validate_dict

    with pytest.raises(ConfigError, match=r"scan.enabled = true follows a seam: workpiece.kind = 'none'"):
        validate_dict({"workpiece": {"kind": "none"}, "hand_eye": {"enabled": True}, "scan": {"enabled": True}},
                      source="x.toml")
    with pytest.raises(ConfigError, match=r"x.toml: field 'workpiece.kind': expected input should be 'joint'"):
        validate_dict({"workpiece": {"kind": "plates"}}, source="x.toml")


def test_a_plate_renders_without_gap_or_platband_and_its_truth_has_no_seam(tmp_path):
    from bogie_sim.reports.render_files import write_render
    from pipeline.camera import CameraModel

    config = _config("plate", **{"workpiece.core_width_mm": 120.0})
    write_render(config, tmp_path)
    import cv2

    labels = cv2.imread(str(tmp_path / "labels.png"), cv2.IMREAD_UNCHANGED)
    counts = np.bincount(labels.ravel(), minlength=len(LABELS))
    assert counts[LABELS["platband"]] == counts[LABELS["gap"]] == 0
    # The 200 x 120 mm plate, all in view, in pixels of the camera's footprint at its top; its edge pixels
    # (about 640 mm / 2.1 mm of perimeter, each half in) make about 3 % either way: 5 % allowed.
    camera = CameraModel.load(tmp_path / "camera.json")
    pixel_mm = 1000.0 * camera.footprint_m(0.010)
    assert counts[LABELS["core"]] == pytest.approx(200.0 * 120.0 / pixel_mm**2, rel=0.05)
    assert counts[LABELS["table"]] + counts[LABELS["core"]] == labels.size
    truth = json.loads((tmp_path / "truth.json").read_text())
    assert truth["seams"] == [] and truth["surface_z_mm"] == pytest.approx(10.0)


def _rows():
    def row(trial, method, found, seams=0, error=None, kind="plate (rusty)"):
        record = {"seam_free": True, "scene_kind": kind, **({"error": error} if error else {})}
        metrics = {"false_seams": float(seams), "false_seams_on_plate_edge": float(seams > 1)}
        return {"trial_id": trial, "method": method, "found": found, "metrics": metrics, "record": record, "point": {}}

    return [row("p0", "robust", False), row("p1", "robust", True, 2), row("p2", "robust", False, error="bad"),
            row("p3", "robust", False, kind="blank table"), row("p0", "paper", True, 1),
            {"trial_id": "j0", "method": "robust", "found": True, "record": {}, "point": {},
             "metrics": {"cte_max_mm": 0.3, "coverage": 0.99}}]


def test_on_a_seam_free_scene_success_is_no_seam_reported_and_a_trial_that_did_not_run_is_no_success():
    from bogie_sim.reports.sweep_report import succeeded
    from bogie_sim.trials.seam_free import false_seam_counts

    rows = _rows()
    assert [succeeded(r, 1.0) for r in rows] == [True, False, False, True, False, True]
    counts = {(c["method"], c["scene_kind"]): c for c in false_seam_counts(rows)}
    assert counts["robust", "all"] == {"method": "robust", "scene_kind": "all", "scenes": 4, "false_seam_scenes": 1,
                                       "false_seams": 2, "on_plate_edge": 1, "errors": 1}
    assert counts["robust", "blank table"]["false_seam_scenes"] == 0
    assert counts["paper", "plate (rusty)"]["false_seams"] == 1 and ("paper", "blank table") not in counts


def test_a_false_seam_along_the_plates_outline_is_told_from_one_on_its_surface():
    from types import SimpleNamespace

    from bogie_sim.trials.seam_free import EDGE_MM, false_seam_metrics

    labels = np.full((120, 160), LABELS["table"], np.uint8)
    labels[30:90, 20:140] = LABELS["core"]  # the plate's outline: rows 29.5 and 89.5, columns 19.5 and 139.5
    frame = SimpleNamespace(labels=labels, camera=SimpleNamespace(footprint_m=lambda z: 0.5e-3))  # 0.5 mm a pixel
    u = np.arange(25.0, 135.0)

    def seam(v):
        return SimpleNamespace(points_px=np.column_stack([u, np.full_like(u, v)]), confidence=0.5)

    # Along the edge (1 px = 0.5 mm off), just outside the 2 mm (5 px = 2.5 mm), and in the middle of the plate.
    edge_px = EDGE_MM / 0.5
    detection = SimpleNamespace(seams=[seam(31.0), seam(30.0 + edge_px + 1.0), seam(60.0)])
    metrics = false_seam_metrics(detection, frame, 0.01)
    assert metrics == {"false_seams": 3.0, "false_seams_on_plate_edge": 1.0, "confidence": 0.5}
    assert false_seam_metrics(SimpleNamespace(seams=[seam(31.0)]), SimpleNamespace(
        labels=np.full((120, 160), LABELS["table"], np.uint8), camera=frame.camera))["false_seams_on_plate_edge"] == 0


def test_a_seam_free_sweep_counts_false_seams_per_method_resumes_and_reports_the_same_bytes(tmp_path, monkeypatch):
    # The real trials (build, render, detect), in threads instead of spawned processes to keep it short.
    from concurrent.futures import ThreadPoolExecutor, as_completed

    import bogie_sim.trials.sweep as sweep_mod
    from bogie_sim.cli.main import main
    from bogie_sim.trials.seam_free import write_false_seams
    from bogie_sim.trials.store import ResultStore

    def thread_pool(workers):
        pool = ThreadPoolExecutor(max_workers=1)
        return pool, pool.submit, as_completed

    monkeypatch.setattr(sweep_mod, "_submit_local", thread_pool)
    (tmp_path / "base.toml").write_text('name = "free"\n[camera]\nwidth = 640\nheight = 480\n')
    sweep_file = tmp_path / "sweep.toml"
    sweep_file.write_text('name = "free"\nbase = "base.toml"\nmethods = ["robust", "paper_plus"]\n'
                          '[overrides]\n"surface.scratches.count" = 300\n'
                          '[[axes]]\nfield = "workpiece.kind"\nvalues = ["plate", "none"]\n')
    out = tmp_path / "out"
    # --set on the base (a smaller camera than the base's), --limit: the first two trials, then the rest.
    args = ["-q", "sweep", str(sweep_file), "--out", str(out), "--workers", "1", "--worst", "0",
            "--set", "camera.width=160", "--set", "camera.height=120"]
    assert main(args + ["--limit", "2", "--no-report"]) == 0
    with ResultStore(out / "results.sqlite") as store:
        assert sorted(r["trial_id"] for r in store.rows()) == ["p0000-s0-paper_plus", "p0000-s0-robust"]
    assert main(args) == 0
    with ResultStore(out / "results.sqlite") as store:
        rows = store.rows()
    assert len(rows) == 4 and all(r["record"]["seam_free"] for r in rows)
    assert {(r["record"]["joint"], r["record"]["joint_type"]) for r in rows} == {("none", "none")}
    assert {r["record"]["scene_kind"] for r in rows} == {"plate (default)", "blank table"}
    for r in rows:
        # A seam-free trial runs no robot: no weld metrics, and found exactly when seams were reported.
        assert "cte_max_mm" not in r["metrics"] and "coverage" not in r["metrics"]
        assert r["found"] == (r["metrics"]["false_seams"] > 0)
    summary = json.loads((out / "false_seams.json").read_text())
    totals = {c["method"]: c for c in summary["counts"] if c["scene_kind"] == "all"}
    for method in ("robust", "paper_plus"):
        mine = [r for r in rows if r["method"] == method]
        assert totals[method]["scenes"] == 2
        assert totals[method]["false_seams"] == sum(r["metrics"]["false_seams"] for r in mine)
        assert totals[method]["false_seam_scenes"] == sum(r["found"] for r in mine)
    assert "False seams (seam-free scenes)" in (out / "report.md").read_text()
    # The same results in another order give the same bytes.
    again = write_false_seams(rows[::-1], tmp_path, source="free")
    assert again.read_bytes() == (out / "false_seams.json").read_bytes()


def test_a_seam_free_data_set_item_has_no_annotation_and_scores_as_no_seam(tmp_path):
    from bogie_sim.learned.score import score_split
    from bogie_sim.trials.dataset import build_dataset
    from bogie_sim.trials.sweep import SweepConfig

    sweep = SweepConfig(name="blank", base="x.toml", axes=[{"field": "workpiece.kind", "values": ["none"]}])
    build_dataset(sweep, _config("joint"), tmp_path, split_seed=0)
    record = json.loads(next((tmp_path / "items").glob("*.json")).read_text())
    assert record["seam"] is None and record["surface_z_mm"] == 0.0
    coco = json.loads((tmp_path / "annotations.json").read_text())
    assert len(coco["images"]) == 1 and coco["annotations"] == []
    result = score_split(tmp_path, "all", ["robust"])
    row = result["rows"][0]
    assert row["seam_free"] and row["success"] == (not row["found"]) and (row["false_seams"] > 0) == row["found"]
    assert result["summary"]["robust"]["seam_free_items"] == 1


def test_the_seam_free_sweeps_hold_every_finish_and_lamp_and_the_blank_table_on_their_own_seeds():
    from typing import get_args

    from bogie_sim.config import FinishType, LightingPreset
    from bogie_sim.resources import experiment_path
    from bogie_sim.trials.devset import dev_seeds, judging_seeds
    from bogie_sim.trials.sweep import expand, load_sweep

    judging = load_sweep(experiment_path("sweeps") / "seam_free.toml")
    development = load_sweep(experiment_path("dev_sweeps") / "seam_free_dev.toml")
    for (sweep, base), least in ((judging, 60), (development, 30)):
        trials = expand(sweep, base)
        assert len(trials) >= least and all(t.config.workpiece.kind != "joint" for t in trials)
        plates = [t.config for t in trials if t.config.workpiece.kind == "plate"]
        assert {c.surface.core.type for c in plates} == set(get_args(FinishType))
        assert any(t.config.workpiece.kind == "none" for t in trials)
        assert {t.config.lighting.preset for t in trials} == set(get_args(LightingPreset)) - {"custom"}
        # Strong dark scratches and dark markers, the gap's photometric twins, are in both.
        assert any(c.surface.scratches.count >= 200 and c.surface.scratches.brightness <= -0.2 for c in plates)
        assert any(c.surface.markers.count >= 1 and c.surface.markers.brightness <= -0.2 for c in plates)
    assert judging_seeds()["sweeps/seam_free.toml"].isdisjoint(dev_seeds())
    assert development[0].seed_start in dev_seeds()


@pytest.mark.parametrize("extra, needle", [
    (["--limit", "0"], "--limit 0: expected a whole number of at least 1"),
    (["--set", "camera.widht=1280"], "--set camera.widht=1280: field 'camera.widht': unknown key"),
])
def test_a_bad_limit_or_set_on_a_sweep_is_one_line_and_runs_nothing(tmp_path, capsys, extra, needle):
    from bogie_sim.cli.main import main
    from bogie_sim.resources import experiment_path

    out = tmp_path / "out"
    assert main(["compare", str(experiment_path("sweeps") / "seam_free.toml"), "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1 and not out.exists()
