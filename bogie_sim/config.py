"""Validated configuration of one experiment: scene, camera, lighting, surface, robot.

Experiment files are TOML. Every model forbids unknown keys so that a typo is
an error, not a silently ignored setting; :func:`load_experiment` turns any
problem into one :class:`ConfigError` line that names the file, the field and
what was expected (README "Experiment files").

Lengths in the files are millimetres (``_mm``), angles degrees (``_deg``):
that is what a welding engineer measures. Code converts to SI once, where it
builds geometry.
"""

from __future__ import annotations

import copy
import hashlib
import json
import tomllib
from pathlib import Path
from typing import Annotated, Literal, get_args

import tomli_w
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from pipeline.methods import DEFAULT_METHOD

__all__ = [
    "ConfigError",
    "ExperimentConfig",
    "load_experiment",
    "config_hash",
    "set_dotted",
    "resolved_toml",
    "DetectorConfig",
    "with_detector",
    "with_overrides",
]

Fraction = Annotated[float, Field(ge=0.0, le=1.0)]
Grey = Annotated[float, Field(ge=0.0, le=1.0)]
Colour = tuple[Grey, Grey, Grey]
Position = Annotated[float, Field(ge=-1e5, le=1e5)]  # mm: within 100 m of the origin


class ConfigError(ValueError):
    """A user's experiment file is wrong; the message is one line naming file and field."""


class Strict(BaseModel):
    # NaN and infinity are never physical settings: refuse them everywhere,
    # before they reach MuJoCo (where they end in warnings or black images).
    model_config = ConfigDict(extra="forbid", validate_assignment=True, allow_inf_nan=False)

    @model_validator(mode="before")
    @classmethod
    def _no_switch_for_a_number(cls, data):
        # pydantic reads `width = true` as 1; a switch where a number belongs is a typo.
        if isinstance(data, dict):
            for name, value in data.items():
                field = cls.model_fields.get(name)
                if field is not None and isinstance(value, bool) and "bool" not in str(field.annotation):
                    raise ValueError(f"{_kind_of(field.annotation)} for '{name}', got {str(value).lower()}")
        return data


def _kind_of(annotation) -> str:
    text = str(annotation)
    if "Literal" in text:
        return f"one of {', '.join(repr(a) for a in get_args(annotation))}"
    return "a number" if text in ("<class 'int'>", "<class 'float'>") else f"a value of type {text}"


# --------------------------------------------------------------- workpiece
class GapConfig(Strict):
    """Root gap between the core's cut edge and the platband, across the seam."""

    min_mm: float = Field(1.5, ge=0.0, le=10.0)
    max_mm: float = Field(3.0, ge=0.0, le=10.0)
    mode: Literal["constant", "linear", "smooth_random"] = "linear"
    # Correlation length of the smooth random gap (a bent strip deviates slowly).
    wavelength_mm: float = Field(120.0, gt=1.0)

    @model_validator(mode="after")
    def _ordered(self):
        if self.max_mm < self.min_mm:
            raise ValueError(f"max_mm ({self.max_mm}) must be >= min_mm ({self.min_mm})")
        return self


class MisalignmentConfig(Strict):
    """How the platband departs from the cut profile (the paper's non-aligned profiles)."""

    offset_mm: float = Field(0.0, ge=-5.0, le=5.0)
    rotation_deg: float = Field(0.0, ge=-2.0, le=2.0)
    bend_mm: float = Field(0.0, ge=-5.0, le=5.0)


