"""The NumPy shader that bogie_sim/world/_raster.c's ``shade`` replaces: the reference of tests/test_shading_kernel.py.

``shade`` is bogie_sim/world/shading.py's as it was before the port (commit d5718d5),
verbatim: the C kernel is checked against the very code it replaces. Not bit for bit: NumPy
takes ``pow`` and ``arctan2`` from SIMD libraries where the CPU has them (AVX-512: SVML,
within an ulp or so of libm, other bits on other CPUs) and the cone's dot product from BLAS,
while the C kernel calls libm and sums in one fixed order (the same bits on every machine).
"""

import numpy as np

from bogie_sim.world.shading import Lamp, shadow_visibility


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
) -> np.ndarray:
    """The NumPy shader that :func:`bogie_sim.world.shading.shade` replaced (its parameters, less ``out``).

    Returns the linear RGB of each point, shape (N, 3), float32, not clipped.
    """
    diffuse = np.asarray(ambient, dtype=np.float32)[None, :] * sky[:, None].astype(np.float32)
    highlight = np.zeros_like(albedo, dtype=np.float32)
    view = camera_pos[None, :] - points
    view /= np.maximum(np.linalg.norm(view, axis=1, keepdims=True), 1e-12)
    exponent = 128.0 * np.asarray(shininess, dtype=float)
    for lamp in lamps:
        if lamp.directional:
            to_lamp = np.tile(-lamp.direction, (len(points), 1))
            strength = np.ones(len(points))
        else:
            offset = lamp.pos - points
            distance = np.linalg.norm(offset, axis=1)
            to_lamp = offset / np.maximum(distance, 1e-12)[:, None]
            c0, c1, c2 = lamp.attenuation
            strength = 1.0 / np.maximum(c0 + c1 * distance + c2 * distance**2, 1e-12)
            cos_cone = -(to_lamp @ lamp.direction)
            inside = cos_cone >= np.cos(np.deg2rad(lamp.cutoff_deg))
            strength *= np.where(inside, np.clip(cos_cone, 0.0, 1.0) ** lamp.exponent, 0.0)
        facing = np.einsum("ij,ij->i", normals, to_lamp)
        lit = (facing > 0) & (strength > 0)
        if lamp.castshadow and lit.any():
            visible = np.zeros(len(points), np.float32)
            visible[lit] = shadow_visibility(points[lit], lamp, field)
            strength = strength * visible
        weight = np.where(lit, facing * strength, 0.0).astype(np.float32)
        diffuse += weight[:, None] * lamp.diffuse[None, :]
        if np.any(lamp.specular > 0):
            reflected = 2.0 * facing[:, None] * normals - to_lamp
            cosine = np.clip(np.einsum("ij,ij->i", reflected, view), 0.0, 1.0)
            spot = np.where(lit, strength * specular * cosine ** np.maximum(exponent, 1.0), 0.0)
            highlight += spot.astype(np.float32)[:, None] * lamp.specular[None, :]
    return albedo * diffuse + highlight
