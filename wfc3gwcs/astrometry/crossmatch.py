"""Cross-match measured stars with a reference catalog (astropy's sky matching underneath).

:func:`crossmatch` pairs two lists of sky positions one-to-one (mutual nearest neighbours
within a radius, from :func:`astropy.coordinates.match_coordinates_sky`), optionally after
finding a common offset between them with :func:`astropy.coordinates.search_around_sky`
(the mode of all pair offsets within ``search_radius``), which is what a WCS pointing error of
a few arcsec needs. :func:`match_to_catalog` does it for detector positions through a WCS.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import astropy.units as u
import numpy as np

if TYPE_CHECKING:  # imported where used: ``import wfc3gwcs.astrometry`` stays light
    from astropy.coordinates import SkyCoord

__all__ = ["Match", "crossmatch", "match_to_catalog"]


@dataclass(frozen=True)
class Match:
    """One-to-one matches between a list of positions and a catalog.

    Attributes
    ----------
    index : numpy.ndarray
        Indices into the first list (``coords``) of the matched stars.
    catalog_index : numpy.ndarray
        Indices into ``catalog`` of their partners (same length, all distinct).
    separation : astropy.units.Quantity
        Separation of each pair after removing ``offset``, arcsec.
    offset : astropy.units.Quantity
        ``(east, north)`` offset of ``catalog`` relative to ``coords`` that was removed before
        matching (zero unless a ``search_radius`` was given), arcsec.
    """

    index: np.ndarray
    catalog_index: np.ndarray
    separation: u.Quantity
    offset: u.Quantity

    def __len__(self) -> int:
        return int(self.index.size)


def _offset_mode(coords: SkyCoord, catalog: SkyCoord, search_radius: u.Quantity,
                 bin_size: u.Quantity) -> u.Quantity:
    from astropy.coordinates import search_around_sky

    i1, i2, _, _ = search_around_sky(coords, catalog, search_radius)
    if i1.size == 0:
        return u.Quantity([0.0, 0.0], u.arcsec)
    east, north = coords[i1].spherical_offsets_to(catalog[i2])
    e, n = east.to_value(u.arcsec), north.to_value(u.arcsec)
    r = search_radius.to_value(u.arcsec)
    b = max(bin_size.to_value(u.arcsec), r / 500.0)  # at most 1000 x 1000 cells
    nb = max(int(np.ceil(2 * r / b)), 1)
    hist, ex, ey = np.histogram2d(e, n, bins=nb, range=[[-r, r], [-r, r]])
    k0, k1 = (int(v) for v in np.unravel_index(np.argmax(hist), hist.shape))
    # Refine: median of the pair offsets in the peak bin and its neighbours.
    sel = ((e >= ex[max(k0 - 1, 0)]) & (e <= ex[min(k0 + 2, nb)])
           & (n >= ey[max(k1 - 1, 0)]) & (n <= ey[min(k1 + 2, nb)]))
    return u.Quantity([np.median(e[sel]), np.median(n[sel])], u.arcsec)


def crossmatch(coords: SkyCoord, catalog: SkyCoord, *,
               max_separation: u.Quantity = 0.1 * u.arcsec,
               search_radius: u.Quantity | None = None) -> Match:
    """Match ``coords`` to ``catalog`` one-to-one: mutual nearest neighbours within a radius.

    Parameters
    ----------
    coords : SkyCoord
        Positions of the measured stars (e.g. ``wcs.pixel_to_world(x, y)``).
    catalog : SkyCoord
        Reference positions (e.g. Gaia at the epoch of the exposure).
    max_separation : Quantity
        Largest accepted separation of a pair, after the offset is removed.
    search_radius : Quantity, optional
        If given, first find the common offset of ``catalog`` relative to ``coords`` (the
        densest cell, ``max_separation`` wide but at least ``search_radius / 500``, of the
        offsets of all pairs closer than ``search_radius``, refined by the median of the
        offsets in that cell and its neighbours) and match after removing it. Use it when
        the WCS may be off by more than ``max_separation``.

    Returns
    -------
    Match
        Pairs ``(coords[index], catalog[catalog_index])``; each star and each catalog entry
        appears at most once.
    """
    from astropy.coordinates import match_coordinates_sky

    if len(coords) == 0 or len(catalog) == 0:
        return Match(np.zeros(0, int), np.zeros(0, int), u.Quantity([], u.arcsec),
                     u.Quantity([0.0, 0.0], u.arcsec))
    max_separation = u.Quantity(max_separation, u.arcsec)
    offset = u.Quantity([0.0, 0.0], u.arcsec)
    if search_radius is not None:
        offset = _offset_mode(coords, catalog, u.Quantity(search_radius, u.arcsec),
                              max_separation)
    shifted = coords.spherical_offsets_by(offset[0], offset[1]) if np.any(offset.value) \
        else coords
    idx, sep, _ = match_coordinates_sky(shifted, catalog)
    back, _, _ = match_coordinates_sky(catalog, shifted)
    mutual = back[idx] == np.arange(len(shifted))
    ok = mutual & (sep <= max_separation)
    index = np.nonzero(ok)[0]
    return Match(index=index, catalog_index=np.asarray(idx[ok]), separation=sep[ok].to(u.arcsec),
                 offset=offset)


def match_to_catalog(wcs, x, y, catalog: SkyCoord, **kwargs) -> Match:
    """Cross-match detector positions of one image with ``catalog`` through ``wcs``.

    ``x, y`` are image pixels of ``wcs`` in the astropy convention (centre of the first pixel
    at 0); positions off the image (NaN sky) never match. ``kwargs`` go to
    :func:`crossmatch`. Feed the result to :func:`~wfc3gwcs.astrometry.align` as
    ``(x[m.index], y[m.index])`` and ``catalog[m.catalog_index]``.
    """
    x, y = np.ravel(np.asarray(x, float)), np.ravel(np.asarray(y, float))
    sky = wcs.pixel_to_world(x, y)
    good = np.isfinite(sky.ra.deg) & np.isfinite(sky.dec.deg)
    m = crossmatch(sky[good], catalog, **kwargs)
    return Match(index=np.nonzero(good)[0][m.index], catalog_index=m.catalog_index,
                 separation=m.separation, offset=m.offset)
