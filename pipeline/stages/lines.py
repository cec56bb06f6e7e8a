"""Long faint dark lines: a Hough transform of the valley ridges, each ridge voting along its own direction.

Where the gap is only as dark as the texture around it (diffuse light, where
the gap shows the table and the plates are a little brighter), its ridges
break into pieces no longer than the texture's, and no chain of them is long
enough to stand out. Their *alignment* still does: every ridge pixel of the
gap has its normal across the gap, and they all lie on one line (or, for a
curved seam, on its chords). So each ridge pixel of :func:`ridge_thin` votes
in the accumulator of ``rho = u cos(theta) + v sin(theta)`` (the paper's
eq. 2) only for the few ``theta`` next to its own normal's direction, with
its response clipped at a few texture levels (so a short strong scratch
does not outvote a long faint gap). The strongest peaks are then turned
back into runs of the ridge pixels that voted for them.
"""

from __future__ import annotations

import numpy as np

from ..kernels import native

__all__ = ["oriented_hough", "hough_peaks", "line_run"]


def _ridge_pixels(ridges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.nonzero(ridges > 0)`` (rows, columns in raster order) by the flat indices, several times faster."""
    return np.divmod(np.flatnonzero(ridges > 0), ridges.shape[1])


def oriented_hough(ridges: np.ndarray, nx: np.ndarray, ny: np.ndarray, weight_cap: float,
                   theta_step_deg: float = 1.0, rho_step_px: float = 1.0, spread_deg: float = 2.0):
    """Hough accumulator of ridge pixels, each voting near its own normal direction.

    Parameters
    ----------
    ridges : ndarray, shape (H, W), float
        Thinned valley response (:func:`pipeline.stages.valley.ridge_thin`), 0 off the ridges.
    nx, ny : ndarray, shape (H, W)
        Unit normals across the ridges.
    weight_cap : float
        Votes are the response clipped at this.
    theta_step_deg, rho_step_px : float
        Accumulator resolution; theta spans a half turn.
    spread_deg : float
        Each pixel votes for ``theta`` within this of its normal's direction.

    Returns
    -------
    acc : ndarray, shape (n_theta, n_rho), float64
    thetas : ndarray, shape (n_theta,)
        Radians, the direction of the lines' normals.
    rhos : ndarray, shape (n_rho,)
        Px.
    """
    h, w = ridges.shape
    if nx.shape != ridges.shape or ny.shape != ridges.shape:
        raise ValueError(f"ridges {ridges.shape}, nx {nx.shape} and ny {ny.shape} must have the same shape")
    if weight_cap <= 0 or theta_step_deg <= 0 or rho_step_px <= 0 or spread_deg < 0:
        raise ValueError("weight_cap, theta_step_deg and rho_step_px must be > 0 and spread_deg >= 0")
    thetas = np.deg2rad(np.arange(0.0, 180.0, theta_step_deg))
    diagonal = float(np.hypot(h, w))
    rhos = np.arange(-diagonal, diagonal + rho_step_px, rho_step_px)
    vs, us = _ridge_pixels(ridges)
    angle = np.mod(np.arctan2(ny[vs, us], nx[vs, us]), np.pi)
    bins = np.rint(angle / np.deg2rad(theta_step_deg)).astype(np.int64) % len(thetas)
    acc = np.zeros((len(thetas), len(rhos)))
    # Each pixel votes for the bins within spread of its own; past a half turn the normal flips and so
    # does rho (pipeline/_native.c, vote).
    native.vote(np.ascontiguousarray(us, np.float64), np.ascontiguousarray(vs, np.float64),
                np.ascontiguousarray(np.minimum(ridges[vs, us], weight_cap), np.float64),
                np.ascontiguousarray(bins, np.int64), int(round(spread_deg / theta_step_deg)),
                np.ascontiguousarray(np.cos(thetas)), np.ascontiguousarray(np.sin(thetas)), float(rhos[0]),
                float(rho_step_px), len(rhos), acc)
    return acc, thetas, rhos


def hough_peaks(acc: np.ndarray, count: int, min_theta_bins: int = 3, min_rho_bins: int = 8) -> list[tuple[int, int]]:
    """The ``count`` strongest accumulator cells, each at least ``min_*_bins`` from a stronger one.

    Theta wraps around with rho mirrored, so lines at theta near 0 and near
    pi are compared as the neighbours they are.
    """
    n_theta, n_rho = acc.shape
    # The cells in np.argsort(acc, axis=None)[::-1] order, as far as the search goes. Most cells are 0 and a
    # full sort costs tens of ms: the positive ones are sorted, which gives the same sequence as long as no
    # cell reached is tied with the next (equal cells' order is the sort's own); at a tie, the full sort.
    values = acc.ravel()
    cells = np.flatnonzero(values > 0)
    cells = cells[np.argsort(values[cells])[::-1]]
    reach = 50 * count + 1000
    chosen = _peaks_in_order(acc, cells[:reach], count, min_theta_bins, min_rho_bins, values[cells])
    if chosen is None:
        chosen = _peaks_in_order(acc, np.argsort(acc, axis=None)[::-1][:reach], count, min_theta_bins, min_rho_bins,
                                 None)
    return chosen


def _peaks_in_order(acc, order, count, min_theta_bins, min_rho_bins, sorted_values):
    """The peak search of :func:`hough_peaks` along ``order``; None when ``sorted_values`` (the values along
    ``order`` and beyond it) show a tie at a cell reached."""
    n_theta, n_rho = acc.shape
    chosen: list[tuple[int, int]] = []
    for i, flat in enumerate(order):
        if sorted_values is not None and i + 1 < len(sorted_values) and sorted_values[i] == sorted_values[i + 1]:
            return None
        k, r = divmod(int(flat), n_rho)
        if acc[k, r] <= 0:
            break
        close = False
        for ck, cr in chosen:
            dk = abs(k - ck)
            if dk <= min_theta_bins and abs(r - cr) <= min_rho_bins:
                close = True
                break
            if n_theta - dk <= min_theta_bins and abs((n_rho - 1 - r) - cr) <= min_rho_bins:
                close = True
                break
        if not close:
            chosen.append((k, r))
            if len(chosen) >= count:
                break
    return chosen


def line_run(ridges: np.ndarray, nx: np.ndarray, ny: np.ndarray, theta: float, rho: float, tolerance_px: float,
             max_angle_deg: float, max_gap_px: float) -> np.ndarray:
    """Ridge pixels on a Hough line, in order along it: the longest run with no break over ``max_gap_px``.

    Parameters
    ----------
    ridges, nx, ny : as for :func:`oriented_hough`.
    theta, rho : float
        The line ``u cos(theta) + v sin(theta) = rho``.
    tolerance_px : float
        Pixels this close to the line are on it.
    max_angle_deg : float
        ... when their normal is this close to the line's.
    max_gap_px : float
        Longest break bridged along the line.

    Returns
    -------
    ndarray, shape (N, 2)
        ``(u, v)`` of the run's pixels, ordered along the line (empty if none).
    """
    vs, us = _ridge_pixels(ridges)
    c, s = np.cos(theta), np.sin(theta)
    on = np.abs(us * c + vs * s - rho) <= tolerance_px
    on &= np.abs(nx[vs, us] * c + ny[vs, us] * s) >= np.cos(np.deg2rad(max_angle_deg))
    if on.sum() < 2:
        return np.zeros((0, 2))
    u, v = us[on].astype(np.float64), vs[on].astype(np.float64)
    along = -u * s + v * c
    order = np.argsort(along)
    u, v, along = u[order], v[order], along[order]
    breaks = np.flatnonzero(np.diff(along) > max_gap_px)
    starts = np.concatenate([[0], breaks + 1])
    stops = np.concatenate([breaks + 1, [len(along)]])
    spans = along[stops - 1] - along[starts]
    best = int(np.argmax(spans))
    sel = slice(starts[best], stops[best])
    return np.column_stack([u[sel], v[sel]])
