"""What the writers of an ASDF tree share: the key an object is saved under and metadata as
plain YAML values. Used by :mod:`~wfc3gwcs.asdf.files` (``save``/``load``) and
:mod:`~wfc3gwcs.asdf.portable_write`; imports neither (a leaf of ``wfc3gwcs.asdf``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["key_for", "plain_meta"]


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
