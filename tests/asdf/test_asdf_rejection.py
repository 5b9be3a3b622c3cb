"""Invalid files fail on ``load`` with an error naming the problem; failing saves leave
nothing behind.

Invalid files are made by writing a valid object with inline arrays, reading its tagged
tree raw, breaking one thing and writing the tree back without validation.
"""

from __future__ import annotations

import math
import os

import asdf
import asdf.tagged
import numpy as np
import pytest

import wfc3gwcs
from wfc3gwcs.asdf import FileFormatError
from wfc3gwcs.examples import example_model, example_solution_with_tables, example_table
from wfc3gwcs.testing.files import write_raw

TAG = "asdf://wfc3gwcs.org/wfc3gwcs/tags/"


def raw_tree(obj, tmp_path, key):
    """The tagged tree of ``obj`` saved with inline arrays (YAML only, no blocks)."""
    path = tmp_path / "valid.asdf"
    asdf.AsdfFile({key: obj}).write_to(path, all_array_storage="inline")
    assert isinstance(wfc3gwcs.load(path), type(obj))  # the unbroken file is valid
    with asdf.open(path, _force_raw_types=True) as af:
        tree = af.tree
    path.unlink()
    return tree


def find_tagged(node, tag_prefix):
    """First tagged node (depth first) whose tag starts with ``tag_prefix``."""
    if getattr(node, "_tag", "").startswith(tag_prefix):
        return node
    children = node.values() if isinstance(node, dict) else (
        node if isinstance(node, list) else [])
    for child in children:
        found = find_tagged(child, tag_prefix)
        if found is not None:
            return found
    return None


def table_node(tree):
    return find_tagged(tree, TAG + "lithographic_table-")


def break_missing_table(tree):
    del table_node(tree)["table_y"]


def break_table_shape(tree):
    t = table_node(tree)["table_x"]
    t["data"] = [row[:-1] for row in t["data"]]
    t["shape"] = [len(t["data"]), len(t["data"][0])]


def break_monotonic(tree):
    edges = table_node(tree)["grid"]["x_edges"]
    edges[2], edges[3] = edges[3], edges[2]


def break_nan(tree):
    table_node(tree)["table_y"]["data"][4][7] = math.nan


def break_inputs(tree):
    table_node(tree)["inputs"] = ["x", "y", "z"]


def break_future_version(tree):
    node = table_node(tree)
    node._tag = node._tag.replace("-1.1.0", "-2.0.0")


def break_cells(tree):
    table_node(tree)["grid"]["y_cells"] = [8, 5, 5]


def break_inverse_coefficients(tree):
    find_tagged(tree, TAG + "table_inverse-")["max_iterations"] = 0


BREAKS = {
    # name: (break, words the error must contain)
    "missing-table": (break_missing_table, ["table_y", "required"]),
    "wrong-table-shape": (break_table_shape, ["table_x", "shape [18, 37]", "[18, 38]"]),
    "non-monotonic-boundaries": (break_monotonic, ["x_edges", "strictly increasing"]),
    "nan-values": (break_nan, ["table_y", "non-finite", "[4, 7]"]),
    "wrong-input-count": (break_inputs, ["inputs", "too long"]),
    "unknown-future-tag-version": (break_future_version, [
        "unsupported tag", "lithographic_table-2.0.0", "lithographic_table-1.1.0", "newer"]),
    "cells-per-zone": (break_cells, ["y_cells", "one count per zone"]),
}


def subjects():
    """(id, key, factory) of the objects each break is applied to."""
    return [
        ("table", "model", lambda: example_table(1)),
        ("chain", "model", lambda: example_model("F606W", 2, tables=True)),
        ("solution", "solution", lambda: example_solution_with_tables("F606W", 1)),
    ]


@pytest.mark.parametrize("subject", subjects(), ids=lambda s: s[0])
@pytest.mark.parametrize("problem", list(BREAKS), ids=str)
def test_broken_file_fails_on_load_naming_the_problem(problem, subject, tmp_path):
    _, key, factory = subject
    tree = raw_tree(factory(), tmp_path, key)
    breaker, words = BREAKS[problem]
    breaker(tree)
    path = write_raw(tmp_path / "broken.asdf", tree)
    with pytest.raises(FileFormatError) as info:
        wfc3gwcs.load(path)
    message = str(info.value)
    assert str(path) in message
    for word in words:
        assert word in message, (word, message)


