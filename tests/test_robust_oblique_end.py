"""A seam carried on to where the plates' end face, seen obliquely, crosses its centre line.

Seen from an oblique camera (or with the plates cut at an angle), the plates'
end face is an edge that is not square to the seam in the image: each flank's
strip crosses it at its own place, the farther from the centre line the farther
apart. The seam ends where that edge crosses the centre line; the nearer
flank's step is short of it by the edge's slope times the strip's distance.
Two plates that end apart, each square to the seam, are no such edge: the seam
stops at the nearer end, never past either plate.
"""

import cv2
import numpy as np
import pytest

from pipeline.methods.robust import RobustParams, _reach_plate_ends

ROW = 120.0  # the seam's row
CROSSING = 220.0  # where the plates' end edge crosses the seam's centre line (column)
BAND_END = 214  # the dark band fades 6 px short of it (lit through the gap's open end)
SLOPE = np.tan(np.radians(30.0))  # the end edge's columns per row: 30 degrees off square


def _scene(plate_end, seed=0):
    """Two plates (130 above, 150 below) over a darker table, a 3 px gap along rows 119-121 up to
    BAND_END; ``plate_end(row)`` is the column where each row's plate ends. Blur 1 px, noise 2."""
    rng = np.random.default_rng(seed)
    img = np.full((240, 320), 70.0)
    for row in range(60, 180):
        img[row, 20:int(round(plate_end(row)))] = 130.0 if row < ROW else 150.0
    img[119:122, 40:BAND_END] = 20.0
    img = cv2.GaussianBlur(img, (0, 0), 1.0) + rng.normal(0.0, 2.0, img.shape)
    return img.astype(np.float32)


def _band():
    x = np.arange(60.0, BAND_END - 1.0, 1.0)
    return np.column_stack([x, np.full_like(x, ROW)]), np.full(len(x), 3.0)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_an_oblique_end_edge_is_reached_where_it_crosses_the_centre_line(sign):
    grey = _scene(lambda row: CROSSING + sign * SLOPE * (row - ROW))
    points, width = _band()
    reached, _, at_end, _ = _reach_plate_ends(grey, points, width, 2.0, RobustParams())
    assert at_end[1]
    # The edge is at CROSSING - 0.5 on the centre row (the last plate pixel is CROSSING - 1); the
    # steps are located to a pixel and the line through them fitted: within 1.5 px of it.
    assert reached[:, 0].max() == pytest.approx(CROSSING - 0.5, abs=1.5)
    # The nearer flank's step alone would stop short of it by the slope times about the strip's
    # distance from the centre line (3.5-15.5 px: 5 px): the crossing is the farther.
    assert reached[:, 0].max() > CROSSING - 0.5 - 0.5 * SLOPE * 9.5


def test_plates_ending_apart_stop_the_seam_at_the_nearer_end():
    # The upper plate ends 5 px short of CROSSING, the lower 5 px past it, each square to the seam:
    # no one edge, and the seam never runs past the upper plate's end.
    grey = _scene(lambda row: CROSSING - 5.0 if row < ROW else CROSSING + 5.0)
    points, width = _band()
    reached, _, _, _ = _reach_plate_ends(grey, points, width, 2.0, RobustParams())
    assert reached[:, 0].max() <= CROSSING - 5.0 - 0.5 + 1.0
