"""The report of ``bogie-sim run`` and ``bogie-sim reproduce``: one model, written as Markdown and HTML.

The tables, the definitions (what "meets bound" and coverage mean), the
trials that miss the bound and why, every trial's figures and the links to
its image, stage images and files are built once as a
:class:`bogie_sim.reports.document.Document`; ``report.md`` and
``report.html`` are two renderings of it. The figures are
:mod:`bogie_sim.reports.trial_figures`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bogie_sim.reports.document import (Bullets, Column, Definitions, Document, Figure, Heading, Links, Paragraph,
                                        Table, format_value, write_document)
from bogie_sim.provenance import provenance_line
from bogie_sim.reports.stages_page import write_stages_page
from bogie_sim.reports.footprint import pixel_footprint_mm
from bogie_sim.trials.reproduce import PAPER_BOUND_MM
from bogie_sim.trials.seam_free import is_seam_free, scene_kind

__all__ = ["trial_figures", "write_report", "report_document", "trial_rows", "PAPER_BOUND_MM",
           "COVERAGE_RULE", "MIN_COVERAGE"]


def __getattr__(name: str):
    """The figures' functions this module hands on (``_save`` the name older callers import), loaded when asked:
    writing the report itself needs no matplotlib (``reproduce``'s parent process never loads it)."""
    if name in ("trial_figures", "save_figure", "_save"):
        from bogie_sim.reports import trial_figures as figures

        return figures.trial_figures if name == "trial_figures" else figures.save_figure
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


#: A weld covers the seam when at least this fraction of it is welded within the tolerance.
MIN_COVERAGE = 0.95
COVERAGE_RULE = ("the fraction of the true seam's length swept by the torch while welding, within 3 mm of it "
                 "(the union of the stretches between consecutive welding samples; going back and forth counts "
                 "once, a late start or an early stop is not credited)")


def _meets(result, bound: float | None) -> bool | None:
    if bound is None:
        return None
    m = result.metrics
    cte_max = m.get("cte_max_mm")
    return bool(result.found and cte_max is not None and np.isfinite(cte_max) and cte_max <= bound
                and (m.get("coverage") or 0.0) >= MIN_COVERAGE)


def trial_rows(results, paper_bounds: bool) -> list[dict]:
    """One row per trial: its metrics, the paper's bound for its joint and whether it meets it."""
    rows = []
    for r in results:
        m = r.metrics
        bound = PAPER_BOUND_MM.get(r.config.workpiece.profile) if paper_bounds else None
        rows.append({
            "trial": r.trial, "joint": (f"seam-free: {scene_kind(r.config)}" if is_seam_free(r.config) else
                                        f"{r.config.workpiece.profile} {r.config.workpiece.joint}"),
            "profile": r.config.workpiece.profile, "method": r.method, "found": bool(r.found),
            **{key: m.get(key) for key in ("cte_rmse_mm", "cte_p95_mm", "cte_max_mm", "x_err_max_mm",
                                           "y_err_max_mm", "vision_cte_max_mm", "calibration_max_mm",
                                           "tracking_cte_max_mm", "coverage", "gap_err_rmse_mm", "heat_input_kj_mm_mean")},
            "footprint_mm": pixel_footprint_mm(r),
            "bound_mm": bound, "pass": _meets(r, bound), "reason": r.reason,
        })
    return rows


COLUMNS = [
    Column("trial", "trial"), Column("joint", "joint"), Column("method", "method"), Column("found", "found"),
    Column("cte_rmse_mm", "CTE RMSE", 2, "mm"), Column("cte_p95_mm", "CTE p95", 2, "mm"),
    Column("cte_max_mm", "CTE max", 2, "mm"),
    Column("x_err_max_mm", "x error max", 2, "mm"), Column("y_err_max_mm", "y error max", 2, "mm"),
    Column("vision_cte_max_mm", "vision max", 2, "mm"), Column("tracking_cte_max_mm", "tracking max", 2, "mm"),
    Column("coverage", "coverage", 1, percent=True), Column("gap_err_rmse_mm", "gap error RMSE", 2, "mm"),
    Column("heat_input_kj_mm_mean", "heat input", 2, "kJ/mm"), Column("footprint_mm", "1 px on table", 2, "mm"),
]
# Shown when a trial planned with a calibrated camera model (pipeline.camera_model = "calibrated").
CALIBRATION_COLUMN = Column("calibration_max_mm", "calibration max", 3, "mm")
BOUND_COLUMNS = [Column("bound_mm", "paper bound", 0, "mm"), Column("pass", "meets bound")]


def _definitions(paper_bounds: bool, calibrated: bool = False) -> Definitions:
    items = []
    if paper_bounds:
        items += [
            ("paper bound", "Rezaee, Safdari and Fazli report 3 mm accuracy on straight and 2 mm on parabolic "
                            "joints; it is read as a bound on the maximum cross-track error."),
            ("meets bound", f"yes when the seam was found, the maximum cross-track error of the torch while "
                            f"welding is within the paper's bound for the joint, and the coverage is at least "
                            f"{MIN_COVERAGE:.0%}."),
        ]
    items += [
        ("coverage", COVERAGE_RULE + "."),
        ("CTE (cross-track error)", "distance from each torch sample while welding to the true seam, extended "
                                    "along its end tangents (RMSE, 95th percentile, maximum), in mm."),
        ("x / y error", "the world x and y components of torch minus the closest true seam point (the two "
                        "dimensions of the paper's Figs. 12 and 13); their maxima are of the absolute value."),
        ("vision", "the seam found in the image, mapped to the table, against the true seam."),
        ("tracking", "the torch against the planned path (the robot's own error)."),
    ]
    if calibrated:
        items += [("calibration", "the path planned with the calibrated camera model (pipeline.camera_model = "
                                  "calibrated) against the path planned from the same detection with the true "
                                  "camera; vision is then that true-camera path against the seam.")]
    items += [
        ("1 px on table", "the size of one image pixel on the seam's plane: the scale the vision error "
                          "should be read against."),
    ]
    return Definitions(items, title="How to read this report")


def _misses(rows) -> list[str]:
    """One line per trial that misses the bound, saying which condition it misses."""
    lines = []
    for row in rows:
        if row["pass"] is not False:
            continue
        why = []
        if not row["found"]:
            why.append(f"no seam found ({row['reason'] or 'no reason given'})")
        else:
            cte = row["cte_max_mm"]
            if cte is None or not np.isfinite(cte) or cte > row["bound_mm"]:
                why.append(f"max CTE {format_value(cte, 2)} mm above the {row['bound_mm']:g} mm bound")
            if (row["coverage"] or 0.0) < MIN_COVERAGE:
                why.append(f"coverage {format_value(row['coverage'], percent=True)} below {MIN_COVERAGE:.0%}")
        lines.append(f"**{row['trial']}** ({row['method']}): " + "; ".join(why))
    return lines


def _method_summary(rows) -> Table:
    summary = []
    for method in dict.fromkeys(row["method"] for row in rows):
        group = [row for row in rows if row["method"] == method]
        entry = {"method": method, "trials": len(group), "found": sum(r["found"] for r in group),
                 "meets": sum(bool(r["pass"]) for r in group)}
        for profile in ("straight", "parabolic"):
            values = [r["cte_max_mm"] for r in group if r["profile"] == profile and r["found"]
                      and r["cte_max_mm"] is not None]
            entry[f"worst_{profile}"] = max(values) if values else None
        entry["ok"] = entry["meets"] == entry["trials"]
        summary.append(entry)
    columns = [Column("method", "method"), Column("trials", "trials"), Column("found", "found"),
               Column("meets", "meet the bound"),
               Column("worst_straight", "worst max CTE, straight", 2, "mm"),
               Column("worst_parabolic", "worst max CTE, parabolic", 2, "mm")]
    return Table(columns, summary, status_key="ok")


def _trial_folder(out_dir: Path, result) -> Path:
    """The trial's folder relative to the report: ``method/trial`` when methods are side by side."""
    nested = Path(result.method) / result.trial
    return nested if (out_dir / nested).exists() else Path(result.trial)


def _trial_section(out_dir: Path, result, row: dict, paper_bounds: bool) -> list:
    rel = _trial_folder(out_dir, result)
    where = rel.as_posix()
    blocks = [Heading(f"{result.trial} ({result.method})")]
    if is_seam_free(result.config):
        blocks.append(Paragraph(f"A seam-free scene ({row['joint'].removeprefix('seam-free: ')}): "
                                + (f"{int(result.metrics.get('false_seams', 0))} false seam(s) reported."
                                   if result.found else f"no seam reported, right ({result.reason}).")))
    elif not result.found:
        blocks.append(Paragraph(f"No seam found: {result.reason}"))
    else:
        text = (f"{row['joint']} joint, seed {result.seed}: max CTE {format_value(row['cte_max_mm'], 2)} mm "
                f"(vision {format_value(row['vision_cte_max_mm'], 2)} mm, "
                + (f"calibration {format_value(row['calibration_max_mm'], 3)} mm, "
                   if row.get("calibration_max_mm") is not None else "")
                + f"tracking "
                f"{format_value(row['tracking_cte_max_mm'], 2)} mm), coverage "
                f"{format_value(row['coverage'], percent=True)}")
        if paper_bounds and row["bound_mm"] is not None:
            text += f"; meets the {row['bound_mm']:g} mm bound: {format_value(row['pass'])}"
        blocks.append(Paragraph(text + "."))
    bound = row.get("bound_mm") or PAPER_BOUND_MM.get(row["profile"])
    captions = {
        "fig_paths.png": "Paths in x-y: the true seam (grey), the path planned from the image (blue, dashed) and "
                         "the torch while welding (red); below, the offset of each from the true seam along it, "
                         "at a scale that shows sub-millimetre error (grey band: half a pixel either side).",
        "fig_errors.png": "Error in two dimensions while welding against arc length, as in the paper's Figs. 12 "
                          "and 13" + (f", the dashed lines at the paper's bound of \u00b1{bound:g} mm" if bound
                                      else "") + "; below, the cross-track error zoomed.",
        "fig_heat.png": "Heat input per length of seam, as welded and as programmed (5 mm bins).",
        "scan.png": "The hand-eye scan: each view's stop (+, red: no seam kept) and the stretch it gave the fused "
                    "path; below, the error across the seam of the fused path and of the torch, each view's "
                    "stretch as a bar (per-view figures in record.json).",
    }
    for name, caption in captions.items():
        if (out_dir / rel / name).exists():
            blocks.append(Figure(f"{where}/{name}", f"{result.trial} ({result.method}): {caption}"))
    links = [(name, f"{where}/{name}") for name in ("image.png", "truth.json", "camera.json", "path.json",
                                                     "path.csv", "trace.csv", "record.json", "config.toml")
             if (out_dir / rel / name).exists()]
    stages = out_dir / rel / "stages"
    if stages.is_dir() and write_stages_page(stages, f"{result.trial} ({result.method}): the detector's stages"):
        links.append((f"stage images ({len(list(stages.glob('*.png')))}, captioned)", f"{where}/stages/index.{{ext}}"))
    if links:
        blocks.append(Links(links, label="Files"))
    return blocks


def report_document(results, out_dir: Path, title: str, paper_bounds: bool = False) -> Document:
    """The report as a :class:`Document` (what :func:`write_report` renders twice)."""
    out_dir = Path(out_dir)
    rows = trial_rows(results, paper_bounds)
    doc = Document(title)
    methods = list(dict.fromkeys(r.method for r in results))
    sizes = sorted({f"{r.config.camera.width}x{r.config.camera.height}" for r in results})
    doc.add(Paragraph(f"{len(results)} trial(s), method(s) {', '.join(f'`{m}`' for m in methods)}, images of "
                      f"{', '.join(sizes)} px. Lengths in mm; every figure and file is linked below its trial."))
    calibrated = any(row.get("calibration_max_mm") is not None for row in rows)
    doc.add(_definitions(paper_bounds, calibrated))
    if paper_bounds:
        summary = _method_summary(rows)
        summary.caption = (f"The bound is {PAPER_BOUND_MM['straight']:g} mm on straight and "
                           f"{PAPER_BOUND_MM['parabolic']:g} mm on parabolic joints.")
        doc.add(Heading("Against the paper's bound"), summary)
        misses = _misses(rows)
        doc.add(Heading("Where each method fails"))
        doc.add(Bullets(misses) if misses else Paragraph("Every trial meets the paper's bound."))
    columns = COLUMNS[:10] + [CALIBRATION_COLUMN] + COLUMNS[10:] if calibrated else COLUMNS
    doc.add(Heading("Results"), Table(columns + (BOUND_COLUMNS if paper_bounds else []), rows,
                                      status_key="pass" if paper_bounds else None))
    for result, row in zip(results, rows):
        doc.add(*_trial_section(out_dir, result, row, paper_bounds))
    doc.add(Paragraph(f"Made by {provenance_line()}; each trial's `record.json` and `summary.json` record it too."))
    return doc


def write_report(results, out_dir: Path, title: str, paper_bounds: bool = False) -> Path:
    """Write ``report.md`` and ``report.html`` (same tables, definitions, figures, links); returns the HTML path."""
    return write_document(report_document(results, out_dir, title, paper_bounds), out_dir)
