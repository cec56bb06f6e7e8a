"""The numba kernels that pipeline/_native.c replaces, verbatim: the references of tests/test_native_kernels.py.

Copied from pipeline/stages/{valley,gap_edges,lines,skeleton,grey,spline}.py as
they were before the port (commit 4c041cf), decorators included, so that the
C functions are checked against the very code they replace. Test-only: the
package no longer imports numba for these stages.
"""

import numba
import numpy as np

@numba.njit(cache=True, nogil=True, fastmath=True, inline="always")
def _bilinear(g, x, y):
    h, w = g.shape
    if x < 0.0:
        x = 0.0
    if y < 0.0:
        y = 0.0
    if x > w - 1.0:
        x = w - 1.0
    if y > h - 1.0:
        y = h - 1.0
    x0 = int(x)
    y0 = int(y)
    if x0 > w - 2:
        x0 = w - 2
    if y0 > h - 2:
        y0 = h - 2
    fx = x - x0
    fy = y - y0
    top = g[y0, x0] * (1.0 - fx) + g[y0, x0 + 1] * fx
    bottom = g[y0 + 1, x0] * (1.0 - fx) + g[y0 + 1, x0 + 1] * fx
    return top * (1.0 - fy) + bottom * fy

@numba.njit(cache=True, nogil=True, fastmath=True, error_model="numpy")
def _valley_scale(g, sigma, side, response, nx, ny, scale):
    """One scale of the bar test on the smoothed image ``g``, keeping the maximum in place.

    The sides are read at the nearest pixel: ``g`` is smoothed by ``sigma`` >= 1
    px already, and this map only finds candidates (the seam is located on
    the full image later). Pixels closer than ``side + 1`` to the border
    get nothing.
    """
    h, w = g.shape
    m = int(side) + 2
    for i in range(m, h - m):
        for j in range(m, w - m):
            c = g[i, j]
            dxx = g[i, j + 1] - 2.0 * c + g[i, j - 1]
            dyy = g[i + 1, j] - 2.0 * c + g[i - 1, j]
            dxy = 0.25 * (g[i + 1, j + 1] - g[i + 1, j - 1] - g[i - 1, j + 1] + g[i - 1, j - 1])
            half = 0.5 * (dxx - dyy)
            root = np.sqrt(half * half + dxy * dxy)
            mean = 0.5 * (dxx + dyy)
            l1 = mean + root
            # l1 > |l2| is mean > 0 given l1 > 0: a valley, not a ridge or a saddle.
            if l1 <= 0.0 or mean <= 0.0:
                continue
            ax = l1 - dyy
            ay = dxy
            bx = dxy
            by = l1 - dxx
            if ax * ax + ay * ay >= bx * bx + by * by:
                vx, vy = ax, ay
            else:
                vx, vy = bx, by
            norm = np.sqrt(vx * vx + vy * vy)
            if norm <= 1e-12:
                continue
            vx /= norm
            vy /= norm
            ox = int(np.rint(side * vx))
            oy = int(np.rint(side * vy))
            bar = min(g[i + oy, j + ox], g[i - oy, j - ox]) - c
            if bar > response[i, j]:
                response[i, j] = bar
                nx[i, j] = vx
                ny[i, j] = vy
                scale[i, j] = sigma

@numba.njit(cache=True, nogil=True)
def _thin(response, nx, ny, out):
    h, w = response.shape
    for i in range(1, h - 1):
        for j in range(1, w - 1):
            r = response[i, j]
            if r <= 0.0:
                continue
            a = _bilinear(response, j + nx[i, j], i + ny[i, j])
            b = _bilinear(response, j - nx[i, j], i - ny[i, j])
            if r >= a and r >= b:
                out[i, j] = r

@numba.njit(cache=True, nogil=True)
def _peak(values, k):
    """Sub-sample offset of the extremum at ``k`` by a parabola through its neighbours."""
    if k <= 0 or k >= len(values) - 1:
        return 0.0
    a, b, c = values[k - 1], values[k], values[k + 1]
    den = a - 2.0 * b + c
    if den == 0.0:
        return 0.0
    shift = 0.5 * (a - c) / den
    return min(max(shift, -0.5), 0.5)

