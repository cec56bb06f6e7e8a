"""A gap that opens smoothly along the seam is a gap; a band whose width wanders is not.

The plates' profiles do not match, so the gap's width changes along the seam:
quadratically with the position where a straight edge meets a parabola. The
width's spread is read about that trend (``_width_variation``), not about its
median width, which a gap opening from 1 to 16 px spreads by 0.4 of itself.
"""

import cv2
import numpy as np

import pipeline
from pipeline.methods.robust import RobustParams, _width_variation

W, H, ROW = 640, 480, 240.0
X0, X1 = 20, 620  # the plates' columns


def _opening_gap(seed=0):
    """Plates of 140 and 150 levels over a 70 table; the gap between them opens from 1 px at X0 to
    16 px at X1, quadratically; blur 1 px, noise 2 levels."""
    rng = np.random.default_rng(seed)
    img = np.full((H, W), 70.0)
    img[100:240, X0:X1] = 140.0
    img[240:380, X0:X1] = 150.0
    rows = np.arange(H)
    for x in range(X0, X1):
        w = 1.0 + 15.0 * ((x - X0) / (X1 - X0)) ** 2
        top = ROW - w / 2
        cover = np.clip(np.minimum(rows + 0.5, top + w) - np.maximum(rows - 0.5, top), 0.0, 1.0)
        img[:, x] = img[:, x] * (1.0 - cover) + 20.0 * cover
    img = cv2.GaussianBlur(img, (0, 0), 1.0) + rng.normal(0.0, 2.0, img.shape)
    grey = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    return np.dstack([grey, grey, grey])


def test_a_gap_opening_along_the_seam_is_found():
    detection = pipeline.detect(_opening_gap(), method="robust")
    assert detection.found, detection.reason
    seam = detection.seams[0]
    # On the gap's centre line, to a pixel, over most of the plates' length.
    assert np.abs(seam.points_px[:, 1] - ROW).max() <= 1.0
    assert seam.points_px[:, 0].max() - seam.points_px[:, 0].min() > 0.6 * (X1 - X0)
    # Its width about the trend is small, about the median it is not.
    assert seam.info["width_variation"] < 0.5 * RobustParams().max_width_variation


def test_the_spread_is_read_about_the_trend_and_never_above_the_median_one():
    t = np.arange(0.0, 400.0, 2.0)
    rng = np.random.default_rng(1)
    opening = 1.0 + 15.0 * (t / t[-1]) ** 2 + rng.normal(0.0, 0.2, len(t))
    med = float(np.median(opening))
    about_median = float(np.median(np.abs(opening - med))) / med
    assert about_median > RobustParams().max_width_variation  # the median says "varies"
    assert _width_variation(t, opening, med) < 0.1  # the trend does not
    # A width that wanders at random (a streak, a shadow's border) has no trend to explain it.
    wandering = rng.uniform(1.0, 12.0, len(t))
    med = float(np.median(wandering))
    assert _width_variation(t, wandering, med) > RobustParams().max_width_variation
    # A constant width keeps about its spread about the median: the trend explains none of its
    # noise, and is never taken where it is worse.
    constant = 4.0 + rng.normal(0.0, 0.3, len(t))
    med = float(np.median(constant))
    about_median = float(np.median(np.abs(constant - med))) / med
    assert 0.9 * about_median <= _width_variation(t, constant, med) <= about_median
