"""Align many exposures at once, to each other and optionally to a reference catalog.

:func:`align_exposures` works like tweakreg / tweakwcs ``align_wcs``: each exposure's star
list (image pixels of its chips) is matched to a reference through the exposure's current
WCS (:func:`~wfc3gwcs.astrometry.crossmatch.crossmatch`, first with an offset search to
absorb pointing errors, then tightly) and its tangent-plane correction is fitted with
:func:`~wfc3gwcs.astrometry.align` (both chips together, sigma clipping): one fit per
exposure. The reference is

* a Gaia-like catalog (``reference=``): RA/Dec, optionally proper motions, propagated to
  each exposure's epoch with :meth:`astropy.coordinates.SkyCoord.apply_space_motion`; or
* without it, the exposures themselves: the first exposure is held fixed and the others
  are aligned to the mean sky positions of the stars of the exposures aligned so far,
  refined over ``passes``.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import astropy.units as u
import numpy as np
from astropy.coordinates import SkyCoord
from astropy.table import Table
from astropy.time import Time

from .align import AlignmentFit, align
from .crossmatch import crossmatch

__all__ = ["ExposureAlignment", "align_exposures", "reference_at_epoch"]


@dataclass
class ExposureAlignment:
    """Report of the alignment of one exposure.

    Attributes
    ----------
    name : str
        The exposure's source file (or ``"exposure i"``).
    fit : AlignmentFit or None
        The final fit (parameters with uncertainties, rms, n); None for the exposure held
        fixed in relative alignment.
    n_matched : int
        Stars matched to the reference in the final pass (before clipping).
    epoch : astropy.time.Time or None
        Epoch the reference was propagated to.
    """

    name: str
    fit: AlignmentFit | None
    n_matched: int
    epoch: Time | None = None
    notes: list[str] = field(default_factory=list)

    def summary(self) -> str:
        """One-paragraph report."""
        if self.fit is None:
            return f"{self.name}: held fixed (the reference frame of the relative alignment)"
        return f"{self.name}: {self.n_matched} matched; " + self.fit.summary()


def _to_time(epoch: Any) -> Time:
    if isinstance(epoch, Time):
        return epoch
    return Time(float(epoch), format="jyear")


def reference_at_epoch(reference: SkyCoord | Table, epoch: Time | float | None, *,
                       reference_epoch: Time | float = 2016.0) -> SkyCoord:
    """Return the reference catalog's positions at ``epoch`` (ICRS).

    Parameters
    ----------
    reference : SkyCoord or astropy.table.Table
        A SkyCoord (with ``pm_ra_cosdec``, ``pm_dec`` and ``obstime`` for proper motions),
        or a table with ``ra``, ``dec`` (degrees) and optionally ``pmra`` (mu_alpha*
        = mu_alpha cos(dec)), ``pmdec`` (mas/yr) and ``ref_epoch`` (Julian year), as Gaia
        gives them.
    epoch : Time, float (Julian year) or None
        Epoch of the exposure; needed when the catalog has proper motions.
    reference_epoch : Time or float
        Epoch of a table without ``ref_epoch`` (default 2016.0, Gaia DR3).
    """
    if isinstance(reference, SkyCoord):
        coords = reference
    else:
        t = reference if isinstance(reference, Table) else Table(reference)
        missing = [c for c in ("ra", "dec") if c not in t.colnames]
        if missing:
            raise ValueError(f"reference catalog lacks column(s) {missing}; it has"
                             f" {t.colnames}")
        ra = np.asarray(t["ra"], float) * u.deg
        dec = np.asarray(t["dec"], float) * u.deg
        if "pmra" in t.colnames and "pmdec" in t.colnames:
            ref = (Time(np.asarray(t["ref_epoch"], float), format="jyear")
                   if "ref_epoch" in t.colnames else _to_time(reference_epoch))
            pmra = np.nan_to_num(np.asarray(t["pmra"], float)) * u.mas / u.yr
            pmdec = np.nan_to_num(np.asarray(t["pmdec"], float)) * u.mas / u.yr
            coords = SkyCoord(ra=ra, dec=dec, pm_ra_cosdec=pmra, pm_dec=pmdec, obstime=ref,
                              frame="icrs")
        else:
            coords = SkyCoord(ra=ra, dec=dec, frame="icrs")
    has_pm = "s" in coords.data.differentials
    if not has_pm:
        return coords.icrs
    if epoch is None:
        raise ValueError("the reference catalog has proper motions: give the exposures'"
                         " epochs (epochs=[...], Time or Julian years)")
    if coords.obstime is None:
        raise ValueError("the reference SkyCoord has proper motions but no obstime")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # ERFA's distance-less warnings
        moved = coords.apply_space_motion(new_obstime=_to_time(epoch))
    return SkyCoord(ra=moved.icrs.ra, dec=moved.icrs.dec, frame="icrs")


def _wcs_dict(exposure) -> dict:
    if isinstance(getattr(exposure, "wcs", None), dict):
        return dict(exposure.wcs)
    if isinstance(exposure, Mapping):
        return dict(exposure)
    raise TypeError(f"each exposure must be an ExposureWCS or a mapping {{label: gwcs.WCS}},"
                    f" got {type(exposure).__name__}")


def _xy(entry, where: str) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(entry, Table) or hasattr(entry, "colnames"):
        return np.asarray(entry["x"], float), np.asarray(entry["y"], float)
    x, y = entry if len(entry) == 2 else np.asarray(entry, float).T
    x, y = np.ravel(np.asarray(x, float)), np.ravel(np.asarray(y, float))
    if x.shape != y.shape:
        raise ValueError(f"{where}: x and y differ in size")
    return x, y


def _sky(wcss: dict, stars: dict) -> dict:
    out = {}
    for label, (x, y) in stars.items():
        ra, dec = wcss[label](x, y)
        out[label] = (np.asarray(ra), np.asarray(dec))
    return out


def _match_and_fit(wcss, stars, ref: SkyCoord, fit, sigma, search_radius, max_separation):
    xy, radec, n = {}, {}, 0
    for label, (x, y) in stars.items():
        ra, dec = wcss[label](x, y)
        good = np.isfinite(ra) & np.isfinite(dec)
        if not good.any():
            continue
        m = crossmatch(SkyCoord(ra[good], dec[good], unit="deg"), ref,
                       max_separation=max_separation, search_radius=search_radius)
        if len(m) == 0:
            continue
        idx = np.flatnonzero(good)[m.index]
        xy[label] = (x[idx], y[idx])
        radec[label] = ref[m.catalog_index]
        n += len(m)
    if not xy:
        raise ValueError("no star matched the reference; check the catalogs or raise"
                         " search_radius")
    labels = [lab for lab in wcss if lab in xy]
    corrected, result = align([wcss[lab] for lab in labels], [xy[lab] for lab in labels],
                              [radec[lab] for lab in labels], fit=fit, sigma=sigma)
    new = dict(wcss)
    new.update(dict(zip(labels, corrected, strict=True)))
    if len(labels) < len(wcss):  # chips without matches get the same correction
        for lab in wcss:
            if lab not in labels:
                new[lab] = _apply_like(wcss[lab], result)
    return new, result, n


def _params(fit: str, m: np.ndarray, d: np.ndarray) -> np.ndarray:
    if fit == "shift":
        return np.array(d, dtype=float)
    if fit == "rscale":
        return np.array([0.5 * (m[0, 0] + m[1, 1]), 0.5 * (m[1, 0] - m[0, 1]), *d])
    return np.array([*np.ravel(m), *d])


def _compose(first: AlignmentFit | None, then: AlignmentFit) -> AlignmentFit:
    """The fit of two passes as one correction relative to the input WCS (``then`` after
    ``first``); the statistics and uncertainties are those of the last pass."""
    from .align import _derived

    if first is None:
        return then
    m = then.matrix @ first.matrix
    d = then.matrix @ first.shift + then.shift
    return dataclasses.replace(then, matrix=m, shift=d,
                               parameters=_derived(then.fit, _params(then.fit, m, d)))


def _apply_like(wcs, result: AlignmentFit):
    from .align import _corrected_copy

    return _corrected_copy(wcs, result.matrix, result.shift, result.as_dict())


def _with_alignment(wcs, record: dict):
    """``wcs`` (a corrected copy, not an input) with ``record`` as its alignment record."""
    wcs.wfc3gwcs_meta = {**(getattr(wcs, "wfc3gwcs_meta", None) or {}), "alignment": record}
    return wcs


def _mean_catalog(skies: list[dict], max_separation) -> SkyCoord:
    """Mean positions of the stars of several exposures (matched one-to-one in turn)."""
    ra_all, dec_all, n_all = None, None, None
    for sky in skies:
        ra = np.concatenate([v[0] for v in sky.values()])
        dec = np.concatenate([v[1] for v in sky.values()])
        good = np.isfinite(ra) & np.isfinite(dec)
        ra, dec = ra[good], dec[good]
        if ra_all is None:
            ra_all, dec_all, n_all = ra.copy(), dec.copy(), np.ones(ra.size)
            continue
        m = crossmatch(SkyCoord(ra, dec, unit="deg"), SkyCoord(ra_all, dec_all, unit="deg"),
                       max_separation=max_separation)
        j, i = m.catalog_index, m.index
        w = n_all[j]
        # running mean in the tangent-plane-free form: fine for separations << 1 deg
        dra = ((ra[i] - ra_all[j] + 180.0) % 360.0) - 180.0
        ra_all[j] = ra_all[j] + dra / (w + 1)
        dec_all[j] = dec_all[j] + (dec[i] - dec_all[j]) / (w + 1)
        n_all[j] += 1
        new = np.setdiff1d(np.arange(ra.size), i)
        ra_all = np.concatenate([ra_all, ra[new]])
        dec_all = np.concatenate([dec_all, dec[new]])
        n_all = np.concatenate([n_all, np.ones(new.size)])
    return SkyCoord(ra_all, dec_all, unit="deg")


def _fit_one(i: int, shared: tuple):
    """Cross-match and fit exposure ``i`` to its reference (a task of one pass)."""
    wcss, stars, refs, fit, sigma, radius, max_separation = shared
    return _match_and_fit(wcss[i], stars[i], refs[i], fit, sigma, radius, max_separation)


def align_exposures(exposures: Sequence[Any], catalogs: Sequence[Mapping[str, Any]],
                    reference: SkyCoord | Table | None = None, *, fit: str = "rscale",
                    epochs: Sequence[Any] | None = None, reference_epoch: Any = 2016.0,
                    sigma: float = 3.0, search_radius: u.Quantity = 2.0 * u.arcsec,
                    max_separation: u.Quantity = 0.05 * u.arcsec, passes: int = 2,
                    reference_name: str | None = None, scheduler: Any = "sync",
                    jobs: int | None = None
                    ) -> tuple[list[Any], list[ExposureAlignment]]:
    """Align several exposures to each other and, if given, to a reference catalog.

    Parameters
    ----------
    exposures : sequence of ExposureWCS or of mappings {label: gwcs.WCS}
        The exposures (e.g. from :func:`wfc3gwcs.wcs_from_exposure`); each exposure's
        chips share one pointing and get one fit.
    catalogs : sequence of mappings {label: (x, y) or Table with x, y}
        Each exposure's measured star positions per chip, image pixels in the **astropy
        convention** (centre of the first pixel at 0).
    reference : SkyCoord or Table, optional
        Gaia-like catalog (see :func:`reference_at_epoch`). Without it the exposures are
        aligned relative to the first one.
    fit : {"shift", "rscale", "general"}
        Model of each exposure's correction (see :func:`~wfc3gwcs.align`).
    epochs : sequence of Time or float (Julian year), optional
        One per exposure; needed when the reference has proper motions.
    reference_epoch : Time or float
        Epoch of a reference table without a ``ref_epoch`` column.
    sigma : float
        Clipping threshold of each fit.
    search_radius : Quantity
        Largest pointing error searched in the first pass (offset search).
    max_separation : Quantity
        Largest separation of a pair after the offset (first pass) or the fit (later
        passes) is removed.
    passes : int
        Match-and-fit passes (the first with the offset search; each later one re-matches
        through the corrected WCSs).
    reference_name : str, optional
        Name of the reference catalog, recorded in each corrected WCS's alignment record
        (default: ``reference.meta["name"]`` of a Table that has one; without a reference,
        the record names the exposure the others were aligned to).
    scheduler : {"sync", "threads", "processes"} or dask.distributed.Client
        Where the per-exposure cross-matches and fits of a pass run when there is a
        ``reference`` (each exposure is then fitted on its own; without one, each fit uses
        the exposures fitted before it, so they run here in order). See
        :mod:`wfc3gwcs.scheduling`; ``jobs`` threads or processes.

    Returns
    -------
    (aligned, reports)
        ``aligned``: one corrected exposure per input, of the same kind (ExposureWCS with
        new ``wcs``, or dict); the inputs are untouched. ``reports``: one
        :class:`ExposureAlignment` per exposure. Each corrected WCS's
        ``wfc3gwcs_meta["alignment"]`` is the whole correction relative to its input
        (all passes composed; see :func:`~wfc3gwcs.astrometry.align.alignment_record`),
        written by :func:`wfc3gwcs.save`; the held-fixed exposure is returned as given.
    """
    exposures = list(exposures)
    catalogs = list(catalogs)
    wcss, stars = _checked_inputs(exposures, catalogs, epochs, passes)
    names = [getattr(e, "source", "") or f"exposure {i}" for i, e in enumerate(exposures)]
    refs = None
    if reference is not None:
        refs = [reference_at_epoch(reference, None if epochs is None else epochs[i],
                                   reference_epoch=reference_epoch)
                for i in range(len(exposures))]
    fits_, counts = _run_passes(wcss, stars, refs, fit=fit, sigma=sigma,
                                search_radius=search_radius, max_separation=max_separation,
                                passes=passes, scheduler=scheduler, jobs=jobs)
    if reference_name is None:
        meta = getattr(reference, "meta", None)
        reference_name = (meta.get("name") if isinstance(meta, Mapping) else None) if (
            reference is not None) else f"relative to {names[0]}"
    _record_alignments(wcss, fits_, counts, reference_name, passes)
    aligned = []
    for e, w in zip(exposures, wcss, strict=True):
        if isinstance(getattr(e, "wcs", None), dict):
            aligned.append(dataclasses.replace(e, wcs=w))
        else:
            aligned.append(w)
    reports = [ExposureAlignment(names[i], fits_[i], counts[i],
                                 None if epochs is None else _to_time(epochs[i]))
               for i in range(len(exposures))]
    return aligned, reports


def _checked_inputs(exposures: list, catalogs: list, epochs: Sequence[Any] | None,
                    passes: int) -> tuple[list[dict], list[dict]]:
    """Each exposure's WCSs and star positions per chip, after checking
    :func:`align_exposures`'s inputs agree (one catalog and epoch per exposure, chips the
    exposure has)."""
    if len(catalogs) != len(exposures):
        raise ValueError(f"give one catalog per exposure: {len(exposures)} exposure(s),"
                         f" {len(catalogs)} catalog(s)")
    if epochs is not None and len(epochs) != len(exposures):
        raise ValueError(f"give one epoch per exposure: {len(exposures)} exposure(s),"
                         f" {len(epochs)} epoch(s)")
    if passes < 1:
        raise ValueError(f"passes must be >= 1, got {passes}")
    wcss = [_wcs_dict(e) for e in exposures]
    stars = []
    for i, (w, cat) in enumerate(zip(wcss, catalogs, strict=True)):
        unknown = set(cat) - set(w)
        if unknown:
            raise ValueError(f"catalog {i} names chips {sorted(unknown)} not in exposure {i}"
                             f" ({sorted(w)})")
        stars.append({lab: _xy(cat[lab], f"catalog {i} {lab}") for lab in w if lab in cat})
    return wcss, stars


def _run_passes(wcss: list[dict], stars: list[dict], refs: list | None, *, fit: str,
                sigma: float, search_radius, max_separation, passes: int, scheduler: Any,
                jobs: int | None) -> tuple[list[AlignmentFit | None], list[int]]:
    """The match-and-fit passes of :func:`align_exposures`; ``wcss`` is updated in place.

    Returns
    -------
    (fits, counts)
        Per exposure, the passes' fits composed into one (None for the held-fixed one)
        and the number of stars matched in the last pass.
    """
    n_exp = len(wcss)
    fits_: list[AlignmentFit | None] = [None] * n_exp
    counts = [0] * n_exp
    for p in range(passes):
        radius = search_radius if p == 0 else None
        if refs is not None:  # independent fits: wherever the scheduler runs them
            from ..scheduling import completed

            shared = (wcss, stars, refs, fit, sigma, radius, max_separation)
            for outcome in completed(_fit_one, range(n_exp), scheduler=scheduler,
                                     jobs=jobs, shared=shared):
                if outcome.error is not None:
                    raise outcome.error
                i = outcome.index
                wcss[i], step, counts[i] = outcome.value
                fits_[i] = _compose(fits_[i], step)
            continue
        for i in range(1, n_exp):  # exposure 0 is held fixed
            others = [j for j in range(n_exp) if j != i and (j < i or p > 0)]
            ref = _mean_catalog([_sky(wcss[j], stars[j]) for j in others], max_separation)
            wcss[i], step, counts[i] = _match_and_fit(
                wcss[i], stars[i], ref, fit, sigma, radius, max_separation)
            fits_[i] = _compose(fits_[i], step)
    return fits_, counts


def _record_alignments(wcss: list[dict], fits_: list[AlignmentFit | None], counts: list[int],
                       reference_name: str | None, passes: int) -> None:
    """Put each fitted exposure's alignment record on its corrected WCSs (in place)."""
    from .align import alignment_record

    for i, result in enumerate(fits_):
        if result is None:
            continue
        record = alignment_record(result, reference_name, method="align_exposures",
                                  passes=passes, matched=counts[i])
        wcss[i] = {lab: _with_alignment(w, record) for lab, w in wcss[i].items()}
