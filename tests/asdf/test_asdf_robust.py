"""Corrupted, truncated and inconsistent ASDF files fail on ``load`` with
:class:`wfc3gwcs.asdf.FileFormatError` naming the problem (never a bare IndexError,
MemoryError or yaml error, never a silently wrong object)."""

from __future__ import annotations

import copy
import struct

import numpy as np
import pytest
from asdf import constants
from test_asdf_rejection import find_tagged, raw_tree, table_node

import wfc3gwcs
from wfc3gwcs.asdf import FileFormatError
from wfc3gwcs.examples import example_model, example_solution_with_tables, example_table
from wfc3gwcs.testing.files import write_raw

TAG = "asdf://wfc3gwcs.org/wfc3gwcs/tags/"
BLOCK_FIELDS = struct.Struct(">I4sQQQ16s")


def saved(tmp_path, obj=None, name="t.asdf"):
    """A valid file with its tables in binary blocks (with checksums), and its bytes."""
    path = wfc3gwcs.save(example_table(2) if obj is None else obj, tmp_path / name)
    wfc3gwcs.load(path)  # the unbroken file loads
    return path, bytearray(path.read_bytes())


def first_block(data: bytes) -> int:
    return bytes(data).index(constants.BLOCK_MAGIC)


def load_error(path) -> str:
    with pytest.raises(FileFormatError) as info:
        wfc3gwcs.load(path)
    assert str(path) in str(info.value)
    return str(info.value)


def test_block_whose_checksum_does_not_match_is_refused(tmp_path):
    path, data = saved(tmp_path)
    start = first_block(data) + constants.BLOCK_HEADER_BOILERPLATE_SIZE + BLOCK_FIELDS.size
    value = np.frombuffer(bytes(data[start:start + 8]), dtype="<f8")[0]
    data[start:start + 8] = np.array([value + 0.5], dtype="<f8").tobytes()  # one cell + 0.5 px
    path.write_bytes(bytes(data))
    assert "does not match its checksum" in load_error(path)


def test_file_truncated_right_after_the_yaml_is_refused(tmp_path):
    path, data = saved(tmp_path)
    path.write_bytes(bytes(data[:first_block(data)]))
    message = load_error(path)
    assert "truncated" in message and "binary block" in message


@pytest.mark.parametrize("where", ["first block header", "first block data",
                                   "last block data"])
def test_file_truncated_inside_its_blocks_is_refused(tmp_path, where):
    path, data = saved(tmp_path)
    last = bytes(data).rindex(constants.BLOCK_MAGIC)
    header = constants.BLOCK_HEADER_BOILERPLATE_SIZE + BLOCK_FIELDS.size
    cut = {"first block header": first_block(data) + 10,
           "first block data": first_block(data) + header + 16,
           "last block data": last + header + 16}[where]
    path.write_bytes(bytes(data[:cut]))
    assert "truncated" in load_error(path)


def test_invalid_yaml_is_refused(tmp_path):
    path, data = saved(tmp_path)
    path.write_bytes(bytes(data).replace(b"grid:", b"grid: [: :", 1))
    assert "not valid YAML" in load_error(path)


def test_empty_file_is_refused(tmp_path):
    (tmp_path / "e.asdf").write_bytes(b"")
    assert "empty" in load_error(tmp_path / "e.asdf")


@pytest.mark.parametrize("fields", ["all", "used", "data"])
@pytest.mark.parametrize("claim", [2**24, 2**50, 2**63])
def test_block_claiming_an_impossible_size_is_refused(tmp_path, claim, fields):
    path, data = saved(tmp_path)
    # the three sizes follow the flags and compression fields of the header
    sizes = first_block(data) + constants.BLOCK_HEADER_BOILERPLATE_SIZE + 8
    names = {"all": (0, 1, 2), "used": (1, 2), "data": (2,)}[fields]
    for i in names:  # allocated, used, data sizes
        data[sizes + 8 * i:sizes + 8 * i + 8] = struct.pack(">Q", claim)
    path.write_bytes(bytes(data))
    message = load_error(path)
    assert str(claim) in message and "binary block 0" in message


def test_check_blocks_counts_the_blocks_of_a_valid_file(tmp_path):
    from wfc3gwcs.asdf.files import check_blocks

    path, _ = saved(tmp_path)
    assert check_blocks(path) == 2  # table_x and table_y


