"""Converter of :class:`~wfc3gwcs.solution.Solution` (tag ``solution-1.1.0``; wfc3gwcs 0.1's
``1.0.0``, the paper-as-printed form, is refused).

A solution document holds the numbers (filter, chip, polynomial, linear terms), the
complete model chain they define with the released routine's formulas (standard transform
tags except the look-up table and the two step inverses) and provenance. The look-up
tables are stored once, in the chain's ``lithographic_table``.
"""

from __future__ import annotations

import dataclasses
from datetime import UTC, datetime
from typing import Any

import numpy as np
from asdf.extension import Converter

from ._checks import check_finite_array, refuse_legacy, require_keys
from .fused import plain, plain_chain
from .uris import TAG_URI_PREFIX

__all__ = ["BIBCODE", "SolutionConverter", "find_table", "sample_points",
           "solution_from_document"]

#: ADS bibcode of Bellini, Anderson & Bedin (2011), PASP 123, 622.
BIBCODE: str = "2011PASP..123..622B"

_LOOKUP_SOURCE = {
    "released": "the authors' released routine (0.001 px)",
    "zero": "none: zero placeholder (the paper does not publish the table values)",
    "fitted": "fitted from residuals (3-sigma-clipped median per cell, Sect. 3)",
    "imported": "imported from an external source",
}


def find_table(model):
    """Return the single :class:`~wfc3gwcs.models.LithographicTable` in ``model``'s chain."""
    from ..models.lithographic import LithographicTable

    members = model.traverse_postorder() if hasattr(model, "traverse_postorder") else [model]
    found = [m for m in members if isinstance(m, LithographicTable)]
    if len(found) != 1:
        raise ValueError(f"solution model must hold exactly one lithographic_table,"
                         f" found {len(found)}")
    return found[0]


def sample_points() -> tuple[np.ndarray, np.ndarray]:
    """Return the ``(x, y)`` points (astropy pixels, centre of first pixel at 0) used to
    check that a file's model chain is the one its numbers define: a 48 x 24 grid, 9 x 5
    evenly spaced values including the chip edges plus every 107 px in x and 113 px in y
    (about one per look-up-table cell)."""
    xs = np.concatenate([np.linspace(-0.5, 4095.5, 9), np.arange(0.0, 4096.0, 107.0)])
    ys = np.concatenate([np.linspace(-0.5, 2050.5, 5), np.arange(0.0, 2051.0, 113.0)])
    x, y = np.meshgrid(xs, ys)
    return x.ravel(), y.ravel()


class SolutionConverter(Converter):
    """Serialise a :class:`~wfc3gwcs.solution.Solution` as a solution document."""

    tags = (f"{TAG_URI_PREFIX}solution-1.1.0", f"{TAG_URI_PREFIX}solution-1.0.0")
    types = ("wfc3gwcs.solution.Solution",)

    def select_tag(self, obj, tags, ctx) -> str:
        # the current version; the legacy 1.0.0 tag is read-only (refused)
        return next(t for t in tags if not t.endswith("-1.0.0"))

    def to_yaml_tree(self, obj, tag: str, ctx) -> dict[str, Any]:
        from .._version import __version__
        from ..distortion import solution_model

        return {
            "filter": obj.filter,
            "chip": int(obj.chip),
            "polynomial": {"a": [float(v) for v in obj.a], "b": [float(v) for v in obj.b]},
            "linear": {k: float(v) for k, v in dataclasses.asdict(obj.linear).items()},
            "model": plain_chain(solution_model(obj)),  # standard and step tags only
            "provenance": {
                "bibcode": BIBCODE,
                "source_tables": {
                    "polynomial": str(obj.provenance.get("polynomial", "Table A")),
                    "linear": str(obj.provenance.get("linear", "Table 3")),
                    "lookup": _LOOKUP_SOURCE[obj.table_origin]},
                "table_origin": obj.table_origin,
                "form": "released-routine",
                "software": {"name": "wfc3gwcs", "version": __version__},
                "created": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%S.%fZ"),
                "details": dict(obj.provenance),
            },
        }

    def from_yaml_tree(self, node: dict[str, Any], tag: str, ctx):
        if tag.endswith("-1.0.0"):
            refuse_legacy(tag, "solution")
        return solution_from_document(node)


def solution_from_document(node: dict[str, Any]):
    """Return the :class:`~wfc3gwcs.solution.Solution` of a solution document.

    Parameters
    ----------
    node : dict
        The document's keys (``filter``, ``chip``, ``polynomial``, ``linear``, ``model``,
        ``provenance``), as :meth:`SolutionConverter.to_yaml_tree` writes them; ``model``
        is the loaded model chain (also the plain metadata of a portable file, see
        :func:`wfc3gwcs.asdf.portable.portable_solution`, with its restored chain).

    Returns
    -------
    Solution
        The solution of the numbers, its tables taken from the chain's look-up table.

    Raises
    ------
    ValueError
        A missing key, a non-finite or misshapen number, or a model chain that is not the
        one the numbers define (naming the first point where they disagree).
    """
    from astropy.modeling import Model

    from ..distortion import solution_model
    from ..solution import LinearTerms, Solution

    require_keys(node, ("filter", "chip", "polynomial", "linear", "model", "provenance"),
                 "solution")
    model = node["model"]
    if not isinstance(model, Model):
        raise ValueError(f"solution: model must be a transform, got {type(model).__name__}")
    table = find_table(model)
    a = check_finite_array(node["polynomial"]["a"], "solution: polynomial.a", (9,))
    b = check_finite_array(node["polynomial"]["b"], "solution: polynomial.b", (9,))
    linear = node["linear"]
    check_finite_array([linear[k] for k in sorted(linear)], "solution: linear")
    provenance = node["provenance"]
    solution = Solution(
        filter=node["filter"], chip=int(node["chip"]), a=tuple(a), b=tuple(b),
        linear=LinearTerms(**{k: float(v) for k, v in linear.items()}),
        table_x=table.table_x, table_y=table.table_y,
        table_origin=provenance["table_origin"],
        provenance=dict(provenance.get("details", {})),
    )
    # The chain must be the one these numbers define: compare on sample points.
    x, y = sample_points()
    # (the composable chain: what the file stores, evaluated the same way)
    expected = plain(solution_model(solution, bounds_error=table.bounds_error))(x, y)
    actual = model(x, y)
    for name, e, g in zip(("X", "Y"), expected, actual, strict=True):
        if not np.array_equal(e, g):
            i = int(np.argmax(e != g))
            raise ValueError(
                f"solution {solution.filter} chip {solution.chip}: the model chain"
                f" disagrees with the solution's numbers: at (x, y) = ({x[i]}, {y[i]})"
                f" (astropy pixels) the model gives {name} = {g[i]!r}, the numbers"
                f" {e[i]!r}"
            )
    return solution
