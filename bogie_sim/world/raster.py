"""The deferred renderer's height-field marches, :mod:`bogie_sim.world._raster` (bogie_sim/world/_raster.c).

The sky view factor's horizon search (:func:`bogie_sim.world.occlusion.sky_view_factor`)
and a lamp's disc over the height field (:func:`bogie_sim.world.shading.shadow_visibility`)
are C, compiled when the project is installed: a render loads a shared library instead of
numba, its LLVM and its cache (measured on a 640x480 `bogie-sim render`: 1 s and 105 MB less
per process, the same image bytes). Every point is
independent, so a frame is split across :data:`threads` threads (the kernels run without
the GIL); the result is the same whatever the split.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

__all__ = ["view_factors", "visibility", "shade", "shade_frame", "set_threads", "threads"]

try:
    from bogie_sim.world import _raster
except ImportError as err:  # never built, or built for another Python / NumPy
    reason = "is not built" if isinstance(err, ModuleNotFoundError) else f"does not load ({err})"
    raise ImportError(f"bogie_sim.world._raster (the renderer's C kernels, bogie_sim/world/_raster.c) {reason}: run "
                      "`pip install -e .` or `python setup.py build_ext --inplace` in the project's folder") from None

#: Threads a frame's points are split across: the cores this process may use. A sweep's
#: workers set 1 (:func:`set_threads`): they already keep every core busy, one trial each.
threads = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
# Fewer points than this per thread are not worth a thread's start.
_MIN_POINTS_PER_THREAD = 4096


def set_threads(count: int) -> None:
    """Split each frame's points across ``count`` threads (1: the calling thread only)."""
    global threads
    threads = max(1, int(count))


