"""Close-ups of wide butt gaps seen without a camera, as in a photograph.

The scenes are two of the development sweep ``experiments/dev_sweeps/closeup_dev.toml``
(never a judging scene): the camera 110 and 270 mm above the plates, a pixel
0.07 and 0.18 mm, gaps 2-4 mm wide (17 and 46 px at the middle), wider than
the valley scales an overview needs (2.5 % of the long side). The first pass
finds only the darkest strip along one wall of the gap, 1.3-1.4 mm off its
centre; the second pass's wide band holds that strip, and its centre is the
seam's. The bound is the shop sweep's 1 mm, under half of these gaps' width:
a seam on a wall fails it.

A third, ``p0020-s73000`` (126 mm away, gap 1.2-4.3 mm), shows the gap's far
wall with the cut face's drag lines, so one edge of the dark floor is rough:
judged by that roughness (as in an overview, where a shadow-mapped border is
stepped) it is no seam, and the overview's scales find nothing else.
"""


from bogie_sim.learned.score import score_item
from dev_scenes import dev_scenes_fixture

CLOSEUP_DEV = "experiments/dev_sweeps/closeup_dev.toml"


def _blind(out, record, params=None) -> dict:
    """``record`` scored without its camera, as a photograph, with ``robust`` (and ``params``)."""
    return score_item(out, record, "robust", params, camera_given=False)


def _within_the_bound(row: dict) -> bool:
    """Found, covering 95 % of the seam in view, within the shop sweep's 1 mm."""
    return bool(row["found"] and row["cte_max_mm"] <= 1.0 and row["coverage"] >= 0.95)


items = dev_scenes_fixture("p0004-s73000", "p0018-s73000", "p0020-s73000", "p0022-s73000", sweep_path=CLOSEUP_DEV)


def test_a_close_up_gap_is_found_at_its_centre_without_a_camera(items):
    out, records = items
    for record in (r for r in records if r["id"] in ("p0018-s73000", "p0022-s73000")):
        blind = _blind(out, record)
        assert _within_the_bound(blind), (record["id"], blind)
        # The overview's scales alone take the strip along one wall: the test can fail.
        narrow = _blind(out, record, {"close_up_view_mm": 0.0})
        assert narrow["found"] and narrow["cte_max_mm"] > 1.0, (record["id"], narrow)


def test_a_close_up_floor_with_a_darker_line_along_one_wall_is_taken_whole(items):
    # p0004-s73000 (hand lamp, gap 2.9-3.5 mm, 26 px): the floor is 34-36 grey levels, with a
    # darker line (20) along one wall, the corner in shadow; the plates are 85 and 144. Taken
    # within the overview's tenth of the depth the floor is that line alone, and both passes
    # find it, 1.1-1.3 mm off the centre; within a quarter (close_up_floor_plateau_fraction),
    # the second pass's band is the whole floor, and holds the first's line.
    out, records = items
    record = next(r for r in records if r["id"] == "p0004-s73000")
    blind = _blind(out, record)
    assert _within_the_bound(blind), blind
    tenth = _blind(out, record, {"close_up_floor_plateau_fraction": 0.1})
    assert tenth["found"] and tenth["cte_max_mm"] > 1.0, tenth


def test_a_close_up_gap_with_a_rough_far_wall_is_found_without_a_camera(items):
    out, records = items
    record = next(r for r in records if r["id"] == "p0020-s73000")
    blind = _blind(out, record)
    assert _within_the_bound(blind), blind
    narrow = _blind(out, record, {"close_up_view_mm": 0.0})
    assert not narrow["found"] and "not seam-like" in narrow["reason"], narrow


def test_a_seam_between_level_plates_is_not_searched_again():
    # A strip along one wall of a wider gap has the gap's dark floor for one flank; a seam between
    # plates of one finish (level flanks) cannot be one, so the close-up pass is not run for it.
    import pipeline
    from bogie_sim.bench.synthetic import make_scene

    scene = make_scene(view_mm=360.0, gap_min_mm=1.5, gap_max_mm=3.0, plate_grey_delta=0.0)
    level = pipeline.detect(scene.rgb, method="robust")
    assert level.found and level.seams[0].info["level_asymmetry"] <= 0.1
    assert level.diagnostics["close_up_pass"]["run"] is False
    # Between plates three times apart the pass runs (and keeps the first pass's seam, a narrow gap).
    unequal = pipeline.detect(make_scene(view_mm=360.0, gap_min_mm=1.5, gap_max_mm=3.0, plate_grey=0.2,
                                         plate_grey_delta=0.4, gap_grey=0.004).rgb, method="robust")
    assert unequal.found and unequal.diagnostics["close_up_pass"]["run"] is True
    assert unequal.timings_ms["total"] >= unequal.timings_ms["close_up_pass"]
    # Plates 1.5x apart: the darker flank is far above half-way from the gap's floor to the
    # brighter one, a plate and not the rest of a wider gap's floor: not searched again either.
    info = unequal.seams[0].info
    darker, brighter = sorted(info["levels"])
    assert darker - info["floor"] <= 0.5 * (brighter - info["floor"])
    apart = pipeline.detect(make_scene(view_mm=360.0, gap_min_mm=1.5, gap_max_mm=3.0, plate_grey=0.4,
                                       plate_grey_delta=0.2, gap_grey=0.004).rgb, method="robust")
    info = apart.seams[0].info
    darker, brighter = sorted(info["levels"])
    assert apart.found and info["level_asymmetry"] > 0.1 and darker - info["floor"] > 0.5 * (brighter - info["floor"])
    assert apart.diagnostics["close_up_pass"]["run"] is False and "half-way" in apart.diagnostics["close_up_pass"]["reason"]


