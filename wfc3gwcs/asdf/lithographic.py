"""Converter of :class:`~wfc3gwcs.models.LithographicTable` (tag ``lithographic_table-1.1.0``;
wfc3gwcs 0.1's ``1.0.0`` is refused)."""

from __future__ import annotations

from typing import Any

import numpy as np
from asdf_astropy.converters.transform.core import TransformConverterBase

from ._checks import check_finite_array, check_increasing, refuse_legacy, require_keys
from .uris import TAG_URI_PREFIX

__all__ = ["LithographicTableConverter", "grid_from_node", "grid_to_node"]


def grid_to_node(grid) -> dict[str, Any]:
    """Return the YAML mapping of a :class:`~wfc3gwcs.models.LithographicGrid`.

    Edges are plain lists of floats (pixels, paper convention: centre of pixel (1, 1) at
    (0.5, 0.5)), cells plain lists of ints; YAML floats round-trip exactly.
    """
    return {
        "x_edges": [float(v) for v in grid.x_edges],
        "x_cells": [int(v) for v in grid.x_cells],
        "y_edges": [float(v) for v in grid.y_edges],
        "y_cells": [int(v) for v in grid.y_cells],
        "x_line_zone": grid.x_line_zone,
        "y_line_zone": grid.y_line_zone,
    }


def grid_from_node(node: dict[str, Any], where: str = "lithographic_table"):
    """Return the :class:`~wfc3gwcs.models.LithographicGrid` of ``node``, checked.

    Raises ``ValueError`` naming the problem: non-finite or non-increasing edges, or a
    number of cell counts that does not match the number of zones.
    """
    from ..models.lithographic import LithographicGrid

    kwargs = {}
    for axis in ("x", "y"):
        edges = check_increasing(node[f"{axis}_edges"], f"{where}: grid.{axis}_edges")
        cells = np.asarray(node[f"{axis}_cells"])
        if cells.shape != (edges.size - 1,):
            raise ValueError(
                f"{where}: grid.{axis}_cells must hold one count per zone ({edges.size - 1}"
                f" zones from {edges.size} edges), got {cells.size}: {cells.tolist()}"
            )
        kwargs[f"{axis}_edges"], kwargs[f"{axis}_cells"] = edges, cells.astype(int)
        side = node.get(f"{axis}_line_zone", "upper" if axis == "x" else "lower")
        if side not in ("upper", "lower"):
            raise ValueError(f"{where}: grid.{axis}_line_zone must be 'upper' or 'lower',"
                             f" got {side!r}")
        kwargs[f"{axis}_line_zone"] = side
    return LithographicGrid(**kwargs)


class LithographicTableConverter(TransformConverterBase):
    """Serialise a :class:`~wfc3gwcs.models.LithographicTable`: grid, both tables, bounds.

    Name, inputs/outputs, a user inverse and a bounding box are handled by
    ``TransformConverterBase`` (the transform-1.x base properties).
    """

    tags = (f"{TAG_URI_PREFIX}lithographic_table-1.1.0",
            f"{TAG_URI_PREFIX}lithographic_table-1.0.0")
    types = ("wfc3gwcs.models.lithographic.LithographicTable",)

    def select_tag(self, obj, tags, ctx) -> str:
        # the current version; the legacy 1.0.0 tag is read-only (refused)
        return next(t for t in tags if not t.endswith("-1.0.0"))

    def to_yaml_tree_transform(self, model, tag: str, ctx) -> dict[str, Any]:
        name = f"lithographic_table {model.name!r}"
        shape = model.grid.shape
        return {
            "grid": grid_to_node(model.grid),
            "table_x": check_finite_array(model.table_x, f"{name}: table_x", shape),
            "table_y": check_finite_array(model.table_y, f"{name}: table_y", shape),
            "bounds_error": bool(model.bounds_error),
            "fill_value": float(model.fill_value),
        }

    def from_yaml_tree_transform(self, node: dict[str, Any], tag: str, ctx):
        from ..models.lithographic import LithographicTable

        where = f"lithographic_table {node.get('name')!r}"
        if tag.endswith("-1.0.0"):
            refuse_legacy(tag, where)
        require_keys(node, ("grid", "table_x", "table_y"), where)
        grid = grid_from_node(node["grid"], where)
        shape = grid.shape
        tx = check_finite_array(node["table_x"], f"{where}: table_x", shape)
        ty = check_finite_array(node["table_y"], f"{where}: table_y", shape)
        for key in ("inputs", "outputs"):
            if key in node and len(node[key]) != 2:
                raise ValueError(f"{where}: {key} must name 2 values, got {list(node[key])}")
        return LithographicTable(tx, ty, grid=grid,
                                 bounds_error=bool(node.get("bounds_error", True)),
                                 fill_value=float(node.get("fill_value", np.nan)))
