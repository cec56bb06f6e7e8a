"""A seam has at least one straight, cut edge; two equally ragged borders are a streak, not a gap.

The likeness's roughness asymmetry compares a band's two edges: a shadow's
stepped border beside a cut edge. A line of scratches or a marker's stroke has
two borders that are *equally* ragged, which the asymmetry cannot see; the
straighter of the two is judged on its own, against the pixel grid's
quantisation (``1 / sqrt(12)`` px RMS).
"""

import cv2
import numpy as np
import pytest

import pipeline
from pipeline.methods.robust import RobustParams

SCALE = 4  # drawn this much finer and area-averaged: antialiased edges


def _band(ragged_px: float, seed: int = 0) -> np.ndarray:
    """A 3.2 px dark band (30 levels) on a 125-level plate, slightly slanted, noise 2 levels.

    ``ragged_px``: each image row's two borders move out or in together by a normal offset of
    this RMS (the band's centre stays straight, its width wanders as a streak's does).
    """
    rng = np.random.default_rng(seed)
    h, w = 240, 320
    y = np.arange(h * SCALE) / SCALE
    wander = np.repeat(rng.normal(0.0, ragged_px, h), SCALE)
    x = np.arange(w * SCALE)[None, :] / SCALE
    centre = 160.0 + 0.15 * y[:, None]
    inside = np.abs(x - centre) < 1.6 + wander[:, None]
    img = cv2.resize(np.where(inside, 30.0, 125.0), (w, h), interpolation=cv2.INTER_AREA)
    img = cv2.GaussianBlur(img, (0, 0), 0.7) + rng.normal(0.0, 2.0, (h, w))
    grey = np.clip(img, 0, 255).astype(np.uint8)
    return np.dstack([grey] * 3)


def test_a_straight_cut_gap_keeps_its_likeness():
    det = pipeline.detect(_band(0.0), method="robust")
    assert det.found
    features = det.seams[0].info["likeness_features"]
    # Sub-pixel edges of an antialiased straight edge: far below the quantisation RMS.
    assert features["straighter_edge_px"] < 0.25 * RobustParams().straight_edge_scale_px
    assert det.seams[0].info["likeness"] > 0.9


def test_a_band_with_two_ragged_borders_is_not_a_seam():
    ragged = _band(2.0)
    det = pipeline.detect(ragged, method="robust")
    assert not det.found
    assert "not seam-like" in det.reason
    # Only the straighter edge rejects it: with that feature off it passes every other check
    # (its two borders are alike, its centre is straight).
    off = pipeline.detect(ragged, method="robust", params=RobustParams(straight_edge_scale_px=0.0))
    assert off.found
    assert "straighter_edge_px" not in off.seams[0].info["likeness_features"]


def test_straight_edge_params_are_validated():
    with pytest.raises(ValueError, match="straight_edge_scale_px"):
        RobustParams(straight_edge_scale_px=-0.1)
