"""``FastWCS``: the pipeline's gwcs WCS, evaluated by one fused kernel per direction.

A :class:`FastWCS` is a :class:`gwcs.WCS` with the same frames and step transforms as any
other (inspectable, editable, what ASDF stores). Calling it (``wcs(x, y)``,
``pixel_to_world``, ``pixel_to_world_values``) or inverting it (``invert``,
``world_to_pixel``...) on plain numbers runs the whole chain ``detector -> world`` (or
back) in one compiled pass that reads the current parameters off the step transforms.
Dask arrays give lazy dask arrays (chunk by chunk; ``pixel_to_world_values`` and
``world_to_pixel_values`` too). Anything else (Quantity inputs, extra keywords, a pipeline
whose steps are not the ones :func:`~wfc3gwcs.wcs.build_wcs` makes) falls back to gwcs's
own evaluation.
"""

from __future__ import annotations

from operator import is_

import numpy as np
from astropy.modeling import CompoundModel
from astropy.modeling.models import (
    AffineTransformation2D,
    Mapping,
    Pix2Sky_TAN,
    Scale,
    Shift,
    Tabular2D,
)
from astropy.modeling.rotations import RotateNative2Celestial
from gwcs import WCS

from ..fast import dispatch, kernels
from ..fast.fused import (
    FusedChain,
    ParameterValues,
    _parameter_objects,
    is_dask,
    lazy_pair,
)
from ..fast.layout import SLOTS, stages
from ..fast.modes import FORWARD_SKY, INVERSE_SKY, NO_BOX, USE_BOX
from ..fast.pieces import EDGE_SLACK, ZONE_SLACK, flat_points, shaped_pair
from .frames import FRAME_NAMES

__all__ = ["FastLaneWCS", "FastWCS"]


def _plain(args) -> bool:
    for a in args:
        if hasattr(a, "unit") or hasattr(a, "frame"):
            return False
        if isinstance(a, np.ndarray) and a.dtype.kind not in "fiu":
            return False
    return True


def _pair_of(model, cls):
    if (isinstance(model, CompoundModel) and model.op == "&" and isinstance(model.left, cls)
            and isinstance(model.right, cls)):
        return [model.left, model.right]
    raise KeyError(f"expected {cls.__name__} & {cls.__name__}")


def _mask_box(model) -> np.ndarray:
    """The box ``(x_lo, x_hi, y_lo, y_hi)`` (image pixels, astropy convention, edges
    included) of an :func:`~wfc3gwcs.wcs.transforms.image_mask`, recognised by structure:
    ``Mapping((0, 1, 0, 1)) | (Mapping((0,)) + T) & (Mapping((1,)) + T)`` with ``T`` a
    zero ``Tabular2D`` on a 2 x 2 grid, NaN outside; ``KeyError`` for anything else."""
    if not (isinstance(model, CompoundModel) and model.op == "|"
            and isinstance(model.left, Mapping) and model.left.mapping == (0, 1, 0, 1)
            and isinstance(model.right, CompoundModel) and model.right.op == "&"):
        raise KeyError("not an image mask")
    box = np.array([-np.inf, np.inf, -np.inf, np.inf])
    for axis, part in enumerate((model.right.left, model.right.right)):
        if not (isinstance(part, CompoundModel) and part.op == "+"
                and isinstance(part.left, Mapping) and part.left.mapping == (axis,)
                and isinstance(part.right, Tabular2D)):
            raise KeyError("not an image mask")
        tab = part.right
        px, py = (np.asarray(a, dtype=float) for a in tab.points)
        if (px.shape != (2,) or py.shape != (2,) or tab.bounds_error
                or not np.isnan(tab.fill_value)
                or not np.array_equal(np.asarray(tab.lookup_table), np.zeros((2, 2)))):
            raise KeyError("not an image mask")
        box = np.array([max(box[0], px[0]), min(box[1], px[1]),
                        max(box[2], py[0]), min(box[3], py[1])])
    return box


