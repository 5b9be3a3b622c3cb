"""Portable ASDF files (``save(..., portable=True)``): evaluated where wfc3gwcs does not exist.

The reader is a real subprocess of this venv's Python started with ``-I -S`` (no user
site, no ``site`` import, so no ``.pth`` file runs) whose only site directory is a copy of
site-packages made of symbolic links to every entry *except* wfc3gwcs's editable finder,
its ``.pth`` and its ``dist-info``: wfc3gwcs cannot be imported there and asdf does not
even see its entry points. The subprocess checks that, opens the files with plain asdf,
evaluates them with astropy and gwcs (``gwcs.WCS.numerical_inverse`` replaced by a function
that raises), re-saves them with plain asdf and reads the copy again.

Expectations come from the package's own public API on the same points: forward values
to 1e-9 px everywhere, points exactly on the lithographic lines included; inverses to 1e-3
px beyond 1 px of a line.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import gwcs
import numpy as np
import pytest
from astropy.coordinates import SkyCoord

import wfc3gwcs
from wfc3gwcs.asdf.portable import (
    LINE_CLEARANCE,
    MAX_INVERSE_ERROR,
    PORTABLE_KEY,
    make_portable,
)
from wfc3gwcs.fast.fused import FusedChain
from wfc3gwcs.models import LithographicTable, PolynomialInverse, TableInverse
from wfc3gwcs.models.lithographic import X_LINES, Y_LINE
from wfc3gwcs.solution import bundled_solution
from wfc3gwcs.wcs.fastwcs import FastWCS
from wfc3gwcs.wcs.fits import bundled_exposure_path, wcs_from_exposure
from wfc3gwcs.writeback.export import meta_scale

CUSTOM_TAG = b"wfc3gwcs.org"
CHIPS = [(f, c) for f in wfc3gwcs.FILTERS for c in (1, 2)]
FORWARD_TOL = 1e-9  # px

READER = r'''
import json, sys, site
site_dir, job_path = sys.argv[1], sys.argv[2]
site.addsitedir(site_dir)
report = {}
try:
    import wfc3gwcs  # noqa: F401
    report["wfc3gwcs_importable"] = True
except ImportError:
    report["wfc3gwcs_importable"] = False
import importlib.metadata as md
try:
    md.distribution("wfc3gwcs")
    report["wfc3gwcs_installed"] = True
except md.PackageNotFoundError:
    report["wfc3gwcs_installed"] = False
import warnings
import asdf, gwcs
import numpy as np
from asdf.tagged import Tagged
from astropy.modeling import Model

report["extensions"] = [e.extension_uri or "" for e in asdf.get_config().extensions]


def refuse(*args, **kwargs):
    raise RuntimeError("numerical_inverse was called")


gwcs.WCS.numerical_inverse = refuse


def tagged(node, found):
    if isinstance(node, Tagged):
        found.append(node._tag)
    if isinstance(node, dict):
        for v in node.values():
            tagged(v, found)
    elif isinstance(node, list):
        for v in node:
            tagged(v, found)
    return found


def evaluate(obj, pts):
    if isinstance(obj, gwcs.WCS):
        ra, dec = obj(pts["x"], pts["y"])
        X, Y = obj.get_transform("detector", "meta")(pts["x"], pts["y"])
        ix, iy = obj.world_to_pixel_values(pts["ra"], pts["dec"])
        return {"ra": ra, "dec": dec, "X": X, "Y": Y, "ix": ix, "iy": iy}
    X, Y = obj(pts["x"], pts["y"])
    ix, iy = obj.inverse(pts["X"], pts["Y"])
    return {"X": X, "Y": Y, "ix": ix, "iy": iy}


def pick(tree, item):
    obj = tree[item["key"]]
    return obj[item["label"]] if item["label"] else obj


job = json.loads(open(job_path).read())
report["items"] = []
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    for item in job:
        pts = dict(np.load(item["points"]))
        with asdf.open(item["path"], lazy_load=False, memmap=False) as af:
            tree = {k: v for k, v in af.tree.items() if k not in ("asdf_library", "history")}
            obj = pick(tree, item)
            first = evaluate(obj, pts)
            entry = {"type": type(obj).__name__, "tagged": tagged(dict(af.tree), []),
                     "is_model": isinstance(obj, Model), "meta": tree["wfc3gwcs_portable"]}
            asdf.AsdfFile(tree).write_to(item["resaved"])
        with asdf.open(item["resaved"], lazy_load=False, memmap=False) as af:
            second = evaluate(pick(af.tree, item), pts)
        np.savez(item["out"], **first, **{"re_" + k: v for k, v in second.items()})
        report["items"].append(entry)
report["warnings"] = sorted({f"{w.category.__name__}: {w.message}" for w in caught})
report["wfc3gwcs_loaded"] = any(m.split(".")[0] == "wfc3gwcs" for m in sys.modules)
print(json.dumps(report, default=str))
'''


@pytest.fixture(scope="module")
def plain_site(tmp_path_factory) -> Path:
    """A site directory of this venv's packages without wfc3gwcs (symbolic links)."""
    import asdf

    source = Path(asdf.__file__).resolve().parent.parent
    assert source.name == "site-packages"
    site_dir = tmp_path_factory.mktemp("plain_site")
    for entry in source.iterdir():
        name = entry.name.lower()
        if name.startswith(("wfc3gwcs", "__editable__")) or "wfc3gwcs" in name:
            continue
        (site_dir / entry.name).symlink_to(entry)
    return site_dir


