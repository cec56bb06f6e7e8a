"""Tuning apart from testing (issue 17): the development scenes share no seed with what judges the detectors."""

from bogie_sim.trials.devset import DEV_DIR, dev_seeds, dev_suite, judging_seeds, shared_seeds


def test_the_development_set_is_four_straight_and_four_parabolic_on_their_own_seeds():
    suite = dev_suite()
    assert [c.workpiece.profile for _, c in suite] == ["straight"] * 4 + ["parabolic"] * 4
    scene_seeds = {c.seed for _, c in suite}
    assert len(scene_seeds) == len(suite) == len(list(DEV_DIR.glob("*.toml")))
    # The development sweeps' seeds (the shop scenes robust's shadow and width rules were chosen on) count too.
    assert scene_seeds < dev_seeds() and 70500 in dev_seeds()


def test_no_development_seed_judges_a_detector():
    judging = judging_seeds()
    # Every paper test, regress scene and sweep is looked at.
    assert sum(name.startswith("paper/") for name in judging) == 8
    assert any(name.startswith("regress/") for name in judging) and any(name.startswith("sweeps/") for name in judging)
    assert shared_seeds() == {}, f"development seeds used to judge: {shared_seeds()}"


def test_a_sweep_over_a_development_seed_is_caught(tmp_path, monkeypatch):
    # The check itself can fail: a sweep whose seeds run into the development set.
    import bogie_sim.trials.devset as devset

    sweeps = tmp_path / "sweeps"
    sweeps.mkdir()
    first = min(dev_seeds())
    (sweeps / "leak.toml").write_text(f'name = "leak"\nbase = "x.toml"\nseeds = 3\nseed_start = {first - 1}\n')
    real = devset.experiment_path
    monkeypatch.setattr(devset, "experiment_path", lambda folder: sweeps if folder == "sweeps" else real(folder))
    assert devset.shared_seeds() == {"sweeps/leak.toml": {first, first + 1}}


def test_each_methods_defaults_are_what_the_development_search_chose():
    # The record (experiments/dev/chosen.json) is of the search as it stands: every method of SEARCHES,
    # its first grid the code's, each stage's best the criterion's pick among the recorded points.
    from bogie_sim.trials.devset import FINE, SEARCHES, load_chosen, stale_defaults

    record = load_chosen()
    assert list(record["methods"]) == list(SEARCHES)
    for method, entry in record["methods"].items():
        assert len(entry["stages"]) == len(SEARCHES[method])
        assert entry["stages"][0]["grid"] == {n: list(v) for n, v in SEARCHES[method][0].items()}
        assert [s["fine"] for s in entry["stages"]] == [s == FINE for s in SEARCHES[method]]
        for stage in entry["stages"]:
            points = stage["points"]
            chosen = next(p for p in points if p["params"] == stage["best"])
            assert chosen["meets_bound"] == max(p["meets_bound"] for p in points)
            tied = [p for p in points if p["meets_bound"] == chosen["meets_bound"]
                     and p["median_vision_cte_max_mm"] is not None]
            # The median decides only where some point has a scene within the bound.
            if chosen["meets_bound"] > 0:
                assert chosen["median_vision_cte_max_mm"] == min(p["median_vision_cte_max_mm"] for p in tied)
            assert stage["best"].items() <= entry["chosen"].items()
        assert entry["figures"]["meets_bound"] == sum(s["meets_bound"] for s in entry["scenes"])
    # A later hand-tune of a default fails here.
    assert stale_defaults(record) == {}


def test_a_hand_tuned_default_is_caught():
    import copy

    from bogie_sim.trials.devset import load_chosen, stale_defaults

    record = copy.deepcopy(load_chosen())
    record["methods"]["paper_plus"]["chosen"]["hough_beta"] = 0.123
    shipped = record["methods"]["paper"]["chosen"]["hough_beta"]
    record["methods"]["paper"]["chosen"]["hough_beta"] = shipped + 0.1
    stale = stale_defaults(record)
    assert set(stale) == {"paper", "paper_plus"}
    assert stale["paper_plus"]["hough_beta"][1] == 0.123 and stale["paper"]["hough_beta"] == (shipped, shipped + 0.1)


def test_the_learned_weights_were_trained_on_a_development_sweep():
    # The shipped model card names the sweep its data set was rendered from (written by
    # `bogie-sim train` from the data set's own card): it must be a development sweep, on seeds
    # that judge nothing.
    import re

    from bogie_sim.resources import experiment_path
    from bogie_sim.trials.sweep import load_sweep
    from pipeline.methods.learned import SHIPPED_WEIGHTS

    card = SHIPPED_WEIGHTS.with_suffix(".md").read_text()
    found = re.search(r"from the sweep `([^`]+)` \(\w+, seed_start (\d+)\)", card)
    assert found, "the model card does not say which sweep its training data came from"
    name, start = found.group(1), int(found.group(2))
    sweeps = [load_sweep(path)[0] for path in experiment_path("dev_sweeps").glob("*.toml")]
    development = {sweep.name: sweep.seed_start for sweep in sweeps}
    assert development.get(name) == start, f"trained on sweep {name!r} (seed_start {start}), not a development sweep"
    assert all(start not in seeds for seeds in judging_seeds().values())
