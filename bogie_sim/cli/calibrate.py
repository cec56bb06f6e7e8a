"""``bogie-sim calibrate intrinsics|hand-eye EXPERIMENT.toml --out DIR``: calibrate the testbed's cameras as a shop would.

``intrinsics`` renders ``--views`` views of a ChArUco board (or a
chessboard) held in front of a camera, calibrates it with OpenCV and, for
the fixed camera, registers it to the table from the board lying on the
workpiece; ``hand-eye`` calibrates the hand-eye camera's intrinsics and then
its pose on the torch from ``--poses`` robot poses over the board. Both
write ``DIR/calibration.json`` (README "Calibration"); ``intrinsics`` of the
fixed camera also writes ``DIR/camera.json``, the file ``bogie-sim detect
--camera`` and the planner read.
"""

from __future__ import annotations

from bogie_sim.cli.errors import UserError

__all__ = ["add_calibrate_parser", "cmd_calibrate"]

MAX_VIEWS = 500


def add_calibrate_parser(sub) -> None:
    from bogie_sim.cli.overrides import add_set_argument
    from bogie_sim.cli.conventions import add_overwrite_argument

    parser = sub.add_parser("calibrate", help="calibrate a camera (intrinsics) or the hand-eye camera on the torch")
    kinds = parser.add_subparsers(dest="calibration", required=True)
    for name, text in (("intrinsics", "K and distortion from board views; the fixed camera also registered to the "
                                      "table (camera.json)"),
                       ("hand-eye", "the hand-eye camera's intrinsics, then camera -> torch from robot poses")):
        p = kinds.add_parser(name, help=text)
        p.add_argument("experiment", help="experiment TOML file (its camera, lens, sensor and light)")
        p.add_argument("--out", required=True, help="output folder: calibration.json (and camera.json)")
        p.add_argument("--views", type=int, default=20 if name == "intrinsics" else 12,
                       help="board views for the intrinsics (default %(default)s)")
        p.add_argument("--target", choices=("charuco", "chessboard"), default="charuco",
                       help="the printed board (default charuco)")
        if name == "intrinsics":
            p.add_argument("--camera", choices=("fixed", "hand_eye"), default="fixed",
                           help="which camera (default fixed)")
        else:
            p.add_argument("--poses", type=int, default=12, help="robot poses over the board (default 12)")
        add_set_argument(p)
        add_overwrite_argument(p)
        p.add_argument("--dry-run", action="store_true",
                       help="check every input and print the estimated cost; run nothing, write nothing")
        p.set_defaults(func=cmd_calibrate)


def _estimate(config, renders: int, source: str):
    """A render's cost times the renders (docs/guard.md)."""
    from bogie_sim.trials.budget import Estimate, estimate_experiment

    one = estimate_experiment(config, physics=False, source=source)
    return Estimate(seconds=one.seconds * renders, trial_seconds=one.seconds * renders, trial_bytes=one.trial_bytes,
                    drivers=one.drivers, trials=1, source=source)


def _check_views(value: int, flag: str, least: int) -> None:
    if not least <= value <= MAX_VIEWS:
        raise UserError(f"{flag} {value}: expected a whole number from {least} to {MAX_VIEWS}")


def cmd_calibrate(args) -> int:
    from bogie_sim.calibration.hand_eye import MIN_POSES, calibrate_hand_eye
    from bogie_sim.calibration.intrinsics import MIN_VIEWS, calibrate_camera
    from bogie_sim.calibration.setup import calibration_config
    from bogie_sim.cli.conventions import refuse_overwrite
    from bogie_sim.cli.main import _check_budget
    from bogie_sim.cli.overrides import apply_sets
    from bogie_sim.config import load_experiment, resolved_toml
    from bogie_sim.files import output_dir, write_json_atomic, write_text_atomic
    from bogie_sim.provenance import provenance

    config = apply_sets(load_experiment(args.experiment), args.set, args.experiment)
    _check_views(args.views, "--views", MIN_VIEWS)
    hand_eye = args.calibration == "hand-eye"
    camera = "hand_eye" if hand_eye else args.camera
    if camera == "hand_eye" and not config.hand_eye.enabled:
        raise UserError(f"{args.experiment}: field 'hand_eye.enabled': expected true to calibrate the hand-eye camera "
                        f"(or --set hand_eye.enabled=true)")
    renders = args.views + 1
    if hand_eye:
        _check_views(args.poses, "--poses", MIN_POSES)
        renders += args.poses
    refuse_overwrite(args, ("calibration.json",))
    _check_budget(args, _estimate(calibration_config(config), renders, args.experiment))
    progress = not getattr(args, "quiet", False)
    try:
        if hand_eye:
            record, registered = calibrate_hand_eye(config, poses=args.poses, views=args.views, target=args.target,
                                                    progress=progress), None
        else:
            result = calibrate_camera(config, camera, views=args.views, target=args.target, progress=progress)
            record, registered = result.record, result.camera
    except ValueError as err:
        raise UserError(f"{args.experiment}: {err}") from None
    out = output_dir(args.out, "--out")
    if registered is not None:
        registered.save(out / "camera.json")
    write_text_atomic(out / "config.toml", resolved_toml(calibration_config(config)))
    write_json_atomic(out / "calibration.json", {**record, "experiment": str(args.experiment),
                                                 "provenance": provenance()})
    _print(record)
    print(f"calibration: {out / 'calibration.json'}")
    return 0


def _print(record: dict) -> None:
    e = record["errors"]
    print(f"{record['camera']} camera {record['image_size'][0]}x{record['image_size'][1]}: "
          f"{record['views_used']} of {record['views']} views, {record['corners']} corners, "
          f"RMS {record['rms_px']:.3f} px; fx {e['fx_pct']:+.3f} %, fy {e['fy_pct']:+.3f} %, "
          f"cx {e['cx_px']:+.2f} px, cy {e['cy_px']:+.2f} px, distortion {e['distortion_max_px']:.3f} px max")
    if "registration" in record:
        r = record["registration"]
        print(f"registered to the table: {r['rotation_deg']:.4f} deg, centre {r['centre_mm']:.2f} mm; "
              f"on the seam plane {r['table_rms_mm']:.3f} mm RMS, {r['table_max_mm']:.3f} mm max")
    if "hand_eye" in record:
        h = record["hand_eye"]
        for name, err in h["errors"].items():
            text = "failed" if err is None else f"{err['translation_mm']:.3f} mm, {err['rotation_deg']:.4f} deg"
            print(f"camera -> torch, {name:10s} {text}")
        if h["motions"]["degenerate"]:
            print(f"note: {h['motions']['reason']}; 'planar' solves what is observable ({h['observability']})")

