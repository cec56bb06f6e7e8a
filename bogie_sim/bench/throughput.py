"""Trials per hour (``bogie-sim bench --throughput``): sweeps on local workers and ``make demo``.

Each figure is a whole run in a fresh process, as a user pays it, its wall
and CPU seconds (user + system of the process and its workers) with the load
average around it (:class:`bogie_sim.bench.results.Runs`), beside the parts
the trials themselves timed (render, detect, physics; summed over the
trials): ``ratio`` is the run's worker-seconds (wall x workers) over those
parts, so what start-up, scene building, metrics and file writing add stays
visible.

- ``sweep_640x480`` / ``sweep_1280x960``: a sweep (the paper's parabolic
  test 2 under every lighting preset and several contrasts, one method, no
  report) on ``workers`` local processes, and the peak resident memory of
  the largest worker. Trials per hour are those of an hour-long sweep: the
  sweep is run twice, ``trials`` and :data:`LONG_SWEEP` times as many
  trials, and the trials the long one adds over the seconds it adds give the
  rate (``value``; ``cpu_s_per_trial`` likewise), while what both pay once
  (the parent's and each worker's start-up, each worker's first scene of a
  geometry) is ``startup_s``; ``whole_run_per_hour`` is the short sweep's
  own rate, start-up included. ``cpu_bound_per_hour`` is what the CPU
  seconds would allow on ``workers`` otherwise idle cores (3600 x workers /
  CPU seconds per trial): on a shared machine, the figure to set beside the
  goal;
- ``demo_s``: ``bogie-sim reproduce`` (what ``make demo`` runs, on its 2 worker processes: both
  methods' 8 tests at 1280x960 with figures and the report).
"""

from __future__ import annotations

import json
import statistics
import sys
import time
from pathlib import Path

__all__ = ["GOALS", "throughput_figures", "sweep_probe", "PARTS"]

#: issue 14's goals: trials per hour at each size on 2 workers, MB per worker, seconds for the demo.
GOALS = {"sweep_640x480": 10_000.0, "sweep_1280x960": 5_000.0, "worker_peak_mb": 600.0, "demo_s": 30.0}
#: The parts of a trial that its record times (metrics ``time_<part>``), as the report names them.
PARTS = {"render_s": "render_s", "detect_s": "detect_s", "physics_s": "execute_s"}
#: The long sweep's trials, as a multiple of the short one's (``--trials``).
LONG_SWEEP = 3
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
    multiprocessing.active_children()  # reap the finished workers so that their peak and CPU time count
    deadline = time.monotonic() + 30.0
    while multiprocessing.active_children() and time.monotonic() < deadline:
        time.sleep(0.1)
    peak_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
    with ResultStore(Path(out_dir) / "results.sqlite") as store:
        rows = store.rows()
    parts = {name: sum(r["metrics"].get(f"time_{key}", 0.0) or 0.0 for r in rows) for name, key in PARTS.items()}
    errors = sum(bool(r["record"].get("error")) for r in rows)
    return {"wall_s": wall, "trials": len(rows), "errors": errors, "worker_peak_mb": peak_mb, "parts_s": parts}


_PROBE = ("import json, sys; from bogie_sim.bench.throughput import sweep_probe; "
          "r = sweep_probe(sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])); "
          "open(sys.argv[5], 'w').write(json.dumps(r))")


def _probe(sweep: Path, out: Path, workers: int, trials: int, runs) -> dict:
    """One sweep in a fresh process: its figures, and its wall and CPU time (workers included) added to ``runs``."""
    from bogie_sim.bench.startup import run_timed

    report = out.with_suffix(".json")
    runs.add(*run_timed([sys.executable, "-c", _PROBE, str(sweep), str(out), str(workers), str(trials), str(report)]))
    return json.loads(report.read_text())


def _median_of(runs: list[dict], key) -> float:
    return float(statistics.median(key(r) for r in runs))


