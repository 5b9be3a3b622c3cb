"""What a user sees on a fresh install (issue 26): jobs in fresh processes against the same
jobs with astropy.wcs, in one run.

Run by hand: ``python benchmarks/bench_first_use.py [--repeat N]``. The anchor is
astropy.wcs on the bundled exposure's FITS WCS as :func:`wfc3gwcs.update_fits` writes it
(SIP + look-up tables), read with ``WCS(header, hdulist)``. Each job runs in a fresh
interpreter (wall time of the whole process, interpreter start included), the two sides
in turn, round after round, best of ``--repeat``; "empty cache" is a new empty
``NUMBA_CACHE_DIR`` for every run, "cache on disk" one filled by ``wfc3gwcs.warm_up()``
beforehand. Printed: the five ratios of issue 26 (wfc3gwcs time / astropy.wcs time: below
1 is faster) and the two throughput ratios that must stay (astropy.wcs time / ours); with
``--alternatives`` also the empty-cache jobs with the background compilation switched off
(``WFC3GWCS_BACKGROUND_COMPILE=0``: every kernel compiled in the calling process on first
use, as before issue 26), timed in the same rounds.

* small job: import, read the header, 1000 points ``pixel_to_world`` and
  ``world_to_pixel`` (``distortion_model`` forward and inverse on them too, for
  wfc3gwcs).
* full chip: import, read the header, 4096 x 2051 points forward and back.
* one point: ``wcs(x, y)`` against ``all_pix2world``, ``pixel_to_world`` against
  astropy's, in this (warm) process: the lowest of 5 means over 0.2 s.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from timing import best_of_each, per_call_each

_OURS_SMALL = """
import numpy as np
import wfc3gwcs
from wfc3gwcs.wcs import wcs_from_exposure
w = wcs_from_exposure({path!r}).wcs["SCI,1"]
rng = np.random.default_rng(0)
x, y = rng.uniform(0, 4095, 1000), rng.uniform(0, 2050, 1000)
sky = w.pixel_to_world(x, y)
xb, yb = w.world_to_pixel(sky)
m = wfc3gwcs.distortion_model("F606W", 1)
X, Y = m(x, y)
m.inverse(X, Y)
"""

_FITS_SMALL = """
import numpy as np
from astropy.io import fits
from astropy.wcs import WCS
with fits.open({anchor!r}) as hdul:
    w = WCS(hdul["SCI", 1].header, hdul)
rng = np.random.default_rng(0)
x, y = rng.uniform(0, 4095, 1000), rng.uniform(0, 2050, 1000)
sky = w.pixel_to_world(x, y)
xb, yb = w.world_to_pixel(sky)
"""

_OURS_CHIP = """
import numpy as np
import wfc3gwcs
from wfc3gwcs.wcs import wcs_from_exposure
w = wcs_from_exposure({path!r}).wcs["SCI,1"]
y, x = np.mgrid[0:2051, 0:4096].astype(float)
ra, dec = w(x, y)
w.invert(ra, dec)
"""

_FITS_CHIP = """
import numpy as np
from astropy.io import fits
from astropy.wcs import WCS
with fits.open({anchor!r}) as hdul:
    w = WCS(hdul["SCI", 1].header, hdul)
