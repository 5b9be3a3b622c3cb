"""``FusedChain``: a compound model that evaluates with one compiled kernel.

A :class:`FusedChain` *is* the composable :class:`~astropy.modeling.CompoundModel` (same
tree, same sub-models, same parameters, indexable, composable, what ASDF stores); only its
evaluation differs: when called on plain numbers it reads the current parameters off its
sub-models (found by structure, :mod:`wfc3gwcs.fast.layout`) and runs a kernel of
:mod:`wfc3gwcs.fast.kernels` instead of one numpy pass per sub-model. Anything unusual
(Quantity inputs, model sets, ``inputs_map``...) falls back to the generic compound
evaluation.

A forward chain's ``inverse`` is derived from its *current* parameters, as astropy derives
``Shift(1).inverse``: each access after an edit gives the inverse of the edited chain, and
a fused inverse obtained from a forward chain keeps reading that chain's parameters.
"""

from __future__ import annotations

from operator import is_
from typing import Any

import numpy as np
from astropy.modeling import CompoundModel

from . import dispatch, kernels
from .layout import CHAIN, N_PARAMS, SLOTS, forward_layout, forward_vector, inverse_layout, rebuild
from .modes import NO_BOX, NO_S, NO_T
from .pieces import (
    EDGE_SLACK,
    ZONE_SLACK,
    flat_pair,
    flat_points,
    inverse_vector,
    shaped_pair,
    table_arrays,
)

__all__ = ["KINDS", "FusedChain", "flat_pair", "fuse", "is_dask", "lazy_pair",
           "unfuse"]

#: Chains with a kernel: the distortion chain and its inverse.
KINDS: tuple[str, ...] = ("distortion", "distortion_inverse")

_CALL_KWARGS = {"with_bounding_box", "fill_value"}

#: The values of an affine stage doing nothing (the chip map of chip 1).
_IDENTITY = np.asarray(next(s for s in CHAIN if s.name == "chip_affine").absent)


def _width(slot: str) -> int:
    return SLOTS[slot].stop - SLOTS[slot].start