def run_plain(site_dir: Path, jobs: list[dict], tmp: Path) -> dict:
    script = tmp / "reader.py"
    script.write_text(READER)
    job_path = tmp / "job.json"
    job_path.write_text(json.dumps(jobs))
    proc = subprocess.run([sys.executable, "-I", "-S", str(script), str(site_dir),
                           str(job_path)], capture_output=True, text=True, timeout=600,
                          cwd=tmp)
    assert proc.returncode == 0, proc.stderr[-4000:]
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    # the reader really had no wfc3gwcs: not importable, not installed, no extension
    assert report["wfc3gwcs_importable"] is False
    assert report["wfc3gwcs_installed"] is False
    assert report["wfc3gwcs_loaded"] is False
    assert not any("wfc3gwcs" in e for e in report["extensions"])
    assert any("transform" in e for e in report["extensions"])
    assert not any("Asdf" in w for w in report["warnings"]), report["warnings"]
    return report


def pixel_points(chip: int, step: float = 41.0) -> tuple[np.ndarray, np.ndarray]:
    """Astropy pixels over the chip: a grid, the pixel edges of the chip, every pixel
    centre exactly on an x line, the y line itself, and points just beside each line."""
    x_lines = np.array(X_LINES) - 0.5  # paper -> astropy: pixel centres 23, 698, ...
    y_line = Y_LINE[chip] - 0.5
    beside = np.array([-1.5, -1e-9, 1e-9, 0.25, 1.5])
    xs = np.concatenate([np.arange(0.0, 4096.0, step), [-0.5, 4095.5], x_lines,
                         (x_lines[:, None] + beside).ravel()])
    ys = np.concatenate([np.arange(0.0, 2051.0, step * 2), [-0.5, 2050.5], [y_line],
                         y_line + beside])
    x, y = np.meshgrid(np.unique(xs), np.unique(ys[(ys >= -0.5) & (ys <= 2050.5)]))
    x, y = x.ravel(), y.ravel()
    keep = (x >= -0.5) & (x <= 4095.5)
    return x[keep], y[keep]


def clear_of_lines(x, y, chip: int) -> np.ndarray:
    """Points farther than LINE_CLEARANCE px (astropy pixels) from every lithographic line."""
    dx = np.min(np.abs(x[:, None] - (np.array(X_LINES) - 0.5)), axis=1)
    return (dx > LINE_CLEARANCE) & (np.abs(y - (Y_LINE[chip] - 0.5)) > LINE_CLEARANCE)


