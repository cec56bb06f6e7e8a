"""`bogie-sim dataset` and `bogie-sim train`: the testbed as a data generator, and the learned detector's training."""

from __future__ import annotations

import sys
from pathlib import Path

from bogie_sim.cli.errors import UserError
from bogie_sim.cli.overrides import add_set_argument

__all__ = ["add_learned_parsers", "cmd_dataset", "cmd_train"]


def cmd_dataset(args) -> int:
    from bogie_sim.cli.overrides import apply_sets, parse_sets
    from bogie_sim.trials.dataset import DatasetMismatchError, build_dataset
    from bogie_sim.trials.sweep import load_sweep

    if args.limit is not None and args.limit < 1:
        raise UserError(f"--limit {args.limit}: expected a whole number of at least 1")
    if not 1 <= args.workers <= 64:
        raise UserError(f"--workers {args.workers}: expected a number of processes from 1 to 64")
    if args.split_seed < 0:
        raise UserError(f"--split-seed {args.split_seed}: expected an integer >= 0")
    sweep, base = load_sweep(args.sweep)
    base = apply_sets(base, args.set, args.sweep)
    done = [0]

    def progress(item):
        done[0] += 1
        print(f"\r{done[0]} items ({item.item_id})", end="", file=sys.stderr, flush=True)

    from bogie_sim.trials.experiment import mujoco_warnings

    with mujoco_warnings():
        try:
            result = build_dataset(sweep, base, args.out, sweep_path=args.sweep, split_seed=args.split_seed,
                                   limit=args.limit, progress=progress, workers=args.workers,
                                   sets=parse_sets(args.set))
        except DatasetMismatchError as err:
            raise UserError(str(err)) from None
    print(file=sys.stderr)
    counts = ", ".join(f"{k} {v}" for k, v in result["counts"].items())
    print(f"{args.out}: {result['total']} items ({counts}); rendered {result['rendered']}, "
          f"skipped {result['skipped']} already finished")
    return 0


def cmd_train(args) -> int:
    from bogie_sim.learned.train import TrainRecipe, train

    if not (Path(args.data) / "annotations.json").is_file():
        raise UserError(f"--data {args.data}: no annotations.json (expected a folder written by `bogie-sim dataset`)")
    if args.epochs < 1:
        raise UserError(f"--epochs {args.epochs}: expected a whole number of at least 1")
    try:
        import torch  # noqa: F401
    except ImportError:
        raise UserError("training needs PyTorch: pip install 'bogie-sim[train]'") from None
    recipe = TrainRecipe(epochs=args.epochs, seed=args.seed, minutes=args.minutes)
    result = train(args.data, args.out, recipe)
    print(f"{args.out}: {result['onnx']} (best val dice {result['best_val_dice']:.3f} at epoch "
          f"{result['best_epoch']}), curves {result['figure']}")
    return 0


def cmd_dataset_score(args) -> int:
    import pipeline
    from bogie_sim.files import output_file, write_json_atomic
    from bogie_sim.learned.score import score_split

    known = pipeline.available_methods()
    methods = args.methods.split(",")
    for name in methods:
        if name not in known:
            raise UserError(f"--methods {name!r}: expected one of {', '.join(known)}")
    from bogie_sim.trials.dataset import split_files

    for listed in split_files(Path(args.data), args.split):
        if not listed.is_file():
            raise UserError(f"{args.data}: no {listed.name} (expected a folder written by `bogie-sim dataset`)")
    out = output_file(args.out, "--out") if args.out else None
    figure = output_file(args.figure, "--figure") if args.figure else None
    if args.figure_items < 1:
        raise UserError(f"--figure-items {args.figure_items}: expected a count of at least 1")
    from bogie_sim.cli.main import _parse_params

    from pipeline.methods import get_method, make_params

    params = {methods[0]: _parse_params(args.param)} if args.param else None
    if params:
        try:
            make_params(get_method(methods[0]), params[methods[0]])
        except ValueError as err:
            raise UserError(f"--param: {err}") from None
    result = score_split(args.data, args.split, methods, args.max_cte_mm, params=params,
                         camera_given=not args.no_camera)
    for method, s in result["summary"].items():
        print(f"{method}: {s['success']}/{s['items']} within {args.max_cte_mm:g} mm "
              f"({100 * s['success_rate']:.0f} %), diffuse light {s['diffuse_success']}/{s['diffuse_items']}, "
              f"found {s['found']}, median max CTE {s['median_cte_max_mm']:.2f} mm, median {s['median_ms']:.0f} ms"
              + (f", false seams on {s['false_seam_items']}/{s['seam_free_items']} seam-free items"
                 if s["seam_free_items"] else ""))
    if out is not None:
        write_json_atomic(out, result)
    if figure is not None:
        from bogie_sim.reports.dataset_figure import failures_figure

        drawn = failures_figure(args.data, result["rows"], methods[0], figure, camera_given=not args.no_camera,
                                count=args.figure_items, params=(params or {}).get(methods[0]))
        print(f"{figure}: {len(drawn)} failures of {methods[0]}")
    return 0


def add_learned_parsers(sub) -> None:
    p = sub.add_parser("dataset", help="render a sweep's scenes as a labelled data set (images, masks, COCO JSON); resumable")
    p.add_argument("sweep", help="sweep TOML file (its scenes; its methods are ignored)")
    p.add_argument("--out", required=True, help="output folder (images/, masks/, annotations.json, README.md)")
    p.add_argument("--split-seed", type=int, default=0, help="seed of the train/val/test split (default 0)")
    p.add_argument("--limit", type=int, help="only the first N scenes of the sweep")
    p.add_argument("--workers", type=int, default=1, help="render processes (default 1)")
    add_set_argument(p)
    p.set_defaults(func=cmd_dataset)

    p = sub.add_parser("train", help="train the learned seam segmenter on a data set (needs bogie-sim[train])")
    p.add_argument("--data", required=True, help="data set folder written by `bogie-sim dataset`")
    p.add_argument("--out", required=True, help="output folder (model.onnx, model card, curves)")
    p.add_argument("--epochs", type=int, default=16, help="training epochs (default 16)")
    p.add_argument("--minutes", type=float, default=25.0, help="stop after this many minutes (default 25)")
    p.add_argument("--seed", type=int, default=0, help="seed of weights, crops and augmentation (default 0)")
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("dataset-score", help="detectors on a data set's split, scored in mm against its labels")
    p.add_argument("data", help="data set folder written by `bogie-sim dataset`")
    p.add_argument("--split", default="test", choices=["train", "val", "test", "all"],
                   help="split scored (default test; all: every item, for a data set the network was not trained on)")
    p.add_argument("--methods", default="learned,robust", help="comma-separated detectors (default learned,robust)")
    p.add_argument("--max-cte-mm", type=float, default=1.0, help="success bound on the max cross-track error (default 1)")
    p.add_argument("--param", action="append", metavar="NAME=VALUE", help="parameter of the first method (VALUE as JSON)")
    p.add_argument("--no-camera", action="store_true",
                   help="detect as on photographs, without the items' cameras (the seams are still scored in mm)")
    p.add_argument("--out", help="write every item's scores to this JSON file")
    p.add_argument("--figure", help="draw the first method's failing items to this PNG (truth green, detection red)")
    p.add_argument("--figure-items", type=int, default=8, help="failing items drawn (default 8)")
    p.set_defaults(func=cmd_dataset_score)
