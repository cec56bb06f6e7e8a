"""`bogie-sim detect` on a folder, several files or a glob: one process, one NAME.json each, a summary."""

import json

import cv2
import pytest

from bogie_sim.bench.synthetic import make_scene
from bogie_sim.cli.main import main


@pytest.fixture()
def photos(tmp_path):
    folder = tmp_path / "photos"
    folder.mkdir()
    # Gaps of 1.5-2.5 mm (1.6-2.7 px): seams the default detector finds (test_pipeline_planner's scene).
    for name, seed in (("a", 13), ("b", 14)):
        scene = make_scene(width=640, height=480, profile="parabolic", yaw_deg=25.0, seed=seed, gap_min_mm=1.5,
                           gap_max_mm=2.5)
        cv2.imwrite(str(folder / f"{name}.png"), cv2.cvtColor(scene.rgb, cv2.COLOR_RGB2BGR))
    (folder / "notes.txt").write_text("not an image: a folder is searched for image files only")
    return folder


def test_a_folder_gives_one_result_per_image_and_a_summary(photos, tmp_path, capsys):
    assert main(["detect", str(photos), "--out", str(tmp_path / "seams")]) == 0
    summary = json.loads((tmp_path / "seams" / "summary.json").read_text())
    assert [r["image"] for r in summary["images"]] == [str(photos / "a.png"), str(photos / "b.png")]
    for name in ("a", "b"):
        result = json.loads((tmp_path / "seams" / f"{name}.json").read_text())
        assert result["found"] and result["image_size"] == [640, 480]
    assert "2 image(s): 2 with a seam" in capsys.readouterr().out


def test_an_unreadable_image_is_skipped_with_its_reason_and_exit_2(photos, tmp_path, capsys):
    (photos / "broken.png").write_bytes(b"not a png")
    assert main(["detect", str(photos / "*.png"), "--out", str(tmp_path / "seams")]) == 2
    summary = json.loads((tmp_path / "seams" / "summary.json").read_text())
    broken = [r for r in summary["images"] if r["image"].endswith("broken.png")]
    assert len(broken) == 1 and broken[0]["out"] is None and "broken.png" in broken[0]["error"]
    assert (tmp_path / "seams" / "a.json").is_file() and (tmp_path / "seams" / "b.json").is_file()
    assert "skipped: " in capsys.readouterr().err


@pytest.mark.parametrize("extra, message", [
    (["--truth", "truth.json"], "--truth goes with one image"),
    ([], "two images named 'a'"),
])
def test_batch_mistakes_are_one_line_and_exit_2(photos, tmp_path, capsys, extra, message):
    other = tmp_path / "other"
    other.mkdir()
    (other / "a.png").write_bytes((photos / "a.png").read_bytes())
    inputs = [str(photos / "a.png"), str(photos / "b.png")] if extra else [str(photos), str(other)]
    assert main(["detect", *inputs, "--out", str(tmp_path / "seams"), *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not (tmp_path / "seams").exists()


def test_worker_processes_give_each_image_the_result_of_one_process(photos, tmp_path):
    # Forked workers share the images; every OUT.json but its timings is the single process's, in input order.
    assert main(["detect", str(photos), "--out", str(tmp_path / "one"), "--workers", "1"]) == 0
    assert main(["detect", str(photos), "--out", str(tmp_path / "two"), "--workers", "2"]) == 0
    for name in ("a", "b", "summary"):
        one, two = (json.loads((tmp_path / run / f"{name}.json").read_text()) for run in ("one", "two"))
        one.pop("timings_ms", None), two.pop("timings_ms", None)
        if name == "summary":
            for record in one["images"] + two["images"]:
                record["out"] = record["out"].rsplit("/", 1)[-1]
        assert one == two, name
