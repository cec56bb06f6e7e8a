"""``reproduce --ablation`` (issue 17): the published method and each paper_plus addition, on the same image."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from bogie_sim.trials.ablation import VARIANTS, meets_bound, run_ablation, write_ablation
from bogie_sim.trials.reproduce import paper_suite
from pipeline.methods.paper import PaperParams
from pipeline.methods.paper_plus import ADDITIONS

REPO = Path(__file__).resolve().parent.parent


def test_the_variants_are_the_paper_each_addition_alone_and_all():
    names = [v[0] for v in VARIANTS]
    assert names == ["paper"] + [f"+{a}" for a in ADDITIONS] + ["paper_plus"]
    paper = PaperParams().to_dict()
    for name, method, params in VARIANTS[1:-1]:
        assert method == "paper_plus" and params[name[1:]] is True
        assert sum(params[a] for a in ADDITIONS) == 1
        # The rest is the published method's parameter values.
        assert {k: params[k] for k in paper} == paper


def test_the_sensitivity_values_hold_each_default():
    from bogie_sim.trials.ablation import SENSITIVITY

    for parameter, values in SENSITIVITY.items():
        assert getattr(PaperParams(), parameter) in values, parameter


def test_meets_bound_needs_found_coverage_and_the_bound():
    assert meets_bound(True, 2.9, 0.96, 3.0)
    assert not meets_bound(True, 3.1, 0.99, 3.0)
    assert not meets_bound(True, 0.1, 0.90, 3.0)
    assert not meets_bound(False, None, 0.0, 3.0)
    assert not meets_bound(True, float("nan"), 1.0, 3.0)


@pytest.mark.slow
def test_a_small_ablation_scores_every_variant_on_the_same_image(tmp_path, monkeypatch):
    from bogie_sim.robot import servo

    executed = []
    real_execute = servo.execute
    monkeypatch.setattr(servo, "execute", lambda model, path, *a, **k: executed.append(path) or real_execute(model, path, *a, **k))
    suite = paper_suite(width=320, height=240, tests=1)[:1]
    variants = [VARIANTS[0], ("off", "paper_plus", {**PaperParams().to_dict(), **{a: False for a in ADDITIONS}}),
                VARIANTS[-1]]
    rows, sens = run_ablation(suite, sensitivity=False, variants=variants, progress=False)
    assert [r["variant"] for r in rows] == ["paper", "off", "paper_plus"]
    paper, off, plus = rows
    # One run in physics per distinct planned path: "off" plans the published method's path and shares its weld.
    distinct = {json.dumps(p.to_dict(), sort_keys=True) for p in executed}
    assert len(executed) == len(distinct)
    assert len(executed) <= sum(r["found"] for r in rows) - (1 if off["found"] else 0)
    # Every switch off is the published method: the same weld to the last digit.
    for key in ("found", "cte_max_mm", "coverage", "boundaries", "line_rules", "seam_rule"):
        assert paper[key] == off[key], key
    for r in rows:
        assert r["meets_bound"] == meets_bound(r["found"], r["cte_max_mm"], r["coverage"], 3.0)
        if r["found"]:
            assert r["seam_rule"] in ("skeleton_chain", "band_accepted")
            # Boundaries come from the rules that make them: eq. 6, or paper_plus's outer-edge shadow.
            assert r["boundaries"] == 0 or any(f"{rule}=" in r["line_rules"] for rule in ("eq6", "dark_line_outer_edge"))
    report = write_ablation(rows, sens, tmp_path, "small")
    assert report.exists()
    with open(tmp_path / "ablation.csv") as fh:
        assert len(list(csv.DictReader(fh))) == 3
    markdown, page = (tmp_path / "report.md").read_text(), (tmp_path / "report.html").read_text()
    assert "| `paper` |" in markdown and "<code>paper_plus</code>" in page
    # The same table in both renderings: one row per variant, the same found / meet-bound counts.
    for variant in ("paper", "off", "paper_plus"):
        assert markdown.count(f"`{variant}`") >= 1 and f"<code>{variant}</code>" in page
    assert "How to read this report" in markdown and "How to read this report" in page


def test_ablation_refuses_a_method_and_dev_needs_ablation(tmp_path):
    for extra in (["--ablation", "--method", "robust"], ["--dev"]):
        proc = subprocess.run([sys.executable, "-m", "bogie_sim.cli.main", "reproduce", "--out", str(tmp_path / "x"),
                               *extra], cwd=REPO, capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2, proc.stderr
        assert "ablation" in proc.stderr


def test_the_sensitivity_figure_counts_each_value(tmp_path):
    from bogie_sim.trials.ablation import sensitivity_figure

    rows = [{"parameter": p, "value": v, "test": t, "found": True, "vision_cte_max_mm": e, "vision_coverage": 0.99,
             "bound_mm": 3.0, "meets_bound": e <= 3.0}
            for p, v in (("t2", 0.04), ("t2", 0.08), ("hough_beta", 0.3)) for t, e in (("a", 0.5), ("b", 40.0))]
    path = sensitivity_figure(rows, tmp_path / "fig.png")
    assert path.stat().st_size > 1000
    assert sensitivity_figure([], tmp_path / "none.png") is None
