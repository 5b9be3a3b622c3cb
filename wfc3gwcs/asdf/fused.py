"""Writing fast-path objects: the composable chain (and the plain WCS) is what is stored.

A ``FusedChain`` is an astropy ``CompoundModel`` that evaluates with a compiled kernel. ASDF
stores its composable chain with the standard transform tags (``compose``, ``shift``,
``polynomial``, ...) plus the package's look-up table and step inverses, so the file is
the same as for the plain chain. This converter has no tag of its own: ``select_tag``
returns None and ``to_yaml_tree`` hands asdf the plain ``CompoundModel``
(:func:`~wfc3gwcs.fast.unfuse`), which asdf-astropy's compound converter writes.

On reading, :func:`restore_fast_path` turns a chain with the layout of
:mod:`wfc3gwcs.fast.layout` (recognised by its structure and types, whatever its name,
wherever it sits in a tree) back into a ``FusedChain``, so a loaded model is again what
``distortion_model`` returns and evaluates bit-identically to the saved one.

The same holds for :class:`~wfc3gwcs.wcs.fastwcs.FastWCS` (a ``gwcs.WCS`` evaluated by one
kernel per direction): it is written as a plain ``gwcs.WCS`` (gwcs's own tag) and
:func:`restore_fast_path_wcs` makes it a ``FastWCS`` again on reading when its pipeline is
the one :func:`wfc3gwcs.build_wcs` makes; likewise a sky grid of
:func:`wfc3gwcs.output_grid` (``GridWCS``).
"""

from __future__ import annotations

from typing import Any

from asdf.extension import Converter

__all__ = [
    "FastWCSConverter",
    "FusedChainConverter",
    "plain",
    "restore_fast_path",
    "restore_fast_path_tree",
    "restore_fast_path_wcs",
]


class FusedChainConverter(Converter):
    """Write a ``FusedChain`` as its plain ``CompoundModel`` (no tag of its own)."""

    tags: tuple[str, ...] = ()
    types = ("wfc3gwcs.fast.fused.FusedChain",)

    def select_tag(self, obj, tags, ctx) -> None:
        return None  # defer: to_yaml_tree returns an object another converter handles

    def to_yaml_tree(self, obj, tag, ctx) -> Any:
        from ..fast.fused import FusedChain, unfuse

        plain_chain = unfuse(obj)
        if isinstance(obj._user_inverse, FusedChain):
            plain_chain.inverse = unfuse(obj._user_inverse)
        return plain_chain

    def from_yaml_tree(self, node, tag, ctx):  # pragma: no cover - never has a tag
        raise NotImplementedError("FusedChain has no tag of its own")


def plain(model):
    """Return the composable ``CompoundModel`` of ``model`` if it is fused, else ``model``."""
    from ..fast.fused import FusedChain, unfuse

    return unfuse(model) if isinstance(model, FusedChain) else model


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
    """Write a ``FastWCS`` or a ``GridWCS`` as the plain ``gwcs.WCS`` of the same steps
    (gwcs's tag)."""

    tags: tuple[str, ...] = ()
    types = ("wfc3gwcs.wcs.fastwcs.FastWCS", "wfc3gwcs.resample.grid.GridWCS")

    def select_tag(self, obj, tags, ctx) -> None:
        return None

    def to_yaml_tree(self, obj, tag, ctx) -> Any:
        from gwcs import WCS

        plain_wcs = WCS(list(obj.pipeline), name=obj.name)
        plain_wcs.pixel_shape = obj.pixel_shape
        return plain_wcs

    def from_yaml_tree(self, node, tag, ctx):  # pragma: no cover - never has a tag
        raise NotImplementedError("FastWCS has no tag of its own")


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
