"""The small fixed set the shipped weights are tested on (``tests/data/learned``).

``python -m bogie_sim.learned.fixed_set DATA OUT ID ...`` writes each item of
a data set reduced to 320x240 (area averaging, as a 640x480 render's
neighbour would be rendered) with its centre line in that image's pixels,
plus one frame without a seam (a 320x240 window of a test image holding no
gap pixel), and measures what the shipped weights give on them, which the
test then holds them to.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import cv2
import numpy as np

from bogie_sim.files import write_json_atomic, write_png_atomic

__all__ = ["write_fixed_set"]

SIZE = (320, 240)


def _no_seam_window(rgb: np.ndarray, parts: np.ndarray):
    """The first 320x240 window (stride 40 px) without a gap pixel and mostly plate."""
    h, w = parts.shape
    for y in range(0, h - SIZE[1] + 1, 40):
        for x in range(0, w - SIZE[0] + 1, 40):
            window = parts[y:y + SIZE[1], x:x + SIZE[0]]
            if not (window == 4).any() and np.isin(window, (2, 3)).mean() > 0.6:
                return rgb[y:y + SIZE[1], x:x + SIZE[0]]
    return None


def write_fixed_set(data: Path, ids: list[str], out: Path, margin_px: float = 0.3) -> dict:
    import pipeline

    entries, errors, found = {}, [], 0
    negative = None
    for item in ids:
        record = json.loads((data / "items" / f"{item}.json").read_text())
        rgb = cv2.cvtColor(cv2.imread(str(data / record["file_name"])), cv2.COLOR_BGR2RGB)
        scale = SIZE[0] / rgb.shape[1]
        small = cv2.resize(rgb, SIZE, interpolation=cv2.INTER_AREA)
        name = f"{item}.png"
        write_png_atomic(out / name, small)
        if record["seam"] is None:  # a seam-free item (a single plate, the blank table): a negative as it is
            entries[name] = {"seam": False, "lighting": record["point"].get("lighting.preset")}
            continue
        polyline = (np.asarray(record["seam"]["polyline"]) + 0.5) * scale - 0.5
        entries[name] = {"seam": True, "polyline_px": polyline.round(3).tolist(), "in_view": record["seam"]["in_view"],
                         "lighting": record["point"]["lighting.preset"], "joint": record["seam"]["joint_type"]}
        detection = pipeline.detect(small, method="learned")
        if detection.found:
            found += 1
            errors.append(pipeline.evaluate_seam(detection.seams[0].points_px,
                                                 polyline[np.asarray(record["seam"]["in_view"])])["cte_rmse_px"])
        if negative is None:
            parts = cv2.imread(str(data / record["parts_mask"]), cv2.IMREAD_GRAYSCALE)
            window = _no_seam_window(rgb, parts)
            if window is not None:
                negative = f"{item}_no_seam.png"
                write_png_atomic(out / negative, window)
                entries[negative] = {"seam": False}
    truth = {"source": f"items {', '.join(ids)} of the test split of {data}, reduced to 320x240",
             "stated_found": found, "stated_median_cte_rmse_px": float(np.median(errors)) if errors else None,
             "margin_px": margin_px, "images": entries}
    write_json_atomic(out / "truth.json", truth)
    return truth


if __name__ == "__main__":
    result = write_fixed_set(Path(sys.argv[1]), sys.argv[3:], Path(sys.argv[2]))
    print({k: v for k, v in result.items() if k != "images"})
