"""Broken files and headers are refused by ``wcs_from_exposure`` and ``wfc3gwcs attach``.

Every broken file is built from the real bundled header ``2chipC.fits.gz`` (exposure
ibc301qrq) by changing one thing, written to disk and read back.
"""

from __future__ import annotations

import subprocess
import sys
import warnings

import pytest
from astropy.io import fits
from astropy.wcs import FITSFixedWarning

from wfc3gwcs.wcs import HeaderError, bundled_exposure_path, wcs_from_exposure, wcs_from_fits


def _copy() -> fits.HDUList:
    with fits.open(bundled_exposure_path()) as h:
        return fits.HDUList([x.copy() for x in h])


def _swap_ccdchip(h):
    h[1].header["CCDCHIP"], h[4].header["CCDCHIP"] = 1, 2


def _both_ccdchip_2(h):
    h[4].header["CCDCHIP"] = 2


def _crval_text(h):
    h[1].header["CRVAL1"] = "abc"


def _cd_missing(h):
    del h[1].header["CD1_1"]


def _drizzled_tan(h):
    for i in (1, 4):
        header = h[i].header
        for key in list(header):
            if key.startswith(("A_", "B_", "AP_", "BP_")):
                del header[key]
        header["CTYPE1"], header["CTYPE2"] = "RA---TAN", "DEC--TAN"


def _duplicate_extver(h):
    h[4].header["EXTVER"] = 1


def _write(tmp_path, change=None, name="broken_flt.fits"):
    h = _copy()
    if change is not None:
        change(h)
    path = tmp_path / name
    h.writeto(path)
    return path


def _raises(path, error, *words):
    with pytest.raises(error) as info:
        wcs_from_exposure(path)
    for word in words:
        assert word in str(info.value), (word, str(info.value))
    return str(info.value)


