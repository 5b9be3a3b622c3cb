"""wcs_from_fits on the real ibc301qrq header: acceptance figures, subarrays, refusals."""

from __future__ import annotations

import hashlib
import logging
from pathlib import Path

import numpy as np
import pytest
from astropy.io import fits

import wfc3gwcs.wcs as wcs_module
from wfc3gwcs.conventions import PLATE_SCALE_MAS
from wfc3gwcs.wcs import (
    HeaderError,
    bundled_exposure_path,
    header_agreement,
    read_chip_header,
    wcs_from_exposure,
    wcs_from_fits,
)

DATA = Path(bundled_exposure_path())  # the package's copy, the only one


@pytest.fixture(scope="module")
def exposure():
    return wcs_from_exposure(DATA)


def _copy() -> fits.HDUList:
    with fits.open(DATA) as h:
        return fits.HDUList([hdu.copy() for hdu in h])


def test_bundled_file_is_ibc301qrq_f606w():
    assert DATA.is_file() and DATA.parent == Path(wcs_module.__file__).parent / "data"
    with fits.open(DATA) as h:
        assert h[0].header["FILENAME"].strip() == "ibc301qrq_flt.fits"
        assert h[0].header["FILTER"].strip() == "F606W"
        assert h[0].header["DATE-OBS"] == "2010-01-14"
        assert [h["SCI", v].header["CCDCHIP"] for v in (1, 2)] == [2, 1]


def test_header_is_read_into_the_paper_chips():
    with fits.open(DATA) as h:
        c1, c2 = read_chip_header(h, ("SCI", 1)), read_chip_header(h, "SCI,2")
    assert (c1.chip, c1.ccdchip, c2.chip, c2.ccdchip) == (1, 2, 2, 1)
    assert c1.shape == (2051, 4096) and c1.data_shape == (10, 10)
    assert c1.ltv == (0.0, 0.0) and c1.vafactor == 1.0 and c1.filter == "F606W"


def test_one_pointing_for_both_chips(exposure):
    assert set(exposure.wcs) == {"SCI,1", "SCI,2"}
    m1, m2 = (exposure.wcs[k].wfc3gwcs_meta["pointing"] for k in ("SCI,1", "SCI,2"))
    assert m1 == m2 == exposure.fit.pointing.as_dict()
    assert exposure.wcs["SCI,2"].wfc3gwcs_meta["pointing_fit"]["rms_px"] == exposure.fit.rms_px


@pytest.mark.parametrize("ext", ["SCI,1", "SCI,2"])
def test_acceptance_agreement_with_the_header_dense_grid(exposure, ext):
    """Issue 3: <= 0.03 px rms, <= 0.2 px max over both full chips, one pointing."""
    rms, mx, n = header_agreement(exposure.wcs[ext], DATA, ext, step=16)
    assert n > 30000
    assert rms <= 0.03 and mx <= 0.2


def test_acceptance_fitted_scale_and_orientation(exposure):
    fit = exposure.fit
    vaf = 1.0  # VAFACTOR of ibc301qrq
    assert fit.nominal_scale_mas == pytest.approx(PLATE_SCALE_MAS * vaf, rel=1e-15)
    assert abs(fit.scale_mas / (PLATE_SCALE_MAS * vaf) - 1.0) <= 2e-4
    with fits.open(DATA) as h:
        orientat = h["SCI", 1].header["ORIENTAT"]
        cd12, cd22 = h["SCI", 1].header["CD1_2"], h["SCI", 1].header["CD2_2"]
    assert abs(fit.pointing.orientation - orientat) <= 0.05
    # ORIENTAT was not updated with the CD matrix (it matches the OPUS CD, ~0.04 deg off);
    # the PA of the y axis of the header's own CD matrix agrees more tightly:
    pa_cd = np.degrees(np.arctan2(cd12, cd22)) % 360
    assert abs(fit.pointing.orientation - pa_cd) <= 0.01
    assert fit.rms_px <= 0.03 and fit.max_px <= 0.2