@numba.njit(cache=True, nogil=True)
def _median(values):
    return np.median(values) if len(values) else np.nan

@numba.njit(cache=True, nogil=True)
def _locate(offsets, profiles, search_px, max_half_width_px, side_px, out, plateau_fraction=0.1):
    n, k_len = profiles.shape
    o0 = offsets[0]
    step = offsets[1] - offsets[0]
    centre_index = int(round(-o0 / step))
    search = int(search_px / step)
    reach = max(2, int(np.ceil(max_half_width_px / step)))
    side = max(2, int(np.ceil(side_px / step)))
    clear = max(1, int(np.ceil(1.0 / step)))
    for i in range(n):
        p = profiles[i]
        lo = max(1, centre_index - search)
        hi = min(k_len - 2, centre_index + search)
        k0 = lo
        for k in range(lo, hi + 1):
            if p[k] < p[k0]:
                k0 = k
        # The plates' level: the brightest sample where an edge may lie (the search
        # window and a reach beyond it); a window inside a wide gap's floor sees only
        # the floor's noise.
        tlo = max(1, lo - reach)
        thi = min(k_len - 2, hi + reach)
        top = p[tlo]
        for k in range(tlo, thi + 1):
            top = max(top, p[k])
        # A wide gap's floor is a plateau (flat black where no light reaches): the
        # edges lie beyond its ends, not within reach of its first sample. The
        # plateau is the run about the floor within plateau_fraction (a tenth) of that
        # range of it (a single sample for a blurred V-shaped gap).
        flat = p[k0] + plateau_fraction * (top - p[k0])
        ka0 = k0
        while ka0 > 1 and p[ka0 - 1] <= flat:
            ka0 -= 1
        kb0 = k0
        while kb0 < k_len - 2 and p[kb0 + 1] <= flat:
            kb0 += 1
        # Derivative by central differences; edges at its extremes either side of the floor.
        kl0 = max(1, ka0 - reach)
        kr1 = min(k_len - 2, kb0 + reach)
        kl = -1
        slope_l = 0.0
        for k in range(kl0, ka0 + 1):
            d = p[k + 1] - p[k - 1]
            if d < slope_l:
                slope_l = d
                kl = k
        kr = -1
        slope_r = 0.0
        for k in range(kb0, kr1 + 1):
            d = p[k + 1] - p[k - 1]
            if d > slope_r:
                slope_r = d
                kr = k
        if kl < 0 or kr < 0 or kr - kl < 1:
            continue
        deriv = np.empty(3)
        for m in range(3):
            deriv[m] = p[kl + m] - p[kl + m - 2] if kl + m - 2 >= 0 and kl + m < k_len else 0.0
        left0 = kl + _peak(deriv, 1)
        for m in range(3):
            deriv[m] = p[kr + m] - p[kr + m - 2] if kr + m - 2 >= 0 and kr + m < k_len else 0.0
        right0 = kr + _peak(deriv, 1)
        # Plate levels just beyond each edge, clear of its blur.
        a1 = int(np.floor(left0)) - clear
        a0 = max(0, a1 - side)
        b0 = int(np.ceil(right0)) + clear
        b1 = min(k_len - 1, b0 + side)
        if a1 - a0 < 2 or b1 - b0 < 2:
            continue
        left_level = _median(p[a0:a1 + 1])
        right_level = _median(p[b0:b1 + 1])
        ka = int(np.floor(left0))
        kb = int(np.ceil(right0))
        kf = k0
        for k in range(max(ka, 0), min(kb, k_len - 1) + 1):
            if p[k] < p[kf]:
                kf = k
        floor = p[kf]
        depth = min(left_level, right_level) - floor
        if depth <= 0.0:
            continue
        # Half-way crossings, searched outwards from the floor.
        half = 0.5 * (left_level + floor)
        left = np.nan
        for k in range(kf, 0, -1):
            if p[k - 1] >= half:
                # p[k] < half here: the walk started below it and stops at the first sample above.
                left = k - (half - p[k]) / (p[k - 1] - p[k])
                break
        half = 0.5 * (right_level + floor)
        right = np.nan
        for k in range(kf, k_len - 1):
            if p[k + 1] >= half:
                right = k + (half - p[k]) / (p[k + 1] - p[k])
                break
        if np.isnan(left) or np.isnan(right):
            continue
        # A crossing far from its steepest step belongs to something else (texture, a shadow beyond).
        if abs(left - left0) > 1.5 / step + 1 or abs(right - right0) > 1.5 / step + 1:
            continue
        out[i, 0] = o0 + left * step
        out[i, 1] = o0 + right * step
        out[i, 2] = floor
        out[i, 3] = left_level
        out[i, 4] = right_level
        # Step height over steepest slope: how wide each edge is (px).
        out[i, 5] = (left_level - floor) / (-slope_l / (2.0 * step))
        out[i, 6] = (right_level - floor) / (slope_r / (2.0 * step))

