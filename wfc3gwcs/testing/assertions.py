"""Assertions of the tests: bit-identical outputs, same models, ASDF round trips.

:func:`assert_roundtrip` writes an object with :func:`wfc3gwcs.save` to a real file and
re-reads it with :func:`wfc3gwcs.load`; :func:`assert_same_model` compares two models
(class, structure, names, bounding box, settings, then forward and inverse outputs
bit-identical on a grid from :func:`sample_inputs`, in the model's own pixel convention).
Needs ``pytest`` (the ``test`` extra).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from astropy.modeling import CompoundModel, Model
from gwcs import WCS

from wfc3gwcs.asdf.files import load, save
from wfc3gwcs.distortion import solution_model
from wfc3gwcs.models import LithographicTable, PolynomialInverse, TableInverse
from wfc3gwcs.models.lithographic import X_LINES, Y_LINE
from wfc3gwcs.solution import Solution

__all__ = [
    "assert_bit_identical",
    "assert_roundtrip",
    "assert_same_model",
    "has_inverse",
    "leaves",
    "sample_inputs",
    "user_bbox",
]


def _grid(xr: tuple[float, float], yr: tuple[float, float], nx: int = 47, ny: int = 29,
          extra_x: Any = (), extra_y: Any = ()) -> tuple[np.ndarray, np.ndarray]:
    xs = np.unique(np.concatenate([np.linspace(*xr, nx), np.asarray(extra_x, float)]))
    ys = np.unique(np.concatenate([np.linspace(*yr, ny), np.asarray(extra_y, float)]))
    x, y = np.meshgrid(xs, ys)
    return x, y


def _within(values: Any, lo: float, hi: float) -> np.ndarray:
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
    domain: Any
    extra: tuple[Any, ...]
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
    x, y = _grid(domain[0], domain[1], extra_x=extra[0], extra_y=extra[1])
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
    """Whether ``model`` has an inverse (analytic or user-set)."""
    try:
        model.inverse  # noqa: B018
    except NotImplementedError:
        return False
    return True


def user_bbox(model: Model) -> Any:
    """The bounding box the user set on ``model`` (F order, gwcs's), or None."""
    bbox = model._user_bounding_box
    if bbox is None:
        return None
    try:
        return model.bounding_box.bounding_box(order="F")
    except NotImplementedError:  # explicitly disabled (astropy does so on derived
        return None  # inverses): the same as none once written


def assert_bit_identical(expected: Any, actual: Any, what: str) -> None:
    """Assert two outputs (an array or a tuple of arrays) are float64, of the same shape and
    equal bit for bit (NaN where NaN); ``what`` names the output in the message."""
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
    """The non-compound sub-models of ``model`` in post-order (``[model]`` for a leaf)."""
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


def assert_roundtrip(obj: Any, directory: Path) -> Any:
    """Save ``obj`` to a file in the empty ``directory``, load it back, check it is the same
    object (and that no other file was left behind); return the loaded object."""
    path = save(obj, Path(directory) / "roundtrip.asdf")
    assert path.is_file() and path.stat().st_size > 0
    assert sorted(p.name for p in Path(directory).iterdir()) == ["roundtrip.asdf"]  # no temp files
    with path.open("rb") as f:
        assert f.read(11) == b"#ASDF 1.0.0"
    loaded = load(path)
    assert type(loaded) is type(obj)
    if isinstance(obj, Solution):
        assert loaded == obj
        assert loaded.provenance == obj.provenance
        assert loaded.table_origin == obj.table_origin
        assert_same_model(solution_model(obj), solution_model(loaded), "solution model")
    elif isinstance(obj, WCS):
        assert loaded.available_frames == obj.available_frames
        for step_e, step_a in zip(obj.pipeline, loaded.pipeline, strict=True):
            assert step_a.frame.name == step_e.frame.name
            assert step_a.frame.axes_names == step_e.frame.axes_names
        assert loaded.output_frame.reference_frame == obj.output_frame.reference_frame
        assert loaded.pixel_shape == obj.pixel_shape
        if obj.bounding_box is None:  # a sky grid (output_grid): over its pixels
            assert loaded.bounding_box is None
            fe, fa = obj.forward_transform, loaded.forward_transform
            assert [type(m) for m in fe.traverse_postorder()] == [
                type(m) for m in fa.traverse_postorder()]
            assert np.array_equal(fe.parameters, fa.parameters)
            nx, ny = obj.pixel_shape
            y, x = (a.ravel() for a in np.mgrid[-0.5:ny - 0.5:17j, -0.5:nx - 0.5:23j])
            world_e, world_a = obj(x, y), loaded(x, y)
            assert_bit_identical(world_e, world_a, "wcs(x, y)")
            assert_bit_identical(obj.invert(*world_e), loaded.invert(*world_e), "wcs.invert")
            return loaded
        assert loaded.bounding_box.bounding_box() == obj.bounding_box.bounding_box()
        assert_same_model(obj.forward_transform, loaded.forward_transform, "forward_transform")
        x, y = sample_inputs(obj.forward_transform)
        world_e, world_a = obj(x, y), loaded(x, y)
        assert_bit_identical(world_e, world_a, "wcs(x, y)")
        assert np.isfinite(world_e[0]).any()
        # invert the sky images of the whole grid; if the original refuses some (at the
        # very edge the sky round trip's rounding may put a preimage a hair off the
        # chip), the re-read WCS must refuse identically and agree 1 px inside.
        try:
            pixels_e = obj.invert(*world_e)
            sky = world_e
        except ValueError as exc:
            with pytest.raises(ValueError) as info:
                loaded.invert(*world_e)
            assert str(info.value) == str(exc)
            (x0, x1), (y0, y1) = obj.bounding_box.bounding_box()
            inner = (x > x0 + 1) & (x < x1 - 1) & (y > y0 + 1) & (y < y1 - 1)
            sky = (world_e[0][inner], world_e[1][inner])
            pixels_e = obj.invert(*sky)
        assert_bit_identical(pixels_e, loaded.invert(*sky), "wcs.invert")
        meta = obj.get_transform("detector", "meta")(x, y)
        assert_bit_identical(meta, loaded.get_transform("detector", "meta")(x, y), "to meta")
    else:
        assert_same_model(obj, loaded)
    return loaded
