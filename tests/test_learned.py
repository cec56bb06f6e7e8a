"""The testbed as a data generator (`bogie-sim dataset`) and the learned detector (`--method learned`)."""

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

import pipeline
from bogie_sim.cli.main import main
from bogie_sim.learned.train import TrainRecipe, _sample, augment
from bogie_sim.resources import experiments_dir
from bogie_sim.trials.dataset import SPLITS, build_dataset, split_of
from bogie_sim.trials.sweep import load_sweep
from pipeline.methods import get_method, make_params
from pipeline.methods.learned import SHIPPED_WEIGHTS

FIXED = Path(__file__).parent / "data" / "learned"


def test_split_is_drawn_per_point_in_the_stated_fractions():
    splits = [split_of(i, 0) for i in range(1200)]
    assert [split_of(i, 0) for i in range(100, 200)] == splits[100:200]  # a point's split is its own
    for name, fraction in SPLITS:
        # Binomial: the standard deviation of the fraction is <= 0.0133 at n = 1200; about 4 of them.
        assert abs(splits.count(name) / 1200 - fraction) < 0.055
    assert [split_of(i, 1) for i in range(200)] != splits[:200]


def test_dataset_writes_images_masks_coco_and_resumes(tmp_path):
    base = experiments_dir() / "examples" / "parabolic.toml"
    sweep_file = tmp_path / "tiny.toml"
    sweep_file.write_text(f'name = "tiny"\nbase = "{base}"\nmode = "random"\nsamples = 1\nseed_start = 5\n'
                          '[overrides]\n"camera.width" = 160\n"camera.height" = 120\n'
                          '[[axes]]\nfield = "lighting.intensity"\nrange = [0.8, 1.2]\n')
    sweep, config = load_sweep(sweep_file)
    out = tmp_path / "ds"
    first = build_dataset(sweep, config, out, sweep_path="tiny.toml")
    assert first["rendered"] == 1 and first["total"] == 1
    coco = json.loads((out / "annotations.json").read_text())
    image, ann = coco["images"][0], coco["annotations"][0]
    assert coco["categories"][0]["name"] == "seam" and ann["image_id"] == image["id"]
    rgb = cv2.imread(str(out / image["file_name"]))
    gap = cv2.imread(str(out / image["gap_mask"]), cv2.IMREAD_GRAYSCALE)
    parts = cv2.imread(str(out / image["parts_mask"]), cv2.IMREAD_GRAYSCALE)
    assert rgb.shape == (120, 160, 3) and gap.shape == parts.shape == (120, 160)
    assert set(np.unique(gap)) <= {0, 255} and ((gap > 0) == (parts == 4)).all()
    # The labelled centre line runs along the gap mask: its in-view stations lie within a pixel
    # of a gap pixel (the gap is ~1 px wide here; projection and rasterisation each give 0.5 px).
    polyline = np.asarray(ann["polyline"])[np.asarray(ann["in_view"])]
    distance = cv2.distanceTransform((gap == 0).astype(np.uint8), cv2.DIST_L2, 5)
    near = distance[np.clip(np.rint(polyline[:, 1]).astype(int), 0, 119), np.clip(np.rint(polyline[:, 0]).astype(int), 0, 159)]
    assert np.mean(near <= 1.5) > 0.9
    assert len(ann["gap_width_px"]) == len(ann["gap_width_mm"]) == len(ann["polyline"])
    assert json.loads((out / image["camera"]).read_text())["width"] == 160
    assert (out / f"{image['split']}.txt").read_text().split() == [image["item"]]
    assert "lighting.intensity" in (out / "README.md").read_text()
    before = (out / "annotations.json").read_bytes()
    again = build_dataset(sweep, config, out, sweep_path="tiny.toml")
    assert again["rendered"] == 0 and again["skipped"] == 1
    assert (out / "annotations.json").read_bytes() == before
    # --split all scores every item whatever its split (a data set that judges a network trained on another).
    assert main(["dataset-score", str(out), "--split", "all", "--methods", "robust", "--out", str(tmp_path / "s.json")]) == 0
    scored = json.loads((tmp_path / "s.json").read_text())
    assert [row["id"] for row in scored["rows"]] == [image["item"]] and scored["split"] == "all"
    assert scored["camera_given"] is True
    # --no-camera: the detector is not given the camera (as on a photograph); the scoring still maps
    # any seam found through it.
    import pipeline

    planes = []
    real_detect = pipeline.detect

    def spy(rgb, method=None, params=None, plane=None, **kw):
        planes.append(plane)
        return real_detect(rgb, method=method, params=params, plane=plane, **kw)

    pipeline.detect = spy
    try:
        assert main(["dataset-score", str(out), "--split", "all", "--methods", "robust", "--no-camera",
                     "--out", str(tmp_path / "n.json")]) == 0
    finally:
        pipeline.detect = real_detect
    blind = json.loads((tmp_path / "n.json").read_text())
    assert planes == [None] and blind["camera_given"] is False
    assert [row["id"] for row in blind["rows"]] == [image["item"]]
    # --figure draws the failing items (here none or the one) to a PNG.
    figure = tmp_path / "failures.png"
    assert main(["dataset-score", str(out), "--split", "all", "--methods", "robust", "--figure", str(figure)]) == 0
    assert cv2.imread(str(figure)) is not None