@numba.njit(cache=True, nogil=True)
def _vote(us, vs, weights, angle_bins, spread, cos_t, sin_t, rho_min, rho_step, n_rho, acc):
    n_theta = len(cos_t)
    for i in range(len(us)):
        for d in range(-spread, spread + 1):
            k = angle_bins[i] + d
            if k < 0:
                k += n_theta
                # Past a half turn the normal flips, and so does rho.
                rho = -(us[i] * cos_t[k] + vs[i] * sin_t[k])
            elif k >= n_theta:
                k -= n_theta
                rho = -(us[i] * cos_t[k] + vs[i] * sin_t[k])
            else:
                rho = us[i] * cos_t[k] + vs[i] * sin_t[k]
            r = int(np.floor((rho - rho_min) / rho_step + 0.5))
            if 0 <= r < n_rho:
                acc[k, r] += weights[i]

@numba.njit(cache=True, nogil=True)
def _bfs(skel, start_r, start_c, dist, pred):
    """Breadth-first distances (8-neighbour hops) over skeleton pixels from a start pixel."""
    h, w = skel.shape
    queue = np.empty(h * w, np.int64)
    head = 0
    tail = 0
    dist[start_r, start_c] = 0
    pred[start_r, start_c] = -1
    queue[tail] = start_r * w + start_c
    tail += 1
    last = queue[0]
    while head < tail:
        idx = queue[head]
        head += 1
        last = idx
        r = idx // w
        c = idx % w
        for dr in range(-1, 2):
            for dc in range(-1, 2):
                rr = r + dr
                cc = c + dc
                if (dr != 0 or dc != 0) and 0 <= rr < h and 0 <= cc < w and skel[rr, cc] and dist[rr, cc] < 0:
                    dist[rr, cc] = dist[r, c] + 1
                    pred[rr, cc] = idx
                    queue[tail] = rr * w + cc
                    tail += 1
    return last

@numba.njit(cache=True, nogil=True)
def _grey_paper(rgb):
    h, w = rgb.shape[0], rgb.shape[1]
    out = np.empty((h, w), np.uint8)
    for i in range(h):
        for j in range(w):
            # (3 R + 6 G + B) / 10 in integers: exact, rounded half up.
            s = 3 * np.int32(rgb[i, j, 0]) + 6 * np.int32(rgb[i, j, 1]) + np.int32(rgb[i, j, 2])
            out[i, j] = (s + 5) // 10
    return out

@numba.njit(cache=True, nogil=True)
def _assemble(first, values, weights, points, n_coef):
    """Upper band storage of ``B^T W B`` and ``B^T W P`` for a B-spline design (``values[i, a]`` at column ``first[i] + a``)."""
    n, width = values.shape
    band = np.zeros((width, n_coef))
    rhs = np.zeros((n_coef, 2))
    for i in range(n):
        w = weights[i]
        if w == 0.0:
            continue
        j0 = first[i]
        for a in range(width):
            va = w * values[i, a]
            rhs[j0 + a, 0] += va * points[i, 0]
            rhs[j0 + a, 1] += va * points[i, 1]
            for c in range(a, width):
                band[width - 1 - (c - a), j0 + c] += va * values[i, c]
    return band, rhs

@numba.njit(cache=True, nogil=True)
def _evaluate_design(first, values, coef):
    n, width = values.shape
    out = np.zeros((n, 2))
    for i in range(n):
        for a in range(width):
            out[i, 0] += values[i, a] * coef[first[i] + a, 0]
            out[i, 1] += values[i, a] * coef[first[i] + a, 1]
    return out
