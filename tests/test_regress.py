"""The regression guard: `compare` on known numbers (quick), the detector setting it runs and the command
line on a tiny scene (quick), and, behind the marker `regress` (`make regress`, CI's second step), every
method against the stored baseline and every degradation of the catalogue caught.

The marked tests share one render of each scene (a scene and seed render to the same bytes whatever the
detector: test_one_render_serves_every_detector), so the whole catalogue costs the detector, the plan and
the physics per method, not a render each.
"""

import json
import math

import pytest

import pipeline
from bogie_sim.cli.main import main
from bogie_sim.config import ConfigError
from bogie_sim.trials.regress import (BASELINE, DEGRADATIONS, REGRESS_DIR, TOLERANCES, compare, main_regress,
                                      read_baseline, run_regress_suite)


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
    assert problems[0].startswith("a: cte_max_mm") and problems[1].startswith("b: found true -> false")
    assert compare({"a": _entry(coverage=0.9), "b": _entry()}, baseline)[0].startswith("a: coverage")
    assert compare({"a": _entry()}, baseline) == ["b: missing from the current run"]


@pytest.mark.parametrize("metric", sorted(TOLERANCES))
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_compare_treats_a_non_finite_metric_as_a_regression(metric, bad):
    # NaN compares false with every bound: without an explicit check it would pass.
    problems = compare({"a": _entry(**{metric: bad})}, {"a": _entry()})
    assert len(problems) == 1 and problems[0].startswith(f"a: {metric}") and "not a finite number" in problems[0]
    problems = compare({"a": _entry()}, {"a": _entry(**{metric: bad})})
    assert len(problems) == 1 and "baseline" in problems[0] and "--update" in problems[0]


@pytest.fixture(scope="module")
def tiny_suite(tmp_path_factory):
    """One small regression scene whose own detector is robust, as every shipped scene's is."""
    folder = tmp_path_factory.mktemp("regress")
    (folder / "tiny.toml").write_text('name = "tiny"\nseed = 11\n[camera]\nwidth = 320\nheight = 240\n')
    return folder


@pytest.fixture(scope="module")
def tiny_frames():
    """The tiny scene's render, shared by this module's quick tests."""
    return {}


@pytest.mark.parametrize("method, params", [("paper", {"hough_beta": 0.5}), ("paper", DEGRADATIONS["paper"]),
                                            ("robust", DEGRADATIONS["robust"])])
def test_the_params_of_the_method_that_runs_apply_on_scenes_of_another_method(tiny_suite, tiny_frames, method,
                                                                              params):
    # At HEAD this raised "parameters of method 'robust'" before measuring anything (issue 18 item 1).
    results = run_regress_suite(method, params, folder=tiny_suite, progress=False, frames=tiny_frames)
    assert set(results) == {"tiny"} and set(TOLERANCES) <= set(results["tiny"])


def test_one_render_serves_every_detector(tiny_suite, tiny_frames):
    # What the marked tests rely on: a render another method's run left behind gives the very
    # numbers a fresh render does (the scene, the seed and the sensor noise drawn in order).
    shared = run_regress_suite("robust", folder=tiny_suite, progress=False, frames=tiny_frames)
    assert len(tiny_frames) == 1
    fresh_frames = {}
    fresh = run_regress_suite("robust", folder=tiny_suite, progress=False, frames=fresh_frames)
    assert fresh == shared and fresh["tiny"]["found"]
    (frame,) = fresh_frames.values()
    (kept,) = tiny_frames.values()
    assert frame is not kept and frame.rgb.tobytes() == kept.rgb.tobytes()


def test_a_param_the_method_does_not_have_is_one_line_before_any_scene_runs(tiny_suite, monkeypatch):
    import bogie_sim.trials.experiment as experiment

    monkeypatch.setattr(experiment, "run_trial", lambda *a, **k: pytest.fail("a scene ran"))
    with pytest.raises(ConfigError, match=r"--param median_passes=2: .*'median_passes'"):
        run_regress_suite("robust", {"median_passes": 2}, folder=tiny_suite, progress=False)


