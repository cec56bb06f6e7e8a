"""The paper's 8 tests with the published method, each addition alone, and all of them (``reproduce --ablation``).

Issue 17: ``paper`` is the method as published and ``paper_plus`` adds this
repository's steps, each behind a switch (:mod:`pipeline.methods.paper_plus`).
Here every test scene is built and rendered once, and every variant detects
on that same image, plans, welds in physics and is scored as a trial is
(:mod:`bogie_sim.trials.experiment`): the rows differ in the detector only.

Variants, in order: ``paper``; ``+<addition>`` for each switch of
:data:`pipeline.methods.paper_plus.ADDITIONS` on alone (the rest off, the
paper's parameter values); ``paper_plus`` (every switch on, its own
defaults, chosen on the development scenes as the published method's are).

The sensitivity part runs the published method alone over ``hough_beta``
(eq. 3), ``t2`` (eq. 6) and ``side_offset_px`` (the virtual lines of eqs.
4-5), one at a time around its default, and scores the vision only (the
detected seam on the table plane against the truth): the physics adds the
same tracking error to every value.
"""

from __future__ import annotations

import csv
import json
import time
from pathlib import Path

import numpy as np

from bogie_sim.files import output_dir, write_text_atomic
from bogie_sim.trials.reproduce import PAPER_BOUND_MM

__all__ = ["VARIANTS", "SENSITIVITY", "COVERAGE_MIN", "run_ablation", "write_ablation", "meets_bound",
           "vision_scores", "write_csv", "ablation_table", "ablation_document", "sensitivity_figure"]

#: A test meets the paper's bound when found, covering this much of the seam, within the bound.
COVERAGE_MIN = 0.95

#: The published method's parameters varied by the sensitivity figure (its defaults among the values).
SENSITIVITY = {
    "hough_beta": (0.1, 0.2, 0.3, 0.4, 0.5, 0.7),
    "t2": (0.005, 0.01, 0.02, 0.04, 0.08, 0.16),
    "side_offset_px": (4.0, 8.0, 16.0, 24.0, 32.0, 48.0),
}


def _variants() -> list[tuple[str, str, dict]]:
    from pipeline.methods.paper import PaperParams
    from pipeline.methods.paper_plus import ADDITIONS

    # One addition on top of the published method: the paper's parameter values, every other switch off.
    off = {**PaperParams().to_dict(), **{name: False for name in ADDITIONS}}
    return ([("paper", "paper", {})] + [(f"+{name}", "paper_plus", {**off, name: True}) for name in ADDITIONS]
            + [("paper_plus", "paper_plus", {})])


#: ``(variant, method, params)`` in the table's order.
VARIANTS = _variants()


def meets_bound(found: bool, cte_max_mm, coverage, bound_mm: float) -> bool:
    """The reproduce report's test: found, coverage >= :data:`COVERAGE_MIN`, max CTE within the paper's bound."""
    return bool(found and cte_max_mm is not None and np.isfinite(cte_max_mm) and cte_max_mm <= bound_mm
                and coverage is not None and coverage >= COVERAGE_MIN)


def _decided_by(detection, seam) -> dict:
    """What decided the result: the boundaries' rules and the followed seam's (issue 17, item 5)."""
    lines = detection.diagnostics.get("hough", {}).get("lines", [])
    rules: dict[str, int] = {}
    for line in lines:
        rules[line.get("rule", "")] = rules.get(line.get("rule", ""), 0) + 1
    return {"boundaries": int(sum(line["boundary"] for line in lines)),
            "line_rules": ";".join(f"{k}={v}" for k, v in sorted(rules.items())),
            "seam_rule": seam.info.get("rule", "") if seam is not None else ""}


def longest_seam(detection):
    """The seam a trial follows: the longest (the testbed's scenes hold one joint each)."""
    lengths = [s.length_px for s in detection.seams]
    return detection.seams[int(np.argmax(lengths))]


def _truth_line_mm(seen) -> np.ndarray:
    return np.asarray(seen.centreline_m)[:, :2] * 1000.0


