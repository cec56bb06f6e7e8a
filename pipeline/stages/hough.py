"""Stage 4: Hough lines (paper eq. 2) kept above ``T1 = beta * Hmax`` (paper eq. 3)."""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

__all__ = ["HoughLines", "hough_accumulator", "hough_peaks", "hough_lines"]


@dataclass
class HoughLines:
    """Lines in normal form ``rho = u cos(theta) + v sin(theta)`` (paper eq. 2).

    Attributes
    ----------
    rho : ndarray, shape (L,), float64
        Signed distance of the line from the image origin (pixel (0, 0)), px.
    theta : ndarray, shape (L,), float64
        Direction of the line's normal from the u axis, radians in [0, pi).
    votes : ndarray, shape (L,), int64
        Accumulator value of each line.
    h_max : int
        Largest accumulator value (``Hmax`` of eq. 3).
    threshold : float
        ``T1 = beta * Hmax`` (eq. 3).
    """

    rho: np.ndarray
    theta: np.ndarray
    votes: np.ndarray
    h_max: int
    threshold: float

    def __len__(self) -> int:
        return len(self.rho)


@numba.njit(cache=True, nogil=True)
def _accumulate(us, vs, cos_t, sin_t, rho_step, rho_offset, n_rho):
    n_theta = cos_t.shape[0]
    acc = np.zeros((n_theta, n_rho), np.int32)
    inv = 1.0 / rho_step
    # Theta outer, points inner: one accumulator row (a few kB) stays in L1
    # cache while the raster-ordered points vote into it.
    for t in range(n_theta):
        c = cos_t[t] * inv
        s = sin_t[t] * inv
        row = acc[t]
        for k in range(us.shape[0]):
            row[int(us[k] * c + vs[k] * s + rho_offset + 0.5)] += 1
    return acc.T.copy()


def hough_accumulator(binary: np.ndarray, theta_step_deg: float = 0.5, rho_step_px: float = 1.0):
    """Vote every edge pixel into the ``(rho, theta)`` accumulator of paper eq. 2.

    Parameters
    ----------
    binary : ndarray, shape (H, W)
        Edge map; non-zero pixels vote.
    theta_step_deg : float
        Accumulator resolution in theta (degrees), theta in [0, 180).
    rho_step_px : float
        Accumulator resolution in rho (pixels).

    Returns
    -------
    acc : ndarray, shape (n_rho, n_theta), int32
    rhos : ndarray, shape (n_rho,), float64
        Rho of each accumulator row (px), from ``-D`` to ``D`` with ``D`` the
        image diagonal.
    thetas : ndarray, shape (n_theta,), float64
        Theta of each accumulator column (radians).
    """
    binary = np.asarray(binary)
    if binary.ndim != 2:
        raise ValueError(f"hough_accumulator expects a 2-D edge map, got shape {binary.shape}")
    if theta_step_deg <= 0 or rho_step_px <= 0:
        raise ValueError("theta_step_deg and rho_step_px must be positive")
    h, w = binary.shape
    diagonal = float(np.hypot(h, w))
    n_theta = int(round(180.0 / theta_step_deg))
    thetas = np.arange(n_theta) * np.pi / n_theta
    offset = int(np.ceil(diagonal / rho_step_px))
    n_rho = 2 * offset + 1
    rhos = (np.arange(n_rho) - offset) * rho_step_px
    vs, us = np.nonzero(binary)
    acc = _accumulate(us.astype(np.float64), vs.astype(np.float64), np.cos(thetas), np.sin(thetas),
                      float(rho_step_px), float(offset), n_rho)
    return acc, rhos, thetas


def hough_peaks(acc: np.ndarray, rhos: np.ndarray, thetas: np.ndarray, beta: float = 0.4,
                min_rho_px: float = 10.0, min_theta_deg: float = 5.0, max_lines: int = 20) -> HoughLines:
    """Accumulator peaks above ``T1 = beta * Hmax`` (paper eq. 3), one per line.

    Peaks are taken greedily from the strongest; a weaker one within
    ``min_rho_px`` and ``min_theta_deg`` of a kept one is the same edge seen
    through its width and is dropped (the paper keeps every cell above T1; a
    thick edge would then give a bundle of near-identical lines).
    ``(rho, theta)`` and ``(-rho, theta - pi)`` are the same line, so the
    comparison wraps at theta = 0 / pi.

    Parameters
    ----------
    acc, rhos, thetas : from :func:`hough_accumulator`
    beta : float
        Fraction of the largest accumulator value, ``0 < beta <= 1`` (eq. 3).
    min_rho_px, min_theta_deg : float
        Non-maximum suppression radius.
    max_lines : int
        At most this many lines, strongest first.

    Returns
    -------
    HoughLines
    """
    if not 0.0 < beta <= 1.0:
        raise ValueError(f"beta must be in (0, 1], got {beta!r}")
    h_max = int(acc.max()) if acc.size else 0
    threshold = beta * h_max
    empty = HoughLines(np.zeros(0), np.zeros(0), np.zeros(0, np.int64), h_max, threshold)
    if h_max == 0:
        return empty
    rows, cols = np.nonzero(acc > threshold)
    votes = acc[rows, cols]
    order = np.argsort(-votes, kind="stable")
    kept_r, kept_t, kept_v = [], [], []
    min_theta = np.radians(min_theta_deg)
    for k in order:
        r, t = rhos[rows[k]], thetas[cols[k]]
        duplicate = False
        for r2, t2 in zip(kept_r, kept_t):
            dt = abs(t - t2)
            if dt <= min_theta and abs(r - r2) <= min_rho_px:
                duplicate = True
                break
            if np.pi - dt <= min_theta and abs(r + r2) <= min_rho_px:
                duplicate = True
                break
        if duplicate:
            continue
        kept_r.append(r)
        kept_t.append(t)
        kept_v.append(int(votes[k]))
        if len(kept_r) >= max_lines:
            break
    return HoughLines(np.array(kept_r, float), np.array(kept_t, float), np.array(kept_v, np.int64), h_max, threshold)


def hough_lines(binary: np.ndarray, beta: float = 0.4, theta_step_deg: float = 0.5, rho_step_px: float = 1.0,
                min_rho_px: float = 10.0, min_theta_deg: float = 5.0, max_lines: int = 20) -> HoughLines:
    """Hough transform of an edge map and its peaks above ``beta * Hmax`` (paper eqs. 2-3).

    Parameters
    ----------
    binary : ndarray, shape (H, W)
        Edge map; non-zero pixels vote.
    beta : float
        Eq. 3 fraction.
    theta_step_deg, rho_step_px : float
        Accumulator resolution.
    min_rho_px, min_theta_deg, max_lines
        See :func:`hough_peaks`.

    Returns
    -------
    HoughLines
    """
    acc, rhos, thetas = hough_accumulator(binary, theta_step_deg, rho_step_px)
    return hough_peaks(acc, rhos, thetas, beta, min_rho_px, min_theta_deg, max_lines)
