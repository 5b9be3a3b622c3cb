"""Least-squares fit of a :class:`~wfc3gwcs.pointing.pointing.Pointing` to known sky positions.

Given meta-frame positions ``(X, Y)`` (paper convention) and their sky positions (from a
header's own WCS, say) on one or both chips, solve the 4-parameter conformal map of the
meta frame onto the tangent plane: tangent point (the shift), orientation and scale, or
with ``fix_scale`` only shift and orientation at 39.773 mas/pixel x VAFACTOR.

The fit is linear in the tangent plane for a given tangent point; the tangent point is
then moved to the fitted position of the reference point and the fit repeated until the
move is below 1e-9 arcsec (two or three passes). Residuals are measured on the final
tangent plane and converted to pixels with the fitted scale.
"""

from __future__ import annotations

import logging
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..conventions import PLATE_SCALE_MAS
from ..errors import PointingFitError, PointingFitWarning
from .pointing import REFERENCE_META, Pointing
from .sky import tangent_to_world

__all__ = ["MAX_FIT_RMS_PX", "MAX_SCALE_OFFSET", "PointingFit", "PointingFitError",
           "PointingFitWarning", "check_pointing_fit", "fit_pointing", "mean_direction"]

log = logging.getLogger(__name__)

#: Largest accepted rms residual (pixels) of a pointing fit to a header's own WCS, over
#: all points and over each chip. The real headers fit at 0.02-0.03 px (what remains is
#: the difference between the header's SIP and the Bellini et al. solution); a wrong
#: CCDCHIP, an unreadable CRVAL, a missing CD element or a drizzled (distortion-free) TAN
#: header fit at 5 to 6000 px.
MAX_FIT_RMS_PX: float = 0.5

#: Largest accepted ``|scale / (39.773 mas x VAFACTOR) - 1|`` of a fitted scale. Real
#: headers give a few 1e-5.
MAX_SCALE_OFFSET: float = 1e-3

_MAX_PASSES = 20
_CONVERGED_ARCSEC = 1e-9


@dataclass(frozen=True)
class PointingFit:
    """Result of :func:`fit_pointing`: the pointing and how well it fits.

    Attributes
    ----------
    pointing : Pointing
        The fitted pointing.
    rms_px, max_px : float
        Root-mean-square and largest residual (length of the 2-D residual vector) between the
        model and the given sky positions, in pixels (arcsec / fitted scale).
    n_points : int
        Number of positions fitted.
    fixed_scale : bool
        Whether the scale was held at 39.773 mas/pixel x VAFACTOR.
    scale_mas : float
        Fitted scale, mas per meta pixel.
    nominal_scale_mas : float
        39.773 x VAFACTOR, mas per meta pixel.
    per_group : dict
        ``{label: (rms_px, max_px, n)}`` for each group of points (e.g. each chip).
    passes : int
        Number of tangent-point passes until convergence.
    """

    pointing: Pointing
    rms_px: float
    max_px: float
    n_points: int
    fixed_scale: bool
    scale_mas: float
    nominal_scale_mas: float
    per_group: dict = field(default_factory=dict)
    passes: int = 0

    @property
    def scale_offset(self) -> float:
        """Fractional difference ``scale / (39.773 x VAFACTOR) - 1``."""
        return self.scale_mas / self.nominal_scale_mas - 1.0

    def as_dict(self) -> dict:
        """Return the report as plain Python values (for ASDF, YAML or JSON)."""
        return {
            "pointing": self.pointing.as_dict(),
            "rms_px": self.rms_px, "max_px": self.max_px, "n_points": self.n_points,
            "fixed_scale": self.fixed_scale, "scale_mas": self.scale_mas,
            "nominal_scale_mas": self.nominal_scale_mas, "scale_offset": self.scale_offset,
            "per_group": {str(k): {"rms_px": v[0], "max_px": v[1], "n_points": v[2]}
                          for k, v in self.per_group.items()},
            "passes": self.passes,
        }

    def summary(self) -> str:
        """Return a one-line human-readable summary."""
        p = self.pointing
        mode = "fixed" if self.fixed_scale else "fitted"
        return (f"tangent point RA {p.ra:.7f} Dec {p.dec:+.7f} deg, orientation"
                f" {p.orientation:.4f} deg, scale {self.scale_mas:.5f} mas/px ({mode};"
                f" 39.773 x VAFACTOR = {self.nominal_scale_mas:.5f}, offset"
                f" {self.scale_offset:+.2e}); residuals rms {self.rms_px:.4f} px, max"
                f" {self.max_px:.4f} px over {self.n_points} points")


