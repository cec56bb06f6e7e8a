"""A suite's scenes on a pool of worker processes (``bogie-sim reproduce --workers``).

Each scene (one test, every method on its one image) is one task for the
sweep's local pool (:func:`bogie_sim.trials.sweep._submit_local`: spawned
processes that die with this one, readied by
:func:`bogie_sim.trials.sweep.worker_setup`). A worker runs the scene's
trials with :func:`bogie_sim.trials.experiment.run_trial`, writes their files
and figures itself, and sends back each result without its images
(:func:`bogie_sim.reports.figure_worker.slim_result`: what the summary and
the report read). A trial computes the same bytes in any process, so the
files are those of the serial run; the results come back in the suite's
order whatever order the scenes finish in.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["scene_results", "run_scenes"]


def scene_results(name: str, config, methods: list, folders: dict, figures: bool) -> list:
    """Run one scene's trials (one per method, one render) in this worker; their slim results, in order."""
    from bogie_sim.reports.figure_worker import slim_result
    from bogie_sim.reports.trial_figures import trial_figures
    from bogie_sim.trials.experiment import Views, run_trial
    from bogie_sim.trials.sweep import release_freed_memory, worker_setup

    worker_setup()
    _freeze_libraries(methods)
    results = []
    with Views() as views:
        for method in methods:
            result = run_trial(config, trial=name, method=method, out_dir=folders[method], views=views,
                               figures=False)
            if figures and result.trace is not None:  # the figures run_suite draws in its serial run
                trial_figures(result, folders[method] / result.trial)
            results.append(slim_result(result))
    release_freed_memory()
    return results


_frozen = False


def _freeze_libraries(methods: list) -> None:
    """Load what the scenes' trials load (the renderer's MuJoCo and SciPy, the methods' modules, the figures'
    matplotlib), then leave it all out of the garbage collector's passes (``gc.freeze``); once per worker.

    The libraries are about 160 000 objects, there for good: every full
    collection (about one a scene) walked them, half of its 0.16 s
    (measured); frozen, it walks what the trials made. The frozen objects
    stay as they are (they would not be freed anyway).
    """
    global _frozen
    if _frozen:
        return
    import gc

    import bogie_sim.reports.trial_figures  # noqa: F401
    import bogie_sim.world.render  # noqa: F401
    from pipeline.methods import get_method

    for method in methods:
        get_method(method)
    gc.freeze()
    _frozen = True


def run_scenes(configs: list, folders: dict, methods: list, workers: int, figures: bool, on_scene) -> list:
    """Every ``(name, config)`` of ``configs`` as one task on ``workers`` processes.

    ``on_scene(index, results)`` is called in this process as each scene
    finishes (in the order they finish). Returns the results per scene, in
    the order of ``configs``.
    """
    from concurrent.futures.process import BrokenProcessPool

    from bogie_sim.config import ConfigError
    from bogie_sim.trials.sweep import _submit_local

    pool, submit, as_completed = _submit_local(min(workers, len(configs)))
    done: list = [None] * len(configs)
    finished = False
    try:
        futures = {submit(scene_results, name, config, methods, {m: Path(f) for m, f in folders.items()}, figures): i
                   for i, (name, config) in enumerate(configs)}
        for future in as_completed(list(futures)):
            index = futures[future]
            try:
                done[index] = future.result()
            except BrokenProcessPool as err:
                raise ConfigError(f"a worker process died while running {configs[index][0]} "
                                  f"({type(err).__name__}); with fewer --workers if the machine ran out of memory") \
                    from None
            on_scene(index, done[index])
        finished = True
    finally:
        # Waited for when all went well: the workers' CPU time is then this process's children's.
        pool.shutdown(wait=finished, cancel_futures=True)
    return done
