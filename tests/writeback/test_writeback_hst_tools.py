"""The written-back file read by the HST tools themselves: stwcs, its headerlets, drizzlepac.

Issue 23: the WCS in the form stwcs writes (CD, forward SIP, look-up tables), read by
``HSTWCS`` as our gwcs; the previous WCS restored by stwcs's own
``restore_from_headerlet`` as the source had it; a headerlet made by stwcs from the written
file names this solution; and, where drizzlepac installs (the ``drizzlepac`` extra), the
header of an AstroDrizzle product of a full-size exposure puts the stars where they are.
Tolerances are the issue's targets, not measured numbers.
"""

from __future__ import annotations

import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
from astropy.io import fits
from astropy.wcs import WCS

import wfc3gwcs
from wfc3gwcs.conventions import PLATE_SCALE_MAS
from wfc3gwcs.wcs import wcs_from_exposure
from wfc3gwcs.wcs.fits import bundled_exposure_path

stwcs = pytest.importorskip("stwcs", reason="stwcs is in the test extra")
from stwcs.wcsutil import HSTWCS, headerlet  # noqa: E402

DATA = Path(bundled_exposure_path())
TAG = "bellini2011_F606W"


@pytest.fixture(autouse=True)
def _own_directory(tmp_path, monkeypatch):
    """stwcs writes headerlet.log into the working directory: keep it out of the tree."""
    monkeypatch.chdir(tmp_path)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    d = tmp_path_factory.mktemp("hst")
    result = wfc3gwcs.update_fits(DATA, d / "w_flc.fits")
    return {"dir": d, "dst": d / "w_flc.fits", "result": result,
            "exposure": wcs_from_exposure(DATA)}


def _px(a, b) -> np.ndarray:
    """Separation (meta pixels) of two (ra, dec) arrays in degrees."""
    dra = (a[0] - b[0]) * np.cos(np.radians(a[1]))
    return np.hypot(dra, a[1] - b[1]) * 3.6e6 / PLATE_SCALE_MAS


def _grid(step: float = 5.3):
    return np.meshgrid(np.arange(-0.3, 4095.5, step), np.arange(-0.2, 2050.5, step))


@pytest.mark.parametrize("v", [1, 2])
def test_hstwcs_of_the_written_file_is_our_wcs(written, v):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        hw = HSTWCS(str(written["dst"]), ext=("SCI", v))
    x, y = _grid()
    px = _px(written["exposure"].wcs[f"SCI,{v}"](x, y), hw.all_pix2world(x, y, 0))
    assert np.sqrt(np.mean(px**2)) <= 0.002
    with fits.open(written["dst"]) as hl:
        h = hl["SCI", v].header
        assert hw.orientat == pytest.approx(h["ORIENTAT"], abs=1e-9)
        # stwcs's plate scale: the length of the CD's first column (None with a PC matrix)
        assert hw.pscale == pytest.approx(3600 * np.hypot(h["CD1_1"], h["CD2_1"]), rel=1e-12)
    assert hw.pscale == pytest.approx(PLATE_SCALE_MAS / 1e3, rel=0.01)


def test_stwcs_restores_the_previous_wcs_and_update_gives_the_file_again(written, tmp_path):
    restored = tmp_path / "r_flc.fits"
    shutil.copy(written["dst"], restored)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        headerlet.restore_from_headerlet(str(restored), hdrname=written["result"].archive,
                                         archive=False, force=True)
    x, y = _grid(17.1)
    with fits.open(DATA) as src, fits.open(restored) as r:
        for v in (1, 2):
            before = WCS(src["SCI", v].header, src).all_pix2world(x, y, 0)
            after = WCS(r["SCI", v].header, r).all_pix2world(x, y, 0)
            assert _px(before, after).max() <= 1e-6
    again = tmp_path / "again_flc.fits"
    wfc3gwcs.update_fits(restored, again)
    with fits.open(written["dst"]) as first, fits.open(again) as second:
        assert [(h.name, h.ver) for h in first] == [(h.name, h.ver) for h in second]
        for v in (1, 2):  # stwcs rewrites the WCS to ~1e-7 px: the pointing refits
            a, b = first["SCI", v].header, second["SCI", v].header
            # stwcs's own additions on restoring stay (astropy's MJDREF, its HISTORY, the
            # primary's reference files repeated, which now name this solution)
            assert set(b) - set(a) <= {"MJDREF", "HISTORY", "NPOLFILE", "D2IMFILE"}
            assert set(a) <= set(b)
            for k in ("NPOLFILE", "D2IMFILE"):
                assert b.get(k, second[0].header[k]) == second[0].header[k]
            assert {k: a[k] for k in a if isinstance(a[k], str)} == {
                k: b[k] for k in a if isinstance(a[k], str)}
            w1, w2 = WCS(a, first).all_pix2world(x, y, 0), WCS(b, second).all_pix2world(x, y, 0)
            assert _px(w1, w2).max() <= 1e-5
        for name in ("WCSDVARR", "D2IMARR"):
            for v in (1, 2, 3, 4):
                np.testing.assert_allclose(first[name, v].data, second[name, v].data,
                                           atol=1e-6)


