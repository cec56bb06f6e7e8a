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
from pathlib import Path

from bogie_sim.config import ExperimentConfig, load_experiment
from bogie_sim.resources import experiment_path

__all__ = ["DEV_DIR", "PAPER_GRID", "dev_suite", "dev_seeds", "judging_seeds", "shared_seeds", "tune", "main"]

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


#: The grid :func:`tune` searches for the published method (its free parameters: the paper gives no values).
PAPER_GRID = {"hough_beta": (0.3, 0.5, 0.7), "t2": (0.02, 0.04, 0.08, 0.16), "side_offset_px": (8.0, 16.0, 24.0, 32.0)}


def tune(method: str = "paper", grid: dict | None = None, width: int | None = None, height: int | None = None,
         progress: bool = True, prefer: dict | None = None) -> tuple[dict, list[dict]]:
    """Choose ``method``'s parameters on the development scenes by a grid search (vision only).

    Each development scene is rendered once; every grid point detects on it
    and is scored as the ablation's sensitivity is
    (:func:`bogie_sim.trials.ablation.meets_bound` on the vision error).
    The best point has the most scenes within the paper's bound, then the
    smallest median vision max CTE over the scenes found, then (a tie) the
    one nearest ``prefer`` (in log ratio), else the first in grid order.

    Returns
    -------
    best : dict
        The chosen parameters.
    rows : list of dict
        One per (grid point, scene): the parameters, ``scene``, ``found``,
        ``vision_cte_max_mm``, ``vision_coverage``, ``meets_bound``.
    """
    import itertools

    import numpy as np
    import pipeline
    from tqdm import tqdm

    from bogie_sim.trials import metrics as metrics_mod
    from bogie_sim.trials.ablation import vision_scores, meets_bound
    from bogie_sim.trials.reproduce import PAPER_BOUND_MM
    from bogie_sim.world import render
    from bogie_sim.world import scene as scene_mod

    grid = PAPER_GRID if grid is None else grid
    names = list(grid)
    points = [dict(zip(names, values)) for values in itertools.product(*(grid[n] for n in names))]
    rows = []
    for name, config in tqdm(dev_suite(width, height), desc="dev scenes", disable=not progress):
        bound = PAPER_BOUND_MM[config.workpiece.profile]
        with scene_mod.build(config, config.seed) as scene:
            frame = render.capture(scene, "fixed")
            seen = metrics_mod.in_view(scene.truth, frame.seam_in_view) or scene.truth
            for point in points:
                detection = pipeline.detect(frame.rgb, method, point)
                v = vision_scores(scene, config, frame, detection, seen)
                row = {**point, "scene": name, "found": bool(detection.found),
                       "vision_cte_max_mm": v.get("vision_cte_max_mm"), "vision_coverage": v.get("vision_coverage", 0.0)}
                row["meets_bound"] = meets_bound(row["found"], row["vision_cte_max_mm"], row["vision_coverage"], bound)
                rows.append(row)

    def score(point):
        mine = [r for r in rows if all(r[n] == point[n] for n in names)]
        errors = [r["vision_cte_max_mm"] for r in mine if r["vision_cte_max_mm"] is not None]
        near = sum(abs(np.log(point[n] / prefer[n])) for n in names) if prefer else 0.0
        return (-sum(r["meets_bound"] for r in mine), float(np.median(errors)) if errors else np.inf, near)

    return min(points, key=score), rows


def fine_grid(best: dict) -> dict:
    """The second search: each parameter at 2/3, 1 and 3/2 of the first search's best (``hough_beta`` at most 1)."""
    out = {}
    for name, value in best.items():
        values = sorted({round(value * f, 6) for f in (2.0 / 3.0, 1.0, 1.5)})
        out[name] = tuple(v for v in values if name != "hough_beta" or v <= 1.0)
    return out


def main(argv=None) -> int:
    """``python -m bogie_sim.trials.devset [--method paper] --out DIR``: the grid search, ``tune.csv``, the choice.

    Two searches: :data:`PAPER_GRID`, then :func:`fine_grid` around its best.
    """
    import argparse
    import json

    from bogie_sim.files import output_dir, write_text_atomic
    from bogie_sim.trials.ablation import write_csv

    parser = argparse.ArgumentParser(prog="python -m bogie_sim.trials.devset", description=main.__doc__)
    parser.add_argument("--method", default="paper")
    parser.add_argument("--out", required=True)
    parser.add_argument("--width", type=int, default=None)
    parser.add_argument("--height", type=int, default=None)
    args = parser.parse_args(argv)
    out = output_dir(args.out)
    coarse, rows = tune(args.method, width=args.width, height=args.height)
    best, fine = tune(args.method, fine_grid(coarse), width=args.width, height=args.height, prefer=coarse)
    write_csv(out / "tune.csv", [{"search": "coarse", **r} for r in rows] + [{"search": "fine", **r} for r in fine])
    write_text_atomic(out / "best.json", json.dumps({"method": args.method, "coarse": coarse, "best": best}, indent=2))
    print(f"best on the development scenes: {best} ({out / 'tune.csv'})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
