"""Stage-level tests of the paper's detector on small synthetic arrays whose answer is known."""

import numpy as np
import pytest
from scipy import ndimage

from pipeline.stages.background import boundary_polygon, prune_inconsistent, side_line_test
from pipeline.stages.edges import adaptive_binary, dilate_erode, sobel_magnitude
from pipeline.stages.fit import fit_seam
from pipeline.stages.grey import to_grey
from pipeline.stages.hough import HoughLines, hough_lines
from pipeline.stages.median import median_fast, median_passes, median_reference
from pipeline.stages.profile import gap_width, normal_profiles, normals_of
from pipeline.stages.skeleton import join_chains, skeleton_paths, split_at_corners


# ---------------------------------------------------------------- grey (eq. 1)
def test_grey_uses_paper_weights_exactly():
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (37, 53, 3), dtype=np.uint8)
    expected = np.floor((3.0 * rgb[..., 0] + 6.0 * rgb[..., 1] + rgb[..., 2]) / 10.0 + 0.5)
    np.testing.assert_array_equal(to_grey(rgb), expected.astype(np.uint8))


def test_grey_rejects_float_input():
    with pytest.raises(TypeError, match="uint8"):
        to_grey(np.zeros((4, 4, 3)))


# ------------------------------------------------------------ median (exact)
@pytest.mark.parametrize("shape", [(1, 1), (5, 7), (10, 10), (23, 41), (64, 48)])
@pytest.mark.parametrize("size", [1, 2, 3, 4, 10, 11])
def test_fast_median_matches_scipy_pixel_for_pixel(shape, size):
    rng = np.random.default_rng(hash((shape, size)) % 2**32)
    image = rng.integers(0, 256, shape, dtype=np.uint8)
    np.testing.assert_array_equal(median_fast(image, size), median_reference(image, size))


def test_fast_median_matches_scipy_on_a_textured_frame_twice():
    from bogie_sim.bench.synthetic import make_scene

    grey = to_grey(make_scene(width=320, height=240, seed=3).rgb)
    fast = median_passes(grey, 10, 2, "fast")
    ref = median_passes(grey, 10, 2, "reference")
    np.testing.assert_array_equal(fast, ref)


def test_median_window_of_even_size_is_offset_minus5_to_plus4():
    # A bright 6x6 block at rows/cols 20..25: the upper median (rank 50 of 100)
    # is bright exactly where at least 50 of the window's pixels are bright.
    image = np.zeros((48, 48), np.uint8)
    image[20:26, 20:26] = 200
    out = median_fast(image, 10)
    count = ndimage.correlate((image > 0).astype(int), np.ones((10, 10), int), mode="reflect", origin=(-1, -1))
    np.testing.assert_array_equal(out > 0, count > 50)
    np.testing.assert_array_equal(out, median_reference(image, 10))


