"""Benchmark of the self-calibration on a simulated data set (run by hand).

    .venv/bin/python benchmarks/bench_selfcal.py                 # large configuration
    .venv/bin/python benchmarks/bench_selfcal.py --config small  # the CI configuration
    .venv/bin/python benchmarks/bench_selfcal.py --n-stars 400000 --dithers 9 --scheduler sync
    .venv/bin/python benchmarks/bench_selfcal.py --rolls 105 200 280 30 150 250 --dithers 16 \
        --dither 700                                              # 96 exposures

Prints the timing of the simulation and of ``self_calibrate``, the iterations, and the
accuracy against the truth: per chip (conformal map removed), in the meta frame (one
conformal map for both chips), the table values where cells hold >= 100 stars, and the bright
stars' positional rms against the injected noise. Peak resident memory at the end.
"""

from __future__ import annotations

import argparse
import logging
import resource
import time
import warnings

import numpy as np
from astropy.table import vstack

from wfc3gwcs.calibration import SimulationConfig, compare_corrections, self_calibrate, simulate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", choices=("small", "large"), default="large")
    parser.add_argument("--n-stars", type=int)
    parser.add_argument("--dithers", type=int)
    parser.add_argument("--seed", type=int)
    parser.add_argument("--rolls", type=float, nargs="+", help="roll angles (deg)")
    parser.add_argument("--dither", type=float, help="dither step (px)")
    parser.add_argument("--scheduler", default="threads", help="threads, sync or distributed")
    parser.add_argument("--bright", type=float, default=-13.0, help="bright-star mag limit")
    parser.add_argument("--verbose", action="store_true", help="log every iteration")
    parser.add_argument("--deconvolve", action="store_true",
                        help="deconvolve=True: node values from inverting the cell averages")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(asctime)s %(message)s")
    changes = {k: v for k, v in (("n_stars", args.n_stars), ("dithers", args.dithers),
                                 ("seed", args.seed), ("dither", args.dither),
                                 ("rolls", tuple(args.rolls) if args.rolls else None))
               if v is not None}
    cfg = getattr(SimulationConfig, args.config)(**changes)
    scheduler = args.scheduler
    client = None
    if scheduler == "distributed":
        from distributed import Client

        client = Client(processes=False, dashboard_address=None)
        scheduler = client

    t0 = time.perf_counter()
    sim = simulate(cfg)
    t_sim = time.perf_counter() - t0
    n_meas = sum(len(c) for c in sim.catalogs)
    print(f"configuration: {args.config} {changes or ''}: {len(cfg.rolls)} rolls x "
          f"{cfg.dithers} dithers = {len(sim.catalogs)} exposures, {cfg.n_stars} stars, "
          f"{n_meas} measurements")
    print(f"simulate: {t_sim:.1f} s")

    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = self_calibrate(sim.catalogs, scheduler=scheduler,
                             deconvolve=args.deconvolve)
    t_cal = time.perf_counter() - t0
    chip_iters = [d for d in res.diagnostics if d.stage == "chip"]
    print(f"self_calibrate ({args.scheduler}): {t_cal:.1f} s, {len(chip_iters)} chip iterations "
          f"({np.mean([d.seconds for d in chip_iters]):.2f} s each), converged={res.converged}")
    for w in caught:
        print(f"  warning: {w.category.__name__}: {str(w.message)[:100]}")
    print("  iteration  rms_x    rms_y    max change  rms change")
    for d in res.diagnostics:
        print(f"  {d.stage:6s} {d.iteration:2d}  {d.rms_x:.5f}  {d.rms_y:.5f}  "
              f"{d.max_change:.2e}    {d.rms_change:.2e}")

    print("accuracy against the truth (pixels):")
    for chip in (1, 2):
        diff = compare_corrections(res.solutions[chip], sim.truth[chip], step=16)
        well = res.counts[chip] >= 100
        tx = np.sqrt(np.mean((res.solutions[chip].table_x - sim.truth[chip].table_x)[well] ** 2))
        ty = np.sqrt(np.mean((res.solutions[chip].table_y - sim.truth[chip].table_y)[well] ** 2))
        print(f"  chip {chip}: distortion rms {diff['rms_x']:.4f} {diff['rms_y']:.4f} "
              f"(max {diff['max_x']:.4f} {diff['max_y']:.4f}); table rms {tx:.4f} {ty:.4f} "
              f"over {int(well.sum())} cells with >= 100 stars "
              f"(median {int(np.median(res.counts[chip]))} per cell, "
              f"{int(res.refused[chip].sum())} refused)")
    meta = compare_corrections([res.solutions[1], res.solutions[2]],
                               [sim.truth[1], sim.truth[2]], step=16, meta=True)
    print(f"  meta frame (one conformal map): rms {meta['rms_x']:.4f} {meta['rms_y']:.4f}, "
          f"chip 2 {meta['rms_x_chip2']:.4f} {meta['rms_y_chip2']:.4f}")
    cat = vstack([c["mag", "sigma", "outlier"] for c in sim.catalogs],
                 metadata_conflicts="silent")
    sel = (np.asarray(cat["mag"]) < args.bright) & ~np.asarray(cat["outlier"])
    injected = float(np.sqrt(np.mean(np.asarray(cat["sigma"])[sel] ** 2)))
    bx, by = res.bright_rms(args.bright)
    print(f"  bright stars (mag < {args.bright}): rms {bx:.5f} {by:.5f} vs injected "
          f"{injected:.5f} ({100 * (bx / injected - 1):+.1f}%, {100 * (by / injected - 1):+.1f}%)")
    lin, tru = res.solutions[2].linear, sim.truth[2].linear
    print(f"  chip[2]->chip[1]: dx {lin.dx:.4f} ({tru.dx}) dy {lin.dy:.4f} ({tru.dy}) "
          f"A {lin.A:.3f} B {lin.B:.3f} C {lin.C:.3f} D {lin.D:.3f}")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak resident memory: {rss:.0f} MB")
    if client is not None:
        client.close()


if __name__ == "__main__":
    main()
