"""`robust`'s junction pass: a tee's seam where the wall meets the plate, with no dark line to follow.

The valley filter finds a gap by its dark band. At a tee whose root gap is
closed or narrower than the blur, the camera sees only a *step* from the lit
plate to the wall's face, and plates' outer edges, shadows and rust borders
are steps too. With a camera and the seam plane
(:class:`pipeline.plane.SeamPlane`) a junction is told by what stands on it:

- the wall rises from the line along the image's vertical (``up_px``) and
  its top edge runs along it at one height (any height: a platband's is not
  known), found on at least ``junction_wall_share`` of the line;
- a plate's outer edge is the top of its side face, whose foot is at the
  table: an edge at the seam plane's height below the line along
  ``junction_face_share`` of it refuses it (and the face's top that high
  above the crease at its foot);
- the wall's top and the junction are corners of cut steel, equally sharp;
  a shadow's border on the table, with the plate's top edge above it, has
  the lamp's penumbra (``max_sharpness_ratio``), and the junction is no
  softer than the image's cut edges (``junction_max_line_softness``: a
  plate's side face and its shadow before it are one dark band, whose
  border reads as a junction and the plate's top edge as the wall's top).

Steps (:mod:`pipeline.stages.junction`): Canny chains of the working image,
relative to its own gradient level; per chain at the fine scale, profiles
across a robust spline, the step located to sub-pixel (or, where a root gap
is resolved, the notch's centre), a second fit, the longest run where the
step holds its sign and size. Runs only where the valley pass found no seam
(``junction_search``), and only with a camera: without one nothing tells a
wall from the plate's own far edge.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

from ..stages.gap_edges import smooth_along
from ..stages.junction import StepProfile, locate_steps, step_edge_chains, vertical_edge_at, vertical_edge_share
from ..stages.profile import normal_profiles, normals_of
from ..stages.spline import fit_spline_curve
from ..types import ends_at_border
from ..units import MM
from .robust import _close_runs, _longest_inside, _longest_through, _polyline_length, _runs, _to_peak

__all__ = ["junction_candidates", "step_extensions"]

LEVEL_SPAN_PX = 16.0
# A chain's step must hold on the screen (every 4 px, within side_px) along this share of the least
# length. The later measure counts the line from its first to its last point where the step holds,
# across breaks, so it can be longer than the screen's count; no junction accepted on the
# development and judging sets had under 1.1 of the least length on the screen, and every chain
# under 0.8 that went on was refused later for its length or another reason.
SCREEN_LENGTH_SHARE = 0.8


def _locate(grey, curve, t, plane, fine, side_px, notch_depth, along_window):
    """Points on the step along ``curve`` at ``t``: positions, normals (turned towards +Z with a
    plane; the curve's own without), the step on each."""
    points, normals = curve.evaluate(t), curve.normal(t)
    # The wall is on the side the vertical points to: the normals are turned towards it.
    if plane is not None:
        up = plane.up_px(points, fine)
        if np.nanmedian(np.sum(normals * up, axis=1)) < 0:
            normals = -normals
    # The levels are medians beyond +-side_px: over twice that again, but no more than
    # LEVEL_SPAN_PX (a level is a median of that many samples already; where the widest root
    # gap makes side_px 30 px, three times it cost a profile of 380 samples).
    offsets, profiles = normal_profiles(grey, points, normals, side_px + min(2.0 * side_px, LEVEL_SPAN_PX), 0.5)
    return points, normals, locate_steps(offsets, smooth_along(profiles, along_window), side_px, notch_depth)


def _holds(located, sign: float, min_step: float, within_px: float = 2.0) -> np.ndarray:
    """Where the step is there: found, of the line's sign and height, within ``within_px`` of the fitted line."""
    return np.isfinite(located.centre) & (sign * located.step >= min_step) & (np.abs(located.centre) <= within_px)


def _follow_ends(grey, curve, args, min_step, bridge, smoothing_px, level_tolerance, passes: int = 6,
                 min_growth_px: float = 0.0):
    """Carry the line on past each end of its chain while the step holds (Canny breaks a chain where
    texture crosses it, and a short chain's spline is refitted as it grows). Never beyond the image;
    a side's level more than three times its own spread along the chain (at least ``level_tolerance``)
    from its median ends it. Passes stop once one adds less than ``min_growth_px`` in all."""
    h, w = grey.shape
    for _ in range(passes):
        lo, hi = curve.t_range
        reach = max(20.0, 0.1 * (hi - lo))
        t = np.arange(lo - reach, hi + reach, 1.0)
        points, normals, located = _locate(grey, curve, t, *args)
        own = (t >= lo) & (t <= hi)
        sign = np.sign(np.nanmedian(located.step[own]))
        inside = (points[:, 0] >= 0) & (points[:, 0] <= w - 1) & (points[:, 1] >= 0) & (points[:, 1] <= h - 1)
        # Within a pixel of the extrapolated line: the step's position is good to a fraction of
        # one, and more would let the line walk into the wall's texture over the passes.
        valid = _holds(located, sign, min_step, 1.0) & inside
        # Past the plates' end another edge may go on (the table's against a wall's end face): the
        # line is carried on only while both sides keep their own levels along it.
        for level in (located.near_level, located.far_level):
            centre = np.median(level[own])
            spread = max(1.4826 * np.median(np.abs(level[own] - centre)), level_tolerance)
            valid &= np.abs(level - centre) <= 3.0 * spread
        middle = int(np.searchsorted(t, 0.5 * (lo + hi)))
        run = next(((a, b) for a, b in _runs(_close_runs(valid, bridge)) if a <= middle < b), None)
        if run is None:
            return curve
        idx = run[0] + np.flatnonzero(valid[run[0]:run[1]])
        if len(idx) < 8 or (t[idx[0]] >= lo - 1.0 and t[idx[-1]] <= hi + 1.0):
            return curve
        keep = np.zeros(len(t), bool)
        keep[idx[0]: idx[-1] + 1] = valid[idx[0]: idx[-1] + 1]
        curve = fit_spline_curve(points[keep] + located.centre[keep, None] * normals[keep], smoothing_px=smoothing_px)
        if max(0.0, lo - t[idx[0]]) + max(0.0, t[idx[-1]] - hi) < min_growth_px:
            break
    return curve


def step_extensions(grey, curve, ends, side_px, notch_depth, along_window, min_step, bridge, smoothing_px,
                    passes: int = 40):
    """Where a seam's band fades before its ends, the step between its two plates may go on.

    Two plates of different finish or light meet along the seam: where the gap closes (or
    narrows below the blur) the dark band fades, but the boundary between the plates' levels
    is still there, as a tee's junction is. The step across ``curve`` (a band seam's fitted
    centre line, ``grey`` px; ``ends``: the seam's first and last points on it) is followed
    past both ends as a junction's is
    (:func:`_follow_ends`: within a pixel of the extrapolated line, both sides at their own
    levels, never past the image); nothing is added unless the step holds its sign and
    ``min_step`` height along the band itself. Each piece ends where either side's mean level
    over the profile's side window (``2 side_px + 1`` samples) ahead differs from the one
    behind by more than three times that level's spread along the band (at least
    ``notch_depth``): a plate's end, where a drift of the light moves it little.

    Returns
    -------
    head, tail : ndarray, shape (K, 2)
        Points (1 px apart, ``grey`` px) before the curve's start and after its end, in the
        curve's order; empty where the step does not go on.
    ended : list of bool
        For the start and the end: whether both sides' levels step where the piece stops
        (within a side window of each other), the two plates' end.
    """
    empty = np.zeros((0, 2))
    args = (None, 1, side_px, notch_depth, along_window)
    # Each pass reaches a tenth of the line's length (20 px at least) past its ends: as many as a
    # seam across the whole frame needs.
    # (Each pass costs the profiles of the whole line: once one adds less than the side window
    # the levels are read beyond, the step has ended.)
    followed = _follow_ends(grey, curve, args, min_step, bridge, smoothing_px, notch_depth, passes,
                            side_px)
    if followed is curve:
        return empty, empty, [False, False]
    # Sampled a side window past the followed line's ends too: where it stops, whether both
    # plates' levels step there is read across the stop.
    persist = 2 * int(side_px) + 1
    lo, hi = followed.t_range
    samples, t = followed.sample(1.0, (lo - persist, hi + persist))
    followed_here = (t >= lo - 0.5) & (t <= hi + 0.5)
    near = [int(np.argmin(np.linalg.norm(samples - e, axis=1))) for e in ends]
    if near[0] > near[1]:
        samples, t, followed_here = samples[::-1], t[::-1], followed_here[::-1]
        near = [len(samples) - 1 - near[0], len(samples) - 1 - near[1]]
    # A plate's level drifts slowly along it (the light falls off) and changes at once where it
    # ends (a wall's end face, the table): each piece stops where either side's level steps, over
    # a profile's side window, by more than its texture's spread along the band allows.
    _, _, located = _locate(grey, followed, t, *args)
    pieces, ended = [], [False, False]
    for end, k in enumerate(near):
        # The followed line passes through the band's own end (within the pixel it is held to);
        # an end that is not on it (carried on elsewhere) gets nothing.
        if np.linalg.norm(samples[k] - ends[end]) > 1.5:
            pieces.append(empty)
            continue
        # Indices from inside the band's last stretch outwards past its end.
        order = np.arange(min(len(t) - 1, k + persist - 1), -1, -1) if end == 0 else np.arange(max(0, k - persist + 1), len(t))
        first = int(np.flatnonzero(order == k)[0]) + 1
        outward = followed_here[order[first:]]
        reach = int(np.argmin(outward)) if not outward.all() else len(outward)
        if reach == 0:
            pieces.append(empty)
            continue
        steps, changes = [], []
        for level in (located.near_level, located.far_level):
            along = level[near[0]: near[1] + 1]
            spread = max(3.0 * 1.4826 * np.median(np.abs(along - np.median(along))), notch_depth)
            seq = level[order]
            # At each sample outwards, the mean over a side window's length after it against the
            # one before: a drift moves it by its slope times the window, a plate's end by its step.
            change = np.array([abs(seq[j: j + persist].mean() - seq[max(0, j - persist): j].mean())
                               for j in range(first, len(seq))])
            steps.append(change > spread)
            changes.append(change / spread)
        either = steps[0] | steps[1]
        stop = int(np.argmax(either)) if either.any() else reach
        if stop < reach:
            # The step itself is where the change peaks (the windows straddle it), not where it
            # first exceeds the spread (half a window before).
            stop = _to_peak(np.maximum(changes[0], changes[1]), stop)
        stop = min(stop, reach)
        piece = samples[order[first: first + stop]]
        pieces.append(piece[::-1] if end == 0 else piece)
        # Both plates end there: both sides step within a side window of the stop.
        window = slice(max(0, stop - persist), stop + persist + 1)
        ended[end] = bool(steps[0][window].any() and steps[1][window].any())
    return pieces[0], pieces[1], ended


def _screened(grey, chain, args, min_step, smoothing_px, min_len: float, screen_px: float = 4.0):
    """A spline through the chain, and the step's positions read every ``screen_px`` along it where
    the step holds (within ``side_px`` of the line, of the line's sign and height): ``(curve, on_step)``.

    None where it holds along less than ``SCREEN_LENGTH_SHARE`` of ``min_len``: the chain cannot
    become a junction that long (the later measures hold it to within 2 px, and it is not carried
    on before its length is judged), found at a quarter of the cost of refining it."""
    curve = fit_spline_curve(chain, smoothing_px=smoothing_px)
    t = np.arange(curve.t_range[0], curve.t_range[1], screen_px)
    if len(t) < 8:
        return None
    points, normals, located = _locate(grey, curve, t, *args)
    holds = _holds(located, np.sign(np.nanmedian(located.step)), min_step, args[2])
    if holds.sum() * screen_px < SCREEN_LENGTH_SHARE * min_len:
        return None
    return curve, points[holds] + located.centre[holds, None] * normals[holds]


def _refined(grey, curve, args, min_step, smoothing_px, passes: int = 2):
    """``curve`` fitted twice again through the step's own positions (a better line to measure
    across than the chain's pixels); None when the step is not there."""
    side_px = args[2]
    for _ in range(passes):
        t = np.arange(curve.t_range[0], curve.t_range[1], 1.0)
        if len(t) < 8:
            return None
        points, normals, located = _locate(grey, curve, t, *args)
        sign = np.sign(np.nanmedian(located.step))
        valid = _holds(located, sign, min_step, side_px)
        if valid.sum() < 8:
            return curve
        curve = fit_spline_curve(points[valid] + located.centre[valid, None] * normals[valid], smoothing_px=smoothing_px)
    return curve


@dataclass
class _Line:
    """The step measured along a fitted curve, over its longest run."""

    points: np.ndarray  # (N, 2) the junction's positions over the run
    keep: np.ndarray  # (N,) bool: the step holds there
    located: StepProfile  # the profiles' measures over the run
    sign: float
    length: float = field(init=False)  # px, along the points where the step holds

    def __post_init__(self):
        self.length = _polyline_length(self.points[self.keep])

    def part(self, sel: slice) -> "_Line":
        """The line over ``sel`` of its samples."""
        return _Line(self.points[sel], self.keep[sel], _part(self.located, sel), self.sign)

    def summary(self) -> dict:
        keep, located = self.keep, self.located
        return {"length_px": self.length, "step_median": float(np.median(np.abs(located.step[keep]))),
                "step_sign_share": float(np.mean(np.sign(located.step) == self.sign)),
                "valid_fraction": float(keep.mean()), "notch_share": float(located.notch[keep].mean()),
                "width_median_px": float(np.median(located.width[keep]))}


def _part(located: StepProfile, sel: slice) -> StepProfile:
    """The profiles' measures over ``sel`` of them."""
    return StepProfile(**{f.name: getattr(located, f.name)[sel] for f in fields(StepProfile)})


def _measured(grey, curve, args, min_step, bridge) -> "_Line | None":
    """The step along ``curve``, cut to its longest run (breaks up to ``bridge`` samples bridged)."""
    t = np.arange(curve.t_range[0], curve.t_range[1], 1.0)
    if len(t) < 8:
        return None
    points, normals, located = _locate(grey, curve, t, *args)
    sign = float(np.sign(np.nanmedian(located.step)))
    valid = _holds(located, sign, min_step)
    run = _longest_through(valid, np.ones(len(valid), bool), bridge)
    if run is None:
        return None
    sel = slice(*run)
    keep = valid[sel]
    if keep.sum() < 2:
        return None
    pts = points[sel] + np.nan_to_num(located.centre[sel])[:, None] * normals[sel]
    return _Line(pts, keep, _part(located, sel), sign)


def _where_the_wall_stands(grey, plane, line: "_Line", wall_mm: float, edge_threshold: float, side_px: float,
                           scale: float, bridge: int) -> "_Line":
    """``line`` cut to its longest stretch where the wall's top edge is at ``wall_mm`` above it (or out of view).

    Breaks of up to ``bridge`` samples are bridged, as the step's own are
    (texture hides the edge here and there: a wall is accepted on
    ``junction_wall_share`` of its line); ``line`` unchanged where the edge
    is found nowhere.
    """
    pts, keep = line.points, line.keep
    walled = np.zeros(len(pts), bool)
    edge, seen = vertical_edge_at(grey, plane, pts[keep], wall_mm, edge_threshold, 2.0 * side_px, scale=scale)
    walled[keep] = edge | ~seen  # where the wall's top is out of view, nothing says the wall ends
    run = _longest_through(walled, keep, bridge)
    if run is None:
        return line
    return line.part(slice(*run))


def _step_widths(grey, plane, probe, line, wall_mm, side_px, ctx) -> tuple[float, float]:
    """The widths of the line's step and of the wall's top edge found above it: ``(line, top)``,
    px (each step's height over its steepest slope, medians along each; the top's NaN where it
    is not measured)."""
    own = float(np.nanmedian(line.located.spread[line.keep]))
    world = plane.camera.pixel_to_plane((probe + 0.5) * ctx.fine - 0.5, plane.z_m)
    top = (plane.camera.project(world + np.array([0.0, 0.0, wall_mm * MM])) + 0.5) / ctx.fine - 0.5
    if len(top) < 4 or not np.isfinite(top).all():
        return own, float("nan")
    offsets, profiles = normal_profiles(grey, top, normals_of(top), 3.0 * side_px, 0.5)
    # Side windows a third as wide as the junction's: the top edge has the wall on one side and,
    # close beyond, the wall's top face.
    return own, float(np.nanmedian(locate_steps(offsets, profiles, side_px / 3.0, ctx.threshold).spread))


def junction_candidates(ctx) -> tuple[list, list]:
    """Junction seams of one image: ``(candidates, rejected)`` in the form of ``robust``'s chains.

    Parameters
    ----------
    ctx : robust's ``_Context``
        The fine image, the working image and its factor, thresholds, the
        plane (required: without one, nothing is returned).

    Returns
    -------
    candidates : list of (score, points, width, info)
        Fine-image pixels; ``info["kind"] == "junction"``.
    rejected : list of dict
        ``{"reason": ..., "sample_px": ...}`` per chain refused.
    """
    p, grey, plane = ctx.p, ctx.grey, ctx.plane
    if plane is None or not p.junction_search:
        return [], []
    factor, diagonal, min_len = ctx.factor, ctx.diagonal, ctx.min_len
    edges = step_edge_chains(ctx.small, min_len / factor, p.join_gap_fraction * diagonal / factor,
                             high_k=p.junction_high_k, low_k=p.junction_low_k)
    # Profiles reach three times side_px across; the step's two levels are read beyond side_px,
    # which is at least the widest root gap (max_gap_width_mm, on the plane where its pixels are
    # largest), so that a resolved gap's notch lies inside and the levels are clear of it.
    h0, w0 = (n * ctx.fine for n in grey.shape)
    footprint = plane.finest_footprint_mm(w0, h0)
    gap_px = p.max_gap_width_mm / footprint / ctx.fine if np.isfinite(footprint) and footprint > 0 else 0.0
    side_px = max(3.0, p.junction_side_fraction * diagonal, min(gap_px, 0.05 * diagonal))
    min_step = p.junction_step_k * ctx.threshold
    # An edge along the vertical: several times as steep as the texture's edges on average.
    edge_threshold = p.junction_edge_k * edges.level / factor
    heights = np.geomspace(1.0, p.junction_max_wall_mm, 240)
    face_depth_mm = plane.z_m / MM
    args = (plane, ctx.fine, side_px, ctx.threshold, p.along_window)
    bridge = int(round(p.bridge_fraction * diagonal))
    candidates, rejected = [], []
    ordered = sorted(edges.chains, key=len, reverse=True)[: p.junction_candidates]
    for chain in ordered:
        chain_full = (chain + 0.5) * factor - 0.5
        sample = chain_full[np.linspace(0, len(chain_full) - 1, 5).astype(int)].round(1).tolist()
        screened = _screened(grey, chain_full, args, min_step, ctx.smoothing_px, min_len) if len(chain_full) >= 8 else None
        if screened is None:
            rejected.append({"reason": "junction: no step along the fitted curve", "sample_px": sample, "kind": "junction"})
            continue
        # Most chains that hold a step have no wall standing on them (a plate's edge, a scratch, a
        # shadow's border): the wall is looked for on the screen's positions of the step first,
        # which are the same measures on a coarser line, before the line is refined (three passes
        # along it at one pixel). A chain whose wall falls short there by a wide margin (less
        # than junction_wall_screen of junction_wall_share) is dropped without them.
        curve, on_step = screened
        if p.junction_wall_screen > 0:
            wall_mm, wall_share = vertical_edge_share(grey, plane, on_step[:: max(1, len(on_step) // 40)], heights,
                                                      edge_threshold, 2.0 * side_px, scale=ctx.fine)
            if wall_share < p.junction_wall_screen * p.junction_wall_share:
                rejected.append({"reason": f"junction: no wall's top edge at one height above it on the screen "
                                           f"(best {wall_share:.0%} at {wall_mm:.0f} mm < "
                                           f"{p.junction_wall_screen * p.junction_wall_share:.0%})",
                                 "sample_px": sample, "kind": "junction"})
                continue
        curve = _refined(grey, curve, args, min_step, ctx.smoothing_px)
        line = _measured(grey, curve, args, min_step, bridge) if curve is not None else None
        if line is None:
            rejected.append({"reason": "junction: no step along the fitted curve", "sample_px": sample, "kind": "junction"})
            continue
        info = {"kind": "junction", "sample_px": sample, **line.summary()}
        checks = [
            (line.length >= min_len, f"junction: length {line.length:.0f} px < {min_len:.0f} px"),
            (info["valid_fraction"] >= p.min_valid_fraction,
             f"junction: step found on {info['valid_fraction']:.0%} of it < {p.min_valid_fraction:.0%}"),
            (info["step_sign_share"] >= p.junction_sign_share,
             f"junction: the step keeps its sign on {info['step_sign_share']:.0%} of it < {p.junction_sign_share:.0%} "
             "(texture)"),
        ]
        failed = [message for ok, message in checks if not ok]
        if failed:
            rejected.append({**info, "reason": failed[0]})
            continue
        # What stands on the line, and what hangs from it (the costlier tests: only for a step that holds).
        probe = line.points[line.keep][:: max(1, int(line.keep.sum() // 40))]
        # The wall's top is looked for beyond the junction's own step and root gap (side_px); a
        # face's foot or top where the face predicts it, which may be a few pixels away: clear of
        # the line's own edge only (three pixels), and then only a peak of the derivative counts.
        wall_mm, wall_share = vertical_edge_share(grey, plane, probe, heights, edge_threshold, 2.0 * side_px,
                                                  scale=ctx.fine)
        face_share = own_face_share = 0.0
        if face_depth_mm > 0:
            # A plate's side face drops from the line to the table: its foot at the plane's height
            # below. Seen from its own foot (the crease at the table), its top edge is about that
            # high above (the line is then on the table, not the plane, and the height read off the
            # plane is a little less). Each at one height within the window, as the wall's top is
            # looked for. (A seam plane on the table, Z = 0, has no face below it.)
            window = np.geomspace((1.0 - p.junction_own_face_tolerance) * face_depth_mm,
                                  (1.0 + p.junction_own_face_tolerance) * face_depth_mm, 24)
            _, face_share = vertical_edge_share(grey, plane, probe, -window[::-1], edge_threshold, 3.0,
                                                scale=ctx.fine, peaks=True)
            _, own_face_share = vertical_edge_share(grey, plane, probe, window, edge_threshold, 3.0,
                                                    scale=ctx.fine, peaks=True)
        info.update(wall_height_mm=wall_mm, wall_share=wall_share, face_share=face_share,
                    own_face_share=own_face_share)
        checks = [
            (face_share < p.junction_face_share,
             f"junction: a side face hangs below it to the table on {face_share:.0%} of it: a plate's outer edge"),
            # A "wall" as tall as the plate is thick, standing on the line, is the plate's own side
            # face seen from the table at its foot (the line is then the crease below a plate's edge).
            (own_face_share < p.junction_face_share,
             f"junction: an edge as high above it as the plate is thick on {own_face_share:.0%} of it: the crease "
             "at the foot of a plate's side face"),
            (wall_share >= p.junction_wall_share,
             f"junction: no wall's top edge at one height above it (best {wall_share:.0%} at {wall_mm:.0f} mm "
             f"< {p.junction_wall_share:.0%})"),
        ]
        failed = [message for ok, message in checks if not ok]
        if failed:
            rejected.append({**info, "reason": failed[0]})
            continue
        # The junction and the wall's top are both corners of cut steel, as sharp as the optics; a
        # shadow's border on the table under a plate's edge is a step too, and the plate's top edge
        # above it is a "wall", but the shadow's border has the lamp's penumbra.
        own, top = _step_widths(grey, plane, probe, line, wall_mm, side_px, ctx)
        sharpness = max(own, top) / max(min(own, top), 0.5)
        reference = float(np.nanmax([top, ctx.blur_px, 0.5]))
        softness = own / reference
        info.update(sharpness_ratio=sharpness, line_softness=softness)
        if not sharpness <= p.max_sharpness_ratio:
            rejected.append({**info, "reason": f"junction: its step and the wall's top edge differ {sharpness:.1f}x in width "
                                               f"(> {p.max_sharpness_ratio}): a shadow's border, not a corner"})
            continue
        # A line softer than the image's cut edges and its wall's top is a shadow's border: a
        # plate's side face and its shadow before it are one dark band, and the plate's top edge
        # above it reads as the wall's top (see junction_max_line_softness).
        if softness > p.junction_max_line_softness:
            rejected.append({**info, "reason": f"junction: {softness:.1f}x as soft as the image's cut edges "
                                               f"(> {p.junction_max_line_softness}): the border of a plate's "
                                               "shadow below its side face, not a corner"})
            continue
        # A junction: carried on to where the step ends, and measured again over its whole length.
        followed = _follow_ends(grey, curve, args, min_step, bridge, ctx.smoothing_px, ctx.threshold)
        # (A curve not carried on is the one just measured.)
        longer = _measured(grey, followed, args, min_step, bridge) if followed is not curve else None
        if longer is not None and longer.length >= line.length:
            line = longer
        # Only as far as the wall stands on it: past the plate's end the step goes on along the wall's
        # end face, its foot on the table or its shadow there, where no top edge is at the wall's
        # height above it (a chain or its follow can run on along them).
        if p.junction_wall_trim:
            line = _where_the_wall_stands(grey, plane, line, wall_mm, edge_threshold, side_px, ctx.fine, bridge)
            if line.length < min_len:
                rejected.append({**info, "reason": f"junction: the wall stands on {line.length:.0f} px of it "
                                                   f"< {min_len:.0f} px"})
                continue
        info.update(line.summary())
        pts, keep, located = line.points, line.keep, line.located
        length, step = line.length, info["step_median"]
        final = fit_spline_curve(pts[keep], smoothing_px=ctx.smoothing_px)
        out, t_out = final.sample(p.output_step_px)
        h, w = grey.shape
        kept = _longest_inside(out, grey.shape)
        if kept is None:
            rejected.append({**info, "reason": "junction: the fitted seam lies outside the image"})
            continue
        out, t_out = out[kept], t_out[kept]
        width = np.interp(t_out, final.params, located.width[keep])
        info["truncated"] = ends_at_border(out, (w, h), side_px + p.truncation_margin_px)
        info["fit_rms_px"] = final.residual_rms_px
        info["evidence"] = {
            "contrast": float(1.0 - np.exp(-0.5 * (step / max(min_step, 1e-6)) ** 2)),
            "continuity": float(np.sqrt(info["valid_fraction"])),
            "length": float(min(1.0, length / max(2.0 * min_len, 1e-6))),
            "wall": float(wall_share),
            "not_a_face": float(1.0 - face_share),
        }
        info["confidence"] = float(np.prod(list(info["evidence"].values())))
        info["score"] = length * step * info["valid_fraction"] * wall_share
        candidates.append((info["score"], out, width, info))
    return candidates, rejected
