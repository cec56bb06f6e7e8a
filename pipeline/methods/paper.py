"""The paper's seam detector as published (docs/conventions.md, 'The method'), and nothing else.

Rezaee, Safdari and Fazli, *Automatic Path Planning for GMAW Welding on
Locomotive Bogie in Low Contrast by Welding Robot*. The steps, in the
paper's order, and the equations they cite:

1. grey ``I = 0.3 R + 0.6 G + 0.1 B`` (eq. 1);
2. a 10x10 median filter, applied twice;
3. Sobel edges, an adaptive threshold, dilation then erosion;
4. Hough lines ``rho = u cos(theta) + v sin(theta)`` (eq. 2) whose
   accumulator exceeds ``T1 = beta Hmax`` (eq. 3);
5. background removal: two virtual lines beside each Hough line,
   ``In = Iavg / 255`` (eq. 4), ``d = |I1n - I2n|`` (eq. 5), a workpiece
   boundary where ``d > T2`` (eq. 6); what lies outside the boundaries is
   removed;
6. smoothing, Sobel, closing, skeleton of the joint;
7. a polynomial fitted through the skeleton.

The paper's own text is not in this repository; the words quoted below are
the steps as docs/conventions.md ('The method') states them, which is how
the repository has always cited the paper. Where the paper leaves a point
open, it is decided once here, the quoted step beside the choice:

- *What the adaptive threshold is applied to* ("Sobel, adaptive threshold,
  dilation then erosion"): the Sobel gradient magnitude of the twice-median
  image, against the mean magnitude of its neighbourhood
  (``edge_block_fraction`` of the diagonal) plus ``edge_offset_k`` times the
  image's median magnitude (:func:`pipeline.stages.edges.adaptive_binary`).
- *Which accumulator cells are lines* ("Hough lines ... kept above
  T1 = beta Hmax"): the local peaks above T1, strongest first, a peak
  within ``hough_min_rho_fraction`` of the diagonal and
  ``hough_min_theta_deg`` of a stronger one being the same edge seen
  through its width; at most ``hough_max_lines``.
- *The virtual lines' offset and length* ("two virtual lines beside each
  Hough line"): one line on each side at ``side_offset_px``, as long as
  the run of the Hough line that the edge map supports (breaks up to
  ``boundary_break_fraction`` of the diagonal bridged): past the
  workpiece's corners both sides are table.
- *T2's form* ("In = Iavg / 255 (eq. 4), d = |I1n - I2n| (eq. 5), a
  workpiece boundary where d > T2 (eq. 6)"): as printed, ``d`` of the
  normalised intensities against a fixed ``t2``.
- *The values of beta, T2 and the offset*, which the paper does not give:
  chosen on the development scenes (``experiments/dev/``, never the tests:
  ``python -m bogie_sim.trials.devset --method paper --out DIR --record``,
  a grid search and a finer one around its best, most scenes within the
  paper's bound first; the choice and its figures in
  ``experiments/dev/chosen.json``): ``hough_beta`` 0.7, ``t2`` 0.04,
  ``side_offset_px`` 16 (at the tests' 1280x960; 8 px, half the median
  window, lands in the shadow band along a plate's outer edge, whose level
  is then taken for the plate's). On the renders before soft shadows the
  same search chose 0.3, 0.04 and 32 px, which now meet the bound on as
  many development scenes (3 of 8) but follow a plate's edge on more.
- *Which side is removed* ("what lies outside the boundaries is removed"):
  the side whose level is nearer the table's, the table's level being the
  median along the image border; the workpiece is the intersection of the
  inner half-planes of all boundaries.
- *The smoothing filter* ("smoothing, Sobel, closing, skeleton"): a 3x3
  median; the 10x10 of step 2 would erase a 2-4 px gap.
- *The threshold before the closing*: ``median + seam_threshold_k * 1.4826
  MAD`` of the Sobel magnitude inside the workpiece.
- *The closing element* ("closing"): a square ``0.006`` of the diagonal
  (at least 5 px), a little wider than the gap, so that the gap's two edge
  ridges close into one band whose skeleton is its centre line.
- *Which skeleton is the joint* ("skeleton of the joint"): each connected
  piece's longest path, split where it turns by more than 35 deg; every
  chain at least ``min_seam_fraction`` of the diagonal long is a seam,
  longest first, at most ``max_seams``.
- *The polynomial's degree* ("a polynomial fit"): chosen per seam by BIC
  up to ``fit_max_degree`` (a straight joint gets 1, a parabolic one 2),
  in the frame of the chain's chord (:func:`pipeline.stages.fit.fit_seam`).

Nothing else decides the result. The gap width is *measured* along each
seam (:func:`pipeline.stages.profile.gap_width`) because the detect
contract carries it; it changes no seam. Every addition that
``paper`` used to make is in :mod:`pipeline.methods.paper_plus`, each
behind its own switch. ``Detection.diagnostics`` names the rule that
decided each Hough line (``hough.lines[*].rule``) and each skeleton chain
(``candidates[*].rule``).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..stages.background import LineTest, boundary_polygon, polygon_mask, side_line_test, table_level
from ..stages.band import band_geometry
from ..stages.edges import adaptive_binary, dilate_erode, odd_at_least, sobel_magnitude
from ..stages.fit import fit_seam
from ..stages.grey import to_grey
from ..stages.hough import HoughLines, hough_lines
from ..stages.median import median_passes
from ..stages.profile import gap_width, normal_profiles, normals_of
from ..stages.skeleton import seam_binary, skeleton_chains, smooth
from ..timing import StageTimer
from ..types import Detection, Seam, start_first
from . import MethodParams, register_method

__all__ = ["PaperParams", "detect_paper", "line_records", "draw_lines", "edge_offset", "search_crop", "seam_skeleton",
           "closing_size", "measure_seam", "fit_overlay"]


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
    dilate_erode_size : int
        Square element of the dilation then erosion.
    hough_beta : float
        Eq. 3: lines above ``beta * Hmax`` are candidates; chosen on the
        development scenes.
    hough_theta_step_deg, hough_rho_step_px : float
        Accumulator resolution.
    hough_max_lines : int
        At most this many candidate lines.
    hough_min_rho_fraction, hough_min_theta_deg : float
        A peak this close to a stronger one is the same edge (not a line).
    side_offset_px : float
        Distance of the virtual side lines (eqs. 4-5); chosen on the
        development scenes.
    t2 : float
        Eq. 6 threshold on ``d = |I1n - I2n|`` (normalised intensities);
        chosen on the development scenes.
    boundary_break_fraction : float
        Breaks in a line's edge support bridged when finding its run.
    seam_smoothing_size : int
        Stage 6 median (odd; 1 = none).
    seam_threshold_k : float
        Stage 6 threshold: ``median + k * 1.4826 MAD`` of the Sobel magnitude.
    seam_closing_size : int or None
        Stage 6 closing element (square); None scales it with the image
        (``0.006`` of the diagonal, at least 5 px).
    min_seam_fraction : float
        Shortest skeleton chain taken for a seam.
    max_seams : int
        Most seams reported.
    fit_degree : int or None
        Polynomial degree; None chooses per seam by BIC up to ``fit_max_degree``.
    fit_max_degree : int
    band_core_px, band_side_px : float, (float, float)
        Where the gap-width measurement looks for the band and the plates
        (least half-width, least near/far plate distance, px); measurement
        only.
    output_step_px : float
        Spacing of the output points along the seam.
    """

    grey_weights: tuple[float, float, float] = (0.3, 0.6, 0.1)
    median_size: int = 10
    median_passes: int = 2
    median_implementation: str = "fast"
    edge_block_fraction: float = 0.04
    edge_offset_k: float = 4.0
    dilate_erode_size: int = 3
    hough_beta: float = 0.7
    hough_theta_step_deg: float = 1.0
    hough_rho_step_px: float = 1.0
    hough_max_lines: int = 20
    hough_min_rho_fraction: float = 0.0075
    hough_min_theta_deg: float = 3.0
    side_offset_px: float = 16.0
    t2: float = 0.04
    boundary_break_fraction: float = 0.02
    seam_smoothing_size: int = 3
    seam_threshold_k: float = 5.0
    seam_closing_size: int | None = None
    min_seam_fraction: float = 0.08
    max_seams: int = 4
    fit_degree: int | None = None
    fit_max_degree: int = 5
    band_core_px: float = 3.0
    band_side_px: tuple[float, float] = (5.0, 10.0)
    output_step_px: float = 1.0

    def __post_init__(self):
        self._require(self._checks())
        self.grey_weights = tuple(float(x) for x in self.grey_weights)
        self.band_side_px = tuple(float(x) for x in self.band_side_px)

    def _checks(self) -> list[tuple[bool, str]]:
        return [
            (len(tuple(self.grey_weights)) == 3, "grey_weights must be 3 numbers (R, G, B)"),
            (int(self.median_size) == self.median_size and self.median_size >= 1, "median_size must be an integer >= 1"),
            (int(self.median_passes) == self.median_passes and self.median_passes >= 0, "median_passes must be an integer >= 0"),
            (self.median_implementation in ("fast", "reference"), "median_implementation must be 'fast' or 'reference'"),
            (0.0 < self.hough_beta <= 1.0, "hough_beta must be in (0, 1]"),
            (self.side_offset_px > 0, "side_offset_px must be > 0"),
            (0.0 <= self.t2 < 1.0, "t2 must be in [0, 1) (normalised intensity difference, eq. 6)"),
            (self.seam_smoothing_size >= 1 and self.seam_smoothing_size % 2 == 1, "seam_smoothing_size must be odd >= 1"),
            (self.fit_degree is None or (int(self.fit_degree) == self.fit_degree and self.fit_degree >= 1),
             "fit_degree must be None or an integer >= 1"),
            (self.fit_max_degree >= 1, "fit_max_degree must be >= 1"),
            (int(self.max_seams) == self.max_seams and self.max_seams >= 1, "max_seams must be an integer >= 1"),
            (len(tuple(self.band_side_px)) == 2 and 0 < self.band_side_px[0] < self.band_side_px[1],
             "band_side_px must be (near, far) with far > near > 0"),
            (self.output_step_px > 0, "output_step_px must be > 0"),
        ]


