"""Plain ``asdf.open`` gives back the package's classes wherever they sit in a tree.

A data model stores a WCS inside its own tree (``{"meta": {"wcs": w}}``); the registered
extension restores ``FusedChain``, ``FastWCS``, ``GridWCS`` and ``Solution`` there, at any
depth, with bit-identical values, without ``wfc3gwcs.load``.
"""

from __future__ import annotations

import asdf
import numpy as np
import pytest

import wfc3gwcs
from wfc3gwcs.examples import example_grid, example_wcs
from wfc3gwcs.fast import FusedChain
from wfc3gwcs.resample import GridWCS
from wfc3gwcs.solution import Solution
from wfc3gwcs.wcs.fastwcs import FastWCS

X, Y = np.meshgrid(np.linspace(-0.5, 4095.5, 13), np.linspace(-0.5, 2050.5, 7))
X, Y = X.ravel(), Y.ravel()

#: (class, factory) of the four restored classes.
OBJECTS = {
    "FusedChain": (FusedChain, lambda: wfc3gwcs.distortion_model("F606W", 1)),
    "FastWCS": (FastWCS, lambda: example_wcs("F814W", 2)),
    "GridWCS": (GridWCS, lambda: example_grid(shape=(300, 400))),
    "Solution": (Solution, lambda: wfc3gwcs.bundled_solution("F336W", 2)),
}

#: Where the object sits: a function putting it into a tree and one taking it out.
NESTINGS = {
    "top": (lambda o: {"obj": o}, lambda t: t["obj"]),
    "dict-dict": (lambda o: {"meta": {"wcs": o}}, lambda t: t["meta"]["wcs"]),
    "list-in-dict-in-dict": (lambda o: {"a": {"b": {"c": [1, o, "x"]}}},
                             lambda t: t["a"]["b"]["c"][1]),
    "dict-in-list": (lambda o: {"items": [{"k": o}, {"k": None}]},
                     lambda t: t["items"][0]["k"]),
}


def _outputs(obj):
    """Forward and inverse values of ``obj`` on a grid over the chip."""
    if isinstance(obj, Solution):
        obj = wfc3gwcs.distortion_model(obj.filter, obj.chip, solution=obj)
    forward = obj(X, Y)
    if isinstance(obj, FusedChain):
        return [*forward, *obj.inverse(*forward)]
    return [*forward, *obj.invert(*forward)]


def _same(a, b) -> None:
    for u, v in zip(_outputs(a), _outputs(b), strict=True):
        assert np.array_equal(u, v, equal_nan=True)


@pytest.mark.parametrize("nesting", list(NESTINGS))
@pytest.mark.parametrize("name", list(OBJECTS))
def test_plain_asdf_open_restores_the_class(name, nesting, tmp_path):
    cls, factory = OBJECTS[name]
    put, get = NESTINGS[nesting]
    obj = factory()
    assert type(obj) is cls
    path = tmp_path / "tree.asdf"
    asdf.AsdfFile(put(obj)).write_to(path)
    with asdf.open(path, lazy_load=False, memmap=False) as af:
        loaded = get(af.tree)
        assert type(loaded) is cls
        if isinstance(obj, FusedChain):
            assert type(loaded.inverse) is type(obj.inverse)
        if isinstance(obj, Solution):
            assert loaded == obj
        else:
            assert loaded.name == obj.name
        _same(obj, loaded)


@pytest.mark.parametrize("name", ["FastWCS", "GridWCS"])
def test_plain_asdf_open_keeps_the_wcs_metadata(name, tmp_path):
    _, factory = OBJECTS[name]
    obj = factory()
    asdf.AsdfFile({"meta": {"wcs": obj}}).write_to(tmp_path / "w.asdf")
    with asdf.open(tmp_path / "w.asdf") as af:
        loaded = af.tree["meta"]["wcs"]
        assert loaded.pixel_shape == obj.pixel_shape
        assert getattr(loaded, "wfc3gwcs_meta", None) == getattr(obj, "wfc3gwcs_meta", None)


@pytest.mark.parametrize("name", list(OBJECTS))
def test_load_round_trip_unchanged(name, tmp_path):
    cls, factory = OBJECTS[name]
    obj = factory()
    loaded = wfc3gwcs.load(wfc3gwcs.save(obj, tmp_path / "o.asdf"))
    assert type(loaded) is cls
    _same(obj, loaded)
    if isinstance(obj, Solution):
        assert loaded == obj


@pytest.mark.parametrize("nesting", list(NESTINGS))
def test_restore_gives_back_a_portable_solution_read_with_plain_asdf(nesting, tmp_path):
    """A portable file holds no wfc3gwcs tag, so plain ``asdf.open`` gives its standard
    models; :func:`wfc3gwcs.asdf.restore` gives back the Solution, wherever the portable
    tree sits."""
    from wfc3gwcs.asdf import restore

    solution = wfc3gwcs.bundled_solution("F606W", 1)
    path = wfc3gwcs.save(solution, tmp_path / "p.asdf", portable=True)
    with asdf.open(path, lazy_load=False, memmap=False) as af:
        tree = dict(af.tree)
    assert type(tree["model"]).__name__ == "CompoundModel"
    assert b"wfc3gwcs.org" not in path.read_bytes().split(b"\n...\n")[0]
    put, get = NESTINGS[nesting]
    restored = get(restore(put(tree)))
    assert type(restored["model"]) is Solution and restored["model"] == solution
    assert restored["model"] == wfc3gwcs.load(path)


def test_restore_gives_back_the_exact_portable_wcs(tmp_path):
    from wfc3gwcs.asdf import restore

    wcs = example_wcs("F606W", 2)
    path = wfc3gwcs.save(wcs, tmp_path / "w.asdf", portable=True)
    with asdf.open(path, lazy_load=False, memmap=False) as af:
        plain = af.tree["wcs"]
        assert type(plain).__name__ == "WCS"
        restored = restore({"meta": [plain]})["meta"][0]
    assert type(restored) is FastWCS
    loaded = wfc3gwcs.load(path)
    for u, v in zip(_outputs(restored), _outputs(loaded), strict=True):
        assert np.array_equal(u, v, equal_nan=True)
    forward = wcs(X, Y)
    for u, v in zip(forward, restored(X, Y), strict=True):
        assert np.array_equal(u, v)
