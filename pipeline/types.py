"""The detector's output: seams in pixels and the detection that holds them (docs/contracts.md)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Seam", "Detection", "start_first", "ends_at_border", "start_detection"]


def ends_at_border(points: np.ndarray, image_size: tuple[int, int], margin_px: float) -> tuple[bool, bool]:
    """Whether each end of a seam lies within ``margin_px`` of the image border.

    A seam whose end is that close to the border is cut by the frame: the
    profiles across it lose one flank there, so no detector can tell that
    the gap ends; its real end is out of view.

    Parameters
    ----------
    points : ndarray, shape (N, 2)
        ``(u, v)`` px, start first.
    image_size : (int, int)
        ``(width, height)``.
    margin_px : float
        About the half-width of what the detector reads across the seam.

    Returns
    -------
    (bool, bool)
        ``(start, end)``.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(points) == 0:
        return (False, False)
    w, h = image_size

    def cut(p):
        return bool(min(p[0], p[1], w - 1 - p[0], h - 1 - p[1]) <= margin_px)

    return (cut(points[0]), cut(points[-1]))


def start_first(points: np.ndarray, *per_point: np.ndarray):
    """Order a seam by the rule of :class:`Seam`: start at the end with the smaller ``u``, then ``v``.

    Parameters
    ----------
    points : ndarray, shape (N, 2)
    *per_point : ndarray, shape (N, ...)
        Values along the seam (e.g. gap width), reversed with the points.

    Returns
    -------
    ndarray or tuple of ndarray
        ``points`` alone when no ``per_point`` arrays are given, else ``(points, *per_point)``.
    """
    a, b = points[0], points[-1]
    arrays = (points, *per_point)
    if (b[0], b[1]) < (a[0], a[1]):
        arrays = tuple(x[::-1].copy() for x in arrays)
    return arrays[0] if not per_point else arrays


@dataclass
class Seam:
    """One detected seam.

    Attributes
    ----------
    points_px : ndarray, shape (N, 2), float64
        Gap centre line ``(u, v)`` in pixels, ordered start -> end along the
        seam (start is the end with the smaller ``u``, then smaller ``v``).
    gap_width_px : ndarray, shape (N,), float64
        Gap width across the seam at each point, pixels.
    info : dict
        Per-seam diagnostics (fit degree, residual, band contrast...).
    confidence : float or None
        How sure the method is that this is a seam, 0..1 (the evidence
        behind it is in ``info["evidence"]``); None for a method that does
        not estimate one (written as ``null``).
    truncated : (bool, bool) or None
        Whether the start and the end of the seam are cut by the image
        border (the seam goes on out of view) rather than being its real
        ends; None until :func:`pipeline.detect` sets it by
        :func:`ends_at_border` for a method that does not.
    """

    points_px: np.ndarray
    gap_width_px: np.ndarray
    info: dict = field(default_factory=dict)
    confidence: float | None = None
    truncated: tuple[bool, bool] | None = None

    def __post_init__(self):
        self.points_px = np.asarray(self.points_px, dtype=np.float64).reshape(-1, 2)
        self.gap_width_px = np.asarray(self.gap_width_px, dtype=np.float64).reshape(-1)
        if len(self.gap_width_px) != len(self.points_px):
            raise ValueError(f"Seam: {len(self.points_px)} points but {len(self.gap_width_px)} gap widths")
        if self.confidence is not None:
            if not np.isfinite(self.confidence) or not 0.0 <= float(self.confidence) <= 1.0:
                raise ValueError(f"Seam: confidence must be in [0, 1], got {self.confidence!r}")
            self.confidence = float(self.confidence)
        if self.truncated is not None:
            self.truncated = (bool(self.truncated[0]), bool(self.truncated[1]))

    @property
    def length_px(self) -> float:
        """Arc length of the seam in pixels."""
        if len(self.points_px) < 2:
            return 0.0
        return float(np.linalg.norm(np.diff(self.points_px, axis=0), axis=1).sum())

    def to_dict(self) -> dict:
        """The seam entry of ``OUT.json`` in pixels (:func:`pipeline.plane.seam_record` adds mm)."""
        return {"points_px": self.points_px.tolist(), "gap_width_px": self.gap_width_px.tolist(),
                "confidence": self.confidence,
                "truncated": list(self.truncated) if self.truncated is not None else [False, False]}