def draw_lines(rgb: np.ndarray, tests: list[LineTest]) -> np.ndarray:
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


def line_records(lines: HoughLines, tests: list[LineTest]) -> dict:
    """``diagnostics["hough"]``: T1 and each line's side-line test, with the rule that decided it."""
    return {"h_max": lines.h_max, "t1": lines.threshold, "lines": [
        {"rho": t.rho, "theta_deg": float(np.degrees(t.theta)), "votes": t.votes, "d": t.d, "d_relative": t.d_relative,
         "i1n": t.i1n, "i2n": t.i2n, "boundary": t.boundary, "inside_sign": t.inside_sign, "rule": t.rule,
         "reason": t.reason, "segment": t.segment.tolist()} for t in tests]}


def edge_offset(magnitude: np.ndarray, k: float, max_fraction: float | None = None) -> float:
    """Offset of the adaptive threshold: ``k`` times the median magnitude (at least 0.5).

    With ``max_fraction`` (a ``paper_plus`` addition) it is raised to the
    magnitude's ``1 - max_fraction`` quantile, so that at most that fraction
    of pixels is edge.
    """
    sample = magnitude[::4, ::4]
    candidates = [k * float(np.median(sample)), 0.5]
    if max_fraction is not None:
        candidates.append(float(np.quantile(sample, 1.0 - max_fraction)))
    return max(candidates)