def test_with_the_camera_a_close_up_hole_is_not_judged_by_its_rough_far_wall(items):
    # With the camera one pass reaches the widest gap the frame's pixels hold; a hole wider than an
    # overview's band is a close-up's, not judged by its edges' roughness, as without a camera.
    import pipeline
    from bogie_sim.learned.score import item_view
    from pipeline.plane import SeamPlane

    out, records = items
    record = next(r for r in records if r["id"] == "p0020-s73000")
    seen = score_item(out, record, "robust", camera_given=True)
    assert seen["found"] and seen["cte_max_mm"] <= 1.0 and seen["coverage"] >= 0.95, seen
    # The same scales (the overview's band set to the one the camera gave), the exemption gone with
    # it: the rough wall is judged and the gap refused.
    rgb, camera, z = item_view(out, record)
    band = pipeline.detect(rgb, method="robust", plane=SeamPlane(camera, z)).diagnostics["band_fraction"]
    judged = score_item(out, record, "robust", {"max_band_fraction": band}, camera_given=True)
    assert not judged["found"] and "not seam-like" in judged["reason"], judged


hole_like_a_face = dev_scenes_fixture("p0034-s73000", sweep_path=CLOSEUP_DEV)


def test_a_close_up_gap_as_wide_as_a_plates_face_is_found_with_the_camera(hole_like_a_face):
    # A development close-up (camera 9 degrees off the vertical, the view's edge farther off): the
    # 2-3.4 mm gap is, within a percent, as wide as the 15 mm plate's side face would be seen
    # there. A band that wide (32 px, over 2.5 % of the long side) and
    # that deep (its floor under a tenth of the darker plate's level) is a hole, not a lit face:
    # the face's test does not refuse it nor rank it down.
    import pipeline
    from bogie_sim.learned.score import item_view
    from pipeline.plane import SeamPlane

    out, (record,) = hole_like_a_face
    found = score_item(out, record, "robust")
    assert found["found"] and found["cte_max_mm"] <= 1.0 and found["coverage"] >= 0.95, found
    rgb, camera, plane_z = item_view(out, record)
    seam = pipeline.detect(rgb, method="robust", plane=SeamPlane(camera, plane_z)).seams[0]
    assert abs(seam.info["face_ratio"] - 1.0) <= seam.info["face_tolerance"]  # the face's test would refuse it
    assert seam.info["face_likeness"] == 0.0 and seam.confidence >= 0.3


folded_extension = dev_scenes_fixture("p0002-s73000", sweep_path=CLOSEUP_DEV)


def test_a_band_followed_past_its_end_and_folded_back_is_ranked_by_what_it_gives(folded_extension):
    # A development close-up whose gap crosses the frame: one candidate covers it from border to
    # border; another, followed on past its end, folds back over itself and is cut at the cusp to
    # a third of the seam. Ranked by the length before the cut it outscored the whole seam.
    out, (record,) = folded_extension
    found = score_item(out, record, "robust")
    assert found["found"] and found["cte_max_mm"] <= 1.0 and found["coverage"] >= 0.95, found


floor_beside_its_strip = dev_scenes_fixture("p0025-s73000", sweep_path=CLOSEUP_DEV)


def test_a_close_up_gap_whose_floor_lies_beside_a_strip_is_followed_to_the_border(floor_beside_its_strip):
    # A development close-up whose 2-4 mm gap, over a third of its length, shows a dark floor
    # along one wall and a dim strip (the far wall in shade) out to the other plate's edge: the
    # dark floor's band is off the gap's middle by half the strip, and the seam used to stop
    # where it began (coverage 0.64). Moved out to the plate's edge there, the band is the gap's.
    out, (record,) = floor_beside_its_strip
    found = score_item(out, record, "robust")
    assert found["found"] and found["cte_max_mm"] <= 1.0 and found["coverage"] >= 0.95, found
