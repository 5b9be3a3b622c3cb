"""The fast path's room stays split by job (issue 24), read from the source with ``ast``:

* no import cycle among the modules of ``wfc3gwcs.fast``, counting the imports inside
  functions too (the compiled kernels sit below the dispatch, the warm-up and the
  interpreted twin, never the other way round);
* (the function lengths, everywhere in the package, are ``tests/project/test_house_rules.py``'s).
"""

from __future__ import annotations

import ast
from pathlib import Path

import wfc3gwcs

ROOT = Path(wfc3gwcs.__file__).parent
FAST = ROOT / "fast"


def _fast_imports(path: Path) -> set[str]:
    """The modules of ``wfc3gwcs.fast`` that ``path`` imports, anywhere in it."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level == 1:
                names = [node.module] if node.module else [a.name for a in node.names]
            elif node.level == 0 and (node.module or "").startswith("wfc3gwcs.fast"):
                rest = node.module.split(".")[2:]
                names = rest[:1] if rest else [a.name for a in node.names]
            else:
                continue
            out.update(n.split(".")[0] for n in names)
    modules = {p.stem for p in FAST.glob("*.py")}
    return (out & modules) - {path.stem, "__init__"}


def test_the_fast_modules_import_each_other_without_a_cycle():
    graph = {p.stem: _fast_imports(p) for p in FAST.glob("*.py") if p.stem != "__init__"}
    done: set[str] = set()

    def visit(module: str, path: tuple[str, ...]) -> None:
        if module in path:
            raise AssertionError(" -> ".join((*path[path.index(module):], module)))
        if module in done:
            return
        for other in sorted(graph[module]):
            visit(other, (*path, module))
        done.add(module)

    for module in sorted(graph):
        visit(module, ())
    # the compiled kernels import nothing that runs them
    assert graph["kernels"] <= {"deferred_jit", "grid", "modes"}, graph["kernels"]

