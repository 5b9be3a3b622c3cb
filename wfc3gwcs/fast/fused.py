"""``FusedChain``: a compound model that evaluates with one compiled kernel.

A :class:`FusedChain` *is* the composable :class:`~astropy.modeling.CompoundModel` (same
tree, same sub-models, same parameters, indexable, composable, what ASDF stores); only its
evaluation differs: when called on plain numbers it reads the current parameters off its
sub-models and runs the fused kernel of :mod:`wfc3gwcs.fast.kernels` instead of one numpy
pass per sub-model. Anything unusual (Quantity inputs, model sets, ``inputs_map``...) falls
back to the generic compound evaluation. The kernel gives the chain's numbers to ~1e-12 px.
"""

from __future__ import annotations

import numpy as np
from astropy.modeling import CompoundModel
from astropy.modeling.models import Polynomial2D

from ..conventions import POLY_CENTRE, POLY_NORM
from ..models.inverse import EDGE_SLACK, ZONE_SLACK
from ..models.lithographic import LithographicTable
from ..models.polynomial import TERM_PARAMETERS
from . import kernels

__all__ = ["KINDS", "FusedChain", "flat_pair", "fuse", "is_dask", "lazy_pair", "unfuse"]

#: Chains with a kernel: the distortion chain and its inverse.
KINDS: tuple[str, ...] = ("distortion", "distortion_inverse")

_CALL_KWARGS = {"with_bounding_box", "fill_value"}

#: Inputs of at least this many points run on all cores; fewer run serially.
PARALLEL_MIN: int = 20_000


def _grid_arrays(table: LithographicTable):
    grid = table.grid
    xstart = np.concatenate([[0], np.cumsum(grid.x_cells)[:-1]]).astype(np.int64)
    ystart = np.concatenate([[0], np.cumsum(grid.y_cells)[:-1]]).astype(np.int64)
    return (np.ascontiguousarray(grid.x_edges), xstart, grid.x_cells.astype(np.int64),
            np.ascontiguousarray(grid.x_nodes), np.ascontiguousarray(grid.y_edges), ystart,
            grid.y_cells.astype(np.int64), np.ascontiguousarray(grid.y_nodes))


_POLY_NAMES: tuple[str, ...] = Polynomial2D(3).param_names


def _astropy_order(coeffs) -> list[float]:
    """Table A coefficients (w = 1..9) as ``Polynomial2D(3).parameters``."""
    by_name = dict(zip(TERM_PARAMETERS, map(float, coeffs), strict=True))
    return [by_name.get(name, 0.0) for name in _POLY_NAMES]


def _affine(model) -> list[float]:
    m = model.matrix.value
    t = model.translation.value
    return [m[0, 0], m[0, 1], m[1, 0], m[1, 1], t[0], t[1]]


_IDENTITY = [1.0, 0.0, 0.0, 1.0, 0.0, 0.0]


def _parameter_objects(chain: CompoundModel, names) -> list:
    """The ``Parameter`` objects of the sub-models ``names`` of ``chain``, in order."""
    objs = []
    for name in names:
        leaf = chain[name]
        objs += [getattr(leaf, p) for p in leaf.param_names]
    return objs


def _values(objs) -> list[float]:
    """Current values of the ``Parameter`` objects ``objs``, flattened, as floats."""
    out: list[float] = []
    for p in objs:
        # ``Parameter._value`` is the stored value when there is no getter (all but the
        # sky rotation's angles); reading it skips ``.value``'s per-call conversions.
        v = p._value if p._getter is None else p.value
        if np.ndim(v):
            out += np.ravel(v).tolist()
        else:
            out.append(float(v))
    return out


def _stored(p):
    """The array a ``Parameter`` stores its value in (replaced on every assignment)."""
    d = p.__dict__
    return d["_value"] if "_value" in d else d["_internal_value"]


