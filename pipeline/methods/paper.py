"""The paper's seam detector (docs/conventions.md, 'The method'), stage by stage.

1. grey ``I = 0.3 R + 0.6 G + 0.1 B`` (eq. 1);
2. a true 10x10 median, twice;
3. Sobel, adaptive threshold, dilation then erosion;
4. Hough lines (eq. 2) above ``T1 = beta Hmax`` (eq. 3);
5. side-line test (eqs. 4-6), background outside the boundaries removed;
6. smoothing, Sobel, closing, skeleton of the joint (inside the workpiece
   eroded inwards, so that its outer edges are not taken for the seam);
7. a polynomial through each skeleton chain.

Then, beyond the paper (each step is documented where it is done):

- each chain's dark band is measured (width, contrast) and the fitted curve
  re-centred on it and refitted;
- a candidate must be smooth (fit RMS), dark on both sides along most of its
  length (the gap is darker than *both* plates), long enough, and not far
  weaker than the strongest candidate: an image with no seam gives
  ``found=False`` and a reason, never a made-up line;
- the ends are trimmed to where the band has the seam's contrast, then the
  band is tracked beyond them to where the gap really ends (the eroded
  search region and rust across the gap cut the skeleton short), and one
  polynomial is fitted through the whole;
- the gap width along the seam is measured from the band's area
  (:func:`pipeline.stages.profile.gap_width`).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numba
import numpy as np

from ..timing import StageTimer
from ..stages.background import boundary_polygon, polygon_mask, prune_inconsistent, side_line_test, table_level
from ..stages.edges import adaptive_binary, dilate_erode, odd_at_least, sobel_magnitude
from ..stages.fit import fit_seam
from ..stages.grey import to_grey
from ..stages.hough import hough_lines
from ..stages.median import median_passes
from ..stages.profile import band_contrast, gap_width, noise_level, normal_profiles, normals_of
from ..stages.skeleton import join_chains, seam_binary, skeleton_chains, smooth
from ..types import Detection, Seam, start_first
from . import MethodParams, register_method

__all__ = ["PaperParams", "detect_paper"]


@dataclass
class PaperParams(MethodParams):
    """Parameters of the paper's method; defaults are the paper's where it gives them.

    Lengths named ``*_px`` are pixels; ``*_fraction`` are fractions of the
    image diagonal, so that one set of defaults works from 320x240 to 4K.

    Attributes
    ----------
    grey_weights : (float, float, float)
        Eq. 1 weights of R, G, B (paper: 0.3, 0.6, 0.1).
    median_size : int
        Side of the square median window (paper: 10; even is allowed).
    median_passes : int
        Applications of the median (paper: 2).
    median_implementation : {"fast", "reference"}
        Numba kernel or SciPy (same result).
    edge_block_fraction : float
        Adaptive threshold neighbourhood, fraction of the diagonal.
    edge_offset_k : float
        Adaptive threshold offset, in units of the median edge magnitude.
    edge_max_fraction : float
        ... raised where needed so that at most this fraction of pixels is
        edge (a dim or quantised image has a near-zero median magnitude).
    dilate_erode_size : int
        Square element of the dilation then erosion.
    hough_beta : float
        Eq. 3: lines above ``beta * Hmax`` are candidates.
    hough_theta_step_deg, hough_rho_step_px : float
        Accumulator resolution.
    hough_max_lines : int
        At most this many candidate lines.
    side_offset_px : float
        Distance of the virtual side lines (eqs. 4-5); must clear the blur of
        an edge after the median, about half its window.
    t2 : float
        Eq. 6 threshold on the side difference: on ``d / mean side level``
        with ``t2_mode="relative"`` (default: exposure-proof), on ``d``
        as printed with ``t2_mode="absolute"`` (then ~0.02 suits a
        correctly exposed image with a 0.06 plate-table step).
    t2_mode : {"relative", "absolute"}
    min_boundary_fraction : float
        A boundary's supported run must be at least this long.
    boundary_break_fraction : float
        Breaks in a boundary's support bridged.
    duplicate_fraction : float
        Lines within this distance of a stronger one are its duplicates.
    mask_inset_fraction : float
        The workpiece is eroded inward by this much before the seam search
        (the plates' outer edges are steps that stage 6 would also find).
    seam_smoothing_size : int
        Stage 6 median (odd; 1 = none). Small: a 10x10 would erase the gap.
    seam_threshold_k : float
        Stage 6 threshold: ``median + k * 1.4826 MAD`` of the Sobel magnitude.
    seam_closing_size : int or None
        Stage 6 closing element (ellipse), a little wider than the gap; None
        scales it with the image (``0.006`` of the diagonal, at least 5 px).
    min_seam_fraction : float
        Shortest seam reported.
    join_gap_fraction : float
        Skeleton pieces that continue each other across a break up to this
        long are joined.
    max_seams : int
        Most seams reported.
    fit_degree : int or None
        Polynomial degree; None chooses per seam by BIC up to ``fit_max_degree``.
    fit_max_degree : int
    max_fit_rms_px : float
        A chain farther than this (RMS) from its polynomial is not a seam.
    refine : bool
        Re-centre the fitted points on the darkest part of the band and refit.
    band_core_px : float
        Half-width searched for the dark band around the curve.
    band_side_px : (float, float)
        Range of distances that is plate on each side.
    min_band_contrast : float
        Least band depth below both sides, grey levels.
    band_contrast_k : float
        ... and at least this many times the image noise level.
    min_dark_fraction : float
        Fraction of the seam's points that must pass the band test.
    min_relative_contrast : float
        A further seam must have at least this fraction of the strongest
        seam's band contrast (the gaps of one workpiece look alike; texture
        that just passes the test does not).
    follow_fraction : float
        The seam's ends are trimmed to, and then tracked along, the band
        while its contrast is at least this fraction of the seam's median
        contrast: a grain streak on the table that goes on in line with the
        seam past the plates' end has less. The narrow end of a tapering
        gap narrower than a pixel may fall below it too.
    extend_ends : bool
        Follow the band beyond the skeleton's ends to where the gap ends.
    output_step_px : float
        Spacing of the output points along the seam.
    """

    grey_weights: tuple[float, float, float] = (0.3, 0.6, 0.1)
    median_size: int = 10
    median_passes: int = 2
    median_implementation: str = "fast"
    edge_block_fraction: float = 0.04
    edge_offset_k: float = 4.0
    edge_max_fraction: float = 0.06
    dilate_erode_size: int = 3
    hough_beta: float = 0.3
    hough_theta_step_deg: float = 1.0
    hough_rho_step_px: float = 1.0
    hough_max_lines: int = 20
    side_offset_px: float = 8.0
    t2: float = 0.05
    t2_mode: str = "relative"
    min_boundary_fraction: float = 0.1
    boundary_break_fraction: float = 0.02
    duplicate_fraction: float = 0.015
    mask_inset_fraction: float = 0.015
    seam_smoothing_size: int = 3
    seam_threshold_k: float = 5.0
    seam_closing_size: int | None = None
    min_seam_fraction: float = 0.08
    join_gap_fraction: float = 0.04
    max_seams: int = 4
    fit_degree: int | None = None
    fit_max_degree: int = 5
    max_fit_rms_px: float = 2.0
    refine: bool = True
    band_core_px: float = 3.0
    band_side_px: tuple[float, float] = (5.0, 10.0)
    min_band_contrast: float = 4.0
    band_contrast_k: float = 3.0
    min_dark_fraction: float = 0.6
    min_relative_contrast: float = 0.3
    follow_fraction: float = 0.5
    extend_ends: bool = True
    output_step_px: float = 1.0

    def __post_init__(self):
        checks = [
            (len(tuple(self.grey_weights)) == 3, "grey_weights must be 3 numbers (R, G, B)"),
            (int(self.median_size) == self.median_size and self.median_size >= 1, "median_size must be an integer >= 1"),
            (int(self.median_passes) == self.median_passes and self.median_passes >= 0, "median_passes must be an integer >= 0"),
            (self.median_implementation in ("fast", "reference"), "median_implementation must be 'fast' or 'reference'"),
            (0.0 < self.hough_beta <= 1.0, "hough_beta must be in (0, 1]"),
            (self.side_offset_px > 0, "side_offset_px must be > 0"),
            (0.0 <= self.t2 < 2.0, "t2 must be in [0, 2) (normalised intensity difference)"),
            (self.t2_mode in ("relative", "absolute"), "t2_mode must be 'relative' or 'absolute'"),
            (0.0 < self.edge_max_fraction <= 1.0, "edge_max_fraction must be in (0, 1]"),
            (self.seam_smoothing_size >= 1 and self.seam_smoothing_size % 2 == 1, "seam_smoothing_size must be odd >= 1"),
            (self.fit_degree is None or (int(self.fit_degree) == self.fit_degree and self.fit_degree >= 1),
             "fit_degree must be None or an integer >= 1"),
            (self.fit_max_degree >= 1, "fit_max_degree must be >= 1"),
            (0.0 <= self.min_dark_fraction <= 1.0, "min_dark_fraction must be in [0, 1]"),
            (self.band_side_px[0] > self.band_core_px * 0 and self.band_side_px[1] > self.band_side_px[0],
             "band_side_px must be (near, far) with far > near > 0"),
            (self.output_step_px > 0, "output_step_px must be > 0"),
        ]
        self._require(checks)
        self.grey_weights = tuple(float(x) for x in self.grey_weights)
        self.band_side_px = tuple(float(x) for x in self.band_side_px)



def _draw_lines(rgb: np.ndarray, tests) -> np.ndarray:
    """Hough lines over the image: boundaries green, rejected red, supported runs thicker."""
    out = rgb.copy()
    h, w = out.shape[:2]
    big = 2 * (h + w)
    for test in tests:
        colour = (0, 220, 0) if test.boundary else (230, 40, 40)
        c, s = np.cos(test.theta), np.sin(test.theta)
        foot = np.array([test.rho * c, test.rho * s])
        direction = np.array([-s, c])
        p0, p1 = foot - big * direction, foot + big * direction
        cv2.line(out, tuple(int(x) for x in p0), tuple(int(x) for x in p1), colour, 1, cv2.LINE_AA)
        if np.all(np.isfinite(test.segment)):
            a, b = np.rint(test.segment).astype(int)
            cv2.line(out, tuple(a.tolist()), tuple(b.tolist()), colour, 3, cv2.LINE_AA)
    return out


#: Percentile of the samples beside the band that stands for the plate's level.
SIDE_PERCENTILE = 75.0


@dataclass
class _Band:
    """Where to look across one seam: the band's half-width and the plate on either side (px)."""

    core: float
    side: tuple[float, float]
    width: float


