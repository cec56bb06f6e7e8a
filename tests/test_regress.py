"""The regression guard: `compare` on known numbers (quick) and the full suite (marker `regress`)."""

import pytest

from bogie_sim.regress import BASELINE, TOLERANCES, compare, main_regress


def _entry(**overrides):
    entry = {"found": True, "cte_rmse_mm": 0.5, "cte_p95_mm": 0.8, "cte_max_mm": 1.0, "vision_cte_max_mm": 1.0,
             "gap_err_rmse_mm": 0.3, "coverage": 0.99}
    entry.update(overrides)
    return entry


def test_compare_passes_within_tolerance_and_names_each_regression():
    baseline = {"a": _entry(), "b": _entry()}
    abs_tol, rel_tol, _ = TOLERANCES["cte_max_mm"]
    allowed = max(abs_tol, rel_tol * 1.0)
    assert compare({"a": _entry(cte_max_mm=1.0 + 0.9 * allowed), "b": _entry(cte_rmse_mm=0.1)}, baseline) == []
    problems = compare({"a": _entry(cte_max_mm=1.0 + 1.1 * allowed), "b": _entry(found=False)}, baseline)
    assert len(problems) == 2
    assert problems[0].startswith("a: cte_max_mm") and problems[1] == "b: seam no longer found"
    assert compare({"a": _entry(coverage=0.9), "b": _entry()}, baseline)[0].startswith("a: coverage")
    assert compare({"a": _entry()}, baseline) == ["b: missing from the current run"]


@pytest.mark.regress
@pytest.mark.parametrize("method", ["paper", "robust"])
def test_regress_passes_on_the_baseline(method):
    assert BASELINE.exists(), "create it with `bogie-sim regress --update`"
    assert main_regress(BASELINE, method=method) == 0


@pytest.mark.regress
def test_regress_fails_on_a_degraded_pipeline_parameter():
    # One small median pass instead of the paper's two 10x10 ones leaves the
    # raking-light texture in the edge image: a deliberately worse setting
    # that the guard must catch.
    assert main_regress(BASELINE, method="paper", params={"median_size": 4, "median_passes": 1}) == 1