class ParameterValues:
    """The current values of some ``Parameter`` objects as a float64 vector, cached.

    Reading ~40 parameters through ``Parameter.value`` costs ~25 us, too much for a one-point
    call. Assigning a parameter replaces the array it is stored in, and an in-place edit of
    an array-valued one changes its bytes: both are checked (~3 us) before the cached vector
    is reused.
    """

    def __init__(self, objs):
        self._objs = list(objs)
        self._refs: list | None = None
        self._bytes: list | None = None
        self._vector: np.ndarray | None = None

    def __call__(self) -> np.ndarray:
        refs = [_stored(p) for p in self._objs]
        if self._refs is not None and all(a is b for a, b in zip(refs, self._refs,
                                                                   strict=True)):
            if [r.tobytes() for r in refs if np.ndim(r)] == self._bytes:
                return self._vector
        self._vector = np.array(_values(self._objs), dtype=float)
        self._vector.flags.writeable = False
        self._refs = refs  # held, so no replaced array can reuse an address in between
        self._bytes = [r.tobytes() for r in refs if np.ndim(r)]
        return self._vector


#: Length of the forward vector's head: two shifts, two centres, two norms, 2 x 10
#: polynomial coefficients (see :mod:`wfc3gwcs.fast.kernels`).
_HEAD = 26

_FORWARD_LEAVES = ("to_paper_x", "to_paper_y", "centre_x", "centre_y", "norm_x", "norm_y",
                   "poly_x", "poly_y")


