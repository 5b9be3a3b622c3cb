"""Compiled (numba) kernels of the distortion chain and its inverse.

Each kernel does, point by point and in one pass, what the composable chain of
:mod:`wfc3gwcs.distortion` does with one numpy array per step. They take plain float64
arrays and parameter vectors (see :mod:`wfc3gwcs.fast.fused` for how these are read off the
chain's models) and run in parallel over points. ``has_table`` is ``True`` or ``None``: with
``None`` numba prunes the table code at compile time (a separate specialisation), so the
zero-table case carries none of it.

Parameter vector ``p`` of the forward chain (all positions in pixels):

====== ==========================================================================
index  meaning
====== ==========================================================================
0, 1   to_paper shifts (x, y): astropy -> paper convention (+0.5)
2, 3   polynomial centre shifts (-2048, -1024)
4, 5   polynomial normalisation scales (1/2048, 1/1024)
6-15   poly_x ``Polynomial2D`` parameters in astropy order c0_0 c1_0 c2_0 c3_0 c0_1
       c0_2 c0_3 c1_1 c1_2 c2_1
16-25  poly_y, same order
26-31  first affine (chip2_to_chip1, identity for chip 1): m00 m01 m10 m11 t0 t1
32-37  second affine (to_meta): m00 m01 m10 m11 t0 t1
====== ==========================================================================
"""

from __future__ import annotations

import math
import types

import numpy as np
from numba import njit, prange

N_PARAMS = 38


def _compile(func):
    """Return the parallel and the serial compiled kernel of ``func``.

    numba keys its on-disk cache by the Python function's qualified name, so the serial
    variant is compiled from a copy with a name of its own: otherwise the two would share
    (and overwrite) one cache entry and the "parallel" kernel could load serial code.
    """
    serial = types.FunctionType(func.__code__, func.__globals__, func.__name__ + "_serial",
                                func.__defaults__, func.__closure__)
    serial.__qualname__ = func.__qualname__ + "_serial"
    return (njit(cache=True, parallel=True, error_model="numpy")(func),
            njit(cache=True, error_model="numpy")(serial))

#: Points per chunk of the inverse kernels (temporaries stay in cache; chunks run in
#: parallel).
CHUNK = 2048

#: Fixed-point steps before the single Newton step of the vectorised inverse: each step
#: brings the seed ~15x closer, so after 6 the Newton step is ~1e-4 px and leaves < 1e-12.
FAST_SEED_STEPS = 6

#: Bound (1/px) on |Hessian| / (2 min |Jacobian|) of the Table A polynomials over a chip:
#: their second derivatives are below 1e-5 /px (e.g. 2 b_5 / 1024**2 = 6e-6 /px), so 1e-4
#: holds with a factor 10 to spare (checked by the tests for all 20 solutions).
NEWTON_CURVATURE = 1e-4


@njit(cache=True, inline="always", error_model="numpy")
def _poly(c, o, u, v):
    # Polynomial2D(3), parameters c[o:o+10] in astropy order.
    return (c[o] + u * (c[o + 1] + u * (c[o + 2] + u * c[o + 3]))
            + v * (c[o + 4] + v * (c[o + 5] + v * c[o + 6]))
            + u * v * (c[o + 7] + v * c[o + 8] + u * c[o + 9]))


@njit(cache=True, inline="always", error_model="numpy")
def _poly_grad(c, o, u, v):
    du = (c[o + 1] + 2.0 * c[o + 2] * u + 3.0 * c[o + 3] * u * u
          + v * (c[o + 7] + v * c[o + 8] + 2.0 * u * c[o + 9]))
    dv = (c[o + 4] + 2.0 * c[o + 5] * v + 3.0 * c[o + 6] * v * v
          + u * (c[o + 7] + 2.0 * v * c[o + 8] + u * c[o + 9]))
    return du, dv


@njit(cache=True, inline="always", error_model="numpy")
def _zone(edges, v):
    # Zone index; a point on a line belongs to the zone above it.
    z = 0
    for k in range(1, edges.size - 1):
        if v >= edges[k]:
            z = k
    return z


