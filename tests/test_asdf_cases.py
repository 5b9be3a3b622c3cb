"""Shared cases and helpers of the ASDF tests (test_asdf_*.py); holds no tests itself."""

from __future__ import annotations

from pathlib import Path

import astropy.units as u
import numpy as np
import pytest
import yaml
from asdf import yamlutil
from astropy.coordinates import ICRS
from astropy.modeling import CompoundModel, Model
from astropy.modeling.models import (
    Pix2Sky_TAN,
    RotateNative2Celestial,
    Scale,
    Shift,
)
from gwcs import WCS
from gwcs import coordinate_frames as cf

import wfc3gwcs
import wfc3gwcs.examples
from wfc3gwcs.conventions import PLATE_SCALE_MAS
from wfc3gwcs.distortion import correction_model
from wfc3gwcs.examples import example_model, example_solution_with_tables, example_table
from wfc3gwcs.models import (
    LithographicGrid,
    LithographicTable,
    PolynomialInverse,
    TableInverse,
)
from wfc3gwcs.models.lithographic import X_LINES, Y_LINE
from wfc3gwcs.models.polynomial import normalised_polynomial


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
    sol = wfc3gwcs.bundled_solution("F275W", 1)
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


def model_cases():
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
    for f in wfc3gwcs.FILTERS:
        for c in wfc3gwcs.CHIPS:
            cases.append((f"model-{f}-chip{c}", lambda f=f, c=c: wfc3gwcs.distortion_model(f, c)))
    return cases


def solution_cases():
    cases = []
    for f in wfc3gwcs.FILTERS:
        for c in wfc3gwcs.CHIPS:
            cases.append((f"solution-{f}-chip{c}",
                          lambda f=f, c=c: wfc3gwcs.bundled_solution(f, c)))
    cases.append(("solution-fitted-chip1", lambda: example_solution_with_tables("F606W", 1)))
    cases.append(("solution-imported-chip2", lambda: example_solution_with_tables(
        "F850LP", 2, seed=5).replace(table_origin="imported",
                                     provenance={"source": "test", "n": 3})))
    return cases


def wcs_cases():
    cases = [("wcs-F606W-chip1", lambda: small_wcs("F606W", 1)),
             ("wcs-F336W-chip2", lambda: small_wcs("F336W", 2, tables=False))]
    # The package's own WCS builder (wfc3gwcs.build_wcs, via examples.example_wcs).
    example_wcs = getattr(wfc3gwcs.examples, "example_wcs", None)
    if hasattr(wfc3gwcs, "build_wcs") and example_wcs is not None:
        cases += [("build_wcs-F606W-chip1", lambda: example_wcs("F606W", 1)),
                  ("build_wcs-F814W-chip2", lambda: example_wcs("F814W", 2))]
    return cases


# --- sample points -------------------------------------------------------------------


def _grid(xr, yr, nx=47, ny=29, extra_x=(), extra_y=()):
    xs = np.unique(np.concatenate([np.linspace(*xr, nx), np.asarray(extra_x, float)]))
    ys = np.unique(np.concatenate([np.linspace(*yr, ny), np.asarray(extra_y, float)]))
    return np.meshgrid(xs, ys)


def _within(values, lo: float, hi: float) -> np.ndarray:
    values = np.asarray(values, dtype=float)
    return values[(values >= lo) & (values <= hi)]


