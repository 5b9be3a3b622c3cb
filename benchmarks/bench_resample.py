"""Resampling: pixel maps for drizzle and output grids for reproject, against their peers,
in one run (issue 25).

Run by hand: ``python benchmarks/bench_resample.py [--repeat 3] [--no-reproject]``.

The source is a full chip (4096 x 2051) of the F606W WCS fitted to the bundled real header
of ibc301qrq (``wfc3gwcs.examples.example_wcs``); its written-back FITS WCS is what
``update_fits`` writes (TAN-SIP + look-up tables, ``wcs_to_fits``). The target is a TAN
grid of 0.04"/px rotated 17 deg, 4500 x 4500 (``example_tan_target``). Rows:

* pixel map of the full chip: ``wfc3gwcs.pixel_map`` against ``drizzle.utils.calc_pixmap``
  with astropy.wcs of the written-back FITS WCS, with our WCS, and against our own forward
  to the sky over the same pixels (the grid of inputs made beforehand); the peak memory of
  ``pixel_map`` (tracemalloc) against its output array;
* ``reproject_interp`` of the full chip onto the 4500 x 4500 grid: astropy.wcs in and out,
  our WCS in and astropy TAN out, our WCS in and ``output_grid(like=...)`` out.

Kernels are compiled (or loaded from numba's cache) before anything is timed.
"""

from __future__ import annotations

import argparse
import os
import sys
import tracemalloc

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))

from timing import best_of_each

import wfc3gwcs
from wfc3gwcs.examples import example_tan_target, example_wcs
from wfc3gwcs.writeback.lookup import wcs_to_fits


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--no-reproject", action="store_true")
    args = parser.parse_args()
    from drizzle.utils import calc_pixmap

    wfc3gwcs.warm_up(jacobian=False)
    chip = example_wcs("F606W", 1)
    fits_wcs = wcs_to_fits(chip).wcs
    fits_wcs.pixel_shape = chip.pixel_shape
    target = example_tan_target()
    grid = wfc3gwcs.output_grid(like=target)
    y, x = np.indices(chip.array_shape, dtype=float)
    out = np.empty((*chip.array_shape, 2))

    print(f"machine: {os.cpu_count()} cores; full chip {chip.array_shape[::-1]}, target "
          f"{target.array_shape[::-1]} at 0.04\"/px, rotated 17 deg; best of {args.repeat}")
    print("\n== pixel map of the full chip (8.4 M pixels)")
    t_pm, t_pm_grid, t_sky, t_ours, t_fits = best_of_each([
        lambda: wfc3gwcs.pixel_map(chip, target, out=out),
        lambda: wfc3gwcs.pixel_map(chip, grid, out=out),
        lambda: chip(x, y),
        lambda: calc_pixmap(chip, target),
        lambda: calc_pixmap(fits_wcs, target),
    ], args.repeat)
    rows = [("calc_pixmap, astropy.wcs of the written-back FITS WCS", t_fits),
            ("calc_pixmap, our WCS", t_ours),
            ("our forward to the sky (inputs made beforehand)", t_sky),
            ("pixel_map -> astropy TAN WCS", t_pm),
            ("pixel_map -> output_grid(like=...)", t_pm_grid)]
    for name, t in rows:
        print(f"  {name:55s} {t * 1e3:8.1f} ms")
    print(f"  pixel_map vs calc_pixmap(astropy.wcs):  {t_fits / t_pm:6.1f}x faster")
    print(f"  pixel_map vs calc_pixmap(our WCS):      {t_ours / t_pm:6.1f}x faster")
    print(f"  pixel_map / our forward to the sky:     {t_pm / t_sky:6.2f}")
    tracemalloc.start()
    pm = wfc3gwcs.pixel_map(chip, target)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    print(f"  peak memory of pixel_map: {peak / 2**20:.1f} MiB, output {pm.nbytes / 2**20:.1f}"
          f" MiB: {peak / pm.nbytes:.3f}x")
    ref = np.dstack(target.world_to_pixel_values(*chip.pixel_to_world_values(x, y)))
    print(f"  max |pixel_map - two-step float64 path|: {np.nanmax(np.abs(pm - ref)):.2e} px")
    del ref

    if args.no_reproject:
        return
    from reproject import reproject_interp

    rng = np.random.default_rng(0)
    data = rng.normal(100.0, 5.0, chip.array_shape).astype(np.float32)
    shape = target.array_shape
    print(f"\n== reproject_interp of the full chip onto {shape[::-1]} (20 M pixels)")
    results = {}

    def run(key, wcs_in, wcs_out):
        def call():
            results[key] = reproject_interp((data, wcs_in), wcs_out, shape_out=shape)[0]
        return call

    t_aa, t_oa, t_og = best_of_each([run("astropy", fits_wcs, target),
                                     run("ours-tan", chip, target),
                                     run("ours-grid", chip, grid)], max(1, args.repeat - 1))
    for name, t in [("astropy.wcs in and out", t_aa), ("our WCS in, astropy TAN out", t_oa),
                    ("our WCS in, output_grid(like=...) out", t_og)]:
        print(f"  {name:55s} {t:8.2f} s   {t_aa / t:5.1f}x")
    a, g = results["astropy"], results["ours-grid"]
    both = np.isfinite(a) & np.isfinite(g)
    print(f"  coverage: astropy {np.isfinite(a).sum()}, ours {np.isfinite(g).sum()} pixels "
          f"({abs(np.isfinite(a).sum() - np.isfinite(g).sum()) / both.sum():.2e} apart)")
    rel = np.abs(g[both] - a[both]) / np.abs(a[both])
    print(f"  |ours - astropy| / astropy: median {np.median(rel):.1e}, 99.9 % "
          f"{np.quantile(rel, 0.999):.1e}, {np.mean(rel <= 1e-5) * 100:.2f} % of the pixels "
          "within 1e-5 (the rest: the FITS WCS's own error next to the lithographic lines)")
    same = results["ours-tan"]
    fin = np.isfinite(same)
    print(f"  onto output_grid vs onto astropy TAN (both our WCS in): coverage equal "
          f"{np.array_equal(fin, np.isfinite(g))}, max relative "
          f"{np.max(np.abs(g[fin] - same[fin]) / np.abs(same[fin])):.1e}")


if __name__ == "__main__":
    main()
