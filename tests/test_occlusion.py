"""Ambient occlusion: the sky view factor against the analytic 2-D results, and in rendered images."""

import numpy as np
import pytest

from bogie_sim.world import occlusion
from bogie_sim.world import render as render_mod
from bogie_sim.world import scene as scene_mod
from bogie_sim.config import validate_dict

MM = 1e-3


def _slot_field(width, depth, length=0.2, cell=5e-5):
    """Two plates ``depth`` thick with a slot ``width`` wide along x between them (y in [0, width])."""
    half = 0.04
    extent = (-length / 2, -half, length / 2, half + width)
    cols = int(round(length / cell)) + 1
    rows = int(round((2 * half + width) / cell)) + 1
    y = extent[1] + np.arange(rows) * cell
    heights = np.zeros((rows, cols), np.float32)
    heights[y < 0] = depth
    heights[y > width] = depth
    return occlusion.HeightField(heights, extent[:2], cell)


@pytest.mark.parametrize("width_mm, depth_mm", [(1.5, 10.0), (3.0, 6.0)])
def test_slot_floor_matches_the_2d_view_factor(width_mm, depth_mm):
    w, d = width_mm * MM, depth_mm * MM
    field = _slot_field(w, d)
    # Across the floor, away from the cell nearest each wall.
    y = np.linspace(0.15, 0.85, 8) * w
    points = np.column_stack([np.zeros_like(y), y, np.zeros_like(y)])
    got = occlusion.sky_view_factor(points, field, azimuths=16, base_azimuth=np.zeros(len(y)))
    expected = occlusion.slot_floor_view_factor(y, w, d)
    # The 200 mm slot is not infinitely long (its open ends add a little
    # sky) and the field is rasterised at 0.05 mm: 6 % covers both.
    np.testing.assert_allclose(got, expected, rtol=0.06)


def test_slot_wall_matches_the_2d_view_factor():
    w, d = 2.0 * MM, 10.0 * MM
    field = _slot_field(w, d)
    s = np.array([1.0, 2.0, 4.0, 8.0]) * MM  # depth below the top
    # The wall of the lower plate (y < 0) faces +y, into the slot.
    points = np.column_stack([np.zeros_like(s), np.full_like(s, 0.5 * field.cell), d - s])
    normals = np.tile([0.0, 1.0], (len(s), 1))
    got = occlusion.sky_view_factor(points, field, azimuths=32, wall_normals=normals,
                                    base_azimuth=np.zeros(len(s)))
    expected = occlusion.slot_wall_view_factor(s, w)
    np.testing.assert_allclose(got, expected, rtol=0.1, atol=0.01)


def test_open_ground_and_open_wall():
    field = _slot_field(2 * MM, 10 * MM)
    far = np.array([[0.0, 0.0399, 0.01]])  # on the plate top, nothing taller: the whole sky
    assert occlusion.sky_view_factor(far, field)[0] == pytest.approx(1.0, abs=1e-6)


def test_foot_of_a_standing_wall():
    """A point on the floor at distance x from a wall of height H: F = (1 + x / sqrt(x^2 + H^2)) / 2."""
    height = 60 * MM
    cell = 2e-4
    rows, cols = 1001, 1001
    heights = np.zeros((rows, cols), np.float32)
    heights[:, 600:] = height  # wall face at x = 600 cells
    field = occlusion.HeightField(heights, (0.0, 0.0), cell)
    x = np.array([5.0, 20.0, 60.0]) * MM
    points = np.column_stack([(600 - 0.5) * cell - x, np.full_like(x, 500 * cell), np.zeros_like(x)])
    got = occlusion.sky_view_factor(points, field, azimuths=32, reach_m=1.0)
    expected = 0.5 * (1 + x / np.sqrt(x**2 + height**2))
    # The wall is 200 mm long, not infinite: its ends let in more sky far from it.
    np.testing.assert_allclose(got, expected, rtol=0.08)


def _diffuse_slot(width_mm, thickness_mm, ambient_occlusion=True):
    plain = {"grain": {"strength": 0.0}, "mill_scale": {"coverage": 0.0}, "rust": {"coverage": 0.0},
             "scratches": {"count": 0}, "grime": {"coverage": 0.0}, "contrast": 0.0}
    return validate_dict({
        "camera": {"width": 320, "height": 240, "fovy_deg": 6.0},
        "lighting": {"preset": "diffuse"},
        "render": {"ambient_occlusion": ambient_occlusion},
        "surface": plain,
        "workpiece": {"thickness_mm": thickness_mm, "gap": {"mode": "constant", "min_mm": width_mm,
                                                            "max_mm": width_mm}},
    })


