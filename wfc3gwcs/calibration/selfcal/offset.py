"""Meta-frame offsets between filters from undithered exposure pairs (Sect. 5.3)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from astropy.table import Table

from ...conventions import to_paper_offset
from ...solution import Solution
from ..correction import Correction

__all__ = ["filter_offset"]


def _meta_positions(table: Table, sols: Mapping[int, Solution], offset: float):
    from ...distortion import chip_to_meta_model

    out = []
    for c in (1, 2):
        t = table[np.asarray(table["chip"]) == c]
        if not len(t) or c not in sols:
            continue
        x = np.asarray(t["x"], dtype=float) + offset
        y = np.asarray(t["y"], dtype=float) + offset
        X, Y = chip_to_meta_model(sols[c])(*Correction(sols[c]).corrected(x, y))
        out.append((np.asarray(t["star"]), X, Y))
    return (np.concatenate([o[0] for o in out]), np.concatenate([o[1] for o in out]),
            np.concatenate([o[2] for o in out]))


def filter_offset(pairs: Sequence[tuple[Table, Table]],
                  solutions: Mapping[int, Solution],
                  reference: Mapping[int, Solution], *, origin: str | int = "0",
                  clip: float = 3.0) -> tuple[float, float]:
    """Meta-frame offset ``(DX, DY)`` of a filter relative to a reference filter (Sect. 5.3).

    Parameters
    ----------
    pairs : sequence of (Table, Table)
        Consecutive exposures with no commanded offset between them: the first of each pair
        in this filter, the second in the reference filter; columns ``x, y, chip, star``
        (positions in the ``origin`` convention). Stars are matched by ``star``.
    solutions, reference : dict {chip: Solution}
        This filter's solution (its current ``DX, DY`` are the starting point) and the
        reference filter's.
    origin : {"0", "1", "paper"}
        Pixel convention of the catalogs.
    clip : float
        Differences beyond ``clip`` robust sigma from the median are ignored.

    Returns
    -------
    (float, float)
        ``DX, DY`` for this filter such that a star observed through both filters without a
        dither gets the same meta-frame position (paper convention), i.e. the current values
        plus ``SCALE`` times the clipped mean difference reference - this over all pairs
        (``DX, DY`` are added before the division by ``SCALE``).
    """
    offset = to_paper_offset(origin)
    diffs = []
    for this, ref in pairs:
        ia, Xa, Ya = _meta_positions(this, solutions, offset)
        ib, Xb, Yb = _meta_positions(ref, reference, offset)
        _, ka, kb = np.intersect1d(ia, ib, return_indices=True)
        if ka.size:
            diffs.append(np.stack([Xb[kb] - Xa[ka], Yb[kb] - Ya[ka]], axis=1))
    if not diffs:
        raise ValueError("the exposure pairs share no stars")
    d = np.concatenate(diffs)
    med = np.median(d, axis=0)
    sig = 1.4826 * np.median(np.abs(d - med), axis=0)
    keep = np.all(np.abs(d - med) <= clip * np.maximum(sig, 1e-6), axis=1)
    shift = d[keep].mean(axis=0)
    lin = next(iter(solutions.values())).linear
    return float(lin.DX + lin.scale * shift[0]), float(lin.DY + lin.scale * shift[1])
