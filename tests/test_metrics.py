"""Metrics on synthetic traces whose answers are known (bogie_sim.trials.metrics)."""

from __future__ import annotations

import types

import numpy as np
import pytest

from bogie_sim.trials import metrics

RATE_HZ = 200.0
SPEED = 8.0  # mm/s


def make_truth(points_mm, gap_mm=1.5, step_mm=0.5):
    """A GroundTruth stand-in: centreline (N, 3) in metres, resampled to ``step_mm``."""
    points_mm = np.asarray(points_mm, dtype=float)
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points_mm, axis=0).T))])
    s = np.linspace(0.0, arc[-1], int(round(arc[-1] / step_mm)) + 1)
    xy = np.column_stack([np.interp(s, arc, points_mm[:, 0]), np.interp(s, arc, points_mm[:, 1])])
    gap = np.broadcast_to(np.asarray(gap_mm(s) if callable(gap_mm) else gap_mm, float), s.shape)
    return types.SimpleNamespace(centreline_m=np.column_stack([xy, np.full(len(s), 10.0)]) * 1e-3,
                                 gap_width_m=gap * 1e-3, surface_z_m=0.01)


def make_trace(points_mm, welding=None, speed=SPEED):
    """A Trace stand-in moving through ``points_mm`` at ``speed``, sampled at RATE_HZ."""
    points_mm = np.asarray(points_mm, dtype=float)
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points_mm, axis=0).T))])
    t = np.arange(0.0, arc[-1] / speed + 1e-9, 1.0 / RATE_HZ)
    s = t * speed
    xy = np.column_stack([np.interp(s, arc, points_mm[:, 0]), np.interp(s, arc, points_mm[:, 1])])
    welding = np.ones(len(t), bool) if welding is None else welding(s)
    return types.SimpleNamespace(t=t, commanded_mm=xy.copy(), actual_mm=xy, welding=welding)


STRAIGHT = np.array([[-150.0, 0.0], [150.0, 0.0]])  # 300 mm along +x


def circle(radius, start_deg, stop_deg, count=2000, centre=(0.0, 0.0)):
    a = np.radians(np.linspace(start_deg, stop_deg, count))
    return np.column_stack([centre[0] + radius * np.cos(a), centre[1] + radius * np.sin(a)])


# ------------------------------------------------------------- cross track
@pytest.mark.parametrize("offset", [0.0, 0.4, 1.5, -2.0])
def test_offset_trace_has_cte_equal_to_offset(offset):
    truth = make_truth(STRAIGHT)
    trace = make_trace(STRAIGHT + [0.0, offset])
    result = metrics.score_trial(trace, truth)
    for key in ("cte_rmse_mm", "cte_p95_mm", "cte_max_mm", "cte_mean_mm"):
        assert result[key] == pytest.approx(abs(offset), abs=1e-9), key
    assert result["y_err_mean_mm"] == pytest.approx(offset, abs=1e-9)
    assert result["y_err_rms_mm"] == pytest.approx(abs(offset), abs=1e-9)
    assert result["x_err_max_mm"] == pytest.approx(0.0, abs=1e-9)


def test_offset_on_a_curve_is_exact_not_vertex_distance():
    radius, offset = 80.0, 1.0
    truth = make_truth(circle(radius, -60, 60), step_mm=1.0)  # 1 mm chords: sagitta 1.6 um
    trace = make_trace(circle(radius + offset, -55, 55))
    result = metrics.score_trial(trace, truth)
    # Chords lie inside the circle by up to their sagitta; the distance to the
    # nearest *vertex* would be off by up to sqrt(1 + 0.5^2) - 1 = 0.12 mm.
    sagitta = 1.0 ** 2 / (8 * radius)
    assert result["cte_max_mm"] == pytest.approx(offset, abs=1.1 * sagitta)
    assert result["cte_mean_mm"] == pytest.approx(offset, abs=1.1 * sagitta)


