"""Sweeps end to end: kill and resume, and a Dask LocalCluster matching the local pool."""

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bogie_sim.trials.store import ResultStore
from bogie_sim.trials.sweep import expand, load_sweep, run_sweep

REPO = Path(__file__).resolve().parent.parent

pytestmark = pytest.mark.slow


def _write_sweep(tmp_path: Path, values, seeds=1) -> Path:
    base = tmp_path / "base.toml"
    base.write_text('name = "tiny"\n[workpiece]\nprofile = "parabolic"\n'
                    "[camera]\nwidth = 640\nheight = 480\n")
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(f'name = "tiny"\nbase = "base.toml"\nseeds = {seeds}\n'
                     f'[[axes]]\nfield = "surface.contrast"\nvalues = {list(values)}\n')
    return sweep


def _stored(db: Path) -> int:
    if not db.exists():
        return 0
    try:
        with sqlite3.connect(db, timeout=5) as conn:
            return conn.execute("SELECT COUNT(*) FROM trials").fetchone()[0]
    except sqlite3.OperationalError:
        return 0


def _finished(db: Path) -> dict:
    """``{trial_id: finished_at}``: when each stored trial was written."""
    with sqlite3.connect(db, timeout=5) as conn:
        return dict(conn.execute("SELECT trial_id, finished_at FROM trials"))


