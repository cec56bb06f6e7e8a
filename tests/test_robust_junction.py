"""A tee's junction with no dark line: a step from the plate to a wall, told by the wall standing on it.

The scenes are ray cast through a tilted camera (no renderer): a plate
``THICKNESS_MM`` thick whose far edge is at world y = 0 and, for the tee, a
wall (the platband on edge) standing on the table just beyond it, its face
towards the camera. The root gap between them is narrower than a pixel's
footprint, so the camera sees a step from the lit plate to the darker wall
and no dark band.
"""

import numpy as np
import cv2
import pytest

import pipeline
from dev_scenes import dev_scenes_fixture
from pipeline.camera import CameraModel
from pipeline.methods.robust import RobustParams
from pipeline.plane import SeamPlane
from pipeline.stages.junction import locate_steps, vertical_edge_at, vertical_edge_share
from pipeline.units import MM

WIDTH, HEIGHT = 640, 480
THICKNESS_MM = 10.0
WALL_MM = 60.0  # the wall's height above the table
WALL_THICKNESS_MM = 10.0
HALF_LENGTH_MM = 90.0  # the plate and the wall run from x = -90 to 90 mm
TILT_DEG = 35.0


def _camera(distance_mm: float = 420.0, focal_px: float = 700.0) -> CameraModel:
    """Looks at the world point (0, 0, THICKNESS_MM) tilted ``TILT_DEG`` from straight down, along +y."""
    a = np.radians(TILT_DEG)
    target = np.array([0.0, 0.0, THICKNESS_MM]) * MM
    centre = target + np.array([0.0, -np.sin(a), np.cos(a)]) * distance_mm * MM
    z = (target - centre) / np.linalg.norm(target - centre)
    x = np.array([1.0, 0.0, 0.0])
    y = np.cross(z, x)
    R = np.vstack([x, y, z])
    K = np.array([[focal_px, 0.0, (WIDTH - 1) / 2.0], [0.0, focal_px, (HEIGHT - 1) / 2.0], [0.0, 0.0, 1.0]])
    return CameraModel(width=WIDTH, height=HEIGHT, K=K, dist=np.zeros(5), R=R, t=-R @ centre)


class _Caster:
    """Each pixel's ray from the camera and the shade of the nearest surface hit along it so far."""

    def __init__(self, camera: CameraModel, background: float = 110.0):
        v, u = np.mgrid[0:HEIGHT, 0:WIDTH].astype(float)
        self.rays = camera.rays_world(np.column_stack([u.ravel(), v.ravel()]))
        self.centre = camera.centre_world / MM
        self.best = np.full(len(self.rays), np.inf)
        self.shade = np.full(len(self.rays), background)

    def hit(self, t, ok, value):
        """Surfaces at ray parameters ``t`` where ``ok``, shaded ``value``: kept where nearer."""
        take = ok & (t > 0) & (t < self.best)
        self.best = np.where(take, t, self.best)
        self.shade = np.where(take, value, self.shade)

    def image(self, seed: int) -> np.ndarray:
        """The shades as an RGB image: the optics' blur (0.8 px) and the sensor's noise (2 grey levels)."""
        image = self.shade.reshape(HEIGHT, WIDTH)
        rng = np.random.default_rng(seed)
        image = cv2.GaussianBlur(image, (0, 0), 0.8) + rng.normal(0.0, 2.0, image.shape)
        return np.repeat(np.clip(image, 0, 255).astype(np.uint8)[:, :, None], 3, axis=2)


def _cast(camera: CameraModel, wall: bool, gap_mm: float = 0.2, seed: int = 5) -> np.ndarray:
    """Ray cast the plate (y from -120 to 0 mm) and, with ``wall``, the wall from y = gap to gap + 10 mm."""
    cast = _Caster(camera)  # the table beyond everything
    rays, c, hit = cast.rays, cast.centre, cast.hit
    with np.errstate(divide="ignore", invalid="ignore"):
        for z_mm, y_lo, y_hi, value in [(THICKNESS_MM, -120.0, 0.0, 160.0),  # the plate's top
                                        (0.0, -1e9, 1e9, 110.0)] + (  # the table
                [(WALL_MM, gap_mm, gap_mm + WALL_THICKNESS_MM, 185.0)] if wall else []):  # the wall's top
            t = (z_mm - c[2]) / rays[:, 2]
            p = c + t[:, None] * rays
            hit(t, (p[:, 1] >= y_lo) & (p[:, 1] < y_hi) & (np.abs(p[:, 0]) <= HALF_LENGTH_MM), value)
        # The plate's near side face (towards the camera), from the table to its top.
        t = (-120.0 - c[1]) / rays[:, 1]
        p = c + t[:, None] * rays
        hit(t, (p[:, 2] >= 0) & (p[:, 2] <= THICKNESS_MM) & (np.abs(p[:, 0]) <= HALF_LENGTH_MM), 70.0)
        if wall:
            # The wall's face towards the camera: dark in the slot below the plate's top.
            t = (gap_mm - c[1]) / rays[:, 1]
            p = c + t[:, None] * rays
            face = np.where(p[:, 2] < THICKNESS_MM, 40.0, 95.0)
            hit(t, (p[:, 2] >= 0) & (p[:, 2] <= WALL_MM) & (np.abs(p[:, 0]) <= HALF_LENGTH_MM), face)
    return cast.image(seed)