def plan_path(seam, camera, truth, config):
    """The weld path along ``seam`` as a trial plans it (:func:`bogie_sim.trials.experiment.run_trial`)."""
    import pipeline
    from bogie_sim.trials.experiment import HOME_MM

    return pipeline.plan(seam, camera, plane_z_m=truth.surface_z_m, step_mm=config.pipeline.step_mm,
                         lead_in_mm=config.pipeline.lead_in_mm, lead_out_mm=config.pipeline.lead_out_mm,
                         travel_speed_mm_s=config.robot.travel_speed_mm_s, start_near_mm=HOME_MM)


def _weld(scene, config, frame, detection, seen, welded: dict | None = None) -> dict:
    """Plan along the longest seam, weld in physics, score as a trial does; ``{}`` when nothing was found.

    ``welded``: scores by planned path, for one scene. Variants that plan the
    same path (most additions change nothing on a given test) share one run
    in physics: the robot is deterministic for a path and seed.
    """
    from bogie_sim.robot import servo as robot
    from bogie_sim.trials import metrics as metrics_mod

    if not detection.found:
        return {}
    path = plan_path(longest_seam(detection), frame.camera, scene.truth, config)
    key = json.dumps(path.to_dict(), sort_keys=True)
    if welded is not None and key in welded:
        return dict(welded[key])
    from bogie_sim.world.scene import rng_streams

    # The robot's own named stream, as run_trial draws it (the ideal robot draws nothing from it).
    trace = robot.execute(scene.model, path, config.robot, rng_streams(config.seed)["robot"])
    scores = metrics_mod.score_trial(trace, seen, path, detected_mm=path.points_mm[path.welding],
                                     detected_gap_mm=path.gap_width_mm[path.welding])
    if welded is not None:
        welded[key] = dict(scores)
    return scores


def vision_scores(scene, config, frame, detection, seen) -> dict:
    """Vision only: the planned welding points (the detected seam on the table) against the seam in view."""
    from bogie_sim.trials import metrics as metrics_mod

    if not detection.found:
        return {}
    path = plan_path(longest_seam(detection), frame.camera, scene.truth, config)
    detected = path.points_mm[path.welding]
    if len(detected) < 2:
        return {}
    line = _truth_line_mm(seen)
    return {"vision_cte_max_mm": float(np.max(metrics_mod.cross_track_error(detected, line))),
            "vision_coverage": float(metrics_mod.coverage(detected, line))}


def run_ablation(suite, sensitivity: bool = True, variants=None, progress: bool = True) -> tuple[list, list]:
    """Run every variant (and the sensitivity values) on every test of ``suite``.

    Parameters
    ----------
    suite : list of (name, ExperimentConfig)
        From :func:`bogie_sim.trials.reproduce.paper_suite`.
    sensitivity : bool
        Also vary the published method's ``hough_beta``, ``t2`` and
        ``side_offset_px`` (:data:`SENSITIVITY`).
    variants : list of (variant, method, params), optional
        Default :data:`VARIANTS`.

    Returns
    -------
    rows : list of dict
        One per (variant, test): ``variant, test, joint, seed, found, cte_max_mm,
        vision_cte_max_mm, tracking_cte_max_mm, coverage, bound_mm, meets_bound,
        boundaries, line_rules, seam_rule, reason``.
    sensitivity_rows : list of dict
        One per (parameter, value, test): ``parameter, value, test, joint, found,
        vision_cte_max_mm, vision_coverage, bound_mm, meets_bound``.
    """
    import pipeline
    from tqdm import tqdm

    from bogie_sim.trials import metrics as metrics_mod
    from bogie_sim.world import render
    from bogie_sim.world import scene as scene_mod

    variants = VARIANTS if variants is None else variants
    rows, sens_rows = [], []
    bar = tqdm(suite, desc="ablation", unit="test", disable=not progress, dynamic_ncols=True)
    for name, config in bar:
        bar.set_postfix_str(name)
        bound = PAPER_BOUND_MM[config.workpiece.profile]
        with scene_mod.build(config, config.seed) as scene:
            frame = render.capture(scene, "fixed")
            seen = metrics_mod.in_view(scene.truth, frame.seam_in_view) or scene.truth
            welded: dict = {}
            for variant, method, params in variants:
                tic = time.perf_counter()
                detection = pipeline.detect(frame.rgb, method, params or None)
                detect_s = time.perf_counter() - tic
                m = _weld(scene, config, frame, detection, seen, welded)
                row = {"variant": variant, "test": name, "joint": config.workpiece.profile, "seed": config.seed,
                       "found": bool(detection.found), "cte_max_mm": m.get("cte_max_mm"),
                       "vision_cte_max_mm": m.get("vision_cte_max_mm"),
                       "tracking_cte_max_mm": m.get("tracking_cte_max_mm"), "coverage": m.get("coverage", 0.0),
                       "bound_mm": bound, "detect_s": detect_s,
                       **_decided_by(detection, longest_seam(detection) if detection.found else None),
                       "reason": detection.reason}
                row["meets_bound"] = meets_bound(row["found"], row["cte_max_mm"], row["coverage"], bound)
                rows.append(row)
            if not sensitivity:
                continue
            for parameter, values in SENSITIVITY.items():
                for value in values:
                    detection = pipeline.detect(frame.rgb, "paper", {parameter: value})
                    v = vision_scores(scene, config, frame, detection, seen)
                    row = {"parameter": parameter, "value": value, "test": name, "joint": config.workpiece.profile,
                           "found": bool(detection.found), "vision_cte_max_mm": v.get("vision_cte_max_mm"),
                           "vision_coverage": v.get("vision_coverage", 0.0), "bound_mm": bound}
                    row["meets_bound"] = meets_bound(row["found"], row["vision_cte_max_mm"], row["vision_coverage"],
                                                     bound)
                    sens_rows.append(row)
    return rows, sens_rows


