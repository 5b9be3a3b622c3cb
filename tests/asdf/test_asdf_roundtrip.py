"""Round trips through real ASDF files: every model class, every bundled solution, a WCS.

One helper, :func:`wfc3gwcs.testing.assertions.assert_roundtrip`, is used for every case:
it writes the object with ``wfc3gwcs.save`` to a file under ``tmp_path``, re-reads it with
``wfc3gwcs.load`` and checks the result evaluates bit-identically (float64) on a grid,
keeps its inverse and its bounding box.
"""

from __future__ import annotations

import numpy as np
import pytest

import wfc3gwcs
from wfc3gwcs.examples import example_model, example_solution_with_tables
from wfc3gwcs.fast.layout import forward_layout
from wfc3gwcs.models import LithographicTable, PolynomialInverse, TableInverse
from wfc3gwcs.testing.assertions import assert_bit_identical, assert_roundtrip
from wfc3gwcs.testing.cases import model_cases, solution_cases, wcs_cases

CASES = model_cases() + solution_cases() + wcs_cases()


@pytest.mark.parametrize("factory", [f for _, f in CASES], ids=[i for i, _ in CASES])
def test_roundtrip(factory, tmp_path):
    assert_roundtrip(factory(), tmp_path)


def test_cases_cover_every_bundled_solution_and_model_class():
    ids = {i for i, _ in CASES}
    for f in wfc3gwcs.FILTERS:
        for c in wfc3gwcs.CHIPS:
            assert f"solution-{f}-chip{c}" in ids and f"model-{f}-chip{c}" in ids
    assert len([i for i in ids if i.startswith("solution-F")]) == 20


def test_chain_inverse_shares_the_table_after_reading(tmp_path):
    """The step inverses' table and polynomial are written as YAML aliases and read back
    as the same objects as the forward's."""
    model = example_model("F606W", 2, tables=True)
    loaded = assert_roundtrip(model, tmp_path)
    tables = [m for m in loaded.traverse_postorder() if isinstance(m, LithographicTable)]
    layout = forward_layout(loaded)
    assert isinstance(layout.table_step.inverse, TableInverse)
    assert len(tables) == 1 and layout.table_step.inverse.table is tables[0]
    assert isinstance(layout.polynomial_step.inverse, PolynomialInverse)
    assert layout.polynomial_step.inverse.polynomial is layout.polynomial_step.right
    text = (tmp_path / "roundtrip.asdf").read_bytes().split(b"\n...\n")[0].decode()
    assert text.count("lithographic_table-1.1.0>") == 1
    assert "table: *id" in text and "polynomial: *id" in text


def test_roundtrip_of_a_loaded_object_is_stable(tmp_path):
    """Saving what was loaded gives a file that loads to the same values again."""
    first = assert_roundtrip(example_solution_with_tables("F438W", 2),
                             tmp_path)
    (tmp_path / "roundtrip.asdf").unlink()
    second = assert_roundtrip(first, tmp_path)
    assert second == first


def test_solution_document_records_provenance(tmp_path):
    import asdf

    path = wfc3gwcs.save(wfc3gwcs.bundled_solution("F606W", 1), tmp_path / "s.asdf")
    with asdf.open(path, _force_raw_types=True) as af:  # the tagged tree, as written
        prov = af.tree["solution"]
        assert prov._tag == "asdf://wfc3gwcs.org/wfc3gwcs/tags/solution-1.1.0"
        assert (prov["filter"], prov["chip"]) == ("F606W", 1)
        p = prov["provenance"]
        assert p["bibcode"] == "2011PASP..123..622B"
        assert p["source_tables"]["polynomial"].startswith("released routine")
        assert p["form"] == "released-routine" and p["table_origin"] == "released"
        assert p["source_tables"]["linear"].startswith("released routine")
        assert "released routine" in p["source_tables"]["lookup"]
        assert p["software"] == {"name": "wfc3gwcs", "version": wfc3gwcs.__version__}
        assert p["created"].endswith("Z") and p["created"][:2] == "20"
        assert list(prov["polynomial"]["a"]) == list(wfc3gwcs.bundled_solution("F606W", 1).a)


def test_a_mapping_of_wcs_objects_loads_each_as_its_class(tmp_path):
    """Files like those of ``wfc3gwcs attach``: ``wcs: {label: WCS}``."""
    import asdf

    from wfc3gwcs.examples import example_wcs

    chips = {"SCI,1": example_wcs("F606W", 1), "SCI,2": example_wcs("F606W", 2)}
    path = tmp_path / "both.asdf"
    asdf.AsdfFile({"wcs": chips}).write_to(path)
    loaded = wfc3gwcs.load(path)
    assert set(loaded) == set(chips)
    x, y = np.array([0.0, 2047.5, 4095.0]), np.array([0.0, 1025.0, 2050.0])
    for label, w in chips.items():
        assert type(loaded[label]) is type(w)
        assert_bit_identical(w(x, y), loaded[label](x, y), label)
