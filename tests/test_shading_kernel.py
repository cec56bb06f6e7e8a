"""The C shader of bogie_sim/world/_raster.c (``shading.shade``) against the NumPy shader it replaces.

The reference is the NumPy original, verbatim (tests/shading_reference.py). The C code
does its float32/float64 operations in the same order, but calls libm's ``pow`` and
``atan2`` and sums the cone's dot product in a fixed order, where NumPy may take SIMD
libraries and BLAS: the two agree to float32 rounding (a few ulps, measured 0 on the
paper's scenes), asserted as 4 ulps of the largest channel of each point. The lamps cover
every branch: spot lamps inside and outside their cone, inverse-square fall-off, a
directional lamp, point and disc lamps with and without shadows, with and without a
highlight; the points lie on floors, tops and walls of plates with a slot.
"""

from __future__ import annotations

import numpy as np
import pytest

import shading_reference as ref
from bogie_sim.world import occlusion, raster
from bogie_sim.world.shading import Lamp, shade


def _plates_field(seed: int, cell: float = 2e-4) -> occlusion.HeightField:
    """Plates of two heights with a slot across them, on a 60 mm x 40 mm table."""
    rng = np.random.default_rng(seed)
    rows, cols = 200, 300
    heights = np.zeros((rows, cols), np.float32)
    for height in (0.006, 0.010):
        for _ in range(3):
            r0, c0 = rng.integers(0, rows - 40), rng.integers(0, cols - 60)
            heights[r0:r0 + rng.integers(10, 40), c0:c0 + rng.integers(20, 60)] = height
    heights[:, 140:147] = 0.0
    return occlusion.HeightField(heights, (-0.03, -0.02), cell)


def _scene(field: occlusion.HeightField, count: int, seed: int):
    """Points on the field (some on walls, facing sideways), their normals, albedo, sky and materials."""
    rng = np.random.default_rng(seed)
    rows, cols = field.heights.shape
    xy = np.column_stack([field.origin[0] + rng.uniform(0, cols, count) * field.cell,
                          field.origin[1] + rng.uniform(0, rows, count) * field.cell])
    points = np.column_stack([xy, field.sample(xy).astype(np.float64)])
    normals = np.tile([0.0, 0.0, 1.0], (count, 1))
    walls = rng.random(count) < 0.2
    azimuth = rng.uniform(-np.pi, np.pi, walls.sum())
    normals[walls] = np.column_stack([np.cos(azimuth), np.sin(azimuth), np.zeros(walls.sum())])
    points[walls, 2] *= rng.random(walls.sum())
    albedo = rng.uniform(0.2, 0.9, (count, 3)).astype(np.float32)
    sky = rng.uniform(0.3, 1.0, count).astype(np.float32)
    specular = np.where(rng.random(count) < 0.5, 0.5, rng.uniform(0.0, 1.0, count)).astype(np.float32)
    shininess = rng.uniform(0.0, 1.0, count).astype(np.float32)
    return albedo, points, normals, sky, specular, shininess


def _lamps() -> list[Lamp]:
    near = (0.0, 0.0, 1.0 / 0.3**2)  # inverse square, exactly 1 at 300 mm
    return [
        Lamp((0.05, -0.02, 0.3), (-0.1, 0.05, -1.0), False, (0.8, 0.7, 0.6), (0.3, 0.3, 0.3), near, 25.0, 2.0, True,
             radius_m=0.02),  # a hand lamp: its cone's edge crosses the field
        Lamp((0.4, 0.1, 0.15), (-0.9, -0.2, -0.35), True, (0.5, 0.5, 0.55), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), 180.0,
             0.0, True, radius_m=0.05),  # a low directional lamp: long shadows, no highlight
        Lamp((-0.02, 0.01, 0.8), (0.0, 0.0, -1.0), False, (0.3, 0.3, 0.3), (0.6, 0.6, 0.6), (1.0, 0.0, 0.0), 60.0,
             1.0, False),  # overhead, no shadows
        Lamp((0.0, 0.2, 0.05), (0.0, -1.0, -0.2), False, (0.4, 0.2, 0.1), (0.2, 0.2, 0.2), (1.0, 0.5, 0.0), 90.0,
             0.0, True),  # a point lamp at grazing height
    ]


@pytest.mark.parametrize("seed", [0, 1])
def test_shade_agrees_with_the_numpy_shader(seed):
    field = _plates_field(seed)
    albedo, points, normals, sky, specular, shininess = _scene(field, 4000, seed + 10)
    ambient = np.array([0.2, 0.21, 0.22], np.float32)
    camera = np.array([0.01, -0.4, 0.6])
    lamps = _lamps()
    expected = ref.shade(albedo, points, normals, sky, ambient, lamps, camera, specular, shininess, field)
    got = shade(albedo, points, normals, sky, ambient, lamps, camera, specular, shininess, field)
    assert got.dtype == np.float32 and got.shape == albedo.shape
    # Every branch is taken: shadowed, lit, highlights, the cone's outside.
    lit = got / albedo - ambient * sky[:, None]
    assert (lit.max(axis=1) < 1e-6).any() and (lit.min(axis=1) > 0.1).any() and (got > albedo).any()
    scale = np.broadcast_to(np.abs(expected).max(axis=1, keepdims=True), expected.shape)
    np.testing.assert_array_less(np.abs(got - expected), 4 * np.spacing(scale) + 1e-30)
    # In place over the albedo (as the renderer calls it), and split across threads: the same values.
    inplace = albedo.copy()
    shade(inplace, points, normals, sky, ambient, lamps, camera, specular, shininess, field, out=inplace)
    np.testing.assert_array_equal(inplace, got)


