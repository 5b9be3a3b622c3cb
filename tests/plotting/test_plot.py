"""Pictures: what is drawn is the solution's numbers; the CLI writes real image files."""

from __future__ import annotations

import subprocess
import sys

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest

import wfc3gwcs
from wfc3gwcs import plotting
from wfc3gwcs.astrometry import align, pixel_area_map
from wfc3gwcs.distortion import correction_model
from wfc3gwcs.examples import example_solution_with_tables, example_wcs
from wfc3gwcs.models.lithographic import X_LINES, Y_LINE, LithographicGrid


@pytest.fixture(autouse=True)
def close_figures():
    yield
    plt.close("all")


def test_component_vectors_are_the_solution(rng):
    sol = example_solution_with_tables("F606W", 2)
    x, y, dx, dy = plotting.component_vectors("F606W", 2, "correction", step=256, solution=sol)
    xc, yc = correction_model(sol)(x, y)
    np.testing.assert_allclose(dx, xc - x, atol=1e-9)
    np.testing.assert_allclose(dy, yc - y, atol=1e-9)
    _, _, tx, ty = plotting.component_vectors("F606W", 2, "table", step=256, solution=sol)
    _, _, px, py = plotting.component_vectors("F606W", 2, "polynomial", step=256, solution=sol)
    np.testing.assert_allclose(tx + px, dx, atol=1e-12)
    np.testing.assert_allclose(ty + py, dy, atol=1e-12)
    assert 0.005 < np.abs(tx).max() < 0.2
    # "nonlinear" has no linear part left.
    _, _, nx, ny = plotting.component_vectors("F606W", 2, "nonlinear", step=256, solution=sol)
    design = np.column_stack([np.ones(x.size), x.ravel(), y.ravel()])
    for comp in (nx, ny):
        coef, *_ = np.linalg.lstsq(design, comp.ravel(), rcond=None)
        assert np.abs(coef).max() < 1e-9
    assert np.abs(nx).max() > 1.0  # the cubic is pixels, not zero
    with pytest.raises(ValueError, match="component must be one of"):
        plotting.component_vectors("F606W", 1, "meta")


def test_distortion_map_draws_arrows_and_lithographic_lines():
    fig = plotting.plot_distortion("F814W", (1, 2), "polynomial", step=256, magnification=3)
    axes = fig.axes
    assert len(axes) == 2
    assert "chip[2]" in axes[0].get_title(loc="right")  # chip[2] on top
    quiver = axes[1].collections[0]
    _, _, dx, dy = plotting.component_vectors("F814W", 1, "polynomial", step=256)
    np.testing.assert_allclose(quiver.U, (dx * 3).ravel())
    np.testing.assert_allclose(quiver.V, (dy * 3).ravel())
    verticals = sorted(ln.get_xdata()[0] for ln in axes[1].lines
                       if ln.get_xdata()[0] == ln.get_xdata()[1])
    horizontals = [ln.get_ydata()[0] for ln in axes[1].lines
                   if ln.get_ydata()[0] == ln.get_ydata()[1]]
    assert verticals == pytest.approx(list(X_LINES))
    assert horizontals == [Y_LINE[1]]
    assert "arrows x 3" in fig._suptitle.get_text()


def test_one_arrow_per_table_cell():
    x, y, dx, _ = plotting.component_vectors("F606W", 2, "table", step=None)
    assert x.shape == (18, 38)
    grid = LithographicGrid.for_chip(2)
    cols = grid.cell("x", x[0])
    rows = grid.cell("y", y[:, 0])
    np.testing.assert_array_equal(cols, np.arange(38))  # one point in each cell
    np.testing.assert_array_equal(rows, np.arange(18))
    sol = wfc3gwcs.bundled_solution("F606W", 2)
    expected, _ = LithographicGrid.for_chip(2).interpolate(sol.table_x, sol.table_y, x, y)
    np.testing.assert_array_equal(dx, expected)  # the released tables, cell by cell
    assert dx.any()


def test_table_origin_is_said_so():
    paper = {1: wfc3gwcs.bundled_solution("F606W", 1, source="paper")}
    fig = plotting.plot_distortion("F606W", 1, "table", solutions=paper)
    assert "zero tables" in fig._suptitle.get_text()
    fig = plotting.plot_table("F606W", 1, solutions=paper)
    assert "does not print" in fig.axes[0].get_title()
    fig = plotting.plot_table("F606W", 1)
    assert "released routine" in fig.axes[0].get_title()


def test_table_map_shows_the_table_values():
    sols = {c: example_solution_with_tables("F606W", c, seed=c) for c in (1, 2)}
    fig = plotting.plot_table("F606W", (1, 2), solutions=sols)
    mesh = fig.axes[2].collections[0]  # chip 1, table x (chip 2 is the first row)
    np.testing.assert_allclose(np.asarray(mesh.get_array()).reshape(18, 38),
                               sols[1].table_x)