def _inverse_mask(t1) -> np.ndarray | None:
    """The image-mask box ending the user inverse of ``detector -> meta``
    (``distortion inverse | Shift & Shift | image_mask``, what
    :func:`~wfc3gwcs.wcs.transforms.detector_to_meta` makes), None without a user inverse;
    ``KeyError`` for a user inverse of another shape (gwcs then evaluates it)."""
    inv = getattr(t1, "_user_inverse", None)
    if inv is None:
        return None
    if not (isinstance(inv, CompoundModel) and inv.op == "|"
            and isinstance(inv.left, CompoundModel) and inv.left.op == "|"
            and isinstance(inv.left.left, FusedChain)
            and inv.left.left.kind == "distortion_inverse"):
        raise KeyError("detector -> meta has an inverse of another shape")
    _pair_of(inv.left.right, Shift)
    return _mask_box(inv.right)


class _Plan:
    """Where the kernel parameters live in one WCS's step transforms (found by structure:
    the pipeline of :func:`~wfc3gwcs.build_wcs`, any names)."""

    def __init__(self, steps):
        t1, t2, t3 = steps
        if isinstance(t1, FusedChain):
            dist, self.ltv = t1, None
        elif (isinstance(t1, CompoundModel) and t1.op == "|"
              and isinstance(t1.right, FusedChain)):
            dist = t1.right
            self.ltv = ParameterValues(_parameter_objects(_pair_of(t1.left, Shift)))
        else:
            raise KeyError("detector -> meta is not a fused distortion chain")
        self.mask = None if self.ltv is None else _inverse_mask(t1)
        if dist.kind != "distortion":
            raise KeyError("detector -> meta is not a forward distortion chain")
        self.dist = dist
        meta = stages(t2)
        if len(meta) != 3 or not isinstance(meta[2], AffineTransformation2D):
            raise KeyError("meta -> tangent is not Shift & Shift | Scale & Scale | affine")
        self.meta = ParameterValues(_parameter_objects(
            _pair_of(meta[0], Shift) + _pair_of(meta[1], Scale) + [meta[2]]))
        sky = stages(t3)
        if (len(sky) != 3 or not isinstance(sky[1], Pix2Sky_TAN)
                or not isinstance(sky[2], RotateNative2Celestial)):
            raise KeyError("tangent -> world is not Scale & Scale | TAN | rotation")
        sky_objs = _parameter_objects([*_pair_of(sky[0], Scale), sky[2]])
        self.sky = ParameterValues(sky_objs)
        # every parameter above, watched at once: while none changed (the same vector
        # comes back), a call reuses the kernel vectors of the previous one
        self.watch = ParameterValues(
            _parameter_objects(dist.layout.leaves) + self.meta._objs + sky_objs
            + ([] if self.ltv is None else self.ltv._objs))
        self._sky_cache = None
        self._p_cache = None
        self._t_cache = None
        self._forward_cache = None
        self._inverse_cache = None
        self._mask_cache = None

    def masked(self, box: np.ndarray) -> np.ndarray:
        """``box`` intersected with the image mask (cached for the last ``box``)."""
        cached = self._mask_cache
        if cached is None or cached[0] is not box:
            cached = self._mask_cache = (box, _intersection(box, self.mask))
        return cached[1]

    def _ltv(self) -> tuple[float, float]:
        return (0.0, 0.0) if self.ltv is None else tuple(self.ltv())

    def _with_ltv(self, p):
        if self.ltv is None:
            return p
        ltv = self.ltv()
        cached = self._p_cache
        if cached is None or cached[0] is not p or cached[1] is not ltv:
            q = p.copy()
            o = SLOTS["to_paper"].start  # the image section's offset: to_paper's shifts
            q[o] += ltv[0]
            q[o + 1] += ltv[1]
            cached = (p, ltv, q)
            self._p_cache = cached
        return cached[2]

    def forward(self) -> tuple:
        """``(p, t, s)`` of the forward kernel, read live."""
        key = self.watch()
        cached = self._forward_cache
        if cached is None or cached[0] is not key:
            out = (self._with_ltv(self.dist.forward_params()), self.meta(), self._sky())
            cached = self._forward_cache = (key, out)
        return cached[1]

    def inverse(self) -> tuple:
        """``(q, p, tolerance, max_iterations, tinv, s)`` of the inverse kernel, read live
        (the solver's tolerance and iteration limit are plain attributes: read each call)."""
        key = self.watch()
        cached = self._inverse_cache
        if cached is None or cached[0] is not key:
            q, p, _, _ = self.dist.inverse_params()
            cached = self._inverse_cache = (key, self._inverse_vectors(q, p))
        q, p, tinv, s = cached[1]
        solver = self.dist._solver()
        return q, p, solver.tolerance, solver.max_iterations, tinv, s

    def _inverse_vectors(self, q, p) -> tuple:
        t, s = self.meta(), self._sky()
        cached = self._t_cache
        if cached is None or cached[0] is not t or cached[1] is not s:
            cached = (t, s, kernels.tan_inverse_params(t, s))
            self._t_cache = cached
        return q, self._with_ltv(p), cached[2], s

    def _sky(self) -> np.ndarray:
        v = self.sky()
        if self._sky_cache is None or self._sky_cache[0] is not v:
            self._sky_cache = (v, kernels.sky_params(*v))
        return self._sky_cache[1]