def test_projection_matches_brute_force_point_to_segment():
    rng = np.random.default_rng(3)
    line = circle(60.0, 0, 200, count=300) + rng.normal(0, 0.2, (300, 2))
    points = rng.uniform(-90, 90, (3000, 2))
    a, b = line[:-1], line[1:]
    d = b - a
    t = np.clip(np.einsum("mkj,kj->mk", points[:, None] - a, d) / np.einsum("kj,kj->k", d, d), 0, 1)
    brute = np.linalg.norm(points[:, None] - (a + t[..., None] * d), axis=-1).min(axis=1)
    np.testing.assert_allclose(metrics.cross_track_error(points, line, extend_ends=False), brute, atol=1e-9)


def test_cross_track_is_across_the_seam_beyond_its_ends():
    """A torch on the seam's line but short of its start (servo lag) is not off the seam."""
    truth = make_truth(STRAIGHT)
    trace = make_trace(np.array([[-160.0, 0.5], [160.0, 0.5]]))  # 10 mm past both ends
    result = metrics.score_trial(trace, truth)
    assert result["cte_max_mm"] == pytest.approx(0.5, abs=1e-9)
    assert result["overrun_mm"] == pytest.approx(10.0, abs=1e-9)
    assert result["coverage"] == pytest.approx(1.0)
    plain = metrics.cross_track_error([[-160.0, 0.5]], STRAIGHT, extend_ends=False)
    assert plain[0] == pytest.approx(np.hypot(10.0, 0.5))


def test_signed_errors_and_profile_for_figures():
    truth = make_truth(STRAIGHT)
    left = make_trace(STRAIGHT + [0.0, 1.0])
    profile = metrics.error_profile(left, truth)
    assert set(profile) == {"arc_mm", "x_err_mm", "y_err_mm", "cte_mm", "t_s"}
    assert np.all(np.diff(profile["arc_mm"]) > 0) and profile["arc_mm"][0] == pytest.approx(0.0)
    np.testing.assert_allclose(profile["cte_mm"], 1.0)  # left of the seam direction: positive
    np.testing.assert_allclose(profile["y_err_mm"], 1.0)
    # report.py passes the welding points as an array
    as_array = metrics.error_profile(left.actual_mm[left.welding], truth)
    np.testing.assert_allclose(as_array["x_err_mm"], profile["x_err_mm"])
    right = metrics.error_profile(STRAIGHT + [0.0, -1.0], truth)
    np.testing.assert_allclose(right["cte_mm"], -1.0)


def test_x_and_y_error_on_a_diagonal():
    seam = np.array([[0.0, 0.0], [100.0, 100.0]])
    normal = np.array([-1.0, 1.0]) / np.sqrt(2)
    result = metrics.score_trial(make_trace(seam + 2.0 * normal), make_truth(seam))
    assert result["cte_max_mm"] == pytest.approx(2.0, abs=1e-9)
    assert result["x_err_mean_mm"] == pytest.approx(-np.sqrt(2), abs=1e-9)
    assert result["y_err_mean_mm"] == pytest.approx(np.sqrt(2), abs=1e-9)


def test_only_welding_samples_count():
    truth = make_truth(STRAIGHT)
    # Approach from far away (not welding) then weld on the seam.
    path = np.vstack([[[-150.0, -200.0]], STRAIGHT])
    trace = make_trace(path, welding=lambda s: s >= 200.0)
    result = metrics.score_trial(trace, truth)
    assert result["cte_max_mm"] == pytest.approx(0.0, abs=1e-9)
    assert result["coverage"] == pytest.approx(1.0, abs=2e-3)


# ---------------------------------------------------------------- coverage
def test_trace_that_stops_halfway_covers_half():
    truth = make_truth(STRAIGHT)
    trace = make_trace(np.array([[-150.0, 0.0], [0.0, 0.0]]))
    assert metrics.score_trial(trace, truth)["coverage"] == pytest.approx(0.5, abs=1e-3)


