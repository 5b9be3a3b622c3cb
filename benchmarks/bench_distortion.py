"""Benchmark: distortion_model on a full chip against the plain Polynomial2D chain.

Run by hand: ``python benchmarks/bench_distortion.py [--repeat N]``. Prints, in one run,
the time of ``distortion_model(...)`` (the bundled released solution: real look-up table +
polynomial + linear terms, and its exact inverse) on a full chip of 4096 x 2051 points, the
same with the table set to zero, the equivalent astropy ``Polynomial2D`` chain without the
table, their ratios and the load average. Numbers depend on the machine.
"""

from __future__ import annotations

import argparse
import os
import platform

import numpy as np
from astropy.modeling.models import Identity
from timing import best_of

import wfc3gwcs
from wfc3gwcs.distortion import chip_to_meta_model, to_paper_model
from wfc3gwcs.examples import full_chip_grid
from wfc3gwcs.models import normalised_polynomial
from wfc3gwcs.solution import bundled_solution


def polynomial_chain(filter: str, chip: int):
    """The same chain as distortion_model but with plain astropy pieces only (no table)."""
    sol = bundled_solution(filter, chip)
    return (to_paper_model() | (Identity(2) + normalised_polynomial(sol.a, sol.b))
            | chip_to_meta_model(sol))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--filter", default="F606W")
    args = parser.parse_args()
    x, y = full_chip_grid()
    print(f"wfc3gwcs {wfc3gwcs.__version__}, numpy {np.__version__}, python"
          f" {platform.python_version()}, {platform.machine()}")
    print(f"full chip: {x.size} points, best of {args.repeat}")
    rows = []
    print("load average at start: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))
    for chip in (1, 2):
        sol = bundled_solution(args.filter, chip)
        model = wfc3gwcs.distortion_model(args.filter, chip)
        zero = wfc3gwcs.distortion_model(args.filter, chip, solution=sol.replace(
            table_x=np.zeros_like(sol.table_x), table_y=np.zeros_like(sol.table_y),
            table_origin="zero"))
        plain = polynomial_chain(args.filter, chip)
        X, Y = zero(x, y)
        Xp, Yp = plain(x, y)
        assert np.abs(X - Xp).max() < 1e-9 and np.abs(Y - Yp).max() < 1e-9
        X, Y = model(x, y)
        t_model = best_of(lambda m=model: m(x, y), args.repeat)
        t_zero = best_of(lambda m=zero: m(x, y), args.repeat)
        t_plain = best_of(lambda m=plain: m(x, y), args.repeat)
        t_inv = best_of(lambda m=model, X=X, Y=Y: m.inverse(X, Y), args.repeat)
        rows += [
            (chip, "Polynomial2D chain (no table)", t_plain, 1.0),
            (chip, "distortion_model, tables set to zero", t_zero, t_zero / t_plain),
            (chip, "distortion_model, real tables", t_model, t_model / t_plain),
            (chip, "distortion_model(...).inverse, real tables", t_inv, t_inv / t_plain),
        ]
    print(f"{'chip':>4}  {'method':<44} {'time [s]':>9} {'/ Polynomial2D chain':>21}")
    for chip, name, t, ratio in rows:
        print(f"{chip:>4}  {name:<44} {t:>9.3f} {ratio:>21.2f}")
    print("load average at end: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))


if __name__ == "__main__":
    main()