def _in_blocks(count: int, run) -> None:
    """``run(lo, hi)`` over contiguous blocks of ``count`` points, one block per thread (the caller's thread
    alone where there are too few points for more)."""
    parts = min(threads, max(1, count // _MIN_POINTS_PER_THREAD))
    if parts <= 1:
        run(0, count)
        return
    bounds = np.linspace(0, count, parts + 1).astype(int)
    with ThreadPoolExecutor(parts) as pool:
        for job in [pool.submit(run, int(lo), int(hi)) for lo, hi in zip(bounds[:-1], bounds[1:])]:
            job.result()


def _split(kernel, per_point: list[np.ndarray], shared: tuple, out: np.ndarray) -> np.ndarray:
    """``kernel(*per_point, *shared, out)`` over contiguous blocks of the points, one block per thread."""
    _in_blocks(len(out), lambda lo, hi: kernel(*[a[lo:hi] for a in per_point], *shared, out[lo:hi]))
    return out


def _field(field) -> tuple:
    levels, distances = field.level_distances()
    return (field.heights, levels, distances, float(field.origin[0]), float(field.origin[1]), float(field.cell))


def view_factors(points: np.ndarray, wall: np.ndarray, normal_azimuth: np.ndarray, base_azimuth: np.ndarray,
                 start: np.ndarray, field, azimuths: int, reach: float, min_step_relative: float) -> np.ndarray:
    """Sky view factor of each point, float32 (N,): the kernel behind :func:`occlusion.sky_view_factor`.

    Parameters
    ----------
    points : ndarray, shape (N, 3), float64
    wall : ndarray, shape (N,), bool
        Points on a vertical wall (facing ``normal_azimuth``); the others face up.
    normal_azimuth, base_azimuth, start : ndarray, shape (N,), float64
        The wall's outward azimuth, the first sampled azimuth, where the horizon search starts (metres).
    field : HeightField
    azimuths : int
    reach : float
        Metres.
    min_step_relative : float
        The march's shortest step over the distance reached.
    """
    per_point = [np.ascontiguousarray(points, dtype=np.float64), np.ascontiguousarray(wall, dtype=bool),
                 np.ascontiguousarray(normal_azimuth, dtype=np.float64),
                 np.ascontiguousarray(base_azimuth, dtype=np.float64), np.ascontiguousarray(start, dtype=np.float64)]
    out = np.empty(len(per_point[0]), np.float32)
    return _split(_raster.view_factors, per_point, (*_field(field), int(azimuths), float(reach), float(min_step_relative)),
                  out)


def visibility(points: np.ndarray, to_lamp: np.ndarray, lamp_distance: np.ndarray, angular_radius: np.ndarray,
               field) -> np.ndarray:
    """Fraction of each point's lamp disc over the height field, float32 (N,): behind :func:`shading.shadow_visibility`.

    Parameters
    ----------
    points, to_lamp : ndarray, shape (N, 3), float64
        World points (metres) and the unit direction to the lamp from each.
    lamp_distance : ndarray, shape (N,), float64
        Metres (``inf`` for a directional lamp).
    angular_radius : ndarray, shape (N,), float64
        The lamp's disc as seen from each point, radians (0: a point lamp).
    field : HeightField
    """
    per_point = [np.ascontiguousarray(points, dtype=np.float64), np.ascontiguousarray(to_lamp, dtype=np.float64),
                 np.ascontiguousarray(lamp_distance, dtype=np.float64),
                 np.ascontiguousarray(angular_radius, dtype=np.float64)]
    out = np.empty(len(per_point[0]), np.float32)
    return _split(_raster.visibility, per_point, _field(field), out)


def shade(albedo: np.ndarray, points: np.ndarray, normals: np.ndarray, sky: np.ndarray, ambient: np.ndarray,
          lamps: np.ndarray, camera_pos: np.ndarray, specular: np.ndarray, shininess: np.ndarray, field,
          out: np.ndarray | None = None) -> np.ndarray:
    """Each point lit by the sky and the lamps, float32 (N, 3): the kernel behind :func:`shading.shade`.

    Parameters
    ----------
    albedo : ndarray, shape (N, 3), float32
    points, normals : ndarray, shape (N, 3), float64
    sky, specular, shininess : ndarray, shape (N,), float32
    ambient : ndarray, shape (3,), float32
    lamps : ndarray, shape (L, 21), float64
        :func:`shading.lamp_table`.
    camera_pos : ndarray, shape (3,), float64
    field : HeightField
    out : ndarray, shape (N, 3), float32, optional
        May be ``albedo`` (each point's albedo is read before its colour is written).
    """
    albedo = np.ascontiguousarray(albedo, dtype=np.float32)
    per_point = [albedo, np.ascontiguousarray(points, dtype=np.float64), np.ascontiguousarray(normals, dtype=np.float64),
                 np.ascontiguousarray(sky, dtype=np.float32), np.ascontiguousarray(specular, dtype=np.float32),
                 np.ascontiguousarray(shininess, dtype=np.float32)]
    if out is None:
        out = np.empty_like(albedo)
    shared = (np.ascontiguousarray(ambient, dtype=np.float32), np.ascontiguousarray(camera_pos, dtype=np.float64),
              np.ascontiguousarray(lamps, dtype=np.float64), *_field(field))

    return _split(_raster.shade, per_point, shared, out)


def shade_frame(albedo: np.ndarray, pixels: np.ndarray, points: np.ndarray, walls: np.ndarray,
                wall_normals: np.ndarray, sky: np.ndarray, geoms: np.ndarray, geom_specular: np.ndarray,
                geom_shininess: np.ndarray, ambient: np.ndarray, lamps: np.ndarray, camera_pos: np.ndarray, field,
                out: np.ndarray) -> np.ndarray:
    """Light a frame's points into its 8-bit pixels, in one C pass: what :func:`shade` and NumPy did around it.

    Each point's albedo is its pixel's in ``albedo`` as ``astype(float32) / 255``,
    its specular and shininess its geom's, its normal up or (``walls``) its
    wall's; its colour is :func:`shade`'s, written as ``rint(x * 255)`` clipped
    to 0..255 into its pixel of ``out``; the other pixels of ``out`` are left
    as they are. The same bytes as that NumPy (tests/test_shading_kernel.py).

    Parameters
    ----------
    albedo, out : ndarray, shape (H, W, 3), uint8
        MuJoCo's unlit pass; the frame (C-contiguous, written in place).
    pixels : ndarray, shape (N,)
        Each point's pixel, as a flat index into H x W.
    points : ndarray, shape (N, 3), float64
    walls : ndarray, shape (M,), ascending
        The points on walls; ``wall_normals`` (M, 3) theirs.
    sky : ndarray, shape (N,), float32
    geoms : ndarray, shape (N,)
        Each point's geom id, into ``geom_specular`` and ``geom_shininess`` (float32).
    ambient, lamps, camera_pos, field
        As :func:`shade`.
    """
    if out.dtype != np.uint8 or not out.flags.c_contiguous or out.shape != albedo.shape:
        raise ValueError("shade_frame: out must be a C-contiguous uint8 array shaped like albedo")
    args = (np.ascontiguousarray(albedo, dtype=np.uint8).reshape(-1, 3),
            np.ascontiguousarray(pixels, dtype=np.int64), np.ascontiguousarray(points, dtype=np.float64),
            np.ascontiguousarray(walls, dtype=np.int64), np.ascontiguousarray(wall_normals, dtype=np.float64),
            np.ascontiguousarray(sky, dtype=np.float32), np.ascontiguousarray(geoms, dtype=np.int64),
            np.ascontiguousarray(geom_specular, dtype=np.float32), np.ascontiguousarray(geom_shininess, dtype=np.float32),
            np.ascontiguousarray(ambient, dtype=np.float32), np.ascontiguousarray(camera_pos, dtype=np.float64),
            np.ascontiguousarray(lamps, dtype=np.float64), *_field(field), out.reshape(-1, 3))
    # Each thread its own points (and so its own pixels): the frame is written without locks.
    _in_blocks(len(args[1]), lambda lo, hi: _raster.shade_frame(*args, lo, hi))
    return out
