"""Whole-process start-up figures of the commands a user runs once (``bogie-sim bench --startup``).

Every figure is the median wall time of ``repeats`` runs of the real
command in a fresh process, as a user pays it, beside the parts it is made
of, so that the rest (interpreter, imports, numba's cached kernels, file
writing) is visible as a ratio:

- ``help_s``: ``bogie-sim --help``, against a bare ``python -c pass``;
- ``detect_image_s``: ``bogie-sim detect IMAGE`` on a rendered 1280x960
  frame, against the detection itself (``timings_ms.total`` of its OUT.json);
  ``first_detect_overhead_s`` is what the first detection in a process costs
  beyond the second (numba loading its cached kernels, lazy imports);
- ``detect_dir_per_image_s``: ``bogie-sim detect DIR`` over 100 images,
  per image, against the mean detection.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

__all__ = ["GOALS", "startup_figures", "render_frame", "run_timed"]

#: issue 14's goals for these figures (seconds).
GOALS = {"help_s": 0.3, "detect_image_s": 1.0, "detect_dir_per_image_s": 0.15}
DIR_IMAGES = 100

# What one process pays for its first detection beyond its second: run in a child.
_FIRST_CALL = """
import sys, time
import pipeline
rgb = pipeline.read_image(sys.argv[1])
t0 = time.perf_counter(); pipeline.detect(rgb); t1 = time.perf_counter(); pipeline.detect(rgb)
print(2 * t1 - t0 - time.perf_counter())
"""


def _cli() -> list[str]:
    """The installed ``bogie-sim`` beside this interpreter, else ``python -m bogie_sim.cli.main``."""
    script = Path(sys.executable).with_name("bogie-sim")
    return [str(script)] if script.is_file() else [sys.executable, "-m", "bogie_sim.cli.main"]


def run_timed(command: list[str], cwd: str | Path | None = None, cpu: list | None = None) -> float:
    """Wall seconds of one run of ``command`` (which must succeed), output discarded.

    The CPU seconds it and its children used (user + system) are appended to
    ``cpu`` when given: on a shared machine they move far less than the wall
    time with the load.
    """
    import resource

    def used() -> float:
        usage = resource.getrusage(resource.RUSAGE_CHILDREN)
        return usage.ru_utime + usage.ru_stime

    start, tic = used(), time.perf_counter()
    subprocess.run(command, cwd=cwd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                   env={**os.environ, "TQDM_DISABLE": "1"})
    wall = time.perf_counter() - tic
    if cpu is not None:
        cpu.append(used() - start)
    return wall


def render_frame(folder: Path, width: int = 1280, height: int = 960) -> Path:
    """``folder/frame.png``: the paper's parabolic test 2 rendered at ``width x height``."""
    from bogie_sim.config import load_experiment, with_overrides
    from bogie_sim.files import write_png_atomic
    from bogie_sim.trials.reproduce import PAPER_DIR
    from bogie_sim.world import render
    from bogie_sim.world import scene as scene_mod

    config = with_overrides(load_experiment(PAPER_DIR / "parabolic_2.toml"),
                            {"camera.width": width, "camera.height": height})
    with scene_mod.build(config) as scene:
        return write_png_atomic(folder / "frame.png", render.capture(scene).rgb)


def _image_folder(frame: Path, folder: Path, count: int) -> Path:
    """``count`` distinct images: the frame with a little seeded sensor noise each (no two files alike)."""
    import cv2

    folder.mkdir(parents=True, exist_ok=True)
    rgb = cv2.imread(str(frame), cv2.IMREAD_COLOR)
    for i in range(count):
        noise = np.random.default_rng(i).normal(0.0, 1.0, rgb.shape)
        cv2.imwrite(str(folder / f"img_{i:03d}.png"), np.clip(rgb + noise, 0, 255).astype(np.uint8))
    return folder


def _median(samples: list[float]) -> float:
    return float(statistics.median(samples))


def startup_figures(workdir: Path, repeats: int = 5, progress=print) -> dict:
    """Every start-up figure with its parts and ratio (see the module docstring)."""
    cli = _cli()
    workdir = Path(workdir)
    frame = render_frame(workdir)
    figures: dict = {}

    bare_cpu, help_cpu = [], []
    bare = _median([run_timed([sys.executable, "-c", "pass"], cpu=bare_cpu) for _ in range(repeats)])
    help_s = _median([run_timed(cli + ["--help"], cpu=help_cpu) for _ in range(repeats)])
    figures["help_s"] = {"value": help_s, "goal": GOALS["help_s"], "parts": {"python_start_s": bare},
                         "ratio": help_s / bare, "cpu_s": _median(help_cpu),
                         "parts_cpu": {"python_start_s": _median(bare_cpu)}, "command": "bogie-sim --help"}
    progress(f"bogie-sim --help: {help_s:.3f} s (bare python {bare:.3f} s)")

    walls, detects, cpu = [], [], []
    for i in range(repeats):
        out = workdir / f"one_{i}.json"
        walls.append(run_timed(cli + ["detect", str(frame), "--out", str(out)], cpu=cpu))
        detects.append(json.loads(out.read_text())["timings_ms"]["total"] / 1000.0)
    first = [float(subprocess.run([sys.executable, "-c", _FIRST_CALL, str(frame)], check=True, text=True,
                                  capture_output=True).stdout.split()[-1]) for _ in range(repeats)]
    whole, detect = _median(walls), _median(detects)
    figures["detect_image_s"] = {
        "value": whole, "goal": GOALS["detect_image_s"],
        "parts": {"detect_s": detect, "first_detect_overhead_s": _median(first), "python_start_s": bare},
        "ratio": whole / detect, "cpu_s": _median(cpu),
        "command": "bogie-sim detect frame.png --out OUT.json (1280x960)"}
    progress(f"bogie-sim detect IMAGE: {whole:.3f} s (detection {detect:.3f} s, first-call overhead "
             f"{_median(first):.3f} s)")

    images = _image_folder(frame, workdir / "images", DIR_IMAGES)
    walls, detects, cpu = [], [], []
    for i in range(repeats):
        out = workdir / f"dir_{i}"
        walls.append(run_timed(cli + ["detect", str(images), "--out", str(out)], cpu=cpu) / DIR_IMAGES)
        totals = [json.loads(p.read_text())["timings_ms"]["total"] for p in out.glob("img_*.json")]
        detects.append(float(np.mean(totals)) / 1000.0)
    per_image, detect = _median(walls), _median(detects)
    figures["detect_dir_per_image_s"] = {
        "value": per_image, "goal": GOALS["detect_dir_per_image_s"], "parts": {"detect_s": detect},
        "ratio": per_image / detect, "cpu_s": _median(cpu) / DIR_IMAGES,
        "command": f"bogie-sim detect DIR --out OUT (DIR: {DIR_IMAGES} images of 1280x960)"}
    progress(f"bogie-sim detect DIR: {per_image:.3f} s per image (detection {detect:.3f} s)")
    return figures
