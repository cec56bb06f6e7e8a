"""The paper's 8 tests under real error sources, beside the ideal run (``reproduce --realistic``; issue 17).

The ideal run has a perfect camera model, a perfect robot and an ideal
sensor. The realistic run changes three things, at the values below, and
adds tee joints:

- **Calibration.** The planner gets a camera model perturbed the way a
  ChArUco calibration leaves it (until the testbed calibrates its own
  camera): focal lengths off by :data:`CALIBRATION` ``focal_rel`` (1 sigma,
  0.2 %: the spread of OpenCV's ``calibrateCameraCharuco`` focal estimate
  over ~20 board views at ~0.25 px RMS reprojection error), the principal
  point by ``principal_px`` (0.5 px at 1280 px wide, scaled with the
  width), the table registration (one board view) by ``rotation_deg``
  (0.03 deg per axis) and ``translation_mm`` (0.3 mm per axis). The image
  is rendered with the true camera; the perturbation only misplaces the
  path. Drawn from the trial's seed.
- **The gantry** (:data:`SHOP_ROBOT`): backlash 0.05 mm (a preloaded ball
  screw / rack with anti-backlash pinion), encoder resolution 0.01 mm,
  Coulomb friction 2 N (0.1 mm following error at the servo's 20 kN/m), a
  base offset of (0.3, -0.2) mm left after registering the gantry to the
  table.
- **The sensor** (:data:`SHOP_CAMERA`): the EMVA 1288 model with its default
  shop-camera figures (10 000 e- full well, 5 e- read noise, 1 % PRNU,
  12 bit), 0.5 px defocus, and JPEG at quality 85, as a shop camera streams.
- **Tee joints** (:data:`TEE`): straight_1 and parabolic_1 as platband-on-core
  tee joints, seen from 30 deg with the workpiece turned so the camera sees
  the junction (as in docs/detectors.md).

Each trial reports the error split: ``vision`` (the path planned with the
*true* camera against the seam: what the detector got wrong),
``calibration`` (the path planned with the perturbed camera against the one
planned with the true camera), ``tracking`` (the torch against the path it
was given) and the total (the torch against the seam).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from bogie_sim.config import with_detector, with_overrides
from bogie_sim.trials.ablation import COVERAGE_MIN, meets_bound
from bogie_sim.trials.reproduce import PAPER_BOUND_MM

__all__ = ["CALIBRATION", "SHOP_ROBOT", "SHOP_CAMERA", "TEE", "realistic_suite", "perturb_camera", "run_realistic",
           "realistic_table", "realistic_document"]

#: 1-sigma errors of a ChArUco calibration of the overview camera and of its registration to the table.
CALIBRATION = {"focal_rel": 0.002, "principal_px": 0.5, "rotation_deg": 0.03, "translation_mm": 0.3}

#: Shop-grade gantry imperfections (config ``robot.*``).
SHOP_ROBOT = {"robot.backlash_mm": 0.05, "robot.encoder_resolution_mm": 0.01, "robot.friction": 2.0,
              "robot.base_offset_mm": [0.3, -0.2]}

#: A shop camera's sensor and stream (config ``camera.*``).
SHOP_CAMERA = {"camera.sensor.model": "emva", "camera.blur.defocus_px": 0.5, "camera.jpeg_quality": 85}

#: The tee joints added to the butt joints: ``(name, test it is made from, overrides)``.
TEE = [("tee_straight_1", "straight_1", {"workpiece.joint": "tee", "workpiece.yaw_deg": 180.0, "camera.tilt_deg": 30.0}),
       ("tee_parabolic_1", "parabolic_1", {"workpiece.joint": "tee", "workpiece.yaw_deg": 180.0, "camera.tilt_deg": 30.0})]


def realistic_suite(suite, tee: bool = True):
    """``(name, ideal config, realistic config)`` for every test, then the tee joints."""
    out = []
    by_name = dict(suite)
    for name, config in suite:
        out.append((name, config, with_overrides(config, {**SHOP_ROBOT, **SHOP_CAMERA})))
    if tee:
        for name, base, overrides in TEE:
            if base in by_name:
                ideal = with_overrides(by_name[base], {**overrides, "name": name})
                out.append((name, ideal, with_overrides(ideal, {**SHOP_ROBOT, **SHOP_CAMERA})))
    return out


def _rotation(axis_angles_rad: np.ndarray) -> np.ndarray:
    import cv2

    return cv2.Rodrigues(np.asarray(axis_angles_rad, np.float64).reshape(3, 1))[0]


def perturb_camera(camera, rng: np.random.Generator, sigma: dict | None = None):
    """A copy of ``camera`` with the errors a calibration leaves (:data:`CALIBRATION`, 1 sigma, normal).

    The rotation error turns the camera about its own centre and the
    translation error moves the table frame: ``R' = dR R``, ``t' = dR t + dt``.
    """
    s = CALIBRATION if sigma is None else sigma
    K = np.array(camera.K, dtype=np.float64)
    K[0, 0] *= 1.0 + rng.normal(0.0, s["focal_rel"])
    K[1, 1] *= 1.0 + rng.normal(0.0, s["focal_rel"])
    scale = camera.width / 1280.0
    K[0, 2] += rng.normal(0.0, s["principal_px"] * scale)
    K[1, 2] += rng.normal(0.0, s["principal_px"] * scale)
    dR = _rotation(np.radians(rng.normal(0.0, s["rotation_deg"], 3)))
    dt = rng.normal(0.0, s["translation_mm"] * 1e-3, 3)
    return dataclasses.replace(camera, K=K, R=dR @ np.asarray(camera.R), t=dR @ np.asarray(camera.t) + dt)


def _trial(config, method: str, perturbed: bool) -> dict:
    """One trial with the camera model perturbed (or not) for the planner; the error split."""
    import pipeline
    from pipeline.plane import SeamPlane

    from bogie_sim.robot import servo as robot
    from bogie_sim.trials import metrics as metrics_mod
    from bogie_sim.trials.ablation import longest_seam, plan_path
    from bogie_sim.world import render
    from bogie_sim.world import scene as scene_mod

    config = with_detector(config, method)
    seeds = np.random.SeedSequence([int(config.seed), 0xCA1B]).spawn(2)
    with scene_mod.build(config, config.seed) as scene:
        frame = render.capture(scene, "fixed")
        seen = metrics_mod.in_view(scene.truth, frame.seam_in_view) or scene.truth
        camera = perturb_camera(frame.camera, np.random.default_rng(seeds[0])) if perturbed else frame.camera
        # The detector sees the plane through the camera the shop has (the perturbed one), as the planner does.
        detection = pipeline.detect(frame.rgb, method, config.pipeline.detector.params(),
                                    plane=SeamPlane(camera, scene.truth.surface_z_m))
        row = {"found": bool(detection.found), "reason": detection.reason}
        if not detection.found:
            return row
        seam = longest_seam(detection)
        true_path = plan_path(seam, frame.camera, scene.truth, config)
        path = plan_path(seam, camera, scene.truth, config)
        trace = robot.execute(scene.model, path, config.robot, np.random.default_rng(seeds[1]))
        m = metrics_mod.score_split(trace, seen, path, true_path)
        row.update(cte_max_mm=m["cte_max_mm"], coverage=m["coverage"], vision_cte_max_mm=m["vision_cte_max_mm"],
                   calibration_max_mm=m["calibration_max_mm"], tracking_cte_max_mm=m["tracking_cte_max_mm"])
        return row


def run_realistic(suite, methods=("paper", "paper_plus"), tee: bool = True, progress: bool = True) -> list[dict]:
    """Every test (and tee joint) ideal and realistic, with each method.

    Returns
    -------
    list of dict
        ``test, joint, joint_type, method, condition ("ideal" | "realistic"), found,
        cte_max_mm, coverage, vision_cte_max_mm, calibration_max_mm,
        tracking_cte_max_mm, bound_mm, meets_bound, reason``.
    """
    from tqdm import tqdm

    rows = []
    cases = realistic_suite(suite, tee)
    bar = tqdm(total=len(cases) * len(methods) * 2, desc="realistic", unit="trial", disable=not progress,
               dynamic_ncols=True)
    for name, ideal, real in cases:
        bound = PAPER_BOUND_MM[ideal.workpiece.profile]
        for method in methods:
            for condition, config in (("ideal", ideal), ("realistic", real)):
                bar.set_postfix_str(f"{name} {method} {condition}")
                row = {"test": name, "joint": ideal.workpiece.profile, "joint_type": ideal.workpiece.joint,
                       "method": method, "condition": condition, "bound_mm": bound,
                       **_trial(config, method, perturbed=condition == "realistic")}
                row["meets_bound"] = meets_bound(row["found"], row.get("cte_max_mm"), row.get("coverage", 0.0), bound)
                rows.append(row)
                bar.update()
    bar.close()
    return rows


def _f(value) -> str:
    return "-" if value is None or not np.isfinite(value) else f"{value:.2f}"


def realistic_table(rows: list[dict]) -> list[str]:
    """Markdown: per test and method, ideal vs realistic max CTE and the realistic run's error split."""
    md = ["| test | joint | method | ideal max CTE mm | realistic max CTE mm | coverage | vision max mm | "
          "calibration max mm | tracking max mm | meets bound (ideal / realistic) |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    keyed = {(r["test"], r["method"], r["condition"]): r for r in rows}
    for (test, method, condition), r in keyed.items():
        if condition != "realistic":
            continue
        ideal = keyed.get((test, method, "ideal"), {})
        if not r["found"]:
            cells = ["not found"] + ["-"] * 4
        else:
            cells = [_f(r["cte_max_mm"]), _f(r["coverage"]), _f(r["vision_cte_max_mm"]), _f(r["calibration_max_mm"]),
                     _f(r["tracking_cte_max_mm"])]
        ideal_cte = _f(ideal.get("cte_max_mm")) if ideal.get("found") else "not found"
        md.append(f"| {test} | {r['joint']} {r['joint_type']} | {method} | {ideal_cte} | " + " | ".join(cells)
                  + f" | {'yes' if ideal.get('meets_bound') else 'no'} / {'yes' if r['meets_bound'] else 'no'} |")
    return md


def realistic_document(rows: list[dict], title: str):
    """The realistic report as a :class:`bogie_sim.reports.document.Document` (Markdown and HTML alike)."""
    from bogie_sim.reports.document import Column, Definitions, Document, Paragraph, Table

    keyed = {(r["test"], r["method"], r["condition"]): r for r in rows}
    table = []
    for (test, method, condition), r in keyed.items():
        if condition != "realistic":
            continue
        ideal = keyed.get((test, method, "ideal"), {})
        found = bool(r["found"])
        table.append({
            "test": test, "joint": f"{r['joint']} {r['joint_type']}", "method": method,
            "ideal": ideal.get("cte_max_mm") if ideal.get("found") else "not found",
            "real": r["cte_max_mm"] if found else "not found",
            **{key: r[key] if found else None for key in ("coverage", "vision_cte_max_mm", "calibration_max_mm",
                                                         "tracking_cte_max_mm")},
            "ideal_meets": bool(ideal.get("meets_bound")), "meets": bool(r["meets_bound"]),
        })
    columns = [Column("test", "test"), Column("joint", "joint"), Column("method", "method"),
               Column("ideal", "ideal max CTE", 2, "mm"), Column("real", "realistic max CTE", 2, "mm"),
               Column("coverage", "coverage", 1, percent=True), Column("vision_cte_max_mm", "vision max", 2, "mm"),
               Column("calibration_max_mm", "calibration max", 2, "mm"),
               Column("tracking_cte_max_mm", "tracking max", 2, "mm"),
               Column("ideal_meets", "meets bound, ideal"), Column("meets", "meets bound, realistic")]
    return Document(title, [
        Paragraph("Each test ideal and under real error sources (values: `bogie_sim/trials/realistic.py`). Lengths "
                  "in mm."),
        Definitions([
            ("ideal", "a perfect camera model, robot and sensor."),
            ("realistic", "the planner's camera model perturbed as a ChArUco calibration leaves it, a shop-grade "
                          "gantry (backlash, encoder resolution, friction, base offset), the EMVA sensor model with "
                          "JPEG 85; tee joints added."),
            ("vision", "path from the true camera against the seam (realistic run)."),
            ("calibration", "path from the perturbed camera against that path."),
            ("tracking", "torch against its path."),
            ("meets bound", f"found, coverage at least {COVERAGE_MIN:.0%}, max CTE within 3 mm (straight) / 2 mm "
                            "(parabolic)."),
        ], title="How to read this report"),
        Table(columns, table, status_key="meets"),
    ])


def write_realistic(rows: list[dict], out_dir, title: str):
    """``realistic.csv`` and ``report.md`` / ``report.html`` from one :func:`realistic_document`."""
    from pathlib import Path

    from bogie_sim.files import output_dir
    from bogie_sim.reports.document import write_document
    from bogie_sim.trials.ablation import write_csv

    out_dir = output_dir(Path(out_dir))
    write_csv(out_dir / "realistic.csv", rows)
    return write_document(realistic_document(rows, title), out_dir)
