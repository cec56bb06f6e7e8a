"""Stage 2: the exact square median filter (the paper's 10x10, applied twice).

Two implementations of the same filter:

- :func:`median_reference`: ``scipy.ndimage.median_filter`` (the definition);
- :func:`median_fast`: a numba kernel with Huang's sliding histogram that
  matches the reference pixel for pixel, borders included.

Window and border, for a ``size`` x ``size`` window (size may be even):
the output pixel ``(i, j)`` is the value of rank ``size * size // 2``
(0-based, so the *upper* median for an even count) among the input pixels
``(i + a, j + b)`` with ``a, b`` in ``-(size // 2) .. size - 1 - size // 2``;
for the paper's size 10 that is offsets ``-5 .. +4``, which is what SciPy does
with ``origin=0``. Pixels outside the image are mirrored with the edge pixel
repeated (SciPy ``mode='reflect'``, OpenCV ``BORDER_REFLECT``, NumPy
``np.pad(mode='symmetric')``).
"""

from __future__ import annotations

import numba
import numpy as np
from scipy import ndimage

__all__ = ["median_reference", "median_fast", "median_filter", "median_passes"]


def _check(image: np.ndarray, size: int) -> np.ndarray:
    image = np.asarray(image)
    if image.ndim != 2 or image.dtype != np.uint8:
        raise ValueError(f"median filter expects a 2-D uint8 image, got shape {image.shape} dtype {image.dtype}")
    if int(size) != size or size < 1:
        raise ValueError(f"median size must be a positive integer, got {size!r}")
    return image


def median_reference(image: np.ndarray, size: int = 10) -> np.ndarray:
    """Square median filter by ``scipy.ndimage.median_filter`` (the reference).

    Parameters
    ----------
    image : ndarray, shape (H, W), uint8
    size : int
        Window side in pixels; even sizes are allowed (see module docstring
        for the window offsets).

    Returns
    -------
    ndarray, shape (H, W), uint8
    """
    image = _check(image, size)
    return ndimage.median_filter(image, size=int(size), mode="reflect")


@numba.njit(cache=True, nogil=True)
def _huang(padded, h, w, size, rank):
    """Huang's sliding-histogram median over ``padded`` (the image padded by the window).

    The window walks the rows in a snake (right on even rows, left on odd
    rows) so that each step replaces one column or one row of ``size``
    pixels; ``below`` counts the window pixels below the current median
    ``m`` so the median moves by a few bins per step instead of a rescan.
    """
    out = np.empty((h, w), np.uint8)
    hist = np.zeros(256, np.int32)
    for r in range(size):
        for c in range(size):
            hist[padded[r, c]] += 1
    m = 0
    below = 0
    while below + hist[m] <= rank:
        below += hist[m]
        m += 1
    j = 0
    for i in range(h):
        if i > 0:
            # Down one row at column j: drop padded row i-1, add row i+size-1.
            for c in range(j, j + size):
                x = padded[i - 1, c]
                hist[x] -= 1
                below -= x < m
                y = padded[i + size - 1, c]
                hist[y] += 1
                below += y < m
            while below > rank:
                m -= 1
                below -= hist[m]
            while below + hist[m] <= rank:
                below += hist[m]
                m += 1
        out[i, j] = m
        step = 1 if i % 2 == 0 else -1
        for _ in range(w - 1):
            if step == 1:
                old_c = j
                new_c = j + size
            else:
                old_c = j + size - 1
                new_c = j - 1
            for r in range(i, i + size):
                x = padded[r, old_c]
                hist[x] -= 1
                below -= x < m
                y = padded[r, new_c]
                hist[y] += 1
                below += y < m
            j += step
            while below > rank:
                m -= 1
                below -= hist[m]
            while below + hist[m] <= rank:
                below += hist[m]
                m += 1
            out[i, j] = m
    return out