def test_pixel_area_map_image_is_the_map():
    fig = plotting.plot_pixel_area("F606W", 2, step=32, contours=False)
    data = fig.axes[0].images[0].get_array()
    np.testing.assert_allclose(data, pixel_area_map("F606W", 2, step=32))
    # sample centres at paper (i * 32 + 0.5): extent starts half a step before pixel 0.5
    x_lo, x_hi, _, _ = fig.axes[0].images[0].get_extent()
    assert (x_lo, x_hi) == (0.5 - 16, 0.5 - 16 + 128 * 32)
    assert "max/min - 1" in fig._suptitle.get_text()


def test_pointing_residuals_on_the_bundled_header():
    res = plotting.pointing_residuals(step=256)
    assert set(res) == {"SCI,1", "SCI,2"}
    for x, y, dx, dy, chip in res.values():
        assert 0 < y.min() and y.max() < 2051
        r = np.hypot(dx, dy)
        # issue 3: the two solutions agree to <= 0.03 px rms, 0.2 px max
        assert np.sqrt(np.mean(r**2)) < 0.03 and r.max() < 0.2
        assert 0 < x.min() and x.max() < 4096 and chip in (1, 2)
    fig = plotting.plot_pointing_residuals(step=256)
    assert "rms" in fig.axes[0].get_title(loc="right")
    title = fig._suptitle.get_text()  # issue 12: names the image, the filter and the grid
    assert "2chipC.fits.gz" in title and "F606W" in title and "256-px grid" in title


def test_alignment_residuals_figure(rng):
    w = example_wcs("F606W", 1)
    x, y = rng.uniform(0, 4095, 40), rng.uniform(0, 2050, 40)
    sky = w.pixel_to_world(x, y)
    dec = sky.dec.deg + rng.normal(0, 1e-3 / 3600, 40)
    dec[0] += 1 / 3600
    _, fit = align(w, (x, y), (sky.ra.deg, dec), fit="shift")
    fig = plotting.plot_alignment_residuals(fit, [(x, y)])
    assert "rejected" in fig._suptitle.get_text()
    assert len(fig.axes[0].lines[0].get_xdata()) == fit.n_rejected >= 1
    with pytest.raises(ValueError, match="xy lists"):
        plotting.plot_alignment_residuals(fit, [(x, y), (x, y)])


@pytest.mark.parametrize("kind, extra", [("distortion", ["--component", "nonlinear"]),
                                         ("table", ["--chip", "1"]),
                                         ("pam", ["--units", "arcsec2", "--step", "64"]),
                                         ("residuals", ["--step", "512"])])
def test_cli_plot_writes_png(tmp_path, kind, extra):
    out = tmp_path / "sub" / f"{kind}.png"
    proc = subprocess.run([sys.executable, "-m", "wfc3gwcs", "plot", kind, "-o", str(out),
                           "--dpi", "40", *extra], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    image = plt.imread(out)
    assert image.shape[0] > 100 and image.std() > 0.01  # not blank


def test_cli_plot_errors(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "wfc3gwcs", "plot", "residuals", "-o",
                           str(tmp_path / "r.png"), "--image", str(tmp_path / "none.fits")],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2 and "no such image" in proc.stderr
    proc = subprocess.run([sys.executable, "-m", "wfc3gwcs", "plot", "pam", "-o",
                           str(tmp_path / "p.png"), "--filter", "F999W"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2 and "no solution for filter" in proc.stderr
    assert wfc3gwcs.FILTERS[0] in proc.stderr


def test_cli_plot_table_from_a_saved_solution(tmp_path):
    solution = example_solution_with_tables("F606W", 2, seed=3)
    path = wfc3gwcs.save(solution, tmp_path / "fitted.asdf")
    out = tmp_path / "table.png"
    proc = subprocess.run([sys.executable, "-m", "wfc3gwcs", "plot", "table", "--chip", "2",
                           "--solution", str(path), "-o", str(out), "--dpi", "40"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    zero = tmp_path / "zero.png"
    subprocess.run([sys.executable, "-m", "wfc3gwcs", "plot", "table", "--chip", "2", "-o",
                    str(zero), "--dpi", "40"], check=True, capture_output=True, timeout=300)
    assert plt.imread(out).std() > plt.imread(zero).std()  # the fitted table is drawn
    proc = subprocess.run([sys.executable, "-m", "wfc3gwcs", "plot", "table", "--filter",
                           "F814W", "--solution", str(path), "-o", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2 and "pass --filter F606W" in proc.stderr


def test_cli_without_matplotlib_says_so(tmp_path):
    code = ("import sys; sys.modules['matplotlib'] = None\n"
            "from wfc3gwcs.cli import main\n"
            f"sys.exit(main(['plot', 'pam', '-o', {str(tmp_path / 'p.png')!r}]))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 2 and "matplotlib is not installed" in proc.stderr
    assert not (tmp_path / "p.png").exists()
