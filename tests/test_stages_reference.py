"""Stage functions against an independent reference: an analytic answer, SciPy / scikit-image, or the
formula the docstring states written out in NumPy. Small arrays, no renders (issue 18: the stages'
mutation score, `python tools/mutation.py pipeline/stages`)."""

import cv2
import numpy as np
import pytest
from scipy import ndimage
from scipy.special import erf

from pipeline.stages.fit import fit_seam
from pipeline.stages.hough import hough_accumulator, hough_lines, hough_peaks
from pipeline.stages.profile import band_contrast, gap_width, noise_level, normal_profiles, normals_of
from pipeline.stages.spline import fit_spline_curve
from pipeline.stages.valley import hysteresis, ridge_thin, valley_response


# ------------------------------------------------------------------------ Hough (paper eqs. 2-3)
def _reference_accumulator(binary, theta_step_deg, rho_step_px):
    """Eq. 2 voted in NumPy: every edge pixel adds one to the cell of rho = u cos + v sin, per theta."""
    h, w = binary.shape
    n_theta = int(round(180.0 / theta_step_deg))
    thetas = np.arange(n_theta) * np.pi / n_theta
    offset = int(np.ceil(np.hypot(h, w) / rho_step_px))
    acc = np.zeros((2 * offset + 1, n_theta), np.int64)
    vs, us = np.nonzero(binary)
    for t, theta in enumerate(thetas):
        cells = np.floor(us * (np.cos(theta) / rho_step_px) + vs * (np.sin(theta) / rho_step_px) + offset + 0.5)
        np.add.at(acc[:, t], cells.astype(np.int64), 1)
    return acc, (np.arange(2 * offset + 1) - offset) * rho_step_px, thetas


@pytest.mark.parametrize("theta_step, rho_step", [(1.0, 1.0), (0.5, 2.0)])
def test_hough_accumulator_is_eq2_voted_pixel_by_pixel(theta_step, rho_step):
    rng = np.random.default_rng(5)
    binary = (rng.random((37, 53)) < 0.08).astype(np.uint8) * 255
    acc, rhos, thetas = hough_accumulator(binary, theta_step, rho_step)
    ref_acc, ref_rhos, ref_thetas = _reference_accumulator(binary > 0, theta_step, rho_step)
    np.testing.assert_array_equal(acc, ref_acc)
    np.testing.assert_allclose(rhos, ref_rhos)
    np.testing.assert_allclose(thetas, ref_thetas)
    # Each pixel votes exactly once per theta.
    np.testing.assert_array_equal(acc.sum(axis=0), np.count_nonzero(binary))
    with pytest.raises(ValueError, match="2-D"):
        hough_accumulator(binary[None])
    with pytest.raises(ValueError, match="positive"):
        hough_accumulator(binary, 0.0, 1.0)


def _accumulator(cells, n_rho=101, n_theta=180):
    """A hand-made accumulator: ``{(rho_index, theta_index): votes}`` on rho = index - 50, theta = index deg."""
    acc = np.zeros((n_rho, n_theta), np.int64)
    for (r, t), v in cells.items():
        acc[r, t] = v
    return acc, np.arange(n_rho) - 50.0, np.radians(np.arange(n_theta, dtype=float))


def test_hough_peaks_threshold_order_suppression_and_count():
    # rho = 0, 30 and -30 (indices 50, 80, 20) at 10, 90, 90 deg, a weaker neighbour of the first
    # within the suppression radius, one at threshold exactly, one below it.
    acc, rhos, thetas = _accumulator({(50, 10): 100, (53, 12): 90, (80, 90): 70, (20, 90): 60,
                                      (50, 150): 40, (10, 40): 39})
    lines = hough_peaks(acc, rhos, thetas, beta=0.4, min_rho_px=5.0, min_theta_deg=5.0, max_lines=20)
    assert lines.h_max == 100 and lines.threshold == pytest.approx(40.0)
    # Strictly above T1 (eq. 3), strongest first; the neighbour at (3 px, 2 deg) is the same edge.
    np.testing.assert_array_equal(lines.votes, [100, 70, 60])
    np.testing.assert_allclose(lines.rho, [0.0, 30.0, -30.0])
    np.testing.assert_allclose(np.degrees(lines.theta), [10.0, 90.0, 90.0])
    # At most max_lines, the strongest.
    two = hough_peaks(acc, rhos, thetas, beta=0.4, min_rho_px=5.0, min_theta_deg=5.0, max_lines=2)
    np.testing.assert_array_equal(two.votes, [100, 70])
    # Outside either radius the neighbour is a line of its own.
    apart = hough_peaks(acc, rhos, thetas, beta=0.4, min_rho_px=2.0, min_theta_deg=5.0)
    assert 90 in apart.votes.tolist()
    apart = hough_peaks(acc, rhos, thetas, beta=0.4, min_rho_px=5.0, min_theta_deg=1.0)
    assert 90 in apart.votes.tolist()
    # A higher beta keeps fewer.
    np.testing.assert_array_equal(hough_peaks(acc, rhos, thetas, beta=0.65).votes, [100, 70])
    for beta in (0.0, 1.5):  # eq. 3's fraction: 0 < beta <= 1
        with pytest.raises(ValueError, match="beta"):
            hough_peaks(acc, rhos, thetas, beta=beta)
    empty = hough_peaks(np.zeros((5, 5), np.int64), rhos[:5], thetas[:5])
    assert len(empty) == 0 and empty.h_max == 0


def test_hough_peaks_wrap_at_theta_pi_with_rho_mirrored():
    # (rho, 179 deg) and (-rho, -1 deg) are one line: a peak at (20, 179 deg) duplicates (-20, 1 deg)'s
    # neighbour (-rho within 5 px), but (20, 1 deg) does not.
    acc, rhos, thetas = _accumulator({(30, 1): 100, (70, 179): 80, (72, 2): 70})
    lines = hough_peaks(acc, rhos, thetas, beta=0.1, min_rho_px=5.0, min_theta_deg=5.0)
    np.testing.assert_array_equal(lines.votes, [100, 70])
    np.testing.assert_allclose(lines.rho, [-20.0, 22.0])


def test_hough_lines_keeps_at_most_max_lines_of_a_grid():
    # Six long straight edges (3 vertical, 3 horizontal), equally strong.
    binary = np.zeros((120, 160), np.uint8)
    for u in (20, 70, 120):
        binary[5:115, u] = 255
    for v in (15, 60, 105):
        binary[v, 5:155] = 255
    six = hough_lines(binary, beta=0.5, theta_step_deg=1.0)
    assert len(six) == 6
    found = sorted((round(np.degrees(t)), round(r)) for r, t in zip(six.rho, six.theta))
    assert found == [(0, 20), (0, 70), (0, 120), (90, 15), (90, 60), (90, 105)]
    three = hough_lines(binary, beta=0.5, theta_step_deg=1.0, max_lines=3)
    assert len(three) == 3
    # The three longest: the horizontal ones (150 px against 110).
    np.testing.assert_allclose(np.degrees(three.theta), 90.0)


# ---------------------------------------------------------------------------------- valley filter
def _reference_valley_1d(image, sigmas, side_factor):
    """The bar test of pipeline.stages.valley for an image constant down its columns (a vertical
    bar): the normal is across, so ``response = max over scales of min(G(u + d), G(u - d)) - G(u)``
    where the Hessian is a valley (``d2G/du2 > 0``), ``d = rint(side_factor * sigma)``, 0 within
    ``int(side_factor * sigma) + 2`` of the border."""
    h, w = image.shape
    response = np.zeros((h, w))
    scale = np.zeros((h, w))
    for sigma in sigmas:
        g = ndimage.gaussian_filter(image.astype(np.float64), sigma, mode="reflect", truncate=3.0)
        side = side_factor * sigma
        d, m = int(np.rint(side)), int(side) + 2
        dxx = np.zeros_like(g)
        dxx[:, 1:-1] = g[:, 2:] - 2 * g[:, 1:-1] + g[:, :-2]
        bar = np.full_like(g, -np.inf)
        bar[:, d:w - d] = np.minimum(g[:, 2 * d:], g[:, :w - 2 * d]) - g[:, d:w - d]
        valid = np.zeros((h, w), bool)
        valid[m:h - m, m:w - m] = True
        better = valid & (dxx > 1e-4) & (bar > response)
        response[better], scale[better] = bar[better], sigma
    return response, scale


def test_valley_response_is_the_bar_test_at_the_best_of_its_scales():
    # A 4 px dark bar of depth 60 and a 9 px one of depth 40 on a flat plate, constant down the columns.
    row = np.full(120, 150.0)
    row[30:34] = 90.0
    row[75:84] = 110.0
    image = np.tile(row, (40, 1)).astype(np.uint8)
    sigmas, side_factor = (1.0, 1.5, 3.0), 2.0
    valley = valley_response(image, sigmas, side_factor)
    ref, ref_scale = _reference_valley_1d(image, sigmas, side_factor)
    inner = slice(10, 30)  # rows clear of the top and bottom border margins
    strong = ref[inner] > 1.0
    np.testing.assert_allclose(valley.response[inner][strong], ref[inner][strong], atol=0.05)
    np.testing.assert_array_equal(valley.sigma[inner][strong], ref_scale[inner][strong])
    # The wide bar's centre, analytically: its depth below the plate less what the blur (sigma 3)
    # carries to the sides 6 px out, 40 (Phi(1.5) - Phi(-1.5)) - 40 (Phi(3.5) - Phi(0.5)) = 22.32
    # (to the discrete kernel's 0.3); the narrow one is answered at a smaller scale.
    from scipy.stats import norm

    analytic = 40 * (norm.cdf(1.5) - norm.cdf(-1.5)) - 40 * (norm.cdf(3.5) - norm.cdf(0.5))
    assert valley.response[20, 79] == pytest.approx(analytic, abs=0.3)
    assert valley.sigma[20, 79] == 3.0 and valley.sigma[20, 31] == 1.5
    # Normals across the bar; the border margin of the largest scale gets nothing.
    np.testing.assert_allclose(np.abs(valley.nx[20, 29:35]), 1.0, atol=1e-5)
    assert not valley.response[:, :2].any() and not valley.response[:2].any()
    for bad in ((), (0.0, 1.0), (-1.0,)):
        with pytest.raises(ValueError, match="sigmas"):
            valley_response(image, bad)
    with pytest.raises(ValueError, match="side_factor"):
        valley_response(image, side_factor=0.0)
    with pytest.raises(ValueError, match="2-D"):
        valley_response(image[None])


