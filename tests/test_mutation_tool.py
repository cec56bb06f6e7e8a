"""tools/mutation.py (make mutation): what it hands mutmut, and its one-line refusals. Runs no mutant."""

import importlib.util
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
spec = importlib.util.spec_from_file_location("mutation_tool", REPO / "tools" / "mutation.py")
tool = importlib.util.module_from_spec(spec)
spec.loader.exec_module(tool)


def test_each_target_and_its_tests_exist():
    for target, tests in tool.TARGETS.items():
        assert (REPO / target).exists(), target
        for test in tests:
            path, _, name = test.partition("::")
            assert (REPO / path).is_file(), test
            assert not name or f"def {name}(" in (REPO / path).read_text(), test


def test_the_config_mutates_one_target_with_its_fast_tests():
    config = tool._config("pipeline/stages", ["tests/test_pipeline_stages.py"])
    assert "only_mutate=pipeline/stages/*" in config and "    tests/test_pipeline_stages.py" in config
    assert "not slow and not regress" in config
    assert "only_mutate=pipeline/planner.py" in tool._config("pipeline/planner.py", [])


@pytest.mark.parametrize("argv, message", [(["pipeline/nowhere.py"], "unknown target"),
                                           (["--sample", "0"], "--sample must be at least 1")])
def test_bad_arguments_are_one_line_exit_2(argv, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        tool.main(argv)
    assert exit_info.value.code == 2 and message in capsys.readouterr().err