def test_raw_writer_round_trips_an_unbroken_tree(tmp_path):
    """Control: the raw writer itself produces loadable files, so breaks are the cause."""
    model = example_model("F606W", 2, tables=True)
    path = write_raw(tmp_path / "ok.asdf", raw_tree(model, tmp_path, "model"))
    x, y = np.meshgrid(np.linspace(0, 4095, 9), np.linspace(0, 2050, 5))
    assert np.array_equal(wfc3gwcs.load(path)(x, y), model(x, y))


def test_inverse_with_a_bad_solver_setting_is_rejected(tmp_path):
    tree = raw_tree(example_model("F606W", 2, tables=True), tmp_path, "model")
    break_inverse_coefficients(tree)
    with pytest.raises(FileFormatError, match=r"max_iterations: 0 is less than the minimum"):
        wfc3gwcs.load(write_raw(tmp_path / "b.asdf", tree))


def test_solution_whose_numbers_disagree_with_its_model_is_rejected(tmp_path):
    tree = raw_tree(wfc3gwcs.bundled_solution("F606W", 1), tmp_path, "solution")
    tree["solution"]["polynomial"]["a"][2] += 0.001  # model chain unchanged
    with pytest.raises(FileFormatError, match="model chain disagrees with the solution"):
        wfc3gwcs.load(write_raw(tmp_path / "b.asdf", tree))


@pytest.mark.parametrize(("field", "value", "words"), [
    ("filter", "F999W", ["filter", "F999W"]),
    ("chip", 3, ["chip", "3"]),
])
def test_solution_with_bad_filter_or_chip_is_rejected(field, value, words, tmp_path):
    tree = raw_tree(wfc3gwcs.bundled_solution("F606W", 1), tmp_path, "solution")
    tree["solution"][field] = value
    with pytest.raises(FileFormatError) as info:
        wfc3gwcs.load(write_raw(tmp_path / "b.asdf", tree))
    assert all(w in str(info.value) for w in words), str(info.value)


def test_solution_without_bibcode_is_rejected(tmp_path):
    tree = raw_tree(wfc3gwcs.bundled_solution("F606W", 1), tmp_path, "solution")
    del tree["solution"]["provenance"]["bibcode"]
    with pytest.raises(FileFormatError, match="'bibcode' is a required property"):
        wfc3gwcs.load(write_raw(tmp_path / "b.asdf", tree))


@pytest.mark.parametrize(("name", "version"), [
    ("solution", "1.1.0"), ("table_inverse", "1.0.0"), ("polynomial_inverse", "1.0.0"),
    ("lithographic_table", "1.1.0")])
def test_any_future_tag_version_is_refused(name, version, tmp_path):
    tree = raw_tree(example_solution_with_tables("F606W", 1), tmp_path, "solution")
    node = find_tagged(tree, TAG + name + "-")
    node._tag = node._tag.replace(f"-{version}", "-1.2.0")  # even a minor version is unknown
    with pytest.raises(FileFormatError) as info:
        wfc3gwcs.load(write_raw(tmp_path / "b.asdf", tree))
    assert f"unsupported tag '{TAG}{name}-1.2.0'" in str(info.value)
    assert f"{TAG}{name}-{version}" in str(info.value)  # what this version reads


@pytest.mark.parametrize("name", ["solution", "lithographic_table"])
def test_files_of_the_paper_as_printed_form_are_refused_clearly(name, tmp_path):
    # wfc3gwcs 0.1 wrote the paper-as-printed form with the 1.0.0 tags.
    if name == "solution":
        tree = raw_tree(example_solution_with_tables("F606W", 1), tmp_path, "solution")
    else:
        tree = raw_tree(example_table(1), tmp_path, "model")
    node = find_tagged(tree, TAG + name + "-")
    node._tag = node._tag.replace("-1.1.0", "-1.0.0")
    if name == "solution":  # the 1.0.0 provenance had no 'form'
        del node["provenance"]["form"]
    if name == "lithographic_table":  # the 1.0.0 grid had no line-zone keys
        for key in ("x_line_zone", "y_line_zone"):
            del node["grid"][key]
    with pytest.raises(FileFormatError, match="paper-as-printed form"):
        wfc3gwcs.load(write_raw(tmp_path / "b.asdf", tree))


