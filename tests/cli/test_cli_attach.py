"""``wfc3gwcs attach`` and the pipeline part of ``wfc3gwcs demo``, run as subprocesses."""

from __future__ import annotations

import hashlib
import subprocess
import sys
from pathlib import Path

import asdf
import numpy as np
from astropy.io import fits

import wfc3gwcs
from wfc3gwcs.wcs import bundled_exposure_path, wcs_from_exposure

DATA = Path(bundled_exposure_path())  # the package's copy, the only one


def _run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "wfc3gwcs", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, timeout=300)


def test_attach_writes_both_chips_and_the_fit(tmp_path):
    image = tmp_path / "ibc301qrq_flt.fits.gz"
    image.write_bytes(DATA.read_bytes())
    digest = hashlib.sha256(image.read_bytes()).hexdigest()
    out = tmp_path / "ibc301qrq_gwcs.asdf"
    result = _run("attach", image, "-o", out)
    assert result.returncode == 0, result.stderr
    assert "pointing fit" in result.stdout and "rms" in result.stdout
    assert hashlib.sha256(image.read_bytes()).hexdigest() == digest  # input untouched
    expected = wcs_from_exposure(DATA)
    with asdf.open(out) as af:
        assert set(af["wcs"]) == {"SCI,1", "SCI,2"}
        fit = af["pointing_fit"]
        assert fit["rms_px"] == expected.fit.rms_px and not fit["fixed_scale"]
        assert af["chips"]["SCI,1"]["ccdchip"] == 2 and af["chips"]["SCI,2"]["chip"] == 2
        x, y = np.array([0.0, 2047.5, 4095.0]), np.array([0.0, 1025.0, 2050.0])
        for label in ("SCI,1", "SCI,2"):
            w = af["wcs"][label]
            np.testing.assert_allclose(np.array(w(x, y)), np.array(expected.wcs[label](x, y)),
                                       rtol=0, atol=1e-12)
            xi, yi = w.world_to_pixel(w.pixel_to_world(x, y))
            assert max(np.abs(xi - x).max(), np.abs(yi - y).max()) < 1e-6
    loaded = wfc3gwcs.load(out)  # the package's validating loader: {label: WCS}
    np.testing.assert_allclose(np.array(loaded["SCI,2"](x, y)),
                               np.array(expected.wcs["SCI,2"](x, y)), rtol=0, atol=1e-12)


def test_attach_default_output_name_and_no_clobber(tmp_path):
    image = tmp_path / "ibc301qrq_flt.fits.gz"
    image.write_bytes(DATA.read_bytes())
    assert _run("attach", image, "--fix-scale").returncode == 0
    out = tmp_path / "ibc301qrq_flt_gwcs.asdf"
    with asdf.open(out) as af:
        assert af["pointing_fit"]["fixed_scale"]
    again = _run("attach", image)
    assert again.returncode == 2 and "exists" in again.stderr
    assert _run("attach", image, "--overwrite").returncode == 0


def test_attach_refuses_other_instrument_with_one_clear_error(tmp_path):
    image = tmp_path / "acs_flt.fits"
    with fits.open(DATA) as h:
        h[0].header["INSTRUME"] = "ACS"
        h.writeto(image)
    result = _run("attach", image, "-o", tmp_path / "x.asdf")
    assert result.returncode == 2
    assert "INSTRUME = 'ACS'" in result.stderr and "WFC3" in result.stderr
    assert "Traceback" not in result.stderr
    assert not (tmp_path / "x.asdf").exists()


def test_attach_refuses_missing_file(tmp_path):
    result = _run("attach", tmp_path / "nope_flt.fits")
    assert result.returncode == 2 and "no such file" in result.stderr


def test_demo_runs_the_chain_on_the_real_header():
    result = _run("demo")
    assert result.returncode == 0, result.stderr
    out = result.stdout
    assert out.startswith("wfc3gwcs demo: Bellini")  # the existing summary comes first
    assert "ibc301qrq" in out and "pointing fit (both chips jointly" in out
    assert "orientation    149.75" in out and "39.773 x VAFACTOR" in out
    assert out.count("vs header WCS") == 2
