"""Parameter sweeps: a base experiment, axes over any config field, N seeds per point.

A sweep file (TOML) names a base experiment and the axes to vary by dotted
path (``lighting.preset``, ``surface.rust.coverage``, ``camera.noise.sigma``
...), as a grid or as random samples within ranges. Trials run on a local
process pool or on a Dask cluster; each finished trial is committed to the
sweep's :class:`~bogie_sim.trials.store.ResultStore` at once, so a killed sweep
resumes where it stopped when the same command is run again.
"""

from __future__ import annotations

import itertools
import tomllib
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import Field, ValidationError, model_validator

from bogie_sim.config import ConfigError, ExperimentConfig, Strict, _describe, config_hash, load_experiment, with_overrides, with_detector

__all__ = ["SweepConfig", "SweepTrial", "load_sweep", "expand", "run_sweep", "trial_record", "trial_records",
           "worker_setup", "release_freed_memory"]

Scalar = float | int | bool | str
# Dask's own default is 30 s; the CLI has already checked that the port answers.
DASK_CONNECT_S = 10
MAX_SEED = 2**63 - 1


class Axis(Strict):
    """One swept field: explicit ``values``, or a numeric ``range`` (grid ``steps`` or random)."""

    field: str
    values: list[Scalar] | None = None
    range: tuple[float, float] | None = None
    steps: int = Field(5, ge=2, le=1000)
    log: bool = False
    integer: bool = False

    @model_validator(mode="after")
    def _one_kind(self):
        if (self.values is None) == (self.range is None):
            raise ValueError("an axis needs exactly one of 'values' or 'range'")
        if self.range is not None and self.log and min(self.range) <= 0:
            raise ValueError("a log range needs positive bounds")
        return self

    def grid(self) -> list[Scalar]:
        if self.values is not None:
            return list(self.values)
        lo, hi = self.range
        points = np.geomspace(lo, hi, self.steps) if self.log else np.linspace(lo, hi, self.steps)
        return [int(round(v)) for v in points] if self.integer else [float(v) for v in points]

    def sample(self, rng: np.random.Generator) -> Scalar:
        if self.values is not None:
            return self.values[int(rng.integers(len(self.values)))]
        lo, hi = self.range
        value = float(np.exp(rng.uniform(np.log(lo), np.log(hi)))) if self.log else float(rng.uniform(lo, hi))
        return int(round(value)) if self.integer else value


class SweepConfig(Strict):
    name: str = "sweep"
    base: str = Field(description="experiment TOML, relative to the sweep file")
    mode: Literal["grid", "random"] = "grid"
    samples: int = Field(20, ge=1, le=1_000_000)  # random mode: number of points
    seeds: int = Field(1, ge=1, le=10_000)  # trials per point, seeds seed_start, seed_start+1, ...
    seed_start: int = Field(0, ge=0)
    # Detectors to run at every point; default: the base experiment's [pipeline.detector].
    # A method other than the base's runs with its own defaults.
    methods: list[str] | None = None
    overrides: dict[str, Any] = Field(default_factory=dict)  # fixed changes to the base, dotted paths
    axes: list[Axis] = Field(min_length=1)
    # A trial succeeds when the seam was found, the weld covers >= 95 % of it
    # and its maximum cross-track error is within this bound.
    success_max_cte_mm: float = Field(2.0, gt=0.0)


@dataclass(frozen=True)
class SweepTrial:
    trial_id: str
    point: dict
    seed: int
    method: str
    config: ExperimentConfig

    @property
    def config_hash(self) -> str:
        return config_hash(self.config) + "-" + self.method


