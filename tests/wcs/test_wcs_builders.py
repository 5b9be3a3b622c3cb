"""Pure-function tests of the WCS builders: frames and transforms (the pointing room's are
``tests/pointing/test_pointing_builders.py``)."""

from __future__ import annotations

import astropy.units as u
import numpy as np
import pytest

from wfc3gwcs import distortion_model
from wfc3gwcs.wcs import FRAME_NAMES
from wfc3gwcs.wcs.frames import detector_frame, meta_frame, tangent_frame, world_frame
from wfc3gwcs.wcs.transforms import (
    check_image_geometry,
    detector_to_meta,
    image_bounding_box,
    image_mask,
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
