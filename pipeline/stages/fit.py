"""Stage 7: a smoothing polynomial through the skeleton points (the seam).

The paper fits a polynomial through the skeleton without saying in which
frame or of which degree. Here:

- *Frame*: the polynomial is ``n = p(s)`` in the frame of the chain's chord
  (``s`` along the chord from its first to its last point, ``n`` across it),
  so straight and parabolic seams at any angle are single-valued. When the
  chain folds back in that frame (``s`` not monotonic), the fit falls back to
  two polynomials ``u(t), v(t)`` of the normalised arc length ``t``.
- *Degree*: given, or chosen per seam by the Bayesian information criterion
  ``BIC = n_eff ln(RSS / n) + (d + 1) ln n_eff`` over degrees 1..``max_degree``;
  skeleton pixels a few pixels apart are not independent measurements, so
  ``n_eff`` counts one point per ``correlation_px``.
- *Robustness*: two passes; the second drops points more than
  ``max(3 rms, 1.5 px)`` off the first fit (texture spurs on the skeleton).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.polynomial import polynomial as P

__all__ = ["SeamFit", "fit_seam"]


@dataclass
class SeamFit:
    """A fitted seam curve.

    Attributes
    ----------
    kind : {"graph", "parametric"}
        ``n = p(s)`` in the chord frame, or ``(u, v) = (pu(t), pv(t))``.
    origin : ndarray, shape (2,)
        Chord frame origin (the chain's first point), px.
    axis, normal : ndarray, shape (2,)
        Unit chord direction and its normal (``normal = (-axis_v, axis_u)``).
    scale : float
        ``s`` (or arc length) is divided by this before the polynomial, for conditioning.
    coeffs : ndarray, shape (degree + 1,) or (2, degree + 1)
        Polynomial coefficients, lowest order first.
    t_range : ndarray, shape (2,)
        Parameter range covered by the data (``s / scale`` or ``t``).
    degree : int
    residual_rms_px : float
        RMS distance of the kept points from the curve.
    n_points : int
        Points kept in the final fit.
    """

    kind: str
    origin: np.ndarray
    axis: np.ndarray
    normal: np.ndarray
    scale: float
    coeffs: np.ndarray
    t_range: np.ndarray
    degree: int
    residual_rms_px: float
    n_points: int

    def evaluate(self, t: np.ndarray) -> np.ndarray:
        """Curve points ``(u, v)`` at parameters ``t``, shape (N, 2)."""
        t = np.asarray(t, dtype=np.float64)
        if self.kind == "graph":
            n = P.polyval(t, self.coeffs)
            return self.origin + np.outer(t * self.scale, self.axis) + np.outer(n, self.normal)
        return np.column_stack([P.polyval(t, self.coeffs[0]), P.polyval(t, self.coeffs[1])])

    def sample(self, step_px: float = 1.0, t_range: tuple[float, float] | None = None) -> np.ndarray:
        """Points along the curve about ``step_px`` apart in arc length, first to last, shape (N, 2)."""
        lo, hi = self.t_range if t_range is None else t_range
        dense = self.evaluate(np.linspace(lo, hi, 2048))
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
        if arc[-1] <= 0:
            return dense[:1]
        count = max(2, int(np.ceil(arc[-1] / step_px)) + 1)
        targets = np.linspace(0.0, arc[-1], count)
        t = np.interp(targets, arc, np.linspace(lo, hi, 2048))
        return self.evaluate(t)

    def tangent(self, t: np.ndarray) -> np.ndarray:
        """Unit tangents ``d(u, v)/dt`` at ``t``, shape (N, 2)."""
        t = np.asarray(t, dtype=np.float64)
        if self.kind == "graph":
            dn = P.polyval(t, P.polyder(self.coeffs))
            vec = np.outer(np.full_like(t, self.scale), self.axis) + np.outer(dn, self.normal)
        else:
            vec = np.column_stack([P.polyval(t, P.polyder(self.coeffs[0])), P.polyval(t, P.polyder(self.coeffs[1]))])
        return vec / np.linalg.norm(vec, axis=1, keepdims=True)


def _select(t, y, degree, max_degree, n_eff):
    """Least-squares polynomial of the given or BIC-chosen degree; returns coeffs, degree, rss."""
    n = len(t)
    degrees = [degree] if degree is not None else range(1, max_degree + 1)
    best = None
    for d in degrees:
        d = min(d, n - 1)
        coeffs = P.polyfit(t, y, d)
        rss = float(np.sum((P.polyval(t, coeffs) - y) ** 2))
        # Floor on the residual: pixel quantisation sets a noise of ~1/sqrt(12) px.
        bic = n_eff * np.log(max(rss / n, 1e-4)) + (d + 1) * np.log(max(n_eff, 2.0))
        if best is None or bic < best[0] - 1e-9:
            best = (bic, coeffs, d, rss)
    return best[1], best[2], best[3]


def fit_seam(points: np.ndarray, degree: int | None = None, max_degree: int = 5,
             correlation_px: float = 3.0) -> SeamFit:
    """Fit a smoothing polynomial through ordered skeleton points (paper stage 7).

    Parameters
    ----------
    points : ndarray, shape (N, 2), float
        Skeleton pixels ``(u, v)`` ordered along the seam, N >= 3.
    degree : int, optional
        Polynomial degree; None chooses 1..``max_degree`` by BIC.
    max_degree : int
        Largest degree tried.
    correlation_px : float
        Spacing of independent measurements along the chain (for BIC).

    Returns
    -------
    SeamFit
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 2 or len(points) < 3:
        raise ValueError(f"fit_seam expects (N, 2) points with N >= 3, got shape {points.shape}")
    if degree is not None and (int(degree) != degree or degree < 1):
        raise ValueError(f"degree must be a positive integer or None, got {degree!r}")
    if max_degree < 1:
        raise ValueError(f"max_degree must be >= 1, got {max_degree!r}")
    origin = points[0]
    chord = points[-1] - points[0]
    length = float(np.linalg.norm(chord))
    if length < 1e-9:
        chord = points[len(points) // 2] - points[0]
        length = float(np.linalg.norm(chord)) or 1.0
    axis = chord / length
    normal = np.array([-axis[1], axis[0]])
    rel = points - origin
    s, n = rel @ axis, rel @ normal
    scale = max(length, 1.0)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    n_eff = max(arc[-1] / correlation_px, 3.0)
    # Folded in the chord frame: s goes back by more than a few pixels somewhere.
    folded = np.any(np.maximum.accumulate(s) - s > 3.0)
    keep = np.ones(len(points), bool)
    for _ in range(2):
        if not folded:
            coeffs, deg, rss = _select(s[keep] / scale, n[keep], degree, max_degree, n_eff)
            resid = np.abs(P.polyval(s / scale, coeffs) - n)
        else:
            t = arc / max(arc[-1], 1e-9)
            cu, du, ru = _select(t[keep], points[keep, 0], degree, max_degree, n_eff)
            cv, dv, rv = _select(t[keep], points[keep, 1], degree, max_degree, n_eff)
            deg = max(du, dv)
            cu = P.polyfit(t[keep], points[keep, 0], deg)
            cv = P.polyfit(t[keep], points[keep, 1], deg)
            coeffs = np.vstack([cu, cv])
            resid = np.hypot(P.polyval(t, cu) - points[:, 0], P.polyval(t, cv) - points[:, 1])
        rms = float(np.sqrt(np.mean(resid[keep] ** 2)))
        new_keep = resid <= max(3.0 * rms, 1.5)
        if new_keep.sum() < max(3, deg + 2) or np.array_equal(new_keep, keep):
            break
        keep = new_keep
    rms = float(np.sqrt(np.mean(resid[keep] ** 2)))
    if not folded:
        t_range = np.array([s[keep].min(), s[keep].max()]) / scale
        return SeamFit("graph", origin, axis, normal, scale, coeffs, t_range, int(deg), rms, int(keep.sum()))
    t_range = np.array([t[keep].min(), t[keep].max()])
    return SeamFit("parametric", origin, axis, normal, 1.0, coeffs, t_range, int(deg), rms, int(keep.sum()))