def test_sweep_killed_part_way_resumes_with_every_trial_once(tmp_path):
    sweep_file = _write_sweep(tmp_path, [0.02, 0.05, 0.08, 0.11], seeds=1)
    out = tmp_path / "out"
    command = [sys.executable, "-m", "bogie_sim.cli.main", "sweep", str(sweep_file), "--out", str(out),
               "--workers", "1", "--no-report"]
    proc = subprocess.Popen(command, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    db = out / "results.sqlite"
    deadline = time.time() + 240
    while _stored(db) < 1 and time.time() < deadline and proc.poll() is None:
        time.sleep(0.2)
    # SIGKILL the sweep and its workers mid-run: nothing gets a chance to clean up.
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    partial = _stored(db)
    assert 1 <= partial < 4, f"expected an interrupted sweep, {partial} of 4 trials stored"
    before = _finished(db)

    done = subprocess.run(command, cwd=REPO, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    with ResultStore(db) as store:
        ids = [r["trial_id"] for r in store.rows()]
    sweep, base = load_sweep(sweep_file)
    assert sorted(ids) == sorted(t.trial_id for t in expand(sweep, base))
    # The trials finished before the kill were not run again: their rows are the ones written then.
    after = _finished(db)
    assert {trial: after[trial] for trial in before} == before
    assert all(after[trial] > max(before.values()) for trial in set(after) - set(before))


def test_dask_local_cluster_gives_the_same_results_as_the_local_pool(tmp_path):
    import distributed  # a declared dependency (dask[distributed]): missing is a failure, not a skip
    sweep_file = _write_sweep(tmp_path, [0.03, 0.09])
    sweep, base = load_sweep(sweep_file)
    run_sweep(sweep, base, tmp_path / "local", workers=2, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        run_sweep(sweep, base, tmp_path / "dask", scheduler=cluster.scheduler_address, progress=False)

    def results(folder):
        with ResultStore(folder / "results.sqlite") as store:
            return {r["trial_id"]: (r["found"], {k: v for k, v in r["metrics"].items() if not k.startswith("time_")})
                    for r in store.rows()}

    local, dask = results(tmp_path / "local"), results(tmp_path / "dask")
    assert len(local) == 2 and local.keys() == dask.keys()
    for trial_id in local:
        differ = {k for k in set(local[trial_id][1]) | set(dask[trial_id][1])
                  if local[trial_id][1].get(k) != dask[trial_id][1].get(k)}
        assert local[trial_id][0] == dask[trial_id][0] and not differ, (trial_id, differ)


def _nan_step():
    """Make MuJoCo warn once (an unstable simulation), as a trial whose physics blows up does."""
    import mujoco

    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><body><freejoint/><geom size='.1'/></body>"
                                           "</worldbody></mujoco>")
    data = mujoco.MjData(model)
    data.qpos[:] = float("nan")
    mujoco.mj_step(model, data)


def test_a_trial_that_raises_anything_is_stored_with_its_reason_and_the_sweep_goes_on(tmp_path, monkeypatch):
    from concurrent.futures import ThreadPoolExecutor, as_completed

    import bogie_sim.trials.experiment as experiment
    import bogie_sim.trials.sweep as sweep_mod

    calls = []

    def fake_run_trial(config, trial=None, method=None, **_):
        calls.append(trial)
        if config.surface.contrast == 0.05:
            _nan_step()
            raise RuntimeError("the physics went unstable")
        if config.surface.contrast == 0.08:
            raise KeyError("a bug, not a bad setting")
        return experiment.TrialResult(trial=trial, config=config, seed=config.seed, method=method, found=True,
                                      metrics={"coverage": 1.0, "cte_max_mm": 0.1})

    def thread_pool(workers):
        pool = ThreadPoolExecutor(max_workers=1)
        return pool, pool.submit, as_completed

    monkeypatch.setattr(experiment, "run_trial", fake_run_trial)
    monkeypatch.setattr(sweep_mod, "_submit_local", thread_pool)
    monkeypatch.chdir(tmp_path)
    sweep, base = load_sweep(_write_sweep(tmp_path, [0.02, 0.05, 0.08, 0.11]))
    run_sweep(sweep, base, tmp_path / "out", progress=False)
    with ResultStore(tmp_path / "out" / "results.sqlite") as store:
        rows = {r["point"]["surface.contrast"]: r for r in store.rows()}
    assert sorted(rows) == [0.02, 0.05, 0.08, 0.11] and len(calls) == 4
    assert rows[0.02]["found"] and not rows[0.02]["record"].get("error")
    assert rows[0.05]["record"]["error"] == "RuntimeError: the physics went unstable"
    assert rows[0.05]["record"]["mujoco_warnings"] == 1 and "QPOS" in rows[0.05]["record"]["mujoco_warning"]
    assert rows[0.08]["record"]["error"].startswith("KeyError:") and not rows[0.08]["found"]
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists(), "MuJoCo's warnings must not land in the working directory"
    # A rerun does not hit the failing trials again: they are results.
    run_sweep(sweep, base, tmp_path / "out", progress=False)
    assert len(calls) == 4


def test_mujoco_warnings_are_counted_not_printed_or_logged(tmp_path, monkeypatch, capfd):
    from bogie_sim.trials.experiment import mujoco_warnings

    monkeypatch.chdir(tmp_path)
    with mujoco_warnings() as outer:
        with mujoco_warnings() as inner:
            _nan_step()
    assert len(inner) == len(outer) == 1 and "unstable" in inner[0]
    out, err = capfd.readouterr()
    assert "WARNING" not in out + err and not (tmp_path / "MUJOCO_LOG.TXT").exists()
    import mujoco

    assert mujoco.get_mju_user_warning() is None  # MuJoCo's own handler is back


def test_a_second_sweep_on_the_same_folder_is_refused(tmp_path, capsys):
    from bogie_sim.cli.main import main

    sweep_file = _write_sweep(tmp_path, [0.02])
    out = tmp_path / "out"
    with ResultStore(out / "results.sqlite", writer=True):
        code = main(["sweep", str(sweep_file), "--out", str(out), "--no-report"])
        err = capsys.readouterr().err
    assert code == 2 and "another sweep is writing this store" in err and len(err.strip().splitlines()) == 1
    with ResultStore(out / "results.sqlite") as store:
        assert store.rows() == []


def test_a_sweep_named_to_escape_writes_only_inside_out(tmp_path):
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    (work / "base.toml").write_text('name = "../../../escaped-base"\n[camera]\nwidth = 160\nheight = 120\n')
    sweep = work / "sweep.toml"
    sweep.write_text('name = "../../../escaped"\nbase = "base.toml"\n'
                     '[[axes]]\nfield = "surface.contrast"\nvalues = [0.05]\n')
    before = set(tmp_path.rglob("*"))
    proc = subprocess.run([sys.executable, "-m", "bogie_sim.cli.main", "sweep", str(sweep), "--out", str(work / "out"),
                           "--workers", "1", "--worst", "1"], cwd=work, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    new = set(tmp_path.rglob("*")) - before
    assert new and all(p == work / "out" or work / "out" in p.parents for p in new), sorted(new)
    assert "Traceback" not in proc.stderr


def test_compare_runs_each_method_on_the_same_scenes_and_reports_them_side_by_side(tmp_path, capsys):
    import csv

    from bogie_sim.cli.main import main

    base = tmp_path / "base.toml"
    base.write_text('name = "tiny"\n[workpiece]\nprofile = "parabolic"\n[camera]\nwidth = 320\nheight = 240\n')
    sweep_file = tmp_path / "sweep.toml"
    sweep_file.write_text('name = "tiny"\nbase = "base.toml"\nseeds = 1\nmethods = ["paper"]\n'
                          '[[axes]]\nfield = "surface.contrast"\nvalues = [0.08]\n')
    out = tmp_path / "out"
    # The sweep's own methods are replaced by --methods.
    # --worst 0: the worst cases' re-render is test_a_sweep_named_to_escape_writes_only_inside_out's.
    assert main(["-q", "compare", str(sweep_file), "--out", str(out), "--methods", "robust,otsu", "--workers", "1",
                 "--worst", "0"]) == 0
    with open(out / "results.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert sorted(r["method"] for r in rows) == ["otsu", "robust"]
    # One scene: both rows hold the same configuration apart from the detector, and the same seed.
    assert len({r["seed"] for r in rows}) == 1 and rows[0]["surface.contrast"] == rows[1]["surface.contrast"]
    report = (out / "report.md").read_text()
    assert "robust" in report and "otsu" in report and "Where each method fails" in report
    assert (out / "report.html").is_file()
    assert "report: " in capsys.readouterr().out
