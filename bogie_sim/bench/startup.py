"""Whole-process start-up figures of the commands a user runs once (``bogie-sim bench --startup``).

Every figure is the median of ``repeats`` runs of the real command in a
fresh process, as a user pays it, wall and CPU seconds (user + system of
the process and its children, :func:`run_timed`) with the load average
around them (:class:`bogie_sim.bench.results.Runs`), beside the parts it
is made of, so that the rest is visible as a ratio:

- ``help_s``: ``bogie-sim --help``, against a bare ``python -c pass``;
- ``detect_image_s``: ``bogie-sim detect IMAGE`` on a rendered 1280x960
  frame, against its parts, measured in a child of their own
  (:data:`_PARTS`): the interpreter, importing the default detector
  (its modules and libraries: NumPy, OpenCV and its C kernels), the first
  detection's extra cost over the second (first calls: caches, thread pools)
  and the detection itself (the second); ``rest_s`` is what is left (the
  command's own code, reading the image, writing OUT.json);
- ``detect_dir_per_image_s``: ``bogie-sim detect DIR`` over 100 images,
  per image, against the mean detection (``runs`` runs: each is 100 images,
  on the command's default ``workers``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

__all__ = ["GOALS", "startup_figures", "render_frame", "run_timed", "cli_command"]

#: issue 14's goals for these figures (seconds).
GOALS = {"help_s": 0.3, "detect_image_s": 1.0, "detect_dir_per_image_s": 0.15}
DIR_IMAGES = 100

# The parts of one `detect IMAGE` process, in a child: import, first and second detection (seconds).
_PARTS = """
import sys, time
t0 = time.perf_counter()
import pipeline
from pipeline.methods import DEFAULT_METHOD, get_method
get_method(DEFAULT_METHOD)
t1 = time.perf_counter()
rgb = pipeline.read_image(sys.argv[1])
t2 = time.perf_counter(); pipeline.detect(rgb); t3 = time.perf_counter(); pipeline.detect(rgb)
t4 = time.perf_counter()
print(t1 - t0, (t3 - t2) - (t4 - t3), t4 - t3)
"""


def cli_command() -> list[str]:
    """The installed ``bogie-sim`` beside this interpreter, else ``python -m bogie_sim.cli.main``."""
    script = Path(sys.executable).with_name("bogie-sim")
    return [str(script)] if script.is_file() else [sys.executable, "-m", "bogie_sim.cli.main"]


def bench_env() -> dict:
    """The commands' environment: no progress bars, and bytecode cached as an installed package has it.

    ``pip install`` compiles a package's bytecode; a shell that sets
    ``PYTHONDONTWRITEBYTECODE`` (some CI images do) would time Python's
    compiler on every start instead (~0.15 s of ``detect IMAGE``).
    """
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    return {**env, "TQDM_DISABLE": "1"}


def run_timed(command: list[str], cwd: str | Path | None = None) -> tuple[float, float]:
    """Wall and CPU seconds of one run of ``command`` (which must succeed), output discarded.

    The CPU seconds are the user + system time of the process and of every
    child it waited for (a sweep's workers): on a shared machine they move
    far less than the wall time with the load.
    """
    import resource

    def used() -> float:
        usage = resource.getrusage(resource.RUSAGE_CHILDREN)
        return usage.ru_utime + usage.ru_stime

    start, tic = used(), time.perf_counter()
    subprocess.run(command, cwd=cwd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=bench_env())
    return time.perf_counter() - tic, used() - start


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


def startup_figures(workdir: Path, repeats: int = 5, runs: int = 1, progress=print) -> dict:
    """Every start-up figure with its parts and ratio (see the module docstring).

    ``repeats`` runs of the one-shot commands, ``runs`` of ``detect DIR``
    (each 100 detections).
    """
    from bogie_sim.bench.results import Runs

    cli = cli_command()
    workdir = Path(workdir)
    frame = render_frame(workdir)
    figures: dict = {}

    bare, helps = Runs(), Runs()
    for _ in range(repeats):
        bare.add(*run_timed([sys.executable, "-c", "pass"]))
    for _ in range(repeats):
        helps.add(*run_timed(cli + ["--help"]))
    python = bare.summary()
    figure = helps.summary()
    figures["help_s"] = {**figure, "goal": GOALS["help_s"], "parts": {"python_start_s": python["wall_s"]},
                         "parts_cpu": {"python_start_s": python["cpu_s"]}, "ratio": figure["wall_s"] / python["wall_s"],
                         "command": "bogie-sim --help"}
    progress(f"bogie-sim --help: {figure['wall_s']:.3f} s, {figure['cpu_s']:.3f} s CPU "
             f"(bare python {python['wall_s']:.3f} s)")

    whole = Runs()
    for i in range(repeats):
        whole.add(*run_timed(cli + ["detect", str(frame), "--out", str(workdir / f"one_{i}.json")]))
    samples = [[float(x) for x in subprocess.run([sys.executable, "-c", _PARTS, str(frame)], check=True, text=True,
                                                capture_output=True, env=bench_env()).stdout.split()[-3:]]
               for _ in range(repeats)]
    imports, first, detect = (float(np.median(column)) for column in zip(*samples))
    figure = whole.summary()
    parts = {"python_start_s": python["wall_s"], "imports_s": imports, "first_detect_extra_s": first,
             "detect_s": detect}
    figures["detect_image_s"] = {
        **figure, "goal": GOALS["detect_image_s"],
        "parts": {**parts, "rest_s": figure["wall_s"] - sum(parts.values())},
        "ratio": figure["wall_s"] / detect,
        "command": "bogie-sim detect frame.png --out OUT.json (1280x960)"}
    progress(f"bogie-sim detect IMAGE: {figure['wall_s']:.3f} s, {figure['cpu_s']:.3f} s CPU (imports {imports:.3f} s, "
             f"first detection's extra {first:.3f} s, detection {detect:.3f} s)")

    images = _image_folder(frame, workdir / "images", DIR_IMAGES)
    folder, detects = Runs(), []
    for i in range(runs):
        out = workdir / f"dir_{i}"
        folder.add(*run_timed(cli + ["detect", str(images), "--out", str(out)]))
        totals = [json.loads(p.read_text())["timings_ms"]["total"] for p in out.glob("img_*.json")]
        detects.append(float(np.mean(totals)) / 1000.0)
    figure, detect = folder.summary(scale=1.0 / DIR_IMAGES), float(np.median(detects))
    from bogie_sim.cli.detect_images import default_workers

    # With several workers the wall time per image is below one detection's: the ratio is below 1.
    figures["detect_dir_per_image_s"] = {
        **figure, "goal": GOALS["detect_dir_per_image_s"], "parts": {"detect_s": detect},
        "workers": default_workers(DIR_IMAGES), "ratio": figure["wall_s"] / detect,
        "command": f"bogie-sim detect DIR --out OUT (DIR: {DIR_IMAGES} images of 1280x960)"}
    progress(f"bogie-sim detect DIR: {figure['wall_s']:.3f} s per image, {figure['cpu_s']:.3f} s CPU "
             f"(detection {detect:.3f} s)")
    return figures
