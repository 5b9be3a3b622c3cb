"""Writing fast-path objects: the composable chain (and the plain WCS) is what is stored.

A ``FusedChain`` is an astropy ``CompoundModel`` that evaluates with a compiled kernel. ASDF
stores its composable chain with the standard transform tags (``compose``, ``shift``,
``polynomial``, ...), so the file is the same as for the plain chain and readers without
wfc3gwcs see standard transforms. This converter has no tag of its own: ``select_tag``
returns None and ``to_yaml_tree`` hands asdf the plain ``CompoundModel``
(:func:`~wfc3gwcs.fast.unfuse`), which asdf-astropy's compound converter writes.

On reading, :func:`refuse` turns a chain built by :func:`wfc3gwcs.solution_model`
(recognised by its name ``wfc3uvis_<filter>_chip<n>``, or ``..._inverse`` for its
inverse, wherever it sits in a tree) back into a ``FusedChain``, so a loaded model is again what
``distortion_model`` returns and evaluates bit-identically to the saved one.

The same holds for :class:`~wfc3gwcs.wcs.fastwcs.FastWCS` (a ``gwcs.WCS`` evaluated by one
kernel per direction): it is written as a plain ``gwcs.WCS`` (gwcs's own tag) and
:func:`refuse_wcs` makes it a ``FastWCS`` again on reading when its pipeline is the one
:func:`wfc3gwcs.build_wcs` makes.
"""

from __future__ import annotations

import re
from typing import Any

from asdf.extension import Converter

__all__ = [
    "CHAIN_NAME",
    "FastWCSConverter",
    "FusedChainConverter",
    "plain",
    "refuse",
    "refuse_tree",
    "refuse_wcs",
]

#: Name that :func:`wfc3gwcs.solution_model` gives its chain.
CHAIN_NAME = re.compile(r"wfc3uvis_[a-z0-9]+_chip[12]")


class FusedChainConverter(Converter):
    """Write a ``FusedChain`` as its plain ``CompoundModel`` (standard tags only)."""

    tags: tuple[str, ...] = ()
    types = ("wfc3gwcs.fast.fused.FusedChain",)

    def select_tag(self, obj, tags, ctx) -> None:
        return None  # defer: to_yaml_tree returns an object another converter handles

    def to_yaml_tree(self, obj, tag, ctx) -> Any:
        from ..fast.fused import unfuse

        plain_chain = unfuse(obj)
        inverse = obj._user_inverse
        if inverse is not None and type(inverse).__name__ == "FusedChain":
            plain_chain.inverse = unfuse(inverse)
        return plain_chain

    def from_yaml_tree(self, node, tag, ctx):  # pragma: no cover - never has a tag
        raise NotImplementedError("FusedChain has no tag of its own")


def plain(model):
    """Return the composable ``CompoundModel`` of ``model`` if it is fused, else ``model``."""
    if type(model).__name__ != "FusedChain":
        return model
    from ..fast.fused import unfuse

    return unfuse(model)


def refuse(model):
    """Return ``model`` as a ``FusedChain`` if it is a chain of :func:`solution_model`
    (or the inverse of one).

    Anything else (other models, chains whose structure the fused kernel does not know)
    is returned unchanged. Positions keep the chain's conventions (astropy pixels in,
    paper-convention meta frame out).
    """
    from astropy.modeling import CompoundModel

    if type(model) is not CompoundModel:
        return model
    name = model.name or ""
    is_inverse = name.endswith("_inverse")
    if not CHAIN_NAME.fullmatch(name.removesuffix("_inverse")):
        return model
    try:
        from ..fast.fused import fuse
    except ImportError:  # pragma: no cover - a wfc3gwcs without the fast path
        return model
    if is_inverse:
        return _checked_fuse(fuse, "distortion_inverse", model)
    fused = _checked_fuse(fuse, "distortion", model)
    inverse = model._user_inverse
    if fused is not model and type(inverse) is CompoundModel and (
            inverse.name == f"{name}_inverse"):
        fused.inverse = _checked_fuse(fuse, "distortion_inverse", inverse)
    return fused


