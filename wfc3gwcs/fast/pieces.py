"""Single pieces of the solution evaluated through the kernels of
:mod:`wfc3gwcs.fast.kernels` (the one implementation of the numerics).

Each function builds the kernels' parameter vectors for one piece -- the look-up table, the
table's inverse, the polynomial's inverse, the Jacobian of the whole chain -- with the
other pieces set to the identity, and runs the kernel. Positions in the paper's convention
(centre of pixel (1, 1) at (0.5, 0.5)) unless stated.
"""

from __future__ import annotations

import numpy as np
from astropy.modeling.models import Polynomial2D

from .._masks import split_points
from ..conventions import POLY_CENTRE, POLY_NORM
from . import dispatch, kernels
from .grid import table_curvature, unbounded_grid
from .modes import FORWARD_DELTA, NO_BOX, NO_S, NO_T
from .slots import SLOTS

__all__ = [
    "EDGE_SLACK",
    "IDENTITY_AFFINE",
    "ZONE_SLACK",
    "chain_jacobian",
    "flat_pair",
    "flat_points",
    "forward_params",
    "inverse_vector",
    "invert_polynomial",
    "invert_table",
    "polynomial_params",
    "polynomial_seed",
    "readonly",
    "shaped_pair",
    "table_arrays",
    "table_values",
]

#: Solutions this far (pixels) outside the zone they were solved in count as inside it
#: (and are snapped into it). Larger than the ~1e-8 px rounding of a sky round trip, so a
#: pixel on a line or chip edge sent to the sky and back still finds its own zone.
ZONE_SLACK: float = 1e-7

#: Preimages this far (pixels) outside the chip's edge are taken as on the edge.
EDGE_SLACK: float = 1e-7

#: An affine map (m00 m01 m10 m11 t0 t1) that does nothing.
IDENTITY_AFFINE: tuple[float, ...] = (1.0, 0.0, 0.0, 1.0, 0.0, 0.0)


def readonly(a) -> np.ndarray:
    """``a`` as a C-contiguous float64 array flagged read-only (a view if it already is
    one): the kernels always take tables read-only, so numba compiles one variant."""
    a = np.ascontiguousarray(a, dtype=float).view()
    a.flags.writeable = False
    return a


_EMPTY_TABLE = readonly(np.zeros((1, 1)))
#: A grid without zones and without edges: the chip check of the kernels always passes.
_UNBOUNDED = unbounded_grid()

#: Kernel forms of tables (:func:`table_arrays`), by the identity of the table's arrays.
_TABLES: dict[tuple[int, int, int], tuple] = {}
_TABLES_MAX = 64


def table_arrays(table) -> tuple:
    """``(g, tx, ty, use_table, reach, curvature)``: a
    :class:`~wfc3gwcs.models.LithographicTable` as the kernels take it.

    ``reach`` (pixels) is how far from a point the table inverse looks for zones (1.5 x
    the largest correction, the table's own reach with a margin), ``curvature`` the bound
    of :func:`~wfc3gwcs.fast.grid.table_curvature`. Computed once per table: the
    table's arrays are read-only and replaced (not edited) when it changes, so they are
    cached by identity (and recomputed for a writeable array).
    """
    grid, tx, ty = table.grid, table.table_x, table.table_y
    key = (id(grid), id(tx), id(ty))
    hit = _TABLES.get(key)
    if hit is not None and hit[0] is grid and hit[1] is tx and hit[2] is ty:
        return hit[3]
    g = grid.kernel_arrays
    tx_r, ty_r = readonly(tx), readonly(ty)
    use = bool(tx_r.any() or ty_r.any())
    reach = 1.5 * float(max(np.abs(tx_r).max(), np.abs(ty_r).max())) + 1e-9
    out = (g, tx_r, ty_r, use, reach, table_curvature(g, tx_r, ty_r))
    if not (tx.flags.writeable or ty.flags.writeable):
        if len(_TABLES) >= _TABLES_MAX:
            _TABLES.pop(next(iter(_TABLES)))
        _TABLES[key] = (grid, tx, ty, out)  # held: no id is reused while cached
    return out


