"""Resampling at kernel speed: pixel maps for drizzle, output grids for reproject.

* :func:`pixel_map` -- drizzle's ``calc_pixmap`` layout, one compiled pass per point
  from a chip WCS to a TAN plane or another chip (:mod:`.pixel_map`);
* :func:`output_grid` -- a TAN sky grid as a gwcs WCS evaluated by compiled kernels,
  covering given WCSs or equal to an astropy TAN WCS (:mod:`.grid`).

Pixels are in the astropy convention (centre of the first pixel at 0) throughout.
"""

from __future__ import annotations

from .grid import GridWCS, grid_from_astropy, output_grid
from .pixel_map import pixel_map

__all__ = ["GridWCS", "grid_from_astropy", "output_grid", "pixel_map"]
