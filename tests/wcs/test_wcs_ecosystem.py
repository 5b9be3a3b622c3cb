"""The pipeline WCS with real ecosystem libraries: FITS SIP, WCSAxes, reproject, photutils."""

from __future__ import annotations

import astropy.units as u
import numpy as np
import pytest
from astropy.coordinates import SkyCoord
from astropy.io import fits
from astropy.wcs import WCS as FitsWCS

import wfc3gwcs
from wfc3gwcs.examples import example_solution_with_tables, example_wcs
from wfc3gwcs.wcs import Pointing, build_wcs
from wfc3gwcs.writeback.export import sip_error, to_fits_sip

POINTING = Pointing(201.6905864, -47.4764162, 149.75)


@pytest.mark.parametrize("chip", [1, 2])
def test_fits_sip_export_of_a_zero_table_solution_is_exact(chip):
    """Zero tables (e.g. the paper's printed numbers): 3rd-order polynomial and linear
    terms are SIP-representable."""
    sol = wfc3gwcs.bundled_solution("F606W", chip, source="paper")
    w = build_wcs("F606W", chip, POINTING, solution=sol)
    header, max_px = to_fits_sip(w)
    assert header["CTYPE1"] == "RA---TAN-SIP"
    assert header["SIPDNERR"] == max_px
    # independent re-measurement on a denser grid
    dense_max, _ = sip_error(w, header, step=4)
    assert dense_max < 1e-5 and max_px < 1e-5


def test_fits_sip_export_reports_its_error_honestly_with_tables():
    """With look-up tables (jumps at the lithographic lines) SIP cannot follow: say so."""
    w = build_wcs("F606W", 1, POINTING, solution=example_solution_with_tables("F606W", 1))
    with pytest.warns(Warning, match="SIP approximation"):
        header, max_px = to_fits_sip(w)
    dense_max, dense_rms = sip_error(w, header, step=4)
    assert max_px > 0.01  # tables of ~0.02 px with jumps are not a polynomial
    assert max_px >= header["SIPMXERR"]  # gwcs's own figure, on a coarser grid, is lower
    assert dense_max == pytest.approx(max_px, rel=0.2)  # the 8-px figure holds on a 4-px grid
    assert dense_rms < dense_max


def test_wcsaxes_plot(tmp_path):
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    w = example_wcs(chip=2)
    fig = plt.figure(figsize=(4, 3))
    ax = fig.add_subplot(projection=w)
    ax.imshow(np.zeros((2051, 4096)), origin="lower")
    ax.coords.grid(True)
    ax.coords[0].set_axislabel("RA")
    ax.coords[1].set_axislabel("Dec")
    ra0, dec0 = w(2047.5, 1025.0)
    ax.plot_coord(SkyCoord(ra0, dec0, unit="deg"), "r+")
    out = tmp_path / "wcsaxes.png"
    fig.savefig(out, dpi=50)
    plt.close(fig)
    assert out.stat().st_size > 1000
    # the axes' transform maps the world point back onto its pixel
    px = ax.get_transform("world").transform([[ra0, dec0]])
    data = ax.transData.inverted().transform(px)[0]
    np.testing.assert_allclose(data, (2047.5, 1025.0), atol=1e-3)


def _star_image(shape, x0, y0, sigma=1.5):
    y, x = np.mgrid[0:shape[0], 0:shape[1]].astype(float)
    return np.exp(-0.5 * ((x - x0) ** 2 + (y - y0) ** 2) / sigma**2)


def test_reproject_interp_onto_a_tan_grid():
    reproject = pytest.importorskip("reproject")
    shape = (200, 300)
    w = build_wcs("F606W", 1, POINTING, shape=shape, ltv=(-3700.0, -1800.0))  # a corner
    x0, y0 = 140.3, 90.7
    star = SkyCoord(*w(x0, y0), unit="deg")
    data = _star_image(shape, x0, y0)
    target = FitsWCS(naxis=2)
    target.wcs.ctype = ["RA---TAN", "DEC--TAN"]
    target.wcs.crval = [star.ra.deg, star.dec.deg]
    target.wcs.crpix = [101.0, 101.0]
    target.wcs.cdelt = [-0.04 / 3600, 0.04 / 3600]
    out, footprint = reproject.reproject_interp((data, w), target, shape_out=(201, 201))
    assert footprint[100, 100] == 1 and np.nanmax(out) > 0.5
    yy, xx = np.mgrid[0:201, 0:201]
    good = np.isfinite(out) & (np.hypot(xx - 100, yy - 100) < 8)
    cx = np.sum(out[good] * xx[good]) / np.sum(out[good])
    cy = np.sum(out[good] * yy[good]) / np.sum(out[good])
    assert np.hypot(cx - 100.0, cy - 100.0) < 0.05  # star lands on its sky position
    assert np.isnan(out[0, 0]) or footprint[0, 0] in (0, 1)


def test_photutils_sky_aperture_round_trip():
    photutils = pytest.importorskip("photutils.aperture")
    w = example_wcs(chip=2)
    x = np.array([2047.5, 10.0, 4000.0])
    y = np.array([1025.0, 20.0, 2040.0])
    sky = w.pixel_to_world(x, y)
    aperture = photutils.SkyCircularAperture(sky, r=0.4 * u.arcsec)
    pix = aperture.to_pixel(w)
    np.testing.assert_allclose(pix.positions, np.column_stack([x, y]), atol=1e-6)
    # photutils converts the radius with a local scale at the first position (raw UVIS
    # pixels are skewed and vary in size by ~1.5%): a WFC3/UVIS-like 39-40.5 mas/px
    assert 0.4 / 0.0405 < pix.r < 0.4 / 0.0390  # and it is a WFC3/UVIS-like 39-40 mas/px
    back = pix.to_sky(w)
    assert np.max(back.positions.separation(sky).to_value(u.arcsec)) < 1e-7
    # photutils scales the radius with a local, direction-dependent approximation of the
    # (skewed) pixel scale, so the radius itself comes back to ~0.1%, the positions exactly
    assert back.r.to_value(u.arcsec) == pytest.approx(0.4, rel=2e-3)


def test_fits_header_of_the_export_is_valid_fits():
    header, _ = to_fits_sip(example_wcs())
    hdu = fits.PrimaryHDU(header=header)
    hdu.verify("exception")


def test_sip_export_of_a_wcs_read_back_from_asdf(tmp_path):
    """No Python-side metadata needed: the scale is read from the transforms."""
    import wfc3gwcs

    sol = wfc3gwcs.bundled_solution("F606W", 1, source="paper")
    w = build_wcs("F606W", 1, POINTING, solution=sol)
    path = wfc3gwcs.save(w, tmp_path / "w.asdf")
    loaded = wfc3gwcs.load(path)
    del loaded.wfc3gwcs_meta  # restored by load; to_fits_sip must not need it
    header, max_px = to_fits_sip(loaded)
    assert max_px < 1e-5 and header["SIPDNERR"] == max_px


def test_fits_sip_export_of_the_released_solution_is_off_by_its_tables():
    """SIP cannot carry the look-up tables: the error is the tables' size (<= 0.21 px)."""
    header, max_px = to_fits_sip(example_wcs(chip=1))
    assert 0.01 < max_px < 0.25 and header["SIPDNERR"] == max_px
