"""``reproduce --workers``: a suite's scenes on worker processes give the files, bytes and metrics of a run in one."""

import json

from bogie_sim.trials.experiment import run_suite, run_trial
from bogie_sim.trials.reproduce import paper_suite


def _without_times(metrics: dict) -> dict:
    return {k: v for k, v in metrics.items() if not k.startswith("time_")}


def test_scenes_on_two_workers_write_the_bytes_of_trials_run_here(tmp_path):
    suite = paper_suite(width=160, height=120, tests=1)  # one straight, one parabolic test: two scenes
    pooled = run_suite(suite, tmp_path / "pool", methods=["robust"], progress=False, workers=2)
    # The second scene's trial in this process, its figures drawn inline (the bytes the serial run's background
    # process draws: tests/test_trial_reuse.py).
    name, config = suite[1]
    here = run_trial(config, trial=name, method="robust", out_dir=tmp_path / "here", figures=True)
    assert [r.trial for r in pooled] == [name for name, _ in suite]  # the suite's order, whichever ended first
    assert pooled[1].found == here.found and _without_times(pooled[1].metrics) == _without_times(here.metrics)
    written = json.loads((tmp_path / "pool" / "robust" / "summary.json").read_text())["trials"]
    assert [t["trial"] for t in written] == [name for name, _ in suite]
    assert _without_times(written[1]["metrics"]) == _without_times(here.metrics)
    files = sorted(p.relative_to(tmp_path / "here") for p in (tmp_path / "here").rglob("*")
                   if p.is_file() and p.name != "record.json")  # the record holds the times
    assert any(f.name == "image.png" for f in files) and any(f.parent.name == "stages" for f in files)
    for name in files:
        assert (tmp_path / "pool" / "robust" / name).read_bytes() == (tmp_path / "here" / name).read_bytes(), name
    # The results came back without their images: what the summary and the report read.
    assert all(r.frame.camera is not None and not hasattr(r.frame, "rgb") for r in pooled)
