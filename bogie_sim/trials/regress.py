"""`bogie-sim regress`: a fixed suite of scenes compared with a stored baseline.

For someone changing the pipeline: run it before merging. Each metric may get
worse by at most its tolerance; the tolerances come from the physics of the
measurement (a fraction of the ~0.26 mm pixel footprint at 1280x960 plus a
relative margin), not from the baseline's own numbers. ``--update`` rewrites
the baseline after an intended change.
"""

from __future__ import annotations

import math
from pathlib import Path

from bogie_sim.config import ConfigError, load_experiment, with_detector
from bogie_sim.files import write_json_atomic
from bogie_sim.resources import experiment_path
from pipeline.methods import DEFAULT_METHOD

__all__ = ["REGRESS_DIR", "BASELINE", "TOLERANCES", "DEGRADATIONS", "regress_configs", "run_regress_suite",
           "scene_key", "compare", "main_regress"]

REGRESS_DIR = experiment_path("regress")
BASELINE = experiment_path("baseline.json")

# metric: (absolute tolerance, relative tolerance, direction). "lower" means
# smaller is better, so a rise beyond max(abs, rel * baseline) is a regression.
TOLERANCES = {
    "cte_rmse_mm": (0.15, 0.2, "lower"),
    "cte_p95_mm": (0.2, 0.2, "lower"),
    "cte_max_mm": (0.3, 0.25, "lower"),
    "vision_cte_max_mm": (0.3, 0.25, "lower"),
    "gap_err_rmse_mm": (0.2, 0.25, "lower"),
    "coverage": (0.02, 0.0, "higher"),
}


# Deliberately worse settings, one per method, that the guard must catch: each
# must make `bogie-sim regress` fail, naming the scene and the metric
# (tests/test_regress.py, marker `regress`, in CI). Each weakens one stage the
# method relies on by as much as the paper's own does, on the method's own
# parameters; what each did on the scenes when it was chosen (issue 18):
DEGRADATIONS = {
    # One 4x4 median pass instead of two 10x10 ones: the raking-light texture stays in
    # the edge image (tee: max CTE 0.21 -> 0.56 mm, RMS 0.14 -> 0.38 mm).
    "paper": {"median_size": 4, "median_passes": 1},
    # The same on the method built on it (straight's max CTE 0.10 -> 0.68 mm).
    "paper_plus": {"median_size": 4, "median_passes": 1},
    # A spline ten times stiffer: the seam through many_scratches is lost.
    "robust": {"smoothing_fraction": 0.3},
    # Neither the median nor the opening that clean the dark mask: bare_noisy's seam is
    # lost in the camera noise.
    "otsu": {"median_size": 1, "opening_size": 1},
    # No median before the threshold: heavy_rust's rust is taken for the seam (0.1 -> 63 mm).
    "roi_threshold": {"median_size": 1},
    # The network sees the image at half its input size (160 px instead of 320): hard_light's
    # gap width 0.35 -> 0.73 mm RMS, parabolic's coverage 0.956 -> 0.888. (A ten times stiffer
    # spline, robust's degradation, regressed no scene of learned's.)
    "learned": {"input_side_px": 160},
}


def regress_configs(method: str = DEFAULT_METHOD, params: dict | None = None, folder: Path = REGRESS_DIR,
                    scenes: list[str] | None = None) -> list:
    """Every ``folder/*.toml`` (or those named in ``scenes``) with the detector set to ``method`` and ``params``.

    Raises
    ------
    ConfigError
        No scenes, or ``params`` that ``method`` does not have or of the wrong
        type: one line, before any scene runs.
    """
    files = sorted(Path(folder).glob("*.toml"))
    if not files:
        raise ConfigError(f"{folder}: no regression scenes (*.toml)")
    if scenes is not None:
        unknown = sorted(set(scenes) - {f.stem for f in files})
        if unknown:
            raise ConfigError(f"{folder}: no scene {unknown[0]!r} (has {', '.join(f.stem for f in files)})")
        files = [f for f in files if f.stem in scenes]
    configs = []
    for path in files:
        config = load_experiment(path)
        try:
            configs.append(with_detector(config, method, params))
        except ConfigError as err:
            shown = " ".join(f"{k}={v!r}" for k, v in (params or {}).items())
            raise ConfigError(f"--param {shown}: {str(err).split(': ', 1)[-1]}") from None
    return configs


