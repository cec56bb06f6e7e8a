"""Ambient occlusion from the workpiece's exact geometry: how much sky each visible point sees.

MuJoCo's classic renderer lights every surface with the full ambient term,
so the floor of a 1.5 mm slot through 10 mm plate renders as bright as open
plate. In a shop the ambient part of the light (diffuse light from the
ceiling, walls and windows: a sky) reaches that floor only through the
slot's opening: its *sky view factor* is ``sin(atan(w / 2d))`` in the middle
of the floor, 0.075 for ``w = 1.5, d = 10`` mm. This module computes that
factor for every pixel a camera sees, from the geometry the testbed knows
exactly, and :func:`bogie_sim.world.render.capture` scales the ambient part of
the image by it.

Model
-----
Table, core and platband form a *height field*: every wall is vertical and
nothing overhangs, so the scene is ``z = h(x, y)`` (:func:`height_field`,
rasterised from the plates' top faces). For a point ``p`` with normal ``n``
under a uniform sky of radiance ``L``, the irradiance is ``pi L F`` with

``F = (1 / pi) * integral over the visible sky of (n . w) dw``.

Along each azimuth ``phi`` the sky is hidden below the horizon elevation
``e(phi) = max_r atan((h(p + r u) - z) / r)`` (horizon-based ambient
occlusion, here on the exact height field instead of a depth buffer). With
``K`` azimuths:

- a horizontal (up-facing) point: ``F = mean_phi cos^2 e(phi)``;
- a vertical wall with outward horizontal normal at azimuth ``phi_n``:
  ``F = (2 / K) * sum over the front half of cos(phi - phi_n) *
  (pi / 4 - e / 2 - sin(2 e) / 4)`` (0.5 for a wall with nothing in front).

For a long slot these give the 2-D results ``F = (sin a2 - sin a1) / 2``
that the tests check (floor: ``sin(atan((w - x) / d)) / 2 + sin(atan(x / d))
/ 2``; wall at depth ``s``: ``(1 - s / sqrt(s^2 + w^2)) / 2``).

Light reflected between the walls (steel's albedo is ~0.4, so the second
bounce adds roughly ``0.4 (1 - F) F_wall``) is left out: the gap renders
slightly darker than a real one. The direct light of lamps is occluded by
MuJoCo's shadow maps, not here.
"""

from __future__ import annotations

import cv2
import numpy as np

__all__ = [
    "HeightField",
    "height_field",
    "sky_view_factor",
    "pixel_points",
    "surface_normals",
    "surface_walls",
    "occlusion_image",
    "slot_floor_view_factor",
    "slot_wall_view_factor",
]

# Height-field cell: fine enough to resolve the narrowest gap (0.5 mm) with
# several cells, coarse enough to stay tens of megabytes over a table view.
CELL_M = 1e-4
# Finer cells where the gap is narrow: at least this many across it.
CELLS_ACROSS_GAP = 5
# The horizon search reaches this many times the tallest part: beyond
# 4 heights a wall hides under 1.5 % of the sky of a point on the floor.
REACH_HEIGHTS = 4.0
# The horizon search's shortest step, relative to the distance reached: a
# wall thinner than 5 % of its distance may be stepped over (it would hide
# about 1 % of the sky there).
MIN_STEP_RELATIVE = 0.05
# Up-facing points at least this far from anything taller take their factor
# from a grid of FAR_GRID_M, sampled at half the azimuths: there it changes
# by under 4 % per mm, smoothly in azimuth and across the grid.
NEAR_M = 4e-3
FAR_GRID_M = 2e-3
# A point within this height of the field's surface under it lies on a top
# or the floor (normal up); otherwise it is on a wall. Above the depth
# buffer's error at the camera distances used, below a plate's thickness.
ON_SURFACE_M = 6e-4


