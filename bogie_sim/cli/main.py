"""The ``bogie-sim`` command (docs/contracts.md and the README hold the contracts).

A user's mistake (a bad experiment file, an unreadable image, a bad camera
file) ends with one line on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from bogie_sim.cli.errors import EXIT_USAGE, UserError
from bogie_sim.cli.overrides import add_fields_parser, add_set_argument, apply_sets
from bogie_sim.cli.view_scene import add_view_parser
from bogie_sim.cli.learned import add_learned_parsers
from bogie_sim.cli.conventions import (add_completion_parser, add_global_options, add_overwrite_argument,
                                      apply_global_options, print_trials, refuse_overwrite)
from bogie_sim.gl import use_offscreen_gl

MAX_SEED = 2**63 - 1  # what TOML (and the config's `seed` field) can hold
MAX_WORKERS = 256
SCHEDULER_CONNECT_S = 3.0


def _user_errors():
    """Exception types that mean "the user's input is wrong" (imported lazily)."""
    from bogie_sim.config import ConfigError
    from pipeline.camera import CameraFileError

    from bogie_sim.cli.detect_images import TruthFileError
    from bogie_sim.files import OutputError
    from bogie_sim.trials.budget import BudgetError
    from bogie_sim.trials.store import StoreBusyError
    from bogie_sim.cli.contrast_images import SeamFileError

    types = [UserError, ConfigError, CameraFileError, TruthFileError, OutputError, StoreBusyError, BudgetError,
             SeamFileError]
    try:
        from pipeline.io import ImageReadError

        types.append(ImageReadError)
    except ImportError:
        pass
    return tuple(types)


def _check_methods(methods, flag: str = "--method") -> None:
    """A method name the registry does not know is the user's typo: one line, exit 2."""
    import pipeline
    from pipeline.methods import get_method, is_method

    for name in methods:
        try:
            if name is not None and not is_method(name):  # a built-in name: its module is loaded where it runs
                get_method(name)
        except ValueError:
            raise UserError(f"{flag} {name!r}: expected one of {', '.join(pipeline.available_methods())}") from None


def _check_seed(seed: int | None) -> None:
    if seed is not None and not 0 <= seed <= MAX_SEED:
        raise UserError(f"--seed {seed}: expected an integer from 0 to {MAX_SEED} (2**63 - 1)")


def _check_workers(workers: int) -> None:
    if not 1 <= workers <= MAX_WORKERS:
        raise UserError(f"--workers {workers}: expected a number of processes from 1 to {MAX_WORKERS}")


def _check_count(value: int | None, flag: str, least: int) -> None:
    if value is not None and value < least:
        raise UserError(f"{flag} {value}: expected a whole number of at least {least}")


def _check_scheduler(address: str | None) -> None:
    """A Dask scheduler address that answers, within seconds, not Dask's 30 s wait."""
    if address is None:
        return
    import socket
    from urllib.parse import urlsplit

    hint = "expected tcp://HOST:PORT of a running `dask scheduler` (or leave --scheduler out to run locally)"
    try:
        parts = urlsplit(address)
        host, port = parts.hostname, parts.port
    except ValueError as err:
        raise UserError(f"--scheduler {address!r}: {err}; {hint}") from None
    if parts.scheme not in ("tcp", "tls") or not host or port is None or parts.path not in ("", "/"):
        raise UserError(f"--scheduler {address!r}: {hint}")
    try:
        with socket.create_connection((host, port), timeout=SCHEDULER_CONNECT_S):
            pass
    except OSError as err:
        why = "no answer" if isinstance(err, TimeoutError) else (err.strerror or str(err))
        raise UserError(f"--scheduler {address}: cannot connect ({why}) within {SCHEDULER_CONNECT_S:.0f} s; "
                        f"is the scheduler running there? (or leave --scheduler out to run locally)") from None


class _DryRunDone(Exception):
    """``--dry-run``: every input is checked and the cost estimated; stop before anything runs."""


