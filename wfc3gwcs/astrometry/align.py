"""Align the WCS of one exposure to reference positions (e.g. Gaia) in the tangent plane.

The gwcs pipeline of :func:`wfc3gwcs.build_wcs` is ``detector -> meta -> tangent -> world``;
its ``meta -> tangent`` step ends with an ``AffineTransformation2D`` named ``conformal``,
the place where an alignment correction acts. :func:`align` fits a linear correction of
the tangent plane,

.. math::

    (\\xi', \\eta') = A\\,(\\xi, \\eta) + d,

to matched reference positions of the stars of one exposure (both chips jointly; they share
one tangent plane), with sigma clipping, and returns copies of the WCSs whose ``conformal``
step is replaced by ``A M`` and ``A t + d``. Everything else (the distortion, the tangent
point, the projection) is unchanged, so the correction is exact: the corrected WCS maps the
stars to ``A (xi, eta) + d`` to rounding error and keeps its analytic inverse.

Three models of ``A, d`` (tangent-plane standard coordinates in arcsec, xi to the east, eta
to the north, origin at the tangent point):

* ``"shift"``: ``A = I``; 2 parameters.
* ``"rscale"``: ``A = [[a, -b], [b, a]]`` (rotation and scale), 4 parameters.
* ``"general"``: any ``A`` (6-parameter affine: adds a skew and a differential scale).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # imported where used: ``import wfc3gwcs.astrometry`` stays light
    from gwcs import WCS

__all__ = ["CLIP_FLOOR_MAS", "FIT_MODELS", "AlignmentFit", "ChipWCSs", "align",
           "alignment_record",
           "tangent_coordinates"]

#: The fit models and their parameter names (the basic, linear parameters).
FIT_MODELS: dict[str, tuple[str, ...]] = {
    "shift": ("dxi", "deta"),
    "rscale": ("a", "b", "dxi", "deta"),
    "general": ("a11", "a12", "a21", "a22", "dxi", "deta"),
}

#: Default clipping floor, mas: residuals smaller than this are never clipped (far below
#: any measurement error; keeps near-exact fits from clipping their own rounding or
#: second-order projection residue).
CLIP_FLOOR_MAS = 0.01


@dataclass(frozen=True)
class AlignmentFit:
    """Result of :func:`align`: the tangent-plane correction and how well it fits.

    Attributes
    ----------
    fit : str
        ``"shift"``, ``"rscale"`` or ``"general"``.
    matrix : numpy.ndarray
        ``A`` (2 x 2, dimensionless) acting on ``(xi, eta)``.
    shift : numpy.ndarray
        ``d`` (arcsec), added after ``A``.
    parameters : dict
        Fitted values with physical units in their names: ``shift_xi_mas``, ``shift_eta_mas``
        (``d`` in mas), and for ``rscale``/``general`` ``rotation_deg`` (the rotation of the
        conformal part of ``A``, counter-clockwise from +xi towards +eta, i.e. from east
        towards north; the position angle of every direction decreases by this amount) and
        ``scale`` (``sqrt(|det A|)``, 1 = no change); for ``general`` also ``a11, a12, a21,
        a22`` and ``skew_deg`` (departure of the axes from perpendicular).
    uncertainties : dict
        1-sigma uncertainties of :attr:`parameters`, from the least-squares covariance
        scaled by the residual variance (so they reflect the actual scatter).
    rms_mas : float
        Root-mean-square length of the 2-D residual vectors of the stars used, mas.
    rms_px : float
        The same in meta pixels (``rms_mas`` / 39.773 mas x VAFACTOR).
    n_used, n_rejected, n_input : int
        Stars used in the final fit, rejected by clipping, and given (finite ones).
    used : list of numpy.ndarray
        Boolean mask of the stars used, one per WCS (same order and shape as the input).
    residuals_mas : list of (numpy.ndarray, numpy.ndarray)
        ``(dxi, deta)`` = reference minus corrected position of every star, mas, per WCS
        (NaN where the input was non-finite).
    residuals_px : list of (numpy.ndarray, numpy.ndarray)
        The same residuals on the detector: where the corrected WCS puts each reference
        position, minus the measured position, in image pixels (astropy convention for the
        positions; a difference does not depend on it), per WCS.
    iterations : int
        Fit-and-clip passes until the set of stars used stopped changing.
    """

    fit: str
    matrix: np.ndarray
    shift: np.ndarray
    parameters: dict[str, float]
    uncertainties: dict[str, float]
    rms_mas: float
    rms_px: float
    n_used: int
    n_rejected: int
    n_input: int
    used: list[np.ndarray] = field(default_factory=list, repr=False)
    residuals_mas: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list,
                                                                repr=False)
    residuals_px: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list,
                                                               repr=False)
    iterations: int = 0

    def as_dict(self) -> dict[str, Any]:
        """Return the report as plain Python values (``wcs.wfc3gwcs_meta``, YAML, JSON)."""
        return {
            "fit": self.fit,
            "matrix": self.matrix.tolist(),
            "shift_arcsec": self.shift.tolist(),
            "parameters": dict(self.parameters),
            "uncertainties": dict(self.uncertainties),
            "rms_mas": self.rms_mas,
            "rms_px": self.rms_px,
            "n_used": self.n_used,
            "n_rejected": self.n_rejected,
            "n_input": self.n_input,
            "iterations": self.iterations,
        }

    def summary(self) -> str:
        """Return a short human-readable report, one parameter per line."""
        lines = [f"alignment fit '{self.fit}': {self.n_used} stars used, {self.n_rejected}"
                 f" rejected, rms {self.rms_mas:.3f} mas ({self.rms_px:.4f} px)"]
        for name, value in self.parameters.items():
            lines.append(f"  {name:>14s} = {value:+.6g} +/- {self.uncertainties[name]:.2g}")
        return "\n".join(lines)


class ChipWCSs(dict):
    """What :func:`align` returns for an ExposureWCS or a mapping: ``{label: corrected
    gwcs.WCS}`` in the order of the fitted chips. Indexing it by position (the list
    :func:`align` returned for these inputs before) raises a ``TypeError`` naming the
    labels; ``list(result.values())`` is the old list."""

    def __getitem__(self, key):
        if isinstance(key, int | slice) and not isinstance(key, bool):
            raise TypeError(
                f"align returns a mapping keyed by chip label for an ExposureWCS or a"
                f" mapping of WCSs: use result[label] with a label in {list(self)}, or"
                f" list(result.values())[{key!r}] for the former list")
        return super().__getitem__(key)


def tangent_coordinates(wcs: WCS, x, y) -> tuple[np.ndarray, np.ndarray]:
    """Return the tangent-plane ``(xi, eta)`` (arcsec) of detector pixels ``(x, y)``.

    ``x, y`` are image pixels of ``wcs`` in the astropy convention (centre of the first
    pixel at 0). Uses the WCS's own ``detector -> tangent`` transform (NaN off the image).
    """
    return wcs.get_transform("detector", "tangent")(np.asarray(x, float), np.asarray(y, float))


def _check_pipeline(wcs: WCS) -> None:
    from gwcs import WCS

    if not isinstance(wcs, WCS):
        raise TypeError(f"expected a gwcs.WCS, got {type(wcs).__name__}")
    missing = {"detector", "meta", "tangent", "world"} - set(wcs.available_frames)
    if missing:
        raise ValueError(
            f"align needs the wfc3gwcs pipeline detector -> meta -> tangent -> world; this"
            f" WCS has frames {wcs.available_frames} (missing {sorted(missing)})"
        )
    try:
        wcs.get_transform("meta", "tangent")["conformal"]
    except (IndexError, KeyError, AttributeError, TypeError) as exc:
        raise ValueError("the WCS's meta -> tangent step has no 'conformal' affine model;"
                         " build it with wfc3gwcs.build_wcs or wcs_from_fits") from exc


def _tangent_signature(wcs: WCS) -> tuple[float, ...]:
    model = wcs.get_transform("tangent", "world")
    return tuple(float(p) for p in np.ravel(model.parameters))


def _xy_pair(xy, where: str) -> tuple[np.ndarray, np.ndarray]:
    arr = xy if isinstance(xy, tuple | list) and len(xy) == 2 else np.asarray(xy, float).T
    x, y = (np.ravel(np.asarray(a, dtype=float)) for a in arr)
    if x.shape != y.shape:
        raise ValueError(f"{where}: x and y have different sizes ({x.size} and {y.size})")
    return x, y


def _radec_pair(radec, where: str) -> tuple[np.ndarray, np.ndarray]:
    from astropy.coordinates import SkyCoord

    if isinstance(radec, SkyCoord):
        icrs = radec.icrs
        return (np.ravel(icrs.ra.deg).astype(float), np.ravel(icrs.dec.deg).astype(float))
    return _xy_pair(radec, where)


def _design(fit: str, xi: np.ndarray, eta: np.ndarray) -> np.ndarray:
    n = xi.size
    zero, one = np.zeros(n), np.ones(n)
    if fit == "shift":
        cols_x, cols_y = [one, zero], [zero, one]
    elif fit == "rscale":
        cols_x, cols_y = [xi, -eta, one, zero], [eta, xi, zero, one]
    else:
        cols_x = [xi, eta, zero, zero, one, zero]
        cols_y = [zero, zero, xi, eta, zero, one]
    return np.vstack([np.column_stack(cols_x), np.column_stack(cols_y)])


def _matrix_shift(fit: str, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if fit == "shift":
        return np.eye(2), np.array(p[:2])
    if fit == "rscale":
        a, b = p[0], p[1]
        return np.array([[a, -b], [b, a]]), np.array(p[2:4])
    return np.array([[p[0], p[1]], [p[2], p[3]]]), np.array(p[4:6])


def _derived(fit: str, p: np.ndarray) -> dict[str, float]:
    m, d = _matrix_shift(fit, p)
    out = {"shift_xi_mas": d[0] * 1e3, "shift_eta_mas": d[1] * 1e3}
    if fit == "shift":
        return out
    out["rotation_deg"] = math.degrees(math.atan2(m[1, 0] - m[0, 1], m[0, 0] + m[1, 1]))
    out["scale"] = math.sqrt(abs(np.linalg.det(m)))
    if fit == "general":
        out.update({"a11": m[0, 0], "a12": m[0, 1], "a21": m[1, 0], "a22": m[1, 1]})
        # Angle between the images of the two axes, minus 90 deg.
        c1, c2 = m[:, 0], m[:, 1]
        cosang = float(c1 @ c2 / (np.linalg.norm(c1) * np.linalg.norm(c2)))
        out["skew_deg"] = 90.0 - math.degrees(math.acos(np.clip(cosang, -1.0, 1.0)))
    return {k: float(v) for k, v in out.items()}


def _derived_uncertainties(fit: str, p: np.ndarray, cov: np.ndarray) -> dict[str, float]:
    """Propagate ``cov`` to :func:`_derived` by the delta method (central differences)."""
    base = _derived(fit, p)
    names = list(base)
    jac = np.zeros((len(names), p.size))
    for j in range(p.size):
        h = 1e-7 * max(1.0, abs(p[j]))
        up, down = p.copy(), p.copy()
        up[j] += h
        down[j] -= h
        fu, fd = _derived(fit, up), _derived(fit, down)
        jac[:, j] = [(fu[n] - fd[n]) / (2 * h) for n in names]
    var = np.einsum("ij,jk,ik->i", jac, cov, jac)
    return {n: float(math.sqrt(max(v, 0.0))) for n, v in zip(names, var, strict=True)}


def alignment_record(result: AlignmentFit, reference_name: str | None, *,
                     method: str = "align", **extra: Any) -> dict[str, Any]:
    """The alignment record a corrected WCS carries in ``wcs.wfc3gwcs_meta["alignment"]``.

    :meth:`AlignmentFit.as_dict` (what was fitted, rms, n, parameters...) plus ``date``
    (UTC, ISO 8601, when the fit was made), ``reference`` (the reference catalog's name,
    or None) and ``method`` (``"align"`` or ``"align_exposures"``), and ``extra``.
    """
    from datetime import UTC, datetime

    record = result.as_dict()
    record.update(date=datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
                  reference=None if reference_name is None else str(reference_name),
                  method=method, **extra)
    return record


def _corrected_copy(wcs: WCS, matrix: np.ndarray, shift: np.ndarray, report: dict) -> WCS:
    new = copy.deepcopy(wcs)
    conformal = new.get_transform("meta", "tangent")["conformal"]
    old_m = np.array(conformal.matrix.value, dtype=float)
    old_t = np.array(conformal.translation.value, dtype=float).ravel()
    conformal.matrix = matrix @ old_m
    conformal.translation = matrix @ old_t + shift
    # gwcs's ``wcs.meta`` is the meta *frame*; wfc3gwcs keeps its records in wfc3gwcs_meta.
    info = dict(getattr(new, "wfc3gwcs_meta", None) or {})
    info["alignment"] = report
    new.wfc3gwcs_meta = info
    return new


def align(wcs: WCS | Sequence[WCS], xy, radec, *, fit: str = "rscale", sigma: float = 3.0,
          maxiter: int = 10, min_stars: int | None = None,
          clip_floor_mas: float = CLIP_FLOOR_MAS, reference_name: str | None = None
          ) -> tuple[WCS | list[WCS] | ChipWCSs, AlignmentFit]:
    """Refit the tangent-plane correction of one exposure to matched reference positions.

    Parameters
    ----------
    wcs : gwcs.WCS, sequence of gwcs.WCS, ExposureWCS or mapping {label: gwcs.WCS}
        The WCS of one chip, or the WCSs of the chips of one exposure (built by
        :func:`wfc3gwcs.build_wcs` with one :class:`~wfc3gwcs.Pointing`, or the
        :class:`~wfc3gwcs.wcs.ExposureWCS` of :func:`wfc3gwcs.wcs_from_exposure` or its
        ``.wcs`` mapping, whose chips are then taken in its order, or only those named if
        ``xy`` and ``radec`` are dicts keyed by label such as ``"SCI,1"``); they must
        share one tangent plane and are fitted jointly with one correction.
    xy : (x, y) or (N, 2) array, or a sequence of those (one per WCS)
        Measured star positions in the image pixels of each WCS, **astropy convention**
        (centre of the first pixel at 0; a subarray's own pixels).
    radec : SkyCoord or (ra, dec) in degrees, or a sequence of those (one per WCS)
        Reference (e.g. Gaia, propagated to the epoch of the exposure) positions of the same
        stars, in the same order as ``xy``.
    fit : {"shift", "rscale", "general"}
        The model of the correction (see the module docstring).
    sigma : float
        Clipping threshold: a star is rejected when its residual along xi or eta departs
        from the median by more than ``sigma`` times the robust (MAD) standard deviation of
        that coordinate; the fit is repeated until no star changes state.
    maxiter : int
        Most fit-and-clip passes.
    min_stars : int, optional
        Fewest stars accepted, before and after clipping (default 3 for ``shift``, 4 for
        ``rscale``, 6 for ``general``: at least twice as many equations as parameters).
    clip_floor_mas : float
        Residuals within this many mas of the median are never clipped (default 0.01 mas,
        far below any measurement error).
    reference_name : str, optional
        Name of the reference catalog (e.g. ``"Gaia DR3"``), recorded in the alignment
        record; default the ``name`` in ``radec``'s ``info.meta`` if it has one, else None.

    Returns
    -------
    (corrected, AlignmentFit)
        ``corrected`` is a new WCS for one WCS, a list for a sequence, and a mapping
        ``{label: WCS}`` (:class:`ChipWCSs`, e.g. ``{"SCI,1": ..., "SCI,2": ...}``, the
        fitted chips only) for an ExposureWCS or a mapping; the input untouched. Its
        ``wfc3gwcs_meta["alignment"]`` holds :func:`alignment_record`
        (:meth:`AlignmentFit.as_dict` plus the date and the reference's name), which
        :func:`wfc3gwcs.save` writes and :func:`wfc3gwcs.load` restores.
        Its ``wfc3gwcs_meta["pointing"]`` still describes the pointing before the correction.

    Raises
    ------
    ValueError
        Unknown ``fit``, inputs of different lengths, WCSs that do not share a tangent
        plane, fewer than ``min_stars`` usable stars, or a degenerate star configuration.
    """
    if fit not in FIT_MODELS:
        raise ValueError(f"fit must be one of {tuple(FIT_MODELS)}, got {fit!r}")
    labels, single, wcss, xys, radecs, radec = _align_inputs(wcs, xy, radec)
    _check_shared_tangent_plane(wcss)
    n_par = len(FIT_MODELS[fit])
    need = {"shift": 3, "rscale": 4, "general": 6}[fit] if min_stars is None else min_stars
    need = max(int(need), math.ceil(n_par / 2) + 1)

    pieces, inputs = _tangent_pairs(wcss, xys, radecs)
    xi, eta, xi_r, eta_r = (np.concatenate([p[k] for p in pieces]) for k in range(4))
    finite = np.isfinite(xi) & np.isfinite(eta) & np.isfinite(xi_r) & np.isfinite(eta_r)
    n_in = int(finite.sum())
    if n_in < need:
        raise ValueError(
            f"align(fit={fit!r}) needs at least {need} matched stars on the image(s), got"
            f" {n_in} (of {finite.size} given; the others are off the image or non-finite)"
        )
    p, rx, ry, use, iterations = _clipped_fit(
        fit, (xi, eta, xi_r, eta_r), finite, need=need, sigma=sigma, maxiter=maxiter,
        clip_floor_mas=clip_floor_mas)
    result = _alignment_fit(fit, p, (xi, eta), (rx, ry), use, n_in=n_in,
                            iterations=iterations, pieces=pieces, first=wcss[0])
    if reference_name is None:
        meta = getattr(getattr(radec, "info", None), "meta", None)
        reference_name = meta.get("name") if isinstance(meta, dict) else None
    report = alignment_record(result, reference_name)
    corrected = [_corrected_copy(w, result.matrix, result.shift, report) for w in wcss]
    for w, (x, y, ra, dec) in zip(corrected, inputs, strict=True):
        xr, yr = w.invert(ra, dec)
        result.residuals_px.append((np.asarray(xr) - x, np.asarray(yr) - y))
    if labels is not None:
        return ChipWCSs(zip(labels, corrected, strict=True)), result
    return (corrected[0] if single else corrected), result


def _align_inputs(wcs, xy, radec) -> tuple[list[str] | None, bool, list, list, list, Any]:
    """:func:`align`'s inputs as lists, one entry per WCS.

    Returns
    -------
    (labels, single, wcss, xys, radecs, radec)
        The chip labels taken from an ExposureWCS or a mapping (None otherwise), whether
        one WCS was given, the WCSs, their pixel and reference positions, and ``radec`` as
        :func:`align` goes on to read it (a list when it was given by label).
    """
    from gwcs import WCS

    labels = None
    if isinstance(getattr(wcs, "wcs", None), dict):  # an ExposureWCS: {label: WCS}
        wcs = wcs.wcs
    if isinstance(wcs, dict):
        labels = list(wcs)
        if isinstance(xy, dict) or isinstance(radec, dict):
            if not (isinstance(xy, dict) and isinstance(radec, dict)
                    and set(xy) <= set(labels) and set(xy) == set(radec)):
                raise ValueError(f"give xy and radec as dicts with the same keys, among"
                                 f" {labels}")
            labels = [lab for lab in labels if lab in xy]
            xy, radec = [xy[lab] for lab in labels], [radec[lab] for lab in labels]
        wcs = [wcs[lab] for lab in labels]
    single = isinstance(wcs, WCS)
    wcss = [wcs] if single else list(wcs)
    if not wcss:
        raise ValueError("align needs at least one WCS")
    if single:
        xys, radecs = [xy], [radec]
    else:
        xys, radecs = list(xy), list(radec)
        if not (len(xys) == len(radecs) == len(wcss)):
            raise ValueError(f"give one xy and one radec per WCS: {len(wcss)} WCS(s),"
                             f" {len(xys)} xy, {len(radecs)} radec")
    return labels, single, wcss, xys, radecs, radec


def _check_shared_tangent_plane(wcss: list[WCS]) -> None:
    """Raise ValueError unless the WCSs are our pipelines with one tangent plane and one
    pointing (the chips of one exposure), so one correction fits them all."""
    for w in wcss:
        _check_pipeline(w)
    ref_sig = _tangent_signature(wcss[0])
    conf0 = wcss[0].get_transform("meta", "tangent")["conformal"].parameters
    for i, w in enumerate(wcss[1:], start=1):
        same_tan = np.allclose(_tangent_signature(w), ref_sig, rtol=0, atol=1e-12)
        same_conf = np.allclose(w.get_transform("meta", "tangent")["conformal"].parameters,
                                conf0, rtol=0, atol=1e-15)
        if not (same_tan and same_conf):
            raise ValueError(
                f"WCS {i} does not share the tangent plane and pointing of WCS 0; align the"
                " chips of one exposure (built with one Pointing) together, or each alone"
            )


def _tangent_pairs(wcss: list[WCS], xys: list, radecs: list) -> tuple[list, list]:
    """The measured and reference tangent-plane positions of each WCS's stars.

    Returns
    -------
    (pieces, inputs)
        Per WCS, ``(xi, eta, xi_ref, eta_ref)`` (arcsec) and ``(x, y, ra, dec)`` as given.
    """
    pieces, inputs = [], []
    for i, (w, pxy, sky) in enumerate(zip(wcss, xys, radecs, strict=True)):
        x, y = _xy_pair(pxy, f"xy[{i}]")
        ra, dec = _radec_pair(sky, f"radec[{i}]")
        if ra.size != x.size:
            raise ValueError(f"WCS {i}: {x.size} pixel positions but {ra.size} reference"
                             " positions; give matched lists (see wfc3gwcs.astrometry."
                             "crossmatch)")
        xi, eta = tangent_coordinates(w, x, y)
        xi_r, eta_r = w.get_transform("world", "tangent")(ra, dec)
        pieces.append((np.asarray(xi), np.asarray(eta), np.asarray(xi_r), np.asarray(eta_r)))
        inputs.append((x, y, ra, dec))
    return pieces, inputs


def _solve(fit: str, positions: tuple[np.ndarray, ...], mask: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One least-squares fit of the stars in ``mask``: the parameters and the residuals
    (reference minus corrected, arcsec) of every star along xi and eta."""
    xi, eta, xi_r, eta_r = positions
    n_par = len(FIT_MODELS[fit])
    design = _design(fit, xi[mask], eta[mask])
    if np.linalg.matrix_rank(design) < n_par:
        raise ValueError(f"align(fit={fit!r}): the {int(mask.sum())} stars do not constrain"
                         " all parameters (degenerate configuration, e.g. collinear)")
    target = np.concatenate([xi_r[mask], eta_r[mask]])
    if fit == "shift":  # A = I is fixed: fit d to reference minus measured
        target = target - np.concatenate([xi[mask], eta[mask]])
    sol, *_ = np.linalg.lstsq(design, target, rcond=None)
    m, d = _matrix_shift(fit, sol)
    return (sol, xi_r - (m[0, 0] * xi + m[0, 1] * eta + d[0]),
            eta_r - (m[1, 0] * xi + m[1, 1] * eta + d[1]))


def _clipped_fit(fit: str, positions: tuple[np.ndarray, ...], finite: np.ndarray, *,
                 need: int, sigma: float, maxiter: int, clip_floor_mas: float):
    """Fit, clip at ``sigma`` robust standard deviations, refit, until no star changes
    state or ``maxiter`` passes.

    Returns
    -------
    (parameters, rx, ry, use, iterations)
        The last fit's parameters and residuals (arcsec), the stars it used, the passes.
    """
    use = finite.copy()
    n_in = int(finite.sum())
    iterations = 0
    p, rx, ry = _solve(fit, positions, use)
    while iterations < maxiter:
        iterations += 1
        new_use = finite.copy()
        for r in (rx, ry):
            med = np.median(r[use])
            mad = 1.4826 * np.median(np.abs(r[use] - med))
            limit = max(sigma * mad, clip_floor_mas * 1e-3)
            with np.errstate(invalid="ignore"):
                new_use &= np.abs(r - med) <= limit
        if int(new_use.sum()) < need:
            raise ValueError(
                f"align(fit={fit!r}): only {int(new_use.sum())} of {n_in} stars survive"
                f" {sigma}-sigma clipping, fewer than the {need} needed; check the matches"
                " or raise sigma"
            )
        if np.array_equal(new_use, use):
            break
        use = new_use
        p, rx, ry = _solve(fit, positions, use)
    return p, rx, ry, use, iterations


def _alignment_fit(fit: str, p: np.ndarray, measured: tuple[np.ndarray, np.ndarray],
                   residuals: tuple[np.ndarray, np.ndarray], use: np.ndarray, *, n_in: int,
                   iterations: int, pieces: list, first: WCS) -> AlignmentFit:
    """The :class:`AlignmentFit` of the final fit: covariance-scaled uncertainties, rms,
    and the masks and residuals split back per WCS (``residuals_px`` left to fill)."""
    xi, eta = measured
    rx, ry = residuals
    n_par = len(FIT_MODELS[fit])
    design = _design(fit, xi[use], eta[use])
    resid = np.concatenate([rx[use], ry[use]])
    dof = max(resid.size - n_par, 1)
    var = float(resid @ resid) / dof
    cov = var * np.linalg.inv(design.T @ design)
    n_used = int(use.sum())
    rms_arcsec = math.sqrt(float(np.mean(rx[use] ** 2 + ry[use] ** 2)))
    nominal = first.get_transform("meta", "tangent")["plate_scale_x"].factor.value
    # Split masks and residuals back per WCS.
    used, per_wcs = [], []
    start = 0
    for piece in pieces:
        n = piece[0].size
        used.append(use[start:start + n].copy())
        per_wcs.append((rx[start:start + n] * 1e3, ry[start:start + n] * 1e3))
        start += n
    m, d = _matrix_shift(fit, p)
    return AlignmentFit(
        fit=fit, matrix=m, shift=d, parameters=_derived(fit, p),
        uncertainties=_derived_uncertainties(fit, p, cov), rms_mas=rms_arcsec * 1e3,
        rms_px=rms_arcsec / float(nominal), n_used=n_used, n_rejected=n_in - n_used,
        n_input=n_in, used=used, residuals_mas=per_wcs, iterations=iterations,
    )
