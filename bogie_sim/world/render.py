"""Offscreen rendering of a scene's camera: RGB, metric depth, per-pixel labels, CameraModel.

:func:`capture` renders one camera from the same scene update on a pinhole
canvas: depth and segmentation first, then colour as ``render.backend``
says. ``deferred`` (default): MuJoCo's albedo pass (lamps off, unit
ambient), lit per pixel by :mod:`bogie_sim.world.shading` with the sky view
factor of :mod:`bogie_sim.world.occlusion`; MuJoCo's own lit pass only where the
robot or background shows. ``classic``: MuJoCo's lit pass, with an
ambient-only pass whose light the occlusion takes away. All images are
then distorted through the lens (:func:`bogie_sim.world.sensor.lens_remap`:
bilinear for colour, nearest for depth and labels), the gap is labelled
analytically, and the sensor effects are applied
(:func:`bogie_sim.world.sensor.apply_sensor`).

Labels (:data:`bogie_sim.world.scene.LABELS`) come from MuJoCo's segmentation
render (geom id -> label through ``Scene.geom_labels``), except ``gap``:
a gap of 1 mm is often narrower than a pixel, so it is computed exactly from
the ground truth instead. A pixel is ``gap`` when part of its footprint
looks through the gap's opening at the seam plane (the polygon between the
visible core edge and the platband edge at ``z = truth.surface_z_m``) and
nothing nearer hides that opening (rendered depth). ``Frame.gap_coverage``
holds the fraction of the pixel that does, exactly (the opening projected
through the distorted :class:`CameraModel` and clipped to each pixel); so
the gap is one connected line at any resolution, and the pixel that the
ground-truth centreline projects into is always ``gap`` where it is
visible.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from bogie_sim.world import renderers
from bogie_sim.world.cameras import pose_from_data
from bogie_sim.world.sensor import apply_sensor
from bogie_sim.world.occlusion import occlusion_image, pixel_points, surface_walls
from bogie_sim.world.raster import shade_frame
from bogie_sim.world.shading import lamp_table, scene_lamps
from bogie_sim.config import CameraConfig
from bogie_sim.world.scene import LABELS, Scene
from pipeline.camera import CameraModel

__all__ = ["Frame", "capture", "gap_coverage", "renderer_for", "seam_in_view"]

# Something must be this much nearer than the gap's opening to hide it: far
# below the 10 mm of a plate or the torch, above the depth change across one
# pixel of a tilted plate top.
OCCLUSION_TOLERANCE_M = 0.005
# Coverage below this is rounding in the clipping, not gap.
COVERAGE_EPSILON = 1e-6


@dataclass
class Frame:
    """One camera image with its exact annotations.

    Attributes
    ----------
    name : str
        Camera name.
    rgb : ndarray, shape (H, W, 3), uint8
        After sensor effects: what the detector sees.
    rgb_clean : ndarray, shape (H, W, 3), uint8
        Before sensor effects (lens distortion applied).
    depth : ndarray, shape (H, W), float32
        Metres along the optical axis; ``inf`` where no geometry is hit.
    labels : ndarray, shape (H, W), uint8
        :data:`bogie_sim.world.scene.LABELS` per pixel.
    camera : CameraModel
        Matches ``rgb``, distortion included.
    gap_coverage : ndarray, shape (H, W), float32
        Fraction in [0, 1] of each pixel's footprint that sees into the gap
        (extension of the contract).
    seam_in_view : ndarray of bool, shape (N,)
        Per ground-truth centreline station: inside the image and not hidden
        (by a standing platband, the torch) from this camera.
    """

    name: str
    rgb: np.ndarray
    rgb_clean: np.ndarray
    depth: np.ndarray
    labels: np.ndarray
    camera: CameraModel
    gap_coverage: np.ndarray
    seam_in_view: np.ndarray | None = None


# --------------------------------------------------------------- renderers
def renderer_for(scene: Scene, width: int, height: int) -> mujoco.Renderer:
    """The scene's renderer for images of ``width x height``, kept until ``Scene.close()``.

    A ``mujoco.Renderer`` owns a GL context and its framebuffers: creating
    one per frame, or per trial, would cost more than rendering. The scene
    takes one over from an earlier scene of this thread when their contexts
    are laid out alike (:mod:`bogie_sim.world.renderers`), and
    ``Scene.close()`` hands it back for the next.
    """
    key = (id(scene.model), width, height)
    renderer = scene._renderers.get(key)
    if renderer is None:
        renderer = renderers.take(scene.model, width, height)
        scene._renderers[key] = renderer
    return renderer


def _render_option() -> mujoco.MjvOption:
    option = mujoco.MjvOption()
    # Sites (torch tip marker) are decoration, not scene content.
    option.sitegroup[:] = 0
    return option


# ------------------------------------------------------- ambient occlusion
def _render_pass(scene: Scene, renderer, data, cam_id: int, lamps: bool = True,
                 ambient: tuple[float, float, float] | None = None) -> np.ndarray:
    """One colour render of the canvas; ``lamps=False`` turns every lamp off, ``ambient`` replaces the ambient."""
    model = scene.model
    active = model.light_active.copy()
    saved_ambient = model.vis.headlight.ambient.copy()
    if not lamps:
        model.light_active[:] = 0
    if ambient is not None:
        model.vis.headlight.ambient[:] = ambient
    try:
        renderer.update_scene(data, camera=cam_id, scene_option=_render_option())
        return renderer.render()
    finally:
        model.light_active[:] = active
        model.vis.headlight.ambient[:] = saved_ambient


@dataclass(frozen=True)
class _SurfaceView:
    """What the deferred shader reads from the geometry and the view alone, for the pixels it lights.

    Which pixels see the table or a plate (``mask``), their world points,
    normals, sky view factors and geoms: the same for every light and finish
    of one workpiece, seed and view, so an appearance sweep computes them once
    (:meth:`Scene.kept_for_view`). Read only. The normals point up but on the
    walls, so only the walls' are kept (a 1280x960 frame's full (N, 3) array
    is 30 MB of a worker's memory): the shader takes up for the others.
    """

    mask: np.ndarray  # (H, W) bool
    points: np.ndarray  # (N, 3) float64, metres
    walls: np.ndarray  # (W,) indices into points
    wall_normals: np.ndarray  # (W, 3) float64
    sky: np.ndarray  # (N,) float32
    geoms: np.ndarray  # (N,) geom ids


def _surface_view(scene: Scene, canvas, depth, labels, geom_ids) -> _SurfaceView:
    field = scene.height_field()
    mask = np.isin(labels, (LABELS["table"], LABELS["core"], LABELS["platband"])) & np.isfinite(depth)
    # The big per-pixel arrays are dropped as soon as they are used: a 1280x960 frame's (H, W, 3)
    # float64 points alone are 30 MB, and a worker's peak memory is the sum of what is alive at once.
    every_point = pixel_points(canvas, depth)
    if scene.config.render.ambient_occlusion:
        # Not kept as an image: the view keeps the surface's share.
        sky = occlusion_image(canvas, depth, field, scene.config.render.occlusion_azimuths, points=every_point,
                              seam_xy=scene.truth.centreline_m[:, :2] if scene.truth is not None else None)[mask]
    else:
        sky = np.ones(int(mask.sum()), np.float32)
    points = every_point[mask]
    del every_point
    walls, wall_normals = surface_walls(points, field)
    view = _SurfaceView(mask, points, walls, wall_normals, sky, geom_ids[mask])
    for array in (view.mask, view.points, view.walls, view.wall_normals, view.sky, view.geoms):
        array.flags.writeable = False
    # The field's blur served the walls' normals; as large as the field, it is made again for another view.
    field.release_smoothed()
    return view


def _deferred(scene: Scene, renderer, data, cam_id, canvas, depth, labels, geom_ids, digest=()) -> np.ndarray:
    """The ``deferred`` backend: MuJoCo's albedo, lit per pixel by :func:`bogie_sim.world.shading.shade`.

    ``digest``: the geometry's (:func:`_geometry_digest`), which decides the
    labels and geoms the kept surface view was made from.
    """
    model = scene.model
    field = scene.height_field()
    options = scene.config.render
    surface = scene.kept_for_view("deferred_surface", canvas, depth,
                                  lambda: _surface_view(scene, canvas, depth, labels, geom_ids),
                                  scene.height_field_key, options.ambient_occlusion, options.occlusion_azimuths,
                                  *digest, depth_key=digest[0] if digest else None)
    # MuJoCo's own lighting only where the height field does not reach (robot, background).
    if (~surface.mask & np.isfinite(depth)).any():
        rgb = _render_pass(scene, renderer, data, cam_id)
    else:
        rgb = np.zeros((*depth.shape, 3), np.uint8)
    albedo = _render_pass(scene, renderer, data, cam_id, lamps=False, ambient=(1.0, 1.0, 1.0))
    # Each geom's material as the shader reads it (MuJoCo's 0.5 where a geom has none), per point in C.
    material = model.geom_matid
    has_material = material >= 0
    if model.nmat:
        specular = np.where(has_material, model.mat_specular[np.maximum(material, 0)], 0.5)
        shininess = np.where(has_material, model.mat_shininess[np.maximum(material, 0)], 0.5)
    else:
        specular = shininess = np.full(model.ngeom, 0.5, np.float32)
    camera_pos = -canvas.R.T @ canvas.t
    lamps = lamp_table(scene_lamps(model, data))
    # Each point is lit alone, in C (no per-lamp temporaries), from its pixel of the albedo pass straight into
    # the frame's 8 bits: rint(colour * 255) clipped. MuJoCo's own pixels stay as rendered: through float32
    # (x / 255 * 255, rounded) they came back to the same byte.
    shade_frame(albedo, np.flatnonzero(surface.mask), surface.points, surface.walls, surface.wall_normals,
                surface.sky, surface.geoms, specular, shininess, model.vis.headlight.ambient, lamps, camera_pos,
                field, out=rgb)
    return rgb


def _sky(scene: Scene, canvas, depth: np.ndarray, points: np.ndarray | None = None) -> np.ndarray:
    """The sky view factor of each pixel (:func:`occlusion_image`), kept for the scene's next trial of this view."""
    field = scene.height_field()
    azimuths = scene.config.render.occlusion_azimuths
    # The field is in the key by its own key: it spans the textured table, which the camera and texel decide.
    return scene.kept_for_view("sky", canvas, depth, lambda: occlusion_image(
        canvas, depth, field, azimuths, points=points,
        seam_xy=scene.truth.centreline_m[:, :2] if scene.truth is not None else None),
        scene.height_field_key, azimuths)