def _check_budget(args, estimate) -> None:
    """Refuse a run whose estimated cost is above the budget (docs/guard.md), unless asked.

    With ``--dry-run`` print the estimate and stop: the inputs have been
    validated by then, and nothing is written.
    """
    from bogie_sim.trials.budget import BudgetError

    if getattr(args, "dry_run", False):
        print(f"dry run: {estimate.summary()}; nothing written")
        raise _DryRunDone
    if estimate.over and not getattr(args, "over_budget", False):
        raise BudgetError(estimate.refusal())


# ------------------------------------------------------------------ render
def cmd_render(args) -> int:
    from bogie_sim.trials.budget import estimate_experiment
    from bogie_sim.config import load_experiment
    from bogie_sim.trials.experiment import mujoco_warnings
    from bogie_sim.files import output_dir
    from bogie_sim.reports.render_files import write_render

    _check_seed(args.seed)
    config = load_experiment(args.experiment)
    if args.seed is not None:
        config = config.model_copy(update={"seed": args.seed})
    config = apply_sets(config, args.set, args.experiment)
    refuse_overwrite(args, ("config.toml", "fixed/config.toml"))
    _check_budget(args, estimate_experiment(config, physics=False, source=args.experiment))
    with mujoco_warnings() as warned:
        written = write_render(config, output_dir(args.out, "--out"))
    if warned:
        print(f"bogie-sim render: note: {len(warned)} MuJoCo warning(s), first: {warned[0]}", file=sys.stderr)
    for path in written:
        print(path)
    return 0


# ------------------------------------------------------------------ detect
def cmd_detect(args) -> int:
    from bogie_sim.cli.detect_images import detect_image, detect_images, image_inputs
    from pipeline.methods import DEFAULT_METHOD

    if args.workers is not None:
        _check_workers(args.workers)
    images = image_inputs(args.image)
    single = len(args.image) == 1 and len(images) == 1 and not Path(args.image[0]).is_dir()
    if not single:
        # Many images, one process: the detector's start-up is paid once (OUT is a folder).
        if args.truth:
            raise UserError("--truth goes with one image (it is that image's ground truth)")
        code, line = detect_images(images, Path(args.out), Path(args.camera) if args.camera else None,
                                   args.method or DEFAULT_METHOD, _parse_params(args.param),
                                   Path(args.debug) if args.debug else None, args.plane_z_mm,
                                   progress=not getattr(args, "quiet", False), workers=args.workers)
        print(line)
        return code
    summary = detect_image(
        image_path=images[0],
        out_path=Path(args.out),
        camera_path=Path(args.camera) if args.camera else None,
        method=args.method or DEFAULT_METHOD,
        params=_parse_params(args.param),
        debug_dir=Path(args.debug) if args.debug else None,
        truth_path=Path(args.truth) if args.truth else None,
        plane_z_mm=args.plane_z_mm,
    )
    print(summary)
    return 0


# ---------------------------------------------------------------- contrast
def cmd_contrast(args) -> int:
    from bogie_sim.cli import contrast_images as contrast_command
    from bogie_sim.files import output_file

    out = output_file(args.out, "--out") if args.out else None
    try:
        result = contrast_command.run(Path(args.image), Path(args.seam), out,
                                      Path(args.reference) if args.reference else None)
    except ValueError as err:
        if isinstance(err, contrast_command.SeamFileError):
            raise
        raise UserError(f"{args.seam}: {err}") from None
    measured = result["measured"]
    print(f"{args.image}: {measured['profiles']} profiles across the seam "
          f"(grey = {measured['grey']}, seam half-width {measured['half_width_px']:.1f} px)")
    for name, placed in result["against_sweep"].items():
        value = placed["value"]
        if value is None:
            print(f"  {name:18s} not measurable here")
        elif placed["percentile"] is None:
            print(f"  {name:18s} {value:6.3f}")
        else:
            low, high = placed["sweep_range"]
            verdict = "inside" if placed["covered"] else "OUTSIDE"
            print(f"  {name:18s} {value:6.3f}   percentile {placed['percentile']:5.1f} of the shop sweep's scenes "
                  f"(range {low:.3f}..{high:.3f}): {verdict} what the testbed covers")
    if result["reference"] is None:
        print("  (no shop-sweep reference found: run the shop sweep, see README 'The testbed looks like the shop')")
    return 0


