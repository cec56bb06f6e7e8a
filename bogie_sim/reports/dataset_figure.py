"""Where a detector fails on a data set: its failing items, truth in green and detection in red.

Drawn for `bogie-sim dataset-score --figure`: the items that did not succeed,
those where a wrong line was reported first (a seam found off the truth is
worse for a robot than none), then those where nothing was found, each
titled with its verdict, so that the failure classes can be read off one
page.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

__all__ = ["failures_figure", "pick_failures"]


def pick_failures(rows: list[dict], method: str, count: int) -> list[dict]:
    """Up to ``count`` of ``method``'s unsuccessful rows: wrong seams first (largest max CTE), then misses."""
    failed = [r for r in rows if r["method"] == method and not r["success"]]
    wrong = sorted((r for r in failed if r["found"]), key=lambda r: -_finite(r.get("cte_max_mm")))
    missed = [r for r in failed if not r["found"]]
    return (wrong + missed)[:count]


def _finite(value) -> float:
    return value if isinstance(value, (int, float)) and math.isfinite(value) else 0.0


def _verdict(row: dict) -> str:
    if row.get("seam_free"):
        return f"seam-free: {row.get('false_seams', 0)} false seam(s)"
    if not row["found"]:
        return "not found: " + (row.get("reason") or "").removeprefix("no candidate passed the checks: ")[:64]
    return f"max CTE {_finite(row.get('cte_max_mm')):.1f} mm, coverage {row['coverage']:.2f}"


def failures_figure(data: str | Path, rows: list[dict], method: str, path: Path, camera_given: bool = True,
                    count: int = 8, params: dict | None = None) -> list[str]:
    """Draw ``method``'s failing items of a scored data set (``score_split``'s rows) to ``path`` (PNG).

    Each item is detected again as it was scored (with or without its camera) to draw its seams.
    Returns the ids drawn, in order.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import pipeline
    from bogie_sim.learned.score import item_view
    from bogie_sim.reports.trial_figures import save_figure
    from pipeline.plane import SeamPlane

    data = Path(data)
    chosen = pick_failures(rows, method, count)
    columns = 2 if len(chosen) > 1 else 1
    lines = max(1, math.ceil(len(chosen) / columns))
    fig, axes = plt.subplots(lines, columns, figsize=(5.0 * columns, 3.9 * lines), squeeze=False, layout="constrained")
    for ax in axes.ravel():
        ax.set_axis_off()
    for ax, row in zip(axes.ravel(), chosen):
        record = json.loads((data / "items" / f"{row['id']}.json").read_text())
        rgb, camera, plane_z_m = item_view(data, record)
        plane = SeamPlane(camera, plane_z_m) if camera_given else None
        detection = pipeline.detect(rgb, method=method, params=params, plane=plane)
        ax.imshow(rgb)
        if record["seam"] is not None:
            truth = np.asarray(record["seam"]["polyline"], float)[np.asarray(record["seam"]["in_view"], bool)]
            ax.plot(truth[:, 0], truth[:, 1], color="lime", lw=0.8)
        for seam in detection.seams:
            ax.plot(seam.points_px[:, 0], seam.points_px[:, 1], color="red", lw=0.8, ls="--")
        joint = record["seam"]["joint_type"] if record["seam"] is not None else "seam-free"
        ax.set_title(f"{row['id']}: {joint}, {record.get('point', {}).get('lighting.preset', '')}\n"
                     f"{_verdict(row)}", fontsize=7)
    if not chosen:
        axes[0, 0].text(0.5, 0.5, "no failures", ha="center", va="center", fontsize=10)
    fig.suptitle(f"{method} on {data.name}{'' if camera_given else ' (no camera)'}: "
                 f"{len(chosen)} failures (truth green, detection red)", fontsize=9)
    save_figure(fig, path)
    return [row["id"] for row in chosen]