def load_sweep(path: str | Path) -> tuple[SweepConfig, ExperimentConfig]:
    """Read a sweep file and its base experiment; errors are one :class:`ConfigError` line."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such sweep file") from None
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{path}: not valid TOML ({err})") from None
    try:
        sweep = SweepConfig.model_validate(data)
    except ValidationError as err:
        raise ConfigError(f"{path}: {_describe(err.errors()[0])}") from None
    last_seed = sweep.seed_start + sweep.seeds - 1
    if last_seed > MAX_SEED:
        raise ConfigError(f"{path}: field 'seed_start': expected seed_start + seeds - 1 <= {MAX_SEED} (2**63 - 1), "
                          f"got {last_seed}")
    base_path = (path.parent / sweep.base).resolve()
    base = load_experiment(base_path)
    if sweep.overrides:
        try:
            base = with_overrides(base, sweep.overrides)
        except ConfigError as err:
            raise ConfigError(f"{path}: overrides: {str(err).split(': ', 1)[-1]}") from None
    return sweep, base


def expand(sweep: SweepConfig, base: ExperimentConfig, source: str = "sweep") -> list[SweepTrial]:
    """Every trial of the sweep, in a fixed order (points x seeds x methods)."""
    if sweep.mode == "grid":
        fields = [a.field for a in sweep.axes]
        points = [dict(zip(fields, combo)) for combo in itertools.product(*(a.grid() for a in sweep.axes))]
    else:
        rng = np.random.default_rng(np.random.SeedSequence([sweep.seed_start, 0x5EE9]))
        points = [{a.field: a.sample(rng) for a in sweep.axes} for _ in range(sweep.samples)]
    trials = []
    for index, point in enumerate(points):
        try:
            config = with_overrides(base, point)
        except ConfigError as err:
            raise ConfigError(f"{source}: point {index} {point}: {str(err).split(': ', 1)[-1]}") from None
        for k in range(sweep.seeds):
            seed = sweep.seed_start + k
            seeded = config.model_copy(update={"seed": seed, "name": f"{sweep.name}-p{index:04d}"})
            for method in sweep.methods or [base.pipeline.detector.method]:
                run = seeded if method == seeded.pipeline.detector.method else with_detector(seeded, method)
                trials.append(SweepTrial(f"p{index:04d}-s{seed}-{method}", point, seed, method, run))
    return trials


def trial_record(config_data: dict, trial_id: str, method: str) -> dict:
    """Run one trial in a worker and return its ``summary.json`` record (picklable in and out)."""
    return trial_records([(trial_id, method, config_data)])[0]


def trial_records(runs: list[tuple[str, str, dict]]) -> list[dict]:
    """Run one scene's trials, ``(trial_id, method, config_data)`` each, in a worker: one render, every method on it.

    The methods of one sweep point see the same image bytes, so the scene
    is built and rendered once (:class:`bogie_sim.trials.experiment.Views`).
    Each trial's failure is its own record.
    """
    worker_setup()
    from bogie_sim.config import validate_dict
    from bogie_sim.trials.experiment import Views, mujoco_warnings, run_trial, summary_record

    records = []
    with Views() as views:
        for trial_id, method, config_data in runs:
            config = validate_dict(config_data, source=trial_id)
            with mujoco_warnings() as warned:
                try:
                    records.append(summary_record(run_trial(config, trial=trial_id, method=method, figures=False,
                                                            views=views)))
                except Exception as err:  # noqa: BLE001: every failure of one trial is that trial's result
                    # A point of the sweep that cannot be built (e.g. a platband wider than
                    # the curve's radius), or whose physics blows up, is a result, not a
                    # reason to stop the other trials: it is stored with its error and
                    # shown in the report, and a rerun does not try it again.
                    records.append(failed_record(trial_id, config, method, err, warned))
    release_freed_memory()
    return records


def worker_setup() -> None:
    """Ready this process to run trials as one of several workers (a sweep's, or ``reproduce``'s).

    A worker is an entry point of its own (a Dask worker is started by the
    user): offscreen GL, the renderer's marches on this thread only (one
    trial per worker keeps every core busy already), big arrays mapped on
    their own (:func:`_map_large_arrays`) and an exit without the
    collector's last passes over its heap
    (:func:`bogie_sim.process_exit.skip_final_collection`). Cheap to call again.
    """
    from bogie_sim.gl import use_offscreen_gl
    from bogie_sim.process_exit import skip_final_collection

    use_offscreen_gl()
    from bogie_sim.world import raster

    raster.set_threads(1)
    _map_large_arrays()
    skip_final_collection()  # its exit is waited for: no collections over the worker's heap on the way out


#: Allocations at least this large are mapped afresh and unmapped when freed (glibc's ``M_MMAP_THRESHOLD``).
MMAP_THRESHOLD_BYTES = 4 << 20


def _map_large_arrays() -> None:
    """Have glibc map a frame's big arrays (>= :data:`MMAP_THRESHOLD_BYTES`) on their own and unmap them when freed.

    By default glibc raises its mmap threshold each time such a block is freed
    (up to 32 MB), after which a 1280x960 frame's per-pixel arrays (5-30 MB
    each) come from the heap and stay resident when freed until the end of
    the scene: measured, a worker's peak 597 -> 574 MB at 1280x960 for the
    same CPU time (their pages are faulted in afresh, a small share of what
    filling them costs). A fixed threshold ends that. Elsewhere than glibc
    this does nothing.
    """
    import ctypes
    import ctypes.util

    M_MMAP_THRESHOLD = -3
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        libc.mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES)
    except (OSError, AttributeError):
        pass


def release_freed_memory() -> None:
    """Hand the heap's free pages back to the system (glibc's ``malloc_trim``) once a scene's trials are done.

    A trial frees most of what it allocates (a frame's per-pixel arrays, the
    detector's stages), but the allocator keeps the freed pages and a
    worker's resident memory creeps up trial after trial by the heap's
    fragmentation (measured: 480 -> 570 MB over 8 trials at 640x480, 85 MB
    handed back by one trim). Elsewhere than glibc this does nothing.
    """
    import ctypes
    import ctypes.util

    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        libc.malloc_trim(0)
    except (OSError, AttributeError):
        pass


def _geometry_order(group: list[SweepTrial]) -> tuple:
    """What decides a scene's geometry (the workpiece, its seed, the camera and robot): equal tuples, one geometry.

    The finish comes last: within one geometry, the scenes of one finish
    (other light) follow each other, and keep the plates' textures too.
    """
    config = group[0].config
    return (config.workpiece.model_dump_json(), group[0].seed, config.camera.model_dump_json(), config.robot.model,
            config.surface.model_dump_json())


def _by_scene(todo: list[SweepTrial]) -> list[list[SweepTrial]]:
    """Consecutive trials of one scene (the methods of a point and seed) as one group, in order."""
    from bogie_sim.trials.experiment import view_key

    groups: list[list[SweepTrial]] = []
    last = None
    for t in todo:
        key = view_key(t.config, t.seed)
        if groups and key == last:
            groups[-1].append(t)
        else:
            groups.append([t])
        last = key
    return groups


def failed_record(trial_id: str, config: ExperimentConfig, method: str, err: BaseException,
                  warned: list[str] | None = None) -> dict:
    """The stored result of a trial that raised: its reason, and how many MuJoCo warnings came first."""
    kind = "" if isinstance(err, ValueError) else f"{type(err).__name__}: "
    text = " ".join(f"{kind}{err}".split())[:500] or type(err).__name__
    from bogie_sim.trials.seam_free import seam_free_fields

    record = {"trial": trial_id, "joint": config.workpiece.profile, "joint_type": config.workpiece.joint,
              "seed": config.seed, "method": method, "found": False, "reason": f"error: {text}",
              "error": text, "config_hash": config_hash(config), "metrics": {}, **seam_free_fields(config)}
    if warned is not None:
        record["mujoco_warnings"] = len(warned)
        record["metrics"]["mujoco_warnings"] = float(len(warned))
        if warned:
            record["mujoco_warning"] = warned[0]
    return record


def _die_with_parent(parent_pid: int) -> None:
    """Worker initializer: end this worker when the sweep that started it dies, even by SIGKILL.

    A killed parent cannot shut its pool down; without this its workers
    (and so multiprocessing's resource tracker, which waits for them) run on
    for as long as their current trial takes. On Linux the kernel sends the
    signal (``PR_SET_PDEATHSIG``); elsewhere a thread watches the parent.
    """
    import os
    import signal
    import sys
    import threading
    import time

    if sys.platform.startswith("linux"):
        try:
            import ctypes

            PR_SET_PDEATHSIG = 1
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent_pid:  # the parent died before the line above took effect
        os._exit(1)

    def watch():
        while os.getppid() == parent_pid:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="die-with-parent").start()


def _submit_local(workers: int):
    """A local pool of ``workers`` spawned processes that die with this one: ``(pool, submit, as_completed)``."""
    import multiprocessing
    import os
    from concurrent.futures import ProcessPoolExecutor, as_completed

    # spawn, not fork: each worker makes its own EGL context; a forked GL state is undefined.
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_die_with_parent, initargs=(os.getpid(),))
    return pool, pool.submit, as_completed


def _submit_dask(address: str):
    from distributed import Client, as_completed

    from bogie_sim.config import ConfigError

    try:
        client = Client(address, timeout=f"{DASK_CONNECT_S}s")
    except (OSError, TimeoutError, ValueError) as err:
        raise ConfigError(f"--scheduler {address}: cannot connect to a Dask scheduler within {DASK_CONNECT_S} s "
                          f"({type(err).__name__}: {' '.join(str(err).split())[:200]})") from None
    # pure=False: two trials with equal arguments are still two runs of the store's keys.
    return client, (lambda fn, *a: client.submit(fn, *a, pure=False)), as_completed


def run_sweep(sweep: SweepConfig, base: ExperimentConfig, out_dir: str | Path, workers: int = 2,
              scheduler: str | None = None, progress: bool = True, source: str = "sweep",
              limit: int | None = None) -> Path:
    """Run every trial of the sweep not yet in ``out_dir/results.sqlite``.

    Parameters
    ----------
    workers : int
        Local worker processes (ignored with ``scheduler``).
    scheduler : str, optional
        ``tcp://host:port`` of a Dask distributed scheduler.
    limit : int, optional
        Stop after this many new trials (tests use it to simulate an interruption).

    Returns
    -------
    Path
        The results store.
    """
    from tqdm import tqdm

    from bogie_sim.provenance import provenance

    from bogie_sim.trials.store import ResultStore

    out_dir = Path(out_dir)
    trials = expand(sweep, base, source=source)
    store = ResultStore(out_dir / "results.sqlite", writer=True)
    done = store.done()
    todo = [t for t in trials if done.get(t.trial_id) != t.config_hash]
    if limit is not None:
        todo = todo[:limit]
    bar = tqdm(total=len(trials), initial=len(trials) - len(todo), desc=sweep.name, unit="trial",
               disable=not progress, dynamic_ncols=True, smoothing=0.1)
    if not todo:
        bar.close()
        store.close()
        return out_dir / "results.sqlite"
    executor, submit, as_completed = _submit_dask(scheduler) if scheduler else _submit_local(workers)
    try:
        futures = {}
        # Scenes of one geometry one after the other, those of one finish together: a worker
        # keeps the last height field, parking pose, sky view factor and textures
        # (bogie_sim.world.scene), so an appearance sweep computes them once per workpiece,
        # seed (and finish), not once per trial.
        for group in sorted(_by_scene(todo), key=_geometry_order):
            future = submit(trial_records, [(t.trial_id, t.method, t.config.model_dump(mode="json")) for t in group])
            futures[future] = group
        for future in as_completed(list(futures)):
            group = futures[future]
            try:
                records = future.result()
            except BrokenProcessPool as err:
                # The worker process died (killed, out of memory): which trial killed
                # it is not known, so nothing is stored and a rerun resumes.
                raise ConfigError(f"{source}: a worker process died while running trials ({type(err).__name__}); "
                                  f"{len(store.done())} trials are stored; run the same command to resume, "
                                  f"with fewer --workers if the machine ran out of memory") from None
            except Exception as err:  # noqa: BLE001: e.g. a result that could not be sent back
                records = [failed_record(t.trial_id, t.config, t.method, err) for t in group]
            for t, record in zip(group, records):
                # Per trial: a resumed sweep may hold trials of two versions of the code.
                record["provenance"] = provenance()
                store.add(t.trial_id, t.config_hash, t.point, t.seed, record)
                bar.update(1)
    finally:
        bar.close()
        store.close()
        if scheduler:
            executor.close()
        else:
            executor.shutdown(wait=False, cancel_futures=True)
    return out_dir / "results.sqlite"


def report_sweep(sweep: SweepConfig, base: ExperimentConfig, out_dir: str | Path, worst_k: int = 5,
                 source: str = "sweep") -> Path:
    """Export ``results.csv`` and write the sweep report, re-running the worst trials with stage images.

    Same config and seed give the same image, so the worst cases' images are
    regenerated here rather than stored for every trial of a large sweep.
    """
    from bogie_sim.trials.experiment import run_trial
    from bogie_sim.trials.store import ResultStore
    from bogie_sim.reports.sweep_report import succeeded, write_sweep_report

    out_dir = Path(out_dir)
    with ResultStore(out_dir / "results.sqlite") as store:
        rows = store.rows()
        store.export_csv(out_dir / "results.csv")
    by_id = {t.trial_id: t for t in expand(sweep, base, source=source)}
    rows = [r for r in rows if r["trial_id"] in by_id]
    from bogie_sim.trials.seam_free import write_false_seams

    write_false_seams(rows, out_dir, source=sweep.name)  # seam-free scenes: false seams per method and kind

    def badness(row):
        cte = row["metrics"].get("cte_max_mm")
        return (succeeded(row, sweep.success_max_cte_mm), row["found"], -(cte if cte is not None else np.inf))

    worst = []
    buildable = [r for r in rows if not r["record"].get("error")]
    for row in sorted(buildable, key=badness)[:worst_k]:
        t = by_id[row["trial_id"]]
        folder = out_dir / "worst"
        run_trial(t.config, trial=t.trial_id, method=t.method, out_dir=folder, figures=True)
        worst.append((row, folder / t.trial_id))
    return write_sweep_report(rows, out_dir, [a.field for a in sweep.axes], sweep.success_max_cte_mm,
                              worst=worst, title=f"Sweep {sweep.name}")
