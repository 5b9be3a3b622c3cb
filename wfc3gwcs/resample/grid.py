"""Output grids: a TAN sky grid as a gwcs WCS evaluated by compiled kernels.

:func:`output_grid` builds a :class:`GridWCS`, a plain ``gwcs.WCS`` of one step
``detector -> world``::

    Shift(-x0) & Shift(-y0) | AffineTransformation2D(CD) | Pix2Sky_TAN
    | RotateNative2Celestial(ra0, dec0, lon_pole)

(``(x0, y0)`` the reference pixel in the astropy convention, ``CD`` in degrees per pixel),
the same numbers as an ``astropy.wcs.WCS`` with ``CTYPE = RA---TAN, DEC--TAN``. What
gwcs, ASDF and ``reproject`` see is that WCS; calling it on plain numbers
(``pixel_to_world_values``, ``world_to_pixel_values``, ``pixel_to_world``...) runs
:func:`~wfc3gwcs.fast.kernels.tan_forward` / :func:`~wfc3gwcs.fast.kernels.tan_inverse`
on the current parameters (edit them and the next call follows). Anything else (units,
a bounding box someone set, a pipeline of another shape) is gwcs's own evaluation.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np
from astropy.modeling import CompoundModel
from astropy.modeling.models import (
    AffineTransformation2D,
    Pix2Sky_TAN,
    RotateNative2Celestial,
    Shift,
)

from ..fast import dispatch, kernels
from ..fast.layout import stages
from ..fast.pieces import shaped_pair
from ..wcs.fastwcs import FastLaneWCS, _points
from ..wcs.frames import detector_frame, world_frame
from .homography import TanPlane, plane_of_vectors
from .targets import celestial_tan_wcsprm, checked_shape, world_footprint

__all__ = ["GridWCS", "grid_from_astropy", "output_grid"]


class _GridPlan:
    """The step's parameters, read off its models at each call (found by structure)."""

    def __init__(self, transform):
        parts = stages(transform)
        if (len(parts) != 4 or not isinstance(parts[1], AffineTransformation2D)
                or not isinstance(parts[2], Pix2Sky_TAN)
                or not isinstance(parts[3], RotateNative2Celestial)):
            raise KeyError("not Shift & Shift | affine | TAN | rotation")
        shifts = parts[0]
        if not (isinstance(shifts, CompoundModel) and shifts.op == "&"
                and isinstance(shifts.left, Shift) and isinstance(shifts.right, Shift)):
            raise KeyError("not Shift & Shift | affine | TAN | rotation")
        self.models = (shifts.left, shifts.right, parts[1], parts[3])
        self._cache: tuple | None = None

    def vectors(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(t, s, tinv)`` of the TAN kernels for the current parameters."""
        sx, sy, affine, rot = self.models
        key = (float(sx.offset.value), float(sy.offset.value),
               *np.asarray(affine.matrix.value, dtype=float).ravel(),
               *np.asarray(affine.translation.value, dtype=float),
               float(rot.lon.value), float(rot.lat.value), float(rot.lon_pole.value))
        if self._cache is None or self._cache[0] != key:
            t = np.array([key[0], key[1], 1.0, 1.0, *key[2:8]])
            s = kernels.sky_params(1.0, 1.0, key[8], key[9], key[10])
            self._cache = (key, (t, s, kernels.tan_inverse_params(t, s)))
        return self._cache[1]

    def plane(self) -> TanPlane:
        """The grid's pixels (astropy convention) as a TAN plane."""
        t, s, _ = self.vectors()
        return plane_of_vectors(t, s)


class GridWCS(FastLaneWCS):
    """A TAN sky grid (:func:`output_grid`): a ``gwcs.WCS`` ``detector -> world`` whose
    calls on plain numbers run compiled kernels.

    Pixels are in the astropy convention (centre of the first pixel at 0); world ICRS
    degrees. Points more than 90 deg from the tangent point have no pixel (NaN), as in
    astropy.wcs. There is no bounding box (as an ``astropy.wcs.WCS``); ``pixel_shape`` is
    the grid's.
    """

    def _fast_plan(self) -> _GridPlan | None:
        try:
            (step, last) = self._pipeline
            transform = step.transform
        except (AttributeError, ValueError):
            return None
        cached = getattr(self, "_grid_cache", None)
        if cached is not None and cached[0] is transform:
            return cached[1]
        plan = None
        if last.transform is None and step.frame.name == "detector":
            try:
                plan = _GridPlan(transform)
            except KeyError:
                plan = None
        self._grid_cache = (transform, plan)
        return plan

    def _plan_for(self, args, kwargs) -> _GridPlan | None:
        plan = super()._plan_for(args, kwargs)
        # a bounding box someone set: gwcs applies it
        if plan is None or self._pipeline[0].transform._user_bounding_box is not None:
            return None
        return plan

    def __call__(self, *args, with_bounding_box: bool = True, fill_value=np.nan, **kwargs):
        plan = self._plan_for(args, kwargs)
        if plan is None:
            return self._generic("__call__", args, kwargs, with_bounding_box, fill_value)
        x, y, shape, mask = _points(args)
        t, s, _ = plan.vectors()
        out_a, out_d = np.empty_like(x), np.empty_like(y)
        dispatch.run(kernels.tan_forward, (t, s), (x, y), (out_a, out_d), ())
        return shaped_pair(out_a, out_d, shape, mask)

    def invert(self, *args, with_bounding_box: bool = True, fill_value=np.nan, **kwargs):
        plan = self._plan_for(args, kwargs)
        if plan is None:
            return self._generic("invert", args, kwargs, with_bounding_box, fill_value)
        a, d, shape, mask = _points(args)
        _, s, tinv = plan.vectors()
        out_x, out_y = np.empty_like(a), np.empty_like(d)
        dispatch.run(kernels.tan_inverse, (tinv, s), (a, d), (out_x, out_y), ())
        return shaped_pair(out_x, out_y, shape, mask)

    # -- the same grid in other forms ----------------------------------------------

    def _parameters(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        plan = self._fast_plan()
        if plan is None:
            raise ValueError("this GridWCS's pipeline is no longer Shift & Shift | affine | "
                             "TAN | rotation: it has no FITS form")
        sx, sy, affine, rot = plan.models
        cd = np.asarray(affine.matrix.value, dtype=float)
        offset = np.asarray(affine.translation.value, dtype=float)
        # x_ref: the pixel (astropy convention) where the intermediate world is 0
        ref = -np.array([sx.offset.value, sy.offset.value]) - np.linalg.solve(cd, offset)
        crval = np.array([rot.lon.value, rot.lat.value], dtype=float)
        return ref, cd, crval, float(rot.lon_pole.value)

    def to_astropy(self):
        """The same grid as an ``astropy.wcs.WCS`` (``RA---TAN``/``DEC--TAN``, ``CD``,
        ``CRPIX`` 1-based as FITS says, ``RADESYS = ICRS``, ``pixel_shape`` the grid's)."""
        from astropy.wcs import WCS as AstropyWCS

        ref, cd, crval, lon_pole = self._parameters()
        w = AstropyWCS(naxis=2)
        w.wcs.ctype = ["RA---TAN", "DEC--TAN"]
        w.wcs.crpix = ref + 1.0  # astropy (0-based) -> FITS (1-based)
        w.wcs.cd = cd
        w.wcs.crval = crval
        w.wcs.lonpole = lon_pole
        w.wcs.radesys = "ICRS"
        w.wcs.set()
        if self.pixel_shape is not None:
            w.pixel_shape = self.pixel_shape
        return w

    def to_fits_header(self):
        """The grid's FITS WCS keywords (:meth:`to_astropy`), with ``NAXIS1``/``NAXIS2``
        when the grid has a shape."""
        header = self.to_astropy().to_header()
        for key in ("PC1_1", "PC1_2", "PC2_1", "PC2_2", "CDELT1", "CDELT2"):
            header.remove(key, ignore_missing=True)
        # every number at full precision (wcslib's own header rounds to ~12 digits:
        # 1e-7 px on a 4500 px grid)
        ref, cd, crval, lon_pole = self._parameters()
        for i in range(2):
            header[f"CRPIX{i + 1}"] = float(ref[i] + 1.0)  # astropy -> FITS (1-based)
            header[f"CRVAL{i + 1}"] = float(crval[i])
            for j in range(2):
                header[f"CD{i + 1}_{j + 1}"] = float(cd[i, j])
        header["LONPOLE"] = lon_pole
        if self.pixel_shape is not None:
            header.insert(0, ("NAXIS2", int(self.pixel_shape[1]), "grid rows"))
            header.insert(0, ("NAXIS1", int(self.pixel_shape[0]), "grid columns"))
        return header


def _grid(ref: np.ndarray, cd: np.ndarray, crval: np.ndarray, lon_pole: float,
          shape: tuple[int, int], name: str) -> GridWCS:
    transform = ((Shift(-float(ref[0]), name="x_ref") & Shift(-float(ref[1]), name="y_ref"))
                 | AffineTransformation2D(matrix=np.asarray(cd, dtype=float),
                                          translation=[0.0, 0.0], name="cd")
                 | Pix2Sky_TAN(name="tan")
                 | RotateNative2Celestial(float(crval[0]), float(crval[1]), float(lon_pole),
                                          name="sky_rotation"))
    grid = GridWCS([(detector_frame(), transform), (world_frame(), None)], name=name)
    grid.pixel_shape = (int(shape[1]), int(shape[0]))
    return grid


def grid_from_astropy(wcs, shape: tuple[int, int] | None = None,
                      name: str = "output_grid") -> GridWCS:
    """The :class:`GridWCS` of an ``astropy.wcs.WCS`` with a celestial TAN projection and
    no distortion: the same ``CRVAL``, ``CRPIX``, ``CD`` (or ``PC`` and ``CDELT``),
    ``LONPOLE`` and shape (``shape`` as ``(ny, nx)``, default the WCS's
    ``array_shape``)."""
    wcsprm = celestial_tan_wcsprm(wcs, "like")
    if shape is None:
        shape = wcs.array_shape
    if shape is None:
        raise ValueError("like= has no array_shape (pixel_shape): pass shape=(ny, nx)")
    lng, lat = wcsprm.lng, wcsprm.lat
    cd = np.asarray(wcsprm.get_pc(), dtype=float) * np.asarray(wcsprm.get_cdelt(),
                                                               dtype=float)[:, None]
    cd = cd[[lng, lat], :]  # rows: intermediate world (lon, lat)
    ref = np.asarray(wcsprm.crpix, dtype=float) - 1.0  # FITS 1-based -> astropy
    crval = np.asarray(wcsprm.crval, dtype=float)[[lng, lat]]
    return _grid(ref, cd, crval, float(wcsprm.lonpole), checked_shape(shape), name)


def _mean_direction(ra: np.ndarray, dec: np.ndarray) -> tuple[float, float]:
    r, d = np.radians(ra), np.radians(dec)
    v = np.array([np.sum(np.cos(d) * np.cos(r)), np.sum(np.cos(d) * np.sin(r)),
                  np.sum(np.sin(d))])
    return (math.degrees(math.atan2(v[1], v[0])) % 360.0,
            math.degrees(math.atan2(v[2], math.hypot(v[0], v[1]))))


def output_grid(*sources: Any, like=None, pixel_scale: float | None = None,
                rotation: float = 0.0, padding: float = 2.0,
                center: tuple[float, float] | None = None,
                shape: tuple[int, int] | None = None,
                name: str = "output_grid") -> GridWCS:
    """A TAN sky grid (:class:`GridWCS`) covering ``sources``, or equal to ``like``.

    Parameters
    ----------
    *sources
        WCSs to cover: chips of :func:`~wfc3gwcs.wcs_from_exposure` (or an
        :class:`~wfc3gwcs.wcs.fits.ExposureWCS`: all its chips), :func:`~wfc3gwcs.build_wcs`
        or :func:`~wfc3gwcs.load` WCSs, any WCS with a shape (``array_shape`` or a bounding
        box). Not with ``like``.
    like : astropy.wcs.WCS, optional
        A celestial TAN WCS without distortion: the grid gets its ``CRVAL``, ``CRPIX``,
        ``CD`` and shape (``shape`` if it has none), and equals it (astropy.wcs to 1e-9
        px).
    pixel_scale : float, optional
        Arcsec per grid pixel; default the sources' (the mean of their pixel scales at
        their centres, ~0.0395"/px for WFC3/UVIS).
    rotation : float
        Position angle (deg, east of north) of the grid's +y axis; 0 (default): north up,
        east to the left (``CD = [[-s, 0], [0, s]]``).
    padding : float
        Grid pixels left free around the sources' footprint on each side (default 2; up
        to one more on the upper sides, the rounding to whole pixels).
    center : (float, float), optional
        (ra, dec) deg of the tangent point; default the mean direction of the footprint.
    shape : (int, int), optional
        With ``like``: ``(ny, nx)`` when ``like`` has no ``array_shape``.
    name : str
        The WCS's name.

    Returns
    -------
    GridWCS
        Pixels in the astropy convention (centre of the first pixel at 0): the sources'
        footprint (the outer edges of the sources' edge pixels) starts at ``padding - 0.5``
        and ends at most at ``n - padding - 0.5`` on each axis.
    """
    if like is not None:
        if sources:
            raise ValueError("output_grid: give sources or like=, not both")
        return grid_from_astropy(like, shape, name)
    if not sources:
        raise ValueError("output_grid needs sources to cover (WCSs or exposures) or like=")
    ra, dec, scales = world_footprint(_flatten(sources))
    ra0, dec0 = (_mean_direction(ra, dec) if center is None
                 else (float(center[0]), float(center[1])))
    scale = float(np.mean(scales)) if pixel_scale is None else float(pixel_scale)
    if not (math.isfinite(scale) and scale > 0):
        raise ValueError(f"pixel_scale must be a positive number of arcsec; got {scale!r}")
    if not (math.isfinite(padding) and padding >= 0):
        raise ValueError(f"padding must be a non-negative number of pixels; got {padding!r}")
    s = scale / 3600.0
    c, sn = math.cos(math.radians(rotation)), math.sin(math.radians(rotation))
    cd = np.array([[-s * c, s * sn], [s * sn, s * c]])
    probe = _grid(np.zeros(2), cd, np.array([ra0, dec0]), 180.0, (1, 1), name)
    x, y = probe.world_to_pixel_values(ra, dec)
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError("the sources' footprint reaches 90 deg from the grid's centre: "
                         "no TAN grid covers it")
    # the grid's outer edges: ``padding`` pixels beyond the footprint (far side: up to
    # one more, the rounding to whole pixels)
    lo = np.array([x.min(), y.min()]) - padding
    hi = np.array([x.max(), y.max()]) + padding
    n = np.maximum(np.ceil(hi - lo - 1e-9).astype(int), 1)
    ref = -lo - 0.5  # pixel centres 0..n-1 span [lo, lo + n]
    return _grid(ref, cd, np.array([ra0, dec0]), 180.0, (int(n[1]), int(n[0])), name)


def _flatten(sources: Iterable[Any]) -> list[Any]:
    out: list[Any] = []
    for src in sources:
        chips = getattr(src, "wcs", None)
        if isinstance(chips, dict):  # an ExposureWCS: all its chips
            out.extend(chips.values())
        elif isinstance(src, (list, tuple)):
            out.extend(_flatten(src))
        else:
            out.append(src)
    return out
