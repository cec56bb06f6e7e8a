"""Experiment files: validation, one-line errors, resolved configs and hashes."""

import subprocess
import sys
from pathlib import Path

import pytest

from bogie_sim.config import ConfigError, ExperimentConfig, config_hash, load_experiment, resolved_toml, with_overrides

REPO = Path(__file__).resolve().parent.parent
EXAMPLES = sorted((REPO / "experiments").rglob("*.toml"))

BAD_FILES = {
    "unknown_key": ("[workpiece]\nprofle = 'straight'\n", "workpiece.profle"),
    "wrong_type": ("[camera]\nwidth = 'wide'\n", "camera.width"),
    "out_of_range": ("[workpiece.gap]\nmin_mm = -1\n", "workpiece.gap.min_mm"),
    "bad_choice": ("[lighting]\npreset = 'disco'\n", "lighting.preset"),
    "inconsistent": ("[workpiece.gap]\nmin_mm = 3\nmax_mm = 1\n", "workpiece.gap"),
    "not_toml": ("[camera\nwidth = 3\n", "not valid TOML"),
}


@pytest.mark.parametrize("path", [p for p in EXAMPLES if "sweeps" not in p.parts], ids=lambda p: p.name)
def test_shipped_experiments_validate(path):
    config = load_experiment(path)
    assert isinstance(config, ExperimentConfig)


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_bad_file_gives_one_line_naming_file_and_field(tmp_path, case):
    text, expected = BAD_FILES[case]
    path = tmp_path / f"{case}.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_experiment(path)
    message = str(info.value)
    assert "\n" not in message
    assert str(path) in message and expected in message


def test_missing_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="no such experiment file"):
        load_experiment(tmp_path / "nope.toml")


@pytest.mark.parametrize("case", ["unknown_key", "wrong_type", "out_of_range"])
def test_cli_bad_file_exit_2_without_traceback(tmp_path, case):
    text, expected = BAD_FILES[case]
    path = tmp_path / "bad.toml"
    path.write_text(text)
    proc = subprocess.run([sys.executable, "-m", "bogie_sim.cli", "render", str(path), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, cwd=REPO)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert expected in lines[0] and str(path) in lines[0]


def test_resolved_config_round_trips_and_hash_is_stable(tmp_path):
    config = load_experiment(REPO / "experiments" / "examples" / "parabolic.toml")
    path = tmp_path / "config.toml"
    path.write_text(resolved_toml(config))
    again = load_experiment(path)
    assert again == config
    assert config_hash(again) == config_hash(config)
    changed = with_overrides(config, {"surface.rust.coverage": 0.5})
    assert changed.surface.rust.coverage == 0.5
    assert config_hash(changed) != config_hash(config)


@pytest.mark.parametrize("text,expected", [
    ("[pipeline]\nmethod = 'nope'\n", "a registered detector"),
    ("[pipeline]\nmethod = 'paper'\n[pipeline.params]\nhough_bta = 0.3\n", "unknown parameter 'hough_bta'"),
])
def test_unknown_detector_or_parameter_is_a_config_error(tmp_path, text, expected):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=expected) as info:
        load_experiment(path)
    assert "field 'pipeline'" in str(info.value) and "\n" not in str(info.value)
