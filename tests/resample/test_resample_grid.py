"""output_grid / GridWCS: a TAN sky grid evaluated by compiled kernels (issue 25)."""

from __future__ import annotations

import math

import asdf
import numpy as np
import pytest
from astropy.coordinates import SkyCoord
from astropy.io import fits
from astropy.wcs import WCS

import wfc3gwcs
from wfc3gwcs.examples import example_tan_target, example_wcs
from wfc3gwcs.resample import GridWCS
from wfc3gwcs.writeback.lookup import lithographic_lines, wcs_to_fits


def tan_pixels_reference(target: WCS, ra: np.ndarray, dec: np.ndarray):
    """Pixels (astropy convention) of (ra, dec) on a CD-form TAN WCS, in long double."""
    L = np.longdouble
    d2r = L(np.pi) / L(180)
    a0, d0 = (L(v) for v in target.wcs.crval)
    a = (ra.astype(L) - a0) * d2r
    d, d0 = dec.astype(L) * d2r, d0 * d2r
    w = np.sin(d) * np.sin(d0) + np.cos(d) * np.cos(d0) * np.cos(a)
    xi = np.cos(d) * np.sin(a) / w / d2r
    eta = (np.sin(d) * np.cos(d0) - np.cos(d) * np.sin(d0) * np.cos(a)) / w / d2r
    cd = np.asarray(target.wcs.cd).astype(L)
    det = cd[0, 0] * cd[1, 1] - cd[0, 1] * cd[1, 0]
    px = (cd[1, 1] * xi - cd[0, 1] * eta) / det + L(target.wcs.crpix[0] - 1)
    py = (-cd[1, 0] * xi + cd[0, 0] * eta) / det + L(target.wcs.crpix[1] - 1)
    return px, py


def tan_world_reference(target: WCS, x: np.ndarray, y: np.ndarray):
    """(ra, dec) deg of pixels (astropy convention) of a CD-form TAN WCS, long double."""
    L = np.longdouble
    d2r = L(np.pi) / L(180)
    cd = np.asarray(target.wcs.cd).astype(L)
    px, py = x.astype(L) - L(target.wcs.crpix[0] - 1), y.astype(L) - L(target.wcs.crpix[1] - 1)
    xi, eta = (cd[0, 0] * px + cd[0, 1] * py) * d2r, (cd[1, 0] * px + cd[1, 1] * py) * d2r
    a0, d0 = L(target.wcs.crval[0]), L(target.wcs.crval[1]) * d2r
    den = np.cos(d0) - eta * np.sin(d0)
    ra = a0 + np.arctan2(xi, den) / d2r
    dec = np.arctan((np.sin(d0) + eta * np.cos(d0)) / np.sqrt(xi * xi + den * den)) / d2r
    return ra, dec


@pytest.fixture(scope="module")
def target():
    return example_tan_target()