def _occlude_ambient(rgb: np.ndarray, ambient: np.ndarray, sky: np.ndarray) -> np.ndarray:
    """``rgb - (1 - F) * ambient``: the ambient light reaches a point in proportion to its sky view factor."""
    lit = rgb.astype(np.float32) - ambient.astype(np.float32) * (1.0 - sky)[..., None]
    return np.clip(np.rint(lit), 0, 255).astype(np.uint8)


# --------------------------------------------------------------------- gap
def _clip(polygons: np.ndarray, counts: np.ndarray, axis: int, bound: np.ndarray, keep_below: bool):
    """Clip each polygon to one side of the line ``x[axis] = bound`` (Sutherland-Hodgman, vectorised).

    ``polygons`` is (P, M, 2) with the first ``counts[p]`` vertices used; the
    result has room for one more vertex per polygon.
    """
    rows = np.arange(len(polygons))
    out = np.zeros((len(polygons), polygons.shape[1] + 1, 2))
    out_counts = np.zeros(len(polygons), dtype=np.int64)

    def inside(v):
        return v[:, axis] <= bound if keep_below else v[:, axis] >= bound

    for i in range(polygons.shape[1]):
        valid = i < counts
        a = polygons[:, i]
        b = polygons[rows, np.where(i + 1 < counts, i + 1, 0)]
        in_a, in_b = inside(a), inside(b)
        keep = valid & in_a
        out[rows[keep], out_counts[keep]] = a[keep]
        out_counts += keep
        cross = valid & (in_a != in_b)
        a_c, b_c = a[cross], b[cross]
        # An edge that crosses the line is never parallel to it: no division by 0.
        t = (bound[cross] - a_c[:, axis]) / (b_c[:, axis] - a_c[:, axis])
        out[rows[cross], out_counts[cross]] = a_c + t[:, None] * (b_c - a_c)
        out_counts += cross
    return out, out_counts