class WorkpieceConfig(Strict):
    kind: Literal["joint", "plate", "none"] = Field(
        "joint", description="What lies on the table: the joint (core and platband, the seam between them), one "
        "plate alone (the core, in surface.core's finish: no seam, its edges only) or nothing (the blank table: no "
        "seam). A seam-free scene's truth holds no seam; a trial on it succeeds when no seam is reported "
        "(README 'Seam-free scenes').")
    profile: Literal["straight", "parabolic", "spline"] = "straight"
    joint: Literal["butt", "tee"] = "butt"
    # Up to 2 m: seams longer than the default table and gantry travel scale both
    # (bogie_sim.world.workspace) and are welded from a scan ([scan]).
    length_mm: float = Field(200.0, gt=20.0, le=2000.0)
    # Parabolic profile y = curvature * x^2 / 2 about the seam's midpoint
    # (curvature at the vertex, 1/m); sign picks the side it bends to.
    curvature_per_m: float = Field(4.0, ge=-20.0, le=20.0)
    # Spline profile: control points (x, y) in the seam frame, mm.
    control_points_mm: list[tuple[float, float]] = Field(
        default_factory=lambda: [(0.0, 0.0), (65.0, 8.0), (135.0, 19.0), (200.0, 13.0)]
    )
    centre_mm: tuple[Position, Position] = (0.0, 0.0)
    yaw_deg: float = Field(0.0, ge=-180.0, le=180.0)
    core_width_mm: float = Field(60.0, gt=10.0, le=1000.0)
    platband_width_mm: float = Field(50.0, gt=5.0, le=500.0)
    thickness_mm: float = Field(10.0, gt=1.0, le=50.0)
    # Height of the platband standing on edge (tee joint only).
    platband_height_mm: float = Field(60.0, gt=5.0, le=300.0)
    chamfer_mm: float = Field(0.0, ge=0.0, le=10.0)
    gap: GapConfig = GapConfig()
    misalignment: MisalignmentConfig = MisalignmentConfig()

    @model_validator(mode="after")
    def _chamfer_below_thickness(self):
        if self.chamfer_mm >= self.thickness_mm:
            raise ValueError(f"chamfer_mm ({self.chamfer_mm}) smaller than thickness_mm ({self.thickness_mm})")
        return self

    @model_validator(mode="after")
    def _spline_points(self):
        if self.profile == "spline":
            xs = [p[0] for p in self.control_points_mm]
            if len(xs) < 3 or any(b <= a for a, b in zip(xs, xs[1:])):
                raise ValueError("control_points_mm needs at least 3 points with increasing x")
        return self


# ----------------------------------------------------------------- surface
class GrainConfig(Strict):
    """Brushed / rolling grain: fine streaks along one direction."""

    direction_deg: float = Field(0.0, ge=-360.0, le=360.0)
    strength: Fraction = 0.04
    scale_mm: float = Field(0.6, gt=0.05)


class MillScaleConfig(Strict):
    """Dark blue-grey blotches of hot-rolling oxide."""

    coverage: Fraction = 0.2
    patch_scale_mm: float = Field(25.0, gt=1.0)
    darkness: Fraction = 0.06


class RustConfig(Strict):
    coverage: Fraction = 0.05
    patch_scale_mm: float = Field(15.0, gt=1.0)
    colour: Colour = (0.45, 0.25, 0.12)
    strength: Fraction = 0.6


class ScratchConfig(Strict):
    count: int = Field(40, ge=0, le=5000)
    length_mm: float = Field(30.0, gt=0.0)
    width_mm: float = Field(0.3, gt=0.0)
    brightness: float = Field(0.12, ge=-1.0, le=1.0)
    orientation_deg: float = Field(0.0, ge=-360.0, le=360.0)
    orientation_spread_deg: float = Field(60.0, ge=0.0, le=180.0)


class GrimeConfig(Strict):
    """Large, soft, dark smudges (oil, dust)."""

    coverage: Fraction = 0.1
    patch_scale_mm: float = Field(60.0, gt=1.0)
    darkness: Fraction = 0.1


class MarkerConfig(Strict):
    """Chalk / paint-marker lines a fitter draws on the plates."""

    count: int = Field(0, ge=0, le=50)
    width_mm: float = Field(3.0, gt=0.0)
    brightness: float = Field(0.35, ge=-1.0, le=1.0)


FinishType = Literal["default", "mill_scale", "shot_blasted", "ground", "rusty", "primed"]


