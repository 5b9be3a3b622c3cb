"""align_exposures: 6 dithered exposures with 0.5" pointing errors, a Gaia-like catalog."""

from __future__ import annotations

import astropy.units as u
import numpy as np
import pytest
from astropy.coordinates import SkyCoord
from astropy.table import Table

import wfc3gwcs
from wfc3gwcs.wcs import Pointing, build_wcs

RA0, DEC0, PA = 201.69, -47.48, 149.75
EPOCH, REF_EPOCH = 2010.04, 2016.0


def _exposure(pointing):
    return {f"SCI,{c}": build_wcs("F606W", c, pointing) for c in (1, 2)}


def _sky_rms_mas(a: dict, b: dict) -> float:
    """Rms sky distance between two exposures' WCSs on a grid over both chips, mas."""
    y, x = np.mgrid[0:2051:101, 0:4096:101].astype(float)
    d = []
    for label in a:
        s1 = SkyCoord(*a[label](x, y), unit="deg")
        s2 = SkyCoord(*b[label](x, y), unit="deg")
        d.append(s1.separation(s2).to_value("mas").ravel())
    d = np.concatenate(d)
    return float(np.sqrt(np.mean(d**2)))


@pytest.fixture(scope="module")
def simulation():
    rng = np.random.default_rng(6)
    n = 1500
    # Gaia-like stars over ~4' around the field, with proper motions (mas/yr)
    ra = RA0 + rng.uniform(-2.5, 2.5, n) / 60 / np.cos(np.radians(DEC0))
    dec = DEC0 + rng.uniform(-2.5, 2.5, n) / 60
    pmra, pmdec = rng.normal(-3, 4, n), rng.normal(-6, 4, n)
    truth_ref = SkyCoord(ra=ra * u.deg, dec=dec * u.deg, pm_ra_cosdec=pmra * u.mas / u.yr,
                         pm_dec=pmdec * u.mas / u.yr,
                         obstime=wfc3gwcs.astrometry.joint._to_time(REF_EPOCH))
    true_now = wfc3gwcs.astrometry.joint.reference_at_epoch(truth_ref, EPOCH)
    noise = 1.0 / 3.6e6  # 1 mas in degrees
    gaia = Table({"ra": ra + rng.normal(0, noise, n) / np.cos(np.radians(dec)),
                  "dec": dec + rng.normal(0, noise, n), "pmra": pmra, "pmdec": pmdec})
    truths, guesses, catalogs = [], [], []
    for k in range(6):
        dra, ddec = rng.uniform(-20, 20, 2) / 3600  # dithers of up to 20"
        true_p = Pointing(RA0 + dra / np.cos(np.radians(DEC0)), DEC0 + ddec, PA + 0.01 * k)
        err = rng.normal(0, 0.5, 2) / 3600  # 0.5" pointing errors
        guess_p = true_p.replace(ra=true_p.ra + err[0] / np.cos(np.radians(DEC0)),
                                 dec=true_p.dec + err[1],
                                 orientation=true_p.orientation + rng.normal(0, 0.003))
        truth, guess = _exposure(true_p), _exposure(guess_p)
        cat = {}
        for label, w in truth.items():
            x, y = w.invert(true_now.ra.deg, true_now.dec.deg)
            on = np.isfinite(x) & np.isfinite(y)
            sel = np.flatnonzero(on)[rng.permutation(on.sum())[:250]]  # not all detected
            cat[label] = (x[sel] + rng.normal(0, 0.01, sel.size),
                          y[sel] + rng.normal(0, 0.01, sel.size))
        truths.append(truth)
        guesses.append(guess)
        catalogs.append(cat)
    return truths, guesses, catalogs, gaia


