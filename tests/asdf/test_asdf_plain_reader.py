"""Files written by wfc3gwcs open with plain asdf where the wfc3gwcs extension is disabled.

Each check runs in a fresh Python subprocess, with the extension disabled in one of two
real ways:

* ``removed``: ``asdf.get_config().remove_extension(package="wfc3gwcs")`` and
  ``remove_resource_mapping(package="wfc3gwcs")`` (asdf's documented API);
* ``blocked``: ``sys.modules["wfc3gwcs"] = None`` before asdf loads its plugins, so the
  package cannot be imported at all (asdf warns that the entry points failed to load),
  like a reader who does not have wfc3gwcs.

The file is read with ``asdf.open``, ``asdf.info`` and the ``asdftool info`` command; the
custom nodes come back as tagged dicts (with asdf's conversion warnings), the standard
pieces (polynomials, affine maps, frames) as ordinary astropy/gwcs objects with the right
numbers.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

import wfc3gwcs
from wfc3gwcs.examples import example_model, example_solution_with_tables
from wfc3gwcs.models.polynomial import TERM_PARAMETERS
from wfc3gwcs.testing.cases import small_wcs

TAG = "asdf://wfc3gwcs.org/wfc3gwcs/tags/"

READER = r'''
import contextlib, io, json, sys, warnings

mode, path = sys.argv[1], sys.argv[2]
if mode == "blocked":
    sys.modules["wfc3gwcs"] = None  # the package cannot be imported at all

import asdf
import numpy as np
from asdf.tagged import Tagged

cfg = asdf.get_config()
out = {"tagged": [], "models": [], "poly": {}, "affine": {}, "frames": [], "tables": []}


def walk(node):
    from astropy.modeling import CompoundModel, Model
    if isinstance(node, Tagged):
        out["tagged"].append(node._tag)
        if node._tag.endswith("lithographic_table-1.1.0"):
            out["tables"].append(np.asarray(node["table_x"]).tolist())
    if type(node).__name__ in ("Frame2D", "CelestialFrame", "CompositeFrame"):
        out["frames"].append([type(node).__name__, node.name])
    if isinstance(node, Model):
        members = node.traverse_postorder() if isinstance(node, CompoundModel) else [node]
        for m in members:
            if isinstance(m, CompoundModel):
                continue
            out["models"].append(type(m).__name__)
            if type(m).__name__ == "Polynomial2D":
                out["poly"][m.name] = {p: float(getattr(m, p).value) for p in m.param_names}
            if type(m).__name__ == "AffineTransformation2D":
                out["affine"][m.name] = [m.matrix.value.tolist(), m.translation.value.tolist()]
        return
    if isinstance(node, dict):
        for v in node.values():
            walk(v)
    elif isinstance(node, list):
        for v in node:
            walk(v)
    elif hasattr(node, "__dict__") and type(node).__module__.startswith("gwcs"):
        for v in vars(node).values():
            walk(v)


with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    if mode == "removed":
        cfg.remove_extension(package="wfc3gwcs")
        cfg.remove_resource_mapping(package="wfc3gwcs")
    out["extensions"] = [e.extension_uri for e in cfg.extensions]
    with asdf.open(path, lazy_load=False) as af:
        tree = af.tree
        out["keys"] = sorted(tree.keys())
        walk(tree)
        if "solution" in tree:
            root = tree["solution"]
            out["solution"] = {k: root[k] for k in ("filter", "chip", "polynomial", "linear",
                                                   "provenance")}
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        asdf.info(path, max_rows=None, max_cols=200)
    out["info"] = buf.getvalue()
    from asdf._commands.main import main_from_args  # what the `asdftool` script runs
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        out["asdftool_rc"] = main_from_args(["info", path])
    out["asdftool_info"] = buf.getvalue()
out["wfc3gwcs_imported"] = sys.modules.get("wfc3gwcs") is not None
out["warnings"] = sorted({f"{w.category.__name__}: {w.message}" for w in caught})
print(json.dumps(out, default=str))
'''


def read_without_wfc3gwcs(path, mode, tmp_path) -> dict:
    script = tmp_path / "reader.py"
    script.write_text(READER)
    proc = subprocess.run([sys.executable, str(script), mode, str(path)], capture_output=True,
                          text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def check_disabled(out: dict, mode: str) -> None:
    assert not any("wfc3gwcs" in (e or "") for e in out["extensions"])
    assert any("transform" in (e or "") for e in out["extensions"])  # standard ones remain
    if mode == "blocked":
        assert out["wfc3gwcs_imported"] is False
        assert any("plugin from package wfc3gwcs" in w for w in out["warnings"])
    assert any(w.startswith("AsdfConversionWarning") and "is not recognized" in w
               for w in out["warnings"])
    assert out["asdftool_rc"] == 0


def check_standard_pieces(out: dict, solution) -> None:
    """Polynomials and affine maps come back as astropy models with the file's numbers."""
    for name, coeffs in (("poly_x", solution.a), ("poly_y", solution.b)):
        params = out["poly"][name]
        assert [params[p] for p in TERM_PARAMETERS] == list(coeffs)
        assert params["c0_0"] == 0.0
    expected = wfc3gwcs.distortion_model(solution.filter, solution.chip, solution=solution)
    for leaf in expected.traverse_postorder():
        if type(leaf).__name__ == "AffineTransformation2D":
            matrix, translation = out["affine"][leaf.name]
            assert matrix == leaf.matrix.value.tolist()
            assert translation == leaf.translation.value.tolist()
    assert {"Shift", "Scale", "Mapping", "Identity"} <= set(out["models"])
    assert TAG + "lithographic_table-1.1.0" in out["tagged"]
    assert TAG + "table_inverse-1.0.0" in out["tagged"]
    assert out["tables"][0] == solution.table_x.tolist()  # arrays intact in the raw node
    for text in (out["info"], out["asdftool_info"]):
        assert "(TaggedDict)" in text and "(CompoundModel)" in text
        assert "table_x (NDArrayType)" in text and "x_edges (list)" in text


