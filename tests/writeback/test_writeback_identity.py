"""The pure builders of the write-back's identity keywords (wfc3gwcs.writeback.identity)."""

from __future__ import annotations

import numpy as np
import pytest
from astropy.io import fits

from wfc3gwcs.examples import example_solution_with_tables
from wfc3gwcs.solution import bundled_solution
from wfc3gwcs.writeback.headerlet import distortion_name
from wfc3gwcs.writeback.identity import hst_terms, identity_keywords, solution_tag


def test_solution_tag_names_the_solution_by_content():
    assert solution_tag("F606W", {1: None, 2: None}) == "bellini2011_F606W"
    released = {c: bundled_solution("F606W", c) for c in (1, 2)}
    assert solution_tag("F606W", released) == "bellini2011_F606W"
    paper = {c: bundled_solution("F606W", c, source="paper") for c in (1, 2)}
    assert solution_tag("F606W", paper) == "b2011paper_F606W"
    edited = {1: example_solution_with_tables("F606W", 1, seed=1), 2: None}
    tag = solution_tag("F606W", edited)
    assert tag.startswith("wg") and tag.endswith("_F606W") and len(tag) <= 18
    other = {1: example_solution_with_tables("F606W", 1, seed=2), 2: None}
    assert solution_tag("F606W", other) != tag
    assert solution_tag("F606W", {1: edited[1].replace(), 2: None}) == tag
    assert len(solution_tag("F850LP", {1: None, 2: None})) <= 18


def test_identity_keywords_without_tables_say_none():
    kw = identity_keywords("bellini2011_F606W", "ibc301qrq", tables=False, d2im=False)
    assert kw["NPOLFILE"][0] == "N/A" and kw["D2IMFILE"][0] == "N/A"
    # as stwcs names a model without tables (its create_headerlet gives the same)
    assert kw["DISTNAME"][0] == "ibc301qrq_bellini2011_F606W-NOMODEL-NOMODEL"
    kw = identity_keywords("t", "root", tables=True, d2im=False)
    assert kw["DISTNAME"][0] == "root_t-t-NOMODEL"


def test_distortion_name_follows_stwcs():
    stwcs_utils = pytest.importorskip("stwcs.updatewcs.utils")
    for npol in ("NOMODEL", "NONE", "x"):
        for d2im in ("NOMODEL", "NONE", "y"):
            assert distortion_name("s", npol, d2im) == stwcs_utils.build_distname(
                "s", npol, d2im)


def test_hst_terms_keep_the_rotation_between_cd_and_the_idc_terms():
    h = fits.Header()
    oc = np.array([[0.0398, 0.0002], [0.0023, 0.0398]])
    h["OCX11"], h["OCX10"], h["OCY11"], h["OCY10"] = oc.ravel()
    t = np.radians(30.0)
    rot = np.array([[np.cos(t), np.sin(t)], [np.sin(t), -np.cos(t)]])  # with parity
    old_cd = rot @ oc / 3600
    new_cd = old_cd @ np.array([[1.0001, 2e-5], [-1e-5, 0.9999]])
    terms = hst_terms(h, old_cd, new_cd)
    new_oc = np.array([[terms[k][0] for k in ("OCX11", "OCX10")],
                       [terms[k][0] for k in ("OCY11", "OCY10")]])
    np.testing.assert_allclose(3600 * new_cd, rot @ new_oc, rtol=1e-12, atol=1e-15)
    assert terms["IDCSCALE"][0] == pytest.approx(0.039773)
    assert set(hst_terms(fits.Header(), old_cd, new_cd)) == {"IDCSCALE"}