def write_csv(path: Path, rows: list[dict]) -> None:
    """Rows of dicts as CSV (floats to 6 significant digits), written atomically.

    The columns are every key of any row, in the order first seen; a row
    without one leaves its cell empty.
    """
    if not rows:
        write_text_atomic(path, "")
        return
    import io

    buffer = io.StringIO()
    columns = list(dict.fromkeys(k for row in rows for k in row))
    writer = csv.DictWriter(buffer, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})
    write_text_atomic(path, buffer.getvalue())


def _cell(row: dict) -> str:
    if not row["found"]:
        return "not found"
    cte = row["cte_max_mm"]
    text = f"{cte:.2f} / {row['coverage']:.2f}" if cte is not None and np.isfinite(cte) else "-"
    return f"**{text}**" if row["meets_bound"] else text


def ablation_table(rows: list[dict]) -> list[str]:
    """Markdown: one line per variant, one column per test (max CTE mm / coverage; bold = meets the bound)."""
    tests = list(dict.fromkeys(r["test"] for r in rows))
    variants = list(dict.fromkeys(r["variant"] for r in rows))
    by = {(r["variant"], r["test"]): r for r in rows}
    md = ["| variant | " + " | ".join(tests) + " | found | meet bound |", "|---|" + "---|" * (len(tests) + 2)]
    for variant in variants:
        cells = [by[(variant, t)] for t in tests if (variant, t) in by]
        md.append(f"| {variant} | " + " | ".join(_cell(c) for c in cells)
                  + f" | {sum(c['found'] for c in cells)}/{len(cells)} | {sum(c['meets_bound'] for c in cells)}/{len(cells)} |")
    return md