@pytest.fixture(scope="module")
def plain_results(plain_site, tmp_path_factory):
    """Write every portable file, read them all in one plain subprocess."""
    tmp = tmp_path_factory.mktemp("portable")
    jobs, expected = [], {}
    for filter, chip in CHIPS:
        model = wfc3gwcs.distortion_model(filter, chip)
        x, y = pixel_points(chip)
        X, Y = model(x, y)
        stem = f"{filter}_{chip}"
        np.savez(tmp / f"{stem}_pts.npz", x=x, y=y, X=X, Y=Y)
        path = wfc3gwcs.save(model, tmp / f"{stem}.asdf", portable=True)
        jobs.append({"path": str(path), "key": "model", "label": None,
                     "points": str(tmp / f"{stem}_pts.npz"), "out": str(tmp / f"{stem}_out.npz"),
                     "resaved": str(tmp / f"{stem}_resaved.asdf")})
        expected[(filter, chip)] = (model, x, y, X, Y, path)
    exposure = wcs_from_exposure(bundled_exposure_path())
    wcs_path = wfc3gwcs.save(exposure.wcs, tmp / "exposure.asdf", portable=True)
    for label, w in exposure.wcs.items():
        chip = w.wfc3gwcs_meta["chip"]
        x, y = pixel_points(chip, step=97.0)
        ra, dec = w(x, y)
        np.savez(tmp / f"{label}_pts.npz", x=x, y=y, ra=ra, dec=dec)
        jobs.append({"path": str(wcs_path), "key": "wcs", "label": label,
                     "points": str(tmp / f"{label}_pts.npz"), "out": str(tmp / f"{label}_out.npz"),
                     "resaved": str(tmp / f"{label}_resaved.asdf")})
        expected[label] = (w, x, y, ra, dec, wcs_path)
    report = run_plain(plain_site, jobs, tmp)
    outputs = {}
    for job, entry, key in zip(jobs, report["items"], expected, strict=True):
        outputs[key] = (dict(np.load(job["out"])), entry)
    return expected, outputs, exposure


def test_portable_files_hold_standard_tags_only(plain_results):
    expected, outputs, _ = plain_results
    for key, (_, _, _, _, _, path) in expected.items():
        assert CUSTOM_TAG not in Path(path).read_bytes(), key
        _out, entry = outputs[key]
        assert entry["tagged"] == [], (key, entry["tagged"])  # every node became an object


@pytest.mark.parametrize("filter_chip", CHIPS, ids=lambda fc: f"{fc[0]}-chip{fc[1]}")
def test_portable_model_in_plain_python(plain_results, filter_chip):
    expected, outputs, _ = plain_results
    model, x, y, X, Y, _ = expected[filter_chip]
    out, entry = outputs[filter_chip]
    assert entry["is_model"] and entry["type"] == "CompoundModel"
    # forward: everywhere, exactly on the lines included, to the float64 floor
    err = np.hypot(out["X"] - X, out["Y"] - Y)
    assert np.all(np.isfinite(err)) and err.max() <= FORWARD_TOL, err.max()
    on_line = ~clear_of_lines(x, y, filter_chip[1])
    assert on_line.sum() > 100  # the line points really are there
    # inverse: beyond 1 px of a line
    clear = clear_of_lines(x, y, filter_chip[1])
    inv = np.hypot(out["ix"] - x, out["iy"] - y)[clear]
    assert np.all(np.isfinite(inv)) and inv.max() <= MAX_INVERSE_ERROR, inv.max()
    # the recorded error is a real measurement of the same quantity
    chains = entry["meta"]["chains"]
    assert len(chains) == 1 and chains[0]["chain"] == model.name
    assert (chains[0]["filter"], chains[0]["chip"]) == filter_chip
    assert chains[0]["table_origin"] == bundled_solution(*filter_chip).table_origin
    recorded = chains[0]["inverse_max_error_px"]
    assert 0 < recorded <= MAX_INVERSE_ERROR
    assert entry["meta"]["bibcode"] == "2011PASP..123..622B"
    # re-saved with plain asdf and re-read: the same numbers
    for k in ("X", "Y", "ix", "iy"):
        np.testing.assert_array_equal(out["re_" + k], out[k])