def _polygon_area(polygons: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Absolute shoelace area of each (padded) polygon."""
    rows = np.arange(len(polygons))
    area = np.zeros(len(polygons))
    for i in range(polygons.shape[1]):
        valid = i < counts
        a = polygons[:, i]
        b = polygons[rows, np.where(i + 1 < counts, i + 1, 0)]
        area += np.where(valid, a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0], 0.0)
    return 0.5 * np.abs(area)


def gap_coverage(camera: CameraModel, truth, depth: np.ndarray | None = None) -> np.ndarray:
    """Fraction of each pixel that looks into the gap, computed exactly by polygon clipping.

    The gap's opening at ``z = truth.surface_z_m`` is the strip between
    ``truth.core_edge_m`` and ``truth.platband_edge_m`` (matching stations
    along the seam, <= 1 mm apart): the union of the quads between
    consecutive stations. Each quad is projected through ``camera``
    (distortion included; its edges are short enough to stay straight in the
    image to far below a thousandth of a pixel) and clipped against the
    square of every pixel it touches; the areas add up per pixel.

    Parameters
    ----------
    camera : CameraModel
        The image's camera, distortion included.
    truth : GroundTruth or None
        None (a seam-free scene): no gap, the coverage is 0 everywhere.
    depth : ndarray, shape (H, W), optional
        Rendered depth along the optical axis; where it is nearer than the
        opening by more than :data:`OCCLUSION_TOLERANCE_M`, something (the
        torch, a tee platband) hides the gap and the coverage is 0.

    Returns
    -------
    ndarray, shape (H, W), float32
        Values in [0, 1].
    """
    h, w = camera.height, camera.width
    coverage = np.zeros((h, w), np.float32)
    if truth is None:
        return coverage
    z = float(truth.surface_z_m)
    left = np.asarray(truth.core_edge_m, dtype=float)[:, :2]
    right = np.asarray(truth.platband_edge_m, dtype=float)[:, :2]
    if len(left) < 2:
        return coverage
    corners = np.stack([left[:-1], left[1:], right[1:], right[:-1]], axis=1)  # (Q, 4, 2)
    world = np.concatenate([corners.reshape(-1, 2), np.full((corners.size // 2, 1), z)], axis=1)
    in_front = (world @ camera.R.T + camera.t)[:, 2].reshape(-1, 4).min(axis=1) > 0
    quads = camera.project(world).reshape(-1, 4, 2)[in_front]
    if len(quads) == 0:
        return coverage
    # Every (quad, pixel) pair whose bounding boxes meet; pixel j spans [j - 0.5, j + 0.5].
    lo = np.floor(quads.min(axis=1) + 0.5).astype(np.int64)
    hi = np.floor(quads.max(axis=1) + 0.5).astype(np.int64)
    lo = np.maximum(lo, 0)
    hi = np.minimum(hi, [w - 1, h - 1])
    spans = np.maximum(hi - lo + 1, 0)
    per_quad = spans[:, 0] * spans[:, 1]
    quad_of = np.repeat(np.arange(len(quads)), per_quad)
    if len(quad_of) == 0:
        return coverage
    offset = np.arange(len(quad_of)) - np.repeat(np.cumsum(per_quad) - per_quad, per_quad)
    pu = lo[quad_of, 0] + offset % spans[quad_of, 0]
    pv = lo[quad_of, 1] + offset // spans[quad_of, 0]

    polygons = np.zeros((len(quad_of), 4, 2))
    polygons[:] = quads[quad_of]
    counts = np.full(len(quad_of), 4)
    for axis, centre in ((0, pu), (1, pv)):
        polygons, counts = _clip(polygons, counts, axis, centre - 0.5, keep_below=False)
        polygons, counts = _clip(polygons, counts, axis, centre + 0.5, keep_below=True)
    area = _polygon_area(polygons, counts)
    np.add.at(coverage, (pv, pu), area.astype(np.float32))
    np.clip(coverage, 0.0, 1.0, out=coverage)

    if depth is not None:
        vs, us = np.nonzero(coverage)
        centres = camera.pixel_to_plane(np.column_stack([us, vs]).astype(float), z)
        opening_depth = (centres @ camera.R.T + camera.t)[:, 2]
        hidden = ~(depth[vs, us] >= opening_depth - OCCLUSION_TOLERANCE_M)  # NaN: a ray missing the plane
        coverage[vs[hidden], us[hidden]] = 0.0
    return coverage


def seam_in_view(camera: CameraModel, truth, depth: np.ndarray) -> np.ndarray:
    """Which centreline stations the image shows: inside the frame, in front, and not hidden.

    A station is hidden when the rendered depth at its pixel is nearer than
    the station by more than :data:`OCCLUSION_TOLERANCE_M` (something stands
    between it and the camera). A seam-free scene (``truth`` None) has no stations.
    """
    if truth is None:
        return np.zeros(0, bool)
    points = np.asarray(truth.centreline_m, dtype=float)
    in_front = (points @ camera.R.T + camera.t)[:, 2] > 0
    uv = camera.project(points)
    inside = in_front & (uv[:, 0] >= 0) & (uv[:, 1] >= 0) & (uv[:, 0] <= camera.width - 1) \
        & (uv[:, 1] <= camera.height - 1)
    visible = np.zeros(len(points), bool)
    if inside.any():
        pixel = np.rint(uv[inside]).astype(np.int64)
        station_depth = (points[inside] @ camera.R.T + camera.t)[:, 2]
        visible[inside] = depth[pixel[:, 1], pixel[:, 0]] >= station_depth - OCCLUSION_TOLERANCE_M
    return visible


# ----------------------------------------------------------------- capture
def _depth_and_segmentation(renderer) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The depth (float32, ``inf`` where nothing is hit), geom id (0 elsewhere) and is-a-geom of each canvas pixel
    (``renderer``: a :class:`bogie_sim.world.renderers.ReusableRenderer`, as :func:`renderer_for` gives).

    Read only, by every scene that takes them over.
    """
    segmentation, depth = renderer.segmentation_and_depth()  # one frame drawn for both (renderer_for's)
    is_geom = segmentation[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)
    geom_ids = np.where(is_geom, segmentation[..., 0], 0)
    depth = np.where(segmentation[..., 0] >= 0, depth, np.inf).astype(np.float32)
    for array in (depth, geom_ids, is_geom):
        array.flags.writeable = False
    return depth, geom_ids, is_geom


def _geometry_digest(model: mujoco.MjModel, data: mujoco.MjData, cam_id: int, renderer) -> tuple:
    """What MuJoCo's depth and segmentation passes draw from: every geom's shape, pose and visibility, the meshes,
    the camera and the depth range; ``()`` (never kept) for a model with parts drawn from more (flex, skin,
    height field, spatial tendon).

    Light, textures and material colours are not in it: they change the colour passes only.
    """
    if model.nflex or model.nskin or model.nhfield or (model.ntendon and np.any(data.ten_wrapnum)):
        return ()
    import hashlib

    digest = hashlib.sha256()
    visible = model.geom_rgba[:, 3] * np.where(model.geom_matid >= 0, model.mat_rgba[model.geom_matid, 3], 1.0)
    arrays = (model.geom_type, model.geom_size, model.geom_dataid, model.geom_group, visible, data.geom_xpos,
              data.geom_xmat, model.mesh_vert, model.mesh_face, model.mesh_vertadr, model.mesh_faceadr,
              data.cam_xpos[cam_id], data.cam_xmat[cam_id], model.cam_fovy[cam_id], model.cam_projection[cam_id],
              model.cam_intrinsic[cam_id], model.cam_sensorsize[cam_id], model.cam_resolution[cam_id],
              np.array([model.stat.extent, model.vis.map.znear, model.vis.map.zfar, renderer.width, renderer.height,
                        cam_id], dtype=np.float64))
    for array in arrays:
        digest.update(np.ascontiguousarray(array).tobytes())
    return (digest.hexdigest(),)


def _scene_camera(scene: Scene, camera: str):
    if camera not in scene.scene_cameras:
        raise ValueError(
            f"camera {camera!r} is not rendered in this scene; it has {scene.cameras}"
            + (" (set hand_eye.enabled = true for the hand-eye camera)" if camera == "hand_eye" else "")
        )
    return scene.scene_cameras[camera]


def capture(
    scene: Scene,
    camera: str = "fixed",
    data: mujoco.MjData | None = None,
    sensor: CameraConfig | None = None,
) -> Frame:
    """Render one camera of a scene with its depth, labels and camera model.

    Parameters
    ----------
    scene : Scene
        From :func:`bogie_sim.world.scene.build`.
    camera : str
        ``"fixed"`` or ``"hand_eye"`` (when enabled).
    data : mujoco.MjData, optional
        The robot's state to render; ``None`` parks the robot out of the fixed
        camera's view (``scene.new_data()``). Its kinematics are recomputed
        (``mj_forward``), which leaves the state itself untouched.
    sensor : CameraConfig, optional
        Lens distortion and sensor effects; ``None`` takes
        ``scene.config.camera`` (the same sensor on both cameras).

    Returns
    -------
    Frame
        Noise is drawn from ``scene.rng_sensor``: the same scene, seed and
        sequence of captures give the same bytes.
    """
    scene_camera = _scene_camera(scene, camera)
    sensor = scene.config.camera if sensor is None else sensor
    if sensor.distortion != scene.config.camera.distortion:
        raise ValueError("capture: sensor.distortion differs from the scene's lens (camera.distortion); the lens "
                         "is part of the scene: build the scene with it")
    lens = scene_camera.lens
    model = scene.model
    cam_id = model.camera(camera).id
    if data is None:
        data = scene.new_data()
    else:
        mujoco.mj_forward(model, data)
    # MuJoCo's camera renders the canvas (scene.build set its fovy): same focal length, larger.
    renderer = renderer_for(scene, *scene_camera.canvas_size)
    renderer.update_scene(data, camera=cam_id, scene_option=_render_option())
    # Depth and segmentation follow the geometry and the view alone: the trials of an appearance
    # sweep (other light, finish, noise) take them over from the last scene instead of two passes.
    digest = _geometry_digest(model, data, cam_id, renderer)
    depth, geom_ids, is_geom = scene.kept_for_geometry(
        "depth_segmentation", digest, lambda: _depth_and_segmentation(renderer))
    depth = depth.copy()  # the frame's own, writable as before; the kept one stays as rendered
    labels = np.where(is_geom, scene.geom_labels[geom_ids], LABELS["background"]).astype(np.uint8)
    pose = pose_from_data(model, data, camera)
    canvas = scene_camera.canvas_at(*pose)
    options = scene.config.render
    if options.backend == "deferred":
        rgb = _deferred(scene, renderer, data, cam_id, canvas, depth, labels, geom_ids, digest)
    else:
        rgb = _render_pass(scene, renderer, data, cam_id)
        if options.ambient_occlusion and np.any(model.vis.headlight.ambient > 0):
            ambient = _render_pass(scene, renderer, data, cam_id, lamps=False)
            sky = _sky(scene, canvas, depth)
            rgb = _occlude_ambient(rgb, ambient, sky)

    rgb_clean = lens.apply(rgb)
    depth = lens.apply(depth, nearest=True)
    labels = lens.apply(labels, nearest=True)

    cam = scene_camera.at(*pose)
    # A copy: the labels below and the frame's own array must not change the kept one.
    # The depth is the geometry's pass (its digest) through this camera's lens: the digest stands for its bytes.
    coverage = scene.kept_for_view("gap_coverage", cam, depth, lambda: gap_coverage(cam, scene.truth, depth),
                                   depth_key=digest[0] if digest else None).copy()
    seen_through = np.isin(labels, (LABELS["table"], LABELS["core"], LABELS["platband"]))
    labels[(coverage > COVERAGE_EPSILON) & seen_through] = LABELS["gap"]
    coverage[~seen_through] = 0.0

    return Frame(
        name=camera,
        rgb=apply_sensor(rgb_clean, sensor, scene.rng_sensor, pattern_seed=scene.seed * 4 + (camera == "hand_eye")),
        rgb_clean=rgb_clean,
        depth=depth,
        labels=labels,
        camera=cam,
        gap_coverage=coverage,
        seam_in_view=seam_in_view(cam, scene.truth, depth),
    )