def test_like_an_astropy_tan_wcs(target):
    grid = wfc3gwcs.output_grid(like=target)
    assert isinstance(grid, GridWCS)
    assert grid.array_shape == target.array_shape == (4500, 4500)
    rng = np.random.default_rng(0)
    x, y = rng.uniform(-0.5, 4499.5, (2, 50_000))
    ra, dec = target.pixel_to_world_values(x, y)
    gra, gdec = grid.pixel_to_world_values(x, y)
    # the sky, in grid pixels (0.04"/px): within 1e-9 px of a long-double evaluation;
    # astropy.wcs (wcslib) within ~4e-9 px of it
    px_deg = 0.04 / 3600.0
    cosd = np.cos(np.radians(dec))
    ra_x, dec_x = tan_world_reference(target, x, y)
    assert np.max(np.abs(gra - ra_x) * cosd) <= 1e-9 * px_deg
    assert np.max(np.abs(gdec - dec_x)) <= 1e-9 * px_deg
    assert np.max(np.abs(gra - ra) * cosd) <= 1e-8 * px_deg
    assert np.max(np.abs(gdec - dec)) <= 1e-8 * px_deg
    gx, gy = grid.world_to_pixel_values(ra, dec)
    tx, ty = target.world_to_pixel_values(ra, dec)
    # astropy.wcs (wcslib) is itself ~4e-9 px from the exact pixels (its input rounding);
    # ours is within 1e-10 px of a long-double evaluation
    assert max(np.max(np.abs(gx - tx)), np.max(np.abs(gy - ty))) <= 1e-8
    px, py = tan_pixels_reference(target, ra, dec)
    assert max(np.max(np.abs(gx - px)), np.max(np.abs(gy - py))) <= 1e-10
    # and the high-level calls: the same SkyCoord, the same pixels
    sky = grid.pixel_to_world(x[:5], y[:5])
    assert isinstance(sky, SkyCoord) and sky.frame.name == "icrs"
    assert np.array_equal(sky.ra.deg, gra[:5])
    assert np.array_equal(np.array(grid.world_to_pixel(sky)),
                          np.array(grid.world_to_pixel_values(gra[:5], gdec[:5])))
    single = grid.pixel_to_world_values(10.0, 20.0)
    assert type(single[0]) is float


def test_covering_sources(target):
    a1, a2 = example_wcs("F606W", 1), example_wcs("F606W", 2)
    dithered = example_wcs("F606W", 1, ra=201.6905864 + 0.002, dec=-47.4764162 + 0.001)
    grid = wfc3gwcs.output_grid(a1, a2, dithered, pixel_scale=0.05, padding=3)
    ny, nx = grid.array_shape
    lo, hi = np.full(2, np.inf), np.full(2, -np.inf)
    for w in (a1, a2, dithered):
        yy, xx = np.mgrid[-0.5:2050.5:41j, -0.5:4095.5:81j]
        gx, gy = grid.world_to_pixel_values(*w.pixel_to_world_values(xx, yy))
        lo = np.minimum(lo, [gx.min(), gy.min()])
        hi = np.maximum(hi, [gx.max(), gy.max()])
    # inside the padding on each side, and touching it within a pixel (no larger than
    # needed)
    assert np.allclose(lo, 2.5, rtol=0, atol=1e-3)
    assert np.all(hi <= np.array([nx, ny]) - 3.5 + 1e-3)
    assert np.all(hi > np.array([nx, ny]) - 4.5)
    # north up, east left, 0.05"/px
    cd = grid.to_astropy().wcs.cd
    assert cd[0, 0] < 0 and cd[1, 1] > 0 and abs(cd[0, 1]) < 1e-15
    assert math.isclose(abs(cd[1, 1]) * 3600, 0.05, rel_tol=1e-12)
    # the default scale: the sources' (sqrt of the pixel area at the centre, 0.0395"/px)
    default = wfc3gwcs.output_grid(a1)
    scale = np.sqrt(abs(np.linalg.det(default.to_astropy().wcs.cd))) * 3600
    assert 0.0390 < scale < 0.0401
    # rotated: +y at position angle 30 deg
    rot = wfc3gwcs.output_grid(a1, rotation=30.0)
    x0, y0 = rot.to_astropy().wcs.crpix - 1.0  # at the tangent point
    ra, dec = rot.pixel_to_world_values(np.array([x0, x0]), np.array([y0, y0 + 10.0]))
    pa = SkyCoord(ra[0], dec[0], unit="deg").position_angle(
        SkyCoord(ra[1], dec[1], unit="deg"))
    assert abs(pa.deg - 30.0) < 1e-6
    # an ExposureWCS stands for its chips (one dict attribute "wcs")
    class Exposure:
        def __init__(self):
            self.wcs = {"SCI,1": a1, "SCI,2": a2}

    assert wfc3gwcs.output_grid(Exposure()).array_shape == wfc3gwcs.output_grid(
        a1, a2).array_shape


