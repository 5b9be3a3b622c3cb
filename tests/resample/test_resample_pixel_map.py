"""pixel_map: drizzle's calc_pixmap layout, fused for TAN planes and chips (issue 25)."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from astropy.wcs import WCS

import wfc3gwcs
from wfc3gwcs.examples import example_grid, example_tan_target, example_wcs
from wfc3gwcs.resample.pixel_map import _ToChip, _ToPlane, _TwoStep, mapper
from wfc3gwcs.writeback.lookup import lithographic_lines, wcs_to_fits

drizzle = pytest.importorskip("drizzle")
from drizzle.resample import Drizzle  # noqa: E402
from drizzle.utils import calc_pixmap  # noqa: E402


def two_step(source, target, shape=None):
    """The reference: sky positions in float64, then the target's pixels (astropy)."""
    shape = source.array_shape if shape is None else shape
    y, x = np.indices(shape, dtype=float)
    return np.dstack(target.world_to_pixel_values(*source.pixel_to_world_values(x, y)))


def assert_same_nan(a, b):
    assert np.array_equal(np.isnan(a), np.isnan(b))


@pytest.fixture(scope="module")
def chip1():
    return example_wcs("F606W", 1)


@pytest.fixture(scope="module")
def target():
    return example_tan_target()


def test_full_chip_to_an_astropy_tan_target_is_the_two_step_path(chip1, target):
    assert isinstance(mapper(chip1, target), _ToPlane)
    pm = wfc3gwcs.pixel_map(chip1, target)
    ref = two_step(chip1, target)
    assert pm.shape == (2051, 4096, 2) and pm.dtype == np.float64
    assert_same_nan(pm, ref)
    assert np.isfinite(pm).all()
    # the two-step path's own float64 floor: a unit in the last place of the right
    # ascension (~2.5e-9 px at 0.04"/px)
    assert np.max(np.abs(pm - ref)) <= 1e-8


def test_output_grid_and_astropy_targets_give_the_same_map(chip1, target):
    grid = wfc3gwcs.output_grid(like=target)
    assert isinstance(mapper(chip1, grid), _ToPlane)
    sub = example_wcs("F606W", 1, shape=(300, 500), ltv=(-1200.0, -700.0))
    assert np.array_equal(wfc3gwcs.pixel_map(sub, grid), wfc3gwcs.pixel_map(sub, target))


def test_lat_first_target_and_pc_cdelt_form(chip1, target):
    """A target with DEC first and PC/CDELT instead of CD: the same pixels."""
    swapped = WCS(naxis=2)
    swapped.wcs.ctype = ["DEC--TAN", "RA---TAN"]
    swapped.wcs.crval = target.wcs.crval[::-1]
    swapped.wcs.crpix = target.wcs.crpix
    cd = np.asarray(target.wcs.cd)[::-1]
    scale = np.sqrt(np.abs(np.linalg.det(cd)))
    swapped.wcs.pc = cd / scale
    swapped.wcs.cdelt = [scale, scale]
    swapped.wcs.set()
    sub = example_wcs("F606W", 1, shape=(200, 300))
    pm = wfc3gwcs.pixel_map(sub, swapped)
    ref = np.dstack(swapped.world_to_pixel_values(*sub.pixel_to_world_values(
        *np.indices((200, 300), dtype=float)[::-1])[::-1]))
    assert np.max(np.abs(pm - ref)) <= 1e-8


def test_written_back_fits_wcs_agrees_away_from_the_lines(chip1, target):
    """vs calc_pixmap with astropy.wcs of the FITS WCS we write back: its tables spread
    the jumps at the lithographic lines over a cell; elsewhere rms <= 0.002 px."""
    fits_wcs = wcs_to_fits(chip1).wcs
    step = 4
    y, x = np.mgrid[0:2051:step, 0:4096:step].astype(float)
    ours = chip1.pixel_to_world_values(x, y)
    theirs = fits_wcs.pixel_to_world_values(x, y)
    pm = np.dstack(target.world_to_pixel_values(*ours))
    pf = np.dstack(target.world_to_pixel_values(*theirs))
    xl, yl = lithographic_lines(1)
    far = np.ones(x.shape, bool)
    for v in xl:
        far &= np.abs(x - v) > 1.0
    for v in yl:
        far &= np.abs(y - v) > 1.0
    d = np.hypot(*(pm - pf)[far].T)
    assert math.sqrt(np.mean(d ** 2)) <= 0.002
    # and the fused map is the calc_pixmap of our own WCS
    full = wfc3gwcs.pixel_map(chip1, target)
    assert np.max(np.abs(full[::step, ::step][far] - pm[far])) <= 1e-8


