"""Speed and memory of the fast path against astropy.wcs and plain gwcs, in one run.

Run by hand: ``python benchmarks/bench_speed.py [--repeat N]``. Every row is timed in this
run on this machine, best of ``--repeat`` (one-point rows: the lowest of 5 means over
0.2 s); ratios are against the anchors named in the row, and each ratio's two sides are
timed in turn, round after round, so that both see the same load.
The bundled solution is the released one, with its real look-up tables. Also printed: the
load average (before and after), ``import wfc3gwcs`` and the first use in a fresh process
with an empty compile cache (``NUMBA_CACHE_DIR`` a new empty folder), each measured in a
subprocess.

Anchors:

* astropy.wcs: the real ibc301qrq F606W SCI,1 header (TAN-SIP, 4th order) with a
  64 x 32 lookup-table distortion (``cpdis1/2``, like WFC3's NPOL files) added, so it does
  the same kind of work (polynomial + table + TAN) in C.
* plain gwcs: the same frames and step transforms as ``wfc3gwcs.build_wcs`` but with the
  composable chains (no fused kernel), evaluated by gwcs/astropy.modeling.
"""

from __future__ import annotations

import argparse
import copy
import os
import platform
import subprocess
import sys
import tempfile
import tracemalloc

import numpy as np
from astropy.io import fits
from astropy.modeling import CompoundModel
from astropy.wcs import WCS as FitsWCS
from astropy.wcs import DistortionLookupTable
from gwcs import WCS
from timing import best_of, best_of_each, per_call_each

import wfc3gwcs
from wfc3gwcs.examples import full_chip_grid
from wfc3gwcs.fast import FusedChain, unfuse
from wfc3gwcs.wcs import bundled_exposure_path, wcs_from_exposure


def peak_extra_bytes(func) -> int:
    tracemalloc.start()
    func()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak


_COLD = """
import time
t0 = time.perf_counter()
import numpy as np
import wfc3gwcs
from wfc3gwcs.wcs import bundled_exposure_path, wcs_from_exposure
t1 = time.perf_counter()
model = wfc3gwcs.distortion_model("F606W", 1)
X, Y = model(np.array([10.0, 2000.0]), np.array([20.0, 1000.0]))
model.inverse(X, Y)
model(10.0, 20.0)
model.inverse(float(X[0]), float(Y[0]))
w = wcs_from_exposure(bundled_exposure_path()).wcs["SCI,1"]
ra, dec = w(np.array([10.0, 2000.0]), np.array([20.0, 1000.0]))
w.invert(ra, dec)
w(10.0, 20.0)
w.invert(float(ra[0]), float(dec[0]))
print(t1 - t0, time.perf_counter() - t1)
"""

_IMPORT = "import time; t0 = time.perf_counter(); import wfc3gwcs; print(time.perf_counter() - t0)"


def in_subprocess(code: str, cache: str | None = None) -> list[float]:
    """Run ``code`` in a fresh interpreter (with ``NUMBA_CACHE_DIR=cache`` if given) and
    return the numbers it prints."""
    env = dict(os.environ)
    env["WFC3GWCS_BACKGROUND_COMPILE"] = "0"  # the compile itself (issue 26: first calls
    # are otherwise interpreted; benchmarks/bench_first_use.py measures those)
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = cache
    out = subprocess.run([sys.executable, "-c", code], env=env, check=True,
                         capture_output=True, text=True).stdout
    return [float(v) for v in out.split()]


def fits_anchor() -> FitsWCS:
    with fits.open(bundled_exposure_path()) as hdul:
        w = FitsWCS(hdul["SCI", 1].header, hdul)
    rng = np.random.default_rng(0)
    for axis in (1, 2):
        table = (0.02 * rng.standard_normal((32, 64))).astype(np.float32)
        lut = DistortionLookupTable(table, (1.0, 1.0), (1.0, 1.0), (4096 / 64, 2051 / 32))
        setattr(w, f"cpdis{axis}", lut)
    return w


