"""Checks a reader applies that JSON schema cannot express; each error names the problem."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["check_finite_array", "check_increasing", "require_keys"]


def check_increasing(values: Any, what: str) -> np.ndarray:
    """Return ``values`` as a float array; raise ``ValueError`` unless finite and increasing."""
    arr = np.asarray(values, dtype=float)
    if arr.ndim != 1 or arr.size < 2:
        raise ValueError(f"{what} must be a 1-D list of at least 2 numbers, got {values!r}")
    bad = ~np.isfinite(arr)
    if bad.any():
        raise ValueError(f"{what} holds a non-finite value at index {int(np.argmax(bad))}:"
                         f" {arr.tolist()}")
    step = np.diff(arr)
    if np.any(step <= 0):
        i = int(np.argmax(step <= 0))
        raise ValueError(
            f"{what} must be strictly increasing (monotonic boundaries), but value {i + 1}"
            f" ({float(arr[i + 1])!r}) <= value {i} ({float(arr[i])!r}): {arr.tolist()}"
        )
    return arr


def check_finite_array(values: Any, what: str, shape: tuple[int, ...] | None = None
                       ) -> np.ndarray:
    """Return ``values`` as a float64 array; raise ``ValueError`` on wrong shape or NaN/inf."""
    arr = np.asarray(values)
    if not np.issubdtype(arr.dtype, np.number):
        raise ValueError(f"{what} must be numeric, got dtype {arr.dtype}")
    arr = np.array(arr, dtype=np.float64)
    if shape is not None and arr.shape != tuple(shape):
        raise ValueError(f"{what} has shape {list(arr.shape)}, but must have shape"
                         f" {list(shape)}")
    bad = ~np.isfinite(arr)
    if bad.any():
        where = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ValueError(f"{what} holds {int(bad.sum())} non-finite value(s) (NaN or inf),"
                         f" first at index {list(where)}: {float(arr[where])!r}")
    return arr


def require_keys(node: dict, keys: tuple[str, ...], where: str) -> None:
    """Raise ``ValueError`` naming the first of ``keys`` missing from ``node``."""
    for key in keys:
        if key not in node:
            raise ValueError(f"{where}: missing required {key!r}")


def refuse_legacy(tag: str, what: str) -> None:
    """Raise ``ValueError`` for a tag of wfc3gwcs 0.1 (the paper-as-printed form)."""
    raise ValueError(
        f"{what}: tag {tag.rsplit('/', 1)[-1]} was written by wfc3gwcs 0.1 in the"
        " paper-as-printed form (polynomial at the raw position with y~ = (y - 1024)/1024,"
        " table added in parallel, X = 2048 + SCALE (xc1 - 2048) + DX); its numbers do not"
        " mean the same with the released routine's formulas this version uses, so the file"
        " is not loaded. Re-create it with this version (e.g. wfc3gwcs.save of"
        " wfc3gwcs.bundled_solution(..., source='paper') for the printed numbers)."
    )
