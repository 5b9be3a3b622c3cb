"""The pointing of an exposure: where the meta frame lands on the sky.

A :class:`Pointing` fixes the 4-parameter conformal map from the meta frame onto the
tangent plane (reference point -> tangent point, orientation, scale) plus the exposure's
velocity-aberration factor. It is a plain value object; :mod:`wfc3gwcs.pointing.fit` solves
for one from a header's own WCS.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..conventions import PLATE_SCALE_MAS

__all__ = ["REFERENCE_META", "Pointing"]

#: Default meta-frame reference point (X, Y), paper convention: near the middle of the
#: two-chip footprint (chip[1]'s centre is at Y = 1224, chip[2]'s at Y ~ 3297).
REFERENCE_META: tuple[float, float] = (2048.0, 2260.0)


@dataclass(frozen=True)
class Pointing:
    """Tangent point, orientation and scale of the meta frame on the sky.

    The meta frame maps onto standard coordinates (arcsec) as::

        (u, v) = (X - X0, Y - Y0) * nominal_scale
        xi  = scale_ratio * (-cos(t) u + sin(t) v)
        eta = scale_ratio * ( sin(t) u + cos(t) v)

    with ``(X0, Y0) = reference`` (meta pixels, paper convention), ``t = orientation`` and
    ``nominal_scale = 39.773 mas x vafactor`` (arcsec per meta pixel). The map has the
    parity of the sky as seen by HST (``det < 0``): meta +Y points at position angle
    ``orientation`` (east of north) and meta +X at ``orientation + 90`` deg - 180, i.e.
    towards west when ``orientation = 0``.

    Parameters
    ----------
    ra, dec : float
        ICRS tangent point in degrees: the sky position of the meta ``reference``.
    orientation : float
        Position angle of meta +Y at the tangent point, degrees east of north.
    vafactor : float
        Velocity-aberration plate-scale factor (header VAFACTOR), dimensionless.
    scale_ratio : float
        Fitted scale over ``nominal_scale`` (1 = exactly 39.773 mas/pixel x VAFACTOR).
    reference : (float, float)
        Meta-frame reference point ``(X0, Y0)``, pixels, paper convention.
    """

    ra: float
    dec: float
    orientation: float = 0.0
    vafactor: float = 1.0
    scale_ratio: float = 1.0
    reference: tuple[float, float] = REFERENCE_META

    def __post_init__(self) -> None:
        values = {"ra": self.ra, "dec": self.dec, "orientation": self.orientation,
                  "vafactor": self.vafactor, "scale_ratio": self.scale_ratio}
        for name, value in values.items():
            if not math.isfinite(float(value)):
                raise ValueError(f"Pointing.{name} must be finite, got {value!r}")
        if not -90.0 <= float(self.dec) <= 90.0:
            raise ValueError(f"Pointing.dec must be within [-90, 90] deg, got {self.dec!r}")
        if self.vafactor <= 0 or self.scale_ratio <= 0:
            raise ValueError("Pointing.vafactor and Pointing.scale_ratio must be > 0, got"
                             f" {self.vafactor!r} and {self.scale_ratio!r}")
        ref = tuple(float(r) for r in self.reference)
        if len(ref) != 2 or not all(math.isfinite(r) for r in ref):
            raise ValueError(f"Pointing.reference must be two finite numbers, got {ref!r}")
        object.__setattr__(self, "reference", ref)
        object.__setattr__(self, "ra", float(self.ra) % 360.0)
        object.__setattr__(self, "orientation", float(self.orientation) % 360.0)

    @property
    def nominal_scale(self) -> float:
        """39.773 mas x VAFACTOR, in arcsec per meta pixel."""
        return PLATE_SCALE_MAS * 1e-3 * self.vafactor

    @property
    def scale(self) -> float:
        """The scale of this pointing, arcsec per meta pixel."""
        return self.nominal_scale * self.scale_ratio

    def rotation_matrix(self) -> np.ndarray:
        """Return ``scale_ratio`` x the parity-flipped rotation (dimensionless, 2 x 2)."""
        t = math.radians(self.orientation)
        c, s = math.cos(t), math.sin(t)
        return self.scale_ratio * np.array([[-c, s], [s, c]])

    def replace(self, **changes) -> Pointing:
        """Return a copy with ``changes`` applied."""
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict:
        """Return the fields as plain Python numbers (for ASDF/YAML/JSON)."""
        return {"ra": self.ra, "dec": self.dec, "orientation": self.orientation,
                "vafactor": self.vafactor, "scale_ratio": self.scale_ratio,
                "reference": list(self.reference)}
