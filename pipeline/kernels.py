"""The detector's compiled kernels, :mod:`pipeline._native` (pipeline/_native.c), or one line on how to build them.

The robust path's hand-written loops (the valley filter, ridge thinning, gap
edges, oriented Hough votes, the skeleton and its paths, the paper's grey
conversion, the spline's normal equations, banded solve and evaluation, the running
median, the chains' overlap) are C, compiled when the project is installed: importing them
costs a shared library's load, not numba's start-up and cache. A checkout
used without an install has no built module; the import then says what to
run instead of failing deep inside a stage.
"""

from __future__ import annotations

__all__ = ["native"]

try:
    from . import _native as native
except ImportError as err:  # never built, or built for another Python / NumPy
    reason = "is not built" if isinstance(err, ModuleNotFoundError) else f"does not load ({err})"
    raise ImportError(f"pipeline._native (the detector's C kernels, pipeline/_native.c) {reason}: run "
                      "`pip install -e .` or `python setup.py build_ext --inplace` in the project's folder") from None