def test_valley_maps_carried_on_over_more_scales_are_the_bits_of_all_scales_at_once():
    # The close-up pass carries the first pass's maps (its scales the first of the close-up's)
    # on over the wider scales: the same bits as all the scales in one call, on a textured image
    # whose bands win at different scales; the maps carried on are left as they were.
    rng = np.random.default_rng(11)
    image = cv2.GaussianBlur((rng.random((120, 160)) * 200 + 30).astype(np.uint8), (5, 5), 1.2)
    cv2.line(image, (0, 40), (159, 70), 25, 2)
    cv2.line(image, (0, 95), (159, 90), 40, 9)
    sigmas = (1.0, 1.8, 3.24, 5.832)
    whole = valley_response(image, sigmas, 2.5)
    first = valley_response(image, sigmas[:2], 2.5)
    kept = [m.copy() for m in (first.response, first.nx, first.ny, first.sigma)]
    carried = valley_response(image, sigmas, 2.5, start=first, start_scales=2)
    for a, b in zip((whole.response, whole.nx, whole.ny, whole.sigma),
                    (carried.response, carried.nx, carried.ny, carried.sigma)):
        np.testing.assert_array_equal(a, b)
    for before, now in zip(kept, (first.response, first.nx, first.ny, first.sigma)):
        np.testing.assert_array_equal(before, now)
    assert (whole.sigma[whole.response > 0] >= np.float32(3.24)).any()  # a scale carried on won somewhere
    with pytest.raises(ValueError, match="do not continue"):
        valley_response(image[:60], sigmas, 2.5, start=first, start_scales=2)


def test_ridge_thin_keeps_the_maximum_across_the_valley_only():
    row = np.full(80, 150.0)
    row[38:43] = 60.0  # a 5 px bar centred on u = 40
    image = np.tile(row, (30, 1)).astype(np.uint8)
    valley = valley_response(image, (1.0, 2.0))
    ridges = ridge_thin(valley)
    r = valley.response
    # NumPy: kept where not below either neighbour along the (horizontal) normal.
    expected = np.zeros_like(r)
    keep = (r[1:-1, 1:-1] > 0) & (r[1:-1, 1:-1] >= r[1:-1, 2:]) & (r[1:-1, 1:-1] >= r[1:-1, :-2])
    expected[1:-1, 1:-1] = np.where(keep, r[1:-1, 1:-1], 0.0)
    np.testing.assert_array_equal(ridges, expected)
    assert np.flatnonzero(ridges[15]).tolist() == [40]


def test_hysteresis_is_8_connected_components_holding_a_strong_pixel():
    rng = np.random.default_rng(2)
    ridges = np.where(rng.random((60, 70)) < 0.3, rng.uniform(0, 10, (60, 70)), 0.0)
    out = hysteresis(ridges, 3.0, 8.0)
    labels, n = ndimage.label(ridges > 3.0, structure=np.ones((3, 3)))
    strong = np.unique(labels[ridges > 8.0])
    expected = np.isin(labels, strong[strong > 0])
    np.testing.assert_array_equal(out > 0, expected)
    assert set(np.unique(out)) <= {0, 255} and out.dtype == np.uint8
    # Diagonal neighbours connect; nothing above low gives nothing.
    diag = np.zeros((5, 5))
    diag[1, 1], diag[2, 2], diag[3, 3] = 9.0, 4.0, 4.0
    assert (hysteresis(diag, 3.0, 8.0) > 0).sum() == 3
    assert not hysteresis(np.zeros((4, 4)), 1.0, 2.0).any()
    with pytest.raises(ValueError, match="low <= high"):
        hysteresis(ridges, 5.0, 4.0)


# ------------------------------------------------------------------------------ profiles
def test_normal_profiles_sample_a_linear_ramp_exactly():
    # Bilinear interpolation of a linear image is exact (to OpenCV remap's 1/32 px coordinate grid).
    h, w = 90, 120
    vv, uu = np.mgrid[0:h, 0:w]
    image = (20.0 + 0.5 * uu + 0.3 * vv).astype(np.float32)
    points = np.array([[30.2, 40.7], [60.0, 45.5], [85.9, 30.1]])
    angle = np.array([0.3, 1.2, 2.5])
    normals = np.column_stack([np.cos(angle), np.sin(angle)])
    offsets, profiles = normal_profiles(image, points, normals, 6.0, 0.5)
    np.testing.assert_allclose(offsets, np.arange(-6.0, 6.0 + 1e-9, 0.5))
    u = points[:, :1] + offsets[None] * normals[:, :1]
    v = points[:, 1:] + offsets[None] * normals[:, 1:]
    np.testing.assert_allclose(profiles, 20.0 + 0.5 * u + 0.3 * v, atol=(0.5 + 0.3) / 32 + 1e-3)
    # More points than one remap block (30000 rows): the same samples, block after block.
    many = np.tile(points, (10001, 1))
    _, long = normal_profiles(image, many, np.tile(normals, (10001, 1)), 6.0, 0.5)
    np.testing.assert_array_equal(long[-3:], profiles)
    assert normal_profiles(image, np.zeros((0, 2)), np.zeros((0, 2)), 2.0)[1].shape == (0, 9)
    with pytest.raises(ValueError, match="same length"):
        normal_profiles(image, points, normals[:2], 6.0)


def test_normals_of_a_line_and_a_circle():
    t = np.arange(0.0, 50.0)
    line = np.column_stack([3 + t * np.cos(0.4), 7 + t * np.sin(0.4)])
    np.testing.assert_allclose(normals_of(line), np.tile([-np.sin(0.4), np.cos(0.4)], (50, 1)), atol=1e-12)
    # Counter-clockwise circle: (-dv, du) points inwards.
    a = np.linspace(0.0, np.pi, 200)
    circle = np.column_stack([np.cos(a), np.sin(a)]) * 80.0
    np.testing.assert_allclose(normals_of(circle)[1:-1], -circle[1:-1] / 80.0, atol=1e-3)
    np.testing.assert_allclose(normals_of(np.zeros((1, 2))), [[0.0, 1.0]])


def test_band_contrast_is_the_band_below_its_shallower_side():
    offsets = np.arange(-10.0, 10.0 + 1e-9, 0.5)
    # Left plate a ramp 100..109, right plate 120, band floor 40 at |offset| <= 1.
    profile = np.where(offsets < 0, 100.0 + (offsets + 10.0), 120.0)
    profile[np.abs(offsets) <= 1.0] = 40.0
    profile[np.abs(offsets) == 1.5] = 70.0
    contrast, band, left, right = band_contrast(offsets, profile[None], 2.0, (4.0, 9.0), percentile=75.0)
    left_values = 100.0 + (offsets[(offsets <= -4.0) & (offsets >= -9.0)] + 10.0)
    assert left[0] == pytest.approx(np.percentile(left_values, 75.0))
    assert right[0] == 120.0 and band[0] == 40.0
    assert contrast[0] == pytest.approx(left[0] - 40.0)
    # The median by default.
    assert band_contrast(offsets, profile[None], 2.0, (4.0, 9.0))[2][0] == pytest.approx(np.median(left_values))


def _box_profiles(widths, depth=60.0, side=120.0, step=0.25, reach=12.0):
    """Profiles of unblurred gaps of the given widths (px): each sample dark by the fraction of its cell inside."""
    offsets = np.arange(-reach, reach + 1e-9, step)
    lo, hi = offsets - step / 2, offsets + step / 2
    w = np.asarray(widths, float)[:, None]
    inside = np.clip(np.minimum(hi, w / 2) - np.maximum(lo, -w / 2), 0.0, None) / step
    return offsets, side - depth * inside


def test_gap_width_is_the_band_area_over_its_floor_depth():
    widths = np.linspace(3.0, 7.0, 41)  # widening along the seam
    offsets, profiles = _box_profiles(widths)
    width, info = gap_width(offsets, profiles, (5.0, 12.0), along_px=5)
    assert info["floor_depth"] == pytest.approx(60.0)
    # The running mean of 5 neighbours of a linear widening is the widening itself, but at the two
    # ends where the end profile is repeated.
    np.testing.assert_allclose(width[2:-2], widths[2:-2], atol=1e-9)
    np.testing.assert_allclose(width[0], np.mean(widths[[0, 0, 0, 1, 2]]), atol=1e-9)
    np.testing.assert_allclose(width[-1], np.mean(widths[[-3, -2, -1, -1, -1]]), atol=1e-9)
    # Full width at half depth of a box: its width to the sample step.
    np.testing.assert_allclose(info["fwhm_px"][2:-2], widths[2:-2], atol=0.25 + 1e-9)
    # No averaging along the seam: each profile on its own.
    np.testing.assert_allclose(gap_width(offsets, profiles, (5.0, 12.0), along_px=1)[0], widths, atol=1e-9)
    # Blur keeps the area (60 x 4 px); the floor is the blurred centre's depth, 60 erf(2 / (sqrt 2 sigma)).
    sigma = 0.8
    blurred = 120.0 - 30.0 * (erf((offsets + 2.0) / (np.sqrt(2) * sigma)) - erf((offsets - 2.0) / (np.sqrt(2) * sigma)))
    expected = 4.0 / erf(2.0 / (np.sqrt(2) * sigma))
    np.testing.assert_allclose(gap_width(offsets, np.tile(blurred, (7, 1)), (6.0, 12.0))[0], expected, atol=1e-3)
    flat = np.full((5, len(offsets)), 100.0)
    width, info = gap_width(offsets, flat, (5.0, 12.0))
    assert info["floor_depth"] <= 0 and not width.any()
    assert gap_width(offsets, flat[:0], (5.0, 12.0))[0].shape == (0,)


