"""Tuning kept apart from testing (issue 17): the development set, and the seeds it must not share.

Every detector parameter chosen from measurements is chosen on the scenes
of ``experiments/dev/`` (4 straight and 4 parabolic butt joints like the
paper's tests, other placements, gap profiles and seeds) or of the
development sweeps in ``experiments/dev_sweeps/`` (the shop sweep's
distribution on other seeds, where ``robust``'s shadow and width rules
were chosen):
``bogie-sim reproduce --ablation --dev`` runs the ablation and the
sensitivity of the published method on them. The paper's tests
(``experiments/paper/``), the regress scenes (``experiments/regress/``) and
the sweeps (``experiments/sweeps/``, seeds ``seed_start .. seed_start +
seeds - 1``) judge the result, on other seeds: :func:`shared_seeds` lists
any overlap and ``tests/test_devset.py`` fails on one.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

from bogie_sim.config import ExperimentConfig, load_experiment
from bogie_sim.resources import experiment_path

__all__ = ["DEV_DIR", "PAPER_GRID", "SEARCHES", "CHOSEN_PATH", "CRITERION", "DevRender", "dev_suite", "dev_seeds",
           "judging_seeds", "shared_seeds", "dev_renders", "tune", "search", "fine_grid", "load_chosen", "stale_defaults",
           "main"]

DEV_DIR = experiment_path("dev")


def dev_suite(width: int | None = None, height: int | None = None, tests: int | None = None) -> list[tuple[str, ExperimentConfig]]:
    """The development scenes as ``(name, config)``, straight first (as :func:`paper_suite`)."""
    from bogie_sim.trials.reproduce import paper_suite

    return paper_suite(width=width, height=height, tests=tests, folder=DEV_DIR)


def dev_seeds() -> set[int]:
    """Seeds of the development scenes, and of the development sweeps (``experiments/dev_sweeps/``)."""
    seeds = {load_experiment(path).seed for path in sorted(DEV_DIR.glob("*.toml"))}
    for path in sorted(experiment_path("dev_sweeps").glob("*.toml")):
        seeds |= _sweep_seeds(path)
    return seeds


def _sweep_seeds(path: Path) -> set[int]:
    with open(path, "rb") as fh:
        data = tomllib.load(fh)
    start, count = int(data.get("seed_start", 0)), int(data.get("seeds", 1))
    return set(range(start, start + count))


def judging_seeds() -> dict[str, set[int]]:
    """Seeds that judge the detectors: ``{"file": seeds}`` for every paper test, regress scene and sweep."""
    out: dict[str, set[int]] = {}
    for folder in ("paper", "regress"):
        for path in sorted(experiment_path(folder).glob("*.toml")):
            out[f"{folder}/{path.name}"] = {load_experiment(path).seed}
    for path in sorted(experiment_path("sweeps").glob("*.toml")):
        out[f"sweeps/{path.name}"] = _sweep_seeds(path)
    return out


def shared_seeds() -> dict[str, set[int]]:
    """``{"file": seeds}`` of every judging file that uses a development seed (empty when apart)."""
    dev = dev_seeds()
    return {name: seeds & dev for name, seeds in judging_seeds().items() if seeds & dev}


#: The grid :func:`tune` searches first for the published method (its free parameters: the paper gives no values).
PAPER_GRID = {"hough_beta": (0.3, 0.5, 0.7), "t2": (0.02, 0.04, 0.08, 0.16), "side_offset_px": (8.0, 16.0, 24.0, 32.0)}

#: A search stage that is :func:`fine_grid` around the best of the stage before it.
FINE = "fine"

#: Each method's search, stage by stage: a grid (every combination is tried, the earlier stages' choice
#: fixed) or :data:`FINE`. ``paper_plus``: the three parameters it shares with the paper (its T2 is
#: ``t2_relative``, the form its ``relative_t2`` switch compares), then the thresholds of
#: ``band_acceptance``, which the ablation shows decides results (dark fraction, relative contrast).
#: Not searched: ``follow_fraction`` (where ``end_trimming`` and ``tracker_extension`` stop) only trades
#: a seam's length against the error at its ends, and the criterion, which asks no more than 95 %
#: coverage and then the smallest error, favours the shorter seam: on the development scenes it chose
#: 0.7 over 0.5 (8 of 8 both), which leaves 86-96 % of a clean synthetic seam instead of 98-99 %.
#: The baselines: one grid, their thresholds. Every grid holds the value the method had before.
SEARCHES: dict[str, tuple] = {
    "paper": (PAPER_GRID, FINE),
    "paper_plus": ({"hough_beta": (0.3, 0.5, 0.7), "t2_relative": (0.025, 0.05, 0.1), "side_offset_px": (8.0, 16.0, 32.0)},
                   FINE,
                   {"min_dark_fraction": (0.4, 0.6, 0.8), "min_relative_contrast": (0.15, 0.3, 0.5)}),
    # Fractions of the image only: a window in pixels chosen on the 1280x960 scenes does not carry to
    # other sizes (a 9 px median, the best there, erases the 3-6 px gap of a 640x480 view).
    "otsu": ({"min_seam_fraction": (0.1, 0.15, 0.25), "max_width_fraction": (0.05, 0.1, 0.2)},),
    "roi_threshold": ({"k": (0.5, 1.0, 1.5, 2.0, 3.0), "roi_fraction": (0.3, 0.5, 0.7)},),
}

#: Searched after (and on top of the choice of) the method whose parameters it inherits.
INHERITS = {"roi_threshold": "otsu"}

#: The record of the searches (package data): each method's choice, which its defaults must equal
#: (``tests/test_devset.py``), and the figures it was chosen by.
CHOSEN_PATH = DEV_DIR / "chosen.json"

CRITERION = ("most development scenes within the paper's bound (found, vision coverage >= 0.95, vision max CTE "
             "<= 3 mm straight, 2 mm parabolic), then the smallest median vision max CTE over the scenes found "
             "(not used when no point has a scene within the bound), then the point nearest the one before (the "
             "method's former defaults in the first stage; log ratio), then the first in grid order")


@dataclass
class DevRender:
    """One development scene rendered once, all a detection is scored against (any number of detections)."""

    name: str
    config: ExperimentConfig
    frame: object
    truth: object
    seen: object
    bound_mm: float


def dev_renders(width: int | None = None, height: int | None = None, progress: bool = True) -> list[DevRender]:
    """Build and render each development scene once, at its own size unless ``width``/``height`` are given."""
    from tqdm import tqdm

    from bogie_sim.trials import metrics as metrics_mod
    from bogie_sim.trials.reproduce import PAPER_BOUND_MM
    from bogie_sim.world import render
    from bogie_sim.world import scene as scene_mod

    out = []
    for name, config in tqdm(dev_suite(width, height), desc="dev scenes", disable=not progress):
        with scene_mod.build(config, config.seed) as scene:
            frame = render.capture(scene, "fixed")
            seen = metrics_mod.in_view(scene.truth, frame.seam_in_view) or scene.truth
            out.append(DevRender(name, config, frame, scene.truth, seen, PAPER_BOUND_MM[config.workpiece.profile]))
    return out


def score_point(rows: list[dict]) -> dict:
    """The criterion's figures of one grid point's rows: scenes within the bound, found, median vision max CTE."""
    import numpy as np

    errors = [r["vision_cte_max_mm"] for r in rows if r["vision_cte_max_mm"] is not None]
    return {"meets_bound": int(sum(r["meets_bound"] for r in rows)), "found": int(sum(r["found"] for r in rows)),
            "median_vision_cte_max_mm": float(np.median(errors)) if errors else None}


def tune(method: str = "paper", grid: dict | None = None, width: int | None = None, height: int | None = None,
         progress: bool = True, prefer: dict | None = None, renders: list[DevRender] | None = None,
         fixed: dict | None = None) -> tuple[dict, list[dict]]:
    """Choose ``method``'s parameters on the development scenes by a grid search (vision only).

    Each development scene is rendered once (or ``renders`` are reused);
    every grid point, on top of ``fixed``, detects on it and is scored as
    the ablation's sensitivity is (:func:`bogie_sim.trials.ablation.meets_bound`
    on the vision error). The best point by :data:`CRITERION`: the most
    scenes within the paper's bound, then the smallest median vision max CTE
    over the scenes found (unless no point has a scene within the bound:
    then the errors are of wrong seams and say nothing), then (a tie) the
    one nearest ``prefer`` (in log ratio), else the first in grid order.

    Returns
    -------
    best : dict
        The chosen parameters (the grid's only).
    rows : list of dict
        One per (grid point, scene): the parameters, ``scene``, ``found``,
        ``vision_cte_max_mm``, ``vision_coverage``, ``meets_bound``.
    """
    import itertools

    import numpy as np
    import pipeline
    from tqdm import tqdm

    from bogie_sim.trials.ablation import vision_scores, meets_bound

    grid = PAPER_GRID if grid is None else grid
    renders = dev_renders(width, height, progress) if renders is None else renders
    names = list(grid)
    points = [dict(zip(names, values)) for values in itertools.product(*(grid[n] for n in names))]
    rows = []
    for dev in tqdm(renders, desc=f"{method} grid ({len(points)} points)", disable=not progress):
        for point in points:
            detection = pipeline.detect(dev.frame.rgb, method, {**(fixed or {}), **point})
            v = vision_scores(dev, dev.config, dev.frame, detection, dev.seen)
            row = {**point, "scene": dev.name, "found": bool(detection.found),
                   "vision_cte_max_mm": v.get("vision_cte_max_mm"), "vision_coverage": v.get("vision_coverage", 0.0)}
            row["meets_bound"] = meets_bound(row["found"], row["vision_cte_max_mm"], row["vision_coverage"],
                                             dev.bound_mm)
            rows.append(row)

    scores = [score_point([r for r in rows if all(r[n] == point[n] for n in names)]) for point in points]
    # With no scene within the bound at any point the grid has no evidence (the errors are of wrong
    # seams: a point that reports some would beat one that reports none), so the former point stays.
    evidence = max(s["meets_bound"] for s in scores) > 0

    def key(k):
        near = sum(abs(np.log(points[k][n] / prefer[n])) for n in names) if prefer else 0.0
        median = scores[k]["median_vision_cte_max_mm"]
        return (-scores[k]["meets_bound"], (np.inf if median is None else median) if evidence else 0.0, near, k)

    return points[min(range(len(points)), key=key)], rows


def fine_grid(best: dict) -> dict:
    """The second search: each parameter at 2/3, 1 and 3/2 of the first search's best (``hough_beta`` at most 1)."""
    out = {}
    for name, value in best.items():
        values = sorted({round(value * f, 6) for f in (2.0 / 3.0, 1.0, 1.5)})
        out[name] = tuple(v for v in values if name != "hough_beta" or v <= 1.0)
    return out


def defaults_of(method: str, names) -> dict:
    """``method``'s shipped default of each parameter in ``names``."""
    from pipeline.methods import get_method

    defaults = get_method(method).params_type()
    return {name: getattr(defaults, name) for name in names}


def search(method: str, renders: list[DevRender], fixed: dict | None = None, progress: bool = True) -> dict:
    """Run ``method``'s :data:`SEARCHES` stages on ``renders``; the record of the choice and its figures.

    Each stage's grid is searched with the choice of the stages before it
    (and ``fixed``) held; a tie goes to the point nearest the one before.

    Returns
    -------
    dict
        ``chosen`` (every searched parameter), ``fixed``, ``stages`` (per
        stage: the grid, its best and each point's :func:`score_point`
        figures), ``scenes`` (the choice on each scene) and ``rows`` (every
        detection, for ``tune.csv``).
    """
    chosen, stages, all_rows = dict(fixed or {}), [], []
    best: dict = {}
    for k, stage in enumerate(SEARCHES[method]):
        grid = fine_grid(best) if stage == FINE else stage
        prefer = best if stage == FINE else defaults_of(method, grid)
        best, rows = tune(method, grid, progress=progress, prefer=prefer, renders=renders, fixed=chosen)
        chosen.update(best)
        names = list(grid)
        points = []
        for r in rows:
            point = {n: r[n] for n in names}
            if point not in [p["params"] for p in points]:
                points.append({"params": point})
        for p in points:
            p.update(score_point([r for r in rows if all(r[n] == p["params"][n] for n in names)]))
        stages.append({"grid": {n: list(v) for n, v in grid.items()}, "fine": stage == FINE, "best": best,
                       "points": points})
        all_rows += [{"method": method, "stage": k, **r} for r in rows]
    last = stages[-1]
    mine = [r for r in all_rows if r["stage"] == len(stages) - 1 and all(r[n] == v for n, v in last["best"].items())]
    scenes = [{key: r[key] for key in ("scene", "found", "vision_cte_max_mm", "vision_coverage", "meets_bound")}
              for r in mine]
    return {"chosen": chosen, "fixed": dict(fixed or {}), "figures": score_point(mine), "stages": stages,
            "scenes": scenes, "rows": all_rows}


def main(argv=None) -> int:
    """``python -m bogie_sim.trials.devset --out DIR [--method M ...] [--record]``: each method's search.

    Renders each development scene once, runs every method's
    :data:`SEARCHES` on the renders, writes ``tune.csv`` (every detection)
    and ``chosen.json`` into ``--out``; ``--record`` also writes the
    choice into the repository's :data:`CHOSEN_PATH` (the methods searched
    replace their entries), whose values the methods' defaults must then
    be made to equal.
    """
    import argparse
    import time

    from bogie_sim.files import output_dir, write_json_atomic
    from bogie_sim.trials.ablation import write_csv

    parser = argparse.ArgumentParser(prog="python -m bogie_sim.trials.devset", description=main.__doc__)
    parser.add_argument("--method", action="append", choices=list(SEARCHES),
                        help="method to search (repeat; default: all of them)")
    parser.add_argument("--out", required=True)
    parser.add_argument("--record", action="store_true", help=f"also write the choice into {CHOSEN_PATH.name}")
    args = parser.parse_args(argv)
    out = output_dir(args.out)
    methods = [m for m in SEARCHES if m in (args.method or list(SEARCHES))]
    tic = time.perf_counter()
    renders = dev_renders()
    results: dict[str, dict] = {}
    for method in methods:
        parent = INHERITS.get(method)
        fixed = None
        if parent is not None:
            parent_choice = results[parent]["chosen"] if parent in results else load_chosen()["methods"][parent]["chosen"]
            fixed = dict(parent_choice)
        results[method] = search(method, renders, fixed)
        print(f"{method}: chosen on the development scenes {results[method]['chosen']} "
              f"({results[method]['figures']})")
    record = {m: {k: v for k, v in results[m].items() if k != "rows"} for m in methods}
    write_json_atomic(out / "chosen.json", record)
    write_csv(out / "tune.csv", [r for m in methods for r in results[m]["rows"]])
    if args.record:
        previous = load_chosen() if CHOSEN_PATH.exists() else {"methods": {}}
        methods_record = {**previous.get("methods", {}), **record}
        write_json_atomic(CHOSEN_PATH, {
            "command": "python -m bogie_sim.trials.devset --out DIR --record",
            "criterion": CRITERION, "scenes": [d.name for d in renders],
            "size_px": list(renders[0].frame.rgb.shape[1::-1]),
            "methods": {m: methods_record[m] for m in SEARCHES if m in methods_record}})
    print(f"{len(methods)} methods searched in {(time.perf_counter() - tic) / 60:.1f} min ({out / 'tune.csv'})")
    return 0


def stale_defaults(record: dict | None = None) -> dict[str, dict]:
    """``{method: {parameter: (shipped default, chosen)}}`` wherever a default differs from the record's choice."""
    record = load_chosen() if record is None else record
    out = {}
    for method, entry in record["methods"].items():
        shipped = defaults_of(method, entry["chosen"])
        wrong = {name: (shipped[name], value) for name, value in entry["chosen"].items() if shipped[name] != value}
        if wrong:
            out[method] = wrong
    return out


def load_chosen() -> dict:
    """The recorded search (:data:`CHOSEN_PATH`): ``{"methods": {method: {"chosen": {...}, ...}}, ...}``."""
    import json

    return json.loads(CHOSEN_PATH.read_text())


if __name__ == "__main__":
    raise SystemExit(main())
