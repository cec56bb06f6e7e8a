"""``detect(rgb, method, params, keep_stages) -> Detection``: input checks, then the named method."""

from __future__ import annotations

import time

import numpy as np

from .memory import keep_freed_memory
from .methods import DEFAULT_METHOD, available_methods, get_method, make_params
from .types import Detection, ends_at_border

__all__ = ["detect", "as_rgb", "keep_inside_image", "MIN_IMAGE_SIDE"]

#: Smallest image side accepted: the 10x10 median and the side lines need room.
MIN_IMAGE_SIDE = 32


def as_rgb(image: np.ndarray) -> np.ndarray:
    """Check an input image and return it as contiguous ``(H, W, 3)`` uint8.

    Accepts ``(H, W, 3)`` RGB, ``(H, W, 4)`` RGBA (alpha dropped) and
    ``(H, W)`` or ``(H, W, 1)`` grey (replicated), all uint8.
    """
    if not isinstance(image, np.ndarray):
        raise TypeError(f"detect expects a numpy array (H, W, 3) uint8, got {type(image).__name__}")
    if image.dtype != np.uint8:
        hint = " (scale floats in [0, 1] with (img * 255).round().astype(np.uint8))" if image.dtype.kind == "f" else ""
        raise TypeError(f"detect expects a uint8 image, got dtype {image.dtype}{hint}")
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    if image.ndim == 2:
        image = np.repeat(image[:, :, None], 3, axis=2)
    if image.ndim != 3 or image.shape[2] not in (3, 4):
        raise ValueError(f"detect expects shape (H, W, 3) RGB, (H, W, 4) RGBA or (H, W) grey, got {image.shape}")
    image = image[:, :, :3]
    if min(image.shape[:2]) < MIN_IMAGE_SIDE:
        raise ValueError(f"detect needs an image at least {MIN_IMAGE_SIDE} px on each side, got {image.shape[1]}x{image.shape[0]}")
    return np.ascontiguousarray(image)


def detect(rgb: np.ndarray, method: str | None = None, params=None, keep_stages: bool = False,
           plane=None) -> Detection:
    """Find weld seams on one camera image.

    Parameters
    ----------
    rgb : ndarray, shape (H, W, 3), uint8
        The image, R, G, B (RGBA and grey are accepted too). Any size from
        32 px a side.
    method : str, optional
        A registered method, see :func:`pipeline.available_methods`; default
        :data:`pipeline.methods.DEFAULT_METHOD` (``"robust"``; ``"paper"`` is
        the paper's method).
    params : dict or the method's parameter dataclass, optional
        Overrides of the method's defaults (e.g. ``{"hough_beta": 0.5}``).
    keep_stages : bool
        Keep the stage images (for :func:`pipeline.save_debug`).
    plane : pipeline.plane.SeamPlane, optional
        The image's camera and the plane the seam lies in: a method that uses
        it judges candidates in millimetres (``robust``: a band wider than a
        weldable gap is a face or a shadow). Without it, pixels only.

    Returns
    -------
    Detection
        ``found=False`` with a ``reason`` when no seam passes the method's
        checks; never a made-up line.
    """
    # A detection's maps are freed and allocated again every frame: kept in the process, not faulted
    # in again (pipeline.memory; once per process, glibc only).
    keep_freed_memory()
    start = time.perf_counter()
    method = DEFAULT_METHOD if method is None else method
    info = get_method(method)
    image = as_rgb(rgb)
    parameters = make_params(info, params)
    result = info.run(image, parameters, keep_stages, plane=plane) if info.uses_plane else info.run(image, parameters, keep_stages)
    result.method = method
    for seam in result.seams:
        if seam.truncated is None:
            # A method that does not say: an end within a median-width of the border is cut by it.
            seam.truncated = ends_at_border(seam.points_px, result.image_size,
                                            max(3.0, float(np.median(seam.gap_width_px)) if len(seam.gap_width_px) else 3.0))
    keep_inside_image(result)
    result.timings_ms["total"] = (time.perf_counter() - start) * 1000.0
    return result


def keep_inside_image(detection) -> int:
    """Trim each seam to its longest run of points inside the image; drop a seam with fewer than 2 left.

    The detector's contract is pixels of the image it was given; a method that
    extends a fit past the border (or is fooled by salt-and-pepper noise)
    must not hand a robot a path off the picture, so :func:`detect` applies
    this to every method's result. Image ``(w, h)`` covers
    ``u`` in ``[-0.5, w - 0.5]`` and ``v`` in ``[-0.5, h - 0.5]`` (pixel
    centres at integers). Returns the number of points removed (also in
    ``diagnostics["trimmed_outside_image"]``); when no seam is left, ``found``
    becomes False with the reason.
    """
    width, height = detection.image_size
    removed = 0
    kept = []
    for seam in detection.seams:
        uv = seam.points_px
        inside = (np.isfinite(uv).all(axis=1) & (uv[:, 0] >= -0.5) & (uv[:, 0] <= width - 0.5)
                  & (uv[:, 1] >= -0.5) & (uv[:, 1] <= height - 0.5) & np.isfinite(seam.gap_width_px))
        if inside.all():
            kept.append(seam)
            continue
        # Longest run of consecutive inside points: a seam is one connected line.
        best, start, best_span = 0, None, (0, 0)
        for i, ok in enumerate(list(inside) + [False]):
            if ok and start is None:
                start = i
            elif not ok and start is not None:
                if i - start > best:
                    best, best_span = i - start, (start, i)
                start = None
        removed += len(uv) - best
        if best >= 2:
            a, b = best_span
            seam.points_px, seam.gap_width_px = uv[a:b].copy(), seam.gap_width_px[a:b].copy()
            seam.info = {**seam.info, "trimmed_outside_image": int(len(uv) - best)}
            kept.append(seam)
    if removed:
        detection.diagnostics["trimmed_outside_image"] = int(removed)
        detection.seams = kept
        if not kept and detection.found:
            detection.found = False
            detection.reason = "every seam the detector returned lay outside the image (rejected)"
    return removed


# Re-exported for the registry's users.
available_methods = available_methods