def test_shade_splits_across_threads_to_the_same_bits(monkeypatch):
    field = _plates_field(2)
    args = _scene(field, 20000, 3)
    ambient, camera = np.array([0.1, 0.1, 0.1], np.float32), np.array([0.0, -0.3, 0.5])
    monkeypatch.setattr(raster, "threads", 1)
    alone = shade(*args[:4], ambient, _lamps(), camera, *args[4:], field)
    monkeypatch.setattr(raster, "threads", 3)
    split = shade(*args[:4], ambient, _lamps(), camera, *args[4:], field)
    np.testing.assert_array_equal(alone, split)


def test_shade_names_a_wrong_argument():
    from bogie_sim.world._raster import shade as c_shade

    field = _plates_field(0)
    levels, distances = field.level_distances()
    albedo, points, normals, sky, specular, shininess = _scene(field, 4, 0)
    ambient, camera = np.zeros(3, np.float32), np.zeros(3)
    rest = (field.heights, levels, distances, 0.0, 0.0, field.cell)
    with pytest.raises(TypeError, match="points must be a C-contiguous"):
        c_shade(albedo, points.astype(np.float32), normals, sky, specular, shininess, ambient, camera,
                np.zeros((0, 21)), *rest, np.empty_like(albedo))
    with pytest.raises(ValueError, match="lamps must be 2-D"):
        c_shade(albedo, points, normals, sky, specular, shininess, ambient, camera, np.zeros((1, 20)), *rest,
                np.empty_like(albedo))


def _numpy_frame(albedo_img, mask, points, normals, sky, geoms, geom_specular, geom_shininess, ambient, lamps,
                 camera, field, rgb):
    """render._deferred's NumPy around the shader, as it was before ``shade_frame``: gather, shade, 8 bits, scatter."""
    colour = albedo_img[mask].astype(np.float32) / 255.0
    shade(colour, points, normals, sky, ambient, lamps, camera, geom_specular[geoms], geom_shininess[geoms], field,
          out=colour)
    np.multiply(colour, np.float32(255.0), out=colour)
    np.rint(colour, out=colour)
    np.clip(colour, 0, 255, out=colour)
    rgb[mask] = colour.astype(np.uint8)
    return rgb


@pytest.mark.parametrize("threads", [1, 3])
def test_shade_frame_writes_the_bytes_of_the_numpy_around_shade(monkeypatch, threads):
    """The frame kernel (albedo from the 8-bit pass, materials by geom, walls' normals, 8 bits out) against
    the NumPy it replaces around ``shade``: the same bytes, clipped highlights and untouched pixels included."""
    from bogie_sim.world.shading import lamp_table

    field = _plates_field(4)
    rng = np.random.default_rng(7)
    height, width = 120, 160
    mask = rng.random((height, width)) < 0.8
    _, points, normals, sky, _, _ = _scene(field, int(mask.sum()), 8)
    albedo_img = rng.integers(0, 256, (height, width, 3), dtype=np.uint8)
    geom_specular = rng.uniform(0.0, 1.0, 5).astype(np.float32)
    geom_shininess = rng.uniform(0.0, 1.0, 5).astype(np.float32)
    geoms = rng.integers(0, 5, len(points))
    walls = np.flatnonzero(normals[:, 2] == 0.0)
    ambient, camera = np.array([0.3, 0.3, 0.35], np.float32), np.array([0.01, -0.4, 0.6])
    background = rng.integers(0, 256, (height, width, 3), dtype=np.uint8)  # MuJoCo's own pixels, kept
    expected = _numpy_frame(albedo_img, mask, points, normals, sky, geoms, geom_specular, geom_shininess, ambient,
                            _lamps(), camera, field, background.copy())
    monkeypatch.setattr(raster, "threads", threads)
    monkeypatch.setattr(raster, "_MIN_POINTS_PER_THREAD", 1000)
    got = raster.shade_frame(albedo_img, np.flatnonzero(mask), points, walls, normals[walls], sky, geoms,
                             geom_specular, geom_shininess, ambient, lamp_table(_lamps()), camera, field,
                             out=background.copy())
    assert len(walls) and (expected[mask] == 255).any() and (expected[mask] < 255).any()  # clipped and not
    np.testing.assert_array_equal(got, expected)
    np.testing.assert_array_equal(got[~mask], background[~mask])
