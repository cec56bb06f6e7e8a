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