class FinishConfig(Strict):
    """Base finish and material of one part (table, core or platband).

    ``type`` is the shop's name for the surface; it adjusts the texture
    layers of this part (:func:`bogie_sim.world.surface.part_surface`): mill scale
    (blue-grey oxide blotches over most of it), shot-blasted (matte, fine
    isotropic speckle, no grain), ground (bright, strong brushed streaks,
    more specular), rusty (orange-brown over much of it), primed (a matte
    coat of ``primer_colour``: little texture left). ``default`` keeps the
    layers as set under ``surface``. ``base_grey`` is the part's albedo-like
    grey in [0, 1], so two plates differ in brightness by their ratio.
    """

    type: FinishType = "default"
    base_grey: Grey = 0.5
    # Micro-roughness in [0, 1]: rougher spreads the highlight (MuJoCo's
    # shininess is its complement) and dims it.
    roughness: Fraction | None = None
    specular: Fraction = 0.3
    shininess: Fraction = 0.4
    reflectance: Fraction = 0.0
    primer_colour: Colour = (0.42, 0.30, 0.26)


class SurfaceConfig(Strict):
    """Procedural steel surfaces; the defaults are steel on steel: low contrast.

    ``contrast`` sets how much brighter the plates are than the table
    (0: same grey). Grain, mill scale, rust, scratches, grime and markers apply
    to table and plates alike, each with its own random draw.
    """

    contrast: float = Field(0.06, ge=-0.5, le=0.5)
    table: FinishConfig = FinishConfig(base_grey=0.42)
    plate: FinishConfig = FinishConfig(base_grey=0.42)
    # Per-plate finishes; None takes ``plate``. Plates of different batches
    # differ: ``core.base_grey = 0.25`` beside ``platband.base_grey = 0.75``
    # is a 3x brightness ratio.
    core: FinishConfig | None = None
    platband: FinishConfig | None = None
    texel_mm: float = Field(0.5, gt=0.05, le=5.0)
    grain: GrainConfig = GrainConfig()
    mill_scale: MillScaleConfig = MillScaleConfig()
    rust: RustConfig = RustConfig()
    scratches: ScratchConfig = ScratchConfig()
    grime: GrimeConfig = GrimeConfig()
    markers: MarkerConfig = MarkerConfig()


# ---------------------------------------------------------------- lighting
LightColour = tuple[
    Annotated[float, Field(ge=0.0, le=20.0)], Annotated[float, Field(ge=0.0, le=20.0)],
    Annotated[float, Field(ge=0.0, le=20.0)]]
Kelvin = Annotated[float, Field(ge=1500.0, le=12000.0)]


class LightConfig(Strict):
    pos_mm: tuple[Position, Position, Position] = (0.0, 0.0, 1500.0)
    # Direction the light points to; a spot / directional light.
    dir: tuple[Position, Position, Position] = (0.0, 0.0, -1.0)
    directional: bool = False
    # Colour at the reference distance (or everywhere without fall-off); may
    # exceed 1 for a lamp so close that it saturates.
    diffuse: LightColour = (0.6, 0.6, 0.6)
    specular: LightColour = (0.3, 0.3, 0.3)
    castshadow: bool = True
    cutoff_deg: float = Field(60.0, gt=0.0, le=90.0)
    # Beam shape of a spot: intensity cos(angle off axis)^exponent inside the
    # cutoff (OpenGL's and MuJoCo's convention, whose default is 10); 0 is a
    # bare bulb, 2 a broad reflector.
    spot_exponent: float = Field(10.0, ge=0.0, le=128.0)
    # Inverse-square fall-off of a near lamp: irradiance is ``diffuse`` at
    # ``reference_distance_mm`` from the lamp and scales as (r0 / r)^2.
    inverse_square: bool = False
    reference_distance_mm: float = Field(300.0, gt=1.0, le=1e5)
    # Colour temperature of the lamp (a tint on diffuse and specular); None: neutral.
    colour_temperature_k: Kelvin | None = None
    # "hand_eye": carried with the hand-eye camera (a ring light); pos_mm and
    # dir are then in that camera's frame (it looks along its -z).
    mount: Literal["world", "hand_eye"] = "world"
    # Radius of the lamp's emitting disc (reflector, diffuser, window), mm: the
    # deferred renderer's shadows have its penumbra. 0: a point (hard shadows).
    # A directional lamp's disc is seen from its pos_mm's distance.
    radius_mm: float = Field(0.0, ge=0.0, le=5000.0)

    @model_validator(mode="after")
    def _direction(self):
        if not any(abs(v) > 0 for v in self.dir):
            raise ValueError("dir must be a non-zero vector (the direction the lamp points to)")
        return self


