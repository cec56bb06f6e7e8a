"""Mutation testing of the code that decides a result: ``make mutation`` (mutmut 3).

Each target is mutated and tested on its own, with its own fast subset of the
suite, one test process at a time (``--max-children 1``: the machine is
shared). mutmut works in a scratch copy (``build/mutation/TARGET/``; its
``mutants/`` folder and results stay there, so a rerun tests only mutants
without a result, and ``mutmut show NAME`` there prints one's diff). The
script prints, per target, killed / tested and every surviving mutant's name.

``--sample N`` tests a seeded random sample of N of the target's mutants
instead of all of them (a full run of ``pipeline/stages`` is thousands): the
score is then an estimate, printed with its binomial standard error.

Functions with a decorator (the numba kernels, ``@njit``) are not mutated:
mutmut cannot wrap them. Their Python callers are. Nor is the C of
``pipeline/_native.c``: the copy takes the module built from it
(``pipeline/_native*.so``, what ``make install`` or ``setup.py build_ext
--inplace`` leaves in the tree), and the tool stops when there is none.

Usage::

    python tools/mutation.py                              # every target, all mutants, one after another
    python tools/mutation.py pipeline/planner.py          # one target
    python tools/mutation.py pipeline/stages --sample 150 # an estimate from 150 mutants
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent

# Target: the tests that exercise it and run in seconds (the rendered, end-to-end ones
# would make every mutant cost minutes; what they add over these is the simulator).
TARGETS = {
    "pipeline/stages": ["tests/test_pipeline_stages.py", "tests/test_stages_reference.py", "tests/test_impulse.py",
                        "tests/test_methods_paper_plus.py",
                        *[f"tests/test_methods_robust.py::{name}" for name in (
                            "test_subpixel_localiser_recovers_a_known_offset", "test_gap_width_from_the_two_edges",
                            "test_gap_edges_reject_a_step_and_check_inputs",
                            "test_valley_filter_answers_a_bar_not_a_step",
                            "test_spline_follows_a_parabola_through_outliers",
                            "test_oriented_hough_finds_a_broken_faint_line_among_texture",
                            "test_a_curve_that_doubles_back_is_cut_at_the_cusp")]],
    "pipeline/planner.py": ["tests/test_pipeline_planner.py"],
    "bogie_sim/trials/metrics.py": ["tests/test_metrics.py"],
}
# mutmut's exit codes as `mutmut results` names them.
KILLED = {"killed", "timeout"}
NOT_TESTED = {"not checked", "skipped"}
# Matches no mutant: mutmut generates the mutants and maps the tests, then stops.
NOTHING = "__generate_only__"


def _config(target: str, tests: list[str]) -> str:
    """mutmut's setup.cfg section for one target (it reads no command-line options for these)."""
    only = f"{target}/*" if not target.endswith(".py") else target
    lines = ["[mutmut]", "source_paths=", "    pipeline", "    bogie_sim", f"only_mutate={only}",
             "pytest_add_cli_args_test_selection=", *[f"    {t}" for t in tests],
             "pytest_add_cli_args=", "    -p", "    no:cacheprovider", "    -m", "    not slow and not regress",
             # The scratch copy is not a git checkout: cache by content, not by git's change list.
             "use_git_change_detection=false", ""]
    return "\n".join(lines)


def _scratch(target: str, tests: list[str]) -> Path:
    """A copy of the sources, the tests and the package data under build/mutation/ (results kept)."""
    folder = REPO / "build" / "mutation" / target.replace("/", "_").removesuffix(".py")
    folder.mkdir(parents=True, exist_ok=True)
    for name in ("pipeline", "bogie_sim", "tests"):
        shutil.rmtree(folder / name, ignore_errors=True)
        shutil.copytree(REPO / name, folder / name, symlinks=True,
                        ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    # pyproject without a [tool.mutmut] section, so that mutmut reads setup.cfg.
    shutil.copy2(REPO / "pyproject.toml", folder / "pyproject.toml")
    (folder / "setup.cfg").write_text(_config(target, tests))
    return folder


def _native_built() -> bool:
    """Whether the C kernels' compiled module is in this tree's pipeline/ (copied with it into each scratch copy)."""
    from importlib.machinery import EXTENSION_SUFFIXES

    return any((REPO / "pipeline" / f"_native{suffix}").is_file() for suffix in EXTENSION_SUFFIXES)


def _mutmut(folder: Path, env: dict, *args: str, quiet: bool = False) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "mutmut", *args], cwd=folder, env=env, text=True,
                          capture_output=quiet)


