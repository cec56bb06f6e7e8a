"""The reference of every experiment field, generated from the pydantic models (``docs/fields.md``).

Each field of :class:`bogie_sim.config.ExperimentConfig` is listed with its
dotted path (what ``--set`` and sweeps take), its default in the shipped
defaults, its unit (from the name's suffix), its allowed range (from the
model's constraints) and one line of meaning. The meaning comes from, in
order: the field's own ``description``, :data:`DESCRIPTIONS` here, then the
comment above or beside it in ``bogie_sim/config.py``. A test fails when a
field has none, or when ``docs/fields.md`` differs from what
:func:`fields_markdown` makes, so the reference cannot go stale. The
detector's parameters are listed per method from each parameter dataclass's
numpydoc ``Attributes``.

``bogie-sim fields [SECTION]`` prints it; ``bogie-sim fields --schema``
prints the JSON Schema (``docs/experiment.schema.json``) for editors.
"""

from __future__ import annotations

import dataclasses
import inspect
import json
import re
import typing
from dataclasses import dataclass
from pathlib import Path

from pydantic import BaseModel

from bogie_sim.config import DetectorConfig, ExperimentConfig

__all__ = ["FieldDoc", "experiment_fields", "method_fields", "fields_markdown", "json_schema", "SECTIONS",
           "DESCRIPTIONS", "FIELDS_DOC", "SCHEMA_DOC"]

FIELDS_DOC = Path(__file__).resolve().parent.parent / "docs" / "fields.md"
SCHEMA_DOC = Path(__file__).resolve().parent.parent / "docs" / "experiment.schema.json"