@dataclass
class Detection:
    """Result of :func:`pipeline.detect` on one image.

    Attributes
    ----------
    found : bool
        At least one seam passed every check.
    method : str
        Registered method name that produced it.
    image_size : (int, int)
        ``(width, height)`` of the input.
    seams : list of Seam
        Longest first.
    timings_ms : dict of str to float
        Milliseconds per stage, plus ``"total"``.
    stages : dict of str to ndarray
        Debug images (uint8, grey (H, W) or RGB (H, W, 3)) when
        ``keep_stages=True``, else empty.
    diagnostics : dict
        Method-specific numbers: boundary lines and their side-line test,
        thresholds, rejected candidates and why.
    reason : str
        Why nothing was found; "" when found.
    """

    found: bool
    method: str
    image_size: tuple[int, int]
    seams: list[Seam] = field(default_factory=list)
    timings_ms: dict = field(default_factory=dict)
    stages: dict = field(default_factory=dict)
    diagnostics: dict = field(default_factory=dict)
    reason: str = ""

    def decisions(self) -> dict:
        """Which rule decided each boundary and each seam candidate, from :attr:`diagnostics` (issue 17, item 5).

        Returns
        -------
        dict
            ``boundaries``: one entry per Hough line the method tested
            (``rho``, ``theta_deg``, ``boundary``, ``rule``, ``reason``;
            empty for a method without the side-line test); ``candidates``:
            one per seam candidate (``accepted``, ``rule``, ``reason`` and
            what the method measured), or the method's ``rejected`` list
            where it keeps only that; ``seams``: the rule that accepted each
            reported seam.
        """
        lines = self.diagnostics.get("hough", {}).get("lines", [])
        keep = ("rho", "theta_deg", "votes", "d", "d_relative", "boundary", "rule", "reason")
        boundaries = [{k: line[k] for k in keep if k in line} for line in lines]
        if "candidates" in self.diagnostics:
            candidates = self.diagnostics["candidates"]
        else:
            candidates = [{"accepted": False, **r} for r in self.diagnostics.get("rejected", [])]
        simple = (bool, int, float, str, type(None))
        candidates = [{k: v for k, v in c.items()
                       if isinstance(v, simple + (np.generic,)) or k in ("trimmed_px", "extended_px")}
                      for c in candidates]
        return {"boundaries": boundaries, "candidates": candidates,
                "seams": [s.info.get("rule", "") for s in self.seams]}

    def to_dict(self) -> dict:
        """``OUT.json`` of ``bogie-sim detect`` in pixels (:func:`pipeline.plane.detection_record` adds mm)."""
        return {
            "found": bool(self.found),
            "image_size": [int(self.image_size[0]), int(self.image_size[1])],
            "method": self.method,
            "seams": [s.to_dict() for s in self.seams],
            "timings_ms": {k: float(v) for k, v in self.timings_ms.items()},
            "reason": self.reason,
        }


def start_detection(method: str, rgb: np.ndarray, params):
    """What every method's run begins with: ``(timer, stages, diagnostics, finish)``.

    ``timer`` is a :class:`pipeline.timing.StageTimer`, ``stages`` and
    ``diagnostics`` (holding ``params``' values) the dicts the method fills as it
    goes, and ``finish(found, seams, reason)`` the :class:`Detection` of them
    with its total time.
    """
    from .timing import StageTimer

    timer = StageTimer()
    h, w = rgb.shape[:2]
    stages: dict[str, np.ndarray] = {}
    diagnostics: dict = {"params": params.to_dict()}

    def finish(found: bool, seams: list, reason: str) -> Detection:
        timer.ms["total"] = sum(timer.ms.values())
        return Detection(found=found, method=method, image_size=(w, h), seams=seams, timings_ms=timer.ms,
                         stages=stages, diagnostics=diagnostics, reason=reason)

    return timer, stages, diagnostics, finish
