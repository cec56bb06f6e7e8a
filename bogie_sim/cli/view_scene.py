"""``bogie-sim view EXPERIMENT.toml``: the composed scene in MuJoCo's viewer, or as an MJCF file that opens in it."""

from __future__ import annotations

import os
import sys
from pathlib import Path

__all__ = ["add_view_parser", "cmd_view", "viewer_command"]


def add_view_parser(sub) -> None:
    from bogie_sim.cli.overrides import add_set_argument

    p = sub.add_parser("view", help="open the composed scene in MuJoCo's viewer (or write it as MJCF + textures)")
    p.add_argument("experiment", help="experiment TOML file")
    p.add_argument("--out", help="folder for scene.xml and textures/ (default: a temporary folder)")
    p.add_argument("--seed", type=int, help="override the experiment's seed")
    add_set_argument(p)
    p.add_argument("--no-open", action="store_true", help="only write the files; print how to open them")
    p.set_defaults(func=cmd_view)


def viewer_command(xml: Path) -> list[str]:
    """MuJoCo's own viewer on ``xml`` (an interactive window: needs a display)."""
    return [sys.executable, "-m", "mujoco.viewer", f"--mjcf={xml}"]


def cmd_view(args) -> int:
    # subprocess and tempfile here, not at the top: every command's parser imports this module.
    import subprocess
    import tempfile

    from bogie_sim.cli.main import _check_seed
    from bogie_sim.cli.overrides import apply_sets
    from bogie_sim.config import load_experiment
    from bogie_sim.world import scene as scene_mod
    from bogie_sim.world.export_scene import write_mjcf

    _check_seed(args.seed)
    config = apply_sets(load_experiment(args.experiment), args.set, args.experiment)
    if args.seed is not None:
        config = config.model_copy(update={"seed": args.seed})
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="bogie-sim-view-"))
    with scene_mod.build(config) as scene:
        xml = write_mjcf(scene, out)
    print(xml)
    command = viewer_command(xml)
    has_display = bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")) or sys.platform == "darwin"
    if args.no_open or not has_display:
        why = "" if args.no_open else " (no display here)"
        print(f"open it with{why}: {' '.join(command)}")
        return 0
    # The viewer draws on screen: not with the offscreen backend this process chose for rendering.
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    return subprocess.run(command, env=env).returncode
