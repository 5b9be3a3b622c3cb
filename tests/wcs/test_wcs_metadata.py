"""``wcs.wfc3gwcs_meta`` travels with the file: save writes it, load restores it (issue 12, 4)."""

from __future__ import annotations

import subprocess
import sys
from importlib import resources

import asdf
import numpy as np
import pytest
from astropy.coordinates import SkyCoord
from astropy.table import Table

import wfc3gwcs
from wfc3gwcs.asdf.files import META_KEY, FileFormatError, wcs_metadata
from wfc3gwcs.astrometry import tangent_coordinates
from wfc3gwcs.wcs import Pointing, build_wcs

POINTING = Pointing(201.6905864, -47.4764162, 149.75)
HEADER = resources.files("wfc3gwcs") / "wcs/data/2chipC.fits.gz"


@pytest.mark.parametrize(("make", "origin"), [
    (lambda: None, "bundled released"),
    (lambda: wfc3gwcs.bundled_solution("F606W", 1, source="paper"), "bundled paper"),
    (lambda: wfc3gwcs.bundled_solution("F606W", 1).replace(table_origin="fitted"), "fitted"),
    (lambda: wfc3gwcs.bundled_solution("F606W", 1).replace(table_origin="imported"),
     "imported"),
    (lambda: wfc3gwcs.bundled_solution("F606W", 1, source="paper").replace(
        a=tuple(np.array(wfc3gwcs.bundled_solution("F606W", 1, source="paper").a) * 1.001),
        provenance={"note": "mine"}), "user"),
])
def test_solution_origin_is_recorded(make, origin):
    w = build_wcs("F606W", 1, POINTING, solution=make())
    record = w.wfc3gwcs_meta["solution"]
    assert record["origin"] == origin
    assert record["bibcode"] == "2011PASP..123..622B"
    assert record["filter"] == "F606W" and record["chip"] == 1
    if origin == "user":
        assert record["provenance"] == {"note": "mine"}


@pytest.mark.parametrize("portable", [False, True])
def test_save_load_restores_the_metadata_of_a_real_exposure(tmp_path, portable):
    exposure = wfc3gwcs.wcs_from_exposure(HEADER)
    one = exposure.wcs["SCI,2"]
    p1 = wfc3gwcs.save(one, tmp_path / "one.asdf", portable=portable)
    p2 = wfc3gwcs.save(exposure.wcs, tmp_path / "both.asdf", portable=portable)
    back = wfc3gwcs.load(p1)
    assert back.wfc3gwcs_meta == wcs_metadata(one)
    assert back.wfc3gwcs_meta["pointing_fit"]["rms_px"] == exposure.fit.rms_px
    assert back.wfc3gwcs_meta["solution"]["origin"] == "bundled released"
    assert back.wfc3gwcs_meta["header"]["ext"] == ["SCI", 2]
    both = wfc3gwcs.load(p2)
    for label, w in exposure.wcs.items():
        assert both[label].wfc3gwcs_meta == wcs_metadata(w)
        assert both[label].wfc3gwcs_meta["chip"] == w.wfc3gwcs_meta["chip"]
    # It is plain YAML next to the object, readable by asdf alone.
    with asdf.open(p2) as af:
        assert af.tree[META_KEY]["SCI,1"]["pointing"]["ra"] == pytest.approx(
            exposure.wcs["SCI,1"].wfc3gwcs_meta["pointing"]["ra"], abs=0)