def search_crop(mask: np.ndarray, pad: int) -> tuple[int, int, int, int]:
    """Bounding box ``(y0, y1, x0, x1)`` of the mask, padded: stage 6 runs on it only (speed)."""
    h, w = mask.shape
    ys, xs = np.nonzero(mask.any(axis=1))[0], np.nonzero(mask.any(axis=0))[0]
    return max(0, ys[0] - pad), min(h, ys[-1] + pad + 1), max(0, xs[0] - pad), min(w, xs[-1] + pad + 1)


def seam_skeleton(grey, mask, p, diagonal: float, timer):
    """Step 6 on the bounding box of ``mask``: smoothing, Sobel, threshold and closing, skeleton chains.

    Shared by ``paper`` and ``paper_plus`` (the variant changes what comes
    before and after, not this step). Returns ``(box, grey_crop, smoothed,
    seam_magnitude, seam_bin, seam_threshold, closing, min_len, skel, chains)``.
    """
    box = search_crop(mask, int(max(p.band_side_px[1], 0.02 * diagonal)) + 4)
    y0, y1, x0, x1 = box
    grey_crop = grey[y0:y1, x0:x1]
    smoothed = smooth(grey_crop, p.seam_smoothing_size)
    timer.lap("smooth")
    seam_magnitude = sobel_magnitude(smoothed)
    timer.lap("sobel2")
    closing = closing_size(p, diagonal)
    seam_bin, seam_threshold = seam_binary(seam_magnitude, mask[y0:y1, x0:x1], p.seam_threshold_k, closing)
    timer.lap("closing")
    min_len = p.min_seam_fraction * diagonal
    skel, chains = skeleton_chains(seam_bin, min_len * 0.25, min_len * 0.25, max_paths=4 * p.max_seams + 4)
    timer.lap("skeleton")
    return box, grey_crop, smoothed, seam_magnitude, seam_bin, seam_threshold, closing, min_len, skel, chains


