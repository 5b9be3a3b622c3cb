"""build_wcs: APE 14 round trips, bounding box, exact inverses (no numerical inverse)."""

from __future__ import annotations

import numpy as np
import pytest
from gwcs import WCS

from wfc3gwcs.examples import example_wcs
from wfc3gwcs.wcs import FRAME_NAMES, Pointing, build_wcs


def _grid(step=97, shape=(2051, 4096)):
    y, x = np.mgrid[0:shape[0]:step, 0:shape[1]:step].astype(float)
    # include the last pixel centres and points just inside the outer edges
    x = np.concatenate([x.ravel(), [shape[1] - 1.0, -0.4999, shape[1] - 0.5001]])
    y = np.concatenate([y.ravel(), [shape[0] - 1.0, -0.4999, shape[0] - 0.5001]])
    return x, y


@pytest.fixture
def no_numerical_inverse(monkeypatch):
    """Make any use of gwcs's numerical inverse fail loudly."""
    def boom(*args, **kwargs):
        raise AssertionError("gwcs numerical_inverse was used")
    monkeypatch.setattr(WCS, "numerical_inverse", boom)
    monkeypatch.setattr(WCS, "_numerical_inverse", boom)


def test_frames_and_metadata():
    w = example_wcs()
    assert tuple(w.available_frames) == FRAME_NAMES
    assert w.bounding_box.bounding_box() == ((-0.5, 4095.5), (-0.5, 2050.5))
    assert w.pixel_shape == (4096, 2051)
    assert w.wfc3gwcs_meta["filter"] == "F606W" and w.wfc3gwcs_meta["chip"] == 1
    assert w.meta.name == "meta"  # gwcs's frame access is not shadowed by our metadata


@pytest.mark.parametrize("roll", [0.0, 35.0, 90.0, 180.0, 270.0])
@pytest.mark.parametrize("chip", [1, 2])
def test_ape14_round_trip_all_rolls(roll, chip, no_numerical_inverse):
    w = build_wcs("F606W", chip, Pointing(201.69, -47.48, roll, vafactor=1.0001))
    x, y = _grid()
    sky = w.pixel_to_world(x, y)
    assert np.isfinite(sky.ra.deg).all()
    xi, yi = w.world_to_pixel(sky)
    assert np.isfinite(xi).all() and np.isfinite(yi).all()
    assert max(np.abs(xi - x).max(), np.abs(yi - y).max()) < 1e-6


@pytest.mark.parametrize("roll", [0.0, 35.0, 90.0, 180.0, 270.0])
@pytest.mark.parametrize("chip", [1, 2])
@pytest.mark.parametrize("dec", [89.5, -89.5])
def test_ape14_round_trip_near_the_pole(roll, chip, dec, no_numerical_inverse):
    """30 arcmin from the pole: RA spans several degrees across the chip."""
    w = build_wcs("F606W", chip, Pointing(10.0, dec, roll))
    x, y = _grid()
    sky = w.pixel_to_world(x, y)
    assert np.ptp(sky.ra.deg) > 2.0
    xi, yi = w.world_to_pixel(sky)
    assert max(np.abs(xi - x).max(), np.abs(yi - y).max()) < 1e-6


@pytest.mark.parametrize("roll", [0.0, 90.0, 270.0])
def test_backward_transform_exact_with_the_pole_in_the_field(roll):
    """Tangent point 36 arcsec from the pole: the pole lies on the image.

    gwcs's ``world_to_pixel`` pre-filters world coordinates with a per-axis box around the
    corners' (ra, dec), which wrongly rejects pixels this close to the pole (see
    docs/wcs.md); the pipeline's own inverse is exact there.
    """
    w = build_wcs("F606W", 2, Pointing(10.0, 89.99, roll))
    x, y = _grid()
    ra, dec = w(x, y)
    assert dec.max() > 89.999
    xi, yi = w.backward_transform(ra, dec)
    assert max(np.abs(xi - x).max(), np.abs(yi - y).max()) < 1e-6


