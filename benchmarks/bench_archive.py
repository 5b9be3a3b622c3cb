"""Archive scale: the write-back per exposure against the I/O floor, and the batch on 1, 2
and N workers, in one run.

Run by hand: ``python benchmarks/bench_archive.py [--n 40] [--full-size] [--dir DIR]``.

The exposures are the bundled real ibc301qrq header pointed elsewhere and in other
filters (``wfc3gwcs.testing.exposures.repointed_exposure``: F606W, F555W, F814W, F438W at
other RA/Dec/orientations); with ``--full-size`` each carries full-size SCI/ERR/DQ arrays
(2 x 4096 x 2051, ~168 MB a file, like a real ``_flc``), else the header's own 10 x 10.

Rows, each per exposure and measured in this run:

* I/O floor: astropy.io.fits opens the file, touches a SCI header, writes the copy;
* ``wcs_from_exposure`` (read, fit the pointing);
* ``update_fits`` with the fitted approximations reused (the disk cache warm, as it is after
  the first exposure of each filter ever), and without reuse (every chip fitted);
* ``update_fits`` of the whole batch on 1 and 2 worker processes and on a
  ``dask.distributed`` cluster of 2 worker processes: wall time and the speed-up over one
  worker.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
from astropy.io import fits

import wfc3gwcs
from wfc3gwcs.testing.exposures import FULL_CHIP, repointed_exposure

FILTERS = ("F606W", "F555W", "F814W", "F438W")


def make_archive(directory: Path, n: int, full_size: bool) -> list[Path]:
    rng = np.random.default_rng(7)
    templates = []
    for band in FILTERS:
        path = directory / f"template_{band}.fits"
        repointed_exposure(path, ra=rng.uniform(0, 360), dec=rng.uniform(-80, 80),
                           rotation=rng.uniform(0, 360), filter=band)
        if full_size:
            with fits.open(path) as hl:
                for hdu in hl[1:]:
                    if hdu.name in ("SCI", "ERR"):
                        hdu.data = rng.normal(10, 1, FULL_CHIP).astype(np.float32)
                    elif hdu.name == "DQ":
                        hdu.data = np.zeros(FULL_CHIP, dtype=np.int16)
                hl.writeto(path, overwrite=True)
        templates.append(path)
    paths = []
    for i in range(n):
        dst = directory / f"ex{i:04d}_flc.fits"
        if i < len(templates):
            shutil.copy(templates[i], dst)
        else:  # other pointings: a template turned about the pole (RA + d, both chips)
            with fits.open(templates[i % len(templates)]) as hl:
                for hdu in hl:
                    if hdu.name == "SCI":
                        hdu.header["CRVAL1"] = (hdu.header["CRVAL1"] + 7.3 * i) % 360.0
                hl.writeto(dst)
        paths.append(dst)
    for t in templates:
        t.unlink()
    return paths


def floor(paths: list[Path], out: Path) -> float:
    t0 = time.perf_counter()
    for p in paths:
        with fits.open(p) as hl:
            _ = hl["SCI", 1].header["CRVAL1"]  # touch the header
            hl.writeto(out / p.name, overwrite=True)
    return (time.perf_counter() - t0) / len(paths)


def per_exposure(func, paths) -> float:
    t0 = time.perf_counter()
    for p in paths:
        func(p)
    return (time.perf_counter() - t0) / len(paths)


def batch(paths, out: Path, scheduler, jobs: int) -> float:
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir()
    t0 = time.perf_counter()
    result = wfc3gwcs.update_fits(paths, out, scheduler=scheduler, jobs=jobs)
    seconds = time.perf_counter() - t0
    if result.failed:
        raise RuntimeError(result.summary())
    return seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--n", type=int, default=40, help="exposures (default 40)")
    parser.add_argument("--full-size", action="store_true", help="full-size data arrays")
    parser.add_argument("--dir", type=Path, help="where to write (default a temporary dir)")
    args = parser.parse_args()
    root = Path(tempfile.mkdtemp(dir=args.dir))
    os.environ.setdefault("WFC3GWCS_CACHE_DIR", str(root / "cache"))
    try:
        (root / "in").mkdir()
        (root / "out").mkdir()
        paths = make_archive(root / "in", args.n, args.full_size)
        size = paths[0].stat().st_size / 1e6
        print(f"{len(paths)} exposures of {size:.1f} MB ({', '.join(FILTERS)}; other"
              f" pointings); {os.cpu_count()} cores; load {os.getloadavg()[0]:.2f}")
        # warm: the approximations of each filter's chips fitted once (disk cache)
        t0 = time.perf_counter()
        wfc3gwcs.update_fits(paths[:len(FILTERS)], root / "out", overwrite=True)
        warm = time.perf_counter() - t0
        io = floor(paths, root / "out")
        fit = per_exposure(wfc3gwcs.wcs_from_exposure, paths)
        reuse = per_exposure(lambda p: wfc3gwcs.update_fits(p, root / "out" / p.name,
                                                            overwrite=True), paths)
        some = paths[:2]
        fresh = per_exposure(lambda p: wfc3gwcs.update_fits(p, root / "out" / p.name,
                                                            overwrite=True, reuse=False),
                             some)
        print(f"{'per exposure':<52}{'ms':>9}{'x floor':>9}")
        for name, t in (("I/O floor (open, touch the header, write the copy)", io),
                        ("wcs_from_exposure (read, fit the pointing)", fit),
                        ("update_fits, approximations reused", reuse),
                        ("update_fits, every chip fitted (reuse=False)", fresh)):
            print(f"{name:<52}{1e3 * t:>9.1f}{t / io:>9.1f}")
        print(f"(first fits of {len(FILTERS)} filters x 2 chips, once: {warm:.1f} s)")
        one = batch(paths, root / "b1", "processes", 1)
        two = batch(paths, root / "b2", "processes", 2)
        rows = [("1 worker process", one), ("2 worker processes", two)]
        try:
            from distributed import Client

            with Client(n_workers=2, threads_per_worker=1, processes=True,
                        dashboard_address=None) as client:
                client.run(lambda: None)
                rows.append(("dask.distributed, 2 workers", batch(paths, root / "bd",
                                                                  client, 2)))
        except ImportError:
            print("dask.distributed not installed: no cluster row")
        print(f"{'update_fits of the batch':<52}{'s':>9}{'speed-up':>9}")
        for name, t in rows:
            print(f"{name:<52}{t:>9.2f}{one / t:>9.2f}")
    finally:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
