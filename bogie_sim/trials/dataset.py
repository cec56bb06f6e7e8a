"""`bogie-sim dataset`: a sweep's scenes rendered into a labelled data set for training detectors.

Layout of ``DIR`` (docs in the README's "Learned detector" section):

- ``images/<id>.png``: the rendered frame (RGB, the sweep's camera and sensor);
- ``masks/gap/<id>.png``: 255 where a pixel shows the gap, else 0;
- ``masks/parts/<id>.png``: the label image (``bogie_sim.world.scene.LABELS``:
  0 background, 1 table, 2 core, 3 platband, 4 gap, 5 robot);
- ``cameras/<id>.json``: the camera (``pipeline.camera.CameraModel``);
- ``items/<id>.json``: one item's record (sweep point, seed, split, seam,
  ``surface_z_mm``, contrast; ``seam`` is null for a seam-free scene); written last, so an item is finished exactly when it exists and
  a rerun of the same command skips it (resumable like sweeps);
- ``annotations.json``: COCO-style: ``images`` (file, size, split, camera),
  ``categories`` (``seam``) and ``annotations`` (one per seam: its centre
  line as a ``polyline`` in px, the stations in view, the gap width in mm and
  in px at each station, the gap mask's bounding box and area);
- ``train.txt``, ``val.txt``, ``test.txt``: the ids of each split;
- ``README.md``: the data set's card (what was randomized, counts, contrast).

The split is drawn per sweep point from ``split_seed`` (the same point is in
the same split whatever else the data set holds), so a data set made again
from the same sweep is the same, byte for byte.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bogie_sim.config import config_hash
from bogie_sim.files import output_dir, write_json_atomic, write_png_atomic, write_text_atomic
from pipeline.units import MM

__all__ = ["DatasetItem", "DatasetMismatchError", "dataset_items", "render_item", "build_dataset", "split_of",
           "split_files", "SPLITS"]

# Fractions of train, val, test.
SPLITS = (("train", 0.7), ("val", 0.15), ("test", 0.15))
GAP_LABEL = 4


@dataclass(frozen=True)
class DatasetItem:
    item_id: str
    index: int
    point: dict
    seed: int
    split: str
    config: object  # ExperimentConfig


def split_files(data: Path, split: str) -> list[Path]:
    """The item lists (``train.txt`` ...) of ``split`` in data set ``data``: every split's for ``"all"``."""
    names = [name for name, _ in SPLITS] if split == "all" else [split]
    return [Path(data) / f"{name}.txt" for name in names]


def split_of(index: int, split_seed: int) -> str:
    """The split of sweep point ``index``: a draw of its own, so it does not depend on the other points."""
    u = np.random.default_rng(np.random.SeedSequence([split_seed, index, 0x5B17])).random()
    edge = 0.0
    for name, fraction in SPLITS:
        edge += fraction
        if u < edge:
            return name
    return SPLITS[-1][0]


def dataset_items(sweep, base, split_seed: int = 0, limit: int | None = None) -> list[DatasetItem]:
    """One item per sweep point and seed (the sweep's own expansion, its first method only)."""
    from bogie_sim.trials.sweep import expand

    seen, items = set(), []
    for trial in expand(sweep, base):
        key = trial.trial_id.rsplit("-", 1)[0]  # p0000-s9000
        if key in seen:
            continue
        seen.add(key)
        index = int(key[1:5])
        items.append(DatasetItem(key, index, trial.point, trial.seed, split_of(index, split_seed), trial.config))
    return items[:limit] if limit is not None else items


def _finished_records(out: Path, finished: list[DatasetItem]) -> dict[str, dict]:
    """The records of the items already finished in ``out``, by id, each checked against this run.

    Each record keeps its scene's ``config_hash`` (:func:`bogie_sim.config.config_hash`); one that
    differs from this run's (the sweep, its ``[overrides]`` or a ``--set`` changed) would mix two
    data sets in one folder. Records written before the hash was kept are taken as they are.
    Raises ``DatasetMismatchError`` naming the item's file and both hashes.
    """
    records = {}
    for item in finished:
        path = out / "items" / f"{item.item_id}.json"
        record = json.loads(path.read_text())
        stored, wanted = record.get("config_hash"), config_hash(item.config)
        if stored is not None and stored != wanted:
            raise DatasetMismatchError(
                f"{path}: config_hash {stored} was rendered from another configuration than this command's "
                f"({wanted}: the sweep, its [overrides] or --set differ); write to a new --out")
        records[item.item_id] = record
    return records


class DatasetMismatchError(ValueError):
    """A data set folder holds items of another configuration than the one asked for."""