def check_pointing_fit(fit: PointingFit, *, max_rms_px: float = MAX_FIT_RMS_PX,
                       max_scale_offset: float = MAX_SCALE_OFFSET, bad_fit: str = "raise",
                       where: str = "") -> None:
    """Refuse (or warn about) a pointing fit worse than the documented thresholds.

    Parameters
    ----------
    fit : PointingFit
        The fit.
    max_rms_px : float
        Largest accepted rms residual, pixels, overall and per group (chip).
    max_scale_offset : float
        Largest accepted ``|fit.scale_offset|`` (not checked for a fixed scale).
    bad_fit : {"raise", "warn"}
        Raise :class:`PointingFitError` (default) or warn with
        :class:`PointingFitWarning` and go on.
    where : str
        Prefix of the message (the file).
    """
    if bad_fit not in ("raise", "warn"):
        raise ValueError(f"bad_fit must be 'raise' or 'warn', got {bad_fit!r}")
    problems = []
    groups = dict(fit.per_group) or {"all": (fit.rms_px, fit.max_px, fit.n_points)}
    worst = max(groups, key=lambda k: groups[k][0])
    rms = max(fit.rms_px, groups[worst][0])
    if not rms <= max_rms_px:
        detail = ", ".join(f"{k}: {v[0]:.4g} px" for k, v in groups.items())
        problems.append(f"the header's WCS is fitted with rms {rms:.4g} px ({detail});"
                        f" a WFC3/UVIS _flt/_flc header fits within {max_rms_px} px (the"
                        " real ones at 0.02-0.03 px)")
    if not fit.fixed_scale and not abs(fit.scale_offset) <= max_scale_offset:
        problems.append(f"the fitted scale {fit.scale_mas:.5g} mas/px is"
                        f" {fit.scale_offset:+.3g} off 39.773 mas x VAFACTOR"
                        f" ({fit.nominal_scale_mas:.5g}); accepted up to"
                        f" {max_scale_offset:g}")
    if not problems:
        return
    message = (f"{where + ': ' if where else ''}{'; '.join(problems)}. The header is"
               " probably not what the Bellini et al. (2011) solution applies to: CCDCHIP"
               " swapped or duplicated, a broken CRVAL/CRPIX/CD keyword, or a drizzled or"
               " otherwise distortion-free WCS")
    if bad_fit == "raise":
        raise PointingFitError(message + ". To use it anyway pass bad_fit='warn' (command"
                               " line: --accept-bad-fit).")
    warnings.warn(message + " (accepted: bad_fit='warn').", PointingFitWarning, stacklevel=3)


def mean_direction(ra: np.ndarray, dec: np.ndarray) -> tuple[float, float]:
    """Return the (ra, dec) in degrees of the mean unit vector of the given directions."""
    r, d = np.radians(ra), np.radians(dec)
    v = np.array([np.mean(np.cos(d) * np.cos(r)), np.mean(np.cos(d) * np.sin(r)),
                  np.mean(np.sin(d))])
    v /= np.linalg.norm(v)
    return (math.degrees(math.atan2(v[1], v[0])) % 360.0,
            math.degrees(math.asin(np.clip(v[2], -1.0, 1.0))))


def _as_flat(groups: Sequence[tuple[np.ndarray, ...]]):
    arrays = [tuple(np.asarray(a, dtype=float).ravel() for a in g) for g in groups]
    for g in arrays:
        if len({a.size for a in g}) != 1:
            raise ValueError("each group needs X, Y, ra, dec of the same size")
    return arrays


def fit_pointing(meta: Sequence[tuple[np.ndarray, np.ndarray]],
                 sky: Sequence[tuple[np.ndarray, np.ndarray]], *, vafactor: float = 1.0,
                 fix_scale: bool = False,
                 reference: tuple[float, float] = REFERENCE_META,
                 labels: Sequence[str] | None = None) -> PointingFit:
    """Fit the pointing of the meta frame to sky positions, all groups jointly.

    Parameters
    ----------
    meta : sequence of (X, Y)
        One pair of arrays per group (e.g. per chip): meta positions, pixels, paper
        convention.
    sky : sequence of (ra, dec)
        Matching ICRS positions in degrees.
    vafactor : float
        The exposure's VAFACTOR (sets the nominal scale 39.773 mas x VAFACTOR).
    fix_scale : bool
        If True, hold the scale at the nominal one and fit shift and rotation only.
    reference : (float, float)
        Meta reference point ``(X0, Y0)`` (paper convention) whose sky position is the
        tangent point.
    labels : sequence of str, optional
        Names of the groups in :attr:`PointingFit.per_group` (default "0", "1", ...).

    Returns
    -------
    PointingFit

    Raises
    ------
    ValueError
        For groups of different sizes or fewer than 3 finite positions.
    PointingFitError
        If the fit diverges (sky positions that are not one pointing's).
    """
    labels, groups, good = _fit_inputs(meta, sky, labels)
    sizes = [g[0].size for g in groups]
    X, Y, ra, dec = (np.concatenate([g[k] for g in groups])[good] for k in range(4))
    u, v = X - reference[0], Y - reference[1]
    n = u.size
    design = np.zeros((2 * n, 4))
    design[:n, 0], design[:n, 1], design[:n, 2] = -u, v, 1.0
    design[n:, 0], design[n:, 1], design[n:, 3] = v, u, 1.0
    nominal = PLATE_SCALE_MAS * 1e-3 * vafactor  # arcsec per pixel
    pointing, (a, b, k), passes = _iterate_pointing(
        design, (u, v), (ra, dec), nominal, vafactor=vafactor, fix_scale=fix_scale,
        reference=reference)
    # Residuals on the final tangent plane (tx, ty ~ 0 there).
    xi, eta = tangent_to_world(pointing).inverse(ra, dec)
    model = design @ np.array([a, b, 0.0, 0.0])
    resid = np.hypot(xi - model[:n], eta - model[n:]) / k
    fit = PointingFit(
        pointing=pointing, rms_px=float(np.sqrt(np.mean(resid**2))), max_px=float(resid.max()),
        n_points=int(n), fixed_scale=bool(fix_scale), scale_mas=k * 1e3,
        nominal_scale_mas=nominal * 1e3, per_group=_per_group(resid, good, labels, sizes),
        passes=passes,
    )
    log.info("pointing fit: %s", fit.summary())
    return fit


