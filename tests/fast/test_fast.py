"""The fast path gives the composable chain's numbers, and is what users get by default."""

import astropy.units as u
import numpy as np
import pytest
from astropy.coordinates import SkyCoord
from astropy.modeling.models import Shift
from astropy.modeling.rotations import RotateNative2Celestial
from gwcs import WCS

import wfc3gwcs
from wfc3gwcs.examples import example_model, example_wcs, full_chip_grid
from wfc3gwcs.fast import FusedChain, fuse, kernels, unfuse
from wfc3gwcs.fast.kernels import NEWTON_CURVATURE
from wfc3gwcs.fast.pieces import polynomial_seed
from wfc3gwcs.fast.threads import THREAD_MIN
from wfc3gwcs.solution import bundled_solution
from wfc3gwcs.wcs.fastwcs import FastWCS

GRID = full_chip_grid(step=37)


def plain_inverse(model: FusedChain):
    return unfuse(model.inverse)


@pytest.mark.parametrize("tables", [False, True])
def test_fused_chain_equals_composable_chain(filter_chip, tables):
    model = example_model(*filter_chip, tables=tables)
    assert isinstance(model, FusedChain) and isinstance(model.inverse, FusedChain)
    x, y = GRID
    X, Y = model(x, y)
    Xp, Yp = unfuse(model)(x, y)
    assert np.abs(X - Xp).max() < 1e-9 and np.abs(Y - Yp).max() < 1e-9
    xi, yi = model.inverse(X, Y)
    xp, yp = plain_inverse(model)(X, Y)
    assert np.abs(xi - xp).max() < 1e-9 and np.abs(yi - yp).max() < 1e-9


def test_threaded_and_single_point_results_are_bit_identical():
    model = example_model("F775W", 2, tables=True)
    x, y = full_chip_grid(step=9)
    assert x.size > 4 * THREAD_MIN  # split over the thread pool
    X, Y = model(x, y)
    idx = np.linspace(0, x.size - 1, 300).astype(int)  # points from every chunk
    pairs = [model(a, b) for a, b in zip(x.ravel()[idx], y.ravel()[idx], strict=True)]
    np.testing.assert_array_equal(np.array(pairs), np.stack([X.ravel(), Y.ravel()])[:, idx].T)
    xi, yi = model.inverse(X, Y)
    back = [model.inverse(a, b) for a, b in zip(X.ravel()[idx], Y.ravel()[idx], strict=True)]
    np.testing.assert_array_equal(np.array(back), np.stack([xi.ravel(), yi.ravel()])[:, idx].T)


def test_parameter_edits_are_honoured():
    model = wfc3gwcs.distortion_model("F606W", 2)
    before = model(100.0, 200.0)
    model["poly_x"].c2_0 = 20.0
    model["chip2_to_chip1"].translation = [5.0, 2073.0]
    after = model(100.0, 200.0)
    assert after != before
    assert after == pytest.approx(unfuse(model)(100.0, 200.0), abs=1e-9)


def test_fuse_refuses_unknown_kinds_and_falls_back_for_quantities():
    plain = unfuse(wfc3gwcs.distortion_model("F606W", 1))
    with pytest.raises(ValueError, match="kind must be one of"):
        fuse("sky", plain)
    model = fuse("distortion", plain)
    # Quantities go to the generic compound evaluation: the same outcome as the plain chain.
    outcomes = []
    for m in (model, plain):
        try:
            outcomes.append(m(10 * u.pix, 20 * u.pix))
        except u.UnitsError as err:
            outcomes.append(type(err))
    assert outcomes[0] == outcomes[1]
    assert model(np.float32(10), 20) == pytest.approx(plain(10.0, 20.0), abs=1e-9)


