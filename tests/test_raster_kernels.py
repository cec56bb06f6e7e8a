"""The C kernels of bogie_sim/world/_raster.c against the numba kernels they replace, bit for bit.

The references are the numba originals, verbatim (tests/raster_reference.py). The C
code does the same float32/float64 operations in the same order, calls the same libm
functions and is built without fast-math or fused multiply-adds, so every factor is
asserted equal, not close: the renderer's image bytes do not change with the port.
The fields hold several plate heights, slots, walls and the grid's edge; the points
lie on floors, tops and walls, in the open and next to taller cells.
"""

from __future__ import annotations

import numpy as np
import pytest

import raster_reference as ref
from bogie_sim.world import occlusion, raster
from bogie_sim.world._raster import view_factors as c_view_factors


def _plates_field(seed: int, cell: float = 2e-4) -> occlusion.HeightField:
    """Plates of three heights with slots and steps between them, on a 60 mm x 40 mm table."""
    rng = np.random.default_rng(seed)
    rows, cols = 200, 300
    heights = np.zeros((rows, cols), np.float32)
    for height in (0.006, 0.010, 0.014):
        for _ in range(3):
            r0, c0 = rng.integers(0, rows - 40), rng.integers(0, cols - 60)
            heights[r0:r0 + rng.integers(10, 40), c0:c0 + rng.integers(20, 60)] = height
    heights[:, 140:147] = 0.0  # a 1.4 mm slot across everything
    return occlusion.HeightField(heights, (-0.03, -0.02), cell)


def _surface_points(field: occlusion.HeightField, count: int, seed: int) -> np.ndarray:
    """Points on the field's surface (floors and tops), some on walls halfway up, some off the grid."""
    rng = np.random.default_rng(seed)
    rows, cols = field.heights.shape
    xy = np.column_stack([field.origin[0] + rng.uniform(-5, cols + 5, count) * field.cell,
                          field.origin[1] + rng.uniform(-5, rows + 5, count) * field.cell])
    z = field.sample(xy).astype(np.float64)
    walls = rng.random(count) < 0.3
    z[walls] *= rng.random(walls.sum())
    return np.column_stack([xy, z])


@pytest.mark.parametrize("seed, azimuths", [(0, 16), (1, 7)])
def test_view_factors_equal_the_numba_kernel(seed, azimuths):
    field = _plates_field(seed)
    points = _surface_points(field, 3000, seed + 10)
    rng = np.random.default_rng(seed + 20)
    wall = rng.random(len(points)) < 0.4
    normal = rng.uniform(-np.pi, np.pi, len(points))
    base = rng.uniform(-np.pi, np.pi, len(points))
    start = np.where(rng.random(len(points)) < 0.5, 0.0, rng.uniform(0.0, 0.01, len(points)))
    start[:5] = np.inf  # clear of everything: no march at all
    reach = occlusion.REACH_HEIGHTS * float(field.heights.max())
    levels, distances = field.level_distances()
    expected = ref._view_factors(points, wall, normal, base, start, field.heights, levels, distances,
                                 field.origin[0], field.origin[1], field.cell, azimuths, reach)
    got = raster.view_factors(points, wall, normal, base, start, field, azimuths, reach, occlusion.MIN_STEP_RELATIVE)
    assert got.dtype == np.float32 and 0.0 < got.min() and got.max() <= 1.0
    np.testing.assert_array_equal(got, expected)
    # What sky_view_factor, the renderer's caller, returns is the same.
    normals = np.where(wall[:, None], np.column_stack([np.cos(normal), np.sin(normal)]), 0.0)
    through = occlusion.sky_view_factor(points, field, azimuths, reach, normals, start + field.cell, base)
    np.testing.assert_array_equal(through, ref._view_factors(points, wall, np.arctan2(normals[:, 1], normals[:, 0]), base,
                                                             start, field.heights, levels, distances, field.origin[0],
                                                             field.origin[1], field.cell, azimuths, reach))


@pytest.mark.parametrize("seed", [0, 1])
def test_visibility_equals_the_numba_kernel(seed):
    field = _plates_field(seed)
    points = _surface_points(field, 3000, seed + 30)
    rng = np.random.default_rng(seed + 40)
    direction = rng.normal(size=(len(points), 3))
    direction[:, 2] = np.abs(direction[:, 2]) + rng.choice([0.02, 0.5, 3.0], len(points))  # low, raking, high lamps
    direction[:10] = (0.0, 0.0, 1.0)  # straight above: never shaded
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    distance = rng.uniform(0.05, 2.0, len(points))
    distance[rng.random(len(points)) < 0.2] = np.inf  # directional lamps
    angular = np.where(rng.random(len(points)) < 0.3, 0.0, rng.uniform(1e-3, 0.3, len(points)))
    levels, distances = field.level_distances()
    expected = ref._visibility(points, direction, distance, angular, field.heights, levels, distances,
                               field.origin[0], field.origin[1], field.cell)
    got = raster.visibility(points, direction, distance, angular, field)
    assert 0.0 < got.mean() < 1.0 and (got == 0.0).any() and ((got > 0.0) & (got < 1.0)).any()
    np.testing.assert_array_equal(got, expected)


def test_a_frame_split_across_threads_gives_the_same_factors(monkeypatch):
    field = _plates_field(2)
    points = _surface_points(field, 20000, 3)
    args = (np.zeros(len(points), bool), np.zeros(len(points)), np.zeros(len(points)), np.zeros(len(points)), field,
            8, 0.05, occlusion.MIN_STEP_RELATIVE)
    monkeypatch.setattr(raster, "threads", 1)
    alone = raster.view_factors(points, *args)
    monkeypatch.setattr(raster, "threads", 3)
    split = raster.view_factors(points, *args)
    np.testing.assert_array_equal(alone, split)


def test_the_kernels_name_a_wrong_argument():
    field = _plates_field(0)
    levels, distances = field.level_distances()
    points = np.zeros((4, 3))
    flags, zeros = np.zeros(4, bool), np.zeros(4)
    common = (field.heights, levels, distances, 0.0, 0.0, field.cell, 8, 0.05, 0.05)
    with pytest.raises(TypeError, match="points must be a C-contiguous"):
        c_view_factors(points.astype(np.float32), flags, zeros, zeros, zeros, *common, np.empty(4, np.float32))
    with pytest.raises(ValueError, match="out must be 1-D with 4 rows"):
        c_view_factors(points, flags, zeros, zeros, zeros, *common, np.empty(3, np.float32))
    with pytest.raises(ValueError, match="cell must be > 0"):
        c_view_factors(points, flags, zeros, zeros, zeros, field.heights, levels, distances, 0.0, 0.0, 0.0, 8, 0.05,
                       0.05, np.empty(4, np.float32))