LightingPreset = Literal[
    "workshop", "diffuse", "low_angle", "hand_lamp", "ring_light", "overhead_strips", "daylight_side", "custom"
]


class LightingConfig(Strict):
    """Ambient plus lights. ``preset`` fills ``lights`` and ``ambient`` when they are not given.

    The ``lamp_*`` settings place the near lamp of ``hand_lamp`` (and the
    side of ``daylight_side``) around the camera's target; the colour
    temperature tints every preset lamp (warm tungsten ~3000 K, daylight
    ~6500 K).
    """

    preset: LightingPreset = "workshop"
    ambient: Colour | None = None
    lights: list[LightConfig] | None = None
    lamp_distance_mm: float = Field(300.0, ge=50.0, le=5000.0)
    lamp_elevation_deg: float = Field(45.0, ge=5.0, le=90.0)
    lamp_azimuth_deg: float = Field(-135.0, ge=-360.0, le=360.0)
    colour_temperature_k: Kelvin | None = None
    # Scales every preset lamp and the ambient (a dimmer or brighter shop).
    intensity: float = Field(1.0, gt=0.0, le=10.0)

    @model_validator(mode="after")
    def _lights_given(self):
        if self.lights is not None and len(self.lights) == 0 and self.ambient is None:
            raise ValueError("at least one light, or an ambient level (lights = [] with no ambient renders black)")
        return self


class RenderConfig(Strict):
    """How images are rendered.

    ``backend = "classic"`` is MuJoCo's OpenGL renderer, which lights per
    vertex and shadows through shadow maps; ``"deferred"`` takes MuJoCo's
    textures and lamps and lights the table and plates per pixel, with
    exact shadows from the geometry (:mod:`bogie_sim.world.shading`): near lamps
    fall off as they should. ``ambient_occlusion``
    darkens the ambient (sky-like) part of the light where the geometry
    hides the sky: the gap's floor and walls, the foot of a standing
    platband, the table next to a plate (:mod:`bogie_sim.world.occlusion`).
    """

    backend: Literal["classic", "deferred"] = "deferred"
    ambient_occlusion: bool = True
    # Azimuths sampled per point for the occlusion integral.
    occlusion_azimuths: int = Field(16, ge=4, le=64)


# ------------------------------------------------------------------ camera
class NoiseConfig(Strict):
    sigma: float = Field(0.0, ge=0.0, le=0.5)  # Gaussian read noise, fraction of full scale
    shot: float = Field(0.0, ge=0.0, le=0.2)  # photon noise: std = shot * sqrt(signal)