@njit(cache=True, inline="always", error_model="numpy")
def _interval(nodes, start, count, v):
    # Nodes (i0, i1), weight t and 1/span of v inside the zone [start, start+count).
    if count == 1:
        return start, start, 0.0, 0.0
    i0 = start
    for k in range(start + 1, start + count - 1):
        if v >= nodes[k]:
            i0 = k
    i1 = i0 + 1
    inv = 1.0 / (nodes[i1] - nodes[i0])
    return i0, i1, (v - nodes[i0]) * inv, inv


@njit(cache=True, inline="always", error_model="numpy")
def _table(g, tx, ty, x, y, zx, zy):
    """Bilinear table values and Jacobian at (x, y) inside zones (zx, zy)."""
    _, xstart, xcount, xnodes, _, ystart, ycount, ynodes = g
    i0, i1, t, kx = _interval(xnodes, xstart[zx], xcount[zx], x)
    j0, j1, s, ky = _interval(ynodes, ystart[zy], ycount[zy], y)
    a00, a01, a10, a11 = tx[j0, i0], tx[j0, i1], tx[j1, i0], tx[j1, i1]
    b00, b01, b10, b11 = ty[j0, i0], ty[j0, i1], ty[j1, i0], ty[j1, i1]
    abot, atop = a00 + t * (a01 - a00), a10 + t * (a11 - a10)
    bbot, btop = b00 + t * (b01 - b00), b10 + t * (b11 - b10)
    vx = abot + s * (atop - abot)
    vy = bbot + s * (btop - bbot)
    vxx = ((1.0 - s) * (a01 - a00) + s * (a11 - a10)) * kx
    vxy = (atop - abot) * ky
    vyx = ((1.0 - s) * (b01 - b00) + s * (b11 - b10)) * kx
    vyy = (btop - bbot) * ky
    return vx, vy, vxx, vxy, vyx, vyy


@njit(cache=True, inline="always", error_model="numpy")
def _forward_point(p, g, tx, ty, has_table, x, y):
    xp = x + p[0]
    yp = y + p[1]
    u = (xp + p[2]) * p[4]
    v = (yp + p[3]) * p[5]
    xc = xp + _poly(p, 6, u, v)
    yc = yp + _poly(p, 16, u, v)
    if has_table is not None:
        xedges, yedges = g[0], g[4]
        lx, ly, _, _, _, _ = _table(g, tx, ty, xp, yp, _zone(xedges, xp), _zone(yedges, yp))
        xc += lx
        yc += ly
    x1 = p[26] * xc + p[27] * yc + p[30]
    y1 = p[28] * xc + p[29] * yc + p[31]
    return p[32] * x1 + p[33] * y1 + p[36], p[34] * x1 + p[35] * y1 + p[37]


def _distortion_forward(p, g, tx, ty, has_table, x, y, out_x, out_y, fill):
    """Detector (astropy pixels) -> meta (paper). Returns the count of off-chip points.

    Off-chip or non-finite points get ``fill`` in both outputs.
    """
    xedges, yedges = g[0], g[4]
    x_lo, x_hi = xedges[0], xedges[xedges.size - 1]
    y_lo, y_hi = yedges[0], yedges[yedges.size - 1]
    n = x.size
    bad = np.zeros(n, dtype=np.bool_)
    for i in prange(n):
        xp = x[i] + p[0]
        yp = y[i] + p[1]
        if not (xp >= x_lo and xp <= x_hi and yp >= y_lo and yp <= y_hi):
            out_x[i] = fill
            out_y[i] = fill
            bad[i] = True
            continue
        out_x[i], out_y[i] = _forward_point(p, g, tx, ty, has_table, x[i], y[i])
    return bad.sum()