def run_regress_suite(method: str = DEFAULT_METHOD, params: dict | None = None, folder: Path = REGRESS_DIR,
                      progress: bool = True, frames: dict | None = None, scenes: list[str] | None = None) -> dict:
    """Run every ``folder/*.toml`` once; ``{trial: {"found": bool, metric: value}}`` (see :func:`regress_configs`).

    Parameters
    ----------
    scenes : list of str, optional
        Only these scenes (file stems).
    frames : dict, optional
        Renders shared between calls, filled as scenes are rendered: a scene
        already in it is not rendered again (a scene and seed render to the
        same bytes whatever the detector), so checking several methods or
        settings costs one render per scene.
    """
    from tqdm import tqdm

    from bogie_sim.trials.experiment import run_trial

    configs = regress_configs(method, params, folder, scenes)
    frames = {} if frames is None else frames
    results = {}
    for config in tqdm(configs, desc="regress", unit="scene", disable=not progress):
        key = scene_key(config)
        result = run_trial(config, trial=config.name, method=method, figures=False, frame=frames.get(key))
        frames.setdefault(key, result.frame)
        entry = {"found": bool(result.found)}
        entry.update({k: result.metrics.get(k) for k in TOLERANCES})
        results[config.name] = entry
    return results


def scene_key(config) -> str:
    """What the image depends on: the whole experiment but its detector."""
    import json

    data = config.model_dump(mode="json")
    del data["pipeline"]["detector"]
    return json.dumps(data, sort_keys=True)


def compare(current: dict, baseline: dict) -> list[str]:
    """Every metric that got worse than the baseline by more than its tolerance, one line each."""
    problems = []
    for trial, base in sorted(baseline.items()):
        now = current.get(trial)
        if now is None:
            problems.append(f"{trial}: missing from the current run")
            continue
        if base.get("found") and not now.get("found"):
            problems.append(f"{trial}: found true -> false (seam no longer found)")
            continue
        for metric, (abs_tol, rel_tol, direction) in TOLERANCES.items():
            b, c = base.get(metric), now.get(metric)
            if b is None:
                continue
            if not _finite(b):
                problems.append(f"{trial}: {metric} baseline {b!r} is not a finite number; "
                                f"rewrite it with `bogie-sim regress --update`")
                continue
            if c is None:
                problems.append(f"{trial}: {metric} no longer measured (baseline {b:.3f})")
                continue
            if not _finite(c):
                # NaN compares false with everything: without this it would pass.
                problems.append(f"{trial}: {metric} {b:.3f} -> {c!r} (not a finite number)")
                continue
            allowed = max(abs_tol, rel_tol * abs(b))
            worse = (c - b) if direction == "lower" else (b - c)
            if worse > allowed:
                problems.append(f"{trial}: {metric} {b:.3f} -> {c:.3f} (worse by {worse:.3f}, tolerance {allowed:.3f})")
    return problems


def _finite(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def read_baseline(path: Path) -> dict:
    """``{"methods": {name: {"trials": {trial: {metric: value}}}}}``; one-line error otherwise."""
    from pipeline.io import read_json

    data = read_json(path, "baseline file", ConfigError,
                     missing="no baseline; create it with `bogie-sim regress --update`")
    methods = data.get("methods") if isinstance(data, dict) else None
    if not isinstance(methods, dict) or not all(isinstance(v, dict) and "trials" in v for v in methods.values()):
        raise ConfigError(f"{path}: field 'methods' must map each method to {{\"trials\": {{...}}}}")
    return data


def main_regress(baseline_path: Path = BASELINE, update: bool = False, method: str = DEFAULT_METHOD,
                 params: dict | None = None, folder: Path = REGRESS_DIR, frames: dict | None = None) -> int:
    """Exit status: 0 when nothing got worse (or after ``update``), 1 naming each regression.

    ``folder`` holds the scenes; ``frames`` is shared renders (:func:`run_regress_suite`).
    """
    # Read the baseline first: a missing or broken one is reported before minutes of trials.
    exists = Path(baseline_path).exists()
    stored = read_baseline(baseline_path) if exists or not update else {"methods": {}}
    if not update and method not in stored["methods"]:
        raise ConfigError(f"{baseline_path}: no baseline for method {method!r} (has "
                          f"{', '.join(sorted(stored['methods'])) or 'none'}); create it with "
                          f"`bogie-sim regress --method {method} --update`")
    current = run_regress_suite(method=method, params=params, folder=folder, frames=frames)
    for trial, entry in current.items():
        shown = ", ".join(f"{k}={v:.3f}" for k, v in entry.items() if isinstance(v, float))
        print(f"  {trial:16s} found={entry['found']}  {shown}")
    if update:
        stored["methods"][method] = {"trials": current}
        write_json_atomic(baseline_path, stored)
        print(f"baseline updated for method {method!r}: {baseline_path}")
        return 0
    baseline = stored["methods"][method]["trials"]
    for trial in sorted(set(current) - set(baseline)):
        # Not a failure, but not guarded either until the baseline has it.
        print(f"note: {trial}: no baseline for this scene yet; add it with "
              f"`bogie-sim regress --method {method} --update`")
    problems = compare(current, baseline)
    for line in problems:
        print(f"REGRESSION {line}")
    print("regress: " + ("FAILED" if problems else "ok") + f" ({len(current)} scenes, {len(problems)} regressions)")
    return 1 if problems else 0