class SensorConfig(Strict):
    """An image sensor after EMVA 1288 (``model = "emva"``); ``"simple"`` keeps ``camera.noise``.

    Irradiance (the render, linear in [0, 1] of full scale at ``exposure`` 1)
    becomes photo-electrons ``full_well_e * exposure * E * (1 + PRNU)``, with
    Poisson shot noise; dark signal ``dark_e`` with a fixed pattern of
    ``dsnu_e``; Gaussian read noise ``read_noise_e``; then digital numbers at
    ``gain_e_per_dn`` electrons per DN, clipped to ``bit_depth`` bits. The
    photon transfer curve is ``var(DN) = mean(DN - dark) / gain + (read^2 + dark_e) / gain^2``.
    """

    model: Literal["simple", "emva"] = "simple"
    full_well_e: float = Field(10000.0, ge=100.0, le=1e6)
    # None: full well fills the ADC range (gain = full_well / (2^bits - 1)).
    gain_e_per_dn: float | None = Field(None, gt=0.0, le=1e4)
    read_noise_e: float = Field(5.0, ge=0.0, le=500.0)
    dark_e: float = Field(2.0, ge=0.0, le=1e4)
    dsnu_e: float = Field(1.0, ge=0.0, le=500.0)
    prnu: float = Field(0.01, ge=0.0, le=0.2)
    bit_depth: int = Field(12, ge=8, le=16)
    # Auto-exposure meters the scene, centre-weighted, to put its mean at
    # ``ae_target`` of full scale (linear), as camera firmware does.
    auto_exposure: bool = False
    ae_target: float = Field(0.18, gt=0.01, lt=1.0)
    # The longest exposure auto-exposure may choose, relative to the nominal
    # one (motion blur and frame rate cap it); beyond it the camera raises
    # its gain, which amplifies the noise with the signal.
    ae_max_exposure: float = Field(4.0, ge=1.0, le=1000.0)
    # Per-channel gains (R, G, B) after the ADC; "auto" is grey-world
    # balancing, "none" keeps the lamps' colour cast.
    white_balance: Literal["none", "auto", "fixed"] = "none"
    wb_gains: tuple[Annotated[float, Field(gt=0.0, le=8.0)], Annotated[float, Field(gt=0.0, le=8.0)],
                    Annotated[float, Field(gt=0.0, le=8.0)]] = (1.0, 1.0, 1.0)


class BlurConfig(Strict):
    defocus_px: float = Field(0.0, ge=0.0, le=20.0)  # Gaussian sigma
    motion_px: float = Field(0.0, ge=0.0, le=50.0)  # length of a linear motion streak
    motion_angle_deg: float = Field(0.0, ge=-360.0, le=360.0)


class DistortionConfig(Strict):
    k1: float = Field(0.0, ge=-1.0, le=1.0)
    k2: float = Field(0.0, ge=-1.0, le=1.0)


class CameraConfig(Strict):
    """The fixed overhead camera and sensor effects applied after rendering."""

    width: int = Field(1280, ge=32, le=8192)
    height: int = Field(960, ge=32, le=8192)
    # 18 deg from 800 mm sees about 340 x 250 mm: the whole default workpiece
    # (200 x 110 mm) with table around it, at ~0.26 mm per pixel at 1280x960, so a 1.5 mm gap
    # is ~6 px wide and survives the paper's 10x10 median.
    fovy_deg: float = Field(18.0, gt=1.0, lt=170.0)
    height_mm: float = Field(800.0, gt=50.0, le=5000.0)  # above the table top
    tilt_deg: float = Field(0.0, ge=0.0, le=60.0)  # from vertical
    # Direction the tilted camera looks towards, from +y (0) towards -x
    # (counter-clockwise seen from above): 0 is the camera on the -y side looking to +y.
    azimuth_deg: float = Field(0.0, ge=-360.0, le=360.0)
    target_mm: tuple[Position, Position] = (0.0, 0.0)  # point on the table at the image centre
    noise: NoiseConfig = NoiseConfig()
    sensor: SensorConfig = SensorConfig()
    blur: BlurConfig = BlurConfig()
    vignetting: Fraction = 0.0  # relative fall-off at the image corner
    exposure: float = Field(1.0, gt=0.0, le=10.0)
    gamma: float = Field(1.0, gt=0.1, le=5.0)
    distortion: DistortionConfig = DistortionConfig()
    jpeg_quality: int | None = Field(None, ge=1, le=100)


class HandEyeConfig(Strict):
    """The camera on the torch carriage, looking down beside the torch."""

    enabled: bool = False
    width: int = Field(640, ge=32, le=8192)
    height: int = Field(480, ge=32, le=8192)
    fovy_deg: float = Field(50.0, gt=1.0, lt=170.0)
    # Where the robot points the camera when the pipeline plans from it
    # (pipeline.camera = "hand_eye"): the table point at the image centre;
    # None: camera.target_mm.
    look_at_mm: tuple[Position, Position] | None = None


