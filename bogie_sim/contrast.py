"""How hard the seam is to see: plate-vs-table and seam-vs-plate contrast of a frame.

Measured on the grey image of the paper's eq. 1, ``I = 0.3 R + 0.6 G + 0.1 B``,
of ``frame.rgb`` (what the detector sees, sensor effects included), using the
frame's exact labels. Only pixels near the boundary being judged count, since
that is what the detector compares (its virtual lines either side of a Hough
line, eqs. 4-6) and lighting fall-off across the image would otherwise mix in:

- plate vs table: plate pixels and table pixels within :data:`BAND_MM` of
  the other region (converted to pixels with the frame's camera at the image
  centre, so the measure does not change with resolution);
- seam vs plate: pixels mostly inside the gap (coverage >= 0.5) and plate
  pixels within :data:`BAND_MM` of the gap.

Pixels within :data:`EDGE_PX` of another label are left out of every region:
they blend both sides (anti-aliasing, blur).

Definitions (``a``, ``b``: mean grey of the two regions; ``s_a``, ``s_b``:
their standard deviations):

- Michelson: ``|a - b| / (a + b)``;
- RMS contrast: ``sqrt(((s_a^2 + s_b^2) / 2 + (a - b)^2 / 4)) / ((a + b) / 2)``,
  the standard deviation over mean of the two regions pooled with equal
  weight (texture and step together);
- separability: ``|a - b| / sqrt((s_a^2 + s_b^2) / 2)``, the step relative to
  the texture: below ~1 a boundary is hidden in the texture.
"""

from __future__ import annotations

import cv2
import numpy as np

from bogie_sim.scene import LABELS

__all__ = ["grey", "measure_contrast", "BAND_MM", "EDGE_PX"]

# Width of the band either side of a boundary that is compared: wider than a
# plate's shadow, narrow enough that lighting fall-off does not enter.
BAND_MM = 20.0
# Used when a frame has no camera model.
BAND_PX = 12
# Pixels this close to another label are mixed and left out.
EDGE_PX = 2


def grey(rgb: np.ndarray) -> np.ndarray:
    """The paper's grey image (eq. 1): ``0.3 R + 0.6 G + 0.1 B``, float64 in [0, 255], shape (H, W)."""
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"expected an RGB image of shape (H, W, 3), got shape {rgb.shape}")
    rgb = rgb.astype(np.float64)
    return 0.3 * rgb[..., 0] + 0.6 * rgb[..., 1] + 0.1 * rgb[..., 2]


def _distance_to(mask: np.ndarray) -> np.ndarray:
    """Distance in pixels from every pixel to the nearest pixel of ``mask``."""
    if not mask.any():
        return np.full(mask.shape, np.inf)
    return cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, 3)


def _pair(values: np.ndarray, a: np.ndarray, b: np.ndarray, prefix: str) -> dict:
    out: dict = {f"{prefix}_pixels": [int(a.sum()), int(b.sum())]}
    if not a.any() or not b.any():
        return out | {f"{prefix}_{k}": None for k in ("mean_grey", "michelson", "rms", "separability")}
    mean_a, mean_b = float(values[a].mean()), float(values[b].mean())
    var_a, var_b = float(values[a].var()), float(values[b].var())
    step = abs(mean_a - mean_b)
    pooled = np.sqrt(0.5 * (var_a + var_b))
    middle = 0.5 * (mean_a + mean_b)
    return out | {
        f"{prefix}_mean_grey": [mean_a, mean_b],
        f"{prefix}_michelson": step / (mean_a + mean_b) if mean_a + mean_b > 0 else None,
        f"{prefix}_rms": float(np.sqrt(pooled**2 + 0.25 * step**2) / middle) if middle > 0 else None,
        f"{prefix}_separability": float(step / pooled) if pooled > 0 else None,
    }


def measure_contrast(frame) -> dict:
    """Plate-vs-table and seam-vs-plate contrast of a frame (for ``truth.json`` ``"contrast"``).

    Parameters
    ----------
    frame : bogie_sim.render.Frame
        ``rgb`` (uint8, H x W x 3), ``labels`` and, when present,
        ``gap_coverage``.

    Returns
    -------
    dict
        JSON-ready: ``grey`` (the formula), ``band_px``, ``plate_table_michelson``, ``plate_table_rms``,
        ``plate_table_separability``, ``plate_table_mean_grey`` ([plate,
        table]), ``plate_table_pixels``, and the same with prefix
        ``seam_plate`` ([seam, plate]); a value is ``None`` when a region is
        not in the image.
    """
    labels = np.asarray(frame.labels)
    values = grey(np.asarray(frame.rgb))
    if labels.shape != values.shape:
        raise ValueError(f"labels {labels.shape} and rgb {values.shape[:2]} must have the same size")
    plate = np.isin(labels, (LABELS["core"], LABELS["platband"]))
    table = labels == LABELS["table"]
    gap = labels == LABELS["gap"]
    coverage = getattr(frame, "gap_coverage", None)
    seam = gap & (coverage >= 0.5) if coverage is not None and (gap & (coverage >= 0.5)).any() else gap

    # "Clean" pixels: no other label within EDGE_PX.
    kernel = np.ones((2 * EDGE_PX + 1, 2 * EDGE_PX + 1), np.uint8)
    eroded = {}
    for name, mask in (("plate", plate), ("table", table)):
        eroded[name] = cv2.erode(mask.astype(np.uint8), kernel, borderValue=1).astype(bool)
    near_table, near_plate, near_gap = _distance_to(table), _distance_to(plate), _distance_to(gap)

    band = BAND_PX
    camera = getattr(frame, "camera", None)
    if camera is not None:
        footprint = camera.footprint_m(0.0)
        if np.isfinite(footprint) and footprint > 0:
            band = max(3, int(round(BAND_MM * 1e-3 / footprint)))
    plate_edge = eroded["plate"] & (near_table <= band + EDGE_PX)
    table_edge = eroded["table"] & (near_plate <= band + EDGE_PX)
    plate_by_seam = eroded["plate"] & (near_gap <= band + EDGE_PX)
    result = {"grey": "0.3 R + 0.6 G + 0.1 B", "band_px": band}
    result |= _pair(values, plate_edge, table_edge, "plate_table")
    result |= _pair(values, seam, plate_by_seam, "seam_plate")
    return result
