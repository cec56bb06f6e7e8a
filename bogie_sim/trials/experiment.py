"""One trial end to end, and suites of trials with their ``summary.json``.

A trial is docs/conventions.md, 'Data flow' in order: build the scene, capture the fixed
camera's image, detect the seam, plan the weld path, execute it with the
robot in physics, and measure the torch path against the analytic seam.
Every arrow is a plain function call on plain data; this module only wires
them together and writes what they return.
"""

from __future__ import annotations

import copy
import hashlib
import json
import re
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bogie_sim.config import ExperimentConfig, config_hash, resolved_toml, with_detector
from bogie_sim.files import (EncodedImages, output_dir, write_bytes_atomic, write_json_atomic, write_png_atomic,
                             write_text_atomic)
from bogie_sim.provenance import provenance

__all__ = ["TrialResult", "View", "Views", "view_key", "run_trial", "run_suite", "summary_record", "write_summary", "safe_name",
           "mujoco_warnings", "write_trial_images"]

# Where the planned path starts: the seam end nearest the robot's home corner,
# so every trial welds in the same direction (-x to +x for the default pose).
HOME_MM = (-1000.0, 0.0)


def safe_name(name: str) -> str:
    """``name`` as one folder name that stays inside its parent: ``../../x`` -> ``x``, ``/tmp/a b`` -> ``tmp_a_b``.

    Letters, digits, ``.``, ``_`` and ``-`` are kept; every other run of
    characters (``/``, ``\\``, spaces, ...) becomes one ``_``; leading and
    trailing dots and underscores go, so no name is ``.``, ``..`` or hidden.
    """
    cleaned = re.sub(r"[^A-Za-z0-9._-]+", "_", str(name)).strip("._")[:120]
    return cleaned or "trial"


# Every open `mujoco_warnings()` block collects each warning (they nest: a sweep
# worker's block around a trial's own).
_WARNING_SINKS: list[list[str]] = []
_PREVIOUS_HANDLER: list = []


def _on_mujoco_warning(message: str) -> None:
    for sink in _WARNING_SINKS:
        sink.append(" ".join(str(message).split()))


@contextmanager
def mujoco_warnings():
    """Collect MuJoCo's warnings into a list instead of the console and ``MUJOCO_LOG.TXT``.

    MuJoCo's own handler prints each warning and appends it to
    ``MUJOCO_LOG.TXT`` in the working directory (tens of MB when a simulation
    goes unstable); inside this block they go to the yielded list, which the
    trial's record counts. The handler is process-wide: trials running at the
    same time in threads of one process (a Dask worker with several threads)
    each count all of them.
    """
    import mujoco

    sink: list[str] = []
    if not _WARNING_SINKS:
        _PREVIOUS_HANDLER[:] = [mujoco.get_mju_user_warning()]
        mujoco.set_mju_user_warning(_on_mujoco_warning)
    _WARNING_SINKS.append(sink)
    try:
        yield sink
    finally:
        _WARNING_SINKS.remove(sink)
        if not _WARNING_SINKS:
            mujoco.set_mju_user_warning(_PREVIOUS_HANDLER[0] if _PREVIOUS_HANDLER else None)


@dataclass
class TrialResult:
    """What one trial produced; ``metrics`` is a flat dict of floats."""

    trial: str
    config: ExperimentConfig
    seed: int
    method: str
    found: bool
    metrics: dict
    timings_s: dict = field(default_factory=dict)
    reason: str = ""
    # Heavy data for figures, kept in memory only.
    frame: object = None
    detection: object = None
    path: object = None
    trace: object = None
    truth: object = None  # None: a seam-free scene
    plane_z_m: float = 0.0  # the plane the detector was told the plates' top is at (the seam plane)
    contrast: dict = field(default_factory=dict)
    mujoco_warnings: list = field(default_factory=list)  # the first few, verbatim
    program: object = None  # the G-code program welded instead of the plan (pipeline.export.GcodeProgram)
    scan: object = None  # the hand-eye scan the path came from ([scan]; bogie_sim.trials.scan.ScanResult)