def _seam_widths_px(truth, camera) -> np.ndarray:
    """Gap width in px at each station: the two edges at the seam plane, projected."""
    a = camera.project(truth.core_edge_m)
    b = camera.project(truth.platband_edge_m)
    return np.linalg.norm(a - b, axis=1)


def render_item(item: DatasetItem, out: Path) -> dict:
    """Render one item, write its images, masks and camera, and return its record (not yet written)."""
    from bogie_sim.world import render
    from bogie_sim.world import scene as scene_mod
    from bogie_sim.world.contrast import measure_contrast

    with scene_mod.build(item.config) as scene:
        frame = render.capture(scene, "fixed")
        truth = scene.truth
        camera = frame.camera
        contrast = measure_contrast(frame)
        plane_z_mm = scene.workpiece.surface_z_m / MM
    gap = frame.labels == GAP_LABEL
    h, w = gap.shape
    write_png_atomic(out / "images" / f"{item.item_id}.png", frame.rgb)
    write_png_atomic(out / "masks" / "gap" / f"{item.item_id}.png", (gap * 255).astype(np.uint8))
    write_png_atomic(out / "masks" / "parts" / f"{item.item_id}.png", frame.labels)
    write_json_atomic(out / "cameras" / f"{item.item_id}.json", camera.to_dict())
    return {
        "id": item.item_id, "index": item.index, "seed": item.seed, "split": item.split,
        "point": item.point, "config_hash": config_hash(item.config), "width": int(w), "height": int(h),
        "file_name": f"images/{item.item_id}.png", "gap_mask": f"masks/gap/{item.item_id}.png",
        "parts_mask": f"masks/parts/{item.item_id}.png", "camera": f"cameras/{item.item_id}.json",
        # A seam-free scene (a single plate, the blank table): no seam, an image without annotation.
        "seam": _seam_record(truth, camera, frame.seam_in_view, gap) if truth is not None else None,
        "surface_z_mm": plane_z_mm,
        "contrast": {k: contrast.get(k) for k in ("seam_plate_michelson", "plate_table_michelson",
                                                   "plate_plate_michelson", "seam_plate_mean_grey")},
    }


def _seam_record(truth, camera, in_view, gap: np.ndarray) -> dict:
    """An item's seam: its centre line in px and mm, the stations in view, the gap's width and mask box."""
    points_px = camera.project(truth.centreline_m)
    ys, xs = np.nonzero(gap)
    bbox = [int(xs.min()), int(ys.min()), int(xs.max() - xs.min() + 1), int(ys.max() - ys.min() + 1)] if len(xs) else [0, 0, 0, 0]
    in_view = in_view if in_view is not None else np.ones(len(points_px), bool)
    return {"joint": truth.profile, "joint_type": truth.joint, "polyline": points_px.tolist(),
            "in_view": [bool(v) for v in in_view], "points_mm": (truth.centreline_m / MM).tolist(),
            "gap_width_mm": (truth.gap_width_m / MM).tolist(), "gap_width_px": _seam_widths_px(truth, camera).tolist(),
            "bbox": bbox, "area": int(gap.sum())}


def _coco(records: list[dict], name: str) -> dict:
    images, annotations = [], []
    for k, r in enumerate(records):
        images.append({"id": k, "file_name": r["file_name"], "width": r["width"], "height": r["height"],
                       "split": r["split"], "seed": r["seed"], "item": r["id"], "camera": r["camera"],
                       "gap_mask": r["gap_mask"], "parts_mask": r["parts_mask"]})
        s = r["seam"]
        if s is None:
            continue  # a seam-free image: in the set, with no annotation (COCO's negative image)
        annotations.append({"id": k, "image_id": k, "category_id": 1, "polyline": s["polyline"],
                            "in_view": s["in_view"], "gap_width_mm": s["gap_width_mm"],
                            "gap_width_px": s["gap_width_px"], "joint": s["joint"], "joint_type": s["joint_type"],
                            "bbox": s["bbox"], "area": s["area"], "iscrowd": 0})
    return {"info": {"description": f"bogie-sim data set from sweep {name}"}, "images": images,
            "annotations": annotations, "categories": [{"id": 1, "name": "seam", "supercategory": "joint"}]}