def closing_size(p: PaperParams, diagonal: float) -> int:
    """Stage 6 closing element side: given, or 0.006 of the diagonal (odd, at least 5 px)."""
    return p.seam_closing_size or odd_at_least(0.006 * diagonal, 5)


def measure_seam(points: np.ndarray, grey_crop: np.ndarray, side: tuple[float, float], offset_xy: np.ndarray,
                 info: dict) -> Seam:
    """Order the points, measure the gap width along them (measurement only) and make the Seam."""
    points = start_first(points)
    offsets, profiles = normal_profiles(grey_crop, points, normals_of(points), side[1], 0.25)
    width, winfo = gap_width(offsets, profiles, side)
    info.update(floor_depth=winfo["floor_depth"],
                length_px=float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum()))
    return Seam(points + offset_xy, width, info)


def fit_overlay(rgb: np.ndarray, seams: list[Seam]) -> np.ndarray:
    """The seams drawn over the image, start green, end blue."""
    overlay = rgb.copy()
    for s in seams:
        pts = np.rint(s.points_px * 4).astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(overlay, [pts], False, (255, 40, 40), 2, cv2.LINE_AA, shift=2)
        for q, colour in ((s.points_px[0], (0, 255, 0)), (s.points_px[-1], (0, 0, 255))):
            cv2.circle(overlay, (int(q[0]), int(q[1])), 6, colour, 2, cv2.LINE_AA)
    return overlay


def stage_images(stages: dict, h: int, w: int, box, seam_magnitude, seam_bin, skel) -> None:
    """Stage 6 images, placed back in the full frame."""
    y0, y1, x0, x1 = box
    for name, crop in (("seam_sobel", np.clip(seam_magnitude * (255.0 / max(np.percentile(seam_magnitude, 99.5), 1.0)), 0, 255)),
                       ("seam_binary", seam_bin), ("skeleton", skel.astype(np.uint8) * 255)):
        full = np.zeros((h, w), np.uint8)
        full[y0:y1, x0:x1] = crop
        stages[name] = full