# ------------------------------------------------------------- run/reproduce
def cmd_run(args) -> int:
    from bogie_sim.config import load_experiment
    from bogie_sim.trials.experiment import run_suite
    from bogie_sim.reports.trial_report import write_report

    from bogie_sim.trials.budget import estimate_experiment
    from bogie_sim.files import output_dir

    config = apply_sets(load_experiment(args.experiment), args.set, args.experiment)
    _check_methods([args.method or config.pipeline.detector.method])
    config = _with_detector(config, args.method, _parse_params(args.param), args.experiment)
    refuse_overwrite(args, ("summary.json",))
    _check_budget(args, estimate_experiment(config, source=args.experiment))
    program = None
    if args.program:
        # Weld an exported G-code program instead of the planned path (README "Weld programs out").
        from bogie_sim.cli.export_program import load_program

        program = load_program(args.program)
    output_dir(args.out, "--out")
    results = run_suite([(config.name, config)], args.out, program=program)
    _note_warnings(results)
    report = write_report(results, Path(args.out), title=f"bogie-sim run: {config.name}")
    print_trials(args, results)
    print(f"report: {report}")
    return 0


def _note_warnings(results) -> None:
    """One stderr line per trial whose physics MuJoCo warned about (the warnings are in its record)."""
    for r in results:
        if r.mujoco_warnings:
            print(f"bogie-sim: note: trial {r.trial}: {int(r.metrics.get('mujoco_warnings', 0))} MuJoCo warning(s), "
                  f"first: {r.mujoco_warnings[0]}", file=sys.stderr)


def cmd_reproduce(args) -> int:
    from bogie_sim.reports.trial_report import write_report
    from bogie_sim.trials.reproduce import paper_suite
    from bogie_sim.trials.experiment import run_suite

    from bogie_sim.trials.experiment import summary_record, write_summary

    from bogie_sim.trials.budget import estimate_suite
    from bogie_sim.files import output_dir

    _check_count(args.tests, "--tests", 1)
    if args.dev and not args.ablation:
        raise UserError("--dev goes with --ablation: the development scenes are for choosing parameters")
    if args.dev:
        from bogie_sim.trials.devset import dev_suite

        suite = dev_suite(width=args.width, height=args.height, tests=args.tests)
    else:
        suite = paper_suite(width=args.width, height=args.height, tests=args.tests)
    per_joint = max(sum(c.workpiece.profile == p for _, c in suite) for p in ("straight", "parabolic"))
    if args.tests is not None and args.tests > per_joint:
        raise UserError(f"--tests {args.tests}: there are {per_joint} tests of each joint; expected 1 to {per_joint}")
    suite = [(name, apply_sets(config, args.set, f"reproduce {name}")) for name, config in suite]
    refuse_overwrite(args, ("summary.json", "ablation.csv", "realistic.csv"))
    if args.ablation and args.realistic:
        raise UserError("--ablation and --realistic are two runs: give one")
    if args.ablation:
        return _reproduce_ablation(args, suite)
    if args.realistic:
        return _reproduce_realistic(args, suite)
    # The paper's method as published, and the default detector beside it.
    methods = args.method or ["paper", "robust"]
    _check_methods(methods)
    _check_workers(args.workers)
    _check_budget(args, estimate_suite([config for _, config in suite], runs_per_config=len(methods),
                                       source="reproduce"))
    output_dir(args.out, "--out")
    # DIR/METHOD/TRIAL whatever the number of methods: a script finds a trial in the same place.
    # Each test's scene is rendered once for all methods.
    all_results = run_suite(suite, Path(args.out), methods=methods, figures=args.figures, workers=args.workers)
    # One summary.json for all methods, side by side, as the README names it.
    write_summary(args.out, [summary_record(r) for r in all_results])
    title = "The paper's 8 tests, reproduced" if len(suite) == 8 else f"The paper's tests, {len(suite)} of 8, reproduced"
    report = write_report(all_results, Path(args.out), title=title, paper_bounds=True)
    print_trials(args, all_results)
    print(f"report: {report}")
    return 0


