"""Detections in the seam's plane: pixels through the camera to world millimetres.

The one place where a seam in pixels meets the camera: the planner maps the
seam it follows, ``bogie-sim detect`` every seam of ``OUT.json``.
"""

from __future__ import annotations

import numpy as np

from .camera import CameraModel
from .types import Detection, Seam
from .units import MM

__all__ = ["SeamPlane", "seam_to_plane_mm", "seam_record", "detection_record"]


class SeamPlane:
    """The camera and the plane the seam lies in (the plates' top, ``Z = z_m``): pixels to millimetres.

    Handed to :func:`pipeline.detect`, it lets a method judge a candidate in
    the workpiece's own units, the same in a close-up as in an overview and
    across an oblique view: a dark band 15 mm wide is a plate's face or a
    shadow, never a gap a weld bridges.

    Parameters
    ----------
    camera : CameraModel
        Calibrated camera of the image.
    z_m : float
        Height of the seam plane, metres (world frame).
    """

    def __init__(self, camera: CameraModel, z_m: float):
        self.camera = camera
        self.z_m = float(z_m)

    def distance_mm(self, a_px: np.ndarray, b_px: np.ndarray, scale: float = 1.0) -> np.ndarray:
        """Distance on the plane between pixel pairs ``a_px`` and ``b_px`` (N, 2), mm (NaN where a ray misses).

        ``scale``: the pixels are of an image reduced by this factor (pixel
        centres map as ``(p + 0.5) * scale - 0.5``).
        """
        a, b = np.asarray(a_px, dtype=float), np.asarray(b_px, dtype=float)
        if scale != 1:
            a, b = (a + 0.5) * scale - 0.5, (b + 0.5) * scale - 0.5
        pa = self.camera.pixel_to_plane(a, self.z_m)
        pb = self.camera.pixel_to_plane(b, self.z_m)
        return np.linalg.norm(pb[:, :2] - pa[:, :2], axis=1) / MM

    def up_px(self, uv: np.ndarray, scale: float = 1.0) -> np.ndarray:
        """Image direction of the world's up (``+Z``) at pixels on the plane, unit vectors (N, 2).

        A vertical face standing on the plane or hanging from it runs from
        its foot or top edge along this direction in the image. ``scale``: as
        in :meth:`distance_mm`; NaN where a ray misses the plane.
        """
        uv = np.asarray(uv, dtype=float)
        if scale != 1:
            uv = (uv + 0.5) * scale - 0.5
        world = self.camera.pixel_to_plane(uv, self.z_m)
        step = self.camera.project(world + np.array([0.0, 0.0, 1.0 * MM])) - uv
        # Where the viewing ray is vertical (a top-down camera's centre) up has no direction: NaN.
        with np.errstate(divide="ignore", invalid="ignore"):
            return step / np.linalg.norm(step, axis=1, keepdims=True)

    def vertical_reach_mm(self, a_px: np.ndarray, b_px: np.ndarray, scale: float = 1.0) -> np.ndarray:
        """Height along the vertical through each ``a`` (on the plane) at which it reaches ``b``, mm (N,).

        The point ``X_a + s Z`` (``X_a``: pixel ``a`` on the plane) is
        projected (pinhole, after the lens distortion is removed) and ``s``
        solved for where its offset from ``a`` along the direction ``a -> b``
        equals ``b``'s: the image of ``X_a + s Z`` is ``(A + s B) / (A_3 + s B_3)``
        with ``A = P X_a`` and ``B`` the third column of the projection ``P``,
        so the condition is linear in ``s``. Positive: ``b`` lies up the
        vertical from ``a`` (a wall of that height standing on the plane);
        negative: down it (a face hanging from the plane's edge that far).
        NaN where a ray misses the plane.
        """
        a, b = np.asarray(a_px, dtype=float), np.asarray(b_px, dtype=float)
        if scale != 1:
            a, b = (a + 0.5) * scale - 0.5, (b + 0.5) * scale - 0.5
        cam = self.camera
        world = cam.pixel_to_plane(a, self.z_m)
        ia, ib = cam.undistort_pixels(a), cam.undistort_pixels(b)
        along = ib - ia
        along /= np.maximum(np.linalg.norm(along, axis=1, keepdims=True), 1e-12)
        projection = cam.K @ np.hstack([cam.R, np.asarray(cam.t, float).reshape(3, 1)])
        image_a = np.hstack([world, np.ones((len(world), 1))]) @ projection.T
        image_up = projection[:, 2]
        target = np.sum(along * ib, axis=1)
        numerator = target * image_a[:, 2] - np.sum(along * image_a[:, :2], axis=1)
        denominator = along @ image_up[:2] - target * image_up[2]
        with np.errstate(divide="ignore", invalid="ignore"):
            return numerator / denominator / MM

    def finest_footprint_mm(self, width: int, height: int) -> float:
        """The smallest size on the plane of one pixel of a ``width`` x ``height`` image, mm.

        Taken at the image's centre and corners (the nearest part of an
        oblique view is one of them), along both pixel axes: where a band of
        a given width in mm is widest in pixels. NaN where every ray misses.
        """
        u = np.array([0.5 * (width - 1), 0.0, width - 2.0, 0.0, width - 2.0])
        v = np.array([0.5 * (height - 1), 0.0, 0.0, height - 2.0, height - 2.0])
        at = np.column_stack([u, v])
        sizes = np.concatenate([self.distance_mm(at, at + [1.0, 0.0]), self.distance_mm(at, at + [0.0, 1.0])])
        sizes = sizes[np.isfinite(sizes) & (sizes > 0)]
        return float(sizes.min()) if len(sizes) else float("nan")


