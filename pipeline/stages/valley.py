"""A multi-scale valley (dark line) filter, its ridge thinning and hysteresis.

Not one of the paper's stages: the robust method's candidate finder. A gap
between two plates is a dark band *darker than both its sides*; a step
(plate edge, rust or grime border) is dark on one side only, and a wide
shadow is flat across. The response is therefore a *bar* test along the
direction of strongest curvature:

``response = min(G(x + d n), G(x - d n)) - G(x)``, with ``d = side_factor * sigma``,

where ``G`` is the image smoothed by a Gaussian of ``sigma`` and ``n`` the
unit eigenvector of the largest eigenvalue of its Hessian, kept where the
Hessian is line-like (``l1 > |l2|``). It is the band's depth below its
shallower side, in grey levels, so thresholds read as contrasts. The
response is the largest over the scales; the scale and normal that gave it
are kept (for the ridge thinning, and to say how wide the band is).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numba
import numpy as np

__all__ = ["ValleyMap", "valley_response", "ridge_thin", "hysteresis"]


@dataclass
class ValleyMap:
    """Valley filter output, all shape (H, W) float32.

    Attributes
    ----------
    response : ndarray
        Bar depth in grey levels (0 where not a valley).
    nx, ny : ndarray
        Unit normal across the valley (the direction of strongest curvature).
    sigma : ndarray
        Scale (px) that gave the response (0 where none).
    """

    response: np.ndarray
    nx: np.ndarray
    ny: np.ndarray
    sigma: np.ndarray


@numba.njit(cache=True, nogil=True, fastmath=True, inline="always")
def _bilinear(g, x, y):
    h, w = g.shape
    if x < 0.0:
        x = 0.0
    if y < 0.0:
        y = 0.0
    if x > w - 1.0:
        x = w - 1.0
    if y > h - 1.0:
        y = h - 1.0
    x0 = int(x)
    y0 = int(y)
    if x0 > w - 2:
        x0 = w - 2
    if y0 > h - 2:
        y0 = h - 2
    fx = x - x0
    fy = y - y0
    top = g[y0, x0] * (1.0 - fx) + g[y0, x0 + 1] * fx
    bottom = g[y0 + 1, x0] * (1.0 - fx) + g[y0 + 1, x0 + 1] * fx
    return top * (1.0 - fy) + bottom * fy


@numba.njit(cache=True, nogil=True, fastmath=True, error_model="numpy")
def _valley_scale(g, sigma, side, response, nx, ny, scale):
    """One scale of the bar test on the smoothed image ``g``, keeping the maximum in place.

    The sides are read at the nearest pixel: ``g`` is smoothed by ``sigma`` >= 1
    px already, and this map only finds candidates (the seam is located on
    the full image later). Pixels closer than ``side + 1`` to the border
    get nothing.
    """
    h, w = g.shape
    m = int(side) + 2
    for i in range(m, h - m):
        for j in range(m, w - m):
            c = g[i, j]
            dxx = g[i, j + 1] - 2.0 * c + g[i, j - 1]
            dyy = g[i + 1, j] - 2.0 * c + g[i - 1, j]
            dxy = 0.25 * (g[i + 1, j + 1] - g[i + 1, j - 1] - g[i - 1, j + 1] + g[i - 1, j - 1])
            half = 0.5 * (dxx - dyy)
            root = np.sqrt(half * half + dxy * dxy)
            mean = 0.5 * (dxx + dyy)
            l1 = mean + root
            # l1 > |l2| is mean > 0 given l1 > 0: a valley, not a ridge or a saddle.
            if l1 <= 0.0 or mean <= 0.0:
                continue
            ax = l1 - dyy
            ay = dxy
            bx = dxy
            by = l1 - dxx
            if ax * ax + ay * ay >= bx * bx + by * by:
                vx, vy = ax, ay
            else:
                vx, vy = bx, by
            norm = np.sqrt(vx * vx + vy * vy)
            if norm <= 1e-12:
                continue
            vx /= norm
            vy /= norm
            ox = int(np.rint(side * vx))
            oy = int(np.rint(side * vy))
            bar = min(g[i + oy, j + ox], g[i - oy, j - ox]) - c
            if bar > response[i, j]:
                response[i, j] = bar
                nx[i, j] = vx
                ny[i, j] = vy
                scale[i, j] = sigma


def valley_response(image: np.ndarray, sigmas=(1.0, 1.5, 2.2), side_factor: float = 2.5) -> ValleyMap:
    """Multi-scale bar (dark line) response of a grey image.

    Parameters
    ----------
    image : ndarray, shape (H, W), uint8 or float32
        Grey image.
    sigmas : sequence of float
        Gaussian scales in px; a band of half-width up to about
        ``side_factor * max(sigmas) - 1`` px is found.
    side_factor : float
        The sides are sampled ``side_factor * sigma`` px either side of the
        centre, beyond the band's half-width at its matched scale.

    Returns
    -------
    ValleyMap
        ``response`` is the depth (grey levels) of the band below its
        shallower side; 0 where the Hessian is not line-like or the centre is
        not below both sides.
    """
    image = np.asarray(image)
    if image.ndim != 2:
        raise ValueError(f"valley_response expects a 2-D grey image, got shape {image.shape}")
    if len(sigmas) == 0 or min(sigmas) <= 0:
        raise ValueError(f"sigmas must be positive scales in px, got {sigmas!r}")
    if side_factor <= 0:
        raise ValueError(f"side_factor must be > 0, got {side_factor!r}")
    src = image.astype(np.float32, copy=False)
    h, w = src.shape
    response = np.zeros((h, w), np.float32)
    nx = np.zeros((h, w), np.float32)
    ny = np.zeros((h, w), np.float32)
    scale = np.zeros((h, w), np.float32)
    for sigma in sigmas:
        k = 2 * int(np.ceil(3.0 * sigma)) + 1
        g = cv2.GaussianBlur(src, (k, k), float(sigma), borderType=cv2.BORDER_REFLECT)
        _valley_scale(g, np.float32(sigma), np.float32(side_factor * sigma), response, nx, ny, scale)
    return ValleyMap(response, nx, ny, scale)


@numba.njit(cache=True, nogil=True)
def _thin(response, nx, ny, out):
    h, w = response.shape
    for i in range(1, h - 1):
        for j in range(1, w - 1):
            r = response[i, j]
            if r <= 0.0:
                continue
            a = _bilinear(response, j + nx[i, j], i + ny[i, j])
            b = _bilinear(response, j - nx[i, j], i - ny[i, j])
            if r >= a and r >= b:
                out[i, j] = r


def ridge_thin(valley: ValleyMap) -> np.ndarray:
    """Non-maximum suppression across the valley: the response on its centre line only.

    Returns
    -------
    ndarray, shape (H, W), float32
        ``valley.response`` where it is a maximum along its normal, else 0.
    """
    out = np.zeros_like(valley.response)
    _thin(valley.response, valley.nx, valley.ny, out)
    return out


def hysteresis(ridges: np.ndarray, low: float, high: float) -> np.ndarray:
    """Ridge pixels above ``low`` that are 8-connected to a pixel above ``high``.

    Parameters
    ----------
    ridges : ndarray, shape (H, W), float
        Thinned response (:func:`ridge_thin`).
    low, high : float
        Thresholds, ``low <= high``.

    Returns
    -------
    ndarray, shape (H, W), uint8
        0 / 255.
    """
    if low > high:
        raise ValueError(f"hysteresis needs low <= high, got low={low!r}, high={high!r}")
    weak = (ridges > low).astype(np.uint8)
    n, labels = cv2.connectedComponents(weak, connectivity=8)
    if n <= 1:
        return np.zeros(ridges.shape, np.uint8)
    strong = np.zeros(n, bool)
    strong[np.unique(labels[ridges > high])] = True
    strong[0] = False
    return (strong[labels]).astype(np.uint8) * 255