def test_nan_outside_both_coordinates_both_directions(no_numerical_inverse):
    w = example_wcs(chip=2)
    ra, dec = w(np.array([-0.6, 100.0, 4095.6, 100.0]), np.array([100.0, -0.6, 100.0, 2050.6]))
    assert np.isnan(ra).all() and np.isnan(dec).all()
    # sky positions just off the image: both pixel coordinates NaN
    X, Y = w.get_transform("detector", "meta")(np.array([0.0, 100.0]), np.array([100.0, 0.0]))
    X, Y = X - np.array([2.0, 0.0]), Y - np.array([0.0, 2.0])  # 2 px off the chip in x, in y
    ra, dec = w.get_transform("meta", "world")(X, Y)
    assert np.isfinite(ra).all() and np.isfinite(dec).all()
    x, y = w.invert(ra, dec)
    assert np.isnan(x).all() and np.isnan(y).all()


def test_subarray_offsets_into_full_chip(no_numerical_inverse):
    p = Pointing(201.69, -47.48, 149.75)
    full = build_wcs("F606W", 1, p)
    sub = build_wcs("F606W", 1, p, shape=(512, 1024), ltv=(-2000.0, -1200.0))
    x, y = _grid(step=31, shape=(512, 1024))
    np.testing.assert_allclose(np.array(sub(x, y)), np.array(full(x + 2000.0, y + 1200.0)),
                               rtol=0, atol=1e-12)
    assert sub.bounding_box.bounding_box() == ((-0.5, 1023.5), (-0.5, 511.5))
    xi, yi = sub.world_to_pixel(sub.pixel_to_world(x, y))
    assert max(np.abs(xi - x).max(), np.abs(yi - y).max()) < 1e-6
    # a sky position on the chip but off the subarray is NaN in both coordinates
    xo, yo = sub.invert(*full(100.0, 100.0))
    assert np.isnan(xo) and np.isnan(yo)


def test_two_chips_share_the_meta_frame():
    """Chip[2] lands about 2073 px above chip[1] in the meta frame (Sect. 5.1)."""
    X1, Y1 = example_wcs(chip=1).get_transform("detector", "meta")(2047.5, 1023.5)
    X2, Y2 = example_wcs(chip=2).get_transform("detector", "meta")(2047.5, 1023.5)
    assert Y2 - Y1 == pytest.approx(2073.4, abs=0.5) and abs(X2 - X1) < 5


def test_build_wcs_refuses_bad_inputs():
    with pytest.raises(ValueError, match="F502N"):
        build_wcs("F502N", 1, Pointing(0.0, 0.0))
    with pytest.raises(ValueError, match="chip"):
        build_wcs("F606W", 3, Pointing(0.0, 0.0))
    with pytest.raises(TypeError, match="Pointing"):
        build_wcs("F606W", 1, (0.0, 0.0, 0.0))


def test_asdf_round_trip_keeps_exact_inverse_and_image_mask(tmp_path, no_numerical_inverse):
    import wfc3gwcs

    p = Pointing(201.69, -47.48, 35.0, vafactor=0.99998, scale_ratio=1.0001)
    sub = build_wcs("F814W", 2, p, shape=(512, 1024), ltv=(-2000.0, -1200.0))
    loaded = wfc3gwcs.load(wfc3gwcs.save(sub, tmp_path / "sub.asdf"))
    x, y = _grid(step=31, shape=(512, 1024))
    np.testing.assert_allclose(np.array(loaded(x, y)), np.array(sub(x, y)), rtol=0, atol=1e-12)
    xi, yi = loaded.world_to_pixel(loaded.pixel_to_world(x, y))
    assert max(np.abs(xi - x).max(), np.abs(yi - y).max()) < 1e-6
    full = build_wcs("F814W", 2, p)
    xo, yo = loaded.invert(*full(100.0, 1300.0))  # on the chip, off the subarray (in x only)
    assert np.isnan(xo) and np.isnan(yo)


def test_antipode_of_the_field_is_not_mapped_onto_the_image():
    """The gnomonic inverse must not mirror the far hemisphere onto the detector."""
    w = example_wcs()
    ra, dec = w(2047.0, 1025.0)
    x, y = w.backward_transform((ra + 180.0) % 360.0, -dec)
    assert np.isnan(x) and np.isnan(y)
    x, y = w.world_to_pixel_values((ra + 180.0) % 360.0, -dec)
    assert np.isnan(x) and np.isnan(y)


def test_world_axes_are_named_ra_dec_for_wcsaxes():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from wfc3gwcs.examples import example_wcs

    w = example_wcs()
    assert w.world_axis_names == ("RA", "Dec")
    ax = plt.subplot(projection=w)
    assert (ax.coords[0].default_label, ax.coords[1].default_label) == ("RA", "Dec")
    plt.close("all")
