"""``paper_plus``: the paper's method (:mod:`pipeline.methods.paper`) with this repository's additions, each a switch.

None of the additions is in the paper. With every switch off this is the
published method exactly (``tests/test_methods_paper_plus.py`` checks it);
with every switch on (the default), ``hough_beta`` 0.3 and
``side_offset_px`` 8 it is what the ``paper`` method was before issue 17.
``bogie-sim reproduce --ablation`` measures each addition alone.

The values that decide its results (``hough_beta``, ``t2_relative``,
``side_offset_px``, ``min_dark_fraction``, ``min_relative_contrast``) are
chosen on the development scenes (``experiments/dev/``), never the tests:
``python -m bogie_sim.trials.devset --method paper_plus --out DIR
--record``; the choice and its figures are in
``experiments/dev/chosen.json``, and ``tests/test_devset.py`` fails when a
default here differs from it.

Switches of :class:`PaperPlusParams`, in pipeline order, and what each does:

- ``edge_cap`` (step 3): the adaptive threshold's offset is raised so that at
  most ``edge_max_fraction`` of the pixels are edges (a dim or quantised
  image has a near-zero median magnitude).
- ``side_bands`` (eq. 4): each side of a Hough line is the 75th percentile of
  the virtual lines from the offset to 4 offsets away, not one line, so a
  shadow band along an edge does not stand for the plate.
- ``relative_t2`` (eq. 6): ``T2`` (``t2_relative``) is compared with
  ``d / mean side level`` instead of ``d``: exposure-proof.
- ``min_boundary_run``: a boundary's supported run is at least
  ``min_boundary_fraction`` of the diagonal.
- ``line_duplicates``: a line whose run lies within ``duplicate_fraction`` of
  a stronger line's is dropped.
- ``dark_line_rules``: a line with a dark valley below both sides is a chord
  of a curved gap, a gap between plates or an outer edge's shadow, decided
  by the valley's course and where the other edges lie
  (:func:`pipeline.stages.background.side_line_test`).
- ``convex_subset``: the boundaries that conflict with a convex outline are
  dropped, keeping the conflict-free set with the most votes
  (:func:`pipeline.stages.background.prune_inconsistent`).
- ``mask_inset``: the seam is searched in the workpiece eroded by
  ``mask_inset_fraction`` of the diagonal (the plates' outer edges are steps
  stage 6 would find too), and off the image border.
- ``join_chains``: skeleton pieces that continue each other across a break
  up to ``join_gap_fraction`` are joined (rust or a faint gap breaks them).
- ``recentre``: each fitted curve is moved onto the darkness-weighted centre
  of the gap's dark band and refitted (:func:`pipeline.stages.band.recentre`).
- ``band_acceptance``: a candidate must fit its polynomial within
  ``max_fit_rms_px``, be dark below both sides on ``min_dark_fraction`` of
  its length, have ``min_relative_contrast`` of the strongest candidate's
  band contrast and, in the end, be ``min_seam_fraction`` long; the
  strongest are taken first. An image with no seam gives ``found=False``.
- ``end_trimming``: the ends are cut back to where the band has at least
  ``follow_fraction`` of the seam's median contrast.
- ``tracker_extension``: the band is tracked beyond the ends (up to half the
  diagonal, ignoring the workpiece mask) while its contrast holds, and one
  polynomial is refitted through the whole
  (:func:`pipeline.stages.band.extend`).
- ``seam_duplicates``: a seam lying on a stronger one (both edges of a wide
  gap) is dropped.

``Detection.diagnostics`` names the rule that decided each Hough line
(``hough.lines[*].rule``) and each skeleton chain (``candidates[*]``:
``accepted``, ``rule``, ``reason``, and what the additions did to it).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from ..stages.background import boundary_polygon, polygon_mask, prune_inconsistent, side_line_test, table_level
from ..stages.band import band_geometry, band_test, extend, overlap, recentre, trim_ends
from ..stages.edges import adaptive_binary, dilate_erode, odd_at_least, sobel_magnitude
from ..stages.fit import fit_seam
from ..stages.grey import to_grey
from ..stages.hough import hough_lines
from ..stages.median import median_passes
from ..stages.profile import noise_level
from ..stages.skeleton import join_chains, seam_binary, skeleton_chains, smooth
from ..timing import StageTimer
from ..types import Detection, Seam
from . import register_method
from .paper import (seam_skeleton, PaperParams, closing_size, draw_lines, edge_offset, fit_overlay, line_records, measure_seam,
                    search_crop, stage_images)

__all__ = ["PaperPlusParams", "ADDITIONS", "detect_paper_plus"]

#: The switches of :class:`PaperPlusParams`, in pipeline order (the ablation's rows).
ADDITIONS = ("edge_cap", "side_bands", "relative_t2", "min_boundary_run", "line_duplicates", "dark_line_rules",
             "convex_subset", "mask_inset", "join_chains", "recentre", "band_acceptance", "end_trimming",
             "tracker_extension", "seam_duplicates")


@dataclass
class PaperPlusParams(PaperParams):
    """The paper's parameters (:class:`pipeline.PaperParams`), one switch per addition, and the additions' own.

    Attributes
    ----------
    hough_beta : float
        Eq. 3's beta, 0.5 here (chosen on the development scenes, as are
        ``side_offset_px``, ``t2_relative``, ``min_dark_fraction`` and
        ``min_relative_contrast``); the published method's is 0.7
        (:class:`pipeline.PaperParams`). :meth:`published` takes the paper's
        values.
    side_offset_px : float
        16 px here, as the published method's (the additions were developed
        with 8, half the 10x10 median's window).
    edge_cap, side_bands, relative_t2, min_boundary_run, line_duplicates, dark_line_rules, convex_subset, \
