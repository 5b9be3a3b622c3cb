"""The kernels' forward parameter vector ``p``: its runs, stage by stage (a leaf).

The chain's stages -- how each is recognised, built and packed -- are declared in
:data:`wfc3gwcs.fast.layout.CHAIN`; each stage's runs of ``p`` are here, under its name,
in the chain's forward order (``layout`` reads them by name and refuses at import a
``CHAIN`` whose order differs). They sit in this leaf so that what runs single pieces
through the kernels (:mod:`wfc3gwcs.fast.pieces`, called by the models) needs nothing
that recognises models. The compiled kernels index ``p`` by these offsets, written out
as numbers (``tests/fast/test_layout.py`` holds them to :data:`SLOTS`).
"""

from __future__ import annotations

__all__ = ["N_PARAMS", "RUNS", "SLOTS"]

#: Each stage's runs of ``p`` (name, number of values), the stages in forward order.
RUNS: dict[str, tuple[tuple[str, int], ...]] = {
    "to_paper": (("to_paper", 2),),
    "table": (),
    "polynomial": (("poly_centre", 2), ("poly_scale", 2), ("poly_x", 10), ("poly_y", 10)),
    "chip_affine": (("chip_affine", 6),),
    "meta_affine": (("meta_affine", 6),),
}


def _slots() -> dict[str, slice]:
    out, at = {}, 0
    for runs in RUNS.values():
        for name, n in runs:
            out[name] = slice(at, at + n)
            at += n
    return out


#: Where each run of the kernels' forward vector ``p`` is, by its name.
SLOTS: dict[str, slice] = _slots()

#: Values in ``p``.
N_PARAMS: int = sum(n for runs in RUNS.values() for _, n in runs)
