"""``wfc3gwcs pixmap``: a real subprocess on the bundled exposure (issue 25)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

import wfc3gwcs
from wfc3gwcs.wcs import bundled_exposure_path


def cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "wfc3gwcs", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=600)


def test_pixmap_writes_maps_and_the_grid(tmp_path):
    src = Path(bundled_exposure_path())
    run = cli("pixmap", src, "-o", tmp_path / "out", "--pixel-scale", "0.05", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    out = tmp_path / "out"
    grid = wfc3gwcs.load(out / "grid.asdf")
    assert isinstance(grid, wfc3gwcs.GridWCS)
    exposure = wfc3gwcs.wcs_from_exposure(src)
    stem = src.name.split(".fits")[0]
    for ext in ("SCI,1", "SCI,2"):
        written = np.load(out / f"{stem}_{ext.replace(',', '').lower()}_pixmap.npy")
        assert np.array_equal(written, wfc3gwcs.pixel_map(exposure.wcs[ext], grid))
        assert f"[{ext}]" in run.stdout
    # the grid's FITS keywords, as --like: the same grid, the same maps
    again = cli("pixmap", src, "-o", tmp_path / "again", "--like", out / "grid.hdr",
                cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    a = np.load(out / f"{stem}_sci2_pixmap.npy")
    b = np.load(tmp_path / "again" / f"{stem}_sci2_pixmap.npy")
    assert np.max(np.abs(a - b)) < 1e-9  # the header at full precision
    # nothing replaced without --overwrite; bad inputs named
    refused = cli("pixmap", src, "-o", out, cwd=tmp_path)
    assert refused.returncode == 2 and "exists; pass --overwrite" in refused.stderr
    missing = cli("pixmap", tmp_path / "nope.fits", "-o", out, cwd=tmp_path)
    assert missing.returncode == 2 and "no such file" in missing.stderr
    both = cli("pixmap", src, "-o", tmp_path / "x", "--like", out / "grid.hdr",
               "--pixel-scale", "0.04", cwd=tmp_path)
    assert both.returncode == 2 and "give one" in both.stderr