def test_back_and_forth_does_not_count_twice():
    truth = make_truth(STRAIGHT)
    # 0 -> 200 -> 0 -> 200 mm along the seam: 600 mm travelled, 200 mm covered.
    there_and_back = np.array([[-150.0, 0.0], [50.0, 0.0], [-150.0, 0.0], [50.0, 0.0]])
    assert metrics.coverage(make_trace(there_and_back), truth) == pytest.approx(200 / 300, abs=1e-3)
    # Weaving back and forth while advancing still reaches the end once.
    weave = np.array([[-150.0, 0.0], [0.0, 0.0], [-100.0, 0.0], [150.0, 0.0]])
    assert metrics.coverage(make_trace(weave), truth) == pytest.approx(1.0, abs=1e-3)


def test_coverage_ignores_samples_off_the_seam_and_arc_off_stretches():
    truth = make_truth(STRAIGHT)
    # Welding 5 mm beside the seam (beyond the 3 mm tolerance): nothing covered.
    assert metrics.coverage(make_trace(STRAIGHT + [0.0, 5.0]), truth) == 0.0
    # Arc off between 100 and 200 mm: the stretch is not covered.
    trace = make_trace(STRAIGHT, welding=lambda s: (s < 100.0) | (s >= 200.0))
    assert metrics.coverage(trace, truth) == pytest.approx(200 / 300, abs=1e-3)


def test_late_start_and_reverse_direction():
    truth = make_truth(STRAIGHT)
    late = make_trace(np.array([[-50.0, 0.0], [150.0, 0.0]]))
    assert metrics.coverage(late, truth) == pytest.approx(200 / 300, abs=1e-3)
    reverse = make_trace(STRAIGHT[::-1])
    assert metrics.coverage(reverse, truth) == pytest.approx(1.0, abs=1e-3)


# ------------------------------------------------------------ speed and gap
def test_speed_error_of_a_trace_at_known_speed():
    truth = make_truth(STRAIGHT)
    trace = make_trace(STRAIGHT, speed=6.0)
    path = types.SimpleNamespace(points_mm=STRAIGHT, welding=np.ones(2, bool),
                                 gap_width_mm=np.full(2, 1.5), travel_speed_mm_s=8.0)
    result = metrics.score_trial(trace, truth, path)
    assert result["speed_mean_mm_s"] == pytest.approx(6.0, rel=1e-9)
    assert result["speed_err_mm_s"] == pytest.approx(-2.0, rel=1e-9)
    assert result["speed_err_pct"] == pytest.approx(-25.0, rel=1e-9)
    # Without a path the commanded trace gives the commanded speed.
    assert metrics.score_trial(trace, truth)["speed_err_mm_s"] == pytest.approx(0.0, abs=1e-9)


def test_gap_error_against_truth_at_nearest_point():
    truth = make_truth(STRAIGHT, gap_mm=lambda s: 1.0 + s / 300.0)  # 1 -> 2 mm along the seam
    x = np.arange(-150.0, 150.01, 1.0)
    planned_gap = 1.0 + (x + 150.0) / 300.0 + 0.2
    path = types.SimpleNamespace(points_mm=np.column_stack([x, 0 * x + 0.5]), welding=np.ones(len(x), bool),
                                 gap_width_mm=planned_gap, travel_speed_mm_s=8.0)
    result = metrics.score_trial(make_trace(STRAIGHT), truth, path, detected_mm=path.points_mm,
                              detected_gap_mm=planned_gap - 0.2)
    assert result["gap_err_rmse_mm"] == pytest.approx(0.2, abs=1e-9)
    assert result["gap_err_mean_mm"] == pytest.approx(0.2, abs=1e-9)
    assert result["vision_gap_err_rmse_mm"] == pytest.approx(0.0, abs=1e-9)
    assert result["vision_cte_max_mm"] == pytest.approx(0.5, abs=1e-9)
    assert result["vision_coverage"] == pytest.approx(1.0, abs=1e-3)
    # The torch on the true seam is 0.5 mm off the planned path.
    assert result["tracking_cte_rmse_mm"] == pytest.approx(0.5, abs=1e-9)