@pytest.fixture(scope="module")
def tee():
    camera = _camera()
    return camera, SeamPlane(camera, THICKNESS_MM * MM), _cast(camera, wall=True)


def test_a_step_and_a_notch_are_located_to_a_fraction_of_a_pixel():
    offsets = np.arange(-12.0, 12.0 + 1e-9, 0.5)
    fine = np.linspace(-12.0, 12.0, 4801)
    sigma = 1.0

    def blurred(levels_at):
        profile = levels_at(fine)
        kernel = np.exp(-0.5 * (np.arange(-400, 401) * 0.005 / sigma) ** 2)
        smooth = np.convolve(profile, kernel / kernel.sum(), mode="same")
        return np.interp(offsets, fine, smooth)

    # A bare step (plate 150 to wall 80) at +0.7 px: found at its half-level crossing.
    step = blurred(lambda x: np.where(x < 0.7, 150.0, 80.0))
    # A root gap 5 px wide, its floor 30, from -1 to +4 px: its centre (+1.5) found, and its width.
    notch = blurred(lambda x: np.where(x < -1.0, 150.0, np.where(x < 4.0, 30.0, 80.0)))
    located = locate_steps(offsets, np.vstack([step, notch]), side_px=6.0, notch_depth=8.0)
    assert not located.notch[0] and located.notch[1]
    assert located.centre[0] == pytest.approx(0.7, abs=0.1)
    assert located.centre[1] == pytest.approx(1.5, abs=0.2)
    assert located.width[1] == pytest.approx(5.0, abs=0.5)
    assert located.step[0] == pytest.approx(-70.0, abs=2.0)


def test_the_wall_standing_on_the_junction_is_found_at_its_height(tee):
    camera, plane, rgb = tee
    grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float32)
    foot = camera.project(np.column_stack([np.linspace(-60, 60, 25), np.zeros(25),
                                           np.full(25, THICKNESS_MM)]) * MM)
    height, share = vertical_edge_share(grey, plane, foot, np.geomspace(1.0, 1000.0, 240), threshold=8.0,
                                        clear_px=6.0)
    assert share > 0.9
    # The wall's top is WALL_MM above the table, WALL_MM - THICKNESS_MM above the plane (2 % bins).
    assert height == pytest.approx(WALL_MM - THICKNESS_MM, rel=0.03)
    # Point by point (what a junction is cut to): the top at that height above nearly every point
    # of the foot, seen there; at half that height the wall's face, no edge.
    edge, seen = vertical_edge_at(grey, plane, foot, height, threshold=8.0, clear_px=6.0)
    assert seen.all() and edge.mean() > 0.9
    half_way, _ = vertical_edge_at(grey, plane, foot, 0.5 * height, threshold=8.0, clear_px=6.0)
    assert half_way.mean() < 0.1


def test_a_tee_without_a_dark_line_is_found_as_a_junction_with_the_camera_only(tee):
    camera, plane, rgb = tee
    # The valley pass alone sees no gap (the root is narrower than a pixel) ...
    assert not pipeline.detect(rgb, method="robust", plane=plane, params={"junction_search": False}).found
    detection = pipeline.detect(rgb, method="robust", plane=plane)
    assert detection.found, detection.reason
    seam = detection.seams[0]
    assert seam.info["kind"] == "junction"
    assert seam.info["wall_height_mm"] == pytest.approx(WALL_MM - THICKNESS_MM, rel=0.05)
    assert 0.0 < seam.confidence <= 1.0 and set(seam.info["evidence"]) >= {"wall", "not_a_face"}
    world = camera.pixel_to_plane(seam.points_px, THICKNESS_MM * MM) / MM
    # On the junction (y = 0 to the 0.2 mm root) within a pixel's footprint (0.7 mm here) ...
    footprint_mm = camera.footprint_m(THICKNESS_MM * MM) / MM
    assert np.abs(world[:, 1] - 0.1).max() < footprint_mm
    # ... and along 90 % of it (the plates end 90 mm either side of x = 0).
    assert np.ptp(world[:, 0]) > 0.9 * 2 * HALF_LENGTH_MM
    # Without a camera nothing tells the wall from a plate's far edge: no junction is looked for.
    blind = pipeline.detect(rgb, method="robust")
    assert not any(s.info.get("kind") == "junction" for s in blind.seams)


