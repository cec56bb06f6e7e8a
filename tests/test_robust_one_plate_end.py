"""Where one plate ends and the other goes on, the seam ends with the shorter plate.

A tee's core can end while its wall stands on along the table, and a butt's
two plates can differ in length. Past the shorter plate's end the dark line
the detector follows goes on (the longer plate's edge, a wall's foot on the
table), but the slot between the plates does not: only that plate's flank
steps, and the band's floor rises. ``end_one_flank_k`` cuts the seam there.
"""

import cv2
import numpy as np

import pipeline
from bogie_sim.learned.score import score_item
from dev_scenes import dev_scenes_fixture

BLUR_SIGMA_PX = 1.0


def _plates(short_end: int, long_end: int = 480, patch_from: int | None = None, seed: int = 3) -> np.ndarray:
    """Two plates along a horizontal gap from x = 60: the lower one ends at ``short_end``, the upper
    one at ``long_end``; past the lower one's end the upper one's edge is a crease on the table,
    dark (45) but no slot (the gap's floor is 30). ``patch_from``: the upper plate's level steps
    there for good (a rust patch's border), the gap going on."""
    img = np.full((480, 640), 100.0)  # the table
    img[120:240, 60:long_end] = 150.0
    img[240:244, 60:short_end] = 30.0
    img[244:360, 60:short_end] = 130.0
    img[240:244, short_end:long_end] = 45.0
    if patch_from is not None:
        img[120:240, patch_from:long_end] = 115.0
    img = cv2.GaussianBlur(img, (0, 0), BLUR_SIGMA_PX) + np.random.default_rng(seed).normal(0.0, 2.0, img.shape)
    return np.repeat(np.clip(img, 0, 255).astype(np.uint8)[:, :, None], 3, axis=2)


def _right_end(rgb: np.ndarray, **params) -> float:
    detection = pipeline.detect(rgb, method="robust", params=params)
    assert detection.found, detection.reason
    return float(detection.seams[0].points_px[:, 0].max())


def test_the_seam_ends_where_the_shorter_plate_ends():
    rgb = _plates(short_end=400)
    # Without the cut the line is followed on along the longer plate's edge ...
    assert _right_end(rgb, end_one_flank_k=0.0) > 460.0
    # ... with it the seam ends at the shorter plate's end, to within the blur's step width.
    assert abs(_right_end(rgb) - 400.0) < np.sqrt(2.0 * np.pi) * BLUR_SIGMA_PX


def test_one_flank_stepping_where_the_gap_goes_on_leaves_the_seam_whole():
    # A rust patch's border on one plate, the gap's floor going on: not an end.
    rgb = _plates(short_end=480, patch_from=440)
    assert _right_end(rgb) > 475.0


plates_of_unequal_length = dev_scenes_fixture("p0080-s71000")


def test_a_development_butt_whose_plates_differ_in_length_ends_with_the_shorter(plates_of_unequal_length):
    out, (record,) = plates_of_unequal_length
    cut = score_item(out, record, "robust")
    assert cut["found"] and cut["cte_max_mm"] <= 1.0 and cut["coverage"] >= 0.95, cut
    run_on = score_item(out, record, "robust", {"end_one_flank_k": 0.0})
    assert run_on["found"] and run_on["cte_max_mm"] > 5.0, run_on


def test_the_cut_holds_at_three_times_the_pixels():
    # The same plates at three times the pixels (a sharper camera, or a photograph resampled):
    # the windows across the cut grow with the image's blur, so the seam still ends at the
    # shorter plate's end, to within the blur's step width at that size.
    factor = 3
    small = _plates(short_end=400)
    rgb = cv2.resize(small, (small.shape[1] * factor, small.shape[0] * factor), interpolation=cv2.INTER_CUBIC)
    end = _right_end(rgb)
    assert abs(end - factor * 400.0) < factor * np.sqrt(2.0 * np.pi) * BLUR_SIGMA_PX, end
    assert _right_end(rgb, end_one_flank_k=0.0) > factor * 460.0


def test_the_windows_across_the_cut_grow_with_the_blur():
    # One flank steps and the floor rises over 36 samples near the seam's end (a blurred image's
    # end): across windows of 12 samples each change is a third of the step, across 36 (the blur
    # scale 3) all of it. Both flanks vary by 1 along the seam; the step is 12 of that.
    from pipeline.methods.robust import RobustParams, _one_plate_ends

    p = RobustParams()
    n, window, ramp = 400, 12, 36
    rng = np.random.default_rng(0)
    position = np.arange(n, dtype=float)
    step = 12.0 * np.clip((position - (n - 80)) / ramp, 0.0, 1.0)  # from n - 80 to n - 44
    levels = [100.0 + step + rng.normal(0.0, 1.0, n), 150.0 + rng.normal(0.0, 1.0, n)]
    offsets = np.arange(-10.0, 10.5, 0.5)
    floor = 30.0 + step + rng.normal(0.0, 1.0, n)
    profiles = np.tile(np.where(np.abs(offsets) < 4.0, 0.0, 1.0), (n, 1)) * 100.0 + floor[:, None]
    scales = [1.0, 1.0]
    inside = np.ones(n, bool)
    middle = slice(n // 4, n - n // 4)
    args = (profiles, offsets, 4.0, levels, scales, window)
    rest = (inside, middle, (0, n), (False, False), 1.0, p)
    assert _one_plate_ends(*args, 1.0, *rest) == (0, n)
    start, stop = _one_plate_ends(*args, ramp / window, *rest)
    assert start == 0 and n - 80 <= stop <= n - 44