@pytest.mark.parametrize("label", ["SCI,1", "SCI,2"])
def test_portable_wcs_from_real_header_in_plain_python(plain_results, label):
    expected, outputs, exposure = plain_results
    w, x, y, ra, dec, _ = expected[label]
    out, entry = outputs[label]
    assert entry["type"] == "WCS"
    chip = w.wfc3gwcs_meta["chip"]
    # detector -> meta, pixels
    X, Y = w.get_transform("detector", "meta")(x, y)
    err = np.hypot(out["X"] - X, out["Y"] - Y)
    assert err.max() <= FORWARD_TOL, err.max()
    # the sky: against gwcs's evaluation of the package's own steps to 1e-9 px; the
    # package's fused kernel evaluates the sky rotation in another order (a few ulp)
    per_px = meta_scale(w)
    sky = SkyCoord(out["ra"], out["dec"], unit="deg")
    ra_g, dec_g = gwcs.WCS(list(w.pipeline))(x, y)
    sep_gwcs = sky.separation(SkyCoord(ra_g, dec_g, unit="deg")).arcsec / per_px
    assert sep_gwcs.max() <= FORWARD_TOL, sep_gwcs.max()
    sep_fast = sky.separation(SkyCoord(ra, dec, unit="deg")).arcsec / per_px
    assert sep_fast.max() <= 1e-8, sep_fast.max()
    # world_to_pixel, with numerical_inverse disabled in the reader. A point exactly on
    # the chip's outer pixel edge may come back a rounding error outside gwcs's bounding
    # box, hence NaN (as with gwcs on the exact models): NaN or right, never wrong.
    clear = clear_of_lines(x, y, chip)
    edge = (x == -0.5) | (x == 4095.5) | (y == -0.5) | (y == 2050.5)
    inv = np.hypot(out["ix"] - x, out["iy"] - y)
    inner = inv[clear & ~edge]
    assert np.all(np.isfinite(inner)) and inner.max() <= MAX_INVERSE_ERROR, inner.max()
    at_edge = inv[clear & edge]
    assert at_edge.size > 50 and np.all(np.isnan(at_edge) | (at_edge <= MAX_INVERSE_ERROR))
    meta = entry["meta"]
    assert meta["wcs"][label]["pointing_fit"]["rms_px"] == pytest.approx(
        exposure.fit.as_dict()["rms_px"])
    assert len(meta["chains"]) == 2
    for k in ("ra", "dec", "X", "Y", "ix", "iy"):
        np.testing.assert_array_equal(out["re_" + k], out[k])


@pytest.mark.parametrize("filter_chip", CHIPS[::7], ids=lambda fc: f"{fc[0]}-chip{fc[1]}")
def test_load_restores_the_exact_model(plain_results, filter_chip):
    expected, _, _ = plain_results
    model, x, y, X, Y, path = expected[filter_chip]
    back = wfc3gwcs.load(path)
    assert isinstance(back, FusedChain) and back.kind == "distortion"
    assert isinstance(back.table, LithographicTable) and back.table.bounds_error
    solution = bundled_solution(*filter_chip)
    np.testing.assert_array_equal(back.table.table_x, solution.table_x)
    np.testing.assert_array_equal(back.table.table_y, solution.table_y)
    bX, bY = back(x, y)
    np.testing.assert_array_equal(bX, X)  # bit-identical, lines included
    np.testing.assert_array_equal(bY, Y)
    inverse = back.inverse
    assert isinstance(inverse, FusedChain) and inverse.kind == "distortion_inverse"
    assert isinstance(inverse.layout.table_inverse, TableInverse)
    assert isinstance(inverse.layout.polynomial_inverse, PolynomialInverse)
    assert inverse.layout.polynomial_inverse.bounds_error  # strict, as the table
    for a, b in zip(inverse(X, Y), model.inverse(X, Y), strict=True):
        np.testing.assert_array_equal(a, b)  # the exact inverse, not the approximation
    with pytest.raises(ValueError, match="outside the chip"):
        back(5000.0, 10.0)  # bounds_error restored too


