"""A robust smoothing spline through noisy seam points (instead of one global polynomial).

The seam's centre line is smooth but not a polynomial of low degree in
general (a bent platband, a cut spline profile, lens distortion), and a few
of the points located across it are wrong (rust on the edge, a scratch
across the gap). Here:

- *Curve*: a parametric cubic P-spline ``(u, v) = C(t)``, ``t`` the arc
  length along the (lightly smoothed) input points: B-splines on knots
  ``knot_spacing_px`` apart, coefficients by penalised least squares with a
  third-difference penalty (Eilers and Marx 1996), which leaves parabolas
  unbiased. The penalty is set from
  ``smoothing_px``, the length below which bends are smoothed out, so it
  does not depend on how densely the seam is sampled. Unlike an
  interpolating or least-squares spline, it stays well defined across runs
  with no data (a rust patch), and it extrapolates as the parabola of its
  end (what following a seam beyond its ends needs).
- *Speed*: the 4 non-zero cubic B-splines of each point in closed form and
  the normal equations in band storage, solved by banded Cholesky. The
  uniform knots make evaluation closed form too, so the robust path needs
  no SciPy (whose import alone costs about a second of a one-shot
  ``bogie-sim detect``); ``tests/test_stages_reference.py`` checks the
  evaluation against ``scipy.interpolate.BSpline`` and the solve against
  ``scipy.linalg.solveh_banded``.
- *Robustness*: iteratively reweighted, Tukey's biweight on the residual
  across the curve, its scale ``1.4826 MAD`` (at least ``min_scale_px``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..kernels import native

__all__ = ["SplineCurve", "fit_spline_curve"]


@dataclass
class SplineCurve:
    """A fitted smooth curve: a cubic B-spline on uniform knots, vector valued.

    Attributes
    ----------
    coef : ndarray, shape (n_intervals + 3, 2)
        B-spline coefficients ``(u, v)``; the knots are
        ``knot_spacing_px * (-3 .. n_intervals + 3)``.
    knot_spacing_px : float
        Knot spacing (px of curve parameter).
    t_range : ndarray, shape (2,)
        Parameter range covered by the data (px of arc length).
    residual_rms_px : float
        RMS residual across the curve of the points that kept weight > 0.5.
    weights : ndarray, shape (N,)
        Final robust weight of each input point (0 = outlier).
    residuals : ndarray, shape (N,)
        Signed residual of each input point across the curve (px).
    params : ndarray, shape (N,)
        Curve parameter of each input point.
    """

    coef: np.ndarray
    knot_spacing_px: float
    t_range: np.ndarray
    residual_rms_px: float
    weights: np.ndarray
    residuals: np.ndarray
    params: np.ndarray

    @property
    def n_intervals(self) -> int:
        """Knot intervals over the data, ``[0, n_intervals * knot_spacing_px]``."""
        return len(self.coef) - 3

    def _at(self, t, derivative: bool) -> np.ndarray:
        # Beyond the knots the end intervals' cubics go on (extrapolation, as
        # scipy's BSpline with extrapolate=True): the interval is clipped, not x. A NaN
        # parameter takes interval 0 and gives NaN (as BSpline does). In C, a detection
        # evaluates a hundred curves: :func:`_at_reference` is the same, operation for operation
        # (``tests/test_stages_reference.py`` checks the bits).
        t = np.ascontiguousarray(np.asarray(t, dtype=np.float64).reshape(-1))
        return native.spline_at(t, float(self.knot_spacing_px), int(self.n_intervals),
                                np.ascontiguousarray(self.coef, np.float64), bool(derivative))

    def evaluate(self, t) -> np.ndarray:
        """Points ``(u, v)`` at parameters ``t``, shape (N, 2) (extrapolated outside the knots)."""
        return self._at(t, derivative=False)

    def tangent(self, t) -> np.ndarray:
        """Unit tangents at ``t``, shape (N, 2)."""
        d = self._at(t, derivative=True)
        return d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)

    def normal(self, t) -> np.ndarray:
        """Unit normals ``(-dv, du)`` at ``t``, shape (N, 2) (the convention of ``profile.normals_of``)."""
        d = self.tangent(t)
        return np.column_stack([-d[:, 1], d[:, 0]])

    def sample(self, step_px: float = 1.0, t_range=None) -> tuple[np.ndarray, np.ndarray]:
        """Points about ``step_px`` apart in arc length over ``t_range`` (default: the data's).

        Returns
        -------
        points : ndarray, shape (M, 2)
        t : ndarray, shape (M,)
            Their parameters.
        """
        lo, hi = self.t_range if t_range is None else t_range
        if hi <= lo:
            t = np.array([lo], np.float64)
            return self.evaluate(t), t
        count = max(64, int((hi - lo) / max(step_px, 1e-3) * 4) + 1)
        dense_t = np.linspace(lo, hi, count)
        dense = self.evaluate(dense_t)
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
        n = max(2, int(np.ceil(arc[-1] / step_px)) + 1)
        t = np.interp(np.linspace(0.0, arc[-1], n), arc, dense_t)
        return self.evaluate(t), t

    def length_px(self, t_range=None) -> float:
        """Arc length over ``t_range`` (default: the data's)."""
        points, _ = self.sample(1.0, t_range)
        return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum()) if len(points) > 1 else 0.0


def _at_reference(curve: "SplineCurve", t, derivative: bool) -> np.ndarray:
    """:meth:`SplineCurve._at` in NumPy: the interval of each parameter (clipped to the knots), its
    basis (:func:`_cubic_basis` or :func:`_cubic_basis_derivative`), the design times the coefficients."""
    u = np.asarray(t, dtype=np.float64).reshape(-1) / curve.knot_spacing_px
    first = np.floor(u)
    first[np.isnan(first)] = 0.0  # (infinities are clipped to the end intervals below)
    first = np.clip(first, 0, curve.n_intervals - 1).astype(np.int64)
    with np.errstate(invalid="ignore"):
        basis = (_cubic_basis_derivative if derivative else _cubic_basis)(u - first)
    if derivative:
        basis = basis / curve.knot_spacing_px
    return _evaluate_design(first, basis, curve.coef)


def _chord_parameter(points: np.ndarray) -> np.ndarray:
    """Arc length along the points after a short running mean (so noise does not stretch it)."""
    n = len(points)
    k = min(9, n if n % 2 == 1 else n - 1)
    if k >= 3:
        # The ends repeated (np.pad's "edge") and a zero row in front, in one concatenation.
        half = k // 2
        pad = np.concatenate([np.zeros((1, 2)), np.repeat(points[:1], half, axis=0), points,
                              np.repeat(points[-1:], half, axis=0)])
        c = np.cumsum(pad, axis=0)
        smooth = (c[k:] - c[:-k]) / k
    else:
        smooth = points
    step = np.linalg.norm(np.diff(smooth, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(step)])


def _cubic_basis(x: np.ndarray) -> np.ndarray:
    """The 4 uniform cubic B-splines of an interval at local coordinate ``x`` (0..1 inside it), shape (N, 4).

    ``(1-x)^3/6, (3x^3 - 6x^2 + 4)/6, (-3x^3 + 3x^2 + 3x + 1)/6, x^3/6``:
    the weights of coefficients ``j .. j + 3`` in interval ``j``.
    """
    x2, x3 = x * x, x * x * x
    out = np.empty((len(x), 4))
    out[:, 0] = (1 - x) ** 3
    out[:, 1] = 3 * x3 - 6 * x2 + 4
    out[:, 2] = -3 * x3 + 3 * x2 + 3 * x + 1
    out[:, 3] = x3
    out /= 6.0
    return out


def _cubic_basis_derivative(x: np.ndarray) -> np.ndarray:
    """``d/dx`` of :func:`_cubic_basis`, shape (N, 4)."""
    x2 = x * x
    return np.column_stack([-0.5 * (1 - x) ** 2, 1.5 * x2 - 2 * x, -1.5 * x2 + x + 0.5, 0.5 * x2])


def _uniform_cubic_basis(t: np.ndarray, spacing: float, n_intervals: int) -> tuple[np.ndarray, np.ndarray]:
    """The interval and the 4 non-zero uniform cubic B-splines at each ``t`` in ``[0, n_intervals * spacing]``.

    With knots ``spacing * (-3 .. n_intervals + 3)``, the point in interval
    ``j`` (local coordinate ``x`` in [0, 1)) meets coefficients ``j .. j + 3``
    with the weights of :func:`_cubic_basis`.
    """
    u = np.clip(t / spacing, 0.0, n_intervals - 1e-9)
    first = np.floor(u).astype(np.int64)
    return first, np.ascontiguousarray(_cubic_basis(u - first))


def _assemble(first: np.ndarray, values: np.ndarray, weights: np.ndarray, points: np.ndarray,
              n_coef: int) -> tuple[np.ndarray, np.ndarray]:
    """Upper band storage of ``B^T W B`` and ``B^T W P`` for a B-spline design (``values[i, a]`` at column ``first[i] + a``)."""
    return native.spline_assemble(np.ascontiguousarray(first, np.int64), np.ascontiguousarray(values, np.float64),
                                  np.ascontiguousarray(weights, np.float64), np.ascontiguousarray(points, np.float64),
                                  int(n_coef))


def _evaluate_design(first: np.ndarray, values: np.ndarray, coef: np.ndarray) -> np.ndarray:
    """``sum_a values[i, a] * coef[first[i] + a]``, shape (N, 2)."""
    return native.spline_evaluate(np.ascontiguousarray(first, np.int64), np.ascontiguousarray(values, np.float64),
                                  np.ascontiguousarray(coef, np.float64))


def _solve_banded_spd(band: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve the symmetric positive definite system given in upper band storage (``band[u + i - j, j] = A[i, j]``),
    by banded Cholesky (``scipy.linalg.solveh_banded``'s storage and algorithm)."""
    return native.solveh_banded_upper(np.ascontiguousarray(band, np.float64), np.ascontiguousarray(rhs, np.float64))


@lru_cache(maxsize=256)
def _band_penalty(n_coef: int, order: int, width: int) -> np.ndarray:
    """Upper band storage (``width`` rows) of ``D^T D``, D the ``order``-th difference matrix.

    Cached (a detection fits a hundred splines of a few sizes): read-only, scale it into a new array.
    """
    stencil = np.diff(np.eye(order + 1), order, axis=0)[0]
    band = np.zeros((width, n_coef))
    rows = n_coef - order
    for a in range(order + 1):
        for c in range(a, order + 1):
            band[width - 1 - (c - a), c:c + rows] += stencil[a] * stencil[c]
    band.flags.writeable = False
    return band


def fit_spline_curve(points: np.ndarray, weights: np.ndarray | None = None, smoothing_px: float = 40.0,
                     knot_spacing_px: float | None = None, iterations: int = 4, tukey_c: float = 4.685,
                     min_scale_px: float = 0.3) -> SplineCurve:
    """Robust penalised cubic spline through ordered points.

    Parameters
    ----------
    points : ndarray, shape (N, 2)
        Points ``(u, v)`` in order along the curve, N >= 4.
    weights : ndarray, shape (N,), optional
        Prior weights (>= 0), e.g. how clearly each point was located.
    smoothing_px : float
        Bends shorter than about this are smoothed out.
    knot_spacing_px : float, optional
        Knot spacing; default ``smoothing_px / 3``.
    iterations : int
        Robust reweighting passes (0: plain weighted fit).
    tukey_c : float
        Tukey biweight constant in units of the residual scale.
    min_scale_px : float
        Floor on the residual scale (pixel quantisation).

    Returns
    -------
    SplineCurve
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 2 or len(points) < 4:
        raise ValueError(f"fit_spline_curve expects (N, 2) points with N >= 4, got shape {points.shape}")
    if smoothing_px <= 0:
        raise ValueError(f"smoothing_px must be > 0, got {smoothing_px!r}")
    prior = np.ones(len(points)) if weights is None else np.clip(np.asarray(weights, dtype=np.float64), 0.0, None)
    if prior.shape != (len(points),):
        raise ValueError(f"weights must be shape ({len(points)},), got {prior.shape}")
    t = _chord_parameter(points)
    length = float(t[-1])
    spacing = float(knot_spacing_px or smoothing_px / 3.0)
    n_intervals = max(1, int(np.ceil(length / spacing)))
    degree = 3
    # Uniform knots running on past both ends (not clamped): then the
    # coefficients of a polynomial are a polynomial in their index, and the
    # difference penalty leaves it alone right up to the ends.
    spacing = max(length, 1e-6) / n_intervals
    n_coef = n_intervals + degree  # knots spacing * (-degree .. n_intervals + degree)
    width = degree + 1
    first, values = _uniform_cubic_basis(t, spacing, n_intervals)
    # Third differences of the coefficients: a parabola (the paper's parabolic
    # seam) is left unpenalised, so heavy smoothing does not bias it, near the
    # ends either. Weighted so that the equivalent kernel is about
    # smoothing_px wide whatever the sampling.
    order = min(3, n_coef - 1)
    points_per_interval = len(points) / n_intervals
    lam = points_per_interval * (smoothing_px / spacing) ** (2 * order)
    # Everything in band storage: no dense products or LU (the band's
    # outside would fill with subnormal numbers, slow in some BLAS builds).
    penalty = lam * _band_penalty(n_coef, order, width)
    penalty[-1] += 1e-9
    # The reweighting loop in C (pipeline/_native.c, spline_irls): the same operations as
    # _reweighted_fits, which tests/test_native_kernels.py checks it against bit for bit.
    coef, residuals, robust = native.spline_irls(
        np.ascontiguousarray(first, np.int64), np.ascontiguousarray(values, np.float64), np.ascontiguousarray(prior),
        np.ascontiguousarray(points), np.ascontiguousarray(penalty), int(iterations), float(tukey_c),
        float(min_scale_px))
    final = prior * robust
    kept = final > 0.5 * (prior.max() if prior.max() > 0 else 1.0)
    rms = float(np.sqrt(np.mean(residuals[kept] ** 2))) if kept.any() else float("inf")
    kept_t = t[final > 0] if (final > 0).any() else t
    return SplineCurve(coef=coef, knot_spacing_px=spacing, t_range=np.array([kept_t.min(), kept_t.max()]), residual_rms_px=rms,
                       weights=final, residuals=residuals, params=t)


def _reweighted_fits(first, values, prior, points, penalty, n_coef, iterations, tukey_c, min_scale_px):
    """The reweighting loop of :func:`fit_spline_curve` in NumPy: the reference ``native.spline_irls`` is held to.

    Returns ``(coef, residuals, robust)``.
    """
    robust = np.ones(len(points))
    residuals = np.zeros(len(points))
    coef = None
    for it in range(iterations + 1):
        w = prior * robust
        if w.sum() <= 0:
            w = prior + 1e-12
        band, rhs = _assemble(first, values, w, points, n_coef)
        coef = _solve_banded_spd(band + penalty, rhs)
        fitted = _evaluate_design(first, values, coef)
        # The points are dense along a smooth curve: differences of the fit give its direction.
        tangent = np.gradient(fitted, axis=0)
        tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-12)
        normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
        residuals = ((points - fitted) * normal).sum(axis=1)
        if it == iterations:
            break
        good = prior > 0
        scale = 1.4826 * float(np.median(np.abs(residuals[good]))) if good.any() else 0.0
        scale = max(scale, min_scale_px)
        u = residuals / (tukey_c * scale)
        robust = np.where(np.abs(u) < 1.0, (1.0 - u * u) ** 2, 0.0)
    return coef, residuals, robust
