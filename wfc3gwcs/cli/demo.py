"""``wfc3gwcs demo``: the main job on built-in data."""

from __future__ import annotations

import argparse

import numpy as np

from ..distortion import correction_model, distortion_model
from ..examples import full_chip_grid
from ..solution import FILTERS, bundled_solution


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "demo", help="run the solution on built-in data and print a summary",
        description="Correct a built-in grid on both chips for every filter and print a summary.",
    )
    p.add_argument("--step", type=int, default=64, help="grid step in pixels (default 64)")
    p.set_defaults(func=run)


def correction_summary(step: int = 64) -> list[dict]:
    """Correct a full-chip grid (astropy pixels, every ``step``) for every filter and chip.

    Returns one row per filter and chip: largest correction and inverse round-trip error
    (pixels), and the meta position of the chip's centre (paper convention).
    """
    if step < 1:
        raise ValueError(f"step must be >= 1, got {step}")
    x, y = full_chip_grid(step)
    rows = []
    for name in FILTERS:
        for chip in (1, 2):
            model = distortion_model(name, chip)
            X, Y = model(x, y)
            xi, yi = model.inverse(X, Y)
            cx, cy = model(2047.5, 1023.5)
            xc, yc = correction_model(bundled_solution(name, chip))(x + 0.5, y + 0.5)
            rows.append({
                "filter": name, "chip": chip, "points": x.size,
                "centre_X": float(cx), "centre_Y": float(cy),
                "max_shift": float(np.max(np.hypot(xc - x - 0.5, yc - y - 0.5))),
                "round_trip": float(max(np.abs(xi - x).max(), np.abs(yi - y).max())),
            })
    return rows


def run(args: argparse.Namespace) -> int:
    rows = correction_summary(args.step)
    print("wfc3gwcs demo: Bellini, Anderson & Bedin (2011) WFC3/UVIS distortion solution")
    print(f"grid of {rows[0]['points']} points per chip (every {args.step} px), both chips,"
          f" {len(FILTERS)} filters; meta frame in the paper's convention")
    print(f"{'filter':<7} {'chip':>4} {'centre X':>10} {'centre Y':>10} {'max shift':>10}"
          f" {'round trip':>11}")
    for r in rows:
        print(f"{r['filter']:<7} {r['chip']:>4} {r['centre_X']:>10.3f} {r['centre_Y']:>10.3f}"
              f" {r['max_shift']:>10.3f} {r['round_trip']:>11.1e}")
    print("centre = meta (X, Y) of the chip's central pixel; max shift = largest distortion"
          " correction (polynomial + table)\nin the chip's own frame (px); round trip = max"
          " |inverse(forward(p)) - p| (px)")
    from ..wcs.summary import exposure_demo_lines

    for line in exposure_demo_lines():
        print(line)
    return 0
