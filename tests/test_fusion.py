"""pipeline.fusion on synthetic per-view polylines whose answer is known."""

import numpy as np
import pytest

from pipeline.fusion import PolylineFrame, ViewSeam, fuse_views

# The seam: a parabola y = c x^2 / 2 (c = 2 /m) over 300 mm, sampled at 0.5 mm.
X = np.arange(-150.0, 150.0 + 1e-9, 0.5)
SEAM = np.column_stack([X, 1e-3 * X**2])
ARC = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(SEAM, axis=0), axis=1))])
# What a view's detector is good to: 0.05 mm of noise (a fifth of a 0.26 mm pixel).
NOISE_MM = 0.05


def _coarse(error_mm: float = 1.0) -> np.ndarray:
    """A coarse path: every 10 mm of the seam, shifted sideways by ``error_mm`` (a wide view's detection)."""
    pts = SEAM[::20]
    tangent = np.gradient(pts, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    return pts + error_mm * np.column_stack([-tangent[:, 1], tangent[:, 0]])


def _view(lo, hi, view, rng, truncated=(True, True), shift_mm=0.0, reverse=False):
    inside = (ARC >= lo) & (ARC <= hi)
    pts = SEAM[inside] + rng.normal(0.0, NOISE_MM, (inside.sum(), 2)) + [0.0, shift_mm]
    gap = np.full(len(pts), 2.0)
    if reverse:
        pts, gap, truncated = pts[::-1], gap[::-1], truncated[::-1]
    return ViewSeam(pts, gap, truncated=truncated, view=view)


def _distance_to_seam(points):
    """Distance to the seam's polyline (0.5 mm chords: 0.03 um from the parabola)."""
    return np.abs(PolylineFrame(SEAM, extend_mm=10.0).to_arc(points)[1])


def test_overlapping_views_merge_into_one_monotonic_path_without_doubled_or_missing_stretch():
    rng = np.random.default_rng(0)
    views = [_view(0, 120, 0, rng, (False, True)), _view(80, 200, 1, rng, reverse=True),
             _view(160, ARC[-1], 2, rng, (True, False))]
    fused = fuse_views(views, _coarse(), step_mm=1.0, end_trim_mm=5.0)
    assert fused.kept == [0, 1, 2] and not fused.rejected and fused.holes_mm == []
    # One station per step along the coarse path: nothing doubled, nothing skipped.
    steps = np.diff(fused.arc_mm)
    assert np.all(steps > 0) and np.allclose(steps[:-1], 1.0)
    # The real ends stay (within a step of the seam's ends); every station was seen.
    assert np.linalg.norm(fused.points_mm[0] - SEAM[0]) < 1.5 and np.linalg.norm(fused.points_mm[-1] - SEAM[-1]) < 1.5
    assert fused.views_per_station.min() >= 1 and fused.views_per_station.max() == 2
    # Averaging noisy views: within 4 sigma of the noise of one view.
    assert _distance_to_seam(fused.points_mm).max() < 4 * NOISE_MM + 0.05
    # The 1 mm error of the coarse path does not leak in: the views' own positions are kept.
    assert abs(np.median(PolylineFrame(_coarse(), 100.0).to_arc(fused.points_mm)[1]) + 1.0) < 0.1


def test_a_wrong_view_is_rejected_and_its_stretch_covered_by_its_neighbours():
    rng = np.random.default_rng(1)
    views = [_view(0, 120, 0, rng, (False, True)), _view(80, 200, 1, rng),
             _view(60, 170, 5, rng, shift_mm=6.0),  # another edge of the plate, 6 mm off
             _view(160, ARC[-1], 2, rng, (True, False))]
    fused = fuse_views(views, _coarse(), outlier_mm=1.5)
    assert list(fused.rejected) == [5] and "disagrees" in fused.rejected[5]
    assert fused.holes_mm == []
    assert _distance_to_seam(fused.points_mm).max() < 4 * NOISE_MM + 0.05


def test_of_two_disagreeing_views_the_one_off_the_coarse_path_goes():
    rng = np.random.default_rng(2)
    views = [_view(0, 160, 0, rng, (False, True)), _view(120, ARC[-1], 1, rng, (True, False), shift_mm=4.0)]
    fused = fuse_views(views, _coarse(error_mm=0.5), outlier_mm=1.5)
    assert list(fused.rejected) == [1]
    # What is left is the first view, its cut end trimmed.
    assert fused.arc_mm[-1] < 160 - 4.0


def test_a_stretch_no_view_covers_is_reported_as_a_hole():
    rng = np.random.default_rng(3)
    views = [_view(0, 110, 0, rng, (False, True)), _view(170, ARC[-1], 1, rng, (True, False))]
    fused = fuse_views(views, _coarse(), end_trim_mm=5.0)
    (lo, hi), = fused.holes_mm
    # The hole runs from one view's trimmed end to the other's: 60 mm plus the two trims, to a step.
    assert fused.missing_mm == pytest.approx(70.0, abs=2.5)
    assert np.all(fused.views_per_station[(fused.arc_mm > lo) & (fused.arc_mm < hi)] == 0)


def test_interior_ends_are_trimmed_and_blended_without_a_step():
    # A view that loses the seam (behind the torch) ends inside the seam without touching the frame.
    rng = np.random.default_rng(4)
    views = [_view(0, 150, 0, rng, (False, False)), _view(100, ARC[-1], 1, rng, (False, False), shift_mm=0.8)]
    fused = fuse_views(views, _coarse(), end_trim_mm=5.0, blend_mm=10.0)
    assert not fused.rejected
    lo0, hi0 = fused.spans_mm[0]
    assert hi0 < 150 - 4.0  # the interior end of view 0 was trimmed; its real start was not
    offsets = PolylineFrame(_coarse(), 100.0).to_arc(fused.points_mm)[1]
    # The 0.8 mm between the views is handed over over the blend, never in one step.
    assert np.abs(np.diff(offsets)).max() < 0.8 / 10.0 * 1.0 * 2 + 4 * NOISE_MM


@pytest.mark.parametrize("kwargs, message", [({"step_mm": 0.0}, "step_mm"), ({"outlier_mm": -1.0}, "outlier_mm"),
                                             ({"end_trim_mm": np.nan}, "end_trim_mm")])
def test_bad_arguments_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        fuse_views([_view(0, 100, 0, np.random.default_rng(0))], _coarse(), **kwargs)


def test_no_view_to_fuse_is_an_error_that_says_why():
    with pytest.raises(ValueError, match="no view left to fuse"):
        fuse_views([ViewSeam(np.zeros((1, 2)), np.zeros(1), view=3)], _coarse())


def test_the_path_frame_round_trips_points_beyond_its_ends():
    frame = PolylineFrame(_coarse(0.0), extend_mm=50.0)
    points = np.array([[-170.0, 25.0], [0.0, 3.0], [160.0, 20.0]])
    s, d = frame.to_arc(points)
    assert s[0] < 0 and s[-1] > frame.length_mm
    np.testing.assert_allclose(frame.from_arc(s, d), points, atol=1e-9)