class FusedChain(CompoundModel):
    """A distortion chain (or its inverse) evaluated by a fused compiled kernel.

    Parameters
    ----------
    kind : {"distortion", "distortion_inverse"}
        Which kernel evaluates the chain.
    op, left, right
        As for :class:`~astropy.modeling.CompoundModel`.
    """

    def __init__(self, kind: str, op, left, right, name=None):
        if kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
        super().__init__(op, left, right, name=name)
        self.kind = kind
        self._objs = None
        self._values = None
        self._inverse_cache = None
        self._grid_cache = None
        self._table_model = None

    # -- parameters read off the live sub-models -------------------------------------
    def _table(self) -> LithographicTable:
        # Sub-models of a compound model cannot be swapped, so the lookup is done once.
        if self._table_model is None:
            self._table_model = (self["lithographic_table"] if self.kind == "distortion"
                                 else self["correction_inverse"].table)
        return self._table_model

    def _kernel_args(self):
        table = self._table()
        key = (table.grid, table.table_x, table.table_y)
        cached = self._grid_cache
        if cached is None or any(a is not b for a, b in zip(cached[0], key, strict=True)):
            tx = np.ascontiguousarray(table.table_x)
            ty = np.ascontiguousarray(table.table_y)
            # True or None: numba compiles the None case without the table code.
            cached = (key, (_grid_arrays(table), tx, ty, None if table.is_zero else True))
            self._grid_cache = cached
        return cached[1]

    def _forward_params(self) -> np.ndarray:
        """Kernel parameter vector (see :mod:`wfc3gwcs.fast.kernels`), read live (a new,
        writeable array)."""
        if self._objs is None:
            names = self.submodel_names
            chip = (_parameter_objects(self, ["chip2_to_chip1"]) if "chip2_to_chip1" in names
                    else None)
            self._objs = (_parameter_objects(self, _FORWARD_LEAVES), chip,
                          _parameter_objects(self, ["to_meta"]))
            self._values = ParameterValues(self._objs[0] + (chip or [])
                                           + self._objs[2])
        v = self._values()
        if self._objs[1] is None:  # chip 1: identity in place of chip2_to_chip1
            return np.concatenate([v[:_HEAD], _IDENTITY, v[_HEAD:]])
        return v.copy()

    def _fused_forward(self, x, y, fill):
        g, tx, ty, has_table = self._kernel_args()
        p = self._forward_params()
        out_x, out_y = np.empty_like(x), np.empty_like(y)
        kernel = (kernels.distortion_forward if x.size >= PARALLEL_MIN
                  else kernels.distortion_forward_serial)
        bad = kernel(p, g, tx, ty, has_table, x, y, out_x, out_y, fill)
        return out_x, out_y, bad

    def _inverse_params(self):
        if self._objs is None:
            names = self.submodel_names
            chip = (_parameter_objects(self, ["chip2_to_chip1_inverse"])
                    if "chip2_to_chip1_inverse" in names else [])
            self._objs = (self["correction_inverse"], bool(chip))
            self._values = ParameterValues(
                _parameter_objects(self, ["to_meta_inverse"]) + chip
                + _parameter_objects(self, ["from_paper_x", "from_paper_y"]))
        inv, has_chip = self._objs
        v = self._values()
        key = (v, inv.a.tobytes(), inv.b.tobytes())
        cached = self._inverse_cache
        if cached is None or cached[0][0] is not v or cached[0][1:] != key[1:]:
            # v: to_meta^-1 (6 floats), chip2_to_chip1^-1 (6, chip 2 only), the two shifts
            q = np.concatenate([v[:6], v[6:12] if has_chip else _IDENTITY])
            shifts = v[12:] if has_chip else v[6:]
            (cx, cy), (nx, ny) = POLY_CENTRE, POLY_NORM
            # Forward layout for Newton: shifts (astropy -> paper), centres, norms,
            # polynomials.
            p = np.array([-shifts[0], -shifts[1], -cx, -cy, 1.0 / nx, 1.0 / ny,
                          *_astropy_order(inv.a), *_astropy_order(inv.b), *_IDENTITY,
                          *_IDENTITY])
            cached = (key, q, p)
            self._inverse_cache = cached
        return cached[1], cached[2].copy(), inv

    def _fused_inverse(self, X, Y, fill):
        q, p, inv = self._inverse_params()
        g, tx, ty, has_table = self._kernel_args()
        reach = 0.0
        if has_table:
            reach = 1.5 * max(np.abs(tx).max(), np.abs(ty).max()) + 1e-9
        out_x, out_y = np.empty_like(X), np.empty_like(Y)
        kernel = (kernels.distortion_inverse if X.size >= PARALLEL_MIN
                  else kernels.distortion_inverse_serial)
        bad = kernel(q, p, g, tx, ty, has_table, reach, X, Y, out_x, out_y, fill,
                     inv.tolerance, inv.max_iterations, ZONE_SLACK, EDGE_SLACK)
        return out_x, out_y, bad

    # -- evaluation -------------------------------------------------------------------
    def _bounds_error(self) -> bool:
        if self.kind == "distortion":
            return self["lithographic_table"].bounds_error
        return self["correction_inverse"].bounds_error

    def __call__(self, *args, **kwargs):
        if len(args) == 2 and any(map(is_dask, args)) and not set(kwargs) - _CALL_KWARGS:
            return lazy_pair(lambda a, b: self(a, b, **kwargs), *args)
        if len(args) != 2 or set(kwargs) - _CALL_KWARGS or not _plain(args):
            return super().__call__(*args, **kwargs)
        with_bbox = kwargs.get("with_bounding_box", False)
        fill = float(kwargs.get("fill_value", np.nan))
        a, b, shape = flat_pair(args[0], args[1])
        strict = self._bounds_error() and not with_bbox
        kernel_fill = np.nan if strict else fill
        if self.kind == "distortion":
            out_x, out_y, bad = self._fused_forward(a, b, kernel_fill)
        else:
            out_x, out_y, bad = self._fused_inverse(a, b, kernel_fill)
        if bad and strict:
            raise ValueError(self._bad_message(a, b, np.isnan(out_x) | np.isnan(out_y)))
        if shape == ():
            return float(out_x[0]), float(out_y[0])
        return out_x.reshape(shape), out_y.reshape(shape)

    def _bad_message(self, a, b, bad) -> str:
        i = int(np.argmax(bad))
        n = int(bad.sum())
        if self.kind == "distortion":
            (x0, x1), (y0, y1) = self._table().grid.domain
            shift = _values(self._objs[0][:2])
            return (
                f"{n} point(s) outside the chip or non-finite, first (x, y) ="
                f" ({float(a[i])!r}, {float(b[i])!r}) (astropy pixels); valid:"
                f" {x0 - shift[0]} <= x <= {x1 - shift[0]}, {y0 - shift[1]} <= y <="
                f" {y1 - shift[1]}, finite. Pass bounds_error=False (or"
                " with_bounding_box=True) to get NaN there instead."
            )
        return (
            f"{n} point(s) have no preimage on the chip (non-finite, off the detector or not"
            f" converged), first (X, Y) = ({float(a[i])!r}, {float(b[i])!r}) (meta frame,"
            " paper convention). Pass bounds_error=False (or with_bounding_box=True) to get"
            " NaN there instead."
        )

    def evaluate(self, *args, **kwargs):
        if len(args) == 2 and not kwargs and _plain(args):
            return self(*args)
        return super().evaluate(*args, **kwargs)

    def __reduce__(self):
        return (_rebuild, (self.kind, self.op, self.left, self.right, self.name,
                           self._user_inverse, self._user_bounding_box))


