"""The layout of ``wfc3gwcs.asdf``, read from the source with ``ast`` (nothing imported):
the portable writer and reader apart, neither importing the other nor ``files.py`` (at any
level, function bodies included), and their shared definitions in a leaf."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import wfc3gwcs
import wfc3gwcs.asdf

ASDF = Path(wfc3gwcs.asdf.__file__).parent


def _asdf_imports(name: str) -> set[str]:
    """The modules of ``wfc3gwcs.asdf`` that ``asdf/<name>.py`` imports, at any level."""
    tree = ast.parse((ASDF / f"{name}.py").read_text())
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level == 1:
            if node.module:
                found.add(node.module.split(".")[0])
            else:
                found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith(
                "wfc3gwcs.asdf."):
            found.add(node.module.split(".")[2])
    return found


@pytest.mark.parametrize(("module", "not_imported"), [
    ("portable_write", "portable_read"),
    ("portable_read", "portable_write"),
    ("portable_write", "files"),
    ("portable_read", "files"),
    ("portable_write", "portable"),
    ("portable_read", "portable"),
])
def test_no_import_back(module, not_imported):
    assert not_imported not in _asdf_imports(module)


@pytest.mark.parametrize("leaf", ["portable_form", "_tree", "_checks", "uris"])
def test_shared_helpers_are_leaves_of_the_room(leaf):
    assert not _asdf_imports(leaf)


def test_files_uses_the_writer_and_reader_not_the_facade():
    assert {"portable_write", "portable_read"} <= _asdf_imports("files")
    assert "portable" not in _asdf_imports("files")


def test_the_facade_keeps_the_public_names():
    from wfc3gwcs.asdf import portable, portable_form, portable_read, portable_write

    for name in portable.__all__:
        owners = [m for m in (portable_form, portable_read, portable_write)
                  if name in getattr(m, "__all__", ())]
        assert len(owners) == 1, name
        assert getattr(portable, name) is getattr(owners[0], name)


def test_one_tree_walk_maps_every_kind_at_any_depth():
    from astropy.modeling.models import Shift

    from wfc3gwcs.asdf._tree import map_tree, nodes
    from wfc3gwcs.testing.cases import small_wcs

    solution = wfc3gwcs.bundled_solution("F606W", 1)
    wcs = small_wcs()
    tree = {"a": [Shift(1.0), {"b": (wcs, solution)}], "c": 3, "d": {"skip": [Shift(2.0)]}}
    seen = []
    out = map_tree(tree, solution=lambda s: ("S", s.chip), wcs=lambda w: "W",
                   model=lambda m: m.offset.value, other=lambda o: seen.append(o) or o,
                   mapping=lambda d: "D" if "skip" in d else None)
    assert out == {"a": [1.0, {"b": ("W", ("S", 1))}], "c": 3, "d": "D"}
    assert seen == [3]
    assert [type(n).__name__ for n in nodes({"x": [1, (2,)]})] == [
        "dict", "list", "int", "tuple", "int"]
