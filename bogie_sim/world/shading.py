"""Per-pixel lighting of the workpiece and table: the ``deferred`` render backend.

MuJoCo's classic renderer lights per vertex (Gouraud): across the two
triangles of the table or the long triangles of a plate's top, a lamp's
light is interpolated linearly between corners metres apart, so a hand lamp
300 mm away draws a straight ramp instead of its ``1 / r^2`` pool, and the
shadow map (0.4 mm texels) lets light into a 1 mm gap. This backend keeps
MuJoCo as the authority on the scene (its geometry, textures, materials and
lamps, wherever the lamps are mounted) and does the lighting itself, per
pixel, where the testbed knows the geometry exactly (the height field of
:mod:`bogie_sim.world.occlusion`):

``I = albedo * (ambient * F_sky + sum_i E_i V_i max(0, n . l_i)) + sum_i S_i``

- ``albedo``: MuJoCo's render with every lamp off and a unit ambient term
  (texture times material colour);
- ``F_sky``: the sky view factor (:func:`bogie_sim.world.occlusion.occlusion_image`);
- ``E_i``: lamp ``i``'s diffuse colour times its attenuation
  ``1 / (c0 + c1 d + c2 d^2)`` (inverse square for near lamps) and its spot
  cone ``cos(g)^exponent`` inside ``cutoff`` (OpenGL's, which MuJoCo uses);
- ``V_i``: the fraction of lamp ``i``'s disc seen from the point (1 lit, 0
  in umbra, between in the penumbra of a lamp of finite size), found by
  marching the height field towards the lamp (to a field cell);
- ``S_i``: Phong highlight ``specular_light * specular_material *
  max(0, r . v)^(128 shininess)``, MuJoCo's material convention.

Pixels that are not table or plate (the robot, the background) keep
MuJoCo's own lit render.
"""

from __future__ import annotations

import mujoco
import numpy as np

__all__ = ["Lamp", "scene_lamps", "lamp_table", "shade", "shadow_visibility"]


class Lamp:
    """One MuJoCo light in world coordinates (metres), as the shader needs it."""

    def __init__(self, pos, direction, directional, diffuse, specular, attenuation, cutoff_deg, exponent,
                 castshadow, radius_m=0.0):
        self.pos = np.asarray(pos, dtype=float)
        self.direction = np.asarray(direction, dtype=float) / max(np.linalg.norm(direction), 1e-12)
        self.directional = bool(directional)
        self.diffuse = np.asarray(diffuse, dtype=np.float32)
        self.specular = np.asarray(specular, dtype=np.float32)
        self.attenuation = np.asarray(attenuation, dtype=float)
        self.cutoff_deg = float(cutoff_deg)
        self.exponent = float(exponent)
        self.castshadow = bool(castshadow)
        self.radius_m = float(radius_m)


def scene_lamps(model: mujoco.MjModel, data: mujoco.MjData) -> list[Lamp]:
    """The model's active lights where ``data`` has put them (``mj_forward`` done)."""
    lamps = []
    for i in range(model.nlight):
        if not model.light_active[i]:
            continue
        lamps.append(Lamp(
            data.light_xpos[i], data.light_xdir[i],
            int(model.light_type[i]) == int(mujoco.mjtLightType.mjLIGHT_DIRECTIONAL),
            model.light_diffuse[i], model.light_specular[i], model.light_attenuation[i],
            model.light_cutoff[i], model.light_exponent[i], model.light_castshadow[i],
            # The lamp's size: MuJoCo's bulb radius (the scene builder sets it from the lamp's radius_mm).
            model.light_bulbradius[i],
        ))
    return lamps


