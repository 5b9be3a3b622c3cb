"""Alignment of one exposure to reference positions: exact recovery, clipping, refusals."""

from __future__ import annotations

import math

import astropy.units as u
import numpy as np
import pytest
from astropy.coordinates import SkyCoord

from wfc3gwcs.astrometry import align, crossmatch, match_to_catalog, tangent_coordinates
from wfc3gwcs.examples import example_wcs
from wfc3gwcs.wcs import Pointing, build_wcs

POINTING = Pointing(201.6905864, -47.4764162, 149.75)


@pytest.fixture(scope="module")
def exposure():
    """Both chips of one exposure, sharing one pointing."""
    return [build_wcs("F606W", c, POINTING) for c in (1, 2)]


def stars(rng, n=200):
    return rng.uniform(5, 4090, n), rng.uniform(5, 2045, n)


def truth_sky(wcs, x, y, matrix, shift_arcsec):
    """Sky positions after applying a known tangent-plane correction (independent path)."""
    xi, eta = tangent_coordinates(wcs, x, y)
    xi2 = matrix[0, 0] * xi + matrix[0, 1] * eta + shift_arcsec[0]
    eta2 = matrix[1, 0] * xi + matrix[1, 1] * eta + shift_arcsec[1]
    ra, dec = wcs.get_transform("tangent", "world")(xi2, eta2)
    return SkyCoord(ra, dec, unit="deg")


def rot_scale(rot_deg, scale):
    t = math.radians(rot_deg)
    return scale * np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])


@pytest.mark.parametrize("fit", ["shift", "rscale", "general"])
def test_recovers_injected_correction_exactly(exposure, rng, fit):
    if fit == "shift":
        m = np.eye(2)
    elif fit == "rscale":
        m = rot_scale(0.02, 1 + 3e-5)
    else:
        m = rot_scale(-0.01, 1 - 2e-5) @ np.array([[1.0, 4e-5], [0.0, 1.0 + 1e-5]])
    d = np.array([0.0412, -0.0275])  # arcsec
    xys, skies = [], []
    for w in exposure:
        x, y = stars(rng)
        xys.append((x, y))
        skies.append(truth_sky(w, x, y, m, d))
    corrected, report = align(exposure, xys, skies, fit=fit)
    np.testing.assert_allclose(report.matrix, m, rtol=0, atol=1e-11)
    np.testing.assert_allclose(report.shift, d, rtol=0, atol=1e-9)
    assert report.n_used == 400 and report.n_rejected == 0
    assert report.rms_mas < 1e-5
    assert report.parameters["shift_xi_mas"] == pytest.approx(41.2, abs=1e-6)
    if fit == "rscale":
        assert report.parameters["rotation_deg"] == pytest.approx(0.02, abs=1e-9)
        assert report.parameters["scale"] == pytest.approx(1 + 3e-5, abs=1e-12)
    # The corrected WCSs put every star on its reference position, and invert exactly.
    for w, (x, y), sky in zip(corrected, xys, skies, strict=True):
        sep = w.pixel_to_world(x, y).separation(sky).to_value(u.mas)
        assert sep.max() < 1e-5
        xb, yb = w.world_to_pixel(sky)
        assert np.max(np.hypot(xb - x, yb - y)) < 1e-6
        assert w.wfc3gwcs_meta["alignment"]["fit"] == fit
    # The inputs are untouched.
    xi0, _ = tangent_coordinates(exposure[0], 1000.0, 1000.0)
    xi1, _ = tangent_coordinates(corrected[0], 1000.0, 1000.0)
    assert abs(xi1 - xi0) > 1e-3


def test_rscale_recovers_a_changed_pointing(exposure, rng):
    """Truth from a different Pointing (rotated, rescaled, shifted tangent point)."""
    p = POINTING.replace(orientation=POINTING.orientation + 0.01, scale_ratio=1 + 2e-5,
                         dec=POINTING.dec + 0.5 / 3600)
    truth = [build_wcs("F606W", c, p) for c in (1, 2)]
    xys = [stars(rng) for _ in truth]
    skies = [t.pixel_to_world(*xy) for t, xy in zip(truth, xys, strict=True)]
    corrected, report = align(exposure, xys, skies, fit="rscale")
    assert report.n_rejected == 0  # second-order projection residue is not clipped
    # orientation +0.01 deg: position angles grow, so the rotation (east -> north) is -0.01.
    assert report.parameters["rotation_deg"] == pytest.approx(-0.01, abs=2e-6)
    assert report.parameters["scale"] == pytest.approx(1 + 2e-5, abs=1e-8)
    assert report.rms_px < 1e-4
    for w, t in zip(corrected, truth, strict=True):
        gx, gy = np.meshgrid(np.linspace(0, 4095, 9), np.linspace(0, 2050, 5))
        sep = w.pixel_to_world(gx, gy).separation(t.pixel_to_world(gx, gy))
        assert sep.to_value(u.mas).max() < 0.01