class ScanConfig(Strict):
    """``[scan]``: weld a seam longer than one view by scanning it with the hand-eye camera.

    The robot carries the hand-eye camera along a coarse path (the fixed
    camera's detection, or ``nominal_path_mm``), stopping every
    ``view_spacing_mm`` (default: the view's footprint along the path times
    ``1 - overlap``) to take a view; the seams found in the views are fused
    in table millimetres into one path (:mod:`pipeline.fusion`), which is
    planned and welded (README "Scanning long seams").
    """

    enabled: bool = Field(False, description="Scan the seam with the hand-eye camera and weld the fused path "
                          "(needs hand_eye.enabled = true).")
    nominal_path_mm: list[tuple[Position, Position]] | None = Field(
        None, description="The seam's nominal path, table (x, y) mm, at least 2 points: scanned instead of the "
        "fixed camera's coarse detection (None: the fixed camera's detection).")
    overlap: float = Field(0.5, ge=0.0, le=0.9, description="Fraction of a view's footprint along the path that "
                           "the next view shares with it (0: views touch).")
    view_spacing_mm: float | None = Field(None, gt=1.0, le=5000.0, description="Distance along the coarse path "
                                          "between views, mm (None: footprint along the path x (1 - overlap)).")
    end_margin_mm: float = Field(0.0, ge=0.0, le=1000.0, description="How far beyond each end of the coarse "
                                 "path the first and last views look, mm (0: each end at the centre of a view, "
                                 "where a coarse path that stops short still shows the real end).")
    search_mm: float = Field(10.0, gt=0.0, le=1000.0, description="A view's seam counts only when it lies within "
                             "this of the coarse path (median across the view), mm: another edge in the view is "
                             "not taken for the seam.")
    outlier_mm: float = Field(1.5, gt=0.0, le=100.0, description="A view whose seam lies farther than this, "
                              "median across the path, from the other views where they overlap is rejected, mm.")
    end_trim_mm: float | None = Field(None, ge=0.0, le=100.0, description="Length cut from each view's ends "
                                      "that are not the seam's real ends (cut by the frame or hidden), mm "
                                      "(None: 5 % of the footprint).")


# ------------------------------------------------------------------- robot
class RobotConfig(Strict):
    model: Literal["gantry", "arm"] = "gantry"
    travel_speed_mm_s: float = Field(8.0, gt=0.1, le=200.0)
    max_accel_mm_s2: float = Field(200.0, gt=1.0, le=1e5)
    approach_speed_mm_s: float = Field(80.0, gt=0.1, le=1000.0)
    # Position servo: stiffness per axis and damping ratio (critically damped = 1).
    kp: float = Field(20000.0, gt=0.0, le=1e8)
    damping_ratio: float = Field(1.0, gt=0.0, le=5.0)
    record_hz: float = Field(200.0, ge=100.0, le=10000.0)
    elbow: Literal["up", "down"] = "up"  # arm model only
    # Imperfections.
    base_offset_mm: tuple[Annotated[float, Field(ge=-100.0, le=100.0)],
                          Annotated[float, Field(ge=-100.0, le=100.0)]] = (0.0, 0.0)
    encoder_resolution_mm: float = Field(0.0, ge=0.0, le=1.0)
    friction: float = Field(0.0, ge=0.0, le=100.0)  # Coulomb joint friction, N (or N m)
    backlash_mm: float = Field(0.0, ge=0.0, le=2.0)


# ---------------------------------------------------------------- pipeline
class DetectorConfig(BaseModel):
    """``[pipeline.detector]``: one detector, its ``method`` and that method's own parameters.

    The fields besides ``method`` are the method's parameter dataclass
    (:mod:`pipeline.methods`), validated against it: a union over the
    registered methods, picked by ``method``. Every route that chooses a
    detector (the experiment file, ``--method``, ``--param``, a sweep's
    ``methods``, ``regress``, ``compare``) goes through
    :func:`with_detector`, so the parameters always belong to the method they
    are run with.
    """

    model_config = ConfigDict(extra="allow", frozen=True, allow_inf_nan=False)
    method: str = DEFAULT_METHOD

    @model_validator(mode="after")
    def _the_method_and_its_parameters(self):
        from pipeline.methods import get_method, make_params

        try:
            info = get_method(self.method)
        except ValueError as err:
            raise ValueError(f"a registered detector ({err})") from None
        try:
            make_params(info, self.overrides() or None)
        except (ValueError, TypeError) as err:
            raise ValueError(f"method {self.method!r}: {err}") from None
        return self

    def overrides(self) -> dict:
        """The parameters the file sets (the method's defaults for the rest)."""
        return dict(self.model_extra or {})

    def params(self):
        """The method's parameter dataclass, defaults and overrides resolved."""
        from pipeline.methods import get_method, make_params

        return make_params(get_method(self.method), self.overrides() or None)