def test_fits_forms_are_the_same_grid(target):
    grid = wfc3gwcs.output_grid(like=target)
    again = wfc3gwcs.output_grid(like=WCS(grid.to_fits_header()))
    assert again.array_shape == grid.array_shape
    header = grid.to_fits_header()
    assert header["CTYPE1"] == "RA---TAN" and header["RADESYS"] == "ICRS"
    assert "PC1_1" not in header and header["NAXIS1"] == 4500
    assert header["CRPIX1"] == target.wcs.crpix[0]  # FITS 1-based, as given
    x, y = np.array([0.0, 1234.5, 4499.0]), np.array([0.0, 777.0, 4499.0])
    assert np.array_equal(np.array(again.pixel_to_world_values(x, y)),
                          np.array(grid.pixel_to_world_values(x, y)))
    fits_form = grid.to_astropy()
    assert np.max(np.abs(np.array(fits_form.pixel_to_world_values(x, y))
                         - np.array(target.pixel_to_world_values(x, y)))) == 0.0
    # a header written to a file and read back
    hdu = fits.PrimaryHDU(np.zeros((3, 3), np.float32), header=header)
    hdu.header["NAXIS1"], hdu.header["NAXIS2"] = 3, 3  # the data's own, not the grid's
    assert WCS(hdu.header).wcs.crval[0] == target.wcs.crval[0]


def test_saved_to_asdf_and_read_back_fast(tmp_path, target):
    grid = wfc3gwcs.output_grid(like=target)
    for portable in (False, True):
        path = wfc3gwcs.save(grid, tmp_path / f"grid-{portable}.asdf", portable=portable)
        loaded = wfc3gwcs.load(path)
        assert isinstance(loaded, GridWCS)
        x, y = np.array([5.0, 4000.0]), np.array([7.0, 3000.0])
        assert np.array_equal(np.array(loaded(x, y)), np.array(grid(x, y)))
    # gwcs alone reads the file: a plain gwcs.WCS of the same numbers
    with asdf.open(tmp_path / "grid-True.asdf") as af:
        keys = [k for k in af.tree if not k.startswith(("asdf_", "history"))]
        plain = next(af.tree[k] for k in keys if hasattr(af.tree[k], "forward_transform"))
        assert np.allclose(np.array(plain(x, y)), np.array(grid(x, y)), rtol=0, atol=1e-12)


def test_edits_are_followed_and_other_pipelines_fall_back(target):
    grid = wfc3gwcs.output_grid(like=target)
    before = grid.pixel_to_world_values(100.0, 200.0)
    rot = grid.forward_transform[-1]
    rot.lon = rot.lon.value + 0.01
    after = grid.pixel_to_world_values(100.0, 200.0)
    assert abs(after[0] - before[0] - 0.01) < 1e-9
    # a bounding box someone set: gwcs evaluates (NaN outside), the same numbers inside
    grid.bounding_box = ((-0.5, 99.5), (-0.5, 99.5))
    assert grid._plan_for((1.0, 1.0), {}) is None
    assert np.isnan(grid(500.0, 500.0)[0])
    inside = grid(10.0, 20.0)
    grid.bounding_box = None
    assert np.allclose(inside, grid(10.0, 20.0), rtol=0, atol=1e-12)


def test_dask_inputs_chunk_by_chunk(target):
    da = pytest.importorskip("dask.array")
    grid = wfc3gwcs.output_grid(like=target)
    x = da.from_array(np.linspace(0, 4000, 10_000), chunks=2500)
    y = da.from_array(np.linspace(10, 4400, 10_000), chunks=2500)
    ra, _dec = grid(x, y)
    assert isinstance(ra, da.Array)
    assert np.array_equal(ra.compute(), grid(x.compute(), y.compute())[0])