def test_headerlet_made_by_stwcs_names_this_solution(written):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        hlet = headerlet.create_headerlet(str(written["dst"]), hdrname="mine")
    ph = hlet[0].header
    assert ph["DISTNAME"] == f"ibc301qrq_{TAG}-{TAG}-{TAG}"
    assert ph["SIPNAME"] == f"ibc301qrq_{TAG}"
    assert ph["NPOLFILE"] == f"{TAG}_npl.fits" and ph["D2IMFILE"] == f"{TAG}_d2i.fits"
    assert ph["WCSNAME"] == wfc3gwcs.writeback.update.DEFAULT_WCSNAME
    assert sum(h.name == "WCSDVARR" for h in hlet) == 4
    assert sum(h.name == "D2IMARR" for h in hlet) == 4


def test_updatewcs_refuses_rather_than_replacing_the_solution(written, tmp_path):
    """stwcs.updatewcs recomputes a WCS from IDCTAB/NPOLFILE: they name files that do not
    exist, so it stops instead of deleting the tables (what NPOLFILE = 'N/A' would do)."""
    from stwcs.updatewcs import updatewcs

    copy = tmp_path / "u_flc.fits"
    shutil.copy(written["dst"], copy)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(OSError, match=f"{TAG}_idc.fits"):
            updatewcs(str(copy), use_db=False)
    with fits.open(copy) as hl:
        assert sum(h.name == "WCSDVARR" for h in hl) == 4


def test_astrodrizzle_product_header_puts_the_stars_where_they_are(tmp_path):
    pytest.importorskip("drizzlepac", reason="drizzlepac: pip install '.[drizzlepac]'")
    from drizzlepac import astrodrizzle

    from wfc3gwcs.testing.exposures import centroids, synthetic_exposure

    truth = synthetic_exposure(tmp_path / "syn_flc.fits", n_stars=300)
    wfc3gwcs.update_fits(tmp_path / "syn_flc.fits", tmp_path / "in_flc.fits")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        astrodrizzle.AstroDrizzle(
            "in_flc.fits", output="out", updatewcs=False, build=False, skysub=False,
            driz_separate=False, median=False, blot=False, driz_cr=False, static=False,
            final_wcs=True, final_rot=0.0, final_scale=0.04, final_bits="0",
            context=False, clean=True, in_memory=True, num_cores=1, stepsize=1)
    header, image = fits.getheader("out_drc_sci.fits"), fits.getdata("out_drc_sci.fits")
    assert not [k for k in header if k in ("PC1_1", "PC1_2", "PC2_1", "PC2_2", "CDELT1",
                                           "CDELT2") or k.startswith(("AP_", "BP_", "DPERR"))]
    assert "S_REGION" not in header
    x, y = WCS(header).all_world2pix(truth[:, 3], truth[:, 4], 0)
    dx, dy = centroids(image, x, y)
    ok = np.isfinite(dx)
    assert ok.sum() > 300
    assert np.sqrt(np.mean(dx[ok] ** 2 + dy[ok] ** 2)) <= 0.02


def test_cli_update_then_restore_gives_the_source_wcs_back(tmp_path):
    import subprocess
    import sys

    image = tmp_path / "ibc301qrq_flc.fits"
    image.write_bytes(DATA.read_bytes())
    run = [sys.executable, "-m", "wfc3gwcs"]
    up = subprocess.run([*run, "update", str(image), "-o", str(tmp_path / "u.fits")],
                        capture_output=True, text=True, timeout=300)
    assert up.returncode == 0, up.stderr
    assert "headerlet 'IDC_v5r1512gi'" in up.stdout
    back = subprocess.run([*run, "restore", str(tmp_path / "u.fits"), "-o",
                           str(tmp_path / "r.fits")], capture_output=True, text=True,
                          timeout=300)
    assert back.returncode == 0, back.stderr
    x, y = _grid(31.7)
    with fits.open(DATA) as src, fits.open(tmp_path / "r.fits") as r:
        for v in (1, 2):
            np.testing.assert_array_equal(WCS(src["SCI", v].header, src).all_pix2world(x, y, 0),
                                          WCS(r["SCI", v].header, r).all_pix2world(x, y, 0))
    bad = subprocess.run([*run, "restore", str(image), "-o", str(tmp_path / "n.fits")],
                         capture_output=True, text=True, timeout=300)
    assert bad.returncode != 0 and "WGARCHIV" in bad.stderr
    assert not (tmp_path / "n.fits").exists()