def test_control_the_real_header_is_accepted_without_warnings(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        exposure = wcs_from_exposure(_write(tmp_path))
    assert sorted(exposure.wcs) == ["SCI,1", "SCI,2"]
    assert exposure.fit.rms_px < 0.05  # the documented "0.02-0.03 px" of real headers


def test_swapped_ccdchip_is_refused(tmp_path):
    from wfc3gwcs.pointing.fit import PointingFitError

    message = _raises(_write(tmp_path, _swap_ccdchip), PointingFitError, "rms", "0.5 px",
                      "CCDCHIP", "--accept-bad-fit", "bad_fit='warn'")
    assert "SCI,1" in message and "SCI,2" in message


def test_both_ccdchip_2_is_refused(tmp_path):
    _raises(_write(tmp_path, _both_ccdchip_2), HeaderError, "SCI,1 and SCI,2",
            "CCDCHIP = 2")


def test_unconvertible_crval_names_the_keyword_and_astropy_warning_is_shown(tmp_path):
    path = _write(tmp_path, _crval_text)
    with pytest.warns(FITSFixedWarning, match="CRVAL1"):
        _raises(path, HeaderError, "CRVAL1", "'abc'", "not a number")


def test_missing_cd_element_is_refused(tmp_path):
    _raises(_write(tmp_path, _cd_missing), HeaderError, "CD1_1", "missing")


def test_drizzled_tan_header_with_ccdchip_is_refused(tmp_path):
    from wfc3gwcs.pointing.fit import PointingFitError

    _raises(_write(tmp_path, _drizzled_tan), PointingFitError, "rms", "drizzled")


def test_duplicate_extver_is_refused(tmp_path):
    _raises(_write(tmp_path, _duplicate_extver), HeaderError, "EXTVER = 1")


def test_file_truncated_to_half_is_refused(tmp_path):
    path = _write(tmp_path)
    data = path.read_bytes()
    path.write_bytes(data[:len(data) // 2])
    _raises(path, HeaderError, "truncated", str(path))


def test_file_truncated_in_its_last_data_is_refused(tmp_path):
    path = _write(tmp_path)
    data = path.read_bytes()
    path.write_bytes(data[:-2880])  # the headers are all there, the last data are not
    _raises(path, HeaderError, "truncated")


def test_truncated_gzip_is_refused_as_truncated(tmp_path):
    data = open(bundled_exposure_path(), "rb").read()
    path = tmp_path / "cut_flt.fits.gz"
    path.write_bytes(data[:len(data) // 2])
    message = _raises(path, HeaderError, "gzip", "truncated")
    assert "no SCI extension found" not in message


def test_missing_extensions_declared_by_nextend_are_refused(tmp_path):
    h = _copy()
    del h[4:7]  # SCI,2 and its ERR, DQ: the file declares NEXTEND = 6
    path = tmp_path / "one_chip_flt.fits"
    h.writeto(path)
    _raises(path, HeaderError, "NEXTEND = 6", "truncated")


def test_the_fit_check_can_be_downgraded_to_a_warning(tmp_path):
    from wfc3gwcs.pointing.fit import PointingFitWarning

    with pytest.warns(PointingFitWarning, match="rms"):
        exposure = wcs_from_exposure(_write(tmp_path, _drizzled_tan), bad_fit="warn")
    assert exposure.fit.rms_px > 0.5
    with pytest.warns(PointingFitWarning):
        wcs_from_fits(_write(tmp_path, _drizzled_tan, "b.fits"), bad_fit="warn")
    with pytest.raises(ValueError, match="bad_fit must be 'raise' or 'warn'"):
        wcs_from_exposure(_write(tmp_path, name="c.fits"), bad_fit="ignore")


def test_scale_off_by_more_than_1e_3_is_refused(tmp_path):
    from wfc3gwcs.pointing.fit import PointingFitError

    def scaled(h):  # a VAFACTOR 0.2% off: the header WCS fits well, at the wrong scale
        for i in (1, 4):
            h[i].header["VAFACTOR"] = h[i].header.get("VAFACTOR", 1.0) * 1.002

    message = _raises(_write(tmp_path, scaled), PointingFitError, "scale", "0.001")
    assert "fitted with rms" not in message  # the residuals themselves are fine


@pytest.mark.parametrize("value", [2.225073858507e-311, 1e-300, 0.5, 1.5, 1e300])
def test_vafactor_that_is_not_an_aberration_factor_is_refused(tmp_path, value):
    # found by the property test: a denormal VAFACTOR made the fitted scale ratio infinite
    def bad(h):
        h[1].header["VAFACTOR"] = value

    _raises(_write(tmp_path, bad), HeaderError, "VAFACTOR", repr(value), "0.99", "1.01")


def test_check_pointing_fit_thresholds_are_the_documented_ones():
    from wfc3gwcs.pointing.fit import MAX_FIT_RMS_PX, MAX_SCALE_OFFSET

    assert (MAX_FIT_RMS_PX, MAX_SCALE_OFFSET) == (0.5, 1e-3)


ATTACH_CASES = [
    (_swap_ccdchip, "--accept-bad-fit"),
    (_both_ccdchip_2, "CCDCHIP = 2"),
    (_crval_text, "CRVAL1"),
    (_cd_missing, "CD1_1"),
    (_drizzled_tan, "--accept-bad-fit"),
    (_duplicate_extver, "EXTVER"),
]


def _attach(*args):
    return subprocess.run([sys.executable, "-m", "wfc3gwcs", "attach", *map(str, args)],
                          capture_output=True, text=True, timeout=600)


@pytest.mark.parametrize(("change", "words"), ATTACH_CASES,
                         ids=[c[0].__name__.strip("_") for c in ATTACH_CASES])
def test_attach_refuses_broken_headers_with_exit_code_2(tmp_path, change, words):
    path = _write(tmp_path, change)
    run = _attach(path)
    assert run.returncode == 2, run.stdout + run.stderr
    # one line per failed file: "wfc3gwcs attach: <file>: error: <why>"
    assert f"wfc3gwcs attach: {path}: error:" in run.stderr and words in run.stderr
    assert not (tmp_path / "broken_flt_gwcs.asdf").exists()


def test_attach_accept_bad_fit_writes_with_a_warning(tmp_path):
    path = _write(tmp_path, _drizzled_tan)
    run = _attach(path, "--accept-bad-fit")
    assert run.returncode == 0, run.stderr
    assert "PointingFitWarning" in run.stderr
    assert (tmp_path / "broken_flt_gwcs.asdf").exists()