def test_dataset_set_changes_every_scene_and_a_changed_set_does_not_resume_into_the_folder(tmp_path, capsys):
    base = experiments_dir() / "examples" / "parabolic.toml"
    sweep_file = tmp_path / "tiny.toml"
    sweep_file.write_text(f'name = "tiny"\nbase = "{base}"\nmode = "random"\nsamples = 1\nseed_start = 5\n'
                          '[overrides]\n"camera.width" = 160\n"camera.height" = 120\n'
                          '[[axes]]\nfield = "lighting.intensity"\nrange = [0.8, 1.2]\n')
    out = tmp_path / "ds"
    small = ["--set", "camera.width=200", "--set", "camera.height=150"]
    assert main(["dataset", str(sweep_file), "--out", str(out), *small]) == 0
    record = json.loads(next((out / "items").glob("*.json")).read_text())
    # --set is applied after the sweep's [overrides], to every scene, and the card says how it was made.
    assert (record["width"], record["height"]) == (200, 150)
    assert "--set camera.width=200 --set camera.height=150" in (out / "README.md").read_text()
    capsys.readouterr()
    # The same command goes on where it stopped; another configuration would mix two data sets.
    assert main(["dataset", str(sweep_file), "--out", str(out), *small]) == 0
    assert "skipped 1 already finished" in capsys.readouterr().out
    assert main(["dataset", str(sweep_file), "--out", str(out), "--set", "camera.width=240"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{record['id']}.json" in err and "new --out" in err
    assert json.loads((out / "items" / f"{record['id']}.json").read_text()) == record


def test_the_failures_figure_takes_wrong_seams_first_then_misses_of_its_method_only():
    from bogie_sim.reports.dataset_figure import pick_failures

    rows = [{"id": "ok", "method": "robust", "success": True, "found": True, "cte_max_mm": 0.2},
            {"id": "miss", "method": "robust", "success": False, "found": False, "cte_max_mm": float("nan")},
            {"id": "near", "method": "robust", "success": False, "found": True, "cte_max_mm": 1.4},
            {"id": "far", "method": "robust", "success": False, "found": True, "cte_max_mm": 60.0},
            {"id": "other", "method": "paper", "success": False, "found": True, "cte_max_mm": 90.0}]
    assert [r["id"] for r in pick_failures(rows, "robust", 8)] == ["far", "near", "miss"]
    assert [r["id"] for r in pick_failures(rows, "robust", 2)] == ["far", "near"]


def test_augmentations_are_seeded_and_change_the_photograph():
    rng = np.random.default_rng(0)
    rgb = (rng.random((60, 80, 3)) * 200 + 20).astype(np.uint8)
    recipe = TrainRecipe()
    a = augment(rgb, np.random.default_rng(3), recipe)
    assert a.shape == rgb.shape and a.dtype == np.uint8
    assert np.array_equal(a, augment(rgb, np.random.default_rng(3), recipe))
    assert not np.array_equal(a, rgb)
    gap = np.zeros((240, 320), np.float32)
    gap[:, 150:154] = 1.0
    x, t = _sample(("id", np.repeat(np.repeat(rgb, 4, 0), 4, 1)[:240, :320], gap), np.random.default_rng(1), recipe)
    assert x.shape == (3, recipe.crop_px, recipe.crop_px) and t.shape == (1, recipe.crop_px, recipe.crop_px)
    assert 0.0 <= t.min() and t.max() <= 1.0


def test_learned_parameters_are_checked():
    info = get_method("learned")
    with pytest.raises(ValueError, match="threshold"):
        make_params(info, {"threshold": 1.5})
    with pytest.raises(ValueError, match="weights"):
        make_params(info, {"weights": "/no/such/file.onnx"})


def _fixed_set():
    truth = json.loads((FIXED / "truth.json").read_text())
    for name, entry in truth["images"].items():
        rgb = cv2.cvtColor(cv2.imread(str(FIXED / name)), cv2.COLOR_BGR2RGB)
        yield name, rgb, entry


def test_shipped_weights_still_give_the_stated_accuracy():
    # The weights travel with the package (pyproject package-data) and are a few MB at most.
    assert SHIPPED_WEIGHTS.is_file() and SHIPPED_WEIGHTS.stat().st_size < 5_000_000
    truth = json.loads((FIXED / "truth.json").read_text())
    errors = []
    for name, rgb, entry in _fixed_set():
        detection = pipeline.detect(rgb, method="learned")
        if not entry["seam"]:
            assert not detection.found, f"{name}: a seam found on an image without one"
        elif detection.found:
            polyline = np.asarray(entry["polyline_px"])[np.asarray(entry["in_view"])]
            errors.append(pipeline.evaluate_seam(detection.seams[0].points_px, polyline)["cte_rmse_px"])
    # truth.json states what the shipped weights gave on this set when they were made
    # (bogie_sim.learned.fixed_set), and the margin on the error: ONNX Runtime builds differ
    # in their last bits, which moves a sub-pixel edge by hundredths of a pixel, not tenths.
    assert len(errors) >= truth["stated_found"]
    assert np.median(errors) <= truth["stated_median_cte_rmse_px"] + truth["margin_px"]


@pytest.mark.parametrize("argv, words", [
    (["train", "--data", "no_such_folder", "--out", "m"], "no annotations.json"),
    (["dataset-score", "no_such_folder"], "no test.txt"),
    (["dataset-score", str(FIXED), "--methods", "learned,nothing"], "'nothing': expected one of"),
])
def test_bad_input_is_one_line(argv, words, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err, err
    assert not (tmp_path / "m").exists()