def test_integer_table_is_refused_not_reinterpreted(tmp_path):
    """A table labelled int64 (the float bytes read as integers: 4.6e18 px) is refused."""
    path, data = saved(tmp_path)
    text = bytes(data)
    assert text.count(b"datatype: float64") == 2
    path.write_bytes(text.replace(b"datatype: float64", b"datatype: int64  ", 1))
    message = load_error(path)
    assert "int64" in message and "float64" in message


def test_inline_integer_table_is_refused(tmp_path):
    tree = raw_tree(example_table(1), tmp_path, "model")
    node = table_node(tree)["table_x"]
    node["data"] = [[round(v) for v in row] for row in node["data"]]
    node["datatype"] = "int64"
    message = load_error(write_raw(tmp_path / "b.asdf", tree))
    assert "int64" in message and "table_x" in message


def test_inverse_whose_table_differs_from_its_forward_is_refused(tmp_path):
    model = example_model("F606W", 2, tables=True)
    tree = raw_tree(model, tmp_path, "model")
    inverse = find_tagged(tree, TAG + "table_inverse-")
    forward_table = inverse["table"]
    assert forward_table is table_node(tree)  # a YAML alias of the forward's table
    changed = copy.deepcopy(forward_table)
    changed["table_x"]["data"][3][4] += 0.5
    inverse["table"] = changed
    message = load_error(write_raw(tmp_path / "b.asdf", tree))
    assert "inverse's look-up table differs" in message and "0.5 px" in message


def test_inverse_with_an_identical_table_copy_loads(tmp_path):
    """Control: an equal (not aliased) copy is consistent and loads."""
    model = example_model("F606W", 2, tables=True)
    tree = raw_tree(model, tmp_path, "model")
    inverse = find_tagged(tree, TAG + "table_inverse-")
    inverse["table"] = copy.deepcopy(inverse["table"])
    loaded = wfc3gwcs.load(write_raw(tmp_path / "ok.asdf", tree))
    x, y = np.meshgrid(np.linspace(0, 4095, 7), np.linspace(0, 2050, 5))
    assert np.array_equal(loaded(x, y), model(x, y))


def test_inverse_whose_polynomial_differs_from_its_forward_is_refused(tmp_path):
    model = example_model("F606W", 2, tables=True)
    tree = raw_tree(model, tmp_path, "model")
    inverse = find_tagged(tree, TAG + "polynomial_inverse-")
    changed = copy.deepcopy(inverse["polynomial"])
    inverse["polynomial"] = changed
    ok = wfc3gwcs.load(write_raw(tmp_path / "ok.asdf", tree))  # an equal copy is fine
    x, y = np.meshgrid(np.linspace(0, 4095, 7), np.linspace(0, 2050, 5))
    assert np.array_equal(ok(x, y), model(x, y))
    changed["forward"][1]["forward"][0]["coefficients"]["data"][2][0] += 0.01
    message = load_error(write_raw(tmp_path / "b.asdf", tree))
    assert "inverse's polynomial is not the forward step's" in message


def _extra_in_table(tree):
    table_node(tree)["colour"] = "red"


def _extra_in_inverse(tree):
    find_tagged(tree, TAG + "table_inverse-")["colour"] = "red"


def _extra_in_solution(tree):
    tree["solution"]["colour"] = "red"


def _extra_in_provenance(tree):
    tree["solution"]["provenance"]["colour"] = "red"


@pytest.mark.parametrize("where", [_extra_in_table, _extra_in_inverse, _extra_in_solution,
                                   _extra_in_provenance], ids=lambda f: f.__name__[10:])
def test_unknown_keys_are_refused(where, tmp_path):
    tree = raw_tree(example_solution_with_tables("F606W", 1), tmp_path, "solution")
    where(tree)
    message = load_error(write_raw(tmp_path / "b.asdf", tree))
    assert "colour" in message and "Additional properties" in message


def test_saved_files_still_load_with_every_base_transform_property(tmp_path):
    """Control for additionalProperties: name, inputs, bounding box... are still accepted."""
    model = example_model("F606W", 1, tables=True)
    path = wfc3gwcs.save(model, tmp_path / "m.asdf")
    x, y = np.meshgrid(np.linspace(0, 4095, 7), np.linspace(0, 2050, 5))
    assert np.array_equal(wfc3gwcs.load(path)(x, y), model(x, y))
    sol = example_solution_with_tables("F775W", 2)
    assert wfc3gwcs.load(wfc3gwcs.save(sol, tmp_path / "s.asdf")) == sol
