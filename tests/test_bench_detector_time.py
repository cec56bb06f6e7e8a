"""The detector-time command: every image timed, grouped by size, median and worst per size."""

import numpy as np
import pytest

from bogie_sim.bench.detector_time import main, summarise, time_images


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
