"""The numerics of the solution, written once: compiled (numba) kernels.

Every path evaluates the Bellini et al. (2011) solution through the kernels of this
module -- :func:`forward` (detector -> meta, optionally -> sky), :func:`inverse` (meta or
sky -> detector) and :func:`jacobian` (d meta / d detector) -- or through the pieces they
are made of: the fused chains and :class:`~wfc3gwcs.wcs.fastwcs.FastWCS`, the plain models'
look-up table and inverses (:mod:`wfc3gwcs.models`), pixel area maps and the
self-calibration. The formulas are those of the authors' released routine (issue 10 of the
project; ``docs/conventions.md``), paper convention (centre of pixel (1, 1) at (0.5, 0.5)):

1. look-up table at the raw position: bilinear between the nodes of the point's zone
   (x lines belong to the zone right of them, the y line to the zone below it);
   ``u = x + dxt``, ``v = y + dyt``;
2. polynomial at the table-corrected position: ``xc = u + P_a(u~, v~)``,
   ``yc = v + P_b(u~, v~)`` with ``u~ = (u - 2048)/2048``, ``v~ = (v - 1025)/1025``;
3. two affine maps: chip[2] -> chip[1] (identity for chip 1), then the meta frame.

Each kernel is compiled once, for one signature (``nogil``, serial; :func:`_signatures`;
numba is imported only then, :mod:`wfc3gwcs.fast.deferred_jit`); callers run them
through :func:`wfc3gwcs.fast.dispatch.run`, which splits large inputs into contiguous
chunks run by a small thread pool (:mod:`wfc3gwcs.fast.threads`), so serial and threaded
results are identical by construction and numba's threading layers are never used. The
compiled entry points and everything they call stay in this one file: numba caches per
source file, and :mod:`wfc3gwcs.fast.interpreted` executes this file a second time.
The table grid ``g`` is packed by :mod:`wfc3gwcs.fast.grid`, the ``mode`` bits are those
of :mod:`wfc3gwcs.fast.modes`.
Within a call the kernels work in chunks of CHUNK points: what can be written without
branches (the polynomial and its inverse, the affine maps, the TAN (de)projection near
the tangent point) runs in passes the compiler vectorises; the table and the few points
that need more (lines, far from the tangent point, off the chip) run point by point.

Parameter vector ``p`` of the forward chain (pixels): the runs of
:data:`wfc3gwcs.fast.layout.SLOTS`, declared with the chain's stages in
:data:`wfc3gwcs.fast.layout.CHAIN` -- the to_paper shifts (0, 1), the polynomial's centre
shifts (2, 3) and scales (4, 5), its ``Polynomial2D`` parameters in astropy order (6-15,
16-25), the chip[2] -> chip[1] affine map (26-31, identity for chip 1) and the meta one
(32-37), each ``m00 m01 m10 m11 t0 t1``. The kernels index ``p`` by these offsets written
as numbers (compiled code reads no declaration); ``tests/fast/test_layout.py`` holds them to
the declaration.

``q`` (inverse): the inverse of the second affine, then of the first (12 values), then
the seed of the polynomial inverse (:data:`N_SEED` values per axis, :func:`_seed_poly`).
``g``: the table grid (:func:`wfc3gwcs.fast.grid.grid_arrays`). ``t``: meta -> tangent
(``-X0, -Y0``, two plate scales in arcsec/px, conformal m00 m01 m10 m11 t0 t1).
``s``: :func:`sky_params`. ``tinv``: :func:`tan_inverse_params`.
"""

from __future__ import annotations

import math
import threading

import numpy as np

from .deferred_jit import Deferred, materialise, njit
from .grid import _N_FLOAT, KernelGrid, grid_arrays, table_curvature, unbounded_grid
from .modes import (
    FORWARD_DELTA,
    FORWARD_PAIRS,
    FORWARD_PLANE,
    FORWARD_SKY,
    INVERSE_SKY,
    NO_BOX,
    NO_S,
    NO_T,
    USE_BOX,
)

__all__ = [
    "FORWARD_DELTA",
    "FORWARD_PAIRS",
    "FORWARD_PLANE",
    "FORWARD_SKY",
    "INVERSE_SKY",
    "NO_BOX",
    "NO_S",
    "NO_T",
    "N_PARAMS",
    "USE_BOX",
    "KernelGrid",
    "compiled",
    "forward",
    "grid_arrays",
    "inverse",
    "inverse_points",
    "jacobian",
    "load_numba",
    "sky_params",
    "table_curvature",
    "tan_forward",
    "tan_inverse",
    "tan_inverse_params",
    "unbounded_grid",
]

#: Values in ``p`` (:data:`wfc3gwcs.fast.layout.N_PARAMS`, held to it by a test).
N_PARAMS = 38

#: Degree of the seed of the branch-free polynomial inverse: a polynomial in the
#: normalised corrected position fitted to the polynomial's inverse
#: (``pieces.polynomial_seed``). Over every chip of the 20 bundled solutions it is within
#: 5e-5 px of the inverse (degree 3: 2.4e-3 px), so the one Newton step after it leaves
#: < 1e-12 px (NEWTON_CURVATURE); points where that step is not small enough take the
#: iterative path. It replaced four fixed-point steps.
SEED_DEGREE = 4

#: Coefficients per axis of the seed.
N_SEED = (SEED_DEGREE + 1) * (SEED_DEGREE + 2) // 2

#: Offset of the seed's coefficients in ``q``.
SEED_AT = 12

#: Bound (1/px) on |Hessian| / (2 min |Jacobian|) of the polynomials over a chip: their
#: second derivatives are below 1e-5 /px (e.g. 2 b_5 / 1025**2 = 6e-6 /px), so 1e-4 holds
#: with a factor 10 to spare (checked by the tests for all 20 solutions).
NEWTON_CURVATURE = 1e-4

#: Points per chunk of the inverse's branch-free pass (temporaries stay in cache).
CHUNK = 2048


#: The one relaxation of IEEE arithmetic the kernels allow: ``a * b + c`` may be fused
#: into one multiply-add (rounded once, so at least as exact). No reassociation, and
#: NaN and infinity keep their meaning.
_FMA = {"contract"}


def _jit(func):
    """``njit`` a kernel entry point: ``nogil``, cached on disk where numba can write.

    numba caches next to the source or, if that is read-only, in the user's cache folder;
    with neither (a read-only install and no writable HOME) it cannot cache at all, and
    the kernel is compiled in memory instead of failing
    (:meth:`~wfc3gwcs.fast.deferred_jit.Deferred.build`).
    """
    return njit(cache=True, nogil=True, error_model="numpy", fastmath=_FMA)(func)


#: Helpers of the branch-free passes: inlined into numba's IR, so that the compiler
#: vectorises the loops calling them (called apart, their array arguments' reference
#: counts stay in the loops: the inverse 2.5x slower).
_inline = njit(inline="always", error_model="numpy")

#: Helpers of the scalar paths (grid lookups, the general sky formulas, the iterative
#: inverses): compiled once, apart, and shared by every kernel calling them, instead of
#: being typed and lowered again at each call site (numba's cost is ~2 ms a statement:
#: the forward and the inverse together compile in 7.8-7.9 s instead of 8.9 s; issue 13).
#: No Python wrappers: only kernels call them.
_apart = njit(error_model="numpy", fastmath=_FMA, no_cpython_wrapper=True,
              no_cfunc_wrapper=True)


#: An array index the compiler knows is not negative (``a[_index(i)]``). numba wraps a
#: negative signed index (``a[-1]`` is the last element): a test and a fix-up at every
#: access, which turns a loop's loads and stores into scalar ones unless the index runs
#: from 0 (``range(m)``). The inverse's table pass, indexed from the start of a run of
#: points, took 1.8 ns a point more on the full chip with signed indices (issue 13).
_index = np.uint64


#: Bytes left unused after each of a kernel's chunk buffers. Buffers allocated one after
#: the other sit next to each other in memory, and then the vectorised passes reading one
#: and writing another often ran their scalar fallback instead (measured: the inverse 1.5x
#: slower, depending on where the allocator happened to put them); 4 KiB apart they do not.
_BUFFER_GAP = 4096


