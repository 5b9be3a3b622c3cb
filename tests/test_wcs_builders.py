"""Pure-function tests of the WCS builders: frames, transforms, Pointing, fit_pointing."""

from __future__ import annotations

import astropy.units as u
import numpy as np
import pytest
from astropy.coordinates import SkyCoord

from wfc3gwcs import distortion_model
from wfc3gwcs.conventions import PLATE_SCALE_MAS
from wfc3gwcs.pointing.fit import mean_direction
from wfc3gwcs.wcs import FRAME_NAMES, REFERENCE_META, Pointing, fit_pointing
from wfc3gwcs.wcs.frames import detector_frame, meta_frame, tangent_frame, world_frame
from wfc3gwcs.wcs.transforms import (
    check_image_geometry,
    detector_to_meta,
    image_bounding_box,
    image_mask,
    meta_to_tangent,
    tangent_to_world,
)


def test_frames_names_and_units():
    frames = [detector_frame(), meta_frame(), tangent_frame(), world_frame()]
    assert tuple(f.name for f in frames) == FRAME_NAMES
    assert detector_frame().unit == (u.pix, u.pix)
    assert meta_frame().axes_names == ("X", "Y")
    assert tangent_frame().unit == (u.arcsec, u.arcsec)
    assert world_frame().reference_frame.name == "icrs"


def test_check_image_geometry_accepts_full_chip_and_subarray():
    assert check_image_geometry((2051, 4096), (0, 0)) == ((2051, 4096), (0.0, 0.0))
    assert check_image_geometry((512, 512), (-3584, -1539)) == ((512, 512), (-3584.0, -1539.0))


@pytest.mark.parametrize("shape, ltv", [((2051, 4097), (0, 0)), ((512, 512), (10, 0)),
                                        ((512, 512), (-3585, 0)), ((0, 5), (0, 0))])
def test_check_image_geometry_refuses_off_chip(shape, ltv):
    with pytest.raises(ValueError, match=r"chip|positive"):
        check_image_geometry(shape, ltv)


def test_image_bounding_box_is_pixel_edges():
    assert image_bounding_box((10, 20)) == ((-0.5, 19.5), (-0.5, 9.5))


def test_image_mask_nans_both_coordinates():
    m = image_mask((10, 20))
    x, y = m(np.array([0.0, -0.5, 19.5, 19.6, 3.0, np.nan]),
             np.array([0.0, -0.5, 9.5, 3.0, 9.6, 1.0]))
    np.testing.assert_array_equal(x[:3], [0.0, -0.5, 19.5])
    np.testing.assert_array_equal(y[:3], [0.0, -0.5, 9.5])
    assert np.isnan(x[3:]).all() and np.isnan(y[3:]).all()


def test_detector_to_meta_applies_ltv_into_full_chip_pixels():
    """Image pixel (x, y) of a subarray with LTV is full-chip pixel (x - LTV1, y - LTV2)."""
    ltv = (-1000.0, -300.0)
    sub = detector_to_meta("F606W", 2, shape=(512, 600), ltv=ltv)
    full = distortion_model("F606W", 2)
    x, y = np.array([0.0, 10.5, 599.0]), np.array([0.0, 200.25, 511.0])
    np.testing.assert_allclose(sub(x, y), full(x + 1000.0, y + 300.0), rtol=0, atol=1e-12)


def test_detector_to_meta_inverse_exact_and_nan_outside_image():
    sub = detector_to_meta("F814W", 1, shape=(512, 600), ltv=(-1000.0, -300.0))
    # up to 1e-4 px from the edges (exactly on an edge, rounding may put it out)
    x, y = np.meshgrid(np.linspace(-0.4999, 599.4999, 31), np.linspace(-0.4999, 511.4999, 17))
    xi, yi = sub.inverse(*sub(x, y))
    assert max(np.abs(xi - x).max(), np.abs(yi - y).max()) < 1e-6
    # On the chip but off the subarray: both coordinates NaN.
    X, Y = distortion_model("F814W", 1)(np.array([900.0, 1300.0]), np.array([400.0, 900.0]))
    xo, yo = sub.inverse(X, Y)
    assert np.isnan(xo).all() and np.isnan(yo).all()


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