def test_newton_curvature_bound_holds_for_every_solution():
    # |Hessian of the polynomial step| / (2 min |Jacobian|) over the chip, all 20 solutions.
    y, x = np.mgrid[0:2051:64, 0:4097:64].astype(float)
    h = 1.0
    worst = 0.0
    for name in wfc3gwcs.FILTERS:
        for chip in (1, 2):
            corr = wfc3gwcs.distortion.polynomial_correction_model(
                bundled_solution(name, chip))
            xs, ys = np.clip(x, h, 4096 - h), np.clip(y, h, 2051 - h)
            f = [np.array(corr(xs + dx, ys + dy)) for dx, dy in
                 [(h, 0), (-h, 0), (0, h), (0, -h), (0, 0), (h, h), (-h, -h), (h, -h),
                  (-h, h)]]
            fxx = (f[0] + f[1] - 2 * f[4]) / h**2
            fyy = (f[2] + f[3] - 2 * f[4]) / h**2
            fxy = (f[5] + f[6] - f[7] - f[8]) / (4 * h**2)
            hess = np.sqrt(fxx**2 + fyy**2 + 2 * fxy**2).max()
            jac_min = 1 - 0.1  # the correction's Jacobian is I + (< 0.08)
            worst = max(worst, hess / (2 * jac_min))
    assert worst < NEWTON_CURVATURE / 5


def _seed_oracle(seed, p, xc, yc):
    """The seed polynomials of ``pieces.polynomial_seed`` in numpy (test oracle)."""
    S, T = (xc + p[2]) * p[4], (yc + p[3]) * p[5]
    d = kernels.SEED_DEGREE
    terms = [S**i * T**j for i in range(d + 1) for j in range(d + 1 - i)]
    n = kernels.N_SEED
    return (xc + sum(c * t for c, t in zip(seed[:n], terms, strict=True)),
            yc + sum(c * t for c, t in zip(seed[n:], terms, strict=True)))


def test_polynomial_seed_is_close_enough_for_one_newton_step_for_every_solution():
    # over the chip (and a margin), the seed of the inverse kernel's polynomial inverse is
    # so close that its one Newton step leaves < 1e-11 px (NEWTON_CURVATURE * err**2)
    vv, uu = np.mgrid[-20:2071:32, -40:4137:32].astype(float)
    worst = 0.0
    for name in wfc3gwcs.FILTERS:
        for chip in (1, 2):
            model = wfc3gwcs.distortion_model(name, chip)
            p = model.forward_params()
            corr = wfc3gwcs.distortion.polynomial_correction_model(
                bundled_solution(name, chip))
            xc, yc = corr(uu, vv)
            su, sv = _seed_oracle(polynomial_seed(p), p, xc, yc)
            worst = max(worst, np.abs(su - uu).max(), np.abs(sv - vv).max())
    assert worst < 1e-4
    assert NEWTON_CURVATURE * worst**2 < 1e-11


def test_polynomial_seed_follows_the_polynomial_and_survives_bad_numbers():
    model = wfc3gwcs.distortion_model("F606W", 1)
    p = np.array(model.forward_params())
    before = polynomial_seed(p)
    p[8] += 0.5  # c2_0 of the x polynomial
    after = polynomial_seed(p)
    assert not np.array_equal(before, after)
    xc, yc = np.array([100.0, 3000.0]), np.array([200.0, 1900.0])
    su, sv = _seed_oracle(after, p, xc, yc)
    s, t = (su + p[2]) * p[4], (sv + p[3]) * p[5]  # the edited polynomial at the seed
    px = p[6] + s * (p[7] + s * (p[8] + s * p[9])) + t * (p[10] + t * (p[11] + t * p[12])) \
        + s * t * (p[13] + t * p[14] + s * p[15])
    assert np.abs(su + px - xc).max() < 1e-3  # the seed of the edited inverse
    p[8] = np.nan
    bad = polynomial_seed(p)
    assert np.array_equal(bad, np.zeros(2 * kernels.N_SEED))  # a start, not an error
    assert not bad.flags.writeable