def test_load_restores_the_fast_wcs(plain_results):
    expected, _, exposure = plain_results
    back = wfc3gwcs.load(expected["SCI,1"][5])
    assert set(back) == set(exposure.wcs)
    for label, w in exposure.wcs.items():
        restored = back[label]
        assert isinstance(restored, FastWCS)
        _, x, y, ra, dec, _ = expected[label]
        r = restored(x, y)
        np.testing.assert_array_equal(r[0], ra)
        np.testing.assert_array_equal(r[1], dec)
        for a, b in zip(restored.invert(ra, dec), w.invert(ra, dec), strict=True):
            np.testing.assert_array_equal(a, b)
        step = restored.get_transform("detector", "meta")
        inv_models = [m for m in step.inverse.traverse_postorder()
                      if isinstance(m, (TableInverse, PolynomialInverse))]
        assert len(inv_models) == 2
        assert [m.bounds_error for m in inv_models] == [False, False]  # as build_wcs made
        tables = [m for m in step.traverse_postorder() if isinstance(m, LithographicTable)]
        assert len(tables) == 1 and tables[0].bounds_error is False  # as build_wcs made it


def test_portable_forward_is_half_open_on_the_lines(rng):
    """Strong random tables (jumps of ~0.5 px at every line): each line point is counted
    in exactly one zone, the released rule's, edge strips constant in x."""
    solution = bundled_solution("F606W", 1).replace(
        table_x=rng.uniform(-0.3, 0.3, (18, 38)), table_y=rng.uniform(-0.3, 0.3, (18, 38)),
        table_origin="fitted")
    exact = wfc3gwcs.distortion_model("F606W", 1, solution=solution)
    portable, chains = make_portable(exact)
    assert not any(type(m).__module__.startswith("wfc3gwcs")
                   for m in portable.traverse_postorder())
    x, y = pixel_points(1, step=83.0)
    for a, b in zip(portable(x, y), exact(x, y), strict=True):
        assert np.max(np.abs(a - b)) <= FORWARD_TOL
    assert chains[0]["solution_origin"] == "not a bundled solution"
    assert chains[0]["inverse_max_error_px"] <= MAX_INVERSE_ERROR
    X, Y = exact(x, y)
    clear = clear_of_lines(x, y, 1)
    ix, iy = portable.inverse(X, Y)
    assert np.max(np.hypot(ix - x, iy - y)[clear]) <= MAX_INVERSE_ERROR
    # off the chip: NaN (the exact chain raises there; a plain reader gets no number)
    assert np.all(np.isnan(portable(np.array([-0.6, 4095.6, 10.0]),
                                    np.array([10.0, 10.0, 2050.6]))))


def test_portable_solution_keeps_its_numbers_and_provenance(tmp_path):
    solution = bundled_solution("F438W", 2)
    path = wfc3gwcs.save(solution, tmp_path / "s.asdf", portable=True)
    assert CUSTOM_TAG not in path.read_bytes()
    import asdf

    with asdf.open(path) as af:
        meta = af.tree[PORTABLE_KEY]
        assert "model" in af.tree and "solution" not in af.tree
    doc = meta["solution"]
    assert (doc["filter"], doc["chip"]) == ("F438W", 2)
    assert doc["polynomial"]["a"] == list(solution.a)
    assert doc["provenance"]["bibcode"] == "2011PASP..123..622B"
    assert doc["provenance"]["table_origin"] == solution.table_origin
    back = wfc3gwcs.load(path)
    assert isinstance(back, wfc3gwcs.Solution) and back == solution
    assert back.provenance == solution.provenance
    x, y = pixel_points(2, step=301.0)
    for a, b in zip(wfc3gwcs.solution_model(back)(x, y), wfc3gwcs.solution_model(solution)(x, y),
                    strict=True):
        np.testing.assert_array_equal(a, b)


def test_a_mapping_of_models_saves_in_both_forms(tmp_path):
    models = {"one": wfc3gwcs.distortion_model("F336W", 1),
              "two": wfc3gwcs.distortion_model("F336W", 2)}
    x, y = pixel_points(1, step=401.0)
    for portable in (False, True):
        path = wfc3gwcs.save(models, tmp_path / f"m{portable}.asdf", portable=portable)
        assert (CUSTOM_TAG in path.read_bytes()) is not portable
        back = wfc3gwcs.load(path)
        assert set(back) == set(models)
        for key, model in models.items():
            assert isinstance(back[key], FusedChain)
            for a, b in zip(back[key](x, y), model(x, y), strict=True):
                np.testing.assert_array_equal(a, b)
    with pytest.raises(TypeError, match="cannot save a dict"):
        wfc3gwcs.save({"a": models["one"], "b": 1}, tmp_path / "bad.asdf", portable=True)


