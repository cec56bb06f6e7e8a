"""The paper's 8 tests at the resolution they are defined at (1280x960), vision only, default method.

Each test is rendered once, detected with ``pipeline.detect``'s default method and scored as
``bogie-sim reproduce --ablation`` and ``tune`` score the vision: the welding points planned
along the longest detected seam, on the plate plane, against the seam in view
(:func:`bogie_sim.trials.ablation.vision_scores`, :func:`~bogie_sim.trials.ablation.meets_bound`).
No physics. A 1280x960 render costs 5-35 s on this 2-core machine (quiet to busy), so the 8 are behind the marker
``regress`` (``make regress``, CI's second step), not in ``make test``; that the 8 shipped are the
8 measured is checked in both.
"""

import pytest

import pipeline
from bogie_sim.trials import metrics as metrics_mod
from bogie_sim.trials.ablation import meets_bound, vision_scores
from bogie_sim.trials.reproduce import PAPER_BOUND_MM, paper_suite
from bogie_sim.world import render
from bogie_sim.world import scene as scene_mod
from pipeline.methods import DEFAULT_METHOD

# Vision max cross-track error (mm) of `robust` (the default method) on each test at 1280x960,
# measured with exactly this test's computation (2026-12-16, issue 18). The README's
# `bogie-sim reproduce --method robust` table (vision max 0.02-1.02 mm, parabolic_2 the worst: its
# camera sees the lit far wall of the gap's wide end) agrees. Coverage measured 0.967-0.996.
MEASURED_VISION_MAX_MM = {"straight_1": 0.082, "straight_2": 0.060, "straight_3": 0.025, "straight_4": 0.034,
                          "parabolic_1": 0.017, "parabolic_2": 1.037, "parabolic_3": 0.254, "parabolic_4": 0.140}
# The bound: 3x the measured error, but never below half a pixel's footprint on the plate (~0.13 mm
# at 1280x960: a renderer or library that moves a rendered edge by a fraction of a pixel moves a
# 0.02 mm result by as much), and never above the paper's own bound (3 mm straight, 2 mm parabolic),
# the accuracy it promises. (The regress catalogue's `robust` degradation, a spline ten times stiffer,
# moves these clean scenes little: parabolic_1 0.017 -> 0.066 mm, straight_4 0.034 -> 0.028 mm.)
MARGIN = 3.0

SUITE = paper_suite()  # as shipped: 1280x960


def test_the_shipped_paper_tests_are_the_eight_measured_at_1280x960():
    assert [name for name, _ in SUITE] == list(MEASURED_VISION_MAX_MM)
    assert {(config.camera.width, config.camera.height) for _, config in SUITE} == {(1280, 960)}


@pytest.mark.regress
@pytest.mark.parametrize("name, config", SUITE, ids=[name for name, _ in SUITE])
def test_default_method_meets_its_measured_accuracy_on_each_paper_test(name, config):
    with scene_mod.build(config, config.seed) as scene:
        frame = render.capture(scene, "fixed")
        seen = metrics_mod.in_view(scene.truth, frame.seam_in_view) or scene.truth
        detection = pipeline.detect(frame.rgb, DEFAULT_METHOD)
        scores = vision_scores(scene, config, frame, detection, seen)
        footprint_mm = 1000.0 * frame.camera.footprint_m(scene.truth.surface_z_m)
    assert detection.found, f"{name}: {DEFAULT_METHOD} found no seam"
    error, coverage = scores["vision_cte_max_mm"], scores["vision_coverage"]
    paper = PAPER_BOUND_MM[config.workpiece.profile]
    assert 0.2 < footprint_mm < 0.3, footprint_mm  # the ~0.26 mm the scenes are laid out for
    bound = min(paper, max(MARGIN * MEASURED_VISION_MAX_MM[name], 0.5 * footprint_mm))
    assert error <= bound, (f"{name}: vision max CTE {error:.3f} mm > {bound:.3f} mm "
                            f"(measured {MEASURED_VISION_MAX_MM[name]})")
    # The reproduce report's test: found, coverage >= 95 % of the seam in view, within the paper's bound.
    assert meets_bound(detection.found, error, coverage, paper), f"{name}: coverage {coverage:.3f}"