def test_other_warnings_are_passed_on(tmp_path):
    """Warnings that are not conversion failures reach the caller, the object loads."""
    tree = raw_tree(wfc3gwcs.bundled_solution("F606W", 1), tmp_path, "solution")
    used = tree["history"]["extensions"]
    extra = asdf.tagged.TaggedDict(dict(used[0]), used[0]._tag)
    extra["extension_uri"] = "asdf://example.org/nothing/extensions/nothing-1.0.0"
    used.append(extra)
    path = write_raw(tmp_path / "w.asdf", tree)
    with pytest.warns(asdf.exceptions.AsdfWarning, match="nothing-1.0.0"):
        assert wfc3gwcs.load(path) == wfc3gwcs.bundled_solution("F606W", 1)


def test_file_without_a_known_key_is_rejected(tmp_path):
    path = tmp_path / "other.asdf"
    asdf.AsdfFile({"something": [1, 2]}).write_to(path)
    with pytest.raises(FileFormatError, match="expected exactly one of the keys"):
        wfc3gwcs.load(path)


# --- failing saves leave nothing behind ----------------------------------------------


def nan_table():
    table = example_table(1)
    bad = np.array(table.table_x)
    bad[3, 5] = np.nan
    table.table_x = bad  # bypasses the constructor's check
    return table


def test_failing_save_leaves_nothing_behind(tmp_path):
    with pytest.raises(ValueError, match=r"table_x holds 1 non-finite value.*\[3, 5\]"):
        wfc3gwcs.save(nan_table(), tmp_path / "bad.asdf")
    assert list(tmp_path.iterdir()) == []


def test_failing_overwrite_keeps_the_old_file(tmp_path):
    path = wfc3gwcs.save(example_table(2), tmp_path / "t.asdf")
    before = path.read_bytes()
    with pytest.raises(ValueError, match="non-finite"):
        wfc3gwcs.save(nan_table(), path, overwrite=True)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["t.asdf"]


def test_crash_mid_write_leaves_nothing_behind(tmp_path, monkeypatch):
    """An interruption after part of the file is written leaves no partial file."""
    path = wfc3gwcs.save(example_table(2), tmp_path / "t.asdf")
    before = path.read_bytes()
    written = []

    def crashing_write_to(self, fd, **kwargs):
        fd.write(b"#ASDF 1.0.0\n#ASDF_STANDARD 1.6.0\n%YAML 1.1\n--- half a file")
        written.append(sorted(p.name for p in tmp_path.iterdir()))  # while writing
        raise KeyboardInterrupt

    monkeypatch.setattr(asdf.AsdfFile, "write_to", crashing_write_to)
    for target, overwrite in ((path, True), (tmp_path / "new.asdf", False)):
        with pytest.raises(KeyboardInterrupt):
            wfc3gwcs.save(example_table(1), target, overwrite=overwrite)
    # the partial data went to a temporary file next to the target, never to the target
    assert len(written) == 2
    for names in written:
        temps = [n for n in names if n.endswith(".part")]
        assert len(temps) == 1 and "new.asdf" not in names
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["t.asdf"]


def test_save_refuses_to_overwrite_by_default(tmp_path):
    path = wfc3gwcs.save(example_table(1), tmp_path / "t.asdf")
    before = path.read_bytes()
    with pytest.raises(FileExistsError, match="overwrite"):
        wfc3gwcs.save(example_table(2), path)
    assert path.read_bytes() == before
    wfc3gwcs.save(example_table(2), path, overwrite=True)
    assert wfc3gwcs.load(path).grid == example_table(2).grid


def test_save_refuses_unsupported_objects(tmp_path):
    with pytest.raises(TypeError, match="cannot save a dict"):
        wfc3gwcs.save({"a": 1}, tmp_path / "x.asdf")
    assert list(tmp_path.iterdir()) == []


def test_saved_file_has_ordinary_permissions(tmp_path):
    umask = os.umask(0o022)
    try:
        path = wfc3gwcs.save(example_table(1), tmp_path / "t.asdf")
    finally:
        os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o644