@pytest.mark.parametrize("width_mm, thickness_mm", [(1.5, 6.0), (1.5, 12.0), (3.0, 6.0), (3.0, 12.0)])
def test_rendered_gap_brightness_follows_the_view_factor(width_mm, thickness_mm):
    """Under diffuse light the gap's floor is lit through its opening only (the issue's 25 % bound)."""
    with scene_mod.build(_diffuse_slot(width_mm, thickness_mm)) as scene:
        frame = render_mod.capture(scene)
    grey = frame.rgb.astype(float).mean(axis=2)
    inside = frame.gap_coverage > 0.999
    plate = np.isin(frame.labels, (scene_mod.LABELS["core"], scene_mod.LABELS["platband"]))
    assert inside.sum() > 50
    ratio = grey[inside].mean() / grey[plate].mean()
    x = np.linspace(0.0, width_mm, 202)[1:-1]
    predicted = occlusion.slot_floor_view_factor(x, width_mm, thickness_mm).mean()
    assert ratio == pytest.approx(predicted, rel=0.25)


def test_without_occlusion_the_gap_is_as_bright_as_open_plate():
    """The classic renderer's own behaviour, which the occlusion term corrects."""
    with scene_mod.build(_diffuse_slot(1.5, 10.0, ambient_occlusion=False)) as scene:
        frame = render_mod.capture(scene)
    grey = frame.rgb.astype(float).mean(axis=2)
    inside = frame.gap_coverage > 0.999
    plate = np.isin(frame.labels, (scene_mod.LABELS["core"], scene_mod.LABELS["platband"]))
    assert grey[inside].mean() / grey[plate].mean() > 0.8


def test_tee_root_corner_is_darkened():
    """Beside a standing platband the core's top sees less sky than far from it."""
    config = validate_dict({"camera": {"width": 320, "height": 240}, "lighting": {"preset": "diffuse"},
                            "workpiece": {"joint": "tee", "gap": {"mode": "constant", "min_mm": 1.0,
                                                                 "max_mm": 1.0}}})
    with scene_mod.build(config) as scene:
        field = scene.height_field()
        truth = scene.truth
        mid = len(truth.core_edge_m) // 2
        edge = truth.core_edge_m[mid]
        # The core lies on the +normal side of its cut edge, away from the platband.
        along = truth.core_edge_m[mid + 1, :2] - truth.core_edge_m[mid - 1, :2]
        normal = np.array([-along[1], along[0]]) / np.linalg.norm(along)
        towards_core = normal if field.sample((edge[:2] + 5 * MM * normal)[None])[0] > 0 else -normal
        distances = np.array([2.0, 20.0]) * MM
        points = np.column_stack([edge[:2] + distances[:, None] * towards_core, np.full(2, edge[2])])
        factor = occlusion.sky_view_factor(points, field, reach_m=0.25)
    height = scene.config.workpiece.platband_height_mm - scene.config.workpiece.thickness_mm
    x = distances / MM + 1.0  # from the platband's face, across the 1 mm root gap
    expected = 0.5 * (1 + x / np.sqrt(x**2 + height**2))
    np.testing.assert_allclose(factor, expected, rtol=0.1)


def _whole_grid_height_field(plates, extent_m, cell):
    """The rasterisation on the whole grid, face level by face level (what the boxed one must equal)."""
    import cv2

    xmin, ymin, xmax, ymax = extent_m
    heights = np.zeros((int(np.ceil((ymax - ymin) / cell)) + 1, int(np.ceil((xmax - xmin) / cell)) + 1), np.float32)
    for plate in plates:
        tri = np.asarray(plate.vertices_m, dtype=float)[np.asarray(plate.faces, dtype=np.int64)]
        normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        up = normal[:, 2] > 0.2 * np.linalg.norm(normal, axis=1)
        levels = np.round(tri[up, :, 2].mean(axis=1), 6)
        for level in np.unique(levels):
            pixels = np.rint(((tri[up][levels == level][:, :, :2] - (xmin, ymin)) / cell) * 16).astype(np.int32)
            layer = np.zeros_like(heights)
            cv2.fillPoly(layer, list(pixels), float(level), lineType=cv2.LINE_8, shift=4)
            np.maximum(heights, cv2.morphologyEx(layer, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8)), out=heights)
    return heights


@pytest.mark.parametrize("joint", ["butt", "tee"])
def test_height_field_drawn_in_boxes_is_the_whole_grids(joint):
    # Each face level is drawn and closed in its own box (speed): the same cells, and the same
    # distinct levels as sorting the grid, including for an extent that cuts the plates.
    config = validate_dict({"camera": {"width": 160, "height": 120}, "workpiece": {"joint": joint}})
    with scene_mod.build(config) as scene:
        plates = scene.workpiece.plates
    corners = np.concatenate([np.asarray(p.vertices_m)[:, :2] for p in plates])
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    for extent in [(lo[0] - 0.01, lo[1] - 0.01, hi[0] + 0.01, hi[1] + 0.01),
                   (0.5 * (lo[0] + hi[0]), lo[1] + 0.003, hi[0] - 0.02, hi[1] + 0.005)]:
        field = occlusion.height_field(plates, extent, 4e-4)
        np.testing.assert_array_equal(field.heights, _whole_grid_height_field(plates, extent, 4e-4))
        np.testing.assert_array_equal(field.distinct_levels(), np.unique(field.heights))