@pytest.mark.parametrize("chips", [(1, 2), (2, 1)])
def test_chip_to_chip(chips):
    """Chip to chip (one exposure's chips do not overlap: all NaN; an exposure dithered
    by half a chip: overlapping) through the target's exact inverse."""
    a, b = (example_wcs("F606W", c) for c in chips)
    assert isinstance(mapper(a, b), _ToChip)
    assert np.isnan(wfc3gwcs.pixel_map(a, b)).all()
    # the second exposure's chip b half a chip from chip a
    ra0, dec0 = 201.6905864, -47.4764162
    (ra_a, dec_a), (ra_b, dec_b) = a(2047.5, 1025.0), b(2047.5, 1025.0)
    b = example_wcs("F606W", chips[1], ra=ra0 + 0.5 * (ra_a - ra_b),
                    dec=dec0 + 0.5 * (dec_a - dec_b))
    pm = wfc3gwcs.pixel_map(a, b)
    bb = copy.deepcopy(b)
    bb.bounding_box = None  # calc_pixmap's disable_bbox="to"
    ref = two_step(a, bb)
    assert_same_nan(pm, ref)
    ok = np.isfinite(ref)
    assert 0.3 < ok.mean() < 0.7
    assert np.max(np.abs(pm[ok] - ref[ok])) <= 1e-6


def test_exposure_to_exposure():
    a = example_wcs("F606W", 2)
    b = example_wcs("F606W", 2, orientation=149.75 + 0.3, ra=201.6905864 + 8e-4,
                    dec=-47.4764162 - 4e-4)
    pm = wfc3gwcs.pixel_map(a, b)
    bb = copy.deepcopy(b)
    bb.bounding_box = None
    ref = two_step(a, bb)
    assert_same_nan(pm, ref)
    ok = np.isfinite(ref)
    assert ok.mean() > 0.5
    assert np.max(np.abs(pm[ok] - ref[ok])) <= 1e-6


def test_drizzle_gives_the_same_image_with_our_pixmap():
    src = example_wcs("F606W", 1, shape=(256, 384), ltv=(-1900.0, -800.0))
    out_wcs = wfc3gwcs.output_grid(src, pixel_scale=0.05, rotation=17.0)
    out_astropy = out_wcs.to_astropy()
    rng = np.random.default_rng(3)
    data = rng.normal(10.0, 2.0, src.array_shape).astype(np.float32)
    ours = wfc3gwcs.pixel_map(src, out_astropy)
    theirs = calc_pixmap(src, out_astropy)
    assert np.allclose(ours, theirs, rtol=0, atol=1e-8, equal_nan=True)
    images = []
    for pixmap in (ours, theirs):
        d = Drizzle(out_shape=out_astropy.array_shape)
        d.add_image(data, exptime=1.0, pixmap=pixmap)
        images.append((d.out_img.copy(), d.out_wht.copy()))
    (img_a, wht_a), (img_b, wht_b) = images
    assert wht_a.sum() > 0
    np.testing.assert_allclose(img_a, img_b, rtol=1e-6, atol=1e-6 * np.nanmax(np.abs(img_b)))
    np.testing.assert_allclose(wht_a, wht_b, rtol=1e-6, atol=1e-6 * np.nanmax(wht_b))
    # drizzle's own calc_pixmap onto a GridWCS (its fast world_to_pixel_values)
    assert np.allclose(calc_pixmap(src, out_wcs), ours, rtol=0, atol=1e-8, equal_nan=True)


