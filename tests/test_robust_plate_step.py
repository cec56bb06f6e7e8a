"""A seam whose dark band fades before its ends, carried on along the step between its plates.

Two plates of different finish or light meet along the seam; where the gap
closes the band fades, but the boundary between the plates' levels goes on to
where they end. Synthetic: two plates (150 and 80 grey levels over a table)
meet along a row, with a 3 px gap only along the middle 100 of their 240 px
(blur sigma 1 px, noise 2 levels). The step is followed within a pixel of the
band's line, and stops where a side's level steps over a profile's side window
(``2 side_px + 1`` samples, ``side_px`` = the band's width + 1): the plates' end
is placed to within that window's half. Where both plates are alike, nothing
tells their boundary and nothing is added.
"""

import cv2
import numpy as np
import pytest

import pipeline
from dev_scenes import dev_scenes_fixture

PLATES_X = (40, 280)  # columns the plates span: their ends at 39.5 and 279.5
SEAM_ROW = 120.0  # the gap is rows 119-121, centred on 120


def _scene(upper, lower, table, gap=(110, 210), seed=0):
    rng = np.random.default_rng(seed)
    img = np.full((240, 320), table, np.float64)
    img[40:120, PLATES_X[0]:PLATES_X[1]] = upper
    img[120:200, PLATES_X[0]:PLATES_X[1]] = lower
    img[119:122, gap[0]:gap[1]] = 10.0
    img = cv2.GaussianBlur(img, (0, 0), 1.0) + rng.normal(0.0, 2.0, img.shape)
    grey = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    return np.dstack([grey, grey, grey])


def _seam(rgb, follow, **params):
    detection = pipeline.detect(rgb, method="robust", params={"follow_plate_step": follow, **params})
    assert detection.found, detection.reason
    return detection.seams[0]


@pytest.mark.parametrize("table", [110.0, 200.0])
def test_a_faded_band_is_carried_on_to_the_plates_end(table):
    rgb = _scene(150.0, 80.0, table)
    band = _seam(rgb, follow=False)
    seam = _seam(rgb, follow=True)
    ends = (PLATES_X[0] - 0.5, PLATES_X[1] - 0.5)
    # Without it, the seam stops where the band does, 70 px short of either end.
    assert band.points_px[:, 0].min() > ends[0] + 50 and band.points_px[:, 0].max() < ends[1] - 50
    # The side window the stop is read over: the band's width + 1 either side of the line.
    window = 2 * (np.median(seam.gap_width_px) + 1.0) + 1.0
    assert seam.points_px[:, 0].min() == pytest.approx(ends[0], abs=0.5 * window)
    assert seam.points_px[:, 0].max() == pytest.approx(ends[1], abs=0.5 * window)
    # Held within a pixel of the plates' boundary, as the step is followed.
    assert np.abs(seam.points_px[:, 1] - SEAM_ROW).max() <= 1.0
    # Both plates end there (both sides step to the table): the seam's own ends.
    assert seam.info["at_plate_end"] == [True, True]
    assert min(seam.info["carried_on_step_px"]) > 50


def _brushed(gaps, seed=0):
    """Plates of 150 and 80 levels, both brushed across the seam (each column its own level, 5
    grey levels' spread), the gap dark only along ``gaps`` (column ranges, floor level)."""
    rng = np.random.default_rng(seed)
    img = np.full((240, 320), 110.0)
    img[40:120, PLATES_X[0]:PLATES_X[1]] = 150.0
    img[120:200, PLATES_X[0]:PLATES_X[1]] = 80.0
    img[40:200, PLATES_X[0]:PLATES_X[1]] += rng.normal(0.0, 5.0, PLATES_X[1] - PLATES_X[0])[None, :]
    for (a, b), floor in gaps:
        img[119:122, a:b] = floor
    img = cv2.GaussianBlur(img, (0, 0), 1.0) + rng.normal(0.0, 2.0, img.shape)
    grey = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    return np.dstack([grey, grey, grey])


def _reaches_both_plates_ends(seam):
    window = 2 * (np.median(seam.gap_width_px) + 1.0) + 1.0
    assert seam.points_px[:, 0].min() == pytest.approx(PLATES_X[0] - 0.5, abs=0.5 * window)
    assert seam.points_px[:, 0].max() == pytest.approx(PLATES_X[1] - 0.5, abs=0.5 * window)
    assert np.abs(seam.points_px[:, 1] - SEAM_ROW).max() <= 1.0
    assert seam.info["at_plate_end"] == [True, True]


def test_an_end_taken_for_the_plates_by_their_grain_alone_is_carried_on():
    # At the band's tips both flanks step out of the noise by chance (the grain), and the first
    # test takes that for the plates' end. Neither steps out of its own texture there (not seen),
    # so the end is carried on along the step between the plates all the same.
    seam = _seam(_brushed([((110, 210), 10.0)]), follow=True)
    _reaches_both_plates_ends(seam)
    assert min(seam.info["carried_on_step_px"]) > 50


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_two_pieces_carried_through_one_another_are_one_seam(seed):
    # The gap dark in two stretches: each piece is carried on along the step through the other's
    # stretch, so neither continues the other across a break. One lies along the other: joined,
    # each piece's own band kept, out to both plates' ends.
    seam = _seam(_brushed([((60, 130), 10.0), ((170, 260), 30.0)], seed), follow=True)
    _reaches_both_plates_ends(seam)
    assert seam.info["pieces"] == 2


def test_plates_alike_are_not_carried_on():
    rgb = _scene(110.0, 110.0, 150.0)
    # A band that ends in view at both ends with one level on both flanks, as a line drawn on a
    # plate does, is weighed down by those ends (tests/test_robust_plate_end_seen.py); here it is
    # the carrying that is checked, the ends not weighed.
    ends_off = {"unseen_end_evidence": 1.0}
    band, seam = _seam(rgb, follow=False, **ends_off), _seam(rgb, follow=True, **ends_off)
    assert seam.info["carried_on_step_px"] == [0.0, 0.0]
    assert np.array_equal(seam.points_px, band.points_px)


unequal_butts = dev_scenes_fixture("p0061-s71000", "p0132-s71000")


def test_a_closed_gap_between_unequal_plates_is_welded_to_its_ends(unequal_butts):
    # Two butt joints of the development sweep whose gap narrows to 0.8 and 0.6 mm (under two
    # pixels) between a ground plate and a rusty one: the band is lost there, the step between
    # the plates is not. Scored in mm as the shop sweep's rule scores a seam (1 mm, 95 %).
    from bogie_sim.learned.score import score_item

    out, records = unequal_butts
    for record in records:
        # The band alone, its ends not weighed: it ends in view where the plates go on, and these
        # plates' levels are within equal_level_asymmetry (tests/test_robust_plate_end_seen.py).
        # Not refined again with the fainter band either (faint_retry_depth_fraction), which on
        # p0132 reaches the plates' end along the faint band too.
        band = score_item(out, record, "robust", {"follow_plate_step": False, "unseen_end_evidence": 1.0,
                                                  "faint_retry_depth_fraction": 0.0})
        carried = score_item(out, record, "robust")
        assert band["found"] and band["coverage"] < 0.9, (record["id"], band)
        assert carried["found"] and carried["coverage"] >= 0.95 and carried["cte_max_mm"] <= 1.0, (record["id"], carried)