def _reproduce_ablation(args, suite) -> int:
    """``reproduce --ablation``: the published method, each addition alone, all of them; and the sensitivity."""
    from bogie_sim.files import output_dir
    from bogie_sim.trials.ablation import SENSITIVITY, VARIANTS, run_ablation, write_ablation
    from bogie_sim.trials.budget import estimate_suite

    if args.method:
        raise UserError("--ablation runs the paper's method and its variants; it takes no --method")
    # A render per test, then a detection and a weld per variant (about a third of a trial each).
    runs = 1 + (len(VARIANTS) + sum(len(v) for v in SENSITIVITY.values()) / 2) / 3
    _check_budget(args, estimate_suite([config for _, config in suite], runs_per_config=max(1, round(runs)),
                                       source="reproduce --ablation"))
    output_dir(args.out, "--out")
    rows, sens_rows = run_ablation(suite, sensitivity=not args.no_sensitivity)
    title = ("The development scenes (experiments/dev/): the published method and each addition" if args.dev
             else "The paper's 8 tests: the published method and each addition")
    report = write_ablation(rows, sens_rows, Path(args.out), title)
    print(f"ablation: {Path(args.out) / 'ablation.csv'}")
    print(f"report: {report}")
    return 0


def _reproduce_realistic(args, suite) -> int:
    """``reproduce --realistic``: each test (and two tee joints) ideal and under real error sources, the error split."""
    from bogie_sim.files import output_dir
    from bogie_sim.trials.budget import estimate_suite
    from bogie_sim.trials.realistic import realistic_suite, run_realistic, write_realistic

    methods = args.method or ["paper", "paper_plus"]
    _check_methods(methods)
    cases = realistic_suite(suite)
    _check_budget(args, estimate_suite([real for _, _, real in cases], runs_per_config=2 * len(methods),
                                       source="reproduce --realistic"))
    output_dir(args.out, "--out")
    rows = run_realistic(suite, methods)
    report = write_realistic(rows, Path(args.out), "The paper's tests under real error sources, beside the ideal run")
    print(f"realistic: {Path(args.out) / 'realistic.csv'}")
    print(f"report: {report}")
    return 0


# ------------------------------------------------------------------- sweep
def _sweep_and_report(args, sweep, base, report: bool = True) -> int:
    """Estimate, check the scheduler, run the sweep into ``--out`` and write its report (sweep and compare)."""
    from bogie_sim.files import output_dir
    from bogie_sim.trials.budget import estimate_sweep
    from bogie_sim.trials.sweep import report_sweep, run_sweep

    _check_count(args.limit, "--limit", 1)
    _check_budget(args, estimate_sweep(sweep, base, workers=args.workers, source=args.sweep))
    _check_scheduler(args.scheduler)
    output_dir(args.out, "--out")
    store = run_sweep(sweep, base, args.out, workers=args.workers, scheduler=args.scheduler, source=args.sweep,
                      limit=args.limit)
    print(f"results: {store} (CSV: {Path(args.out) / 'results.csv'})")
    if report:
        print(f"report: {report_sweep(sweep, base, args.out, worst_k=args.worst, source=args.sweep)}")
    return 0


def cmd_sweep(args) -> int:
    from bogie_sim.trials.sweep import load_sweep

    _check_workers(args.workers)
    _check_count(args.worst, "--worst", 0)
    sweep, base = load_sweep(args.sweep)
    base = apply_sets(base, args.set, args.sweep)
    _check_methods(sweep.methods or [base.pipeline.detector.method], flag=f"{args.sweep}: methods")
    return _sweep_and_report(args, sweep, base, report=not args.no_report)


def cmd_compare(args) -> int:
    import pipeline
    from bogie_sim.trials.sweep import load_sweep

    _check_workers(args.workers)
    _check_count(args.worst, "--worst", 0)
    sweep, base = load_sweep(args.sweep)
    base = apply_sets(base, args.set, args.sweep)
    methods = args.methods.split(",") if args.methods else pipeline.available_methods()
    _check_methods(methods, flag="--methods")
    sweep = sweep.model_copy(update={"methods": methods, "name": f"{sweep.name}-compare"})
    return _sweep_and_report(args, sweep, base)


