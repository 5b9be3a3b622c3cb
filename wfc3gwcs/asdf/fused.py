"""The fast-path objects in ASDF: tags that bring them back on a plain ``asdf.open``.

A ``FusedChain`` is an astropy ``CompoundModel`` that evaluates with a compiled kernel; a
:class:`~wfc3gwcs.wcs.fastwcs.FastWCS` (:func:`wfc3gwcs.build_wcs`) and a
:class:`~wfc3gwcs.resample.grid.GridWCS` (:func:`wfc3gwcs.output_grid`) are ``gwcs.WCS``
objects evaluated by kernels. Each is written under a tag of its own that wraps the
standard object it is made of:

* ``fused_chain-1.0.0``: ``{kind, chain}``, ``chain`` the composable ``CompoundModel``
  (standard transform tags plus the package's look-up table and step inverses);
* ``fast_wcs-1.0.0`` / ``grid_wcs-1.0.0``: ``{wcs, wfc3gwcs_meta}``, ``wcs`` the plain
  ``gwcs.WCS`` of the same steps (gwcs's own tag), ``wfc3gwcs_meta`` the WCS's metadata
  (optional).

asdf converts the wrapped standard object first and hands it to the converter, which
fuses it again (:func:`~wfc3gwcs.fast.fused.fuse`, same sub-models, so bit-identical
values), wherever the node sits in a tree: ``asdf.open`` alone gives back the class that
was saved. A reader without wfc3gwcs sees a tagged mapping whose ``chain`` / ``wcs`` is
the ordinary astropy / gwcs object.

Files written before these tags hold the plain chain and WCS; :func:`restore_fast_path`,
:func:`restore_fast_path_tree` and :func:`restore_fast_path_wcs` (used by
:func:`wfc3gwcs.load`) recognise them by their structure (:mod:`wfc3gwcs.fast.layout`,
whatever their names) and fuse them too.
"""

from __future__ import annotations

from typing import Any

from asdf.extension import Converter

from .uris import TAG_URI_PREFIX

__all__ = [
    "FAST_WCS_TAG",
    "FUSED_CHAIN_TAG",
    "GRID_WCS_TAG",
    "FastWCSConverter",
    "FusedChainConverter",
    "plain",
    "plain_chain",
    "restore_fast_path",
    "restore_fast_path_tree",
    "restore_fast_path_wcs",
]

#: Tag of a ``FusedChain``: its kind and composable chain.
FUSED_CHAIN_TAG: str = f"{TAG_URI_PREFIX}fused_chain-1.0.0"
#: Tag of a ``FastWCS``: its plain ``gwcs.WCS`` and metadata.
FAST_WCS_TAG: str = f"{TAG_URI_PREFIX}fast_wcs-1.0.0"
#: Tag of a ``GridWCS``: its plain ``gwcs.WCS`` and metadata.
GRID_WCS_TAG: str = f"{TAG_URI_PREFIX}grid_wcs-1.0.0"

_META = "wfc3gwcs_meta"


class FusedChainConverter(Converter):
    """Write a ``FusedChain`` as ``{kind, chain}`` (tag ``fused_chain-1.0.0``) and fuse the
    chain again on reading."""

    tags = (FUSED_CHAIN_TAG,)
    types = ("wfc3gwcs.fast.fused.FusedChain",)

    def to_yaml_tree(self, obj, tag: str, ctx) -> dict[str, Any]:
        from ..fast.fused import unfuse

        # the chain keeps its inverse: a fused inverse is written under this tag too
        return {"kind": obj.kind, "chain": unfuse(obj)}

    def from_yaml_tree(self, node: dict[str, Any], tag: str, ctx):
        from ..fast.fused import fuse

        return fuse(node["kind"], node["chain"])


def plain(model):
    """Return the composable ``CompoundModel`` of ``model`` if it is fused, else ``model``."""
    from ..fast.fused import FusedChain, unfuse

    return unfuse(model) if isinstance(model, FusedChain) else model


def plain_chain(model):
    """Return ``model`` with it and its inverse unfused (standard and step tags only), as a
    solution document stores its chain."""
    from ..fast.fused import FusedChain, unfuse

    if not isinstance(model, FusedChain):
        return model
    chain = unfuse(model)
    if isinstance(model._user_inverse, FusedChain):
        chain.inverse = unfuse(model._user_inverse)
    return chain


