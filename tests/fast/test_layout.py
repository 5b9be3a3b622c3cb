"""The chain's shape is declared once (``wfc3gwcs.fast.layout.CHAIN``): a chain built
from that declaration alone is the chain ``wfc3gwcs`` builds, and every reader agrees."""

from __future__ import annotations

import numpy as np
import pytest

import wfc3gwcs
from wfc3gwcs.examples import full_chip_grid
from wfc3gwcs.fast import fuse, kernels
from wfc3gwcs.fast.layout import (
    CHAIN,
    LENGTHS,
    N_PARAMS,
    SLOTS,
    build_forward,
    forward_layout,
    forward_vector,
    inverse_layout,
    position,
    stages,
)
from wfc3gwcs.solution import FILTERS, bundled_solution

GRID = full_chip_grid(step=23)


def test_the_slots_tile_the_parameter_vector_in_the_stages_order():
    names = [name for stage in CHAIN for name, _ in stage.slots]
    assert list(SLOTS) == names
    at = 0
    for name in names:
        assert SLOTS[name].start == at
        at = SLOTS[name].stop
    assert at == N_PARAMS == kernels.N_PARAMS


def test_the_kernels_offsets_are_the_declared_slots():
    # the compiled kernels index p by numbers: these are the declaration's
    assert (SLOTS["to_paper"], SLOTS["poly_centre"], SLOTS["poly_scale"]) == (
        slice(0, 2), slice(2, 4), slice(4, 6))
    assert (SLOTS["poly_x"], SLOTS["poly_y"]) == (slice(6, 16), slice(16, 26))
    assert (SLOTS["chip_affine"], SLOTS["meta_affine"]) == (slice(26, 32), slice(32, 38))


@pytest.mark.parametrize("filter", FILTERS)
@pytest.mark.parametrize("chip", [1, 2])
def test_a_chain_built_from_the_declaration_alone_is_the_one_wfc3gwcs_builds(filter, chip):
    built_by_wfc3gwcs = wfc3gwcs.solution_model(bundled_solution(filter, chip),
                                                bounds_error=False)
    lay = built_by_wfc3gwcs.layout
    p = built_by_wfc3gwcs.forward_params()
    chain = build_forward(p, lay.table)
    # the same stages, of the same types, with the same parameters
    ours, theirs = stages(chain), lay.steps
    assert len(ours) == len(theirs) == 4 + (chip == 2)
    for a, b in zip(ours, theirs, strict=True):
        assert type(a) is type(b)
        np.testing.assert_array_equal(a.parameters, b.parameters)
    built = forward_layout(chain)
    assert built is not None and (built.chip_affine is None) == (chip == 1)
    assert built.table is lay.table
    fused = fuse("distortion", chain)
    np.testing.assert_array_equal(fused.forward_params(), p)
    # the same numbers, both ways, to the last bit
    x, y = GRID
    X, Y = built_by_wfc3gwcs(x, y)
    np.testing.assert_array_equal(np.array(fused(x, y)), np.array((X, Y)))
    np.testing.assert_array_equal(np.array(fused.inverse(X, Y)),
                                  np.array(built_by_wfc3gwcs.inverse(X, Y)))


@pytest.mark.parametrize("chip", [1, 2])
def test_the_readers_follow_the_declaration(chip):
    model = wfc3gwcs.distortion_model("F606W", chip)
    lay = forward_layout(model)
    assert lay is not None
    values = np.concatenate([np.ravel(leaf.parameters) for leaf in lay.leaves])
    assert values.size == sum(s.width for s in CHAIN if lay.present(s))
    np.testing.assert_array_equal(forward_vector(lay, values), model.forward_params())
    inv = inverse_layout(model.inverse)
    assert inv is not None and (inv.chip_affine is None) == (chip == 1)
    assert forward_layout(model.inverse) is None and inverse_layout(model) is None


def test_anything_else_is_not_a_chain():
    model = wfc3gwcs.distortion_model("F606W", 2)
    parts = stages(model)
    assert forward_layout(parts[0] | parts[1]) is None
    assert forward_layout(parts[1] | parts[0] | parts[2] | parts[3] | parts[4]) is None
    with pytest.raises(ValueError, match="38 values"):
        build_forward(np.zeros(5), model.layout.table)


def test_where_the_stages_are_for_readers_walking_a_chain():
    for chip in (1, 2):
        model = wfc3gwcs.distortion_model("F606W", chip)
        parts = stages(model)
        assert len(parts) in LENGTHS
        assert forward_layout(parts[position("table")] | parts[position("table")]) is None
        lay = forward_layout(model)
        assert lay is not None
        assert parts[position("table")] is lay.table_step
        assert parts[position("polynomial")] is lay.polynomial_step
        inverse = wfc3gwcs.distortion_model("F606W", chip).inverse
        inv_lay = inverse_layout(inverse)
        assert inv_lay is not None
        assert stages(inverse)[-1 - position("table")] is inv_lay.table_inverse
    assert LENGTHS == (4, 5)
    with pytest.raises(ValueError, match="optional"):
        position("meta_affine")
