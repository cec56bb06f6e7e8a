"""Every example the README gives runs as written, from a folder outside the checkout.

Each concrete ``bogie-sim ...`` command of the README (a code span that is
not a synopsis with ``[options]`` or UPPERCASE placeholders) is run through
the command's entry point in a fresh folder that holds only a link to the
shipped experiments, the way a user who copied them would: cheap ones for
real (a render, the bench once), every other trial-running command with
``--dry-run``, which validates every file, option and parameter and
estimates the cost without running. Every TOML example must validate too.
"""

from __future__ import annotations

import re
import shlex
import tomllib
from pathlib import Path

import pytest

from bogie_sim.cli.main import main
from bogie_sim.config import ExperimentConfig
from bogie_sim.resources import experiments_dir

README = Path(__file__).resolve().parents[1] / "README.md"
# Run for real: one render, seconds (test_cli runs a whole trial for real already).
CHEAP = {"render", "fields", "config"}  # fields and config only print
NEEDS_INPUT = {"render", "detect", "contrast", "run", "sweep", "compare"}
PLACEHOLDER = re.compile(r"\b[A-Z][A-Z_]+\b|\[")


def _commands() -> list[str]:
    text = README.read_text()
    spans = re.findall(r"`(bogie-sim [^`]+)`", text)
    commands = []
    for span in spans:
        command = " ".join(span.split())
        name, *args = command.split()[1:]
        if not args and name in NEEDS_INPUT:
            continue  # the command named in a sentence, not an example
        if not PLACEHOLDER.search(command) and command not in commands:
            commands.append(command)
    return commands


def _sh_blocks() -> list[list[str]]:
    """The ``bogie-sim`` commands of each ``sh`` block, continuation lines joined, in order."""
    blocks = []
    for block in re.findall(r"```sh\n(.*?)```", README.read_text(), flags=re.S):
        commands = []
        for line in block.replace("\\\n", " ").splitlines():
            line = line.strip()
            if line.startswith(".venv/bin/"):
                line = line[len(".venv/bin/"):]
            # A shell loop over the user's own photos is not runnable here; its command is.
            if line.startswith("bogie-sim ") and "$" not in line:
                commands.append(" ".join(line.split()))
        if commands:
            blocks.append(commands)
    return blocks


def _toml_blocks() -> list[str]:
    return re.findall(r"```toml\n(.*?)```", README.read_text(), flags=re.S)


COMMANDS = _commands()


def test_the_readme_has_examples_of_every_command():
    used = {shlex.split(c)[1] for c in COMMANDS}
    assert {"render", "run", "reproduce", "compare", "regress", "bench"} <= used, used


@pytest.mark.parametrize("command", COMMANDS)
def test_readme_command_runs_as_written(command, tmp_path, monkeypatch, capsys):
    (tmp_path / "experiments").symlink_to(experiments_dir())
    monkeypatch.chdir(tmp_path)
    argv = shlex.split(command)[1:]
    real = argv[0] in CHEAP
    if argv[0] == "regress" and "--update" in argv:
        # As written it rewrites the shipped baseline; here into a copy of it.
        copy = tmp_path / "baseline.json"
        copy.write_bytes((experiments_dir() / "baseline.json").read_bytes())
        argv += ["--baseline", str(copy)]
    if argv[0] == "bench":
        # The example times the trials of a whole scene; once here, not five times, and the
        # throughput's sweeps at their shortest (2 and 6 trials: the same code as 20 and 60).
        argv += ["--repeats", "1"]
        if "--throughput" in argv:
            argv += ["--trials", "2"]
        real = True
    code = main(argv if real else argv + ["--dry-run"])
    out = capsys.readouterr()
    assert code == 0, out.err
    if real and "--out" in argv:
        written = tmp_path / argv[argv.index("--out") + 1]
        assert written.is_dir() and any(written.iterdir())
    if not real:
        assert out.out.startswith("dry run:") and "nothing written" in out.out
        assert not (tmp_path / "runs").exists()


@pytest.mark.slow
@pytest.mark.parametrize("commands", _sh_blocks(), ids=lambda c: c[0][:60])
def test_readme_shell_block_runs_as_written_in_order(commands, tmp_path, monkeypatch, capsys):
    # A block is a workflow (run, then export its path, then weld the program): every command
    # for real, in order, in one folder.
    (tmp_path / "experiments").symlink_to(experiments_dir())
    monkeypatch.chdir(tmp_path)
    for command in commands:
        code = main(shlex.split(command)[1:])
        assert code == 0, f"{command}: {capsys.readouterr().err}"


@pytest.mark.parametrize("block", _toml_blocks(), ids=lambda b: b.split("\n", 1)[0])
def test_readme_toml_examples_validate(block, tmp_path):
    data = tomllib.loads(block)
    if "base" in data:
        from bogie_sim.trials.sweep import load_sweep

        sweep_file = experiments_dir() / "sweeps" / "readme_example.toml"
        # The example names its base relative to the sweep folder, as the shipped sweeps do.
        copy = tmp_path / "sweeps" / "readme_example.toml"
        copy.parent.mkdir()
        (tmp_path / "examples").symlink_to(experiments_dir() / "examples")
        copy.write_text(block)
        sweep, base = load_sweep(copy)
        assert sweep.axes and isinstance(base, ExperimentConfig)
        assert not sweep_file.exists()
    else:
        ExperimentConfig.model_validate(data)
