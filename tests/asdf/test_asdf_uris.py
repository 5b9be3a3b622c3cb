"""The URIs live in a leaf module: no import cycle between the extension and its converters."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import wfc3gwcs.asdf.extension as ext
import wfc3gwcs.asdf.uris as uris

ASDF = Path(ext.__file__).parent


def relative_imports(path: Path) -> set[str]:
    """Modules of wfc3gwcs.asdf that ``path`` imports (``from .x import``, at any depth)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level == 1 and node.module:
            found.add(node.module.split(".")[0])
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith(
                "wfc3gwcs.asdf."):
            found.add(node.module.split(".")[2])
    return found


def test_uris_module_imports_nothing_of_the_package():
    tree = ast.parse(Path(uris.__file__).read_text())
    imported = [n for n in ast.walk(tree) if isinstance(n, ast.Import | ast.ImportFrom)]
    assert all(isinstance(n, ast.ImportFrom) and n.module == "__future__" for n in imported)
    proc = subprocess.run(
        [sys.executable, "-c", "import importlib.util, sys; "
         f"spec = importlib.util.spec_from_file_location('u', {str(uris.__file__)!r}); "
         "m = importlib.util.module_from_spec(spec); spec.loader.exec_module(m); "
         "print(m.TAG_URI_PREFIX, 'wfc3gwcs' in sys.modules)"],
        capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == [uris.TAG_URI_PREFIX, "False"]


def test_converters_do_not_import_the_extension():
    converters = relative_imports(ASDF / "extension.py") - {"uris"}
    assert {"lithographic", "inverse", "solution", "fused"} <= converters
    for name in converters:
        assert "extension" not in relative_imports(ASDF / f"{name}.py"), name


def test_extension_reexports_the_same_uris():
    for name in uris.__all__:
        assert getattr(ext, name) == getattr(uris, name), name
    assert uris.TAG_URI_PREFIX == f"asdf://{uris.AUTHORITY}/wfc3gwcs/tags/"