def forward_params(shifts=(0.0, 0.0), poly_x=None, poly_y=None, affine1=IDENTITY_AFFINE,
                   affine2=IDENTITY_AFFINE) -> np.ndarray:
    """Return a forward parameter vector ``p`` (:data:`wfc3gwcs.fast.slots.SLOTS`).

    ``poly_x``/``poly_y`` are ``Polynomial2D(3)`` parameter vectors (astropy order, 10
    values; default zero); the normalisation is the solution's (2048, 1025).
    """
    (cx, cy), (nx, ny) = POLY_CENTRE, POLY_NORM
    zero = np.zeros(10)
    return np.concatenate([
        [shifts[0], shifts[1], -cx, -cy, 1.0 / nx, 1.0 / ny],
        zero if poly_x is None else poly_x, zero if poly_y is None else poly_y,
        affine1, affine2]).astype(float)


def inverse_vector(p: np.ndarray, affines: np.ndarray | None = None) -> np.ndarray:
    """Return ``q`` of the inverse kernel for the forward vector ``p``: the inverse of
    ``p``'s second affine, then of its first (12 values; or ``affines`` as given), then the
    seed of the polynomial inverse (:func:`polynomial_seed`)."""
    if affines is None:
        out = []
        for o in (SLOTS["meta_affine"].start, SLOTS["chip_affine"].start):
            m = np.array([[p[o], p[o + 1]], [p[o + 2], p[o + 3]]])
            minv = np.linalg.inv(m)
            t = -minv @ np.array([p[o + 4], p[o + 5]])
            out += [minv[0, 0], minv[0, 1], minv[1, 0], minv[1, 1], t[0], t[1]]
        affines = np.array(out)
    return np.concatenate([affines, polynomial_seed(p)])


#: Where :func:`polynomial_seed` fits the inverse: table-corrected positions over
#: ``centre +- SEED_REACH * norm`` of the polynomial's normalisation (the chip, and ~100
#: px in x, ~50 px in y beyond it).
SEED_REACH: float = 1.05

_SEEDS: dict[bytes, np.ndarray] = {}
#: The polynomial's runs of ``p``: its centre shifts, scales and coefficients.
_POLYNOMIAL = slice(SLOTS["poly_centre"].start, SLOTS["poly_y"].stop)
_CUBIC = Polynomial2D(3)  # evaluates p's polynomials (astropy order) for the seed


def polynomial_seed(p: np.ndarray) -> np.ndarray:
    """The seed of the inverse kernel's polynomial inverse for the forward vector ``p``
    (``q[SEED_AT:]``, 2 x :data:`~wfc3gwcs.fast.kernels.N_SEED` values): the
    coefficients ``c_ij`` (``i`` then ``j``, ``i + j <= SEED_DEGREE``) of
    :func:`~wfc3gwcs.models.polynomial.fit_inverse_start` for ``p``'s current
    polynomial (so the seed follows every edit; evaluated by astropy, as the composable
    chain is: no kernel needs compiling), in ``p``'s normalisation. Zeros (the corrected
    position itself) if the polynomial is not finite. Only a start: the kernel checks each
    point's Newton step after it."""
    from ..models.polynomial import fit_inverse_start

    key = np.asarray(p[_POLYNOMIAL], dtype=float).tobytes()
    hit = _SEEDS.get(key)
    if hit is not None:
        return hit
    seed = np.zeros(2 * kernels.N_SEED)
    (cx, cy), (kx, ky) = p[SLOTS["poly_centre"]], p[SLOTS["poly_scale"]]
    poly_x, poly_y = p[SLOTS["poly_x"]], p[SLOTS["poly_y"]]
    if np.all(np.isfinite(p[_POLYNOMIAL])) and kx != 0.0 and ky != 0.0:
        def displacement(u, v):  # astropy's Polynomial2D, as in the composable chain
            s, t = (u + cx) * kx, (v + cy) * ky
            return _CUBIC.evaluate(s, t, *poly_x), _CUBIC.evaluate(s, t, *poly_y)

        centre, norm = (-cx, -cy), (1.0 / kx, 1.0 / ky)
        domain = tuple((c - SEED_REACH * abs(n), c + SEED_REACH * abs(n))
                       for c, n in zip(centre, norm, strict=True))
        d = kernels.SEED_DEGREE
        try:
            with np.errstate(all="ignore"):
                names, coef = fit_inverse_start(displacement, domain, degree=d,
                                                centre=centre, norm=norm, shape=(21, 41))
        except (ValueError, np.linalg.LinAlgError):  # not finite, or singular
            names, coef = (), np.zeros((2, 0))
        at = {name: k for k, name in enumerate(names)}
        if at and np.all(np.isfinite(coef)):  # the kernel's order: i, then j
            order = [at[f"c{i}_{j}"] for i in range(d + 1) for j in range(d + 1 - i)]
            seed = np.concatenate([coef[0, order], coef[1, order]])
    seed.flags.writeable = False
    if len(_SEEDS) >= 64:
        _SEEDS.pop(next(iter(_SEEDS)))
    _SEEDS[key] = seed
    return seed