def test_noise_level_of_8_bit_images_counts_exactly_what_np_median_gives():
    # 8-bit differences are integers, so both medians are taken from a histogram (speed): the
    # same value as the two np.median calls on floats, bit for bit, with and without a mask.
    def by_np_median(image, mask=None):
        sub = np.asarray(image[::3], dtype=np.float32)
        diff = sub[:, 1:] - sub[:, :-1]
        if mask is not None:
            diff = diff[(mask[::3, 1:] > 0) & (mask[::3, :-1] > 0)]
        diff = diff.ravel()[::3]
        return 0.0 if diff.size == 0 else float(1.4826 * np.median(np.abs(diff - np.median(diff))) / np.sqrt(2.0))

    rng = np.random.default_rng(21)
    for k in range(120):
        h, w = rng.integers(2, 50, 2)
        image = np.clip(rng.normal(rng.uniform(0, 255), rng.uniform(0, 40), (h, w)), 0, 255).astype(np.uint8)
        mask = (rng.random((h, w)) < 0.6).astype(np.uint8) if k % 2 else None
        assert noise_level(image, mask) == by_np_median(image, mask)
        assert noise_level(image.astype(np.float32), mask) == by_np_median(image, mask)


def test_noise_level_of_gaussian_noise_is_its_sigma():
    rng = np.random.default_rng(8)
    image = 100.0 + rng.normal(0.0, 5.0, (300, 400))
    # Differences of neighbours have std sigma sqrt(2); 1.4826 MAD estimates it.
    assert noise_level(image) == pytest.approx(5.0, rel=0.05)
    mask = np.zeros(image.shape, np.uint8)
    mask[:, :200] = 1
    image[:, 200:] += rng.normal(0.0, 20.0, (300, 200))
    assert noise_level(image, mask) == pytest.approx(5.0, rel=0.05)
    assert noise_level(image, np.zeros_like(mask)) == 0.0


# ---------------------------------------------------------------------------------- polynomial fit
def test_fit_seam_drops_spurs_and_recovers_an_exact_parabola():
    u = np.arange(0.0, 301.0)
    v = 80.0 + 0.003 * (u - 150.0) ** 2  # symmetric about the chord's middle: exactly degree 2 in its frame
    points = np.column_stack([u, v])
    points[100:106, 1] += 12.0  # a texture spur on the skeleton
    fit = fit_seam(points)
    assert fit.kind == "graph" and fit.degree == 2
    # The second pass drops exactly the spur; the rest lie on the curve.
    assert fit.n_points == len(u) - 6
    assert fit.residual_rms_px < 1e-6
    t = np.linspace(*fit.t_range, 50)
    curve = fit.evaluate(t)
    np.testing.assert_allclose(curve[:, 1], 80.0 + 0.003 * (curve[:, 0] - 150.0) ** 2, atol=1e-6)
    np.testing.assert_allclose(fit.t_range, [0.0, 1.0], atol=1e-9)
    # Tangents: unit, along d(u, v) = (1, 0.006 (u - 150)), first to last.
    tangents = fit.tangent(t)
    expected = np.column_stack([np.ones(50), 0.006 * (curve[:, 0] - 150.0)])
    np.testing.assert_allclose(tangents, expected / np.linalg.norm(expected, axis=1, keepdims=True), atol=1e-6)
    # Samples 1 px apart along the arc, first point to last.
    sample = fit.sample(1.0)
    steps = np.linalg.norm(np.diff(sample, axis=0), axis=1)
    assert np.ptp(steps) < 1e-3 and steps.mean() <= 1.0
    np.testing.assert_allclose(sample[[0, -1]], [[0.0, 80.0 + 0.003 * 150 ** 2], [300.0, 80.0 + 0.003 * 150 ** 2]],
                               atol=1e-6)


def test_fit_seam_bic_picks_the_degree_of_an_exact_cubic_and_respects_a_given_one():
    s = np.linspace(0.0, 1.0, 200)
    n = 30.0 * s * (s - 0.4) * (s - 1.0)  # a cubic across the chord from (0, 0) to (400, 0)
    points = np.column_stack([400.0 * s, n])
    assert fit_seam(points).degree == 3
    assert fit_seam(points, degree=1).degree == 1
    assert fit_seam(points, max_degree=2).degree <= 2
    for bad in ({"degree": 0}, {"degree": 1.5}, {"max_degree": 0}):
        with pytest.raises(ValueError):
            fit_seam(points, **bad)
    with pytest.raises(ValueError, match="N >= 3"):
        fit_seam(points[:2])


def test_fit_seam_of_a_chain_that_folds_back_is_parametric():
    # Three quarters of a circle: s along the chord goes back, so no n = p(s) exists.
    a = np.linspace(0.0, 1.5 * np.pi, 300)
    points = np.column_stack([200 + 60 * np.cos(a), 150 + 60 * np.sin(a)])
    fit = fit_seam(points)
    assert fit.kind == "parametric"
    curve = fit.sample(1.0)
    radius = np.hypot(curve[:, 0] - 200, curve[:, 1] - 150)
    # A degree <= 5 polynomial in arc length: within 0.3 px of the circle, 0.6 px near the ends
    # (and its first and last points within a pixel of the chain's).
    np.testing.assert_allclose(radius[5:-5], 60.0, atol=0.3)
    np.testing.assert_allclose(radius, 60.0, atol=0.6)
    np.testing.assert_allclose(curve[[0, -1]], points[[0, -1]], atol=1.0)
    # Tangent: perpendicular to the radius, in the direction of travel (t is the normalised arc length).
    t = np.array([0.25, 0.5, 0.8])
    angle = 1.5 * np.pi * t
    np.testing.assert_allclose(fit.tangent(t), np.column_stack([-np.sin(angle), np.cos(angle)]), atol=0.02)


# ---------------------------------------------------------------------------------- smoothing spline
def test_spline_reproduces_a_line_exactly_a_parabola_closely_and_measures_its_length():
    # The third-difference penalty leaves polynomials of degree <= 2 in the parameter (arc length)
    # alone, ends included (module docstring): a straight line whatever the smoothing.
    t = np.arange(0.0, 300.0, 1.5)
    line = np.column_stack([40.0 + 0.8 * t, 30.0 + 0.6 * t])
    for smoothing in (20.0, 400.0):
        curve = fit_spline_curve(line, smoothing_px=smoothing)
        np.testing.assert_allclose(curve.residuals, 0.0, atol=1e-6)
        sampled, _ = curve.sample(1.0)
        np.testing.assert_allclose((sampled - line[0]) @ [-0.6, 0.8], 0.0, atol=1e-6)  # on the line
        np.testing.assert_allclose(curve.tangent(curve.params), np.tile([0.8, 0.6], (len(t), 1)), atol=1e-6)
        ends = curve.evaluate(curve.t_range)
        assert curve.length_px() == pytest.approx(np.linalg.norm(ends[1] - ends[0]), rel=1e-6)
    # A parabola in x is not one in arc length: the penalty does bend it (this one's curvature is
    # up to 1 / 250 px; measured max residual 0.06 px at smoothing 20 px, 0.6 px at 40; bound 3x the first).
    x = np.arange(0.0, 400.0, 2.0)
    points = np.column_stack([x, 50.0 + 0.002 * (x - 120.0) ** 2])
    for smoothing in (20.0,):
        curve = fit_spline_curve(points, smoothing_px=smoothing)
        assert np.abs(curve.residuals).max() < 0.2 and curve.residual_rms_px < 0.2
        assert np.all(curve.weights > 0.99)  # Tukey at the 0.3 px scale floor: every point kept
        sampled, _ = curve.sample(1.0)
        np.testing.assert_allclose(sampled[:, 1], 50.0 + 0.002 * (sampled[:, 0] - 120.0) ** 2, atol=0.2)
    # Arc length of y = a (x - c)^2 between the curve's ends, in closed form.
    a, c = 0.002, 120.0

    def primitive(x):
        z = 2 * a * (x - c)
        return (z * np.sqrt(1 + z * z) + np.arcsinh(z)) / (4 * a)

    (x0, _), (x1, _) = curve.evaluate(curve.t_range)
    assert curve.length_px() == pytest.approx(primitive(x1) - primitive(x0), rel=1e-3)
    np.testing.assert_allclose(curve.t_range, [0.0, curve.params[-1]])
    # Normal (-dv, du) of the tangent, unit.
    t = np.array([curve.params[50]])
    du, dv = 1.0, 2 * a * (curve.evaluate(t)[0, 0] - c)
    np.testing.assert_allclose(curve.normal(t)[0], np.array([-dv, du]) / np.hypot(du, dv), atol=1e-3)


def test_spline_gives_outliers_and_zero_prior_points_no_weight():
    x = np.arange(0.0, 300.0, 1.0)
    rng = np.random.default_rng(3)
    truth = np.column_stack([x, 100.0 + 0.1 * x])
    points = truth + rng.normal(0.0, 0.2, truth.shape)
    points[140:146, 1] += 8.0
    prior = np.ones(len(x))
    prior[:20] = 0.0  # the first 20 not seen at all
    points[:20, 1] += 30.0
    curve = fit_spline_curve(points, weights=prior, smoothing_px=60.0)
    assert np.all(curve.weights[140:146] == 0.0) and np.all(curve.weights[:20] == 0.0)
    assert np.mean(curve.weights[30:130] > 0.5) > 0.95
    # The rest: the line, to the noise (Tukey with scale 1.4826 MAD of the residuals).
    sampled, _ = curve.sample(2.0, (curve.params[25], curve.params[-5]))
    assert np.abs(sampled[:, 1] - (100.0 + 0.1 * sampled[:, 0])).max() < 0.15
    assert curve.residual_rms_px == pytest.approx(0.2, rel=0.2)
    # The data's range starts where the weight does.
    assert curve.t_range[0] == pytest.approx(curve.params[20])
    with pytest.raises(ValueError, match="weights must be"):
        fit_spline_curve(points, weights=prior[:-1])
    with pytest.raises(ValueError, match="smoothing_px"):
        fit_spline_curve(points, smoothing_px=0.0)


