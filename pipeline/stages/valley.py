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
import numpy as np

from ..kernels import native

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


def valley_response(image: np.ndarray, sigmas=(1.0, 1.5, 2.2), side_factor: float = 2.5,
                    start: ValleyMap | None = None, start_scales: int = 0) -> ValleyMap:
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
    start, start_scales : ValleyMap, int
        The maps of this image for the first ``start_scales`` of ``sigmas`` (an earlier
        call's, with those scales): copies of them are carried on over the rest. Each scale
        keeps its maximum in place in order, so the maps are the same bits as from all the
        scales at once.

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
    if start is not None and (start.response.shape != image.shape or not 0 <= start_scales <= len(sigmas)):
        raise ValueError(f"start: maps of shape {start.response.shape} for {start_scales} of {len(sigmas)} scales "
                         f"do not continue an image of shape {image.shape}")
    src = image.astype(np.float32, copy=False)
    h, w = src.shape
    if start is None:
        start_scales = 0
        response = np.zeros((h, w), np.float32)
        nx = np.zeros((h, w), np.float32)
        ny = np.zeros((h, w), np.float32)
        scale = np.zeros((h, w), np.float32)
    else:
        response, nx, ny, scale = (np.array(m, np.float32, copy=True) for m in
                                   (start.response, start.nx, start.ny, start.sigma))
    # Each scale's smoothed image in one buffer (a new map per scale is fresh memory to fault in: the
    # cost of a blur).
    g = np.empty((h, w), np.float32)
    for sigma in sigmas[start_scales:]:
        k = 2 * int(np.ceil(3.0 * sigma)) + 1
        g = cv2.GaussianBlur(src, (k, k), float(sigma), dst=g, borderType=cv2.BORDER_REFLECT)
        # One scale of the bar test, the maximum kept in place (pipeline/_native.c, valley_scale). The sides
        # are read at the nearest pixel: g is smoothed by sigma >= 1 px already, and this map only finds
        # candidates (the seam is located on the full image later). Pixels closer than side + 1 to the
        # border get nothing.
        native.valley_scale(g, float(np.float32(sigma)),
                            float(np.float32(side_factor * sigma)), response, nx, ny, scale)
    return ValleyMap(response, nx, ny, scale)


def ridge_thin(valley: ValleyMap) -> np.ndarray:
    """Non-maximum suppression across the valley: the response on its centre line only.

    Returns
    -------
    ndarray, shape (H, W), float32
        ``valley.response`` where it is a maximum along its normal, else 0.
    """
    response = np.ascontiguousarray(valley.response, np.float32)
    out = np.zeros(response.shape, np.float32)
    # The response at (j, i) +- the normal, bilinearly interpolated (pipeline/_native.c, thin).
    native.thin(response, np.ascontiguousarray(valley.nx, np.float32), np.ascontiguousarray(valley.ny, np.float32),
                out)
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
    # The labels of the strong pixels (repeated ones set it again); by flat index, several times faster
    # than a 2-D boolean mask.
    strong[labels.ravel()[np.flatnonzero(ridges > high)]] = True
    strong[0] = False
    return (strong[labels]).astype(np.uint8) * 255