# One line of meaning by "Model.field", for fields whose definition in config.py has no comment (or a terse one).
DESCRIPTIONS = {
    "ExperimentConfig.name": "Name of the experiment: the trial's folder and the report's title.",
    "ExperimentConfig.seed": "Seed of every random draw of the scene (texture, gap, sensor noise, robot).",
    "WorkpieceConfig.profile": "Shape of the seam: a straight line, a parabola, or a spline through control points.",
    "WorkpieceConfig.joint": "Butt joint (plates side by side) or tee joint (platband standing on the core).",
    "WorkpieceConfig.length_mm": "Length of the seam.",
    "WorkpieceConfig.centre_mm": "Table point (x, y) under the seam's midpoint.",
    "WorkpieceConfig.yaw_deg": "Rotation of the workpiece about the vertical, counter-clockwise from +x.",
    "WorkpieceConfig.core_width_mm": "Width of the core plate across the seam.",
    "WorkpieceConfig.platband_width_mm": "Width of the platband across the seam (its thickness for a tee).",
    "WorkpieceConfig.thickness_mm": "Plate thickness: the seam plane is this high above the table.",
    "WorkpieceConfig.chamfer_mm": "Chamfer of the core's cut edge: the gap looks this much wider from above.",
    "GapConfig.min_mm": "Narrowest root gap along the seam.",
    "GapConfig.max_mm": "Widest root gap along the seam.",
    "GapConfig.mode": "How the gap varies along the seam: constant (min_mm), linear from min to max, or smooth "
                      "random between them.",
    "MisalignmentConfig.offset_mm": "Sideways offset of the platband from the cut profile.",
    "MisalignmentConfig.rotation_deg": "Rotation of the platband against the cut profile.",
    "MisalignmentConfig.bend_mm": "Bow of the platband at the seam's middle.",
    "SurfaceConfig.contrast": "How much brighter the plates' grey is than the table's (0: the same steel).",
    "SurfaceConfig.texel_mm": "Size of one texture texel on the surface.",
    "SurfaceConfig.core": "Table unset by default: the core takes surface.plate's finish",
    "SurfaceConfig.platband": "Table unset by default: the platband takes surface.plate's finish",
    "FinishConfig.type": "The shop's name for the finish; it adjusts this part's texture layers.",
    "FinishConfig.base_grey": "Albedo-like grey of the part (0 black, 1 white).",
    "FinishConfig.specular": "Strength of the specular highlight.",
    "FinishConfig.shininess": "Sharpness of the highlight (MuJoCo's shininess).",
    "FinishConfig.reflectance": "Mirror reflection of the surroundings.",
    "FinishConfig.primer_colour": "RGB of the primer coat (type = primed).",
    "GrainConfig.direction_deg": "Direction of the brushed / rolling grain streaks.",
    "GrainConfig.strength": "Contrast of the grain streaks.",
    "GrainConfig.scale_mm": "Width of one grain streak.",
    "MillScaleConfig.coverage": "Fraction of the surface under mill-scale blotches.",
    "MillScaleConfig.patch_scale_mm": "Size of a mill-scale blotch.",
    "MillScaleConfig.darkness": "How much darker a blotch is.",
    "RustConfig.coverage": "Fraction of the surface rusted.",
    "RustConfig.patch_scale_mm": "Size of a rust patch.",
    "RustConfig.colour": "RGB of the rust.",
    "RustConfig.strength": "Opacity of the rust over the steel.",
    "ScratchConfig.count": "Number of scratches on each part.",
    "ScratchConfig.length_mm": "Length of a scratch.",
    "ScratchConfig.width_mm": "Width of a scratch.",
    "ScratchConfig.brightness": "Brightness change of a scratch (negative: darker).",
    "ScratchConfig.orientation_deg": "Mean direction of the scratches.",
    "ScratchConfig.orientation_spread_deg": "Spread of the scratches' directions about the mean.",
    "GrimeConfig.coverage": "Fraction of the surface under grime smudges.",
    "GrimeConfig.patch_scale_mm": "Size of a smudge.",
    "GrimeConfig.darkness": "How much darker a smudge is.",
    "MarkerConfig.count": "Number of chalk / paint-marker lines.",
    "MarkerConfig.width_mm": "Width of a marker line.",
    "MarkerConfig.brightness": "Brightness change of a marker line.",
    "LightConfig.pos_mm": "Position of the lamp (world, or the hand-eye camera's frame when mount = hand_eye).",
    "LightConfig.directional": "A directional light (parallel rays, like the sun) instead of a spot.",
    "LightConfig.specular": "RGB of the lamp's specular light.",
    "LightConfig.castshadow": "The lamp casts shadows.",
    "LightConfig.cutoff_deg": "Half-angle of the spot's cone.",
    "LightConfig.reference_distance_mm": "Distance at which the lamp's irradiance is `diffuse` (inverse_square).",
    "LightingConfig.preset": "Named lighting (its lamps and ambient); custom takes lights and ambient as given.",
    "LightingConfig.ambient": "RGB of the ambient light; unset: the preset's.",
    "LightingConfig.lights": "The lamps ([[lighting.lights]] tables); unset: the preset's.",
    "LightingConfig.lamp_distance_mm": "Distance of the preset's near lamp from the camera's target.",
    "LightingConfig.lamp_elevation_deg": "Elevation of the near lamp above the table.",
    "LightingConfig.lamp_azimuth_deg": "Azimuth of the near lamp (and daylight's side) about the target.",
    "LightingConfig.colour_temperature_k": "Colour temperature that tints every preset lamp; unset: neutral.",
    "CameraConfig.width": "Image width.",
    "CameraConfig.height": "Image height.",
    "CameraConfig.exposure": "Exposure relative to nominal (2 doubles the light).",
    "CameraConfig.gamma": "Gamma of the output (1: linear).",
    "CameraConfig.jpeg_quality": "JPEG quality the image is compressed with; unset: no compression.",
    "SensorConfig.model": "Sensor model: simple (camera.noise) or EMVA 1288.",
    "SensorConfig.full_well_e": "Full-well capacity.",
    "SensorConfig.read_noise_e": "Read noise (standard deviation).",
    "SensorConfig.dark_e": "Mean dark signal.",
    "SensorConfig.dsnu_e": "Dark signal non-uniformity (fixed pattern, standard deviation).",
    "SensorConfig.prnu": "Photo-response non-uniformity (fixed pattern, relative standard deviation).",
    "SensorConfig.bit_depth": "Bits of the ADC.",
    "SensorConfig.ae_target": "Mean brightness auto-exposure aims at, fraction of full scale.",
    "SensorConfig.wb_gains": "Per-channel gains (R, G, B) for white_balance = fixed.",
    "BlurConfig.defocus_px": "Defocus blur, Gaussian sigma.",
    "BlurConfig.motion_angle_deg": "Direction of the motion streak.",
    "DistortionConfig.k1": "Radial lens distortion, OpenCV's k1.",
    "DistortionConfig.k2": "Radial lens distortion, OpenCV's k2.",
    "RenderConfig.backend": "Renderer: deferred (per-pixel lighting, exact shadows) or classic (MuJoCo's OpenGL).",
    "RenderConfig.ambient_occlusion": "Darken the ambient light where the geometry hides the sky (the gap's floor).",
    "HandEyeConfig.enabled": "Put a camera on the torch carriage (a second image per scene).",
    "HandEyeConfig.width": "Hand-eye image width.",
    "HandEyeConfig.height": "Hand-eye image height.",
    "HandEyeConfig.fovy_deg": "Vertical field of view of the hand-eye camera.",
    "RobotConfig.model": "Robot: a 2-axis gantry or a 2-link planar arm (the paper's 2-DOF robot).",
    "RobotConfig.travel_speed_mm_s": "Torch speed along the seam while welding.",
    "RobotConfig.max_accel_mm_s2": "Acceleration limit of the motion profile.",
    "RobotConfig.approach_speed_mm_s": "Speed of the moves to and from the seam.",
    "RobotConfig.damping_ratio": "Damping ratio of the position servo (1: critically damped).",
    "RobotConfig.record_hz": "Rate the torch's trace is recorded at.",
    "RobotConfig.encoder_resolution_mm": "Encoder quantisation of each axis (0: exact).",
    "RobotConfig.backlash_mm": "Backlash dead band between motor and load.",
    "PipelineConfig.detector": "The detector: method and that method's parameters (listed per method below).",
    "PipelineConfig.step_mm": "Spacing of the planned path's waypoints.",
    "PipelineConfig.lead_in_mm": "Lead-in before the seam's start (torch moving, no arc).",
    "PipelineConfig.lead_out_mm": "Lead-out past the seam's end.",
}

