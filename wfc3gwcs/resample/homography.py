"""Tangent plane to tangent plane: one 3 x 3 projective map (a homography).

A gnomonic (TAN) projection sends great circles to straight lines, so the map from one
TAN plane to another -- deproject, rotate the sphere, project -- is a projective map of
the plane: ``(x', y') = (h0 x + h1 y + h2, h3 x + h4 y + h5) / (h6 x + h7 y + h8)``.
Any affine map before it (pixels or the meta frame -> standard coordinates) and after it
(standard coordinates -> the target's pixels) folds into the same nine numbers, so the
whole ``meta -> target pixels`` of a pixel map costs two multiply-adds and a division a
point, with no trigonometry and no sky positions in between (the compiled kernels'
``FORWARD_PLANE`` mode, :func:`wfc3gwcs.fast.kernels._homography`). The third component
is the cosine of the distance to the target's tangent point (times a positive factor):
not positive means the point is on the far side, which TAN does not reach (NaN, as
wcslib gives).

Conventions: standard coordinates in radians (Calabretta & Greisen 2002: the native
direction of ``(x, y)`` is ``(-y, x, 1)`` in native Cartesian coordinates);
:class:`TanPlane` describes one side by the affine map from its plane coordinates to
standard coordinates and the rotation native -> celestial (ICRS Cartesian).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["TanPlane", "homography", "plane_of_astropy", "plane_of_vectors",
           "rotation_native_to_celestial"]

#: Native Cartesian direction (homogeneous) of standard coordinates ``(x, y, 1)``:
#: ``(-y, x, 1)``; its inverse takes a direction back to ``(x, y, w)``.
_TO_NATIVE = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
_FROM_NATIVE = _TO_NATIVE.T


def _rz(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotation_native_to_celestial(lon: float, lat: float, lon_pole: float) -> np.ndarray:
    """The rotation (3 x 3) taking native Cartesian directions to celestial ones for a
    zenithal projection whose tangent point is at ``(lon, lat)`` and whose celestial pole
    is at native longitude ``lon_pole`` (all radians): ``Rz(lon) B(lat) Rz(-lon_pole)``,
    Calabretta & Greisen (2002) eq. 2 in matrix form."""
    s, c = math.sin(lat), math.cos(lat)
    b = np.array([[-s, 0.0, c], [0.0, -1.0, 0.0], [c, 0.0, s]])
    return _rz(lon) @ b @ _rz(-lon_pole)


@dataclass(frozen=True)
class TanPlane:
    """One TAN plane: ``to_standard`` (3 x 3, affine: last row ``0 0 1``) maps its plane
    coordinates ``(x, y, 1)`` to standard coordinates (radians); ``rotation`` maps native
    directions to celestial ones."""

    to_standard: np.ndarray
    rotation: np.ndarray


def homography(source: TanPlane, target: TanPlane) -> np.ndarray:
    """The nine numbers (row-major) of the projective map from ``source``'s plane to
    ``target``'s: ``target.to_standard^-1 . from_native . R_t^T R_s . to_native .
    source.to_standard``. Its last row is the target-native height of the point's
    direction, positive on the near side (scaled by the source's factor, which is
    positive)."""
    inner = target.rotation.T @ source.rotation
    h = (np.linalg.inv(target.to_standard) @ _FROM_NATIVE @ inner @ _TO_NATIVE
         @ source.to_standard)
    return np.ascontiguousarray(h.ravel())


def plane_of_vectors(t: np.ndarray, s: np.ndarray) -> TanPlane:
    """The plane of the kernels' vectors: ``t`` (plane -> tangent plane: shift, scales,
    linear map, see :func:`wfc3gwcs.fast.kernels._meta_to_tan`) and ``s``
    (:func:`~wfc3gwcs.fast.kernels.sky_params`: tangent-plane units -> degrees, tangent
    point and native pole in radians). For a chip's WCS the plane is the meta frame
    (paper convention); for a :class:`~wfc3gwcs.resample.grid.GridWCS` the grid's pixels
    (astropy convention)."""
    t = np.asarray(t, dtype=float)
    shift = np.array([[t[2], 0.0, t[2] * t[0]], [0.0, t[3], t[3] * t[1]], [0.0, 0.0, 1.0]])
    linear = np.array([[t[4], t[5], t[8]], [t[6], t[7], t[9]], [0.0, 0.0, 1.0]])
    to_rad = np.diag([s[0] * math.pi / 180.0, s[1] * math.pi / 180.0, 1.0])
    return TanPlane(to_rad @ linear @ shift,
                    rotation_native_to_celestial(float(s[2]), float(s[3]), float(s[4])))


def plane_of_astropy(wcsprm) -> TanPlane:
    """The plane of an ``astropy.wcs.Wcsprm`` with a celestial TAN projection and two
    pixel axes (checked by the caller, after ``wcsprm.set()``): pixels in the astropy
    convention -> intermediate world (degrees, ``CDELT``/``PC`` or ``CD``, any axis
    order) -> standard coordinates."""
    lng, lat = wcsprm.lng, wcsprm.lat
    cd = np.asarray(wcsprm.get_pc(), dtype=float) * np.asarray(wcsprm.get_cdelt(),
                                                               dtype=float)[:, None]
    crpix = np.asarray(wcsprm.crpix, dtype=float) - 1.0  # FITS 1-based -> astropy
    affine = np.eye(3)
    affine[:2, :2] = cd
    affine[:2, 2] = -cd @ crpix
    pick = np.zeros((3, 3))
    pick[0, lng] = pick[1, lat] = math.pi / 180.0
    pick[2, 2] = 1.0
    crval = np.radians(np.asarray(wcsprm.crval, dtype=float))
    rotation = rotation_native_to_celestial(float(crval[lng]), float(crval[lat]),
                                            math.radians(float(wcsprm.lonpole)))
    return TanPlane(pick @ affine, rotation)