def _fit_inputs(meta, sky, labels) -> tuple[list[str], list, np.ndarray]:
    """:func:`fit_pointing`'s groups checked and flattened.

    Returns
    -------
    (labels, groups, good)
        The groups' names, their ``(X, Y, ra, dec)`` flat float arrays, and the mask of
        the finite positions of all groups concatenated.
    """
    if len(meta) != len(sky) or not meta:
        raise ValueError("meta and sky need the same, non-zero number of groups")
    labels = [str(i) for i in range(len(meta))] if labels is None else list(labels)
    if len(labels) != len(meta):
        raise ValueError("labels must name each group")
    groups = _as_flat([(m[0], m[1], s[0], s[1]) for m, s in zip(meta, sky, strict=True)])
    X, Y, ra, dec = (np.concatenate([g[k] for g in groups]) for k in range(4))
    good = np.isfinite(X) & np.isfinite(Y) & np.isfinite(ra) & np.isfinite(dec)
    if good.sum() < 3:
        raise ValueError(f"need at least 3 finite positions to fit a pointing, got"
                         f" {int(good.sum())}")
    return labels, groups, good


def _iterate_pointing(design: np.ndarray, uv: tuple[np.ndarray, np.ndarray],
                      radec: tuple[np.ndarray, np.ndarray], nominal: float, *,
                      vafactor: float, fix_scale: bool, reference: tuple[float, float]):
    """Refit the conformal map on the tangent plane of the last pointing until the tangent
    point moves less than ``_CONVERGED_ARCSEC``.

    Returns
    -------
    (pointing, (a, b, k), passes)
        The pointing, the last fit's matrix terms and scale (arcsec per pixel), the passes.
    """
    u, v = uv
    ra, dec = radec
    ra0, dec0 = mean_direction(ra, dec)
    pointing = Pointing(ra0, dec0, 0.0, vafactor=vafactor, reference=reference)
    passes = 0
    while passes < _MAX_PASSES:
        passes += 1
        xi, eta = tangent_to_world(pointing).inverse(ra, dec)
        target = np.concatenate([xi, eta])
        (a, b, tx, ty), *_ = np.linalg.lstsq(design, target, rcond=None)
        if fix_scale:
            k = math.hypot(a, b)
            a, b = a * nominal / k, b * nominal / k
            # Best shift for a fixed matrix: match the centroids.
            tx = np.mean(xi) - np.mean(-a * u + b * v)
            ty = np.mean(eta) - np.mean(b * u + a * v)
        k = math.hypot(a, b)
        orientation = math.degrees(math.atan2(b, a))
        ra0, dec0 = tangent_to_world(pointing)(tx, ty)
        if not all(math.isfinite(float(v)) for v in (a, b, tx, ty, ra0, dec0)) or k == 0:
            raise PointingFitError(
                f"the pointing fit diverged at pass {passes} (the sky positions span"
                f" {float(np.ptp(dec)):.3g} deg in Dec, far more than one exposure): the"
                " sky positions do not come from one WFC3/UVIS pointing (check CRVAL, CD)")
        pointing = Pointing(float(ra0), float(dec0), orientation, vafactor=vafactor,
                            scale_ratio=k / nominal, reference=reference)
        if math.hypot(tx, ty) < _CONVERGED_ARCSEC:
            break
    return pointing, (a, b, k), passes


def _per_group(resid: np.ndarray, good: np.ndarray, labels: list[str], sizes: list[int]
               ) -> dict[str, tuple[float, float, int]]:
    """``{label: (rms, max, count)}`` of the residuals (pixels) of each group with any."""
    full = np.full(good.size, np.nan)
    full[good] = resid
    per_group = {}
    start = 0
    for label, size in zip(labels, sizes, strict=True):
        r = full[start:start + size]
        r = r[np.isfinite(r)]
        start += size
        if r.size:
            per_group[label] = (float(np.sqrt(np.mean(r**2))), float(r.max()), int(r.size))
    return per_group
