"""``bogie-sim export``: a planned WeldPath to a weld program for a gantry or a robot.

The program itself is :mod:`pipeline.export`'s (no simulator in it); this
command adds what needs the testbed (the robot base frame of an
experiment), turns every bad input into one line naming the file, the field
and what was expected (exit 2), and writes each file atomically.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

from bogie_sim.cli.errors import UserError

__all__ = ["cmd_export", "add_export_parser", "robot_base_frame", "load_weld_path", "load_program"]


def robot_base_frame(experiment: str | Path):
    """The pose of the testbed robot's base in the table frame, for an experiment.

    The base is the root body of the tree holding ``torch_tip`` in
    ``models/<robot.model>.xml`` (the gantry's portal, the arm's pedestal),
    moved by ``robot.base_offset_mm`` as the physics moves it (docs/contracts.md).
    """
    import mujoco

    from bogie_sim.config import load_experiment
    from bogie_sim.resources import models_dir
    from pipeline.export import Frame

    config = load_experiment(experiment)
    model = mujoco.MjModel.from_xml_path(str(models_dir() / f"{config.robot.model}.xml"))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "torch_tip")
    root = int(model.body_rootid[model.site_bodyid[site]])
    origin = data.xpos[root] * 1000.0
    origin[:2] += config.robot.base_offset_mm
    return Frame("base", data.xmat[root].reshape(3, 3), origin)


def load_weld_path(path: str | Path):
    """A WeldPath from a ``path.json``; every problem is a UserError naming the file."""
    from pipeline.planner import WeldPath

    try:
        return WeldPath.load_json(path)
    except (ValueError, TypeError) as err:
        text = str(err)
        raise UserError(text if text.startswith(str(path)) else f"{path}: not a weld path file ({text})") from None


def load_program(path: str | Path):
    """A parsed G-code program for ``bogie-sim run --program``, checked to give a WeldPath the robot can weld."""
    from pipeline.export import GcodeError, load_gcode

    try:
        program = load_gcode(path)
        program.to_weld_path()
        return program
    except (GcodeError, ValueError) as err:
        raise UserError(str(err) if str(err).startswith(str(path)) else f"{path}: {err}") from None


def _frame(spec: str, experiment: str | None):
    from pipeline.export import Frame, FrameError

    if spec == "base":
        if not experiment:
            raise UserError("--frame base: expected --experiment EXPERIMENT.toml (the robot whose base it is)")
        return robot_base_frame(experiment)
    try:
        return Frame.parse(spec)
    except FrameError as err:
        raise UserError(f"--frame: {err}") from None


def _options(args):
    from pipeline.export import GcodeOptions, KrlOptions, RapidOptions

    try:
        by_format = {"gcode": GcodeOptions(arc_on=args.arc_on, arc_off=args.arc_off, arcs=not args.no_arcs,
                                           weave=args.weave),
                     "rapid": RapidOptions(arc=not args.no_arc_package),
                     "krl": KrlOptions(arc="none" if args.no_arc_package else "arctech")}
    except ValueError as err:
        raise UserError(str(err)) from None
    return by_format if args.format == "all" else by_format.get(args.format)


def cmd_export(args) -> int:
    """Write the program of ``args.path`` for ``args.format`` at ``args.out``."""
    from bogie_sim.files import output_file, write_text_atomic
    from pipeline.export import (ScheduleError, ScheduleWarning, build_program, load_schedule, program_files,
                                 program_name)

    path = load_weld_path(args.path)
    try:
        schedule = load_schedule(args.schedule)
    except ScheduleError as err:
        raise UserError(f"--schedule {err}") from None
    frame = _frame(args.frame, args.experiment)
    options = _options(args)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ScheduleWarning)
        try:
            program = build_program(path, schedule, frame, work_angle_deg=args.work_angle,
                                    travel_angle_deg=args.travel_angle, name=program_name(args.out))
        except ValueError as err:
            raise UserError(f"{args.path}: {err}") from None
    for w in caught:
        print(f"bogie-sim export: warning: {w.message}", file=sys.stderr)
    files = program_files(program, args.format, args.out, options)
    for target in files:
        output_file(target, "--out")
    for target, text in files.items():
        write_text_atomic(target, text)
        print(f"wrote {target}")
    weld = program.welding
    if weld.any():
        hi = program.heat_input_kj_mm[weld]
        print(f"{len(program)} waypoints, frame {program.frame.name}, schedule {program.schedule_name}: "
              f"travel {program.speed_mm_s[weld].min():.2f}-{program.speed_mm_s[weld].max():.2f} mm/s, "
              f"heat input {hi.min():.3f}-{hi.max():.3f} kJ/mm")
    return 0


def add_export_parser(sub, detailed: bool = True) -> None:
    """The ``export`` subcommand's arguments.

    With ``detailed=False`` only its line in the command list: its ``--format``
    choices come from :mod:`pipeline.export` (NumPy, OpenCV), which another
    command's start-up (``bogie-sim --help`` included) should not pay for.
    """
    p = sub.add_parser("export", help="a weld path (path.json) to a program: G-code, RAPID, KRL, URScript, ROS")
    if not detailed:
        return
    from pipeline.export import FORMATS

    p.add_argument("path", help="path.json from `bogie-sim run` (WeldPath, table frame)")
    p.add_argument("--format", required=True, choices=[*FORMATS, "all"],
                   help="; ".join(f"{k}: {v[0]}" for k, v in FORMATS.items()) + "; all: every one of them")
    p.add_argument("--out", required=True,
                   help="program file (krl: NAME.src and NAME.dat; ros: OUT and OUT .csv; all: OUT with each "
                        "target's suffix, .gcode .mod .src/.dat .script .yaml/.csv)")
    p.add_argument("--frame", default="table",
                   help="output frame: table (default), base (the robot's, needs --experiment), "
                        "NAME=x,y,z,roll,pitch,yaw (mm, deg: the frame's pose in the table frame) or FRAME.json")
    p.add_argument("--experiment", help="experiment TOML whose robot gives --frame base")
    p.add_argument("--schedule", help="weld schedule TOML (default: the shipped GMAW root-pass rules)")
    p.add_argument("--work-angle", type=float, default=None, help="torch work angle, deg (default: the schedule's)")
    p.add_argument("--travel-angle", type=float, default=None,
                   help="torch travel angle, deg, + push / - drag (default: the schedule's)")
    p.add_argument("--arc-on", default="M3", help="gcode: M-code that strikes the arc (default M3)")
    p.add_argument("--arc-off", default="M5", help="gcode: M-code that stops the arc (default M5)")
    p.add_argument("--no-arcs", action="store_true", help="gcode: one G1 per waypoint, no G2/G3")
    p.add_argument("--weave", choices=["oscillator", "explicit"], default="oscillator",
                   help="gcode: the torch oscillator weaves (M67 E2/E3, default), or the moves zig-zag themselves")
    p.add_argument("--no-arc-package", action="store_true",
                   help="rapid: MoveL instead of ArcL (no RobotWare Arc); krl: plain LIN without ARC ON/OFF")
    p.set_defaults(func=cmd_export)