def test_other_targets_go_through_the_sky(chip1):
    """A SIP target: the two-step path, the same numbers as calc_pixmap."""
    sub = example_wcs("F606W", 1, shape=(120, 200), ltv=(-100.0, -50.0))
    sip = wcs_to_fits(example_wcs("F606W", 2)).wcs
    assert isinstance(mapper(sub, sip), _TwoStep)
    assert np.array_equal(wfc3gwcs.pixel_map(sub, sip), calc_pixmap(sub, sip),
                          equal_nan=True)
    # an astropy source (no fast path) too
    src = wcs_to_fits(sub).wcs
    src.pixel_shape = (200, 120)
    assert isinstance(mapper(src, example_tan_target()), _TwoStep)
    assert np.array_equal(wfc3gwcs.pixel_map(src, example_tan_target()),
                          calc_pixmap(src, example_tan_target()), equal_nan=True)


def test_source_bounding_box_and_shape_as_calc_pixmap():
    """Pixels outside the source's bounding box are NaN; a larger shape= than the image
    too, exactly as through the sky."""
    sub = example_wcs("F606W", 1, shape=(50, 60))
    target = example_tan_target()
    pm = wfc3gwcs.pixel_map(sub, target, shape=(55, 70))
    ref = calc_pixmap(sub, target, shape=(55, 70))
    assert_same_nan(pm, ref)
    assert np.isnan(pm[50:]).all() and np.isnan(pm[:, 60:]).all()
    assert np.isfinite(pm[:50, :60]).all()
    assert np.nanmax(np.abs(pm - ref)) <= 1e-8


def test_far_side_of_the_sky_is_nan_as_astropy():
    sub = example_wcs("F606W", 1, shape=(20, 30))
    antipode = example_tan_target(center=(201.69 - 180.0, 47.47))
    pm = wfc3gwcs.pixel_map(sub, antipode)
    assert isinstance(mapper(sub, antipode), _ToPlane)
    assert np.isnan(pm).all()
    assert np.isnan(two_step(sub, antipode)).all()


def test_out_is_written_in_place(chip1, target):
    sub = example_wcs("F606W", 1, shape=(100, 120))
    out = np.full((100, 120, 2), -1.0)
    got = wfc3gwcs.pixel_map(sub, target, out=out)
    assert got is out
    assert np.array_equal(out, wfc3gwcs.pixel_map(sub, target))
    # a full chip (the kernel writes the pairs straight into the rows of ``out``) and a
    # view that is not C-ordered (through a buffer): the same numbers
    full = wfc3gwcs.pixel_map(chip1, target)
    strided = np.zeros((2051, 4096, 3))[..., 1:]
    wfc3gwcs.pixel_map(chip1, target, out=strided)
    assert np.array_equal(strided, full)


def test_edits_to_the_source_are_followed():
    """A new pointing or a new solution: the next map follows (nothing stale)."""
    target = example_tan_target()
    w = example_wcs("F606W", 1, shape=(64, 96))
    before = wfc3gwcs.pixel_map(w, target)
    rot = w.get_transform("tangent", "world")[-1]
    rot.lon = rot.lon.value + 2e-5
    after = wfc3gwcs.pixel_map(w, target)
    assert np.max(np.abs(after - before)) > 1.0
    assert np.max(np.abs(after - two_step(w, target))) <= 1e-8
    # a new solution (the chain's polynomial): followed too
    poly = next(m for m in w.get_transform("detector", "meta").traverse_postorder()
            if m.__class__.__name__ == "Polynomial2D")
    poly.c0_0 = poly.c0_0.value + 0.5
    edited = wfc3gwcs.pixel_map(w, target)
    assert np.max(np.abs(edited - after)) > 0.1
    assert np.max(np.abs(edited - two_step(w, target))) <= 1e-8


def test_dask_chunks_equal_the_eager_map():
    da = pytest.importorskip("dask.array")
    sub = example_wcs("F606W", 2, shape=(150, 260), ltv=(-30.0, -40.0))
    target = example_grid()
    lazy = wfc3gwcs.pixel_map(sub, target, chunks=(64, 100))
    assert isinstance(lazy, da.Array) and lazy.shape == (150, 260, 2)
    assert lazy.chunks[:2] == ((64, 64, 22), (100, 100, 60))
    assert np.array_equal(lazy.compute(), wfc3gwcs.pixel_map(sub, target))