# Units by the name's suffix, longest first (docs/conventions.md: a name says its unit).
_UNITS = (("_mm_s2", "mm/s²"), ("_mm_s", "mm/s"), ("_e_per_dn", "e⁻/DN"), ("_per_m", "1/m"), ("_mm", "mm"),
          ("_deg", "deg"), ("_px", "px"), ("_hz", "Hz"), ("temperature_k", "K"), ("_e", "e⁻"))

#: The top-level sections, in the order of the file.
SECTIONS = ("general", "workpiece", "surface", "lighting", "render", "camera", "hand_eye", "robot", "pipeline",
            "scan")


@dataclass
class FieldDoc:
    """One field: dotted path, type, default, unit, range and meaning (all text)."""

    path: str
    type: str
    default: str
    unit: str
    range: str
    meaning: str

    @property
    def section(self) -> str:
        return self.path.split(".", 1)[0] if "." in self.path else "general"


# ------------------------------------------------------------- extraction
def _source_comments(model: type) -> dict[str, str]:
    """``{field: comment}`` from the comment lines above a field and the comment at its end."""
    try:
        lines = inspect.getsource(model).splitlines()
    except (OSError, TypeError):
        return {}
    found, pending = {}, []
    for line in lines:
        text = line.strip()
        if text.startswith("#"):
            pending.append(text.lstrip("#").strip())
            continue
        match = re.match(r"    (\w+)\s*:", line)
        if match and not line.startswith("     ") and not text.startswith(("def ", "class ", "@", "return")):
            trailing = text.split("#", 1)[1].strip() if "#" in text else ""
            found[match.group(1)] = " ".join(pending + ([trailing] if trailing else []))
        pending = []
    return found


def _constraints(metadata) -> list[str]:
    out = []
    for item in metadata:
        if hasattr(item, "metadata") and not hasattr(item, "ge"):  # a Field(...) inside Annotated
            out += _constraints(item.metadata)
            continue
        for attribute, symbol in (("ge", ">="), ("gt", ">"), ("le", "<="), ("lt", "<")):
            value = getattr(item, attribute, None)
            if value is not None:
                out.append(f"{symbol} {value:g}" if isinstance(value, float) else f"{symbol} {value}")
    return out


def _range_text(annotation, metadata) -> str:
    """The allowed values: Literal choices, numeric bounds, or the bounds of each element of a tuple."""
    bounds = _constraints(metadata)
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin is typing.Literal:
        return ", ".join(repr(a) for a in args)
    if origin is typing.Annotated:
        return _range_text(args[0], list(args[1:]) + list(metadata))
    if origin in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        inner = [_range_text(a, metadata) for a in args if a is not type(None)]
        inner = [text for text in inner if text]
        return inner[0] if inner else ""
    if origin is tuple and args:
        element = {_range_text(a, []) for a in args if a is not Ellipsis}
        return f"each {element.pop()}" if len(element) == 1 and "" not in element else ""
    if len(bounds) == 2 and bounds[0].startswith(">") and bounds[1].startswith("<"):
        low, high = bounds[0].split()[1], bounds[1].split()[1]
        return f"{low} .. {high}" if bounds[0].startswith(">=") and bounds[1].startswith("<=") else " and ".join(bounds)
    return " and ".join(bounds)


