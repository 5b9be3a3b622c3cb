"""``pixel_map``: where each pixel of an image lands on another, in drizzle's layout.

``pixmap[j, i] = (x, y)``: the target pixel (astropy convention, centre of the first
pixel at 0) of source pixel ``(i, j)`` (the same convention), what
``drizzle.utils.calc_pixmap`` returns and ``Drizzle.add_image(..., pixmap=)`` takes. With
a chip WCS of this package as the source, the map is one compiled pass per point, with no
sky positions in between, for three kinds of target:

* a TAN plane -- an ``astropy.wcs.WCS`` with a celestial TAN projection and no
  distortion, or a :class:`~wfc3gwcs.resample.grid.GridWCS`: the distortion kernel to the
  meta frame, then one projective map (:mod:`wfc3gwcs.resample.homography`);
* another chip WCS of this package (chip to chip, exposure to exposure): the same to the
  target's meta frame, then the target's exact inverse.

Any other pair goes through the sky (``pixel_to_world_values``, then
``world_to_pixel_values``, as ``calc_pixmap`` does), in blocks of rows: the same result,
slower. As in ``calc_pixmap`` (its default ``disable_bbox="to"``), the source's bounding
box applies (outside it NaN) and the target's does not; a chip target's pixels are NaN
where the point has no preimage on its image.
"""

from __future__ import annotations

import copy
import itertools
import math
import uuid
from typing import Any

import numpy as np

from ..fast import dispatch, kernels, threads
from ..fast.pieces import EDGE_SLACK, ZONE_SLACK
from ..wcs.fastwcs import FastWCS
from .homography import homography, plane_of_astropy, plane_of_vectors
from .targets import check_celestial, is_astropy_wcs, source_shape, tan_wcsprm_or_none

__all__ = ["pixel_map"]

#: Points a block of rows holds at most (each thread's buffers: 2-4 x 2 MiB).
BLOCK_POINTS = 1 << 18

#: Maps of fewer points run as one block in the calling thread (interpreted on a first
#: small call, as every kernel call: :mod:`wfc3gwcs.fast.warmup`).
SMALL = 1 << 16


def pixel_map(source: Any, target: Any, shape: tuple[int, int] | None = None, *,
              out: np.ndarray | None = None, chunks: Any = None):
    """Return the pixel map from ``source``'s pixels to ``target``'s.

    Parameters
    ----------
    source : gwcs.WCS or astropy.wcs.WCS
        The image's WCS: a chip of :func:`~wfc3gwcs.wcs_from_exposure` (``exp.wcs["SCI,1"]``),
        :func:`~wfc3gwcs.build_wcs` or :func:`~wfc3gwcs.load` (fused paths), or any APE 14
        WCS (through the sky).
    target : astropy.wcs.WCS or gwcs.WCS
        A WCS with two pixel axes and two world axes (right ascension, declination; ICRS):
        an astropy TAN WCS without distortion, :func:`~wfc3gwcs.resample.output_grid`, a
        chip WCS of this package (fused), or any other (through the sky).
    shape : (int, int), optional
        ``(ny, nx)`` of the source image; default its ``array_shape``, else its bounding
        box (as ``calc_pixmap``).
    out : numpy.ndarray, optional
        A float64 array of shape ``(ny, nx, 2)`` to write the map into (a full-chip map is
        134 MB: no second copy is made).
    chunks : optional
        Return a lazy ``dask.array`` of the map instead, in blocks of these ``chunks`` of
        ``(ny, nx)`` (dask's forms: ``1024``, ``(512, 2048)``, ``"auto"``...), each computed
        by the same path when the block is; not with ``out``.

    Returns
    -------
    numpy.ndarray or dask.array.Array
        ``(ny, nx, 2)`` float64: ``[j, i] = (x, y)``, target pixels of source pixel
        ``(i, j)``, both astropy convention (0-based); NaN where the source pixel is
        outside the source's bounding box or has no target pixel.
    """
    chips = getattr(source, "wcs", None)
    if isinstance(chips, dict):  # an ExposureWCS: one map per chip
        raise ValueError(f"pixel_map maps one image: pass one chip of the exposure, one of "
                         f"{[f'exposure.wcs[{k!r}]' for k in chips]}")
    check_celestial(target, "target")
    ny, nx = source_shape(source, shape)
    if chunks is not None:
        if out is not None:
            raise ValueError("pixel_map: give out= or chunks=, not both")
        return _lazy(source, target, ny, nx, chunks)
    out = _checked_out(out, ny, nx)
    mapper(source, target).fill(out, 0, ny, 0, nx)
    return out


def _checked_out(out: np.ndarray | None, ny: int, nx: int) -> np.ndarray:
    want = (ny, nx, 2)
    if out is None:
        return np.empty(want)
    if not isinstance(out, np.ndarray) or type(out) is not np.ndarray:
        raise TypeError(f"out= must be a numpy.ndarray of shape {want}, float64; got "
                        f"{type(out).__name__}")
    if out.shape != want or out.dtype != np.float64:
        raise ValueError(f"out= must have shape {want} and dtype float64; got shape "
                         f"{out.shape}, dtype {out.dtype}")
    if not out.flags.writeable:
        raise ValueError("out= is read-only")
    return out