def flat_pair(a, b) -> tuple[np.ndarray, np.ndarray, tuple[int, ...]]:
    """Broadcast two inputs and return them as 1-D float64 arrays and the shape.

    A 1-D input of any stride is passed as it is (the kernels read any stride; copying a
    strided million-point input cost more than inverting it); others are flattened,
    copied where they are not contiguous. Avoids handing numba the read-only-warning
    views of ``np.broadcast_arrays`` (their flags send numba's dispatcher down a slow
    path, ~1 ms a call).
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.shape != b.shape:
        shape = np.broadcast_shapes(a.shape, b.shape)
        a, b = np.broadcast_to(a, shape), np.broadcast_to(b, shape)
        a, b = np.array(a, order="C"), np.array(b, order="C")
    shape = a.shape
    a, b = a.reshape(-1), b.reshape(-1)
    if not a.flags.writeable:
        a = a.copy()
    if not b.flags.writeable:
        b = b.copy()
    return a, b, shape


def flat_points(a, b) -> tuple[np.ndarray, np.ndarray, tuple[int, ...], np.ndarray | None]:
    """:func:`flat_pair` of two inputs that may be masked (numpy masked arrays or astropy
    ``Masked``).

    Returns ``(a, b, shape, mask)``: ``mask`` is the flat broadcast mask (None when neither
    input is masked) and the masked points are NaN in copies of the data, so that a kernel
    never evaluates them; :func:`shaped_pair` puts the mask back on the outputs.
    """
    a, b, mask = split_points(a, b)
    a, b, shape = flat_pair(a, b)
    if mask is not None:
        mask = mask.reshape(-1)
        a, b = np.where(mask, np.nan, a), np.where(mask, np.nan, b)
    return a, b, shape, mask


def shaped_pair(x: np.ndarray, y: np.ndarray, shape: tuple[int, ...],
                mask: np.ndarray | None = None):
    """Flat outputs ``x, y`` back in the inputs' ``shape`` (two floats for ``()``), masked
    (and NaN, also their ``fill_value``) where ``mask`` from :func:`flat_points` is set:
    masked in, masked out."""
    if mask is not None:
        x[mask] = np.nan
        y[mask] = np.nan
        m = mask.reshape(shape)
        return (np.ma.array(x.reshape(shape), mask=m, fill_value=np.nan),
                np.ma.array(y.reshape(shape), mask=m.copy(), fill_value=np.nan))
    if shape == ():
        return float(x[0]), float(y[0])
    return x.reshape(shape), y.reshape(shape)


def _flat(a, b):
    a, b, shape = flat_pair(a, b)
    return (a, b), shape


_ZERO_P = forward_params()
_ZERO_Q = inverse_vector(_ZERO_P)


def table_values(grid, table_x, table_y, x, y) -> tuple[np.ndarray, np.ndarray]:
    """Look-up-table values ``(dxt, dyt)`` (pixels) at raw ``(x, y)``, each point in its own
    zone; NaN outside the grid's domain or non-finite."""
    (x, y), shape = _flat(x, y)
    out_x, out_y = np.empty_like(x), np.empty_like(y)
    tx, ty = readonly(table_x), readonly(table_y)
    dispatch.run(kernels.forward,
                 (_ZERO_P, grid.kernel_arrays, tx, ty, True, NO_T, NO_S, NO_BOX,
                 FORWARD_DELTA), (x, y), (out_x, out_y), (np.nan,))
    return out_x.reshape(shape), out_y.reshape(shape)


