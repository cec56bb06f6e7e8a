"""A learned seam detector: a small U-Net finds the gap, classic stages measure it.

1. where isolated extreme pixels are many (:mod:`pipeline.stages.impulse`),
   a 3x3 median first; the frame reduced (area averaging) to the network's scale, its long side
   ``input_side_px``, normalised (:mod:`pipeline.methods.learned_input`);
2. the U-Net (ONNX Runtime, one thread; weights trained only on the
   testbed's renders, ``weights/seam_unet.md``) gives each pixel's
   probability of being gap;
3. the mask (probability above ``threshold``) is thinned to ordered chains
   and joined across breaks (:mod:`pipeline.stages.skeleton`); the few
   with the most probability along them are candidates;
4. at full resolution, as ``robust`` does: a robust P-spline through the
   chain (:mod:`pipeline.stages.spline`), profiles along its normals
   averaged over a few neighbours, the gap's two edges to sub-pixel
   (:mod:`pipeline.stages.gap_edges`), the centre between them, a new
   spline, twice; the candidate whose band is most a slot (its floor far
   below the darker flank, on most of its length) is the seam: the network
   also marks plates' outer edges;
5. the gap width between the two sub-pixel edges where they were located;
   elsewhere from the mask's edges: the network's probability sampled
   along each normal, its 0.5 crossings either side of the centre, less
   the one network pixel by which the band of pixels a gap touches (the
   training target) is wider than the gap;
6. "no seam" when no chain is long enough or sure enough (mean probability
   along it below ``min_mean_probability``), or the best is no slot
   (``min_relative_depth``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np

from ..stages.gap_edges import locate_gap_edges, smooth_along
from ..stages.grey import to_grey
from ..stages.impulse import remove_impulses
from ..stages.profile import normal_profiles
from ..stages.skeleton import join_chains, skeleton_chains
from ..stages.spline import fit_spline_curve
from ..types import Detection, start_detection, Seam, ends_at_border, start_first
from . import MethodParams, register_method
from .learned_input import net_scale, normalise, pad_to_multiple, reduce_image

__all__ = ["LearnedParams", "detect_learned", "segment", "SHIPPED_WEIGHTS"]

SHIPPED_WEIGHTS = Path(__file__).with_name("weights") / "seam_unet.onnx"


@dataclass
class LearnedParams(MethodParams):
    """Parameters of the learned method.

    Attributes
    ----------
    weights : str
        ONNX file of the segmenter; "" (the default): the shipped weights
        (``pipeline/methods/weights/seam_unet.onnx``).
    input_side_px : int
        Long side of the network's input (the scale it was trained at).
    threshold : float
        Probability above which a pixel is gap.
    min_seam_fraction : float
        Shortest seam reported, fraction of the image diagonal.
    min_mean_probability : float
        Least mean probability along the seam's chain.
    join_gap_fraction : float
        Chains continuing each other across a break up to this long (fraction of the diagonal) are joined.
    grey_weights : (float, float, float)
        R, G, B weights of the grey image the edges are located on (paper eq. 1).
    smoothing_fraction : float
        Bends of the seam shorter than this fraction of the diagonal are smoothed out.
    profile_step_px : float
        Spacing of the profiles across the seam (full-resolution px).
    along_window : int
        Profiles averaged along the seam before the edges are located (odd).
    refine_passes : int
        Locate-and-refit passes.
    max_half_width_px : float
        Widest half gap looked for, in network pixels (scaled to the frame).
    min_valid_fraction : float
        Fraction of the profiles where the edge pair must be found for the
        sub-pixel centre to replace the network's.
    truncation_margin_px : float
        A seam's end within this of the border is reported as cut by the frame.
    max_candidates : int
        Chains refined (most probability first); the one whose band is most
        a slot (floor far below its darker flank) is the seam.
    min_relative_depth : float
        ... and its floor must be at least this fraction below the darker
        flank (median along it): a plate's outer edge, which the network also
        marks, is a shallower band (0.17-0.20 on the seam-free frame of
        ``tests/data/learned``, 0.28-0.47 on validation seams).
    impulse_fraction : float
        Above this fraction of isolated extreme pixels the network sees the
        frame through a 3x3 median.
    """

    weights: str = ""
    input_side_px: int = 320
    threshold: float = 0.5
    min_seam_fraction: float = 0.12
    min_mean_probability: float = 0.6
    join_gap_fraction: float = 0.03
    grey_weights: tuple[float, float, float] = (0.3, 0.6, 0.1)
    smoothing_fraction: float = 0.03
    profile_step_px: float = 2.0
    along_window: int = 7
    refine_passes: int = 2
    max_half_width_px: float = 3.0
    min_valid_fraction: float = 0.3
    truncation_margin_px: float = 4.0
    max_candidates: int = 4
    min_relative_depth: float = 0.22
    impulse_fraction: float = 0.002

    def __post_init__(self):
        self._require([
            (self.input_side_px >= 32 and self.input_side_px % 16 == 0, "input_side_px must be a multiple of 16, at least 32"),
            (0.0 < self.threshold < 1.0, "threshold must be in (0, 1)"),
            (0.0 < self.min_seam_fraction < 1.0, "min_seam_fraction must be in (0, 1)"),
            (0.0 <= self.min_mean_probability < 1.0, "min_mean_probability must be in [0, 1)"),
            (self.join_gap_fraction >= 0.0, "join_gap_fraction must be >= 0"),
            (len(tuple(self.grey_weights)) == 3, "grey_weights must be 3 numbers (R, G, B)"),
            (self.smoothing_fraction > 0.0, "smoothing_fraction must be > 0"),
            (self.profile_step_px > 0.0, "profile_step_px must be > 0"),
            (self.along_window >= 1 and self.along_window % 2 == 1, "along_window must be an odd integer >= 1"),
            (self.refine_passes >= 0, "refine_passes must be >= 0"),
            (self.max_half_width_px > 0.0, "max_half_width_px must be > 0"),
            (0.0 <= self.min_valid_fraction <= 1.0, "min_valid_fraction must be in [0, 1]"),
            (self.truncation_margin_px >= 0.0, "truncation_margin_px must be >= 0"),
            (self.max_candidates >= 1, "max_candidates must be >= 1"),
            (0.0 <= self.min_relative_depth < 1.0, "min_relative_depth must be in [0, 1)"),
            (0.0 <= self.impulse_fraction <= 1.0, "impulse_fraction must be in [0, 1]"),
        ])
        if self.weights and not Path(self.weights).is_file():
            raise ValueError(f"weights: no such ONNX file {self.weights!r}")


@lru_cache(maxsize=4)
def _session(path: str):
    """One ONNX Runtime session per weights file, one thread (a sweep runs one detection per worker)."""
    import onnxruntime as ort

    options = ort.SessionOptions()
    options.intra_op_num_threads = 1
    options.inter_op_num_threads = 1
    options.log_severity_level = 3
    return ort.InferenceSession(path, options, providers=["CPUExecutionProvider"])


def segment(rgb: np.ndarray, input_side_px: int = 320, weights: str = "") -> tuple[np.ndarray, float]:
    """The network's gap probability on the reduced frame, and the reduction factor.

    Returns
    -------
    prob : ndarray, shape (h, w), float32
        Probability that each pixel of the reduced image is gap.
    scale : float
        Reduced over full size (the reduced image's pixel ``(u, v)`` is the
        frame's ``((u + 0.5) / scale - 0.5, (v + 0.5) / scale - 0.5)``).
    """
    scale = net_scale((rgb.shape[1], rgb.shape[0]), input_side_px)
    small = reduce_image(rgb, scale)
    x = pad_to_multiple(normalise(small))
    logit = _session(weights or str(SHIPPED_WEIGHTS)).run(None, {"image": x[None]})[0][0, 0]
    h, w = small.shape[:2]
    # The scale actually applied (sides are rounded to whole pixels).
    scale = w / float(rgb.shape[1])
    return (1.0 / (1.0 + np.exp(-logit[:h, :w]))).astype(np.float32), scale


def _mask_widths(prob: np.ndarray, scale: float, points: np.ndarray, normals: np.ndarray, reach: float) -> np.ndarray:
    """Gap width (frame px) at each point from the mask's edges: the 0.5 crossings of the probability along the normal.

    NaN where the probability at the centre is below 0.5.
    """
    step = 0.25
    offsets = np.arange(-reach, reach + 1e-9, step)
    where = points[:, None, :] + offsets[None, :, None] * normals[:, None, :]
    small = (where + 0.5) * scale - 0.5
    values = cv2.remap(prob, small[..., 0].astype(np.float32), small[..., 1].astype(np.float32),
                       cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    centre = len(offsets) // 2
    below = values < 0.5
    index = np.arange(len(offsets))
    # The last sample below 0.5 before the centre and the first after it, per profile.
    a = np.where(below[:, :centre], index[:centre], -1).max(axis=1)
    b = np.where(below[:, centre + 1:], index[centre + 1:], len(offsets)).min(axis=1)
    ok = (~below[:, centre]) & (a >= 0) & (b < len(offsets))
    widths = np.full(len(points), np.nan)
    if ok.any():
        rows = np.flatnonzero(ok)
        va, va1 = values[rows, a[ok]], values[rows, a[ok] + 1]
        vb, vb1 = values[rows, b[ok]], values[rows, b[ok] - 1]
        # Linear interpolation of each crossing between the samples either side of it.
        lo = offsets[a[ok]] + step * (0.5 - va) / np.maximum(va1 - va, 1e-6)
        hi = offsets[b[ok] - 1] + step * (vb1 - 0.5) / np.maximum(vb1 - vb, 1e-6)
        widths[rows] = hi - lo
    return widths


def _candidate_chains(prob: np.ndarray, p: LearnedParams) -> tuple[list, int]:
    """The long chains of the thresholded mask, most probability along them first: ``[(chain, mean), ...]``."""
    h, w = prob.shape
    diagonal = float(np.hypot(h, w))
    min_len = p.min_seam_fraction * diagonal
    mask = (prob > p.threshold).astype(np.uint8)
    _, chains = skeleton_chains(mask, 0.5 * min_len, 0.25 * min_len, max_paths=16)
    chains = join_chains(chains, p.join_gap_fraction * diagonal)
    found = []
    for chain in chains:
        length = float(np.linalg.norm(np.diff(chain, axis=0), axis=1).sum()) if len(chain) > 1 else 0.0
        if length < min_len:
            continue
        values = prob[np.clip(np.rint(chain[:, 1]).astype(int), 0, h - 1),
                      np.clip(np.rint(chain[:, 0]).astype(int), 0, w - 1)]
        found.append((float(values.sum()), chain, float(values.mean())))
    found.sort(key=lambda f: -f[0])
    return [(chain, mean) for _, chain, mean in found], len(chains)


@dataclass
class _Refined:
    curve: object
    valid_fraction: float
    relative_depth: float
    mean_probability: float
    t: np.ndarray  # curve parameters of the last located profiles
    edge_width: np.ndarray  # the gap's width between the sub-pixel edges there (NaN: not located)

    @property
    def score(self) -> float:
        # A gap is a slot: its floor far below the darker of its two flanks. A plate's outer
        # edge or its shadow on the table, which the network also marks, is a step or a shallow band.
        return self.mean_probability * np.sqrt(self.valid_fraction) * max(self.relative_depth, 0.0)


def _refine(grey: np.ndarray, chain: np.ndarray, mean_prob: float, scale: float, p: LearnedParams) -> _Refined:
    """The chain at full resolution: spline, sub-pixel edge pairs along its normals, the centre between them, refit."""
    h0, w0 = grey.shape
    smoothing = p.smoothing_fraction * float(np.hypot(h0, w0))
    points = (chain + 0.5) / scale - 0.5
    curve = fit_spline_curve(points[::2] if len(points) >= 16 else points, smoothing_px=smoothing)
    # Search within a network pixel and a half of the chain; edges up to max_half_width network px away.
    net_px = 1.0 / scale
    search = max(2.0, 1.5 * net_px)
    half_width = max(2.0, p.max_half_width_px * net_px)
    side = max(3.0, 2.0 * net_px)
    valid_fraction, depth = 0.0, 0.0
    located_t, located_w = np.zeros(0), np.zeros(0)
    for _ in range(max(1, p.refine_passes)):
        pts, t = curve.sample(p.profile_step_px)
        normals = curve.normal(t)
        offsets, raw = normal_profiles(grey, pts, normals, search + half_width + side, 0.5)
        edges = locate_gap_edges(offsets, smooth_along(raw, min(p.along_window, len(raw) // 2 * 2 + 1 or 1)),
                                 search, half_width, side)
        valid = edges.valid & (np.abs(edges.centre) <= search)
        valid_fraction = float(valid.mean()) if len(valid) else 0.0
        located_t, located_w = t, np.where(valid, edges.width, np.nan)
        if valid.any():
            darker = np.minimum(edges.left_level[valid], edges.right_level[valid])
            depth = float(np.median((darker - edges.floor[valid]) / np.maximum(darker, 1.0)))
        if p.refine_passes == 0 or valid_fraction < p.min_valid_fraction or valid.sum() < 4:
            break  # the network's line is kept: the grey profile shows no clear edge pair here
        moved = pts[valid] + edges.centre[valid, None] * normals[valid]
        curve = fit_spline_curve(moved, weights=np.maximum(edges.depth[valid], 1e-3), smoothing_px=smoothing)
    return _Refined(curve, valid_fraction, depth, mean_prob, located_t, located_w)


@register_method("learned", LearnedParams, "U-Net gap segmentation (trained on testbed renders), sub-pixel edge pair, spline")
def detect_learned(rgb: np.ndarray, params: LearnedParams | None = None, keep_stages: bool = False) -> Detection:
    """Detect the weld seam with the learned segmenter and the classic sub-pixel refinement.

    Parameters
    ----------
    rgb : ndarray, shape (H, W, 3), uint8
    params : LearnedParams, optional
    keep_stages : bool
        Keep the stage images (``01_probability``, ``02_mask``, ``03_fit``).

    Returns
    -------
    Detection
        ``found=False`` with a reason when the network finds no seam.
    """
    p = params or LearnedParams()
    h0, w0 = rgb.shape[:2]
    timer, stages, diag, finish = start_detection("learned", rgb, p)

    raw = to_grey(rgb, p.grey_weights)
    grey, impulses = remove_impulses(raw)
    # Isolated extreme pixels (dead pixels, spatter, salt-and-pepper) are no part of a seam, and
    # the network never saw them: where there are more than a few, it sees the image through a
    # 3x3 median (replacing only the pixels found leaves their lighter neighbours as lines).
    seen = cv2.medianBlur(rgb, 3) if impulses.fraction > p.impulse_fraction else rgb
    prob, scale = segment(seen, p.input_side_px, p.weights)
    timer.lap("network")
    chains, n_chains = _candidate_chains(prob, p)
    diag.update(scale=scale, n_chains=n_chains, gap_fraction=float((prob > p.threshold).mean()))
    if keep_stages:
        stages["01_probability"] = cv2.resize(np.rint(prob * 255).astype(np.uint8), (w0, h0),
                                              interpolation=cv2.INTER_LINEAR)
        stages["02_mask"] = cv2.resize(((prob > p.threshold) * 255).astype(np.uint8), (w0, h0),
                                       interpolation=cv2.INTER_NEAREST)
    timer.lap("chains")
    if not chains:
        return finish(False, [], "no seam: the network's gap mask holds no line long enough")
    sure = [(c, m) for c, m in chains if m >= p.min_mean_probability]
    if not sure:
        return finish(False, [], f"no seam: mean gap probability along the best line {chains[0][1]:.2f} "
                                 f"< {p.min_mean_probability:.2f}")
    refined = [_refine(grey, c, m, scale, p) for c, m in sure[: p.max_candidates]]
    diag["candidates"] = [{"mean_probability": r.mean_probability, "edge_valid_fraction": r.valid_fraction,
                           "relative_depth": r.relative_depth, "score": float(r.score)} for r in refined]
    best = max(refined, key=lambda r: r.score)
    if best.relative_depth < p.min_relative_depth:
        return finish(False, [], f"no seam: the network's best line is no slot (its floor {best.relative_depth:.0%} "
                                 f"below the darker flank < {p.min_relative_depth:.0%}): a plate's edge or a shadow")
    curve, mean_prob, valid_fraction = best.curve, best.mean_probability, best.valid_fraction
    net_px = 1.0 / scale
    half_width = max(2.0, p.max_half_width_px * net_px)
    timer.lap("refine")
    out_pts, t = curve.sample(1.0)
    # The spline is not let out of the frame (its ends extrapolate the last knots).
    inside = (out_pts[:, 0] >= 0) & (out_pts[:, 1] >= 0) & (out_pts[:, 0] <= w0 - 1) & (out_pts[:, 1] <= h0 - 1)
    out_pts, t = out_pts[inside], t[inside]
    if len(out_pts) < 2:
        return finish(False, [], "no seam: the refined line lies outside the frame")
    # The network marks the pixels the gap touches (its training target): on average one of its
    # pixels wider than the gap, taken off here.
    mask_widths = _mask_widths(prob, scale, out_pts, curve.normal(t), half_width + net_px) - net_px
    mask_widths[mask_widths <= 0] = np.nan
    # Where the grey profile shows the gap's two edges, their sub-pixel distance is the width:
    # the network's band, learned at a quarter of a 1280x960 frame's resolution, is wider than
    # the gap by up to a few of its pixels; elsewhere the mask's.
    edge_widths = np.interp(t, best.t, best.edge_width, left=np.nan, right=np.nan) if len(best.t) > 1 else mask_widths
    widths = np.where(np.isfinite(edge_widths), edge_widths, mask_widths)
    good = np.isfinite(widths)
    fill = float(np.median(widths[good])) if good.any() else float(net_px)
    widths = np.where(good, widths, fill)
    timer.lap("width")
    truncated = ends_at_border(out_pts, (w0, h0), p.truncation_margin_px)
    if (out_pts[-1, 0], out_pts[-1, 1]) < (out_pts[0, 0], out_pts[0, 1]):
        truncated = truncated[::-1]
    out_pts, widths = start_first(out_pts, widths)
    info = {"mean_probability": mean_prob, "edge_valid_fraction": valid_fraction,
            "edge_width_fraction": float(np.isfinite(edge_widths).mean()),
            "relative_depth": best.relative_depth,
            "width_median_px": float(np.median(widths)), "width_found_fraction": float(good.mean()),
            "residual_rms_px": float(curve.residual_rms_px), "impulses": impulses.to_dict()}
    confidence = float(np.clip(mean_prob, 0.0, 1.0))
    seam = Seam(out_pts, widths, info, confidence=confidence, truncated=truncated)
    if keep_stages:
        overlay = rgb.copy()
        pts = np.rint(out_pts * 4).astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(overlay, [pts], False, (255, 40, 40), 1, cv2.LINE_AA, shift=2)
        stages["03_fit"] = overlay
    return finish(True, [seam], "")