@numba.njit(cache=True, nogil=True)
def _huang10(padded, h, w):
    """:func:`_huang` for the paper's 10x10 window (rank 50).

    The same algorithm with the window side a compile-time constant, so the
    ten updates of each step unroll: ~15 % faster, and the median runs on
    every frame.
    """
    rank = 50
    out = np.empty((h, w), np.uint8)
    hist = np.zeros(256, np.int32)
    for r in range(10):
        for c in range(10):
            hist[padded[r, c]] += 1
    m = 0
    below = 0
    while below + hist[m] <= rank:
        below += hist[m]
        m += 1
    j = 0
    for i in range(h):
        if i > 0:
            d = 0
            for c in range(10):
                x = padded[i - 1, j + c]
                y = padded[i + 9, j + c]
                hist[x] -= 1
                hist[y] += 1
                d += (y < m) - (x < m)
            below += d
            while below > rank:
                m -= 1
                below -= hist[m]
            while below + hist[m] <= rank:
                below += hist[m]
                m += 1
        out[i, j] = m
        if i % 2 == 0:
            for _ in range(w - 1):
                d = 0
                for r in range(10):
                    x = padded[i + r, j]
                    y = padded[i + r, j + 10]
                    hist[x] -= 1
                    hist[y] += 1
                    d += (y < m) - (x < m)
                below += d
                j += 1
                while below > rank:
                    m -= 1
                    below -= hist[m]
                while below + hist[m] <= rank:
                    below += hist[m]
                    m += 1
                out[i, j] = m
        else:
            for _ in range(w - 1):
                d = 0
                for r in range(10):
                    x = padded[i + r, j + 9]
                    y = padded[i + r, j - 1]
                    hist[x] -= 1
                    hist[y] += 1
                    d += (y < m) - (x < m)
                below += d
                j -= 1
                while below > rank:
                    m -= 1
                    below -= hist[m]
                while below + hist[m] <= rank:
                    below += hist[m]
                    m += 1
                out[i, j] = m
    return out


def median_fast(image: np.ndarray, size: int = 10) -> np.ndarray:
    """Square median filter, numba kernel; equal to :func:`median_reference` pixel for pixel.

    Parameters
    ----------
    image : ndarray, shape (H, W), uint8
    size : int
        Window side in pixels (even allowed; the paper's is 10).

    Returns
    -------
    ndarray, shape (H, W), uint8

    Notes
    -----
    Huang's algorithm: ``2 * size`` histogram updates per pixel and a median
    pointer that moves a few bins per step, about 24 ms per 10x10 pass on a
    1280x960 frame on one core. Compiled on first use and cached on disk.
    """
    image = _check(image, size)
    size = int(size)
    before = size // 2
    after = size - 1 - before
    # 'symmetric' is SciPy's 'reflect' (edge pixel repeated).
    padded = np.pad(image, ((before, after), (before, after)), mode="symmetric")
    if size == 10:
        return _huang10(padded, image.shape[0], image.shape[1])
    return _huang(padded, image.shape[0], image.shape[1], size, (size * size) // 2)


def median_filter(image: np.ndarray, size: int = 10, implementation: str = "fast") -> np.ndarray:
    """One pass of the square median filter with the chosen implementation.

    Parameters
    ----------
    image : ndarray, shape (H, W), uint8
    size : int
        Window side in pixels.
    implementation : {"fast", "reference"}
        Numba kernel or SciPy; both give the same result.
    """
    if implementation == "fast":
        return median_fast(image, size)
    if implementation == "reference":
        return median_reference(image, size)
    raise ValueError(f"implementation must be 'fast' or 'reference', got {implementation!r}")


def median_passes(image: np.ndarray, size: int = 10, passes: int = 2, implementation: str = "fast") -> np.ndarray:
    """The paper's stage 2: the ``size`` x ``size`` median applied ``passes`` times.

    Parameters
    ----------
    image : ndarray, shape (H, W), uint8
    size : int
        Window side (paper: 10).
    passes : int
        Number of applications (paper: 2). 0 returns a copy.
    implementation : {"fast", "reference"}

    Returns
    -------
    ndarray, shape (H, W), uint8
    """
    if int(passes) != passes or passes < 0:
        raise ValueError(f"median passes must be a non-negative integer, got {passes!r}")
    out = np.array(image, copy=True)
    for _ in range(int(passes)):
        out = median_filter(out, size, implementation)
    return out