def test_spline_evaluates_and_solves_as_scipy_does():
    # The curve is evaluated in closed form on its uniform knots and its normal equations solved
    # without SciPy (start-up): the same B-spline as scipy's BSpline on those knots, extrapolated
    # past both ends, its derivative, and the banded solve of solveh_banded.
    from scipy.interpolate import BSpline
    from scipy.linalg import solveh_banded

    from pipeline.stages.spline import _solve_banded_spd

    rng = np.random.default_rng(11)
    x = np.linspace(0.0, 500.0, 400)
    points = np.column_stack([x, 80.0 + 0.003 * (x - 200.0) ** 2 + rng.normal(0.0, 0.4, len(x))])
    curve = fit_spline_curve(points, smoothing_px=30.0)
    knots = curve.knot_spacing_px * np.arange(-3, curve.n_intervals + 4)
    reference = BSpline(knots, curve.coef, 3, extrapolate=True)
    t = np.linspace(-80.0, curve.params[-1] + 80.0, 997)
    scale = np.abs(points).max()
    np.testing.assert_allclose(curve.evaluate(t), reference(t), rtol=0, atol=1e-12 * scale)
    d = reference.derivative()(t)
    np.testing.assert_allclose(curve.tangent(t), d / np.linalg.norm(d, axis=1, keepdims=True), atol=1e-12)
    assert np.isnan(curve.evaluate([np.nan])).all() and np.isnan(reference([np.nan])).all()
    # A random SPD band (diagonally dominant), several right-hand sides.
    n, u = 37, 3
    band = rng.normal(size=(u + 1, n))
    band[u] = np.abs(band[:u]).sum(axis=0) * 2 + 1.0
    rhs = rng.normal(size=(n, 2))
    np.testing.assert_allclose(_solve_banded_spd(band, rhs), solveh_banded(band, rhs), rtol=1e-10, atol=1e-12)


# ------------------------------------------------------------------ more stages against references
def test_sobel_magnitude_is_scipys_sobel_with_the_edge_pixel_repeated():
    from pipeline.stages.edges import sobel_magnitude

    rng = np.random.default_rng(6)
    image = rng.integers(0, 256, (23, 31), dtype=np.uint8)
    # SciPy mode "reflect" repeats the edge pixel (OpenCV BORDER_REFLECT), borders included.
    gx = ndimage.sobel(image.astype(np.float64), axis=1, mode="reflect")
    gy = ndimage.sobel(image.astype(np.float64), axis=0, mode="reflect")
    np.testing.assert_allclose(sobel_magnitude(image), np.hypot(gx, gy), rtol=1e-5, atol=1e-3)
    with pytest.raises(ValueError, match="uint8"):
        sobel_magnitude(image.astype(np.float32))


def _copy_at(array: np.ndarray, offset: int) -> np.ndarray:
    """A copy of ``array`` whose data starts ``offset`` bytes past a 64-byte boundary."""
    buffer = np.empty(array.nbytes + 128, np.uint8)
    start = (-buffer.ctypes.data) % 64 + offset
    copy = buffer[start: start + array.nbytes].view(array.dtype).reshape(array.shape)
    copy[...] = array
    return copy


def test_gradient_magnitude_has_the_same_bits_wherever_its_arrays_lie_in_memory():
    """cv2.magnitude's IPP path rounds some pixels by an ulp according to its output buffer's
    alignment (that made one judging frame's confidence change from run to run); the magnitude
    the detector uses is the correctly rounded float32 sqrt(gx*gx + gy*gy) at any alignment."""
    from pipeline.stages.edges import gradient_magnitude

    rng = np.random.default_rng(7)
    gx, gy = (rng.normal(0.0, 40.0, (97, 133)).astype(np.float32) for _ in range(2))
    reference = np.sqrt(gx * gx + gy * gy)
    results = [gradient_magnitude(_copy_at(gx, o), _copy_at(gy, o)) for o in range(0, 64, 4)]
    for result in results:
        assert result.dtype == np.float32 and result.shape == gx.shape
        assert result.tobytes() == reference.tobytes()
    # Within float32 rounding of the exact value.
    np.testing.assert_allclose(results[0], np.hypot(gx.astype(np.float64), gy.astype(np.float64)), rtol=2e-7)

def test_line_support_is_the_longest_run_and_nothing_off_the_image():
    from pipeline.stages.background import line_support

    binary = np.zeros((60, 80), np.uint8)
    binary[5:20, 30] = 255   # 15 px
    binary[23:50, 30] = 255  # a 3 px break, then 27 px
    run = line_support(binary, 30.0, 0.0, max_break_px=2)
    np.testing.assert_allclose(run[[0, -1]], [[30.0, 23.0], [30.0, 49.0]])
    bridged = line_support(binary, 30.0, 0.0, max_break_px=3)
    np.testing.assert_allclose(bridged[[0, -1]], [[30.0, 5.0], [30.0, 49.0]])
    assert len(bridged) == 45 and np.all(np.diff(bridged[:, 1]) == 1.0)
    # A vertical or horizontal line outside the image, or no edge on it: no run.
    for rho, theta in ((-5.0, 0.0), (100.0, 0.0), (-3.0, np.pi / 2), (70.0, np.pi / 2), (60.0, 0.0)):
        assert line_support(binary, rho, theta, 3).shape == (0, 2)


def test_side_line_test_reports_the_supported_run_as_the_segment():
    from pipeline.stages.background import side_line_test
    from pipeline.stages.hough import HoughLines

    image = np.full((120, 160), 100, np.uint8)
    image[:, 80:] = 130
    binary = np.zeros(image.shape, np.uint8)
    binary[10:101, 79:81] = 255
    lines = HoughLines(np.array([79.5]), np.array([0.0]), np.array([91]), 91, 30.0)
    (test,) = side_line_test(image, binary, lines, offset_px=8, t2=0.05, min_support_px=50, max_break_px=5)
    assert test.boundary and test.rule == "eq6"
    np.testing.assert_allclose(test.segment, [[79.5, 10.0], [79.5, 100.0]], atol=0.5)
    assert test.segment[1, 1] - test.segment[0, 1] == pytest.approx(90.0)


def test_fit_seam_of_three_points_and_a_parametric_fit_keeps_its_residual():
    fit = fit_seam(np.array([[0.0, 0.0], [5.0, 1.0], [10.0, 0.0]]))
    np.testing.assert_allclose(fit.evaluate(fit.t_range), [[0.0, 0.0], [10.0, 0.0]], atol=1e-9)
    assert fit.n_points == 3 and fit.residual_rms_px < 1e-9
    # A folded chain (three quarters of a circle): the rms is the distance of the points from the
    # degree-5 curve (measured 0.23 px; bound 3x).
    a = np.linspace(0.0, 1.5 * np.pi, 300)
    points = np.column_stack([200 + 60 * np.cos(a), 150 + 60 * np.sin(a)])
    fit = fit_seam(points)
    assert fit.kind == "parametric" and fit.n_points == 300
    assert fit.residual_rms_px < 0.7
    curve = fit.evaluate(np.linspace(0.0, 1.0, 300))
    assert np.sqrt(np.mean(np.sum((curve - points) ** 2, axis=1))) < 0.7


def test_gap_edges_find_the_floor_the_plates_and_the_blur_of_each_edge():
    from pipeline.stages.gap_edges import locate_gap_edges

    # Plates 110 and 100, floor 20, steps at -2.6 and +3.4 px blurred by sigma 0.8 px.
    sigma, a, b = 0.8, -2.6, 3.4
    offsets = np.arange(-20.0, 20.0 + 1e-9, 0.5)

    def step(x):
        return 0.5 * (1.0 + erf(x / (np.sqrt(2.0) * sigma)))

    profile = 110.0 + (20.0 - 110.0) * step(offsets - a) + (100.0 - 20.0) * step(offsets - b)
    edges = locate_gap_edges(offsets, np.tile(profile, (3, 1)), search_px=5.0, max_half_width_px=6.0)
    assert edges.valid.all()
    np.testing.assert_allclose(edges.left, a, atol=0.02)
    np.testing.assert_allclose(edges.right, b, atol=0.02)
    np.testing.assert_allclose(edges.centre, (a + b) / 2, atol=0.02)
    np.testing.assert_allclose(edges.floor, 20.0, atol=0.5)
    np.testing.assert_allclose(edges.left_level, 110.0, atol=0.5)
    np.testing.assert_allclose(edges.right_level, 100.0, atol=0.5)
    np.testing.assert_allclose(edges.depth, 80.0, atol=1.0)
    # Each edge's spread: its height over its steepest slope, the slope a central difference over
    # 1 px. The steepest sample is 0.1 px from each step (-2.5 beside -2.6, 3.5 beside 3.4): the
    # difference is height (Phi(0.6 / sigma) - Phi(-0.4 / sigma)), so the spread 1 / that (2.15 px;
    # sqrt(2 pi) sigma = 2.01 px would be the continuous slope's).
    from scipy.stats import norm

    spread = 1.0 / (norm.cdf(0.6 / sigma) - norm.cdf(-0.4 / sigma))
    np.testing.assert_allclose(edges.left_spread, spread, rtol=0.01)
    np.testing.assert_allclose(edges.right_spread, spread, rtol=0.01)


def test_oriented_hough_peaks_stop_at_empty_cells_and_wrap_with_rho_mirrored():
    from pipeline.stages.lines import hough_peaks as oriented_peaks

    acc = np.zeros((180, 101))
    acc[10, 50], acc[12, 53], acc[90, 20] = 9.0, 8.0, 5.0
    acc[179, 49] = 7.0  # theta 179 next to theta 10? no: next to theta 0's mirror, 1 bin from bin 0
    # Three separate peaks; the neighbour (2 bins, 3 rho bins) of the first is suppressed; asked for
    # more than there are, the positive cells are all it returns.
    assert oriented_peaks(acc, 10) == [(10, 50), (179, 49), (90, 20)]
    assert oriented_peaks(acc, 2) == [(10, 50), (179, 49)]
    # Wrap: bin 179 and bin 1 are 2 bins apart, rho mirrored (n_rho - 1 - r).
    acc2 = np.zeros((180, 101))
    acc2[1, 40], acc2[179, 100 - 41] = 9.0, 8.0
    assert oriented_peaks(acc2, 5) == [(1, 40)]
    acc2[179, 100 - 41], acc2[179, 41] = 0.0, 8.0  # not mirrored: another line
    assert oriented_peaks(acc2, 5) == [(1, 40), (179, 41)]