def _type_text(annotation) -> str:
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin is typing.Annotated:
        return _type_text(args[0])
    if origin is typing.Literal:
        return "text"
    if origin in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        inner = [_type_text(a) for a in args if a is not type(None)]
        return " or ".join(inner) + (" (optional)" if type(None) in args else "")
    if origin is tuple:
        return f"{len(args)} numbers" if all(_type_text(a) == "number" for a in args) else f"{len(args)}-tuple"
    if origin is list:
        return f"list of {_type_text(args[0])}" if args else "list"
    if annotation is float:
        return "number"
    if annotation is int:
        return "integer"
    if annotation is bool:
        return "true/false"
    if annotation is str:
        return "text"
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return "table"
    return str(annotation)


def _unit(name: str) -> str:
    for suffix, unit in _UNITS:
        if name.endswith(suffix):
            return unit
    return ""


def _default_text(value) -> str:
    if value is None:
        return "unset"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, (list, tuple)):
        if value and all(isinstance(v, (list, tuple)) for v in value):
            return "[" + ", ".join(_default_text(v) for v in value) + "]"
        return "[" + ", ".join(_default_text(v) for v in value) + "]"
    if isinstance(value, BaseModel):
        return "(table)"
    return str(value)


def _submodel(annotation) -> type | None:
    """The pydantic model a field holds (through Optional), None for a plain value or a list."""
    candidates = [annotation] + list(typing.get_args(annotation))
    for candidate in candidates:
        if isinstance(candidate, type) and issubclass(candidate, BaseModel):
            return candidate
    return None


def _list_model(annotation) -> type | None:
    for candidate in [annotation] + list(typing.get_args(annotation)):
        if typing.get_origin(candidate) is list:
            inner = typing.get_args(candidate)
            if inner and isinstance(inner[0], type) and issubclass(inner[0], BaseModel):
                return inner[0]
    return None


def _sentence(text: str) -> str:
    """A comment as a sentence: capitalised, single backquotes (Markdown), a full stop."""
    text = " ".join(text.replace("``", "`").split())
    if not text:
        return ""
    text = text[0].upper() + text[1:]
    return text if text.endswith((".", ")", ":")) else text + "."


def _meaning(model: type, name: str, info, comments: dict) -> str:
    return _sentence(info.description or DESCRIPTIONS.get(f"{model.__name__}.{name}") or comments.get(name, ""))


def experiment_fields() -> list[FieldDoc]:
    """Every leaf field of the experiment, in the order of the models, with its default in the shipped defaults."""
    docs: list[FieldDoc] = []

    def walk(model: type, instance, prefix: str, note: str = "") -> None:
        comments = _source_comments(model)
        for name, info in model.model_fields.items():
            path = prefix + name
            value = getattr(instance, name) if instance is not None else info.get_default(call_default_factory=True)
            sub = _submodel(info.annotation)
            if sub is not None and sub is not DetectorConfig:
                unset = value is None
                why = f"[{_meaning(model, name, info, comments).rstrip('.')}] " if unset else ""
                walk(sub, sub() if unset else value, path + ".", note=why or note)
                continue
            listed = _list_model(info.annotation)
            if listed is not None:
                docs.append(FieldDoc(path, "list of tables", _default_text(value), "", "",
                                     _meaning(model, name, info, comments)))
                walk(listed, listed(), path + "[].")
                continue
            meaning = _meaning(model, name, info, comments)
            docs.append(FieldDoc(path, _type_text(info.annotation),
                                 _default_text(value.method if isinstance(value, DetectorConfig) else value),
                                 _unit(name), _range_text(info.annotation, info.metadata),
                                 (note + meaning).strip()))
            if sub is DetectorConfig:
                docs[-1].path = path + ".method"
                docs[-1].type = "text"
                from pipeline.methods import available_methods

                docs[-1].range = ", ".join(repr(m) for m in available_methods())

    walk(ExperimentConfig, ExperimentConfig(), "")
    return docs