def test_build_wcs_is_fast_and_equals_plain_gwcs():
    w = example_wcs("F814W", 2)
    assert isinstance(w, FastWCS)
    x, y = GRID
    ra, dec = w(x, y)
    ra_p, dec_p = WCS.__call__(w, x, y)
    sep = np.hypot((ra - ra_p) * np.cos(np.radians(dec)), dec - dec_p) * 3.6e6 / 39.773
    # the sky in float64 degrees resolves ~3e-9 px: this is that floor, not a difference
    assert np.nanmax(sep) < 2e-8
    xi, yi = w.invert(ra, dec)
    xp, yp = WCS.invert(w, ra, dec)
    assert np.nanmax(np.abs(xi - xp)) < 1e-7 and np.nanmax(np.abs(yi - yp)) < 1e-7
    assert np.nanmax(np.abs(xi - x)) < 1e-6


def test_fast_wcs_outside_image_is_nan_in_both():
    w = example_wcs(shape=(100, 200), ltv=(-1000.0, -500.0))
    ra, dec = w([-1.0, 50.0, 199.6], [10.0, 50.0, 10.0])
    assert np.isnan(ra[[0, 2]]).all() and np.isnan(dec[[0, 2]]).all()
    assert np.isfinite([ra[1], dec[1]]).all()
    full = example_wcs()
    r, d = full(50.0 + 1000.0, 50.0 + 500.0)  # the same pixel on the full chip
    assert (r, d) == pytest.approx((ra[1], dec[1]), abs=1e-12)
    x, y = w.invert(*full([10.0, 1100.0], [10.0, 550.0]))
    assert np.isnan([x[0], y[0]]).all()
    assert (x[1], y[1]) == pytest.approx((100.0, 50.0), abs=1e-6)
    assert w(-1.0, 10.0, with_bounding_box=False)[0] == pytest.approx(
        full(999.0, 510.0)[0], abs=1e-12)


@pytest.mark.parametrize("with_bounding_box", [False, True])
def test_subarray_invert_is_nan_off_the_image_as_gwcs(with_bounding_box):
    w = example_wcs(shape=(100, 200), ltv=(-1000.0, -500.0))
    full = example_wcs()
    # full-chip pixels: on the image, just off each edge, far off it, off the chip, NaN
    x = np.array([1050.0, 1000.2, 999.2, 1199.3, 1199.7, 1100.0, 1100.0, 10.0, 4095.0, 50.0])
    y = np.array([550.0, 500.2, 550.0, 550.0, 550.0, 499.2, 600.2, 10.0, 2050.0, 3000.0])
    ra, dec = full(x, y, with_bounding_box=False)
    ra, dec = np.append(ra, np.nan), np.append(dec, 10.0)
    xi, yi = w.invert(ra, dec, with_bounding_box=with_bounding_box)
    xg, yg = WCS.invert(w, ra, dec, with_bounding_box=with_bounding_box)
    np.testing.assert_array_equal(np.isnan(xi), np.isnan(xg))
    np.testing.assert_array_equal(np.isnan(yi), np.isnan(yg))
    on = np.isfinite(xi)
    assert on.tolist() == [True, True, False, True] + [False] * 7
    assert np.abs(xi[on] - xg[on]).max() < 1e-7 and np.abs(yi[on] - yg[on]).max() < 1e-7
    assert np.abs(xi[on] - (x[on[:-1]] - 1000.0)).max() < 1e-6
    if not with_bounding_box:  # gwcs uses no fill value without the bounding box
        xf, yf = w.invert(ra, dec, with_bounding_box=False, fill_value=-7.0)
        np.testing.assert_array_equal(np.isnan(xf), ~on)
        np.testing.assert_array_equal(np.isnan(yf), ~on)
        back = w(np.array([-5.0, 50.0]), np.array([10.0, -3000.0]), with_bounding_box=False,
                 fill_value=-7.0)
        np.testing.assert_array_equal(np.isnan(back[0]), [False, True])


def test_replaced_step_inverse_is_what_invert_uses():
    w = example_wcs(shape=(100, 200), ltv=(-1000.0, -500.0))
    ra, dec = example_wcs()(np.array([1050.0, 990.0]), np.array([550.0, 550.0]))
    step = w.pipeline[0].transform
    assert np.isnan(w.invert(ra, dec, with_bounding_box=False)[0][1])
    step.inverse = step.inverse.left  # no image mask: off-image pixels come back
    xi, yi = w.invert(ra, dec, with_bounding_box=False)
    xg, yg = WCS.invert(w, ra, dec, with_bounding_box=False)
    assert np.abs(xi - xg).max() < 1e-7 and np.abs(yi - yg).max() < 1e-7
    assert xi[1] == pytest.approx(-10.0, abs=1e-6)