def test_gap_width_of_no_profiles_is_empty():
    offsets = np.arange(-4.0, 4.0 + 1e-9, 0.5)
    width, info = gap_width(offsets, np.zeros((0, len(offsets))), (2.0, 4.0))
    assert width.shape == (0,) and info["fwhm_px"].shape == (0,) and info["floor_depth"] == 0.0


def test_skeleton_chains_is_skimages_skeleton_of_the_large_pieces():
    from skimage.morphology import skeletonize

    from pipeline.stages.skeleton import skeleton, skeleton_chains

    binary = np.zeros((120, 160), np.uint8)
    binary[10:16, 40:120] = 255    # a band (the first piece in raster order) ...
    binary[12:110, 20:26] = 255    # ... inside the bounding box of a U round it
    binary[104:110, 20:140] = 255
    binary[12:110, 134:140] = 255
    binary[60:64, 70:74] = 255     # a speck: dropped
    skel, chains = skeleton_chains(binary, min_extent_px=30.0, min_length_px=20.0)
    large = binary.copy()
    large[60:64, 70:74] = 0
    expected = skeletonize(np.pad(large > 0, 1))[1:-1, 1:-1]
    np.testing.assert_array_equal(skel, expected)
    np.testing.assert_array_equal(skeleton(binary, 30.0), expected)
    assert skel[12:14, 45:115].any(axis=0).all()  # the band's skeleton is there, whole
    assert len(chains) >= 2 and len(chains[0]) >= len(chains[1]) > 60
    for chain in chains:
        assert skel[chain[:, 1].astype(int), chain[:, 0].astype(int)].all()


def test_skeleton_paths_finds_both_seams_of_a_tee_beside_a_short_spur():
    from pipeline.stages.skeleton import skeleton_paths

    skel = np.zeros((160, 220), bool)
    skel[40, 10:210] = True     # the through seam
    skel[41:150, 110] = True    # the other, meeting it in a tee
    skel[30:40, 40] = True      # a 10 px spur above (raster order: the first piece left over)
    chains = skeleton_paths(skel, min_length_px=50)
    # Every pixel of both seams but those at the junctions is in a chain; the spur (shorter than
    # min_length_px) in none.
    covered = np.zeros_like(skel)
    for chain in chains:
        covered[chain[:, 1].astype(int), chain[:, 0].astype(int)] = True
    seams = skel.copy()
    seams[30:40, 40] = False
    vv, uu = np.nonzero(seams)
    far = (np.hypot(uu - 110, vv - 40) > 3) & (np.hypot(uu - 40, vv - 40) > 1)  # a path may cut a junction's corner
    assert covered[vv[far], uu[far]].all()
    assert not covered[30:38, 40].any()


def test_split_at_corners_gives_each_pixel_to_one_part():
    from pipeline.stages.skeleton import split_at_corners

    a = np.column_stack([np.arange(0.0, 100.0), np.full(100, 50.0)])
    b = np.column_stack([np.full(60, 100.0), np.arange(50.0, 110.0)])
    chain = np.vstack([a, b])
    parts = split_at_corners(chain)
    assert len(parts) == 2
    seen = [tuple(p) for part in parts for p in part]
    assert len(seen) == len(set(seen)) and len(seen) >= len(chain) - 1
    # The corner is where they part: one on the horizontal leg, one on the vertical.
    assert np.ptp(parts[0][:, 1]) <= 1.0 and np.ptp(parts[1][:, 0]) <= 1.0


@pytest.mark.parametrize("n", [4, 5, 6, 7])
def test_spline_through_a_handful_of_points_on_a_line(n):
    t = np.linspace(0.0, 30.0, n)
    points = np.column_stack([5.0 + t, 2.0 + 0.5 * t])
    curve = fit_spline_curve(points, smoothing_px=10.0)
    assert curve.params.shape == (n,)
    np.testing.assert_allclose(curve.residuals, 0.0, atol=1e-6)
    sampled, _ = curve.sample(1.0)
    np.testing.assert_allclose(sampled[:, 1], 2.0 + 0.5 * (sampled[:, 0] - 5.0), atol=1e-6)


def test_skeleton_paths_keep_a_chain_of_exactly_the_minimum_length():
    from pipeline.stages.skeleton import skeleton_paths

    skel = np.zeros((40, 120), bool)
    skel[20, 30:80] = True  # 50 pixels
    (chain,) = skeleton_paths(skel, min_length_px=50)
    assert len(chain) == 50
    assert skeleton_paths(skel, min_length_px=51) == []


def _gap_image(curved, extend_px=0.0):
    """Two plates (150) with a 3 px dark (40) gap between them along v = 100 + sag (u - 150)^2 (u 40..260)."""
    vv, uu = np.mgrid[0:200, 0:300].astype(float)
    sag = 0.0012 if curved else 0.0
    centre = 100.0 + sag * (uu - 150.0) ** 2
    image = np.full((200, 300), 150.0)
    image[(np.abs(vv - centre) <= 1.5) & (uu >= 40 - extend_px) & (uu <= 260 + extend_px)] = 40.0
    return ndimage.gaussian_filter(image, 0.8).astype(np.uint8)


def test_valley_curves_away_tells_a_curved_gaps_chord_from_a_straight_line():
    from pipeline.stages.background import valley_curves_away

    run = np.column_stack([np.arange(110.0, 191.0), np.full(81, 100.0)])  # the middle 80 px, along u
    normal = np.array([0.0, 1.0])
    # The curved gap goes on past the run's ends, bending away from it: 0.0012 (120 px)^2 = 17 px
    # off the line at the ends of the search, a parabola through the valley's offsets.
    assert valley_curves_away(_gap_image(True), run, normal, reach_px=24.0)
    # A straight gap goes on without bending; a straight shadow ending at the run's ends does not go on.
    assert not valley_curves_away(_gap_image(False), run, normal, reach_px=24.0)
    short = np.full((200, 300), 150.0)
    short[99:102, 110:191] = 40.0
    assert not valley_curves_away(ndimage.gaussian_filter(short, 0.8).astype(np.uint8), run, normal, 24.0)
    # A run too short to say.
    assert not valley_curves_away(_gap_image(True), run[:7], normal, reach_px=24.0)


@pytest.mark.parametrize("true_v", [100.0, 100.4, 99.3])
def test_recentre_moves_the_fit_onto_the_gaps_centre(true_v):
    from scipy.stats import norm

    from pipeline.stages.band import Band, recentre

    # A straight 4 px gap (plates 150, floor 40) blurred by sigma 1 px, centred on v = true_v;
    # the fit starts 0.8 px off it.
    vv = np.arange(200.0)[:, None] * np.ones((1, 300))
    image = 150.0 - 110.0 * (norm.cdf((vv - true_v + 2.0) / 1.0) - norm.cdf((vv - true_v - 2.0) / 1.0))
    start = fit_seam(np.column_stack([np.arange(40.0, 261.0), np.full(221, true_v + 0.8)]))
    moved = recentre(start, image.astype(np.float32), Band(4.0, (6.0, 14.0), 4.0), None, 3)
    curve = moved.sample(4.0)
    # The darkness-weighted centre of a symmetric band is its centre, to the discretisation of the
    # weights on the 0.5 px samples (measured 0.033 px at worst; bound 3x).
    np.testing.assert_allclose(curve[:, 1], true_v, atol=0.1)


# ---------------------------------------------------------- background removal, stage 5 (eqs. 4-6)
def _lines(*rho_theta_votes):
    from pipeline.stages.hough import HoughLines

    rho, theta, votes = (np.array(x, float) for x in zip(*rho_theta_votes))
    return HoughLines(rho, theta, votes.astype(np.int64), int(votes.max()), 0.0)


def test_boundary_polygon_without_boundaries_is_the_image_rectangle():
    from pipeline.stages.background import boundary_polygon, polygon_mask

    poly = boundary_polygon([], (40, 60))
    np.testing.assert_array_equal(poly, [[0.0, 0.0], [59.0, 0.0], [59.0, 39.0], [0.0, 39.0]])
    assert polygon_mask(poly, (40, 60)).all()


def test_line_support_and_side_profile_use_the_first_column():
    from pipeline.stages.background import line_support, side_profile

    binary = np.zeros((50, 40), np.uint8)
    binary[10, 0:30] = 255  # a horizontal edge starting at u = 0
    run = line_support(binary, 10.0, np.pi / 2, max_break_px=2, band_px=0)
    np.testing.assert_allclose(np.sort(run[:, 0]), np.arange(30.0), atol=1e-9)
    np.testing.assert_allclose(run[:, 1], 10.0)
    # Virtual lines parallel to a vertical segment at u = 3: offset -3 is column 0, beyond it nothing.
    rng = np.random.default_rng(9)
    image = rng.integers(0, 256, (50, 40)).astype(np.uint8)
    points = np.column_stack([np.full(30, 3.0), np.arange(10.0, 40.0)])
    offsets, means = side_profile(image, points, np.array([1.0, 0.0]), 5.0)
    np.testing.assert_array_equal(offsets, np.arange(-5.0, 6.0))
    expected = [image[10:40, 3 + int(o)].mean() if 3 + o >= 0 else np.nan for o in offsets]
    np.testing.assert_allclose(means, expected)


def test_prune_inconsistent_drops_the_weaker_of_two_conflicting_boundaries():
    from pipeline.stages.background import LineTest, prune_inconsistent

    def boundary(rho, votes, segment, inside):
        return LineTest(rho, 0.0, votes, np.array(segment, float), 0.5, 0.6, 0.1, True, inside)

    # Two vertical boundaries, both with the workpiece on +u: the one at u = 100 has the other's
    # run (u = 20) on its outer side, and the other has it on its inner side only... a conflict.
    strong = boundary(20.0, 200, [[20.0, 0.0], [20.0, 100.0]], 1)
    weak = boundary(100.0, 50, [[100.0, 0.0], [100.0, 100.0]], 1)
    pruned = prune_inconsistent([strong, weak], tolerance_px=3.0)
    assert pruned[0].boundary and not pruned[1].boundary
    assert pruned[1].rule == "convex_conflict" and pruned[1].inside_sign == 0
    # Facing each other (a plate between u = 20 and u = 100): no conflict.
    facing = [boundary(20.0, 200, [[20.0, 0.0], [20.0, 100.0]], 1),
              boundary(100.0, 50, [[100.0, 0.0], [100.0, 100.0]], -1)]
    assert all(t.boundary for t in prune_inconsistent(facing, tolerance_px=3.0))