class HeightField:
    """A height map ``z = h(x, y)`` on a regular grid.

    Attributes
    ----------
    heights : ndarray, shape (rows, cols), float32
        Metres; row index grows with y, column index with x.
    origin : (float, float)
        World ``(x, y)`` of the centre of cell ``[0, 0]``, metres.
    cell : float
        Cell size, metres.

    ``levels``, when the maker of the grid knows them, are its distinct
    heights (ascending), so that they need not be sorted out of the grid.
    """

    def __init__(self, heights: np.ndarray, origin: tuple[float, float], cell: float,
                 levels: np.ndarray | None = None):
        self.heights = np.ascontiguousarray(heights, dtype=np.float32)
        self.origin = (float(origin[0]), float(origin[1]))
        self.cell = float(cell)
        self._distances = {}
        self._stack = None
        self._far = {}
        self._smooth = None
        self._levels = None if levels is None else np.asarray(levels, np.float32)

    def distinct_levels(self) -> np.ndarray:
        """The distinct heights of the grid, ascending (``np.unique(heights)``), found once."""
        if self._levels is None:
            self._levels = np.unique(self.heights)
        return self._levels

    def smoothed(self) -> np.ndarray:
        """The heights blurred over a few cells (sigma 2 cells), made once: walls' normals come from it."""
        if self._smooth is None:
            self._smooth = cv2.GaussianBlur(self.heights, (0, 0), 2.0)
        return self._smooth

    def release_smoothed(self) -> None:
        """Let the blur go (a worker's memory): :meth:`smoothed` makes it again when asked."""
        self._smooth = None

    def distance_to(self, level: float) -> np.ndarray:
        """Distance (metres) from each cell to the nearest cell at least ``level`` high, made once per level.

        A level of the field (above the table) is a row of :meth:`level_distances`' stack, not a copy of it.
        """
        key = float(level)
        if key not in self._distances and self._stack is None and level > 0:
            self.level_distances()
        if key not in self._distances:
            self._distances[key] = self._distance_map(level)
        return self._distances[key]

    def _distance_map(self, level: float, out: np.ndarray | None = None) -> np.ndarray:
        taller = (self.heights >= level).astype(np.uint8)
        return np.multiply(cv2.distanceTransform(1 - taller, cv2.DIST_L2, 5), np.float32(self.cell), out=out)

    def clearance(self, xy: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Distance from points at heights ``z`` to the nearest cell taller than them (inf: none)."""
        levels, distances = self.level_distances()
        cols = np.clip(np.rint((xy[:, 0] - self.origin[0]) / self.cell).astype(np.int64), 0, self.heights.shape[1] - 1)
        rows = np.clip(np.rint((xy[:, 1] - self.origin[1]) / self.cell).astype(np.int64), 0, self.heights.shape[0] - 1)
        clear = np.full(len(xy), np.inf)
        for index, level in enumerate(levels):
            above = z < level - ON_SURFACE_M
            clear[above] = np.minimum(clear[above], distances[index, rows[above], cols[above]])
        return clear

    def far_view_factor(self, xy: np.ndarray, z: np.ndarray, azimuths: int) -> np.ndarray:
        """Sky view factor of up-facing points far from walls, from a coarse grid made once.

        Nodes every :data:`FAR_GRID_M` hold the factor of the surface at
        their own height, where they are at least ``NEAR_M - 1.5 grid``
        clear of anything taller; a point takes the bilinear value of its
        four nodes when all four lie at its height, else ``NaN`` (compute
        it exactly).
        """
        key = int(azimuths)
        if key not in self._far:
            self._far[key] = self._far_grid(key)
        if len(xy) > _FAR_CHUNK:
            # Point by point: in chunks, a dozen float64 temporaries of a chunk at a time, not of a frame.
            return np.concatenate([self.far_view_factor(xy[i:i + _FAR_CHUNK], z[i:i + _FAR_CHUNK], azimuths)
                                   for i in range(0, len(xy), _FAR_CHUNK)])
        grid, grid_heights, step = self._far[key]
        gx = (xy[:, 0] - self.origin[0]) / step
        gy = (xy[:, 1] - self.origin[1]) / step
        j0 = np.clip(np.floor(gx).astype(np.int64), 0, grid.shape[1] - 2)
        i0 = np.clip(np.floor(gy).astype(np.int64), 0, grid.shape[0] - 2)
        fx, fy = np.clip(gx - j0, 0, 1), np.clip(gy - i0, 0, 1)
        out = np.zeros(len(xy))
        ok = np.ones(len(xy), bool)
        for di, dj, weight in ((0, 0, (1 - fx) * (1 - fy)), (0, 1, fx * (1 - fy)), (1, 0, (1 - fx) * fy),
                               (1, 1, fx * fy)):
            value = grid[i0 + di, j0 + dj]
            ok &= np.isfinite(value) & (np.abs(grid_heights[i0 + di, j0 + dj] - z) <= ON_SURFACE_M)
            out += weight * np.nan_to_num(value)
        return np.where(ok, out, np.nan).astype(np.float32)

    def _far_grid(self, azimuths: int):
        step = max(FAR_GRID_M, self.cell)
        rows = int(np.floor((self.heights.shape[0] - 1) * self.cell / step)) + 1
        cols = int(np.floor((self.heights.shape[1] - 1) * self.cell / step)) + 1
        gx, gy = np.meshgrid(np.arange(cols) * step + self.origin[0], np.arange(rows) * step + self.origin[1])
        xy = np.column_stack([gx.ravel(), gy.ravel()])
        z = self.sample(xy).astype(np.float64)
        clear = self.clearance(xy, z)
        top = float(self.heights.max())
        reach = REACH_HEIGHTS * max(top, self.cell)
        values = np.full(len(xy), np.nan)
        values[clear >= reach] = 1.0
        todo = np.nonzero((clear < reach) & (clear >= NEAR_M - 1.5 * step))[0]
        if len(todo):
            points = np.column_stack([xy[todo], z[todo]])
            values[todo] = sky_view_factor(points, self, max(azimuths // 2, 8), reach, None, clear[todo])
        return values.reshape(rows, cols), z.reshape(rows, cols), step

    def level_distances(self) -> tuple[np.ndarray, np.ndarray]:
        """The distinct heights above the table and, per height, the distance to the nearest cell that high.

        Returns
        -------
        levels : ndarray, shape (L,), float32, ascending
        distances : ndarray, shape (L, rows, cols), float32, metres
        """
        if self._stack is None:
            levels = self.distinct_levels()
            levels = levels[levels > 0].astype(np.float32)
            # Each level's map made in place in the stack, which distance_to hands out: one copy of each.
            stack = np.empty((len(levels), *self.heights.shape), np.float32)
            for index, level in enumerate(levels):
                self._distances[float(level)] = self._distance_map(level, out=stack[index])
            self._stack = (levels, stack)
        return self._stack

    def sample(self, xy: np.ndarray) -> np.ndarray:
        """Height at world points ``(N, 2)`` (nearest cell; 0 outside the grid)."""
        if len(xy) > _FAR_CHUNK:
            # Point by point: in chunks, so that a frame's points need no frame-sized index arrays.
            return np.concatenate([self.sample(xy[i:i + _FAR_CHUNK]) for i in range(0, len(xy), _FAR_CHUNK)])
        cols = np.rint((xy[:, 0] - self.origin[0]) / self.cell).astype(np.int64)
        rows = np.rint((xy[:, 1] - self.origin[1]) / self.cell).astype(np.int64)
        inside = (rows >= 0) & (rows < self.heights.shape[0]) & (cols >= 0) & (cols < self.heights.shape[1])
        out = np.zeros(len(xy), np.float32)
        out[inside] = self.heights[rows[inside], cols[inside]]
        return out


#: Points looked up at a time by HeightField.sample and far_view_factor.
_FAR_CHUNK = 1 << 16

#: Cells around a level's faces that its 3-cell closing may touch (1), with room to spare.
_BOX_MARGIN = 3


def height_field(plates, extent_m: tuple[float, float, float, float], cell: float = CELL_M) -> HeightField:
    """Rasterise the plates' upward faces into a height field over ``extent_m``.

    Parameters
    ----------
    plates : sequence of PlateMesh
        Closed meshes in world metres (``bogie_sim.world.workpiece``); the table
        top is ``z = 0``.
    extent_m : (xmin, ymin, xmax, ymax)
    cell : float
        Cell size, metres.

    Returns
    -------
    HeightField
        Each cell holds the highest upward face over its centre (a
        chamfer's slope takes its mean height: it spans a millimetre or two).
    """
    xmin, ymin, xmax, ymax = extent_m
    cols = int(np.ceil((xmax - xmin) / cell)) + 1
    rows = int(np.ceil((ymax - ymin) / cell)) + 1
    heights = np.zeros((rows, cols), np.float32)
    shift = 4  # sub-cell precision of cv2.fillPoly's vertices
    drawn_levels = []
    for plate in plates:
        vertices = np.asarray(plate.vertices_m, dtype=float)
        faces = np.asarray(plate.faces, dtype=np.int64)
        tri = vertices[faces]
        normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        up = normal[:, 2] > 0.2 * np.linalg.norm(normal, axis=1)
        levels = np.round(tri[up, :, 2].mean(axis=1), 6)
        for level in np.unique(levels):
            chosen = tri[up][levels == level][:, :, :2]
            pixels = np.rint(((chosen - (xmin, ymin)) / cell) * (1 << shift)).astype(np.int32)
            # Only the faces' box (and a margin the 3-cell closing cannot cross) is drawn
            # and closed: the same cells as on the whole grid, in a fraction of the time.
            c0, r0 = np.maximum((pixels.reshape(-1, 2).min(axis=0) >> shift) - _BOX_MARGIN, 0)
            c1, r1 = np.minimum((pixels.reshape(-1, 2).max(axis=0) >> shift) + _BOX_MARGIN + 1, (cols, rows))
            if c1 <= c0 or r1 <= r0:
                continue
            box = heights[r0:r1, c0:c1]
            layer = np.zeros_like(box)
            cv2.fillPoly(layer, list(pixels - np.array([c0, r0], np.int32) * (1 << shift)), float(level),
                         lineType=cv2.LINE_8, shift=shift)
            # Cell centres that fall exactly on a shared edge of two of the
            # top's triangles belong to neither: close those one-cell cracks
            # (a 3-cell closing; every gap is at least CELLS_ACROSS_GAP wide).
            layer = cv2.morphologyEx(layer, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
            np.maximum(box, layer, out=box)
            drawn_levels.append(level)
    # The distinct heights are among those drawn (and 0): checking each is cheaper than sorting the grid.
    drawn = {np.float32(0.0)} | {np.float32(level) for level in drawn_levels}
    levels = sorted(v for v in drawn if (heights == v).any())
    return HeightField(heights, (xmin, ymin), cell, levels=levels)


def sky_view_factor(
    points_m: np.ndarray,
    field: HeightField,
    azimuths: int = 16,
    reach_m: float | None = None,
    wall_normals: np.ndarray | None = None,
    clear_m: np.ndarray | None = None,
    base_azimuth: np.ndarray | None = None,
) -> np.ndarray:
    """Cosine-weighted fraction of the sky seen from each point (module docstring).

    Parameters
    ----------
    points_m : ndarray, shape (N, 3)
        World points on the surface, metres.
    field : HeightField
    azimuths : int
        Directions sampled around each point.
    reach_m : float, optional
        How far to look for occluders; default :data:`REACH_HEIGHTS` times
        the tallest point of the field.
    wall_normals : ndarray, shape (N, 2), optional
        Outward horizontal normal of points on a vertical wall; rows of
        zeros (or ``None`` for all) mark up-facing points.
    clear_m : ndarray, shape (N,), optional
        Distance from each point within which nothing is taller than it
        (from a distance transform): the horizon search starts there.
    base_azimuth : ndarray, shape (N,), optional
        First sampled azimuth of each point (radians from +x). A long slot
        lets sky in only along itself, in a narrow fan of azimuths about
        ``w / 2d`` wide: starting at the seam's direction samples that fan
        exactly instead of missing it between two samples.

    Returns
    -------
    ndarray, shape (N,), float32
        In [0, 1]: 1 for a flat point in the open, 0.5 for a wall in the open.
    """
    points = np.ascontiguousarray(points_m, dtype=np.float64).reshape(-1, 3)
    if wall_normals is None:
        wall_normals = np.zeros((len(points), 2))
    wall_normals = np.asarray(wall_normals, dtype=np.float64).reshape(-1, 2)
    wall = np.linalg.norm(wall_normals, axis=1) > 0
    azimuth = np.arctan2(wall_normals[:, 1], wall_normals[:, 0])
    if reach_m is None:
        reach_m = REACH_HEIGHTS * max(float(field.heights.max()), field.cell)
    if len(points) == 0:
        return np.zeros(0, np.float32)
    start = np.zeros(len(points)) if clear_m is None else np.maximum(np.asarray(clear_m, float) - field.cell, 0.0)
    base = np.zeros(len(points)) if base_azimuth is None else np.asarray(base_azimuth, float)
    # The horizon search (empty-space skipping on each level's distance map, stopping over the tallest
    # level) is C: bogie_sim/world/_raster.c.
    from bogie_sim.world import raster

    return raster.view_factors(points, wall, azimuth, base, start, field, int(azimuths), float(reach_m),
                               MIN_STEP_RELATIVE)


def pixel_points(camera, depth: np.ndarray) -> np.ndarray:
    """World point of every pixel from the depth along the optical axis (pinhole camera).

    Parameters
    ----------
    camera : CameraModel
        Without distortion (the render canvas).
    depth : ndarray, shape (H, W)
        Metres along the optical axis; ``inf`` where nothing is hit.

    Returns
    -------
    ndarray, shape (H, W, 3), float64
        ``NaN`` where the depth is not finite.
    """
    h, w = depth.shape
    K = camera.K
    z = np.where(np.isfinite(depth), depth, np.nan).astype(np.float64)
    # A column and a row of pixel coordinates broadcast against z: the (H, W) grids are never made,
    # and the camera points are moved to the origin in place (a 1280x960 frame's points are 30 MB).
    u = np.arange(w, dtype=np.float64)[None, :]
    v = np.arange(h, dtype=np.float64)[:, None]
    cam = np.stack([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z], axis=-1)
    del z
    cam -= camera.t
    return cam @ camera.R  # R^T (x_cam - t), row-wise


def surface_normals(points: np.ndarray, field: HeightField) -> np.ndarray:
    """Unit normals (N, 3) of surface points: up on tops and the floor, horizontal on walls."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    normals = np.zeros((len(points), 3))
    normals[:, 2] = 1.0
    walls, wall_normals = surface_walls(points, field)
    normals[walls] = wall_normals
    return normals


def surface_walls(points: np.ndarray, field: HeightField) -> tuple[np.ndarray, np.ndarray]:
    """Which surface points (N, 3) lie on walls, and their normals: :func:`surface_normals` where not up.

    Returns
    -------
    walls : ndarray, shape (W,), int64
        Indices of the points on walls (ascending).
    normals : ndarray, shape (W, 3), float64
        Their unit normals, horizontal.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    walls = np.flatnonzero(np.abs(points[:, 2] - field.sample(points[:, :2])) > ON_SURFACE_M)
    normals = np.zeros((len(walls), 3))
    if len(walls):
        normals[:, :2] = _wall_normals(field, points[walls, :2])
    return walls, normals


def _wall_normals(field: HeightField, xy: np.ndarray) -> np.ndarray:
    """Outward horizontal normals of wall points: down the height gradient, smoothed over a few cells."""
    # The whole field's blur, once per field: every frame asks for it twice (shading and occlusion).
    smooth = field.smoothed()
    rows_max, cols_max = smooth.shape[0] - 2, smooth.shape[1] - 2
    cols = np.clip(np.rint((xy[:, 0] - field.origin[0]) / field.cell).astype(np.int64), 1, cols_max)
    rows = np.clip(np.rint((xy[:, 1] - field.origin[1]) / field.cell).astype(np.int64), 1, rows_max)
    gx = smooth[rows, cols + 1] - smooth[rows, cols - 1]
    gy = smooth[rows + 1, cols] - smooth[rows - 1, cols]
    normals = -np.column_stack([gx, gy]).astype(np.float64)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    # A wall point with no gradient under it (rare: a wall between cells) faces nowhere in particular.
    return np.divide(normals, length, out=np.tile([1.0, 0.0], (len(xy), 1)), where=length > 0)


def occlusion_image(camera, depth: np.ndarray, field: HeightField, azimuths: int = 16,
                    seam_xy: np.ndarray | None = None, points: np.ndarray | None = None) -> np.ndarray:
    """Sky view factor of what each pixel sees, for scaling the ambient light.

    Only points that anything could shade are integrated: a point higher
    than everything within reach, or farther than the reach from every
    part taller than itself, sees the whole sky (1). Pixels that hit
    nothing (or something outside the field, the robot above it) get 1.

    Parameters
    ----------
    camera : CameraModel
        Pinhole model of the image (no distortion).
    depth : ndarray, shape (H, W), float32
    field : HeightField
    azimuths : int
    seam_xy : ndarray, shape (N, 2), optional
        The seam's centreline (metres, in order): azimuths start along its
        local direction (:func:`sky_view_factor`, ``base_azimuth``).
    points : ndarray, shape (H, W, 3), optional
        :func:`pixel_points` of ``camera`` and ``depth``, when the caller has them already.

    Returns
    -------
    ndarray, shape (H, W), float32 in [0, 1]
    """
    points = (pixel_points(camera, depth) if points is None else points).reshape(-1, 3)
    factor = np.ones(len(points), np.float32)
    valid = np.isfinite(points).all(axis=1)
    xy = points[:, :2]
    cols = np.rint((xy[:, 0] - field.origin[0]) / field.cell).astype(np.int64)
    rows = np.rint((xy[:, 1] - field.origin[1]) / field.cell).astype(np.int64)
    on_grid = valid & (rows >= 0) & (rows < field.heights.shape[0]) & (cols >= 0) & (cols < field.heights.shape[1])
    # field.sample(xy[valid]), from the cells found once (a 1280x960 frame's copies of xy are 20 MB each).
    under = np.zeros(len(points), np.float32)
    under[on_grid] = field.heights[rows[on_grid], cols[on_grid]]
    top = float(field.heights.max())
    reach = REACH_HEIGHTS * max(top, field.cell)
    # Points with something taller within reach: distance (in cells) to the
    # nearest cell taller than the point's own height, from one distance
    # transform per distinct plate height.
    candidate = valid & (points[:, 2] < top - ON_SURFACE_M)
    levels = field.distinct_levels()
    near = np.zeros(len(points), bool)
    clear = np.full(len(points), np.inf)
    inside = candidate & on_grid
    for level in levels[1:]:
        distance = field.distance_to(level)
        concerned = inside & (points[:, 2] < level - ON_SURFACE_M)
        to_taller = distance[rows[concerned], cols[concerned]]
        near[concerned] |= to_taller < REACH_HEIGHTS * level
        clear[concerned] = np.minimum(clear[concerned], to_taller)
    chosen = np.nonzero(near)[0]
    if len(chosen):
        # Up-facing points well clear of every taller part: the field's
        # precomputed far-field factor, bilinear (smooth there).
        on_wall = np.abs(points[chosen, 2] - under[chosen]) > ON_SURFACE_M
        far = ~on_wall & (clear[chosen] >= NEAR_M)
        if far.any():
            looked_up = field.far_view_factor(xy[chosen[far]], points[chosen[far], 2], azimuths)
            found = np.isfinite(looked_up)
            factor[chosen[far][found]] = looked_up[found]
            keep = np.ones(len(chosen), bool)
            keep[np.nonzero(far)[0][found]] = False
            chosen, on_wall = chosen[keep], on_wall[keep]
    if len(chosen):
        normals = np.zeros((len(chosen), 2))
        if on_wall.any():
            normals[on_wall] = _wall_normals(field, xy[chosen[on_wall]])
        # Walls start their search at once: the wall itself is the taller cell.
        start = np.where(on_wall, 0.0, clear[chosen])
        base = _seam_directions(seam_xy, xy[chosen]) if seam_xy is not None and len(seam_xy) > 1 else None
        factor[chosen] = sky_view_factor(points[chosen], field, azimuths, reach, normals, start, base)
    return np.clip(factor, 0.0, 1.0).reshape(depth.shape)


def _seam_directions(seam_xy: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Direction (radians from +x) of the seam at its station nearest each point."""
    from scipy.spatial import cKDTree

    seam_xy = np.asarray(seam_xy, dtype=float)
    tangent = np.gradient(seam_xy, axis=0)
    _, nearest = cKDTree(seam_xy).query(xy)
    return np.arctan2(tangent[nearest, 1], tangent[nearest, 0])


# ------------------------------------------------------ analytic references
def slot_floor_view_factor(x: np.ndarray, width: float, depth: float) -> np.ndarray:
    """Sky view factor of the floor of a long slot at distance ``x`` from one wall (2-D).

    ``F = (sin(atan((w - x) / d)) + sin(atan(x / d))) / 2``; in the middle
    ``sin(atan(w / 2d))``.
    """
    x = np.asarray(x, dtype=float)
    return 0.5 * (np.sin(np.arctan((width - x) / depth)) + np.sin(np.arctan(x / depth)))


def slot_wall_view_factor(s: np.ndarray, width: float) -> np.ndarray:
    """Sky view factor of a slot's wall at depth ``s`` below the top, facing a wall ``width`` away (2-D)."""
    s = np.asarray(s, dtype=float)
    return 0.5 * (1.0 - s / np.sqrt(s**2 + width**2))
