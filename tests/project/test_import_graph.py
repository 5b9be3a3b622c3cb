"""The package's import graph, read from the source with ``ast`` (nothing is imported):

* no module imports a name from the package root ``wfc3gwcs`` (``from .. import
  __version__``, ``import wfc3gwcs``), at module level or inside a function: the root only
  re-exports (see ``_SOURCES`` in ``wfc3gwcs/__init__.py``), and ``_version.py`` /
  ``errors.py`` are leaves anyone may import;
* the imports run at module level (``if TYPE_CHECKING:`` blocks left out) form no cycle.

Importing a subpackage through the root's name (``from .. import plotting``) is not an
import from the root and is allowed.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import wfc3gwcs

ROOT = Path(wfc3gwcs.__file__).parent
PACKAGE = "wfc3gwcs"


def _modules() -> dict[str, tuple[Path, bool]]:
    """``{dotted name: (path, is a package)}`` of every module of the package."""
    out = {}
    for path in sorted(ROOT.rglob("*.py")):
        parts = [PACKAGE, *path.relative_to(ROOT).with_suffix("").parts]
        is_package = parts[-1] == "__init__"
        out[".".join(parts[:-1] if is_package else parts)] = (path, is_package)
    return out


MODULES = _modules()


def _base(module: str, is_package: bool, node: ast.ImportFrom) -> str | None:
    """The module a ``from ... import`` names, absolute."""
    if node.level == 0:
        return node.module
    parts = module.split(".") if is_package else module.split(".")[:-1]
    parts = parts[:len(parts) - (node.level - 1)]
    return ".".join(parts + ([node.module] if node.module else []))


def _imports(module: str):
    """Yield ``(target module, names taken from the root or None, line, at module level)``
    for each import of ``module`` of a module of the package."""
    path, is_package = MODULES[module]
    tree = ast.parse(path.read_text(), filename=str(path))

    def visit(nodes, top: bool):
        for node in nodes:
            if isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name.split(".")[0] == PACKAGE:
                        from_root = ["*"] if alias.name == PACKAGE else None
                        yield alias.name, from_root, node.lineno, top
            elif isinstance(node, ast.ImportFrom):
                base = _base(module, is_package, node)
                if base is None or base.split(".")[0] != PACKAGE:
                    continue
                for alias in node.names:
                    sub = f"{base}.{alias.name}"
                    if sub in MODULES:  # a submodule: an import of that module
                        yield sub, None, node.lineno, top
                    else:
                        yield base, [alias.name] if base == PACKAGE else None, node.lineno, top
            elif (top and isinstance(node, ast.If) and isinstance(node.test, ast.Name)
                  and node.test.id == "TYPE_CHECKING"):
                yield from visit(node.body, False)  # never run: not module level
                yield from visit(node.orelse, True)
            else:
                # the body of an if/try/with at module level runs on import; a def's not
                runs = top and not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef,
                                                     ast.Lambda, ast.ClassDef))
                if top and isinstance(node, ast.ClassDef):
                    runs = True  # a class body runs on import; its methods' bodies do not
                for child in ast.iter_child_nodes(node):
                    yield from visit([child], runs and not isinstance(
                        child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)))

    yield from visit(tree.body, True)


def test_the_package_is_found():
    assert len(MODULES) > 50
    for name in ("wfc3gwcs.errors", "wfc3gwcs._version", "wfc3gwcs.asdf.files",
                 "wfc3gwcs.fast.pieces", "wfc3gwcs.models.lithographic"):
        assert name in MODULES


def test_nothing_imports_from_the_package_root():
    found = [f"{module} line {line}: {names}" for module in MODULES if module != PACKAGE
             for _, names, line, _ in _imports(module) if names]
    assert not found, "modules importing from the package root:\n" + "\n".join(found)


def _graph() -> dict[str, set[str]]:
    return {module: {target for target, _, _, top in _imports(module)
                     if top and target != module and target in MODULES}
            for module in MODULES}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_module_level_imports_have_no_cycle():
    cycles = _cycles(_graph())
    assert not cycles, f"import cycles (module-level imports): {cycles}"


def test_the_cycle_check_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


@pytest.mark.parametrize(("one", "other"), [
    ("wfc3gwcs.asdf.files", "wfc3gwcs.asdf.portable"),
    ("wfc3gwcs.fast.pieces", "wfc3gwcs.models.lithographic"),
])
def test_former_cycles_are_broken_at_every_level(one, other):
    """Not even a function-level import back: the shared helpers live in leaf modules
    (``asdf/_tree.py``, ``_masks.py``)."""
    graph = {m: {t for t, _, _, _ in _imports(m) if t in MODULES} for m in MODULES}
    assert not (other in graph[one] and one in graph[other])


@pytest.mark.parametrize("leaf", ["wfc3gwcs._version", "wfc3gwcs.errors", "wfc3gwcs._masks",
                                  "wfc3gwcs.asdf._tree"])
def test_leaf_modules_import_nothing_of_the_package_at_import(leaf):
    assert not [t for t, _, _, top in _imports(leaf) if top]


def test_no_cycle_even_counting_imports_inside_functions():
    """A function-level import back is a cycle of design even if it runs: the models call
    the kernels' pieces (``fast/pieces.py``), which need nothing that recognises models
    (``fast/slots.py`` holds the kernels' vector layout apart from ``fast/layout.py``)."""
    graph = {m: {t for t, _, _, _ in _imports(m) if t in MODULES and t != m}
             for m in MODULES}
    cycles = _cycles(graph)
    assert not cycles, f"import cycles (any import, functions included): {cycles}"
