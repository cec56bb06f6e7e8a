"""`bogie-sim regress`: a fixed suite of scenes compared with a stored baseline.

For someone changing the pipeline: run it before merging. Each metric may get
worse by at most its tolerance; the tolerances come from the physics of the
measurement (a fraction of the ~0.26 mm pixel footprint at 1280x960 plus a
relative margin), not from the baseline's own numbers. ``--update`` rewrites
the baseline after an intended change.
"""

from __future__ import annotations

from pathlib import Path

from bogie_sim.config import ConfigError, load_experiment, with_overrides
from bogie_sim.io import write_json_atomic

__all__ = ["REGRESS_DIR", "BASELINE", "TOLERANCES", "run_regress_suite", "compare", "main_regress"]

ROOT = Path(__file__).resolve().parent.parent
REGRESS_DIR = ROOT / "experiments" / "regress"
BASELINE = ROOT / "experiments" / "baseline.json"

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


def run_regress_suite(method: str = "robust", params: dict | None = None, folder: Path = REGRESS_DIR,
                      progress: bool = True) -> dict:
    """Run every ``folder/*.toml`` once; ``{trial: {"found": bool, metric: value}}``."""
    from tqdm import tqdm

    from bogie_sim.experiment import run_trial

    files = sorted(folder.glob("*.toml"))
    if not files:
        raise ConfigError(f"{folder}: no regression scenes (*.toml)")
    results = {}
    for path in tqdm(files, desc="regress", unit="scene", disable=not progress):
        config = load_experiment(path)
        if params:
            config = with_overrides(config, {f"pipeline.params.{k}": v for k, v in params.items()})
        result = run_trial(config, trial=config.name, method=method, figures=False)
        entry = {"found": bool(result.found)}
        entry.update({k: result.metrics.get(k) for k in TOLERANCES})
        results[config.name] = entry
    return results


def compare(current: dict, baseline: dict) -> list[str]:
    """Every metric that got worse than the baseline by more than its tolerance, one line each."""
    problems = []
    for trial, base in sorted(baseline.items()):
        now = current.get(trial)
        if now is None:
            problems.append(f"{trial}: missing from the current run")
            continue
        if base.get("found") and not now.get("found"):
            problems.append(f"{trial}: seam no longer found")
            continue
        for metric, (abs_tol, rel_tol, direction) in TOLERANCES.items():
            b, c = base.get(metric), now.get(metric)
            if b is None:
                continue
            if c is None:
                problems.append(f"{trial}: {metric} no longer measured (baseline {b:.3f})")
                continue
            allowed = max(abs_tol, rel_tol * abs(b))
            worse = (c - b) if direction == "lower" else (b - c)
            if worse > allowed:
                problems.append(f"{trial}: {metric} {b:.3f} -> {c:.3f} (worse by {worse:.3f}, tolerance {allowed:.3f})")
    return problems


def _read_baseline(path: Path) -> dict:
    """``{"methods": {name: {"trials": {trial: {metric: value}}}}}``; one-line error otherwise."""
    from pipeline.io import read_json

    data = read_json(path, "baseline file", ConfigError,
                     missing="no baseline; create it with `bogie-sim regress --update`")
    methods = data.get("methods") if isinstance(data, dict) else None
    if not isinstance(methods, dict) or not all(isinstance(v, dict) and "trials" in v for v in methods.values()):
        raise ConfigError(f"{path}: field 'methods' must map each method to {{\"trials\": {{...}}}}")
    return data


def main_regress(baseline_path: Path = BASELINE, update: bool = False, method: str = "robust",
                 params: dict | None = None) -> int:
    """Exit status: 0 when nothing got worse (or after ``update``), 1 naming each regression."""
    # Read the baseline first: a missing or broken one is reported before minutes of trials.
    exists = Path(baseline_path).exists()
    stored = _read_baseline(baseline_path) if exists or not update else {"methods": {}}
    if not update and method not in stored["methods"]:
        raise ConfigError(f"{baseline_path}: no baseline for method {method!r} (has "
                          f"{', '.join(sorted(stored['methods'])) or 'none'}); create it with "
                          f"`bogie-sim regress --method {method} --update`")
    current = run_regress_suite(method=method, params=params)
    for trial, entry in current.items():
        shown = ", ".join(f"{k}={v:.3f}" for k, v in entry.items() if isinstance(v, float))
        print(f"  {trial:16s} found={entry['found']}  {shown}")
    if update:
        stored["methods"][method] = {"trials": current}
        write_json_atomic(baseline_path, stored)
        print(f"baseline updated for method {method!r}: {baseline_path}")
        return 0
    baseline = stored["methods"][method]["trials"]
    problems = compare(current, baseline)
    for line in problems:
        print(f"REGRESSION {line}")
    print("regress: " + ("FAILED" if problems else "ok") + f" ({len(current)} scenes, {len(problems)} regressions)")
    return 1 if problems else 0
