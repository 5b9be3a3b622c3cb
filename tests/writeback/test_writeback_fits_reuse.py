"""The FITS approximation fitted once per solution and chip, moved to each pointing (issue 27).

Checked as the write-back's users read it: astropy.wcs of the moved approximation against
the exposure's own gwcs on a grid that does not sit on the table nodes, for pointings far
from the canonical one (other RA/Dec, orientations, scales, VAFACTORs, near a pole) and for
several filters, to the write-back's targets (rms 0.002 px; max 0.01 px beyond 1 px of a
line); and the cache follows the solution's content.
"""

from __future__ import annotations

import numpy as np
import pytest

from wfc3gwcs.examples import example_solution_with_tables
from wfc3gwcs.pointing import Pointing
from wfc3gwcs.solution import bundled_solution
from wfc3gwcs.wcs import build_wcs
from wfc3gwcs.writeback import fits_reuse
from wfc3gwcs.writeback.lookup import lithographic_lines, wcs_to_fits

POINTINGS = [
    Pointing(201.69, -47.48, 149.8, vafactor=1.00011, scale_ratio=0.99962),
    Pointing(10.0, 41.3, 301.0, vafactor=0.99989, scale_ratio=1.0004),
    Pointing(266.4, -89.95, 12.5),
]


def _errors(gw, w):
    nx, ny = gw.pixel_shape
    x, y = np.meshgrid(np.arange(-0.41, nx - 0.5, 6.71), np.arange(-0.33, ny - 0.5, 6.29))
    ra, dec = gw(x, y)
    ra_f, dec_f = w.all_pix2world(x, y, 0)
    dra = ((ra_f - ra + 180) % 360 - 180) * np.cos(np.radians(dec))
    px = np.hypot(dra, dec_f - dec) * 3.6e6 / (39.773 * gw.wfc3gwcs_meta["pointing"][
        "vafactor"] * gw.wfc3gwcs_meta["pointing"]["scale_ratio"])
    near = np.zeros(x.shape, dtype=bool)
    for v in lithographic_lines(gw.wfc3gwcs_meta["chip"])[0]:
        near |= np.abs(x - v) <= 1.0
    for v in lithographic_lines(gw.wfc3gwcs_meta["chip"])[1]:
        near |= np.abs(y - v) <= 1.0
    return px, near


@pytest.mark.parametrize("filter, chip", [("F606W", 1), ("F225W", 2), ("F850LP", 1)])
@pytest.mark.parametrize("k", range(len(POINTINGS)))
def test_moved_approximation_meets_the_targets(filter, chip, k):
    gw = build_wcs(filter, chip, POINTINGS[k])
    result = fits_reuse.reused_fits_wcs(gw)
    assert "reused" in result.notes[-1]  # not fitted afresh
    px, near = _errors(gw, result.wcs)
    assert np.sqrt(np.mean(px[~near] ** 2)) <= 0.002
    assert px[~near].max() <= 0.01


def test_moved_approximation_equals_a_fresh_fit():
    gw = build_wcs("F606W", 2, POINTINGS[1])
    moved, fresh = fits_reuse.reused_fits_wcs(gw), wcs_to_fits(gw)
    px_moved, _ = _errors(gw, moved.wcs)
    px_fresh, _ = _errors(gw, fresh.wcs)
    # the same quality; the SIP is the canonical fit's, only CRVAL and CD moved
    assert abs(np.sqrt(np.mean(px_moved**2)) - np.sqrt(np.mean(px_fresh**2))) < 1e-4
    np.testing.assert_array_equal(moved.wcs.sip.a, fits_reuse._canonical(
        bundled_solution("F606W", 2), gw.wfc3gwcs_meta, {}).fits.wcs.sip.a)
    assert moved.wcs.wcs.crval[1] == pytest.approx(fresh.wcs.wcs.crval[1], abs=1e-6)


