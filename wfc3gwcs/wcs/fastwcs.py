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

import numpy as np
from astropy.modeling import CompoundModel
from gwcs import WCS

from ..fast import kernels
from ..fast.fused import (
    PARALLEL_MIN,
    FusedChain,
    ParameterValues,
    _parameter_objects,
    flat_pair,
    is_dask,
    lazy_pair,
)
from ..models.inverse import EDGE_SLACK, ZONE_SLACK
from .frames import FRAME_NAMES

__all__ = ["FastWCS"]

_NO_BOX = np.array([-np.inf, np.inf, -np.inf, np.inf])


def _plain(args) -> bool:
    for a in args:
        if hasattr(a, "unit") or hasattr(a, "frame"):
            return False
        if isinstance(a, np.ndarray) and a.dtype.kind not in "fiu":
            return False
    return True


class _Plan:
    """Where the kernel parameters live in one WCS's step transforms."""

    def __init__(self, steps):
        t1, t2, t3 = steps
        if isinstance(t1, FusedChain):
            dist, self.ltv = t1, None
        elif (isinstance(t1, CompoundModel) and t1.op == "|"
              and isinstance(t1.right, FusedChain) and t1.right.kind == "distortion"):
            dist = t1.right
            self.ltv = ParameterValues(_parameter_objects(t1, ["ltv1", "ltv2"]))
        else:
            raise KeyError("detector -> meta is not a fused distortion chain")
        if dist.kind != "distortion" or not isinstance(dist._user_inverse, FusedChain):
            raise KeyError("detector -> meta has no fused inverse")
        self.dist = dist
        self.meta = ParameterValues(_parameter_objects(
            t2, ["minus_X0", "minus_Y0", "plate_scale_x", "plate_scale_y", "conformal"]))
        if type(t3["tan"]).__name__ != "Pix2Sky_Gnomonic":
            raise KeyError("tangent -> world is not a TAN projection")
        self.sky = ParameterValues(_parameter_objects(
            t3, ["arcsec_to_deg_x", "arcsec_to_deg_y", "sky_rotation"]))
        self._sky_cache = None

    def _ltv(self) -> tuple[float, float]:
        return (0.0, 0.0) if self.ltv is None else tuple(self.ltv())

    def forward(self):
        p = self.dist._forward_params()
        lx, ly = self._ltv()
        p[0] += lx
        p[1] += ly
        return p, self.meta(), self._sky()

    def inverse(self):
        q, p, inv = self.dist._user_inverse._inverse_params()
        lx, ly = self._ltv()
        p[0] += lx
        p[1] += ly
        t = self.meta()
        m = t[4:8].reshape(2, 2)
        minv = np.linalg.inv(m)
        tr = -minv @ np.array(t[8:10])
        tinv = np.concatenate([minv.ravel(), tr, t[:4]])
        return q, p, inv, tinv, self._sky()

    def _sky(self) -> np.ndarray:
        v = self.sky()
        if self._sky_cache is None or self._sky_cache[0] is not v:
            self._sky_cache = (v, kernels.sky_params(*v))
        return self._sky_cache[1]


class FastWCS(WCS):
    """A :class:`gwcs.WCS` of the ``detector -> meta -> tangent -> world`` pipeline whose
    evaluation in both directions is one fused compiled kernel.

    Inputs and outputs are those of gwcs: detector pixels 0-based (centre of the image's
    first pixel at 0), world ICRS degrees. Outside the bounding box (with
    ``with_bounding_box=True``, the default) both outputs are ``fill_value``.
    """

    def _fast_plan(self) -> _Plan | None:
        try:
            names = tuple(step.frame.name for step in self._pipeline)
            steps = tuple(step.transform for step in self._pipeline[:-1])
        except AttributeError:
            return None
        key = tuple(map(id, steps))
        cached = getattr(self, "_fast_cache", None)
        if cached is not None and cached[0] == key:
            return cached[1]
        plan = None
        if names == FRAME_NAMES:
            try:
                plan = _Plan(steps)
            except (KeyError, IndexError, AttributeError):
                plan = None
        self._fast_cache = (key, plan)
        return plan

    def _box(self, with_bounding_box: bool):
        if not with_bounding_box:
            return _NO_BOX, False
        # gwcs keeps the bounding box on the first step's transform; a new box is a new
        # object there, so the box is recomputed only when that object changes.
        stored = self._pipeline[0].transform._user_bounding_box
        cached = getattr(self, "_box_cache", None)
        if cached is not None and cached[0] is stored:
            return cached[1], cached[2]
        bbox = self.bounding_box
        if bbox is None:
            box, use = _NO_BOX, False
        else:
            (x0, x1), (y0, y1) = bbox.bounding_box(order="F")
            box, use = np.array([x0, x1, y0, y1], dtype=float), True
        self._box_cache = (stored, box, use)
        return box, use

    def __call__(self, *args, with_bounding_box: bool = True, fill_value=np.nan, **kwargs):
        if len(args) == 2 and not kwargs and any(map(is_dask, args)):
            return lazy_pair(lambda a, b: self(a, b, with_bounding_box=with_bounding_box,
                                               fill_value=fill_value), *args)
        plan = None if kwargs or len(args) != 2 or not _plain(args) else self._fast_plan()
        if plan is None:
            return super().__call__(*args, with_bounding_box=with_bounding_box,
                                    fill_value=fill_value, **kwargs)
        x, y, shape = _flat(args)
        p, t, s = plan.forward()
        g, tx, ty, has_table = plan.dist._kernel_args()
        box, use_box = self._box(with_bounding_box)
        out_a, out_d = np.empty_like(x), np.empty_like(y)
        kernel = kernels.pixel_to_world if x.size >= PARALLEL_MIN else \
            kernels.pixel_to_world_serial
        kernel(p, g, tx, ty, has_table, t, s, box, use_box, x, y, out_a, out_d,
               float(fill_value))
        return _shaped(out_a, out_d, shape)

    def invert(self, *args, with_bounding_box: bool = True, fill_value=np.nan, **kwargs):
        if len(args) == 2 and not kwargs and any(map(is_dask, args)):
            return lazy_pair(lambda a, b: self.invert(a, b, with_bounding_box=with_bounding_box,
                                                      fill_value=fill_value), *args)
        plan = None if kwargs or len(args) != 2 or not _plain(args) else self._fast_plan()
        if plan is None:
            return super().invert(*args, with_bounding_box=with_bounding_box,
                                  fill_value=fill_value, **kwargs)
        a, d, shape = _flat(args)
        q, p, inv, tinv, s = plan.inverse()
        g, tx, ty, has_table = plan.dist._kernel_args()
        reach = 1.5 * max(np.abs(tx).max(), np.abs(ty).max()) + 1e-9 if has_table else 0.0
        box, use_box = self._box(with_bounding_box)
        out_x, out_y = np.empty_like(a), np.empty_like(d)
        kernel = kernels.world_to_pixel if a.size >= PARALLEL_MIN else \
            kernels.world_to_pixel_serial
        kernel(q, p, g, tx, ty, has_table, reach, tinv, s, box, use_box, a, d, out_x, out_y,
               float(fill_value), inv.tolerance, inv.max_iterations, ZONE_SLACK, EDGE_SLACK)
        return _shaped(out_x, out_y, shape)


def _flat(args):
    return flat_pair(args[0], args[1])


def _shaped(a, b, shape):
    if shape == ():
        return float(a[0]), float(b[0])
    return a.reshape(shape), b.reshape(shape)
