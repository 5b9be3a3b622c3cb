"""House rules read from the package source with ``ast`` (nothing of the package is run).

* No function or method is longer than :data:`LIMIT` lines, from its ``def`` to its last
  line; the compiled kernels (``fast/kernels.py``) may take :data:`KERNEL_LIMIT`, as one
  numba entry point cannot call an uncompiled helper.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2] / "wfc3gwcs"
LIMIT = 120
KERNEL_LIMIT = 180
LIMITS = {"fast/kernels.py": KERNEL_LIMIT}

def _function_lengths(path: Path):
    """Yield ``(name, line of its def, length in lines)`` of every function of ``path``,
    methods and nested functions included."""
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            yield node.name, node.lineno, node.end_lineno - node.lineno + 1


def _offenders() -> list[tuple[str, str, int, int, int]]:
    """``(file, name, line, length, limit)`` of every function over its file's limit."""
    found = []
    for path in sorted(ROOT.rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        limit = LIMITS.get(rel, LIMIT)
        for name, line, length in _function_lengths(path):
            if length > limit:
                found.append((rel, name, line, length, limit))
    return found


def test_the_source_is_found():
    assert (ROOT / "__init__.py").is_file()
    assert len(list(ROOT.rglob("*.py"))) > 50


def test_no_function_is_too_long():
    found = [f"wfc3gwcs/{rel}:{line} {name}: {length} lines (limit {limit})"
             for rel, name, line, length, limit in _offenders()]
    assert not found, "functions over the length limit:\n" + "\n".join(found)


def test_the_length_check_counts_from_def_to_last_line(tmp_path):
    source = tmp_path / "m.py"
    source.write_text("@decorator\ndef f(x):\n    y = x\n\n    return y\n\n\nz = 1\n")
    assert list(_function_lengths(source)) == [("f", 2, 4)]


@pytest.mark.parametrize("limit", [LIMIT, KERNEL_LIMIT])
def test_the_length_check_finds_a_long_function(tmp_path, limit):
    source = tmp_path / "m.py"
    source.write_text("def f():\n" + "    x = 1\n" * limit)
    assert [length for _, _, length in _function_lengths(source)] == [limit + 1]


# -- the rooms of the WCS, in import order: headers and pointing below wcs, writeback above.
#: Modules of ``wfc3gwcs/wcs/`` that only re-export a module moved to another room.
_REEXPORTS = {"checks", "fit", "pointing", "export", "lookup", "fits_reuse", "headerlet",
              "identity", "update", "restore"}
#: room -> the rooms it must not import (at any level: module, function or type-checking).
_BELOW = {"headers": ("wcs", "pointing", "writeback"), "pointing": ("wcs", "headers", "writeback"),
          "wcs": ("writeback",)}


def _imported_rooms(path: Path) -> set[str]:
    """The top-level subpackages of ``wfc3gwcs`` that the module at ``path`` imports."""
    parts = path.relative_to(ROOT).with_suffix("").parts
    rooms = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.ImportFrom):
            if node.level == 0:
                names = (node.module or "").split(".")
                if names[0] == "wfc3gwcs" and len(names) > 1:
                    rooms.add(names[1])
            else:
                base = list(parts[:-1])[:len(parts) - node.level]
                target = base + (node.module.split(".") if node.module else [])
                if target:
                    rooms.add(target[0])
        elif isinstance(node, ast.Import):
            for alias in node.names:
                names = alias.name.split(".")
                if names[0] == "wfc3gwcs" and len(names) > 1:
                    rooms.add(names[1])
    return rooms


@pytest.mark.parametrize("room", sorted(_BELOW))
def test_the_wcs_rooms_import_only_downwards(room):
    found = []
    for path in sorted((ROOT / room).rglob("*.py")):
        if room == "wcs" and path.stem in _REEXPORTS:
            continue
        wrong = _imported_rooms(path) & set(_BELOW[room])
        if wrong:
            found.append(f"{path.relative_to(ROOT.parent)} imports {sorted(wrong)}")
    assert not found, "\n".join(found)


def test_the_reexport_modules_only_reexport():
    for name in sorted(_REEXPORTS):
        tree = ast.parse((ROOT / "wcs" / f"{name}.py").read_text())
        kinds = {type(node).__name__ for node in tree.body}
        assert kinds <= {"Expr", "ImportFrom", "Assign"}, (name, kinds)


TESTS = Path(__file__).resolve().parents[1]
#: Subpackages tested through all the others: their own checks sit with their users.
_TESTED_THROUGH_OTHERS = {"testing"}
#: Test folders that are not a subpackage: the project-wide checks (this file's).
_NOT_A_ROOM = {"project"}


def test_the_tests_mirror_the_subpackages():
    """tests/NAME/ for each subpackage wfc3gwcs/NAME/ (the root modules' tests in tests/),
    and no test folder for a room that does not exist."""
    rooms = {p.parent.name for p in ROOT.glob("*/__init__.py")} - _TESTED_THROUGH_OTHERS
    folders = {p.name for p in TESTS.iterdir()
               if p.is_dir() and any(p.glob("test_*.py"))}
    assert rooms - folders == set(), f"subpackages without tests/NAME/: {rooms - folders}"
    assert folders - rooms - _NOT_A_ROOM == set(), (
        f"test folders naming no subpackage: {folders - rooms - _NOT_A_ROOM}")


def test_test_modules_have_unique_names():
    """pytest imports each test file by its base name (no __init__.py in tests/: the
    folder of the root conftest is on sys.path, so the shared oracle imports)."""
    names = [p.name for p in TESTS.rglob("test_*.py")]
    assert len(names) == len(set(names)), sorted(n for n in names if names.count(n) > 1)
    assert not list(TESTS.rglob("__init__.py"))