def test_single_wcs_and_clipping_of_outliers(rng):
    w = example_wcs("F606W", 1)
    x, y = stars(rng, 300)
    d = np.array([0.012, 0.034])
    sky = truth_sky(w, x, y, np.eye(2), d)
    noise = 1.0  # mas, per coordinate
    ra = sky.ra.deg + rng.normal(0, noise, x.size) / 3.6e6 / np.cos(sky.dec.rad)
    dec = sky.dec.deg + rng.normal(0, noise, x.size) / 3.6e6
    bad = np.zeros(x.size, bool)
    bad[rng.choice(x.size, 20, replace=False)] = True
    dec[bad] += 0.3 / 3600  # 300 mas off
    corrected, report = align(w, (x, y), (ra, dec), fit="shift", sigma=4.0)
    assert not report.used[0][bad].any()  # every outlier rejected
    assert report.n_used >= 270 and report.n_rejected <= 30
    # Recovered within 4 sigma of the reported uncertainty, which is ~ noise / sqrt(n).
    for name, true in (("shift_xi_mas", 12.0), ("shift_eta_mas", 34.0)):
        err = report.uncertainties[name]
        assert 0.7 * noise / math.sqrt(280) < err < 1.4 * noise / math.sqrt(270)
        assert abs(report.parameters[name] - true) < 4 * err
    assert 1.2 < report.rms_mas < 1.65  # 2-D rms of 1-mas-per-axis noise is sqrt(2)
    # Detector residuals: the same vectors' lengths, converted at ~39.77 mas per pixel.
    rx_px, ry_px = report.residuals_px[0]
    rx_mas, ry_mas = report.residuals_mas[0]
    ratio = np.hypot(rx_mas, ry_mas) / np.hypot(rx_px, ry_px)
    assert np.all(np.abs(ratio[report.used[0]] / 39.773 - 1) < 0.06)  # local scale and skew
    assert isinstance(corrected, type(w))


def test_accepts_n_by_2_arrays(rng):
    w = example_wcs("F606W", 2)
    x, y = stars(rng, 50)
    sky = truth_sky(w, x, y, np.eye(2), np.array([0.01, 0.0]))
    radec = np.column_stack([sky.ra.deg, sky.dec.deg])
    _, report = align(w, np.column_stack([x, y]), radec, fit="shift")
    assert report.parameters["shift_xi_mas"] == pytest.approx(10.0, abs=1e-6)


def test_refuses_too_few_matches(rng):
    w = example_wcs("F606W", 1)
    x, y = stars(rng, 5)
    sky = w.pixel_to_world(x, y)
    with pytest.raises(ValueError, match=r"needs at least 6 matched stars.*got 5"):
        align(w, (x, y), sky, fit="general")
    with pytest.raises(ValueError, match=r"needs at least 3 matched stars.*got 2"):
        align(w, (x[:2], y[:2]), sky[:2], fit="shift")
    # Off-image positions do not count.
    xo = x.copy()
    xo[:3] = 5000.0
    with pytest.raises(ValueError, match=r"got 2 \(of 5 given"):
        align(w, (xo, y), sky, fit="rscale")


def test_refuses_bad_inputs(exposure, rng):
    x, y = stars(rng, 10)
    sky = exposure[0].pixel_to_world(x, y)
    with pytest.raises(ValueError, match="fit must be one of"):
        align(exposure[0], (x, y), sky, fit="affine")
    with pytest.raises(ValueError, match="10 pixel positions but 9 reference"):
        align(exposure[0], (x, y), sky[:9])
    with pytest.raises(ValueError, match="one xy and one radec per WCS"):
        align(exposure, [(x, y)], [sky])
    other = build_wcs("F606W", 2, POINTING.replace(orientation=10.0))
    with pytest.raises(ValueError, match="does not share the tangent plane"):
        align([exposure[0], other], [(x, y), (x, y)], [sky, sky])
    # Two distinct positions cannot fix the 6 parameters of a general affine.
    xd, yd = np.repeat([500.0, 3000.0], 5), np.repeat([400.0, 1600.0], 5)
    with pytest.raises(ValueError, match="degenerate"):
        align(exposure[0], (xd, yd), exposure[0].pixel_to_world(xd, yd), fit="general")