def test_refusals(target):
    sip = wcs_to_fits(example_wcs("F606W", 1, shape=(100, 100))).wcs
    with pytest.raises(ValueError, match=r"RA---TAN/DEC--TAN and no distortion.*sip"):
        wfc3gwcs.output_grid(like=sip)
    with pytest.raises(ValueError, match="not both"):
        wfc3gwcs.output_grid(example_wcs(), like=target)
    with pytest.raises(ValueError, match="needs sources"):
        wfc3gwcs.output_grid()
    shapeless = example_tan_target()
    shapeless.pixel_shape = None
    with pytest.raises(ValueError, match=r"pass shape=\(ny, nx\)"):
        wfc3gwcs.output_grid(like=shapeless)
    assert wfc3gwcs.output_grid(like=shapeless, shape=(10, 20)).array_shape == (10, 20)
    with pytest.raises(ValueError, match="pixel_scale must be a positive"):
        wfc3gwcs.output_grid(example_wcs(), pixel_scale=-1.0)
    with pytest.raises(ValueError, match="padding must be"):
        wfc3gwcs.output_grid(example_wcs(), padding=float("nan"))


def test_reproject_onto_an_output_grid_is_reproject_with_astropy():
    reproject = pytest.importorskip("reproject")
    src = example_wcs("F606W", 1, shape=(200, 300), ltv=(-2000.0, -900.0))
    fits_src = wcs_to_fits(src).wcs
    fits_src.pixel_shape = (300, 200)
    target = wfc3gwcs.output_grid(src, pixel_scale=0.05, rotation=17.0).to_astropy()
    grid = wfc3gwcs.output_grid(like=target)
    yy, xx = np.indices((200, 300), dtype=float)
    data = 100.0 + 10.0 * np.sin(xx / 9.0) * np.cos(yy / 7.0)  # smooth: ~1.4 a pixel
    ours, _cov_ours = reproject.reproject_interp((data, src), grid)
    theirs, _cov_theirs = reproject.reproject_interp((data, fits_src), target,
                                                    shape_out=target.array_shape)
    assert ours.shape == theirs.shape == target.array_shape
    both = np.isfinite(ours) & np.isfinite(theirs)
    assert both.sum() > 0.3 * ours.size  # a rotated grid around the image
    assert abs(np.isfinite(ours).sum() - np.isfinite(theirs).sum()) <= 1e-3 * both.sum()
    # the written-back FITS WCS is within ~1e-3 px of ours away from the lithographic
    # lines (next to them, up to 0.03 px: its tables spread the jumps over a cell)
    gy, gx = np.indices(ours.shape, dtype=float)
    sx, sy = src.world_to_pixel_values(*grid.pixel_to_world_values(gx, gy))
    xl, yl = lithographic_lines(1, (-2000.0, -900.0))
    far = both.copy()
    for v in xl:
        far &= np.abs(sx - v) > 2.0
    for v in yl:
        far &= np.abs(sy - v) > 2.0
    assert far.sum() > 0.5 * both.sum() and far.sum() < both.sum()  # lines inside
    np.testing.assert_allclose(ours[far], theirs[far], rtol=1e-5)
    np.testing.assert_allclose(ours[both], theirs[both], rtol=1e-3)
    # and with our WCS in and astropy's TAN out: the same output as onto the grid
    same, _ = reproject.reproject_interp((data, src), target, shape_out=target.array_shape)
    fin = np.isfinite(same)
    assert np.array_equal(fin, np.isfinite(ours))
    np.testing.assert_allclose(ours[fin], same[fin], rtol=1e-5)


def test_copied_and_pickled_grids_keep_the_fast_path():
    import copy
    import pickle

    grid = wfc3gwcs.output_grid(like=example_tan_target(shape=(300, 400)))
    chip = example_wcs("F606W", 1, shape=(50, 60))
    expected = wfc3gwcs.pixel_map(chip, grid)
    for other in (copy.deepcopy(grid), pickle.loads(pickle.dumps(grid))):
        assert isinstance(other, GridWCS) and other._fast_plan() is not None
        assert np.array_equal(wfc3gwcs.pixel_map(pickle.loads(pickle.dumps(chip)), other),
                              expected)
