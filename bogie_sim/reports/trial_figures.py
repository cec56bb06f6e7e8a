"""A trial's figures as a welding engineer reads them (the paper's Figs. 12 and 13, and more).

``fig_paths.png``: the seam, the planned path and the torch in x-y, with the
legend beside the plot (it never covers the seam's end), and under it the
signed cross-track offset of the plan (vision) and of the torch along the
seam at a scale that shows sub-millimetre error, with the width of one
pixel on the table as a band. ``fig_errors.png``: the x and y error while
welding against arc length, with lines at the paper's bound (3 mm straight,
2 mm parabolic), and the cross-track error zoomed below.

No axis is narrower than half a pixel's footprint on the table: an error
that is float noise (1e-17 mm on a seam along x) is drawn as the flat line
it is, not blown up to fill the panel.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only: no display on a workshop PC or CI
# Figures are laid out at the resolution they are saved at (save_figure): the text measured for the layout is
# then the text drawn (matplotlib keeps it by resolution), not measured twice.
matplotlib.rcParams["figure.dpi"] = 110
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from bogie_sim.files import write_png_atomic  # noqa: E402
from bogie_sim.reports.footprint import pixel_footprint_mm  # noqa: E402  (here too: its older home)
from bogie_sim.trials.reproduce import PAPER_BOUND_MM  # noqa: E402
from pipeline.units import MM  # noqa: E402

__all__ = ["save_figure", "tight_pixels", "fixed_layout", "pixel_footprint_mm", "error_limits", "paths_figure",
           "errors_figure", "trial_figures"]

TRUTH_STYLE = dict(color="k", lw=2.5, alpha=0.35)
PLAN_STYLE = dict(color="tab:blue", ls="--", lw=1)
TORCH_STYLE = dict(color="tab:red", lw=1)
BOUND_STYLE = dict(color="tab:purple", ls="--", lw=1)


#: Figures' resolution (dots per inch) and the margin kept around what they draw (inches), as
#: ``savefig(dpi=110, bbox_inches="tight")`` gives.
FIGURE_DPI = matplotlib.rcParams["figure.dpi"]
PAD_INCHES = 0.1


def tight_pixels(fig, dpi: int = FIGURE_DPI, pad_inches: float = PAD_INCHES) -> np.ndarray:
    """``fig`` drawn once at ``dpi``, cropped to what it draws plus ``pad_inches``: (H, W, 3) uint8 RGB.

    What ``savefig(bbox_inches="tight")`` shows, at less than half its cost:
    it draws the figure twice (once only to measure it, once cropped) and
    measures every artist's extent, where this draws it once and crops the
    pixels to those that differ from the figure's colour (the margin in that
    colour). A figure's background is opaque.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    fig.set_dpi(dpi)
    canvas.draw()
    pixels = np.asarray(canvas.buffer_rgba())[:, :, :3]
    face = np.rint(np.asarray(fig.get_facecolor()[:3]) * 255).astype(np.uint8)
    drawn = np.any(pixels != face, axis=2)
    rows, cols = np.flatnonzero(drawn.any(axis=1)), np.flatnonzero(drawn.any(axis=0))
    pad = int(round(pad_inches * dpi))
    if not len(rows):  # nothing drawn: the margin alone
        return np.broadcast_to(face, (2 * pad + 1, 2 * pad + 1, 3)).copy()
    out = np.empty((rows[-1] - rows[0] + 1 + 2 * pad, cols[-1] - cols[0] + 1 + 2 * pad, 3), np.uint8)
    out[:] = face
    out[pad:-pad or None, pad:-pad or None] = pixels[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1]
    return out


#: The trial figures' axes: their left edge and width (inches), and the room kept right of them for a legend.
AXES_LEFT_IN = 1.15
AXES_WIDTH_IN = 4.4
LEGEND_ROOM_IN = 3.4


