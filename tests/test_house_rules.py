"""House rules read from the package source with ``ast`` (nothing of the package is run).

* No function or method is longer than :data:`LIMIT` lines, from its ``def`` to its last
  line; the compiled kernels (``fast/kernels.py``) may take :data:`KERNEL_LIMIT`, as one
  numba entry point cannot call an uncompiled helper.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent / "wfc3gwcs"
LIMIT = 120
KERNEL_LIMIT = 180
LIMITS = {"fast/kernels.py": KERNEL_LIMIT}

# owned by the parallel fast/asdf work; removed when they land
_PENDING = {
    "fast/kernels.py:_inverse",
}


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
             for rel, name, line, length, limit in _offenders()
             if f"{rel}:{name}" not in _PENDING]
    assert not found, "functions over the length limit:\n" + "\n".join(found)


def test_pending_entries_are_only_in_the_parallel_rooms():
    assert all(key.startswith(("fast/", "asdf/")) for key in _PENDING)


def test_the_length_check_counts_from_def_to_last_line(tmp_path):
    source = tmp_path / "m.py"
    source.write_text("@decorator\ndef f(x):\n    y = x\n\n    return y\n\n\nz = 1\n")
    assert list(_function_lengths(source)) == [("f", 2, 4)]


@pytest.mark.parametrize("limit", [LIMIT, KERNEL_LIMIT])
def test_the_length_check_finds_a_long_function(tmp_path, limit):
    source = tmp_path / "m.py"
    source.write_text("def f():\n" + "    x = 1\n" * limit)
    assert [length for _, _, length in _function_lengths(source)] == [limit + 1]
