"""Soft shadows: a lamp of finite size leaves a penumbra behind a plate's edge, as geometry says."""

import numpy as np
import pytest

from bogie_sim.world import occlusion
from bogie_sim.world.shading import Lamp, shadow_visibility

MM = 1e-3


def _step_field(height, cell=1e-4, half=0.05):
    """A plate ``height`` thick covering x < 0 (all y), table at z = 0 for x >= 0."""
    n = int(round(2 * half / cell)) + 1
    x = -half + np.arange(n) * cell
    heights = np.where(x[None, :] < 0.0, height, 0.0) * np.ones((n, 1))
    return occlusion.HeightField(heights.astype(np.float32), (-half, -half), cell)


def _disc_fraction_by_sampling(lamp_pos, radius, points, height, samples=20000, seed=0):
    """Independent reference: the share of points on the lamp's disc (facing the point) whose ray clears the step."""
    rng = np.random.default_rng(seed)
    r = radius * np.sqrt(rng.random(samples))
    phi = 2 * np.pi * rng.random(samples)
    out = []
    for p in points:
        axis = lamp_pos - p
        axis /= np.linalg.norm(axis)
        u = np.cross(axis, [0.0, 1.0, 0.0])
        u /= np.linalg.norm(u)
        v = np.cross(axis, u)
        disc = lamp_pos + (r * np.cos(phi))[:, None] * u + (r * np.sin(phi))[:, None] * v
        # The ray from p to each disc point crosses the plate's face x = 0 at height z(0).
        t = (0.0 - p[0]) / (disc[:, 0] - p[0])
        z_at_face = p[2] + t * (disc[:, 2] - p[2])
        out.append(np.mean(z_at_face > height))
    return np.array(out)


@pytest.mark.parametrize("radius_mm, distance_mm, elevation_deg", [(50.0, 300.0, 45.0), (150.0, 1400.0, 60.0)])
def test_penumbra_of_a_plate_edge_matches_the_lamp_disc(radius_mm, distance_mm, elevation_deg):
    height = 10 * MM
    field = _step_field(height)
    e = np.deg2rad(elevation_deg)
    lamp_pos = np.array([-np.cos(e), 0.0, np.sin(e)]) * distance_mm * MM
    lamp = Lamp(lamp_pos, -lamp_pos, False, (1, 1, 1), (0, 0, 0), (1, 0, 0), 90.0, 0.0, True, radius_m=radius_mm * MM)
    # Across the shadow on the table, from the plate's foot outwards.
    shadow_end = height / np.tan(e)
    s = np.linspace(0.05, 2.0, 200) * shadow_end
    points = np.column_stack([s, np.zeros_like(s), np.zeros_like(s)])
    got = shadow_visibility(points, lamp, field)
    expected = _disc_fraction_by_sampling(lamp_pos, radius_mm * MM, points, height)
    # The field's cell (0.1 mm) moves the edge by half a cell, the march's start sits half a cell above the
    # table; with 20000 disc samples the reference is good to ~0.01.
    cell_share = 0.5 * field.cell / (2 * radius_mm / distance_mm * shadow_end)
    np.testing.assert_allclose(got, expected, atol=0.02 + cell_share)
    # A real penumbra: the shadow's edge x = h / tan(elevation) swept over the disc's elevations
    # e +- r/d is 2 (r/d) h / sin^2 e wide; 5 % to 95 % of a disc's area lies between -0.80 and +0.80 of
    # its radius (circular segments), so that share of it. Sampled every 1 % of the shadow's length.
    partial = s[(got > 0.05) & (got < 0.95)]
    width = partial.max() - partial.min()
    predicted = 0.80 * 2 * radius_mm / distance_mm * height / np.sin(e) ** 2
    assert width == pytest.approx(predicted, rel=0.1, abs=2 * (s[1] - s[0]))


def test_a_point_lamp_casts_a_hard_shadow():
    height = 10 * MM
    field = _step_field(height)
    lamp_pos = np.array([-0.3, 0.0, 0.3])
    lamp = Lamp(lamp_pos, -lamp_pos, False, (1, 1, 1), (0, 0, 0), (1, 0, 0), 90.0, 0.0, True)
    s = np.linspace(1.0, 19.0, 361) * MM
    got = shadow_visibility(np.column_stack([s, 0 * s, 0 * s]), lamp, field)
    assert set(np.unique(got)) <= {0.0, 1.0}
    edge = s[np.argmax(got > 0.5)]
    # The ray from the shadow's end over the plate's edge to the lamp 300 mm out and 300 mm up:
    # s / h = (300 mm + s) / 300 mm.
    expected = height * 0.3 / (0.3 - height)
    assert edge == pytest.approx(expected, abs=field.cell + (s[1] - s[0]))
