"""A gap ends where its plates end; a line drawn on a plate ends with the plate going on.

A seam's end in view is *seen* to be its plates' end where both flanks step there, each
out of its own texture. Where the flanks could be one surface (their levels within
``equal_level_asymmetry``), each end in view that is not seen weighs the seam's evidence
down by ``unseen_end_evidence``: a dark marker line on a plate looks like a narrow gap
between two plates of one finish along its length, but not at its ends. Flanks that
differ are two surfaces whatever the ends show (a tee's wall can end over a plate that
goes on, with no step to see).
"""

import numpy as np
import cv2
import pytest

import pipeline
from pipeline.methods.robust import RobustParams
from dev_scenes import dev_scenes_fixture

WIDTH, HEIGHT = 640, 480
ROW = 240  # the gap's (or line's) row
GAP_HALF = 2.0  # a 4 px gap: several times the blur, well above the noise
UNSEEN = RobustParams().unseen_end_evidence  # what each unseen end leaves of the evidence


def _textured(levels: np.ndarray, seed: int) -> np.ndarray:
    """``levels`` with blotchy texture (about 5 grey levels over ~6 px), a 1 px blur and noise."""
    rng = np.random.default_rng(seed)
    blotches = cv2.GaussianBlur(rng.normal(0.0, 1.0, levels.shape).astype(np.float32), (0, 0), 6.0)
    blotches *= 5.0 / max(float(blotches.std()), 1e-6)
    img = cv2.GaussianBlur(levels.astype(np.float32), (0, 0), 1.0) + blotches + rng.normal(0.0, 2.0, levels.shape)
    return np.repeat(np.clip(img, 0, 255).astype(np.uint8)[..., None], 3, axis=2)


def _scene(kind: str, seed: int = 11) -> np.ndarray:
    """A seam along row ``ROW`` on a 90-grey table.

    ``butt``: two plates (150 above, 175 below) from u = 120 to 520 with a dark gap between
    them; both ends are the plates' ends. ``marker``: one 160-grey plate from u = 60 to 580
    with a dark line drawn on it from u = 200 to 440. ``unequal``: the line drawn from
    u = 200 to 440 between two plates of 130 and 175 grey that both go on from u = 60 to 580.
    """
    v, u = np.mgrid[0:HEIGHT, 0:WIDTH].astype(float)
    img = np.full(u.shape, 90.0)
    above, below = (v >= ROW - 100) & (v < ROW), (v > ROW) & (v <= ROW + 100)
    if kind == "butt":
        span = (u >= 120) & (u <= 520)
        img[above & span], img[below & span] = 150.0, 175.0
        img[(np.abs(v - ROW) <= GAP_HALF) & span] = 25.0
    elif kind == "marker":
        img[(above | below | (v == ROW)) & (u >= 60) & (u <= 580)] = 160.0
        img[(np.abs(v - ROW) <= GAP_HALF) & (u >= 200) & (u <= 440)] = 25.0
    elif kind == "unequal":
        span = (u >= 60) & (u <= 580)
        img[above & span], img[below & span], img[(v == ROW) & span] = 130.0, 175.0, 150.0
        img[(np.abs(v - ROW) <= GAP_HALF) & (u >= 200) & (u <= 440)] = 25.0
    else:
        raise ValueError(kind)
    return _textured(img, seed)


def _seam(rgb, **params):
    det = pipeline.detect(rgb, method="robust", params=params or None)
    assert det.found, det.reason
    seam = det.seams[0]
    assert abs(float(np.median(seam.points_px[:, 1])) - ROW) <= 1.0  # the line meant, to a pixel
    return seam


def test_a_gap_between_two_plates_is_seen_to_end_where_they_end():
    seam = _seam(_scene("butt"))
    assert seam.truncated == (False, False)
    assert seam.info["plate_end_seen"] == [True, True]
    assert seam.info["evidence"]["ends"] == 1.0


def test_a_line_drawn_on_a_plate_is_weighed_down_at_both_ends():
    assert UNSEEN < 1.0  # ends are weighed by default
    rgb = _scene("marker")
    det = pipeline.detect(rgb, method="robust")
    weighed = pipeline.detect(rgb, method="robust", params={"unseen_end_evidence": 1.0})
    assert weighed.found, weighed.reason
    line = weighed.seams[0]
    # Neither end is a plate's end: the plate goes on past both, on both flanks.
    assert line.info["plate_end_seen"] == [False, False]
    assert line.info["evidence"]["ends"] == 1.0
    if det.found:
        assert det.seams[0].info["evidence"]["ends"] == pytest.approx(UNSEEN ** 2)
        assert det.seams[0].confidence == pytest.approx(UNSEEN ** 2 * line.confidence, rel=1e-6)
    else:
        # The same line's evidence, weighed down, fell below what a seam needs.
        assert "too little evidence" in det.reason and f"ends {UNSEEN ** 2:.2f}" in det.reason


def test_flanks_of_two_surfaces_are_not_weighed_by_their_ends():
    rgb = _scene("unequal")
    # The band alone (the step between the plates not followed on past it): neither of its ends
    # is seen (both plates go on), but the flanks differ by a quarter: two surfaces.
    band = _seam(rgb, follow_plate_step=False)
    assert band.info["level_asymmetry"] > 0.1
    assert band.info["plate_end_seen"] == [False, False]
    assert band.info["evidence"]["ends"] == 1.0
    # Held to be one surface up to that difference, the same ends weigh it down: the test can fail.
    alike = pipeline.detect(rgb, method="robust", params={"follow_plate_step": False, "equal_level_asymmetry": 0.5})
    if alike.found:
        assert alike.seams[0].info["evidence"]["ends"] == pytest.approx(UNSEEN ** 2)
    else:
        assert f"ends {UNSEEN ** 2:.2f}" in alike.reason
    # Followed on along the step between the plates, the seam reaches where both plates end: seen.
    seam = _seam(rgb)
    assert min(seam.info["carried_on_step_px"]) > 50
    assert seam.info["plate_end_seen"] == [True, True]


upsampled_butt = dev_scenes_fixture("p0000-s71000")


def test_a_plate_end_is_seen_in_a_frame_of_twice_the_pixels(upsampled_butt):
    # A development butt of one finish (its flanks within equal_level_asymmetry), both ends in
    # view where the plates end, upsampled 2x with noise added as a photograph's: its end faces
    # are blurred over twice the pixels, so their steps are read over a baseline and strips as
    # much wider (the image's measured blur). With a 2 px baseline and 12 px strips one end's
    # step sank into its texture there, and the seam was refused.
    from bogie_sim.learned.score import item_view

    out, records = upsampled_butt
    rgb, _, _ = item_view(out, records[0])
    big = cv2.resize(rgb, None, fx=2, fy=2, interpolation=cv2.INTER_CUBIC)
    big = np.clip(big + np.random.default_rng(0).normal(0.0, 3.0, big.shape), 0, 255).astype(np.uint8)
    for image in (rgb, big):
        det = pipeline.detect(image, method="robust")
        assert det.found, det.reason
        assert det.seams[0].info["plate_end_seen"] == [True, True]
        assert det.seams[0].info["evidence"]["ends"] == 1.0
