"""Compose the testbed scene with ``mujoco.MjSpec``: table, workpiece, robot, lights, cameras.

``models/scene.xml`` (or ``scene_arm.xml``) holds the static parts as pure
data: the worktable, the robot and a default lamp and camera. :func:`build`
loads it and adds what an experiment configures (docs/conventions.md, 'Data flow'):

- the workpiece: core and platband meshes from :mod:`bogie_sim.world.workpiece`,
  visual only (``contype = conaffinity = 0``: MuJoCo would collide a
  non-convex mesh as its convex hull, which would fill the gap), with
  per-vertex texture coordinates that keep the textures at their physical
  scale (:func:`plate_render_mesh`);
- the table's surface: a texture from :mod:`bogie_sim.world.surface` on the part of
  the top that a camera can see, plain steel elsewhere;
- materials from :class:`FinishConfig`, lights from :mod:`bogie_sim.world.lighting`;
- the cameras of :mod:`bogie_sim.world.cameras` put into the model: the fixed
  camera posed from :class:`CameraConfig`, every camera's canvas field of view
  (lens distortion renders a larger pinhole canvas), and an offscreen
  framebuffer large enough for every canvas;
- a parking pose of the robot out of the fixed camera's view
  (:attr:`Scene.park_qpos`): the paper takes one image of the whole
  workpiece before the robot moves.

Randomness (docs/contracts.md): ``SeedSequence(seed).spawn(5)`` gives one
generator each to ``workpiece, surface_table, surface_plate, sensor, robot``
(:data:`RNG_STREAMS`, in that order), so adding draws to one component never
changes another's.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from bogie_sim.world.cameras import fixed_camera, fixed_camera_pose, scene_cameras
from bogie_sim.config import CameraConfig, ExperimentConfig
from bogie_sim.resources import models_dir
from bogie_sim.world.lighting import light_colours, resolve_lighting
from bogie_sim.world.surface import make_texture, material_params, part_finish
from bogie_sim.world.workpiece import GroundTruth, PlateMesh, Workpiece, build_workpiece
from bogie_sim.world.workspace import fit_workspace
from pipeline.units import MM

__all__ = [
    "LABELS",
    "MODELS_DIR",
    "Scene",
    "build",
    "clear_kept",
    "plate_render_mesh",
    "rng_streams",
]

LABELS = {"background": 0, "table": 1, "core": 2, "platband": 3, "gap": 4, "robot": 5}

MODELS_DIR = models_dir()
SCENE_FILES = {"gantry": "scene.xml", "arm": "scene_arm.xml"}
# Order of the per-component generators (docs/contracts.md); extend at the end only.
RNG_STREAMS = ("workpiece", "surface_table", "surface_plate", "sensor", "robot")

# Table area textured around the workpiece beyond what the fixed camera sees,
# so that the plates' shadows and the hand-eye camera find texture there.
TEXTURE_MARGIN_M = 0.03
# Half-size of the hand-eye camera's view around the torch, generous: its
# image must stay on the textured area while the torch follows the seam.
HAND_EYE_REACH_M = 0.2
# Largest ambient-occlusion height field (cells): 32 MB of float32.
MAX_FIELD_CELLS = 8_000_000
# Candidate values per robot joint when searching for a parking pose.
PARK_GRID = 5


# ---------------------------------------------------------------- the scene
@dataclass
class Scene:
    """A compiled scene and everything needed to render it and score against it.

    Attributes
    ----------
    config : ExperimentConfig
        The resolved configuration it was built from.
    seed : int
        The trial's seed.
    spec : mujoco.MjSpec
        The composed specification. Its textures are in-memory buffers, which
        ``spec.to_xml()`` cannot write: :func:`bogie_sim.world.export_scene.write_mjcf`
        (``bogie-sim view``) writes the whole scene as MJCF with its textures as files.
    model : mujoco.MjModel
    workpiece : Workpiece
    truth : GroundTruth or None
        ``workpiece.truth``; None in a seam-free scene (``workpiece.kind``
        ``"plate"`` or ``"none"``).
    cameras : list of str
        ``["fixed"]``, plus ``"hand_eye"`` when ``config.hand_eye.enabled``.
    geom_labels : ndarray, shape (ngeom,), uint8
        :data:`LABELS` value of each geom id.
    rng_sensor : numpy.random.Generator
        Sensor noise source, drawn from by :func:`bogie_sim.world.render.capture`.
    park_qpos : ndarray, shape (nq,)
        Robot pose out of the fixed camera's view (extension of the contract).
    camera_sizes : dict of str -> (int, int)
        ``(width, height)`` of each camera's image (extension).
    scene_cameras : dict of str -> SceneCamera
        Each camera's intrinsics, lens and canvas (:mod:`bogie_sim.world.cameras`):
        the one source of camera geometry (extension).
    table_texture_extent_m : tuple of 4 float
        ``(xmin, ymin, xmax, ymax)`` of the textured part of the table top (extension).
    """

    config: ExperimentConfig
    seed: int
    spec: mujoco.MjSpec
    model: mujoco.MjModel
    workpiece: Workpiece
    truth: GroundTruth | None
    cameras: list[str]
    geom_labels: np.ndarray
    rng_sensor: np.random.Generator
    park_qpos: np.ndarray = field(default_factory=lambda: np.zeros(0))
    camera_sizes: dict = field(default_factory=dict)
    scene_cameras: dict = field(default_factory=dict)
    table_texture_extent_m: tuple = (0.0, 0.0, 0.0, 0.0)
    # One offscreen renderer (GL context) per image size, made on first use
    # by bogie_sim.world.render and freed by close().
    _renderers: dict = field(default_factory=dict, repr=False)
    _height_field: object = field(default=None, repr=False)
    height_field_key: tuple = field(default=(), repr=False)  # what the height field is made from (set by height_field)
    _truth_key: str | None = field(default=None, repr=False)

    def height_field(self):
        """The workpiece as a height field for ambient occlusion (:mod:`bogie_sim.world.occlusion`), made once.

        It spans the textured table (what any camera sees), no farther than
        the occlusion reach from the plates; the cell resolves the narrowest
        gap and keeps the field under :data:`MAX_FIELD_CELLS`.
        """
        if self._height_field is None:
            from bogie_sim.world import occlusion

            top = max((float(p.vertices_m[:, 2].max()) for p in self.workpiece.plates), default=0.0)
            reach = occlusion.REACH_HEIGHTS * top
            wx0, wy0, wx1, wy1 = self.workpiece.extent_m
            tx0, ty0, tx1, ty1 = self.table_texture_extent_m
            extent = (max(tx0, wx0 - reach), max(ty0, wy0 - reach), min(tx1, wx1 + reach), min(ty1, wy1 + reach))
            if not (extent[2] > extent[0] and extent[3] > extent[1]):
                # The workpiece lies outside every view: its own surroundings only.
                extent = (wx0 - reach, wy0 - reach, wx1 + reach, wy1 + reach)
            gaps = self.truth.root_gap_width_m if self.truth is not None else np.zeros(0)  # seam-free: no gap
            gap = float(np.min(gaps[gaps > 0], initial=1.0))
            cell = min(occlusion.CELL_M, max(gap / occlusion.CELLS_ACROSS_GAP, 2e-5))
            area = (extent[2] - extent[0]) * (extent[3] - extent[1])
            cell = max(cell, float(np.sqrt(area / MAX_FIELD_CELLS)))
            key = ("field", _plates_key(self.workpiece.plates), tuple(map(float, extent)), float(cell))
            self._height_field = _last_of(key, lambda: occlusion.height_field(self.workpiece.plates, extent, cell))
            self.height_field_key = key
        return self._height_field

    def kept_for_view(self, kind: str, camera, depth: np.ndarray, make, *key, depth_key: str | None = None):
        """``make()``, or its value kept from the last scene with the same geometry and view.

        For what depends on the workpiece and the view alone (the camera, the
        depth it sees), not on the light or the finish: the sky view factor,
        the gap coverage. The trials of an appearance sweep compute it once per
        workpiece geometry and camera. The depth's digest is in the key, so a
        robot parked elsewhere in the view is a new computation; so is the
        ground truth's (the seam, its edges and gap: what the seed draws of the
        geometry), so the seeds of one geometry share it; ``key`` adds
        whatever else ``make`` reads. ``depth_key``: a digest that decides
        ``depth`` with ``camera`` (the geometry's, whose depth pass it is),
        used instead of hashing the depth's bytes (10 MB a 1280x960 frame).
        """
        import hashlib

        digest = hashlib.sha256()
        for array in (camera.K, camera.R, camera.t, getattr(camera, "dist", np.zeros(0))):
            digest.update(np.ascontiguousarray(array).tobytes())
        if depth_key is None:
            digest.update(np.ascontiguousarray(depth).tobytes())
        else:
            digest.update(f"depth of {depth_key}".encode())
        view = (int(camera.width), int(camera.height), depth.shape, digest.hexdigest())
        return _last_of((kind, self.config.workpiece.model_dump_json(), self.truth_key, view, *key), make)

    @property
    def truth_key(self) -> str:
        """A digest of the ground truth (its seam, edges, gap polygon and widths): equal digests, equal truth."""
        if self._truth_key is None:
            import dataclasses
            import hashlib

            digest = hashlib.sha256()
            if self.truth is not None:
                for item in dataclasses.fields(self.truth):
                    name, value = item.name, getattr(self.truth, item.name)
                    digest.update(name.encode())
                    digest.update(np.ascontiguousarray(value).tobytes() if isinstance(value, np.ndarray)
                                  else repr(value).encode())
            self._truth_key = digest.hexdigest()
        return self._truth_key

    def kept_for_geometry(self, kind: str, digest: tuple, make):
        """``make()``, or its value kept from the last scene whose model draws the same ``digest``.

        For what MuJoCo renders from the geometry and the view alone (depth,
        segmentation): ``digest`` holds everything it is drawn from
        (:func:`bogie_sim.world.render`'s), an empty one is never kept.
        """
        if not digest:
            return make()
        return _last_of((kind, *digest), make)

    def new_data(self) -> mujoco.MjData:
        """Fresh ``MjData`` with the robot parked (:attr:`park_qpos`) and kinematics computed."""
        data = mujoco.MjData(self.model)
        data.qpos[:] = self.park_qpos
        mujoco.mj_forward(self.model, data)
        return data

    def recompile(self) -> None:
        """Recompile after editing :attr:`spec` (a marker, a material): model, labels, renderers.

        The parking pose is kept; geom ids may change, so labels are redone.
        """
        self.close()
        self.model = self.spec.compile()
        self.geom_labels = _geom_labels(self.model)

    def close(self) -> None:
        """Hand the renderers back for the next scene of this thread (:mod:`bogie_sim.world.renderers`).

        At most a couple stay alive, idle, per thread; ``renderers.free_idle()``
        frees them (GL contexts) at once.
        """
        from bogie_sim.world import renderers

        for renderer in self._renderers.values():
            renderers.give_back(renderer)
        self._renderers.clear()

    def __enter__(self) -> "Scene":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# ----------------------------------------------------- kept between scenes
# The last height field and parking pose, by what they are computed from:
# the trials of an appearance sweep share the geometry (same workpiece and
# seed under other light, finish or noise), and the height field with the
# distance maps it caches costs about a third of a 640x480 render.
_LAST: dict = {}


def _plates_key(plates) -> str:
    """A digest of the plates' vertices and faces: equal digests, equal geometry."""
    import hashlib

    digest = hashlib.sha256()
    for plate in plates:
        digest.update(plate.name.encode())
        digest.update(np.ascontiguousarray(plate.vertices_m, dtype=np.float64).tobytes())
        digest.update(np.ascontiguousarray(plate.faces, dtype=np.int64).tobytes())
    return digest.hexdigest()


def clear_kept() -> None:
    """Forget the kept height field and parking pose (the next scene computes its own)."""
    _LAST.clear()


def _kept_draw(key: tuple, rng: np.random.Generator, draw):
    """``draw()`` (which draws from ``rng``), or its value kept from the last call with the same key and state.

    The generator's state is part of the key (equal states, equal draws), and
    a kept value leaves ``rng`` where the draw left it: whatever the stream
    draws next is the same whether this value was drawn or kept.
    """
    import json

    def drawn():
        value = draw()
        return value, rng.bit_generator.state

    value, after = _last_of((*key, json.dumps(rng.bit_generator.state, sort_keys=True)), drawn)
    rng.bit_generator.state = after
    return value


def _last_of(key: tuple, make):
    """``make()``, or the value kept from the last call with the same key (one value per kind, ``key[0]``)."""
    kept = _LAST.get(key[0])
    if kept is not None and kept[0] == key:
        return kept[1]
    # Drop the old value before making the new (this frame's reference too): the peak memory stays one value's.
    del kept
    _LAST.pop(key[0], None)
    value = make()
    _LAST[key[0]] = (key, value)
    return value


# ------------------------------------------------------------------ seeding
def rng_streams(seed: int) -> dict[str, np.random.Generator]:
    """One generator per component, spawned from ``SeedSequence(seed)`` in :data:`RNG_STREAMS` order."""
    children = np.random.SeedSequence(int(seed)).spawn(len(RNG_STREAMS))
    return {name: np.random.default_rng(child) for name, child in zip(RNG_STREAMS, children)}


# ------------------------------------------------------------------ cameras
def _set_cameras(spec: mujoco.MjSpec, config: ExperimentConfig, cameras: dict) -> None:
    """Pose the fixed camera and give every camera its canvas field of view (:mod:`bogie_sim.world.cameras`)."""
    fixed = spec.camera("fixed")
    if fixed is None:
        raise ValueError("the scene model has no camera named 'fixed': add <camera name=\"fixed\"/> to models/workshop.xml")
    pos, xmat = fixed_camera_pose(config.camera)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, xmat.ravel())
    fixed.pos = pos
    fixed.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
    fixed.quat = quat
    for name, camera in cameras.items():
        element = spec.camera(name)
        if element is None:
            raise ValueError("hand_eye.enabled is true but the robot model has no camera named 'hand_eye'")
        # A render of the model is the canvas: the same focal length, wide enough for the lens.
        element.fovy = camera.mujoco_fovy_deg
    # Exactly the largest canvas: MuJoCo allocates (multisampled) offscreen
    # buffers of this size for every renderer of the model.
    spec.visual.global_.offwidth = max(c.canvas_size[0] for c in cameras.values())
    spec.visual.global_.offheight = max(c.canvas_size[1] for c in cameras.values())


# -------------------------------------------------------------------- light
def _light_mounts(spec: mujoco.MjSpec, config: ExperimentConfig) -> dict:
    """Where the cameras are, for lamps carried on them (``lighting.resolve_lighting``'s ``mounts``)."""
    pos, _ = fixed_camera_pose(config.camera)
    mounts = {"fixed_mm": tuple(pos / MM), "hand_eye": bool(config.hand_eye.enabled), "hand_eye_height_mm": 150.0}
    if config.hand_eye.enabled and spec.camera("hand_eye") is not None:
        # The torch tip works at the plate's top; the camera sits above it on the carriage.
        height = _hand_eye_height(spec)
        if height is not None:
            mounts["hand_eye_height_mm"] = height / MM
    return mounts


def _hand_eye_height(spec: mujoco.MjSpec) -> float | None:
    """Height of the hand-eye camera above the torch tip (metres), when both hang from one body."""
    camera, tip = spec.camera("hand_eye"), spec.site("torch_tip")
    if camera is None or tip is None or camera.parent.name != tip.parent.name:
        return None
    return float(camera.pos[2] - tip.pos[2])


def _set_lights(spec: mujoco.MjSpec, config: ExperimentConfig) -> None:
    lighting = resolve_lighting(config.lighting, config.camera.target_mm, _light_mounts(spec, config))
    # The model's own lamp only lights scene.xml when viewed on its own.
    for light in list(spec.lights):
        spec.delete(light)
    spec.visual.headlight.active = 1
    spec.visual.headlight.ambient = list(lighting.ambient)
    spec.visual.headlight.diffuse = [0.0, 0.0, 0.0]
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]
    # Spot shadows cover the whole cone, not the default 60 % of it; a
    # directional light's shadow box spans +-(extent * shadowclip) = +-0.75 m,
    # the table and no more, for ~0.4 mm shadow-map texels.
    spec.visual.map.shadowscale = 1.0
    spec.visual.map.shadowclip = 0.75 / max(float(spec.stat.extent), 1e-6)
    for index, light in enumerate(lighting.lights):
        direction = np.asarray(light.dir, dtype=float)
        if not np.linalg.norm(direction) > 0:
            raise ValueError(f"lighting.lights[{index}].dir must be a non-zero vector, got {light.dir}")
        parent = spec.worldbody
        pos, direction = np.asarray(light.pos_mm, dtype=float) * MM, direction / np.linalg.norm(direction)
        if light.mount == "hand_eye":
            camera = spec.camera("hand_eye")
            if camera is None or not config.hand_eye.enabled:
                raise ValueError(f"lighting.lights[{index}].mount = 'hand_eye' needs hand_eye.enabled = true")
            parent = camera.parent
            # The lamp's pose is given in the camera's frame: move it into the camera's body.
            rotation = np.zeros(9)
            mujoco.mju_quat2Mat(rotation, np.asarray(camera.quat, dtype=float))
            rotation = rotation.reshape(3, 3)
            pos, direction = np.asarray(camera.pos, dtype=float) + rotation @ pos, rotation @ direction
        diffuse, specular = light_colours(light)
        added = parent.add_light(
            name=f"light_{index}",
            pos=pos,
            dir=direction,
            type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL if light.directional else mujoco.mjtLightType.mjLIGHT_SPOT,
            diffuse=diffuse,
            specular=specular,
            castshadow=bool(light.castshadow),
            cutoff=float(light.cutoff_deg),
            exponent=float(light.spot_exponent),
            bulbradius=float(light.radius_mm) * MM,
        )
        if light.inverse_square and not light.directional:
            # OpenGL's attenuation 1 / (c0 + c1 d + c2 d^2), d in metres:
            # exactly `diffuse` at the reference distance, (r0 / r)^2 elsewhere.
            added.attenuation = [0.0, 0.0, 1.0 / (light.reference_distance_mm * MM) ** 2]