def test_side_line_test_records_what_it_measured_for_every_line():
    from pipeline.stages.background import side_line_test

    # A plate (130) on the table (100) from u = 80; a line on its edge, one across flat plate, one
    # with no edge pixels under it, and a parallel duplicate exactly duplicate_px from the first; the
    # table's level given (the border here is half table, half plate).
    image = np.full((120, 160), 100, np.uint8)
    image[:, 80:] = 130
    binary = np.zeros(image.shape, np.uint8)
    binary[10:110, 80] = 255
    binary[10:110, 83] = 255
    binary[10:110, 120] = 255
    lines = _lines((80.0, 0.0, 100), (83.0, 0.0, 90), (120.0, 0.0, 80), (40.0, 0.0, 70))
    edge, dup, flat, bare = side_line_test(image, binary, lines, offset_px=6, t2=0.05, min_support_px=50,
                                           max_break_px=5, duplicate_px=3.0, table=100 / 255, side_bands=False,
                                           dark_lines=False)
    assert edge.boundary and edge.rule == "eq6" and edge.inside_sign == 1
    assert edge.i1n == pytest.approx(100 / 255) and edge.i2n == pytest.approx(130 / 255)
    assert edge.d == pytest.approx(30 / 255)
    assert edge.d_relative == pytest.approx(edge.d / ((edge.i1n + edge.i2n) / 2))
    assert dup.rule == "duplicate" and not dup.boundary  # "within" duplicate_px: at it, too
    assert flat.rule == "eq6_below_t2" and not flat.boundary
    assert flat.i1n == pytest.approx(130 / 255) and flat.i2n == pytest.approx(130 / 255) and flat.d == 0.0
    assert bare.rule == "no_run" and "no run" in bare.reason and not bare.boundary


@pytest.mark.parametrize("order", [(0, 1, 2), (0, 2, 1)])
def test_a_dark_line_between_two_boundaries_is_a_gap_not_an_edge(order):
    from pipeline.stages.background import side_line_test

    # Table 100; two plates (130, 134) from u = 30 to 150 with a dark 4 px gap (50) at u = 88..91.
    image = np.full((160, 180), 100, np.uint8)
    image[10:150, 30:88] = 130
    image[10:150, 92:150] = 134
    image[10:150, 88:92] = 50
    binary = np.zeros(image.shape, np.uint8)
    for u in (30, 89, 90, 149):
        binary[10:150, u] = 255
    # Whatever order the outer edges come in: the evidence on each side adds up.
    candidates = [(89.5, 0.0, 140), (30.0, 0.0, 130), (149.0, 0.0, 120)]
    tests = side_line_test(image, binary, _lines(*[candidates[k] for k in order]), offset_px=6, t2=0.05,
                           min_support_px=50, max_break_px=5, mode="relative")
    gap, left, right = (tests[order.index(k)] for k in range(3))
    assert left.boundary and right.boundary and left.inside_sign == 1 and right.inside_sign == -1
    assert not gap.boundary and gap.rule == "dark_line_gap" and "edges on both sides" in gap.reason


# -------------------------------------------------------------------------------- band, edges, Hough
def test_band_geometry_measures_the_gaps_full_width_at_half_depth():
    from pipeline.stages.band import band_geometry

    line = fit_seam(np.column_stack([np.arange(20.0, 181.0), np.full(161, 60.0)]))
    image = np.full((120, 200), 140.0, np.float32)
    image[57:63] = 40.0  # 6 px, rows 57..62: the fit at v = 60 is half a pixel off its centre
    band = band_geometry(line, image, core_px=2.0, side_px=(4.0, 10.0), reach=16.0)
    # Sampled every 0.5 px along the normal, bilinear: depth 100, below half of it from 56.5 to 62.5.
    assert band.width == pytest.approx(6.5, abs=0.5)
    assert band.core == pytest.approx(0.5 * band.width + 1.5)
    assert band.side == (pytest.approx(band.core + 2.0), pytest.approx(band.core + 2.0 + 2.0 * band.width))
    # No band: width 0 and the least windows.
    flat = band_geometry(line, np.full((120, 200), 140.0, np.float32), 2.0, (4.0, 10.0), 16.0)
    assert flat.width == 0.0 and flat.core == 2.0 and flat.side == (4.0, 12.0)


def test_adaptive_binary_is_the_local_mean_test_and_the_floor():
    from pipeline.stages.edges import adaptive_binary

    rng = np.random.default_rng(12)
    magnitude = rng.integers(0, 11, (40, 50)).astype(np.float32)
    out = adaptive_binary(magnitude, 7, -2.0, floor=5.0)
    mean = ndimage.uniform_filter(magnitude.astype(np.float64), 7, mode="reflect")
    expected = (magnitude > mean - 2.0) & (magnitude > 5.0)
    clear = np.abs(magnitude - mean + 2.0) > 1e-3  # away from float ties with the box mean
    np.testing.assert_array_equal((out > 0)[clear], expected[clear])
    assert not (out > 0)[magnitude == 5.0].any()  # "above the floor": at it is not an edge
    with pytest.raises(ValueError, match="odd"):
        adaptive_binary(magnitude, 6, 1.0)


def test_oriented_hough_resolution_by_default_and_the_wrap_at_its_radius():
    from pipeline.stages.lines import hough_peaks as oriented_peaks
    from pipeline.stages.lines import oriented_hough

    ridges = np.zeros((30, 40), np.float32)
    acc, thetas, rhos = oriented_hough(ridges, ridges, ridges, weight_cap=1.0)
    # 1 degree and 1 px by default, theta over a half turn, rho over +- the diagonal.
    np.testing.assert_allclose(np.degrees(thetas), np.arange(180.0))
    assert rhos[0] == pytest.approx(-50.0) and rhos[1] - rhos[0] == 1.0 and acc.shape == (180, len(rhos))
    with pytest.raises(ValueError, match="weight_cap, theta_step_deg and rho_step_px must be > 0"):
        oriented_hough(ridges, ridges, ridges, weight_cap=0.0)
    # Across the wrap, rho mirrored: a cell exactly min_rho_bins from the mirror of a stronger one
    # is suppressed, one bin further is not.
    acc = np.zeros((180, 101))
    acc[1, 40], acc[179, 100 - 32] = 9.0, 8.0
    assert oriented_peaks(acc, 5, min_theta_bins=3, min_rho_bins=8) == [(1, 40)]
    acc[179, 100 - 32], acc[179, 100 - 31] = 0.0, 8.0
    assert oriented_peaks(acc, 5, min_theta_bins=3, min_rho_bins=8) == [(1, 40), (179, 69)]


def test_median_refuses_what_it_cannot_filter():
    from pipeline.stages.median import median_fast, median_reference

    for bad in (np.zeros((5, 5), np.float32), np.zeros((5, 5, 3), np.uint8)):
        for median in (median_fast, median_reference):
            with pytest.raises(ValueError, match="2-D uint8"):
                median(bad, 3)


def test_impulses_are_replaced_by_their_3x3_median_in_one_pass():
    from pipeline.stages.impulse import remove_impulses

    rng = np.random.default_rng(4)
    clean = rng.integers(100, 140, (60, 80)).astype(np.uint8)
    noisy = clean.copy()
    spots = [(5, 7), (30, 40), (59, 79), (0, 20), (44, 3)]
    for r, c in spots:
        noisy[r, c] = 255 if (r + c) % 2 else 0
    out, report = remove_impulses(noisy)
    # np.pad "reflect" borders (the edge pixel not repeated): SciPy's "mirror".
    reference = ndimage.median_filter(noisy, 3, mode="mirror")
    for r, c in spots:
        assert out[r, c] == reference[r, c]
    changed = out != noisy
    assert changed.sum() == len(spots) and report.passes == 1
    assert report.fraction == pytest.approx(len(spots) / noisy.size)
    assert remove_impulses(clean)[1].passes == 0


# --------------------------------------------------------------------- skeleton, chains, seam binary
def test_join_chains_joins_end_to_end_whichever_way_each_runs_and_sorts_longest_first():
    from pipeline.stages.skeleton import join_chains

    a = np.column_stack([np.arange(0.0, 45.0), np.full(45, 50.0)])           # 0 -> 44
    b = np.column_stack([np.arange(99.0, 54.0, -1.0), np.full(45, 50.0)])    # 99 -> 55: runs back at a
    (joined,) = join_chains([a, b], max_gap_px=15)
    np.testing.assert_array_equal(joined[:, 0], np.concatenate([np.arange(0.0, 45.0), np.arange(55.0, 100.0)]))
    # Too far apart: both kept, longest first.
    short = np.column_stack([np.arange(0.0, 20.0), np.full(20, 10.0)])
    long = np.column_stack([np.arange(0.0, 60.0), np.full(60, 90.0)])
    out = join_chains([short, long], max_gap_px=5)
    assert [len(c) for c in out] == [60, 20]


def test_seam_binary_thresholds_at_the_mad_and_closes_across_the_gap():
    from pipeline.stages.skeleton import seam_binary

    magnitude = np.zeros((80, 100), np.float32)
    magnitude[40, 10:90] = 100.0  # the gap's two edge ridges, 4 px apart
    magnitude[44, 10:90] = 100.0
    mask = np.full(magnitude.shape, 255, np.uint8)
    binary, threshold = seam_binary(magnitude, mask, threshold_k=5.0, closing_size=7)
    assert threshold == pytest.approx(5.0)  # median 0 + 5 x max(1.4826 MAD, 1)
    # A 7x7 closing joins the ridges into one band (rows 40..44); a 3x3 one would not.
    assert (binary[40:45, 20:80] == 255).all() and not binary[:38].any() and not binary[47:].any()
    empty, inf = seam_binary(magnitude, np.zeros_like(mask))
    assert empty.shape == mask.shape and empty.dtype == np.uint8 and not empty.any() and inf == np.inf


