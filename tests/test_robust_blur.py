"""A gap narrower than the blur: its floor's depth judged against what the blur lets through.

A slot w wide under a Gaussian blur sigma darkens its centre by
erf(w / (2 sqrt(2) sigma)) of its depth; an edge's step width (height over
steepest slope, what the edge locator measures) is sqrt(2 pi) sigma. The
first test checks that model on a blurred profile; the second, on two tee
scenes of the development sweep ``experiments/dev_sweeps/shop_train.toml``
whose 1-2 mm gaps are 2-3 px wide at 640x480, that the seam is found within
the shop sweep's 1 mm bound with the correction and refused as "not
seam-like" (its floor too shallow) without it.
"""

from math import erf, sqrt, pi

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter1d

from bogie_sim.learned.score import score_item
from dev_scenes import dev_scenes_fixture


@pytest.mark.parametrize("width, sigma", [(1.5, 1.0), (3.0, 1.2), (6.0, 1.0)])
def test_blurred_slot_depth_and_edge_width(width, sigma):
    step = 0.01
    x = np.arange(-30.0, 30.0, step)
    slot = np.where(np.abs(x) < width / 2, 0.0, 1.0)
    seen = gaussian_filter1d(slot, sigma / step, mode="nearest")
    assert 1.0 - seen[len(x) // 2] == pytest.approx(erf(width / (2 * sqrt(2) * sigma)), abs=2e-3)
    # A single edge's height over its steepest slope.
    edge = gaussian_filter1d(np.where(x < 0, 0.0, 1.0), sigma / step, mode="nearest")
    assert 1.0 / np.max(np.gradient(edge, step)) == pytest.approx(sqrt(2 * pi) * sigma, rel=1e-3)


narrow_tees = dev_scenes_fixture("p0009-s71000", "p0011-s71000")


def test_a_gap_narrower_than_the_blur_is_found(narrow_tees):
    out, records = narrow_tees
    for record in records:
        found = score_item(out, record, "robust")
        assert found["found"] and found["cte_max_mm"] <= 1.0 and found["coverage"] >= 0.9, (record["id"], found)
        # The row carries the seam's confidence, the product of its evidence.
        assert found["confidence"] == pytest.approx(float(np.prod(list(found["evidence"].values()))))
        # (The junction pass, which looks for a step where no band is a seam, is off: this is the band's rule.
        # The likeness's pixel tolerances are held fixed too: scaled by this frame's blur they let
        # one of the two through without the correction, and it is the correction that is checked.)
        off = {"junction_search": False, "blur_scaled_tolerances": False}
        assert score_item(out, record, "robust", off)["found"], record["id"]
        refused = score_item(out, record, "robust", {**off, "blur_corrected_contrast": False})
        assert not refused["found"] and "not seam-like" in refused["reason"], (record["id"], refused)
