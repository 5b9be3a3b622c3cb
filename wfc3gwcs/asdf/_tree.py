"""What the writers and readers of an ASDF tree share: the one walk over a tree of
"Solution | WCS | Model | dict | list" (:func:`map_tree`, :func:`nodes`), the key an object
is saved under and metadata as plain YAML values. Used by :mod:`~wfc3gwcs.asdf.files`
(``save``/``load``), :mod:`~wfc3gwcs.asdf.portable_write`,
:mod:`~wfc3gwcs.asdf.portable_read` and :mod:`~wfc3gwcs.asdf.restore_tree`; imports none
of them (a leaf of ``wfc3gwcs.asdf``: the package's classes are imported when called).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

__all__ = ["key_for", "map_tree", "nodes", "plain_meta"]

_Map = Callable[[Any], Any]


def _keep(obj: Any) -> Any:
    return obj


def map_tree(obj: Any, *, solution: _Map | None = None, wcs: _Map | None = None,
             model: _Map | None = None, other: _Map = _keep,
             mapping: Callable[[dict], Any] | None = None) -> Any:
    """Return ``obj`` with each Solution, WCS and model in it replaced, at any depth.

    Dicts are rebuilt as dicts (same keys), lists as lists and tuples as tuples, each
    value mapped the same way; the first of these that matches a node applies.

    Parameters
    ----------
    obj : Any
        A tree: a :class:`~wfc3gwcs.solution.Solution`, a ``gwcs.WCS``, an astropy
        model, or a dict / list / tuple of such trees (or anything else).
    solution, wcs, model : callable, optional
        Applied to each Solution, ``gwcs.WCS`` (any subclass) and astropy model; None:
        the node is handed to ``other``.
    other : callable
        Applied to any other leaf (default: kept as is).
    mapping : callable, optional
        Called on each dict first; a result other than None replaces the dict (its values
        are then not walked).

    Returns
    -------
    Any
        The mapped tree.
    """
    from astropy.modeling import Model
    from gwcs import WCS

    from ..solution import Solution

    def walk(node: Any) -> Any:
        if isinstance(node, Solution):
            return (solution or other)(node)
        if isinstance(node, WCS):
            return (wcs or other)(node)
        if isinstance(node, Model):
            return (model or other)(node)
        if isinstance(node, dict):
            if mapping is not None:
                replaced = mapping(node)
                if replaced is not None:
                    return replaced
            return {key: walk(value) for key, value in node.items()}
        if isinstance(node, list):
            return [walk(value) for value in node]
        if isinstance(node, tuple):
            return tuple(walk(value) for value in node)
        return other(node)

    return walk(obj)


def nodes(obj: Any) -> Iterator[Any]:
    """Yield ``obj`` and, at any depth, every value of its dicts and item of its lists and
    tuples (pre-order; the containers themselves included)."""
    yield obj
    if isinstance(obj, dict):
        for value in obj.values():
            yield from nodes(value)
    elif isinstance(obj, (list, tuple)):
        for value in obj:
            yield from nodes(value)


def key_for(obj: Any) -> str:
    """The tree key ``obj`` is saved under (``"solution"``, ``"wcs"`` or ``"model"``).

    Raises
    ------
    TypeError
        If ``obj`` is none of a Solution, a gwcs.WCS, a model or a mapping of WCSs or of
        models, naming its type.
    """
    from astropy.modeling import Model
    from gwcs import WCS

    from ..solution import Solution

    if isinstance(obj, dict) and obj:  # e.g. ``ExposureWCS.wcs``: {"SCI,1": WCS, ...}
        for key, kind in (("wcs", WCS), ("model", Model)):
            if all(isinstance(value, kind) for value in obj.values()):
                return key
    if isinstance(obj, Solution):
        return "solution"
    if isinstance(obj, WCS):
        return "wcs"
    if isinstance(obj, Model):
        return "model"
    raise TypeError(
        f"cannot save a {type(obj).__name__}: expected a wfc3gwcs Solution, a gwcs.WCS or an"
        " astropy.modeling Model (or a mapping of WCSs or of models)"
    )


def plain_meta(value: Any) -> Any:
    """``value`` as plain YAML types (dicts, lists, str, float, int, bool, None)."""
    if isinstance(value, dict):
        return {str(k): plain_meta(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain_meta(v) for v in value]
    if isinstance(value, (np.generic, np.ndarray)):
        return plain_meta(value.tolist())
    if value is None or isinstance(value, (str, bool, int, float)):
        return value
    return str(value)