def _band_geometry(fit, profile_image, p: PaperParams, reach: float) -> _Band:
    """Measure the dark band's width from the seam's median cross profile, and place core and sides.

    A 2 px gap at 0.5 mm/px and an 11 px gap at 0.26 mm/px both occur; fixed
    windows would either miss the narrow one's sides or sit inside the wide one.
    """
    points = fit.sample(4.0)
    offsets, profiles = normal_profiles(profile_image, points, normals_of(points), reach, 0.5)
    mean = np.median(profiles, axis=0)
    outer = np.abs(offsets) >= 0.6 * reach
    level = float(np.median(mean[outer]))
    centre = np.abs(offsets) <= max(p.band_core_px, 0.25 * reach)
    k0 = int(np.flatnonzero(centre)[np.argmin(mean[centre])])
    depth = level - mean[k0]
    width = 0.0
    if depth > 0:
        below = mean <= level - depth / 2
        lo = hi = k0
        while lo > 0 and below[lo - 1]:
            lo -= 1
        while hi < len(mean) - 1 and below[hi + 1]:
            hi += 1
        width = (hi - lo + 1) * 0.5
    core = max(p.band_core_px, 0.5 * width + 1.5)
    near = max(p.band_side_px[0], core + 2.0)
    # Twice the width: the gap may widen along the seam (sides are taken as
    # the 75th percentile there, so a gap reaching in does not count).
    far = max(p.band_side_px[1], near + max(8.0, 2.0 * width))
    return _Band(core, (near, far), width)