class PipelineConfig(Strict):
    detector: DetectorConfig = DetectorConfig()
    # The image the seam is found in: the fixed overview camera, or the
    # hand-eye camera on the torch carriage posed over hand_eye.look_at_mm
    # (a close-up; needs hand_eye.enabled).
    camera: Literal["fixed", "hand_eye"] = "fixed"
    camera_model: Literal["true", "calibrated"] = Field(
        "true", description="The camera model the planner maps the seam with: the scene's own (true), or the one "
                            "calibrated from rendered board views and registered to the table, as a shop would "
                            "(calibrated; made once per camera configuration and cached, README 'Calibration').")
    calibration_views: int = Field(20, ge=3, le=500, description="Board views the calibrated camera model is made "
                                                                  "from (camera_model = calibrated).")
    step_mm: float = Field(1.0, gt=0.05, le=20.0)
    lead_in_mm: float = Field(5.0, ge=0.0, le=100.0)
    lead_out_mm: float = Field(5.0, ge=0.0, le=100.0)

    @model_validator(mode="before")
    @classmethod
    def _the_old_keys(cls, data):
        # Files written before the detector became one value: say where it went.
        if isinstance(data, dict) and ("method" in data or "params" in data):
            key = "method" if "method" in data else "params"
            raise ValueError(f"'{key}' moved: write [pipeline.detector] with method = \"...\" and that method's "
                             "parameters as its fields")
        return data


# -------------------------------------------------------------- experiment
class ExperimentConfig(Strict):
    name: str = "experiment"
    seed: int = Field(0, ge=0, le=2**63 - 1)
    workpiece: WorkpieceConfig = WorkpieceConfig()
    surface: SurfaceConfig = SurfaceConfig()
    lighting: LightingConfig = LightingConfig()
    camera: CameraConfig = CameraConfig()
    render: RenderConfig = RenderConfig()
    hand_eye: HandEyeConfig = HandEyeConfig()
    robot: RobotConfig = RobotConfig()
    pipeline: PipelineConfig = PipelineConfig()
    scan: ScanConfig = ScanConfig()

    @model_validator(mode="after")
    def _image_source_exists(self):
        if self.pipeline.camera == "hand_eye" and not self.hand_eye.enabled:
            raise ValueError("pipeline.camera = 'hand_eye' needs hand_eye.enabled = true")
        return self

    @model_validator(mode="after")
    def _scan_needs_a_seam(self):
        if self.scan.enabled and self.workpiece.kind != "joint":
            raise ValueError(f"scan.enabled = true follows a seam: workpiece.kind = {self.workpiece.kind!r} has "
                             "none (set workpiece.kind = 'joint' or scan.enabled = false)")
        return self

    @model_validator(mode="after")
    def _scan_needs_the_hand_eye_camera(self):
        if self.scan.enabled:
            if not self.hand_eye.enabled:
                raise ValueError("scan.enabled = true needs hand_eye.enabled = true (the scan's camera)")
            if self.pipeline.camera != "fixed":
                raise ValueError("scan.enabled = true plans from the scan: set pipeline.camera = 'fixed' (the "
                                 "coarse view)")
            if self.pipeline.camera_model != "true":
                raise ValueError("scan.enabled = true maps each view through its own (true) camera model: set "
                                 "pipeline.camera_model = 'true'")
        path = self.scan.nominal_path_mm
        if path is not None:
            steps = [((b[0] - a[0]) ** 2 + (b[1] - a[1]) ** 2) ** 0.5 for a, b in zip(path, path[1:])]
            if len(path) < 2 or min(steps) <= 0.0:
                raise ValueError("scan.nominal_path_mm: at least 2 points, consecutive points distinct")
        return self


