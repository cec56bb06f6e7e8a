"""A seam carried on to the plates' end where its band fades about a gap's depth short of it.

A gap narrow beside its depth is lit through its open end about as far along
as it is deep: the band stops that far short of the plates' end, farther than
the few gap widths the band's own end is looked beyond. With a camera the gap's
depth is known (the plates' thickness: the seam plane's height); out to
``end_reach_depths`` depths the plates' end is the first place where both
flanks step out of their own texture (each against how much it varies along
the band's last stretch), and one flank's step alone is that flank's texture.
"""

import cv2
import numpy as np
import pytest

from dev_scenes import dev_scenes_fixture
from pipeline.methods.robust import RobustParams, _reach_plate_ends

ROW = 120.0  # the seam's row
BAND_END = 200  # the dark band stops at this column ...
PLATES_END = 240  # ... the plates at this one: 40 px on, ten times the band's 3 px width and more


def _scene(seed=0):
    """Two plates (130 and 150 levels) over a darker table, a 3 px gap along rows 119-121 up to
    BAND_END, a grain streak crossing only the upper plate at column 215, and noise 2 levels."""
    rng = np.random.default_rng(seed)
    img = np.full((240, 320), 70.0)
    img[60:120, 20:PLATES_END] = 130.0
    img[120:180, 20:PLATES_END] = 150.0
    img[119:122, 40:BAND_END] = 20.0
    img[60:118, 214:217] += 25.0  # one flank's texture: a bright streak across the upper plate only
    img = cv2.GaussianBlur(img, (0, 0), 1.0) + rng.normal(0.0, 2.0, img.shape)
    return img.astype(np.float32)


def _band(grey):
    x = np.arange(60.0, BAND_END - 2.0, 1.0)
    return np.column_stack([x, np.full_like(x, ROW)]), np.full(len(x), 3.0)


def test_a_band_faded_a_gap_depth_short_reaches_the_plates_end():
    grey = _scene()
    points, width = _band(grey)
    p = RobustParams()
    # The band's own end: a few gap widths on (4 x 3 px + 4 px) finds nothing; the end stays.
    near, _, at_end, _ = _reach_plate_ends(grey, points, width, 2.0, p)
    assert near[:, 0].max() == pytest.approx(points[:, 0].max()) and at_end == [False, False]
    # Out to 60 px (a gap 30 px deep, twice): carried on to the plates' end, past the one-sided
    # streak at column 215 (within the step's 2 px difference of the face).
    far, _, at_end, _ = _reach_plate_ends(grey, points, width, 2.0, p, min_reach_px=(0.0, 60.0))
    assert far[:, 0].max() == pytest.approx(PLATES_END - 0.5, abs=2.0)
    assert at_end == [False, True]
    # Straight on along the band's line (it is straight).
    assert np.abs(far[:, 1] - ROW).max() < 1e-6


def test_a_step_of_one_flank_alone_is_not_the_plates_end():
    # The streak across the upper plate made as strong as the plates' end face (85 levels over
    # it): still one flank's step, not the plates' end; the seam goes on to where both step.
    grey = _scene()
    grey[60:118, 214:217] += 60.0
    points, width = _band(grey)
    far, _, at_end, _ = _reach_plate_ends(grey, points, width, 2.0, RobustParams(), min_reach_px=(0.0, 60.0))
    assert far[:, 0].max() == pytest.approx(PLATES_END - 0.5, abs=2.0) and at_end[1]
    # The same streak across both plates is a step of both: taken for the plates' end (a scratch
    # across the whole joint is not told from it; the seam stops there, never past the plates).
    grey[118:180, 214:217] += 85.0
    crossed, _, at_end, _ = _reach_plate_ends(grey, points, width, 2.0, RobustParams(), min_reach_px=(0.0, 60.0))
    assert crossed[:, 0].max() < 216.0 and at_end[1]


deep_butt = dev_scenes_fixture("p0146-s71000")


def test_a_thick_butt_joint_is_welded_to_its_ends(deep_butt):
    # A butt joint of the development sweep between 15 mm plates, its gap 0.6-2.7 mm: the band
    # fades about a plate's thickness short of one end (32 px at 0.52 mm a pixel). Scored in mm
    # as the shop sweep's rule scores a seam (1 mm, 95 %).
    from bogie_sim.learned.score import score_item

    out, (record,) = deep_butt
    short = score_item(out, record, "robust", {"end_reach_depths": 0.0})
    reached = score_item(out, record, "robust")
    assert short["found"] and short["coverage"] < 0.95, short
    assert reached["found"] and reached["coverage"] >= 0.95 and reached["cte_max_mm"] <= 1.0, reached