# ---------------------------------------------------------- edges and Hough
def _step_image(h=120, w=160, left=100, right=130, noise=4.0, seed=0):
    rng = np.random.default_rng(seed)
    image = np.full((h, w), float(left))
    image[:, w // 2:] = right
    image += rng.normal(0, noise, image.shape)
    return np.clip(np.rint(image), 0, 255).astype(np.uint8)


def test_hough_finds_a_vertical_step_edge():
    image = median_passes(_step_image(), 10, 2)
    magnitude = sobel_magnitude(image)
    binary = dilate_erode(adaptive_binary(magnitude, 31, 3.0 * np.median(magnitude) + 1.0), 3)
    lines = hough_lines(binary, beta=0.5, theta_step_deg=1.0)
    assert len(lines) >= 1
    # The strongest line is u = 79.5 (between the two grey levels): theta 0, rho ~ 79.5.
    theta, rho = lines.theta[0], lines.rho[0]
    if theta > np.pi / 2:
        theta, rho = theta - np.pi, -rho
    assert abs(np.degrees(theta)) <= 1.0
    assert abs(rho - 79.5) <= 2.0
    assert lines.threshold == pytest.approx(0.5 * lines.h_max)


def _single_line(rho, theta):
    return HoughLines(np.array([rho]), np.array([theta]), np.array([100]), 100, 50.0)


def test_side_line_test_keeps_a_step_between_two_grey_levels():
    image = median_passes(_step_image(), 10, 2)
    binary = np.zeros(image.shape, np.uint8)
    binary[:, 79:81] = 255
    (test,) = side_line_test(image, binary, _single_line(79.5, 0.0), offset_px=8, t2=0.05,
                             min_support_px=50, max_break_px=5, mode="relative")
    assert test.boundary, test.reason
    assert test.d == pytest.approx(30 / 255, abs=0.02)  # eq. 5 on eq. 4's normalised means
    # Plate (brighter) side is +normal here: u cos(0) > rho.
    assert test.inside_sign == 1


def test_side_line_test_rejects_a_line_across_uniform_texture():
    rng = np.random.default_rng(1)
    image = np.clip(rng.normal(110, 12, (120, 160)), 0, 255).astype(np.uint8)
    image = median_passes(image, 10, 2)
    binary = np.zeros(image.shape, np.uint8)
    binary[:, 79:81] = 255
    (test,) = side_line_test(image, binary, _single_line(79.5, 0.0), offset_px=8, t2=0.05,
                             min_support_px=50, max_break_px=5, mode="relative")
    assert not test.boundary
    assert "T2" in test.reason


def test_side_line_test_rejects_a_dark_gap_between_two_plates():
    # Table (100) round two plates (120 and 126) with a 4 px dark gap between them.
    image = np.full((160, 200), 100, np.uint8)
    image[20:140, 20:98] = 120
    image[20:140, 102:180] = 126
    image[20:140, 98:102] = 50
    binary = np.zeros(image.shape, np.uint8)
    binary[20:140, 98:102] = 255
    (test,) = side_line_test(image, binary, _single_line(99.5, 0.0), offset_px=8, t2=0.02,
                             min_support_px=50, max_break_px=5, mode="relative")
    assert not test.boundary
    assert "dark line" in test.reason
    # No other edge, and neither plate (20 and 26 above it) like the table: taken for a gap, and said so.
    assert test.rule == "dark_line_no_evidence" and "no other edges" in test.reason


def test_side_line_test_keeps_a_shadowed_outer_edge():
    # A plate (120) on the table (100) with a dark shadow band along its edge.
    image = np.full((160, 200), 100, np.uint8)
    image[:, 100:] = 120
    image[:, 92:100] = 40
    image[:, 190:] = 100  # the table again at the far border
    binary = np.zeros(image.shape, np.uint8)
    binary[:, 99:101] = 255
    (test,) = side_line_test(image, binary, _single_line(99.5, 0.0), offset_px=8, t2=0.05,
                             min_support_px=50, max_break_px=5, mode="relative")
    assert test.boundary, test.reason
    assert test.inside_sign == 1


def test_boundaries_cut_the_image_to_the_workpiece_and_inconsistent_ones_go():
    image = np.full((200, 300), 100, np.uint8)
    image[50:150, 60:240] = 130
    binary = np.zeros(image.shape, np.uint8)
    binary[49:51, 60:240] = binary[149:151, 60:240] = 255
    binary[50:150, 59:61] = binary[50:150, 239:241] = 255
    lines = HoughLines(np.array([49.5, 149.5, 59.5, 239.5]), np.array([np.pi / 2] * 2 + [0.0] * 2),
                       np.array([180, 180, 100, 100]), 180, 54.0)
    tests = side_line_test(image, binary, lines, offset_px=6, t2=0.05, min_support_px=50, max_break_px=5,
                           mode="relative")
    assert all(t.boundary for t in tests)
    poly = boundary_polygon(tests, image.shape)
    assert poly[:, 0].min() == pytest.approx(59.5) and poly[:, 0].max() == pytest.approx(239.5)
    assert poly[:, 1].min() == pytest.approx(49.5) and poly[:, 1].max() == pytest.approx(149.5)
    # A fifth "boundary" through the middle has two of the others on its outer side.
    from dataclasses import replace

    fake = replace(tests[0], rho=100.0, segment=np.array([[60.0, 100.0], [239.0, 100.0]]), votes=50)
    pruned = prune_inconsistent(tests + [fake], tolerance_px=6)
    assert not pruned[-1].boundary
    assert all(t.boundary for t in pruned[:4])


# ------------------------------------------------------------ skeleton and fit
@pytest.mark.parametrize("vertex_u", [200.0, 120.0])
def test_fit_recovers_a_known_parabola(vertex_u):
    u = np.arange(0.0, 400.0)
    v = 100.0 + 0.002 * (u - vertex_u) ** 2
    rng = np.random.default_rng(0)
    points = np.column_stack([u, np.rint(v + rng.normal(0, 0.3, len(u)))])  # pixel-quantised skeleton
    fit = fit_seam(points)
    if vertex_u == 200.0:
        # Symmetric about the chord's middle (the bogie's parabolic profile): exactly degree 2.
        assert fit.degree == 2
    else:
        # Off-centre, a parabola is not a polynomial in the tilted chord frame; a low degree still fits it.
        assert fit.degree <= 4
    sample = fit.sample(1.0)
    truth = 100.0 + 0.002 * (sample[:, 0] - vertex_u) ** 2
    assert np.sqrt(np.mean((sample[:, 1] - truth) ** 2)) < 0.15
    assert np.abs(sample[:, 1] - truth).max() < 0.5
    assert fit_seam(points, degree=2).degree == 2


def test_fit_straight_line_at_an_angle_is_degree_one():
    t = np.arange(0.0, 300.0)
    points = np.rint(np.column_stack([20 + t * np.cos(0.6), 40 + t * np.sin(0.6)]))
    fit = fit_seam(points)
    assert fit.degree == 1
    assert fit.residual_rms_px < 0.5


def test_skeleton_paths_orders_a_curve_and_drops_spurs():
    skel = np.zeros((100, 200), bool)
    u = np.arange(10, 190)
    v = np.rint(50 + 0.002 * (u - 100) ** 2).astype(int)
    skel[v, u] = True
    skel[30:50, 100] = True  # a 20 px spur
    (chain,) = skeleton_paths(skel, min_length_px=50)
    assert len(chain) >= 175
    assert np.all(np.abs(np.diff(chain[:, 0])) <= 1)
    assert {chain[0, 0], chain[-1, 0]} == {10.0, 189.0}
    # Every chain point is a skeleton pixel, (u, v) = (column, row): a chain shifted by one pixel
    # survived mutation testing (issue 18).
    assert skel[chain[:, 1].astype(int), chain[:, 0].astype(int)].all()


def test_split_at_corners_and_join_chains():
    a = np.column_stack([np.arange(0.0, 100.0), np.full(100, 50.0)])
    b = np.column_stack([np.full(60, 99.0), np.arange(51.0, 111.0)])
    parts = split_at_corners(np.vstack([a, b]))
    assert sorted(len(p) for p in parts)[-1] >= 95 and len(parts) == 2
    left = a[:45]
    right = a[55:]
    joined = join_chains([right, left], max_gap_px=15)
    assert len(joined) == 1 and len(joined[0]) == 90


def test_gap_width_from_band_area():
    # A blurred 3 px dark gap: the area method recovers its width.
    image = np.full((60, 200), 120.0, np.float32)
    image[:, 98:101] = 40.0
    image = ndimage.gaussian_filter(image, 0.7)
    points = np.column_stack([np.full(40, 99.0), np.arange(10.0, 50.0)])
    offsets, profiles = normal_profiles(image, points, normals_of(points), 10.0, 0.25)
    width, _ = gap_width(offsets, profiles, (5.0, 10.0))
    assert np.median(width) == pytest.approx(3.0, abs=0.3)


def _join_chains_pair_by_pair(chains, max_gap_px, max_angle_deg=20.0, reach_px=15):
    """The reference: every pair of ends tried one by one, the closest joined first (the loop join_chains replaces)."""
    def out_of(chain, at_start):
        k = min(reach_px, len(chain) - 1)
        vec = chain[0] - chain[k] if at_start else chain[-1] - chain[-1 - k]
        return vec / max(np.linalg.norm(vec), 1e-9)

    chains = [np.asarray(c, dtype=np.float64) for c in chains]
    cos_limit = np.cos(np.radians(max_angle_deg))
    while len(chains) > 1:
        best = None
        for i, a in enumerate(chains):
            for j, b in enumerate(chains):
                if i == j:
                    continue
                for a_start in (False, True):
                    for b_start in (True, False):
                        step = (b[0] if b_start else b[-1]) - (a[0] if a_start else a[-1])
                        gap = float(np.linalg.norm(step))
                        out_a, into_b = out_of(a, a_start), -out_of(b, b_start)
                        if gap > max_gap_px or np.dot(out_a, into_b) < cos_limit:
                            continue
                        if gap > 1.0 and np.dot(step / gap, out_a) < cos_limit:
                            continue
                        if best is None or gap < best[0]:
                            best = (gap, i, j, a_start, b_start)
        if best is None:
            break
        _, i, j, a_start, b_start = best
        joined = np.vstack([chains[i][::-1] if a_start else chains[i], chains[j] if b_start else chains[j][::-1]])
        chains = [c for k, c in enumerate(chains) if k not in (i, j)] + [joined]
    chains.sort(key=len, reverse=True)
    return chains


def test_join_chains_joins_what_the_pair_by_pair_reference_joins():
    # Broken lines in every direction, reversed pieces, near misses and clutter: the array version
    # must make the same joins in the same order as trying every pair of ends in turn.
    rng = np.random.default_rng(7)
    for trial in range(40):
        chains = []
        for _ in range(rng.integers(1, 6)):
            angle = rng.uniform(0, np.pi)
            direction = np.array([np.cos(angle), np.sin(angle)])
            start = rng.uniform(0, 300, 2)
            cuts = np.sort(rng.choice(np.arange(5, 195), size=rng.integers(0, 4), replace=False))
            pieces = np.split(start + np.arange(200.0)[:, None] * direction + rng.normal(0, 0.4, (200, 2)), cuts)
            for piece in pieces:
                gap = int(rng.integers(0, 12))
                piece = piece[gap:]
                if len(piece) >= 2:
                    chains.append(piece[::-1] if rng.random() < 0.5 else piece)
        chains += [rng.uniform(0, 300, (int(rng.integers(2, 30)), 2)) for _ in range(rng.integers(0, 4))]
        expected = _join_chains_pair_by_pair(chains, max_gap_px=15.0)
        got = join_chains(chains, max_gap_px=15.0)
        assert len(got) == len(expected), trial
        for g, e in zip(got, expected):
            np.testing.assert_array_equal(g, e)
    assert join_chains([], 10.0) == [] and len(join_chains([np.zeros((3, 2))], 10.0)) == 1