class FastLaneWCS(WCS):
    """A :class:`gwcs.WCS` whose subclass evaluates plain numbers with a compiled kernel
    (``_fast_plan()``: the kernel's plan, None if the pipeline is not the one it knows;
    ``_plan_for(args, kwargs)``: the plan if a call with these arguments can use it): the
    high-level calls on a celestial world frame go straight to it.
    :class:`FastWCS` and :class:`~wfc3gwcs.resample.grid.GridWCS` are such WCSs."""

    def _fast_plan(self):  # pragma: no cover - subclasses say
        return None

    def _plan_for(self, args, kwargs):
        """The plan if the call can take the fast path: two plain (non-dask) inputs and
        no extra keywords; else None."""
        if kwargs or len(args) != 2:
            return None
        a, b = args
        if not (type(a) is float and type(b) is float) and (
                not _plain(args) or is_dask(a) or is_dask(b)):
            return None
        return self._fast_plan()

    def _generic(self, method: str, args, kwargs, with_bounding_box, fill_value):
        """What a call the kernels do not take gets: ``method`` (``"__call__"`` or
        ``"invert"``) chunk by chunk for two dask inputs (each chunk called again, so it
        may take the fast path), else gwcs's own evaluation."""
        if len(args) == 2 and not kwargs and any(map(is_dask, args)):
            again = getattr(self, method)
            return lazy_pair(lambda a, b: again(a, b, with_bounding_box=with_bounding_box,
                                                fill_value=fill_value), *args)
        return getattr(super(), method)(*args, with_bounding_box=with_bounding_box,
                                        fill_value=fill_value, **kwargs)

    def pixel_to_world(self, *pixel_arrays):
        """As :meth:`gwcs.WCS.pixel_to_world` (the same ``SkyCoord``); for plain numbers
        the coordinates are built straight from a ``UnitSphericalRepresentation`` of the
        fast path's (ra, dec), not through the generic high-level machinery (~60 us less
        a call)."""
        ref = self._celestial_frame()
        if (ref is None or len(pixel_arrays) != 2 or not all(type(a) in _BARE for a in
                                                             pixel_arrays)
                or self._plan_for(pixel_arrays, {}) is None):
            return super().pixel_to_world(*pixel_arrays)
        import astropy.units as u
        from astropy.coordinates import SkyCoord, UnitSphericalRepresentation

        ra, dec = self(*pixel_arrays)
        rep = UnitSphericalRepresentation(np.asarray(ra) << u.deg, np.asarray(dec) << u.deg,
                                          copy=False)
        return SkyCoord(ref.realize_frame(rep), copy=False)

    def world_to_pixel(self, *world_objects):
        """As :meth:`gwcs.WCS.world_to_pixel`; a ``SkyCoord`` already in the world frame
        (ICRS) is not put through ``transform_to`` (an identity costing ~120 us)."""
        ref = self._celestial_frame()
        if ref is not None and len(world_objects) == 1 and self._fast_plan() is not None:
            values = _lonlat_in(world_objects[0], ref)
            if values is not None:
                return self.world_to_pixel_values(*values)
        return super().world_to_pixel(*world_objects)

    def _celestial_frame(self):
        """The astropy frame (without data) of the world frame if it is a
        ``CelestialFrame`` of (lon, lat) in degrees, the one gwcs builds ``SkyCoord``
        objects in; else None (the generic high-level evaluation is used)."""
        frame = self.output_frame
        cached = getattr(self, "_celestial_cache", None)
        if cached is not None and cached[0] is frame:
            return cached[1]
        ref = None
        try:
            classes = frame.world_axis_object_classes
            (key, (cls, args, kw)), = classes.items()
            components = [c[:2] for c in frame.world_axis_object_components]
            import astropy.units as u
            from astropy.coordinates import SkyCoord

            if (cls is SkyCoord and not args and set(kw) == {"frame", "unit"}
                    and kw["frame"] is frame.reference_frame
                    and tuple(kw["unit"]) == (u.deg, u.deg)
                    and tuple(frame.axes_order) == (0, 1)
                    and components == [(key, 0), (key, 1)]):
                ref = kw["frame"]
        except (AttributeError, TypeError, ValueError):
            ref = None
        self._celestial_cache = (frame, ref)
        return ref