def test_six_exposures_recovered_to_a_gaia_like_catalog(simulation):
    truths, guesses, catalogs, gaia = simulation
    before = [_sky_rms_mas(g, t) for g, t in zip(guesses, truths, strict=True)]
    assert min(before) > 100  # the pointing errors are really there
    aligned, reports = wfc3gwcs.align_exposures(guesses, catalogs, reference=gaia,
                                                epochs=[EPOCH] * 6, fit="rscale")
    for a, t, r in zip(aligned, truths, reports, strict=True):
        assert _sky_rms_mas(a, t) <= 0.3
        assert r.fit.n_used >= 200 and r.fit.rms_mas < 3
        assert set(r.fit.uncertainties) == set(r.fit.parameters)
        assert r.fit.uncertainties["shift_xi_mas"] < 0.3
    assert guesses[0]["SCI,1"] is not aligned[0]["SCI,1"]  # inputs untouched
    assert _sky_rms_mas(guesses[0], truths[0]) == before[0]


def test_proper_motions_matter(simulation):
    truths, guesses, catalogs, gaia = simulation
    still = Table({"ra": gaia["ra"], "dec": gaia["dec"]})  # positions at 2016, no motions
    aligned, _ = wfc3gwcs.align_exposures(guesses[:2], catalogs[:2], reference=still)
    assert _sky_rms_mas(aligned[0], truths[0]) > 1.0  # 6 yr of ~7 mas/yr motions
    with pytest.raises(ValueError, match="epochs"):
        wfc3gwcs.align_exposures(guesses[:2], catalogs[:2], reference=gaia)


def test_relative_alignment_without_reference(simulation):
    truths, guesses, catalogs, _ = simulation
    aligned, reports = wfc3gwcs.align_exposures(guesses, catalogs, fit="rscale")
    assert reports[0].fit is None
    # relative: each exposure agrees with exposure 0 as the truths agree with each other
    for k in range(1, 6):
        offsets = []
        for label in ("SCI,1", "SCI,2"):
            x, y = np.array([500.0, 3500.0, 2000.0]), np.array([300.0, 1700.0, 1000.0])
            # a sky point seen by exposure k: where exposure 0 sees it, truth vs aligned
            ra, dec = truths[k][label](x, y)
            x0t, y0t = truths[0][label].invert(ra, dec)
            ra_a, dec_a = aligned[k][label](x, y)
            x0a, y0a = aligned[0][label].invert(ra_a, dec_a)
            ok = np.isfinite(x0t) & np.isfinite(x0a)
            offsets.append(np.hypot(x0t - x0a, y0t - y0a)[ok])
        assert np.max(np.concatenate(offsets)) < 0.02  # pixels


def test_report_is_the_whole_correction(simulation):
    """The reported shift is the total one (all passes), close to the pointing error put in."""
    truths, guesses, catalogs, gaia = simulation
    _, reports = wfc3gwcs.align_exposures(guesses[:1], catalogs[:1], reference=gaia,
                                          epochs=[EPOCH], fit="shift", passes=3)
    ra_g, dec_g = guesses[0]["SCI,1"](2048.0, 1025.0)
    ra_t, dec_t = truths[0]["SCI,1"](2048.0, 1025.0)
    east, north = SkyCoord(ra_g, dec_g, unit="deg").spherical_offsets_to(
        SkyCoord(ra_t, dec_t, unit="deg"))
    p = reports[0].fit.parameters
    # xi is east, eta north, in the tangent plane: the shift moves the guess onto the truth
    assert abs(p["shift_xi_mas"] - east.to_value("mas")) < 20  # rotation error ~ 10 mas
    assert abs(p["shift_eta_mas"] - north.to_value("mas")) < 20
    assert np.hypot(p["shift_xi_mas"], p["shift_eta_mas"]) > 100


@pytest.mark.parametrize("scheduler", ["threads", "processes"])
def test_alignment_to_a_reference_on_other_schedulers_is_the_same(simulation, scheduler):
    """Issue 27: with a reference each exposure is fitted alone, wherever it runs."""
    _, guesses, catalogs, gaia = simulation
    here, reports = wfc3gwcs.align_exposures(guesses[:3], catalogs[:3], reference=gaia,
                                             epochs=[EPOCH] * 3)
    there, reports2 = wfc3gwcs.align_exposures(guesses[:3], catalogs[:3], reference=gaia,
                                               epochs=[EPOCH] * 3, scheduler=scheduler,
                                               jobs=2)
    for a, b, r1, r2 in zip(here, there, reports, reports2, strict=True):
        assert r1.fit.parameters == r2.fit.parameters
        assert _sky_rms_mas(a, b) == 0.0
