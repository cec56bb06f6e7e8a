"""docs/fields.md lists every experiment field (against the pydantic model) and is not stale; --set applies them."""

from __future__ import annotations

import json
import re
import tomllib

import pytest

from bogie_sim.cli.main import main
from bogie_sim.config import ExperimentConfig
from bogie_sim.field_reference import (FIELDS_DOC, SCHEMA_DOC, experiment_fields, fields_markdown, json_schema,
                                       method_fields)


def _schema_leaves(schema: dict) -> set[str]:
    """Every leaf path of the JSON Schema pydantic makes, walked on its own ($ref, anyOf, arrays of tables)."""
    defs = schema.get("$defs", {})

    def resolve(node):
        while "$ref" in node:
            node = defs[node["$ref"].split("/")[-1]]
        return node

    def tables(node):
        node = resolve(node)
        if "properties" in node:
            return [node]
        found = []
        for option in node.get("anyOf", []):
            option = resolve(option)
            if "properties" in option:
                found.append(option)
            elif option.get("type") == "array" and "$ref" in option.get("items", {}):
                found.append(("array", resolve(option["items"])))
        return found

    leaves = set()

    def walk(node, prefix):
        for name, sub in node["properties"].items():
            path = prefix + name
            if path == "pipeline.detector":  # the method's own parameters: listed per method
                leaves.add(path + ".method")
                continue
            inner = tables(sub)
            if not inner:
                leaves.add(path)
            for table in inner:
                if isinstance(table, tuple):
                    leaves.add(path)
                    walk(table[1], path + "[].")
                else:
                    walk(table, path + ".")

    walk(resolve(schema), "")
    return leaves


def test_the_reference_lists_every_field_of_the_schema_with_a_meaning():
    documented = {f.path: f for f in experiment_fields()}
    leaves = _schema_leaves(ExperimentConfig.model_json_schema())
    assert leaves == set(documented), (leaves ^ set(documented))
    text = fields_markdown()
    for path, field in documented.items():
        assert f"| `{path}` |" in text, path
        assert len(field.meaning) > 8, f"{path}: no meaning; add it to bogie_sim.field_reference.DESCRIPTIONS"


def test_defaults_units_and_ranges_are_the_models():
    rows = {f.path: f for f in experiment_fields()}
    defaults = ExperimentConfig()
    assert rows["camera.width"].default == str(defaults.camera.width) == "1280"
    assert rows["surface.table.base_grey"].default == "0.42"  # the section's default, not FinishConfig's 0.5
    assert rows["camera.height_mm"].unit == "mm" and rows["robot.travel_speed_mm_s"].unit == "mm/s"
    assert rows["camera.tilt_deg"].range == "0 .. 60" and rows["camera.fovy_deg"].range == "> 1 and < 170"
    assert "'butt'" in rows["workpiece.joint"].range and "'tee'" in rows["workpiece.joint"].range
    assert rows["pipeline.detector.method"].default == f'"{defaults.pipeline.detector.method}"'
    # Each method's parameters, with the dataclass's defaults.
    paper = {f.path.rsplit(".", 1)[1]: f for f in method_fields()["paper"]}
    from pipeline import PaperParams

    assert paper["hough_beta"].default == f"{PaperParams().hough_beta:g}" and "beta" in paper["hough_beta"].meaning.lower()


def test_docs_are_not_stale():
    assert FIELDS_DOC.read_text() == fields_markdown(), "run: python -m bogie_sim.field_reference"
    assert SCHEMA_DOC.read_text() == json_schema(), "run: python -m bogie_sim.field_reference"


def test_fields_command_prints_a_section_and_refuses_an_unknown_one(capsys):
    assert main(["fields", "camera.sensor"]) == 0
    out = capsys.readouterr().out
    assert "`camera.sensor.bit_depth`" in out and "`workpiece.length_mm`" not in out
    assert main(["fields", "cameras"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "sections" in err
    assert main(["fields", "--schema"]) == 0
    assert json.loads(capsys.readouterr().out)["title"] == "bogie-sim experiment"


def test_set_changes_the_rendered_experiment(tmp_path, capsys):
    from bogie_sim.resources import experiment_path

    experiment = experiment_path("examples") / "straight.toml"
    out = tmp_path / "r"
    code = main(["render", str(experiment), "--out", str(out), "--set", "camera.width=320",
                 "--set", "camera.height=240", "--set", "workpiece.profile=parabolic",
                 "--set", "workpiece.centre_mm=[5, -3]"])
    assert code == 0, capsys.readouterr().err
    config = tomllib.loads((out / "config.toml").read_text())
    assert (config["camera"]["width"], config["camera"]["height"]) == (320, 240)
    assert config["workpiece"]["profile"] == "parabolic" and config["workpiece"]["centre_mm"] == [5.0, -3.0]
    camera = json.loads((out / "camera.json").read_text())
    assert (camera["width"], camera["height"], camera["units"]) == (320, 240, "m")


@pytest.mark.parametrize("command", [["render", "EXP", "--out", "OUT"], ["run", "EXP", "--out", "OUT"],
                                     ["reproduce", "--out", "OUT", "--tests", "1"]])
@pytest.mark.parametrize("pair, needle", [("camera.widht=320", "unknown key"), ("camera.width=abc", "camera.width"),
                                          ("camera", "PATH=VALUE")])
def test_a_bad_set_is_one_line_and_writes_nothing(tmp_path, capsys, command, pair, needle):
    from bogie_sim.resources import experiment_path

    experiment = str(experiment_path("examples") / "straight.toml")
    out = tmp_path / "out"
    args = [experiment if a == "EXP" else str(out) if a == "OUT" else a for a in command]
    code = main(args + ["--set", pair, "--dry-run"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and needle in err, err
    assert not out.exists()


def test_set_reaches_reproduce_and_run_estimates(capsys):
    # --dry-run validates and estimates from the overridden experiment: 320x240 takes less memory than 1280x960.
    from bogie_sim.resources import experiment_path

    experiment = str(experiment_path("examples") / "straight.toml")
    assert main(["run", experiment, "--out", "/nonexistent/never", "--dry-run"]) == 0
    full = capsys.readouterr().out
    assert main(["run", experiment, "--out", "/nonexistent/never", "--dry-run", "--set", "camera.width=320",
                 "--set", "camera.height=240"]) == 0
    small = capsys.readouterr().out
    memory = [float(re.search(r"([\d.]+) GiB", text).group(1)) for text in (full, small)]
    assert memory[1] < memory[0], (full, small)
    assert main(["reproduce", "--out", "/nonexistent/never", "--tests", "1", "--dry-run",
                 "--set", "robot.travel_speed_mm_s=12"]) == 0


def test_config_defaults_is_the_same_reference(capsys):
    assert main(["config", "--defaults"]) == 0
    assert capsys.readouterr().out == fields_markdown()
    assert main(["config", "--schema"]) == 0
    assert capsys.readouterr().out == json_schema()