y, x = np.mgrid[0:2051, 0:4096].astype(float)
ra, dec = w.all_pix2world(x, y, 0)
w.all_world2pix(ra, dec, 0)
"""


def run_process(code: str, cache: str | None, background: bool = True) -> float:
    """Wall time (s) of ``code`` in a fresh interpreter, with ``NUMBA_CACHE_DIR=cache``
    (a new empty folder if None), and ``WFC3GWCS_BACKGROUND_COMPILE=0`` if not
    ``background`` (kernels compiled in the calling process on first use, as before
    issue 26)."""
    env = dict(os.environ)
    env["WFC3GWCS_BACKGROUND_COMPILE"] = "1" if background else "0"
    with tempfile.TemporaryDirectory() as empty:
        env["NUMBA_CACHE_DIR"] = cache if cache is not None else empty
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], env=env, check=True,
                       stdout=subprocess.DEVNULL)
        return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--alternatives", action="store_true",
                        help="also the empty-cache jobs with WFC3GWCS_BACKGROUND_COMPILE=0")
    args = parser.parse_args()
    r = args.repeat

    import wfc3gwcs
    from wfc3gwcs.wcs import bundled_exposure_path, wcs_from_exposure

    print(f"wfc3gwcs {wfc3gwcs.__version__}, numpy {np.__version__}, python"
          f" {platform.python_version()}, {platform.machine()}, {os.cpu_count()} cores")
    print("load average at start: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))
    with tempfile.TemporaryDirectory() as tmp:
        path = str(bundled_exposure_path())
        anchor = str(Path(tmp) / "anchor_flc.fits")
        wfc3gwcs.update_fits(path, anchor)
        cache = str(Path(tmp) / "cache")
        subprocess.run([sys.executable, "-c", "import wfc3gwcs; wfc3gwcs.warm_up()"],
                       env={**os.environ, "NUMBA_CACHE_DIR": cache}, check=True)
        jobs = {
            "small, empty cache": (_OURS_SMALL, None, _FITS_SMALL),
            "small, cache on disk": (_OURS_SMALL, cache, _FITS_SMALL),
            "full chip forward + inverse, empty cache": (_OURS_CHIP, None, _FITS_CHIP),
        }
        rows = []
        for name, (ours, c_ours, theirs) in jobs.items():
            funcs = [lambda o=ours, c=c_ours: run_process(o.format(path=path), c),
                     lambda t=theirs: run_process(t.format(anchor=anchor), None)]
            if args.alternatives and c_ours is None:
                funcs.append(lambda o=ours: run_process(o.format(path=path), None, False))
            times = best_of_each(funcs, r)
            rows.append((name, times[0], times[1]))
            if len(times) > 2:
                rows.append(("  the same, background compilation off", times[2],
                             times[1]))

        from astropy.io import fits
        from astropy.wcs import WCS as FitsWCS

        with fits.open(anchor) as hdul:
            fw = FitsWCS(hdul["SCI", 1].header, hdul)
        w = wcs_from_exposure(path).wcs["SCI,1"]
        c_fits, c_ours = per_call_each([lambda: fw.all_pix2world(100.0, 200.0, 0),
                                        lambda: w(100.0, 200.0)])
        rows.append(("one point: wcs(x, y) vs all_pix2world", c_ours, c_fits))
        c_fits, c_ours = per_call_each([lambda: fw.pixel_to_world(100.0, 200.0),
                                        lambda: w.pixel_to_world(100.0, 200.0)])
        rows.append(("one point: pixel_to_world", c_ours, c_fits))

        y, x = np.mgrid[0:2051, 0:4096].astype(float)
        ra, dec = w(x, y)
        m = 1_000_000
        ra1, dec1 = ra.ravel()[:: x.size // m][:m], dec.ravel()[:: x.size // m][:m]
        t_fits_f, t_ours_f = best_of_each([lambda: fw.all_pix2world(x, y, 0),
                                           lambda: w(x, y)], r)
        t_fits_i, t_ours_i = best_of_each([lambda: fw.all_world2pix(ra1, dec1, 0),
                                           lambda: w.invert(ra1, dec1)], r)

    def shown(t: float) -> str:
        return f"{t * 1e6:8.1f} us" if t < 1e-2 else f"{t:8.3f} s "

    print(f"{'job':<44} {'wfc3gwcs':>11} {'astropy.wcs':>11}  wfc3gwcs / astropy.wcs")
    for name, t_ours, t_fits in rows:
        print(f"{name:<44} {shown(t_ours):>11} {shown(t_fits):>11}  {t_ours / t_fits:.2f}x")
    print(f"{'full chip forward (warm)':<44} {shown(t_ours_f):>11} {shown(t_fits_f):>11}"
          f"  {t_fits_f / t_ours_f:.1f}x faster")
    print(f"{'inverse, 1e6 points (warm)':<44} {shown(t_ours_i):>11} {shown(t_fits_i):>11}"
          f"  {t_fits_i / t_ours_i:.1f}x faster")
    print("load average at end: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))


if __name__ == "__main__":
    main()
