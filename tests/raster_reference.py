"""The numba kernels that bogie_sim/world/_raster.c replaces, verbatim: the references of tests/test_raster_kernels.py.

Copied from bogie_sim/world/occlusion.py (next_level, _horizon, _view_factors) and
bogie_sim/world/shading.py (_disc_above, _visibility) as they were before the port
(commit cf6c4d8), decorators included, so that the C functions are checked against
the very code they replace. Test-only: the package no longer imports numba.
"""

import numpy as np
from numba import njit, prange

# occlusion.MIN_STEP_RELATIVE, which _horizon reads as a global.
MIN_STEP_RELATIVE = 0.05


@njit(cache=True)
def next_level(levels, height):  # pragma: no cover - numba
    """Index of the lowest of the ascending ``levels`` above ``height``; -1 when none is."""
    for k in range(levels.shape[0]):
        if levels[k] > height:
            return k
    return -1


@njit(cache=True)
def _horizon(px, py, pz, ux, uy, r, reach, heights, levels, distances, origin_x, origin_y, cell):  # pragma: no cover
    """Tangent of the horizon elevation from ``(px, py, pz)`` along ``(ux, uy)`` (0: the horizontal).

    Empty-space skipping: from a sample whose cell is at height ``h``, no
    cell nearer than the distance to the next height level above
    ``max(h, pz)`` can raise the horizon, so the march jumps that far
    (sphere tracing on the level's distance transform). Once over the
    tallest level the horizon can only fall: the march stops.
    """
    rows, cols = heights.shape
    best = 0.0
    tolerance = 1e-6
    while r < reach:
        col = int(np.floor((px + r * ux - origin_x) / cell + 0.5))
        row = int(np.floor((py + r * uy - origin_y) / cell + 0.5))
        if row < 0 or col < 0 or row >= rows or col >= cols:
            break
        height = heights[row, col]
        rise = (height - pz) / r
        if rise > best:
            best = rise
        index = next_level(levels, max(height, pz) + tolerance)
        if index < 0:
            break
        skip = distances[index, row, col] - 0.75 * cell
        r += max(skip, MIN_STEP_RELATIVE * r, 0.5 * cell)
    return best


@njit(cache=True, parallel=True)
def _view_factors(points, wall, normal_azimuth, base_azimuth, start, heights, levels, distances, origin_x,
                  origin_y, cell, azimuths, reach):  # pragma: no cover - numba
    count = points.shape[0]
    out = np.empty(count, np.float32)
    for i in prange(count):
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        r0 = max(0.75 * cell if not wall[i] else 1.5 * cell, start[i])
        tangents = np.empty(azimuths)
        for k in range(azimuths):
            phi = base_azimuth[i] + 2.0 * np.pi * k / azimuths
            if wall[i] and np.cos(phi - normal_azimuth[i]) <= 0.0:
                tangents[k] = 0.0
                continue
            tangents[k] = _horizon(px, py, pz, np.cos(phi), np.sin(phi), r0, reach, heights, levels, distances,
                                   origin_x, origin_y, cell)
        total = 0.0
        if wall[i]:
            for k in range(azimuths):
                facing = np.cos(base_azimuth[i] + 2.0 * np.pi * k / azimuths - normal_azimuth[i])
                if facing > 0.0:
                    e = np.arctan(tangents[k])
                    total += facing * (0.25 * np.pi - 0.5 * e - 0.25 * np.sin(2.0 * e))
            out[i] = 2.0 * total / azimuths
        else:
            # cos^2 e = 1 / (1 + t^2), integrated over each sector with the
            # horizon's tangent linear in azimuth between its two samples
            # (exact for a straight wall near the sector's ends' bisector;
            # the mean of 1/(1+t^2) over a linear t is d(atan t) / dt).
            for k in range(azimuths):
                t0, t1 = tangents[k], tangents[(k + 1) % azimuths]
                if abs(t1 - t0) > 1e-9:
                    total += (np.arctan(t1) - np.arctan(t0)) / (t1 - t0)
                else:
                    total += 1.0 / (1.0 + t0 * t0)
            out[i] = total / azimuths
    return out


@njit(cache=True)
def _disc_above(elevation, horizon, radius):  # pragma: no cover - numba
    """Fraction of a lamp's disc (angular radius ``radius``, centre at ``elevation``) above a straight horizon.

    The area of the circular segment above the line at ``horizon`` (radians), as a fraction of the disc:
    ``1/2 + (u sqrt(1 - u^2) + asin(u)) / pi`` with ``u = (elevation - horizon) / radius``.
    """
    if radius <= 0.0:
        return 1.0 if horizon < elevation else 0.0
    u = (elevation - horizon) / radius
    if u >= 1.0:
        return 1.0
    if u <= -1.0:
        return 0.0
    return 0.5 + (u * np.sqrt(1.0 - u * u) + np.arcsin(u)) / np.pi


@njit(cache=True, parallel=True)
def _visibility(points, to_lamp, lamp_distance, angular_radius, heights, levels, distances, origin_x, origin_y,
                cell):  # pragma: no cover - numba
    """The fraction of each point's lamp disc that clears the height field (0 in umbra, 1 fully lit).

    The march goes along the lamp's azimuth and keeps the highest occluder
    elevation seen from the point; the lamp's disc (seen ``angular_radius``
    wide) is lit above that horizon (:func:`_disc_above`): exact for an edge
    across the lamp's azimuth, which is what casts a plate's shadow. Only a
    cell above the disc's lowest ray can rise into it, and none lies nearer
    (horizontally) than the distance to the next height level above that ray:
    the march skips that far (the same empty-space skipping as the sky-view
    horizon search). A point lamp (radius 0) has the hard shadow of its centre.
    """
    count = points.shape[0]
    rows, cols = heights.shape
    out = np.ones(count, np.float32)
    for i in prange(count):
        lx, ly, lz = to_lamp[i, 0], to_lamp[i, 1], to_lamp[i, 2]
        horizontal = np.sqrt(lx * lx + ly * ly)
        if horizontal < 1e-9:
            continue  # the lamp straight above: nothing overhangs
        ux, uy = lx / horizontal, ly / horizontal
        elevation = np.arctan2(lz, horizontal)
        radius = angular_radius[i]
        lowest = np.tan(max(elevation - radius, -1.5))
        highest = np.inf if elevation + radius >= 0.5 * np.pi - 1e-9 else np.tan(elevation + radius)
        reach = lamp_distance[i] * horizontal  # no occluder beyond the lamp
        # Start one cell out, a little above the surface (no self-shadowing).
        s = 1.0 * cell
        z0 = points[i, 2] + 0.5 * cell
        best = -np.inf
        while s < reach:
            x = points[i, 0] + s * ux
            y = points[i, 1] + s * uy
            col = int(np.floor((x - origin_x) / cell + 0.5))
            row = int(np.floor((y - origin_y) / cell + 0.5))
            if row < 0 or col < 0 or row >= rows or col >= cols:
                break
            rise = (heights[row, col] - z0) / s
            if rise > best:
                best = rise
                if best >= highest:
                    break  # the whole disc is hidden
            index = next_level(levels, z0 + s * lowest)
            if index < 0:
                break  # above everything: nothing can rise into the disc any more
            skip = max(distances[index, row, col] - 0.75 * cell, 0.5 * cell)
            s += skip
        if best > lowest:
            out[i] = _disc_above(elevation, np.arctan(best), radius)
    return out
