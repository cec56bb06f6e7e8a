"""``python -m bogie_sim.bench.detector_time (IMAGE... | --data DIR) [--method M] [--repeats N]``: detector time per frame.

The figure issue 10 sets (at most 100 ms median, 250 ms worst, per 1280x960
frame on one core): ``pipeline.detect`` alone, timed by ``perf_counter``
around it after one warm-up detection, the best of ``repeats`` per image,
then the median and the worst over the images of each size. Images are timed
as photographs (no camera); ``--data DIR`` times every item of a data set
(``bogie-sim dataset``) with its camera and seam plane, as ``bogie-sim
dataset-score`` detects them. OpenCV is set to one thread here; run it as
``OMP_NUM_THREADS=1 taskset -c 0 python -m ...`` so that nothing else runs
beside it either.
"""

from __future__ import annotations

import argparse
import glob
import json
import time
from pathlib import Path

import cv2
import numpy as np

__all__ = ["time_images", "data_set_views", "summarise", "main"]


def time_images(images: list[np.ndarray], method: str = "robust", repeats: int = 1, planes: list | None = None) -> list[float]:
    """Milliseconds of ``pipeline.detect`` on each RGB image, the best of ``repeats`` (after one warm-up).

    ``planes``: each image's :class:`pipeline.plane.SeamPlane` (its camera and seam plane), or None.
    """
    import pipeline

    planes = planes if planes is not None else [None] * len(images)
    if images:
        pipeline.detect(images[0], method=method, plane=planes[0])
    times = []
    for rgb, plane in zip(images, planes):
        best = np.inf
        for _ in range(max(1, int(repeats))):
            start = time.perf_counter()
            pipeline.detect(rgb, method=method, plane=plane)
            best = min(best, 1000.0 * (time.perf_counter() - start))
        times.append(float(best))
    return times


def data_set_views(data: Path) -> tuple[list[np.ndarray], list]:
    """Every item of a data set (``DIR/items/*.json``, in name order): its RGB image and its seam plane.

    Raises ``ValueError`` naming the folder where it holds no items.
    """
    from pipeline.plane import SeamPlane

    from ..learned.score import item_view

    files = sorted((data / "items").glob("*.json"))
    if not files:
        raise ValueError(f"{data}: no items/*.json (a data set made by `bogie-sim dataset` was expected)")
    images, planes = [], []
    for path in files:
        rgb, camera, plane_z_m = item_view(data, json.loads(path.read_text()))
        images.append(rgb)
        planes.append(SeamPlane(camera, plane_z_m))
    return images, planes


def summarise(sizes: list[tuple[int, int]], times_ms: list[float]) -> dict[str, dict]:
    """Per image size ``"WxH"``: the count, median and worst milliseconds, largest size first."""
    out = {}
    for size in sorted(set(sizes), key=lambda s: (-s[0] * s[1], s)):
        ms = [t for s, t in zip(sizes, times_ms) if s == size]
        out[f"{size[0]}x{size[1]}"] = {"images": len(ms), "median_ms": float(np.median(ms)), "max_ms": float(max(ms))}
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bogie_sim.bench.detector_time", description=__doc__.split("\n")[0])
    parser.add_argument("images", nargs="*", help="image files or quoted globs (timed without a camera)")
    parser.add_argument("--data", type=Path, help="a data set's folder: its items timed with their cameras")
    parser.add_argument("--method", default="robust")
    parser.add_argument("--repeats", type=int, default=1, help="detections per image, the best kept")
    args = parser.parse_args(argv)
    if bool(args.images) == (args.data is not None):
        parser.exit(2, "error: give image files or --data DIR (one of the two)\n")
    cv2.setNumThreads(1)
    planes = None
    if args.data is not None:
        try:
            images, planes = data_set_views(args.data)
        except (OSError, ValueError, KeyError) as error:
            parser.exit(2, f"error: {error}\n")
    else:
        paths = sorted({p for pattern in args.images for p in (glob.glob(pattern) or [pattern])})
        images = []
        for path in paths:
            bgr = cv2.imread(path, cv2.IMREAD_COLOR)
            if bgr is None:
                parser.exit(2, f"error: {path}: not a readable image\n")
            images.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
    times = time_images(images, args.method, args.repeats, planes)
    for size, row in summarise([(im.shape[1], im.shape[0]) for im in images], times).items():
        print(f"{args.method} {size}: {row['images']} images, median {row['median_ms']:.0f} ms, "
              f"worst {row['max_ms']:.0f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
