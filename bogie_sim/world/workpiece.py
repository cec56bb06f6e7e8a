"""Joint geometry: profile, gap, misalignment -> plate outlines, meshes, ground truth.

A bogie side frame joint is a *core* plate whose edge is cut to a profile and
a *platband* strip laid beside that edge. The two come from different
processes (cutting versus bending), so the gap between them varies along the
seam; this module builds that geometry from a :class:`WorkpieceConfig` and
returns closed meshes for the scene plus the analytic ground truth that the
detector and the robot are scored against (docs/conventions.md, 'Data flow' and 'Units and frames').

Frames
------
All geometry is first built in the *seam frame* (metres): the seam runs from
``-x`` to ``+x`` with its arc-length midpoint at the origin, the core lies on
the left of the direction of travel (``+y`` side, along the core-edge normal
``n``) and the platband on the right (``-y`` side). One rigid transform,
rotation by ``yaw_deg`` about ``+z`` and translation to ``centre_mm``, then
takes everything to the world frame (table top at z = 0, z up).

Profiles (seam frame, before centring)
--------------------------------------
``straight``
    ``y = 0`` over ``x`` in ``[-L/2, L/2]``.
``parabolic``
    ``y = c x^2 / 2`` (``c = curvature_per_m``: curvature at the vertex), the
    vertex at the seam midpoint, ``x`` symmetric so that the arc length is
    ``L``.
``spline``
    A cubic spline (``scipy.interpolate.CubicSpline``, not-a-knot) through
    ``control_points_mm``, from the first to the last control point, scaled
    uniformly about the first point so that its arc length is ``L`` and then
    translated so that its arc-length midpoint sits at the seam-frame origin.
    The shape is the control points'; only the size and the position change.

Sizes
-----
``length_mm`` is the arc length of the core's cut edge (the profile); the
centreline, offset from it by half the gap, differs by about
``gap / 2 * turning angle`` (well under 1 % for the defaults). The core is
the region between the cut edge and a straight back edge parallel to the
seam-frame x axis, ``core_width_mm`` beyond the cut edge's farthest point,
so it is a simple polygon for any profile. The platband is a strip of
``platband_width_mm`` (butt: lying flat, ``thickness_mm`` tall) or
``thickness_mm`` (tee: standing on edge, ``platband_height_mm`` tall) beyond
its facing edge, both edges being offsets of the profile along its normals.

Gap and misalignment
--------------------
The platband's facing edge is the core edge moved by ``gap(s) + offset +
bend * sin(pi s / L)`` along ``-n`` (``s``: arc length from the start), then
rotated about the seam start by ``rotation_deg``, positive turning the
platband away from the core (the gap opens towards the seam end; clockwise
seen from above in the seam frame, since the core lies to the left).
Positive ``offset_mm`` and ``bend_mm`` also open the gap. The gap in the
ground truth is *measured* on that final geometry (along the core-edge
normal), so every misalignment shows up in it.

What the ground truth describes
-------------------------------
What the camera sees at the seam plane ``z = surface_z_m`` (the core's top
surface, ``thickness_mm``; for the tee this is where the fillet meets the
platband's inner face): with a chamfer of ``chamfer_mm`` (a 45 degree bevel
on the top of the core's cut edge) the visible core edge is set back by
``chamfer_mm`` from the cut (root) edge, so the visible gap is
``root gap + chamfer_mm`` and the centreline is the midpoint between the
visible edges. ``root_gap_width_m`` keeps the gap at the root, and
``gap_polygon_m`` is the root gap, where a camera straight above sees the
table.

Seam-free scenes
----------------
``kind = "plate"`` builds the core alone (its cut edge, ends and back edge
are plate edges, not a seam) and ``kind = "none"`` nothing (the blank
table): their :class:`Workpiece` has no ground truth (``truth`` is None),
the statement that the scene holds no seam, and ``surface_z_m`` is the
plate's top (``thickness_mm``) or the table's (0).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mapbox_earcut
import numpy as np
from scipy.interpolate import CubicSpline
from scipy.ndimage import gaussian_filter1d
from scipy.optimize import brentq
from scipy.special import ndtr

from bogie_sim.config import GapConfig, WorkpieceConfig
from pipeline.units import MM

__all__ = ["PlateMesh", "GroundTruth", "Workpiece", "build_workpiece", "extrude_outline", "gap_profile"]

# Ground-truth sampling along the seam: well below the 1 mm the contract asks for,
# so that linear interpolation between samples is exact to far below a pixel.
TRUTH_STEP_M = 0.5 * MM
# Outline sampling of the meshes: the chord error of 2 mm chords on the tightest
# allowed profile (20 /m -> radius 50 mm) is 2^2 / (8 * 50) = 0.01 mm.
MESH_STEP_M = 2.0 * MM
# Dense parameter grid used to invert arc length of the profile curve.
_PROFILE_GRID = 20001


# ---------------------------------------------------------------- data types
@dataclass
class PlateMesh:
    """One plate as a closed triangle mesh.

    Attributes
    ----------
    name : str
        ``"core"`` or ``"platband"``.
    vertices_m : ndarray, shape (V, 3), float64
        Vertex positions in the world frame, metres.
    faces : ndarray, shape (F, 3), int32
        Vertex indices, counter-clockwise seen from outside (outward normals).
    """

    name: str
    vertices_m: np.ndarray
    faces: np.ndarray


@dataclass
class GroundTruth:
    """The analytic seam, as the camera sees it at the core's top surface.

    All arrays are float64 in the world frame, metres; ``N`` samples run from
    the seam start to its end, spaced equally by arc length of the centreline
    (spacing ``<= 1 mm``, :data:`TRUTH_STEP_M` nominally).

    Attributes
    ----------
    joint : str
        ``"butt"`` or ``"tee"``.
    profile : str
        ``"straight"``, ``"parabolic"`` or ``"spline"``.
    centreline_m : ndarray, shape (N, 3)
        Midpoint between the visible edges, at ``z = surface_z_m``.
    gap_width_m : ndarray, shape (N,)
        Visible gap width across the seam (along the core-edge normal):
        root gap plus chamfer.
    core_edge_m : ndarray, shape (N, 3)
        The core's visible top edge (the cut edge, set back by the chamfer).
    platband_edge_m : ndarray, shape (N, 3)
        The platband's facing edge at the seam plane: its top edge (butt) or
        the line on its inner face at the core's top height (tee).
    gap_polygon_m : ndarray, shape (K, 2)
        The root gap seen from above (where the table shows through),
        counter-clockwise, implicitly closed (last vertex joins the first).
    boundary_m : ndarray, shape (M, 2)
        Outer boundary of core, gap and platband together seen from above,
        counter-clockwise, implicitly closed.
    surface_z_m : float
        Height of the seam plane (the core's top surface, = thickness).
    root_gap_width_m : ndarray, shape (N,)
        Gap between the cut edge and the platband (equal to ``gap_width_m``
        without a chamfer). Extension of the contract.
    """

    joint: str
    profile: str
    centreline_m: np.ndarray
    gap_width_m: np.ndarray
    core_edge_m: np.ndarray
    platband_edge_m: np.ndarray
    gap_polygon_m: np.ndarray
    boundary_m: np.ndarray
    surface_z_m: float
    root_gap_width_m: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def to_dict(self) -> dict:
        """Plain data in millimetres, for ``truth.json``.

        Returns
        -------
        dict
            Keys ``joint``, ``profile``, ``points_mm`` ([[x, y, z], ...]),
            ``gap_width_mm``, ``root_gap_width_mm``, ``core_edge_mm``,
            ``platband_edge_mm``, ``gap_polygon_mm`` and ``boundary_mm``
            ([[x, y], ...]), ``surface_z_mm``; numbers rounded to 1 nm.
        """

        def mm(array: np.ndarray) -> list:
            return np.round(np.asarray(array, dtype=float) / MM, 6).tolist()

        return {
            "joint": self.joint,
            "profile": self.profile,
            "points_mm": mm(self.centreline_m),
            "gap_width_mm": mm(self.gap_width_m),
            "root_gap_width_mm": mm(self.root_gap_width_m),
            "core_edge_mm": mm(self.core_edge_m),
            "platband_edge_mm": mm(self.platband_edge_m),
            "gap_polygon_mm": mm(self.gap_polygon_m),
            "boundary_mm": mm(self.boundary_m),
            "surface_z_mm": round(self.surface_z_m / MM, 6),
        }


@dataclass
class Workpiece:
    """Core and platband meshes with their ground truth.

    Attributes
    ----------
    plates : list of PlateMesh
        ``[core, platband]``; ``[core]`` for a single plate, ``[]`` for none.
    truth : GroundTruth or None
        None: the scene holds no seam (``kind = "plate"`` or ``"none"``).
    extent_m : tuple of 4 float
        ``(xmin, ymin, xmax, ymax)`` of all plate vertices, metres (a point,
        ``centre_mm``, when there are none).
    surface_z_m : float
        Height of the plane a detector is told the plates' top is at: the
        seam plane, the single plate's top, or the table (0).
    """

    plates: list[PlateMesh]
    truth: GroundTruth | None
    extent_m: tuple[float, float, float, float]
    surface_z_m: float = 0.0


# ------------------------------------------------------------------ profiles
@dataclass
class _Curve:
    """A planar polyline with its unit left normals (seam frame, metres)."""

    points: np.ndarray  # (N, 2)
    normals: np.ndarray  # (N, 2)


def _parabola_half_width(curvature: float, length: float) -> float:
    """Half-width ``a`` of ``y = c x^2 / 2`` on ``[-a, a]`` whose arc length is ``length``."""
    if abs(curvature) < 1e-12:
        return length / 2.0

    def arc(a: float) -> float:
        ca = curvature * a
        # Closed-form arc length of the parabola from 0 to a, both halves.
        return a * np.sqrt(1.0 + ca * ca) + np.arcsinh(ca) / curvature

    return brentq(lambda a: arc(a) - length, 0.0, length / 2.0, xtol=1e-13)


def _profile_graph(config: WorkpieceConfig):
    """The profile as a graph ``y = f(x)`` (seam frame, metres, not yet centred).

    Returns
    -------
    x0, x1 : float
        Domain of ``x``.
    f, df : callable
        ``f(x)`` and ``f'(x)`` on arrays.
    """
    length = config.length_mm * MM
    if config.profile == "straight":
        return -length / 2, length / 2, np.zeros_like, np.zeros_like
    if config.profile == "parabolic":
        c = config.curvature_per_m
        a = _parabola_half_width(c, length)
        return -a, a, (lambda x: 0.5 * c * x * x), (lambda x: c * x)
    control = np.asarray(config.control_points_mm, dtype=float) * MM
    spline = CubicSpline(control[:, 0], control[:, 1])
    derivative = spline.derivative()
    return control[0, 0], control[-1, 0], spline, derivative


def _arc_length(points: np.ndarray) -> np.ndarray:
    """Cumulative arc length, shape (N,), of a polyline of shape (N, D)."""
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(steps)])


def _profile_curve(config: WorkpieceConfig, step: float) -> _Curve:
    """The core's cut edge sampled at equal arc-length ``step`` (seam frame, centred).

    Normals are analytic (from ``f'``), pointing to the core side (``+y``).
    """
    length = config.length_mm * MM
    x0, x1, f, df = _profile_graph(config)
    x_grid = np.linspace(x0, x1, _PROFILE_GRID)
    s_grid = _arc_length(np.column_stack([x_grid, f(x_grid)]))
    # A spline's own length is whatever the control points give: scale it to L.
    scale = length / s_grid[-1] if config.profile == "spline" else 1.0
    count = max(int(np.ceil(length / step)), 1) + 1
    x = np.interp(np.linspace(0.0, s_grid[-1], count), s_grid, x_grid)
    slope = df(x)
    points = np.column_stack([x, f(x)])
    points = (points - points[0]) * scale + points[0]
    # Centre on the arc-length midpoint (the vertex, for a parabola).
    x_mid = np.interp(s_grid[-1] / 2, s_grid, x_grid)
    mid = (np.array([x_mid, float(f(x_mid))]) - np.array([x0, float(f(x0))])) * scale
    points = points - (points[0] + mid)
    normals = np.column_stack([-slope, np.ones_like(slope)])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return _Curve(points, normals)


def _signed_curvature(points: np.ndarray) -> np.ndarray:
    """Signed curvature, shape (N,), of a polyline (positive: turning left)."""
    d1 = np.gradient(points, axis=0)
    d2 = np.gradient(d1, axis=0)
    cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    return cross / np.linalg.norm(d1, axis=1) ** 3


# ---------------------------------------------------------------------- gap
def gap_profile(gap: GapConfig, s: np.ndarray, length: float, rng: np.random.Generator) -> np.ndarray:
    """Root gap along the seam before misalignment.

    Parameters
    ----------
    gap : GapConfig
        ``constant``: ``min_mm`` everywhere (``max_mm`` unused); ``linear``:
        ``min_mm`` at the start to ``max_mm`` at the end; ``smooth_random``:
        Gaussian-filtered white noise (filter sigma ``wavelength_mm / 4``),
        standardised and mapped through the normal CDF into
        ``(min_mm, max_mm)``, median ``(min_mm + max_mm) / 2``.
    s : ndarray, shape (N,)
        Arc length from the seam start, metres, increasing.
    length : float
        Seam length, metres.
    rng : numpy.random.Generator
        Drawn from only in ``smooth_random`` mode.

    Returns
    -------
    ndarray, shape (N,), float64
        Gap in metres.
    """
    low, high = gap.min_mm * MM, gap.max_mm * MM
    if gap.mode == "constant":
        return np.full(s.shape, low)
    if gap.mode == "linear":
        return low + (high - low) * np.clip(s / length, 0.0, 1.0)
    # Noise on a 1 mm grid with a margin of 3 sigma at each end, so that the
    # filter's edge handling does not make the ends special.
    grid_step = 1.0 * MM
    sigma = gap.wavelength_mm * MM / 4.0 / grid_step
    margin = int(np.ceil(3 * sigma))
    count = int(np.ceil(length / grid_step)) + 1
    noise = rng.standard_normal(count + 2 * margin)
    smooth = gaussian_filter1d(noise, sigma, mode="reflect", truncate=3.0)
    # Standard deviation of unit white noise after the same kernel: sqrt(sum(k^2)).
    impulse = np.zeros(2 * margin + 1)
    impulse[margin] = 1.0
    kernel_std = np.sqrt(np.sum(gaussian_filter1d(impulse, sigma, truncate=3.0) ** 2))
    z = smooth[margin : margin + count] / kernel_std
    grid = np.arange(count) * grid_step
    # Cubic, not linear, interpolation: kinks in the gap would be kinks in the
    # platband edge, i.e. curvature spikes that the mesh offset cannot take.
    return low + (high - low) * ndtr(CubicSpline(grid, z)(np.clip(s, 0.0, grid[-1])))


# ------------------------------------------------------------ misalignment
def _rotate(points: np.ndarray, angle: float, about: np.ndarray) -> np.ndarray:
    """Rotate (N, 2) points by ``angle`` (radians, counter-clockwise) about a point."""
    c, s = np.cos(angle), np.sin(angle)
    rotation = np.array([[c, -s], [s, c]])
    return (points - about) @ rotation.T + about


def _platband_strip(
    config: WorkpieceConfig, core: _Curve, strip: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """The platband's facing edge and its outer edge, each (N, 2), seam frame.

    Both are offsets of the (smooth) profile along its own normals, then turned
    rigidly: a wavy gap then never folds the strip, whatever its wavelength;
    only a profile radius below the total offset can (checked here).
    """
    s = _arc_length(core.points)
    length = s[-1]
    misalignment = config.misalignment
    away = gap_profile(config.gap, s, length, rng)
    away = away + misalignment.offset_mm * MM
    away = away + misalignment.bend_mm * MM * np.sin(np.pi * s / length)
    setting = "workpiece.platband_width_mm" if config.joint == "butt" else "workpiece.thickness_mm"
    _check_offset(core.points, -(away + strip), setting, setting)
    edge = core.points - core.normals * away[:, None]
    outer = core.points - core.normals * (away + strip)[:, None]
    # The core is on the left (+n), so turning clockwise moves the platband away.
    angle = -np.deg2rad(misalignment.rotation_deg)
    return _rotate(edge, angle, core.points[0]), _rotate(outer, angle, core.points[0])


def _gap_along_normals(core: _Curve, edge: np.ndarray, window: int = 400) -> np.ndarray:
    """Distance from each core-edge point to ``edge`` along ``-normal``.

    Parameters
    ----------
    core : _Curve
        Core edge points (N, 2) and normals (N, 2).
    edge : ndarray, shape (M, 2)
        The platband edge, sampled roughly in step with the core edge.
    window : int
        Segments searched either side of the same index; misalignment moves
        the hit by far less than this.

    Returns
    -------
    ndarray, shape (N,)
        Signed distance (negative: the platband overlaps the core).
    """
    count = len(core.points)
    seg_a, seg_b = edge[:-1], edge[1:]
    result = np.empty(count)
    for start in range(0, count, 256):
        rows = np.arange(start, min(start + 256, count))
        lo = max(rows[0] - window, 0)
        hi = min(rows[-1] + window, len(seg_a))
        a, b = seg_a[lo:hi], seg_b[lo:hi]
        origin = core.points[rows][:, None, :]
        direction = -core.normals[rows][:, None, :]
        d = b - a  # (S, 2)
        w = a[None] - origin  # (R, S, 2)
        denom = direction[..., 0] * d[None, :, 1] - direction[..., 1] * d[None, :, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (w[..., 0] * d[None, :, 1] - w[..., 1] * d[None, :, 0]) / denom
            u = (w[..., 0] * direction[..., 1] - w[..., 1] * direction[..., 0]) / denom
        # The polyline's end segments extend as lines, so that the ends of a
        # rotated platband still give a gap at the very ends of the core edge.
        u_min = np.where(np.arange(lo, hi) == 0, -np.inf, 0.0)
        u_max = np.where(np.arange(lo, hi) == len(seg_a) - 1, np.inf, 1.0)
        valid = np.isfinite(t) & (u >= u_min - 1e-9) & (u <= u_max + 1e-9)
        # Of several crossings the nearest one faces the core edge.
        t = np.where(valid, t, np.inf)
        best = np.argmin(np.abs(t), axis=1)
        hit = t[np.arange(len(rows)), best]
        if not np.all(np.isfinite(hit)):
            raise ValueError("the platband edge does not face the core edge; check workpiece.misalignment")
        result[rows] = hit
    return result


# ------------------------------------------------------------------ outlines
def _check_offset(points: np.ndarray, distance, what: str, setting: str) -> None:
    """Raise if offsetting ``points`` by ``distance`` (scalar or (N,)) along the left normal folds over."""
    distance = np.broadcast_to(np.asarray(distance, dtype=float), (len(points),))
    # Curvature towards the offset side; the offset folds where radius <= distance.
    kappa = _signed_curvature(points) * np.sign(distance)
    folds = kappa * np.abs(distance) >= 1.0
    if np.any(folds):
        worst = int(np.argmax(np.where(folds, kappa, -np.inf)))
        raise ValueError(
            f"{what} ({abs(distance[worst]) / MM:.1f} mm with the gap) exceeds the profile's radius "
            f"of curvature ({1.0 / kappa[worst] / MM:.1f} mm) on that side and would fold over; "
            f"reduce {setting} or |workpiece.curvature_per_m|"
        )


def _signed_area(polygon: np.ndarray) -> float:
    x, y = polygon[:, 0], polygon[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _ccw(polygon: np.ndarray) -> np.ndarray:
    """The polygon with counter-clockwise vertex order (positive area)."""
    return polygon if _signed_area(polygon) > 0 else polygon[::-1].copy()


def _core_outline(edge: np.ndarray, width: float) -> np.ndarray:
    """Core polygon (seam frame): the cut edge plus a straight back edge.

    The back edge is parallel to the seam-frame x axis at ``width`` beyond the
    cut edge's farthest point, so the plate is always a simple polygon, whatever
    the profile's curvature (the cut edge is a graph over x).
    """
    back_y = edge[:, 1].max() + width
    corners = np.array([[edge[-1, 0], back_y], [edge[0, 0], back_y]])
    return np.vstack([edge, corners])


def _decimate(count: int, step_samples: int) -> np.ndarray:
    """Indices 0, k, 2k, ..., count-1 (always keeping both ends)."""
    index = np.arange(0, count, step_samples)
    if index[-1] != count - 1:
        index = np.append(index, count - 1)
    return index


# ---------------------------------------------------------------------- mesh
def extrude_outline(rings: list[tuple[np.ndarray, float]]) -> tuple[np.ndarray, np.ndarray]:
    """A closed mesh lofted through horizontal rings of equal vertex count.

    Parameters
    ----------
    rings : list of (ndarray of shape (K, 2), float)
        Outlines (simple polygons, the same K vertices in the same order, any
        orientation) and their heights, bottom to top. Two rings make a prism;
        more make a loft (e.g. a chamfered top edge).

    Returns
    -------
    vertices : ndarray, shape (len(rings) * K, 3), float64
    faces : ndarray, shape (F, 3), int32
        Counter-clockwise seen from outside; caps from ``mapbox_earcut``.
    """
    outlines = [np.asarray(r, dtype=float) for r, _ in rings]
    count = len(outlines[0])
    if any(len(o) != count for o in outlines):
        raise ValueError("every ring of a loft needs the same number of vertices")
    flip = _signed_area(outlines[0]) < 0
    if flip:
        outlines = [o[::-1].copy() for o in outlines]
    vertices = np.vstack([np.column_stack([o, np.full(count, z)]) for o, (_, z) in zip(outlines, rings)])
    faces = [_cap(outlines[0], 0, up=False), _cap(outlines[-1], (len(rings) - 1) * count, up=True)]
    i = np.arange(count)
    j = (i + 1) % count
    for level in range(len(rings) - 1):
        lo, hi = level * count, (level + 1) * count
        # For a counter-clockwise outline the outside is to the right of each
        # edge, so (b_i, b_j, t_j) faces outwards.
        faces.append(np.column_stack([lo + i, lo + j, hi + j]))
        faces.append(np.column_stack([lo + i, hi + j, hi + i]))
    return vertices, np.vstack(faces).astype(np.int32)


def _cap(outline: np.ndarray, base: int, up: bool) -> np.ndarray:
    """Triangulated cap of a counter-clockwise outline, facing up or down."""
    flat = mapbox_earcut.triangulate_float64(outline, np.array([len(outline)], dtype=np.uint32))
    triangles = flat.reshape(-1, 3).astype(np.int64)
    p = outline[triangles]
    cross = (p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1]) - (p[:, 1, 1] - p[:, 0, 1]) * (
        p[:, 2, 0] - p[:, 0, 0]
    )
    # earcut's winding is not guaranteed: make each triangle face the right way.
    wrong = (cross < 0) if up else (cross > 0)
    triangles[wrong] = triangles[wrong][:, ::-1]
    return triangles + base


# ----------------------------------------------------------------- transform
def _to_world(config: WorkpieceConfig):
    """``(points (N, 2) seam frame) -> (N, 2) world`` for the configured pose."""
    yaw = np.deg2rad(config.yaw_deg)
    rotation = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
    centre = np.asarray(config.centre_mm, dtype=float) * MM
    return lambda points: np.asarray(points) @ rotation.T + centre


def _with_z(points: np.ndarray, z: float) -> np.ndarray:
    return np.column_stack([points, np.full(len(points), z)])


def _resample(values: list[np.ndarray], along: np.ndarray, step: float) -> list[np.ndarray]:
    """Resample arrays sampled at the vertices of polyline ``along`` to equal arc-length ``step``."""
    s = _arc_length(along)
    count = max(int(np.ceil(s[-1] / step)), 1) + 1
    target = np.linspace(0.0, s[-1], count)
    out = []
    for v in values:
        v2 = v.reshape(len(s), -1)
        cols = [np.interp(target, s, v2[:, k]) for k in range(v2.shape[1])]
        out.append(np.column_stack(cols).reshape((count,) + v.shape[1:]))
    return out


# --------------------------------------------------------------------- build
def build_workpiece(config: WorkpieceConfig, rng: np.random.Generator) -> Workpiece:
    """Build core and platband meshes and the ground-truth seam.

    Parameters
    ----------
    config : WorkpieceConfig
        Profile, joint, sizes, pose, gap and misalignment (module docstring).
    rng : numpy.random.Generator
        The workpiece's own generator (drawn from for a ``smooth_random`` gap).

    Returns
    -------
    Workpiece
        ``plates = [core, platband]`` with closed meshes (world frame, metres)
        and the :class:`GroundTruth`; ``[core]`` or ``[]`` and no truth for
        ``kind = "plate"`` or ``"none"`` (module docstring, "Seam-free scenes").

    Raises
    ------
    ValueError
        When the geometry cannot be built; the message names the setting to
        change (chamfer too deep, platband folding on a tight curve, plates
        overlapping).
    """
    if not isinstance(config, WorkpieceConfig):
        raise TypeError(f"config must be a WorkpieceConfig, got {type(config).__name__}")
    thickness = config.thickness_mm * MM
    chamfer = config.chamfer_mm * MM
    if chamfer >= thickness:
        raise ValueError(
            f"workpiece.chamfer_mm ({config.chamfer_mm}) must be smaller than "
            f"workpiece.thickness_mm ({config.thickness_mm})"
        )
    if config.kind == "none":
        cx, cy = (float(v) * MM for v in config.centre_mm)
        return Workpiece(plates=[], truth=None, extent_m=(cx, cy, cx, cy), surface_z_m=0.0)
    core = _profile_curve(config, TRUTH_STEP_M)
    if chamfer > 0:
        _check_offset(core.points, chamfer, "workpiece.chamfer_mm", "workpiece.chamfer_mm")
    world = _to_world(config)
    if config.kind == "plate":
        # The core alone: its cut edge is a plate edge beside the table, and no platband faces it.
        plate = _core_mesh(core, config.core_width_mm * MM, thickness, chamfer, world)
        return Workpiece(plates=[plate], truth=None, extent_m=_extent([plate]), surface_z_m=float(thickness))
    if config.joint == "butt":
        strip = config.platband_width_mm * MM
        platband_top = thickness
    else:
        strip = thickness  # the platband stands on edge: its footprint is its thickness
        platband_top = config.platband_height_mm * MM
    edge, outer = _platband_strip(config, core, strip, rng)
    root_gap = _gap_along_normals(core, edge)
    if root_gap.min() < -1e-9:
        worst = int(np.argmin(root_gap))
        raise ValueError(
            f"the platband overlaps the core by {-root_gap[worst] / MM:.2f} mm at "
            f"{_arc_length(core.points)[worst] / MM:.0f} mm along the seam; raise "
            "workpiece.gap.min_mm or workpiece.misalignment.offset_mm"
        )
    root_gap = np.maximum(root_gap, 0.0)

    plates = [
        _core_mesh(core, config.core_width_mm * MM, thickness, chamfer, world),
        _platband_mesh(edge, outer, platband_top, world),
    ]
    truth = _ground_truth(config, core, edge, outer, root_gap, chamfer, thickness, world)
    return Workpiece(plates=plates, truth=truth, extent_m=_extent(plates), surface_z_m=truth.surface_z_m)


def _extent(plates: list[PlateMesh]) -> tuple[float, float, float, float]:
    """``(xmin, ymin, xmax, ymax)`` of all the plates' vertices, metres."""
    every = np.vstack([p.vertices_m for p in plates])
    return (float(every[:, 0].min()), float(every[:, 1].min()), float(every[:, 0].max()), float(every[:, 1].max()))


def _core_mesh(core: _Curve, width: float, thickness: float, chamfer: float, world) -> PlateMesh:
    """The core plate: a prism, with a 45 degree bevel on the cut edge's top when chamfered."""
    index = _decimate(len(core.points), int(round(MESH_STEP_M / TRUTH_STEP_M)))
    edge, normals = core.points[index], core.normals[index]
    outline = _core_outline(edge, width)
    if chamfer > 0:
        top = _core_outline(edge + chamfer * normals, width)
        top[-2:] = outline[-2:]  # the back corners are not bevelled
        rings = [(world(outline), 0.0), (world(outline), thickness - chamfer), (world(top), thickness)]
    else:
        rings = [(world(outline), 0.0), (world(outline), thickness)]
    vertices, faces = extrude_outline(rings)
    return PlateMesh("core", vertices, faces)


def _platband_mesh(edge: np.ndarray, outer: np.ndarray, height: float, world) -> PlateMesh:
    """The platband: the strip between its facing and outer edges, ``height`` tall."""
    index = _decimate(len(edge), int(round(MESH_STEP_M / TRUTH_STEP_M)))
    outline = world(np.vstack([edge[index], outer[index][::-1]]))
    vertices, faces = extrude_outline([(outline, 0.0), (outline, height)])
    return PlateMesh("platband", vertices, faces)


def _ground_truth(config, core, edge, outer, root_gap, chamfer, thickness, world) -> GroundTruth:
    """Visible edges, centreline and polygons at the seam plane (see module docstring)."""
    toward_platband = -core.normals
    platband_hit = core.points + toward_platband * root_gap[:, None]
    visible_core = core.points + core.normals * chamfer
    centre = 0.5 * (visible_core + platband_hit)
    visible_gap = root_gap + chamfer
    centre_w, core_w, hit_w = world(centre), world(visible_core), world(platband_hit)
    centre_w, core_w, hit_w, visible_gap, root_gap = _resample(
        [centre_w, core_w, hit_w, visible_gap, root_gap], centre_w, TRUTH_STEP_M
    )
    gap_polygon = _ccw(world(np.vstack([core.points, edge[::-1]])))
    core_outline = _core_outline(core.points, config.core_width_mm * MM)
    # Walk the union: platband's outer side start -> end, then the core's end
    # side, back edge and start side (the gap's ends are the short joins).
    boundary = np.vstack([outer, edge[-1:], core_outline[len(core.points) - 1 :], core.points[:1], edge[:1]])
    boundary = _ccw(world(boundary))
    z = thickness
    return GroundTruth(
        joint=config.joint,
        profile=config.profile,
        centreline_m=_with_z(centre_w, z),
        gap_width_m=visible_gap,
        core_edge_m=_with_z(core_w, z),
        platband_edge_m=_with_z(hit_w, z),
        gap_polygon_m=gap_polygon,
        boundary_m=boundary,
        surface_z_m=float(z),
        root_gap_width_m=root_gap,
    )
