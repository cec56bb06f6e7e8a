"""Experiment files: validation, one-line errors, resolved configs and hashes."""

import subprocess
import sys
from pathlib import Path

import numpy as np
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


# Sweep files (sweeps/, dev_sweeps/) are not experiments: test_sweep and test_devset load them.
@pytest.mark.parametrize("path", [p for p in EXAMPLES if not any(part.endswith("sweeps") for part in p.parts)],
                         ids=lambda p: p.name)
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
    proc = subprocess.run([sys.executable, "-m", "bogie_sim.cli.main", "render", str(path), "--out", str(tmp_path / "o")],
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
    ("[pipeline.detector]\nmethod = 'nope'\n", "a registered detector"),
    ("[pipeline.detector]\nmethod = 'paper'\nhough_bta = 0.3\n", "unknown parameter 'hough_bta'"),
    ("[pipeline.detector]\nmethod = 'paper'\nhough_beta = 'high'\n", "hough_beta: Input should be a valid number"),
    ("[pipeline.detector]\nmethod = 'paper'\nmedian_size = true\n", "median_size: expected int, got true"),
    ("[pipeline.detector]\nmethod = 'paper'\ngrey_weights = [0.5, 0.5]\n", "grey_weights"),
    ("[pipeline.detector]\nhough_beta = 0.5\n", "unknown parameter 'hough_beta' for method 'robust'"),
    ("[pipeline]\nmethod = 'paper'\n", r"'method' moved: write \[pipeline.detector\]"),
    ("[pipeline]\nparams = {hough_beta = 0.5}\n", r"'params' moved"),
])
def test_unknown_detector_or_parameter_is_a_config_error(tmp_path, text, expected):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=expected) as info:
        load_experiment(path)
    assert "field 'pipeline" in str(info.value) and "\n" not in str(info.value)


def test_the_detector_is_one_value_with_the_methods_own_typed_fields(tmp_path):
    # The paper's eq. 1 weights are a tuple: settable from TOML now, validated by the method's dataclass.
    path = tmp_path / "paper.toml"
    path.write_text("[pipeline.detector]\nmethod = 'paper'\nhough_beta = 0.5\ngrey_weights = [0.5, 0.3, 0.2]\n")
    config = load_experiment(path)
    params = config.pipeline.detector.params()
    assert type(params).__name__ == "PaperParams"
    assert params.hough_beta == 0.5 and params.grey_weights == (0.5, 0.3, 0.2)
    # The resolved file round-trips the detector, its fields included.
    again = tmp_path / "config.toml"
    again.write_text(resolved_toml(config))
    assert load_experiment(again).pipeline.detector == config.pipeline.detector


def test_one_default_detector_everywhere():
    import inspect

    import pipeline
    from bogie_sim.trials import regress
    from pipeline.methods import DEFAULT_METHOD

    assert ExperimentConfig().pipeline.detector.method == DEFAULT_METHOD
    assert inspect.signature(regress.main_regress).parameters["method"].default == DEFAULT_METHOD
    assert pipeline.detect(np.zeros((64, 64, 3), np.uint8)).method == DEFAULT_METHOD


def test_with_detector_keeps_a_methods_own_fields_and_drops_another_methods():
    from bogie_sim.config import with_detector

    paper = with_detector(ExperimentConfig(), "paper", {"hough_beta": 0.5})
    assert paper.pipeline.detector.overrides() == {"hough_beta": 0.5}
    # Same method: kept, the new parameters on top.
    both = with_detector(paper, None, {"t2": 0.08})
    assert both.pipeline.detector.overrides() == {"hough_beta": 0.5, "t2": 0.08}
    # Another method: the paper's parameters are not robust's, so they go.
    robust = with_detector(paper, "robust")
    assert robust.pipeline.detector.method == "robust" and robust.pipeline.detector.overrides() == {}
    with pytest.raises(ConfigError, match="unknown parameter 'hough_beta' for method 'robust'"):
        with_detector(paper, "robust", {"hough_beta": 0.5})


@pytest.mark.parametrize("field,text", [("workpiece", "length_mm = true"), ("camera", "width = true"),
                                        ("workpiece.gap", "min_mm = false")])
def test_a_switch_where_a_number_belongs_is_refused(tmp_path, field, text):
    path = tmp_path / "bad.toml"
    path.write_text(f"[{field}]\n{text}\n")
    with pytest.raises(ConfigError, match=rf"field '{field}': expected a number for '{text.split()[0]}', got"):
        load_experiment(path)