def restore_fast_path(model):
    """Return ``model`` as a ``FusedChain`` if it has the layout of a distortion chain or
    of its inverse (:mod:`wfc3gwcs.fast.layout`), else ``model`` unchanged.

    Positions keep the chain's conventions (astropy pixels in, paper-convention meta
    frame out, or the reverse for an inverse).
    """
    from astropy.modeling import CompoundModel

    from ..fast.fused import FusedChain, fuse
    from ..fast.layout import forward_layout, inverse_layout

    if not isinstance(model, CompoundModel) or isinstance(model, FusedChain):
        return model
    if forward_layout(model) is not None:
        fused = fuse("distortion", model)
        if fused._user_inverse is not None:
            fused.inverse = restore_fast_path_tree(fused._user_inverse)
        return fused
    if inverse_layout(model) is not None:
        return fuse("distortion_inverse", model)
    return model


def restore_fast_path_tree(model):
    """Apply :func:`restore_fast_path` to ``model``, its sub-models and their inverses,
    rebuilding the compound models on the way only where something was fused (e.g. a
    WCS step ``subarray_shift | chain``)."""
    from astropy.modeling import CompoundModel, Model

    from ..fast.layout import rebuild

    if not isinstance(model, CompoundModel):
        return model
    fused = restore_fast_path(model)
    if fused is not model:
        return fused
    left = restore_fast_path_tree(model.left)
    right = restore_fast_path_tree(model.right) if isinstance(model.right, Model) else model.right
    new = model if left is model.left and right is model.right else rebuild(model, left, right)
    if model._user_inverse is not None:
        inverse = restore_fast_path_tree(model._user_inverse)
        if new is not model or inverse is not model._user_inverse:
            new.inverse = inverse
    return new


class FastWCSConverter(Converter):
    """Write a ``FastWCS`` or a ``GridWCS`` as ``{wcs, wfc3gwcs_meta}`` (tags
    ``fast_wcs-1.0.0`` / ``grid_wcs-1.0.0``), ``wcs`` the plain ``gwcs.WCS`` of the same
    steps, and make it that class again on reading."""

    tags = (FAST_WCS_TAG, GRID_WCS_TAG)
    types = ("wfc3gwcs.wcs.fastwcs.FastWCS", "wfc3gwcs.resample.grid.GridWCS")

    def select_tag(self, obj, tags, ctx) -> str:
        return GRID_WCS_TAG if type(obj).__name__ == "GridWCS" else FAST_WCS_TAG

    def to_yaml_tree(self, obj, tag: str, ctx) -> dict[str, Any]:
        from gwcs import WCS

        from ._tree import plain_meta

        plain_wcs = WCS(list(obj.pipeline), name=obj.name)
        plain_wcs.pixel_shape = obj.pixel_shape
        node: dict[str, Any] = {"wcs": plain_wcs}
        meta = getattr(obj, _META, None)
        if meta is not None:
            node[_META] = plain_meta(meta)
        return node

    def from_yaml_tree(self, node: dict[str, Any], tag: str, ctx):
        if tag == GRID_WCS_TAG:
            from ..resample.grid import GridWCS as cls
        else:
            from ..wcs.fastwcs import FastWCS as cls
        wcs = node["wcs"]
        fast = cls(list(wcs.pipeline), name=wcs.name)
        fast.pixel_shape = wcs.pixel_shape
        if node.get(_META) is not None:
            setattr(fast, _META, node[_META])
        return fast


def restore_fast_path_wcs(wcs):
    """Fuse the step transforms of a loaded ``gwcs.WCS`` (:func:`restore_fast_path_tree`)
    and, if its pipeline is the one :func:`wfc3gwcs.build_wcs` makes, return it as a
    ``FastWCS``; if it is the one of :func:`wfc3gwcs.output_grid`, as a ``GridWCS``."""
    from gwcs import WCS

    for step in wcs.pipeline:
        if step.transform is not None:
            step.transform = restore_fast_path_tree(step.transform)
    if type(wcs) is not WCS:
        return wcs
    try:
        from ..wcs.fastwcs import FastWCS
    except ImportError:  # pragma: no cover - a wfc3gwcs without the fast WCS
        return wcs
    fast = FastWCS(list(wcs.pipeline), name=wcs.name)
    fast.pixel_shape = wcs.pixel_shape
    if fast._fast_plan() is not None:
        return fast
    from ..resample.grid import GridWCS

    grid = GridWCS(list(wcs.pipeline), name=wcs.name)
    grid.pixel_shape = wcs.pixel_shape
    return grid if grid._fast_plan() is not None else wcs