def test_a_single_plate_is_no_junction():
    camera = _camera()
    plate = _cast(camera, wall=False)
    detection = pipeline.detect(plate, method="robust", plane=SeamPlane(camera, THICKNESS_MM * MM))
    assert not detection.found, [s.info for s in detection.seams]
    reasons = [r["reason"] for r in detection.diagnostics["rejected"] if r.get("kind") == "junction"]
    assert reasons, detection.reason


def _cast_face_and_shadow(camera: CameraModel, shadow_mm: float, penumbra_mm: float, seed: int = 5) -> np.ndarray:
    """Ray cast a plate with no wall: its top (y >= 0) runs out of view, its near side face (at y = 0,
    towards the camera) is dark, and so is its shadow on the table before it, out to y = -shadow_mm,
    whose border fades over ``penumbra_mm`` (a lamp of finite size)."""
    cast = _Caster(camera)
    rays, c, hit = cast.rays, cast.centre, cast.hit
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (THICKNESS_MM - c[2]) / rays[:, 2]
        hit(t, (c[1] + t * rays[:, 1]) >= 0.0, 160.0)  # the plate's top
        t = -c[2] / rays[:, 2]
        y = c[1] + t * rays[:, 1]
        lit = np.clip((-shadow_mm - y) / penumbra_mm + 0.5, 0.0, 1.0)
        hit(t, np.isfinite(t), np.where(y < 0.0, 45.0 + (110.0 - 45.0) * lit, 110.0))  # the table
        t = -c[1] / rays[:, 1]
        z = c[2] + t * rays[:, 2]
        hit(t, (z >= 0.0) & (z <= THICKNESS_MM), 45.0)  # the plate's side face
    return cast.image(seed)


def test_a_plates_side_face_and_its_shadow_are_no_junction():
    # A plate's side face and its shadow on the table before it are one dark band. Its lower border
    # is a step on the table with the plate's top edge at one height above it (here about twice the
    # plate's thickness): a "wall" on a "junction". The border has the lamp's penumbra, 2 mm here:
    # its step is wider than the plate's cut edge, by less than the band test's 2.2 times.
    camera = _camera()
    plane = SeamPlane(camera, THICKNESS_MM * MM)
    shadow_mm = 8.0
    rgb = _cast_face_and_shadow(camera, shadow_mm, penumbra_mm=2.5)
    loose = pipeline.detect(rgb, method="robust", plane=plane, params={"junction_max_line_softness": 2.2})
    assert loose.found and loose.seams[0].info["kind"] == "junction"
    # That "junction" is the shadow's border: on the table (z = 0), shadow_mm before the plate,
    # within a pixel's footprint there.
    on_table = camera.pixel_to_plane(loose.seams[0].points_px, 0.0) / MM
    footprint_mm = camera.footprint_m(0.0) / MM
    assert np.median(np.abs(on_table[:, 1] + shadow_mm)) < footprint_mm
    softness = loose.seams[0].info["line_softness"]
    assert RobustParams().junction_max_line_softness < softness < RobustParams().max_sharpness_ratio
    detection = pipeline.detect(rgb, method="robust", plane=plane)
    assert not any(s.info.get("kind") == "junction" for s in detection.seams), [s.info for s in detection.seams]
    assert any("shadow below its side face" in r["reason"] for r in detection.diagnostics["rejected"])


def test_a_tees_junction_is_as_sharp_as_its_walls_top(tee):
    # The true junction is a corner of cut steel as its wall's top is: refused by neither test.
    camera, plane, rgb = tee
    seam = pipeline.detect(rgb, method="robust", plane=plane).seams[0]
    assert seam.info["kind"] == "junction"
    assert seam.info["line_softness"] <= RobustParams().junction_max_line_softness
    assert seam.info["sharpness_ratio"] <= RobustParams().max_sharpness_ratio


