"""Every C kernel of pipeline/_native.c against the code it replaces.

The references are the numba kernels as they were (tests/kernels_reference.py,
verbatim), scikit-image's ``skeletonize`` and SciPy's ``solveh_banded``. Integer
and boolean results must be equal; float64 ones agree to 1e-12 relative (the C
code does the same operations in the same order, so in practice they are
equal). The valley filter's bar test was numba ``fastmath``: LLVM may
reassociate the float32 sum of the mixed second difference, one rounding of
half a float32 ulp of the grey levels, which turns the Hessian's eigenvector by
up to that over its eigenvalue gap ``2 root`` (measured: at most 0.50 of it on
15 textures and scales; 6e-5 where the Hessian is nearly isotropic). So the C
bar test is checked twice: bit for bit against the same Python source compiled
without fastmath (the arithmetic is the same), and against the fastmath
original with the bar depth and scale equal and the unit normals within
``ulp / (2 root)`` (a margin of 2) plus the float32 cast.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import scipy.linalg
from skimage.morphology import skeletonize as skimage_skeletonize

import kernels_reference as ref
from pipeline._native import (bfs, grey_paper, locate, median, skeletonize, solveh_banded_upper, spline_assemble,
                              spline_evaluate, thin, valley_scale, vote)

_valley_scale_exact = None


def _plain_valley_scale():
    """The reference's bar test compiled without fastmath (compiled once, on first use)."""
    global _valley_scale_exact
    if _valley_scale_exact is None:
        import numba

        _valley_scale_exact = numba.njit(nogil=True, error_model="numpy")(ref._valley_scale.py_func)
    return _valley_scale_exact


def _smoothed(rng, shape, sigma):
    noise = rng.normal(0.0, 40.0, shape).astype(np.float32) + 128.0
    k = 2 * int(np.ceil(3.0 * sigma)) + 1
    return cv2.GaussianBlur(noise, (k, k), float(sigma), borderType=cv2.BORDER_REFLECT)


def _normal_tolerance(g):
    """Per pixel: how far fastmath's rounding of the mixed difference can turn the normal (see the docstring)."""
    g64 = g.astype(np.float64)
    c = g64[1:-1, 1:-1]
    dxx = g64[1:-1, 2:] - 2.0 * c + g64[1:-1, :-2]
    dyy = g64[2:, 1:-1] - 2.0 * c + g64[:-2, 1:-1]
    dxy = 0.25 * (g64[2:, 2:] - g64[2:, :-2] - g64[:-2, 2:] + g64[:-2, :-2])
    root = np.sqrt((0.5 * (dxx - dyy)) ** 2 + dxy * dxy)
    ulp = float(np.spacing(np.float32(np.abs(g).max()))) if g.size else 0.0
    with np.errstate(divide="ignore"):
        turn = np.pad(ulp / (2.0 * root), 1, constant_values=0.0) if g.size else np.zeros(g.shape)
    return 2.0 * turn + 2.0 ** -23


def _valley_both(g, sigma, side, state=None):
    """The C and the numba bar test on ``g`` from the same starting maps (zeros unless ``state``)."""
    shape = g.shape
    start = state if state is not None else [np.zeros(shape, np.float32) for _ in range(4)]
    c, r, exact = ([a.copy() for a in start] for _ in range(3))
    valley_scale(g, float(np.float32(sigma)), float(np.float32(side)), *c)
    ref._valley_scale(g, np.float32(sigma), np.float32(side), *r)
    _plain_valley_scale()(g, np.float32(sigma), np.float32(side), *exact)
    for got, want in zip(c, exact):
        np.testing.assert_array_equal(got, want)
    return c, r


def _assert_valley_equal(c, r, tolerance):
    response_c, nx_c, ny_c, scale_c = c
    response_r, nx_r, ny_r, scale_r = r
    # The bar depth and the scale are differences / copies of float32 samples: exact when the same
    # side pixels were read, which normals this close do not change on these images.
    np.testing.assert_array_equal(response_c, response_r)
    np.testing.assert_array_equal(scale_c, scale_r)
    assert (np.abs(nx_c - nx_r) <= tolerance).all() and (np.abs(ny_c - ny_r) <= tolerance).all()