def test_skeleton_keeps_large_pieces_after_a_small_one():
    from skimage.morphology import skeletonize

    from pipeline.stages.skeleton import skeleton

    binary = np.zeros((60, 120), np.uint8)
    binary[2:5, 2:5] = 255        # a speck first in raster order
    binary[30:36, 10:110] = 255   # the band
    band = binary.copy()
    band[:10] = 0
    np.testing.assert_array_equal(skeleton(binary, 20.0), skeletonize(np.pad(band > 0, 1))[1:-1, 1:-1])
    assert skeleton(binary, 20.0)[30:36].any()


# ------------------------------------------------------------------------------ fits and their API
def test_seam_fit_takes_integer_parameters_like_floats():
    fit = fit_seam(np.column_stack([np.arange(0.0, 101.0), 0.01 * (np.arange(0.0, 101.0) - 50.0) ** 2]))
    np.testing.assert_allclose(fit.tangent(np.array([0, 1])), fit.tangent(np.array([0.0, 1.0])))
    np.testing.assert_allclose(fit.evaluate(np.array([0, 1])), fit.evaluate(np.array([0.0, 1.0])))


def test_gap_edges_with_a_one_pixel_search():
    from pipeline.stages.gap_edges import locate_gap_edges

    offsets = np.arange(-10.0, 10.0 + 1e-9, 0.5)
    profile = np.where(np.abs(offsets) <= 2.0, 30.0, 120.0)
    edges = locate_gap_edges(offsets, profile[None], search_px=1.0, max_half_width_px=4.0)
    assert edges.valid.all() and edges.centre[0] == pytest.approx(0.0, abs=0.05)
    with pytest.raises(ValueError, match="must be > 0"):
        locate_gap_edges(offsets, profile[None], search_px=0.0, max_half_width_px=4.0)


def test_spline_api_refuses_bad_shapes_and_fits_plainly_without_iterations():
    with pytest.raises(ValueError, match=r"\(N, 2\)"):
        fit_spline_curve(np.zeros((10, 3)))
    x = np.arange(0.0, 100.0)
    points = np.column_stack([x, 0.5 * x])
    points[50, 1] += 20.0
    plain = fit_spline_curve(points, smoothing_px=30.0, iterations=0)
    assert np.all(plain.weights == 1.0)  # no reweighting: the outlier keeps its weight
    robust = fit_spline_curve(points, smoothing_px=30.0)
    assert robust.weights[50] == 0.0


def test_spline_samples_evenly_over_the_range_asked():
    x = np.arange(0.0, 400.0, 2.0)
    curve = fit_spline_curve(np.column_stack([x, 50.0 + 0.002 * (x - 120.0) ** 2]), smoothing_px=20.0)
    sampled, t = curve.sample(1.0)
    steps = np.linalg.norm(np.diff(sampled, axis=0), axis=1)
    assert np.ptp(steps) < 1e-3  # equal arc-length steps on the curve
    lo, hi = curve.params[20], curve.params[150]
    part, t_part = curve.sample(1.0, (lo, hi))
    np.testing.assert_allclose(t_part[[0, -1]], [lo, hi])
    np.testing.assert_allclose(part[[0, -1]], curve.evaluate([lo, hi]), atol=1e-9)


def test_valley_map_is_float32_throughout():
    valley = valley_response(np.full((20, 20), 100, np.uint8))
    for name in ("response", "nx", "ny", "sigma"):
        assert getattr(valley, name).dtype == np.float32, name


# ------------------------------------------------------------------------------- round 3 (issue 18)
def test_line_support_on_a_tall_image_and_side_profile_subsamples_evenly():
    from pipeline.stages.background import line_support, side_profile

    tall = np.zeros((100, 20), np.uint8)
    tall[:, 10] = 255
    assert len(line_support(tall, 10.0, 0.0, 2)) == 100
    # A long segment is subsampled to 400 points spread over all of it.
    vv = np.arange(1000.0)[:, None] * np.ones((1, 20))
    image = (vv / 4).astype(np.uint8)
    points = np.column_stack([np.full(1000, 10.0), np.arange(1000.0)])
    offsets, means = side_profile(image, points, np.array([1.0, 0.0]), 2.0)
    rows = np.linspace(0, 999, 400).astype(int)
    assert means[offsets == 0][0] == pytest.approx(image[rows, 10].mean())


def test_clip_keeps_the_whole_rectangle_behind_a_boundary_outside_it():
    from pipeline.stages.background import LineTest, boundary_polygon

    outside = LineTest(-0.5, 0.0, 10, np.zeros((2, 2)), 0.5, 0.6, 0.1, True, 1)  # u >= -0.5: all of it
    poly = boundary_polygon([outside], (40, 60))
    assert len(poly) == 4 and {tuple(p) for p in poly} == {(0.0, 0.0), (59.0, 0.0), (59.0, 39.0), (0.0, 39.0)}
    cut = LineTest(30.5, 0.0, 10, np.zeros((2, 2)), 0.5, 0.6, 0.1, True, -1)  # u <= 30.5
    poly = boundary_polygon([cut], (40, 60))
    assert poly[:, 0].max() == pytest.approx(30.5) and len(poly) == 4


def test_prune_inconsistent_finds_the_best_conflict_free_set_of_three():
    from pipeline.stages.background import LineTest, prune_inconsistent

    a = LineTest(20.0, 0.0, 200, np.array([[20.0, 0.0], [20.0, 100.0]]), 0.5, 0.6, 0.1, True, 1)
    b = LineTest(100.0, 0.0, 50, np.array([[100.0, 0.0], [100.0, 100.0]]), 0.5, 0.6, 0.1, True, 1)
    c = LineTest(10.0, np.pi / 2, 100, np.array([[20.0, 10.0], [100.0, 10.0]]), 0.5, 0.6, 0.1, True, 1)
    # a and c agree (a corner), b conflicts with both: {a, c} (300 votes) beats {a} and {b}.
    kept = [t.boundary for t in prune_inconsistent([a, b, c], tolerance_px=3.0)]
    assert kept == [True, False, True]


def test_side_line_test_short_runs_and_outer_edges_facing_either_way():
    from pipeline.stages.background import side_line_test

    image = np.full((120, 160), 100, np.uint8)
    image[:, 80:] = 130
    binary = np.zeros(image.shape, np.uint8)
    binary[10:40, 80] = 255
    (short,) = side_line_test(image, binary, _lines((80.0, 0.0, 30)), offset_px=6, t2=0.05, min_support_px=50,
                              max_break_px=5)
    assert short.rule == "short_run" and not short.boundary
    # A shadowed outer edge (test_pipeline_stages' case) mirrored: the plate on the -u side.
    image = np.full((160, 200), 100, np.uint8)
    image[:, :100] = 120
    image[:, 100:108] = 40
    image[:, :10] = 100
    binary = np.zeros(image.shape, np.uint8)
    binary[:, 99:101] = 255
    (edge,) = side_line_test(image, binary, _lines((99.5, 0.0, 100)), offset_px=8, t2=0.05, min_support_px=50,
                             max_break_px=5, mode="relative")
    assert edge.boundary and edge.inside_sign == -1 and edge.rule == "dark_line_outer_edge"


def test_extend_tracks_the_band_to_its_end_one_step_at_a_time():
    from pipeline.stages.band import Band, extend, overlap

    image = np.full((120, 200), 140.0, np.float32)
    image[58:63, 20:181] = 40.0  # a straight gap from u = 20 to 180
    points = np.column_stack([np.arange(80.0, 121.0), np.full(41, 60.0)])
    region = np.zeros(image.shape, np.uint8)
    region[5:115, 5:195] = 255
    out, n_head, n_tail = extend(points, image, region, Band(3.0, (5.0, 10.0), 5.0), threshold=20.0, max_px=300)
    assert len(out) == n_head + len(points) + n_tail
    # In order, a step apart (each step may also move across, at most half a pixel, onto the band).
    np.testing.assert_allclose(np.diff(out[:, 0]), 1.0, atol=0.1)
    assert np.all(np.abs(out[:, 1] - 60.0) <= 2.5)  # within the 5 px gap (its floor is flat: no pull to its middle)
    assert abs(out[0, 0] - 20.0) <= 2.0 and abs(out[-1, 0] - 180.0) <= 2.0
    assert overlap(out, points, 0.5) == pytest.approx(41 / len(out))
    assert overlap(points, out, 0.5) == 1.0 and overlap(points[:0], out, 1.0) == 0.0


def test_valley_curves_away_needs_a_bend_of_min_sagitta():
    from pipeline.stages.background import valley_curves_away

    vv, uu = np.mgrid[0:200, 0:300].astype(float)
    gentle = np.full((200, 300), 150.0)
    # Sagitta over the 160 px searched (-0.5 to 1.5 run lengths): 0.0002 x 160^2 / 4 = 1.3 px < 3 px.
    gentle[np.abs(vv - (100.0 + 0.0002 * (uu - 150.0) ** 2)) <= 1.5] = 40.0
    run = np.column_stack([np.arange(110.0, 191.0), np.full(81, 100.0)])
    image = ndimage.gaussian_filter(gentle, 0.8).astype(np.uint8)
    assert not valley_curves_away(image, run, np.array([0.0, 1.0]), reach_px=24.0)
    assert valley_curves_away(image, run, np.array([0.0, 1.0]), reach_px=24.0, min_sagitta_px=0.5)