class FastWCS(FastLaneWCS):
    """A :class:`gwcs.WCS` of the ``detector -> meta -> tangent -> world`` pipeline whose
    evaluation in both directions is one fused compiled kernel.

    Inputs and outputs are those of gwcs: detector pixels 0-based (centre of the image's
    first pixel at 0), world ICRS degrees. Outside the bounding box (with
    ``with_bounding_box=True``, the default) both outputs are ``fill_value``. With
    ``with_bounding_box=False``, as in gwcs's own evaluation of the same steps,
    ``fill_value`` is not used: points off the chip, and in ``invert`` sky positions whose
    pixel is off the image (the image mask ending the ``detector -> meta`` inverse), are
    NaN in both outputs. Masked inputs (numpy masked arrays, astropy ``Masked``) give
    numpy masked arrays masked where either input is; masked points are not evaluated
    (NaN under the mask).
    """

    def _fast_plan(self) -> _Plan | None:
        try:
            pipe = self._pipeline
            steps = [step.transform for step in pipe]
            frames = [step.frame for step in pipe]
        except AttributeError:
            return None
        # the user inverse of the first step holds the image mask (assigning one keeps the
        # step's identity, so it is part of the key); the key's objects are held by the
        # cache, so no identity is reused while it is compared
        steps.append(getattr(steps[0], "_user_inverse", None) if steps else None)
        cached = getattr(self, "_fast_cache", None)
        if (cached is not None and len(cached[0]) == len(steps)
                and all(map(is_, cached[0], steps)) and all(map(is_, cached[1], frames))):
            return cached[2]
        plan = None
        try:
            names = tuple(frame.name for frame in frames)
        except AttributeError:
            names = ()
        if names == FRAME_NAMES:
            try:
                plan = _Plan(tuple(steps[:-2]))
            except (KeyError, IndexError, AttributeError):
                plan = None
        self._fast_cache = (steps, frames, plan)
        return plan

    def _box(self, with_bounding_box: bool):
        if not with_bounding_box:
            return NO_BOX, False
        # gwcs keeps the bounding box on the first step's transform; a new box is a new
        # object there, so the box is recomputed only when that object changes.
        stored = self._pipeline[0].transform._user_bounding_box
        cached = getattr(self, "_box_cache", None)
        if cached is not None and cached[0] is stored:
            return cached[1], cached[2]
        bbox = self.bounding_box
        if bbox is None:
            box, use = NO_BOX, False
        else:
            (x0, x1), (y0, y1) = bbox.bounding_box(order="F")
            box, use = np.array([x0, x1, y0, y1], dtype=float), True
        self._box_cache = (stored, box, use)
        return box, use

    def __call__(self, *args, with_bounding_box: bool = True, fill_value=np.nan, **kwargs):
        plan = self._plan_for(args, kwargs)
        if plan is None:
            return self._generic("__call__", args, kwargs, with_bounding_box, fill_value)
        x, y, shape, mask = _points(args)
        p, t, s = plan.forward()
        g, tx, ty, use_table = plan.dist.table_arrays()[:4]
        box, use_box = self._box(with_bounding_box)
        mode = FORWARD_SKY | (USE_BOX if use_box else 0)
        # as gwcs: ``fill_value`` only outside the bounding box; off the chip NaN
        fill = float(fill_value) if use_box else np.nan
        out_a, out_d = np.empty_like(x), np.empty_like(y)
        dispatch.run(kernels.forward, (p, g, tx, ty, use_table, t, s, box, mode), (x, y),
                     (out_a, out_d), (fill,))
        return shaped_pair(out_a, out_d, shape, mask)

    def invert(self, *args, with_bounding_box: bool = True, fill_value=np.nan, **kwargs):
        plan = self._plan_for(args, kwargs)
        if plan is None:
            return self._generic("invert", args, kwargs, with_bounding_box, fill_value)
        a, d, shape, mask = _points(args)
        q, p, tol, max_iter, tinv, s = plan.inverse()
        g, tx, ty, use_table, reach, curv = plan.dist.table_arrays()
        box, use_box = self._box(with_bounding_box)
        fill = float(fill_value) if use_box else np.nan
        if plan.mask is not None:
            # the image mask of the step's inverse: preimages off the image are NaN, as in
            # gwcs's own evaluation (with a bounding box, the two boxes' intersection)
            box, use_box = plan.masked(box), True
        mode = INVERSE_SKY | (USE_BOX if use_box else 0)
        out_x, out_y = np.empty_like(a), np.empty_like(d)
        dispatch.run(kernels.inverse,
                     (q, p, g, tx, ty, use_table, reach, curv, tinv, s, box, mode),
                     (a, d), (out_x, out_y), (fill, tol, max_iter, ZONE_SLACK, EDGE_SLACK))
        return shaped_pair(out_x, out_y, shape, mask)


