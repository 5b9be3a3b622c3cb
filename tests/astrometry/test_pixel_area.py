"""Pixel area maps: analytic Jacobian vs finite differences, normalisation, field variation."""

from __future__ import annotations

import numpy as np
import pytest
from astropy.io import fits

import wfc3gwcs
from wfc3gwcs.astrometry import (
    PAM_REFERENCE_PIXEL,
    distortion_jacobian,
    pixel_area,
    pixel_area_map,
)
from wfc3gwcs.conventions import PLATE_SCALE_MAS
from wfc3gwcs.examples import example_solution_with_tables
from wfc3gwcs.models.lithographic import LithographicGrid


def finite_difference_jacobian(model, x, y, h):
    xp, yp = model(x + h, y)
    xm, ym = model(x - h, y)
    xu, yu = model(x, y + h)
    xd, yd = model(x, y - h)
    return (xp - xm) / (2 * h), (xu - xd) / (2 * h), (yp - ym) / (2 * h), (yu - yd) / (2 * h)


def away_from_nodes(x, y, chip, margin):
    """Points whose paper position is farther than ``margin`` from any table node or line."""
    g = LithographicGrid.for_chip(chip)
    xp, yp = x + 0.5, y + 0.5
    dx = np.min(np.abs(xp[:, None] - np.concatenate([g.x_nodes, g.x_edges])[None]), axis=1)
    dy = np.min(np.abs(yp[:, None] - np.concatenate([g.y_nodes, g.y_edges])[None]), axis=1)
    return (dx > margin) & (dy > margin)


@pytest.mark.parametrize("chip", [1, 2])
@pytest.mark.parametrize("tables", [False, True])
def test_jacobian_matches_finite_differences(rng, chip, tables):
    solution = example_solution_with_tables("F606W", chip) if tables else None
    model = wfc3gwcs.distortion_model("F606W", chip, solution=solution)
    x, y = rng.uniform(2, 4093, 400), rng.uniform(2, 2048, 400)
    h = 1e-3
    keep = away_from_nodes(x, y, chip, 3 * h)
    x, y = x[keep], y[keep]
    analytic = distortion_jacobian("F606W", chip, x, y, solution=solution)
    numeric = finite_difference_jacobian(model, x, y, h)
    for a, n in zip(analytic, numeric, strict=True):
        np.testing.assert_allclose(a, n, rtol=0, atol=2e-8)


def test_table_contribution_is_included(rng):
    """With non-zero tables the Jacobian changes by the table's own slope."""
    solution = example_solution_with_tables("F606W", 1, amplitude=0.05)
    x, y = rng.uniform(100, 4000, 200), rng.uniform(100, 1900, 200)
    with_t = distortion_jacobian("F606W", 1, x, y, solution=solution)
    without = distortion_jacobian("F606W", 1, x, y)
    diff = np.max(np.abs(with_t[0] - without[0]))
    # table steps of ~0.05 px over ~112 px cells: slopes ~1e-4..1e-3
    assert 1e-5 < diff < 5e-3
    a_t = pixel_area("F606W", 1, x, y, solution=solution)
    a_0 = pixel_area("F606W", 1, x, y)
    assert np.max(np.abs(a_t / a_0 - 1)) > 1e-5


def test_area_matches_the_sky_through_the_wcs():
    """arcsec^2 map = area of a pixel measured through the full gwcs WCS (tangent frame)."""
    pointing = wfc3gwcs.Pointing(201.69, -47.48, 149.75, vafactor=1.00002, scale_ratio=1.0001)
    w = wfc3gwcs.build_wcs("F606W", 2, pointing)
    x, y = np.array([10.0, 2000.0, 4080.0]), np.array([20.0, 1100.0, 2040.0])
    h = 0.01
    to_tan = w.get_transform("detector", "tangent")
    j = finite_difference_jacobian(to_tan, x, y, h)
    measured = np.abs(j[0] * j[3] - j[1] * j[2])
    ours = pixel_area("F606W", 2, x, y, units="arcsec2", vafactor=1.00002, scale_ratio=1.0001)
    np.testing.assert_allclose(ours, measured, rtol=1e-8)


