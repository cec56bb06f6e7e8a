"""A close-up's wide, deep gap with one soft edge: a wall's striations, not a shadow's penumbra.

Seen obliquely in a close-up, the far wall of a gap shows its cut face's drag lines, and the
edge of the dark floor on that side is as soft as several of the blur's widths. A shadow's
border beside a cut edge is soft too (the lamp's penumbra), and the edges' sharpness ratio
refuses it; but a hole many pixels wide whose floor is far below both plates is no shadow,
and is not held to that ratio (as it is not to its edges' roughness).
"""

import numpy as np
import cv2

import pipeline

WIDTH, HEIGHT = 640, 480


def _gap(width_px: float, soft_px: float, seed: int = 3) -> np.ndarray:
    """Two plates (150 and 110 grey) either side of a dark gap ``width_px`` wide across the image's
    middle (slightly tilted); its lower edge a ramp ``soft_px`` wide, its upper edge the blur's."""
    rng = np.random.default_rng(seed)
    v, u = np.mgrid[0:HEIGHT, 0:WIDTH].astype(float)
    # Signed distance across the seam (px): the seam runs at 3 degrees to the rows.
    a = np.radians(3.0)
    d = (v - HEIGHT / 2) * np.cos(a) - (u - WIDTH / 2) * np.sin(a)
    floor, upper, lower = 12.0, 150.0, 110.0
    top_edge = -0.5 * width_px
    bottom_edge = 0.5 * width_px
    img = np.where(d < top_edge, upper, floor)
    # The lower wall's face: from the floor up to the lower plate over soft_px, ending at the plate's edge.
    ramp = np.clip((d - (bottom_edge - soft_px)) / max(soft_px, 1e-6), 0.0, 1.0)
    img = np.where(d >= top_edge, floor + (lower - floor) * ramp, img)
    img = cv2.GaussianBlur(img.astype(np.float32), (0, 0), 1.0) + rng.normal(0.0, 2.0, img.shape)
    return np.repeat(np.clip(img, 0, 255).astype(np.uint8)[..., None], 3, axis=2)


def test_a_wide_deep_gap_with_one_soft_edge_is_found_at_its_middle():
    width_px = 30.0
    det = pipeline.detect(_gap(width_px, soft_px=8.0), method="robust")
    assert det.found, det.reason
    # The overview's pass holds the band to the ratio and refuses it: the test can fail.
    assert "as soft as the other" in det.diagnostics["close_up_pass"]["first_reason"]
    seam = det.seams[0]
    # The middle of the gap, between the upper plate's edge and the lower one's: the image's middle row
    # (3 degrees off the rows), to within the ramp's quarter.
    u = seam.points_px[:, 0]
    expected_v = HEIGHT / 2 + (u - WIDTH / 2) * np.tan(np.radians(3.0))
    assert np.max(np.abs(seam.points_px[:, 1] - expected_v)) <= 2.0 + 0.25 * 8.0
    assert seam.length_px >= 0.9 * WIDTH


def test_a_narrow_band_with_one_soft_edge_is_still_refused_as_a_shadow():
    # The same soft edge beside a band a few pixels wide (an overview's shadow beside a plate's
    # edge): the sharpness ratio still refuses it.
    det = pipeline.detect(_gap(12.0, soft_px=10.0), method="robust")
    assert not det.found, det.seams[0].info
    assert "as soft as the other" in det.reason, det.reason
