"""``wfc3gwcs update``/``attach`` on many images and ``--solution``, run as subprocesses."""

from __future__ import annotations

import hashlib
import subprocess
import sys
from pathlib import Path

import asdf
import numpy as np
import pytest
from astropy.io import fits
from astropy.table import Table
from astropy.wcs import WCS

import wfc3gwcs
from wfc3gwcs.examples import example_solution_with_tables
from wfc3gwcs.wcs.fits import bundled_exposure_path

DATA = Path(bundled_exposure_path())  # the package's copy, the only one


def _run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "wfc3gwcs", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, timeout=600)


def _images(tmp_path, n=3, corrupt=1):
    """``n`` copies of the real header, the ``corrupt``-th with a broken CCDCHIP."""
    paths = []
    for i in range(n):
        p = tmp_path / f"ibc30{i}qrq_flc.fits"
        with fits.open(DATA) as hl:
            copy = fits.HDUList([h.copy() for h in hl])
        if i == corrupt:
            copy["SCI", 1].header["CCDCHIP"] = "junk"
        copy.writeto(p)
        paths.append(p)
    return paths


def test_update_one_image_reads_back_with_tables(tmp_path):
    sol = {c: example_solution_with_tables("F606W", c) for c in (1, 2)}
    solfile = tmp_path / "mine.asdf"
    with asdf.AsdfFile({"solution": [sol[1], sol[2]]}) as af:
        af.write_to(solfile)
    image = tmp_path / "ibc301qrq_flc.fits.gz"
    image.write_bytes(DATA.read_bytes())
    digest = hashlib.sha256(image.read_bytes()).hexdigest()
    out = tmp_path / "out_flc.fits"
    result = _run("update", image, "-o", out, "--solution", solfile, "--wcsname", "MINE")
    assert result.returncode == 0, result.stderr
    assert "SCI,1: rms" in result.stdout and "SCI,2: rms" in result.stdout
    assert hashlib.sha256(image.read_bytes()).hexdigest() == digest
    expected = wfc3gwcs.wcs_from_exposure(DATA, solution=sol)
    with fits.open(out) as hl:
        assert hl["SCI", 1].header["WCSNAME"] == "MINE"
        w = WCS(hl["SCI", 2].header, hl)
        assert w.cpdis1 is not None
        x, y = np.array([10.2, 2000.7, 4000.1]), np.array([20.3, 1200.9, 2040.2])
        ra, dec = expected.wcs["SCI,2"](x, y)
        ra_f, dec_f = w.all_pix2world(x, y, 0)
        assert np.max(np.hypot((ra - ra_f) * np.cos(np.radians(dec)), dec - dec_f)
                      ) * 3.6e6 / 39.773 < 0.01
    again = _run("update", image, "-o", out)
    assert again.returncode == 2 and "--overwrite" in again.stderr


def test_update_many_reports_the_corrupt_one_and_does_the_others(tmp_path):
    _images(tmp_path)
    outdir = tmp_path / "out"
    outdir.mkdir()
    result = _run("update", str(tmp_path / "*_flc.fits"), "--output-dir", outdir)
    assert result.returncode == 1
    assert "ibc301qrq_flc.fits" in result.stderr and "CCDCHIP" in result.stderr
    assert "3 file(s): 2 ok, 1 failed" in result.stdout
    written = sorted(p.name for p in outdir.iterdir())
    assert written == ["ibc300qrq_flc_gwcs.fits", "ibc302qrq_flc_gwcs.fits"]
    with fits.open(outdir / written[0]) as hl:
        assert hl["SCI", 1].header["WCSNAME"] == "WFC3GWCS-BELLINI2011"
    assert not [p for p in outdir.iterdir() if p.name.startswith(".")]  # no temp files


def test_attach_many_with_progress_and_one_failure(tmp_path):
    paths = _images(tmp_path, n=3, corrupt=2)
    result = _run("attach", *paths, "--progress")
    assert result.returncode == 1
    assert "2/3 files" in result.stderr and "3/3 files" in result.stderr  # progress line
    assert "ibc302qrq_flc.fits: error" in result.stderr
    for p in paths[:2]:
        with asdf.open(p.with_name(p.name.replace(".fits", "_gwcs.asdf"))) as af:
            assert set(af["wcs"]) == {"SCI,1", "SCI,2"}
    many = _run("attach", *paths[:2], "-o", tmp_path / "x.asdf")
    assert many.returncode == 2 and "--output-dir" in many.stderr


def test_attach_with_a_solution_of_another_filter_is_refused(tmp_path):
    solfile = tmp_path / "f814w.asdf"
    wfc3gwcs.save(example_solution_with_tables("F814W", 1), solfile)
    image = tmp_path / "ibc301qrq_flc.fits"
    image.write_bytes(DATA.read_bytes())
    result = _run("attach", image, "--solution", solfile)
    assert result.returncode == 2
    assert "F606W" in result.stderr and "F814W" in result.stderr and "--filter" in result.stderr


@pytest.mark.parametrize("how", ["python", "cli"])
def test_correct_with_own_solution(tmp_path, how):
    sol = example_solution_with_tables("F606W", 2, amplitude=0.1)
    x, y = np.array([100.0, 2000.0, 3900.0]), np.array([50.0, 1000.0, 2000.0])
    bundled = np.array(wfc3gwcs.correct(x, y, filter="F606W", chip=2))
    expected = np.array(wfc3gwcs.distortion_model("F606W", 2, solution=sol)(x, y))
    assert np.abs(expected - bundled).max() > 0.01  # the tables make a difference
    if how == "python":
        got = np.array(wfc3gwcs.correct(x, y, filter="F606W", chip=2, solution=sol))
        with pytest.raises(ValueError, match="chip"):
            wfc3gwcs.correct(x, y, filter="F606W", chip=1, solution=sol)
    else:
        solfile = tmp_path / "s.asdf"
        wfc3gwcs.save(sol, solfile)
        table = tmp_path / "t.csv"
        Table({"x": x, "y": y}).write(table)
        result = _run("correct", table, "--filter", "F606W", "--chip", "2", "--solution",
                      solfile)
        assert result.returncode == 0, result.stderr
        t = Table.read(tmp_path / "t_meta.csv")
        got = np.array([t["X"], t["Y"]])
    np.testing.assert_allclose(got, expected, atol=1e-9)