def _band_test(profile_image, points, band: _Band, threshold):
    """Band contrast (averaged over 5 neighbours along the seam) per point, and whether each passes."""
    normals = normals_of(points)
    offsets, profiles = normal_profiles(profile_image, points, normals, band.side[1], 0.5)
    k = 5
    if len(profiles) >= k:
        kernel = np.ones(k, np.float32) / k
        profiles = cv2.filter2D(profiles, -1, kernel.reshape(-1, 1), borderType=cv2.BORDER_REPLICATE)
    contrast, _, _, _ = band_contrast(offsets, profiles, band.core, band.side, SIDE_PERCENTILE)
    return contrast, contrast > threshold


def _refine(fit, profile_image, band: _Band, p: PaperParams):
    """Move each fitted point to the darkness-weighted centre of the band along its normal, then refit."""
    points = fit.sample(2.0)
    normals = normals_of(points)
    offsets, profiles = normal_profiles(profile_image, points, normals, band.side[1], 0.5)
    side_sel = np.abs(offsets) >= band.side[0]
    side = np.median(profiles[:, side_sel], axis=1)
    core = np.abs(offsets) <= band.core
    depth = np.clip(side[:, None] - profiles[:, core], 0.0, None)
    # Weight by depth above half the point's peak: the band's core, not the texture around it.
    peak = depth.max(axis=1, keepdims=True)
    weight = np.where(depth >= 0.5 * peak, depth, 0.0)
    total = weight.sum(axis=1)
    good = total > 0
    shift = np.zeros(len(points))
    shift[good] = (weight[good] * offsets[core][None, :]).sum(axis=1) / total[good]
    moved = (points + shift[:, None] * normals)[good]
    if len(moved) < max(5, fit.degree + 2):
        return fit
    return fit_seam(moved, p.fit_degree, p.fit_max_degree)