def _card(records: list[dict], sweep, sweep_path: str, split_seed: int, limit: int | None,
          sets: dict | None = None) -> str:
    """The data set's README: source (with the ``--set`` changes), what was randomized, counts and contrast
    distributions."""
    counts = {name: sum(r["split"] == name for r in records) for name, _ in SPLITS}
    changed = "".join(f" --set {path}={json.dumps(value)}" for path, value in (sets or {}).items())
    command = (f"bogie-sim dataset {sweep_path}{changed} --split-seed {split_seed}"
               + (f" --limit {limit}" if limit else ""))
    lines = [f"# Data set: {sweep.name}", "",
             f"Rendered by `{command}` from the sweep `{sweep.name}` ({sweep.mode}, "
             f"seed_start {sweep.seed_start}), split seed {split_seed}.", "",
             f"{len(records)} images, {records[0]['width']}x{records[0]['height']} px" if records else "no images",
             "", "| split | images |", "|---|---|"]
    lines += [f"| {name} | {n} |" for name, n in counts.items()]
    lines += ["", "## Randomized", "", "| field | values |", "|---|---|"]
    for axis in sweep.axes:
        what = ", ".join(map(str, axis.values)) if axis.values is not None else \
            f"{axis.range[0]} .. {axis.range[1]}{' (log)' if axis.log else ''}{' (integer)' if axis.integer else ''}"
        lines.append(f"| `{axis.field}` | {what} |")
    if sweep.overrides:
        lines += ["", "Fixed: " + ", ".join(f"`{k}` = {v}" for k, v in sweep.overrides.items())]
    lines += ["", "## Contrast (Michelson, percentiles 5 / 25 / 50 / 75 / 95)", "", "| pair | p5 | p25 | p50 | p75 | p95 |",
              "|---|---|---|---|---|---|"]
    for key in ("seam_plate_michelson", "plate_plate_michelson", "plate_table_michelson"):
        values = np.array([r["contrast"].get(key) for r in records if r["contrast"].get(key) is not None], float)
        if len(values):
            q = np.percentile(values, [5, 25, 50, 75, 95])
            lines.append(f"| {key.removesuffix('_michelson')} | " + " | ".join(f"{v:.3f}" for v in q) + " |")
    seam_free = sum(r["seam"] is None for r in records)
    if seam_free:
        lines += ["", f"{seam_free} seam-free images (a single plate or the blank table): no annotation, no gap."]
    widths = np.array([np.median(r["seam"]["gap_width_px"]) for r in records if r["seam"] is not None], float)
    if len(widths):
        q = np.percentile(widths, [5, 50, 95])
        lines += ["", f"Gap width (median along each seam, px): p5 {q[0]:.2f}, p50 {q[1]:.2f}, p95 {q[2]:.2f}."]
    return "\n".join(lines) + "\n"


def _worker_init() -> None:
    from bogie_sim.gl import use_offscreen_gl

    use_offscreen_gl()


def build_dataset(sweep, base, out: str | Path, sweep_path: str = "SWEEP.toml", split_seed: int = 0,
                  limit: int | None = None, progress=None, workers: int = 1, sets: dict | None = None) -> dict:
    """Render every item not yet finished in ``out``, then write the index files and the card.

    ``sets``: the ``--set`` changes already applied to ``base``, for the card's command line. An
    item already finished from another configuration raises :class:`DatasetMismatchError`.

    Returns ``{"rendered": n, "skipped": m, "total": k, "counts": {...}}``.
    """
    out = output_dir(out, "--out")
    items = dataset_items(sweep, base, split_seed, limit)
    todo = [item for item in items if not (out / "items" / f"{item.item_id}.json").exists()]
    waiting = {item.item_id for item in todo}
    done = _finished_records(out, [item for item in items if item.item_id not in waiting])
    skipped = len(items) - len(todo)

    def commit(item, record):
        # The record last: an item is finished exactly when its record is on disk.
        write_json_atomic(out / "items" / f"{item.item_id}.json", record)
        if progress is not None:
            progress(item)

    if workers <= 1 or len(todo) <= 1:
        for item in todo:
            commit(item, render_item(item, out))
    else:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"),
                                 initializer=_worker_init) as pool:
            futures = {pool.submit(render_item, item, out): item for item in todo}
            for future in as_completed(futures):
                commit(futures[future], future.result())
    rendered = len(todo)
    # The finished ones as read above; the new ones as written (the JSON on disk, not the dict).
    records = [done[item.item_id] if item.item_id in done
               else json.loads((out / "items" / f"{item.item_id}.json").read_text()) for item in items]
    write_json_atomic(out / "annotations.json", _coco(records, sweep.name), indent=None)
    for name, _ in SPLITS:
        write_text_atomic(out / f"{name}.txt", "".join(f"{r['id']}\n" for r in records if r["split"] == name))
    write_text_atomic(out / "README.md", _card(records, sweep, sweep_path, split_seed, limit, sets))
    counts = {name: sum(r["split"] == name for r in records) for name, _ in SPLITS}
    return {"rendered": rendered, "skipped": skipped, "total": len(records), "counts": counts}