def test_gap_error_skips_lead_in_and_lead_out():
    truth = make_truth(STRAIGHT, gap_mm=2.0)
    x = np.arange(-160.0, 160.01, 1.0)
    on = np.abs(x) <= 150.0
    gap = np.where(on, 2.0, 9.0)  # lead points carry junk that must not count
    path = types.SimpleNamespace(points_mm=np.column_stack([x, 0 * x]), welding=on, gap_width_mm=gap,
                                 travel_speed_mm_s=8.0)
    assert metrics.score_trial(make_trace(STRAIGHT), truth, path)["gap_err_max_mm"] == pytest.approx(0.0)


# -------------------------------------------------------------- the record
def test_evaluate_returns_flat_floats_with_the_contract_keys():
    truth = make_truth(STRAIGHT)
    result = metrics.score_trial(make_trace(STRAIGHT), truth)
    assert all(isinstance(v, float) for v in result.values())
    # Exactly the keys score_trial's docstring and docs/contracts.md name (a renamed key is a
    # record nobody reads: mutation testing found them unchecked).
    stats = ("rmse", "p95", "max", "mean")
    expected = ({f"cte_{k}_mm" for k in stats} | {f"{a}_err_{k}_mm" for a in "xy" for k in ("rms", "max", "mean")}
                | {"coverage", "overrun_mm", "speed_mean_mm_s", "speed_cmd_mm_s", "speed_err_mm_s", "speed_err_pct",
                   "welding_time_s", "vision_overrun_mm", "vision_coverage"}
                | {f"{p}_{k}_mm" for p in ("gap_err", "vision_gap_err") for k in ("rmse", "mean", "max")}
                | {f"{p}_cte_{k}_mm" for p in ("tracking", "vision") for k in stats})
    assert set(result) == expected
    detected = metrics.score_trial(make_trace(STRAIGHT), truth, detected_mm=make_trace(STRAIGHT).actual_mm)
    assert set(detected) == expected and detected["vision_coverage"] == pytest.approx(1.0)
    # Without a path or a detection those are not measured: NaN (null in JSON).
    assert np.isnan(result["tracking_cte_max_mm"]) and np.isnan(result["vision_cte_rmse_mm"])


def test_trace_that_never_welds():
    truth = make_truth(STRAIGHT)
    trace = make_trace(STRAIGHT, welding=lambda s: np.zeros(len(s), bool))
    result = metrics.score_trial(trace, truth)
    assert result["coverage"] == 0.0 and np.isnan(result["cte_rmse_mm"])
    assert np.isnan(result["speed_mean_mm_s"])


def test_malformed_input_says_what_was_expected():
    with pytest.raises(ValueError, match=r"expected shape \(N, 2\)"):
        metrics.cross_track_error(np.zeros((3, 4)), STRAIGHT)


# ------------------------------------------- what mutation testing found unchecked (issue 18)
def test_overrun_is_the_farther_of_the_two_ends():
    truth = make_truth(STRAIGHT)
    # 20 mm past the end only, then 15 mm before the start only.
    assert metrics.score_trial(make_trace([[-150.0, 0.0], [170.0, 0.0]]), truth)["overrun_mm"] == pytest.approx(20.0)
    assert metrics.score_trial(make_trace([[-165.0, 0.0], [150.0, 0.0]]), truth)["overrun_mm"] == pytest.approx(15.0)
    assert metrics.score_trial(make_trace([[-100.0, 0.0], [100.0, 0.0]]), truth)["overrun_mm"] == 0.0