def test_world_to_pixel_near_the_pole():
    # gwcs's own invert filters by the footprint's RA/Dec range, which fails when the
    # pole is on the image; the fused inverse needs no such filter.
    w = example_wcs(ra=10.0, dec=90.0, orientation=0.0)
    x, y = np.array([100.0, 2000.0, 4000.0]), np.array([100.0, 1000.0, 2000.0])
    sky = w.pixel_to_world(x, y)
    assert isinstance(sky, SkyCoord)
    xi, yi = w.world_to_pixel(sky)
    assert np.abs(xi - x).max() < 1e-6 and np.abs(yi - y).max() < 1e-6


def test_quantity_inputs_fall_back_to_gwcs():
    w = example_wcs()
    ra, dec = w(100 * u.pix, 200 * u.pix)
    r2, d2 = w(100.0, 200.0)
    assert u.Quantity(ra, u.deg).value == pytest.approx(r2, abs=1e-10)
    assert u.Quantity(dec, u.deg).value == pytest.approx(d2, abs=1e-10)


def test_cached_parameters_see_assignments_and_in_place_edits():
    w = example_wcs()
    model = wfc3gwcs.distortion_model("F555W", 1)
    base_w, base_m = w(300.0, 400.0), model(300.0, 400.0)
    conformal = w.get_transform("meta", "tangent")["conformal"]
    conformal.matrix.value[0, 0] *= 1.001  # in place: the stored array keeps its identity
    moved = w(300.0, 400.0)
    assert moved != base_w
    assert moved == pytest.approx(WCS.__call__(w, 300.0, 400.0), abs=1e-12)
    model["to_meta"].translation.value[1] += 1.0
    assert model(300.0, 400.0)[1] == pytest.approx(base_m[1] + 1.0, abs=1e-9)
    model["to_meta"].translation = [0.0, 0.0]
    assert model(300.0, 400.0) == pytest.approx(unfuse(model)(300.0, 400.0), abs=1e-9)
    X, Y = unfuse(model)(300.0, 400.0)
    # the inverse is derived from the live parameters: no edit of it is needed
    assert model.inverse(X, Y) == pytest.approx((300.0, 400.0), abs=1e-9)


@pytest.mark.parametrize("fused", [True, False])
def test_inverse_follows_forward_edits(fused, rng):
    # Issue 10: scaling every parameter by 1 + 1e-4 moved the forward 0.54 px and broke
    # the round trip by 0.49 px; editing only c2_0 of poly_x broke it by 0.003 px.
    model = wfc3gwcs.distortion_model("F814W", 2)
    if not fused:
        model = unfuse(model)
    x, y = rng.uniform(30, 4060, 2000), rng.uniform(30, 2020, 2000)
    inverse_before = model.inverse
    X0, _ = model(x, y)
    model.parameters = model.parameters * (1 + 1e-4)
    X, Y = model(x, y)
    assert np.abs(X - X0).max() > 0.1
    xi, yi = model.inverse(X, Y)
    assert max(np.abs(xi - x).max(), np.abs(yi - y).max()) < 1e-6
    model["poly_x"].c2_0 = model["poly_x"].c2_0.value + 0.01
    X, Y = model(x, y)
    xi, yi = model.inverse(X, Y)
    assert max(np.abs(xi - x).max(), np.abs(yi - y).max()) < 1e-6
    # an inverse obtained before the edits follows them too where it reads the forward
    xi, yi = inverse_before(X, Y)
    if fused:
        assert max(np.abs(xi - x).max(), np.abs(yi - y).max()) < 1e-6


