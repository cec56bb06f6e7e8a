"""``python -m bogie_sim.learned.timing IMAGE [REPEATS]``: the learned detector's time per frame, by stage.

Run it under ``taskset -c 0`` for one core: ONNX Runtime is given one
thread by the detector, OpenCV is set to one here.
"""

from __future__ import annotations

import sys

import cv2
import numpy as np

__all__ = ["time_detector"]


def time_detector(rgb: np.ndarray, method: str = "learned", repeats: int = 5) -> dict:
    """Median milliseconds per stage over ``repeats`` detections (after one warm-up)."""
    import pipeline

    pipeline.detect(rgb, method=method)
    runs = [pipeline.detect(rgb, method=method).timings_ms for _ in range(repeats)]
    return {k: float(np.median([r.get(k, 0.0) for r in runs])) for k in runs[0]}


if __name__ == "__main__":
    cv2.setNumThreads(1)
    image = cv2.cvtColor(cv2.imread(sys.argv[1]), cv2.COLOR_BGR2RGB)
    repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 5
    for method in sys.argv[3].split(",") if len(sys.argv) > 3 else ["learned"]:
        ms = time_detector(image, method, repeats)
        stages = ", ".join(f"{k} {v:.0f}" for k, v in ms.items() if k != "total")
        print(f"{method}: {image.shape[1]}x{image.shape[0]}, median of {repeats}: {ms['total']:.0f} ms ({stages})")