def throughput_figures(workdir: Path, runs: int = 1, trials: int = 20, workers: int = 2,
                       sizes=((640, 480), (1280, 960)), demo: bool = True, progress=print) -> dict:
    """Every throughput figure with its parts and ratio (see the module docstring); ``runs`` runs of each."""
    from bogie_sim.bench.results import Runs
    from bogie_sim.bench.startup import cli_command, run_timed

    workdir = Path(workdir)
    figures: dict = {}
    peaks = []
    for width, height in sizes:
        sizes_run = {}
        for count in (trials, LONG_SWEEP * trials):
            sweep = _sweep_toml(workdir, width, height, count)
            timed = Runs()
            done = [_probe(sweep, workdir / f"sweep_{width}x{height}_{count}_{i}", workers, count, timed)
                    for i in range(runs)]
            sizes_run[count] = (timed.summary(), done)
        (short, short_done), (long, long_done) = sizes_run[trials], sizes_run[LONG_SWEEP * trials]
        short_count, long_count = short_done[0]["trials"], long_done[0]["trials"]
        added = long_count - short_count
        wall = (long["wall_s"] - short["wall_s"]) / added  # per trial, start-up out
        cpu = (long["cpu_s"] - short["cpu_s"]) / added
        per_hour = 3600.0 / wall
        parts = {k: _median_of(long_done, lambda r, k=k: r["parts_s"][k] / r["trials"]) for k in PARTS}
        worker_s = wall * workers
        peak = max(r["worker_peak_mb"] for r in short_done + long_done)
        peaks.append(peak)
        key = f"sweep_{width}x{height}"
        figures[key] = {
            "value": per_hour, "unit": "trials/h", "goal": GOALS[key], "workers": workers,
            "trials": [short_count, long_count], "runs": long["runs"], "wall_s_per_trial": wall,
            "worker_s_per_trial": worker_s, "cpu_s_per_trial": cpu, "cpu_bound_per_hour": 3600.0 * workers / cpu,
            "startup_s": short["wall_s"] - short_count * wall, "startup_cpu_s": short["cpu_s"] - short_count * cpu,
            "whole_run_per_hour": 3600.0 * short_count / short["wall_s"],
            "whole_run_cpu_s_per_trial": short["cpu_s"] / short_count,
            "load_1min": [short["load_1min"][0], long["load_1min"][1]], "parts": parts,
            "ratio": worker_s / sum(parts.values()), "worker_peak_mb": peak,
            "errors": max(r["errors"] for r in short_done + long_done),
            "command": f"bogie-sim bench --throughput ({short_count}- and {long_count}-trial sweeps of "
                       f"{sweep.name}, {workers} workers)"}
        progress(f"sweep {width}x{height}: {per_hour:.0f} trials/h on {workers} workers ({worker_s:.2f} worker-s, "
                 f"{cpu:.2f} CPU-s per trial, so {3600.0 * workers / cpu:.0f}/h on idle cores; "
                 f"render {parts['render_s']:.2f}, detect {parts['detect_s']:.2f}, physics {parts['physics_s']:.2f} s; "
                 f"start-up {figures[key]['startup_s']:.1f} s, so {figures[key]['whole_run_per_hour']:.0f}/h for "
                 f"{short_count} trials); peak worker {peak:.0f} MB")
    figures["worker_peak_mb"] = {"value": max(peaks), "unit": "MB", "goal": GOALS["worker_peak_mb"],
                                 "command": "the largest sweep worker's peak RSS in the sweeps above"}
    if demo:
        timed, parts = Runs(), []
        for i in range(runs):
            out = workdir / f"demo_{i}"
            timed.add(*run_timed(cli_command() + ["reproduce", "--out", str(out)]))
            records = json.loads((out / "summary.json").read_text())["trials"]
            parts.append({k: sum(r["metrics"].get(f"time_{v}", 0.0) or 0.0 for r in records)
                          for k, v in PARTS.items()})
        whole = timed.summary()
        part = {k: float(statistics.median(p[k] for p in parts)) for k in PARTS}
        figures["demo_s"] = {**whole, "unit": "s", "goal": GOALS["demo_s"], "parts": part,
                             "ratio": whole["wall_s"] / sum(part.values()),
                             "command": "bogie-sim reproduce --out DIR (make demo: 2 methods x 8 tests, 1280x960)"}
        progress(f"demo (bogie-sim reproduce): {whole['wall_s']:.1f} s, {whole['cpu_s']:.1f} s CPU (render "
                 f"{part['render_s']:.1f}, detect {part['detect_s']:.1f}, physics {part['physics_s']:.1f} s in all)")
    return figures
