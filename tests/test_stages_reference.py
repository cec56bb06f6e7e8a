"""Stage functions against an independent reference: an analytic answer, SciPy / scikit-image, or the
formula the docstring states written out in NumPy. Small arrays, no renders (issue 18: the stages'
mutation score, `python tools/mutation.py pipeline/stages`)."""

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
    with pytest.raises(ValueError, match="beta"):
        hough_peaks(acc, rhos, thetas, beta=0.0)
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
    # Tangent: perpendicular to the radius, in the direction of travel.
    mid = fit.tangent(np.array([0.5]))[0]
    np.testing.assert_allclose(mid, [-np.sin(0.75 * np.pi), np.cos(0.75 * np.pi)], atol=0.02)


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