def test_default_form_is_unchanged(tmp_path):
    model = wfc3gwcs.distortion_model("F275W", 1)
    path = wfc3gwcs.save(model, tmp_path / "m.asdf")
    data = path.read_bytes()
    assert b"wfc3gwcs.org/wfc3gwcs/tags/lithographic_table-1.1.0" in data
    assert b"tabular" not in data and PORTABLE_KEY.encode() not in data
    back = wfc3gwcs.load(path)
    assert isinstance(back.inverse.layout.table_inverse, TableInverse)


def test_parts_that_are_not_whole_chains_are_refused(tmp_path):
    table = LithographicTable(chip=1)
    with pytest.raises(ValueError, match="portable=False"):
        wfc3gwcs.save(table, tmp_path / "t.asdf", portable=True)
    assert not (tmp_path / "t.asdf").exists()


def test_too_large_a_table_is_refused(tmp_path, rng):
    """A table moving points by several px defeats the fixed-point inverse near a line:
    the file is refused rather than written with an inverse worse than promised."""
    big = np.where(np.arange(38) % 2, 4.0, -4.0) * np.ones((18, 1))
    solution = bundled_solution("F606W", 1).replace(table_x=big, table_y=big.copy(),
                                                     table_origin="fitted")
    model = wfc3gwcs.distortion_model("F606W", 1, solution=solution)
    with pytest.raises(ValueError, match=r"portable inverse .* off by up to"):
        wfc3gwcs.save(model, tmp_path / "big.asdf", portable=True)
    assert not (tmp_path / "big.asdf").exists()


def run_cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "wfc3gwcs", *args], capture_output=True,
                          text=True, timeout=600, cwd=cwd)


def test_cli_export_portable(tmp_path):
    proc = run_cli("export", "--filter", "F606W", "--chip", "1", "--portable", "-o",
                   "p.asdf", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    path = tmp_path / "p.asdf"
    assert CUSTOM_TAG not in path.read_bytes()
    back = wfc3gwcs.load(path)
    assert back == bundled_solution("F606W", 1)
    x, y = pixel_points(1, step=211.0)
    for a, b in zip(wfc3gwcs.solution_model(back)(x, y),
                    wfc3gwcs.distortion_model("F606W", 1)(x, y), strict=True):
        np.testing.assert_array_equal(a, b)


def test_cli_attach_portable(tmp_path, plain_site):
    proc = run_cli("attach", bundled_exposure_path(), "--portable", "-o", "a.asdf",
                   cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    path = tmp_path / "a.asdf"
    assert CUSTOM_TAG not in path.read_bytes()
    back = wfc3gwcs.load(path)
    exposure = wcs_from_exposure(bundled_exposure_path())
    for label, w in exposure.wcs.items():
        assert isinstance(back[label], FastWCS)
        x, y = pixel_points(w.wfc3gwcs_meta["chip"], step=307.0)
        ra, dec = w(x, y)
        np.savez(tmp_path / f"{label}.npz", x=x, y=y, ra=ra, dec=dec)
        np.testing.assert_array_equal(back[label](x, y)[0], ra)
    jobs = [{"path": str(path), "key": "wcs", "label": label,
             "points": str(tmp_path / f"{label}.npz"), "out": str(tmp_path / f"{label}_o.npz"),
             "resaved": str(tmp_path / f"{label}_r.asdf")} for label in exposure.wcs]
    report = run_plain(plain_site, jobs, tmp_path)
    for job, label in zip(jobs, exposure.wcs, strict=True):
        out = np.load(job["out"])
        w = exposure.wcs[label]
        pts = np.load(tmp_path / f"{label}.npz")
        clear = clear_of_lines(pts["x"], pts["y"], w.wfc3gwcs_meta["chip"])
        edge = (pts["x"] == -0.5) | (pts["x"] == 4095.5) | (pts["y"] == -0.5) | (
            pts["y"] == 2050.5)  # (see test_portable_wcs_from_real_header_in_plain_python)
        err = np.hypot(out["ix"] - pts["x"], out["iy"] - pts["y"])[clear & ~edge]
        assert np.all(np.isfinite(err)) and err.max() <= MAX_INVERSE_ERROR
    assert report["items"][0]["tagged"] == []