@njit(cache=True, inline="always", error_model="numpy")
def _poly_residual(p, x, y, xc, yc):
    """Residual ``x + P(x) - xc`` and its Jacobian, for the polynomial alone."""
    u = (x + p[2]) * p[4]
    v = (y + p[3]) * p[5]
    pxu, pxv = _poly_grad(p, 6, u, v)
    pyu, pyv = _poly_grad(p, 16, u, v)
    return (x + _poly(p, 6, u, v) - xc, y + _poly(p, 16, u, v) - yc,
            1.0 + pxu * p[4], pxv * p[5], pyu * p[4], 1.0 + pyv * p[5])


@njit(cache=True, inline="always", error_model="numpy")
def _newton(p, g, tx, ty, use_table, zx, zy, xc, yc, x, y, tol, max_iter):
    for _ in range(max_iter):
        fx, fy, j11, j12, j21, j22 = _poly_residual(p, x, y, xc, yc)
        if use_table:
            lx, ly, lxx, lxy, lyx, lyy = _table(g, tx, ty, x, y, zx, zy)
            fx += lx
            fy += ly
            j11 += lxx
            j12 += lxy
            j21 += lyx
            j22 += lyy
        det = j11 * j22 - j12 * j21
        sx = (j22 * fx - j12 * fy) / det
        sy = (j11 * fy - j21 * fx) / det
        x -= sx
        y -= sy
        if not (math.isfinite(sx) and math.isfinite(sy)):
            return x, y, False
        if abs(sx) < tol and abs(sy) < tol:
            return x, y, True
        # On the smooth polynomial Newton converges quadratically: the error left after a
        # step s is below NEWTON_CURVATURE * s**2, so a step of 1e-3 px already leaves
        # < 1e-10 px and the confirming step can be skipped.
        if use_table is False and NEWTON_CURVATURE * (sx * sx + sy * sy) < tol:
            return x, y, True
    return x, y, False


@njit(cache=True, inline="always", error_model="numpy")
def _snap(edges, z, v, slack):
    lo = edges[z]
    hi = edges[z + 1]
    top = hi if z == edges.size - 2 else np.nextafter(hi, -np.inf)
    inside = v >= lo - slack and v <= top + slack
    if inside:
        v = min(max(v, lo), top)
    return v, inside


@njit(cache=True, inline="always", error_model="numpy")
def _to_corrected(q, X, Y):
    # q: inverse affines (to_meta^-1 then chip2_to_chip1^-1), 12 values.
    x1 = q[0] * X + q[1] * Y + q[4]
    y1 = q[2] * X + q[3] * Y + q[5]
    return q[6] * x1 + q[7] * y1 + q[10], q[8] * x1 + q[9] * y1 + q[11]


@njit(cache=True, inline="always", error_model="numpy")
def _fast_poly_inverse(p, xc, yc):
    """Branch-free polynomial inverse: FAST_SEED_STEPS fixed-point steps, one Newton step.

    Returns the solution and the squared last step; the solution is exact to ``tol`` when
    ``NEWTON_CURVATURE * step**2 < tol`` (else the caller takes the iterative path).
    Written without branches so that the compiler vectorises it across points.
    """
    x, y = xc, yc
    for _ in range(FAST_SEED_STEPS):
        u = (x + p[2]) * p[4]
        v = (y + p[3]) * p[5]
        x, y = xc - _poly(p, 6, u, v), yc - _poly(p, 16, u, v)
    fx, fy, j11, j12, j21, j22 = _poly_residual(p, x, y, xc, yc)
    inv = 1.0 / (j11 * j22 - j12 * j21)
    sx = (j22 * fx - j12 * fy) * inv
    sy = (j11 * fy - j21 * fx) * inv
    return x - sx, y - sy, sx * sx + sy * sy


@njit(cache=True, inline="always", error_model="numpy")
def _slow_poly_inverse(p, g, tx, ty, xc, yc, tol, max_iter):
    # Seed: four fixed-point steps x <- xc - P(x), then iterate Newton to convergence.
    x0, y0 = xc, yc
    for _ in range(4):
        u = (x0 + p[2]) * p[4]
        v = (y0 + p[3]) * p[5]
        x0, y0 = xc - _poly(p, 6, u, v), yc - _poly(p, 16, u, v)
    return _newton(p, g, tx, ty, False, 0, 0, xc, yc, x0, y0, tol, max_iter)


