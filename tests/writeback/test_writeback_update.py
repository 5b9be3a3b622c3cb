"""update_fits: the pipeline WCS written back as TAN-SIP + look-up tables, read by astropy.wcs.

Checked as a user of the written file would: plain ``astropy.wcs.WCS(header, hdulist)`` of
the file on disk against our gwcs (``wcs_from_exposure``) on a dense grid that does not sit
on the table nodes, both chips of the real ibc301qrq header, with the bundled solution and
with solutions carrying look-up tables that jump at the lithographic lines. Tolerances are
the targets (rms 0.002 px; max 0.01 px beyond 1 px of a line), not measured numbers.
"""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

import numpy as np
import pytest
from astropy.coordinates import SkyCoord
from astropy.io import fits
from astropy.wcs import WCS

import wfc3gwcs
from wfc3gwcs.examples import example_solution_with_tables
from wfc3gwcs.wcs import wcs_from_exposure
from wfc3gwcs.wcs.fits import bundled_exposure_path
from wfc3gwcs.writeback.lookup import lithographic_lines

DATA = Path(bundled_exposure_path())  # the package's copy, the only one
RMS_TARGET, MAX_TARGET, MARGIN = 0.002, 0.01, 1.0


def _tables(amplitude: float = 0.02):
    return {c: example_solution_with_tables("F606W", c, seed=10 + c, amplitude=amplitude)
            for c in (1, 2)}


def _errors(gw, w: WCS, chip: int, step: float = 2.71):
    """Error (px) of ``w`` vs ``gw`` on a grid every ``step`` px, and the near-line mask."""
    nx, ny = gw.pixel_shape
    x, y = np.meshgrid(np.arange(-0.41, nx - 0.5, step), np.arange(-0.33, ny - 0.5, step))
    ra, dec = gw(x, y)
    ra_f, dec_f = w.all_pix2world(x, y, 0)
    sep = SkyCoord(ra, dec, unit="deg").separation(SkyCoord(ra_f, dec_f, unit="deg"))
    scale = gw.wfc3gwcs_meta["pointing"]["vafactor"] * wfc3gwcs.conventions.PLATE_SCALE_MAS
    px = sep.to_value("mas") / (scale * gw.wfc3gwcs_meta["pointing"]["scale_ratio"])
    xl, yl = lithographic_lines(chip)
    near = np.zeros(x.shape, dtype=bool)
    for v in xl:
        near |= np.abs(x - v) <= MARGIN
    for v in yl:
        near |= np.abs(y - v) <= MARGIN
    return px, near


@pytest.fixture(scope="module", params=["bundled", "tables"])
def written(request, tmp_path_factory):
    solution = None if request.param == "bundled" else _tables()
    d = tmp_path_factory.mktemp(request.param)
    src = d / "ibc301qrq_flc.fits.gz"
    src.write_bytes(DATA.read_bytes())
    before = hashlib.sha256(src.read_bytes()).hexdigest()
    dst = d / "out_flc.fits"
    result = wfc3gwcs.update_fits(src, dst, solution=solution, wcsname="TEST-WCS")
    return {"src": src, "dst": dst, "before": before, "result": result,
            "solution": solution, "exposure": wcs_from_exposure(DATA, solution=solution)}


@pytest.mark.parametrize("label", ["SCI,1", "SCI,2"])
def test_written_file_read_by_astropy_meets_the_targets(written, label):
    exposure = written["exposure"]
    with fits.open(written["dst"]) as hl:
        w = WCS(hl[label.split(",")[0], int(label[-1])].header, hl)
    chip = exposure.chips[label].chip
    px, near = _errors(exposure.wcs[label], w, chip)
    assert np.sqrt(np.mean(px[~near]**2)) <= RMS_TARGET
    assert px[~near].max() <= MAX_TARGET
    if written["solution"] is not None:  # the tables survive: SIP alone would not do
        assert w.cpdis1 is not None and w.cpdis2 is not None and w.det2im1 is not None
        sip_only = WCS(w.to_header(relax=True))
        px_sip, _ = _errors(exposure.wcs[label], sip_only, chip, step=17.3)
        assert px_sip.max() > 5 * MAX_TARGET
    # the recorded figures are those of the written file (recomputed here on another grid)
    with fits.open(written["dst"]) as hl:
        h = hl[label.split(",")[0], int(label[-1])].header
    assert h["DPERRFRM"] <= RMS_TARGET and h["DPERRFMX"] <= MAX_TARGET
    rms_far = np.sqrt(np.mean(px[~near]**2))
    assert abs(h["DPERRFRM"] - rms_far) <= 0.5 * h["DPERRFRM"] + 1e-6
    # the figures over the whole chip include the lines' neighbourhood: no point of this
    # independent grid (near the lines too) is worse than the recorded maximum
    assert px.max() <= h["DPERRMAX"] * 1.05 + 1e-6
    assert h["DPERRMAX"] >= h["DPERRFMX"]