def _seam_to_follow(detection):
    """The longest detected seam: the testbed's scenes hold one joint each."""
    lengths = [np.sum(np.linalg.norm(np.diff(s.points_px, axis=0), axis=1)) for s in detection.seams]
    return detection.seams[int(np.argmax(lengths))]


def view_key(config: ExperimentConfig, seed: int) -> str:
    """What decides a trial's scene and image: the whole config but its name and detector, and the seed.

    Trials with equal keys (the same point of a sweep run by several
    methods) see the same model and the same image bytes, so one
    :class:`Views` renders it once for all of them.
    """
    data = config.model_dump(mode="json")
    data.pop("name", None)
    data["pipeline"].pop("detector", None)
    data["seed"] = int(seed)
    text = json.dumps(data, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass
class View:
    """A built scene and the frame its trial camera took: what every method of one scene starts from."""

    key: str
    scene: object
    frame: object
    timings_s: dict
    warnings: list
    data: object = None  # the hand-eye camera's MjData, or None for the fixed camera
    contrast: dict | None = None  # measure_contrast of the frame, measured by its first trial (the frame is read only)
    encoded: EncodedImages = field(default_factory=EncodedImages)  # the PNGs its trials wrote, by their pixels


class Views:
    """The last scene and frame, kept for the next trial of the same :func:`view_key` (one entry).

    Use it as a context manager around the trials of one scene (``with
    Views() as views: run_trial(..., views=views)``): leaving it, or a trial
    of another scene, closes the kept scene. The frame is only read by the
    trials, never changed.
    """

    def __init__(self, frame=None) -> None:
        self.view: View | None = None
        self.hits = 0
        # A frame rendered earlier for the first scene asked for (run_trial's frame=): not rendered again.
        self._frame = frame

    def get(self, config: ExperimentConfig, seed: int) -> View:
        key = view_key(config, seed)
        if self.view is not None and self.view.key == key:
            self.hits += 1
            return self.view
        self.close()
        self.view = _make_view(config, seed, key, frame=self._frame)
        self._frame = None
        return self.view

    def close(self) -> None:
        if self.view is not None:
            self.view.scene.close()
            self.view = None

    def __enter__(self) -> "Views":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _make_view(config: ExperimentConfig, seed: int, key: str = "", frame=None) -> View:
    """Build the scene and capture the trial's camera: the two steps shared by every method."""
    from bogie_sim.world import render
    from bogie_sim.world import scene as scene_mod

    timings: dict[str, float] = {}
    with mujoco_warnings() as warned:
        tic = time.perf_counter()
        scene = scene_mod.build(config, seed)
        timings["build_s"] = time.perf_counter() - tic
        try:
            tic = time.perf_counter()
            data = None  # the robot's state the hand-eye camera is posed by (the calibration reuses it)
            if config.pipeline.camera == "hand_eye":
                from bogie_sim.reports.render_files import hand_eye_data

                data = hand_eye_data(scene)
                if frame is None:
                    frame = render.capture(scene, "hand_eye", data)
            elif frame is None:
                frame = render.capture(scene, "fixed")
            timings["render_s"] = time.perf_counter() - tic
        except BaseException:
            scene.close()
            raise
    return View(key=key, scene=scene, frame=frame, timings_s=timings, warnings=list(warned), data=data)


def run_trial(
    config: ExperimentConfig,
    trial: str | None = None,
    method: str | None = None,
    seed: int | None = None,
    out_dir: str | Path | None = None,
    figures: bool = True,
    program=None,
    views: Views | None = None,
    frame=None,
    writer=None,
) -> TrialResult:
    """Run one trial: scene -> image -> detection -> path -> physics -> metrics.

    On a seam-free scene (``workpiece.kind`` ``"plate"`` or ``"none"``) it
    stops after the detection: nothing is welded, ``found`` is a false seam
    and the metrics count the seams reported (:mod:`bogie_sim.trials.seam_free`).

    Parameters
    ----------
    config : ExperimentConfig
        The resolved experiment.
    trial : str, optional
        Name of the trial; defaults to ``config.name``. It becomes
        :func:`safe_name` of it, the folder under ``out_dir``.
    method : str, optional
        Run this detector instead of ``config.pipeline.detector``'s method
        (with that method's defaults: see :func:`bogie_sim.config.with_detector`).
    seed : int, optional
        Overrides ``config.seed``.
    out_dir : path, optional
        When given, the trial's files are written to ``out_dir/trial/``.
    figures : bool
        Write the Fig. 12/13-style figures as well (needs ``out_dir``).
    program : pipeline.export.GcodeProgram, optional
        Weld this exported program instead of the path planned from the
        image (``bogie-sim run --program``): the image is still rendered and
        searched, and the metrics score what the program makes the torch do.
    views : Views, optional
        Take the scene and frame from here when the previous trial had the
        same :func:`view_key` (another method on the same scene), and leave
        them there for the next; ``None`` builds and renders afresh and
        frees the scene at the end. Either way the image bytes are the same.
    frame : bogie_sim.world.render.Frame, optional
        This scene's image, captured earlier by a trial of the same scene and
        seed (``result.frame``): used instead of rendering again, which gives
        the same bytes (``bogie-sim regress`` runs several detectors on one
        render of each scene). Not with ``views``.
    writer : bogie_sim.reports.figure_worker.FigureWriter, optional
        Writes the trial's ``image.png`` and stage images (in its background
        process) instead of this one; the caller closes it before reading them.
    """
    seed = config.seed if seed is None else int(seed)
    if seed != config.seed:
        config = config.model_copy(update={"seed": seed})
    if method is not None and method != config.pipeline.detector.method:
        config = with_detector(config, method)
    method = config.pipeline.detector.method
    trial = safe_name(trial or config.name)

    if frame is not None and views is not None:
        raise ValueError("run_trial: give frame or views, not both")
    own = views is None
    views = Views(frame) if own else views
    try:
        hits = views.hits
        view = views.get(config, seed)
        # A view taken over cost this trial nothing: its build and render are the first trial's.
        timings = dict(view.timings_s) if views.hits == hits else {"build_s": 0.0, "render_s": 0.0}
        with mujoco_warnings() as warned:
            result = _run_built(view.scene, view.frame, view.data, config, trial, method, seed, timings,
                                keep_stages=out_dir is not None, program=program, view=view)
        warned = view.warnings + warned
    finally:
        if own:
            views.close()  # frees the scene now, not at garbage collection: sweeps run thousands
    result.metrics["mujoco_warnings"] = float(len(warned))
    result.mujoco_warnings = list(warned[:20])
    if out_dir is not None:
        write_trial(result, Path(out_dir) / trial, figures=figures, writer=writer, encoded=view.encoded)
    return result


def _run_built(scene, frame, data, config, trial, method, seed, timings, keep_stages, program=None,
               view: View | None = None) -> TrialResult:
    import pipeline
    from pipeline.plane import SeamPlane
    from bogie_sim.trials import metrics as metrics_mod
    from bogie_sim.robot import servo as robot
    from bogie_sim.world.contrast import measure_contrast
    from bogie_sim.world.scene import rng_streams

    tic = time.perf_counter()
    detector = config.pipeline.detector
    # The camera and the plates' plane, as a shop knows them from calibration and the fixture: the detector
    # judges candidates in mm (the planner maps the seam onto the same plane).
    plane = SeamPlane(frame.camera, scene.workpiece.surface_z_m)
    detection = pipeline.detect(frame.rgb, method=detector.method, params=detector.params(), keep_stages=keep_stages,
                                plane=plane)
    timings["detect_s"] = time.perf_counter() - tic

    truth = scene.truth
    scanned = None
    if config.scan.enabled and program is None:
        # A seam longer than a view: the path comes from the hand-eye scan along the coarse one.
        from bogie_sim.trials.scan import scan_seam

        scanned = scan_seam(scene, config, frame, detection, HOME_MM)
        timings.update(scanned.timings_s)
    found = detection.found or program is not None if scanned is None else scanned.path is not None
    result = TrialResult(trial=trial, config=config, seed=seed, method=method, found=found,
                         metrics={}, timings_s=timings, reason=detection.reason if scanned is None else scanned.reason,
                         frame=frame, detection=detection, truth=truth, scan=scanned,
                         plane_z_m=scene.workpiece.surface_z_m)

    if truth is None:
        # A seam-free scene (bogie_sim.trials.seam_free): nothing to weld, every seam reported is false.
        from bogie_sim.trials.seam_free import false_seam_metrics

        result.metrics = false_seam_metrics(detection, frame, scene.workpiece.surface_z_m)
    elif result.found:
        tic = time.perf_counter()
        seam = _seam_to_follow(detection) if program is None and scanned is None else None
        if seam is not None and seam.confidence is not None:
            # What the detector predicted, beside what the trial measured (the sweep's reliability table).
            result.metrics["confidence"] = float(seam.confidence)
        planned = {}  # camera model -> the path planned with it
        if scanned is None:
            for model_name, camera in _planner_cameras(config, scene, frame, data, timings, program).items():
                planned[model_name] = pipeline.plan(
                    seam, camera, plane_z_m=truth.surface_z_m,
                    step_mm=config.pipeline.step_mm, lead_in_mm=config.pipeline.lead_in_mm,
                    lead_out_mm=config.pipeline.lead_out_mm,
                    travel_speed_mm_s=config.robot.travel_speed_mm_s, start_near_mm=HOME_MM,
                )
        path = (program.to_weld_path() if program is not None else scanned.path if scanned is not None
                else planned.get("calibrated", planned.get("true")))
        timings["plan_s"] = time.perf_counter() - tic - timings.get("calibrate_s", 0.0)

        tic = time.perf_counter()
        # The robot's own named stream (backlash play, encoder phase): the same for a seed whatever the scene draws.
        trace = robot.execute(scene.model, path, config.robot, rng_streams(seed)["robot"])
        timings["execute_s"] = time.perf_counter() - tic

        # The planned welding waypoints are the detected seam on the table plane,
        # resampled: the vision error is measured on them.
        detected_mm = path.points_mm[path.welding]
        # Scored on what the camera shows (a close-up or oblique view holds part of the seam).
        seen = metrics_mod.in_view(truth, frame.seam_in_view) if scanned is None else truth  # a scan: the whole seam
        if "calibrated" in planned:
            # Calibration error apart from vision and tracking error, as `reproduce --realistic` splits them.
            result.metrics = metrics_mod.score_split(trace, seen if seen is not None else truth, path,
                                                     planned["true"])
        else:
            result.metrics = metrics_mod.score_trial(trace, seen if seen is not None else truth, path,
                                                  detected_mm=detected_mm,
                                                  detected_gap_mm=path.gap_width_mm[path.welding])
        result.path, result.trace, result.program = path, trace, program
        # Heat input along the seam as welded (README "Weld programs out").
        from bogie_sim.trials.weld_process import process_metrics

        result.metrics.update(process_metrics(path, trace, program, seam_mm=truth.centreline_m[:, :2] * 1000.0))
    else:
        result.metrics = {"coverage": 0.0}
    if scanned is not None:
        from bogie_sim.trials.scan import scan_metrics

        result.metrics.update(scan_metrics(scanned))
    visible = frame.seam_in_view
    if truth is not None:
        result.metrics["seam_in_view"] = float(np.mean(visible)) if visible is not None and len(visible) else 1.0

    # Measured contrast of this image, so that sweeps can plot accuracy against it: once per frame, whatever the
    # number of methods that detect on it (each trial its own copy).
    if view is None:
        result.contrast = measure_contrast(frame)
    else:
        if view.contrast is None:
            view.contrast = measure_contrast(frame)
        result.contrast = copy.deepcopy(view.contrast)
    for key, value in result.contrast.items():
        if isinstance(value, (int, float)) or value is None:
            result.metrics[f"contrast_{key}"] = value
    result.metrics.update({f"time_{k}": v for k, v in timings.items()})
    return result


def _planner_cameras(config, scene, frame, data, timings, program) -> dict:
    """The camera models the seam is planned with: the true one, and the calibrated one when configured.

    ``pipeline.camera_model = "calibrated"``: the model a calibration of this
    camera configuration gives (:mod:`bogie_sim.calibration.cache`, made once);
    the path planned with the true camera is kept to split the errors.
    """
    cameras = {} if program is not None else {"true": frame.camera}
    if program is None and config.pipeline.camera_model == "calibrated":
        from bogie_sim.calibration.cache import calibrated_camera

        tic = time.perf_counter()
        cameras["calibrated"], _ = calibrated_camera(config, config.pipeline.camera, data=data, model=scene.model)
        timings["calibrate_s"] = time.perf_counter() - tic
    return cameras


def summary_record(result: TrialResult) -> dict:
    """One entry of ``summary.json``'s ``trials`` (docs/conventions.md, 'File contracts').

    A seam-free scene's entry also has ``seam_free`` and ``scene_kind``, its
    ``joint`` and ``joint_type`` are ``"none"``
    (:func:`bogie_sim.trials.seam_free.seam_free_fields`) and its ``found`` is a false seam.
    """
    from bogie_sim.trials.seam_free import seam_free_fields

    return {
        "trial": result.trial,
        "joint": result.config.workpiece.profile,
        "joint_type": result.config.workpiece.joint,
        "seed": result.seed,
        "method": result.method,
        "found": bool(result.found),
        "reason": result.reason,
        "config_hash": config_hash(result.config),
        "metrics": result.metrics,
        **({"mujoco_warning": result.mujoco_warnings[0]} if result.mujoco_warnings else {}),
        **seam_free_fields(result.config),
    }


def write_trial_images(rgb: np.ndarray, detection, trial_dir: Path, encoded: EncodedImages | None = None) -> list[Path]:
    """A trial's ``image.png`` and, when the detection kept them, its stage images (``stages/``).

    With stages, ``image.png`` is the bytes of ``stages/00_input.png``, the
    same image through the same PNG encoder: a 1280x960 frame is encoded once,
    not twice (0.15 s). ``encoded``: the scene's images encoded so far (the
    methods of one scene share the input and often the grey image), written
    as their bytes.
    """
    import pipeline

    if detection is None or not detection.stages:
        return [(encoded.write if encoded is not None else write_png_atomic)(trial_dir / "image.png", rgb)]
    stages = pipeline.save_debug(detection, rgb, trial_dir / "stages",
                                 write=encoded.write if encoded is not None else None)
    first = stages[0]
    if first.name != "00_input.png":  # not the input's stage: encode the image itself
        return [write_png_atomic(trial_dir / "image.png", rgb)] + stages
    return [write_bytes_atomic(trial_dir / "image.png", first.read_bytes())] + stages


def write_trial(result: TrialResult, trial_dir: Path, figures: bool = True, writer=None,
                encoded: EncodedImages | None = None) -> None:
    """Write a trial's image, detection, path, trace, metrics and figures to ``trial_dir``.

    ``writer`` (a :class:`bogie_sim.reports.figure_worker.FigureWriter`):
    the image and the stage images are written by it, in the background.
    ``encoded``: the images of its scene encoded so far (:func:`write_trial_images`).
    """
    from bogie_sim.reports.render_files import truth_record

    output_dir(trial_dir)
    if writer is not None:
        writer.submit_images(result.frame.rgb, result.detection, trial_dir)
    else:
        write_trial_images(result.frame.rgb, result.detection, trial_dir, encoded)
    result.frame.camera.save(trial_dir / "camera.json")
    write_text_atomic(trial_dir / "config.toml", resolved_toml(result.config))
    # The same truth.json as `bogie-sim render` writes (docs/conventions.md, 'File contracts').
    write_json_atomic(trial_dir / "truth.json", truth_record(result.truth, result.frame.camera, result.contrast,
                                                             result.frame.seam_in_view, result.plane_z_m))
    if result.path is not None:
        result.path.save_json(trial_dir / "path.json")
        result.path.save_csv(trial_dir / "path.csv")
    if result.trace is not None:
        trace = result.trace
        table = np.column_stack([trace.t, trace.commanded_mm, trace.actual_mm, trace.welding.astype(float)])
        header = "t_s,commanded_x_mm,commanded_y_mm,actual_x_mm,actual_y_mm,welding"
        # One %-format per row of Python floats: the text of f"{v:.6g}" per value, a third of its time.
        row = ",".join(["%.6g"] * table.shape[1])
        lines = [header] + [row % tuple(values) for values in table.tolist()]
        write_text_atomic(trial_dir / "trace.csv", "\n".join(lines) + "\n")
    if figures and result.trace is not None:
        from bogie_sim.reports import trial_report as report

        report.trial_figures(result, trial_dir)
    # The record also says which rule decided each boundary and each seam candidate (issue 17).
    decisions = result.detection.decisions() if result.detection is not None else {}
    scan = {"scan": result.scan.record()} if result.scan is not None else {}
    if result.scan is not None and figures:
        from bogie_sim.reports.scan_figure import write_scan_figure

        write_scan_figure(result, trial_dir / "scan.png")
    write_json_atomic(trial_dir / "record.json", {**summary_record(result), "decisions": decisions, **scan,
                                                  "provenance": provenance()})


def write_summary(out_dir: str | Path, records: list[dict], extra: dict | None = None) -> Path:
    """Write ``out_dir/summary.json`` atomically."""
    data = {"trials": records, "provenance": provenance()}  # the version and commit that made them
    data.update(extra or {})
    return write_json_atomic(Path(out_dir) / "summary.json", data)


def run_suite(
    configs: list[tuple[str, ExperimentConfig]],
    out_dir: str | Path,
    method: str | None = None,
    progress: bool = True,
    program=None,
    methods: list[str] | None = None,
    figures: bool = True,
    workers: int = 1,
) -> list[TrialResult]:
    """Run named trials in order into ``out_dir``, writing ``summary.json`` after each.

    Summary records are rewritten after every trial so an interrupted run
    leaves a valid ``summary.json`` of what finished.

    With ``methods``, every trial runs once per method into
    ``out_dir/METHOD/TRIAL`` (each method's own ``summary.json``): a scene is
    built and rendered once and every method detects on that same image
    (:class:`Views`). The results come method by method, as if each
    method's suite had run alone.

    With ``workers`` > 1 (and no ``program``) the scenes run on that many
    worker processes (:mod:`bogie_sim.trials.suite_pool`), each writing its
    trials' files and figures; the results then hold no images (what the
    summary and the report read, as :func:`bogie_sim.reports.figure_worker.slim_result`).
    """
    from tqdm import tqdm

    out_dir = output_dir(out_dir)
    if methods is None:
        folders = {method: out_dir}
        methods = [method]
    else:
        folders = {m: output_dir(out_dir / m) for m in methods}
    from bogie_sim.reports.figure_worker import FigureWriter

    results: dict = {m: [] for m in methods}
    bar = tqdm(total=len(configs) * len(methods), desc="trials", unit="trial", disable=not progress,
               dynamic_ncols=True)
    if workers > 1 and len(configs) > 1 and program is None:
        from bogie_sim.trials.suite_pool import run_scenes

        finished: list = [None] * len(configs)  # per scene, one result per method

        def on_scene(index, scene_results):
            finished[index] = scene_results
            bar.update(len(scene_results))
            for k, m in enumerate(methods):
                # The scenes finished so far, in the suite's order (an interrupted run leaves them).
                write_summary(folders[m], [summary_record(scene[k]) for scene in finished if scene])

        run_scenes(configs, folders, methods, workers, figures, on_scene)
        bar.close()
        return [scene[k] for k in range(len(methods)) for scene in finished]
    # The figures are drawn in a background process while the next trial runs; all are written on return.
    with FigureWriter(background=len(configs) * len(methods) > 1) as drawer:
        for name, config in configs:
            with Views() as views:
                for m in methods:
                    bar.set_postfix_str(f"{name} {m}" if m else name)
                    result = run_trial(config, trial=name, method=m, out_dir=folders[m], program=program,
                                       views=views, figures=False, writer=drawer)
                    if figures and result.trace is not None:
                        drawer.submit(result, folders[m] / result.trial)
                    results[m].append(result)
                    write_summary(folders[m], [summary_record(r) for r in results[m]])
                    bar.update(1)
    bar.close()
    return [r for m in methods for r in results[m]]