def invert_table(table, u, v, *, tolerance: float, max_iterations: int):
    """Raw ``(x, y)`` with ``(x, y) + T(x, y) = (u, v)`` and a mask of points solved on the
    grid's domain (NaN elsewhere). Rule at lines: see :class:`~wfc3gwcs.models.TableInverse`."""
    (u, v), shape = _flat(u, v)
    out_x, out_y = np.empty_like(u), np.empty_like(v)
    g, tx, ty, use_table, reach, curv = table_arrays(table)
    dispatch.run(kernels.inverse,
                 (_ZERO_Q, _ZERO_P, g, tx, ty, use_table, reach, curv, NO_T, NO_S, NO_BOX,
                 0),
                 (u, v), (out_x, out_y),
                 (np.nan, tolerance, max_iterations, ZONE_SLACK, EDGE_SLACK))
    ok = np.isfinite(out_x)
    return out_x.reshape(shape), out_y.reshape(shape), ok.reshape(shape)


def invert_polynomial(parts, xc, yc, *, tolerance: float, max_iterations: int):
    """``(u, v)`` with ``(u, v) + P(u, v) = (xc, yc)`` for the polynomial ``parts``
    (:class:`~wfc3gwcs.models.polynomial.PolynomialParts`, read live), and a mask of
    converged points (NaN elsewhere)."""
    (xc, yc), shape = _flat(xc, yc)
    p = polynomial_params(parts)
    out_x, out_y = np.empty_like(xc), np.empty_like(yc)
    dispatch.run(kernels.inverse,
                 (inverse_vector(p), p, _UNBOUNDED, _EMPTY_TABLE, _EMPTY_TABLE, False, 0.0,
                 0.0, NO_T, NO_S, NO_BOX, 0),
                 (xc, yc), (out_x, out_y),
                 (np.nan, tolerance, max_iterations, ZONE_SLACK, EDGE_SLACK))
    ok = np.isfinite(out_x)
    return out_x.reshape(shape), out_y.reshape(shape), ok.reshape(shape)


def polynomial_params(parts) -> np.ndarray:
    """Forward vector ``p`` of the polynomial step alone, read off ``parts`` now."""
    p = forward_params(poly_x=parts.poly_x.parameters, poly_y=parts.poly_y.parameters)
    p[2], p[3] = parts.centre_x.offset.value, parts.centre_y.offset.value
    p[4], p[5] = parts.norm_x.factor.value, parts.norm_y.factor.value
    return p


def chain_jacobian(p, grid, table_x, table_y, use_table: bool, x, y):
    """``(dX/dx, dX/dy, dY/dx, dY/dy)`` of the chain with forward vector ``p`` at ``(x, y)``
    (the chain's input convention), and the count of points off the grid (NaN there)."""
    (x, y), shape = _flat(x, y)
    jac = tuple(np.empty_like(x) for _ in range(4))
    bad = dispatch.run(kernels.jacobian,
                       (p, grid.kernel_arrays, readonly(table_x), readonly(table_y), use_table),
                       (x, y), jac, (np.nan,))
    return tuple(j.reshape(shape) for j in jac), bad