def test_written_wcs_is_in_the_form_stwcs_writes(written):
    """CD (no PC/CDELT), forward SIP only: what drizzlepac rewrites in a copy without
    leaving anything behind that wcslib would read first."""
    with fits.open(written["dst"]) as hl:
        for v in (1, 2):
            h = hl["SCI", v].header
            assert all(f"CD{i}_{j}" in h for i in (1, 2) for j in (1, 2))
            assert not [k for k in h if re.fullmatch(r"(PC\d_\d|CDELT\d|(AP|BP)_\w+)", k)]
            assert h["CTYPE1"] == "RA---TAN-SIP" and "A_ORDER" in h
            cd = np.array([[h["CD1_1"], h["CD1_2"]], [h["CD2_1"], h["CD2_2"]]])
            assert h["ORIENTAT"] == pytest.approx(np.degrees(np.arctan2(cd[0, 1], cd[1, 1])))
            assert h["IDCSCALE"] == pytest.approx(wfc3gwcs.conventions.PLATE_SCALE_MAS / 1e3)
            # the IDC linear terms keep the rotation that related them to the old CD
            oc = np.array([[h["OCX11"], h["OCX10"]], [h["OCY11"], h["OCY10"]]])
            rot = 3600 * cd @ np.linalg.inv(oc)
            np.testing.assert_allclose(rot @ rot.T, np.eye(2), atol=1e-6)


def test_jumps_survive_across_a_line():
    """Straddling a vertical line, the written WCS jumps with the solution (both sides)."""
    sol = _tables(amplitude=0.05)
    result = wfc3gwcs.fits_wcs_extensions(DATA, solution=sol)
    with fits.open(DATA) as hl:
        out = result.apply(hl)
    gw = result.exposure.wcs["SCI,1"]
    w = WCS(out["SCI", 1].header, out)
    xl = lithographic_lines(1)[0][3]
    y = np.linspace(50, 2000, 40)
    for dx in (-1.5, 1.5):
        px, _ = _errors_at(gw, w, np.full_like(y, xl + dx), y)
        assert px.max() <= MAX_TARGET
    jump_true = _sky_step(gw, xl, y)
    jump_fits = _sky_step(lambda a, b: w.all_pix2world(a, b, 0), xl, y)
    assert np.max(np.abs(jump_true)) > 5 * MAX_TARGET  # a real jump is being tested
    assert np.max(np.abs(jump_true - jump_fits)) <= 2 * MAX_TARGET


def _errors_at(gw, w, x, y):
    ra, dec = gw(x, y)
    ra_f, dec_f = w.all_pix2world(x, y, 0)
    sep = SkyCoord(ra, dec, unit="deg").separation(SkyCoord(ra_f, dec_f, unit="deg"))
    return sep.to_value("mas") / wfc3gwcs.conventions.PLATE_SCALE_MAS, None


def _sky_step(f, xl, y):
    """Sky offset (px, along RA*cos(dec)) between x = xl + 1.5 and xl - 1.5, minus 3 px."""
    ra1, dec1 = f(np.full_like(y, xl - 1.5), y)
    ra2, dec2 = f(np.full_like(y, xl + 1.5), y)
    a, b = SkyCoord(ra1, dec1, unit="deg"), SkyCoord(ra2, dec2, unit="deg")
    return a.separation(b).to_value("mas") / wfc3gwcs.conventions.PLATE_SCALE_MAS - 3.0


def test_previous_wcs_is_kept_whole_in_a_headerlet(written):
    """The old primary WCS (with its SIP) and the alternates that shared its distortion
    are headerlets; only the OPUS key stays an alternate; restore gives the source back."""
    from wfc3gwcs.writeback.headerlet import find_headerlets, read_headerlet

    with fits.open(DATA) as src, fits.open(written["dst"]) as out:
        names = find_headerlets(out)
        assert written["result"].archive == src["SCI", 1].header["WCSNAME"] in names
        assert out[0].header["WGARCHIV"] == written["result"].archive
        hl = read_headerlet(out[names[written["result"].archive]])
        assert hl[0].header["DISTNAME"] == src[0].header["DISTNAME"]
        for v in (1, 2):
            old, new = src["SCI", v].header, out["SCI", v].header
            assert new["WCSNAME"] == "TEST-WCS" and new["WCSNAMEO"] == old["WCSNAMEO"]
            assert not [k for k in new if re.fullmatch(r"WCSNAME[A-NP-Z]", k)]
            sip = hl["SIPWCS", v].header
            for k in ("CRVAL1", "CRPIX2", "CD1_1", "CTYPE1", "A_2_0", "B_0_4", "OCX10"):
                assert sip[k] == old[k]
        restored = wfc3gwcs.restore_wcs(out)
        x, y = np.meshgrid(np.linspace(0, 4095, 37), np.linspace(0, 2050, 23))
        for v in (1, 2):
            a = WCS(src["SCI", v].header, src).all_pix2world(x, y, 0)
            b = WCS(restored["SCI", v].header, restored).all_pix2world(x, y, 0)
            np.testing.assert_array_equal(a, b)
            for k in "ABC":  # the alternates are back, to the digit
                assert restored["SCI", v].header[f"CD1_1{k}"] == src["SCI", v].header[
                    f"CD1_1{k}"]
        for k in ("IDCTAB", "NPOLFILE", "SIPNAME", "DISTNAME"):
            assert restored[0].header[k] == src[0].header[k]