def _plain_model(model):
    if isinstance(model, FusedChain):
        plain = unfuse(model)
        if isinstance(model._user_inverse, FusedChain):
            plain.inverse = unfuse(model._user_inverse)
        return plain
    if isinstance(model, CompoundModel):
        new = CompoundModel(model.op, _plain_model(model.left), _plain_model(model.right),
                            name=model.name)
        new.inputs, new.outputs = model.inputs, model.outputs
        if model._user_inverse is not None:
            new.inverse = _plain_model(model._user_inverse)
        return new
    return model


def plain_gwcs(fast: WCS) -> WCS:
    steps = [(copy.deepcopy(s.frame), _plain_model(copy.deepcopy(s.transform)))
             if s.transform is not None else (copy.deepcopy(s.frame), None)
             for s in fast.pipeline]
    plain = WCS(steps, name="plain")
    plain.bounding_box = fast.bounding_box.bounding_box(order="F")
    return plain


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    r = args.repeat
    fast = wcs_from_exposure(bundled_exposure_path()).wcs["SCI,1"]
    plain = plain_gwcs(fast)
    fw = fits_anchor()
    x, y = full_chip_grid()
    n = x.size
    print(f"wfc3gwcs {wfc3gwcs.__version__}, numpy {np.__version__}, python"
          f" {platform.python_version()}, {platform.machine()}, {os.cpu_count()} cores")
    table = wfc3gwcs.distortion_model("F606W", 1).table
    print(f"full chip = {n} points (4096 x 2051); best of {r}; bundled solution with its"
          f" real look-up tables (largest value {table.reach:.3f} px)")
    print("load average at start: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))
    rows = []

    out1, out2 = np.empty_like(x), np.empty_like(y)
    floor = best_of(lambda: (np.multiply(x, 1.0, out=out1), np.multiply(y, 1.0, out=out2)), r)
    rows.append(("memory floor: read 2 + write 2 float64 arrays", floor, ""))

    ra, dec = fast(x, y)
    # the anchor, our forward and our inverse in turn (each ratio's two sides in one round)
    t_fits, t_fast, t_inv = best_of_each([lambda: fw.all_pix2world(x, y, 0),
                                          lambda: fast(x, y),
                                          lambda: fast.invert(ra, dec)], r)
    ra_p, dec_p = plain(x[::16, ::16], y[::16, ::16])
    dev = np.nanmax(np.hypot((ra[::16, ::16] - ra_p) * np.cos(np.radians(dec_p)),
                             dec[::16, ::16] - dec_p)) * 3.6e6 / 39.773
    t_plain = best_of(lambda: plain(x, y), 1)
    rows += [
        ("astropy.wcs all_pix2world (SIP + lookup table)", t_fits, ""),
        ("plain gwcs, composable chain", t_plain, ""),
        ("FastWCS wcs(x, y)", t_fast,
         f"{t_fits / t_fast:.1f}x faster than astropy.wcs, {t_plain / t_fast:.1f}x than plain"
         f" gwcs; max |fast - plain| = {dev:.1e} px"),
    ]

    xi, yi = fast.invert(ra, dec)
    err = max(np.nanmax(np.abs(xi - x)), np.nanmax(np.abs(yi - y)))
    m = 1_000_000
    ra1, dec1 = ra.ravel()[:: n // m][:m], dec.ravel()[:: n // m][:m]
    t_fits_inv, t_fast_inv_1m = best_of_each([lambda: fw.all_world2pix(ra1, dec1, 0),
                                              lambda: fast.invert(ra1, dec1)], r)
    rows += [
        ("astropy.wcs all_world2pix, 1e6 points", t_fits_inv, ""),
        ("FastWCS invert, 1e6 points", t_fast_inv_1m,
         f"{t_fits_inv / t_fast_inv_1m:.1f}x faster than astropy.wcs"),
        ("FastWCS invert, full chip", t_inv,
         f"{t_inv / t_fast:.2f}x our forward; max round-trip error {err:.1e} px"),
    ]

    r0, d0 = (float(v) for v in fast(100.0, 200.0))
    sky = fast.pixel_to_world(100.0, 200.0)
    # each pair in turn: the lowest of 5 means over 0.2 s
    c_fits, c_fast = per_call_each([lambda: fw.all_pix2world(100.0, 200.0, 0),
                                    lambda: fast(100.0, 200.0)])
    c_fits_inv, c_fast_inv = per_call_each([lambda: fw.all_world2pix(r0, d0, 0),
                                            lambda: fast.invert(r0, d0)])
    c_p2w_fits, c_p2w = per_call_each([lambda: fw.pixel_to_world(100.0, 200.0),
                                       lambda: fast.pixel_to_world(100.0, 200.0)])
    c_w2p_fits, c_w2p = per_call_each([lambda: fw.world_to_pixel(sky),
                                       lambda: fast.world_to_pixel(sky)])
    rows += [
        ("one point: astropy.wcs all_pix2world", c_fits, ""),
        ("one point: FastWCS wcs(x, y)", c_fast, f"{c_fast / c_fits:.2f}x astropy.wcs"),
        ("one point: astropy.wcs all_world2pix", c_fits_inv, ""),
        ("one point: FastWCS invert", c_fast_inv,
         f"{c_fast_inv / c_fits_inv:.2f}x astropy.wcs all_world2pix"),
        ("one point: astropy.wcs pixel_to_world", c_p2w_fits, ""),
        ("one point: FastWCS pixel_to_world (SkyCoord)", c_p2w,
         f"{c_p2w / c_p2w_fits:.2f}x astropy.wcs"),
        ("one point: astropy.wcs world_to_pixel", c_w2p_fits, ""),
        ("one point: FastWCS world_to_pixel (SkyCoord)", c_w2p,
         f"{c_w2p / c_w2p_fits:.2f}x astropy.wcs"),
    ]

    model = wfc3gwcs.distortion_model("F606W", 1)
    t_dm = best_of(lambda: model(x, y), r)
    t_dm_plain = best_of(lambda: unfuse(model)(x, y), 1)
    rows.append(("distortion_model(...) full chip", t_dm,
                 f"{t_dm_plain / t_dm:.1f}x faster than its composable chain"
                 f" ({t_dm_plain:.2f} s)"))

    out_bytes = 2 * x.nbytes
    peak_f = peak_extra_bytes(lambda: fast(x, y))
    peak_i = peak_extra_bytes(lambda: fast.invert(ra, dec))
    rows += [
        ("peak extra memory, forward (output arrays: "
         f"{out_bytes / 2**20:.0f} MiB)", None, f"{peak_f / out_bytes:.2f}x outputs"),
        ("peak extra memory, inverse", None, f"{peak_i / out_bytes:.2f}x outputs"),
    ]

    t_import = min(in_subprocess(_IMPORT)[0] for _ in range(r))
    with tempfile.TemporaryDirectory() as cache:
        cold_import, cold_use = in_subprocess(_COLD, cache)
        _warm_import, warm_use = in_subprocess(_COLD, cache)
    rows += [
        ("import wfc3gwcs (fresh process)", t_import, ""),
        ("first use, empty compile cache (forward, inverse, scalars, WCS both ways)",
         cold_use, f"import {cold_import:.2f} s; the same with the cache filled:"
         f" {warm_use:.2f} s"),
    ]

    print(f"{'row':<58} {'time':>10}  ratio")
    for name, t, note in rows:
        shown = "" if t is None else (f"{t * 1e6:8.1f} us" if t < 1e-2 else f"{t:8.3f} s ")
        print(f"{name:<58} {shown:>10}  {note}")
    print("load average at end: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))


if __name__ == "__main__":
    main()