# ----------------------------------------------------------------- textures
def _snap(extent: tuple[float, float, float, float], texel: float) -> tuple[float, float, float, float]:
    """Grow an extent outwards to whole texels on a grid through the world origin."""
    xmin, ymin, xmax, ymax = extent
    return (
        np.floor(xmin / texel) * texel,
        np.floor(ymin / texel) * texel,
        np.ceil(xmax / texel) * texel,
        np.ceil(ymax / texel) * texel,
    )


def _add_texture(spec: mujoco.MjSpec, name: str, rgb: np.ndarray) -> None:
    height, width = rgb.shape[:2]
    texture = spec.add_texture(name=name, type=mujoco.mjtTexture.mjTEXTURE_2D, width=width, height=height,
                               nchannel=3)
    # Row 0 of the data is texture coordinate v = 0 (checked in tests/test_scene.py).
    texture.data = np.ascontiguousarray(rgb, dtype=np.uint8).tobytes()


def _add_material(spec: mujoco.MjSpec, name: str, finish, texture: str | None = None, rgba=(1, 1, 1, 1)) -> None:
    material = spec.add_material(name=name, rgba=list(rgba), **material_params(finish))
    if texture is not None:
        material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = texture


def _add_mesh(spec: mujoco.MjSpec, name: str, vertices: np.ndarray, faces: np.ndarray, texcoords: np.ndarray) -> None:
    mesh = spec.add_mesh(name=name)
    mesh.uservert = np.asarray(vertices, dtype=float).ravel().tolist()
    mesh.userface = np.asarray(faces, dtype=np.int64).ravel().tolist()
    mesh.usertexcoord = np.asarray(texcoords, dtype=float).ravel().tolist()
    # Shell inertia: the surface skins are flat (no volume), and the plates'
    # mass is irrelevant (static, visual only).
    mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL


