"""A seam found in two pieces across a break is one seam.

Where rust fills a stretch of a gap, or the gap closes below the blur for a while, the
band breaks and each stretch is found as a band of its own; only one seam is reported,
so without joining them the robot would weld one piece. Two bands continue one another
where one starts where the other, carried on along its end tangent, arrives.
"""

import numpy as np
import cv2
import pytest

import pipeline
from pipeline.stages.pieces import continuation, end_tangents

WIDTH, HEIGHT = 640, 480


def _broken_gap(break_px: float, seed: int = 4) -> np.ndarray:
    """A 5 px dark gap across the image at 4 degrees, filled with the plates' grey over ``break_px``
    in the middle (the plates both 140 grey: no step between them to follow across the break)."""
    rng = np.random.default_rng(seed)
    v, u = np.mgrid[0:HEIGHT, 0:WIDTH].astype(float)
    a = np.radians(4.0)
    d = (v - HEIGHT / 2) * np.cos(a) - (u - WIDTH / 2) * np.sin(a)
    s = (u - WIDTH / 2) * np.cos(a) + (v - HEIGHT / 2) * np.sin(a)
    img = np.full(d.shape, 140.0)
    gap = (np.abs(d) <= 2.5) & (np.abs(s) > 0.5 * break_px)
    img[gap] = 18.0
    img = cv2.GaussianBlur(img.astype(np.float32), (0, 0), 1.0) + rng.normal(0.0, 2.0, img.shape)
    return np.repeat(np.clip(img, 0, 255).astype(np.uint8)[..., None], 3, axis=2)


def test_two_pieces_of_a_broken_gap_are_reported_as_one_seam():
    rgb = _broken_gap(120.0)
    joined = pipeline.detect(rgb, method="robust")
    assert joined.found, joined.reason
    seam = joined.seams[0]
    assert seam.info.get("pieces") == 2
    assert seam.info["bridged_px"] == pytest.approx(120.0, abs=30.0)
    # Across the frame, on the gap's line (4 degrees through the middle) to a pixel.
    u, v = seam.points_px[:, 0], seam.points_px[:, 1]
    assert u.min() < 0.05 * WIDTH and u.max() > 0.95 * WIDTH
    assert np.max(np.abs(v - (HEIGHT / 2 + (u - WIDTH / 2) * np.tan(np.radians(4.0))))) <= 1.0
    # Unjoined, one piece is reported: the test can fail.
    alone = pipeline.detect(rgb, method="robust", params={"join_pieces": False})
    assert alone.found and alone.seams[0].length_px < 0.6 * seam.length_px


def test_a_band_that_turns_away_or_lies_beside_is_not_a_piece():
    t = np.linspace(0.0, 200.0, 101)
    a = np.column_stack([t, np.zeros_like(t)])
    ahead = np.column_stack([t + 260.0, np.zeros_like(t)])
    turned = np.column_stack([260.0 + t * np.cos(np.radians(40)), t * np.sin(np.radians(40))])
    beside = np.column_stack([t + 260.0, np.full_like(t, 30.0)])
    assert continuation(a, ahead, 200.0, 15.0, 20.0) == pytest.approx((60.0, False, False))
    assert continuation(a, ahead[::-1], 200.0, 15.0, 20.0) == pytest.approx((60.0, False, True))
    assert continuation(a, turned, 200.0, 15.0, 20.0) is None
    assert continuation(a, beside, 200.0, 15.0, 20.0) is None  # the chord 27 degrees off
    assert continuation(a, ahead, 50.0, 15.0, 20.0) is None  # a break longer than allowed
    out_start, out_end = end_tangents(a, 20.0)
    assert out_start == pytest.approx([-1.0, 0.0]) and out_end == pytest.approx([1.0, 0.0])


def test_a_band_along_another_is_joined_to_it_with_its_own_band_kept():
    from pipeline.methods.robust import _lies_along

    t = np.arange(0.0, 201.0)
    a = np.column_stack([t, np.zeros_like(t)])
    wa = np.full(len(a), 3.0)
    # b carried on along the step through a's stretch, 0.8 px off a's line, from -50 to 250.
    tb = np.arange(-50.0, 251.0)
    b = np.column_stack([tb, np.full_like(tb, 0.8)])
    points, width, first, last, added = _lies_along(a, wa, b, np.full(len(b), 3.0))
    # a's own points where both were located, b's beyond them, in order along the line.
    assert np.all(np.diff(points[:, 0]) > 0)
    inside = (points[:, 0] >= 0) & (points[:, 0] <= 200)
    assert np.all(points[inside, 1] == 0.0) and np.all(points[~inside, 1] == 0.8)
    # The union's ends are b's; about a third of b's points add to a: its 100 of 301 beyond a's
    # ends, less the 2 at each end within the tolerance of a's last point (2.5 px, 0.8 off).
    assert first == (1, 0) and last == (1, 1)
    assert added == pytest.approx(96 / 301)
    # Where a's start is the plates' end, found and seen, nothing of b is kept before it.
    points, _, first, last, added = _lies_along(a, wa, b, np.full(len(b), 3.0), closed=(True, False))
    assert points[:, 0].min() == 0.0 and points[:, 0].max() == 250.0
    assert first == (0, 0) and last == (1, 1) and added == pytest.approx(48 / 301)
    # The same band found twice adds nothing, and keeps a's ends.
    _, _, first, last, added = _lies_along(a, wa, a + [0.0, 0.5], wa)
    assert (first, last, added) == ((0, 0), (0, 1), 0.0)
    # A band beside it (10 px off: farther than half the band and a pixel) does not lie along it.
    assert _lies_along(a, wa, b + [0.0, 10.0], np.full(len(b), 3.0)) is None