def fixed_layout(fig, heights_in: list[float], gaps_in: float, top_in: float, bottom_in: float = 0.65) -> None:
    """Size ``fig`` and place its grid of axes (one column) by fixed margins, in inches; no layout pass.

    What ``tight_layout`` is asked for here, without its cost: it measures
    every tick label, title and legend once only to place the axes (a
    third of a trial figure's time), then :func:`tight_pixels` crops to what
    is drawn anyway. The margins are wider than any label or legend the
    figures draw (the widest legend, 2.5 in, in :data:`LEGEND_ROOM_IN`), the
    axes as wide in every figure, ``heights_in`` tall from the top, with
    ``gaps_in`` between them (room for an x label and a title where a panel has them).
    """
    width = AXES_LEFT_IN + AXES_WIDTH_IN + LEGEND_ROOM_IN
    height = top_in + sum(heights_in) + gaps_in * (len(heights_in) - 1) + bottom_in
    fig.set_size_inches(width, height)
    mean = sum(heights_in) / len(heights_in)
    fig.subplots_adjust(left=AXES_LEFT_IN / width, right=(AXES_LEFT_IN + AXES_WIDTH_IN) / width,
                        bottom=bottom_in / height, top=1.0 - top_in / height, hspace=gaps_in / mean)


def save_figure(fig, path: Path) -> Path:
    """Write ``fig`` as PNG atomically (:func:`tight_pixels`) and close it."""
    try:
        pixels = tight_pixels(fig)
    finally:
        plt.close(fig)
    return write_png_atomic(path, pixels)


def error_limits(values, min_half_span: float, margin: float = 1.2) -> tuple[float, float]:
    """Symmetric y limits about 0 that hold ``values`` and are at least ``+-min_half_span`` wide."""
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    peak = float(np.max(np.abs(values))) if values.size else 0.0
    half = max(margin * peak, min_half_span)
    return -half, half


def _bound(result) -> float | None:
    return PAPER_BOUND_MM.get(result.config.workpiece.profile)


def _label(result) -> str:
    return f"{result.trial} ({result.method}, {result.config.workpiece.profile} {result.config.workpiece.joint})"


def paths_figure(result, footprint_mm: float):
    """The paths in x-y over the seam, and the plan's and torch's offset from it along the seam.

    Returns
    -------
    matplotlib.figure.Figure
        Axes 0: x-y at equal scale; axes 1: signed cross-track offset (mm)
        against arc length, at least +-1 px footprint tall (the band is +-1/2 px).
    """
    from bogie_sim.reports.weld_figures import draw_weave
    from bogie_sim.trials.metrics import error_profile

    truth_mm = result.truth.centreline_m[:, :2] / MM
    path, trace = result.path, result.trace
    executed = trace.actual_mm[trace.welding]
    planned = path.points_mm[path.welding]
    program = getattr(result, "program", None) is not None
    plan_label = "program (G-code)" if program else "planned from the image"

    pad = 15.0
    span = truth_mm.max(axis=0) - truth_mm.min(axis=0) + 2 * pad
    # The x-y panel at equal scale is as tall as the seam is wide: size it so, no white band below it.
    heights = [float(np.clip(AXES_WIDTH_IN * span[1] / span[0], 0.5, 5.0)), 1.7]
    fig, (ax, ax_off) = plt.subplots(2, 1, gridspec_kw={"height_ratios": heights})
    ax.plot(truth_mm[:, 0], truth_mm[:, 1], **TRUTH_STYLE, label="true seam")
    ax.plot(path.points_mm[:, 0], path.points_mm[:, 1], **PLAN_STYLE, label=plan_label)
    draw_weave(ax, result)
    ax.plot(trace.actual_mm[:, 0], trace.actual_mm[:, 1], color="0.6", lw=0.6, label="torch (all moves)")
    ax.plot(executed[:, 0], executed[:, 1], **TORCH_STYLE, label="torch while welding")
    ax.plot(*truth_mm[0], "k>", ms=6, label="seam start")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlim(truth_mm[:, 0].min() - pad, truth_mm[:, 0].max() + pad)
    ax.set_ylim(truth_mm[:, 1].min() - pad, truth_mm[:, 1].max() + pad)
    ax.grid(alpha=0.3)
    # Beside the plot, never over the seam's end.
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, borderaxespad=0.0)
    ax.set_title(f"{_label(result)}: paths")

    torch = error_profile(executed, result.truth)
    plan = error_profile(planned, result.truth)
    half_px = 0.5 * footprint_mm
    ax_off.axhspan(-half_px, half_px, color="0.88",
                   label=f"\u00b1\u00bd px on the table (1 px = {footprint_mm:.2f} mm)")
    ax_off.axhline(0.0, color="k", lw=0.5)
    ax_off.plot(plan["arc_mm"], plan["cte_mm"], **PLAN_STYLE, label=f"{plan_label} (vision error)")
    ax_off.plot(torch["arc_mm"], torch["cte_mm"], **TORCH_STYLE, label="torch while welding")
    ax_off.set_ylim(*error_limits(np.concatenate([plan["cte_mm"], torch["cte_mm"]]), footprint_mm))
    ax_off.set_xlabel("arc length along the true seam (mm)")
    ax_off.set_ylabel("offset from seam (mm)\n+ left of travel")
    ax_off.grid(alpha=0.3)
    ax_off.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, borderaxespad=0.0)
    ax_off.set_title("offset from the true seam, zoomed (sub-millimetre scale)", fontsize=9)
    fixed_layout(fig, heights, gaps_in=0.8, top_in=0.45)
    return fig