def _trim_ends(contrast: np.ndarray, follow: float) -> tuple[int, int]:
    """Index range from the first to the last point whose contrast exceeds ``follow``."""
    strong = np.flatnonzero(contrast > follow)
    if len(strong) == 0:
        return 0, 0
    return int(strong[0]), int(strong[-1]) + 1


@numba.njit(cache=True, nogil=True)
def _track(image, trail, offsets, core, left, right, threshold, max_steps, max_misses, step, region, percentile):
    """Numba body of :func:`_extend`'s walk from the last point of ``trail`` (see there)."""
    h, w = image.shape
    n_off = offsets.shape[0]
    history = np.empty((trail.shape[0] + max_steps, 2))
    history[: trail.shape[0]] = trail
    count = trail.shape[0]
    added = np.empty((max_steps, 2))
    n_added = 0
    n_pending = 0
    misses = 0
    profile = np.empty(n_off)
    for _ in range(max_steps):
        first = max(0, count - 11)
        dx = history[count - 1, 0] - history[first, 0]
        dy = history[count - 1, 1] - history[first, 1]
        norm = np.sqrt(dx * dx + dy * dy)
        if norm < 1e-9:
            break
        dx /= norm
        dy /= norm
        px = history[count - 1, 0] + step * dx
        py = history[count - 1, 1] + step * dy
        ui = int(np.floor(px + 0.5))
        vi = int(np.floor(py + 0.5))
        if ui < 0 or ui >= w or vi < 0 or vi >= h or region[vi, ui] == 0:
            break
        nx, ny = -dy, dx
        for k in range(n_off):
            u = min(max(px + offsets[k] * nx, 0.0), w - 1.001)
            v = min(max(py + offsets[k] * ny, 0.0), h - 1.001)
            u0 = int(u)
            v0 = int(v)
            fu = u - u0
            fv = v - v0
            profile[k] = (image[v0, u0] * (1 - fu) * (1 - fv) + image[v0, u0 + 1] * fu * (1 - fv)
                          + image[v0 + 1, u0] * (1 - fu) * fv + image[v0 + 1, u0 + 1] * fu * fv)
        band_level = np.inf
        best = 0.0
        for k in range(n_off):
            if core[k] and profile[k] < band_level:
                band_level = profile[k]
                best = offsets[k]
        side = min(np.percentile(profile[left], percentile), np.percentile(profile[right], percentile))
        if side - band_level > threshold:
            shift = min(max(best, -0.5), 0.5)
            px += shift * nx
            py += shift * ny
            n_added += n_pending
            n_pending = 0
            added[n_added, 0] = px
            added[n_added, 1] = py
            n_added += 1
            misses = 0
        else:
            misses += 1
            added[n_added + n_pending, 0] = px
            added[n_added + n_pending, 1] = py
            n_pending += 1
            if misses >= max_misses:
                break
        history[count, 0] = px
        history[count, 1] = py
        count += 1
    return added[:n_added].copy()


