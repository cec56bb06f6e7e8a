"""A line is reported as a seam only with the evidence of one: seam-like, deep, continuous and long.

``min_support`` (0.3, the least likeness a band is accepted with) is the least product of a
seam's evidence factors but the side face's. The scene is one of the seam-free development
sweep (``experiments/dev_sweeps/seam_free_dev.toml``, never a judging one): a single plate,
on which a short, barely seam-like line (likeness 0.33, along 57 % of the length a seam is
given full credit for) passes every check.
"""

import pipeline
from bogie_sim.bench.synthetic import make_scene
from bogie_sim.learned.score import score_item
from dev_scenes import dev_scenes_fixture

items = dev_scenes_fixture("p0027-s72000", sweep_path="experiments/dev_sweeps/seam_free_dev.toml")


def test_a_weak_line_on_a_seam_free_plate_is_no_seam(items):
    out, records = items
    record = records[0]
    kept = score_item(out, record, "robust", camera_given=True)
    assert kept["false_seams"] == 0 and "too little evidence" in kept["reason"], kept
    # Every seam that passes its checks reported: the line is a false seam.
    every = score_item(out, record, "robust", {"min_support": 0.0}, camera_given=True)
    assert every["false_seams"] >= 1, every
    support = 1.0
    for name, value in every["evidence"].items():
        support *= value if name != "not_a_face" else 1.0
    assert support < 0.3


def test_a_clear_gap_has_the_support_of_a_seam():
    scene = make_scene(view_mm=360.0, gap_min_mm=1.5, gap_max_mm=3.0)
    detection = pipeline.detect(scene.rgb, method="robust")
    assert detection.found, detection.reason
    evidence = detection.seams[0].info["evidence"]
    assert evidence["likeness"] * evidence["contrast"] * evidence["continuity"] * evidence["length"] >= 0.3