#: Input types the high-level fast lane takes as they are (no masks, units or dask).
_BARE = (float, int, np.float64, np.ndarray)


def _lonlat_in(coord, ref):
    """``(lon, lat)`` in degrees of a ``SkyCoord`` whose frame is equivalent to ``ref``
    (read off its spherical data, what ``transform_to(ref)`` would leave unchanged), or
    None when it needs the generic path (another frame, Cartesian data, masks...)."""
    from astropy.coordinates import (
        SkyCoord,
        SphericalRepresentation,
        UnitSphericalRepresentation,
    )

    if not isinstance(coord, SkyCoord):
        return None
    frame = coord.frame
    if type(frame) is not type(ref) or not frame.is_equivalent_frame(ref):
        return None
    data = frame.data
    if type(data) not in (UnitSphericalRepresentation, SphericalRepresentation):
        return None
    import astropy.units as u

    lon, lat = data.lon.to_value(u.deg), data.lat.to_value(u.deg)
    if type(lon) not in _BARE or type(lat) not in _BARE:
        return None
    return lon, lat


def _points(args) -> tuple[np.ndarray, np.ndarray, tuple[int, ...], np.ndarray | None]:
    """Two plain inputs as 1-D float64 arrays, their shape (``()`` for scalars) and the
    flat mask of masked inputs (None if neither is; masked points NaN, never evaluated)."""
    a, b = args
    if type(a) is float and type(b) is float:
        return np.array((a,)), np.array((b,)), (), None
    return flat_points(a, b)


def _intersection(box: np.ndarray, other: np.ndarray) -> np.ndarray:
    return np.array([max(box[0], other[0]), min(box[1], other[1]),
                     max(box[2], other[2]), min(box[3], other[3])])

