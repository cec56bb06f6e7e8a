"""Impulse (salt-and-pepper) noise: found pixel by pixel and replaced, lines kept.

A dead or hot pixel, a bit error in transmission or a speck of spatter on
the lens is a single pixel far above or below *every* one of its eight
neighbours. A line, however thin (a 1 px gap, a scratch), is not: along the
line its neighbours are as dark as it is. So the switching median filter
below (Hwang and Haddad's adaptive median idea, in its simplest form)
replaces only those isolated extremes by the median of their 3x3
neighbourhood, and leaves every line and edge as it is. The margin that
makes a pixel an extreme is set from the image's own noise.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..kernels import native
from .profile import noise_level

__all__ = ["ImpulseRemoval", "remove_impulses", "isolated_extremes", "isolated_extremes_reference"]

# A pixel is an impulse when it is this many noise levels beyond all eight neighbours.
IMPULSE_K = 6.0
# ... and at least this many grey levels (a clean render has next to no noise).
MIN_MARGIN = 24.0
# Below this fraction of impulses, neighbouring pairs are too rare to look for in another pass.
DENSE_FRACTION = 1e-3


@dataclass(frozen=True)
class ImpulseRemoval:
    """What :func:`remove_impulses` did: the fraction of pixels replaced, the passes and the margin used."""

    fraction: float
    passes: int
    margin: float

    def to_dict(self) -> dict:
        return asdict(self)


def isolated_extremes(grey: np.ndarray, margin: float) -> np.ndarray:
    """Pixels more than ``margin`` above the brightest or below the darkest of their eight neighbours."""
    grey = np.ascontiguousarray(grey, dtype=np.uint8)
    if min(grey.shape) < 2:
        return np.zeros(grey.shape, bool)
    step = int(np.ceil(margin))
    # One pass over the image in C (pipeline/_native.c): the eight neighbours' extremes and both tests.
    return native.isolated_extremes(grey, step)


def isolated_extremes_reference(grey: np.ndarray, margin: float) -> np.ndarray:
    """:func:`isolated_extremes` written out on eight shifted views (NumPy): the test's reference."""
    padded = np.pad(grey, 1, mode="reflect")
    h, w = grey.shape
    shifts = [padded[1 + dy: 1 + dy + h, 1 + dx: 1 + dx + w]
              for dy in (-1, 0, 1) for dx in (-1, 0, 1) if dy or dx]
    highest, lowest = shifts[0].copy(), shifts[0].copy()
    for s in shifts[1:]:
        np.maximum(highest, s, out=highest)
        np.minimum(lowest, s, out=lowest)
    g = grey.astype(np.int16)
    step = int(np.ceil(margin))
    return (g > highest.astype(np.int16) + step) | (g < lowest.astype(np.int16) - step)


def _median_at(grey: np.ndarray, ys: np.ndarray, xs: np.ndarray) -> np.ndarray:
    """The 3x3 median (borders reflected) at the pixels ``(ys, xs)`` only: there are few of them."""
    h, w = grey.shape

    def reflect(index, size):
        index = np.abs(index)
        return np.where(index >= size, 2 * (size - 1) - index, index)

    windows = np.stack([grey[reflect(ys + dy, h), reflect(xs + dx, w)] for dy in (-1, 0, 1) for dx in (-1, 0, 1)])
    return np.median(windows, axis=0).astype(np.uint8)


def remove_impulses(grey: np.ndarray, max_passes: int = 3, noise: float | None = None
                    ) -> tuple[np.ndarray, ImpulseRemoval]:
    """Replace isolated extreme pixels of a uint8 grey image by their 3x3 median.

    Dense impulse noise leaves pairs of neighbouring impulses that are not
    isolated in the first pass; once their partners are replaced they are,
    so while a pass finds more than :data:`DENSE_FRACTION` of the pixels the
    filter runs again (at most ``max_passes``).

    Parameters
    ----------
    grey : ndarray, shape (H, W), uint8
    max_passes : int
    noise : float, optional
        ``noise_level(grey)`` when the caller has it already (it sets the margin).

    Returns
    -------
    grey : ndarray, uint8
        The image with the impulses replaced (the input itself when none).
    ImpulseRemoval
        The fraction of pixels replaced over all passes.
    """
    grey = np.ascontiguousarray(grey, dtype=np.uint8)
    margin = max(IMPULSE_K * (noise_level(grey) if noise is None else noise), MIN_MARGIN)
    out, replaced, passes = grey, 0, 0
    for _ in range(max_passes):
        hits = isolated_extremes(out, margin)
        count = int(np.count_nonzero(hits))
        if count == 0:
            break
        if out is grey:
            out = grey.copy()
        # Raster order, as out[hits] assigns (np.flatnonzero: np.nonzero of a 2-D mask is several times slower).
        ys, xs = np.divmod(np.flatnonzero(hits), hits.shape[1])
        out[ys, xs] = _median_at(out, ys, xs)
        replaced += count
        passes += 1
        if count < DENSE_FRACTION * grey.size:
            break  # a few stray pixels have no impulse partners to uncover
    return out, ImpulseRemoval(replaced / max(grey.size, 1), passes, float(margin))