def _extend(points, profile_image, region_mask, band: _Band, threshold, max_px, step_px: float = 1.0,
            max_break_px: float = 3.0):
    """Track the dark band beyond both ends of ``points`` while it stays dark, inside ``region_mask``.

    A walk ``step_px`` at a time: the direction is that of the last 10 steps
    of the path so far, each new point is moved across onto the band's
    darkest sample (within ``band.core``, at most half a pixel a step, so it
    follows a curving gap without jumping to texture). Failing steps go on
    straight; the walk stops after ``max_break_px`` of them in a row (rust
    across the gap), at the region's edge, or after ``max_px``; the failing
    steps at the end are not kept. A step passes when its contrast exceeds
    ``threshold``.
    """
    image = np.ascontiguousarray(profile_image, dtype=np.float32)
    offsets = np.arange(-band.side[1], band.side[1] + 1e-9, 0.5)
    core = np.abs(offsets) <= band.core
    left = offsets <= -band.side[0]
    right = offsets >= band.side[0]
    max_steps = int(max_px / step_px)
    max_misses = max(1, int(round(max_break_px / step_px)))
    region = np.ascontiguousarray(region_mask, dtype=np.uint8)

    def walk(path):
        trail = np.ascontiguousarray(path[: min(len(path), 11)][::-1], dtype=np.float64)
        return _track(image, trail, offsets, core, left, right, float(threshold), max_steps, max_misses,
                      float(step_px), region, SIDE_PERCENTILE)

    head = walk(points)
    tail = walk(points[::-1])
    return np.vstack([head[::-1], points, tail]), len(head), len(tail)


