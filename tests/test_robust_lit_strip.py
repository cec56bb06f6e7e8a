"""A butt gap whose floor is lit along one wall: the seam is the middle of the gap, not of its dark part.

Light entering a gap at a slant lights a strip of its floor along one wall
(the paper's parabolic_2 test at its wide end): across the seam the image
steps from the plate to the lit strip, then to the dark floor, then up to the
other plate. The dark band alone is off the gap's centre by half the strip.
"""

import cv2
import numpy as np

import pipeline

W, H = 320, 240
TOP, BOTTOM = 116, 124  # the gap's rows [TOP, BOTTOM): 8 px, its centre at row 119.5
STRIP = 3  # rows of lit floor along the upper wall
LIT_UNTIL = 200  # columns [0, LIT_UNTIL) have the strip: a lit part of the gap runs along some of it


def _gap(strip_level: float, beyond: float | None = None, seed: int = 4) -> np.ndarray:
    image = np.full((H, W), 150.0)
    image[TOP:BOTTOM] = 10.0
    image[TOP:TOP + STRIP, :LIT_UNTIL] = strip_level
    if beyond is not None:  # the surface beyond the strip is not the plate the rest of the seam has
        image[TOP - 20:TOP, :LIT_UNTIL] = beyond
    rng = np.random.default_rng(seed)
    image = cv2.GaussianBlur(image, (0, 0), 0.8) + rng.normal(0.0, 2.0, image.shape)
    return np.repeat(np.clip(image, 0, 255).astype(np.uint8)[:, :, None], 3, axis=2)


def _rows_at(detection, columns) -> np.ndarray:
    assert detection.found, detection.reason
    points = detection.seams[0].points_px
    order = np.argsort(points[:, 0])
    return np.interp(columns, points[order, 0], points[order, 1])


def test_a_lit_strip_along_one_wall_is_part_of_the_gap():
    rgb = _gap(strip_level=100.0)
    lit = np.arange(30, LIT_UNTIL - 30, 10)
    centre = 0.5 * (TOP + BOTTOM) - 0.5  # pixel centres: the gap covers [TOP - 0.5, BOTTOM - 0.5]
    found = _rows_at(pipeline.detect(rgb, method="robust"), lit)
    # Within a third of a pixel of the gap's middle where its floor is lit ...
    assert np.abs(found - centre).max() < 0.35, found
    # ... where the dark band alone is the middle of the dark part, half the strip off.
    dark_only = _rows_at(pipeline.detect(rgb, method="robust", params={"lit_strip_share": 0.0}), lit)
    assert np.abs(dark_only - (centre + 0.5 * STRIP)).max() < 0.35, dark_only
    # And where the floor is dark, nothing moves.
    bare = np.arange(LIT_UNTIL + 30, W - 30, 10)
    assert np.abs(_rows_at(pipeline.detect(rgb, method="robust"), bare) - centre).max() < 0.35


def test_a_strip_whose_far_side_is_no_plate_of_the_seam_is_not_taken():
    # A strip at the plates' level with a surface far brighter than either plate beyond it (a
    # tee's wall face and its top seen from above beside the root): beyond the strip is no plate
    # the rest of the seam has, so the strip is no part of the gap and the band stays as it is.
    rgb = _gap(strip_level=150.0, beyond=230.0)
    lit = np.arange(30, LIT_UNTIL - 30, 10)
    centre = 0.5 * (TOP + BOTTOM) - 0.5
    found = _rows_at(pipeline.detect(rgb, method="robust"), lit)
    off = _rows_at(pipeline.detect(rgb, method="robust", params={"lit_strip_share": 0.0}), lit)
    assert np.abs(found - off).max() < 0.05, (found, off)
    # (With it taken the seam would be at the gap's middle.)
    assert np.abs(found - centre).min() > 0.35, found