def test_crossmatch_finds_pairs_through_an_offset(rng):
    w = example_wcs("F606W", 1)
    x, y = stars(rng, 150)
    true = w.pixel_to_world(x, y)
    # Catalog: the stars moved by a pointing error of (1.5, -2.0) arcsec in the tangent
    # plane, shuffled, 30 of them missing and 40 unrelated entries added.
    keep = rng.permutation(x.size)[:120]
    shifted = truth_sky(w, x[keep], y[keep], np.eye(2), np.array([1.5, -2.0]))
    extra = w.pixel_to_world(*stars(rng, 40))
    catalog = SkyCoord(np.concatenate([shifted.ra.deg, extra.ra.deg]),
                       np.concatenate([shifted.dec.deg, extra.dec.deg]), unit="deg")
    m = crossmatch(true, catalog, max_separation=0.05 * u.arcsec, search_radius=5 * u.arcsec)
    # East/north offsets at the stars differ from the tangent-plane shift by ~1e-3 arcsec.
    assert m.offset.to_value(u.arcsec) == pytest.approx([1.5, -2.0], abs=5e-3)
    assert len(m) == 120
    np.testing.assert_array_equal(keep[m.catalog_index], m.index)
    assert len(set(m.catalog_index.tolist())) == len(m)
    # Without the offset search nothing is within 0.05 arcsec.
    assert len(crossmatch(true, catalog, max_separation=0.05 * u.arcsec)) == 0
    # Through the WCS, then aligned: the pointing error is recovered.
    m2 = match_to_catalog(w, x, y, catalog, max_separation=0.05 * u.arcsec,
                          search_radius=5 * u.arcsec)
    assert len(m2) == 120
    _, report = align(w, (x[m2.index], y[m2.index]), catalog[m2.catalog_index], fit="rscale")
    assert math.hypot(report.parameters["shift_xi_mas"],
                      report.parameters["shift_eta_mas"]) == pytest.approx(2500.0, abs=1.0)
    assert report.parameters["shift_xi_mas"] == pytest.approx(1500.0, abs=1e-6)
    assert report.parameters["shift_eta_mas"] == pytest.approx(-2000.0, abs=1e-6)
    assert report.rms_mas < 1e-5


def test_exposure_from_the_real_header_with_dict_inputs(rng):
    from wfc3gwcs.wcs import bundled_exposure_path, wcs_from_exposure

    exposure = wcs_from_exposure(bundled_exposure_path())
    d = np.array([0.02, 0.01])
    xy, sky = {}, {}
    for label, w in exposure.wcs.items():
        x, y = stars(rng, 60)
        xy[label], sky[label] = (x, y), truth_sky(w, x, y, np.eye(2), d)
    corrected, report = align(exposure, xy, sky, fit="shift")
    assert len(corrected) == 2 and report.n_used == 120
    np.testing.assert_allclose(report.shift, d, atol=1e-9)
    # only one chip, by label
    only, rep1 = align(exposure, {"SCI,2": xy["SCI,2"]}, {"SCI,2": sky["SCI,2"]}, fit="shift")
    assert len(only) == 1 and rep1.n_used == 60
    with pytest.raises(ValueError, match="dicts with the same keys"):
        align(exposure, {"SCI,3": xy["SCI,2"]}, {"SCI,3": sky["SCI,2"]})


def test_reported_uncertainties_match_the_scatter_of_repeated_fits(exposure):
    """Monte Carlo: the std of fitted parameters over noise realisations is what is reported."""
    rng = np.random.default_rng(7)
    xys = [stars(rng, 80) for _ in exposure]
    base = [tangent_coordinates(w, *xy) for w, xy in zip(exposure, xys, strict=True)]
    fits, reported = [], []
    for _ in range(40):
        skies = []
        for w, (xi, eta) in zip(exposure, base, strict=True):
            n = xi.size
            ra, dec = w.get_transform("tangent", "world")(xi + rng.normal(0, 2e-3, n),
                                                          eta + rng.normal(0, 2e-3, n))
            skies.append(SkyCoord(ra, dec, unit="deg"))
        _, rep = align(exposure, xys, skies, fit="rscale", sigma=10.0)
        fits.append([rep.parameters[k] for k in ("rotation_deg", "scale", "shift_xi_mas")])
        reported.append([rep.uncertainties[k] for k in ("rotation_deg", "scale",
                                                        "shift_xi_mas")])
    scatter = np.std(fits, axis=0, ddof=1)
    mean_reported = np.mean(reported, axis=0)
    # 40 realisations: the sample std is good to ~11 % (1 sigma)
    np.testing.assert_allclose(scatter / mean_reported, 1.0, atol=0.35)
