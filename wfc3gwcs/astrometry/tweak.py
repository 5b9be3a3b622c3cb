"""A tweakwcs corrector for this package's WCSs, so that ``tweakwcs.align_wcs`` aligns them.

tweakwcs (https://tweakwcs.readthedocs.io) aligns images by fitting linear corrections in
a tangent plane; its gwcs correctors want a ``v2v3`` frame, which the ``detector -> meta
-> tangent -> world`` pipeline of :func:`wfc3gwcs.build_wcs` does not have. It has a
tangent plane of its own instead (standard coordinates ``xi, eta`` in arcsec about the
pointing's tangent point), and a correction there acts on its ``conformal`` affine step,
exactly as :func:`wfc3gwcs.align` does. :class:`WFC3GWCSCorrector` exposes that plane to
tweakwcs. tweakwcs is an optional dependency: this module imports it on use.

Pixels are image pixels in the astropy convention (centre of the first pixel at 0), sky
positions ICRS degrees, tangent-plane positions arcsec.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["WFC3GWCSCorrector", "tweakwcs_corrector"]


def _base():
    try:
        from tweakwcs.correctors import WCSCorrector
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("the tweakwcs corrector needs tweakwcs: pip install tweakwcs") \
            from exc
    return WCSCorrector


def tweakwcs_corrector(wcs, meta: dict[str, Any] | None = None):
    """Return a :class:`WFC3GWCSCorrector` of ``wcs`` (a WCS of :func:`wfc3gwcs.build_wcs`),
    for ``tweakwcs.align_wcs``; ``meta`` as for tweakwcs's correctors (e.g. ``{"catalog":
    table, "name": ...}`` with the image's sources in columns ``x, y``, astropy pixels)."""
    return WFC3GWCSCorrector(wcs, meta=meta)  # type: ignore[call-arg]


def _corrector_class():
    base = _base()

    class _Corrector(base):
        """tweakwcs corrector of a ``detector -> meta -> tangent -> world`` WCS."""

        units = "arcsec"

        def __init__(self, wcs, meta=None):
            from .align import _check_pipeline

            _check_pipeline(wcs)
            super().__init__(wcs, meta=meta)

        def set_correction(self, matrix=((1, 0), (0, 1)), shift=(0, 0), ref_tpwcs=None,
                           meta=None, **kwargs):
            """Apply ``xi' = matrix @ xi + shift`` (arcsec) in ``ref_tpwcs``'s tangent plane
            (default this WCS's own) to the WCS's ``conformal`` step."""
            from tweakwcs.correctors import _tp2tp

            from .align import _corrected_copy

            matrix = np.array(matrix, dtype=float)
            shift = np.array(shift, dtype=float)
            if ref_tpwcs is not None:
                r, t = _tp2tp(ref_tpwcs, self)
                r, t = np.asarray(r, dtype=float), np.asarray(t, dtype=float)
                matrix = r @ matrix @ np.linalg.inv(r)
                shift = r @ shift - matrix @ t + t
            report = {"function": "tweakwcs.align_wcs", "matrix": matrix.tolist(),
                      "shift_arcsec": shift.tolist()}
            self._wcs = _corrected_copy(self._wcs, matrix, shift, report)
            super().set_correction(matrix=matrix, shift=shift, meta=meta, **kwargs)

        def det_to_world(self, x, y):
            return self._wcs(np.asarray(x, float), np.asarray(y, float),
                             with_bounding_box=False)

        def world_to_det(self, ra, dec):
            return self._wcs.invert(np.asarray(ra, float), np.asarray(dec, float),
                                    with_bounding_box=False)

        def det_to_tanp(self, x, y):
            return self._wcs.get_transform("detector", "tangent")(
                np.asarray(x, float), np.asarray(y, float))

        def tanp_to_det(self, x, y):
            return self._wcs.get_transform("tangent", "detector")(
                np.asarray(x, float), np.asarray(y, float))

        def world_to_tanp(self, ra, dec):
            return self._wcs.get_transform("world", "tangent")(
                np.asarray(ra, float), np.asarray(dec, float))

        def tanp_to_world(self, x, y):
            return self._wcs.get_transform("tangent", "world")(
                np.asarray(x, float), np.asarray(y, float))

        def _get_tanp_center_pixel_scale(self):
            # The tangent point is the two-chip mosaic's reference, often in the gap
            # between the chips (no preimage on either): use the image's centre instead.
            nx, ny = self._wcs.pixel_shape or (4096, 2051)
            return self.tanp_pixel_scale((nx - 1) / 2.0, (ny - 1) / 2.0)

        @property
        def bounding_box(self):
            box = self._wcs.bounding_box
            return None if box is None else tuple(box.bounding_box(order="F"))

    _Corrector.__name__ = _Corrector.__qualname__ = "WFC3GWCSCorrector"
    return _Corrector


class _Lazy(type):
    """Builds the tweakwcs subclass on first use, so importing this module needs no
    tweakwcs."""

    _cls = None

    def _get(cls):
        if cls._cls is None:
            cls._cls = _corrector_class()
        return cls._cls

    def __call__(cls, *args, **kwargs):
        return cls._get()(*args, **kwargs)

    def __instancecheck__(cls, obj):
        return isinstance(obj, cls._get())


class WFC3GWCSCorrector(metaclass=_Lazy):
    """tweakwcs corrector (a ``tweakwcs.correctors.WCSCorrector``) of a WCS made by
    :func:`wfc3gwcs.build_wcs` / :func:`wfc3gwcs.wcs_from_exposure`.

    Parameters
    ----------
    wcs : gwcs.WCS
        ``detector -> meta -> tangent -> world``, with the ``conformal`` step.
    meta : dict, optional
        tweakwcs metadata, e.g. ``{"catalog": table}`` (columns ``x, y``: astropy pixels).

    Its tangent plane is the WCS's own (arcsec); ``set_correction`` changes the
    ``conformal`` step of a copy of the WCS (``corrector.wcs``), which keeps the fast path.
    """