@njit(cache=True, inline="always", error_model="numpy")
def _finish_point(p, g, tx, ty, has_table, reach, xc, yc, x0, y0, tol, max_iter, zone_slack,
                  edge_slack):
    """From the polynomial-only preimage (x0, y0): the table phase, the chip check, and the
    shift back to astropy pixels. Returns ``(x, y, on_chip)``."""
    xedges, yedges = g[0], g[4]
    if has_table is not None:
        zx_lo, zx_hi = _zone(xedges, x0 - reach), _zone(xedges, x0 + reach)
        zy_lo, zy_hi = _zone(yedges, y0 - reach), _zone(yedges, y0 + reach)
        found = False
        sx, sy, cnt = 0.0, 0.0, 0
        rx, ry = np.nan, np.nan
        for combo in range(4):
            zx = zx_hi if combo < 2 else zx_lo
            zy = zy_hi if combo % 2 == 0 else zy_lo
            if combo == 1 and zy_lo == zy_hi:
                continue
            if combo == 2 and zx_lo == zx_hi:
                continue
            if combo == 3 and (zx_lo == zx_hi or zy_lo == zy_hi):
                continue
            xs, ys, conv = _newton(p, g, tx, ty, True, zx, zy, xc, yc, x0, y0, tol, max_iter)
            if not conv:
                continue
            xs, inx = _snap(xedges, zx, xs, zone_slack)
            ys, iny = _snap(yedges, zy, ys, zone_slack)
            if inx and iny and not found:
                rx, ry = xs, ys
                found = True
            sx += xs
            sy += ys
            cnt += 1
        if not found:
            if cnt == 0:
                return np.nan, np.nan, False
            rx, ry = sx / cnt, sy / cnt
        x0, y0 = rx, ry
    x_lo, x_hi = xedges[0], xedges[xedges.size - 1]
    y_lo, y_hi = yedges[0], yedges[yedges.size - 1]
    on = (x0 >= x_lo - edge_slack and x0 <= x_hi + edge_slack
          and y0 >= y_lo - edge_slack and y0 <= y_hi + edge_slack)
    x0 = min(max(x0, x_lo), x_hi)
    y0 = min(max(y0, y_lo), y_hi)
    return x0 - p[0], y0 - p[1], on


@njit(cache=True, inline="always", error_model="numpy")
def _inverse_chunk(q, p, g, tx, ty, has_table, reach, X, Y, out_x, out_y, fill, tol,
                   max_iter, zone_slack, edge_slack):
    """Invert one chunk of meta (X, Y) (paper) into out_x, out_y (astropy pixels).

    First a branch-free pass over the chunk (vectorised), then per point either its result
    or, where the fast pass did not converge (or the input is not finite), the iterative
    path. Returns the number of points with no preimage on the chip (they get ``fill``).
    """
    m = X.size
    xc = np.empty(m)
    yc = np.empty(m)
    x0 = np.empty(m)
    y0 = np.empty(m)
    s2 = np.empty(m)
    for k in range(m):
        a, b = _to_corrected(q, X[k], Y[k])
        xc[k] = a
        yc[k] = b
        x0[k], y0[k], s2[k] = _fast_poly_inverse(p, a, b)
    bad = 0
    for k in range(m):
        if not (NEWTON_CURVATURE * s2[k] < tol):
            ok = math.isfinite(xc[k]) and math.isfinite(yc[k])
            if ok:
                x0[k], y0[k], ok = _slow_poly_inverse(p, g, tx, ty, xc[k], yc[k], tol,
                                                      max_iter)
            if not ok:
                out_x[k] = fill
                out_y[k] = fill
                bad += 1
                continue
        x, y, on = _finish_point(p, g, tx, ty, has_table, reach, xc[k], yc[k], x0[k], y0[k],
                                 tol, max_iter, zone_slack, edge_slack)
        if on:
            out_x[k] = x
            out_y[k] = y
        else:
            out_x[k] = fill
            out_y[k] = fill
            bad += 1
    return bad


