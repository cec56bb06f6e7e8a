"""Stage images of a detection written as PNGs."""

from __future__ import annotations

import re

from pathlib import Path

import cv2
import numpy as np

from .io import write_image
from .types import Detection

__all__ = ["save_debug", "STAGE_ORDER"]

#: File order of the stage images: ``NN_name.png``.
STAGE_ORDER = ("input", "grey", "median", "sobel", "binary", "hough", "mask", "seam_sobel", "seam_binary",
               "skeleton", "fit")


def save_debug(detection: Detection, rgb: np.ndarray, out_dir: str | Path, write=None) -> list[Path]:
    """Write the input and every stage image of ``detection`` to ``out_dir``.

    Parameters
    ----------
    detection : Detection
        From ``detect(..., keep_stages=True)``; without stages only the input
        and a fit overlay (drawn here) are written.
    rgb : ndarray, shape (H, W, 3), uint8
        The input image.
    out_dir : str or Path
        Created when missing.
    write : callable, optional
        ``write(path, image)`` writes one image (an RGB or grey uint8 array)
        as the PNG :func:`pipeline.io.write_image` writes; default that function.

    Returns
    -------
    list of Path
        Files written, in stage order.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    # A method may number its own stages ("01_grey"); the file number here
    # gives the order, so a method's own prefix is dropped, not doubled.
    images = {"input": np.asarray(rgb), **{re.sub(r"^\d+_", "", k): v for k, v in detection.stages.items()}}
    if "fit" not in images:
        overlay = np.array(rgb, copy=True)
        for seam in detection.seams:
            pts = np.rint(seam.points_px * 4).astype(np.int32).reshape(-1, 1, 2)
            cv2.polylines(overlay, [pts], False, (255, 40, 40), 2, cv2.LINE_AA, shift=2)
        images["fit"] = overlay
    if detection.stages and all(re.match(r"^\d+_", k) for k in detection.stages):
        # The method's own numbering is its order.
        names = ["input"] + [re.sub(r"^\d+_", "", k) for k in sorted(detection.stages)]
        names += [n for n in images if n not in names]
    else:
        names = [n for n in STAGE_ORDER if n in images] + [n for n in images if n not in STAGE_ORDER]
    written = []
    for k, name in enumerate(names):
        path = out_dir / f"{k:02d}_{name}.png"
        (write or write_image)(path, images[name])
        written.append(path)
    return written
