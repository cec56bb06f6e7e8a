"""The bogie-sim command's file contracts (docs/conventions.md, 'File contracts'), end to end on small renders."""

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

REPO = Path(__file__).resolve().parent.parent


def bogie_sim(*args, check=True):
    proc = subprocess.run([sys.executable, "-m", "bogie_sim.cli.main", *map(str, args)], cwd=REPO,
                          capture_output=True, text=True, timeout=600)
    if check and proc.returncode != 0:
        raise AssertionError(f"bogie-sim {args} exited {proc.returncode}: {proc.stderr[-3000:]}")
    return proc


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """The parabolic example at 640x480, with the hand-eye camera too."""
    folder = tmp_path_factory.mktemp("render")
    experiment = folder / "parabolic.toml"
    text = (REPO / "experiments" / "examples" / "parabolic.toml").read_text()
    experiment.write_text(text.replace("width = 1280", "width = 640").replace("height = 960", "height = 480")
                          + "\n[hand_eye]\nenabled = true\nwidth = 320\nheight = 240\n")
    bogie_sim("render", experiment, "--out", folder / "out")
    return folder / "out"


def test_render_writes_every_file_per_camera(rendered):
    for camera, size in (("fixed", (640, 480)), ("hand_eye", (320, 240))):
        folder = rendered / camera
        image = cv2.imread(str(folder / "image.png"))
        labels = cv2.imread(str(folder / "labels.png"), cv2.IMREAD_UNCHANGED)
        assert image.shape == (size[1], size[0], 3) and labels.shape == (size[1], size[0])
        assert set(np.unique(labels)) >= {1, 2, 3, 4}
        cam = json.loads((folder / "camera.json").read_text())
        assert {"width", "height", "K", "dist", "R", "t"} <= set(cam)
        truth = json.loads((folder / "truth.json").read_text())
        seam = truth["seams"][0]
        assert len(seam["points_mm"]) == len(seam["points_px"]) == len(seam["gap_width_mm"])
        assert "plate_table_michelson" in truth["contrast"]
        assert "seed = 2" in (folder / "config.toml").read_text()


def test_truth_points_px_are_the_projection_through_camera_json(rendered):
    from pipeline.camera import CameraModel

    camera = CameraModel.load(rendered / "fixed" / "camera.json")
    seam = json.loads((rendered / "fixed" / "truth.json").read_text())["seams"][0]
    projected = camera.project(np.asarray(seam["points_mm"]) / 1000.0)
    assert np.abs(projected - np.asarray(seam["points_px"])).max() < 1e-6


def test_detect_writes_out_json_and_vision_error(rendered, tmp_path):
    out = tmp_path / "out.json"
    proc = bogie_sim("detect", rendered / "fixed" / "image.png", "--camera", rendered / "fixed" / "camera.json",
                     "--truth", rendered / "fixed" / "truth.json", "--out", out, "--debug", tmp_path / "debug")
    result = json.loads(out.read_text())
    assert {"found", "image_size", "method", "seams", "timings_ms"} <= set(result)
    assert result["image_size"] == [640, 480] and result["method"] == "robust"  # the default
    stages = sorted(p.name for p in (tmp_path / "debug").glob("*.png"))
    assert stages[0] == "00_input.png" and stages[-1].endswith("_fit.png") and len(stages) >= 5, stages
    # The default detector finds this seam; its points in mm lie on the true seam within two
    # pixel footprints (it reaches a fraction of a pixel on these renders).
    assert result["found"], result.get("reason")
    seam = result["seams"][0]
    assert len(seam["points_mm"]) == len(seam["points_px"]) == len(seam["gap_width_px"])
    assert "vision error" in proc.stdout
    from bogie_sim.trials.metrics import cross_track_error
    from pipeline.camera import CameraModel

    truth = json.loads((rendered / "fixed" / "truth.json").read_text())
    camera = CameraModel.load(rendered / "fixed" / "camera.json")
    footprint_mm = camera.footprint_m(truth["surface_z_mm"] / 1000.0) * 1000.0
    truth_xy = np.asarray(truth["seams"][0]["points_mm"])[:, :2]
    detected_xy = np.asarray(seam["points_mm"], dtype=float)[:, :2]
    assert cross_track_error(detected_xy, truth_xy, extend_ends=False).max() < 2 * footprint_mm


def test_detect_on_steel_without_a_seam_says_so(tmp_path):
    experiment = tmp_path / "blank.toml"
    # The camera looks at a corner of the table, far from the workpiece.
    experiment.write_text("[camera]\nwidth = 640\nheight = 480\ntarget_mm = [420.0, 300.0]\n")
    bogie_sim("render", experiment, "--out", tmp_path / "blank")
    labels = cv2.imread(str(tmp_path / "blank" / "labels.png"), cv2.IMREAD_UNCHANGED)
    assert set(np.unique(labels)) == {1}, "the view must hold only table"
    # The default detector, and the published method as `--method` names it.
    for method in (None, "paper"):
        out = tmp_path / f"{method}.json"
        proc = bogie_sim("detect", tmp_path / "blank" / "image.png", "--out", out, *["--method", method] * bool(method))
        assert proc.returncode == 0
        result = json.loads(out.read_text())
        assert result["method"] == (method or "robust")
        assert result["found"] is False and result["seams"] == [], result.get("reason")


def test_two_processes_render_the_same_bytes(rendered, tmp_path):
    # Same config and seed, same bytes: a second process (its own hash seed, thread pool and GL
    # context) writes every file of the module's render again, byte for byte.
    bogie_sim("render", rendered.parent / "parabolic.toml", "--out", tmp_path / "again")
    files = sorted(p.relative_to(rendered) for p in rendered.rglob("*") if p.is_file())
    assert len(files) >= 8 and sorted(p.relative_to(tmp_path / "again") for p in (tmp_path / "again").rglob("*")
                                       if p.is_file()) == files
    differ = [str(f) for f in files if (rendered / f).read_bytes() != (tmp_path / "again" / f).read_bytes()]
    assert not differ, differ


@pytest.mark.parametrize("content", [b"", b"not an image at all"])
def test_detect_unreadable_image_exit_2_one_line(tmp_path, content):
    image = tmp_path / "broken.png"
    image.write_bytes(content)
    proc = bogie_sim("detect", image, "--out", tmp_path / "out.json", check=False)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and str(image) in lines[0] and "Traceback" not in proc.stderr
    assert not (tmp_path / "out.json").exists()


def test_detect_bad_camera_file_exit_2_names_field(rendered, tmp_path):
    camera = tmp_path / "camera.json"
    data = json.loads((rendered / "fixed" / "camera.json").read_text())
    data["K"] = [[1, 0], [0, 1]]
    camera.write_text(json.dumps(data))
    proc = bogie_sim("detect", rendered / "fixed" / "image.png", "--camera", camera, "--out", tmp_path / "o.json",
                     check=False)
    assert proc.returncode == 2 and "'K'" in proc.stderr and str(camera) in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
