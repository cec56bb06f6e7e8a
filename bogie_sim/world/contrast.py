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

from bogie_sim.world.scene import LABELS
from pipeline.units import MM

__all__ = ["grey", "measure_contrast", "measure_seam_contrast", "ratios", "BAND_MM", "EDGE_PX"]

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


def _pair(a: np.ndarray, b: np.ndarray, prefix: str) -> dict:
    """The contrast of two regions from their pixels' grey values (1-D each)."""
    out: dict = {f"{prefix}_pixels": [int(len(a)), int(len(b))]}
    if not len(a) or not len(b):
        return out | {f"{prefix}_{k}": None for k in ("mean_grey", "michelson", "rms", "separability")}
    mean_a, mean_b = float(a.mean()), float(b.mean())
    var_a, var_b = float(a.var()), float(b.var())
    step = abs(mean_a - mean_b)
    pooled = np.sqrt(0.5 * (var_a + var_b))
    middle = 0.5 * (mean_a + mean_b)
    return out | {
        f"{prefix}_mean_grey": [mean_a, mean_b],
        f"{prefix}_michelson": step / (mean_a + mean_b) if mean_a + mean_b > 0 else None,
        f"{prefix}_rms": float(np.sqrt(pooled**2 + 0.25 * step**2) / middle) if middle > 0 else None,
        f"{prefix}_separability": float(step / pooled) if pooled > 0 else None,
    }


def _regions(labels: np.ndarray, coverage: np.ndarray | None, band: int) -> dict:
    """The compared regions (module docstring) as flat pixel indices, in row-major order: the labels' alone.

    A pair of region names per measure: ``plate_table``, ``seam_plate``, ``plate_plate``.
    """
    plate = np.isin(labels, (LABELS["core"], LABELS["platband"]))
    table = labels == LABELS["table"]
    gap = labels == LABELS["gap"]
    seam = gap & (coverage >= 0.5) if coverage is not None and (gap & (coverage >= 0.5)).any() else gap

    # "Clean" pixels: no other label within EDGE_PX.
    kernel = np.ones((2 * EDGE_PX + 1, 2 * EDGE_PX + 1), np.uint8)
    eroded = {}
    for name, mask in (("plate", plate), ("table", table)):
        eroded[name] = cv2.erode(mask.astype(np.uint8), kernel, borderValue=1).astype(bool)
    near_table, near_plate, near_gap = _distance_to(table), _distance_to(plate), _distance_to(gap)
    plate_edge = eroded["plate"] & (near_table <= band + EDGE_PX)
    table_edge = eroded["table"] & (near_plate <= band + EDGE_PX)
    plate_by_seam = eroded["plate"] & (near_gap <= band + EDGE_PX)
    # The two plates beside the seam, each on its own (a butt joint of two
    # batches, a lamp nearer one of them).
    core = cv2.erode((labels == LABELS["core"]).astype(np.uint8), kernel, borderValue=1).astype(bool)
    platband = cv2.erode((labels == LABELS["platband"]).astype(np.uint8), kernel, borderValue=1).astype(bool)
    near = near_gap <= band + EDGE_PX
    pairs = {"plate_table": (plate_edge, table_edge), "seam_plate": (seam, plate_by_seam),
             "plate_plate": (core & near, platband & near)}
    return {name: tuple(np.flatnonzero(mask) for mask in masks) for name, masks in pairs.items()}


# The last frame's regions by a digest of its labels and gap coverage: the trials of an
# appearance sweep (other light, finish, noise) share them, and their distance transforms
# cost more than the rest of the measure.
_LAST_REGIONS: list = []


def _kept_regions(labels: np.ndarray, coverage: np.ndarray | None, band: int) -> dict:
    import hashlib

    digest = hashlib.sha256(np.ascontiguousarray(labels).tobytes())
    digest.update(b"-" if coverage is None else np.ascontiguousarray(coverage, dtype=np.float32).tobytes())
    key = (labels.shape, int(band), digest.hexdigest())
    if _LAST_REGIONS and _LAST_REGIONS[0][0] == key:
        return _LAST_REGIONS[0][1]
    _LAST_REGIONS.clear()
    regions = _regions(labels, coverage, band)
    _LAST_REGIONS.append((key, regions))
    return regions


