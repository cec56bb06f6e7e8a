"""``--set PATH=VALUE`` on every command that takes an experiment, and ``bogie-sim fields``.

``--set`` uses the dotted paths of sweeps and ``[overrides]``
(:func:`bogie_sim.config.with_overrides`), so ``--set camera.width=640
--set workpiece.profile=parabolic`` is the experiment file with those two
fields changed, validated like the file itself. ``docs/fields.md`` (and
``bogie-sim fields``) lists every path with its default, unit and range.
"""

from __future__ import annotations

import json

from bogie_sim.cli.errors import UserError

__all__ = ["add_set_argument", "parse_sets", "apply_sets", "add_fields_parser", "cmd_fields"]


def add_set_argument(parser) -> None:
    parser.add_argument("--set", action="append", metavar="PATH=VALUE", default=None,
                        help="change one experiment field (repeat), e.g. --set camera.width=640 "
                             "--set workpiece.profile=parabolic; `bogie-sim fields` lists every PATH")


def _value(text: str):
    """VALUE as TOML or JSON (640, 0.5, true, [10, 0], "x"); anything else is the text itself."""
    import tomllib  # here, not at the top: every command's parser imports this module

    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        pass
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def parse_sets(pairs: list[str] | None) -> dict:
    """``["a.b=1", ...]`` as ``{"a.b": 1}``; a pair without ``=`` or without a path is a one-line error."""
    overrides = {}
    for pair in pairs or []:
        path, sep, text = pair.partition("=")
        path = path.strip()
        if not sep or not path or any(not part for part in path.split(".")):
            raise UserError(f"--set {pair!r}: expected PATH=VALUE with a dotted PATH such as camera.width=640 "
                            f"(`bogie-sim fields` lists them)")
        overrides[path] = _value(text.strip())
    return overrides


def apply_sets(config, pairs: list[str] | None, source: str):
    """``config`` with the ``--set`` overrides applied and validated; a bad one is one line naming it."""
    from bogie_sim.config import ConfigError, with_overrides

    overrides = parse_sets(pairs)
    if not overrides:
        return config
    try:
        return with_overrides(config, overrides)
    except ConfigError as err:
        shown = " ".join(f"--set {path}={json.dumps(value)}" for path, value in overrides.items())
        raise UserError(f"{source}: {shown}: {str(err).split(': ', 1)[-1]}") from None


def add_fields_parser(sub) -> None:
    p = sub.add_parser("fields", help="every experiment field: default, unit, range, meaning (docs/fields.md)")
    p.add_argument("section", nargs="?", help="a section or dotted prefix: workpiece, camera.sensor, "
                                              "pipeline.detector, ... (default: all)")
    p.add_argument("--schema", action="store_true", help="print the JSON Schema of an experiment file instead")
    p.set_defaults(func=cmd_fields)
    # The same under the name other tools use (`config --defaults`).
    p = sub.add_parser("config", help="the experiment fields: --defaults (the reference) or --schema")
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("--defaults", action="store_true", help="every field with its default, unit, range, meaning")
    which.add_argument("--schema", action="store_true", help="the JSON Schema of an experiment file")
    p.add_argument("section", nargs="?", help="with --defaults: only this section or dotted prefix")
    p.set_defaults(func=cmd_fields)


def cmd_fields(args) -> int:
    from bogie_sim.field_reference import fields_markdown, json_schema

    if args.schema:
        print(json_schema(), end="")
        return 0
    try:
        print(fields_markdown(args.section), end="")
    except ValueError as err:
        raise UserError(str(err)) from None
    return 0