def test_error_profile_components_beyond_the_ends_and_its_clock():
    truth = make_truth(STRAIGHT)
    # 1 mm left (+y) of the seam and 5 mm on past its end: the error is across the seam's
    # line, not to its end point, and x / y are the point minus the closest true point.
    trace = make_trace(np.array([[100.0, 1.0], [155.0, 1.0]]))
    profile = metrics.error_profile(trace, truth)
    np.testing.assert_allclose(profile["x_err_mm"], 0.0, atol=1e-9)
    np.testing.assert_allclose(profile["y_err_mm"], 1.0, atol=1e-9)
    np.testing.assert_allclose(profile["cte_mm"], 1.0, atol=1e-9)
    assert profile["arc_mm"][-1] == pytest.approx(305.0)
    np.testing.assert_array_equal(profile["t_s"], trace.t[trace.welding])
    diagonal = metrics.error_profile(np.array([[3.0, -1.0]]), np.array([[0.0, 0.0], [10.0, 10.0]]))
    # Closest point (1, 1): the error is (2, -2).
    assert diagonal["x_err_mm"][0] == pytest.approx(2.0) and diagonal["y_err_mm"][0] == pytest.approx(-2.0)


def test_mean_speed_skips_pairs_across_a_gap_in_the_mask():
    t = np.arange(6, dtype=float)
    x = np.array([0.0, 1.0, 2.0, 50.0, 51.0, 52.0])  # a jump of 48 mm between samples 2 and 3
    points = np.column_stack([x, np.zeros(6)])
    mask = np.array([True, True, True, False, True, True])
    # Pairs 0-1, 1-2 and 4-5: 3 mm in 3 s; the jump is not welding.
    assert metrics.mean_speed(t, points, mask) == pytest.approx(1.0)
    assert metrics.mean_speed(t, points) == pytest.approx(52.0 / 5.0)


def test_commanded_speed_is_measured_on_the_welding_samples_only():
    truth = make_truth(STRAIGHT)
    trace = make_trace(STRAIGHT, welding=lambda s: s < 150.0)
    # Commanded twice as fast after the welding stretch: not part of the weld.
    trace.commanded_mm = trace.commanded_mm.copy()
    tail = ~trace.welding
    trace.commanded_mm[tail, 0] += 2.0 * (trace.commanded_mm[tail, 0] - trace.commanded_mm[tail][0, 0])
    result = metrics.score_trial(trace, truth)
    assert result["speed_cmd_mm_s"] == pytest.approx(SPEED, rel=1e-6)


def test_vision_coverage_uses_the_tolerance_given():
    truth = make_truth(STRAIGHT)
    detected = make_trace(STRAIGHT).actual_mm + [0.0, 0.8]  # 0.8 mm off the seam everywhere, 0.04 mm apart
    loose = metrics.score_trial(make_trace(STRAIGHT), truth, detected_mm=detected, tolerance_mm=1.0)
    tight = metrics.score_trial(make_trace(STRAIGHT), truth, detected_mm=detected, tolerance_mm=0.5)
    assert loose["vision_coverage"] == pytest.approx(1.0) and tight["vision_coverage"] == 0.0


def test_in_view_keeps_the_longest_visible_stretch():
    truth = make_truth(STRAIGHT, gap_mm=lambda s: 1.0 + s / 300.0)
    n = len(truth.centreline_m)
    assert metrics.in_view(truth, None) is truth and metrics.in_view(truth, np.ones(n, bool)) is truth
    assert metrics.in_view(truth, np.zeros(n, bool)) is None
    visible = np.zeros(n, bool)
    visible[10:40] = True      # 30 stations
    visible[100:200] = True    # 100 stations: the longest
    visible[-5:] = True
    seen = metrics.in_view(truth, visible)
    assert (seen.first, seen.last) == (100, 199)
    np.testing.assert_array_equal(seen.centreline_m, truth.centreline_m[100:200])
    np.testing.assert_array_equal(seen.gap_width_m, truth.gap_width_m[100:200])
