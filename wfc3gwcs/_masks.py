"""Masked inputs: split numpy masked arrays and astropy ``Masked`` arrays into data and mask,
and put the mask back on outputs. A leaf module (numpy only), used by the models, the
compiled pieces and the catalog functions.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["remask", "split_mask", "split_points", "unmask"]


def split_mask(a) -> tuple[Any, np.ndarray | None]:
    """``(data, mask)`` of a numpy masked array or an astropy ``Masked`` array (the data
    under the mask as they are), ``(a, None)`` for anything else."""
    if np.ma.isMaskedArray(a):
        return np.ma.getdata(a), np.ma.getmaskarray(a)
    if hasattr(a, "unmasked") and hasattr(a, "mask"):  # astropy.utils.masked.Masked
        return np.asarray(a.unmasked), np.asarray(a.mask, dtype=bool)
    return a, None


def split_points(a, b) -> tuple:
    """``(a, b, mask)``: the plain data of two inputs that may be masked (numpy or astropy
    ``Masked``) and their broadcast mask (None if neither is), each input split once."""
    (a, ma), (b, mb) = split_mask(a), split_mask(b)
    masks = [m for m in (ma, mb) if m is not None]
    if not masks:
        return a, b, None
    shape = np.broadcast_shapes(np.shape(a), np.shape(b))
    mask = np.zeros(shape, dtype=bool)
    for m in masks:
        mask |= np.broadcast_to(m, shape)
    return a, b, mask


def unmask(a, b, inside: tuple[float, float]):
    """``(mask, a, b)`` for a model's inputs: the masked points' broadcast mask (None if no
    input is masked) and the plain data with those points replaced by ``inside`` (a point
    of the model's domain), so that they are neither refused nor evaluated for real; put
    the mask back on the outputs with :func:`remask`."""
    a, b, mask = split_points(a, b)
    if mask is not None:
        a, b = np.broadcast_arrays(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
        a, b = np.where(mask, inside[0], a), np.where(mask, inside[1], b)
    return mask, a, b


def remask(mask, x, y):
    """``(x, y)`` masked where ``mask`` (from :func:`unmask`) is set, and NaN there too: a
    later step (e.g. astropy's affine models) may drop the mask."""
    if mask is None:
        return x, y
    x, y = np.where(mask, np.nan, x), np.where(mask, np.nan, y)
    return (np.ma.array(x, mask=mask, fill_value=np.nan),
            np.ma.array(y, mask=mask.copy(), fill_value=np.nan))
