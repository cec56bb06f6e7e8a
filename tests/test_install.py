"""A plain ``pip install .`` (a built wheel, not editable) works from any directory.

The wheel is built from the checkout and installed with pip into a folder
of its own; from another folder, with nothing of the checkout on the path,
the installed package finds its models and shipped experiments (package
data through importlib.resources), renders a user's experiment and checks a run of it and of the paper's
tests (``--dry-run``: every file and model found, the cost estimated); a
whole trial in physics is what the rest of the suite runs.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def _has_build_backend() -> bool:
    """Whether this environment holds the ``[build-system]`` requirement (setuptools >= 68)."""
    try:
        import setuptools
    except ImportError:
        return False
    return int(setuptools.__version__.split(".")[0]) >= 68


def test_a_wheel_installed_elsewhere_renders_and_runs_from_another_directory(tmp_path):
    wheels, site, work = tmp_path / "wheels", tmp_path / "site", tmp_path / "work"
    work.mkdir()
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    # The build backend the project declares, from this environment when it has it (an isolated
    # build would first install setuptools into a fresh environment: two thirds of this test's time).
    isolation = ["--no-build-isolation"] if _has_build_backend() else []
    subprocess.run(pip + ["wheel", "--no-deps", *isolation, "-w", str(wheels), str(REPO)], check=True, cwd=tmp_path)
    (wheel,) = wheels.glob("bogie_sim-*.whl")
    subprocess.run(pip + ["install", "--no-deps", "--target", str(site), str(wheel)], check=True, cwd=tmp_path)

    (work / "mine.toml").write_text('name = "mine"\n[camera]\nwidth = 320\nheight = 240\n')
    script = f"""
import json, sys
import bogie_sim, pipeline
from bogie_sim.cli.main import main
from bogie_sim.resources import experiment_path, models_dir
assert bogie_sim.__file__.startswith({str(site)!r}), bogie_sim.__file__
assert pipeline.__file__.startswith({str(site)!r}), pipeline.__file__
assert (models_dir() / "scene.xml").is_file() and experiment_path("paper", "straight_1.toml").is_file()
from pipeline.methods.learned import SHIPPED_WEIGHTS
import pipeline._native  # the C kernels, compiled into the wheel
assert pipeline._native.__file__.startswith({str(site)!r}), pipeline._native.__file__
import bogie_sim.world._raster  # the renderer's C kernels, compiled into the wheel too
assert bogie_sim.world._raster.__file__.startswith({str(site)!r}), bogie_sim.world._raster.__file__
assert SHIPPED_WEIGHTS.is_file(), SHIPPED_WEIGHTS  # the learned detector's weights are package data
codes = [main(["render", "mine.toml", "--out", "rendered"]), main(["run", "mine.toml", "--dry-run", "--out", "never"]),
         main(["reproduce", "--dry-run", "--out", "never"])]
print(json.dumps(codes))
"""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = str(site)
    result = subprocess.run([sys.executable, "-c", script], cwd=work, env=env, capture_output=True, text=True,
                            timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    assert json.loads(result.stdout.strip().splitlines()[-1]) == [0, 0, 0]
    assert (work / "rendered" / "image.png").is_file()
    assert json.loads((work / "rendered" / "truth.json").read_text())["seams"]
    assert not (work / "never").exists()