# ----------------------------------------------------------------- regress
def _parse_params(pairs: list[str] | None) -> dict:
    params = {}
    for pair in pairs or []:
        key, sep, text = pair.partition("=")
        if not sep or not key:
            raise UserError(f"--param {pair!r}: expected NAME=VALUE")
        try:
            value = json.loads(text)
        except json.JSONDecodeError:
            value = text
        params[key] = value
    return params


def _with_detector(config, method, params, source):
    """The experiment with ``--method`` / ``--param`` applied: one detector setting, validated."""
    from bogie_sim.config import ConfigError, with_detector

    if not method and not params:
        return config
    try:
        return with_detector(config, method, params)
    except ConfigError as err:
        shown = " ".join([f"--method {method}"] * bool(method) + [f"--param {k}={v!r}" for k, v in params.items()])
        raise UserError(f"{source}: {shown}: {str(err).split(': ', 1)[-1]}") from None


def cmd_regress(args) -> int:
    from bogie_sim.files import output_file
    from bogie_sim.trials.regress import BASELINE, REGRESS_DIR, main_regress
    from pipeline.methods import DEFAULT_METHOD

    _check_methods([args.method])
    if args.update and args.param:
        # The baseline is each method's default setting; a tried parameter is compared with it, not stored.
        raise UserError("--update with --param: the baseline holds each method's defaults; "
                        "change the default in pipeline/methods, then --update without --param")
    if args.update and args.baseline:
        output_file(args.baseline, "--baseline")
    scenes = Path(args.scenes) if args.scenes else REGRESS_DIR
    if args.dry_run:
        from bogie_sim.trials.budget import estimate_suite
        from bogie_sim.trials.regress import read_baseline, regress_configs

        baseline = Path(args.baseline) if args.baseline else BASELINE
        method = args.method or DEFAULT_METHOD
        if not args.update and method not in read_baseline(baseline)["methods"]:
            raise UserError(f"{baseline}: no baseline for method {method!r}; create it with "
                            f"`bogie-sim regress --method {method} --update`")
        configs = regress_configs(args.method or DEFAULT_METHOD, _parse_params(args.param), scenes)
        _check_budget(args, estimate_suite(configs, source="regress"))
    return main_regress(Path(args.baseline) if args.baseline else BASELINE, update=args.update,
                        method=args.method or DEFAULT_METHOD, params=_parse_params(args.param), folder=scenes)


# ------------------------------------------------------------------- bench
def cmd_bench(args) -> int:
    import tempfile

    from bogie_sim.bench import stages as bench

    _check_count(args.repeats, "--repeats", 1)
    _check_count(args.runs, "--runs", 1)
    _check_count(args.width, "--width", 32)
    _check_count(args.height, "--height", 32)

    if args.startup or args.throughput:
        return _bench_goals(args)
    if args.testbed:
        if args.out:
            from bogie_sim.files import output_file

            output_file(args.out, "--out")
        from bogie_sim.bench.testbed import print_table, time_trial_steps
        from bogie_sim.files import write_json_atomic
        from bogie_sim.trials.reproduce import PAPER_DIR

        figures = time_trial_steps(PAPER_DIR / "parabolic_2.toml", repeats=args.repeats)
        print_table(figures)
        if args.out:
            write_json_atomic(args.out, figures)
        return 0
    image = args.image
    if args.out:
        from bogie_sim.files import output_file

        output_file(args.out, "--out")
    with tempfile.TemporaryDirectory() as tmp:
        if image is None:
            # A rendered workshop scene, not a synthetic one: the texture,
            # rust and shadows decide how much work the later stages do.
            from bogie_sim.config import load_experiment, with_overrides
            from bogie_sim.trials.reproduce import PAPER_DIR
            from bogie_sim.world import render
            from bogie_sim.world import scene as scene_mod
            from bogie_sim.files import write_png_atomic

            config = with_overrides(load_experiment(PAPER_DIR / "parabolic_2.toml"),
                                    {"camera.width": args.width, "camera.height": args.height})
            with scene_mod.build(config) as built:
                image = str(write_png_atomic(Path(tmp) / "frame.png", render.capture(built, "fixed").rgb))
            print(f"frame: experiments/paper/parabolic_2.toml rendered at {args.width}x{args.height}")
        import pipeline

        rgb = pipeline.read_image(image)
        print(bench.format_table(bench.run_benchmark(args.width, args.height, args.repeats, rgb)))
        _bench_methods(image, args.repeats)
    return 0