def test_cache_follows_the_solution_content():
    pointing = POINTINGS[0]
    edited = example_solution_with_tables("F606W", 1, seed=3, amplitude=0.05)
    plain = fits_reuse.reused_fits_wcs(build_wcs("F606W", 1, pointing))
    other = fits_reuse.reused_fits_wcs(build_wcs("F606W", 1, pointing, solution=edited),
                                       solution=edited)
    assert not np.array_equal(plain.wcs.cpdis1.data, other.wcs.cpdis1.data)
    gw = build_wcs("F606W", 1, pointing, solution=edited)
    px, near = _errors(gw, other.wcs)
    assert px[~near].max() <= 0.01
    # an equal solution (a copy) shares the entry
    copy = edited.replace()
    again = fits_reuse.reused_fits_wcs(gw, solution=copy)
    assert again.wcs.cpdis1.data is not None
    np.testing.assert_array_equal(again.wcs.cpdis1.data, other.wcs.cpdis1.data)


def test_a_transfer_that_fails_its_check_is_fitted_afresh(monkeypatch, caplog):
    monkeypatch.setattr(fits_reuse, "TRANSFER_TOLERANCE", 0.0)
    gw = build_wcs("F606W", 1, POINTINGS[0])
    with caplog.at_level("INFO", logger="wfc3gwcs.writeback.fits_reuse"):
        result = fits_reuse.reused_fits_wcs(gw)
    assert "fitting it afresh" in caplog.text
    assert not any("reused" in n for n in result.notes)
    px, near = _errors(gw, result.wcs)
    assert px[~near].max() <= 0.01


def test_refuses_a_wcs_without_its_record():
    gw = build_wcs("F606W", 1, POINTINGS[0])
    gw.wfc3gwcs_meta = {}
    with pytest.raises(ValueError, match="wfc3gwcs_meta lacks"):
        fits_reuse.reused_fits_wcs(gw)
    with pytest.raises(ValueError, match="F814W"):
        fits_reuse.reused_fits_wcs(build_wcs("F606W", 1, POINTINGS[0]),
                                   solution=bundled_solution("F814W", 1))


def _fresh_process_write(directory, cache, name):
    """update_fits of the bundled header in a new process with the cache folder ``cache``."""
    import subprocess
    import sys

    code = ("import wfc3gwcs, sys; from wfc3gwcs.wcs.fits import bundled_exposure_path;"
            f" wfc3gwcs.update_fits(bundled_exposure_path(), {str(directory / name)!r})")
    env = {**__import__("os").environ, "WFC3GWCS_CACHE_DIR": str(cache)}
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    return directory / name


def _cards(path):
    from astropy.io import fits

    with fits.open(path) as hl:
        return [[c.image for c in h.header.cards if c.keyword != "DATE"] for h in hl]


def test_the_disk_cache_gives_the_same_file_in_the_next_process(tmp_path):
    cache = tmp_path / "cache"
    first = _fresh_process_write(tmp_path, cache, "a.fits")  # fits, keeps them on disk
    kept = sorted(cache.iterdir())
    assert len(kept) == 2 and all(p.name.startswith("fits-approximation-") for p in kept)
    second = _fresh_process_write(tmp_path, cache, "b.fits")  # reads them
    assert _cards(first) == _cards(second)
    kept[0].write_bytes(b"damaged")  # refitted, and the same file again
    third = _fresh_process_write(tmp_path, cache, "c.fits")
    assert _cards(third) == _cards(first)
    off = _fresh_process_write(tmp_path, "off", "d.fits")  # no disk cache at all
    assert _cards(off) == _cards(first)


def test_a_read_only_cache_folder_only_costs_the_fit(tmp_path, monkeypatch):
    import errno

    from wfc3gwcs import _atomic

    def refused(*args, **kwargs):
        raise PermissionError(errno.EACCES, "Permission denied")

    monkeypatch.setenv("WFC3GWCS_CACHE_DIR", str(tmp_path / "ro"))
    monkeypatch.setattr(_atomic, "atomic_write", refused)
    fits_reuse.clear_cache()
    gw = build_wcs("F606W", 1, POINTINGS[2])
    result = fits_reuse.reused_fits_wcs(gw)
    px, near = _errors(gw, result.wcs)
    assert px[~near].max() <= 0.01