def test_fixed_scale_option(exposure):
    fixed = wcs_from_exposure(DATA, fix_scale=True).fit
    assert fixed.fixed_scale and fixed.scale_mas == pytest.approx(PLATE_SCALE_MAS, rel=1e-14)
    assert fixed.rms_px > exposure.fit.rms_px  # one parameter fewer cannot fit better


def test_fit_is_logged(caplog):
    with caplog.at_level(logging.INFO, logger="wfc3gwcs.pointing"):
        wcs_from_exposure(DATA)
    assert any("pointing fit" in r.getMessage() and "rms" in r.getMessage()
               for r in caplog.records)


def test_wcs_from_fits_single_extension_and_hdulist(exposure):
    with fits.open(DATA) as h:
        w = wcs_from_fits(h, ("SCI", 2))
    x, y = np.array([10.0, 3000.0]), np.array([20.0, 2000.0])
    np.testing.assert_allclose(np.array(w(x, y)), np.array(exposure.wcs["SCI,2"](x, y)),
                               rtol=0, atol=1e-12)
    with pytest.raises(HeaderError, match="not a SCI extension"):
        wcs_from_fits(DATA, ("ERR", 1))


def test_input_file_never_modified(tmp_path):
    path = tmp_path / "copy_flt.fits.gz"
    path.write_bytes(DATA.read_bytes())
    before = hashlib.sha256(path.read_bytes()).hexdigest()
    wcs_from_exposure(path)
    assert hashlib.sha256(path.read_bytes()).hexdigest() == before


def _subarray(ltv1=-1500.0, ltv2=-700.0, nx=1024, ny=512) -> fits.HDUList:
    """A subarray of chip[1] made from the real header: keep SCI,1, cut with LTV."""
    h = _copy()
    sci = h["SCI", 1]
    hdr = sci.header
    hdr["SIZAXIS1"], hdr["SIZAXIS2"] = nx, ny
    hdr["LTV1"], hdr["LTV2"] = ltv1, ltv2
    hdr["CRPIX1"] += ltv1  # image = full chip + LTV
    hdr["CRPIX2"] += ltv2
    h[0].header["SUBARRAY"] = True
    return fits.HDUList([h[0], sci])


def test_subarray_through_ltv_agrees_with_the_full_chip(exposure):
    sub = _subarray()
    # The header WCS of the subarray is the full chip's shifted by LTV ...
    w_sub = wcs_from_fits(sub, ("SCI", 1), pointing=exposure.fit.pointing)
    w_full = exposure.wcs["SCI,1"]
    x, y = np.array([0.0, 500.0, 1023.0]), np.array([0.0, 300.0, 511.0])
    np.testing.assert_allclose(np.array(w_sub(x, y)), np.array(w_full(x + 1500, y + 700)),
                               rtol=0, atol=1e-12)
    assert w_sub.bounding_box.bounding_box() == ((-0.5, 1023.5), (-0.5, 511.5))
    # ... and with its own fit, our WCS follows the subarray's header WCS.
    rms, mx, _ = header_agreement(wcs_from_fits(sub, 1), sub, 1, step=16)
    assert rms <= 0.03 and mx <= 0.2


def _set(ext, **keys):
    h = _copy()
    for k, v in keys.items():
        h[ext].header[k] = v
    return h


@pytest.mark.parametrize("hdulist, match", [
    (_set(0, INSTRUME="ACS"), r"INSTRUME = 'ACS'.*needs INSTRUME = 'WFC3'"),
    (_set(0, DETECTOR="IR"), r"DETECTOR = 'IR'.*UVIS"),
    (_set(4, BINAXIS1=2, BINAXIS2=2), r"binned data.*BINAXIS1 = 2.*needs unbinned"),
    (_set(1, LTM1_1=0.5), r"binned data.*LTM1_1 = 0.5"),
    (_set(0, FILTER="F502N"), r"FILTER = 'F502N' has no .*solutions exist for F225W"),
    (_set(1, CCDCHIP=3), r"CCDCHIP = 3.*needs 1"),
    (_set(1, LTV1=-200.0), r"must lie within the 4096 x 2051 chip"),
], ids=["instrument", "detector", "binned", "ltm", "filter", "ccdchip", "off-chip"])
def test_refusals(hdulist, match):
    with pytest.raises(HeaderError, match=match):
        wcs_from_exposure(hdulist)


