"""tweakwcs.align_wcs on this package's WCSs, with the real library (issue 12, item 8)."""

import numpy as np
import tweakwcs  # a test dependency (and the optional "tweak" extra)
from astropy.table import Table

from wfc3gwcs.astrometry.tweak import WFC3GWCSCorrector
from wfc3gwcs.examples import example_wcs
from wfc3gwcs.wcs import Pointing, build_wcs

RA, DEC = 201.6905864, -47.4764162


def _stars(rng, n=400):
    # a field of stars within ~60 arcsec of the pointing
    r = 60.0 / 3600.0 * np.sqrt(rng.uniform(0, 1, n))
    phi = rng.uniform(0, 2 * np.pi, n)
    return RA + r * np.cos(phi) / np.cos(np.deg2rad(DEC)), DEC + r * np.sin(phi)


def test_corrector_is_a_tweakwcs_corrector_with_our_tangent_plane():
    w = example_wcs("F606W", 1)
    corr = WFC3GWCSCorrector(w)
    assert isinstance(corr, tweakwcs.correctors.WCSCorrector)
    assert isinstance(corr, WFC3GWCSCorrector)
    x, y = np.array([100.0, 2000.0]), np.array([300.0, 1500.0])
    xi, eta = corr.det_to_tanp(x, y)
    np.testing.assert_allclose(corr.tanp_to_det(xi, eta), (x, y), atol=1e-6)
    ra, dec = corr.det_to_world(x, y)
    np.testing.assert_allclose(corr.world_to_tanp(ra, dec), (xi, eta), atol=1e-9)


def test_align_wcs_recovers_a_pointing_error_between_two_exposures(rng):
    ra, dec = _stars(rng)
    truth = {c: build_wcs("F606W", c, Pointing(RA, DEC, 149.75)) for c in (1, 2)}
    # the second chip's WCS is off by 0.4 arcsec and 0.01 deg of roll
    wrong = build_wcs("F606W", 2, Pointing(RA + 0.4 / 3600 / np.cos(np.deg2rad(DEC)),
                                           DEC - 0.2 / 3600, 149.76))
    cats = {}
    for c, w in truth.items():
        x, y = w.invert(ra, dec)
        ok = np.isfinite(x) & np.isfinite(y)
        cats[c] = Table({"x": x[ok], "y": y[ok]})
    ref = WFC3GWCSCorrector(truth[1], meta={"catalog": cats[1], "name": "chip1"})
    moving = WFC3GWCSCorrector(wrong, meta={"catalog": cats[2], "name": "chip2"})
    # the two chips share no stars: align both to the sky catalog
    refcat = Table({"RA": ra, "DEC": dec})
    tweakwcs.align_wcs([ref, moving], refcat=refcat, fitgeom="rscale", nclip=3)
    assert moving.meta["fit_info"]["status"] == "SUCCESS"
    got_ra, got_dec = moving.wcs(cats[2]["x"], cats[2]["y"])
    want_ra, want_dec = truth[2](cats[2]["x"], cats[2]["y"])
    err_mas = np.hypot((got_ra - want_ra) * np.cos(np.deg2rad(DEC)), got_dec - want_dec) * 3.6e6
    before = np.hypot(*(np.array(wrong(cats[2]["x"], cats[2]["y"]))
                        - np.array([want_ra, want_dec]))) * 3.6e6
    assert before.max() > 100  # the error was real (0.4")
    assert err_mas.max() < 1.0  # and is gone (below 1 mas)
    # the corrected WCS is still this package's fast WCS
    assert type(moving.wcs).__name__ == "FastWCS" and moving.wcs._fast_plan() is not None
