"""The conventions of the command-line tools a user already knows: --version, -q / -v, shell completion.

``bogie-sim --version`` prints the version and the git commit (the same
:mod:`bogie_sim.provenance` every result records); ``-q`` turns the
progress bars off (warnings and errors still print); ``-v`` prints one line
per trial after ``run`` and ``reproduce``. ``bogie-sim completion bash``
prints a completion script made from the argument parser itself, so it
never lags behind the commands: ``source <(bogie-sim completion bash)`` (zsh:
after ``autoload -U bashcompinit && bashcompinit``).
"""

from __future__ import annotations

import argparse

__all__ = ["add_global_options", "apply_global_options", "print_trials", "completion_script",
           "add_completion_parser", "add_overwrite_argument", "refuse_overwrite"]


class _VersionAction(argparse.Action):
    """``--version``: the provenance line, made only when asked (it reads package metadata and runs git)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        from bogie_sim.provenance import provenance_line

        print(provenance_line())  # on stdout, as argparse's own version action
        parser.exit()


def add_global_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--version", action=_VersionAction, help="show the version and commit, and exit")
    loudness = parser.add_mutually_exclusive_group()
    loudness.add_argument("-q", "--quiet", action="store_true", help="no progress bars (warnings and errors still)")
    loudness.add_argument("-v", "--verbose", action="store_true",
                          help="also print one line per trial (found, max CTE, coverage) after run and reproduce")


def apply_global_options(args) -> None:
    """``-q``: every progress bar of the package off (each is a ``tqdm`` made inside a function, after this)."""
    if not getattr(args, "quiet", False):
        return
    import tqdm

    if getattr(tqdm.tqdm, "_bogie_sim_quiet", False):
        return
    original = tqdm.tqdm

    class QuietBar(original):
        _bogie_sim_quiet = True

        def __init__(self, *positional, **keywords):
            keywords["disable"] = True
            super().__init__(*positional, **keywords)

    tqdm.tqdm = QuietBar


def print_trials(args, results) -> None:
    """With ``-v``: one line per trial, as the report's table has it."""
    if not getattr(args, "verbose", False):
        return
    from bogie_sim.reports.document import format_value

    for r in results:
        m = r.metrics
        if "false_seams" in m:  # a seam-free scene: any seam is a false one
            print(f"{r.trial:14s} {r.method:12s} seam-free: "
                  + (f"{int(m['false_seams'])} false seam(s)" if r.found else "no seam reported (right)"))
        elif r.found:
            print(f"{r.trial:14s} {r.method:12s} found, max CTE {format_value(m.get('cte_max_mm'), 2)} mm, "
                  f"coverage {format_value(m.get('coverage'), percent=True)}")
        else:
            print(f"{r.trial:14s} {r.method:12s} not found: {r.reason}")


def _options(parser: argparse.ArgumentParser) -> list[str]:
    return sorted({o for action in parser._actions for o in action.option_strings if o.startswith("--")})


def completion_script(parser: argparse.ArgumentParser, shell: str = "bash") -> str:
    """A bash completion function for ``bogie-sim``: its commands, then each command's options and files."""
    if shell != "bash":
        raise ValueError(f"shell {shell!r}: only bash (zsh: bashcompinit)")
    commands = {}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            commands = dict(action.choices)
    cases = "\n".join(f"        {name}) opts=\"{' '.join(_options(sub))}\" ;;" for name, sub in commands.items())
    return f"""# bash completion for bogie-sim (from `bogie-sim completion bash`)
_bogie_sim() {{
    local cur="${{COMP_WORDS[COMP_CWORD]}}" command="" word opts=""
    for word in "${{COMP_WORDS[@]:1:COMP_CWORD-1}}"; do
        case "$word" in -*) ;; *) command="$word"; break ;; esac
    done
    if [[ -z "$command" ]]; then
        COMPREPLY=($(compgen -W "{' '.join(commands)} {' '.join(_options(parser))}" -- "$cur"))
        return
    fi
    case "$command" in
{cases}
    esac
    if [[ "$cur" == -* ]]; then
        COMPREPLY=($(compgen -W "$opts" -- "$cur"))
    else
        COMPREPLY=($(compgen -f -- "$cur"))
    fi
}}
complete -o filenames -F _bogie_sim bogie-sim
"""


def add_overwrite_argument(parser) -> None:
    parser.add_argument("--overwrite", action="store_true",
                        help="write into an --out folder that holds an earlier run (refused without it)")


def refuse_overwrite(args, markers: tuple[str, ...]) -> None:
    """Refuse an ``--out`` folder that holds an earlier result (one of ``markers``) unless ``--overwrite``.

    A second run into the same folder would mix its files with the first's
    (a trial the new run does not have stays behind); an empty or new
    folder is fine.
    """
    from pathlib import Path

    from bogie_sim.cli.errors import UserError

    out = Path(args.out)
    if getattr(args, "overwrite", False) or not out.is_dir():
        return
    found = [m for m in markers if (out / m).exists()]
    if found:
        raise UserError(f"--out {out}: holds an earlier run ({found[0]}); pass --overwrite to write over it, "
                        f"or choose another folder")


def add_completion_parser(sub) -> None:
    p = sub.add_parser("completion", help="print a shell completion script: source <(bogie-sim completion bash)")
    p.add_argument("shell", nargs="?", default="bash", choices=["bash"], help="the shell (default bash)")
    p.set_defaults(func=_cmd_completion)


def _cmd_completion(args) -> int:
    from bogie_sim.cli.main import build_parser

    print(completion_script(build_parser(), args.shell), end="")
    return 0