tees_behind_a_face = dev_scenes_fixture("p0030-s71000", "p0062-s71000")


def test_where_every_band_is_a_plates_face_the_junction_is_looked_for(tees_behind_a_face):
    # Two development tees whose only dark band is the plate's near side face, as wide as the
    # face hanging below its edge would be (ranked down, not refused: a narrow band's width is
    # mostly the blur's). The tee's junction is the seam, within the shop sweep's rule.
    from bogie_sim.learned.score import item_view, score_item

    out, records = tees_behind_a_face
    for record in records:
        rgb, camera, plane_z = item_view(out, record)
        bands = pipeline.detect(rgb, method="robust", plane=SeamPlane(camera, plane_z),
                                params={"junction_search": False})
        # The strongest band: reported, or refused for too little evidence (a face's ends are not
        # a gap's plates' ends either), and ranked as a face either way.
        refused = [r for r in bands.diagnostics["rejected"] if "too little evidence" in r.get("reason", "")]
        strongest = bands.seams[0].info if bands.seams else (refused[0] if refused else None)
        assert strongest is not None and strongest["face_likeness"] >= 0.5, record["id"]
        found = score_item(out, record, "robust")
        assert found["found"] and found["cte_max_mm"] <= 1.0 and found["coverage"] >= 0.95, (record["id"], found)
        seam = pipeline.detect(rgb, method="robust", plane=SeamPlane(camera, plane_z)).seams[0]
        assert seam.info["kind"] == "junction"


tee_past_its_wall = dev_scenes_fixture("p0054-s71000")


def test_a_junction_goes_no_farther_than_the_wall_standing_on_it(tee_past_its_wall):
    # A development tee whose junction, followed, turns at the plate's end up the wall's end
    # face, where no top edge is at the wall's height above it: cut there, the seam's worst
    # point comes back from several millimetres to about two of its pixels' footprints.
    from bogie_sim.learned.score import item_view, score_item

    out, (record,) = tee_past_its_wall
    rgb, camera, plane_z = item_view(out, record)
    footprint_mm = camera.footprint_m(plane_z) / MM
    run_on = score_item(out, record, "robust", {"junction_wall_trim": False})
    trimmed = score_item(out, record, "robust")
    assert run_on["found"] and run_on["cte_max_mm"] > 5 * footprint_mm, run_on
    assert trimmed["found"] and trimmed["cte_max_mm"] < 2.5 * footprint_mm, (trimmed, footprint_mm)
    # What is cut is the run-on end only: the seam still covers most of its length.
    assert trimmed["coverage"] > run_on["coverage"] - 0.05


def test_the_screens_drop_only_chains_that_could_not_become_a_junction(tees_behind_a_face, monkeypatch):
    # Two screens before a chain is refined: its step must hold along most of the least length, and
    # its wall must be found, on the screen's coarse positions of the step, along half the share
    # a junction needs. On two development tees the junctions found, and the reasons of the
    # chains refused later, are the same without them.
    import pipeline.methods.junction as junction
    from bogie_sim.learned.score import item_view

    out, records = tees_behind_a_face
    screen = junction._screened

    def unscreened(grey, chain, args, min_step, smoothing_px, min_len, **kw):
        return screen(grey, chain, args, min_step, smoothing_px, 0.0, **kw)

    dropped = 0
    for record in records:
        rgb, camera, plane_z = item_view(out, record)
        plane = SeamPlane(camera, plane_z)
        screened = pipeline.detect(rgb, method="robust", plane=plane)
        with monkeypatch.context() as m:
            m.setattr(junction, "_screened", unscreened)
            full = pipeline.detect(rgb, method="robust", plane=plane, params={"junction_wall_screen": 0.0})
        dropped += sum("on the screen" in r["reason"] for r in screened.diagnostics["rejected"])
        assert len(full.diagnostics["rejected"]) == len(screened.diagnostics["rejected"])
        assert screened.seams and screened.seams[0].info["kind"] == "junction"
        assert [s.points_px.tolist() for s in screened.seams] == [s.points_px.tolist() for s in full.seams]
        kept = [r["reason"] for r in screened.diagnostics["rejected"]
                if "no step along" not in r["reason"] and "on the screen" not in r["reason"]]
        assert kept == [r["reason"] for r in full.diagnostics["rejected"] if r["reason"] in kept]
    assert dropped  # the wall's screen drops chains here, none of them a junction
