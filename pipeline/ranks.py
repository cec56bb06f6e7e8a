"""Order statistics of integer arrays (8-bit pixels, their differences) from their histogram.

``np.median`` and ``np.percentile`` partition every value; an integer array's
values at given ranks are read off its cumulative histogram in one pass, and
are the same values.
"""

from __future__ import annotations

import numpy as np

__all__ = ["values_at_ranks"]


def values_at_ranks(values: np.ndarray, ranks) -> np.ndarray:
    """The values of rank ``ranks`` (0-based, in sorted order) of a non-empty integer array, as float64.

    The element of rank r is the first value whose cumulative count passes r.
    """
    values = np.asarray(values).ravel()
    low = int(values.min())
    # Offset and widened in one pass (no intermediate array of the input's type).
    cumulative = np.cumsum(np.bincount(np.subtract(values, low, dtype=np.intp)))
    return np.searchsorted(cumulative, np.asarray(ranks), side="right").astype(np.float64) + low