@register_method("paper", PaperParams, "Rezaee et al. as published: median, Sobel, Hough + side lines, skeleton, polynomial")
def detect_paper(rgb: np.ndarray, params: PaperParams | None = None, keep_stages: bool = False) -> Detection:
    """Detect weld seams on one image with the paper's method as published.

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
        ``found=False`` only when no workpiece region or no skeleton chain
        long enough is left: the published method has no test that rejects
        a chain, so texture can be reported as a seam.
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
    binary = adaptive_binary(magnitude, odd_at_least(p.edge_block_fraction * diagonal), edge_offset(magnitude, p.edge_offset_k))
    binary = dilate_erode(binary, p.dilate_erode_size)
    timer.lap("threshold")
    # 4. Hough (eqs. 2-3)
    lines = hough_lines(binary, p.hough_beta, p.hough_theta_step_deg, p.hough_rho_step_px,
                        min_rho_px=max(3.0, p.hough_min_rho_fraction * diagonal), min_theta_deg=p.hough_min_theta_deg,
                        max_lines=p.hough_max_lines)
    timer.lap("hough")
    # 5. background removal (eqs. 4-6), as printed: one line a side, d > T2
    table = table_level(med)
    tests = side_line_test(med, binary, lines, p.side_offset_px, p.t2, 0.0, p.boundary_break_fraction * diagonal,
                           0.0, table, "absolute", side_bands=False, dark_lines=False)
    region_poly = boundary_polygon(tests, (h, w), 0.0)
    region_mask = polygon_mask(region_poly, (h, w))
    timer.lap("background")
    diag["table_level"] = table
    diag["hough"] = line_records(lines, tests)
    diag["n_boundaries"] = int(sum(t.boundary for t in tests))
    if keep_stages:
        stages.update(grey=grey, median=med, binary=binary, hough=draw_lines(rgb, tests), mask=region_mask)
        stages["sobel"] = np.clip(magnitude * (255.0 / max(np.percentile(magnitude, 99.5), 1.0)), 0, 255).astype(np.uint8)
    if not region_mask.any():
        return finish(False, [], "the workpiece region left after background removal is empty")

    # 6. smoothing, Sobel, closing, skeleton, on the bounding box of the workpiece region only
    box, grey_crop, smoothed, seam_magnitude, seam_bin, seam_threshold, closing, min_len, skel, chains = \
        seam_skeleton(grey, region_mask, p, diagonal, timer)
    y0, y1, x0, x1 = box
    diag["seam_threshold"] = seam_threshold
    if keep_stages:
        stage_images(stages, h, w, box, seam_magnitude, seam_bin, skel)

    # 7. a polynomial through each chain long enough, longest first
    offset_xy = np.array([x0, y0], np.float64)
    reach = max(p.band_side_px[1], 2.5 * closing)
    seams: list[Seam] = []
    records = []
    for k, chain in enumerate(chains):
        record = {"chain": k, "skeleton_px": len(chain)}
        records.append(record)
        if len(chain) < min_len:
            record.update(accepted=False, rule="too_short", reason=f"skeleton chain {len(chain)} px < {min_len:.0f} px")
            continue
        if len(seams) >= p.max_seams:
            record.update(accepted=False, rule="max_seams", reason=f"already {p.max_seams} longer seams")
            continue
        fit = fit_seam(chain, p.fit_degree, p.fit_max_degree)
        band = band_geometry(fit, smoothed, p.band_core_px, p.band_side_px, reach)
        info = {"degree": fit.degree, "fit_rms_px": fit.residual_rms_px, "kind": fit.kind, "skeleton_px": len(chain),
                "band_width_px": band.width, "rule": "skeleton_chain"}
        record.update(accepted=True, rule="skeleton_chain",
                      reason=f"skeleton chain {len(chain)} px >= {min_len:.0f} px: a seam (the paper has no other test)")
        seams.append(measure_seam(fit.sample(p.output_step_px), grey_crop, band.side, offset_xy, info))
    seams.sort(key=lambda s: -s.length_px)
    timer.lap("fit")
    diag["candidates"] = records
    diag["rejected"] = [r for r in records if not r["accepted"]]
    if keep_stages:
        stages["fit"] = fit_overlay(rgb, seams)
    if not seams:
        return finish(False, [], "no skeleton chain long enough inside the workpiece (no seam edges)")
    return finish(True, seams, "")
