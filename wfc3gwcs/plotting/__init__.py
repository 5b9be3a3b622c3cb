"""Pictures of the solution and of a WCS (matplotlib).

* :func:`plot_distortion`: vector map of a component of the correction (like Fig. 1 of
  Bellini et al. 2011), with the lithographic lines drawn;
* :func:`plot_table`: the look-up-table values per cell, both coordinates;
* :func:`plot_pixel_area`: the pixel area map of both chips;
* :func:`plot_pointing_residuals`: our WCS against an ``_flt`` header's own WCS;
* :func:`plot_alignment_residuals`: residuals of :func:`wfc3gwcs.astrometry.align`.

Every function returns the ``matplotlib.figure.Figure``. Detector axes are in the
**paper's convention** (centre of pixel (1, 1) at (0.5, 0.5), so a chip spans 0..4096 x
0..2051), the convention of the paper's figures and of the lithographic lines; subtract
0.5 for astropy pixels. Chip[2] (UVIS1, SCI,2) is drawn above chip[1] (UVIS2, SCI,1), as on
the sky and in the paper.
"""

from __future__ import annotations

from .maps import (
    COMPONENTS,
    component_vectors,
    draw_lithographic_lines,
    plot_alignment_residuals,
    plot_distortion,
    plot_pixel_area,
    plot_pointing_residuals,
    plot_table,
    pointing_residuals,
)

__all__ = [
    "COMPONENTS",
    "component_vectors",
    "draw_lithographic_lines",
    "plot_alignment_residuals",
    "plot_distortion",
    "plot_pixel_area",
    "plot_pointing_residuals",
    "plot_table",
    "pointing_residuals",
]
