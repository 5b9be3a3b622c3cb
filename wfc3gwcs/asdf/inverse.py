"""Converter of :class:`~wfc3gwcs.models.CorrectionInverse` (tag ``correction_inverse-1.0.0``)."""

from __future__ import annotations

from typing import Any

import numpy as np
from asdf_astropy.converters.transform.core import TransformConverterBase

from ._checks import check_finite_array, require_keys
from .uris import TAG_URI_PREFIX

__all__ = ["CorrectionInverseConverter"]


class CorrectionInverseConverter(TransformConverterBase):
    """Serialise a :class:`~wfc3gwcs.models.CorrectionInverse`.

    The forward look-up table is written as its own ``lithographic_table`` node; when the
    same table object also sits in the forward chain, asdf writes it once and refers to it
    with a YAML alias, so the inverse and the forward model share it after reading too.
    """

    tags = (f"{TAG_URI_PREFIX}correction_inverse-1.*",)
    types = ("wfc3gwcs.models.inverse.CorrectionInverse",)

    def to_yaml_tree_transform(self, model, tag: str, ctx) -> dict[str, Any]:
        where = f"correction_inverse {model.name!r}"
        return {
            "a": check_finite_array(model.a, f"{where}: a", (9,)).tolist(),
            "b": check_finite_array(model.b, f"{where}: b", (9,)).tolist(),
            "table": model.table,
            "tolerance": float(model.tolerance),
            "max_iterations": int(model.max_iterations),
            "bounds_error": bool(model.bounds_error),
            "fill_value": float(model.fill_value),
        }

    def from_yaml_tree_transform(self, node: dict[str, Any], tag: str, ctx):
        from ..models.inverse import CorrectionInverse
        from ..models.lithographic import LithographicTable

        where = f"correction_inverse {node.get('name')!r}"
        require_keys(node, ("a", "b", "table"), where)
        a = check_finite_array(node["a"], f"{where}: a", (9,))
        b = check_finite_array(node["b"], f"{where}: b", (9,))
        table = node["table"]
        if not isinstance(table, LithographicTable):
            raise ValueError(f"{where}: table must be a lithographic_table, got"
                             f" {type(table).__name__}")
        tolerance = float(node.get("tolerance", 1e-10))
        if not (np.isfinite(tolerance) and tolerance > 0):
            raise ValueError(f"{where}: tolerance must be finite and > 0, got {tolerance!r}")
        return CorrectionInverse(a, b, table, tolerance=tolerance,
                                 max_iterations=int(node.get("max_iterations", 30)),
                                 bounds_error=bool(node.get("bounds_error", True)),
                                 fill_value=float(node.get("fill_value", np.nan)))
