"""An aligned WCS keeps the fused fast path, also after save and load (issue 12, item 5)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from astropy.coordinates import SkyCoord
from gwcs import WCS

import wfc3gwcs
from wfc3gwcs.astrometry import tangent_coordinates
from wfc3gwcs.wcs import Pointing, build_wcs
from wfc3gwcs.wcs.fastwcs import FastWCS

POINTING = Pointing(201.6905864, -47.4764162, 149.75)


def _truth(wcs, x, y, matrix, shift):
    xi, eta = tangent_coordinates(wcs, x, y)
    xi2 = matrix[0, 0] * xi + matrix[0, 1] * eta + shift[0]
    eta2 = matrix[1, 0] * xi + matrix[1, 1] * eta + shift[1]
    ra, dec = wcs.get_transform("tangent", "world")(xi2, eta2)
    return SkyCoord(ra, dec, unit="deg")


@pytest.fixture(scope="module")
def aligned():
    """Both chips of one exposure, aligned (rscale) to an injected correction."""
    rng = np.random.default_rng(12)
    chips = [build_wcs("F606W", c, POINTING) for c in (1, 2)]
    t = math.radians(0.015)
    m = (1 + 2e-5) * np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])
    d = np.array([0.031, -0.052])
    xys, skies = [], []
    for w in chips:
        x, y = rng.uniform(5, 4090, 150), rng.uniform(5, 2045, 150)
        xys.append((x, y))
        skies.append(_truth(w, x, y, m, d))
    corrected, _ = wfc3gwcs.align(chips, xys, skies, fit="rscale")
    return chips, corrected


def _grid():
    x, y = np.meshgrid(np.linspace(-3.0, 4098.0, 37), np.linspace(-3.0, 2053.0, 23))
    return x.ravel(), y.ravel()


def _gwcs_forward(w, x, y):
    """gwcs's own evaluation, through the step transforms (no fused kernel)."""
    return WCS.__call__(w, x, y)


def _gwcs_inverse(w, ra, dec):
    return WCS.invert(w, ra, dec)


def test_aligned_wcs_is_fast_and_matches_gwcs(aligned):
    originals, corrected = aligned
    x, y = _grid()
    for orig, w in zip(originals, corrected, strict=True):
        assert isinstance(w, FastWCS)
        assert w._fast_plan() is not None
        ra, dec = w(x, y)
        ra_g, dec_g = _gwcs_forward(w, x, y)
        # Same NaN pattern (outside the image) and the same numbers inside, to rounding.
        np.testing.assert_array_equal(np.isnan(ra), np.isnan(ra_g))
        inside = np.isfinite(ra)
        assert inside.sum() > 0.8 * inside.size
        cosd = np.cos(np.radians(dec_g[inside]))
        err_mas = 3.6e6 * np.hypot((ra[inside] - ra_g[inside]) * cosd,
                                   dec[inside] - dec_g[inside])
        assert err_mas.max() < 1e-6
        # The fused kernel does evaluate the *corrected* parameters (not stale ones).
        ra0, dec0 = orig(x[inside], y[inside])
        moved = 3.6e6 * np.hypot((ra[inside] - ra0) * cosd, dec[inside] - dec0)
        assert moved.min() > 1.0
        xb, yb = w.invert(ra[inside], dec[inside])
        xg, yg = _gwcs_inverse(w, ra[inside], dec[inside])
        assert np.max(np.hypot(xb - xg, yb - yg)) < 1e-6
        assert np.max(np.hypot(xb - x[inside], yb - y[inside])) < 1e-6


@pytest.mark.parametrize("portable", [False, True])
def test_aligned_wcs_saved_and_loaded_is_fast_and_identical(aligned, tmp_path, portable):
    _, corrected = aligned
    x, y = _grid()
    # One WCS per file, and the attach form {label: WCS}.
    one = wfc3gwcs.save(corrected[0], tmp_path / "one.asdf", portable=portable)
    both = wfc3gwcs.save({"SCI,1": corrected[0], "SCI,2": corrected[1]},
                         tmp_path / "both.asdf", portable=portable)
    loaded_one = wfc3gwcs.load(one)
    loaded_both = wfc3gwcs.load(both)
    pairs = [(corrected[0], loaded_one), (corrected[0], loaded_both["SCI,1"]),
             (corrected[1], loaded_both["SCI,2"])]
    for w, back in pairs:
        assert isinstance(back, FastWCS)
        assert back._fast_plan() is not None
        ra, dec = w(x, y)
        ra_b, dec_b = back(x, y)
        np.testing.assert_array_equal(ra_b, ra)
        np.testing.assert_array_equal(dec_b, dec)
        inside = np.isfinite(ra)
        xb, yb = back.invert(ra[inside], dec[inside])
        xw, yw = w.invert(ra[inside], dec[inside])
        np.testing.assert_array_equal(xb, xw)
        np.testing.assert_array_equal(yb, yw)
