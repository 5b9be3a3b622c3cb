"""Giving back the package's objects in a tree read with plain ``asdf.open``.

The fast path's own tags (``fused_chain``, ``fast_wcs``, ``grid_wcs``) and ``solution``
come back by themselves (:mod:`~wfc3gwcs.asdf.fused`). What no converter can restore, since
it holds no wfc3gwcs tag, is restored here: a portable file's chains (standard models only,
:mod:`~wfc3gwcs.asdf.portable_read`) and its Solution, and the plain chains and WCSs of
files written before the fast path had tags. :func:`wfc3gwcs.load` does the same for the
one object of a file it reads.
"""

from __future__ import annotations

from typing import Any

from ._tree import map_tree

__all__ = ["fast_path", "restore"]


def fast_path(obj: Any) -> Any:
    """Return ``obj`` (a tree) with every distortion chain fused and every WCS of
    :func:`wfc3gwcs.build_wcs` / :func:`wfc3gwcs.output_grid` made a ``FastWCS`` /
    ``GridWCS`` (recognised by structure, see :mod:`wfc3gwcs.asdf.fused`)."""
    from .fused import restore_fast_path_tree, restore_fast_path_wcs

    return map_tree(obj, wcs=restore_fast_path_wcs, model=restore_fast_path_tree)


def _exact(obj: Any) -> Any:
    from .portable_read import restore_exact

    return fast_path(restore_exact(obj))


def _portable_node(node: dict) -> dict | None:
    """A mapping holding ``wfc3gwcs_portable`` metadata (a portable file's root, or a copy
    of it) restored, its ``model`` the Solution the metadata describe, if any; None for
    any other mapping."""
    from astropy.modeling import Model

    from .portable_form import PORTABLE_KEY
    from .portable_read import portable_solution, restore_exact

    if PORTABLE_KEY not in node:
        return None
    out = {key: restore(value) for key, value in node.items() if key != "model"}
    if "model" in node:
        model = node["model"]
        solution = None
        if isinstance(model, Model):  # the Solution is checked against the exact chain,
            model = restore_exact(model)  # as load does (not the fused one)
            solution = portable_solution(model, node[PORTABLE_KEY])
        out["model"] = solution if solution is not None else restore(model)
    return {key: out[key] for key in node}  # the mapping's order


def restore(tree: Any) -> Any:
    """Return ``tree`` with the package's objects given back, at any depth.

    Parameters
    ----------
    tree : Any
        A tree read with ``asdf.open`` (``af.tree``, or any part of it): dicts, lists,
        models, WCSs.

    Returns
    -------
    Any
        The same tree (new dicts and lists) where each portable chain is the exact one it
        was written from (:func:`~wfc3gwcs.asdf.portable_read.restore_exact`), each
        distortion chain a ``FusedChain``, each WCS of ``build_wcs`` / ``output_grid`` a
        ``FastWCS`` / ``GridWCS``, and the ``model`` of a mapping holding
        ``wfc3gwcs_portable`` metadata of a Solution (what ``save(solution, path,
        portable=True)`` writes) that :class:`~wfc3gwcs.Solution`. Anything else is kept.

    Raises
    ------
    ValueError
        If portable Solution metadata do not match the chain next to them.
    """
    return map_tree(tree, wcs=_exact, model=_exact, mapping=_portable_node)
