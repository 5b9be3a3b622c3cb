"""update_fits / wcs_from_exposure on many exposures (issue 27): every scheduler gives the
same pointings and the same written headers; each written WCS meets the targets; a bad
file, a read-only output directory, a failing writer fail their own files only, with no
partial output; an interrupted run resumes (skip_existing)."""

from __future__ import annotations

import errno
import os

import numpy as np
import pytest
from astropy.coordinates import SkyCoord
from astropy.io import fits
from astropy.wcs import WCS

import wfc3gwcs
from wfc3gwcs.testing.exposures import repointed_exposure
from wfc3gwcs.writeback.lookup import lithographic_lines

POINTINGS = [(201.69, -47.48, 0.0, None), (10.5, 41.2, 37.0, "F555W"),
             (300.1, -5.3, 211.0, "F814W"), (85.0, 72.4, 98.0, "F438W")]


@pytest.fixture(scope="module")
def archive(tmp_path_factory):
    d = tmp_path_factory.mktemp("archive")
    (d / "in").mkdir()
    paths = [repointed_exposure(d / "in" / f"e{k}_flc.fits", ra=ra, dec=dec, rotation=rot,
                                filter=f) for k, (ra, dec, rot, f) in enumerate(POINTINGS)]
    return paths


def _headers(directory):
    out = {}
    for p in sorted(directory.iterdir()):
        with fits.open(p) as hl:
            out[p.name] = [[c.image for c in h.header.cards if c.keyword != "DATE"]
                           for h in hl]
    return out


def test_every_scheduler_writes_the_same_files(archive, tmp_path):
    paths = archive
    distributed = pytest.importorskip("distributed")
    results = {}
    with distributed.Client(n_workers=2, threads_per_worker=1, processes=True,
                            dashboard_address=None) as client:
        for name, scheduler in (("sync", "sync"), ("processes", "processes"),
                                ("cluster", client)):
            out = tmp_path / name
            out.mkdir()
            batch = wfc3gwcs.update_fits(paths, out, scheduler=scheduler, jobs=2)
            assert not batch.failed, batch.summary()
            assert [r.value.path for r in batch] == [str(out / p.name) for p in paths]
            results[name] = _headers(out)
            fitted = wfc3gwcs.wcs_from_exposure(paths, scheduler=scheduler, jobs=2)
            results[name + "-pointings"] = [r.value.fit.pointing for r in fitted]
    assert results["sync"] == results["processes"] == results["cluster"]
    for a, b in zip(results["sync-pointings"], results["cluster-pointings"], strict=True):
        assert abs(a.ra - b.ra) < 1e-12 and abs(a.orientation - b.orientation) < 1e-12


def test_each_written_wcs_meets_the_targets(archive, tmp_path):
    paths = archive
    batch = wfc3gwcs.update_fits(paths, tmp_path)
    for path, result in zip(paths, batch, strict=True):
        exposure = wfc3gwcs.wcs_from_exposure(path)
        with fits.open(result.value.path) as hl:
            for label, gw in exposure.wcs.items():
                w = WCS(hl["SCI", int(label[-1])].header, hl)
                x, y = np.meshgrid(np.arange(-0.4, 4095.5, 7.7), np.arange(-0.3, 2050.5, 7.1))
                ra, dec = gw(x, y)
                sep = SkyCoord(ra, dec, unit="deg").separation(
                    SkyCoord(*w.all_pix2world(x, y, 0), unit="deg"))
                px = sep.to_value("mas") / 39.773
                near = np.zeros(x.shape, dtype=bool)
                xl, yl = lithographic_lines(exposure.chips[label].chip)
                for v in xl:
                    near |= np.abs(x - v) <= 1.0
                for v in yl:
                    near |= np.abs(y - v) <= 1.0
                assert np.sqrt(np.mean(px[~near] ** 2)) <= 0.002
                assert px[~near].max() <= 0.01


