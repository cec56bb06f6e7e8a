"""Trials per hour (``bogie-sim bench --throughput``): sweeps on local workers and ``make demo``.

Each figure is a whole run in a fresh process, as a user pays it, beside
the parts the trials themselves timed (render, detect, physics; summed over
the trials): ``ratio`` is the run's worker-seconds (wall x workers) over
those parts, so what start-up, scene building, metrics and file writing add
stays visible.

- ``sweep_640x480`` / ``sweep_1280x960``: a sweep of ``trials`` trials
  (the paper's parabolic test 2 under every lighting preset and several
  contrasts, one method, no report), trials per hour on ``workers`` local
  processes, and the peak resident memory of the largest worker;
- ``demo_s``: ``bogie-sim reproduce`` (what ``make demo`` runs: both
  methods' 8 tests at 1280x960 with figures and the report).
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

__all__ = ["GOALS", "throughput_figures", "sweep_probe", "PARTS"]

#: issue 14's goals: trials per hour at each size on 2 workers, MB per worker, seconds for the demo.
GOALS = {"sweep_640x480": 10_000.0, "sweep_1280x960": 5_000.0, "worker_peak_mb": 600.0, "demo_s": 30.0}
#: The parts of a trial that its record times (metrics ``time_<part>``), as the report names them.
PARTS = {"render_s": "render_s", "detect_s": "detect_s", "physics_s": "execute_s"}
LIGHTS = ["workshop", "diffuse", "low_angle", "hand_lamp", "ring_light", "overhead_strips", "daylight_side"]


def _sweep_toml(folder: Path, width: int, height: int, trials: int) -> Path:
    from bogie_sim.trials.reproduce import PAPER_DIR

    contrasts = [0.03, 0.06, 0.09, 0.12]
    seeds = max(1, -(-trials // (len(LIGHTS) * len(contrasts))))
    text = (f'name = "bench_{width}x{height}"\nbase = "{(PAPER_DIR / "parabolic_2.toml").as_posix()}"\n'
            f'mode = "grid"\nseeds = {seeds}\nmethods = ["robust"]\n'
            f'[overrides]\n"camera.width" = {width}\n"camera.height" = {height}\n'
            f'[[axes]]\nfield = "lighting.preset"\nvalues = {json.dumps(LIGHTS)}\n'
            f'[[axes]]\nfield = "surface.contrast"\nvalues = {contrasts}\n')
    path = folder / f"bench_{width}x{height}.toml"
    path.write_text(text)
    return path


def sweep_probe(sweep_path: str, out_dir: str, workers: int, trials: int) -> dict:
    """Run the first ``trials`` trials of a sweep in this process's pool; wall, parts and the largest worker's peak RSS.

    Meant to run in a fresh process (``python -m bogie_sim.bench.throughput``):
    the peak is ``RUSAGE_CHILDREN``'s, the largest of this process's children.
    """
    import multiprocessing
    import resource

    from bogie_sim.trials.store import ResultStore
    from bogie_sim.trials.sweep import load_sweep, run_sweep

    sweep, base = load_sweep(sweep_path)
    tic = time.perf_counter()
    run_sweep(sweep, base, out_dir, workers=workers, progress=False, limit=trials)
    wall = time.perf_counter() - tic
    multiprocessing.active_children()  # reap the finished workers so that their peak counts
    deadline = time.monotonic() + 30.0
    while multiprocessing.active_children() and time.monotonic() < deadline:
        time.sleep(0.1)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    peak_mb, cpu = children.ru_maxrss / 1024.0, children.ru_utime + children.ru_stime
    with ResultStore(Path(out_dir) / "results.sqlite") as store:
        rows = store.rows()
    parts = {name: sum(r["metrics"].get(f"time_{key}", 0.0) or 0.0 for r in rows) for name, key in PARTS.items()}
    errors = sum(bool(r["record"].get("error")) for r in rows)
    return {"wall_s": wall, "trials": len(rows), "errors": errors, "worker_peak_mb": peak_mb, "parts_s": parts,
            "workers_cpu_s": cpu}


def _probe(sweep: Path, out: Path, workers: int, trials: int) -> dict:
    code = ("import json, sys; from bogie_sim.bench.throughput import sweep_probe; "
            "print(json.dumps(sweep_probe(sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]))))")
    done = subprocess.run([sys.executable, "-c", code, str(sweep), str(out), str(workers), str(trials)],
                          check=True, capture_output=True, text=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def _median_of(runs: list[dict], key) -> float:
    return float(statistics.median(key(r) for r in runs))


def throughput_figures(workdir: Path, repeats: int = 5, trials: int = 20, workers: int = 2,
                       sizes=((640, 480), (1280, 960)), demo: bool = True, progress=print) -> dict:
    """Every throughput figure with its parts and ratio (see the module docstring)."""
    from bogie_sim.bench.startup import _cli, run_timed

    workdir = Path(workdir)
    figures: dict = {}
    peaks = []
    for width, height in sizes:
        sweep = _sweep_toml(workdir, width, height, trials)
        runs = [_probe(sweep, workdir / f"sweep_{width}x{height}_{i}", workers, trials) for i in range(repeats)]
        per_hour = _median_of(runs, lambda r: 3600.0 * r["trials"] / r["wall_s"])
        parts = {k: _median_of(runs, lambda r, k=k: r["parts_s"][k] / r["trials"]) for k in PARTS}
        worker_s = _median_of(runs, lambda r: r["wall_s"] * workers / r["trials"])
        peak = max(r["worker_peak_mb"] for r in runs)
        peaks.append(peak)
        key = f"sweep_{width}x{height}"
        figures[key] = {
            "value": per_hour, "unit": "trials/h", "goal": GOALS[key], "workers": workers, "trials": trials,
            "worker_s_per_trial": worker_s, "cpu_s_per_trial": _median_of(runs, lambda r: r["workers_cpu_s"] / r["trials"]),
            "parts": parts, "ratio": worker_s / sum(parts.values()),
            "worker_peak_mb": peak, "errors": max(r["errors"] for r in runs),
            "command": f"bogie-sim bench --throughput ({trials}-trial sweep of {sweep.name}, {workers} workers)"}
        progress(f"sweep {width}x{height}: {per_hour:.0f} trials/h on {workers} workers ({worker_s:.2f} worker-s "
                 f"per trial; render {parts['render_s']:.2f}, detect {parts['detect_s']:.2f}, physics "
                 f"{parts['physics_s']:.2f} s); peak worker {peak:.0f} MB")
    figures["worker_peak_mb"] = {"value": max(peaks), "unit": "MB", "goal": GOALS["worker_peak_mb"],
                                 "command": "the largest sweep worker's peak RSS in the sweeps above"}
    if demo:
        walls, parts, cpu = [], [], []
        for i in range(repeats):
            out = workdir / f"demo_{i}"
            walls.append(run_timed(_cli() + ["reproduce", "--out", str(out)], cpu=cpu))
            records = json.loads((out / "summary.json").read_text())["trials"]
            parts.append({k: sum(r["metrics"].get(f"time_{v}", 0.0) or 0.0 for r in records)
                          for k, v in PARTS.items()})
        whole = float(statistics.median(walls))
        part = {k: float(statistics.median(p[k] for p in parts)) for k in PARTS}
        figures["demo_s"] = {"value": whole, "unit": "s", "goal": GOALS["demo_s"], "parts": part,
                             "cpu_s": float(statistics.median(cpu)),
                             "ratio": whole / sum(part.values()),
                             "command": "bogie-sim reproduce --out DIR (make demo: 2 methods x 8 tests, 1280x960)"}
        progress(f"demo (bogie-sim reproduce): {whole:.1f} s (render {part['render_s']:.1f}, detect "
                 f"{part['detect_s']:.1f}, physics {part['physics_s']:.1f} s in all)")
    return figures

