"""Coordinate frames of the WFC3/UVIS pipeline ``detector -> meta -> tangent -> world``.

Each builder returns a new frame; names are fixed so that steps can be looked up by name
(``wcs.get_transform("detector", "meta")``).

* ``detector``: image pixels in the astropy/gwcs convention (centre of the first pixel of
  the *image*, subarray or full chip, at 0).
* ``meta``: the distortion-free meta frame of Bellini et al. (2011), Sect. 5, in pixels and
  in the paper's convention (centre of full-chip pixel (1, 1) of chip[1] at (0.5, 0.5);
  Y includes the +200 offset of Sect. 5.5).
* ``tangent``: standard coordinates (xi towards east, eta towards north) in arcsec on the
  plane tangent to the sky at the pointing's tangent point.
* ``world``: ICRS right ascension and declination in degrees.
"""

from __future__ import annotations

import astropy.units as u
from astropy.coordinates import ICRS
from gwcs import coordinate_frames as cf

__all__ = ["FRAME_NAMES", "detector_frame", "meta_frame", "tangent_frame", "world_frame"]

#: Frame names in pipeline order.
FRAME_NAMES: tuple[str, ...] = ("detector", "meta", "tangent", "world")


def detector_frame() -> cf.Frame2D:
    """Return the ``detector`` frame: image pixels ``(x, y)``, 0-based (astropy/gwcs)."""
    return cf.Frame2D(name="detector", axes_names=("x", "y"), unit=(u.pix, u.pix))


def meta_frame() -> cf.Frame2D:
    """Return the ``meta`` frame: Bellini et al. (2011) meta ``(X, Y)``, paper convention."""
    return cf.Frame2D(name="meta", axes_names=("X", "Y"), unit=(u.pix, u.pix))


def tangent_frame() -> cf.Frame2D:
    """Return the ``tangent`` frame: standard coordinates ``(xi, eta)`` in arcsec."""
    return cf.Frame2D(name="tangent", axes_names=("xi", "eta"), unit=(u.arcsec, u.arcsec))


def world_frame() -> cf.CelestialFrame:
    """Return the ``world`` frame: ICRS ``(ra, dec)`` in degrees, axes named "RA" and "Dec".

    The names are what WCSAxes writes on the axes (gwcs's default is "lon"/"lat").
    """
    return cf.CelestialFrame(reference_frame=ICRS(), name="world", axes_names=("RA", "Dec"),
                             unit=(u.deg, u.deg))