def shadow_visibility(points: np.ndarray, lamp: Lamp, field) -> np.ndarray:
    """How much of the lamp each point (N, 3, metres) sees over the height field: float32 in [0, 1].

    A lamp of ``radius_m`` 0 is a point (0 or 1); a real lamp's disc leaves a
    penumbra, as wide as the disc seen from the shadow's edge times the
    distance to what casts it.

    The march (C, :func:`bogie_sim.world.raster.visibility`) goes along the
    lamp's azimuth and keeps the highest occluder elevation seen from the
    point; the disc is lit above that horizon (the circular segment above a
    straight line): exact for an edge across the lamp's azimuth, which is what
    casts a plate's shadow. Only a cell above the disc's lowest ray can rise
    into it, and none lies nearer (horizontally) than the distance to the next
    height level above that ray: the march skips that far, as the sky-view
    horizon search does.
    """
    points = np.ascontiguousarray(points, dtype=np.float64)
    if lamp.directional:
        to_lamp = np.tile(-lamp.direction, (len(points), 1))
        # A directional lamp stands for a far one (the sun through a door, a raking flood): its disc is seen as
        # wide as its radius at the distance of its position from what it lights.
        reach = np.linalg.norm(lamp.pos - points, axis=1)
        distance = np.full(len(points), np.inf)
    else:
        offset = lamp.pos - points
        distance = np.linalg.norm(offset, axis=1)
        reach = distance
        to_lamp = offset / np.maximum(distance, 1e-12)[:, None]
    angular = np.arctan2(lamp.radius_m, np.maximum(reach, 1e-9)) if lamp.radius_m > 0 else np.zeros(len(points))
    from bogie_sim.world import raster

    return raster.visibility(points, to_lamp, distance, angular, field)


def lamp_table(lamps: list[Lamp]) -> np.ndarray:
    """The lamps as the C shader reads them: one float64 row each (the columns of ``_raster.c``'s ``L_*``)."""
    table = np.zeros((len(lamps), 21))
    for row, lamp in zip(table, lamps):
        row[0:3], row[3:6], row[6] = lamp.pos, lamp.direction, float(lamp.directional)
        row[7:10], row[10:13], row[13:16] = lamp.diffuse, lamp.specular, lamp.attenuation
        # The cone's edge as NumPy computes it, so that a point on it is inside or out as before.
        row[16] = np.cos(np.deg2rad(lamp.cutoff_deg))
        row[17], row[18], row[19] = lamp.exponent, float(lamp.castshadow), lamp.radius_m
        row[20] = float(np.any(lamp.specular > 0))
    return table


def shade(
    albedo: np.ndarray,
    points: np.ndarray,
    normals: np.ndarray,
    sky: np.ndarray,
    ambient: np.ndarray,
    lamps: list[Lamp],
    camera_pos: np.ndarray,
    specular: np.ndarray,
    shininess: np.ndarray,
    field,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Linear RGB of each point lit by the ambient sky and the lamps (module docstring).

    Each point is lit alone, in C (:func:`bogie_sim.world.raster.shade`):
    per point and lamp the fall-off, cone, facing, the disc's visibility
    over the height field (:func:`shadow_visibility`'s march) and the
    highlight, with no per-lamp (N, 3) temporaries; the NumPy original is
    tests/shading_reference.py, and the two agree to float32 rounding.

    Parameters
    ----------
    albedo : ndarray, shape (N, 3), float32 in [0, 1]
    points : ndarray, shape (N, 3)
        World points, metres.
    normals : ndarray, shape (N, 3)
        Unit surface normals.
    sky : ndarray, shape (N,)
        Sky view factors.
    ambient : ndarray, shape (3,)
        The ambient (sky) colour.
    lamps : list of Lamp
    camera_pos : ndarray, shape (3,)
    specular, shininess : ndarray, shape (N,)
        The material's (MuJoCo convention, in [0, 1]).
    field : HeightField
        For shadows.
    out : ndarray, shape (N, 3), float32, optional
        Where to write the result; may be ``albedo`` itself.

    Returns
    -------
    ndarray, shape (N, 3), float32
        Not clipped.
    """
    from bogie_sim.world import raster

    return raster.shade(albedo, points, normals, sky, np.asarray(ambient, dtype=np.float32), lamp_table(lamps),
                        np.asarray(camera_pos, dtype=np.float64), specular, shininess, field, out=out)
