"""Lighting presets: ambient level plus lamps, resolved from a :class:`LightingConfig`.

A welding shop is lit badly and unevenly, which is half of the paper's
low-contrast problem (docs/conventions.md, 'The method'). The presets span the cases a user
wants to compare:

``workshop``
    Dim ambient and one oblique spot lamp high to one side, casting shadows:
    the usual shop floor.
``diffuse``
    Overcast light from the whole hemisphere (a light tent): ambient only,
    darkened where the geometry hides the sky (ambient occlusion).
``low_angle``
    Raking light: one directional lamp 15 degrees above the table from the
    -x side with shadows, so that edges and the gap's walls throw shadows
    and the plates' edges catch the light.
``custom``
    Only the lights given in ``lighting.lights`` (and ``lighting.ambient``,
    default :data:`CUSTOM_AMBIENT`).

``hand_lamp``
    A halogen lamp ``lamp_distance_mm`` (300 mm) from the seam, at
    ``lamp_elevation_deg`` and ``lamp_azimuth_deg``, falling off as 1 / r^2:
    one plate lit much brighter than the other, a dim shop behind.
``ring_light``
    A ring light round the lens of the hand-eye camera (the fixed camera
    when the hand-eye camera is off): coaxial, falling off with distance.
``overhead_strips``
    Two rows of cool-white strip fittings 3 m up, and the hall's ambient.
``daylight_side``
    Low daylight through a door from ``lamp_azimuth_deg`` plus bluish sky.

Every preset lamp takes ``colour_temperature_k`` (a warm or cool cast,
:func:`colour_of_temperature`) and ``intensity`` (a dimmer shop).
Explicit ``ambient`` or ``lights`` always replace the preset's. Preset lamps
are placed relative to the point the fixed camera looks at, so a moved
workpiece (and camera target) stays lit the same way; explicit lights are in
world millimetres.

``ambient`` goes into the model as the headlight's ambient term (its
diffuse and specular are off) and stands for the sky: the renderers scale it
by each point's sky view factor (:mod:`bogie_sim.world.occlusion`). Each lamp adds
its diffuse and specular colour, per vertex in MuJoCo's classic renderer,
per pixel with exact shadows in the default ``deferred`` backend
(:mod:`bogie_sim.world.shading`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bogie_sim.config import Colour, LightConfig, LightingConfig

__all__ = ["ResolvedLighting", "resolve_lighting", "PRESETS", "CUSTOM_AMBIENT", "MAX_LIGHTS",
           "colour_of_temperature", "light_colours"]

# The classic renderer's fixed-function pipeline has 8 light slots and the
# headlight (our ambient) takes one of them.
MAX_LIGHTS = 7
CUSTOM_AMBIENT: Colour = (0.2, 0.2, 0.2)
RAKING_ELEVATION_DEG = 15.0
# Radius of each preset lamp's emitting disc, mm. Real lamps are not points:
# a shadow's border is a penumbra as wide as the lamp seen from the edge that
# casts it times the distance to that edge (a 10 mm plate under a hand lamp
# 300 mm away: ~3 mm), while a cut edge is as sharp as the optics. Sizes of
# the fittings: a high-bay reflector (300 mm across), a flood (200 mm), a
# halogen hand lamp's reflector (100 mm), an LED ring round a lens (80 mm), a
# strip fitting's diffuser (300 mm wide), the bright part of a door (800 mm).
LAMP_RADIUS_MM = {"workshop": 150.0, "low_angle": 100.0, "hand_lamp": 50.0, "ring_light": 40.0,
                  "overhead_strips": 150.0, "daylight_side": 400.0}


@dataclass(frozen=True)
class ResolvedLighting:
    """What the scene gets: the ambient colour and the lamps (world mm)."""

    ambient: Colour
    lights: list[LightConfig]


def _towards(target_mm: np.ndarray, pos_mm: np.ndarray) -> tuple[float, float, float]:
    """Unit direction from a lamp to the point it lights."""
    direction = target_mm - pos_mm
    return tuple(float(v) for v in direction / np.linalg.norm(direction))


def _workshop(target: np.ndarray, lighting: LightingConfig, mounts: dict) -> ResolvedLighting:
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
                radius_mm=LAMP_RADIUS_MM["workshop"],
            )
        ],
    )


def _diffuse(target: np.ndarray, lighting: LightingConfig, mounts: dict) -> ResolvedLighting:
    # Overcast light (a light tent, a hall lit by its white walls): all of it
    # comes from the hemisphere, so it is the ambient term alone, which
    # bogie_sim.world.occlusion scales by each point's sky view factor. No lamp, no
    # shadow, no highlight: only geometry makes a gap or a wall darker.
    return ResolvedLighting(ambient=(0.85, 0.85, 0.85), lights=[])


def _low_angle(target: np.ndarray, lighting: LightingConfig, mounts: dict) -> ResolvedLighting:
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
                radius_mm=LAMP_RADIUS_MM["low_angle"],
            )
        ],
    )


def _lamp_position(target: np.ndarray, distance: float, elevation_deg: float, azimuth_deg: float) -> np.ndarray:
    elevation, azimuth = np.deg2rad(elevation_deg), np.deg2rad(azimuth_deg)
    return target + distance * np.array(
        [np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth), np.sin(elevation)])


def _hand_lamp(target: np.ndarray, lighting: LightingConfig, mounts: dict) -> ResolvedLighting:
    # A halogen hand lamp or spot clamped lamp_distance_mm (300 mm) from the
    # seam: its light falls off as 1 / r^2, so the plate nearer to it is lit
    # far brighter (at 300 mm, 100 mm farther away is 0.56 of the light).
    lamp = _lamp_position(target, lighting.lamp_distance_mm, lighting.lamp_elevation_deg, lighting.lamp_azimuth_deg)
    return ResolvedLighting(
        ambient=(0.07, 0.07, 0.07),
        lights=[LightConfig(
            pos_mm=tuple(lamp), dir=_towards(target, lamp), directional=False, diffuse=(0.95, 0.95, 0.95),
            specular=(0.4, 0.4, 0.4), castshadow=True, cutoff_deg=70.0, spot_exponent=2.0, inverse_square=True,
            reference_distance_mm=lighting.lamp_distance_mm, colour_temperature_k=3200.0,
            radius_mm=LAMP_RADIUS_MM["hand_lamp"],
        )],
    )


def _ring_light(target: np.ndarray, lighting: LightingConfig, mounts: dict) -> ResolvedLighting:
    # A ring light round the lens: coaxial with the camera, so shadows fall
    # behind what casts them and the gap's floor is lit straight down its
    # opening. On the hand-eye camera it moves with the torch.
    if mounts.get("hand_eye"):
        light = LightConfig(pos_mm=(0.0, 0.0, 0.0), dir=(0.0, 0.0, -1.0), mount="hand_eye", diffuse=(0.9, 0.9, 0.9),
                            specular=(0.3, 0.3, 0.3), castshadow=True, cutoff_deg=60.0, spot_exponent=1.0, inverse_square=True,
                            reference_distance_mm=mounts["hand_eye_height_mm"], colour_temperature_k=6000.0,
                            radius_mm=LAMP_RADIUS_MM["ring_light"])
    else:
        camera = np.asarray(mounts["fixed_mm"], dtype=float)
        light = LightConfig(pos_mm=tuple(camera), dir=_towards(target, camera), diffuse=(0.9, 0.9, 0.9),
                            specular=(0.3, 0.3, 0.3), castshadow=True, cutoff_deg=30.0, spot_exponent=1.0,
                            inverse_square=True,
                            reference_distance_mm=float(np.linalg.norm(camera - target)),
                            colour_temperature_k=6000.0, radius_mm=LAMP_RADIUS_MM["ring_light"])
    return ResolvedLighting(ambient=(0.04, 0.04, 0.04), lights=[light])


def _overhead_strips(target: np.ndarray, lighting: LightingConfig, mounts: dict) -> ResolvedLighting:
    # Rows of fluorescent / LED strip fittings 3 m up, 1.5 m apart, offset
    # from the work: cool white, each falling off with distance; only the
    # nearest casts a shadow (a long tube's shadow is soft; the others'
    # would be fainter still, and each shadow map costs a render).
    lights = []
    for row, y in enumerate((-0.75e3, 0.75e3)):
        for x in (-1.2e3, 0.0, 1.2e3):
            pos = target + np.array([x + 300.0, y, 3000.0])
            lights.append(LightConfig(
                pos_mm=tuple(pos), dir=(0.0, 0.0, -1.0), diffuse=(0.2, 0.2, 0.2), specular=(0.1, 0.1, 0.1),
                castshadow=(row == 0 and x == 0.0), cutoff_deg=75.0, spot_exponent=1.0, inverse_square=True,
                reference_distance_mm=3000.0, colour_temperature_k=4500.0,
                radius_mm=LAMP_RADIUS_MM["overhead_strips"]))
    return ResolvedLighting(ambient=(0.22, 0.22, 0.22), lights=lights)


def _daylight_side(target: np.ndarray, lighting: LightingConfig, mounts: dict) -> ResolvedLighting:
    # Daylight through a side door or window: a low, parallel beam from the
    # lamp azimuth plus the sky's bluish diffuse light.
    sun = _lamp_position(target, 3000.0, 25.0, lighting.lamp_azimuth_deg)
    return ResolvedLighting(
        ambient=_tinted((0.3, 0.3, 0.3), 8000.0),
        lights=[LightConfig(pos_mm=tuple(sun), dir=_towards(target, sun), directional=True,
                            diffuse=(0.75, 0.75, 0.75), specular=(0.4, 0.4, 0.4), castshadow=True, cutoff_deg=90.0,
                            colour_temperature_k=5600.0, radius_mm=LAMP_RADIUS_MM["daylight_side"])],
    )


PRESETS = {
    "workshop": _workshop, "diffuse": _diffuse, "low_angle": _low_angle, "hand_lamp": _hand_lamp,
    "ring_light": _ring_light, "overhead_strips": _overhead_strips, "daylight_side": _daylight_side,
}


# -------------------------------------------------------- colour temperature
def _lobe(wavelength: np.ndarray, mean: float, below: float, above: float) -> np.ndarray:
    sigma = np.where(wavelength < mean, below, above)
    return np.exp(-0.5 * ((wavelength - mean) / sigma) ** 2)


def _planck_xyz(kelvin: float) -> np.ndarray:
    """CIE XYZ of a black body, from Planck's law and Wyman, Sloan and Shirley's (2013) CIE 1931 fit."""
    wavelength = np.arange(380.0, 781.0, 5.0)
    metres = wavelength * 1e-9
    radiance = 1.0 / (metres**5 * (np.exp(1.4387769e-2 / (metres * kelvin)) - 1.0))
    x = 1.056 * _lobe(wavelength, 599.8, 37.9, 31.0) + 0.362 * _lobe(wavelength, 442.0, 16.0, 26.7) \
        - 0.065 * _lobe(wavelength, 501.1, 20.4, 26.2)
    y = 0.821 * _lobe(wavelength, 568.8, 46.9, 40.5) + 0.286 * _lobe(wavelength, 530.9, 16.3, 31.1)
    z = 1.217 * _lobe(wavelength, 437.0, 11.8, 36.0) + 0.681 * _lobe(wavelength, 459.0, 26.0, 13.8)
    return np.array([radiance @ x, radiance @ y, radiance @ z])


XYZ_TO_LINEAR_SRGB = np.array([[3.2406, -1.5372, -0.4986], [-0.9689, 1.8758, 0.0415], [0.0557, -0.2040, 1.0570]])
# The white point that renders neutral (sRGB's D65 is close to a 6500 K black body).
NEUTRAL_K = 6500.0


def colour_of_temperature(kelvin: float) -> np.ndarray:
    """Linear-RGB tint of a black-body lamp, relative to a 6500 K white, at unit luminance.

    Parameters
    ----------
    kelvin : float
        Colour temperature (1500 to 12000 K): tungsten ~2800 K, halogen
        ~3200 K, fluorescent 4000-5000 K, daylight 5600-6500 K.

    Returns
    -------
    ndarray, shape (3,)
        Per-channel factors with Rec. 709 luminance 1 (so the lamp's
        brightness is unchanged, only its colour): < 1 in blue for warm light.
    """
    rgb = XYZ_TO_LINEAR_SRGB @ _planck_xyz(float(kelvin))
    white = XYZ_TO_LINEAR_SRGB @ _planck_xyz(NEUTRAL_K)
    tint = np.maximum(rgb / white, 0.0)
    return tint / float(tint @ np.array([0.2126, 0.7152, 0.0722]))


def _tinted(colour, kelvin: float | None) -> tuple[float, float, float]:
    if kelvin is None:
        return tuple(float(c) for c in colour)
    return tuple(float(c) for c in np.asarray(colour, dtype=float) * colour_of_temperature(kelvin))


def resolve_lighting(
    lighting: LightingConfig,
    target_mm: tuple[float, float] = (0.0, 0.0),
    mounts: dict | None = None,
) -> ResolvedLighting:
    """The ambient colour and lamps for a lighting configuration.

    Parameters
    ----------
    lighting : LightingConfig
        ``preset`` fills whichever of ``ambient`` and ``lights`` is ``None``.
    target_mm : (float, float)
        The table point the fixed camera looks at (``camera.target_mm``);
        preset lamps are placed relative to it.
    mounts : dict, optional
        Where the cameras are, for the ring light: ``"fixed_mm"`` (world
        position of the fixed camera), ``"hand_eye"`` (bool: enabled) and
        ``"hand_eye_height_mm"`` (its height above the work).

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
        mounts = {"fixed_mm": (target_mm[0], target_mm[1], 800.0)} if mounts is None else mounts
        preset = PRESETS[lighting.preset](np.array([target_mm[0], target_mm[1], 0.0], dtype=float), lighting, mounts)
        # The preset's lamps dimmed or brightened, and tinted by the colour
        # temperature the user gives (else each lamp's own).
        scaled = []
        for light in preset.lights:
            kelvin = lighting.colour_temperature_k or light.colour_temperature_k
            scaled.append(light.model_copy(update={
                "diffuse": tuple(v * lighting.intensity for v in light.diffuse),
                "specular": tuple(v * lighting.intensity for v in light.specular),
                "colour_temperature_k": kelvin}))
        preset = ResolvedLighting(ambient=tuple(min(v * lighting.intensity, 1.0) for v in preset.ambient),
                                  lights=scaled)
    ambient = tuple(lighting.ambient) if lighting.ambient is not None else preset.ambient
    lights = list(lighting.lights) if lighting.lights is not None else preset.lights
    if len(lights) > MAX_LIGHTS:
        raise ValueError(
            f"lighting.lights has {len(lights)} lights; MuJoCo's renderer takes at most {MAX_LIGHTS} "
            "besides the ambient headlight: remove some"
        )
    return ResolvedLighting(ambient=ambient, lights=lights)


def light_colours(light: LightConfig) -> tuple[list[float], list[float]]:
    """Diffuse and specular RGB of a lamp with its colour temperature applied."""
    return list(_tinted(light.diffuse, light.colour_temperature_k)), list(_tinted(light.specular,
                                                                                light.colour_temperature_k))