#: Probe points: astropy pixels for a forward chain, meta (X, Y) for an inverse (one
#: of the two is on chip 1's part of the meta frame, the other on chip 2's).
_PROBES = {"distortion": ((2047.5, 1023.5), (10.0, 2040.0)),
           "distortion_inverse": ((2048.5, 1224.5), (2048.5, 3297.5))}


def _checked_fuse(fuse, kind: str, model):
    """``fuse(kind, model)`` if the fused kernel reproduces ``model`` (to 1e-6 px, NaN
    where it gives NaN) on the probe points, at least one of them finite; else ``model``
    unchanged."""
    import numpy as np

    try:
        fused = fuse(kind, model)
    except (KeyError, IndexError, ValueError, TypeError):
        return model
    agreed = 0
    for x, y in _PROBES[kind]:
        try:
            expected = model(x, y)
        except ValueError:  # off the chip: this probe says nothing
            continue
        try:
            got = fused(x, y)
        except Exception:  # not the structure the kernel expects
            return model
        if not np.allclose(got, expected, rtol=0.0, atol=1e-6, equal_nan=True):
            return model
        agreed += bool(np.all(np.isfinite(expected)))
    return fused if agreed else model


def refuse_tree(model):
    """Apply :func:`refuse` to ``model``, its sub-models and their inverses, rebuilding
    the compound models on the way only where something was fused (e.g. a WCS step
    ``subarray_shift | chain``)."""
    from astropy.modeling import CompoundModel, Model

    if not isinstance(model, CompoundModel):
        return model
    fused = refuse(model)
    if fused is not model:
        return fused
    left = refuse_tree(model.left)
    right = refuse_tree(model.right) if isinstance(model.right, Model) else model.right
    if left is model.left and right is model.right:
        new = model
    else:
        new = CompoundModel(model.op, left, right, name=model.name)
        new.inputs, new.outputs = model.inputs, model.outputs
        if model._user_bounding_box is not None:
            new.bounding_box = model.bounding_box
    if model._user_inverse is not None:
        inverse = refuse_tree(model._user_inverse)
        if new is not model or inverse is not model._user_inverse:
            new.inverse = inverse
    return new


class FastWCSConverter(Converter):
    """Write a ``FastWCS`` as the plain ``gwcs.WCS`` of the same steps (gwcs's tag)."""

    tags: tuple[str, ...] = ()
    types = ("wfc3gwcs.wcs.fastwcs.FastWCS",)

    def select_tag(self, obj, tags, ctx) -> None:
        return None

    def to_yaml_tree(self, obj, tag, ctx) -> Any:
        from gwcs import WCS

        plain_wcs = WCS(list(obj.pipeline), name=obj.name)
        plain_wcs.pixel_shape = obj.pixel_shape
        return plain_wcs

    def from_yaml_tree(self, node, tag, ctx):  # pragma: no cover - never has a tag
        raise NotImplementedError("FastWCS has no tag of its own")


def refuse_wcs(wcs):
    """Fuse the step transforms of a loaded ``gwcs.WCS`` (:func:`refuse_tree`) and, if its
    pipeline is the one :func:`wfc3gwcs.build_wcs` makes, return it as a ``FastWCS``."""
    from gwcs import WCS

    for step in wcs.pipeline:
        if step.transform is not None:
            step.transform = refuse_tree(step.transform)
    if type(wcs) is not WCS:
        return wcs
    try:
        from ..wcs.fastwcs import FastWCS
    except ImportError:  # pragma: no cover - a wfc3gwcs without the fast WCS
        return wcs
    fast = FastWCS(list(wcs.pipeline), name=wcs.name)
    fast.pixel_shape = wcs.pixel_shape
    plan = getattr(fast, "_fast_plan", None)
    return fast if plan is not None and plan() is not None else wcs