def sample_inputs(model: Model, margin: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """A grid of inputs valid for ``model``, in its own pixel convention.

    Chains with a bounding box: over the box (astropy pixels), plus the lithographic
    lines (paper x = 2048.5 +/- 675 k, y = 911 or 1140). A table: over its grid's domain
    (paper convention), plus every node and zone edge. A step inverse or an inverse
    correction chain: the forward images of a raw grid (paper convention), i.e. positions
    whose preimage is on the chip. ``margin`` (pixels) shrinks the domain on every side.
    """
    x_lines, y_lines = np.array(X_LINES), np.array(list(Y_LINE.values()))
    if isinstance(model, LithographicTable):
        domain = model.grid.domain
        extra = ([*model.grid.x_nodes, *model.grid.x_edges],
                 [*model.grid.y_nodes, *model.grid.y_edges])
    elif _forward_of(model) is not None:
        domain = ((2.0, 4094.0), (2.0, 2049.0))
        extra = (x_lines[1:-1], y_lines)
    else:
        domain = tuple(tuple(i) for i in model.bounding_box.bounding_box(order="F"))
        (x0, x1), _ = domain
        x_lines = x_lines - 0.5
        extra = (x_lines[(x_lines >= x0) & (x_lines <= x1)], y_lines - 0.5)
    (x0, x1), (y0, y1) = domain
    domain = ((x0 + margin, x1 - margin), (y0 + margin, y1 - margin))
    extra = tuple(_within(e, lo, hi) for e, (lo, hi) in zip(extra, domain, strict=True))
    x, y = _grid(*domain, extra_x=extra[0], extra_y=extra[1])
    forward = _forward_of(model)
    if forward is not None:
        return forward(x, y)
    return x, y


def _forward_of(model: Model) -> Model | None:
    """The forward step or chain that a step inverse (or a chain of them) inverts."""
    if isinstance(model, (TableInverse, PolynomialInverse)):
        return model.inverse
    if isinstance(model, CompoundModel) and all(
            isinstance(m, (TableInverse, PolynomialInverse))
            for m in (model.left, model.right)):
        return model.inverse
    return None


def has_inverse(model: Model) -> bool:
    try:
        model.inverse  # noqa: B018
    except NotImplementedError:
        return False
    return True


def user_bbox(model: Model):
    bbox = model._user_bounding_box
    if bbox is None:
        return None
    try:
        return model.bounding_box.bounding_box(order="F")
    except NotImplementedError:  # explicitly disabled (astropy does so on derived
        return None  # inverses): the same as none once written


def assert_bit_identical(expected, actual, what: str) -> None:
    expected = expected if isinstance(expected, tuple) else (expected,)
    actual = actual if isinstance(actual, tuple) else (actual,)
    assert len(expected) == len(actual), what
    for k, (e, a) in enumerate(zip(expected, actual, strict=True)):
        e, a = np.asarray(e), np.asarray(a)
        assert a.dtype == np.float64 == e.dtype, (what, k, a.dtype)
        assert e.shape == a.shape, (what, k)
        assert np.array_equal(e, a, equal_nan=True), (
            f"{what} output {k}: max |diff| {np.nanmax(np.abs(e - a))}")


def leaves(model: Model) -> list[Model]:
    if not isinstance(model, CompoundModel):
        return [model]
    return [m for m in model.traverse_postorder() if not isinstance(m, CompoundModel)]


def assert_same_model(expected: Model, actual: Model, where: str = "model") -> None:
    """Same class, structure, names, bounding box, and bit-identical forward and inverse."""
    assert type(actual) is type(expected), where
    assert (actual.name, actual.inputs, actual.outputs) == (
        expected.name, expected.inputs, expected.outputs), where
    assert [(type(m), m.name) for m in leaves(actual)] == [
        (type(m), m.name) for m in leaves(expected)], where
    assert user_bbox(actual) == user_bbox(expected), where
    if isinstance(expected, LithographicTable):
        assert actual.grid == expected.grid
        assert (actual.bounds_error, repr(actual.fill_value)) == (
            expected.bounds_error, repr(expected.fill_value))
    if isinstance(expected, (TableInverse, PolynomialInverse)):
        assert (actual.tolerance, actual.max_iterations, actual.bounds_error) == (
            expected.tolerance, expected.max_iterations, expected.bounds_error)
        assert repr(actual.fill_value) == repr(expected.fill_value)
    x, y = sample_inputs(expected)
    out_e, out_a = expected(x, y), actual(x, y)
    assert_bit_identical(out_e, out_a, f"{where} forward")
    assert has_inverse(actual) == has_inverse(expected), where
    if has_inverse(expected):
        # Inverse on the images of the whole grid, lithographic lines and edges included.
        # If the original refuses some of them (e.g. a sky round trip putting an edge
        # pixel's preimage a rounding error off the chip), the re-read model must refuse
        # them with the same message, and agree on the images of points 1 px inside.
        images = out_e
        try:
            inverse_e = expected.inverse(*images)
        except ValueError as exc:
            with pytest.raises(ValueError) as info:
                actual.inverse(*images)
            assert str(info.value) == str(exc), where
            images = expected(*sample_inputs(expected, margin=1.0))
            inverse_e = expected.inverse(*images)
        assert_bit_identical(inverse_e, actual.inverse(*images), f"{where} inverse")


# --- writing invalid files (for the rejection tests) ---------------------------------


def write_raw(path: Path, tagged_tree) -> Path:
    """Write a tagged tree as an ASDF file without any validation (inline arrays only)."""
    text = yaml.dump(tagged_tree, Dumper=yamlutil.AsdfDumper, explicit_start=True,
                     explicit_end=True, version=(1, 1))
    path.write_text("#ASDF 1.0.0\n#ASDF_STANDARD 1.6.0\n" + text)
    return path
