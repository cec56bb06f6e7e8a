"""``scan.png``: a scanned seam, its views and the errors along it (README "Scanning long seams").

Top: the seam seen from above, the coarse path the views were taken along,
each view's stop and the stretch of seam it contributed to the fused path
(rejected views in red). Bottom: across the seam, the fused path's error
(vision, camera and fusion together) and the torch's (what was welded),
against arc length, with each view's stretch drawn as a bar.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bogie_sim.reports.trial_figures import TORCH_STYLE, save_figure
from bogie_sim.trials.metrics import project_to_polyline
from pipeline.fusion import PolylineFrame
from pipeline.units import MM

__all__ = ["write_scan_figure"]


def write_scan_figure(result, path: Path) -> Path:
    """Draw the scan of one trial (``result.scan`` set, ``result.path`` planned) to ``path``."""
    import matplotlib.pyplot as plt

    scan = result.scan
    truth = result.truth.centreline_m[:, :2] / MM
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(10, 6.5), gridspec_kw={"height_ratios": [1.1, 1]})
    top.plot(truth[:, 0], truth[:, 1], color="0.6", lw=3, label="seam (truth)")
    if len(scan.coarse_mm):
        top.plot(scan.coarse_mm[:, 0], scan.coarse_mm[:, 1], "k--", lw=0.8, label=f"coarse path ({scan.source})")
    rejected = scan.fused.rejected if scan.fused is not None else {}
    for record in scan.views:
        colour = "tab:red" if record["view"] in rejected or record["points"] == 0 else "tab:blue"
        top.plot(*record["look_at_mm"], marker="+", color=colour, ms=8)
    if scan.fused is not None and len(scan.coarse_mm):
        colours = ("tab:blue", "tab:green")
        for k, (view, (lo, hi)) in enumerate(sorted(scan.fused.spans_mm.items())):
            inside = (scan.fused.arc_mm >= lo) & (scan.fused.arc_mm <= hi)
            top.plot(*scan.fused.points_mm[inside].T, color=colours[k % 2], lw=1)
    top.set_xlabel("x (mm)")
    top.set_ylabel("y (mm)")
    top.set_title(f"{result.trial}: {len(scan.views)} hand-eye views, {len(rejected)} rejected")
    top.legend(loc="best", fontsize=8)

    if scan.fused is not None:
        fused = project_to_polyline(scan.fused.points_mm, truth, extend_ends=True)
        bottom.plot(fused.arc, fused.signed, color="tab:blue", lw=1, label="fused path")
        if result.trace is not None:
            torch = result.trace.actual_mm[result.trace.welding]
            welded = project_to_polyline(torch, truth, extend_ends=True)
            bottom.plot(welded.arc, welded.signed, label="torch", **TORCH_STYLE)
        span = max(0.6, 1.2 * float(np.max(np.abs(fused.signed))))
        frame = PolylineFrame(scan.coarse_mm, extend_mm=1e4)
        for k, (view, (lo, hi)) in enumerate(sorted(scan.fused.spans_mm.items())):
            ends = project_to_polyline(frame.from_arc([lo, hi], [0.0, 0.0]), truth, extend_ends=True).arc
            level = -span * (0.75 + 0.1 * (k % 2))
            bottom.plot(ends, [level, level], color="0.4", lw=3, solid_capstyle="butt")
        bottom.set_ylim(-span, span)
    bottom.axhline(0.0, color="0.8", lw=0.8)
    bottom.set_xlabel("arc length along the seam (mm); bars: the stretch each view contributed")
    bottom.set_ylabel("error across the seam (mm)")
    bottom.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)