# ------------------------------------------------------------------ helpers
def _describe(error: dict) -> str:
    loc = ".".join(str(p) for p in error["loc"]) or "(top level)"
    kind = error["type"]
    if kind == "extra_forbidden":
        return f"field '{loc}': unknown key (check the spelling; see README 'Experiment files')"
    if kind == "missing":
        return f"field '{loc}': required"
    message = error["msg"]
    if kind.startswith("value_error"):
        message = message.removeprefix("Value error, ")
    got = error.get("input")
    got_text = "" if isinstance(got, (dict, list)) else f", got {got!r}"
    return f"field '{loc}': expected {message[0].lower() + message[1:]}{got_text}"


def validate_dict(data: dict, source: str = "<config>") -> ExperimentConfig:
    """Validate a plain dictionary; raise one-line :class:`ConfigError` naming ``source``."""
    try:
        return ExperimentConfig.model_validate(data)
    except ValidationError as err:
        raise ConfigError(f"{source}: {_describe(err.errors()[0])}") from None


def load_experiment(path: str | Path, overrides: dict | None = None) -> ExperimentConfig:
    """Read and validate an experiment TOML file.

    Parameters
    ----------
    path : str or Path
        The TOML file.
    overrides : dict, optional
        ``{"dotted.path": value}`` applied before validation (sweeps use this).

    Raises
    ------
    ConfigError
        One line: the file, the field and what was expected.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such experiment file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"{path}: cannot read ({err.__class__.__name__}: {err})") from None
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{path}: not valid TOML ({err})") from None
    for dotted, value in (overrides or {}).items():
        set_dotted(data, dotted, value)
    return validate_dict(data, source=str(path))


def set_dotted(data: dict, dotted: str, value) -> None:
    """Set ``data["a"]["b"]["c"] = value`` for ``dotted = "a.b.c"``, creating tables on the way."""
    keys = dotted.split(".")
    node = data
    for key in keys[:-1]:
        if node.get(key) is None:
            node[key] = {}  # an unset optional table (surface.core = None): start it empty
        node = node[key]
        if not isinstance(node, dict):
            raise ConfigError(f"field '{dotted}': '{key}' is not a table")
    node[keys[-1]] = value


def config_dict(config: ExperimentConfig) -> dict:
    """The fully resolved configuration as plain TOML-able data (no None values)."""

    def drop_none(node):
        if isinstance(node, dict):
            return {k: drop_none(v) for k, v in node.items() if v is not None}
        if isinstance(node, (list, tuple)):
            return [drop_none(v) for v in node]
        return node

    return drop_none(config.model_dump(mode="json"))


def resolved_toml(config: ExperimentConfig) -> str:
    """The resolved configuration, seed included, as TOML text (``config.toml``)."""
    return tomli_w.dumps(config_dict(config))


def config_hash(config: ExperimentConfig) -> str:
    """A stable short hash of the resolved configuration (results store key)."""
    text = json.dumps(config_dict(config), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def with_overrides(config: ExperimentConfig, overrides: dict) -> ExperimentConfig:
    """A copy of ``config`` with dotted-path overrides, validated."""
    data = copy.deepcopy(config.model_dump(mode="json"))
    for dotted, value in overrides.items():
        set_dotted(data, dotted, value)
    return validate_dict(data, source=f"overrides {sorted(overrides)}")


def with_detector(config: ExperimentConfig, method: str | None = None, params: dict | None = None) -> ExperimentConfig:
    """``config`` with its detector set to ``method`` and ``params`` on top, validated.

    The experiment's own detector parameters are kept when ``method`` is its
    method (or None) and dropped otherwise: they belong to that method.
    """
    current = config.pipeline.detector
    method = method or current.method
    kept = current.overrides() if method == current.method else {}
    detector = {"method": method, **kept, **(params or {})}
    data = copy.deepcopy(config.model_dump(mode="json"))
    data["pipeline"]["detector"] = detector
    return validate_dict(data, source=f"detector {detector}")

