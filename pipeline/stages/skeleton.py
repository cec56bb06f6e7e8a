"""Stage 6: smoothing of the segmented image, Sobel again, closing, skeleton of the joint.

The paper smooths the background-free image, takes Sobel edges again, closes
them and skeletonises the joint. Choices it leaves open, made here:

- *Smoothing*: a small median (3x3 by default), not the 10x10 of stage 2,
  which would erase a 2-4 px gap.
- *Threshold*: the Sobel magnitude inside the (eroded) workpiece is
  thresholded at ``median + k * 1.4826 * MAD`` of its values there: the
  texture sets the scale, the gap's two edges stand far out of it.
- *Closing*: a square a little wider than the gap joins the gap's two edge
  ridges into one band, whose skeleton is the gap's centre line.
- *Which skeleton pixels are a seam*: per connected piece, the longest
  geodesic path (its diameter), ordered from one end to the other; spurs
  from texture touching the band are dropped. Pieces shorter than
  ``min_length_px`` are noise. A path that turns sharply (where the seam
  runs into an outer edge the background removal missed) is split at the
  corner: a weld seam is smooth.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..kernels import native

__all__ = ["smooth", "seam_binary", "skeleton", "skeleton_paths", "skeleton_chains", "split_at_corners",
           "join_chains", "skeletonize"]


def label_pieces(binary: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
    """8-connected pieces of a binary image: ``(n, labels, stats)`` as :func:`cv2.connectedComponentsWithStats`.

    With Grana's block-based algorithm: the same labels (in raster order) and the same statistics
    as OpenCV's default (tests/test_skeleton_labels.py), a third of its time on a 640x480 mask
    (0.75 ms against 2.25 ms here, most of it the default's statistics pass).
    """
    n, labels, stats, _ = cv2.connectedComponentsWithStatsWithAlgorithm(
        (np.asarray(binary) > 0).view(np.uint8), 8, cv2.CV_32S, cv2.CCL_GRANA)
    return n, labels, stats


def skeletonize(binary: np.ndarray) -> np.ndarray:
    """The skeleton of a 2-D binary image, bit for bit :func:`skimage.morphology.skeletonize` (Zhang and Suen).

    Ported to C (pipeline/_native.c) with scikit-image's lookup table and sub-iterations: loading
    scikit-image's morphology costs most of a second, the thinning itself milliseconds.

    Parameters
    ----------
    binary : ndarray, shape (H, W)
        Non-zero is foreground.

    Returns
    -------
    ndarray, shape (H, W), bool
    """
    binary = np.asarray(binary)
    if binary.ndim != 2:
        raise ValueError(f"skeletonize expects a 2-D image, got shape {binary.shape}")
    return native.skeletonize(np.ascontiguousarray(binary != 0))


def smooth(grey: np.ndarray, size: int = 3) -> np.ndarray:
    """Median smoothing of the segmented grey image (odd ``size``; 1 = none).

    Parameters
    ----------
    grey : ndarray, shape (H, W), uint8
    size : int
        Odd window side.

    Returns
    -------
    ndarray, shape (H, W), uint8
    """
    if size <= 1:
        return np.array(grey, copy=True)
    if size % 2 == 0:
        raise ValueError(f"seam smoothing size must be odd (cv2.medianBlur), got {size}")
    return cv2.medianBlur(np.ascontiguousarray(grey), int(size))


def seam_binary(magnitude: np.ndarray, mask: np.ndarray, threshold_k: float = 5.0,
                closing_size: int = 5) -> tuple[np.ndarray, float]:
    """Threshold the seam-stage Sobel magnitude inside the mask, then close.

    Parameters
    ----------
    magnitude : ndarray, shape (H, W), float32
        Sobel magnitude of the smoothed segmented image.
    mask : ndarray, shape (H, W), uint8
        Non-zero where the seam is searched (the eroded workpiece).
    threshold_k : float
        Threshold ``median + k * 1.4826 * MAD`` of the magnitude in the mask.
    closing_size : int
        Side of the square structuring element of the closing.

    Returns
    -------
    binary : ndarray, shape (H, W), uint8
        0 / 255.
    threshold : float
        The threshold used (magnitude units).
    """
    if magnitude.shape != mask.shape:
        raise ValueError(f"magnitude {magnitude.shape} and mask {mask.shape} must have the same shape")
    inside = mask > 0
    if not inside.any():
        return np.zeros(mask.shape, np.uint8), float("inf")
    # Subsample for the statistics: the median of 1/16 of the pixels is as good.
    values = magnitude[::4, ::4][inside[::4, ::4]]
    if values.size < 16:
        values = magnitude[inside]
    med = float(np.median(values))
    mad = float(np.median(np.abs(values - med))) * 1.4826
    threshold = med + threshold_k * max(mad, 1.0)
    binary = ((magnitude > threshold) & inside).astype(np.uint8) * 255
    if closing_size > 1:
        # A square element: separable in OpenCV, several times faster than an
        # ellipse of the same size, and the band's shape is the same.
        kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (int(closing_size), int(closing_size)))
        binary = cv2.morphologyEx(binary, cv2.MORPH_CLOSE, kernel)
        binary[~inside] = 0
    return binary, threshold


def skeleton(binary: np.ndarray, min_extent_px: float) -> np.ndarray:
    """Skeleton of the pieces of a binary image whose bounding box diagonal reaches ``min_extent_px``.

    Small pieces (texture) are dropped before thinning, which is where the
    time goes.

    Parameters
    ----------
    binary : ndarray, shape (H, W), uint8
    min_extent_px : float

    Returns
    -------
    ndarray, shape (H, W), bool
    """
    n, labels, stats = label_pieces(binary)
    out = np.zeros(binary.shape, bool)
    for k in range(1, n):
        x, y, w, h, _area = stats[k]
        if np.hypot(w, h) < min_extent_px:
            continue
        piece = labels[y:y + h, x:x + w] == k
        out[y:y + h, x:x + w] |= skeletonize(piece)
    return out


def skeleton_chains(binary: np.ndarray, min_extent_px: float, min_length_px: float,
                    max_paths: int = 8) -> tuple[np.ndarray, list[np.ndarray]]:
    """:func:`skeleton` then :func:`skeleton_paths`, one piece at a time (one labelling of the image, not two).

    Returns
    -------
    skel : ndarray, shape (H, W), bool
    chains : list of ndarray, shape (N, 2)
        Ordered ``(u, v)`` chains, longest first.
    """
    n, labels, stats = label_pieces(binary)
    out = np.zeros(binary.shape, bool)
    chains = []
    # Most pieces are texture, shorter than min_extent_px: all extents at once, the long ones visited.
    extent = np.hypot(stats[:, cv2.CC_STAT_WIDTH], stats[:, cv2.CC_STAT_HEIGHT])
    for k in 1 + np.flatnonzero(extent[1:] >= min_extent_px):
        x, y, w, h, _area = stats[k]
        piece = skeletonize(labels[y:y + h, x:x + w] == k)
        out[y:y + h, x:x + w] |= piece
        # Thinning keeps a piece's topology: its skeleton is one 8-connected piece, walked as it is
        # (not labelled again).
        if piece.sum() >= min_length_px:
            found = _piece_paths(np.pad(piece, 1), min_length_px, max_paths)
            chains += [chain + np.array([x - 1, y - 1], np.float64)
                       for chain in _split_longest(found, min_length_px, max_paths)]
    chains.sort(key=len, reverse=True)
    return out, chains[:max_paths]


def _diameter_path(piece: np.ndarray) -> np.ndarray:
    """Longest shortest path of a connected skeleton piece, as (N, 2) (row, col) in order.

    Breadth-first 8-neighbour hops from the piece's first pixel (raster order) to the last one
    reached, again from there, and the predecessors walked back (pipeline/_native.c, diameter_path).
    """
    return native.diameter_path(np.ascontiguousarray(piece, bool))


def skeleton_paths(skel: np.ndarray, min_length_px: float, max_paths: int = 8) -> list[np.ndarray]:
    """Ordered pixel chains of the long skeleton pieces.

    Each connected piece gives its diameter path; what is left of the piece
    once that path (and a 2 px band around it) is removed is searched again,
    so two seams meeting in a T both come out.

    Parameters
    ----------
    skel : ndarray, shape (H, W), bool
        Skeleton.
    min_length_px : float
        Chains with fewer pixels are dropped.
    max_paths : int
        At most this many chains, longest first.

    Returns
    -------
    list of ndarray, shape (N, 2), float64
        Chains as ``(u, v)`` pixel coordinates, ordered along their length.
    """
    skel = np.asarray(skel, bool)
    n, labels, stats = label_pieces(skel)
    chains = []
    for k in range(1, n):
        x, y, w, h, area = stats[k]
        if area < min_length_px:
            continue
        for chain in _piece_paths(np.pad(labels[y:y + h, x:x + w] == k, 1), min_length_px, max_paths):
            chains.append(chain + np.array([x - 1, y - 1], np.float64))
    return _split_longest(chains, min_length_px, max_paths)


def _split_longest(chains: list[np.ndarray], min_length_px: float, max_paths: int) -> list[np.ndarray]:
    """``chains`` split at their corners, those of at least ``min_length_px`` pixels, the ``max_paths`` longest."""
    pieces = [piece for chain in chains for piece in split_at_corners(chain)]
    pieces = [piece for piece in pieces if len(piece) >= min_length_px]
    pieces.sort(key=len, reverse=True)
    return pieces[:max_paths]


def _piece_paths(piece: np.ndarray, min_length_px: float, max_paths: int) -> list[np.ndarray]:
    """:func:`skeleton_paths` of one 8-connected skeleton piece of at least ``min_length_px`` pixels:
    its ``(u, v)`` chains in the piece's frame, not yet split at corners.

    ``piece`` is bool with a 1 px empty border, and is used up: each path found is cleared from it
    (with a 2 px band round it) before the rest is searched again.
    """
    chains = []
    for attempt in range(max_paths):
        if attempt == 0:
            # The piece is one 8-connected component of ``area >= min_length_px`` pixels: its own biggest.
            biggest_piece = piece
        else:
            if piece.sum() < min_length_px:
                break
            sub_n, sub_labels, sub_stats = label_pieces(piece)
            biggest = 1 + int(np.argmax(sub_stats[1:, cv2.CC_STAT_AREA]))
            if sub_stats[biggest, cv2.CC_STAT_AREA] < min_length_px:
                break
            biggest_piece = sub_labels == biggest
        path = _diameter_path(biggest_piece)
        if len(path) >= min_length_px:
            chains.append(np.column_stack([path[:, 1], path[:, 0]]).astype(np.float64))
        drawn = np.zeros(piece.shape, np.uint8)
        drawn[path[:, 0], path[:, 1]] = 1
        drawn = cv2.dilate(drawn, np.ones((5, 5), np.uint8))
        piece &= drawn == 0
        if len(path) < min_length_px:
            break
    return chains


def split_at_corners(chain: np.ndarray, window_px: int = 8, max_turn_deg: float = 35.0) -> list[np.ndarray]:
    """Split an ordered pixel chain where its direction turns by more than ``max_turn_deg``.

    The direction before and after each point is taken over ``window_px``
    pixels of chain; the sharpest turn above the limit is cut first, then
    each part is searched again.

    Parameters
    ----------
    chain : ndarray, shape (N, 2)
    window_px : int
    max_turn_deg : float

    Returns
    -------
    list of ndarray, shape (K, 2)
    """
    chain = np.asarray(chain, dtype=np.float64)
    k = int(window_px)
    if len(chain) < 2 * k + 2:
        return [chain]
    before = chain[k:-k] - chain[:-2 * k]
    after = chain[2 * k:] - chain[k:-k]
    cos = (before * after).sum(axis=1) / np.maximum(np.linalg.norm(before, axis=1) * np.linalg.norm(after, axis=1), 1e-9)
    turn = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    worst = int(np.argmax(turn))
    if turn[worst] <= max_turn_deg:
        return [chain]
    cut = worst + k
    return split_at_corners(chain[:cut], k, max_turn_deg) + split_at_corners(chain[cut + 1:], k, max_turn_deg)


def _end_directions(chains: list[np.ndarray], reach: int) -> tuple[np.ndarray, np.ndarray]:
    """Each chain's two ends and the unit directions pointing out of it there, over ``reach`` px.

    Returns ``ends, out`` of shape (N, 2, 2): index 1 is the chain's start,
    index 0 its end (the order :func:`join_chains` tries them in).
    """
    ends = np.empty((len(chains), 2, 2))
    out = np.empty((len(chains), 2, 2))
    for n, chain in enumerate(chains):
        k = min(reach, len(chain) - 1)
        ends[n, 0], ends[n, 1] = chain[-1], chain[0]
        out[n, 0], out[n, 1] = chain[-1] - chain[-1 - k], chain[0] - chain[k]
    norm = np.sqrt(out[..., 0] * out[..., 0] + out[..., 1] * out[..., 1])
    return ends, out / np.maximum(norm, 1e-9)[..., None]


def join_chains(chains: list[np.ndarray], max_gap_px: float, max_angle_deg: float = 20.0,
                reach_px: int = 15) -> list[np.ndarray]:
    """Join chains that continue each other across a short break.

    A seam's band can break where rust or a weak gap drops below the
    threshold. Two chains are joined when an end of one is within
    ``max_gap_px`` of an end of the other, and the step between them and
    both end directions agree within ``max_angle_deg``. The closest such
    pair is joined first, then the next, until none is left. Every pair of
    ends is tested at once (arrays of chains x chains x ends x ends): a
    textured image gives a hundred chains, and pair by pair in Python this
    was a sixth of the detector's time.

    Parameters
    ----------
    chains : list of ndarray, shape (N, 2)
        Ordered pixel chains.
    max_gap_px : float
    max_angle_deg : float
    reach_px : int
        Chain length over which the end directions are measured.

    Returns
    -------
    list of ndarray, shape (K, 2)
        Longest first.
    """
    chains = [np.asarray(c, dtype=np.float64) for c in chains]
    cos_limit = np.cos(np.radians(max_angle_deg))
    while len(chains) > 1:
        ends, out = _end_directions(chains, reach_px)
        n = len(chains)
        # Axes: chain a, chain b, a's end (end, start), b's end (start, end): b continues a.
        b_order = [1, 0]
        pa = ends[:, None, :, None, :]
        pb = ends[None, :, None, b_order, :]
        step = pb - pa
        gap = np.sqrt(step[..., 0] * step[..., 0] + step[..., 1] * step[..., 1])
        out_a = out[:, None, :, None, :]
        into_b = -out[None, :, None, b_order, :]
        aligned = out_a[..., 0] * into_b[..., 0] + out_a[..., 1] * into_b[..., 1] >= cos_limit
        with np.errstate(invalid="ignore", divide="ignore"):
            towards = (step[..., 0] / gap) * out_a[..., 0] + (step[..., 1] / gap) * out_a[..., 1] >= cos_limit
        ok = (gap <= max_gap_px) & aligned & ((gap <= 1.0) | towards)
        ok[np.arange(n), np.arange(n)] = False
        if not ok.any():
            break
        # The closest pair; among equals the first in (a, b, a's end, b's end) order.
        flat = int(np.argmin(np.where(ok, gap, np.inf).ravel()))
        i, j, a_end, b_end = np.unravel_index(flat, ok.shape)
        a = chains[i][::-1] if a_end == 1 else chains[i]
        b = chains[j] if b_end == 0 else chains[j][::-1]
        joined = np.vstack([a, b])
        chains = [c for k, c in enumerate(chains) if k not in (i, j)] + [joined]
    chains.sort(key=len, reverse=True)
    return chains