def test_alignment_record_survives_save_and_load(tmp_path, rng):
    chips = [build_wcs("F606W", c, POINTING) for c in (1, 2)]
    xys, skies = [], []
    for w in chips:
        x, y = rng.uniform(5, 4090, 100), rng.uniform(5, 2045, 100)
        xi, eta = tangent_coordinates(w, x, y)
        ra, dec = w.get_transform("tangent", "world")(xi + 0.02, eta - 0.03)
        xys.append((x, y))
        skies.append(SkyCoord(ra, dec, unit="deg"))
    corrected, fit = wfc3gwcs.align(chips, xys, skies, fit="shift", reference_name="Gaia DR3")
    path = wfc3gwcs.save(dict(zip(("SCI,1", "SCI,2"), corrected, strict=True)),
                         tmp_path / "aligned.asdf")
    back = wfc3gwcs.load(path)
    for label in ("SCI,1", "SCI,2"):
        record = back[label].wfc3gwcs_meta["alignment"]
        assert record["fit"] == "shift" and record["reference"] == "Gaia DR3"
        assert record["n_used"] == fit.n_used == 200
        assert record["rms_mas"] == fit.rms_mas
        assert record["method"] == "align"
        assert record["date"].endswith("Z") and record["date"][:2] == "20"
        assert record["parameters"]["shift_xi_mas"] == pytest.approx(20.0, abs=1e-6)
    assert "alignment" not in chips[0].wfc3gwcs_meta  # the inputs are untouched


def test_align_exposures_records_the_composed_fit_and_the_catalog_name():
    rng = np.random.default_rng(4)
    ra0, dec0 = 201.69, -47.48
    n = 600
    ra = ra0 + rng.uniform(-2.5, 2.5, n) / 60 / np.cos(np.radians(dec0))
    dec = dec0 + rng.uniform(-2.5, 2.5, n) / 60
    gaia = Table({"ra": ra, "dec": dec}, meta={"name": "Gaia-like test catalog"})
    truth = Pointing(ra0, dec0, 149.75)
    guess = truth.replace(ra=ra0 + 0.3 / 3600 / np.cos(np.radians(dec0)), dec=dec0 - 0.2 / 3600)
    exposures, catalogs = [], []
    for _ in range(2):
        true_w = {f"SCI,{c}": build_wcs("F606W", c, truth) for c in (1, 2)}
        cat = {}
        for label, w in true_w.items():
            x, y = w.invert(ra, dec)
            on = np.isfinite(x)
            cat[label] = (x[on], y[on])
        exposures.append({f"SCI,{c}": build_wcs("F606W", c, guess) for c in (1, 2)})
        catalogs.append(cat)
    aligned, reports = wfc3gwcs.align_exposures(exposures, catalogs, reference=gaia,
                                                fit="shift", reference_epoch=2016.0)
    for a, r in zip(aligned, reports, strict=True):
        for w in a.values():
            record = w.wfc3gwcs_meta["alignment"]
            assert record["reference"] == "Gaia-like test catalog"
            assert record["method"] == "align_exposures" and record["passes"] == 2
            # The whole correction (both passes), not the last pass alone.
            assert record["shift_arcsec"] == r.fit.shift.tolist()
            assert np.hypot(*record["shift_arcsec"]) > 0.3
    assert all("alignment" not in w.wfc3gwcs_meta for w in exposures[0].values())


def test_malformed_metadata_is_refused(tmp_path):
    w = build_wcs("F606W", 1, POINTING)
    path = tmp_path / "bad.asdf"
    asdf.AsdfFile({"wcs": w, META_KEY: [1, 2]}).write_to(path)
    with pytest.raises(FileFormatError, match="wfc3gwcs_meta must be a mapping"):
        wfc3gwcs.load(path)
    path2 = tmp_path / "bad2.asdf"
    asdf.AsdfFile({"wcs": {"SCI,1": w}, META_KEY: {"SCI,3": {}}}).write_to(path2)
    with pytest.raises(FileFormatError, match="'SCI,3'"):
        wfc3gwcs.load(path2)


def test_cli_attach_file_loads_with_its_metadata(tmp_path):
    out = tmp_path / "x_wcs.asdf"
    proc = subprocess.run([sys.executable, "-m", "wfc3gwcs", "attach", str(HEADER), "-o",
                           str(out)], capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    loaded = wfc3gwcs.load(out)
    for label, w in loaded.items():
        meta = w.wfc3gwcs_meta
        assert ",".join(map(str, meta["header"]["ext"])) == label
        assert meta["solution"]["origin"] == "bundled released"
        assert meta["pointing_fit"]["rms_px"] < 0.5