def _distortion_inverse(q, p, g, tx, ty, has_table, reach, X, Y, out_x, out_y, fill, tol,
                        max_iter, zone_slack, edge_slack):
    """Meta (paper) -> detector (astropy pixels), in chunks of CHUNK points. Returns the
    count of points with no preimage on the chip (they get ``fill``)."""
    n = X.size
    nchunks = (n + CHUNK - 1) // CHUNK
    bad = np.zeros(nchunks, dtype=np.int64)
    for c in prange(nchunks):
        lo = c * CHUNK
        hi = min(lo + CHUNK, n)
        bad[c] = _inverse_chunk(q, p, g, tx, ty, has_table, reach, X[lo:hi], Y[lo:hi],
                                out_x[lo:hi], out_y[lo:hi], fill, tol, max_iter, zone_slack,
                                edge_slack)
    return bad.sum()


distortion_forward, distortion_forward_serial = _compile(_distortion_forward)
distortion_inverse, distortion_inverse_serial = _compile(_distortion_inverse)


# -- tangent plane <-> sky ---------------------------------------------------------------
#
# Sky parameter vector ``s`` (see ``sky_params``): the two arcsec -> deg scales (x, y),
# then the celestial longitude and latitude of the tangent point and the native longitude
# of the celestial pole, all three in radians, then sin and cos of that latitude. Gnomonic
# (TAN) projection with the native <-> celestial rotation of Calabretta & Greisen (2002);
# with the usual native pole longitude of 180 deg this is the classic gnomonic
# (de)projection in standard coordinates (xi, eta), which needs fewer transcendentals.

_D2R = math.pi / 180.0


def sky_params(scale_x: float, scale_y: float, lon: float, lat: float,
               lon_pole: float) -> np.ndarray:
    """Sky parameter vector from the arcsec -> deg scales and the rotation's angles (deg)."""
    lat_r = math.radians(lat)
    return np.array([scale_x, scale_y, math.radians(lon), lat_r, math.radians(lon_pole),
                     math.sin(lat_r), math.cos(lat_r)])
_R0 = 180.0 / math.pi


@njit(cache=True, inline="always", error_model="numpy")
def _wrap360(a):
    # a in (-360, 720): bring it into [0, 360) without fmod.
    if a < 0.0:
        a += 360.0
    elif a >= 360.0:
        a -= 360.0
    return a


@njit(cache=True, inline="always", error_model="numpy")
def _tan_to_sky(s, xi, eta):
    x = xi * s[0] * _D2R
    y = eta * s[1] * _D2R
    ap, pp = s[2], s[4]
    sd, cd = s[5], s[6]
    if pp == math.pi:
        den = cd - y * sd
        alpha = _wrap360(math.degrees(ap + math.atan2(x, den)))
        # atan of the quotient (the denominator is a positive norm of O(1) values, so
        # plain sqrt is safe): cheaper than atan2 + hypot, equally accurate here.
        delta = math.degrees(math.atan((sd + y * cd) / math.sqrt(x * x + den * den)))
        return alpha, delta
    phi = math.atan2(x, -y)
    theta = math.atan2(1.0, math.hypot(x, y))
    dphi = phi - pp
    st, ct = math.sin(theta), math.cos(theta)
    cdp = math.cos(dphi)
    u = -ct * math.sin(dphi)
    v = st * cd - ct * sd * cdp
    w = st * sd + ct * cd * cdp
    alpha = _wrap360(math.degrees(ap + math.atan2(u, v)))
    return alpha, math.degrees(math.atan2(w, math.hypot(u, v)))