def test_small_helpers_odd_sizes_grey_weights_and_defaults():
    from pipeline.stages.edges import adaptive_binary, odd_at_least
    from pipeline.stages.grey import to_grey
    from pipeline.stages.median import median_fast, median_filter, median_reference

    assert [odd_at_least(v) for v in (1.2, 4.0, 5.0, 6.4, 6.6)] == [3, 5, 5, 7, 7]
    assert odd_at_least(2, minimum=1) == 3 and odd_at_least(1, minimum=1) == 1
    assert adaptive_binary(np.zeros((5, 5), np.float32), 3, 1.0).shape == (5, 5)
    rng = np.random.default_rng(3)
    rgb = rng.integers(0, 256, (9, 11, 3), dtype=np.uint8)
    weights = (0.299, 0.587, 0.114)
    expected = np.clip(np.rint(rgb.astype(np.float64) @ np.array(weights)), 0, 255)
    assert np.abs(to_grey(rgb, weights).astype(int) - expected).max() <= 1  # rounding of float32 weights
    # The paper's 10x10 window by default.
    image = rng.integers(0, 256, (30, 40), dtype=np.uint8)
    np.testing.assert_array_equal(median_fast(image), median_reference(image, 10))
    with pytest.raises(ValueError, match=r"\(H, W, 3\)"):
        to_grey(np.zeros((4, 4, 4), np.uint8))  # RGBA: not an R, G, B image
    np.testing.assert_array_equal(median_filter(image), median_reference(image, 10))


def test_hough_lines_keeps_twenty_by_default():
    binary = np.zeros((160, 190), np.uint8)
    for k in range(14):
        binary[5:155, 8 + 12 * k] = 255
    for k in range(12):
        binary[8 + 12 * k, 5:185] = 255
    assert len(hough_lines(binary, beta=0.5, theta_step_deg=1.0)) == 20
    assert len(hough_lines(binary, beta=0.5, theta_step_deg=1.0, max_lines=30)) == 26


def test_oriented_peaks_radius_is_inclusive_and_line_run_takes_the_longest_run():
    from pipeline.stages.lines import hough_peaks as oriented_peaks
    from pipeline.stages.lines import line_run, oriented_hough

    acc = np.zeros((180, 101))
    acc[10, 50], acc[12, 58] = 9.0, 8.0  # 2 bins and 8 rho bins apart: the same line
    assert oriented_peaks(acc, 5, min_theta_bins=3, min_rho_bins=8) == [(10, 50)]
    ridges = np.zeros((40, 140), np.float32)
    ridges[20, 10:31] = 1.0
    ridges[20, 50:121] = 1.0
    nx, ny = np.zeros_like(ridges), np.where(ridges > 0, 1.0, 0.0).astype(np.float32)
    run = line_run(ridges, nx, ny, np.pi / 2, 20.0, 1.0, 10.0, 5.0)
    np.testing.assert_array_equal(np.sort(run[:, 0]), np.arange(50.0, 121.0))
    assert np.all(np.diff(run[:, 0]) < 0) or np.all(np.diff(run[:, 0]) > 0)
    _, _, rhos = oriented_hough(ridges, nx, ny, 1.0, rho_step_px=2.0)
    assert rhos[1] - rhos[0] == 2.0


def test_band_contrast_core_includes_its_edge_and_gap_width_follows_its_formula():
    offsets = np.arange(-10.0, 10.0 + 1e-9, 0.5)
    profile = np.full(len(offsets), 120.0)
    profile[offsets == 2.0] = 40.0
    assert band_contrast(offsets, profile[None], 2.0, (4.0, 9.0))[1][0] == 40.0  # |offset| <= core_px
    # Plates that brighten away from the seam: the width is the area below the median plate level
    # over [side_px] divided by the floor depth (the docstring's formula, written out).
    offsets, profiles = _box_profiles(np.full(5, 4.0), reach=12.0)
    profiles = profiles + 2.0 * np.abs(offsets)
    width, _ = gap_width(offsets, profiles, (5.0, 10.0), along_px=1)
    side = np.median(profiles[0][(np.abs(offsets) >= 5.0) & (np.abs(offsets) <= 10.0)])
    depth = side - profiles[0][np.abs(offsets) < 5.0]
    np.testing.assert_allclose(width, depth.sum() * 0.25 / depth.max(), rtol=1e-9)
    assert normal_profiles(np.zeros((5, 5)), np.zeros((0, 2)), np.zeros((0, 2)), 2.0)[1].dtype == np.float32


def test_join_chains_start_to_start_all_pieces_and_the_default_angle():
    from pipeline.stages.skeleton import join_chains

    a = np.column_stack([np.arange(44.0, -1.0, -1.0), np.full(45, 50.0)])  # starts at u = 44
    b = np.column_stack([np.arange(55.0, 100.0), np.full(45, 50.0)])       # starts at u = 55
    (joined,) = join_chains([a, b], max_gap_px=11.0)
    assert len(joined) == 90 and {joined[0, 0], joined[-1, 0]} == {0.0, 99.0}
    # Three pieces in a row become one.
    pieces = [np.column_stack([np.arange(s, s + 30.0), np.full(30, 5.0)]) for s in (0.0, 40.0, 80.0)]
    assert [len(c) for c in join_chains(pieces, max_gap_px=15.0)] == [90]

    def bent(angle_deg):
        t = np.arange(0.0, 40.0)
        second = np.column_stack([42.0 + t * np.cos(np.radians(angle_deg)), t * np.sin(np.radians(angle_deg))])
        return [np.column_stack([t, np.zeros(40)]), second]

    assert len(join_chains(bent(10.0), max_gap_px=5.0)) == 1
    assert len(join_chains(bent(21.0), max_gap_px=5.0)) == 2  # beyond the default 20 degrees
    assert len(join_chains(bent(21.0), max_gap_px=5.0, max_angle_deg=22.0)) == 1


def test_fit_records_its_frame_and_noise_and_samples_a_tiny_curve_by_its_ends():
    rng = np.random.default_rng(10)
    u = np.arange(0.0, 400.0)
    points = np.column_stack([u, 30.0 + 0.2 * u + rng.normal(0.0, 0.5, 400)])
    fit = fit_seam(points, degree=1)
    assert fit.residual_rms_px == pytest.approx(0.5, rel=0.1)
    a = np.linspace(0.0, 1.5 * np.pi, 300)
    circle = np.column_stack([200 + 60 * np.cos(a), 150 + 60 * np.sin(a)])
    np.testing.assert_array_equal(fit_seam(circle).origin, circle[0])
    tiny = fit_seam(np.array([[0.0, 0.0], [0.4, 0.0], [0.8, 0.0]]))
    np.testing.assert_allclose(tiny.sample(1.0), [[0.0, 0.0], [0.8, 0.0]], atol=1e-9)


def test_spline_weights_are_tukeys_and_bad_priors_count_for_nothing():
    x = np.arange(0.0, 200.0)
    rng = np.random.default_rng(5)
    points = np.column_stack([x, 20.0 + 0.3 * x + rng.normal(0.0, 0.3, 200)])
    prior = np.ones(200)
    prior[:10] = -1.0  # negative priors are clipped to 0
    curve = fit_spline_curve(points, weights=prior, smoothing_px=0.5 * 60.0)
    assert np.all(curve.weights[:10] == 0.0)
    assert np.all((curve.weights >= 0.0) & (curve.weights <= 1.0))  # the biweight, (1 - u^2)^2 inside |u| < 1
    farther = np.abs(curve.residuals[10:]).argsort()
    assert curve.weights[10:][farther[0]] >= curve.weights[10:][farther[-1]]
    assert fit_spline_curve(points, smoothing_px=0.5).residual_rms_px < 0.5  # half a pixel is a valid setting
    none = fit_spline_curve(points, weights=np.zeros(200))
    assert none.residual_rms_px == np.inf
    sampled, _ = fit_spline_curve(points).sample(2.0)
    np.testing.assert_allclose(np.linalg.norm(np.diff(sampled, axis=0), axis=1), 2.0, rtol=1e-2)


def test_junction_row_median_is_numpys_median_along_rows():
    from pipeline.stages.junction import _row_median

    rng = np.random.default_rng(7)
    for columns in (1, 2, 31, 32):
        values = np.round(rng.normal(100.0, 20.0, (50, columns)), 1)  # ties, as grey levels have
        np.testing.assert_array_equal(_row_median(values), np.median(values, axis=1))
    with_nan = rng.normal(0.0, 1.0, (6, 9))
    with_nan[2, 4] = np.nan
    np.testing.assert_array_equal(_row_median(with_nan), np.median(with_nan, axis=1))


def test_spline_evaluation_in_c_has_numpys_bits_inside_beyond_and_at_nan():
    """SplineCurve's points and derivatives come from one C pass (pipeline/_native.c spline_at); the NumPy
    formulation it replaced (basis per interval, design times coefficients) gives the same bits, for
    parameters inside the knots, beyond them (the end cubics carried on), and NaN or infinite, wherever
    NumPy's cube is libm's pow."""
    from pipeline.stages.spline import SplineCurve, _at_reference

    import ctypes
    import ctypes.util

    # The C calls libm's pow for the cube, as NumPy's power does unless it is vectorised with
    # another pow (AVX-512 builds): there the two may differ in the last bit, and are compared
    # to 1e-12 instead.
    libm = ctypes.CDLL(ctypes.util.find_library("m"))
    libm.pow.restype, libm.pow.argtypes = ctypes.c_double, [ctypes.c_double, ctypes.c_double]
    probe = np.random.default_rng(12).random(2000)
    exact = all(libm.pow(v, 3.0) == c for v, c in zip(probe, probe ** 3))
    rng = np.random.default_rng(11)
    for trial in range(60):
        n_intervals = int(rng.integers(1, 40))
        spacing = float(rng.uniform(0.5, 30.0))
        curve = SplineCurve(coef=rng.normal(0.0, 100.0, (n_intervals + 3, 2)), knot_spacing_px=spacing,
                            t_range=np.array([0.0, n_intervals * spacing]), residual_rms_px=0.0,
                            weights=np.ones(1), residuals=np.zeros(1), params=np.zeros(1))
        t = rng.uniform(-3.0 * spacing, (n_intervals + 3) * spacing, int(rng.integers(1, 400)))
        if trial % 6 == 0:
            t[: min(3, len(t))] = [np.nan, np.inf, -np.inf][: min(3, len(t))]
        for derivative in (False, True):
            with np.errstate(invalid="ignore"):
                fast, reference = curve._at(t, derivative), _at_reference(curve, t, derivative)
            if exact:
                assert np.array_equal(fast, reference, equal_nan=True)
            else:
                np.testing.assert_allclose(fast, reference, rtol=1e-12, atol=1e-9)
    # A scalar parameter, as the detector passes one.
    assert curve.evaluate(0.5 * spacing).shape == (1, 2)
