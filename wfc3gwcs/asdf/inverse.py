"""Converters of the two step inverses, :class:`~wfc3gwcs.models.TableInverse` (tag
``table_inverse-1.0.0``) and :class:`~wfc3gwcs.models.PolynomialInverse` (tag
``polynomial_inverse-1.0.0``), and the refusal of wfc3gwcs 0.1's ``correction_inverse``.

Each inverse refers to the forward model it inverts (the look-up table, the polynomial);
when the forward step is in the same file asdf writes that model once and refers to it
with a YAML alias, so after reading the inverse again shares the forward's objects.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from asdf_astropy.converters.transform.core import TransformConverterBase

from ._checks import refuse_legacy, require_keys
from .uris import TAG_URI_PREFIX

__all__ = [
    "LegacyCorrectionInverseConverter",
    "PolynomialInverseConverter",
    "TableInverseConverter",
]


def _solver_node(model) -> dict[str, Any]:
    return {"tolerance": float(model.tolerance), "max_iterations": int(model.max_iterations),
            "bounds_error": bool(model.bounds_error), "fill_value": float(model.fill_value)}


def _solver_kwargs(node: dict[str, Any], where: str) -> dict[str, Any]:
    tolerance = float(node.get("tolerance", 1e-10))
    if not (np.isfinite(tolerance) and tolerance > 0):
        raise ValueError(f"{where}: tolerance must be finite and > 0, got {tolerance!r}")
    return {"tolerance": tolerance, "max_iterations": int(node.get("max_iterations", 30)),
            "bounds_error": bool(node.get("bounds_error", True)),
            "fill_value": float(node.get("fill_value", np.nan))}


class TableInverseConverter(TransformConverterBase):
    """Serialise a :class:`~wfc3gwcs.models.TableInverse`: its forward table and solver."""

    tags = (f"{TAG_URI_PREFIX}table_inverse-1.0.0",)
    types = ("wfc3gwcs.models.inverse.TableInverse",)

    def to_yaml_tree_transform(self, model, tag: str, ctx) -> dict[str, Any]:
        return {"table": model.table, **_solver_node(model)}

    def from_yaml_tree_transform(self, node: dict[str, Any], tag: str, ctx):
        from ..models.inverse import TableInverse
        from ..models.lithographic import LithographicTable

        where = f"table_inverse {node.get('name')!r}"
        require_keys(node, ("table",), where)
        if not isinstance(node["table"], LithographicTable):
            raise ValueError(f"{where}: table must be a lithographic_table, got"
                             f" {type(node['table']).__name__}")
        return TableInverse(node["table"], **_solver_kwargs(node, where))


class PolynomialInverseConverter(TransformConverterBase):
    """Serialise a :class:`~wfc3gwcs.models.PolynomialInverse`: its forward polynomial
    (standard tags) and solver."""

    tags = (f"{TAG_URI_PREFIX}polynomial_inverse-1.0.0",)
    types = ("wfc3gwcs.models.inverse.PolynomialInverse",)

    def to_yaml_tree_transform(self, model, tag: str, ctx) -> dict[str, Any]:
        return {"polynomial": model.polynomial, **_solver_node(model)}

    def from_yaml_tree_transform(self, node: dict[str, Any], tag: str, ctx):
        from ..models.inverse import PolynomialInverse

        where = f"polynomial_inverse {node.get('name')!r}"
        require_keys(node, ("polynomial",), where)
        try:
            return PolynomialInverse(node["polynomial"], **_solver_kwargs(node, where))
        except TypeError as exc:
            raise ValueError(f"{where}: {exc}") from None


class LegacyCorrectionInverseConverter(TransformConverterBase):
    """Refuse wfc3gwcs 0.1's ``correction_inverse-1.0.0`` (the paper-as-printed form)."""

    tags = (f"{TAG_URI_PREFIX}correction_inverse-1.0.0",)
    types = ()

    def to_yaml_tree_transform(self, model, tag: str, ctx):  # pragma: no cover - no types
        raise NotImplementedError

    def from_yaml_tree_transform(self, node: dict[str, Any], tag: str, ctx):
        refuse_legacy(tag, f"correction_inverse {node.get('name')!r}")
