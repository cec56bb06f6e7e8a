"""The benchmark file of `bogie-sim bench --startup / --throughput` (issue 14): sections kept, the sweep it times."""

import json

from bogie_sim.bench import throughput
from bogie_sim.bench.results import record_section
from bogie_sim.trials.sweep import expand, load_sweep


def test_each_section_is_rewritten_alone_with_its_machine_and_provenance(tmp_path):
    path = tmp_path / "bench" / "results.json"
    path.parent.mkdir()
    record_section(path, "startup", {"help_s": {"value": 0.2}}, {"cpus": 2, "load_1min": 0.5}, repeats=5)
    record_section(path, "throughput", {"demo_s": {"value": 30.0}}, {"cpus": 2, "load_1min": 1.0}, repeats=5)
    record_section(path, "startup", {"help_s": {"value": 0.25}}, {"cpus": 2, "load_1min": 0.7}, repeats=3)
    data = json.loads(path.read_text())
    assert data["startup"]["figures"]["help_s"]["value"] == 0.25 and data["startup"]["repeats"] == 3
    assert data["throughput"]["figures"]["demo_s"]["value"] == 30.0
    for section in data.values():
        assert section["statistic"] == "median" and "git_commit" in section["provenance"]
        assert {"cpus", "load_1min"} <= set(section["machine_after"])


def test_the_timed_sweep_has_the_trials_asked_for_at_the_size_asked_for(tmp_path):
    path = throughput._sweep_toml(tmp_path, 640, 480, trials=60)
    sweep, base = load_sweep(path)
    trials = expand(sweep, base)
    assert len(trials) >= 60 and {t.method for t in trials} == {"robust"}
    assert {(t.config.camera.width, t.config.camera.height) for t in trials} == {(640, 480)}
    # Appearance only: one workpiece geometry per seed.
    assert len({t.config.workpiece.model_dump_json() for t in trials}) == 1


def test_every_figure_carries_its_median_wall_and_cpu_seconds_and_the_load_around_it():
    from bogie_sim.bench.results import Runs

    runs = Runs()
    for wall, cpu in ((3.0, 1.0), (1.0, 0.4), (2.0, 0.5)):
        runs.add(wall, cpu)
    per_item = runs.summary(scale=0.5)
    assert per_item["wall_s"] == per_item["value"] == 1.0 and per_item["cpu_s"] == 0.25 and per_item["runs"] == 3
    before, after = per_item["load_1min"]
    assert before >= 0.0 and after >= 0.0


def test_a_sweeps_rate_leaves_its_start_up_out(tmp_path, monkeypatch):
    """Two sweeps, 20 and 60 trials, of a fixed start-up plus a cost per trial: the rate is the per-trial one."""
    start_s, trial_s, start_cpu, trial_cpu = 6.0, 0.4, 9.0, 0.7

    def probe(sweep, out, workers, trials, runs):
        runs.add(start_s + trials * trial_s, start_cpu + trials * trial_cpu)
        parts = {"render_s": 0.2 * trials, "detect_s": 0.1 * trials, "physics_s": 0.05 * trials}
        return {"wall_s": 0.0, "trials": trials, "errors": 0, "worker_peak_mb": 400.0 + trials, "parts_s": parts}

    monkeypatch.setattr(throughput, "_probe", probe)
    figures = throughput.throughput_figures(tmp_path, trials=20, sizes=((640, 480),), demo=False,
                                            progress=lambda line: None)
    sweep = figures["sweep_640x480"]
    assert sweep["trials"] == [20, 20 * throughput.LONG_SWEEP]
    assert abs(sweep["value"] - 3600.0 / trial_s) < 1e-6 and abs(sweep["cpu_s_per_trial"] - trial_cpu) < 1e-9
    assert abs(sweep["startup_s"] - start_s) < 1e-9 and abs(sweep["startup_cpu_s"] - start_cpu) < 1e-9
    assert abs(sweep["whole_run_per_hour"] - 3600.0 * 20 / (start_s + 20 * trial_s)) < 1e-6
    assert sweep["parts"] == {"render_s": 0.2, "detect_s": 0.1, "physics_s": 0.05}
    assert figures["worker_peak_mb"]["value"] == 400.0 + 20 * throughput.LONG_SWEEP
