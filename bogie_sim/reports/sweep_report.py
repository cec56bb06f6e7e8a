"""The sweep and compare report: where detection breaks, against each swept parameter and contrast.

Built once as a :class:`bogie_sim.reports.document.Document` (tables, the
definition of success with its coverage rule, where each method fails, the
figures, the worst cases with their image and stage links) and written as
``report.md`` and ``report.html`` from that one model.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import FuncFormatter, LogLocator, MaxNLocator, NullFormatter  # noqa: E402

from bogie_sim.reports.document import (  # noqa: E402
    Bullets, Column, Definitions, Document, Figure, Heading, Paragraph, Table, format_value, write_document)
from bogie_sim.provenance import provenance_line  # noqa: E402
from bogie_sim.reports.stages_page import write_stages_page  # noqa: E402
from bogie_sim.reports.trial_report import COVERAGE_RULE, MIN_COVERAGE, _save  # noqa: E402
from bogie_sim.trials.seam_free import EDGE_MM, false_seam_counts, is_seam_free_row  # noqa: E402

__all__ = ["succeeded", "success_label", "write_sweep_report", "sweep_document", "reliability"]

CONTRAST_KEY = "contrast_plate_table_michelson"


def succeeded(row: dict, max_cte_mm: float) -> bool:
    """Found, covering >= 95 % of the seam, and max cross-track error within ``max_cte_mm``.

    On a seam-free scene (:mod:`bogie_sim.trials.seam_free`): no seam
    reported, and the trial ran (one that could not be built proves nothing).
    """
    if is_seam_free_row(row):
        return not row["found"] and not row["record"].get("error")
    m = row["metrics"]
    cte = m.get("cte_max_mm")
    return bool(row["found"] and cte is not None and cte <= max_cte_mm and (m.get("coverage") or 0) >= MIN_COVERAGE)


def success_label(max_cte_mm: float) -> str:
    """The success rule in a few words, for axis labels: found, coverage and the CTE bound."""
    return f"success rate\n(found, coverage \u2265 {MIN_COVERAGE:.0%}, max CTE \u2264 {max_cte_mm:g} mm)"


def _log_axis(ax) -> None:
    """A log y axis people read: ticks at 1, 2, 5 per decade, written as plain numbers (0.2, 1, 5)."""
    ax.set_yscale("log")
    ax.yaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.yaxis.set_minor_formatter(NullFormatter())


def _threshold(ax, max_cte_mm: float) -> None:
    ax.axhline(max_cte_mm, color="tab:purple", lw=1, ls="--", label=f"success bound {max_cte_mm:g} mm")


def _numeric(values) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


MAX_DISTINCT = 8  # more distinct values than this (random sweeps) are binned


def axis_groups(rows, field: str, bins: int = 6) -> tuple[bool, list[tuple[str, float, list]]]:
    """Rows grouped by the value of ``field``: ``(numeric, [(label, x, rows), ...])``.

    Grid sweeps have few distinct values, one group each; random sweeps draw a
    new value per point, so numeric values are binned into ``bins`` quantile
    bins (labelled by range, placed at the bin's median).
    """
    values = [r["point"][field] for r in rows]
    distinct = sorted(set(values), key=lambda v: (str(type(v)), v))
    numeric = _numeric(distinct)
    if not numeric or len(distinct) <= MAX_DISTINCT:
        return numeric, [(str(v), v if numeric else i, [r for r in rows if r["point"][field] == v])
                         for i, v in enumerate(distinct)]
    x = np.asarray(values, dtype=float)
    edges = np.unique(np.quantile(x, np.linspace(0, 1, bins + 1)))
    index = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, len(edges) - 2)
    groups = []
    for b in range(len(edges) - 1):
        members = [r for r, k in zip(rows, index) if k == b]
        if members:
            groups.append((f"{edges[b]:.3g}..{edges[b + 1]:.3g}", float(np.median(x[index == b])), members))
    return True, groups


def _axis_figure(rows, field: str, max_cte_mm: float, out: Path) -> Path:
    methods = sorted({r["method"] for r in rows})
    numeric, groups = axis_groups(rows, field)
    fig, (ax_ok, ax_err) = plt.subplots(1, 2, figsize=(11, 3.9))
    for method in methods:
        ok, err, xs = [], [], []
        for _, x, members in groups:
            group = [r for r in members if r["method"] == method]
            if not group:
                continue
            xs.append(x)
            ok.append(np.mean([succeeded(r, max_cte_mm) for r in group]))
            errs = [r["metrics"].get("cte_max_mm") for r in group if r["found"]]
            errs = [e for e in errs if e is not None]
            err.append(np.median(errs) if errs else np.nan)
        ax_ok.plot(xs, ok, "o-", label=method)
        ax_err.plot(xs, err, "o-", label=method)
    for ax in (ax_ok, ax_err):
        ax.set_xlabel(field)
        ax.grid(alpha=0.3)
        if not numeric:
            ax.set_xticks(range(len(groups)), [label for label, _, _ in groups])
    ax_ok.set_ylabel(success_label(max_cte_mm), fontsize=9)
    ax_ok.set_ylim(-0.05, 1.05)
    ax_ok.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:.0%}"))
    ax_err.set_ylabel("median max CTE\nof found seams (mm)", fontsize=9)
    _log_axis(ax_err)
    _threshold(ax_err, max_cte_mm)
    ax_ok.legend(fontsize=8, title="method", title_fontsize=8)
    ax_err.legend(fontsize=8)
    fig.suptitle(f"Success and accuracy against {field}", fontsize=10)
    fig.tight_layout()
    path = out / f"fig_{field.replace('.', '_')}.png"
    _save(fig, path)
    return path


def _contrast_figure(rows, max_cte_mm: float, out: Path) -> Path | None:
    have = [r for r in rows if r["metrics"].get(CONTRAST_KEY) is not None]
    if not have:
        return None
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    found_errors = [r["metrics"].get("cte_max_mm") for r in have if r["found"]]
    found_errors = [e for e in found_errors if e is not None and np.isfinite(e) and e > 0]
    # Seams not found have no error: they are drawn as crosses on a line of their own above every error.
    top = 2.0 * max(found_errors + [max_cte_mm])
    low = 0.5 * min(found_errors + [max_cte_mm])
    for i, method in enumerate(sorted({r["method"] for r in have})):
        colour = f"C{i}"
        group = [r for r in have if r["method"] == method]
        c = np.array([r["metrics"][CONTRAST_KEY] for r in group], dtype=float)
        e = np.array([r["metrics"].get("cte_max_mm") if r["found"] else np.nan for r in group], dtype=float)
        ok = np.isfinite(e) & (e > 0)
        ax.scatter(c[ok], np.maximum(e[ok], low), s=12, color=colour, label=f"{method}: max CTE")
        if (~ok).any():
            ax.scatter(c[~ok], np.full((~ok).sum(), top), s=20, marker="x", color=colour,
                       label=f"{method}: not found ({int((~ok).sum())})")
    _log_axis(ax)
    _threshold(ax, max_cte_mm)
    ax.axhline(top, color="0.7", lw=0.6, ls=":")
    ax.set_ylim(low * 0.8, top * 1.5)
    ax.set_xlabel("measured plate/table contrast (Michelson)")
    ax.set_ylabel("max CTE of the weld (mm)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    ax.set_title("Accuracy against measured contrast (crosses at the top: seam not found)", fontsize=10)
    path = out / "fig_contrast.png"
    _save(fig, path)
    return path


# The measured contrasts whose distribution the report shows, and the label of each.
CONTRASTS = {
    "contrast_seam_plate_ratio": "seam / plate brightness",
    "contrast_plate_plate_ratio": "brighter / darker plate",
    "contrast_plate_table_ratio": "plate / table brightness",
}


def _contrast_distributions(rows, max_cte_mm: float, out: Path) -> tuple[Path | None, list]:
    """Histogram of each measured contrast over the scenes, and each method's success against it.

    Returns the figure and the report blocks: a heading, a sentence and a
    table of the distributions' percentiles (one entry per scene: every
    method sees the same image).
    """
    keys = [k for k in CONTRASTS if any(r["metrics"].get(k) is not None for r in rows)]
    if not keys:
        return None, []
    methods = sorted({r["method"] for r in rows})
    fig, axes = plt.subplots(2, len(keys), figsize=(4.4 * len(keys), 6.8), squeeze=False)
    table_rows = []
    for column, key in enumerate(keys):
        scenes = {}
        for r in rows:
            if r["metrics"].get(key) is not None:
                scenes.setdefault(str(r["point"]), r["metrics"][key])
        values = np.array(list(scenes.values()), dtype=float)
        axes[0, column].hist(values, bins=20, color="0.5")
        axes[0, column].set_xlabel(CONTRASTS[key])
        axes[0, column].set_ylabel("scenes")
        q = np.percentile(values, [5, 25, 50, 75, 95])
        table_rows.append({"contrast": CONTRASTS[key], "scenes": len(values),
                           **{f"p{p}": float(v) for p, v in zip((5, 25, 50, 75, 95), q)}})
        edges = np.unique(np.quantile(values, np.linspace(0, 1, 7)))
        for method in methods:
            group = [r for r in rows if r["method"] == method and r["metrics"].get(key) is not None]
            x = np.array([r["metrics"][key] for r in group], dtype=float)
            ok = np.array([succeeded(r, max_cte_mm) for r in group])
            index = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, max(len(edges) - 2, 0))
            centres, rates = [], []
            for b in range(max(len(edges) - 1, 1)):
                if np.any(index == b):
                    centres.append(float(np.median(x[index == b])))
                    rates.append(float(ok[index == b].mean()))
            axes[1, column].plot(centres, rates, "o-", label=method)
        axes[1, column].set_xlabel(CONTRASTS[key] + " (sextiles)")
        axes[1, column].set_ylabel(success_label(max_cte_mm), fontsize=8)
        axes[1, column].set_ylim(-0.05, 1.05)
        axes[1, column].yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:.0%}"))
        axes[1, column].grid(alpha=0.3)
        for ax in axes[:, column]:
            ax.xaxis.set_major_locator(MaxNLocator(4))  # a narrow range's ticks would overlap
    axes[1, 0].legend(fontsize=8, title="method", title_fontsize=8)
    fig.tight_layout()
    path = out / "fig_contrast_distributions.png"
    _save(fig, path)
    columns = [Column("contrast", "contrast"), Column("scenes", "scenes")] + [
        Column(f"p{p}", f"p{p}", 2) for p in (5, 25, 50, 75, 95)]
    return path, [Heading("Measured contrasts"),
                  Paragraph("One value per scene (5th, 25th, 50th, 75th and 95th percentile); `bogie-sim contrast` "
                            "measures the same on a photograph."),
                  Table(columns, table_rows)]


def _median_metric(rows, key: str) -> float:
    values = [r["metrics"].get(key) for r in rows if r["found"]]
    values = [v for v in values if v is not None]
    return float(np.median(values)) if values else float("nan")


def _where_methods_fail(rows, axes, max_cte_mm: float, below: float = 0.8) -> list:
    """A heading, a sentence and one line per method: the values (or bins) where its success drops below ``below``."""
    lines = []
    for method in sorted({r["method"] for r in rows}):
        parts = []
        for field in axes:
            failing = []
            for label, _, members in axis_groups(rows, field)[1]:
                group = [r for r in members if r["method"] == method]
                rate = np.mean([succeeded(r, max_cte_mm) for r in group]) if group else 1.0
                if rate < below:
                    failing.append(f"{label} ({rate:.0%})")
            parts.append(f"{field}: " + (", ".join(failing) if failing else "none"))
        lines.append(f"**{method}**: " + "; ".join(parts))
    return [Heading("Where each method fails"),
            Paragraph(f"Values (or ranges) of each swept field where a method succeeds on fewer than {below:.0%} "
                      f"of its trials (its success rate in brackets)."),
            Bullets(lines)]


# Confidence bins of the reliability table and figure.
RELIABILITY_EDGES = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)


def reliability(rows, max_cte_mm: float) -> list[dict]:
    """Per method and confidence bin: trials, mean predicted confidence, measured success rate.

    Only trials whose detector found a seam and says how sure it is (its
    ``confidence``) count; a well-calibrated detector's success in a bin is
    about the bin's mean confidence.
    """
    out = []
    for method in sorted({r["method"] for r in rows}):
        scored = [(r["metrics"]["confidence"], succeeded(r, max_cte_mm)) for r in rows
                  if r["method"] == method and r["found"] and r["metrics"].get("confidence") is not None]
        for lo, hi in zip(RELIABILITY_EDGES[:-1], RELIABILITY_EDGES[1:]):
            inside = [(c, ok) for c, ok in scored if lo <= c < hi or (hi == RELIABILITY_EDGES[-1] and c == hi)]
            if inside:
                out.append({"method": method, "bin": f"{lo:.1f}-{hi:.1f}", "trials": len(inside),
                            "predicted": float(np.mean([c for c, _ in inside])),
                            "measured": float(np.mean([ok for _, ok in inside]))})
    return out


def _reliability_blocks(rows, max_cte_mm: float, out: Path) -> list:
    """A heading, the table and a figure of predicted confidence against measured success (nothing without any)."""
    bins = reliability(rows, max_cte_mm)
    if not bins:
        return []
    fig, ax = plt.subplots(figsize=(4.8, 4.2))
    ax.plot([0, 1], [0, 1], color="0.6", lw=1, ls="--", label="calibrated")
    for method in sorted({b["method"] for b in bins}):
        mine = [b for b in bins if b["method"] == method]
        ax.plot([b["predicted"] for b in mine], [b["measured"] for b in mine], "o-", label=method)
        for b in mine:
            ax.annotate(str(b["trials"]), (b["predicted"], b["measured"]), textcoords="offset points",
                        xytext=(4, -10), fontsize=7)
    ax.set_xlim(0, 1)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("predicted: mean confidence of the seam followed")
    ax.set_ylabel(success_label(max_cte_mm))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    path = _save(fig, out / "fig_reliability.png")
    columns = [Column("method", "method"), Column("bin", "confidence"), Column("trials", "trials"),
               Column("predicted", "mean confidence", 2), Column("measured", "success", 1, percent=True)]
    return [Heading("Reliability: confidence against success"),
            Paragraph("Trials whose detector found a seam and gave a confidence, binned by it; a detector whose "
                      "confidence can be trusted has a success rate near the bin's mean confidence (the dashed "
                      "line). The numbers beside the points are the trials in each bin."),
            Table(columns, bins),
            Figure(path.name, "Predicted confidence against measured success, per method.", width=520)]


def _point_text(point: dict) -> str:
    """A sweep point as ``field = value`` pairs, numbers rounded (never a Python dict)."""
    return ", ".join(f"{k} = {format_value(v)}" for k, v in point.items()) or "-"


def _method_table(rows, max_cte_mm: float) -> Table:
    table = []
    for method in sorted({r["method"] for r in rows}):
        group = [r for r in rows if r["method"] == method]
        errs = np.array([r["metrics"].get("cte_max_mm") for r in group if r["found"]
                         and r["metrics"].get("cte_max_mm") is not None], dtype=float)
        errs = errs[np.isfinite(errs)]
        table.append({"method": method, "trials": len(group),
                      "found": float(np.mean([r["found"] for r in group])),
                      "success": float(np.mean([succeeded(r, max_cte_mm) for r in group])),
                      "median": float(np.median(errs)) if errs.size else None,
                      "p95": float(np.percentile(errs, 95)) if errs.size else None,
                      "gap": _median_metric(group, "gap_err_rmse_mm")})
    columns = [Column("method", "method"), Column("trials", "trials"), Column("found", "found", 1, percent=True),
               Column("success", "success", 1, percent=True), Column("median", "median max CTE", 2, "mm"),
               Column("p95", "p95 max CTE", 2, "mm"), Column("gap", "median gap error RMSE", 2, "mm")]
    return Table(columns, table, caption="Max CTE over the trials whose seam was found; '-' where none was.")


def _false_seam_blocks(rows) -> list:
    """A heading, the rule and the table of false seams per method and scene kind (seam-free scenes)."""
    columns = [Column("method", "method"), Column("scene_kind", "scenes of kind"), Column("scenes", "scenes"),
               Column("false_seam_scenes", "with a false seam"), Column("false_seams", "seams reported"),
               Column("on_plate_edge", "of them along a plate's edge"), Column("errors", "not built")]
    return [Heading("False seams (seam-free scenes)"),
            Paragraph("A seam-free scene (a single plate, or the blank table) holds no seam: a trial on it "
                      "succeeds when the detector reports none, and every seam reported is a false seam: along a "
                      f"plate's edge (its points within {EDGE_MM:g} mm of the plate's outline, at the median) or on a surface "
                      "(scratches, markers, texture). The same counts are in `false_seams.json`."),
            Table(columns, false_seam_counts(rows))]


def _figure_caption(path: Path, max_cte_mm: float, fields: dict) -> str:
    rule = f"success = found, coverage \u2265 {MIN_COVERAGE:.0%} and max CTE \u2264 {max_cte_mm:g} mm"
    if path.name == "fig_contrast.png":
        return (f"Max CTE of each trial against the measured plate/table contrast, log scale; crosses on the "
                f"top line are trials whose seam was not found; dashed: the {max_cte_mm:g} mm success bound.")
    if path.name == "fig_contrast_distributions.png":
        return (f"Top: how the measured contrasts are spread over the scenes. Bottom: each method's success "
                f"({rule}) by sextile of each contrast.")
    field = fields.get(path.name, path.stem.removeprefix("fig_"))
    return (f"Left: success rate against {field} ({rule}). Right: median max CTE of the found seams, log scale, "
            f"the dashed line at the {max_cte_mm:g} mm bound.")


def sweep_document(rows: list[dict], out_dir: Path, axes: list[str], max_cte_mm: float,
                   worst: list[tuple[dict, Path]] | None = None, title: str = "sweep") -> Document:
    """The sweep report as a :class:`Document` (figures are written to ``out_dir`` on the way)."""
    out_dir = Path(out_dir)
    figures = [_axis_figure(rows, field, max_cte_mm, out_dir) for field in axes]
    fields = {figure.name: field for figure, field in zip(figures, axes)}
    contrast = _contrast_figure(rows, max_cte_mm, out_dir)
    if contrast:
        figures.append(contrast)
    distributions, contrast_blocks = _contrast_distributions(rows, max_cte_mm, out_dir)
    if distributions:
        figures.append(distributions)
    methods = sorted({r["method"] for r in rows})
    doc = Document(title)
    doc.add(Paragraph(f"{len(rows)} trials of {len(methods)} method(s) ({', '.join(f'`{m}`' for m in methods)}), "
                      f"swept over {', '.join(f'`{a}`' for a in axes) or 'no field'}. Lengths in mm."))
    doc.add(Definitions([
        ("success", f"the seam was found, the coverage is at least {MIN_COVERAGE:.0%} and the maximum cross-track "
                    f"error of the torch while welding is at most {max_cte_mm:g} mm (the sweep's "
                    f"`success_max_cte_mm`)."),
        ("coverage", COVERAGE_RULE + "."),
        ("max CTE", "the largest distance of the torch from the true seam while welding, in mm."),
        ("found", "the detector returned a seam (a trial that could not be built counts as not found)."),
    ] + ([("seam-free", "a scene with no seam (single plate, blank table): success is no seam reported, and "
                        "'found' is a false seam.")] if any(is_seam_free_row(r) for r in rows) else []),
        title="How to read this report"))
    if any(is_seam_free_row(r) for r in rows):
        doc.add(*_false_seam_blocks(rows))
    doc.add(Heading("Per method"), _method_table(rows, max_cte_mm))
    errors = [r for r in rows if r["record"].get("error")]
    if errors:
        doc.add(Paragraph(f"{len(errors)} trials could not be built (counted as failures):"))
        doc.add(Bullets([f"{r['trial_id']} ({_point_text(r['point'])}): {r['record']['error']}" for r in errors[:20]]))
    doc.add(*_where_methods_fail(rows, axes, max_cte_mm))
    doc.add(*contrast_blocks)
    doc.add(*_reliability_blocks(rows, max_cte_mm, out_dir))
    doc.add(Heading("Figures"))
    for fig in figures:
        doc.add(Figure(fig.name, _figure_caption(fig, max_cte_mm, fields), width=900))
    if worst:
        table = []
        for row, folder in worst:
            rel = folder.relative_to(out_dir).as_posix()
            stages = folder / "stages"
            page = write_stages_page(stages, f"{row['trial_id']} ({row['method']}): the detector's stages") \
                if stages.is_dir() else None
            table.append({
                "trial": row["trial_id"], "method": row["method"], "point": _point_text(row["point"]),
                "found": bool(row["found"]), "cte_max_mm": row["metrics"].get("cte_max_mm"),
                "coverage": row["metrics"].get("coverage"), "ok": succeeded(row, max_cte_mm),
                "reason": row["record"].get("reason") or "-",
                "image": f"[image]({rel}/image.png)",
                "stages": f"[stages]({rel}/stages/index.{{ext}})" if page else f"[stages]({rel}/stages/)",
            })
        columns = [Column("trial", "trial"), Column("method", "method"), Column("point", "point"),
                   Column("found", "found"), Column("cte_max_mm", "max CTE", 2, "mm"),
                   Column("coverage", "coverage", 1, percent=True), Column("ok", "success"),
                   Column("reason", "reason"), Column("image", "image"), Column("stages", "stages")]
        doc.add(Heading("Worst cases"),
                Paragraph("The worst trials, rendered again with every stage image (same configuration and seed: "
                          "the same image)."),
                Table(columns, table, status_key="ok"))
    doc.add(Paragraph(f"Report made by {provenance_line()}."))
    return doc


def write_sweep_report(rows: list[dict], out_dir: Path, axes: list[str], max_cte_mm: float,
                       worst: list[tuple[dict, Path]] | None = None, title: str = "sweep") -> Path:
    """Write ``report.md`` and ``report.html`` from one model: success and accuracy per axis, contrast, worst cases.

    Parameters
    ----------
    rows : list of dict
        :meth:`ResultStore.rows` output.
    worst : list of (row, folder)
        The worst trials, re-rendered with stage images into ``folder``.

    Returns
    -------
    Path
        ``report.html``.
    """
    return write_document(sweep_document(rows, out_dir, axes, max_cte_mm, worst, title), out_dir)