def _lazy(source, target, ny, nx, chunks):
    import dask.array as da

    normal = da.core.normalize_chunks(chunks if isinstance(chunks, tuple) and len(chunks) == 3
                                      else (chunks, chunks, 2) if not isinstance(chunks, tuple)
                                      else (*chunks, 2), (ny, nx, 2), dtype=np.float64)
    if normal[2] != (2,):
        raise ValueError(f"chunks must split (ny, nx) only; got {chunks!r}")

    def block(block_info=None):
        (j0, j1), (i0, i1), _ = block_info[None]["array-location"]
        arr = np.empty((j1 - j0, i1 - i0, 2))
        mapper(source, target).fill(arr, j0, j1, i0, i1)
        return arr

    # a name of its own: each lazy map reads the WCSs when computed, so no two share keys
    return da.map_blocks(block, dtype=np.float64, chunks=normal, meta=np.empty((0, 0, 0)),
                         name=f"wfc3gwcs-pixel-map-{uuid.uuid4().hex}")


def mapper(source: Any, target: Any) -> _Mapper:
    """The fastest path from ``source`` to ``target`` (parameters read now)."""
    plan = source._fast_plan() if isinstance(source, FastWCS) else None
    if plan is not None:
        wcsprm = tan_wcsprm_or_none(target)
        if wcsprm is not None:
            return _ToPlane(source, plan, plane_of_astropy(wcsprm))
        from .grid import GridWCS

        gplan = target._plan_for((0.0, 0.0), {}) if isinstance(target, GridWCS) else None
        if gplan is not None:
            return _ToPlane(source, plan, gplan.plane())
        tplan = target._fast_plan() if isinstance(target, FastWCS) else None
        if tplan is not None:
            return _ToChip(source, plan, target, tplan)
    return _TwoStep(source, target)


class _Mapper:
    def fill(self, out: np.ndarray, j0: int, j1: int, i0: int, i1: int) -> None:
        """``out[:j1 - j0, :i1 - i0]`` = the map of source rows ``j0:j1``, columns
        ``i0:i1``."""
        raise NotImplementedError


class _Rows:
    """A block's pixel coordinates and output buffers (one per thread)."""

    def __init__(self, i0: int, i1: int, rows: int, outputs: bool = True):
        self.width = i1 - i0
        self.x = np.tile(np.arange(i0, i1, dtype=float), rows)
        self.y = np.empty(self.x.size)
        n = self.x.size if outputs else 0
        self.a = np.empty(n)
        self.b = np.empty(n)

    def at(self, r0: int, r1: int) -> int:
        k = (r1 - r0) * self.width
        self.y[:k].reshape(r1 - r0, self.width)[:] = np.arange(r0, r1, dtype=float)[:, None]
        return k