def _inverse_chain_vectors(layout, own: np.ndarray,
                           poly: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(p, affines)`` of an inverse chain: the forward vector of the chain it inverts
    with its affine stages doing nothing, and those maps, already inverted, the meta
    frame's first (``q[:12]`` of :func:`~wfc3gwcs.fast.pieces.inverse_vector`). ``own``
    holds the values of the chain's affine maps then of its ``from_paper`` shifts,
    ``poly`` those of its polynomial's leaves (:class:`~wfc3gwcs.fast.layout.InverseLayout`,
    :data:`~wfc3gwcs.fast.layout.SLOTS`)."""
    n_meta = _width("meta_affine")
    n_chip = _width("chip_affine") if layout.chip_affine is not None else 0
    chip = own[n_meta:n_meta + n_chip] if n_chip else _IDENTITY
    shifts = own[n_meta + n_chip:n_meta + n_chip + _width("to_paper")]
    runs = {"to_paper": -shifts, "polynomial": poly}  # the affine stages: identity
    p = np.concatenate([runs.get(s.name, _IDENTITY) for s in CHAIN if s.slots])
    return p, np.concatenate([own[:n_meta], chip])


def _parameter_objects(leaves) -> list:
    """The ``Parameter`` objects of ``leaves``, in order."""
    objs = []
    for leaf in leaves:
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


def _slot(p) -> str:
    """The attribute a ``Parameter`` stores its value in; astropy replaces the array there
    on every assignment (``_internal_value`` when the parameter has a setter)."""
    return "_value" if p._setter is None else "_internal_value"


class ParameterValues:
    """The current values of some ``Parameter`` objects as a float64 vector, cached.

    Reading ~40 parameters through ``Parameter.value`` costs ~25 us, too much for a one-point
    call. Assigning a parameter replaces the array it is stored in, and an in-place edit of
    an array-valued one changes its bytes: both are checked (~1-2 us for 50 parameters)
    before the cached vector is reused (the same object is returned while nothing changed,
    so callers may key caches of derived values on its identity).
    """

    def __init__(self, objs):
        self._objs = list(objs)
        # attribute names, not the objects' __dict__s: a deep copy of the owner copies the
        # parameters and this list together, and must watch the copies
        self._keys = [_slot(p) for p in self._objs]
        self._refs: list | None = None
        self._arrays: list[int] = []
        self._bytes: list[bytes] = []
        self._vector: np.ndarray | None = None

    def __call__(self) -> np.ndarray:
        refs = list(map(getattr, self._objs, self._keys))
        if (self._refs is not None and all(map(is_, refs, self._refs))
                and [refs[i].tobytes() for i in self._arrays] == self._bytes):
            return self._vector
        self._vector = np.array(_values(self._objs), dtype=float)
        self._vector.flags.writeable = False
        self._refs = refs  # held, so no replaced array can reuse an address in between
        self._arrays = [i for i, r in enumerate(refs) if np.ndim(r)]
        self._bytes = [refs[i].tobytes() for i in self._arrays]
        return self._vector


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
        layout = forward_layout(self) if kind == "distortion" else inverse_layout(self)
        if layout is None:
            raise ValueError(f"not a {kind} chain of wfc3gwcs.fast.layout: {self!r}")
        #: ForwardLayout (kind "distortion") or InverseLayout ("distortion_inverse").
        self.layout: Any = layout
        self._forward = None  # for an inverse derived from a forward chain
        self._values = None
        self._q_cache = None
        self._inverse_cache = None

    # -- public accessors (what FastWCS reads) ----------------------------------------
    @property
    def table(self):
        """The chain's :class:`~wfc3gwcs.models.LithographicTable` (shared, read-only)."""
        if self.kind == "distortion":
            return self.layout.table
        return self.layout.table_inverse.table

    def table_arrays(self) -> tuple:
        """``(g, tx, ty, use_table, reach, curvature)``: the table as the kernels take it
        (:func:`~wfc3gwcs.fast.pieces.table_arrays`, computed once per table)."""
        return table_arrays(self.table)

    def forward_params(self) -> np.ndarray:
        """The forward kernel vector ``p``, read live (a read-only array, the same object
        while no parameter changed). For an inverse chain: that of the chain it inverts."""
        if self.kind == "distortion_inverse":
            return self._inverse_vectors()[1]
        if self._values is None:
            self._values = ParameterValues(_parameter_objects(self.layout.leaves))
        v = self._values()
        if v.size != N_PARAMS:  # a stage left out (chip 1: no chip2_to_chip1)
            key = self._q_cache
            if key is None or key[0] is not v:
                full = forward_vector(self.layout, v)
                full.flags.writeable = False
                self._q_cache = key = (v, full)
            return key[1]
        return v

    def jacobian(self, x, y):
        """``((dX/dx, dX/dy, dY/dx, dY/dy), n_bad)`` of a forward chain at ``(x, y)`` (its
        input convention), by the forward kernel; NaN (and counted) off the chip."""
        from .pieces import chain_jacobian

        if self.kind != "distortion":
            raise TypeError("jacobian is defined for a forward distortion chain")
        table = self.table
        return chain_jacobian(self.forward_params(), table.grid, table.table_x,
                              table.table_y, not table.is_zero, x, y)

    def inverse_params(self) -> tuple[np.ndarray, np.ndarray, float, int]:
        """``(q, p, tolerance, max_iterations)`` of the inverse kernel, read live."""
        q, p = self._inverse_vectors()
        inv = self._solver()
        return q, p, inv.tolerance, inv.max_iterations

    def _solver(self):
        if self.kind == "distortion_inverse":
            return self.layout.table_inverse
        return self.layout.table_step.inverse

    def _inverse_vectors(self) -> tuple[np.ndarray, np.ndarray]:
        if self.kind == "distortion" or self._forward is not None:
            forward = self if self.kind == "distortion" else self._forward
            assert forward is not None
            p = forward.forward_params()
            cached = forward._inverse_cache
            if cached is None or cached[0] is not p:
                cached = (p, inverse_vector(p))
                forward._inverse_cache = cached
            return cached[1], p
        if self._values is None:
            lay = self.layout
            leaves = [lay.meta_affine] + ([lay.chip_affine] if lay.chip_affine else [])
            leaves += list(lay.from_paper)
            self._values = (ParameterValues(_parameter_objects(leaves)),
                            ParameterValues(_parameter_objects(
                                lay.polynomial_inverse.parts.leaves)))
        own, poly = self._values[0](), self._values[1]()
        cached = self._q_cache
        if cached is None or cached[0] is not own or cached[1] is not poly:
            p, affines = _inverse_chain_vectors(self.layout, own, poly)
            q = inverse_vector(p, affines)
            cached = (own, poly, q, p)
            self._q_cache = cached
        return cached[2], cached[3]

    # -- the derived inverse -----------------------------------------------------------
    @property
    def inverse(self):
        if self.kind == "distortion_inverse":
            return CompoundModel(self.op, self.left, self.right).inverse
        p = self.forward_params()
        cached = getattr(self, "_derived", None)
        if cached is not None and cached[0] is p:
            return cached[1]
        parts = [step.inverse for step in reversed(self.layout.steps)]
        plain = parts[0]
        for part in parts[1:]:
            plain = plain | part
        plain.name = f"{self.name}_inverse" if self.name else None
        plain.inputs = self.outputs
        plain.outputs = self.inputs
        fused = fuse("distortion_inverse", plain)
        fused._forward = self
        self._derived = (p, fused)
        return fused

    # -- evaluation -------------------------------------------------------------------
    def _bounds_error(self) -> bool:
        if self.kind == "distortion":
            return self.layout.table.bounds_error
        return self.layout.table_inverse.bounds_error

    def _run_forward(self, x, y, fill):
        g, tx, ty, use_table = self.table_arrays()[:4]
        out_x, out_y = np.empty_like(x), np.empty_like(y)
        bad = dispatch.run(kernels.forward,
                           (self.forward_params(), g, tx, ty, use_table, NO_T, NO_S, NO_BOX,
                           0), (x, y), (out_x, out_y), (fill,))
        return out_x, out_y, bad

    def _run_inverse(self, X, Y, fill):
        q, p, tol, max_iter = self.inverse_params()
        g, tx, ty, use_table, reach, curv = self.table_arrays()
        out_x, out_y = np.empty_like(X), np.empty_like(Y)
        bad = dispatch.run(kernels.inverse,
                           (q, p, g, tx, ty, use_table, reach, curv, NO_T, NO_S, NO_BOX,
                           0),
                           (X, Y), (out_x, out_y),
                           (fill, tol, max_iter, ZONE_SLACK, EDGE_SLACK))
        return out_x, out_y, bad

    def __call__(self, *args, **kwargs):
        if len(args) != 2 or (kwargs and not _CALL_KWARGS.issuperset(kwargs)):
            return super().__call__(*args, **kwargs)
        a, b = args
        if type(a) is float and type(b) is float:  # the one-point fast lane
            a, b, shape, masked = np.array((a,)), np.array((b,)), (), None
        else:
            if is_dask(a) or is_dask(b):
                return lazy_pair(lambda a, b: self(a, b, **kwargs), *args)
            if not _plain(args):
                return super().__call__(*args, **kwargs)
            # masked in -> masked out, never evaluated (masked points NaN)
            a, b, shape, masked = flat_points(a, b)
        with_bbox = kwargs.get("with_bounding_box", False)
        fill = float(kwargs.get("fill_value", np.nan))
        strict = not with_bbox and self._bounds_error()
        kernel_fill = np.nan if strict else fill
        if self.kind == "distortion":
            out_x, out_y, bad = self._run_forward(a, b, kernel_fill)
        else:
            out_x, out_y, bad = self._run_inverse(a, b, kernel_fill)
        if bad and strict:
            bad_real = np.isnan(out_x) | np.isnan(out_y)
            if masked is not None:
                bad_real &= ~masked
            if bad_real.any():
                raise ValueError(self._bad_message(a, b, bad_real))
        return shaped_pair(out_x, out_y, shape, masked)

    def _bad_message(self, a, b, bad) -> str:
        i = int(np.argmax(bad))
        n = int(bad.sum())
        if self.kind == "distortion":
            (x0, x1), (y0, y1) = self.table.grid.domain
            sx, sy = (float(s.offset.value) for s in self.layout.to_paper)
            return (
                f"{n} point(s) outside the chip or non-finite, first (x, y) ="
                f" ({float(a[i])!r}, {float(b[i])!r}) (astropy pixels); valid:"
                f" {x0 - sx} <= x <= {x1 - sx}, {y0 - sy} <= y <= {y1 - sy}, finite."
                " Pass bounds_error=False (or with_bounding_box=True) to get NaN there"
                " instead."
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
                           self._user_inverse, self._user_bounding_box, self.inputs,
                           self.outputs))


def _rebuild(kind, op, left, right, name, inverse, bbox, inputs=None, outputs=None):
    model = FusedChain(kind, op, left, right, name=name)
    if inputs is not None:
        model.inputs, model.outputs = inputs, outputs
    if inverse is not None:
        model.inverse = inverse
    if bbox is not None:
        model._user_bounding_box = bbox
    return model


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
    outputs, inverse and bounding box); ``ValueError`` if it is not such a chain."""
    return rebuild(chain, chain.left, chain.right, FusedChain, kind)


def unfuse(chain: FusedChain) -> CompoundModel:
    """Return the plain :class:`~astropy.modeling.CompoundModel` of a fused chain."""
    return rebuild(chain, chain.left, chain.right)
