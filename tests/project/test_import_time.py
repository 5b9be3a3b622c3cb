"""``import wfc3gwcs`` is light: public names are imported on first use (no timed checks)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

import wfc3gwcs

HEAVY = ("astropy.coordinates", "astropy.modeling", "gwcs", "asdf", "numba", "dask",
         "matplotlib", "scipy")


def _run(code: str) -> dict:
    """Run ``code`` in a fresh interpreter; it prints a JSON object as its last line."""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_import_pulls_no_heavy_dependency():
    out = _run(
        "import json, sys\n"
        "import wfc3gwcs\n"
        f"print(json.dumps(sorted(m for m in {HEAVY!r} if m in sys.modules)))")
    assert out == []


def test_align_does_not_import_gwcs():
    # ``astrometry.align`` needs gwcs only when called (it used to cost ~0.35 s at import)
    out = _run(
        "import json, sys\n"
        "import wfc3gwcs.astrometry.align\n"
        "print(json.dumps({m: m in sys.modules for m in ('gwcs', 'matplotlib')}))")
    # (not dask: with astropy 6.1 astropy.table imports it itself when it is installed)
    assert out == {"gwcs": False, "matplotlib": False}


def test_every_public_name_resolves_in_a_fresh_process():
    # each name alone (``from wfc3gwcs import X``), as users write it, and as an attribute
    code = (
        "import json, importlib\n"
        "import wfc3gwcs\n"
        "out = {}\n"
        "for name in wfc3gwcs.__all__:\n"
        "    value = getattr(wfc3gwcs, name)\n"
        "    out[name] = [getattr(value, '__module__', None) or type(value).__name__,\n"
        "                 name in dir(wfc3gwcs)]\n"
        "print(json.dumps(out))")
    out = _run(code)
    assert set(out) == set(wfc3gwcs.__all__)
    for name, (module, listed) in out.items():
        assert listed, name
        assert module != "module", f"{name} resolved to a module"
    for name in ("align", "build_wcs", "save", "__version__"):
        got = _run(f"import json\nfrom wfc3gwcs import {name}\n"
                   f"print(json.dumps(getattr({name}, '__module__', type({name}).__name__)))")
        assert got == ("str" if name == "__version__" else out[name][0]), name


def test_lazy_names_are_the_defining_modules_objects():
    from wfc3gwcs.astrometry import align, crossmatch
    from wfc3gwcs.distortion import distortion_model
    from wfc3gwcs.wcs import build_wcs

    assert wfc3gwcs.align is align and callable(wfc3gwcs.align)
    assert wfc3gwcs.crossmatch is crossmatch
    assert wfc3gwcs.distortion_model is distortion_model
    assert wfc3gwcs.build_wcs is build_wcs
    assert isinstance(wfc3gwcs.__version__, str) and wfc3gwcs.__version__
    # subpackages stay reachable as attributes, as with eager imports
    assert wfc3gwcs.wcs.build_wcs is build_wcs
    with pytest.raises(AttributeError, match="no_such_name"):
        wfc3gwcs.no_such_name  # noqa: B018