def sensitivity_figure(sens_rows: list[dict], path: Path) -> Path | None:
    """Per parameter of the published method: tests found, within the bound, and meeting it (with coverage)."""
    if not sens_rows:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pipeline import PaperParams

    defaults = PaperParams()
    parameters = list(dict.fromkeys(r["parameter"] for r in sens_rows))
    fig, axes = plt.subplots(1, len(parameters), figsize=(4.2 * len(parameters), 3.4), squeeze=False)
    for ax, parameter in zip(axes[0], parameters):
        mine = [r for r in sens_rows if r["parameter"] == parameter]
        values = sorted({r["value"] for r in mine})
        n_tests = len({r["test"] for r in mine})

        def count(test):
            return [sum(bool(test(r)) for r in mine if r["value"] == v) for v in values]

        ax.plot(values, count(lambda r: r["found"]), "s--", color="tab:grey", label="a seam reported")
        ax.plot(values, count(lambda r: r["found"] and r["vision_cte_max_mm"] is not None
                              and r["vision_cte_max_mm"] <= r["bound_mm"]),
                "^-", color="tab:orange", label="within the bound (any coverage)")
        ax.plot(values, count(lambda r: r["meets_bound"]), "o-", color="tab:green",
                label=f"meets the bound (coverage >= {COVERAGE_MIN:.2f})")
        ax.set_ylim(-0.3, n_tests + 0.3)
        ax.set_ylabel(f"tests (of {n_tests})")
        if parameter != "hough_beta":
            ax.set_xscale("log")
        ax.set_xticks(values)
        ax.set_xticklabels([f"{v:g}" for v in values], fontsize=7)
        ax.minorticks_off()
        ax.axvline(getattr(defaults, parameter), color="k", lw=0.8, ls=":")
        ax.set_xlabel(f"{parameter} (dotted: default)")
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7, loc="upper left")
    fig.suptitle("The published method (paper), one parameter at a time: vision only")
    fig.tight_layout()
    from bogie_sim.reports.trial_figures import save_figure

    return save_figure(fig, path)


def ablation_document(rows: list[dict], figure: Path | None, title: str):
    """The ablation report as one :class:`bogie_sim.reports.document.Document` (Markdown and HTML alike)."""
    from bogie_sim.reports.document import Column, Definitions, Document, Figure, Heading, Paragraph, Table

    tests = list(dict.fromkeys(r["test"] for r in rows))
    by = {(r["variant"], r["test"]): r for r in rows}
    table_rows = []
    for variant in dict.fromkeys(r["variant"] for r in rows):
        cells = [by[(variant, test)] for test in tests if (variant, test) in by]
        row = {"variant": f"`{variant}`", "found": f"{sum(c['found'] for c in cells)}/{len(cells)}",
               "meets": f"{sum(c['meets_bound'] for c in cells)}/{len(cells)}",
               "ok": all(c["meets_bound"] for c in cells)}
        row.update({test: _cell(by[(variant, test)]) for test in tests if (variant, test) in by})
        table_rows.append(row)
    columns = [Column("variant", "variant"), *(Column(test, test) for test in tests), Column("found", "found"),
               Column("meets", "meet bound")]
    doc = Document(title)
    doc.add(Definitions([
        ("paper", "the method as published (pipeline/methods/paper.py)"),
        ("+name", "the published method with that one addition of `paper_plus` switched on"),
        ("paper_plus", "every addition switched on"),
        ("cell", "max cross-track error of the torch (mm) / coverage; bold: meets the paper's bound (3 mm straight, "
                 f"2 mm parabolic) with coverage >= {COVERAGE_MIN:.2f}; every variant sees the same image of each test"),
    ], title="How to read this report"))
    doc.add(Table(columns, table_rows, status_key="ok"))
    if figure is not None:
        doc.add(Heading("Sensitivity of the published method"),
                Figure(figure.name, "Vision only (the detected seam on the table plane against the truth), one "
                                    "parameter at a time; dotted: the default."))
    doc.add(Heading("What decided each result"),
            Paragraph("Per row of `ablation.csv`: `boundaries` (Hough lines taken for workpiece boundaries), "
                      "`line_rules` (how many lines each rule decided), `seam_rule` (the rule that accepted the "
                      "followed seam)."))
    return doc


def write_ablation(rows: list[dict], sens_rows: list[dict], out_dir: str | Path, title: str) -> Path:
    """Write ``ablation.csv``, ``sensitivity.csv``, ``fig_sensitivity.png`` and ``report.md`` / ``report.html``."""
    from bogie_sim.reports.document import write_document

    out_dir = output_dir(out_dir)
    write_csv(out_dir / "ablation.csv", rows)
    write_csv(out_dir / "sensitivity.csv", sens_rows)
    figure = sensitivity_figure(sens_rows, out_dir / "fig_sensitivity.png")
    return write_document(ablation_document(rows, figure, title), out_dir)
