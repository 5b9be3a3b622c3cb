"""Objects of every kind the ASDF files hold, built from the package's public API.

Each ``*_cases`` function returns ``(id, factory)`` pairs (factories, so every test gets a
fresh object): :func:`model_cases` (every model class, every bundled chain),
:func:`solution_cases` (every bundled solution, fitted and imported ones) and
:func:`wcs_cases` (hand-built and :func:`wfc3gwcs.build_wcs` WCSs). :func:`small_wcs` is a
full ``detector -> meta -> world`` gwcs WCS without a FITS header.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from typing import Any

import astropy.units as u
import numpy as np
from astropy.coordinates import ICRS
from astropy.modeling.models import Pix2Sky_TAN, RotateNative2Celestial, Scale, Shift
from gwcs import WCS
from gwcs import coordinate_frames as cf

import wfc3gwcs.examples
from wfc3gwcs.conventions import PLATE_SCALE_MAS
from wfc3gwcs.distortion import correction_model, distortion_model
from wfc3gwcs.examples import example_model, example_solution_with_tables, example_table
from wfc3gwcs.models import (
    LithographicGrid,
    LithographicTable,
    PolynomialInverse,
    TableInverse,
)
from wfc3gwcs.models.polynomial import normalised_polynomial
from wfc3gwcs.solution import CHIPS, FILTERS, bundled_solution

__all__ = [
    "Case",
    "bare_inverse",
    "custom_grid_table",
    "model_cases",
    "small_wcs",
    "solution_cases",
    "wcs_cases",
]

#: ``(id, factory)``: a test id and a function building a fresh object.
Case = tuple[str, Callable[[], Any]]


def small_wcs(filter: str = "F606W", chip: int = 1, tables: bool = True) -> WCS:
    """detector (astropy pixels) -> meta (paper convention) -> tangent plane -> ICRS."""
    scale = PLATE_SCALE_MAS / 3.6e6  # degrees per meta pixel
    tangent = ((Shift(-2048.0) & Shift(-1224.0)) | (Scale(scale) & Scale(scale))
               | Pix2Sky_TAN() | RotateNative2Celestial(150.1, 2.2, 180.0))
    detector = cf.Frame2D(name="detector", axes_names=("x", "y"), unit=(u.pix, u.pix))
    meta = cf.Frame2D(name="meta", axes_names=("X", "Y"), unit=(u.pix, u.pix))
    world = cf.CelestialFrame(reference_frame=ICRS(), name="world", unit=(u.deg, u.deg))
    return WCS([(detector, example_model(filter, chip, tables)), (meta, tangent),
                (world, None)])


def bare_inverse() -> TableInverse:
    """A TableInverse on its own, with non-default settings."""
    sol = example_solution_with_tables("F814W", 2, seed=3)
    table = LithographicTable(sol.table_x, sol.table_y, chip=2, bounds_error=False,
                              fill_value=-99.0, name="t2")
    return TableInverse(table, tolerance=1e-9, max_iterations=17, bounds_error=False,
                        fill_value=-1.5, name="bare_inverse")


def bare_polynomial_inverse() -> PolynomialInverse:
    """A PolynomialInverse on its own, with non-default settings."""
    sol = bundled_solution("F275W", 1)
    return PolynomialInverse(normalised_polynomial(sol.a, sol.b), tolerance=1e-11,
                             max_iterations=12, name="bare_poly_inverse")


def custom_grid_table() -> LithographicTable:
    """A table on a non-standard grid (3 x-zones, 2 y-zones), with a bounding box."""
    grid = LithographicGrid(x_edges=np.array([0.0, 100.0, 250.5, 400.0]),
                            x_cells=np.array([1, 3, 2]),
                            y_edges=np.array([0.0, 60.0, 200.0]), y_cells=np.array([2, 4]))
    rng = np.random.default_rng(7)
    model = LithographicTable(rng.normal(size=grid.shape), rng.normal(size=grid.shape),
                              grid=grid, name="custom")
    model.bounding_box = ((0.0, 200.0), (0.0, 400.0))  # ((y), (x)) in astropy's order
    return model


def model_cases() -> list[Case]:
    """(id, factory) of every model object of the round-trip test."""
    cases = [
        ("table-chip1", lambda: example_table(1)),
        ("table-chip2-fill", lambda: LithographicTable(
            example_table(2).table_x, example_table(2).table_y, chip=2, bounds_error=False,
            fill_value=0.25, name="t")),
        ("table-zero", lambda: LithographicTable(chip=1)),
        ("table-custom-grid", custom_grid_table),
        ("inverse-in-chain", lambda: correction_model(
            example_solution_with_tables("F606W", 2)).inverse),
        ("inverse-bare", bare_inverse),
        ("polynomial-inverse-bare", bare_polynomial_inverse),
        ("chain-tables-chip1", lambda: example_model("F606W", 1, tables=True)),
        ("chain-tables-chip2", lambda: example_model("F606W", 2, tables=True)),
    ]
    for f in FILTERS:
        for c in CHIPS:
            cases.append((f"model-{f}-chip{c}", partial(distortion_model, f, c)))
    return cases


def solution_cases() -> list[Case]:
    """(id, factory) of every solution of the round-trip test."""
    cases: list[Case] = []
    for f in FILTERS:
        for c in CHIPS:
            cases.append((f"solution-{f}-chip{c}", partial(bundled_solution, f, c)))
    cases.append(("solution-fitted-chip1", lambda: example_solution_with_tables("F606W", 1)))
    cases.append(("solution-imported-chip2", lambda: example_solution_with_tables(
        "F850LP", 2, seed=5).replace(table_origin="imported",
                                     provenance={"source": "test", "n": 3})))
    return cases


def wcs_cases() -> list[Case]:
    """(id, factory) of every WCS of the round-trip test."""
    cases = [("wcs-F606W-chip1", lambda: small_wcs("F606W", 1)),
             ("wcs-F336W-chip2", lambda: small_wcs("F336W", 2, tables=False))]
    # The package's own WCS builder (wfc3gwcs.build_wcs, via examples.example_wcs).
    example_wcs = getattr(wfc3gwcs.examples, "example_wcs", None)
    if example_wcs is not None:
        cases += [("build_wcs-F606W-chip1", lambda: example_wcs("F606W", 1)),
                  ("build_wcs-F814W-chip2", lambda: example_wcs("F814W", 2))]
    example_grid = getattr(wfc3gwcs.examples, "example_grid", None)
    if example_grid is not None:  # a sky grid of wfc3gwcs.output_grid
        cases.append(("output_grid", lambda: example_grid(shape=(300, 400))))
    return cases
