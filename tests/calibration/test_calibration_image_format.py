"""The Sect. 6 image format: export, import, round trip, bounded memory, bad inputs."""

import tracemalloc

import numpy as np
import pytest
from astropy.io import fits

import wfc3gwcs
from wfc3gwcs.calibration import truth_solutions
from wfc3gwcs.calibration.image_format import (
    export_gc_images,
    gc_image_name,
    import_gc_images,
)
from wfc3gwcs.models import LithographicGrid
from wfc3gwcs.models.polynomial import poly_basis

FULL_CHIP_FLOAT64 = 4096 * 2051 * 8


@pytest.fixture(scope="module")
def truth():
    # Canonical gauge (tables orthogonal to the polynomial terms), jumps at the lines.
    return truth_solutions("F606W", 0.02, seed=5)


@pytest.fixture(scope="module")
def exported(truth, tmp_path_factory):
    directory = tmp_path_factory.mktemp("gc")
    tracemalloc.start()
    paths = export_gc_images([truth[1], truth[2]], directory)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return paths, peak


@pytest.fixture(scope="module")
def imported(exported):
    paths, _ = exported
    out = {}
    for chip, (px, py) in zip((1, 2), (paths[:2], paths[2:]), strict=True):
        tracemalloc.start()
        out[chip] = import_gc_images(px, py, chip, "f606w")
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        out[chip, "peak"] = peak
    return out


def test_files_names_and_headers(exported, truth):
    paths, _ = exported
    assert [p.name for p in paths] == [
        "gc_wfc3uvis_f606w_chip1x.fits", "gc_wfc3uvis_f606w_chip1y.fits",
        "gc_wfc3uvis_f606w_chip2x.fits", "gc_wfc3uvis_f606w_chip2y.fits"]
    with fits.open(paths[2]) as hdul:
        hdr, data = hdul[0].header, hdul[0].data
        assert data.shape == (2051, 4096) and data.dtype == np.dtype(">f4")
        assert hdr["FILTER"] == "F606W" and hdr["CHIP"] == 2 and hdr["CCDCHIP"] == 1
        assert hdr["COORD"] == "X" and hdr["CONVENT"] == "paper"
        assert hdr["TABORIG"] == "fitted"
        assert hdr["LIN_DY"] == pytest.approx(truth[2].linear.dy)
        # Pixel [j, i] holds the meta X of the pixel centre: the model's value at astropy
        # (i, j) = paper (i + 0.5, j + 0.5).
        model = wfc3gwcs.distortion_model("F606W", 2, solution=truth[2])
        i, j = np.array([0, 2048, 4095, 1373]), np.array([0, 1024, 2050, 1139])
        X, _ = model(i.astype(float), j.astype(float))
        np.testing.assert_allclose(data[j, i], X, atol=5e-4)  # float32 spacing 4.9e-4
    assert gc_image_name("F850LP", 1, "Y") == "gc_wfc3uvis_f850lp_chip1y.fits"