mask_inset, join_chains, recentre, band_acceptance, end_trimming, tracker_extension, seam_duplicates : bool
        The additions (module docstring); all on by default.
    edge_max_fraction : float
        ``edge_cap``: at most this fraction of pixels is edge.
    t2_relative : float
        ``relative_t2``: threshold on ``d / mean side level``; also the
        margin of the dark-line test.
    min_boundary_fraction : float
        ``min_boundary_run``: shortest boundary run.
    duplicate_fraction : float
        ``line_duplicates``: lines this close to a stronger one are its
        duplicates; also the tolerance of ``convex_subset``.
    mask_inset_fraction : float
        ``mask_inset``: inward erosion of the workpiece.
    join_gap_fraction : float
        ``join_chains``: longest break bridged.
    max_fit_rms_px, min_band_contrast, band_contrast_k, min_dark_fraction, min_relative_contrast : float
        ``band_acceptance``: largest fit RMS; least band depth (grey levels)
        and least multiple of the noise level; fraction of the curve that
        must be dark; fraction of the strongest seam's contrast.
    follow_fraction : float
        ``end_trimming`` and ``tracker_extension``: the band counts as the
        seam's while its contrast is at least this fraction of the seam's
        median (a grain streak in line with the seam past the plates has less).
        Not searched on the development scenes
        (:data:`bogie_sim.trials.devset.SEARCHES` says why).
    """

    hough_beta: float = 0.5
    side_offset_px: float = 16.0
    edge_cap: bool = True
    side_bands: bool = True
    relative_t2: bool = True
    min_boundary_run: bool = True
    line_duplicates: bool = True
    dark_line_rules: bool = True
    convex_subset: bool = True
    mask_inset: bool = True
    join_chains: bool = True
    recentre: bool = True
    band_acceptance: bool = True
    end_trimming: bool = True
    tracker_extension: bool = True
    seam_duplicates: bool = True
    edge_max_fraction: float = 0.06
    t2_relative: float = 0.05
    min_boundary_fraction: float = 0.1
    duplicate_fraction: float = 0.015
    mask_inset_fraction: float = 0.015
    join_gap_fraction: float = 0.04
    max_fit_rms_px: float = 2.0
    min_band_contrast: float = 4.0
    band_contrast_k: float = 3.0
    min_dark_fraction: float = 0.6
    min_relative_contrast: float = 0.3
    follow_fraction: float = 0.5

    def _checks(self) -> list[tuple[bool, str]]:
        return super()._checks() + [
            (all(isinstance(getattr(self, name), bool) for name in ADDITIONS),
             "the switches (" + ", ".join(ADDITIONS) + ") must be true or false"),
            (0.0 < self.edge_max_fraction <= 1.0, "edge_max_fraction must be in (0, 1]"),
            (0.0 <= self.t2_relative < 2.0, "t2_relative must be in [0, 2)"),
            (0.0 <= self.min_dark_fraction <= 1.0, "min_dark_fraction must be in [0, 1]"),
        ]

    @classmethod
    def published(cls, **overrides) -> "PaperPlusParams":
        """The paper's method: every switch off and the paper's parameter values, then ``overrides``."""
        return cls(**{**PaperParams().to_dict(), **{name: False for name in ADDITIONS}, **overrides})

    def switches(self) -> dict[str, bool]:
        """``{addition: on}`` in pipeline order."""
        return {name: getattr(self, name) for name in ADDITIONS}


assert set(ADDITIONS) <= {f.name for f in fields(PaperPlusParams)}


@register_method("paper_plus", PaperPlusParams, "the paper's method with this repository's additions, each a switch")
def detect_paper_plus(rgb: np.ndarray, params: PaperPlusParams | None = None, keep_stages: bool = False) -> Detection:
    """Detect weld seams with the paper's method and the additions switched on in ``params``.

    Parameters
    ----------
    rgb : ndarray, shape (H, W, 3), uint8
    params : PaperPlusParams, optional
        Default: every addition on.
    keep_stages : bool

    Returns
    -------
    Detection
    """
    p = params or PaperPlusParams()
    timer = StageTimer()
    h, w = rgb.shape[:2]
    diagonal = float(np.hypot(h, w))
    stages: dict[str, np.ndarray] = {}
    diag: dict = {"params": p.to_dict(), "additions": p.switches()}

    def finish(found, seams, reason):
        timer.ms["total"] = sum(v for k, v in timer.ms.items())
        return Detection(found=found, method="paper_plus", image_size=(w, h), seams=seams, timings_ms=timer.ms,
                         stages=stages, diagnostics=diag, reason=reason)

    # 1-3. grey (eq. 1), 10x10 median twice, Sobel, adaptive threshold, dilation then erosion
    grey = to_grey(rgb, p.grey_weights)
    timer.lap("grey")
    med = median_passes(grey, p.median_size, p.median_passes, p.median_implementation)
    timer.lap("median")
    magnitude = sobel_magnitude(med)
    timer.lap("sobel")
    offset = edge_offset(magnitude, p.edge_offset_k, p.edge_max_fraction if p.edge_cap else None)
    binary = dilate_erode(adaptive_binary(magnitude, odd_at_least(p.edge_block_fraction * diagonal), offset),
                          p.dilate_erode_size)
    timer.lap("threshold")
    # 4. Hough (eqs. 2-3)
    lines = hough_lines(binary, p.hough_beta, p.hough_theta_step_deg, p.hough_rho_step_px,
                        min_rho_px=max(3.0, p.hough_min_rho_fraction * diagonal), min_theta_deg=p.hough_min_theta_deg,
                        max_lines=p.hough_max_lines)
    timer.lap("hough")
    # 5. background removal (eqs. 4-6) and the additions to it
    table = table_level(med)
    tests = side_line_test(med, binary, lines, p.side_offset_px,
                           p.t2_relative if p.relative_t2 else p.t2,
                           p.min_boundary_fraction * diagonal if p.min_boundary_run else 0.0,
                           p.boundary_break_fraction * diagonal,
                           p.duplicate_fraction * diagonal if p.line_duplicates else 0.0,
                           table, "relative" if p.relative_t2 else "absolute", detail_image=grey,
                           side_bands=p.side_bands, dark_lines=p.dark_line_rules, dark_margin=p.t2_relative)
    if p.convex_subset:
        prune_inconsistent(tests, max(p.side_offset_px, p.duplicate_fraction * diagonal))
    workpiece_poly = boundary_polygon(tests, (h, w), 0.0)
    workpiece_mask = polygon_mask(workpiece_poly, (h, w))
    if p.mask_inset:
        search_mask = polygon_mask(boundary_polygon(tests, (h, w), max(p.mask_inset_fraction * diagonal, p.side_offset_px)),
                                   (h, w))
        # The image border is no seam either: keep the search off it.
        border = max(2, int(p.band_side_px[1]) + 1)
        search_mask[:border] = 0
        search_mask[-border:] = 0
        search_mask[:, :border] = 0
        search_mask[:, -border:] = 0
    else:
        search_mask = workpiece_mask
    timer.lap("background")
    diag["table_level"] = table
    diag["hough"] = line_records(lines, tests)
    diag["n_boundaries"] = int(sum(t.boundary for t in tests))
    if keep_stages:
        stages.update(grey=grey, median=med, binary=binary, hough=draw_lines(rgb, tests),
                      mask=np.maximum(workpiece_mask // 2, search_mask))
        stages["sobel"] = np.clip(magnitude * (255.0 / max(np.percentile(magnitude, 99.5), 1.0)), 0, 255).astype(np.uint8)
    if not search_mask.any():
        return finish(False, [], "the workpiece region left after background removal is empty")

    # 6. smoothing, Sobel, closing, skeleton, on the bounding box of the search region only
    box, grey_crop, smoothed, seam_magnitude, seam_bin, seam_threshold, closing, min_len, skel, chains = \
        seam_skeleton(grey, search_mask, p, diagonal, timer)
    y0, y1, x0, x1 = box
    if p.join_chains:
        # Short pieces may be parts of one seam broken by rust or a faint gap.
        chains = join_chains(chains, p.join_gap_fraction * diagonal)
    diag["seam_threshold"] = seam_threshold
    if keep_stages:
        stage_images(stages, h, w, box, seam_magnitude, seam_bin, skel)

    # 7. polynomial per chain, then the additions that test, trim and extend it
    seams, records = _seams(chains, smoothed, grey_crop, search_mask[y0:y1, x0:x1], closing, min_len, diagonal,
                            np.array([x0, y0], np.float64), p, diag)
    timer.lap("fit")
    diag["candidates"] = records
    diag["rejected"] = [r for r in records if not r["accepted"]]
    if keep_stages:
        stages["fit"] = fit_overlay(rgb, seams)
    if not seams:
        if not chains:
            reason = "no skeleton chain long enough inside the workpiece (no seam edges)"
        else:
            reason = "no candidate passed the checks: " + "; ".join(r["reason"] for r in diag["rejected"][:3])
        return finish(False, [], reason)
    return finish(True, seams, "")


def _seams(chains, smoothed, grey_crop, search_crop_mask, closing, min_len, diagonal, offset_xy, p: PaperPlusParams,
           diag: dict) -> tuple[list[Seam], list[dict]]:
    """Stage 7 with the additions: fit each chain, test, trim, extend; one record per chain."""
    records = []

    def decide(record, accepted, rule, reason):
        record.update(accepted=accepted, rule=rule, reason=reason)

    # Without the acceptance tests a chain must be long enough as it is; with
    # them a shorter one may still grow by extension and is judged at the end.
    shortest = 0.7 * min_len if p.band_acceptance else min_len
    most = 2 * p.max_seams + 2 if p.band_acceptance else p.max_seams
    pool = []
    for k, chain in enumerate(chains):
        record = {"chain": k, "skeleton_px": len(chain)}
        records.append(record)
        if len(chain) < shortest:
            decide(record, False, "too_short", f"skeleton chain {len(chain)} px < {shortest:.0f} px")
        elif len(pool) >= most:
            decide(record, False, "max_seams", f"already {most} longer chains")
        else:
            pool.append((record, chain))

    needs_band_test = p.band_acceptance or p.end_trimming or p.tracker_extension
    threshold = None
    if needs_band_test:
        noise = noise_level(smoothed, search_crop_mask)
        threshold = max(p.min_band_contrast, p.band_contrast_k * noise)
        diag["noise_level"] = noise
        diag["band_threshold"] = threshold
    reach = max(p.band_side_px[1], 2.5 * closing)
    # Phase 1: fit (and test) every chain.
    candidates = []
    for record, chain in pool:
        fit = fit_seam(chain, p.fit_degree, p.fit_max_degree)
        band = band_geometry(fit, smoothed, p.band_core_px, p.band_side_px, reach)
        if p.recentre:
            fit = recentre(fit, smoothed, band, p.fit_degree, p.fit_max_degree)
            record["recentred"] = True
        info = {"degree": fit.degree, "fit_rms_px": fit.residual_rms_px, "kind": fit.kind,
                "skeleton_px": len(chain), "band_width_px": band.width}
        record.update(fit_rms_px=fit.residual_rms_px, band_width_px=band.width)
        if p.band_acceptance and fit.residual_rms_px > p.max_fit_rms_px:
            decide(record, False, "fit_rms", f"fit RMS {fit.residual_rms_px:.2f} px > {p.max_fit_rms_px} px")
            continue
        points = fit.sample(p.output_step_px)
        contrast = dark = None
        if needs_band_test:
            contrast, dark = band_test(smoothed, points, band, threshold)
            dark_fraction = float(dark.mean()) if len(dark) else 0.0
            info.update(band_contrast_median=float(np.median(contrast)), dark_fraction=dark_fraction)
            record.update(band_contrast_median=info["band_contrast_median"], dark_fraction=dark_fraction)
            if p.band_acceptance and dark_fraction < p.min_dark_fraction:
                decide(record, False, "dark_fraction",
                       f"dark band on {dark_fraction:.0%} of the curve < {p.min_dark_fraction:.0%}")
                continue
        candidates.append((record, info, band, points, contrast, dark))
    # Phase 2: the gaps of one workpiece look alike; far weaker bands are texture.
    if p.band_acceptance and candidates:
        strongest = max(c[1]["band_contrast_median"] for c in candidates)
        kept = []
        for c in candidates:
            if c[1]["band_contrast_median"] < p.min_relative_contrast * strongest:
                decide(c[0], False, "relative_contrast", f"band contrast {c[1]['band_contrast_median']:.1f} < "
                       f"{p.min_relative_contrast:.0%} of the strongest seam's {strongest:.1f}")
            else:
                kept.append(c)
        # Strongest first, so that a duplicate is always the weaker copy.
        candidates = sorted(kept, key=lambda c: -c[1]["band_contrast_median"] * len(c[3]))
    # Phase 3: trim, follow the band to its ends, refit, measure the gap.
    seams: list[Seam] = []
    for record, info, band, points, contrast, dark in candidates:
        if len(seams) >= p.max_seams:
            decide(record, False, "max_seams", f"already {p.max_seams} stronger seams")
            continue
        if p.end_trimming or p.tracker_extension:
            # The band goes on with about the seam's own contrast; texture that
            # merely passes the detection threshold does not (a grain streak on
            # the table that continues the seam's line past the plates' end).
            seam_level = float(np.median(contrast[dark])) if dark.any() else 0.0
            follow = max(threshold, p.follow_fraction * seam_level)
        if p.end_trimming:
            lo, hi = trim_ends(contrast, follow)
            record["trimmed_px"] = info["trimmed_px"] = [int(lo), int(len(dark) - hi)]
            points, contrast = points[lo:hi], contrast[lo:hi]
            if len(points) < 4:
                decide(record, False, "trimmed_away", "nothing left after trimming the ends")
                continue
        if p.tracker_extension and len(points) >= 4:
            # Not held to the workpiece mask: a boundary wrongly accepted
            # across the seam (a chord of the curved gap that passed eq. 6)
            # must not cut it short; the contrast rule stops the walk where
            # the gap ends.
            inside_image = np.full(search_crop_mask.shape, 255, np.uint8)
            extended, n_head, n_tail = extend(points, smoothed, inside_image, band, follow, 0.5 * diagonal,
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
                record["extended_px"] = info["extended_px"]
        length = float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())
        if p.band_acceptance and length < min_len:
            decide(record, False, "too_short", f"length {length:.0f} px < {min_len:.0f} px")
            continue
        # The same band found twice (e.g. both edges of a wide gap).
        if p.seam_duplicates and any(overlap(points, s.points_px - offset_xy, 2 * band.core) > 0.5 for s in seams):
            decide(record, False, "duplicate_seam", "duplicate of a stronger seam")
            continue
        if p.band_acceptance:
            rule, why = "band_accepted", (f"dark below both sides on {info['dark_fraction']:.0%} of the curve, "
                                          f"fit RMS {info['fit_rms_px']:.2f} px, length {length:.0f} px")
        else:
            rule, why = "skeleton_chain", f"skeleton chain of {len(points)} points: a seam (no acceptance test on)"
        decide(record, True, rule, why)
        info["rule"] = rule
        seams.append(measure_seam(points, grey_crop, band.side, offset_xy, info))
    seams.sort(key=lambda s: -s.length_px)
    for record in records:
        record.setdefault("accepted", False)
        record.setdefault("rule", "not_reached")
        record.setdefault("reason", "")
    return seams, records