def test_valley_scale_matches_numba_on_texture_bars_and_degenerate_images():
    rng = np.random.default_rng(1)
    g = _smoothed(rng, (90, 110), 1.5)
    c, r = _valley_both(g, 1.5, 3.75)
    assert (c[0] > 0).sum() > 500  # texture has valleys: the comparison is not of empty maps
    tolerance = _normal_tolerance(g)
    _assert_valley_equal(c, r, tolerance)
    # A second, coarser scale over the first one's maps: only a deeper bar replaces a pixel.
    g2 = _smoothed(np.random.default_rng(1), (90, 110), 2.2)
    c2, r2 = _valley_both(g2, 2.2, 5.5, state=c)
    _assert_valley_equal(c2, r2, np.maximum(tolerance, _normal_tolerance(g2)))
    assert (c2[3] == np.float32(2.2)).any() and (c2[3] == np.float32(1.5)).any()
    # A dark bar on a flat image, exact integers: the second differences vanish off the bar.
    bar = np.full((40, 50), 200.0, np.float32)
    bar[:, 24:27] = 60.0
    bar = cv2.GaussianBlur(bar, (7, 7), 1.0)
    c, r = _valley_both(bar, 1.0, 2.5)
    assert c[0][20, 25] > 50  # the 140-deep bar, 3 px wide, blurred (sigma 1 px)
    _assert_valley_equal(c, r, _normal_tolerance(bar))
    # Flat, smaller than the border margin, a single pixel, empty: no response, no reads outside.
    for image in (np.full((30, 30), 7.0, np.float32), g[:7, :9].copy(), np.ones((1, 1), np.float32),
                  np.zeros((0, 5), np.float32)):
        c, r = _valley_both(image, 1.0, 2.5)
        _assert_valley_equal(c, r, _normal_tolerance(image))
        assert not c[0].any()


def test_thin_matches_numba_at_borders_and_inside():
    rng = np.random.default_rng(2)
    h, w = 60, 70
    response = np.where(rng.random((h, w)) < 0.4, rng.random((h, w)) * 50.0, 0.0).astype(np.float32)
    angle = rng.uniform(0.0, 2.0 * np.pi, (h, w))
    nx, ny = np.cos(angle).astype(np.float32), np.sin(angle).astype(np.float32)
    # Normals that step outside the image at its border (the interpolation clamps).
    nx[1, :], ny[:, 1] = -1.0, -1.0
    nx[-2, :], ny[:, -2] = 1.0, 1.0
    for shape in ((h, w), (3, 3), (2, 9), (1, 1), (0, 0)):
        sub = tuple(slice(0, s) for s in shape)
        args = [np.ascontiguousarray(a[sub]) for a in (response, nx, ny)]
        out_c, out_r = np.zeros(shape, np.float32), np.zeros(shape, np.float32)
        thin(*args, out_c)
        ref._thin(*args, out_r)
        np.testing.assert_array_equal(out_c, out_r)
    assert (out_c == 0).all() and 0 < (response[1:-1, 1:-1] > 0).sum()