def _bench_goals(args) -> int:
    """``bench --startup`` / ``--throughput``: issue 14's whole-process figures into the benchmark file."""
    import tempfile

    from bogie_sim.bench.results import DEFAULT_PATH, machine, record_section
    from bogie_sim.files import output_file

    out = args.out or str(DEFAULT_PATH)
    output_file(out, "--out")
    for wanted, section in ((args.startup, "startup"), (args.throughput, "throughput")):
        if not wanted:
            continue
        before = machine()
        with tempfile.TemporaryDirectory() as tmp:
            if section == "startup":
                from bogie_sim.bench.startup import startup_figures

                figures = startup_figures(Path(tmp), repeats=args.repeats, runs=args.runs)
            else:
                from bogie_sim.bench.throughput import throughput_figures

                _check_count(args.trials, "--trials", 2)
                figures = throughput_figures(Path(tmp), runs=args.runs, trials=args.trials, demo=not args.no_demo)
        print(f"{section}: {record_section(out, section, figures, before, args.repeats)}")
    return 0


def _bench_methods(image_path: str, repeats: int) -> None:
    """Whole-detector time of every registered method on the same frame, one thread, median."""
    import statistics

    import cv2

    import pipeline

    cv2.setNumThreads(1)
    rgb = pipeline.read_image(image_path)
    print("\nevery method on the same frame, 1 thread (median ms, found)")
    for method in pipeline.available_methods():
        pipeline.detect(rgb, method=method)  # warm-up: numba compile / caches
        times, found = [], False
        for _ in range(max(repeats, 1)):
            detection = pipeline.detect(rgb, method=method)
            times.append(detection.timings_ms["total"])
            found = detection.found
        print(f"  {method:14s} {statistics.median(times):8.1f} ms   found={found}")


def _add_cost_options(p) -> None:
    """``--dry-run`` and ``--over-budget`` of every command that runs trials (docs/guard.md)."""
    p.add_argument("--dry-run", action="store_true",
                   help="check every input and print the estimated cost; run nothing, write nothing")
    p.add_argument("--over-budget", action="store_true",
                   help="run even when the estimated cost is above the budget (docs/guard.md)")


def _add_sweep_run_options(p) -> None:
    """``--set`` on a sweep's base experiment (after its [overrides]: every point), and ``--limit`` on the trials run now."""
    add_set_argument(p)
    p.add_argument("--limit", type=int, help="run at most N trials not yet stored, in the sweep's order (the same "
                                             "command again goes on with the next ones)")


def _add_param_option(p) -> None:
    """``--param NAME=VALUE``: a field of the detector setting (:func:`bogie_sim.config.with_detector`)."""
    p.add_argument("--param", action="append", metavar="NAME=VALUE",
                   help="a parameter of the detector (repeat; VALUE as JSON, e.g. 0.5 or [0.3,0.3,0.4])")


