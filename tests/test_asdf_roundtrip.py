"""Round trips through real ASDF files: every model class, every bundled solution, a WCS.

One helper, :func:`assert_roundtrip`, is used for every case: it writes the object with
``wfc3gwcs.save`` to a file under ``tmp_path``, re-reads it with ``wfc3gwcs.load`` and
checks the result evaluates bit-identically (float64) on a grid, keeps its inverse and
its bounding box.
"""

from __future__ import annotations

import numpy as np
import pytest
from gwcs import WCS
from test_asdf_cases import (
    assert_bit_identical,
    assert_same_model,
    model_cases,
    sample_inputs,
    solution_cases,
    wcs_cases,
)

import wfc3gwcs
from wfc3gwcs.distortion import solution_model
from wfc3gwcs.examples import example_model, example_solution_with_tables
from wfc3gwcs.fast.layout import forward_layout
from wfc3gwcs.models import LithographicTable, PolynomialInverse, TableInverse
from wfc3gwcs.solution import Solution

CASES = model_cases() + solution_cases() + wcs_cases()


def assert_roundtrip(obj, tmp_path):
    """Save ``obj`` to a file, load it back, check it is the same object; return it."""
    path = wfc3gwcs.save(obj, tmp_path / "roundtrip.asdf")
    assert path.is_file() and path.stat().st_size > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["roundtrip.asdf"]  # no temp files
    with path.open("rb") as f:
        assert f.read(11) == b"#ASDF 1.0.0"
    loaded = wfc3gwcs.load(path)
    assert type(loaded) is type(obj)
    if isinstance(obj, Solution):
        assert loaded == obj
        assert loaded.provenance == obj.provenance
        assert loaded.table_origin == obj.table_origin
        assert_same_model(solution_model(obj), solution_model(loaded), "solution model")
    elif isinstance(obj, WCS):
        assert loaded.available_frames == obj.available_frames
        for step_e, step_a in zip(obj.pipeline, loaded.pipeline, strict=True):
            assert step_a.frame.name == step_e.frame.name
            assert step_a.frame.axes_names == step_e.frame.axes_names
        assert loaded.output_frame.reference_frame == obj.output_frame.reference_frame
        assert loaded.bounding_box.bounding_box() == obj.bounding_box.bounding_box()
        assert_same_model(obj.forward_transform, loaded.forward_transform, "forward_transform")
        x, y = sample_inputs(obj.forward_transform)
        world_e, world_a = obj(x, y), loaded(x, y)
        assert_bit_identical(world_e, world_a, "wcs(x, y)")
        assert np.isfinite(world_e[0]).any()
        # invert the sky images of the whole grid; if the original refuses some (at the
        # very edge the sky round trip's rounding may put a preimage a hair off the
        # chip), the re-read WCS must refuse identically and agree 1 px inside.
        try:
            pixels_e = obj.invert(*world_e)
            sky = world_e
        except ValueError as exc:
            with pytest.raises(ValueError) as info:
                loaded.invert(*world_e)
            assert str(info.value) == str(exc)
            (x0, x1), (y0, y1) = obj.bounding_box.bounding_box()
            inner = (x > x0 + 1) & (x < x1 - 1) & (y > y0 + 1) & (y < y1 - 1)
            sky = (world_e[0][inner], world_e[1][inner])
            pixels_e = obj.invert(*sky)
        assert_bit_identical(pixels_e, loaded.invert(*sky), "wcs.invert")
        meta = obj.get_transform("detector", "meta")(x, y)
        assert_bit_identical(meta, loaded.get_transform("detector", "meta")(x, y), "to meta")
    else:
        assert_same_model(obj, loaded)
    return loaded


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