def _gap_profiles(rng, n, k=41, step=0.5):
    """Profiles across gaps of random width, depth, position, blur and noise, plus degenerate ones."""
    offsets = (np.arange(k) - k // 2) * step
    profiles = []
    for _ in range(n):
        centre, width = rng.uniform(-2.0, 2.0), rng.uniform(1.0, 6.0)
        plate_l, plate_r, floor = rng.uniform(120, 220), rng.uniform(120, 220), rng.uniform(0, 60)
        inside = np.abs(offsets - centre) < width / 2
        p = np.where(offsets < centre, plate_l, plate_r)
        p = np.where(inside, floor, p)
        p = cv2.GaussianBlur(p.reshape(1, -1), (0, 0), sigmaX=rng.uniform(0.5, 2.5)).ravel()
        profiles.append(p + rng.normal(0.0, rng.uniform(0.0, 6.0), k))
    profiles.append(np.full(k, 100.0))  # flat: no edges
    profiles.append(np.where(offsets < 0, 200.0, 50.0))  # a step: one edge only
    profiles.append(np.where(offsets < 0, 50.0, 200.0))
    profiles.append(np.linspace(0.0, 255.0, k))  # a ramp
    v = np.abs(offsets) * 10.0  # a V reaching the window's ends
    profiles.append(v)
    wide = np.full(k, 180.0)
    wide[3:-3] = 10.0  # a floor wider than the plate windows leave room for
    profiles.append(wide)
    return offsets, np.ascontiguousarray(profiles)


@pytest.mark.parametrize("k, step", [(41, 0.5), (21, 1.0), (5, 1.0)])
def test_locate_matches_numba_on_gaps_steps_flats_and_short_profiles(k, step):
    rng = np.random.default_rng(3 + k)
    offsets, profiles = _gap_profiles(rng, 300, k, step)
    for args in ((4.0, 5.0, 4.0), (1.0, 2.0, 1.0), (20.0, 0.5, 8.0)):
        out_c = np.full((len(profiles), 7), np.nan)
        out_r = out_c.copy()
        locate(offsets, profiles, *args, out_c)
        ref._locate(offsets, profiles, *args, out_r)
        np.testing.assert_allclose(out_c, out_r, rtol=1e-12, atol=0.0, equal_nan=True)
        # The floor's plateau taken within a quarter of the depth (a close-up's second look).
        wide_c, wide_r = np.full_like(out_c, np.nan), np.full_like(out_r, np.nan)
        locate(offsets, profiles, *args, wide_c, 0.25)
        ref._locate(offsets, profiles, *args, wide_r, 0.25)
        np.testing.assert_allclose(wide_c, wide_r, rtol=1e-12, atol=0.0, equal_nan=True)
    if k == 41:
        assert np.isfinite(out_c[:, 0]).sum() > 100  # most gaps are found: the comparison covers real edges
    empty = np.zeros((0, k))
    locate(offsets, empty, 4.0, 5.0, 4.0, np.zeros((0, 7)))


def test_median_is_numpys_for_even_odd_and_empty_counts():
    rng = np.random.default_rng(4)
    for n in (1, 2, 3, 4, 7, 8, 31):
        values = rng.normal(size=n)
        values[: n // 2] = values[0]  # ties
        assert median(values) == np.median(values) == ref._median(values)
    assert np.isnan(median(np.zeros(0))) and np.isnan(ref._median(np.zeros(0)))
    # float32 (ridge levels, scales): NumPy's float32 median, the middle pair summed in float32.
    for n in (1, 2, 3, 4, 8, 1001, 50000):
        values = (rng.gamma(2.0, 5.0, n) * 7.1).astype(np.float32)
        values[: n // 3] = values[-1]  # ties
        assert median(values) == float(np.median(values))
    assert np.isnan(median(np.array([1.0, np.nan], np.float32))) and np.isnan(median(np.zeros(0, np.float32)))


def _vote_both(us, vs, weights, bins, spread, n_theta, n_rho, rho_min, rho_step):
    thetas = np.deg2rad(np.arange(n_theta) * 180.0 / n_theta)
    cos_t, sin_t = np.cos(thetas), np.sin(thetas)
    acc_c, acc_r = np.zeros((n_theta, n_rho)), np.zeros((n_theta, n_rho))
    vote(us, vs, weights, bins, spread, cos_t, sin_t, rho_min, rho_step, n_rho, acc_c)
    ref._vote(us, vs, weights, bins, spread, cos_t, sin_t, rho_min, rho_step, n_rho, acc_r)
    return acc_c, acc_r


def test_vote_matches_numba_with_theta_wrapping_both_ways():
    rng = np.random.default_rng(5)
    n = 2000
    us, vs = rng.uniform(0, 320, n), rng.uniform(0, 240, n)
    weights = rng.uniform(0.0, 3.0, n)
    # A third of the bins at either end of the half turn, where the spread wraps with rho mirrored.
    bins = rng.choice(np.r_[0:3, 177:180, 0:180], n).astype(np.int64)
    rho_min = -float(np.hypot(240, 320))
    for spread in (0, 2, 5, 180):
        acc_c, acc_r = _vote_both(us, vs, weights, bins, spread, 180, 802, rho_min, 1.0)
        np.testing.assert_allclose(acc_c, acc_r, rtol=1e-12, atol=0.0)
    assert acc_c[0].sum() > 0 and acc_c[179].sum() > 0
    # A rho range that misses some votes (they are dropped, not wrapped) and no pixel at all.
    np.testing.assert_allclose(*_vote_both(us, vs, weights, bins, 2, 180, 50, 0.0, 2.0), rtol=1e-12, atol=0.0)
    empty = np.zeros(0)
    acc_c, acc_r = _vote_both(empty, empty, empty, np.zeros(0, np.int64), 2, 180, 10, 0.0, 1.0)
    assert not acc_c.any() and not acc_r.any()
    with pytest.raises(ValueError, match="angle_bins"):
        _vote_both(us[:1], vs[:1], weights[:1], np.array([180], np.int64), 2, 180, 10, 0.0, 1.0)
    with pytest.raises(ValueError, match="spread"):
        _vote_both(us[:1], vs[:1], weights[:1], np.array([1], np.int64), 181, 180, 10, 0.0, 1.0)


def _shapes(rng):
    """Binary images: random blobs, thin and thick lines, curves, rings, pieces touching the border, tiny ones."""
    out = []
    for _ in range(6):
        noise = cv2.GaussianBlur(rng.random((70, 90)).astype(np.float32), (0, 0), rng.uniform(1.0, 4.0))
        out.append(noise > np.quantile(noise, rng.uniform(0.4, 0.8)))
    canvas = np.zeros((80, 100), np.uint8)
    cv2.line(canvas, (0, 5), (99, 70), 1, 1)
    cv2.line(canvas, (10, 79), (60, 0), 1, 5)
    out.append(canvas > 0)
    canvas = np.zeros((80, 100), np.uint8)
    cv2.ellipse(canvas, (50, 40), (45, 30), 15, 20, 300, 1, 7)
    cv2.circle(canvas, (20, 20), 12, 1, 4)
    cv2.circle(canvas, (95, 75), 10, 1, -1)  # clipped by the corner
    out.append(canvas > 0)
    ring = np.zeros((40, 40), np.uint8)
    cv2.circle(ring, (20, 20), 19, 1, 3)  # a ring touching all four sides
    out.append(ring > 0)
    out.append(np.ones((12, 17), bool))  # everything foreground, the border included
    out.append(rng.random((50, 50)) < 0.5)  # salt and pepper
    single = np.zeros((5, 5), bool)
    single[2, 2] = True
    out += [single, np.ones((1, 1), bool), np.zeros((1, 1), bool), np.ones((1, 9), bool), np.ones((9, 2), bool),
            np.zeros((0, 0), bool), np.zeros((3, 0), bool)]
    return out


def test_skeletonize_is_scikit_images_bit_for_bit():
    rng = np.random.default_rng(6)
    shapes = _shapes(rng)
    for image in shapes:
        expected = skimage_skeletonize(image)
        got = skeletonize(np.ascontiguousarray(image))
        assert got.dtype == bool and got.shape == image.shape
        np.testing.assert_array_equal(got, expected)
    assert sum(int(skimage_skeletonize(s).sum()) for s in shapes) > 500


def test_bfs_matches_numba_on_skeletons():
    rng = np.random.default_rng(7)
    for image in _shapes(rng):
        skel = np.ascontiguousarray(skimage_skeletonize(image))
        rows, cols = np.nonzero(skel)
        if not len(rows):
            continue
        for start in (0, len(rows) // 2, len(rows) - 1):
            dist_c, pred_c = np.full(skel.shape, -1, np.int64), np.full(skel.shape, -1, np.int64)
            dist_r, pred_r = dist_c.copy(), pred_c.copy()
            last_c = bfs(skel, int(rows[start]), int(cols[start]), dist_c, pred_c)
            last_r = ref._bfs(skel, rows[start], cols[start], dist_r, pred_r)
            assert last_c == last_r
            np.testing.assert_array_equal(dist_c, dist_r)
            np.testing.assert_array_equal(pred_c, pred_r)
    line = np.ones((1, 4), bool)
    with pytest.raises(ValueError, match="outside"):
        bfs(line, 1, 0, np.full((1, 4), -1, np.int64), np.full((1, 4), -1, np.int64))


def test_grey_paper_matches_numba_over_every_level():
    rng = np.random.default_rng(8)
    rgb = rng.integers(0, 256, (37, 41, 3), dtype=np.uint8)
    rgb[0, :3] = [[0, 0, 0], [255, 255, 255], [255, 0, 0]]
    np.testing.assert_array_equal(grey_paper(rgb), ref._grey_paper(rgb))
    levels = np.repeat(np.arange(256, dtype=np.uint8)[:, None, None], 3, axis=2)  # grey in, grey out
    np.testing.assert_array_equal(grey_paper(levels)[:, 0], np.arange(256))
    assert grey_paper(np.zeros((0, 4, 3), np.uint8)).shape == (0, 4)


def _design(rng, n, n_intervals=12):
    from pipeline.stages.spline import _uniform_cubic_basis

    spacing = 7.0
    t = np.sort(rng.uniform(0.0, n_intervals * spacing, n))
    first, values = _uniform_cubic_basis(t, spacing, n_intervals)
    points = np.column_stack([t, 0.01 * t * t]) + rng.normal(0, 0.5, (n, 2))
    weights = rng.uniform(0.0, 1.0, n)
    weights[::7] = 0.0  # zero-weight points are skipped
    return first, values, weights, np.ascontiguousarray(points), n_intervals + 3


def test_spline_assemble_and_evaluate_match_numba():
    rng = np.random.default_rng(9)
    for n in (0, 4, 200):
        first, values, weights, points, n_coef = _design(rng, n)
        band_c, rhs_c = spline_assemble(first, values, weights, points, n_coef)
        band_r, rhs_r = ref._assemble(first, values, weights, points, n_coef)
        np.testing.assert_allclose(band_c, band_r, rtol=1e-12, atol=0.0)
        np.testing.assert_allclose(rhs_c, rhs_r, rtol=1e-12, atol=0.0)
        coef = rng.normal(size=(n_coef, 2))
        np.testing.assert_allclose(spline_evaluate(first, values, coef), ref._evaluate_design(first, values, coef),
                                   rtol=1e-12, atol=0.0)
    with pytest.raises(ValueError, match="first"):
        spline_assemble(first + 100, values, weights, points, n_coef)


def _spd_band(rng, n, u):
    """Upper band storage of a random symmetric positive definite matrix of bandwidth ``u``."""
    dense = np.zeros((n, n))
    for d in range(1, u + 1):
        off = rng.normal(size=n - d)
        dense[np.arange(n - d), np.arange(d, n)] = off
    dense = dense + dense.T
    dense[np.diag_indices(n)] = np.abs(dense).sum(axis=1) + rng.uniform(0.1, 2.0, n)  # diagonally dominant
    ab = np.zeros((u + 1, n))
    for i in range(n):
        for j in range(i, min(n, i + u + 1)):
            ab[u + i - j, j] = dense[i, j]
    return ab


def test_solveh_banded_upper_is_scipys_and_refuses_an_indefinite_matrix():
    rng = np.random.default_rng(10)
    for n, u, k in ((60, 3, 2), (25, 1, 1), (10, 0, 3), (1, 3, 2), (5, 7, 2)):
        ab = _spd_band(rng, n, min(u, max(n - 1, 0)))
        if ab.shape[0] < u + 1:  # a band wider than the matrix: zero rows on top
            ab = np.vstack([np.zeros((u + 1 - ab.shape[0], n)), ab])
        b = rng.normal(size=(n, k))
        np.testing.assert_allclose(solveh_banded_upper(ab, b), scipy.linalg.solveh_banded(ab, b), rtol=1e-10,
                                   atol=1e-14)
    # The spline's own system: the design's normal equations plus its third-difference penalty.
    first, values, weights, points, n_coef = _design(rng, 300)
    band, rhs = spline_assemble(first, values, weights, points, n_coef)
    band[0] += 1e-9
    band[-1] += 1e-3
    np.testing.assert_allclose(solveh_banded_upper(band, rhs), scipy.linalg.solveh_banded(band, rhs), rtol=1e-10)
    indefinite = _spd_band(rng, 8, 2)
    indefinite[-1, 4] = -1.0
    with pytest.raises(np.linalg.LinAlgError):
        scipy.linalg.solveh_banded(indefinite, np.ones((8, 1)))
    with pytest.raises(ValueError, match="not positive definite"):
        solveh_banded_upper(indefinite, np.ones((8, 1)))
    with pytest.raises(ValueError, match="finite"):
        solveh_banded_upper(np.full((2, 3), np.nan), np.ones((3, 1)))


def test_spline_irls_is_the_numpy_reweighting_loop_bit_for_bit(monkeypatch):
    """``fit_spline_curve``'s reweighted fits in C against the NumPy loop (``spline._reweighted_fits``) on the
    systems the fit itself sets up: outliers, zero-prior points, all weights zero, no reweighting, 4 points."""
    import types

    import pipeline.stages.spline as spline
    from pipeline import _native

    calls = []

    def spy(*args):
        out = _native.spline_irls(*args)
        calls.append((args, out))
        return out

    monkeypatch.setattr(spline, "native", types.SimpleNamespace(**{k: getattr(_native, k) for k in dir(_native)
                                                                   if not k.startswith("__")}))
    monkeypatch.setattr(spline.native, "spline_irls", spy)
    rng = np.random.default_rng(11)
    t = np.linspace(0.0, 600.0, 301)
    points = np.column_stack([t, 0.002 * (t - 300.0) ** 2 + rng.normal(0.0, 0.4, t.size)])
    points[::37, 1] += 15.0  # outliers the biweight drops
    prior = rng.uniform(5.0, 50.0, t.size)
    prior[100:120] = 0.0
    spline.fit_spline_curve(points, weights=prior, smoothing_px=40.0)
    spline.fit_spline_curve(points, weights=np.zeros(t.size), smoothing_px=40.0)
    spline.fit_spline_curve(points, smoothing_px=25.0, iterations=0)
    spline.fit_spline_curve(points[:4], smoothing_px=40.0)
    assert len(calls) == 4
    for (first, values, w, p, penalty, iterations, tukey_c, min_scale), out in calls:
        want = spline._reweighted_fits(first, values, w, p, penalty, penalty.shape[1], iterations, tukey_c,
                                       min_scale)
        for got, expected in zip(out, want):
            np.testing.assert_array_equal(got, expected)
    assert (calls[0][1][2][::37] == 0.0).all() and (calls[0][1][2] > 0.5).mean() > 0.8  # outliers out, the rest in


def test_profile_maps_and_smooth_rows_are_the_numpy_expressions_bit_for_bit():
    from pipeline._native import profile_maps, smooth_rows

    rng = np.random.default_rng(12)
    for n, k in ((300, 65), (1, 9), (0, 5)):
        points = rng.uniform(-5.0, 1300.0, (n, 2))
        angle = rng.uniform(0.0, 2.0 * np.pi, n)
        normals = np.column_stack([np.cos(angle), np.sin(angle)])
        offsets = np.arange(k) * 0.5 - (k // 2) * 0.5
        map_u, map_v = profile_maps(points, normals, offsets)
        np.testing.assert_array_equal(map_u, (points[:, 0:1] + offsets[None, :] * normals[:, 0:1]).astype(np.float32))
        np.testing.assert_array_equal(map_v, (points[:, 1:2] + offsets[None, :] * normals[:, 1:2]).astype(np.float32))
    for n, window in ((300, 7), (300, 3), (2, 7), (5, 1), (1, 3)):
        profiles = rng.uniform(0.0, 255.0, (n, 41)).astype(np.float32)
        for values in (profiles, profiles.astype(np.float64) / 3.0):
            half = window // 2
            padded = np.pad(values.astype(np.float64), ((half, half), (0, 0)), mode="edge")
            csum = np.cumsum(np.vstack([np.zeros((1, values.shape[1])), padded]), axis=0)
            np.testing.assert_array_equal(smooth_rows(values, window), (csum[window:] - csum[:-window]) / window)
    with pytest.raises(ValueError, match="odd"):
        smooth_rows(profiles, 4)


def test_diameter_path_is_the_two_breadth_first_searches_and_the_walk_back():
    from pipeline._native import diameter_path

    def by_bfs(piece):
        rows, cols = np.nonzero(piece)
        dist = np.full(piece.shape, -1, np.int64)
        pred = np.full(piece.shape, -1, np.int64)
        far = bfs(piece, int(rows[0]), int(cols[0]), dist, pred)
        dist[:] = -1
        w = piece.shape[1]
        idx, path = bfs(piece, far // w, far % w, dist, pred), []
        while idx >= 0:
            path.append(idx)
            idx = pred[idx // w, idx % w]
        path = np.array(path[::-1], np.int64)
        return np.column_stack([path // w, path % w])

    rng = np.random.default_rng(13)
    pieces = [np.ones((1, 1), bool), np.eye(7, dtype=bool)]
    for _ in range(20):
        blob = cv2.GaussianBlur(rng.random((60, 80)).astype(np.float32), (9, 9), 3.0) > 0.5
        n, labels = cv2.connectedComponents(skeletonize(blob).astype(np.uint8), connectivity=8)
        pieces += [labels == k for k in range(1, n)]
    for piece in pieces:
        np.testing.assert_array_equal(diameter_path(piece), by_bfs(piece))
    with pytest.raises(ValueError, match="no pixel"):
        diameter_path(np.zeros((3, 3), bool))


def _step_profiles(seed: int) -> np.ndarray:
    """Profiles across steps (either way), resolved notches, notches with a streak beyond the floor,
    flat and tied rows, in grey levels with noise."""
    rng = np.random.default_rng(seed)
    x = np.arange(-20.0, 20.5, 0.5)
    rows = []
    for _ in range(60):
        kind = rng.integers(4)
        at, lo, hi = rng.uniform(-3, 3), rng.uniform(20, 80), rng.uniform(90, 200)
        p = np.where(x < at, lo, hi) if rng.random() < 0.5 else np.where(x < at, hi, lo)
        if kind >= 1:  # a notch at the step
            w = rng.uniform(0.5, 4.0)
            p = np.where(np.abs(x - at) < w, rng.uniform(0, 15), p)
        if kind == 2:  # a dark streak of the wall's texture beyond the floor
            p = np.where(np.abs(x - at - 6.0) < 1.0, rng.uniform(0, 30), p)
        rows.append(cv2.GaussianBlur(p.reshape(1, -1), (0, 0), rng.uniform(0.5, 2.0)).ravel()
                    + rng.normal(0, rng.uniform(0, 3), len(x)))
    rows.append(np.full(len(x), 90.0))  # flat: no crossing anywhere
    rows.append(np.round(rows[0]))  # ties
    return x, np.array(rows)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_step_rows_is_locate_steps_numpy_search(seed):
    from pipeline._native import step_rows
    from pipeline.stages.junction import _row_median, _step_rows_numpy

    offsets, profiles = _step_profiles(seed)
    for side_px in (3.0, 6.0):
        near = _row_median(profiles[:, offsets <= -side_px])
        far = _row_median(profiles[:, offsets >= side_px])
        inner = np.abs(offsets) < side_px
        offs, sub = offsets[inner], np.ascontiguousarray(profiles[:, inner])
        for notch_depth in (5.0, 20.0):
            out = np.empty((len(sub), 5))
            step_rows(offs, sub, near, far, notch_depth, out)
            expected = _step_rows_numpy(offs, sub, near, far, notch_depth)
            assert expected[2].any() and not expected[2].all()  # notches and bare steps both
            for got, want in zip((out[:, 0], out[:, 1], out[:, 2] > 0.5, out[:, 3], out[:, 4]), expected):
                np.testing.assert_array_equal(got, want)


def test_locate_steps_takes_numpys_path_for_profiles_with_nan():
    from pipeline.stages.junction import locate_steps

    offsets, profiles = _step_profiles(3)
    with_nan = profiles.copy()
    with_nan[5, 40] = np.nan
    clean, dirty = locate_steps(offsets, profiles, 4.0, 10.0), locate_steps(offsets, with_nan, 4.0, 10.0)
    keep = np.arange(len(profiles)) != 5
    np.testing.assert_array_equal(clean.centre[keep], dirty.centre[keep])


def test_thin_ignores_the_normals_of_pixels_without_a_response():
    # Every pixel is interpolated in the vectorised row loop; one with no response reads its own
    # place, whatever its normal holds (NaN, huge), and only responding pixels are kept.
    rng = np.random.default_rng(4)
    response = np.where(rng.random((40, 50)) < 0.3, rng.random((40, 50)), 0.0).astype(np.float32)
    nx, ny = (rng.uniform(-1, 1, response.shape).astype(np.float32) for _ in range(2))
    clean = np.zeros_like(response)
    thin(response, nx, ny, clean)
    wild_nx, wild_ny = nx.copy(), ny.copy()
    wild_nx[response <= 0], wild_ny[response <= 0] = np.nan, 1e30
    wild = np.zeros_like(response)
    thin(response, wild_nx, wild_ny, wild)
    np.testing.assert_array_equal(wild, clean)
    assert (clean > 0).any()


def test_every_kernel_refuses_wrong_dtype_layout_and_shape():
    image = np.zeros((8, 9), np.float32)
    maps = [np.zeros((8, 9), np.float32) for _ in range(4)]
    with pytest.raises(TypeError, match="float32"):
        valley_scale(image.astype(np.float64), 1.0, 2.5, *maps)
    with pytest.raises(TypeError, match="C-contiguous"):
        thin(np.zeros((9, 8), np.float32).T, *maps[:3])
    with pytest.raises(ValueError, match="axis 1"):
        thin(image, np.zeros((8, 8), np.float32), *maps[:2])
    with pytest.raises(ValueError, match="2-D"):
        skeletonize(np.zeros(5, bool))
    with pytest.raises(TypeError, match="bool"):
        skeletonize(np.zeros((5, 5), np.uint8))
    with pytest.raises(TypeError, match="numpy array"):
        grey_paper([[[0, 0, 0]]])
    with pytest.raises(ValueError, match="writable"):
        readonly = np.zeros((3, 7))
        readonly.flags.writeable = False
        locate(np.arange(7.0) - 3, np.zeros((3, 7)), 2.0, 2.0, 2.0, readonly)
    with pytest.raises(ValueError, match="at least 5"):
        locate(np.arange(4.0), np.zeros((1, 4)), 2.0, 2.0, 2.0, np.zeros((1, 7)))


def test_a_missing_build_fails_in_one_line_that_says_how_to_build(monkeypatch):
    import importlib
    import sys

    import pipeline

    monkeypatch.setitem(sys.modules, "pipeline._native", None)  # what an unbuilt checkout's import finds
    monkeypatch.delattr(pipeline, "_native")
    monkeypatch.delitem(sys.modules, "pipeline.kernels", raising=False)
    with pytest.raises(ImportError) as err:
        importlib.import_module("pipeline.kernels")
    message = str(err.value)
    assert "\n" not in message and "is not built" in message
    assert "pip install -e ." in message and "setup.py build_ext --inplace" in message
    assert err.value.__cause__ is None and err.value.__suppress_context__
