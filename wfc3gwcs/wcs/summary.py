"""The whole chain on the bundled real header, as printed by ``wfc3gwcs demo``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from astropy.io import fits

from .fits import bundled_exposure_path, header_agreement, one_exposure_wcs

__all__ = ["exposure_demo", "exposure_demo_lines"]


def exposure_demo(path: str | None = None, *, step: int = 32) -> dict:
    """Run header -> pointing fit -> gwcs WCS -> sky on an exposure (default the bundled one).

    Returns a dict with the :class:`~wfc3gwcs.pointing.fit.PointingFit` (``"fit"``), the
    :class:`~wfc3gwcs.wcs.fits.ExposureWCS` (``"exposure"``), the per-chip agreement with
    the header's own WCS over a grid every ``step`` px (``"agreement"``: label ->
    ``(rms_px, max_px, n)``), the worst APE 14 round trip pixel -> world -> pixel
    (``"round_trip_px"``) and ORIENTAT of the first SCI extension (``"orientat"``).
    """
    path = path or bundled_exposure_path()
    exposure = one_exposure_wcs(path)
    agreement, round_trip = {}, 0.0
    for label, w in exposure.wcs.items():
        agreement[label] = header_agreement(w, path, label, step=step)
        ny, nx = exposure.chips[label].shape
        y, x = np.mgrid[0:ny:step, 0:nx:step].astype(float)
        xi, yi = w.world_to_pixel(w.pixel_to_world(x, y))
        round_trip = max(round_trip, float(np.max(np.abs(xi - x))), float(np.max(np.abs(yi - y))))
    first = next(iter(exposure.chips.values()))
    return {"fit": exposure.fit, "exposure": exposure, "agreement": agreement,
            "round_trip_px": round_trip, "orientat": first.orientat}


def exposure_demo_lines(path: str | None = None, *, step: int = 32) -> list[str]:
    """Return the lines ``wfc3gwcs demo`` prints for :func:`exposure_demo`."""
    d = exposure_demo(path, step=step)
    fit, exposure = d["fit"], d["exposure"]
    p = fit.pointing
    name = Path(exposure.source).name
    with fits.open(exposure.source) as hdulist:
        root = str(hdulist[0].header.get("ROOTNAME", "")).strip()
    if root:
        name = f"{name} = {root}"
    chips = ", ".join(f"{k} (chip[{c.chip}], CCDCHIP={c.ccdchip})"
                      for k, c in exposure.chips.items())
    first = next(iter(exposure.chips.values()))
    lines = [
        "",
        f"gwcs pipeline detector -> meta -> tangent -> world on a real header: {name}"
        f" ({first.filter}, VAFACTOR {first.vafactor:g}); {chips}",
        f"pointing fit (both chips jointly, {fit.n_points} grid points, scale"
        f" {'fixed' if fit.fixed_scale else 'free'}):",
        f"  tangent point  RA {p.ra:.7f}  Dec {p.dec:+.7f} deg  (meta reference"
        f" X, Y = {p.reference[0]:g}, {p.reference[1]:g})",
        f"  orientation    {p.orientation:.4f} deg (PA of meta +Y); ORIENTAT of SCI,1"
        f" {d['orientat']:.4f} deg",
        f"  scale          {fit.scale_mas:.5f} mas/px vs 39.773 x VAFACTOR ="
        f" {fit.nominal_scale_mas:.5f} (offset {fit.scale_offset:+.2e})",
        f"  residuals      rms {fit.rms_px:.4f} px, max {fit.max_px:.4f} px",
    ]
    for label, (rms, mx, n) in d["agreement"].items():
        lines.append(f"  vs header WCS  {label}: rms {rms:.4f} px, max {mx:.4f} px over {n}"
                     f" pixels (every {step} px)")
    lines.append(f"  APE 14 round trip pixel -> world -> pixel: max {d['round_trip_px']:.1e} px")
    return lines