def build_parser(detailed_export: bool = True) -> argparse.ArgumentParser:
    """The whole command line; ``detailed_export=False`` leaves out ``export``'s options (see :func:`main`)."""
    parser = argparse.ArgumentParser(
        prog="bogie-sim",
        description="Find weld seams on steel with a camera, and test the detector in a MuJoCo welding testbed.",
        epilog="Each command has --help. Wrong input: one line on stderr, exit code 2.")
    add_global_options(parser)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("render", help="render an experiment's scene: image, labels, camera, truth, config")
    p.add_argument("experiment", help="experiment TOML file")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--seed", type=int, help="override the experiment's seed")
    add_set_argument(p)
    add_overwrite_argument(p)
    _add_cost_options(p)
    p.set_defaults(func=cmd_render)

    p = sub.add_parser("detect", help="find weld seams in any RGB image, or in a folder of them")
    p.add_argument("image", nargs="+",
                   help="image file (PNG, JPEG, ...); several, a folder or a glob: one OUT folder of NAME.json")
    p.add_argument("--camera", help="camera.json: also map seams to the table plane in mm")
    p.add_argument("--method", default=None, help="detector (default: robust; see `pipeline.available_methods()`)")
    p.add_argument("--out", required=True, help="OUT.json (one image) or a folder (several)")
    _add_param_option(p)
    p.add_argument("--debug", help="folder for an image of every stage")
    p.add_argument("--truth", help="truth.json from `bogie-sim render`: print the vision error")
    p.add_argument("--plane-z-mm", type=float, default=None,
                   help="height of the seam plane above the table (default: truth's, else 0)")
    p.add_argument("--workers", type=int, default=None,
                   help="several images: processes sharing them (default: one per CPU, at least 10 images each)")
    p.set_defaults(func=cmd_detect)

    p = sub.add_parser("contrast", help="seam and plate contrast of a photograph, against the shop sweep's scenes")
    p.add_argument("image", help="image file (PNG, JPEG, ...)")
    p.add_argument("--seam", required=True,
                   help="SEAM.json: {\"points_px\": [[u, v], ...]} (or a detect OUT.json, or a bare list)")
    p.add_argument("--reference", help="contrast reference JSON (default: the shipped shop sweep's)")
    p.add_argument("--out", help="also write the figures to this JSON file")
    p.set_defaults(func=cmd_contrast)

    p = sub.add_parser("run", help="run one experiment end to end (detect, plan, weld, measure)")
    p.add_argument("experiment", help="experiment TOML file")
    p.add_argument("--method", default=None, help="detector (default: the experiment's [pipeline.detector])")
    _add_param_option(p)
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--program", metavar="FILE.gcode",
                   help="weld this G-code program (from `bogie-sim export --format gcode`) instead of the planned path")
    add_set_argument(p)
    add_overwrite_argument(p)
    _add_cost_options(p)
    p.set_defaults(func=cmd_run)

    from bogie_sim.cli.export_program import add_export_parser

    add_export_parser(sub, detailed=detailed_export)

    p = sub.add_parser("reproduce", help="the paper's 4 straight and 4 parabolic tests")
    p.add_argument("--method", action="append", help="detector; repeat to compare (default: paper and robust)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--width", type=int, default=None, help="camera width (default: the tests' 1280)")
    p.add_argument("--height", type=int, default=None, help="camera height (default: the tests' 960)")
    p.add_argument("--tests", type=int, default=None, help="run only the first N of each joint type")
    p.add_argument("--figures", action=argparse.BooleanOptionalAction, default=True,
                   help="write each trial's figures (default); --no-figures writes the data and the report only")
    p.add_argument("--workers", type=int, default=2,
                   help="local worker processes the tests run on, each test's methods in one (default 2)")
    p.add_argument("--ablation", action="store_true",
                   help="the published method, each paper_plus addition alone and all of them: ablation.csv, "
                        "a sensitivity figure and the report")
    p.add_argument("--no-sensitivity", action="store_true", help="with --ablation: skip the sensitivity figure")
    p.add_argument("--dev", action="store_true",
                   help="with --ablation: on the development scenes (experiments/dev/), where parameters are chosen")
    p.add_argument("--realistic", action="store_true",
                   help="each test ideal and with a calibrated camera model, a shop gantry, sensor noise and JPEG, "
                        "plus tee joints: the error split (calibration, vision, tracking)")
    add_set_argument(p)
    add_overwrite_argument(p)
    _add_cost_options(p)
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("sweep", help="vary config fields over a grid or random samples; resumable")
    p.add_argument("sweep", help="sweep TOML file")
    p.add_argument("--out", required=True, help="output folder (results.sqlite, results.csv, report)")
    p.add_argument("--workers", type=int, default=2, help="local worker processes (default 2)")
    p.add_argument("--scheduler", help="Dask scheduler address tcp://host:port: run the trials on that cluster")
    p.add_argument("--worst", type=int, default=5, help="worst trials to re-run with stage images (default 5)")
    p.add_argument("--no-report", action="store_true", help="only run and store the trials")
    _add_sweep_run_options(p)
    _add_cost_options(p)
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("compare", help="every detector on the same scenes of a sweep, side by side")
    p.add_argument("sweep", help="sweep TOML file (its scenes; its methods are replaced)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--methods", help="comma-separated detectors (default: all registered)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--scheduler", help="Dask scheduler address tcp://host:port")
    p.add_argument("--worst", type=int, default=5)
    _add_sweep_run_options(p)
    _add_cost_options(p)
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("regress", help="run the fixed regression scenes and compare with the baseline")
    p.add_argument("--baseline", help="baseline JSON (default experiments/baseline.json)")
    p.add_argument("--update", action="store_true", help="rewrite the baseline with this run's figures")
    p.add_argument("--method", default=None, help="detector (default: robust)")
    p.add_argument("--param", action="append", metavar="NAME=VALUE", help="detector parameter to try")
    p.add_argument("--scenes", help="folder of scene TOML files (default experiments/regress)")
    p.add_argument("--dry-run", action="store_true",
                   help="check the baseline, the method and its parameters and print the estimated cost; run nothing")
    p.set_defaults(func=cmd_regress)

    p = sub.add_parser("bench", help="time each detector stage against a scipy.ndimage reference")
    p.add_argument("--width", type=int, default=1280)
    p.add_argument("--height", type=int, default=960)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--image", help="benchmark on this image instead of a rendered scene")
    p.add_argument("--testbed", action="store_true",
                   help="time the steps of a whole trial (build, render, detect, plan, physics) instead")
    p.add_argument("--startup", action="store_true",
                   help="whole-process start-up: --help, detect IMAGE, detect DIR (into the benchmark file)")
    p.add_argument("--throughput", action="store_true",
                   help="sweep trials per hour at 640x480 and 1280x960 on 2 workers, and make demo's run")
    p.add_argument("--trials", type=int, default=20, help="with --throughput: trials per sweep (default 20)")
    p.add_argument("--runs", type=int, default=1,
                   help="with --startup / --throughput: runs of each long figure (detect DIR, each sweep, the demo; "
                        "default 1, so that both take about 5 minutes on a quiet machine); --repeats is the one-shot "
                        "commands'")
    p.add_argument("--no-demo", action="store_true", help="with --throughput: skip timing `bogie-sim reproduce`")
    p.add_argument("--out", help="with --testbed: write the figures to this JSON file; with --startup or "
                                 "--throughput: the benchmark file (default bench/results.json)")
    p.set_defaults(func=cmd_bench)

    from bogie_sim.cli.calibrate import add_calibrate_parser

    add_calibrate_parser(sub)
    add_learned_parsers(sub)
    add_fields_parser(sub)
    add_view_parser(sub)
    add_completion_parser(sub)
    return parser


def _command_word(argv: list[str]) -> str | None:
    """The command ``argv`` names (the first word that is not an option: the global options take no value)."""
    return next((word for word in argv if not word.startswith("-")), None)


def main(argv: list[str] | None = None) -> int:
    from bogie_sim.process_exit import skip_final_collection

    use_offscreen_gl()
    skip_final_collection()  # a command's exit: no collections over what it loaded
    argv = sys.argv[1:] if argv is None else list(argv)
    # Only `export` itself needs its --format choices, which load pipeline.export (NumPy, OpenCV).
    parser = build_parser(detailed_export=_command_word(argv) == "export")
    args = parser.parse_args(argv)
    apply_global_options(args)
    try:
        return args.func(args)
    except _DryRunDone:
        return 0
    except _user_errors() as err:
        print(f"bogie-sim {args.command}: error: {err}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"bogie-sim {args.command}: interrupted; finished results are on disk", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
