"""Linear terms of Bellini et al. (2011), Sect. 5: chip[2] -> chip[1] and into the meta frame."""

from __future__ import annotations

import numpy as np
from astropy.modeling.models import AffineTransformation2D

from ..conventions import META_Y_OFFSET, POLY_CENTRE

__all__ = ["chip2_to_chip1", "to_meta"]

#: Normalisation of phx and phy: phx = (xc2 - 2048)/2048, phy = (yc2 - 1024)/2048. The paper
#: prints 4096 for phx; 2048 is what its own near-conformality (A ~ D, B ~ -C) and the
#: official STScI solution (0.03 px rms vs 1.8 px for 4096) support.
PHI_NORM: tuple[float, float] = (2048.0, 2048.0)


def chip2_to_chip1(dx: float, dy: float, A: float, B: float, C: float, D: float
                   ) -> AffineTransformation2D:
    """Return the map of chip[2]'s corrected frame into chip[1]'s (Table 3).

    ``xc1 = xc2 + dx + A phx + B phy``, ``yc1 = yc2 + dy + C phx + D phy`` with
    ``phx = (xc2 - 2048)/2048``, ``phy = (yc2 - 1024)/2048``; all in pixels, paper convention
    (centre of pixel (1, 1) at (0.5, 0.5)).
    """
    (cx, cy), (nx, ny) = POLY_CENTRE, PHI_NORM
    matrix = np.array([[1.0 + A / nx, B / ny], [C / nx, 1.0 + D / ny]])
    translation = np.array([dx - A * cx / nx - B * cy / ny, dy - C * cx / nx - D * cy / ny])
    return AffineTransformation2D(matrix=matrix, translation=translation, name="chip2_to_chip1")


def to_meta(scale: float, DX: float, DY: float) -> AffineTransformation2D:
    """Return the map of chip[1]'s corrected frame into the meta frame (Sect. 5.2-5.5).

    ``X = 2048 + SCALE (xc1 - 2048) + DX``, ``Y = 1024 + SCALE (yc1 - 1024) + DY + 200``;
    pixels, paper convention.
    """
    cx, cy = POLY_CENTRE
    matrix = np.array([[scale, 0.0], [0.0, scale]])
    translation = np.array([cx * (1.0 - scale) + DX, cy * (1.0 - scale) + DY + META_Y_OFFSET])
    return AffineTransformation2D(matrix=matrix, translation=translation, name="to_meta")