def _rows_per_block(width: int) -> int:
    return max(1, BLOCK_POINTS // max(width, 1))


def _ready(kernel, n: int):
    """The compiled ``kernel`` for a call of ``n`` points (loaded or compiled now)."""
    if kernel._can_compile:
        from ..fast.warmup import first_call

        first_call(kernel, max(n, 10 ** 9))  # a large call: never interpreted
    return kernels.compiled(kernel)


class _ToPlane(_Mapper):
    """Chip -> TAN plane: the forward kernel's FORWARD_PLANE mode, bands of rows on the
    kernels' thread pool."""

    def __init__(self, source: FastWCS, plan, target_plane):
        p, t, s = plan.forward()
        self.g, self.tx, self.ty, self.use_table = plan.dist.table_arrays()[:4]
        self.p, self.s = p, s
        self.h = homography(plane_of_vectors(t, s), target_plane)
        self.box, use_box = source._box(True)
        self.mode = kernels.FORWARD_PLANE | (kernels.USE_BOX if use_box else 0)

    def _head(self) -> tuple:
        return (self.p, self.g, self.tx, self.ty, self.use_table, self.h, self.s, self.box,
                self.mode)

    def fill(self, out, j0, j1, i0, i1):
        n = (j1 - j0) * (i1 - i0)
        if n < SMALL:
            rows = _Rows(i0, i1, j1 - j0)
            k = rows.at(j0, j1)
            dispatch.run(kernels.forward, self._head(), (rows.x[:k], rows.y[:k]),
                         (rows.a[:k], rows.b[:k]), (math.nan,))
            _put(out, 0, j1 - j0, i1 - i0, rows, k)
            return
        kernel = _ready(kernels.forward, n)
        head = (*self._head()[:-1], self.mode | kernels.FORWARD_PAIRS)
        whole = out.flags.c_contiguous and i1 - i0 == out.shape[1]

        def band(b0: int, b1: int) -> None:
            per = _rows_per_block(i1 - i0)
            rows = _Rows(i0, i1, min(per, b1 - b0), outputs=False)
            pairs = np.empty(0 if whole else 2 * rows.x.size)
            for r0 in range(b0, b1, per):
                r1 = min(r0 + per, b1)
                k = rows.at(r0, r1)
                # whole rows of a C-ordered ``out``: the kernel writes the (x, y) pairs
                # into it (a view: ``reshape`` of those rows never copies); else into a
                # buffer, copied
                dest = out[r0 - j0:r1 - j0].reshape(-1) if whole else pairs[:2 * k]
                kernel(*head, rows.x[:k], rows.y[:k], dest, rows.b[:0], math.nan)
                if not whole:
                    out[r0 - j0:r1 - j0, :i1 - i0] = dest.reshape(r1 - r0, i1 - i0, 2)

        _bands(band, j0, j1)


class _ToChip(_Mapper):
    """Chip -> chip: the forward kernel to the target's meta frame (FORWARD_PLANE), then
    the target's inverse kernel from its meta frame; blocks of rows, each kernel call
    split over the thread pool."""

    def __init__(self, source: FastWCS, plan, target: FastWCS, tplan):
        p, t, s = plan.forward()
        self.fwd = (p, *plan.dist.table_arrays()[:4])
        _, t_t, s_t = tplan.forward()
        self.h = homography(plane_of_vectors(t, s), plane_of_vectors(t_t, s_t))
        self.s = s
        self.box, use_box = source._box(True)
        self.mode = kernels.FORWARD_PLANE | (kernels.USE_BOX if use_box else 0)
        q, pt, tol, max_iter, tinv, st = tplan.inverse()
        gt, txt, tyt, use_t, reach, curv = tplan.dist.table_arrays()
        # as calc_pixmap: the target's bounding box off; its image mask (no preimage on
        # the image: NaN) stays, as in its own inverse
        box, use = kernels.NO_BOX, False
        if tplan.mask is not None:
            box, use = tplan.masked(kernels.NO_BOX), True
        self.inv_head = (q, pt, gt, txt, tyt, use_t, reach, curv, tinv, st, box,
                         kernels.USE_BOX if use else 0)
        self.inv_tail = (math.nan, tol, max_iter, ZONE_SLACK, EDGE_SLACK)

    def fill(self, out, j0, j1, i0, i1):
        per = _rows_per_block(i1 - i0)
        rows = _Rows(i0, i1, min(per, j1 - j0))
        mx, my = np.empty(rows.x.size), np.empty(rows.x.size)
        p, g, tx, ty, use_table = self.fwd
        for r0 in range(j0, j1, per):
            r1 = min(r0 + per, j1)
            k = rows.at(r0, r1)
            dispatch.run(kernels.forward, (p, g, tx, ty, use_table, self.h, self.s, self.box,
                                           self.mode),
                         (rows.x[:k], rows.y[:k]), (mx[:k], my[:k]), (math.nan,))
            dispatch.run(kernels.inverse, self.inv_head, (mx[:k], my[:k]),
                         (rows.a[:k], rows.b[:k]), self.inv_tail)
            _put(out, r0 - j0, r1 - j0, i1 - i0, rows, k)


class _TwoStep(_Mapper):
    """Any pair: ``source.pixel_to_world_values`` then ``target.world_to_pixel_values``,
    world axes matched by their physical types, in blocks of rows; without the target's
    bounding box (``calc_pixmap``'s ``disable_bbox="to"``), on a copy of the target (the
    caller's object is never changed, so threads mapping at once do not race)."""

    def __init__(self, source, target):
        check_celestial(source, "source")
        src = list(source.world_axis_physical_types)
        self.order = [src.index(t) for t in target.world_axis_physical_types]
        if not is_astropy_wcs(target) and getattr(target, "bounding_box", None) is not None:
            target = copy.deepcopy(target)
            target.bounding_box = None
        self.source, self.target = source, target

    def fill(self, out, j0, j1, i0, i1):
        per = _rows_per_block(i1 - i0)
        rows = _Rows(i0, i1, min(per, j1 - j0))
        for r0 in range(j0, j1, per):
            r1 = min(r0 + per, j1)
            k = rows.at(r0, r1)
            world = self.source.pixel_to_world_values(rows.x[:k], rows.y[:k])
            world = [np.asarray(world[i], dtype=float) for i in self.order]
            rows.a[:k], rows.b[:k] = self.target.world_to_pixel_values(*world)
            _put(out, r0 - j0, r1 - j0, i1 - i0, rows, k)


def _put(out: np.ndarray, a: int, b: int, width: int, rows: _Rows, k: int) -> None:
    out[a:b, :width, 0] = rows.a[:k].reshape(b - a, width)
    out[a:b, :width, 1] = rows.b[:k].reshape(b - a, width)


def _bands(band, j0: int, j1: int) -> None:
    """``band(b0, b1)`` over ``j0:j1`` split into one band per worker thread."""
    parts = max(1, min(threads._WORKERS, j1 - j0))
    bounds = np.linspace(j0, j1, parts + 1).astype(int)
    if parts == 1:
        band(j0, j1)
        return
    futures = [threads._pool().submit(band, int(a), int(b))
               for a, b in itertools.pairwise(bounds)]
    for f in futures:
        f.result()