def test_refuses_header_without_celestial_wcs():
    h = _copy()
    for key in list(h[1].header):
        if key[:5] in ("CTYPE", "CRVAL", "CRPIX") or key[:3] in ("CD1", "CD2") or key[:2] in (
                "A_", "B_", "AP", "BP"):
            del h[1].header[key]
    with pytest.raises(HeaderError, match=r"no celestial WCS.*CTYPE1, CTYPE2.*needs RA---TAN"):
        wcs_from_exposure(h)


def test_refuses_overscan_raw_geometry():
    h = _copy()
    h[1].header["SIZAXIS1"], h[1].header["SIZAXIS2"] = 8, 8
    with pytest.raises(HeaderError, match="overscan"):
        wcs_from_exposure(h)


def test_filter_without_solution_nearest_only_on_request():
    h = _set(0, FILTER="F502N")
    with pytest.raises(HeaderError) as info:
        wcs_from_exposure(h)
    assert "F555W" not in str(info.value).split("solutions exist")[0]
    assert "use_nearest_filter=True" in str(info.value)
    e = wcs_from_exposure(h, use_nearest_filter=True)
    assert e.chips["SCI,1"].filter == "F555W" and e.chips["SCI,1"].header_filter == "F502N"
    e = wcs_from_exposure(h, filter="f606w")
    assert e.chips["SCI,2"].filter == "F606W"


def _with_d2im(shift_px: float) -> fits.HDUList:
    """The real header plus a D2IM look-up table on SCI,1: a constant +shift in x."""
    h = _copy()
    d = fits.ImageHDU(np.full((2, 64), shift_px, dtype=np.float32), name="D2IMARR")
    d.header.update(EXTVER=1, CRPIX1=1.0, CRVAL1=0.0, CDELT1=4096 / 63, CRPIX2=1.0,
                    CRVAL2=0.0, CDELT2=2051.0)
    h.append(d)
    hdr = h["SCI", 1].header
    hdr["D2IMDIS1"] = "LOOKUP"
    hdr["D2IMERR1"] = shift_px
    for value in ("EXTVER: 1", "NAXES: 1", "AXIS.1: 1"):
        hdr.append(fits.Card.fromstring(f"D2IM1   = '{value}'"))
    return h


def test_header_lookup_table_distortion_is_used(exposure):
    """all_pix2world with the file's look-up tables: a 0.3-px D2IM shows up in full."""
    h = _with_d2im(0.3)
    rms, mx, _ = header_agreement(exposure.wcs["SCI,1"], h, "SCI,1", step=64)
    assert mx < 0.3 + 0.07 + 0.01  # the shift plus at most the no-D2IM max difference
    assert rms == pytest.approx(0.3, abs=0.03)
    fit = wcs_from_exposure(h).fit
    # one chip moved by 0.3 px against the other: one joint pointing cannot absorb it
    assert fit.per_group["SCI,1"][0] > 0.1 and fit.rms_px > 2 * exposure.fit.rms_px


def test_one_exposure_wcs_is_wcs_from_exposure_of_one_file():
    """The one-file function returns what wcs_from_exposure does for one file (the same
    numbers) and refuses many files, naming wcs_from_exposure."""
    from wfc3gwcs.wcs.fits import ExposureWCS, one_exposure_wcs

    path = DATA
    one, other = one_exposure_wcs(path), wcs_from_exposure(path)
    assert isinstance(one, ExposureWCS) and isinstance(other, ExposureWCS)
    assert one.wcs.keys() == other.wcs.keys()
    for label in one.wcs:
        assert np.array_equal(one.wcs[label](100.0, 200.0), other.wcs[label](100.0, 200.0))
    with pytest.raises(ValueError, match="wcs_from_exposure"):
        one_exposure_wcs([path, path])