# Faces whose normals differ by more than this are drawn with a crease (their
# shared vertices are split), so that a plate's flat top is not shaded with
# normals averaged into its walls.
CREASE_DEG = 20.0


def plate_render_mesh(plate: PlateMesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A plate mesh prepared for drawing: creased vertices and texture-plane coordinates.

    Faces are grouped by orientation (tops, bottoms, walls, slopes such as a
    chamfer) and vertices shared between groups are duplicated, so that
    MuJoCo's vertex normals are the top's +z on the top and the wall's on the
    wall, instead of a blend that darkens long cap triangles.

    Texture-plane coordinates (metres): tops, bottoms and slopes take their
    world ``(x, y)``, so the texture lies on the top at its physical scale.
    Walls are *unfolded* outwards about the plate's top: a wall vertex at
    depth ``d`` below the top maps to ``(x, y) + d * n`` with ``n`` its outward
    horizontal normal (averaged over its wall faces), so the gap's walls and
    a tee platband's faces show texture at its scale too, not streaks. At the
    top edge both mappings agree.

    Parameters
    ----------
    plate : PlateMesh

    Returns
    -------
    vertices : ndarray, shape (V', 3), float64
    faces : ndarray, shape (F, 3), int64
        Same faces and winding as ``plate.faces``, on the split vertices.
    plane_uv : ndarray, shape (V', 2), float64
    """
    vertices, faces = plate.vertices_m, np.asarray(plate.faces, dtype=np.int64)
    tri = vertices[faces]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # area-weighted
    unit_z = normals[:, 2] / np.maximum(np.linalg.norm(normals, axis=1), 1e-300)
    crease = np.cos(np.deg2rad(CREASE_DEG))
    group = np.full(len(faces), 3)  # 3: slope
    group[unit_z >= crease] = 0  # top
    group[unit_z <= -crease] = 1  # bottom
    group[np.abs(unit_z) <= np.sin(np.deg2rad(CREASE_DEG))] = 2  # wall
    new_index = {}
    out_faces = np.empty_like(faces)
    for f, (corners, g) in enumerate(zip(faces, group)):
        for k, v in enumerate(corners):
            out_faces[f, k] = new_index.setdefault((int(v), int(g)), len(new_index))
    keys = np.array(list(new_index), dtype=np.int64)
    out_vertices = vertices[keys[:, 0]]
    is_wall = keys[:, 1] == 2

    horizontal = np.zeros((len(keys), 2))
    wall_faces = group == 2
    for corner in range(3):
        np.add.at(horizontal, out_faces[wall_faces, corner], normals[wall_faces, :2])
    length = np.linalg.norm(horizontal, axis=1, keepdims=True)
    horizontal = np.divide(horizontal, length, out=np.zeros_like(horizontal), where=length > 0)
    depth = np.where(is_wall, vertices[:, 2].max() - out_vertices[:, 2], 0.0)
    plane_uv = out_vertices[:, :2] + depth[:, None] * horizontal
    return out_vertices, out_faces, plane_uv


def _texture_uv(points: np.ndarray, origin: tuple[float, float], rgb: np.ndarray, texel: float) -> np.ndarray:
    """Texture coordinates in [0, 1] of table-plane points (metres).

    ``rgb`` spans ``cols x rows`` texels of size ``texel`` from ``origin``
    (surface.py's convention: texel ``[i, j]`` centred at
    ``origin + ((j + 0.5), (i + 0.5)) * texel``); MuJoCo puts row 0 of the
    texture data at ``v = 0``.
    """
    rows, cols = rgb.shape[:2]
    return np.column_stack([(points[:, 0] - origin[0]) / (cols * texel), (points[:, 1] - origin[1]) / (rows * texel)])


def _add_plates(spec: mujoco.MjSpec, workpiece: Workpiece, config: ExperimentConfig, rng: np.random.Generator) -> None:
    """Core and platband: one texture each (drawn in plate order), material, visual-only mesh geom."""
    texel = config.surface.texel_mm * MM
    body = spec.worldbody.add_body(name="workpiece")
    meshes = [plate_render_mesh(plate) for plate in workpiece.plates]
    extents = [_snap((*(unfolded.min(axis=0) - texel), *(unfolded.max(axis=0) + texel)), texel)
               for _, _, unfolded in meshes]

    def textures():
        # Each plate its own finish (surface.core / surface.platband, else surface.plate), drawn in plate order.
        return [make_texture(config.surface, plate.name, extent, rng) for plate, extent in zip(workpiece.plates, extents)]

    # Kept for the next scene of the same plates, finish and seed (a sweep of the light).
    drawn = _kept_draw(("plate_textures", config.surface.model_dump_json(), tuple(p.name for p in workpiece.plates),
                        tuple(extents)), rng, textures)
    for plate, (vertices, faces, unfolded), extent, rgb in zip(workpiece.plates, meshes, extents, drawn):
        _add_texture(spec, f"{plate.name}_texture", rgb)
        _add_material(spec, f"{plate.name}_steel", part_finish(config.surface, plate.name),
                      texture=f"{plate.name}_texture")
        _add_mesh(spec, f"{plate.name}_mesh", vertices, faces, _texture_uv(unfolded, extent[:2], rgb, texel))
        body.add_geom(
            name=plate.name, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"{plate.name}_mesh",
            material=f"{plate.name}_steel", contype=0, conaffinity=0, group=2,
        )


def _footprint(config: ExperimentConfig, table_extent) -> tuple[float, float, float, float]:
    """Bounding box on the table of what the fixed camera's (pinhole canvas) image shows."""
    canvas = fixed_camera(config, canvas=True)
    w, h = canvas.width, canvas.height
    edge_u = np.linspace(-0.5, w - 0.5, 17)
    edge_v = np.linspace(-0.5, h - 0.5, 13)
    border = np.vstack([
        np.column_stack([edge_u, np.full_like(edge_u, -0.5)]),
        np.column_stack([edge_u, np.full_like(edge_u, h - 0.5)]),
        np.column_stack([np.full_like(edge_v, -0.5), edge_v]),
        np.column_stack([np.full_like(edge_v, w - 0.5), edge_v]),
    ])
    rays, pos = canvas.rays_world(border), canvas.centre_world
    xmin, ymin, xmax, ymax = table_extent
    going_down = rays[:, 2] < -1e-9
    if not going_down.all():
        return table_extent  # the view reaches the horizon: texture everything
    scale = -pos[2] / rays[:, 2]
    hits = pos[:2] + rays[:, :2] * scale[:, None]
    return (
        max(hits[:, 0].min(), xmin), max(hits[:, 1].min(), ymin),
        min(hits[:, 0].max(), xmax), min(hits[:, 1].max(), ymax),
    )


def _table_extent(spec: mujoco.MjSpec) -> tuple[float, float, float, float]:
    top = spec.geom("table_top")
    if top is None or spec.geom("table_surface") is None:
        raise ValueError("the scene model needs the geoms 'table_top' and 'table_surface' of models/table.xml")
    (cx, cy, _), (sx, sy, _) = top.pos, top.size
    return (cx - sx, cy - sy, cx + sx, cy + sy)


def _dress_table(spec: mujoco.MjSpec, workpiece: Workpiece, config: ExperimentConfig,
                 rng: np.random.Generator) -> tuple[float, float, float, float]:
    """Replace the plain ``table_surface`` by a textured skin over the visible area and a plain rim."""
    texel = config.surface.texel_mm * MM
    table = _table_extent(spec)
    view = _footprint(config, table)
    reach = TEXTURE_MARGIN_M + (HAND_EYE_REACH_M if config.hand_eye.enabled else 0.0)
    wx0, wy0, wx1, wy1 = workpiece.extent_m
    region = (min(view[0], wx0 - reach), min(view[1], wy0 - reach), max(view[2], wx1 + reach), max(view[3], wy1 + reach))
    region = _snap(region, texel)
    region = (max(region[0], table[0]), max(region[1], table[1]), min(region[2], table[2]), min(region[3], table[3]))
    # The table's texture ignores the plates' contrast: kept across a sweep of contrast and light.
    table_surface = config.surface.model_copy(update={"contrast": 0.0}).model_dump_json()
    rgb = _kept_draw(("table_texture", table_surface, region), rng,
                     lambda: make_texture(config.surface, "table", region, rng))
    rows, cols = rgb.shape[:2]
    region = (region[0], region[1], region[0] + cols * texel, region[1] + rows * texel)
    region = (region[0], region[1], min(region[2], table[2]), min(region[3], table[3]))

    spec.delete(spec.geom("table_surface"))
    body = spec.body("table")
    x0, y0, x1, y1 = region
    skin = np.array([[x0, y0, 0.0], [x1, y0, 0.0], [x1, y1, 0.0], [x0, y1, 0.0]])
    _add_texture(spec, "table_texture", rgb)
    _add_material(spec, "table_steel_textured", config.surface.table, texture="table_texture")
    uv = _texture_uv(skin, (x0, y0), rgb, texel)
    _add_mesh(spec, "table_skin_mesh", skin, np.array([[0, 1, 2], [0, 2, 3]]), uv)
    body.add_geom(name="table_skin", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="table_skin_mesh",
                  material="table_steel_textured", contype=0, conaffinity=0, group=2)

    # The rest of the top: the texture's mean colour, so the skin's edge does not stand out.
    tx0, ty0, tx1, ty1 = table
    if (x0, y0, x1, y1) != (tx0, ty0, tx1, ty1):
        outer = np.array([[tx0, ty0], [tx1, ty0], [tx1, ty1], [tx0, ty1]])
        inner = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
        vertices = np.column_stack([np.vstack([outer, inner]), np.zeros(8)])
        faces = []
        for i in range(4):
            j = (i + 1) % 4
            faces += [[i, j, 4 + j], [i, 4 + j, 4 + i]]
        mean = rgb.reshape(-1, 3).mean(axis=0) / 255.0
        _add_material(spec, "table_steel_plain", config.surface.table, rgba=(*mean, 1.0))
        _add_mesh(spec, "table_rim_mesh", vertices, np.array(faces), np.zeros((8, 2)))
        body.add_geom(name="table_rim", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="table_rim_mesh",
                      material="table_steel_plain", contype=0, conaffinity=0, group=2)
    return region


# ------------------------------------------------------------------- labels
def _geom_labels(model: mujoco.MjModel) -> np.ndarray:
    """Label of each geom: the table's body, the plates by name, the robot's bodies, else background."""
    labels = np.full(model.ngeom, LABELS["background"], dtype=np.uint8)
    table_id = model.body("table").id
    workpiece_id = model.body("workpiece").id
    for geom_id in range(model.ngeom):
        body = model.geom_bodyid[geom_id]
        root = model.body_rootid[body]
        name = model.geom(geom_id).name
        if root == table_id:
            labels[geom_id] = LABELS["table"]
        elif body == workpiece_id and name in ("core", "platband"):
            labels[geom_id] = LABELS[name]
        elif root != 0:  # any other tree hanging from the world is the robot
            labels[geom_id] = LABELS["robot"]
    return labels


# ------------------------------------------------------------------ parking
# Rays per image column / row cast to see whether the robot is in the fixed view.
PARK_RAYS = (96, 72)


def _view_rays(config: ExperimentConfig) -> tuple[np.ndarray, np.ndarray]:
    """Fixed camera centre and unit world rays through a grid over its (canvas) image."""
    canvas = fixed_camera(config, canvas=True)
    w, h = canvas.width, canvas.height
    u, v = np.meshgrid(np.linspace(-0.5, w - 0.5, PARK_RAYS[0]), np.linspace(-0.5, h - 0.5, PARK_RAYS[1]))
    return canvas.centre_world, canvas.rays_world(np.column_stack([u.ravel(), v.ravel()]))


def _park_qpos(model: mujoco.MjModel, labels: np.ndarray, config: ExperimentConfig) -> np.ndarray:
    """A robot pose that keeps the robot out of the fixed camera's image.

    Rays through a grid over the image (``mj_multiRay``, visible geom groups
    only) tell which geom each pixel sees first. The model's ``home``
    keyframe is used when no ray hits the robot; otherwise a grid over the
    robot's joint ranges is searched for the pose with the fewest robot hits,
    then the farthest from the view. Joints named ``<j>_motor`` (the drive
    side of a joint with backlash) are set equal to ``<j>``, so that the
    transmission starts without preload.
    """
    data = mujoco.MjData(model)
    origin, rays = _view_rays(config)
    count = len(rays)
    geom_ids = np.zeros(count, dtype=np.int32)
    distances = np.zeros(count)
    visible_groups = np.array([1, 1, 1, 0, 0, 0], dtype=np.uint8)
    is_robot = labels == LABELS["robot"]
    axis = rays[len(rays) // 2]

    def score(qpos: np.ndarray) -> tuple[float, float]:
        data.qpos[:] = qpos
        mujoco.mj_kinematics(model, data)
        mujoco.mj_multiRay(model, data, origin, rays.ravel(), visible_groups, 1, -1, geom_ids, distances, None,
                           count, 1e3)
        hit = geom_ids >= 0
        robot_hits = float(np.mean(hit & is_robot[np.maximum(geom_ids, 0)]))
        offsets = data.geom_xpos[is_robot] - origin
        off_axis = np.linalg.norm(offsets - np.outer(offsets @ axis, axis), axis=1)
        return robot_hits, -float(off_axis.min()) if len(off_axis) else 0.0

    names = [model.joint(j).name for j in range(model.njnt)]
    drive_of = {j: names.index(names[j][: -len("_motor")]) for j in range(model.njnt)
                if names[j].endswith("_motor") and names[j][: -len("_motor")] in names}
    candidates = []
    if model.nkey and "home" in [model.key(k).name for k in range(model.nkey)]:
        home = model.key("home").qpos.copy()
        if score(home)[0] == 0.0:
            return home
        candidates.append(home)
    free = [j for j in range(model.njnt) if j not in drive_of
            and int(model.jnt_type[j]) in (int(mujoco.mjtJoint.mjJNT_SLIDE), int(mujoco.mjtJoint.mjJNT_HINGE))]
    grids = []
    for j in free:
        lo, hi = model.jnt_range[j] if model.jnt_limited[j] else (-np.pi, np.pi)
        grids.append(np.linspace(lo, hi, PARK_GRID))
    if free:
        for values in np.stack(np.meshgrid(*grids, indexing="ij"), axis=-1).reshape(-1, len(free)):
            qpos = model.qpos0.copy()
            for j, value in zip(free, values):
                qpos[model.jnt_qposadr[j]] = value
            candidates.append(qpos)
    for motor, joint in drive_of.items():
        for qpos in candidates:
            qpos[model.jnt_qposadr[motor]] = qpos[model.jnt_qposadr[joint]]
    if not candidates:
        return model.qpos0.copy()
    return min(candidates, key=score).copy()


# -------------------------------------------------------------------- build
def build(config: ExperimentConfig, seed: int | None = None) -> Scene:
    """Compose and compile the scene of one trial.

    Parameters
    ----------
    config : ExperimentConfig
        Workpiece, surface, lighting, camera, hand-eye camera and robot model.
    seed : int, optional
        The trial's seed; ``None`` takes ``config.seed``.

    Returns
    -------
    Scene

    Raises
    ------
    ValueError
        When the workpiece, lighting or lens settings cannot be built (the
        message names the setting), or a model file lacks a required element.
    FileNotFoundError
        When the robot's scene file is missing from ``models/``.
    """
    if not isinstance(config, ExperimentConfig):
        raise TypeError(f"config must be an ExperimentConfig, got {type(config).__name__}")
    seed = config.seed if seed is None else int(seed)
    if seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed}")
    rngs = rng_streams(seed)
    workpiece = build_workpiece(config.workpiece, rngs["workpiece"])

    path = MODELS_DIR / SCENE_FILES[config.robot.model]
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no scene file for robot.model = {config.robot.model!r}")
    spec = mujoco.MjSpec.from_file(str(path))
    # A seam longer than the table (up to 2 m): a larger table and gantry travel.
    fit_workspace(spec, workpiece.extent_m)
    cameras = scene_cameras(config)
    _set_cameras(spec, config, cameras)
    _set_lights(spec, config)
    table_region = _dress_table(spec, workpiece, config, rngs["surface_table"])
    _add_plates(spec, workpiece, config, rngs["surface_plate"])
    model = spec.compile()

    labels = _geom_labels(model)
    return Scene(
        config=config,
        seed=seed,
        spec=spec,
        model=model,
        workpiece=workpiece,
        truth=workpiece.truth,
        cameras=list(cameras),
        geom_labels=labels,
        rng_sensor=rngs["sensor"],
        # The pose depends on what the rays can hit: the robot, the table's skin and the plates, and the camera.
        park_qpos=_last_of(("park", config.robot.model, config.camera.model_dump_json(), _plates_key(workpiece.plates),
                            tuple(map(float, table_region))), lambda: _park_qpos(model, labels, config)).copy(),
        camera_sizes={name: (c.width, c.height) for name, c in cameras.items()},
        scene_cameras=cameras,
        table_texture_extent_m=tuple(float(v) for v in table_region),
    )