def test_every_method_has_a_baseline_and_a_degradation():
    # A method nobody guards is a method whose regressions pass CI.
    methods = set(pipeline.available_methods())
    assert set(read_baseline(BASELINE)["methods"]) == methods
    assert set(DEGRADATIONS) == methods
    scenes = {p.stem for p in REGRESS_DIR.glob("*.toml")}
    for method, entry in read_baseline(BASELINE)["methods"].items():
        assert set(entry["trials"]) == scenes, f"{method}: rerun `bogie-sim regress --method {method} --update`"


def test_the_command_fails_a_worse_setting_naming_the_scene_and_the_metric(tmp_path, capsys):
    # As a user runs it on a suite of their own: --update writes the baseline, a worse setting
    # exits 1 with one REGRESSION line per scene and metric. (The catalogue's degradations need the
    # full-size scenes: see the marked tests. Here a seam must span 95 % of the image diagonal, which
    # a seam across a 4:3 view cannot: the seam found at the default is lost.)
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    (scenes / "curved.toml").write_text('name = "curved"\nseed = 12\n[workpiece]\nprofile = "parabolic"\n'
                                        'curvature_per_m = 4.0\n[camera]\nwidth = 320\nheight = 240\n')
    base = ["regress", "--scenes", str(scenes), "--baseline", str(tmp_path / "baseline.json"), "--method", "robust"]
    assert main(base + ["--update"]) == 0
    assert set(json.loads((tmp_path / "baseline.json").read_text())["methods"]["robust"]["trials"]) == {"curved"}
    capsys.readouterr()
    assert main(base + ["--param", "min_seam_fraction=0.95"]) == 1
    out = capsys.readouterr().out
    lines = [line for line in out.splitlines() if line.startswith("REGRESSION ")]
    assert lines == ["REGRESSION curved: found true -> false (seam no longer found)"], out
    assert "regress: FAILED (1 scenes, 1 regressions)" in out


# ------------------------------------------------------------------ the marked suite (make regress)
@pytest.fixture(scope="session")
def shared_frames():
    """One render of each shipped regression scene for every marked test of the session."""
    return {}


@pytest.mark.regress
@pytest.mark.parametrize("method", sorted(pipeline.available_methods()))
def test_regress_passes_on_the_baseline(method, shared_frames):
    assert BASELINE.exists(), "create it with `bogie-sim regress --update`"
    assert main_regress(BASELINE, method=method, frames=shared_frames) == 0


# The scene each degradation was caught on when it was chosen (bogie_sim/trials/regress.py): tried
# first, so the test usually stops after one trial. Only the order: the others follow until one fails.
CAUGHT_ON = {"paper": "noisy_camera", "paper_plus": "hard_light", "robust": "many_scratches", "otsu": "bare_noisy",
             "roi_threshold": "parabolic"}


@pytest.mark.regress
@pytest.mark.parametrize("method", sorted(DEGRADATIONS))
def test_regress_fails_on_each_degradation_naming_scene_and_metric(method, shared_frames):
    # `bogie-sim regress` fails when `compare` finds one regression in any scene (each scene is
    # compared on its own), so the first scene that regresses proves the degradation is caught.
    baseline = read_baseline(BASELINE)["methods"][method]["trials"]
    scenes = sorted(p.stem for p in REGRESS_DIR.glob("*.toml"))
    for scene in sorted(scenes, key=lambda name: name != CAUGHT_ON.get(method)):
        current = run_regress_suite(method, DEGRADATIONS[method], progress=False, frames=shared_frames,
                                    scenes=[scene])
        problems = compare(current, {scene: baseline[scene]})
        if problems:
            break
    assert problems, f"{method} {DEGRADATIONS[method]}: no scene regressed"
    for line in problems:
        name, _, rest = line.partition(": ")
        assert name == scene and rest.split()[0] in set(TOLERANCES) | {"found"}, line