MODES = ["removed", "blocked"]


@pytest.mark.parametrize("mode", MODES)
def test_solution_file_opens_without_wfc3gwcs(mode, tmp_path):
    solution = example_solution_with_tables("F606W", 2)
    path = wfc3gwcs.save(solution, tmp_path / "solution.asdf")
    out = read_without_wfc3gwcs(path, mode, tmp_path)
    check_disabled(out, mode)
    check_standard_pieces(out, solution)
    assert TAG + "solution-1.1.0" in out["tagged"]
    doc = out["solution"]
    assert (doc["filter"], doc["chip"]) == ("F606W", 2)
    assert doc["polynomial"] == {"a": list(solution.a), "b": list(solution.b)}
    assert doc["linear"]["dy"] == solution.linear.dy
    assert doc["provenance"]["bibcode"] == "2011PASP..123..622B"
    assert doc["provenance"]["table_origin"] == "fitted"
    assert "bibcode" in out["info"] and "2011PASP..123..622B" in out["asdftool_info"]
    # ... and with the package the same file still loads (the subprocess changed nothing)
    assert wfc3gwcs.load(path) == solution


@pytest.mark.parametrize("mode", MODES)
def test_model_file_opens_without_wfc3gwcs(mode, tmp_path):
    model = example_model("F814W", 1, tables=True)
    path = wfc3gwcs.save(model, tmp_path / "model.asdf")
    out = read_without_wfc3gwcs(path, mode, tmp_path)
    check_disabled(out, mode)
    solution = example_solution_with_tables("F814W", 1)
    check_standard_pieces(out, solution)
    assert out["keys"] == ["asdf_library", "history", "model"]
    x, y = np.meshgrid(np.linspace(0, 4095, 5), np.linspace(0, 2050, 3))
    assert np.array_equal(wfc3gwcs.load(path)(x, y), model(x, y))


@pytest.mark.parametrize("mode", MODES)
def test_wcs_file_opens_without_wfc3gwcs(mode, tmp_path):
    path = wfc3gwcs.save(small_wcs("F606W", 1), tmp_path / "wcs.asdf")
    out = read_without_wfc3gwcs(path, mode, tmp_path)
    check_disabled(out, mode)
    check_standard_pieces(out, example_solution_with_tables("F606W", 1))
    # the frames (standard gwcs tags) come back as gwcs frame objects
    assert ["Frame2D", "detector"] in out["frames"] and ["Frame2D", "meta"] in out["frames"]
    assert ["CelestialFrame", "world"] in out["frames"]
    assert {"Pix2Sky_Gnomonic", "RotateNative2Celestial"} <= set(out["models"])
