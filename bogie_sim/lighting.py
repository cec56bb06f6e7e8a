"""Lighting presets: ambient level plus lamps, resolved from a :class:`LightingConfig`.

A welding shop is lit badly and unevenly, which is half of the paper's
low-contrast problem (design.md section 1). The presets span the cases a user
wants to compare:

``workshop``
    Dim ambient and one oblique spot lamp high to one side, casting shadows:
    the usual shop floor.
``diffuse``
    Bright, even light: a strong ambient level and four weak directional
    lights from the four diagonals, none casting shadows (a light tent).
``low_angle``
    Raking light: one directional lamp 15 degrees above the table from the
    -x side with shadows, so that edges and the gap's walls throw shadows
    and the plates' edges catch the light.
``custom``
    Only the lights given in ``lighting.lights`` (and ``lighting.ambient``,
    default :data:`CUSTOM_AMBIENT`).

Explicit ``ambient`` or ``lights`` always replace the preset's. Preset lamps
are placed relative to the point the fixed camera looks at, so a moved
workpiece (and camera target) stays lit the same way; explicit lights are in
world millimetres.

The renderer is MuJoCo's classic OpenGL Phong model: ``ambient`` is applied
once through the headlight's ambient term (its diffuse and specular are off),
each lamp adds its diffuse and specular colour.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bogie_sim.config import Colour, LightConfig, LightingConfig

__all__ = ["ResolvedLighting", "resolve_lighting", "PRESETS", "CUSTOM_AMBIENT", "MAX_LIGHTS"]

# The classic renderer's fixed-function pipeline has 8 light slots and the
# headlight (our ambient) takes one of them.
MAX_LIGHTS = 7
CUSTOM_AMBIENT: Colour = (0.2, 0.2, 0.2)
RAKING_ELEVATION_DEG = 15.0


@dataclass(frozen=True)
class ResolvedLighting:
    """What the scene gets: the ambient colour and the lamps (world mm)."""

    ambient: Colour
    lights: list[LightConfig]


def _towards(target_mm: np.ndarray, pos_mm: np.ndarray) -> tuple[float, float, float]:
    """Unit direction from a lamp to the point it lights."""
    direction = target_mm - pos_mm
    return tuple(float(v) for v in direction / np.linalg.norm(direction))


def _workshop(target: np.ndarray) -> ResolvedLighting:
    # One lamp 1.2 m up, 0.7 m off to the -x, -y side: the light falls at
    # ~30 degrees from vertical, so shading changes across the image. A
    # 40 degree cone still covers the table and keeps the shadow map's texels
    # (4096 across the cone) near half a millimetre.
    lamp = target + np.array([-600.0, -400.0, 1200.0])
    return ResolvedLighting(
        ambient=(0.15, 0.15, 0.15),
        lights=[
            LightConfig(
                pos_mm=tuple(lamp), dir=_towards(target, lamp), directional=False,
                diffuse=(0.7, 0.69, 0.65), specular=(0.3, 0.3, 0.3), castshadow=True, cutoff_deg=40.0,
            )
        ],
    )


def _diffuse(target: np.ndarray) -> ResolvedLighting:
    # Directional lights have no cone fall-off, so four of them from the
    # diagonals at 55 degrees elevation light the table evenly; no shadows.
    lights = []
    for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1)):
        pos = target + np.array([700.0 * sx, 700.0 * sy, 1400.0])
        lights.append(
            LightConfig(
                pos_mm=tuple(pos), dir=_towards(target, pos), directional=True,
                diffuse=(0.16, 0.16, 0.16), specular=(0.05, 0.05, 0.05), castshadow=False, cutoff_deg=90.0,
            )
        )
    return ResolvedLighting(ambient=(0.42, 0.42, 0.42), lights=lights)


def _low_angle(target: np.ndarray) -> ResolvedLighting:
    elevation = np.deg2rad(RAKING_ELEVATION_DEG)
    pos = target + np.array([-2000.0 * np.cos(elevation), 0.0, 2000.0 * np.sin(elevation)])
    return ResolvedLighting(
        # A raking light lights a flat top by only sin(elevation) of its
        # strength: it is bright so that the image is not black.
        ambient=(0.12, 0.12, 0.12),
        lights=[
            LightConfig(
                pos_mm=tuple(pos), dir=_towards(target, pos), directional=True,
                diffuse=(1.0, 0.98, 0.94), specular=(0.5, 0.5, 0.5), castshadow=True, cutoff_deg=90.0,
            )
        ],
    )


PRESETS = {"workshop": _workshop, "diffuse": _diffuse, "low_angle": _low_angle}


def resolve_lighting(lighting: LightingConfig, target_mm: tuple[float, float] = (0.0, 0.0)) -> ResolvedLighting:
    """The ambient colour and lamps for a lighting configuration.

    Parameters
    ----------
    lighting : LightingConfig
        ``preset`` fills whichever of ``ambient`` and ``lights`` is ``None``.
    target_mm : (float, float)
        The table point the fixed camera looks at (``camera.target_mm``);
        preset lamps are placed relative to it.

    Returns
    -------
    ResolvedLighting
        ``ambient`` (RGB in [0, 1]) and ``lights`` (positions in world mm).

    Raises
    ------
    ValueError
        ``preset = "custom"`` without ``lights``, or more than
        :data:`MAX_LIGHTS` lights.
    """
    if not isinstance(lighting, LightingConfig):
        raise TypeError(f"lighting must be a LightingConfig, got {type(lighting).__name__}")
    if lighting.preset == "custom":
        if lighting.lights is None:
            raise ValueError(
                "lighting.preset = 'custom' needs lighting.lights (a list of [[lighting.lights]] tables); "
                "or choose preset 'workshop', 'diffuse' or 'low_angle'"
            )
        preset = ResolvedLighting(ambient=CUSTOM_AMBIENT, lights=[])
    else:
        preset = PRESETS[lighting.preset](np.array([target_mm[0], target_mm[1], 0.0], dtype=float))
    ambient = tuple(lighting.ambient) if lighting.ambient is not None else preset.ambient
    lights = list(lighting.lights) if lighting.lights is not None else preset.lights
    if len(lights) > MAX_LIGHTS:
        raise ValueError(
            f"lighting.lights has {len(lights)} lights; MuJoCo's renderer takes at most {MAX_LIGHTS} "
            "besides the ambient headlight: remove some"
        )
    return ResolvedLighting(ambient=ambient, lights=lights)