def test_bad_inputs_are_refused_with_what_is_accepted(chip1, target):
    cube = WCS(naxis=3)
    cube.wcs.ctype = ["RA---TAN", "DEC--TAN", "WAVE"]
    with pytest.raises(ValueError, match="two celestial world axes"):
        wfc3gwcs.pixel_map(chip1, cube)
    plane = WCS(naxis=2)
    plane.wcs.ctype = ["LINEAR", "LINEAR"]
    with pytest.raises(ValueError, match=r"pos\.eq\.ra"):
        wfc3gwcs.pixel_map(chip1, plane)
    galactic = WCS(naxis=2)
    galactic.wcs.ctype = ["GLON-TAN", "GLAT-TAN"]
    with pytest.raises(ValueError, match="celestial world axes"):
        wfc3gwcs.pixel_map(chip1, galactic)
    fk5 = example_tan_target()
    fk5.wcs.radesys = "FK5"
    fk5.wcs.equinox = 2000.0
    with pytest.raises(ValueError, match="RADESYS = 'FK5'"):
        wfc3gwcs.pixel_map(chip1, fk5)
    with pytest.raises(ValueError, match=r"shape \(2051, 4096, 2\) and dtype float64"):
        wfc3gwcs.pixel_map(chip1, target, out=np.empty((2051, 4096, 2), np.float32))
    with pytest.raises(ValueError, match=r"got shape \(10, 10, 2\)"):
        wfc3gwcs.pixel_map(chip1, target, out=np.empty((10, 10, 2)))
    with pytest.raises(TypeError, match=r"numpy\.ndarray"):
        wfc3gwcs.pixel_map(chip1, target, out=[[0.0]])
    shapeless = copy.deepcopy(chip1)
    shapeless.bounding_box = None
    shapeless.pixel_shape = None
    with pytest.raises(ValueError, match=r"no array_shape .* pass shape=\(ny, nx\)"):
        wfc3gwcs.pixel_map(shapeless, target)
    with pytest.raises(ValueError, match="two positive integers"):
        wfc3gwcs.pixel_map(chip1, target, shape=(0, 5))
    with pytest.raises(ValueError, match="must be a WCS"):
        wfc3gwcs.pixel_map(chip1, "target.fits")

    class Exposure:  # what wcs_from_exposure returns: the chips in a dict "wcs"
        def __init__(self):
            self.wcs = {"SCI,1": chip1, "SCI,2": chip1}

    with pytest.raises(ValueError, match=r"one chip .*exposure.wcs\['SCI,1'\]"):
        wfc3gwcs.pixel_map(Exposure(), target)


def test_two_lazy_maps_do_not_share_keys():
    da = pytest.importorskip("dask.array")
    sub = example_wcs("F606W", 1, shape=(40, 50))
    a = wfc3gwcs.pixel_map(sub, example_grid(), chunks=20)
    b = wfc3gwcs.pixel_map(sub, example_grid(rotation=40.0), chunks=20)
    got_a, got_b = da.compute(a, b)
    assert np.array_equal(got_a, wfc3gwcs.pixel_map(sub, example_grid()))
    assert np.array_equal(got_b, wfc3gwcs.pixel_map(sub, example_grid(rotation=40.0)))
    assert not np.array_equal(got_a, got_b)


def test_the_caller_s_target_is_never_changed():
    """A plain gwcs target with a bounding box: mapped without it (calc_pixmap's
    default), on a copy; the caller's WCS keeps its box."""
    from gwcs import WCS as GWCS

    sub = example_wcs("F606W", 1, shape=(60, 80), ltv=(-1000.0, -500.0))
    chip = example_wcs("F606W", 1, ra=201.6905864 + 3e-4)
    plain = GWCS(list(chip.pipeline))
    plain.bounding_box = ((-0.5, 10.5), (-0.5, 10.5))  # far from where sub lands
    before = plain.bounding_box.bounding_box()
    assert isinstance(mapper(sub, plain), _TwoStep)
    pm = wfc3gwcs.pixel_map(sub, plain)
    assert plain.bounding_box.bounding_box() == before
    assert np.isfinite(pm).all()  # no box: pixels outside it are not NaN
    ref = calc_pixmap(sub, plain)
    assert plain.bounding_box.bounding_box() == before
    assert np.max(np.abs(pm - ref)) <= 1e-9