def test_update_of_the_restored_file_gives_the_same_file(written, tmp_path):
    restored = tmp_path / "r_flc.fits"
    assert wfc3gwcs.restore_fits(written["dst"], restored) == written["result"].archive
    again = tmp_path / "again_flc.fits"
    wfc3gwcs.update_fits(restored, again, solution=written["solution"], wcsname="TEST-WCS")
    with fits.open(written["dst"]) as first, fits.open(again) as second:
        assert [(h.name, h.ver) for h in first] == [(h.name, h.ver) for h in second]
        for v in (1, 2):
            a, b = first["SCI", v].header, second["SCI", v].header
            assert [c.image for c in a.cards] == [c.image for c in b.cards]
        for h1, h2 in zip(first, second, strict=True):
            if h1.name in ("WCSDVARR", "D2IMARR"):
                np.testing.assert_array_equal(h1.data, h2.data)


def test_identity_keywords_name_this_solution(written):
    with fits.open(written["dst"]) as out:
        h = out[0].header
        tag = "bellini2011_F606W" if written["solution"] is None else h["IDCTAB"][:-9]
        if written["solution"] is not None:  # another solution never takes the name
            assert re.fullmatch(r"wg[0-9a-f]{9}_F606W", tag)
        assert h["IDCTAB"] == f"{tag}_idc.fits"
        assert h["NPOLFILE"] == f"{tag}_npl.fits" and h["D2IMFILE"] == f"{tag}_d2i.fits"
        assert h["SIPNAME"] == f"ibc301qrq_{tag}"
        assert h["DISTNAME"] == f"ibc301qrq_{tag}-{tag}-{tag}"
        assert out["SCI", 1].header["IDCTAB"] == h["IDCTAB"]


def test_source_unchanged(written):
    assert hashlib.sha256(written["src"].read_bytes()).hexdigest() == written["before"]


def test_s_region_updated_where_the_source_has_one(tmp_path):
    """A pipeline file's S_REGION follows the new WCS; none is added where there was none
    (a drizzled product would inherit a chip's footprint from the first input)."""
    with fits.open(DATA) as hl:
        copy = fits.HDUList([h.copy() for h in hl])
    copy["SCI", 1].header["S_REGION"] = "POLYGON ICRS 0 0 1 0 1 1"
    copy.writeto(tmp_path / "s_flc.fits")
    result = wfc3gwcs.update_fits(tmp_path / "s_flc.fits", tmp_path / "o.fits")
    with fits.open(tmp_path / "o.fits") as out:
        region = out["SCI", 1].header["S_REGION"].split()
        assert region[:2] == ["POLYGON", "ICRS"]
        corners = np.array(region[2:], dtype=float).reshape(-1, 2)
        np.testing.assert_allclose(corners, result.exposure.wcs["SCI,1"].footprint(),
                                   atol=1e-7)
        assert "S_REGION" not in out["SCI", 2].header


def test_refuses_to_overwrite_and_leaves_no_partial_file(tmp_path):
    dst = tmp_path / "out.fits"
    dst.write_bytes(b"keep me")
    with pytest.raises(FileExistsError, match="overwrite"):
        wfc3gwcs.update_fits(DATA, dst)
    assert dst.read_bytes() == b"keep me"
    broken = tmp_path / "broken.fits"
    with fits.open(DATA) as hl:
        copy = fits.HDUList([h.copy() for h in hl])
    copy["SCI", 2].header["CCDCHIP"] = 7
    copy.writeto(broken)
    with pytest.raises(ValueError, match="CCDCHIP"):
        wfc3gwcs.update_fits(broken, tmp_path / "never.fits")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["broken.fits", "out.fits"]


def test_solution_for_another_filter_is_refused(tmp_path):
    sol = example_solution_with_tables("F814W", 1)
    with pytest.raises(ValueError, match=r"F606W.*F814W"):
        wfc3gwcs.update_fits(DATA, tmp_path / "o.fits", solution=sol)


def test_provenance_keywords_travel_with_the_written_file(tmp_path):
    # Issue 12 item 4: the solution's origin, its reference, the table origin and the
    # pointing fit are recorded in each SCI header of the write-back.
    dst = wfc3gwcs.update_fits(DATA, tmp_path / "p_flc.fits").exposure
    with fits.open(tmp_path / "p_flc.fits") as hl:
        for label in ("SCI,1", "SCI,2"):
            h = hl["SCI", int(label[-1])].header
            meta = dst.wcs[label].wfc3gwcs_meta
            assert h["WGSOLN"] == "bundled released"
            assert h["WGBIBCOD"] == "2011PASP..123..622B"
            assert h["WGTABLE"] == "released"
            assert h["WGFITRMS"] == pytest.approx(meta["pointing_fit"]["rms_px"])


def test_write_back_raises_no_header_warning(tmp_path):
    # every card fits in 80 characters: astropy would truncate a comment with a warning
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", fits.verify.VerifyWarning)
        wfc3gwcs.update_fits(DATA, tmp_path / "w_flc.fits")
