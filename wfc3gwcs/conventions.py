"""Pixel conventions and detector constants shared by every module.

Three pixel conventions meet in this package:

* **astropy/gwcs** (``origin=0``): the centre of the first pixel is at 0.
* **paper** (Bellini et al. 2011): the centre of pixel (1, 1) is at (0.5, 0.5), so the
  chip spans 0 .. 4096 in x and 0 .. 2051 in y (pixel edges).
* **FITS** (``origin=1``): the centre of the first pixel is at 1.

``paper = astropy + 0.5 = FITS - 0.5``.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

#: Full-chip size in pixels (nx, ny) of a WFC3/UVIS CCD.
CHIP_SHAPE_XY: tuple[int, int] = (4096, 2051)

#: Offset to add to an astropy (0-based) position to get the paper's position.
PAPER_MINUS_ASTROPY: float = 0.5

#: Centre of the normalised polynomial, paper convention (x, y): the released routine's
#: (2048, 1025), so that each coefficient is the term's largest contribution over the chip.
POLY_CENTRE: tuple[float, float] = (2048.0, 1025.0)

#: Normalisation radii of the polynomial, x~ = (x - 2048)/2048, y~ = (y - 1025)/1025,
#: evaluated at the table-corrected position (released routine).
POLY_NORM: tuple[float, float] = (2048.0, 1025.0)

#: Centre of phx, phy in the chip[2] -> chip[1] map, paper convention (x, y).
PHI_CENTRE: tuple[float, float] = (2048.0, 1024.0)

#: Normalisation of phx = (xc2 - 2048)/2048 and phy = (yc2 - 1024)/2048 (released routine;
#: the paper prints 4096 for phx).
PHI_NORM: tuple[float, float] = (2048.0, 2048.0)

#: Centre about which the meta frame is scaled: X = 2048 + (xc1 + DX - 2048)/SCALE,
#: Y = 2048 + (yc1 + DY - 2048)/SCALE + 200 (released routine), paper convention.
META_CENTRE: tuple[float, float] = (2048.0, 2048.0)

#: Plate scale of the meta frame (Sect. 5.4), milliarcseconds per pixel.
PLATE_SCALE_MAS: float = 39.773

#: Offset added to the meta frame in y (Sect. 5.5), pixels.
META_Y_OFFSET: float = 200.0

#: Chip domain in the paper's convention: ((x_min, x_max), (y_min, y_max)), pixel edges.
PAPER_DOMAIN: tuple[tuple[float, float], tuple[float, float]] = (
    (0.0, float(CHIP_SHAPE_XY[0])),
    (0.0, float(CHIP_SHAPE_XY[1])),
)

#: A pixel convention: 0 (astropy/gwcs), 1 (FITS) or "paper" (Bellini et al.). The
#: strings "0" and "1" are accepted too (what a command line gives).
Origin = Literal[0, 1, "paper"]
#: The conventions as the command line spells them (``--origin``).
ORIGINS: tuple[str, ...] = ("0", "1", "paper")

_TO_PAPER = {"0": 0.5, "1": -0.5, "paper": 0.0}


def to_paper_offset(origin: Origin | str | int) -> float:
    """Return the offset that converts positions in ``origin`` to the paper's convention.

    Parameters
    ----------
    origin : {0, 1, "paper"} (or the strings "0", "1")
        0: astropy/gwcs (centre of first pixel at 0); 1: FITS (centre at 1);
        ``"paper"``: Bellini et al. (centre of first pixel at 0.5).

    Returns
    -------
    float
        ``paper = position + offset``.
    """
    key = str(origin)
    if isinstance(origin, bool) or key not in _TO_PAPER:
        raise ValueError(f"origin must be one of {ORIGINS}, got {origin!r}")
    return _TO_PAPER[key]


def check_finite(*arrays: np.ndarray, names: tuple[str, ...] = ("x", "y")) -> None:
    """Raise ``ValueError`` naming the first non-finite value among ``arrays``."""
    for name, arr in zip(names, arrays, strict=False):
        arr = np.asarray(arr)
        bad = ~np.isfinite(arr)
        if bad.any():
            idx = np.argwhere(bad)[0] if arr.ndim else ()
            where = tuple(int(i) for i in idx)
            raise ValueError(
                f"non-finite input {name}={arr[tuple(idx)]!r} at index {where}"
                f" ({int(bad.sum())} non-finite value(s) in all); positions must be finite"
            )
