"""A gap runs between its plates to where they end; a line drawn on a plate ends on it.

Where two bands pass every check, the one whose ends are explained (each cut
by the frame, or where both flanks step: the plates' end faces) is ranked
above one that ends in view with both flanks going on unchanged
(``unexplained_end_weight`` per such end).
"""

import cv2
import numpy as np

import pipeline
from pipeline.methods.robust import RobustParams

SCALE = 4  # drawn this much finer and area-averaged: antialiased edges
GAP_X, STROKE_X = 100.0, 220.0


def _scene(seed: int = 0) -> np.ndarray:
    """Plates (140) over rows 50-190 of columns 40-280 on a table (90); a 3 px gap (floor 60)
    at GAP_X along rows 56-184 (the plates' height but for its lit ends), and a deeper stroke
    (floor 10) at STROKE_X ending 20 px inside the plates at both ends. Blur 0.7 px, noise 2."""
    rng = np.random.default_rng(seed)
    h, w = 240, 320
    y = (np.arange(h * SCALE)[:, None] + 0.5) / SCALE
    x = (np.arange(w * SCALE)[None, :] + 0.5) / SCALE
    img = np.full((h * SCALE, w * SCALE), 90.0)
    plates = (y >= 50) & (y < 190) & (x >= 40) & (x < 280)
    img[plates] = 140.0
    # The gap's floor is lit through its open ends: its band stops a few px short of the plates'.
    img[(y >= 56) & (y < 184) & (np.abs(x - GAP_X) < 1.5)] = 60.0
    img[(y >= 70) & (y < 170) & (np.abs(x - STROKE_X) < 1.5)] = 10.0
    img = cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)
    img = cv2.GaussianBlur(img, (0, 0), 0.7) + rng.normal(0.0, 2.0, (h, w))
    return np.dstack([np.clip(img, 0, 255).astype(np.uint8)] * 3)


def _column(det) -> float:
    assert det.found, det.reason
    return float(np.median(det.seams[0].points_px[:, 0]))


def test_the_band_between_plate_ends_outranks_a_deeper_line_ending_on_the_plate():
    rgb = _scene()
    det = pipeline.detect(rgb, method="robust")
    assert abs(_column(det) - GAP_X) < 1.0
    assert det.seams[0].info["ends_explained"] == 2
    # With the ends not weighed, the deeper stroke scores higher (depth x length) and wins:
    # the ends are what ranks the gap first.
    # (The stroke's evidence is not weighed by its unseen ends either: the rank is checked here.)
    unweighed = pipeline.detect(rgb, method="robust", params=RobustParams(unexplained_end_weight=1.0,
                                                                          unseen_end_evidence=1.0))
    assert abs(_column(unweighed) - STROKE_X) < 1.0
    assert unweighed.seams[0].info["ends_explained"] == 0