@_inline
def _floats(c):
    """A float64 work buffer of ``c`` values, followed by _BUFFER_GAP unused bytes."""
    return np.empty(c + _BUFFER_GAP // 8)[:c]


@_inline
def _flags(c):
    """A boolean work buffer of ``c`` values, followed by _BUFFER_GAP unused bytes."""
    return np.empty(c + _BUFFER_GAP, dtype=np.bool_)[:c]


# -- polynomial ------------------------------------------------------------------------

@_inline
def _poly(c, o, u, v):
    # Polynomial2D(3), parameters c[o:o+10] in astropy order.
    return (c[o] + u * (c[o + 1] + u * (c[o + 2] + u * c[o + 3]))
            + v * (c[o + 4] + v * (c[o + 5] + v * c[o + 6]))
            + u * v * (c[o + 7] + v * c[o + 8] + u * c[o + 9]))


@_inline
def _poly_grad(c, o, u, v):
    du = (c[o + 1] + 2.0 * c[o + 2] * u + 3.0 * c[o + 3] * u * u
          + v * (c[o + 7] + v * c[o + 8] + 2.0 * u * c[o + 9]))
    dv = (c[o + 4] + 2.0 * c[o + 5] * v + 3.0 * c[o + 6] * v * v
          + u * (c[o + 7] + 2.0 * v * c[o + 8] + u * c[o + 9]))
    return du, dv


@_inline
def _poly_step(p, u, v):
    """``(u, v) + P(u, v)``: the polynomial correction at the table-corrected position."""
    s = (u + p[2]) * p[4]
    t = (v + p[3]) * p[5]
    return u + _poly(p, 6, s, t), v + _poly(p, 16, s, t)


@_inline
def _poly_residual(p, u, v, xc, yc):
    """Residual ``u + P(u) - xc`` and its Jacobian, for the polynomial step."""
    s = (u + p[2]) * p[4]
    t = (v + p[3]) * p[5]
    pxu, pxv = _poly_grad(p, 6, s, t)
    pyu, pyv = _poly_grad(p, 16, s, t)
    return (u + _poly(p, 6, s, t) - xc, v + _poly(p, 16, s, t) - yc,
            1.0 + pxu * p[4], pxv * p[5], pyu * p[4], 1.0 + pyv * p[5])


# -- look-up table ---------------------------------------------------------------------


# Per axis the kernels take the grid as ``(gf, gi, ax)``: the two arrays of the
# KernelGrid and a tuple of where the axis's fields are in them (:func:`_grid`):
#  0 edges (in gf), 1 their count, 2 start (in gi), 3 count (in gi), 4 nodes (in gf),
#  5 their count, 6 per_px, 7 inv_span, 8 lines (in gf), 9 bucket (in gi), 10 its size,
#  11 zone_lo, 12 zone_hi (in gf), 13 bucket origin, 14 1 / bucket width, 15 upper,
#  16 cell_lo, 17 cell_hi (in gi), 18 cell_thr (in gf), 19 zone_of (in gi), 20 cell bucket
#  origin, 21 1 / its width, 22 its last bucket.
# Indices into the fields are written ``gf[ax[k] + i]``: no array views to build, so the
# kernels compile faster than with one array per field.


@_apart
def _grid(g):
    """``(gf, gi, ax, ay)``: the arrays of a :class:`KernelGrid` and the field positions of
    its two axes (see above)."""
    gf, gi = g.floats, g.ints
    j = _N_FLOAT + 1
    fr = gi[10]  # bucket_frame
    cf = gi[17]  # cell_frame
    up = gi[j + 4]  # upper
    ax = (gi[0], gi[1] - gi[0], gi[j], gi[j + 1], gi[1], gi[2] - gi[1], gi[2], gi[3], gi[4],
          gi[j + 5], gi[j + 6] - gi[j + 5], gi[11], gi[12], gf[fr], gf[fr + 1], gi[up],
          gi[j + 7], gi[j + 8], gi[15], gi[j + 9], gf[cf], gf[cf + 1], gf[cf + 2])
    ay = (gi[5], gi[6] - gi[5], gi[j + 2], gi[j + 3], gi[6], gi[7] - gi[6], gi[7], gi[8],
          gi[9], gi[j + 6], gi[j + 7] - gi[j + 6], gi[13], gi[14], gf[fr + 2], gf[fr + 3],
          gi[up + 1], gi[j + 10], gi[j + 11], gi[16], gi[j + 12], gf[cf + 3], gf[cf + 4],
          gf[cf + 5])
    return gf, gi, ax, ay


@_apart
def _zone(gf, gi, ax, v):
    # Zone index of finite v; a point on a line belongs to the zone above it if ``upper``.
    # Outside the edges: the first or the last zone. The slice's zone, then one step up or
    # down if v is beyond its lines. Branch-free (no Python-level ``if``): numba keeps
    # the array arguments' reference counts out of the loop only within one basic block.
    b = int(min(max((v - ax[13]) * ax[14], 0.0), ax[10] - 1.0))
    z = gi[ax[9] + b]
    hi = gf[ax[8] + z + 1]
    z += (v > hi) | ((v == hi) & (ax[15] != 0))
    lo = gf[ax[8] + z]
    z -= (v < lo) | ((v == lo) & (ax[15] == 0))
    return z


@_apart
def _interval(gf, gi, ax, z, v):
    """Table column (row) ``i0`` of the node interval of finite ``v`` in zone ``z``.

    The interval a scan ``v >= nodes[k]`` over the zone's inner nodes would find (beyond
    the zone's outer nodes its end interval, extended linearly), found by index arithmetic
    -- inner nodes sit at cell centres, ``per_px`` cells a pixel -- then checked against
    its two nodes. A single-node zone gives its node. Branch-free, like :func:`_zone`.
    """
    s0 = gi[ax[2] + z]
    last = max(gi[ax[3] + z] - 2, 0)
    k = int(min(max((v - gf[ax[0] + z]) * gf[ax[6] + z] - 0.5, 0.0), last + 0.0))
    k -= (k > 0) & (v < gf[ax[4] + s0 + k])
    k += (k < last) & (v >= gf[ax[4] + min(s0 + k + 1, ax[5] - 1)])
    return s0 + k


@_apart
def _own_cell(gf, gi, ax, v):
    """``(zone, i0)`` of finite ``v`` in its own zone: the same as :func:`_zone` then
    :func:`_interval`, found in the cell bucket table (:func:`_cell_buckets`) with one
    comparison, no dependence on the zone. Branch-free."""
    b = int(min(max((v - ax[20]) * ax[21], 0.0), ax[22]))
    i0 = gi[ax[16] + b]
    i0 += (v >= gf[ax[18] + b]) * (gi[ax[17] + b] - i0)
    return gi[ax[19] + i0], i0


@_apart
def _extent(gf, gi, ax, z, i0):
    """``(lo, hi)``: where the interval of node ``i0`` in zone ``z`` is the one in use
    (beyond the zone's outer nodes: +-1e300). Branch-free."""
    s0 = gi[ax[2] + z]
    last = s0 + max(gi[ax[3] + z] - 2, 0)
    lo = gf[ax[4] + i0] - (i0 == s0) * 1e300
    hi = gf[ax[4] + min(i0 + 1, ax[5] - 1)] + (i0 == last) * 1e300
    return lo, hi


@_inline
def _in_zone(gf, ax, z, lo, hi):
    """``[lo, hi)`` clipped to zone ``z`` (half-open, the rule at lines applied). Of a
    cell's extent (:func:`_cell_nodes`): the points :func:`_own_cell` gives that cell, the
    cell never extended beyond its zone."""
    return max(lo, gf[ax[11] + z]), min(hi, gf[ax[12] + z])


@_apart
def _corners(t, i0, j0):
    # The four node values around (i0, j0); past the last node (a single-node zone, whose
    # weight is 0) the last one repeats.
    i1 = min(i0 + 1, t.shape[1] - 1)
    j1 = min(j0 + 1, t.shape[0] - 1)
    return t[j0, i0], t[j0, i1], t[j1, i0], t[j1, i1]


@_inline
def _cell_coefficients(a, kx, ky):
    """``(c0, cx, cy, cxy)`` of the bilinear cell of corner values ``a`` (``_corners``) and
    1/spans ``kx, ky``: its value is ``c0 + cx dx + cy dy + cxy dx dy`` at ``(dx, dy)``
    from the cell's origin node. Computed once a cell; evaluating it then takes a third
    fewer operations than blending the corners with weights at each point (the inverse
    0.7-1.3 ns a point faster on the full chip, the forward 0.5-0.7 ns; issue 13)."""
    d01 = a[1] - a[0]
    return a[0], d01 * kx, (a[2] - a[0]) * ky, ((a[3] - a[2]) - d01) * (kx * ky)


@_inline
def _cell_value(c, dx, dy):
    """Value and gradient ``(d/dx, d/dy)`` of the cell of :func:`_cell_coefficients` at
    ``(dx, dy)`` from its origin node (unused parts are left out by the compiler)."""
    cy = c[2] + c[3] * dx
    return c[0] + c[1] * dx + cy * dy, c[1] + c[3] * dy, cy


@_apart
def _table_at(gf, gi, ax, ay, tx, ty, x, y):
    """Table values and Jacobian at (x, y), each point in its own zone."""
    zx, i0 = _own_cell(gf, gi, ax, x)
    zy, j0 = _own_cell(gf, gi, ay, y)
    cell = _cell_nodes(gf, gi, ax, ay, tx, ty, zx, zy, i0, j0)
    dx = x - cell[4]
    dy = y - cell[5]
    vx, vxx, vxy = _cell_value(cell[6], dx, dy)
    vy, vyx, vyy = _cell_value(cell[7], dx, dy)
    return vx, vy, vxx, vxy, vyx, vyy


@_apart
def _snap(lo, hi, first, last, v, slack, upper):
    """``v`` moved into the zone ``[lo, hi]`` if within ``slack`` of it, and whether it was.

    A zone owns the line at its lower edge if ``upper`` (else the line at its upper edge);
    detector edges (``first``, ``last``: the zone is the first, the last) always belong to
    their zone. Scalars only (see :func:`_zone`).
    """
    if upper:
        top = hi if last else math.nextafter(hi, -math.inf)
        bottom = lo
    else:
        top = hi
        bottom = lo if first else math.nextafter(lo, math.inf)
    inside = v >= bottom - slack and v <= top + slack
    if inside:
        v = min(max(v, bottom), top)
    return v, inside


@_apart
def _cell_nodes(gf, gi, ax, ay, tx, ty, zx, zy, i0, j0):
    """The bilinear cell of node intervals (i0, j0) in zones (zx, zy): its extent, origin
    node and the coefficients of both tables (:func:`_cell_coefficients`), as
    ``(xlo, xhi, ylo, yhi, x0, y0, cx, cy)``; every path builds its cells here.
    Branch-free."""
    xlo, xhi = _extent(gf, gi, ax, zx, i0)
    ylo, yhi = _extent(gf, gi, ay, zy, j0)
    kx, ky = gf[ax[7] + i0], gf[ay[7] + j0]  # 0 in a single-node zone
    return (xlo, xhi, ylo, yhi, gf[ax[4] + i0], gf[ay[4] + j0],
            _cell_coefficients(_corners(tx, i0, j0), kx, ky),
            _cell_coefficients(_corners(ty, i0, j0), kx, ky))


@_inline
def _table_fixed_point(cell, u, v):
    """``(u, v) - T(u, v)`` in the bilinear ``cell`` of :func:`_cell_nodes`: a first step
    of ``(x, y) + T(x, y) = (u, v)``, as close as ``|grad T|`` times ``|T|``."""
    dx = u - cell[4]
    dy = v - cell[5]
    return u - _cell_value(cell[6], dx, dy)[0], v - _cell_value(cell[7], dx, dy)[0]


@_inline
def _newton_step(cell, x, y, u, v):
    """One Newton step of ``(x, y) + T(x, y) = (u, v)`` in the bilinear ``cell`` of
    :func:`_cell_nodes`: the step ``(sx, sy)`` to subtract."""
    dx = x - cell[4]
    dy = y - cell[5]
    lx, lxx, lxy = _cell_value(cell[6], dx, dy)
    ly, lyx, lyy = _cell_value(cell[7], dx, dy)
    fx = x + lx - u
    fy = y + ly - v
    j11, j12, j21, j22 = 1.0 + lxx, lxy, lyx, 1.0 + lyy
    inv = 1.0 / (j11 * j22 - j12 * j21)
    return (j22 * fx - j12 * fy) * inv, (j11 * fy - j21 * fx) * inv


# -- polynomial inverse ----------------------------------------------------------------

@_inline
def _poly_fixed_point(p, u, v, xc, yc):
    """One fixed-point step of ``(u, v) + P(u, v) = (xc, yc)`` (each ~15x closer)."""
    s = (u + p[2]) * p[4]
    t = (v + p[3]) * p[5]
    return xc - _poly(p, 6, s, t), yc - _poly(p, 16, s, t)


@_inline
def _seed_poly(c, o, S, T):
    """``sum c[o + k] S**i T**j`` over ``i + j <= 4``, ``k`` running over ``i``, then
    ``j`` (the layout of ``pieces.polynomial_seed``), by Horner in T then S; written out
    for SEED_DEGREE = 4 (a test holds it to the layout)."""
    a0 = c[o] + T * (c[o + 1] + T * (c[o + 2] + T * (c[o + 3] + T * c[o + 4])))
    a1 = c[o + 5] + T * (c[o + 6] + T * (c[o + 7] + T * c[o + 8]))
    a2 = c[o + 9] + T * (c[o + 10] + T * c[o + 11])
    a3 = c[o + 12] + T * c[o + 13]
    return a0 + S * (a1 + S * (a2 + S * (a3 + S * c[o + 14])))


@_inline
def _poly_seed(q, p, xc, yc):
    """Start of the polynomial inverse at corrected ``(xc, yc)``: ``(xc, yc)`` plus the
    seed polynomials of ``q`` at the normalised position."""
    S = (xc + p[2]) * p[4]
    T = (yc + p[3]) * p[5]
    return xc + _seed_poly(q, SEED_AT, S, T), yc + _seed_poly(q, SEED_AT + N_SEED, S, T)


@_inline
def _poly_newton(p, u, v, xc, yc):
    """One Newton step of ``(u, v) + P(u, v) = (xc, yc)``: the new point and the squared
    step (the point is exact to ``tol`` when ``NEWTON_CURVATURE * step**2 < tol``)."""
    fx, fy, j11, j12, j21, j22 = _poly_residual(p, u, v, xc, yc)
    inv = 1.0 / (j11 * j22 - j12 * j21)
    sx = (j22 * fx - j12 * fy) * inv
    sy = (j11 * fy - j21 * fx) * inv
    return u - sx, v - sy, sx * sx + sy * sy


@_inline
def _affine_inverses(q, X, Y):
    """Meta -> corrected position: the inverses of the two affine maps (``q[:12]``)."""
    x1 = q[0] * X + q[1] * Y + q[4]
    y1 = q[2] * X + q[3] * Y + q[5]
    return q[6] * x1 + q[7] * y1 + q[10], q[8] * x1 + q[9] * y1 + q[11]


@_apart
def _slow_poly_inverse(p, xc, yc, tol, max_iter):
    # Four fixed-point steps, then Newton to convergence.
    u, v = xc, yc
    for _ in range(4):
        u, v = _poly_fixed_point(p, u, v, xc, yc)
    for _ in range(max_iter):
        fx, fy, j11, j12, j21, j22 = _poly_residual(p, u, v, xc, yc)
        det = j11 * j22 - j12 * j21
        sx = (j22 * fx - j12 * fy) / det
        sy = (j11 * fy - j21 * fx) / det
        u -= sx
        v -= sy
        if not (math.isfinite(sx) and math.isfinite(sy)):
            return u, v, False
        if (abs(sx) < tol and abs(sy) < tol) or NEWTON_CURVATURE * (sx * sx + sy * sy) < tol:
            return u, v, True
    return u, v, False


# -- sky ---------------------------------------------------------------------------------
#
# Sky parameter vector ``s``: the two arcsec -> deg scales (x, y), the celestial longitude
# and latitude of the tangent point and the native longitude of the celestial pole (rad),
# then sin and cos of that latitude. Gnomonic (TAN) projection with the native <->
# celestial rotation of Calabretta & Greisen (2002); with the usual native pole longitude
# of 180 deg this is the classic gnomonic (de)projection in standard coordinates.

_D2R = math.pi / 180.0
_R0 = 180.0 / math.pi


def sky_params(scale_x: float, scale_y: float, lon: float, lat: float,
               lon_pole: float) -> np.ndarray:
    """Sky parameter vector from the arcsec -> deg scales and the rotation's angles (deg):
    the scales, the tangent point and native pole longitude (rad), sin and cos of the
    tangent point's latitude, then the tangent point in degrees (the series near it take
    differences in degrees, exact for nearby points, before converting them)."""
    lat_r = math.radians(lat)
    return np.array([scale_x, scale_y, math.radians(lon), lat_r, math.radians(lon_pole),
                     math.sin(lat_r), math.cos(lat_r), float(lon), float(lat)])


def tan_inverse_params(t: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``tinv`` of the inverse kernels for the meta -> tangent vector ``t`` and the sky
    vector ``s``: tangent plane (arcsec) -> meta (paper), the inverse conformal map (0-5)
    and ``t[:4]`` (6-9); then (10-15) the same map from the numerators of the TAN
    deprojection near the tangent point, scales folded in (:func:`_sky_to_meta_near`:
    one division a point instead of five)."""
    m = np.asarray(t[4:8], dtype=float).reshape(2, 2)
    minv = np.linalg.inv(m)
    tr = -minv @ np.asarray(t[8:10], dtype=float)
    # X = (minv[0] @ (xi, eta) + tr[0]) / t[2] - t[0], xi = R0 num_x / (w s[0]), ...
    folded = [_R0 * minv[0, 0] / (s[0] * t[2]), _R0 * minv[0, 1] / (s[1] * t[2]),
              tr[0] / t[2] - t[0],
              _R0 * minv[1, 0] / (s[0] * t[3]), _R0 * minv[1, 1] / (s[1] * t[3]),
              tr[1] / t[3] - t[1]]
    return np.concatenate([minv.ravel(), tr, np.asarray(t[:4], dtype=float), folded])


@_inline
def _wrap360(a):
    if a < 0.0:
        a += 360.0
    elif a >= 360.0:
        a -= 360.0
    return a


@_inline
def _meta_to_tan(t, X, Y):
    """Meta (paper) -> tangent plane (arcsec): shift, plate scales, conformal map."""
    uu = (X + t[0]) * t[2]
    vv = (Y + t[1]) * t[3]
    return t[4] * uu + t[5] * vv + t[8], t[6] * uu + t[7] * vv + t[9]


@_apart
def _tan_to_meta(tinv, xi, eta):
    """Tangent plane (arcsec) -> meta (paper): the inverse of :func:`_meta_to_tan`."""
    uu = tinv[0] * xi + tinv[1] * eta + tinv[4]
    vv = tinv[2] * xi + tinv[3] * eta + tinv[5]
    return uu / tinv[8] - tinv[6], vv / tinv[9] - tinv[7]


@_inline
def _tan_to_sky(s, xi, eta):
    x = xi * s[0] * _D2R
    y = eta * s[1] * _D2R
    ap, pp = s[2], s[4]
    sd, cd = s[5], s[6]
    if pp == math.pi:
        den = cd - y * sd
        alpha = _wrap360(math.degrees(ap + math.atan2(x, den)))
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


@_apart
def _sky_to_tan(s, alpha, delta):
    ap, pp = s[2], s[4]
    a = math.radians(alpha) - ap
    d = math.radians(delta)
    sdl, cdl = math.sin(d), math.cos(d)
    sd, cd = s[5], s[6]
    sa, ca = math.sin(a), math.cos(a)
    w = sdl * sd + cdl * cd * ca  # cos of the distance to the tangent point
    if not w > 0.0:
        return math.nan, math.nan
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


#: Half-width (rad) of the region about the tangent point where the (de)projection uses
#: the short series below instead of libm's atan2/atan/sin/cos (~1.1 deg; a WFC3 field is
#: ~0.05 deg). Over it the series' first neglected terms are < 2e-20 rad, so the result
#: is the libm one to the float64 rounding of the output (~1e-9 px on the sky).
NEAR = 0.02


@_inline
def _atan_near(r):
    # atan(r) for |r| <= NEAR, through r**9 (error < r**11 / 11)
    r2 = r * r
    return r * (1.0 - r2 * (1.0 / 3.0 - r2 * (0.2 - r2 * (1.0 / 7.0 - r2 * (1.0 / 9.0)))))


@_inline
def _sin_near(e):
    # sin(e) for |e| <= NEAR, through e**9
    e2 = e * e
    return e * (1.0 - e2 * (1.0 / 6.0 - e2 * (1.0 / 120.0 - e2 * (1.0 / 5040.0
                                                                 - e2 * (1.0 / 362880.0)))))


@_inline
def _versin_near(e):
    # 1 - cos(e) for |e| <= NEAR, through e**10 (no cancellation)
    e2 = e * e
    return e2 * (0.5 - e2 * (1.0 / 24.0 - e2 * (1.0 / 720.0 - e2 * (1.0 / 40320.0
                                                                    - e2 * (1.0 / 3628800.0)))))


@_inline
def _tan_to_sky_near(s, xi, eta):
    """:func:`_tan_to_sky` for a native pole longitude of 180 deg, relative to the tangent
    point: ``(alpha, delta, far)``, exact where ``far`` is 0 (else call
    :func:`_tan_to_sky`). Branch-free, so that the compiler vectorises it.

    With ``x, y`` the standard coordinates (rad) and ``den = cos d0 - y sin d0``:
    ``alpha = a0 + atan(x / den)`` and ``delta = d0 + atan(tau)``,
    ``tau = (y - sin d0 h) / (1 + cos d0 h)``, ``h = x**2 / (sqrt(x**2 + den**2) + den)``
    (the classic formulas rewritten so that nothing cancels).
    """
    x = xi * s[0] * _D2R
    y = eta * s[1] * _D2R
    sd, cd = s[5], s[6]
    den = cd - y * sd
    h = x * x / (math.sqrt(x * x + den * den) + den)
    r = x / den
    tau = (y - sd * h) / (1.0 + cd * h)
    alpha = s[7] + _atan_near(r) * _R0
    alpha += 360.0 * (alpha < 0.0) - 360.0 * (alpha >= 360.0)
    far = (den <= 0.0) | (abs(r) > NEAR) | (abs(tau) > NEAR)
    return alpha, s[8] + _atan_near(tau) * _R0, far


@_inline
def _sky_to_meta_near(s, tinv, alpha, delta):
    """:func:`_sky_to_tan` then :func:`_tan_to_meta`, for a native pole longitude of 180
    deg, relative to the tangent point: meta ``(X, Y, far)``, exact where ``far`` is 0
    (else call those two). Branch-free. (With ``tinv`` of the identity ``t``, ``(X, Y)``
    are the standard coordinates ``(xi, eta)`` in units of ``s``'s scales.)

    With ``a = alpha - a0`` (wrapped to +-pi), ``e = delta - d0``, ``va = 1 - cos a``:
    ``xi = cos delta sin a / w``,
    ``eta = (sin d0 cos d0 cos e va + sin e (1 - sin d0**2 va)) / w`` (radians),
    ``w = cos e (1 - cos d0**2 va) + sin d0 cos d0 sin e va``; the map to the meta frame
    is linear in the two numerators (``tinv[10:16]``), so only ``1 / w`` is divided.
    """
    a = (alpha - s[7]) * _D2R
    a += 2.0 * math.pi * ((a < -math.pi) * 1.0 - (a > math.pi) * 1.0)
    e = (delta - s[8]) * _D2R
    sd, cd = s[5], s[6]
    se, ce = _sin_near(e), 1.0 - _versin_near(e)
    sa, va = _sin_near(a), _versin_near(a)
    num_x = (cd * ce - sd * se) * sa
    num_y = sd * cd * ce * va + se * (1.0 - sd * sd * va)
    iw = 1.0 / (ce * (1.0 - cd * cd * va) + sd * cd * se * va)
    far = (abs(a) > NEAR) | (abs(e) > NEAR)
    return ((tinv[10] * num_x + tinv[11] * num_y) * iw + tinv[12],
            (tinv[13] * num_x + tinv[14] * num_y) * iw + tinv[15], far)


@_inline
def _homography(h, X, Y):
    """``(x, y, far)``: the projective map ``h`` (3 x 3, row-major) of the point
    ``(X, Y, 1)``; ``far`` where its third component is not positive (for the maps of
    :mod:`wfc3gwcs.resample.homography`, a point more than 90 deg from the target's
    tangent point, which a TAN projection does not reach)."""
    w = h[6] * X + h[7] * Y + h[8]
    iw = 1.0 / w
    return (h[0] * X + h[1] * Y + h[2]) * iw, (h[3] * X + h[4] * Y + h[5]) * iw, w <= 0.0


@_inline
def _sky_near_pass(s, tinv, a, b, ox, oy, far, m):
    """``(ox, oy)[:m]`` = :func:`_sky_to_meta_near` of ``(a, b)[:m]`` (may be the same
    arrays), ``far`` where the series do not reach; returns their count. Branch-free."""
    nfar = 0
    for k in range(m):
        ox[k], oy[k], f = _sky_to_meta_near(s, tinv, a[k], b[k])
        far[k] = f
        nfar += f
    return nfar


@_inline
def _sky_pass(t, s, near, u, v, oa, ob, far, m):
    """``(oa, ob)[:m]`` = (ra, dec) deg of the meta positions ``(u, v)[:m]``: the
    branch-free series near the tangent point, then the general formulas where it does
    not reach (``far``) or the native pole is not the usual one."""
    nfar = m
    if near:
        nfar = 0
        for k in range(m):  # branch-free
            xi, eta = _meta_to_tan(t, u[k], v[k])
            oa[k], ob[k], f = _tan_to_sky_near(s, xi, eta)
            far[k] = f
            nfar += f
    for k in range(m if nfar else 0):
        if far[k] or not near:
            xi, eta = _meta_to_tan(t, u[k], v[k])
            oa[k], ob[k] = _tan_to_sky(s, xi, eta)


# -- the two kernels -------------------------------------------------------------------

def _forward(p, g, tx, ty, use_table, t, s, box, mode, x, y, out_a, out_b, fill):
    """Detector (astropy pixels) -> meta (paper) or, with FORWARD_SKY, -> (ra, dec) deg or,
    with FORWARD_PLANE, -> the plane of the homography ``t`` (:func:`_homography`: NaN
    where it puts the point on the far side of the sky); with FORWARD_PAIRS too, written
    as ``(x, y)`` pairs into ``out_a`` (``2 n`` values: the rows of drizzle's pixel map;
    ``out_b`` unused).

    Points off the chip, non-finite, or (with USE_BOX) outside ``box`` get ``fill`` in
    both outputs; returns their count. FORWARD_DELTA outputs the table values
    ``(dxt, dyt)`` instead of the meta position (derivatives: :func:`jacobian`). Per
    chunk of CHUNK points: the chip check and the table per point, then branch-free
    passes (vectorised by the compiler) for the polynomial, the affine maps and the sky,
    then the few points that need more.
    """
    gf, gi, ax, ay = _grid(g)
    x_lo, x_hi = gf[ax[0]], gf[ax[0] + ax[1] - 1]
    y_lo, y_hi = gf[ay[0]], gf[ay[0] + ay[1] - 1]
    use_box = (mode & USE_BOX) != 0
    sky = (mode & FORWARD_SKY) != 0
    plane = (mode & FORWARD_PLANE) != 0
    pairs = plane and (mode & FORWARD_PAIRS) != 0
    near = s[4] == math.pi  # the usual native pole: the series about the tangent point
    delta = (mode & FORWARD_DELTA) != 0
    cx_lo, cx_hi, cy_lo, cy_hi = 1.0, 0.0, 1.0, 0.0  # no cell yet
    zero4 = (0.0, 0.0, 0.0, 0.0)
    cell = (1.0, 0.0, 1.0, 0.0, 0.0, 0.0, zero4, zero4)  # (empty) like _cell_nodes
    n = x.size
    c = min(CHUNK, n)
    u = _floats(c)
    v = _floats(c)
    good = _flags(c)
    far = _flags(c)
    bad = 0
    for lo in range(0, n, CHUNK):
        m = min(CHUNK, n - lo)
        # views of the chunk: indexing them by k (not the arrays by lo + k, which numba
        # wraps if negative) lets the compiler vectorise the loops below
        xs, ys, oa, ob = x[lo:lo + m], y[lo:lo + m], out_a[lo:lo + m], out_b[lo:lo + m]
        if pairs:
            oa = out_a[2 * lo:2 * (lo + m)]
        nbad = 0
        for k in range(m):
            xi_, yi_ = xs[k], ys[k]
            xp = xi_ + p[0]
            yp = yi_ + p[1]
            ok = xp >= x_lo and xp <= x_hi and yp >= y_lo and yp <= y_hi
            if use_box:
                ok = ok and xi_ >= box[0] and xi_ <= box[1] and yi_ >= box[2] and yi_ <= box[3]
            good[k] = ok
            if not ok:
                u[k] = 0.0  # harmless numbers for the passes below; filled at the end
                v[k] = 0.0
                nbad += 1
                continue
            dxt, dyt = 0.0, 0.0
            if use_table:
                # The cell of the previous point is reused while points stay in it (a grid
                # of points stays ~100 points in each): the same nodes, the same numbers.
                if not (xp >= cx_lo and xp < cx_hi and yp >= cy_lo and yp < cy_hi):
                    zx, i0 = _own_cell(gf, gi, ax, xp)
                    zy, j0 = _own_cell(gf, gi, ay, yp)
                    cell = _cell_nodes(gf, gi, ax, ay, tx, ty, zx, zy, i0, j0)
                    # the points the cell owns
                    cx_lo, cx_hi = _in_zone(gf, ax, zx, cell[0], cell[1])
                    cy_lo, cy_hi = _in_zone(gf, ay, zy, cell[2], cell[3])
                dxt = _cell_value(cell[6], xp - cell[4], yp - cell[5])[0]
                dyt = _cell_value(cell[7], xp - cell[4], yp - cell[5])[0]
            if delta:
                oa[k] = dxt
                ob[k] = dyt
            u[k] = xp + dxt
            v[k] = yp + dyt
        if not delta:
            # branch-free: the polynomial and the two affine maps
            for k in range(m):
                xc, yc = _poly_step(p, u[k], v[k])
                x1 = p[26] * xc + p[27] * yc + p[30]
                y1 = p[28] * xc + p[29] * yc + p[31]
                u[k] = p[32] * x1 + p[33] * y1 + p[36]
                v[k] = p[34] * x1 + p[35] * y1 + p[37]
            if pairs:
                nfar = 0
                for k in range(m):  # branch-free
                    oa[2 * k], oa[2 * k + 1], f = _homography(t, u[k], v[k])
                    far[k] = f
                    nfar += f
                for k in range(m if nfar else 0):
                    if far[k]:
                        oa[2 * k] = oa[2 * k + 1] = math.nan
            elif plane:
                nfar = 0
                for k in range(m):  # branch-free
                    oa[k], ob[k], f = _homography(t, u[k], v[k])
                    far[k] = f
                    nfar += f
                for k in range(m if nfar else 0):
                    if far[k]:
                        oa[k] = ob[k] = math.nan
            elif not sky:
                for k in range(m):
                    oa[k] = u[k]
                    ob[k] = v[k]
            else:
                _sky_pass(t, s, near, u, v, oa, ob, far, m)
        for k in range(m if nbad else 0):
            if not good[k] and pairs:
                oa[2 * k] = oa[2 * k + 1] = fill
            elif not good[k]:
                oa[k] = fill
                ob[k] = fill
        bad += nbad
    return bad


def _jacobian(p, g, tx, ty, use_table, x, y, j_xx, j_xy, j_yx, j_yy, fill):
    """d(X, Y)/d(x, y) of detector (astropy pixels) -> meta (paper) at (x, y): rows dX/dx,
    dX/dy, dY/dx, dY/dy, ``J = A2 A1 (I + dP) (I + dT)`` (the affine maps, the
    polynomial at the table-corrected position, the table). Points off the chip or
    non-finite get ``fill``; returns their count. A kernel of its own, compiled only when
    derivatives are wanted (pixel areas, the self-calibration)."""
    gf, gi, ax, ay = _grid(g)
    x_lo, x_hi = gf[ax[0]], gf[ax[0] + ax[1] - 1]
    y_lo, y_hi = gf[ay[0]], gf[ay[0] + ay[1] - 1]
    bad = 0
    for i in range(x.size):
        xp = x[i] + p[0]
        yp = y[i] + p[1]
        if not (xp >= x_lo and xp <= x_hi and yp >= y_lo and yp <= y_hi):
            j_xx[i] = j_xy[i] = j_yx[i] = j_yy[i] = fill
            bad += 1
            continue
        dxt, dyt, lxx, lxy, lyx, lyy = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        if use_table:
            dxt, dyt, lxx, lxy, lyx, lyy = _table_at(gf, gi, ax, ay, tx, ty, xp, yp)
        _, _, c11, c12, c21, c22 = _poly_residual(p, xp + dxt, yp + dyt, 0.0, 0.0)
        d11 = c11 * (1.0 + lxx) + c12 * lyx
        d12 = c11 * lxy + c12 * (1.0 + lyy)
        d21 = c21 * (1.0 + lxx) + c22 * lyx
        d22 = c21 * lxy + c22 * (1.0 + lyy)
        e11 = p[26] * d11 + p[27] * d21
        e12 = p[26] * d12 + p[27] * d22
        e21 = p[28] * d11 + p[29] * d21
        e22 = p[28] * d12 + p[29] * d22
        j_xx[i] = p[32] * e11 + p[33] * e21
        j_xy[i] = p[32] * e12 + p[33] * e22
        j_yx[i] = p[34] * e11 + p[35] * e21
        j_yy[i] = p[34] * e12 + p[35] * e22
    return bad


def _inverse_point(p, g, tx, ty, use_table, reach, curv, tol, max_iter, zone_slack, xc, yc,
                   u, v, poly_done):
    """The inverse of one point the branch-free passes of :func:`_inverse` left: the
    polynomial's from (xc, yc) by Newton to convergence (unless ``poly_done``: then
    (u, v) is its solution), then the table's in every zone within ``reach``. Returns
    ``(x, y, ok)`` (paper convention, before the chip check). Called by
    :func:`_inverse_points`, the kernel of the points :func:`_inverse` leaves; a function
    of its own (not inlined), which halves that kernel's compile time.
    """
    gf, gi, ax, ay = _grid(g)
    czx, czy = -1, -1  # the zones of the cell in use: none yet
    zero4 = (0.0, 0.0, 0.0, 0.0)
    cell = (1.0, 0.0, 1.0, 0.0, 0.0, 0.0, zero4, zero4)  # (empty) like _cell_nodes
    ok = True
    if not poly_done:
        ok = math.isfinite(xc) and math.isfinite(yc)
        if ok:
            u, v, ok = _slow_poly_inverse(p, xc, yc, tol, max_iter)
    if ok and use_table:
        # The table step: (x, y) with (x, y) + T(x, y) = (u, v).
        #
        # Each zone within ``reach`` of (u, v) is tried, the zones owning the lines
        # first; the first solution inside its own zone is returned. In a gap (no
        # preimage: the table jumps away from the line on both sides) the mean of
        # the one-sided solutions is returned. In each zone: Newton from (u, v); a
        # step that stays inside one bilinear cell leaves an error below
        # ``curv |step|**2`` (table_curvature), so the iteration stops as soon as
        # that is below ``tol`` (or the step itself is); the cell's nodes are
        # reloaded only when the iterate leaves it.
        ok = abs(u) < 1e15 and abs(v) < 1e15  # far off any chip, or infinite
        zx_lo = _zone(gf, gi, ax, u - reach)
        zx_hi = _zone(gf, gi, ax, u + reach)
        zy_lo = _zone(gf, gi, ay, v - reach)
        zy_hi = _zone(gf, gi, ay, v + reach)
        upx, upy = ax[15] != 0, ay[15] != 0
        zx_a, zx_b = (zx_hi, zx_lo) if upx else (zx_lo, zx_hi)
        zy_a, zy_b = (zy_hi, zy_lo) if upy else (zy_lo, zy_hi)
        single = zx_a == zx_b and zy_a == zy_b
        sx_sum, sy_sum, cnt, found = 0.0, 0.0, 0, False
        for combo in range(4 if ok else 0):
            zx = zx_a if combo < 2 else zx_b
            zy = zy_a if combo % 2 == 0 else zy_b
            if (combo == 1 or combo == 3) and zy_a == zy_b:
                continue
            if combo >= 2 and zx_a == zx_b:
                continue
            xs, ys = u, v
            # the cell in use is kept while the iterate stays in it
            load = not (zx == czx and zy == czy and xs >= cell[0] and xs < cell[1]
                        and ys >= cell[2] and ys < cell[3])
            conv = False
            for _ in range(max_iter):
                if load:
                    cell = _cell_nodes(gf, gi, ax, ay, tx, ty, zx, zy,
                                       _interval(gf, gi, ax, zx, xs),
                                       _interval(gf, gi, ay, zy, ys))
                    czx, czy = zx, zy
                sx, sy = _newton_step(cell, xs, ys, u, v)
                xs -= sx
                ys -= sy
                if not (math.isfinite(sx) and math.isfinite(sy)):
                    break
                if abs(sx) < tol and abs(sy) < tol:
                    conv = True
                    break
                load = not (xs >= cell[0] and xs < cell[1] and ys >= cell[2]
                            and ys < cell[3])  # left the cell: load the new one
                if not load and curv * (sx * sx + sy * sy) < tol:
                    conv = True
                    break
            if not conv:
                continue
            if single:  # one zone within reach: its solution is the preimage
                u, v, found = xs, ys, True
                break
            xs, inx = _snap(gf[ax[0] + zx], gf[ax[0] + zx + 1], zx == 0, zx == ax[1] - 2, xs,
                            zone_slack, upx)
            ys, iny = _snap(gf[ay[0] + zy], gf[ay[0] + zy + 1], zy == 0, zy == ay[1] - 2, ys,
                            zone_slack, upy)
            if inx and iny:
                u, v, found = xs, ys, True
                break
            sx_sum += xs
            sy_sum += ys
            cnt += 1
        if not found and cnt:
            u, v, found = sx_sum / cnt, sy_sum / cnt, True
        ok = found
    return u, v, ok


@_inline
def _inverse_limits(g, box, mode, s):
    """What both inverse kernels read first: the grid (:func:`_grid`), the chip's edges
    ``(x_lo, x_hi, y_lo, y_hi)`` (paper), the box (astropy pixels; unbounded without
    USE_BOX), whether the inputs are on the sky, and whether the TAN series apply."""
    gf, gi, ax, ay = _grid(g)
    chip = (gf[ax[0]], gf[ax[0] + ax[1] - 1], gf[ay[0]], gf[ay[0] + ay[1] - 1])
    lim = (box[0], box[1], box[2], box[3])
    if (mode & USE_BOX) == 0:
        lim = (-math.inf, math.inf, -math.inf, math.inf)
    near = s[4] == math.pi  # the usual native pole: the series about the tangent point
    return gf, gi, ax, ay, chip, lim, (mode & INVERSE_SKY) != 0, near


#: Points a call of :func:`_inverse` must have for it to bound the chip's image first
#: (:func:`_reject_box`: ~10 us) and give points outside the bound ``fill`` at once.
REJECT_MIN = CHUNK


@_apart
def _reject_box(p, x_lo, x_hi, y_lo, y_hi, grow):
    """``(ok, x0, x1, y0, y1)``: a box of the polynomial's corrected frame (paper) outside
    which no point has a table-corrected preimage within ``grow`` px of the chip
    ``[x_lo, x_hi] x [y_lo, y_hi]``, so none a raw preimage on the chip (``grow`` >= the
    table's largest value plus the edge slack). ``xc = u + P_a(u, v)`` increases with
    ``u`` where ``1 + dP_a/du > 0`` (checked on a 17 x 9 grid, >= 0.5: the solutions'
    are within 0.01 of 1), so its extremes are on the left and right edges, sampled every
    ~33 px (between samples the polynomials' curvature, < 1e-5 /px, moves them < 0.002
    px; the box is 1 px wider); likewise ``yc``. ``ok`` is False, and nothing is
    rejected, for a polynomial that is not so monotonic or not finite."""
    u0, u1 = x_lo - grow, x_hi + grow
    v0, v1 = y_lo - grow, y_hi + grow
    for i in range(17):
        for j in range(9):
            u = u0 + (u1 - u0) * (i / 16.0)
            v = v0 + (v1 - v0) * (j / 8.0)
            s = (u + p[2]) * p[4]
            t = (v + p[3]) * p[5]
            dxs = _poly_grad(p, 6, s, t)[0]
            dyt = _poly_grad(p, 16, s, t)[1]
            if not (1.0 + dxs * p[4] >= 0.5 and 1.0 + dyt * p[5] >= 0.5):
                return False, 0.0, 0.0, 0.0, 0.0
    bx0, bx1, by0, by1 = math.inf, -math.inf, math.inf, -math.inf
    n = 64
    for i in range(n + 1):
        f = i / n
        u = u0 + (u1 - u0) * f
        v = v0 + (v1 - v0) * f
        bx0 = min(bx0, _poly_step(p, u0, v)[0])
        bx1 = max(bx1, _poly_step(p, u1, v)[0])
        by0 = min(by0, _poly_step(p, u, v0)[1])
        by1 = max(by1, _poly_step(p, u, v1)[1])
    if not (math.isfinite(bx0) and math.isfinite(bx1) and math.isfinite(by0)
            and math.isfinite(by1)):
        return False, 0.0, 0.0, 0.0, 0.0
    return True, bx0 - 1.0, bx1 + 1.0, by0 - 1.0, by1 + 1.0


# How _inverse works, per chunk of CHUNK points: branch-free passes (vectorised by the
# compiler) for the sky near the tangent point, the affine maps and the polynomial
# inverse; the table inverse point by point in the cell of the table-corrected position;
# a branch-free output pass. The few points that need more (far from the tangent point,
# the iterative polynomial path, within reach of a line their zone does not own, a
# preimage outside the starting cell) are left to _inverse_points: their indices go into
# ``pending``, their outputs are not written.

def _inverse(q, p, g, tx, ty, use_table, reach, curv, tinv, s, box, mode, a_in, b_in, out_x,
             out_y, fill, tol, max_iter, zone_slack, edge_slack, pending, start):
    """Meta (paper) or, with INVERSE_SKY, (ra, dec) deg -> detector (astropy pixels).

    Points with no preimage on the chip (non-finite, off the detector, not converged) or,
    with USE_BOX, outside ``box`` get ``fill``; those needing more are left to
    :func:`_inverse_points` (their indices in ``pending``; see the comment above). Starts
    at point ``start`` (a chunk boundary) and stops before a chunk whose points might
    overflow ``pending`` (of at least CHUNK places). Returns ``(bad, npending, stop)``:
    the count of points given ``fill``, of indices in ``pending``, and where it stopped
    (``a_in.size`` when done). :func:`wfc3gwcs.fast.threads.inverse_chunk` runs the two
    kernels.
    """
    gf, gi, ax, ay, chip, lim, sky, near = _inverse_limits(g, box, mode, s)
    x_lo, x_hi, y_lo, y_hi = chip
    b0, b1, b2, b3 = lim
    n = a_in.size
    zero4 = (0.0, 0.0, 0.0, 0.0)
    upx, upy = ax[15] != 0, ay[15] != 0
    # the cell of the table pass (empty, like _cell_nodes), the points that may start in
    # it and where their preimages are accepted: none yet
    tcell = (1.0, 0.0, 1.0, 0.0, 0.0, 0.0, zero4, zero4)
    sx_lo, sx_hi, sy_lo, sy_hi = 1.0, 0.0, 1.0, 0.0
    ac_x_lo, ac_x_hi, ac_y_lo, ac_y_hi = 1.0, 0.0, 1.0, 0.0
    c = min(CHUNK, n)
    xc = _floats(c)
    yc = _floats(c)
    u0 = _floats(c)
    v0 = _floats(c)
    # the table-corrected positions replace the polynomial's inputs, no longer needed
    xt, yt = xc, yc
    slow = _flags(c)
    keep = _flags(c)
    off = _flags(c)
    # points whose corrected position is outside the bound of the chip's image: fill,
    # without the per-point path (an output grid around a chip is mostly such points)
    reject, rx0, rx1, ry0, ry1 = False, 0.0, 0.0, 0.0, 0.0
    if n - start >= REJECT_MIN:
        reject, rx0, rx1, ry0, ry1 = _reject_box(p, x_lo, x_hi, y_lo, y_hi,
                                                 edge_slack + reach)
    bad = 0
    npend = 0
    for lo in range(start, n, CHUNK):
        m = min(CHUNK, n - lo)
        if npend + m > pending.size:
            return bad, npend, lo
        # views of the chunk, indexed by k (see _forward)
        ai, bi, ox, oy = a_in[lo:lo + m], b_in[lo:lo + m], out_x[lo:lo + m], out_y[lo:lo + m]
        for k in range(m):  # the inputs (of any stride) into contiguous buffers
            xc[k] = ai[k]
            yc[k] = bi[k]
        if sky:  # sky -> meta, in place (the general formulas read the inputs again)
            nfar = _sky_near_pass(s, tinv, xc, yc, xc, yc, slow, m) if near else m
            # points beyond the series' reach: left to _inverse_points (NaN, so that the
            # passes below take them as slow)
            for k in range(m if nfar else 0):
                if not near or slow[k]:
                    xc[k] = yc[k] = math.nan
        # branch-free, step by step over the chunk (each step's points are independent,
        # so they pipeline): the two affine maps, then the polynomial inverse -- the seed
        # and one Newton step; exact to ``tol`` where ``NEWTON_CURVATURE * step**2 <
        # tol``, else NaN: the per-point path below
        for k in range(m):
            xc[k], yc[k] = _affine_inverses(q, xc[k], yc[k])
        noff = 0
        if reject:
            for k in range(m):  # branch-free
                o = (xc[k] < rx0) | (xc[k] > rx1) | (yc[k] < ry0) | (yc[k] > ry1)
                off[k] = o
                noff += o
        for k in range(m):
            u0[k], v0[k] = _poly_seed(q, p, xc[k], yc[k])
        for k in range(m):
            u, v, s2 = _poly_newton(p, u0[k], v0[k], xc[k], yc[k])
            u0[k] = u if NEWTON_CURVATURE * s2 < tol else math.nan
            v0[k] = v
        # the table inverse where (u, v) is farther than ``reach`` from the lines its zone
        # does not own (so the preimage is in that zone or, across a line the zone owns,
        # is not taken from it first: see _inverse_point) and the preimage in the cell of
        # (u, v): a fixed-point and a Newton step in that cell (see table_curvature); the
        # cell is reused while points start inside it (grids). The rest, NaN in ``xt``:
        # the per-point path below.
        if not use_table:
            # the polynomial's solution (an element loop, not ``xt[:m] = u0[:m]``: numba's
            # slice assignment brings a shape-mismatch error whose message formatting
            # took 2 s to compile, issue 13)
            for k in range(m):
                xt[k] = u0[k]
                yt[k] = v0[k]
        k = 0
        while use_table and k < m:
            u, v = u0[k], v0[k]  # NaN: the polynomial's per-point path
            if noff and off[k]:  # rejected: no table to look up
                k += 1
                continue
            if not (u > sx_lo and u < sx_hi and v > sy_lo and v < sy_hi):
                if abs(u) < 1e15 and abs(v) < 1e15:  # (else NaN or far off any chip)
                    zx, i0 = _own_cell(gf, gi, ax, u)
                    zy, j0 = _own_cell(gf, gi, ay, v)
                    tcell = _cell_nodes(gf, gi, ax, ay, tx, ty, zx, zy, i0, j0)
                    # the points the cell owns and its zone's lines
                    rx_lo, rx_hi = _in_zone(gf, ax, zx, tcell[0], tcell[1])
                    ry_lo, ry_hi = _in_zone(gf, ay, zy, tcell[2], tcell[3])
                    lx0, lx1 = gf[ax[8] + zx], gf[ax[8] + zx + 1]
                    ly0, ly1 = gf[ay[8] + zy], gf[ay[8] + zy + 1]
                    # within reach of a line the zone does not own, a preimage might be
                    # in the zone owning it, which the per-point path tries first
                    sx_lo = max(rx_lo, lx0 + (0.0 if upx else reach))
                    sx_hi = min(rx_hi, lx1 - (reach if upx else 0.0))
                    sy_lo = max(ry_lo, ly0 + (0.0 if upy else reach))
                    sy_hi = min(ry_hi, ly1 - (reach if upy else 0.0))
                    # the preimage accepted in the cell's own points; where a start point
                    # may be within reach of a line (the zone's own), only on the chip:
                    # the per-point path takes a preimage off the chip from that zone
                    # only when no other zone is within reach (_inverse_point's _snap)
                    by_line = (sx_lo < lx0 + reach or sx_hi > lx1 - reach
                               or sy_lo < ly0 + reach or sy_hi > ly1 - reach)
                    ac_x_lo, ac_x_hi = rx_lo, rx_hi
                    ac_y_lo, ac_y_hi = ry_lo, ry_hi
                    if by_line:
                        ac_x_lo, ac_x_hi = max(rx_lo, x_lo), min(rx_hi, x_hi)
                        ac_y_lo, ac_y_hi = max(ry_lo, y_lo), min(ry_hi, y_hi)
                if not (u > sx_lo and u < sx_hi and v > sy_lo and v < sy_hi):
                    xt[k] = math.nan
                    k += 1
                    continue
            # the run of points from k that start in this cell (on a grid, ~100)
            e = k + 1
            while (e < m and u0[_index(e)] > sx_lo and u0[_index(e)] < sx_hi
                   and v0[_index(e)] > sy_lo and v0[_index(e)] < sy_hi):
                e += 1
            c0, c1, c2, c3 = ac_x_lo, ac_x_hi, ac_y_lo, ac_y_hi
            for j in range(_index(k), _index(e)):  # branch-free, the cell fixed: vectorised
                uj, vj = u0[j], v0[j]
                # a fixed-point step (|grad T| ~ 1e-3: to ~1e-4 px), then Newton
                x, y = _table_fixed_point(tcell, uj, vj)
                dx, dy = _newton_step(tcell, x, y, uj, vj)
                x -= dx
                y -= dy
                # accepted: converged, and the preimage's own cell is this one (on the
                # chip, near a line)
                ok = (((curv * (dx * dx + dy * dy) < tol) | ((abs(dx) < tol) & (abs(dy) < tol)))
                      & (x >= c0) & (x < c1) & (y >= c2) & (y < c3))
                # not accepted: NaN, flagged in the pass below (a flag stored here, one
                # byte a point, cost ~2 ns a point: the loop vectorised worse)
                xt[j] = x if ok else math.nan
                yt[j] = y
            k = e
        # every point's xt is written above, NaN where the per-point path takes over;
        # the rejected points: far off every pixel (fill below, not the per-point path)
        for k in range(m if noff else 0):
            if off[k]:
                xt[k] = math.inf
        nslow = 0
        for k in range(m):
            b = xt[k] != xt[k]
            slow[k] = b
            nslow += b
        nfill = 0
        for k in range(m):
            u, v = xt[k], yt[k]
            inside = ((u >= x_lo - edge_slack) & (u <= x_hi + edge_slack)
                      & (v >= y_lo - edge_slack) & (v <= y_hi + edge_slack))
            xo = min(max(u, x_lo), x_hi) - p[0]
            yo = min(max(v, y_lo), y_hi) - p[1]
            ox[k] = xo
            oy[k] = yo
            keep[k] = inside & (xo >= b0) & (xo <= b1) & (yo >= b2) & (yo <= b3)
            nfill += (not keep[k]) & (not slow[k])
        for k in range(m if nfill else 0):
            if not keep[k] and not slow[k]:
                ox[k] = fill
                oy[k] = fill
        bad += nfill
        for k in range(m if nslow else 0):
            if slow[k]:
                pending[npend] = lo + k
                npend += 1
    return bad, npend, n


def _inverse_points(q, p, g, tx, ty, use_table, reach, curv, tinv, s, box, mode, a_in, b_in,
                    idx, out_x, out_y, fill, tol, max_iter, zone_slack, edge_slack):
    """The points ``idx`` of :func:`_inverse`'s inputs that it left, one by one, through
    the same steps and :func:`_inverse_point`: sky -> meta (the series near the tangent
    point, else the general formulas), the affine maps, the polynomial's seed and Newton
    step, then the iterative paths. Writes their outputs; returns the count given
    ``fill``.

    A kernel of its own, called (from :func:`wfc3gwcs.fast.threads.inverse_chunk`) only
    when a call has such points: compiled apart, it keeps :func:`_inverse` small (issue
    13's first use).
    """
    _gf, _gi, _ax, _ay, chip, lim, sky, near = _inverse_limits(g, box, mode, s)
    x_lo, x_hi, y_lo, y_hi = chip
    b0, b1, b2, b3 = lim
    bad = 0
    for i in range(idx.size):
        k = idx[i]
        A, B = a_in[k], b_in[k]
        if sky:
            far = True
            if near:
                X, Y, far = _sky_to_meta_near(s, tinv, A, B)
            if far:
                xi, eta = _sky_to_tan(s, A, B)
                X, Y = _tan_to_meta(tinv, xi, eta)
            A, B = X, Y
        xc, yc = _affine_inverses(q, A, B)
        u0, v0 = _poly_seed(q, p, xc, yc)
        u0, v0, s2 = _poly_newton(p, u0, v0, xc, yc)
        u, v, ok = _inverse_point_c(p, g, tx, ty, use_table, reach, curv, tol, max_iter,
                                    zone_slack, xc, yc, u0, v0, NEWTON_CURVATURE * s2 < tol)
        xo, yo = 0.0, 0.0
        if ok:
            ok = (u >= x_lo - edge_slack and u <= x_hi + edge_slack
                  and v >= y_lo - edge_slack and v <= y_hi + edge_slack)
        if ok:
            xo = min(max(u, x_lo), x_hi) - p[0]
            yo = min(max(v, y_lo), y_hi) - p[1]
            ok = xo >= b0 and xo <= b1 and yo >= b2 and yo <= b3
        if ok:
            out_x[k] = xo
            out_y[k] = yo
        else:
            out_x[k] = fill
            out_y[k] = fill
            bad += 1
    return bad


# -- the TAN plane alone: output grids (wfc3gwcs.resample) --------------------------------

def _tan_forward(t, s, x, y, out_a, out_b):
    """Plane -> (ra, dec) deg through :func:`_meta_to_tan` and the TAN deprojection of
    ``s``: for a sky grid, ``t`` maps its pixels (astropy convention) to the tangent
    plane (:func:`wfc3gwcs.resample.homography.grid_vectors`). Non-finite inputs give
    NaN; returns 0 (no point is refused)."""
    near = s[4] == math.pi
    n = x.size
    c = min(CHUNK, n)
    u = _floats(c)
    v = _floats(c)
    far = _flags(c)
    for lo in range(0, n, CHUNK):
        m = min(CHUNK, n - lo)
        xs, ys, oa, ob = x[lo:lo + m], y[lo:lo + m], out_a[lo:lo + m], out_b[lo:lo + m]
        for k in range(m):  # the inputs (of any stride) into contiguous buffers
            u[k] = xs[k]
            v[k] = ys[k]
        _sky_pass(t, s, near, u, v, oa, ob, far, m)
    return 0


def _tan_inverse(tinv, s, a_in, b_in, out_x, out_y):
    """(ra, dec) deg -> the plane of :func:`_tan_forward` (``tinv``:
    :func:`tan_inverse_params`). Points more than 90 deg from the tangent point and
    non-finite inputs give NaN; returns their count."""
    near = s[4] == math.pi
    n = a_in.size
    c = min(CHUNK, n)
    far = _flags(c)
    bad = 0
    for lo in range(0, n, CHUNK):
        m = min(CHUNK, n - lo)
        ai, bi, ox, oy = a_in[lo:lo + m], b_in[lo:lo + m], out_x[lo:lo + m], out_y[lo:lo + m]
        nfar = _sky_near_pass(s, tinv, ai, bi, ox, oy, far, m) if near else m
        for k in range(m if nfar else 0):
            if far[k] or not near:
                xi, eta = _sky_to_tan(s, ai[k], bi[k])
                ox[k], oy[k] = _tan_to_meta(tinv, xi, eta)
        for k in range(m):
            bad += not (ox[k] == ox[k])
    return bad


_inverse_point_c = _apart(_inverse_point)
forward = _jit(_forward)
inverse = _jit(_inverse)
inverse_points = _jit(_inverse_points)
jacobian = _jit(_jacobian)
tan_forward = _jit(_tan_forward)
tan_inverse = _jit(_tan_inverse)


def _signatures() -> dict:
    """The one signature each kernel is compiled for.

    Parameter vectors, tables, boxes and inputs are typed read-only (numba passes a
    writeable array to a read-only parameter without compiling again), outputs writeable.
    Compiling only these -- not
    one variant per combination of writeable flags the callers happen to pass -- halves
    the first use (issue 13).
    """
    from numba import typeof, types

    vec = types.Array(types.float64, 1, "C", readonly=True)
    pts = types.Array(types.float64, 1, "A", readonly=True)  # inputs: any stride
    tab = types.Array(types.float64, 2, "C", readonly=True)
    out = types.Array(types.float64, 1, "C")
    idx = types.Array(types.int64, 1, "C")
    grid = typeof(unbounded_grid())
    f8, i8, b1 = types.float64, types.int64, types.boolean
    return {
        forward: (vec, grid, tab, tab, b1, vec, vec, vec, i8, pts, pts, out, out, f8),
        jacobian: (vec, grid, tab, tab, b1, pts, pts, out, out, out, out, f8),
        inverse: (vec, vec, grid, tab, tab, b1, f8, f8, vec, vec, vec, i8, pts, pts, out,
                  out, f8, f8, i8, f8, f8, idx, i8),
        inverse_points: (vec, vec, grid, tab, tab, b1, f8, f8, vec, vec, vec, i8, pts, pts,
                         idx, out, out, f8, f8, i8, f8, f8),
        tan_forward: (vec, vec, pts, pts, out, out),
        tan_inverse: (vec, vec, pts, pts, out, out),
    }


def load_numba() -> None:
    """Import numba and make the kernels' dispatchers (what loading or compiling the first
    kernel does; nothing is compiled)."""
    materialise(globals())


def compiled(kernel):
    """The numba dispatcher of ``kernel``, a kernel or helper of this module (numba is
    imported on first use, :func:`load_numba`)."""
    return kernel.compiled() if isinstance(kernel, Deferred) else kernel


def _ready(kernel) -> None:
    """Compile (or load from the cache) ``kernel``'s one signature, then stop numba from
    compiling others: a call whose arguments do not convert to it raises ``TypeError``."""
    kernel = compiled(kernel)
    if kernel.signatures and not kernel._can_compile:
        return
    with _READY_LOCK:  # threads of one call may ask at once (inverse_points)
        if not kernel._can_compile:
            return
        kernel.compile(_signatures()[kernel])
        kernel.disable_compile()


_READY_LOCK = threading.Lock()

