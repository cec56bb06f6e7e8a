"""A seam that the detector followed on past the plates' end, over the table, is cut where the plates end.

The scenes are two of the development sweep ``experiments/dev_sweeps/shop_train.toml``
(never a judging scene): butt joints on a brushed table whose grain runs on
in line with the gap beyond the plates' end, so the band the detector follows
carries on over the table (17 and 59 mm off the seam's end without the cut).
At 640x480 a pixel is 0.5-0.9 mm on these plates and the found seam lies
within 0.3 mm of the truth elsewhere: within 1 mm (the shop sweep's success
bound) everywhere means the end stops at the plates' end to a pixel or so.
"""

import cv2

import pipeline
from bogie_sim.config import load_experiment, with_overrides
from bogie_sim.learned.score import score_item
from bogie_sim.world import render, scene
from dev_scenes import dev_scenes_fixture


items = dev_scenes_fixture("p0006-s71000", "p0055-s71000")


def test_the_seam_stops_where_the_plates_end(items):
    out, records = items
    for record in records:
        cut = score_item(out, record, "robust")
        assert cut["found"], cut
        assert cut["cte_max_mm"] <= 1.0 and cut["coverage"] >= 0.95, (record["id"], cut)
        # Without the cut, the same seam runs on over the table: the test can fail.
        uncut = score_item(out, record, "robust", {"trim_past_plate_ends": False})
        assert uncut["found"] and uncut["cte_max_mm"] > 5.0, (record["id"], uncut)


def test_the_cut_is_reported_and_a_clean_seam_is_left_whole(items):
    out, records = items
    rgb = cv2.cvtColor(cv2.imread(str(out / records[0]["file_name"])), cv2.COLOR_BGR2RGB)
    trimmed = pipeline.detect(rgb, method="robust").seams[0].info["trimmed_px"]
    # One end ran on over the table (tens of px); the other ended at the plates.
    assert max(trimmed) > 10.0 and min(trimmed) == 0.0, trimmed
    # A seam whose band runs to the plates' ends on a plain table keeps its ends.
    config = with_overrides(load_experiment("experiments/examples/straight.toml"),
                            {"camera.width": 640, "camera.height": 480})
    with scene.build(config) as s:
        frame = render.capture(s, "fixed")
    detection = pipeline.detect(frame.rgb, method="robust")
    assert detection.found and detection.seams[0].info["trimmed_px"] == [0.0, 0.0]
