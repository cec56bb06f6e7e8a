"""``paper`` is the published method; ``paper_plus`` adds this repository's steps, each behind a switch (issue 17).

The scenes are drawn here: a bright rectangular workpiece of two plates on a
darker table, the gap a dark band 5 px wide, 3 grey levels of noise and a
0.8 px blur. The gap's centre is known to a fraction of a pixel, so a
detected seam is held to a pixel.
"""

import numpy as np
import pytest

import pipeline
from pipeline.methods.paper_plus import ADDITIONS, PaperPlusParams
from pipeline.stages.background import side_line_intensities

X0, X1, Y0, Y1 = 120, 520, 100, 380  # the workpiece's outline, px

LINE_RULES = {"eq6", "eq6_below_t2", "no_run", "short_run", "duplicate", "dark_line_chord", "dark_line_gap",
              "dark_line_outer_edge", "dark_line_no_evidence", "convex_conflict"}


def _scene(curved=False, gap=True, seed=0, w=640, h=480):
    import cv2

    rng = np.random.default_rng(seed)
    img = np.full((h, w), 70.0)
    img[Y0:Y1, X0:X1] = 150.0
    u = np.arange(w, dtype=float)
    centre = 240.0 + (0.0012 * (u - 320.0) ** 2 - 20.0 if curved else 0.0 * u)
    if gap:
        band = np.abs(np.arange(h)[:, None] - centre[None, :]) <= 2.0
        inside = np.zeros((h, w), bool)
        inside[Y0:Y1, X0:X1] = True
        img[band & inside] = 60.0
    img = cv2.GaussianBlur(img + rng.normal(0.0, 3.0, img.shape), (0, 0), 0.8)
    rgb = np.repeat(np.clip(img, 0, 255).astype(np.uint8)[:, :, None], 3, axis=2)
    return rgb, np.column_stack([u[X0:X1], centre[X0:X1]])


def _same(a, b):
    return (a.found == b.found and len(a.seams) == len(b.seams)
            and all(np.array_equal(x.points_px, y.points_px) and np.array_equal(x.gap_width_px, y.gap_width_px)
                    for x, y in zip(a.seams, b.seams)))


def test_both_are_registered_and_every_addition_is_a_switch_on_by_default():
    assert {"paper", "paper_plus"} <= set(pipeline.available_methods())
    plus, published = PaperPlusParams(), PaperPlusParams.published()
    assert list(plus.switches()) == list(ADDITIONS)
    assert all(plus.switches().values()) and not any(published.switches().values())
    # The published set takes the paper's parameter values; paper_plus's own defaults differ only
    # where its search on the development scenes chose otherwise (experiments/dev/chosen.json).
    paper = pipeline.PaperParams().to_dict()
    assert {k: v for k, v in published.to_dict().items() if k in paper} == paper
    assert {k for k, v in plus.to_dict().items() if k in paper and v != paper[k]} == {"hough_beta"}
    with pytest.raises(ValueError, match="switches"):
        PaperPlusParams(recentre=1)


@pytest.mark.parametrize("curved, gap", [(False, True), (True, True), (False, False)])
def test_every_switch_off_is_the_published_method_exactly(curved, gap):
    rgb, _ = _scene(curved, gap)
    paper = pipeline.detect(rgb, "paper")
    plus = pipeline.detect(rgb, "paper_plus", PaperPlusParams.published())
    assert _same(paper, plus)
    assert [t["rule"] for t in paper.diagnostics["hough"]["lines"]] == \
        [t["rule"] for t in plus.diagnostics["hough"]["lines"]]


@pytest.mark.parametrize("curved", [False, True])
def test_paper_plus_finds_the_gap_to_a_pixel_and_nothing_on_a_seam_free_workpiece(curved):
    rgb, truth = _scene(curved)
    detection = pipeline.detect(rgb, "paper_plus")
    assert detection.found and len(detection.seams) == 1, detection.reason
    errors = pipeline.evaluate_seam(detection.seams[0].points_px, truth)
    assert errors["cte_max_px"] < 1.0 and errors["coverage"] > 0.95, errors
    empty = pipeline.detect(_scene(curved, gap=False)[0], "paper_plus")
    assert not empty.found and empty.reason


def test_the_published_method_takes_the_outline_for_seams_when_there_is_no_gap():
    # No acceptance test and no inset: the plates' outer edges are chains of
    # the skeleton, and the paper reports them. Within 3 px of the outline:
    # the Sobel ridge of a blurred step, half of it inside the region.
    detection = pipeline.detect(_scene(gap=False)[0], "paper")
    assert detection.found
    for seam in detection.seams:
        assert seam.info["rule"] == "skeleton_chain"
        u, v = seam.points_px[:, 0], seam.points_px[:, 1]
        to_outline = np.minimum(np.minimum(np.abs(u - X0), np.abs(u - X1)), np.minimum(np.abs(v - Y0), np.abs(v - Y1)))
        assert np.median(to_outline) < 3.0


@pytest.mark.parametrize("method", ["paper", "paper_plus"])
def test_the_record_names_the_rule_that_decided_each_line_and_each_chain(method):
    detection = pipeline.detect(_scene(curved=True)[0], method)
    lines = detection.diagnostics["hough"]["lines"]
    assert lines
    for line in lines:
        assert line["rule"] in LINE_RULES
        assert line["boundary"] == (line["rule"] in ("eq6", "dark_line_outer_edge"))
        assert line["boundary"] or line["reason"]
    candidates = detection.diagnostics["candidates"]
    assert candidates and all({"accepted", "rule", "reason"} <= set(c) for c in candidates)
    assert sum(c["accepted"] for c in candidates) == len(detection.seams)
    assert all(s.info["rule"] for s in detection.seams)


def test_the_single_virtual_line_reads_what_lies_at_the_offset_and_the_band_does_not():
    # A plate at 150 with a 2 px shadow stripe (60) exactly on the -8 px line:
    # eq. 4 as printed reads the stripe; the band of lines (8..32 px, 75th
    # percentile) reads the plate.
    image = np.full((200, 200), 150, np.uint8)
    image[:, 90:92] = 60
    points = np.column_stack([np.full(100, 99.0), np.arange(50, 150, dtype=float)])
    normal = np.array([1.0, 0.0])
    single = side_line_intensities(image, points, normal, 8.0, bands=False)
    band = side_line_intensities(image, points, normal, 8.0, bands=True)
    assert single[0] == pytest.approx(60 / 255) and single[1] == pytest.approx(150 / 255)
    assert band[0] == pytest.approx(150 / 255) and band[1] == pytest.approx(150 / 255)
