"""Sweeps end to end: kill and resume, and a Dask LocalCluster matching the local pool."""

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bogie_sim.store import ResultStore
from bogie_sim.sweep import expand, load_sweep, run_sweep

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


def test_sweep_killed_part_way_resumes_with_every_trial_once(tmp_path):
    sweep_file = _write_sweep(tmp_path, [0.02, 0.05, 0.08, 0.11], seeds=1)
    out = tmp_path / "out"
    command = [sys.executable, "-m", "bogie_sim.cli", "sweep", str(sweep_file), "--out", str(out),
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

    done = subprocess.run(command, cwd=REPO, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    with ResultStore(db) as store:
        ids = [r["trial_id"] for r in store.rows()]
    sweep, base = load_sweep(sweep_file)
    assert sorted(ids) == sorted(t.trial_id for t in expand(sweep, base))


def test_dask_local_cluster_gives_the_same_results_as_the_local_pool(tmp_path):
    distributed = pytest.importorskip("distributed")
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