def test_relative_normalisation_and_field_variation():
    m1 = pixel_area_map("F606W", 1, step=16)
    m2 = pixel_area_map("F606W", 2, step=16)
    chip, (rx, ry) = PAM_REFERENCE_PIXEL
    assert chip == 1
    assert pixel_area("F606W", 1, rx, ry, units="relative") == pytest.approx(1.0, abs=1e-12)
    both = np.concatenate([m1.ravel(), m2.ravel()])
    # The WFC3 handbook quotes ~7% over the UVIS field; this solution gives 7.4%
    # (max/min - 1), extremes in opposite corners of the mosaic.
    variation = both.max() / both.min() - 1
    assert 0.06 < variation < 0.085
    assert np.argmax(m1) == m1.shape[1] - 1  # chip[1], x = max, y = 0
    assert np.unravel_index(np.argmin(m2), m2.shape) == (m2.shape[0] - 1, 0)
    # arcsec^2 is relative x the reference area; the mean area is near 39.773 mas squared.
    a1 = pixel_area_map("F606W", 1, step=16, units="arcsec2")
    ref_area = a1 / m1
    np.testing.assert_allclose(ref_area, ref_area.flat[0], rtol=1e-12)
    assert np.mean(a1) == pytest.approx((PLATE_SCALE_MAS * 1e-3) ** 2, rel=0.03)


def test_map_shape_sampling_and_fits_file(tmp_path):
    m = pixel_area_map("F814W", 2, step=100)
    assert m.shape == (21, 41)
    assert m[3, 7] == pytest.approx(pixel_area("F814W", 2, 700.0, 300.0, units="relative"))
    path = tmp_path / "pam.fits"
    full = pixel_area_map("F814W", 2, step=1, path=str(path))
    assert full.shape == (2051, 4096)
    with fits.open(path) as hdul:
        h = hdul[0].header
        assert hdul[0].data.shape == (2051, 4096)
        np.testing.assert_allclose(hdul[0].data, full, rtol=1e-6)
        assert (h["FILTER"], h["CHIP"], h["CCDCHIP"], h["PAMNORM"]) == ("F814W", 2, 1,
                                                                        "relative")
        assert (h["PAMREFX"], h["PAMREFY"]) == (2072.0, 2046.0)
    with pytest.raises(OSError):
        pixel_area_map("F814W", 2, step=50, path=str(path))


def test_bad_arguments():
    with pytest.raises(ValueError, match="units must be"):
        pixel_area("F606W", 1, 1.0, 1.0, units="sr")
    with pytest.raises(ValueError, match="step must be"):
        pixel_area_map("F606W", 1, step=0)
    with pytest.raises(ValueError, match="no solution for filter"):
        pixel_area_map("F999W", 1)
    with pytest.raises(ValueError, match="solution is for F606W chip 1"):
        distortion_jacobian("F606W", 2, 1.0, 1.0,
                            solution=wfc3gwcs.bundled_solution("F606W", 1))


def test_subarray_slice_of_the_full_map():
    """The docstring's slicing rule: a subarray's areas through its own WCS."""
    ltv = (-1200.0, -300.0)
    shape = (512, 512)
    w = wfc3gwcs.build_wcs("F606W", 1, wfc3gwcs.Pointing(201.69, -47.48, 149.75),
                           shape=shape, ltv=ltv)
    full = pixel_area_map("F606W", 1, units="arcsec2")
    sub = full[300:300 + 512, 1200:1200 + 512]
    xi, yi = np.array([0.0, 100.0, 511.0]), np.array([0.0, 400.0, 511.0])
    j = finite_difference_jacobian(w.get_transform("detector", "tangent"), xi, yi, 0.01)
    measured = np.abs(j[0] * j[3] - j[1] * j[2])
    np.testing.assert_allclose(sub[yi.astype(int), xi.astype(int)], measured, rtol=1e-8)