def errors_figure(result, footprint_mm: float, executed: np.ndarray | None = None):
    """The paper's Fig. 12/13 form: x and y error while welding, the bound drawn; the CTE zoomed.

    Returns
    -------
    matplotlib.figure.Figure
        Axes 0, 1: x and y error (mm) against arc length, scaled to show the
        paper's bound for the joint (+-bound lines) when there is one;
        axes 2: cross-track error at its own scale, at least +-1 px footprint.
    """
    from bogie_sim.trials.metrics import error_profile

    trace = result.trace
    executed = trace.actual_mm[trace.welding] if executed is None else executed
    profile = error_profile(executed, result.truth)
    bound = _bound(result)
    heights = [1.6, 1.6, 1.76]
    fig, axes = plt.subplots(3, 1, sharex=True, gridspec_kw={"height_ratios": heights})
    for ax, key, label in ((axes[0], "x_err_mm", "x error (mm)"), (axes[1], "y_err_mm", "y error (mm)")):
        ax.plot(profile["arc_mm"], profile[key], **TORCH_STYLE, label="torch while welding")
        ax.axhline(0.0, color="k", lw=0.5)
        if bound is not None:
            for sign in (1, -1):
                ax.axhline(sign * bound, **BOUND_STYLE, label=f"paper bound \u00b1{bound:g} mm" if sign > 0 else None)
            ax.set_ylim(*error_limits(profile[key], 1.25 * bound))
        else:
            ax.set_ylim(*error_limits(profile[key], footprint_mm))
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, borderaxespad=0.0)
    cte = profile["cte_mm"]
    ax = axes[2]
    ax.axhspan(-0.5 * footprint_mm, 0.5 * footprint_mm, color="0.88",
               label=f"\u00b1\u00bd px on the table (1 px = {footprint_mm:.2f} mm)")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.plot(profile["arc_mm"], cte, **TORCH_STYLE, label="cross-track error")
    low, high = error_limits(cte, footprint_mm)
    if bound is not None and bound <= high:
        for sign in (1, -1):
            ax.axhline(sign * bound, **BOUND_STYLE)
    ax.set_ylim(low, high)
    finite = cte[np.isfinite(cte)]
    peak = float(np.max(np.abs(finite))) if finite.size else float("nan")
    ax.set_ylabel("cross-track\nerror (mm), zoomed")
    ax.set_xlabel("arc length along the true seam (mm)")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, borderaxespad=0.0)
    verdict = ""
    if bound is not None and math.isfinite(peak):
        verdict = f"; max |CTE| {peak:.2f} mm {'within' if peak <= bound else 'ABOVE'} the {bound:g} mm bound"
    fixed_layout(fig, heights, gaps_in=0.2, top_in=0.65)
    width, height = fig.get_size_inches()
    # Over the axes, 0.1 in from the top (the figure is wider than the axes and their legends).
    fig.suptitle(f"{_label(result)}: error in two dimensions while welding\n{verdict.lstrip('; ')}", fontsize=10,
                 x=(AXES_LEFT_IN + 0.5 * AXES_WIDTH_IN) / width, y=1.0 - 0.1 / height)
    return fig


def trial_figures(result, trial_dir: Path) -> list[Path]:
    """Write ``fig_paths.png``, ``fig_errors.png`` (and ``fig_heat.png`` for a weld program) to ``trial_dir``."""
    from bogie_sim.reports.weld_figures import heat_input_figure

    trial_dir = Path(trial_dir)
    footprint = pixel_footprint_mm(result)
    paths_png = save_figure(paths_figure(result, footprint), trial_dir / "fig_paths.png")
    errors_png = save_figure(errors_figure(result, footprint), trial_dir / "fig_errors.png")
    heat_png = heat_input_figure(result, trial_dir, save_figure)
    return [paths_png, errors_png] + ([heat_png] if heat_png else [])