def measure_contrast(frame) -> dict:
    """Plate-vs-table and seam-vs-plate contrast of a frame (for ``truth.json`` ``"contrast"``).

    Parameters
    ----------
    frame : bogie_sim.world.render.Frame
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
    rgb = np.asarray(frame.rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"expected an RGB image of shape (H, W, 3), got shape {rgb.shape}")
    if labels.shape != rgb.shape[:2]:
        raise ValueError(f"labels {labels.shape} and rgb {rgb.shape[:2]} must have the same size")
    coverage = getattr(frame, "gap_coverage", None)

    band = BAND_PX
    camera = getattr(frame, "camera", None)
    if camera is not None:
        footprint = camera.footprint_m(0.0)
        if np.isfinite(footprint) and footprint > 0:
            band = max(3, int(round(BAND_MM * MM / footprint)))
    pixels = rgb.reshape(-1, 3)
    result = {"grey": "0.3 R + 0.6 G + 0.1 B", "band_px": band}
    for name, (a, b) in _kept_regions(labels, coverage, band).items():
        # The grey image (eq. 1) at the regions' pixels only: the same values as grey(rgb) there.
        result |= _pair(grey(pixels[a][None]).ravel(), grey(pixels[b][None]).ravel(), name)
    return result | ratios(result)


def ratios(result: dict) -> dict:
    """The three brightness ratios a photograph and a render can be compared by.

    ``seam_plate_ratio``: seam over the plates beside it (below 1: a dark
    gap); ``plate_plate_ratio``: brighter over darker plate beside the seam
    (1: equal plates; 3: one lit or finished three times brighter);
    ``plate_table_ratio``: plates over table. ``None`` where a region is
    missing (a close-up shows no table).
    """
    def ratio(pair, symmetric=False):
        if not pair or pair[1] is None or pair[0] is None or min(pair) <= 0:
            return None
        a, b = float(pair[0]), float(pair[1])
        return max(a, b) / min(a, b) if symmetric else a / b

    return {
        "seam_plate_ratio": ratio(result.get("seam_plate_mean_grey")),
        "plate_plate_ratio": ratio(result.get("plate_plate_mean_grey"), symmetric=True),
        "plate_table_ratio": ratio(result.get("plate_table_mean_grey")),
    }


# Across a seam marked on a photograph: profiles every PROFILE_STEP_PX along
# it; the seam is the darkest point within SEAM_HALF_PX of the mark, the
# plates the median of each flank from FLANK_START to FLANK_END times the
# seam's half-width estimate (the mark is a person's click, not sub-pixel).
PROFILE_STEP_PX = 2.0
SEAM_HALF_PX = 3.0
FLANK_START = 3.0
FLANK_END = 12.0


def measure_seam_contrast(rgb: np.ndarray, seam_px: np.ndarray, half_width_px: float | None = None) -> dict:
    """Seam-to-plate and plate-to-plate brightness of a photograph along a marked seam.

    Parameters
    ----------
    rgb : ndarray, shape (H, W, 3), uint8
    seam_px : ndarray, shape (N, 2)
        The seam as a polyline ``(u, v)`` in pixels, N >= 2 (clicked or written by the user).
    half_width_px : float, optional
        Half the gap's width in pixels; default ``max(SEAM_HALF_PX, 0.4 %
        of the image diagonal)``, about a 1.5 mm gap in a view 400 mm across.

    Returns
    -------
    dict
        ``seam_plate_mean_grey`` ([seam, plates]), ``plate_plate_mean_grey``
        ([left flank, right flank] seen walking along the polyline),
        ``profiles`` (how many were measured) and :func:`ratios`.
    """
    values = grey(np.asarray(rgb))
    seam_px = np.asarray(seam_px, dtype=float)
    if seam_px.ndim != 2 or seam_px.shape[1] != 2 or len(seam_px) < 2 or not np.isfinite(seam_px).all():
        raise ValueError("the seam must be a polyline of at least 2 finite [u, v] points")
    h, w = values.shape
    half = half_width_px if half_width_px is not None else max(SEAM_HALF_PX, 0.004 * np.hypot(w, h))
    steps = np.linalg.norm(np.diff(seam_px, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(steps)])
    if arc[-1] <= 0:
        raise ValueError("the seam's points are all the same point")
    stations = np.arange(0.0, arc[-1], PROFILE_STEP_PX)
    centre = np.column_stack([np.interp(stations, arc, seam_px[:, 0]), np.interp(stations, arc, seam_px[:, 1])])
    tangent = np.gradient(centre, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-12)
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    offsets = np.arange(-FLANK_END * half, FLANK_END * half + 0.5, 0.5)
    u = centre[:, None, 0] + offsets[None, :] * normal[:, None, 0]
    v = centre[:, None, 1] + offsets[None, :] * normal[:, None, 1]
    inside = ((u >= 0) & (v >= 0) & (u <= w - 1) & (v <= h - 1)).all(axis=1)
    if not inside.any():
        raise ValueError("no stretch of the seam has both its flanks inside the image")
    profiles = cv2.remap(values.astype(np.float32), u[inside].astype(np.float32), v[inside].astype(np.float32),
                         cv2.INTER_LINEAR)
    middle = np.abs(offsets) <= half
    left = (offsets <= -FLANK_START * half)
    right = (offsets >= FLANK_START * half)
    # The seam's grey: the mean of the samples darker than half-way from the
    # profile's darkest point to its plates (the gap's full-width-at-half-depth),
    # as the labelled measure averages the pixels mostly inside the gap.
    centre_part = profiles[:, middle]
    darkest = centre_part.min(axis=1, keepdims=True)
    plates_level = np.median(np.concatenate([profiles[:, left], profiles[:, right]], axis=1), axis=1, keepdims=True)
    inside_gap = centre_part <= darkest + 0.5 * (plates_level - darkest)
    seam = (centre_part * inside_gap).sum(axis=1) / np.maximum(inside_gap.sum(axis=1), 1)
    result = {
        "grey": "0.3 R + 0.6 G + 0.1 B",
        "half_width_px": float(half),
        "profiles": int(inside.sum()),
        "seam_plate_mean_grey": [float(np.median(seam)),
                                 float(np.median(np.concatenate([profiles[:, left], profiles[:, right]], axis=1)))],
        "plate_plate_mean_grey": [float(np.median(profiles[:, left])), float(np.median(profiles[:, right]))],
        "plate_table_mean_grey": None,
    }
    return result | ratios(result)
