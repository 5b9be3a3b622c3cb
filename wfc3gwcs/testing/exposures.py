"""Full-size synthetic exposures: the bundled real header with stars put in through our WCS.

For end-to-end tests with the tools that read image data (drizzlepac, drizzle): the stars'
true sky positions are known, so a drizzled product's header can be checked against them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from astropy.io import fits

__all__ = ["centroids", "repointed_exposure", "synthetic_exposure"]

#: Full-chip geometry of WFC3/UVIS, ``(ny, nx)``.
FULL_CHIP: tuple[int, int] = (2051, 4096)


def synthetic_exposure(path: Path, *, n_stars: int = 400, seed: int = 1, flux: float = 5000.0,
                       sigma: float = 1.2) -> np.ndarray:
    """Write the bundled ibc301qrq header with full-size data holding Gaussian stars.

    The stars are placed at random pixels (astropy convention) of each chip and their
    true sky positions computed with this package's WCS of the header. Returns an array of
    rows ``(extver, x, y, ra, dec)`` (degrees).
    """
    from ..wcs import bundled_exposure_path
    from ..wcs.fits import one_exposure_wcs

    rng = np.random.default_rng(seed)
    exposure = one_exposure_wcs(bundled_exposure_path())
    ny, nx = FULL_CHIP
    rows = []
    yy, xx = np.mgrid[-7:8, -7:8]
    with fits.open(bundled_exposure_path()) as src:
        out = fits.HDUList([src[0].copy()])
        for hdu in src[1:]:
            new = hdu.copy()
            if hdu.name == "SCI":
                x = rng.uniform(20, nx - 21, n_stars)
                y = rng.uniform(20, ny - 21, n_stars)
                image = np.full((ny, nx), 10.0, dtype=np.float32)
                for xi, yi in zip(x, y, strict=True):
                    ix, iy = round(xi), round(yi)
                    g = np.exp(-((xx + ix - xi) ** 2 + (yy + iy - yi) ** 2) / (2 * sigma**2))
                    image[iy - 7:iy + 8, ix - 7:ix + 8] += flux * g / g.sum()
                ra, dec = exposure.wcs[f"SCI,{hdu.ver}"](x, y)
                rows.append(np.column_stack([np.full(n_stars, hdu.ver), x, y, ra, dec]))
                new.data = image
            elif hdu.name == "ERR":
                new.data = np.ones((ny, nx), dtype=np.float32)
            elif hdu.name == "DQ":
                new.data = np.zeros((ny, nx), dtype=np.int16)
            out.append(new)
        out.writeto(path)
    return np.vstack(rows)


def centroids(image: np.ndarray, x: np.ndarray, y: np.ndarray, *, half: int = 5,
              isolation: float = 15.0) -> tuple[np.ndarray, np.ndarray]:
    """Return the offsets ``(dx, dy)`` of the light centroids from the predicted ``x, y``.

    Pixels in the astropy convention. NaN for a star within ``half + 3`` px of the edge or
    with another predicted star within ``isolation`` px (its light would bias the
    centroid).
    """
    from scipy.spatial import cKDTree

    xy = np.column_stack([x, y])
    dist, _ = cKDTree(xy).query(xy, k=2)
    ny, nx = image.shape
    dx, dy = np.full(x.shape, np.nan), np.full(y.shape, np.nan)
    yy, xx = np.mgrid[-half:half + 1, -half:half + 1]
    for k, (xi, yi) in enumerate(xy):
        if not (np.isfinite(xi) and np.isfinite(yi)) or dist[k, 1] <= isolation:
            continue
        ix, iy = round(xi), round(yi)
        if not (half + 3 <= ix < nx - half - 3 and half + 3 <= iy < ny - half - 3):
            continue
        box = image[iy - half - 3:iy + half + 4, ix - half - 3:ix + half + 4].astype(float)
        stamp = np.clip(image[iy - half:iy + half + 1, ix - half:ix + half + 1]
                        - np.median(box), 0, None)
        if stamp.sum() <= 0:
            continue
        dx[k] = ix + (stamp * xx).sum() / stamp.sum() - xi
        dy[k] = iy + (stamp * yy).sum() / stamp.sum() - yi
    return dx, dy


def repointed_exposure(path: Path, *, ra: float, dec: float, rotation: float = 0.0,
                       filter: str | None = None) -> Path:
    """Write the bundled header (10 x 10 data) pointed elsewhere and in another filter.

    Each SCI extension's primary WCS is replaced by the TAN-SIP (no tables) of this
    package's WCS for the pointing ``(ra, dec, rotation)`` (the meta frame's tangent point
    and orientation, degrees): a consistent two-chip header anywhere on the sky.
    """
    from ..wcs import Pointing, bundled_exposure_path
    from ..wcs.headerlet import remove_wcs
    from ..wcs.lookup import chip_fits_wcs

    pointing = Pointing(ra, dec, rotation)
    with fits.open(bundled_exposure_path()) as src:
        out = fits.HDUList([h.copy() for h in src])
    if filter is not None:
        out[0].header["FILTER"] = filter
    band = str(out[0].header["FILTER"]).strip()
    for hdu in out:
        if hdu.name != "SCI":
            continue
        chip = 2 if hdu.header["CCDCHIP"] == 1 else 1
        cards, _ = chip_fits_wcs(band, chip, pointing, tables=False).header_and_extensions()
        header = remove_wcs(hdu.header)
        for card in cards.cards:
            if not card.keyword.startswith("DPERR"):
                header.set(card.keyword, card.value, card.comment)
        header["WCSNAME"] = f"TEST-{ra:g}-{dec:g}"
        hdu.header = header
    out.writeto(path)
    return path
