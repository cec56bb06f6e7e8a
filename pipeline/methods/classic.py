"""Two classic threshold baselines from the paper's related work: ``otsu`` and ``roi_threshold``.

Both segment the dark pixels with one global threshold, keep the largest
*elongated* dark component, and fit a seam through its skeleton:

1. grey (eq. 1), a ``median_size`` median;
2. the threshold: Otsu's on the whole image (``otsu``), or
   ``mean - k std`` of a region of interest at the image centre, where the
   joint is expected (``roi_threshold``);
3. dark pixels (below the threshold), opened a little to cut thin bridges;
4. the largest connected component whose skeleton is long (at least
   ``min_seam_fraction`` of the diagonal) and thin (its area over its
   skeleton length at most ``max_width_fraction`` of that length);
5. the longest path of its skeleton, a polynomial through it (the paper's
   stage 7 fit), gap width from the component's distance transform.

They are baselines: no shadow or texture reasoning, so an outer edge's
shadow or a dark rust patch is taken for the seam as readily as the gap.
Their thresholds are chosen on the development scenes (``experiments/dev/``:
``python -m bogie_sim.trials.devset --method otsu --method roi_threshold
--out DIR --record``), never the tests.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import cv2
import numpy as np

from ..stages.fit import fit_seam
from ..stages.grey import to_grey
from ..stages.median import median_filter
from ..stages.skeleton import skeleton_chains
from ..types import Detection, Seam, start_first
from . import MethodParams, register_method

__all__ = ["OtsuParams", "RoiThresholdParams", "detect_otsu", "detect_roi_threshold"]


@dataclass
class OtsuParams(MethodParams):
    """Parameters of the ``otsu`` baseline.

    Attributes
    ----------
    grey_weights : (float, float, float)
        R, G, B weights of the grey image (paper eq. 1).
    median_size : int
        Side of the square median window (1: none). Pixels, so not chosen
        on the development scenes, all 1280x960 (9 there erases the 3-6 px
        gap of a 640x480 view); ``min_seam_fraction`` and
        ``max_width_fraction`` are (``experiments/dev/chosen.json``).
    opening_size : int
        Side of the square opening of the dark mask (1: none).
    min_seam_fraction : float
        Shortest skeleton accepted, fraction of the image diagonal.
    max_width_fraction : float
        Largest mean width (area over skeleton length) of the component,
        as a fraction of its skeleton length: above it the blob is not
        elongated.
    max_components : int
        Most components thinned (largest first, after a cheap outline test).
    fit_degree : int or None
        Polynomial degree; None chooses by BIC (:func:`pipeline.stages.fit.fit_seam`).
    fit_max_degree : int
    output_step_px : float
        Spacing of the output points along the seam.
    """

    grey_weights: tuple[float, float, float] = (0.3, 0.6, 0.1)
    median_size: int = 5
    opening_size: int = 3
    min_seam_fraction: float = 0.15
    max_width_fraction: float = 0.1
    max_components: int = 5
    fit_degree: int | None = None
    fit_max_degree: int = 5
    output_step_px: float = 1.0

    def __post_init__(self):
        self._require([
            (len(tuple(self.grey_weights)) == 3, "grey_weights must be 3 numbers (R, G, B)"),
            (int(self.median_size) == self.median_size and self.median_size >= 1, "median_size must be an integer >= 1"),
            (int(self.opening_size) == self.opening_size and self.opening_size >= 1, "opening_size must be an integer >= 1"),
            (0.0 < self.min_seam_fraction < 1.0, "min_seam_fraction must be in (0, 1)"),
            (self.max_width_fraction > 0, "max_width_fraction must be > 0"),
            (self.fit_degree is None or (int(self.fit_degree) == self.fit_degree and self.fit_degree >= 1),
             "fit_degree must be None or an integer >= 1"),
            (self.fit_max_degree >= 1, "fit_max_degree must be >= 1"),
            (self.output_step_px > 0, "output_step_px must be > 0"),
        ])
        self.grey_weights = tuple(float(x) for x in self.grey_weights)


@dataclass
class RoiThresholdParams(OtsuParams):
    """Parameters of the ``roi_threshold`` baseline: those of ``otsu`` and the region of interest.

    Attributes
    ----------
    roi_fraction : float
        Side of the central region of interest, as a fraction of each image side.
    k : float
        Threshold ``mean - k * std`` of the grey levels in the region.

    Both chosen on the development scenes, with ``otsu``'s choice for the
    parameters it shares (``experiments/dev/chosen.json``).
    """

    roi_fraction: float = 0.5
    k: float = 1.5

    def __post_init__(self):
        super().__post_init__()
        self._require([(0.0 < self.roi_fraction <= 1.0, f"roi_fraction must be in (0, 1], got {self.roi_fraction!r}")])


def _detect_dark(rgb: np.ndarray, p: OtsuParams, method: str, threshold_of, keep_stages: bool) -> Detection:
    """Shared steps 1 and 3-5; ``threshold_of(smoothed) -> (threshold, diagnostics)`` is step 2."""
    times: dict[str, float] = {}
    start = time.perf_counter()

    def lap(name):
        nonlocal start
        now = time.perf_counter()
        times[name] = (now - start) * 1000.0
        start = now

    h, w = rgb.shape[:2]
    diagonal = float(np.hypot(h, w))
    stages: dict[str, np.ndarray] = {}
    diag: dict = {"params": p.to_dict()}

    def finish(found, seams, reason):
        times["total"] = sum(times.values())
        return Detection(found=found, method=method, image_size=(w, h), seams=seams, timings_ms=times,
                         stages=stages, diagnostics=diag, reason=reason)

    grey = to_grey(rgb, p.grey_weights)
    lap("grey")
    smoothed = median_filter(grey, p.median_size) if p.median_size > 1 else grey
    lap("median")
    threshold, info = threshold_of(smoothed)
    dark = (smoothed < threshold).astype(np.uint8) * 255
    if p.opening_size > 1:
        dark = cv2.morphologyEx(dark, cv2.MORPH_OPEN, np.ones((p.opening_size, p.opening_size), np.uint8))
    lap("threshold")
    diag.update(threshold=float(threshold), dark_fraction=float(np.mean(dark > 0)), **info)
    if keep_stages:
        stages["01_grey"] = grey
        stages["02_median"] = smoothed
        stages["03_dark"] = dark

    count, labels, stats, _ = cv2.connectedComponentsWithStats(dark, connectivity=8)
    min_len = p.min_seam_fraction * diagonal
    order = np.argsort(stats[1:, cv2.CC_STAT_AREA])[::-1] + 1
    chosen, chain, rejected, tried = None, None, [], 0
    for k in order:
        x, y, bw, bh, area = stats[k]
        if np.hypot(bw, bh) < min_len:
            # Components are in decreasing area: a smaller one may still be longer, so go on.
            continue
        mask = (labels[y:y + bh, x:x + bw] == k).astype(np.uint8)
        # Half the outline bounds the skeleton's length: reject round blobs before thinning them.
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        half_outline = 0.5 * max(cv2.arcLength(c, True) for c in contours)
        if half_outline < min_len or area / half_outline > p.max_width_fraction * half_outline:
            rejected.append({"area": int(area), "reason": f"not elongated (outline {2 * half_outline:.0f} px "
                                                          f"for {area} px of area)"})
            continue
        tried += 1
        if tried > p.max_components:
            break
        _, chains = skeleton_chains(mask, min_len, min_len, max_paths=1)
        length = float(len(chains[0])) if chains else 0.0
        mean_width = area / max(length, 1.0)
        if length < min_len:
            rejected.append({"area": int(area), "skeleton_px": length, "reason": f"skeleton {length:.0f} px < {min_len:.0f} px"})
            continue
        if mean_width > p.max_width_fraction * length:
            rejected.append({"area": int(area), "skeleton_px": length, "mean_width_px": mean_width,
                             "reason": f"not elongated: mean width {mean_width:.0f} px > "
                                       f"{p.max_width_fraction:.0%} of its length {length:.0f} px"})
            continue
        chosen, chain = k, chains[0] + np.array([x, y], np.float64)
        diag["component"] = {"area": int(area), "skeleton_px": length, "mean_width_px": mean_width}
        break
    diag["rejected"] = rejected[:10]
    lap("component")
    if chosen is None:
        return finish(False, [], "no elongated dark component: " + (rejected[0]["reason"] if rejected else
                                                                     "no dark component long enough"))

    fit = fit_seam(chain, p.fit_degree, p.fit_max_degree)
    points = start_first(fit.sample(p.output_step_px))
    # Gap width: twice the distance to the component's border on the fitted line.
    component = (labels == chosen).astype(np.uint8)
    distance = cv2.distanceTransform(component, cv2.DIST_L2, 5)
    ui = np.clip(np.rint(points[:, 0]).astype(int), 0, w - 1)
    vi = np.clip(np.rint(points[:, 1]).astype(int), 0, h - 1)
    width = 2.0 * distance[vi, ui]
    lap("fit")
    seam = Seam(points, width, {"degree": fit.degree, "fit_rms_px": fit.residual_rms_px, "kind": fit.kind,
                                "skeleton_px": len(chain)})
    if keep_stages:
        stages["04_component"] = component * 255
        overlay = rgb.copy()
        cv2.polylines(overlay, [np.rint(points * 4).astype(np.int32).reshape(-1, 1, 2)], False, (255, 40, 40), 1,
                      cv2.LINE_AA, shift=2)
        stages["05_fit"] = overlay
    return finish(True, [seam], "")


@register_method("otsu", OtsuParams, "baseline: median, global Otsu threshold, largest elongated dark component")
def detect_otsu(rgb: np.ndarray, params: OtsuParams | None = None, keep_stages: bool = False) -> Detection:
    """Seam as the largest elongated component darker than the image's Otsu threshold.

    Parameters
    ----------
    rgb : ndarray, shape (H, W, 3), uint8
    params : OtsuParams, optional
    keep_stages : bool

    Returns
    -------
    Detection
    """
    p = params or OtsuParams()

    def otsu(smoothed):
        threshold, _ = cv2.threshold(smoothed, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
        return float(threshold), {}

    return _detect_dark(rgb, p, "otsu", otsu, keep_stages)


@register_method("roi_threshold", RoiThresholdParams,
                 "baseline: threshold mean - k std of a central region, largest elongated dark component")
def detect_roi_threshold(rgb: np.ndarray, params: RoiThresholdParams | None = None,
                         keep_stages: bool = False) -> Detection:
    """Seam as the largest elongated component darker than ``mean - k std`` of the central region.

    Parameters
    ----------
    rgb : ndarray, shape (H, W, 3), uint8
    params : RoiThresholdParams, optional
    keep_stages : bool

    Returns
    -------
    Detection
    """
    p = params or RoiThresholdParams()

    def roi(smoothed):
        h, w = smoothed.shape
        rh, rw = max(1, int(round(p.roi_fraction * h))), max(1, int(round(p.roi_fraction * w)))
        y0, x0 = (h - rh) // 2, (w - rw) // 2
        region = smoothed[y0:y0 + rh, x0:x0 + rw].astype(np.float64)
        mean, std = float(region.mean()), float(region.std())
        return mean - p.k * std, {"roi": [x0, y0, rw, rh], "roi_mean": mean, "roi_std": std}

    return _detect_dark(rgb, p, "roi_threshold", roi, keep_stages)