def _rebuild(kind, op, left, right, name, inverse, bbox):
    model = FusedChain(kind, op, left, right, name=name)
    if inverse is not None:
        model.inverse = inverse
    if bbox is not None:
        model._user_bounding_box = bbox
    return model


def flat_pair(a, b) -> tuple[np.ndarray, np.ndarray, tuple[int, ...]]:
    """Broadcast two inputs and return them as 1-D contiguous float64 arrays and the shape.

    Avoids handing numba the read-only-warning views of ``np.broadcast_arrays`` (their
    flags send numba's dispatcher down a slow path, ~1 ms a call).
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.shape != b.shape:
        shape = np.broadcast_shapes(a.shape, b.shape)
        a, b = np.broadcast_to(a, shape), np.broadcast_to(b, shape)
        a, b = np.array(a, order="C"), np.array(b, order="C")
    shape = a.shape
    return np.ascontiguousarray(a).reshape(-1), np.ascontiguousarray(b).reshape(-1), shape


def is_dask(a) -> bool:
    """True for dask collections (checked by module, so dask need not be installed)."""
    return type(a).__module__.split(".")[0] == "dask"


def lazy_pair(func, a, b):
    """Apply ``func(a_block, b_block) -> (u, v)`` chunk by chunk to dask arrays, lazily."""
    import dask.array as da

    a, b = da.broadcast_arrays(da.asarray(a, dtype=float), da.asarray(b, dtype=float))
    b = b.rechunk(a.chunks)

    def block(ab, bb):
        return np.stack(func(ab, bb))

    meta = np.empty((0,) * (a.ndim + 1))  # no trial call on empty blocks to infer it
    out = da.map_blocks(block, a, b, dtype=float, new_axis=0, chunks=((2,), *a.chunks),
                        meta=meta)
    return out[0], out[1]


def _plain(args) -> bool:
    for a in args:
        if hasattr(a, "unit") or (isinstance(a, np.ndarray) and a.dtype.kind not in "fiu"):
            return False
    return True


def fuse(kind: str, chain: CompoundModel) -> FusedChain:
    """Return ``chain`` as a :class:`FusedChain` of ``kind`` (same sub-models, name, inputs,
    outputs, inverse and bounding box)."""
    fused = FusedChain(kind, chain.op, chain.left, chain.right, name=chain.name)
    fused.inputs, fused.outputs = chain.inputs, chain.outputs
    if chain._user_inverse is not None:
        fused.inverse = chain._user_inverse
    if chain._user_bounding_box is not None:
        fused.bounding_box = chain.bounding_box
    return fused


def unfuse(chain: FusedChain) -> CompoundModel:
    """Return the plain :class:`~astropy.modeling.CompoundModel` of a fused chain."""
    plain = CompoundModel(chain.op, chain.left, chain.right, name=chain.name)
    plain.inputs, plain.outputs = chain.inputs, chain.outputs
    if chain._user_inverse is not None:
        plain.inverse = chain._user_inverse
    if chain._user_bounding_box is not None:
        plain.bounding_box = chain.bounding_box
    return plain