def test_bad_file_and_failing_writer_fail_alone(archive, tmp_path, monkeypatch):
    paths = archive
    bad = tmp_path / "bad_flc.fits"
    bad.write_bytes(paths[0].read_bytes()[:20000])  # truncated
    out = tmp_path / "out"
    out.mkdir()
    from wfc3gwcs import _atomic

    real = _atomic.atomic_write

    def full_disk(dst, write, **kw):
        if "e2_" in str(dst):
            def failing(stream):
                stream.write(b"x" * 5000)
                raise OSError(errno.ENOSPC, "No space left on device")
            return real(dst, failing, **kw)
        return real(dst, write, **kw)

    monkeypatch.setattr(_atomic, "atomic_write", full_disk)
    batch = wfc3gwcs.update_fits([bad, *paths], out)
    assert [r.ok for r in batch] == [False, True, True, False, True]
    assert "No space left" in str(batch[3].error)
    assert sorted(p.name for p in out.iterdir()) == ["e0_flc.fits", "e1_flc.fits",
                                                     "e3_flc.fits"]  # nothing partial


def test_read_only_output_directory_fails_every_file_cleanly(archive, tmp_path,
                                                             monkeypatch):
    paths = archive
    out = tmp_path / "ro"
    out.mkdir()
    out.chmod(0o555)
    if os.geteuid() == 0:  # root may write anyway: the OS's refusal, as a user would get it
        import tempfile

        def refused(*args, **kwargs):
            raise PermissionError(errno.EACCES, "Permission denied", str(out))

        monkeypatch.setattr(tempfile, "mkstemp", refused)
    try:
        batch = wfc3gwcs.update_fits(paths, out)
    finally:
        out.chmod(0o755)
    assert not batch.succeeded and not list(out.iterdir())
    assert all("Permission denied" in str(r.error) for r in batch)


def test_an_interrupted_run_resumes(archive, tmp_path):
    paths = archive
    wfc3gwcs.update_fits(paths[:2], tmp_path)
    (tmp_path / paths[1].name).write_bytes(b"half a file")  # a broken output is redone
    batch = wfc3gwcs.update_fits(paths, tmp_path, skip_existing=True)
    assert [r.value.skipped for r in batch] == [True, False, False, False]
    assert all(wfc3gwcs.writeback.update.is_written_back(r.value.path) for r in batch)


def test_many_needs_an_output_directory(archive, tmp_path):
    paths = archive
    with pytest.raises(NotADirectoryError, match="directory"):
        wfc3gwcs.update_fits(paths, tmp_path / "nope")
    with pytest.raises(ValueError, match="is the input"):
        wfc3gwcs.update_fits(paths, paths[0].parent)


def test_cli_update_on_two_workers_then_resumes(archive, tmp_path):
    import subprocess
    import sys

    paths = archive
    out = tmp_path / "out"
    out.mkdir()
    pattern = str(paths[0].parent / "e*_flc.fits")
    run = [sys.executable, "-m", "wfc3gwcs", "update", pattern, "--output-dir", str(out)]
    first = subprocess.run([*run, "--jobs", "2"], capture_output=True, text=True,
                           timeout=600)
    assert first.returncode == 0, first.stderr
    assert first.stdout.count("previous WCS kept as headerlet") == len(paths)
    names = [p.name.replace("_flc.fits", "_flc_gwcs.fits") for p in paths]
    assert sorted(p.name for p in out.iterdir()) == sorted(names)
    again = subprocess.run([*run, "--skip-existing"], capture_output=True, text=True,
                           timeout=600)
    assert again.returncode == 0, again.stderr
    assert again.stdout.count("skipped") == len(paths)
    refused = subprocess.run([*run, "--jobs", "0"], capture_output=True, text=True,
                             timeout=600)
    assert refused.returncode != 0 and "--jobs must be >= 1, got 0" in refused.stderr
