"""Linear terms of Bellini et al. (2011), Sect. 5, as the released routine applies them:
chip[2] -> chip[1] and into the meta frame."""

from __future__ import annotations

import numpy as np
from astropy.modeling.models import AffineTransformation2D

from ..conventions import META_CENTRE, META_Y_OFFSET, PHI_CENTRE, PHI_NORM

__all__ = ["PHI_NORM", "chip2_to_chip1", "to_meta"]


def chip2_to_chip1(dx: float, dy: float, A: float, B: float, C: float, D: float
                   ) -> AffineTransformation2D:
    """Return the map of chip[2]'s corrected frame into chip[1]'s (Table 3).

    ``xc1 = xc2 + dx + A phx + B phy``, ``yc1 = yc2 + dy + C phx + D phy`` with
    ``phx = (xc2 - 2048)/2048``, ``phy = (yc2 - 1024)/2048``; all in pixels, paper convention
    (centre of pixel (1, 1) at (0.5, 0.5)).
    """
    (cx, cy), (nx, ny) = PHI_CENTRE, PHI_NORM
    matrix = np.array([[1.0 + A / nx, B / ny], [C / nx, 1.0 + D / ny]])
    translation = np.array([dx - A * cx / nx - B * cy / ny, dy - C * cx / nx - D * cy / ny])
    return AffineTransformation2D(matrix=matrix, translation=translation, name="chip2_to_chip1")


def to_meta(scale: float, DX: float, DY: float) -> AffineTransformation2D:
    """Return the map of chip[1]'s corrected frame into the meta frame (Sect. 5.2-5.5).

    As in the released routine: ``X = 2048 + (xc1 + DX - 2048)/SCALE``,
    ``Y = 2048 + (yc1 + DY - 2048)/SCALE + 200``; pixels, paper convention.
    """
    cx, cy = META_CENTRE
    k = 1.0 / scale
    matrix = np.array([[k, 0.0], [0.0, k]])
    translation = np.array([cx + (DX - cx) * k, cy + (DY - cy) * k + META_Y_OFFSET])
    return AffineTransformation2D(matrix=matrix, translation=translation, name="to_meta")
