"""Pure-function tests of the pointing room: Pointing, the tangent plane and the sky
(``pointing/sky.py``), fit_pointing."""

from __future__ import annotations

import astropy.units as u
import numpy as np
import pytest
from astropy.coordinates import SkyCoord

from wfc3gwcs import distortion_model
from wfc3gwcs.conventions import PLATE_SCALE_MAS
from wfc3gwcs.pointing.fit import fit_pointing, mean_direction
from wfc3gwcs.pointing.pointing import REFERENCE_META, Pointing
from wfc3gwcs.pointing.sky import meta_to_tangent, tangent_to_world


def test_pointing_validates():
    with pytest.raises(ValueError, match="dec"):
        Pointing(10.0, 91.0)
    with pytest.raises(ValueError, match="finite"):
        Pointing(np.nan, 0.0)
    with pytest.raises(ValueError, match="> 0"):
        Pointing(0.0, 0.0, vafactor=0.0)
    p = Pointing(370.0, 10.0, -10.0, vafactor=1.0001, scale_ratio=0.9999)
    assert p.ra == pytest.approx(10.0) and p.orientation == pytest.approx(350.0)
    assert p.scale == pytest.approx(PLATE_SCALE_MAS * 1e-3 * 1.0001 * 0.9999, rel=1e-15)


def test_meta_to_tangent_scale_parity_and_orientation():
    """Meta +Y points at PA = orientation, +X at PA = orientation - 90 (det < 0), 39.773 mas."""
    p = Pointing(0.0, 0.0, 30.0, vafactor=1.0002)
    m = meta_to_tangent(p)
    x0, y0 = REFERENCE_META
    np.testing.assert_allclose(m(x0, y0), (0.0, 0.0), atol=1e-12)
    xi, eta = m(x0, y0 + 1.0)  # one pixel along +Y
    s = 0.039773 * 1.0002
    assert np.hypot(xi, eta) == pytest.approx(s, rel=1e-12)
    assert np.degrees(np.arctan2(xi, eta)) == pytest.approx(30.0, abs=1e-10)
    xi, eta = m(x0 + 1.0, y0)
    assert np.degrees(np.arctan2(xi, eta)) % 360 == pytest.approx(300.0, abs=1e-10)
    # analytic inverse
    np.testing.assert_allclose(m.inverse(*m(123.0, 4000.0)), (123.0, 4000.0), atol=1e-9)


def test_tangent_to_world_is_gnomonic_about_the_tangent_point():
    p = Pointing(201.69, -47.47)
    t = tangent_to_world(p)
    np.testing.assert_allclose(t(0.0, 0.0), (201.69, -47.47), atol=1e-12)
    ra, dec = t(0.0, 60.0)  # 60 arcsec north
    sep = SkyCoord(201.69, -47.47, unit="deg").separation(SkyCoord(ra, dec, unit="deg"))
    assert sep.to_value(u.arcsec) == pytest.approx(np.degrees(np.arctan(np.radians(60 / 3600)))
                                                   * 3600, rel=1e-10)
    assert ra == pytest.approx(201.69, abs=1e-10) and dec > -47.47
    ra, _ = t(10.0, 0.0)  # xi towards east = increasing RA
    assert ra > 201.69


def test_mean_direction_handles_ra_wrap():
    ra, dec = mean_direction(np.array([359.9, 0.1]), np.array([0.0, 0.0]))
    assert min(ra, 360 - ra) < 1e-9 and abs(dec) < 1e-12


def _synthetic(pointing, chips=(1, 2), step=256):
    y, x = np.mgrid[0:2051:step, 0:4096:step].astype(float)
    metas, skies = [], []
    for chip in chips:
        X, Y = distortion_model("F606W", chip)(x, y)
        metas.append((X, Y))
        skies.append(tangent_to_world(pointing)(*meta_to_tangent(pointing)(X, Y)))
    return metas, skies


@pytest.mark.parametrize("orientation, dec", [(0.0, 10.0), (149.8, -47.5), (270.0, 89.95)])
def test_fit_pointing_recovers_a_known_pointing(orientation, dec):
    truth = Pointing(201.7, dec, orientation, vafactor=1.00005, scale_ratio=1.0002)
    metas, skies = _synthetic(truth)
    fit = fit_pointing(metas, skies, vafactor=1.00005, labels=["SCI,1", "SCI,2"])
    p = fit.pointing
    sep = SkyCoord(p.ra, p.dec, unit="deg").separation(SkyCoord(truth.ra, truth.dec, unit="deg"))
    assert sep.to_value(u.arcsec) < 1e-8
    assert abs((p.orientation - orientation + 180) % 360 - 180) < 1e-9
    assert p.scale_ratio == pytest.approx(1.0002, rel=1e-11)
    assert fit.scale_offset == pytest.approx(2e-4, abs=1e-10)
    assert fit.rms_px < 1e-7 and fit.max_px < 1e-7
    assert set(fit.per_group) == {"SCI,1", "SCI,2"} and fit.n_points == sum(
        m[0].size for m in metas)


def test_fit_pointing_fixed_scale_keeps_39773_and_reports_the_misfit():
    truth = Pointing(30.0, 20.0, 45.0, scale_ratio=1.0003)
    metas, skies = _synthetic(truth)
    fit = fit_pointing(metas, skies, fix_scale=True)
    assert fit.fixed_scale
    assert fit.scale_mas == pytest.approx(PLATE_SCALE_MAS, rel=1e-14)
    assert fit.pointing.orientation == pytest.approx(45.0, abs=1e-6)
    # a 3e-4 scale error seen over +-2300 px from the reference is ~0.7 px at the corners
    assert 0.3 < fit.max_px < 1.0 and fit.rms_px > 0.1


def test_fit_pointing_refuses_too_few_points():
    with pytest.raises(ValueError, match="at least 3"):
        fit_pointing([(np.array([1.0, np.nan]), np.array([1.0, 2.0]))],
                     [(np.array([1.0, 2.0]), np.array([1.0, 2.0]))])