@pytest.mark.parametrize("chip", [1, 2])
def test_round_trip_reproduces_every_table_value(imported, truth, chip):
    res = imported[chip]
    sol = res.solution
    assert sol.table_origin == "imported"
    # Issue 10: the round trip reproduces the solution's positions to <= 1e-4 px (measured
    # 5e-6 px max on a 3-px grid of chip 1) ...
    x, y = np.meshgrid(np.arange(-0.5, 4096, 3.3), np.arange(-0.5, 2051, 3.1))
    truth_xy = wfc3gwcs.distortion_model("F606W", chip, solution=truth[chip])(x, y)
    back_xy = wfc3gwcs.distortion_model("F606W", chip, solution=sol)(x, y)
    assert np.hypot(*(np.array(back_xy) - np.array(truth_xy))).max() <= 1e-4
    # ... and each table node to that, up to a smooth (cubic) trend: with the polynomial
    # at the table-corrected position, a cubic trend of ~0.01 px moved between table and
    # polynomial changes positions by only ~1e-2 of itself (the polynomial's gradient), below
    # what float32 images resolve; measured 2e-4 px of such trend at the corner nodes.
    grid = LithographicGrid.for_chip(chip)
    gy, gx = np.meshgrid(grid.y_nodes, grid.x_nodes, indexing="ij")
    span = poly_basis(gx, gy)
    for name in ("table_x", "table_y"):
        d = (getattr(sol, name) - getattr(truth[chip], name)).ravel()
        d = d - span @ np.linalg.lstsq(span, d, rcond=None)[0]
        assert np.abs(d).max() <= 1e-4, (name, np.abs(d).max())
    # the polynomial carries the other side of that trend (and a_1, a_2 are not gauged to 0:
    # the images fix the absolute frame)
    np.testing.assert_allclose(sol.a, truth[chip].a, atol=3e-4)
    np.testing.assert_allclose(sol.b, truth[chip].b, atol=3e-4)
    # and the linear terms the rest of it (measured: 7e-6 px in dy)
    for name in ("dx", "dy", "A", "B", "C", "D", "scale", "DX", "DY"):
        assert getattr(sol.linear, name) == pytest.approx(getattr(truth[chip].linear, name),
                                                          abs=5e-5)
    # Residuals are the float32 rounding of the stored values (spacing <= 4.9e-4 px).
    assert res.rms_x < 2e-4 and res.rms_y < 2e-4
    assert res.max_x < 3e-4 and res.max_y < 3e-4
    assert res.n_pixels == 4096 * 2051


def test_memory_stays_bounded(exported, imported):
    _, export_peak = exported
    assert export_peak < FULL_CHIP_FLOAT64
    for chip in (1, 2):
        assert imported[chip, "peak"] < 2 * FULL_CHIP_FLOAT64


@pytest.mark.parametrize(("filter", "chip"), [("F606W", 1), ("F225W", 2), ("F850LP", 2)])
def test_released_solutions_round_trip(tmp_path, filter, chip):
    # The bundled released solutions (real tables, not in the canonical gauge), read back
    # as plain arrays (no header: the linear terms default to the bundled ones): the
    # import recovers the same released-form map, meta frame, to <= 1e-4 px everywhere.
    sol = wfc3gwcs.bundled_solution(filter, chip)
    assert sol.table_origin == "released" and sol.table_x.any()
    px, py = export_gc_images(sol, tmp_path)
    res = import_gc_images(fits.getdata(px), fits.getdata(py), chip, filter)
    model = wfc3gwcs.distortion_model(filter, chip, solution=sol)
    back = wfc3gwcs.distortion_model(filter, chip, solution=res.solution)
    gy, gx = np.mgrid[0:2051:7, 0:4096:7].astype(float)
    edges = np.array([0.0, 4095.0, 22.999, 23.001, 1372.999, 1373.001])
    gx = np.concatenate([gx.ravel(), np.repeat(edges, 50)])
    gy = np.concatenate([gy.ravel(), np.tile(np.linspace(0, 2050, 50), edges.size)])
    d = np.subtract(model(gx, gy), back(gx, gy))
    assert np.abs(d).max() <= 1e-4, np.abs(d).max()
    # The tables come back up to their patterns 1 and y~ (carried by the polynomial too).
    assert np.abs(res.solution.table_x - sol.table_x).max() < 0.02
    assert res.rms_x < 2e-4 and res.rms_y < 2e-4


def test_bad_inputs(exported):
    paths, _ = exported
    with pytest.raises(ValueError, match="filter F606W, not F814W"):
        import_gc_images(paths[0], paths[1], 1, "F814W")
    with pytest.raises(ValueError, match="chip 1, not 2"):
        import_gc_images(paths[0], paths[1], 2, "F606W")
    with pytest.raises(ValueError, match="holds coordinate Y"):
        import_gc_images(paths[1], paths[0], 1, "F606W")
    with pytest.raises(ValueError, match="4096 x 2051"):
        import_gc_images(np.zeros((10, 10)), np.zeros((10, 10)), 1, "F606W")
    with pytest.raises(FileExistsError):
        export_gc_images(wfc3gwcs.bundled_solution("F606W", 1), paths[0].parent)