def seam_to_plane_mm(seam: Seam, camera: CameraModel, plane_z_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Map a seam's pixels and gap widths onto the plane ``Z = plane_z_m``.

    Parameters
    ----------
    seam : Seam
    camera : CameraModel
        Calibrated camera of the image (distortion is removed).
    plane_z_m : float
        Height of the seam plane, metres.

    Returns
    -------
    xy_mm : ndarray, shape (N, 2)
        World x, y in mm (NaN where a ray misses the plane).
    gap_mm : ndarray, shape (N,)
        Gap width in mm: the two pixels half a width either side of each
        point, across the seam in the image, mapped to the plane.
    """
    pts = seam.points_px
    world = camera.pixel_to_plane(pts, plane_z_m)
    xy_mm = world[:, :2] / MM
    if len(pts) < 2:
        return xy_mm, np.full(len(pts), np.nan)
    tangent = np.gradient(pts, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-12)
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    half = 0.5 * seam.gap_width_px[:, None] * normal
    return xy_mm, SeamPlane(camera, plane_z_m).distance_mm(pts - half, pts + half)


def seam_record(seam: Seam, camera: CameraModel | None = None, plane_z_m: float = 0.0) -> dict:
    """The seam entry of ``OUT.json``; ``points_mm`` and ``gap_width_mm`` only with a camera.

    ``points_mm`` are world ``[x, y, z]`` in mm, like ``truth.json``'s: ``z``
    is the plane the pixels were mapped onto (null with ``x`` and ``y`` where
    a ray misses it).
    """
    out = seam.to_dict()
    if camera is not None:
        xy_mm, gap_mm = seam_to_plane_mm(seam, camera, plane_z_m)
        z_mm = np.where(np.isfinite(xy_mm).all(axis=1), plane_z_m / MM, np.nan)
        out["points_mm"] = np.column_stack([xy_mm, z_mm]).tolist()
        out["gap_width_mm"] = gap_mm.tolist()
    return out


def detection_record(detection: Detection, camera: CameraModel | None = None, plane_z_m: float = 0.0) -> dict:
    """``OUT.json`` of ``bogie-sim detect`` (docs/conventions.md, 'File contracts'), seams in mm with a camera."""
    out = detection.to_dict()
    out["seams"] = [seam_record(s, camera, plane_z_m) for s in detection.seams]
    return out