@register_method("paper", PaperParams, "Rezaee et al.: median, Sobel, Hough + side lines, skeleton, polynomial")
def detect_paper(rgb: np.ndarray, params: PaperParams | None = None, keep_stages: bool = False) -> Detection:
    """Detect weld seams on one image with the paper's method.

    Parameters
    ----------
    rgb : ndarray, shape (H, W, 3), uint8
        The camera image, R, G, B.
    params : PaperParams, optional
    keep_stages : bool
        Keep the stage images in ``Detection.stages``.

    Returns
    -------
    Detection
    """
    p = params or PaperParams()
    timer = StageTimer()
    h, w = rgb.shape[:2]
    diagonal = float(np.hypot(h, w))
    stages: dict[str, np.ndarray] = {}
    diag: dict = {"params": p.to_dict()}

    def finish(found, seams, reason):
        timer.ms["total"] = sum(v for k, v in timer.ms.items())
        return Detection(found=found, method="paper", image_size=(w, h), seams=seams, timings_ms=timer.ms,
                         stages=stages, diagnostics=diag, reason=reason)

    # 1. grey (eq. 1)
    grey = to_grey(rgb, p.grey_weights)
    timer.lap("grey")
    # 2. 10x10 median, twice
    med = median_passes(grey, p.median_size, p.median_passes, p.median_implementation)
    timer.lap("median")
    # 3. Sobel, adaptive threshold, dilation then erosion
    magnitude = sobel_magnitude(med)
    timer.lap("sobel")
    sample = magnitude[::4, ::4]
    offset = max(p.edge_offset_k * float(np.median(sample)), float(np.quantile(sample, 1.0 - p.edge_max_fraction)), 0.5)
    binary = adaptive_binary(magnitude, odd_at_least(p.edge_block_fraction * diagonal), offset)
    binary = dilate_erode(binary, p.dilate_erode_size)
    timer.lap("threshold")
    # 4. Hough (eqs. 2-3)
    lines = hough_lines(binary, p.hough_beta, p.hough_theta_step_deg, p.hough_rho_step_px,
                        min_rho_px=max(3.0, p.duplicate_fraction * diagonal / 2), min_theta_deg=3.0,
                        max_lines=p.hough_max_lines)
    timer.lap("hough")
    # 5. background removal (eqs. 4-6)
    table = table_level(med)
    tests = side_line_test(med, binary, lines, p.side_offset_px, p.t2, p.min_boundary_fraction * diagonal,
                           p.boundary_break_fraction * diagonal, p.duplicate_fraction * diagonal, table,
                           p.t2_mode, detail_image=grey)
    prune_inconsistent(tests, max(p.side_offset_px, p.duplicate_fraction * diagonal))
    workpiece_poly = boundary_polygon(tests, (h, w), 0.0)
    inset = max(p.mask_inset_fraction * diagonal, p.side_offset_px)
    search_poly = boundary_polygon(tests, (h, w), inset)
    # The image border is no seam either: keep the search off it.
    border = max(2, int(p.band_side_px[1]) + 1)
    workpiece_mask = polygon_mask(workpiece_poly, (h, w))
    search_mask = polygon_mask(search_poly, (h, w))
    search_mask[:border] = 0
    search_mask[-border:] = 0
    search_mask[:, :border] = 0
    search_mask[:, -border:] = 0
    timer.lap("background")
    diag["table_level"] = table
    diag["hough"] = {"h_max": lines.h_max, "t1": lines.threshold, "lines": [
        {"rho": t.rho, "theta_deg": float(np.degrees(t.theta)), "votes": t.votes, "d": t.d, "d_relative": t.d_relative, "i1n": t.i1n,
         "i2n": t.i2n, "boundary": t.boundary, "inside_sign": t.inside_sign, "reason": t.reason,
         "segment": t.segment.tolist()} for t in tests]}
    diag["n_boundaries"] = int(sum(t.boundary for t in tests))
    if keep_stages:
        stages["grey"] = grey
        stages["median"] = med
        stages["sobel"] = np.clip(magnitude * (255.0 / max(np.percentile(magnitude, 99.5), 1.0)), 0, 255).astype(np.uint8)
        stages["binary"] = binary
        stages["hough"] = _draw_lines(rgb, tests)
        stages["mask"] = np.maximum(workpiece_mask // 2, search_mask)

    if not search_mask.any():
        return finish(False, [], "the workpiece region left after background removal is empty")

    # 6. smoothing, Sobel, closing, skeleton, on the bounding box of the search region only
    ys, xs = np.nonzero(search_mask[:, :: 1].any(axis=1))[0], np.nonzero(search_mask.any(axis=0))[0]
    pad = int(max(p.band_side_px[1], 0.02 * diagonal)) + 4
    y0, y1 = max(0, ys[0] - pad), min(h, ys[-1] + pad + 1)
    x0, x1 = max(0, xs[0] - pad), min(w, xs[-1] + pad + 1)
    grey_crop = grey[y0:y1, x0:x1]
    smoothed = smooth(grey_crop, p.seam_smoothing_size)
    timer.lap("smooth")
    seam_magnitude = sobel_magnitude(smoothed)
    timer.lap("sobel2")
    closing = p.seam_closing_size or odd_at_least(0.006 * diagonal, 5)
    seam_bin, seam_threshold = seam_binary(seam_magnitude, search_mask[y0:y1, x0:x1], p.seam_threshold_k, closing)
    timer.lap("closing")
    min_len = p.min_seam_fraction * diagonal
    # Short pieces may be parts of one seam broken by rust or a faint gap: join, then keep the long ones.
    skel, chains = skeleton_chains(seam_bin, min_len * 0.25, min_len * 0.25, max_paths=4 * p.max_seams + 4)
    timer.lap("skeleton")
    chains = join_chains(chains, p.join_gap_fraction * diagonal)
    chains = [c for c in chains if len(c) >= 0.7 * min_len][: 2 * p.max_seams + 2]
    timer.lap("paths")
    diag["seam_threshold"] = seam_threshold
    if keep_stages:
        full = np.zeros((h, w), np.uint8)
        full[y0:y1, x0:x1] = np.clip(seam_magnitude * (255.0 / max(np.percentile(seam_magnitude, 99.5), 1.0)), 0, 255)
        stages["seam_sobel"] = full
        full = np.zeros((h, w), np.uint8)
        full[y0:y1, x0:x1] = seam_bin
        stages["seam_binary"] = full
        full = np.zeros((h, w), np.uint8)
        full[y0:y1, x0:x1] = skel.astype(np.uint8) * 255
        stages["skeleton"] = full

    # 7. polynomial per chain, then the checks that keep made-up lines out
    noise = noise_level(smoothed, search_mask[y0:y1, x0:x1])
    threshold = max(p.min_band_contrast, p.band_contrast_k * noise)
    diag["noise_level"] = noise
    diag["band_threshold"] = threshold
    region = workpiece_mask[y0:y1, x0:x1]
    seams: list[Seam] = []
    rejected = []
    offset_xy = np.array([x0, y0], np.float64)
    reach = max(p.band_side_px[1], 2.5 * closing)
    # Phase 1: fit and test every chain.
    candidates = []
    for chain in chains:
        fit = fit_seam(chain, p.fit_degree, p.fit_max_degree)
        band = _band_geometry(fit, smoothed, p, reach)
        if p.refine:
            fit = _refine(fit, smoothed, band, p)
        info = {"degree": fit.degree, "fit_rms_px": fit.residual_rms_px, "kind": fit.kind,
                "skeleton_px": len(chain), "band_width_px": band.width}
        if fit.residual_rms_px > p.max_fit_rms_px:
            rejected.append({**info, "reason": f"fit RMS {fit.residual_rms_px:.2f} px > {p.max_fit_rms_px} px"})
            continue
        points = fit.sample(p.output_step_px)
        contrast, dark = _band_test(smoothed, points, band, threshold)
        dark_fraction = float(dark.mean()) if len(dark) else 0.0
        info.update(band_contrast_median=float(np.median(contrast)), dark_fraction=dark_fraction)
        if dark_fraction < p.min_dark_fraction:
            rejected.append({**info, "reason": f"dark band on {dark_fraction:.0%} of the curve < {p.min_dark_fraction:.0%}"})
            continue
        candidates.append((info, band, points, contrast, dark))
    # Phase 2: the gaps of one workpiece look alike; far weaker bands are texture.
    if candidates:
        strongest = max(c[0]["band_contrast_median"] for c in candidates)
        kept = []
        for c in candidates:
            if c[0]["band_contrast_median"] < p.min_relative_contrast * strongest:
                rejected.append({**c[0], "reason": f"band contrast {c[0]['band_contrast_median']:.1f} < "
                                                   f"{p.min_relative_contrast:.0%} of the strongest seam's {strongest:.1f}"})
            else:
                kept.append(c)
        # Strongest first, so that a duplicate is always the weaker copy.
        candidates = sorted(kept, key=lambda c: -c[0]["band_contrast_median"] * len(c[2]))
    # Phase 3: trim, follow the band to its ends, refit, measure the gap.
    for info, band, points, contrast, dark in candidates:
        if len(seams) >= p.max_seams:
            break
        # The band goes on with about the seam's own contrast; texture that
        # merely passes the detection threshold does not (a grain streak on
        # the table that continues the seam's line past the plates' end).
        # Trim the ends to where the contrast is the seam's, then follow the
        # band outwards with the same rule.
        follow = max(threshold, p.follow_fraction * float(np.median(contrast[dark])))
        lo, hi = _trim_ends(contrast, follow)
        points, contrast = points[lo:hi], contrast[lo:hi]
        info.update(trimmed_px=[int(lo), int(len(dark) - hi)])
        if len(points) < 4:
            rejected.append({**info, "reason": "nothing left after trimming the ends"})
            continue
        if p.extend_ends and len(points) >= 4:
            # Not held to the workpiece mask: a boundary wrongly accepted
            # across the seam (a chord of the curved gap that passed eq. 6)
            # must not cut it short; the contrast rule stops the walk where
            # the gap ends.
            inside_image = np.full(region.shape, 255, np.uint8)
            extended, n_head, n_tail = _extend(points, smoothed, inside_image, band, follow, 0.5 * diagonal,
                                               max_break_px=max(3.0, p.join_gap_fraction * diagonal / 2))
            if n_head + n_tail > 0 and len(extended) > 10:
                # One smooth curve through the skeleton part and the tracked ends.
                refit = fit_seam(extended, p.fit_degree, p.fit_max_degree)
                if refit.residual_rms_px <= p.max_fit_rms_px:
                    points = refit.sample(p.output_step_px)
                    info.update(extended_px=[n_head, n_tail], degree=refit.degree,
                                fit_rms_px=refit.residual_rms_px, kind=refit.kind)
                else:
                    info.update(extended_px=[0, 0], extension_dropped=f"refit RMS {refit.residual_rms_px:.2f} px")
        length = float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())
        if length < min_len:
            rejected.append({**info, "reason": f"length {length:.0f} px < {min_len:.0f} px"})
            continue
        # The same band found twice (e.g. both edges of a wide gap).
        if any(_overlap(points, s.points_px - offset_xy, 2 * band.core) > 0.5 for s in seams):
            rejected.append({**info, "reason": "duplicate of a stronger seam"})
            continue
        points = start_first(points)
        normals = normals_of(points)
        offsets, profiles = normal_profiles(grey_crop, points, normals, band.side[1], 0.25)
        width, winfo = gap_width(offsets, profiles, band.side)
        info.update(floor_depth=winfo["floor_depth"], length_px=length)
        seams.append(Seam(points + offset_xy, width, info))
    seams.sort(key=lambda s: -s.length_px)
    timer.lap("fit")
    diag["rejected"] = rejected
    if keep_stages:
        overlay = rgb.copy()
        for s in seams:
            pts = np.rint(s.points_px * 4).astype(np.int32).reshape(-1, 1, 2)
            cv2.polylines(overlay, [pts], False, (255, 40, 40), 2, cv2.LINE_AA, shift=2)
            for q, colour in ((s.points_px[0], (0, 255, 0)), (s.points_px[-1], (0, 0, 255))):
                cv2.circle(overlay, (int(q[0]), int(q[1])), 6, colour, 2, cv2.LINE_AA)
        stages["fit"] = overlay
    if not seams:
        if not chains:
            reason = "no skeleton chain long enough inside the workpiece (no seam edges)"
        else:
            reason = "no candidate passed the checks: " + "; ".join(r["reason"] for r in rejected[:3])
        return finish(False, [], reason)
    return finish(True, seams, "")


def _overlap(a: np.ndarray, b: np.ndarray, tol: float) -> float:
    """Fraction of points of ``a`` within ``tol`` px of polyline points ``b``."""
    if len(a) == 0 or len(b) == 0:
        return 0.0
    from scipy.spatial import cKDTree

    d, _ = cKDTree(b).query(a, k=1)
    return float(np.mean(d <= tol))
