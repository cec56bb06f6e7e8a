"""The detector-time command: every image timed, grouped by size, median and worst per size."""

import numpy as np
import pytest

from bogie_sim.bench.detector_time import data_set_views, main, summarise, time_images
from dev_scenes import dev_scenes_fixture


def test_summary_groups_by_size_largest_first_with_median_and_worst():
    sizes = [(640, 480), (1280, 960), (640, 480), (640, 480)]
    rows = summarise(sizes, [30.0, 200.0, 10.0, 20.0])
    assert list(rows) == ["1280x960", "640x480"]
    assert rows["640x480"] == {"images": 3, "median_ms": 20.0, "max_ms": 30.0}
    assert rows["1280x960"]["images"] == 1 and rows["1280x960"]["max_ms"] == 200.0


def test_each_image_is_timed_and_an_unreadable_one_is_one_line(tmp_path, capsys):
    rng = np.random.default_rng(0)
    images = [rng.integers(90, 110, (96, 128, 3), dtype=np.uint8) for _ in range(2)]
    times = time_images(images, "robust", repeats=2)
    assert len(times) == 2 and all(0.0 < t < 60_000.0 for t in times)
    bad = tmp_path / "nope.png"
    bad.write_text("not an image")
    with pytest.raises(SystemExit) as exit_:
        main([str(bad)])
    assert exit_.value.code == 2
    assert "nope.png: not a readable image" in capsys.readouterr().err


one_scene = dev_scenes_fixture("p0000-s71000")


def test_a_data_set_is_timed_with_its_cameras(one_scene, tmp_path, capsys):
    folder, records = one_scene
    images, planes = data_set_views(folder)
    assert len(images) == len(planes) == 1
    assert images[0].shape[:2] == (records[0]["height"], records[0]["width"])
    # The plane is the item's seam plane: its height the seam's, in metres.
    assert planes[0].z_m == pytest.approx(np.mean(np.asarray(records[0]["seam"]["points_mm"], float)[:, 2]) * 1e-3)
    assert main(["--data", str(folder)]) == 0
    assert f"{records[0]['width']}x{records[0]['height']}: 1 images" in capsys.readouterr().out
    # A folder with no items, and images given with it too, are one-line errors.
    for argv in (["--data", str(tmp_path)], ["--data", str(folder), "x.png"]):
        with pytest.raises(SystemExit) as exit_:
            main(argv)
        assert exit_.value.code == 2
    assert "no items/*.json" in capsys.readouterr().err