@njit(cache=True, inline="always", error_model="numpy")
def _sky_to_tan(s, alpha, delta):
    ap, pp = s[2], s[4]
    a = math.radians(alpha) - ap
    d = math.radians(delta)
    sdl, cdl = math.sin(d), math.cos(d)
    sd, cd = s[5], s[6]
    sa, ca = math.sin(a), math.cos(a)
    w = sdl * sd + cdl * cd * ca  # cos of the distance to the tangent point
    if not w > 0.0:
        return np.nan, np.nan
    if pp == math.pi:
        x = cdl * sa / w
        y = (sdl * cd - cdl * sd * ca) / w
    else:
        u = -cdl * sa
        v = sdl * cd - cdl * sd * ca
        phi = pp + math.atan2(u, v)
        r = math.hypot(u, v) / w
        x = r * math.sin(phi)
        y = -r * math.cos(phi)
    return x * _R0 / s[0], y * _R0 / s[1]




# -- whole pipeline: image pixels <-> sky -------------------------------------------------
#
# ``t``: meta -> tangent: the two meta shifts (-X0, -Y0), the two plate scales (arcsec per
# pixel), then the conformal matrix and translation (m00 m01 m10 m11 t0 t1): 10 values.
# ``box``: the image's bounding box (x_lo, x_hi, y_lo, y_hi), astropy pixels; points
# outside it get ``fill`` in both outputs when ``use_box``.


def _pixel_to_world(p, g, tx, ty, has_table, t, s, box, use_box, x, y, out_a, out_d, fill):
    xedges, yedges = g[0], g[4]
    x_lo, x_hi = xedges[0], xedges[xedges.size - 1]
    y_lo, y_hi = yedges[0], yedges[yedges.size - 1]
    for i in prange(x.size):
        xi_, yi_ = x[i], y[i]
        inside = xi_ >= box[0] and xi_ <= box[1] and yi_ >= box[2] and yi_ <= box[3]
        xp, yp = xi_ + p[0], yi_ + p[1]
        on_chip = xp >= x_lo and xp <= x_hi and yp >= y_lo and yp <= y_hi
        if (use_box and not inside) or not on_chip:
            out_a[i] = fill
            out_d[i] = fill
            continue
        X, Y = _forward_point(p, g, tx, ty, has_table, xi_, yi_)
        u = (X + t[0]) * t[2]
        v = (Y + t[1]) * t[3]
        xi = t[4] * u + t[5] * v + t[8]
        eta = t[6] * u + t[7] * v + t[9]
        out_a[i], out_d[i] = _tan_to_sky(s, xi, eta)


def _world_to_pixel(q, p, g, tx, ty, has_table, reach, tinv, s, box, use_box, alpha, delta,
                    out_x, out_y, fill, tol, max_iter, zone_slack, edge_slack):
    # tinv: inverse of the conformal affine (m00 m01 m10 m11 t0 t1), then the meta shifts
    # and plate scales as in ``t``. Per chunk: sky -> meta, then the chunked inverse.
    n = alpha.size
    nchunks = (n + CHUNK - 1) // CHUNK
    for c in prange(nchunks):
        lo = c * CHUNK
        hi = min(lo + CHUNK, n)
        X = np.empty(hi - lo)
        Y = np.empty(hi - lo)
        for k in range(hi - lo):
            xi, eta = _sky_to_tan(s, alpha[lo + k], delta[lo + k])
            u = tinv[0] * xi + tinv[1] * eta + tinv[4]
            v = tinv[2] * xi + tinv[3] * eta + tinv[5]
            X[k] = u / tinv[8] - tinv[6]
            Y[k] = v / tinv[9] - tinv[7]
        _inverse_chunk(q, p, g, tx, ty, has_table, reach, X, Y, out_x[lo:hi],
                       out_y[lo:hi], fill, tol, max_iter, zone_slack, edge_slack)
        if use_box:
            for k in range(lo, hi):
                x, y = out_x[k], out_y[k]
                if not (x >= box[0] and x <= box[1] and y >= box[2] and y <= box[3]):
                    out_x[k] = fill
                    out_y[k] = fill


pixel_to_world, pixel_to_world_serial = _compile(_pixel_to_world)
world_to_pixel, world_to_pixel_serial = _compile(_world_to_pixel)