def _mutant_names(folder: Path, target: str) -> list[str]:
    """Every mutant of ``target`` mutmut generated (from its ``.meta`` files)."""
    names = []
    for meta in sorted((folder / "mutants").rglob("*.py.meta")):
        source = meta.relative_to(folder / "mutants").with_suffix("").as_posix()
        if source == target or source.startswith(target.rstrip("/") + "/"):
            names += json.loads(meta.read_text())["exit_code_by_key"]
    return sorted(names)


def _statuses(folder: Path, env: dict) -> dict[str, str]:
    """``{mutant: status}`` from ``mutmut results --all true``."""
    out = _mutmut(folder, env, "results", "--all", "true", quiet=True).stdout
    statuses = {}
    for line in out.splitlines():
        name, sep, status = line.strip().rpartition(": ")
        if sep:
            statuses[name] = status
    return statuses


def run_target(target: str, sample: int | None, seed: int, env: dict, recheck: bool = False) -> bool:
    """Mutate and test one target; print its score and survivors. False when mutmut failed."""
    folder = _scratch(target, TARGETS[target])
    print(f"== {target} (in {folder.relative_to(REPO)})", flush=True)
    names = _mutant_names(folder, target)
    if not names:
        _mutmut(folder, env, "run", "--max-children", "1", NOTHING, quiet=True)
        names = _mutant_names(folder, target)
        if not names:
            print(f"{target}: mutmut generated no mutants", file=sys.stderr)
            return False
    chosen = sorted(random.Random(seed).sample(names, sample)) if sample and sample < len(names) else names
    known = _statuses(folder, env)
    # Untested ones; with `recheck` the survivors too (after tests were added for them).
    again = {"not checked"} | ({"survived", "no tests"} if recheck else set())
    pending = [n for n in chosen if known.get(n, "not checked") in again]
    if pending and _mutmut(folder, env, "run", "--max-children", "1", *pending).returncode != 0:
        return False
    statuses = _statuses(folder, env)
    counts: dict[str, int] = {}
    for name in chosen:
        counts[statuses.get(name, "not checked")] = counts.get(statuses.get(name, "not checked"), 0) + 1
    tested = sum(n for s, n in counts.items() if s not in NOT_TESTED)
    killed = sum(n for s, n in counts.items() if s in KILLED)
    score = killed / tested if tested else 0.0
    error = f" +- {100 * math.sqrt(score * (1 - score) / tested):.1f}" if chosen is not names and tested else ""
    print(f"{target}: {killed} killed of {tested} tested ({100 * score:.1f} %{error}; "
          f"{len(chosen)} of {len(names)} mutants{' sampled, seed %d' % seed if chosen is not names else ''}); "
          + ", ".join(f"{n} {s}" for s, n in sorted(counts.items())), flush=True)
    for name in chosen:
        if statuses.get(name) not in KILLED | NOT_TESTED:
            print(f"  {statuses.get(name)}: {name}")
    return True


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("targets", nargs="*", metavar="TARGET", help=f"any of {', '.join(TARGETS)} (default: all)")
    parser.add_argument("--sample", type=int, default=None, help="test a random sample of this many mutants")
    parser.add_argument("--seed", type=int, default=18, help="the sample's seed")
    parser.add_argument("--recheck", action="store_true", help="test the surviving mutants again (after new tests)")
    args = parser.parse_args(argv)
    unknown = [t for t in args.targets if t not in TARGETS]
    if unknown:
        parser.error(f"unknown target {unknown[0]!r}; expected one of {', '.join(TARGETS)}")
    if args.sample is not None and args.sample < 1:
        parser.error(f"--sample must be at least 1, got {args.sample}")
    if not _native_built():
        print("pipeline._native is not built in this tree (the scratch copies take it from here): run "
              "`pip install -e .` or `python setup.py build_ext --inplace` first", file=sys.stderr)
        return 2
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}  # the mutants, not this tree
    env.setdefault("MUJOCO_GL", "egl")
    ok = [run_target(t, args.sample, args.seed, env, args.recheck) for t in args.targets or list(TARGETS)]
    return 0 if all(ok) else 1


if __name__ == "__main__":
    sys.exit(main())