def _attributes(doc: str) -> dict[str, str]:
    """``{name: first sentence}`` of a numpydoc ``Attributes`` section (``a, b : type`` lines share one)."""
    lines = inspect.cleandoc(doc or "").splitlines()
    out, current, inside = {}, [], False
    for i, line in enumerate(lines):
        if line.strip() == "Attributes" and i + 1 < len(lines) and set(lines[i + 1].strip()) == {"-"}:
            inside = True
            continue
        if not inside or set(line.strip()) == {"-"}:
            continue
        if line and not line.startswith(" "):
            if i + 1 < len(lines) and set(lines[i + 1].strip() or "x") == {"-"}:
                break  # the next section
            names = line.split(":", 1)[0]
            current = [n.strip() for n in names.split(",")]
            for n in current:
                out[n] = ""
        elif line.strip() and current:
            for n in current:
                out[n] = (out[n] + " " + line.strip()).strip()
    return out


def method_fields() -> dict[str, list[FieldDoc]]:
    """The parameters of each registered detector: ``{method: [FieldDoc]}`` (path ``pipeline.detector.NAME``)."""
    from pipeline.methods import available_methods, get_method

    out = {}
    for method in available_methods():
        info = get_method(method)
        described = {}
        for cls in reversed(info.params_type.__mro__):  # a subclass documents what it adds or changes
            described.update({k: v for k, v in _attributes(cls.__doc__).items() if v})
        rows = []
        for f in dataclasses.fields(info.params_type):
            if f.default is not dataclasses.MISSING:
                default = f.default
            elif f.default_factory is not dataclasses.MISSING:
                default = f.default_factory()
            else:
                default = None
            annotation = f.type if not isinstance(f.type, str) else f.type
            rows.append(FieldDoc(f"pipeline.detector.{f.name}", str(annotation), _default_text(default),
                                 _unit(f.name), "", _sentence(described.get(f.name, ""))))
        out[method] = rows
    return out


# --------------------------------------------------------------- writing
def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ") or "-"


def _table(rows: list[FieldDoc], with_type: bool = True) -> list[str]:
    lines = ["| field | type | default | unit | range | meaning |", "|---|---|---|---|---|---|"]
    for row in rows:
        lines.append("| " + " | ".join(_cell(v) for v in (f"`{row.path}`", row.type, f"`{row.default}`", row.unit,
                                                          row.range, row.meaning)) + " |")
    return lines


def fields_markdown(section: str | None = None) -> str:
    """The field reference as Markdown: every section, or the one named (``camera``, ``pipeline.detector``, ...).

    Raises
    ------
    ValueError
        For a section that is neither a top-level section nor a prefix of any field.
    """
    fields = experiment_fields()
    methods = method_fields()
    chosen = [f for f in fields if section is None or f.section == section or f.path.startswith(section + ".")
              or f.path == section]
    detector_wanted = section is None or "pipeline.detector".startswith(section) or section.startswith(
        "pipeline.detector")
    if section is not None and not chosen and not detector_wanted:
        raise ValueError(f"no field or section {section!r}; sections: {', '.join(SECTIONS)}")
    out = []
    if section is None:
        out += ["# Experiment fields", "",
                "Every field of an experiment file (TOML), generated from the pydantic models in "
                "`bogie_sim/config.py` by `bogie_sim.field_reference` (`bogie-sim fields` prints it; a test "
                "fails when this file is stale). The dotted path is what `--set PATH=VALUE` on `render`, "
                "`run` and `reproduce`, sweep axes and `[overrides]` take. Lengths are mm, angles degrees; "
                "`camera.json` is the only file in metres. `docs/experiment.schema.json` is the same as a "
                "JSON Schema for editors.", ""]
    for name in SECTIONS:
        rows = [f for f in chosen if f.section == name]
        if rows:
            out += [f"## {name}" if name != "general" else "## top level", ""] + _table(rows) + [""]
    if detector_wanted:
        out += ["## pipeline.detector, per method", "",
                "`[pipeline.detector]` takes `method` and that method's parameters by name "
                "(docs/detectors.md says how each method works).", ""]
        for method, rows in methods.items():
            out += [f"### method = \"{method}\"", ""] + _table(rows) + [""]
    return "\n".join(out).rstrip() + "\n"


def json_schema() -> str:
    """The JSON Schema of an experiment file (pydantic's), as indented text."""
    schema = ExperimentConfig.model_json_schema()
    schema["title"] = "bogie-sim experiment"
    schema["description"] = "An experiment file of bogie-sim (TOML); lengths in mm, angles in degrees."
    return json.dumps(schema, indent=2, sort_keys=True) + "\n"


def main() -> None:  # python -m bogie_sim.field_reference: rewrite the two docs
    FIELDS_DOC.write_text(fields_markdown())
    SCHEMA_DOC.write_text(json_schema())
    print(FIELDS_DOC)
    print(SCHEMA_DOC)


if __name__ == "__main__":
    main()