def test_one_point_caches_see_edits_of_every_step():
    w = example_wcs(shape=(100, 200), ltv=(-1000.0, -500.0))
    sky = w(50.0, 40.0)
    t1, t2, t3 = (w.get_transform(a, b) for a, b in
                  [("detector", "meta"), ("meta", "tangent"), ("tangent", "world")])
    shift = next(m for m in t1.left if isinstance(m, Shift))
    rot = next(m for m in t3 if isinstance(m, RotateNative2Celestial))
    dist = t1.right
    edits = [(t2[0], "offset", 3.0), (rot, "lon", 2e-5), (dist["poly_x"], "c2_0", 0.02),
             (shift, "offset", 0.5)]
    for model, name, delta in edits:
        before = w(50.0, 40.0), w.invert(*sky)
        setattr(model, name, getattr(model, name).value + delta)
        after = w(50.0, 40.0), w.invert(*sky)
        assert np.isfinite([*after[0], *after[1]]).all(), name
        assert after[0] != before[0] and after[1] != before[1], name
        assert after[0] == pytest.approx(WCS.__call__(w, 50.0, 40.0), abs=1e-10)
        assert w.invert(*after[0]) == pytest.approx((50.0, 40.0), abs=1e-7)
        if model is not shift:  # the step's user inverse holds a copy of the LTV shift
            assert after[1] == pytest.approx(WCS.invert(w, *sky), abs=1e-7)


@pytest.mark.parametrize("pixels", [(100.0, 200.0), (np.array([1.0, 4000.0, -3.0]),
                                                     np.array([2.0, 2000.0, 5.0]))])
def test_pixel_to_world_and_back_as_the_generic_high_level_api(pixels):
    w = example_wcs()
    fast = w.pixel_to_world(*pixels)
    generic = WCS.pixel_to_world(w, *pixels)  # astropy's mixin: values, then SkyCoord
    assert isinstance(fast, SkyCoord) and fast.is_equivalent_frame(generic)
    assert fast.shape == generic.shape and type(fast.data) is type(generic.data)
    np.testing.assert_array_equal(fast.ra.deg, generic.ra.deg)
    np.testing.assert_array_equal(fast.dec.deg, generic.dec.deg)
    back = w.world_to_pixel(fast)
    np.testing.assert_array_equal(back, WCS.world_to_pixel(w, fast))
    assert type(back[0]) is type(WCS.world_to_pixel(w, fast)[0])
    finite = np.isfinite(np.atleast_1d(back[0]))
    assert finite.any()
    assert np.abs(np.atleast_1d(back[0])[finite] - np.atleast_1d(pixels[0])[finite]).max() < 1e-6


def test_world_to_pixel_of_other_frames_and_representations():
    w = example_wcs()
    icrs = w.pixel_to_world(np.array([100.0, 3000.0]), np.array([200.0, 1500.0]))
    others = [icrs.transform_to("fk5"), icrs.transform_to("galactic"),
              SkyCoord(icrs.ra, icrs.dec, distance=[1, 2] * u.kpc),
              SkyCoord(icrs.cartesian, frame="icrs", representation_type="cartesian")]
    for coord in others:
        xy = w.world_to_pixel(coord)
        np.testing.assert_array_equal(xy, WCS.world_to_pixel(w, coord))
        np.testing.assert_allclose(xy, ([100.0, 3000.0], [200.0, 1500.0]), atol=1e-6)


def test_deep_copies_watch_their_own_parameters():
    import copy

    w = example_wcs()
    model = wfc3gwcs.distortion_model("F606W", 1)
    base_w, base_m = w(300.0, 400.0), model(300.0, 400.0)  # caches filled, then copied
    w2, model2 = copy.deepcopy(w), copy.deepcopy(model)
    w2.get_transform("meta", "tangent")["conformal"].translation = [1.0, 2.0]
    model2["poly_x"].c2_0 = model2["poly_x"].c2_0.value + 0.05
    assert w2(300.0, 400.0) == pytest.approx(WCS.__call__(w2, 300.0, 400.0), abs=1e-12)
    assert w2(300.0, 400.0) != base_w and w(300.0, 400.0) == base_w
    assert model2(300.0, 400.0) == pytest.approx(unfuse(model2)(300.0, 400.0), abs=1e-9)
    assert model2(300.0, 400.0) != base_m and model(300.0, 400.0) == base_m
