"""Score a detector on rendered scenes and on photo-like versions of them (issue 10's conditions).

``python -m pipeline.conditions RENDER_DIR ... [--method robust] [--json OUT]``

Each ``RENDER_DIR`` is what ``bogie-sim render`` writes (``image.png``,
``labels.png``, ``truth.json``); a folder whose name starts with ``free``
holds no seam and scores only when nothing is found. Besides the render
itself, each scene is tried as:

- ``+core0.4``, ``+core2.5``: the core's pixels scaled by 0.4 or 2.5 (plates
  of different finish, 2.5x apart), the gain blended over the rendered edge
  blur so that a mixed pixel gets a mixed gain;
- ``+photo``: a colour cast, 0.6x exposure, 1 px blur, photon-transfer
  noise (variance 0.4 DN per DN of signal plus 2.5 DN read noise) and JPEG
  quality 80;
- ``+photo_dim_darkcore``: the same, darker (0.35x), the core at 0.35x, a
  blue cast, 1.5 px blur, JPEG 70;
- ``+4000``: upscaled to 4000x3000, 2.5 px blur, noise, JPEG;
- ``+640``: area-reduced to half size.

A seam scores when the detected seam covers at least 90 % of the truth seam in
view and its largest cross-track error is within 0.5 mm (from the footprint
of ``truth.json``'s points: their spacing in px against their spacing in mm).
This module reads files only; it never imports the simulator.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import cv2
import numpy as np

__all__ = ["unequal_plates", "photo_like", "variants", "score_scene"]


def unequal_plates(rgb: np.ndarray, labels: np.ndarray, core_gain: float, platband_gain: float = 1.0,
                   blur_px: float = 1.2) -> np.ndarray:
    """Scale the core's (label 2) and platband's (label 3) pixels, the gain blended over ``blur_px``."""
    gain = np.ones(labels.shape, np.float32)
    gain[labels == 2] = core_gain
    gain[labels == 3] = platband_gain
    gain = cv2.GaussianBlur(gain, (0, 0), blur_px)
    return np.clip(rgb * gain[..., None], 0, 255).astype(np.uint8)


def photo_like(rgb: np.ndarray, rng: np.random.Generator, cast=(1.1, 1.0, 0.8), exposure=0.6, read_dn=2.5,
               dn_per_signal=0.4, blur_px=1.0, jpeg_quality=80) -> np.ndarray:
    """A shop camera's photograph of ``rgb``: cast, exposure, blur, photon-transfer noise, JPEG."""
    x = rgb.astype(np.float32) * np.asarray(cast, np.float32) * exposure
    if blur_px > 0:
        x = cv2.GaussianBlur(x, (0, 0), blur_px)
    x = x + rng.normal(0.0, 1.0, x.shape).astype(np.float32) * np.sqrt(
        dn_per_signal * np.clip(x, 0, None) + read_dn ** 2)
    x = np.clip(np.rint(x), 0, 255).astype(np.uint8)
    ok, buf = cv2.imencode(".jpg", x[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)])
    return cv2.imdecode(buf, cv2.IMREAD_COLOR)[..., ::-1].copy()


def variants(rgb: np.ndarray, labels: np.ndarray, seed: int = 0):
    """``(suffix, image, scale)`` for the render and each variant (``scale``: its size over the render's)."""
    rng = np.random.default_rng(seed)
    yield "", rgb, 1.0
    yield "+core0.4", unequal_plates(rgb, labels, 0.4), 1.0
    yield "+core2.5", unequal_plates(rgb, labels, 2.5), 1.0
    yield "+photo", photo_like(rgb, rng), 1.0
    yield "+photo_dim_darkcore", photo_like(unequal_plates(rgb, labels, 0.35), rng, cast=(0.8, 1.0, 1.2),
                                            exposure=0.35, read_dn=3.0, blur_px=1.5, jpeg_quality=70), 1.0
    h, w = rgb.shape[:2]
    big = cv2.resize(rgb, (4000, 3000), interpolation=cv2.INTER_CUBIC)
    yield "+4000", photo_like(big, rng, blur_px=2.5, read_dn=3.0), 4000.0 / w
    yield "+640", cv2.resize(rgb, (w // 2, h // 2), interpolation=cv2.INTER_AREA), 0.5


def _px_per_mm(seam: dict) -> float:
    px = np.asarray(seam["points_px"], float)
    mm = np.asarray(seam["points_mm"], float)[:, :2]
    return float(np.linalg.norm(np.diff(px, axis=0), axis=1).sum() / max(np.linalg.norm(np.diff(mm, axis=0), axis=1).sum(), 1e-9))


def score_scene(detection, truth: dict | None, scale: float) -> dict:
    """Whether one detection is right: no seam on a seam-free scene, else the seam within 0.5 mm over 90 %."""
    from .evaluate import evaluate_seam

    if truth is None:
        return {"ok": not detection.found, "found": detection.found,
                "confidence": [s.confidence for s in detection.seams]}
    if not detection.found:
        return {"ok": False, "found": False, "reason": detection.reason}
    seam = truth["seams"][0]
    t = np.asarray(seam["points_px"], float) * scale
    w, h = detection.image_size
    t = t[(t[:, 0] >= 0) & (t[:, 0] <= w - 1) & (t[:, 1] >= 0) & (t[:, 1] <= h - 1)]
    px_per_mm = _px_per_mm(seam) * scale
    found = detection.seams[0]
    e = evaluate_seam(found.points_px, t)
    cte_mm = e["cte_max_px"] / px_per_mm
    return {"ok": bool(e["coverage"] >= 0.9 and cte_mm <= 0.5), "found": True, "cte_max_mm": cte_mm,
            "cte_rmse_mm": e["cte_rmse_px"] / px_per_mm, "coverage": e["coverage"],
            "confidence": found.confidence, "truncated": list(found.truncated or (False, False))}


def main(argv=None) -> int:
    import pipeline

    parser = argparse.ArgumentParser(prog="python -m pipeline.conditions", description=__doc__.splitlines()[0])
    parser.add_argument("renders", nargs="+", type=Path)
    parser.add_argument("--method", default="robust")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args(argv)
    rows = []
    for folder in args.renders:
        rgb = pipeline.read_image(folder / "image.png")
        labels = cv2.imread(str(folder / "labels.png"), cv2.IMREAD_UNCHANGED)
        truth = None if folder.name.startswith("free") else json.loads((folder / "truth.json").read_text())
        for suffix, image, scale in variants(rgb, labels):
            pipeline.detect(image[:64, :64], method=args.method)  # compile / warm caches outside the timing
            tic = time.process_time()
            detection = pipeline.detect(image, method=args.method)
            row = {"scene": folder.name + suffix, "cpu_ms": (time.process_time() - tic) * 1e3,
                   **score_scene(detection, truth, scale)}
            rows.append(row)
            shown = " ".join(f"{k} {v:.2f}" if isinstance(v, float) else f"{k} {v}" for k, v in row.items()
                             if k not in ("scene", "ok"))
            print(f"{'ok ' if row['ok'] else 'BAD'} {row['scene']:36s} {shown}", flush=True)
    print(f"{sum(r['ok'] for r in rows)}/{len(rows)} right")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
