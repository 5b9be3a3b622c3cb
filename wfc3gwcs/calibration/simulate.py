"""Deterministic simulator of self-calibration catalogs like those of Bellini et al. (2011).

A cluster-like (Plummer) star field is observed in exposures dithered by ~1000 px at several
roll angles; each exposure has its own pointing, roll jitter and scale ("breathing"). Both
chips are simulated, chip[2] placed above chip[1] with the truth's chip[2]-to-chip[1] linear
terms (which leave the ~35-px gap). True meta-frame positions are mapped to raw pixels with
the *exact* inverse of the truth distortion in the released form (the inverse of
:func:`~wfc3gwcs.distortion.correction_model`: polynomial, then table), then
magnitude-dependent noise and a few per cent of outliers are added.

Everything is deterministic for a given :attr:`SimulationConfig.seed`. The output catalogs are
the input format of :func:`wfc3gwcs.calibration.self_calibrate`: one astropy ``Table`` per
exposure with columns ``star, chip, x, y, mag`` (positions in the **astropy convention**,
centre of the first pixel at 0, i.e. paper convention minus 0.5), plus the truth columns
``sigma`` (injected 1-D noise, px) and ``outlier`` (bool), and ``meta`` keys ``exposure``,
``filter``, ``roll`` (degrees), ``scale`` (true breathing factor).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from astropy.table import Table

from ..conventions import META_Y_OFFSET, PAPER_MINUS_ASTROPY, PHI_CENTRE
from ..distortion import correction_model, meta_to_chip_model
from ..models.lithographic import LithographicGrid
from ..solution import Solution, bundled_solution, normalize_filter
from .gauge import normalise_gauge

__all__ = [
    "Simulation",
    "SimulationConfig",
    "noise_sigma",
    "simulate",
    "synthetic_table",
    "truth_solutions",
]


@dataclass(frozen=True)
class SimulationConfig:
    """Parameters of a simulated calibration data set.

    Attributes
    ----------
    filter : str
        Filter of the truth (bundled) polynomial and linear terms.
    n_stars : int
        Stars in the field.
    plummer_radius, field_radius : float
        Plummer scale radius and truncation radius of the star field, pixels.
    rolls : tuple of float
        Roll angles (degrees) of the visits.
    dithers : int
        Exposures per roll, on a ``ceil(sqrt(dithers))``-square grid of ``dither`` px steps.
    dither, dither_jitter : float
        Dither step and random pointing jitter (pixels).
    scale_jitter, roll_jitter : float
        Per-exposure rms of the scale (fraction) and of the roll (degrees).
    mag_range : (float, float)
        Instrumental magnitudes (bright, faint); luminosity function ``dN/dm ~ 10^(0.3 m)``.
        The default stops where the noise is ~2x the bright floor: a calibration catalog
        keeps the well-measured stars.
    sigma_bright : float
        1-D position noise of the brightest stars (pixels).
    mag_knee : float
        Magnitude where the photon noise equals ``sigma_bright``.
    outlier_fraction, outlier_sigma : float
        Fraction of measurements displaced by a Gaussian of ``outlier_sigma`` px.
    table_amplitude : float
        Rms of the per-segment offsets of the synthetic truth table (0: the bundled
        solution's own tables, see :func:`truth_solutions`).
    source : {"released", "paper"}
        Bundled solution the truth starts from (:func:`truth_solutions`).
    seed : int
        Seed of every random number.
    """

    filter: str = "F606W"
    n_stars: int = 100000
    plummer_radius: float = 4000.0
    field_radius: float = 5200.0
    rolls: tuple[float, ...] = (105.0, 200.0, 280.0)
    dithers: int = 4
    dither: float = 1000.0
    dither_jitter: float = 60.0
    scale_jitter: float = 5e-5
    roll_jitter: float = 0.01
    mag_range: tuple[float, float] = (-14.0, -11.0)
    sigma_bright: float = 0.01
    mag_knee: float = -12.5
    outlier_fraction: float = 0.03
    outlier_sigma: float = 0.3
    table_amplitude: float = 0.02
    source: str = "released"
    seed: int = 2011

    @classmethod
    def small(cls, **changes: Any) -> SimulationConfig:
        """CI-sized configuration: 3 rolls x 4 dithers, 130 000 stars (~230 per cell)."""
        return replace(cls(n_stars=130000, dithers=4), **changes)

    @classmethod
    def large(cls, **changes: Any) -> SimulationConfig:
        """Benchmark configuration: 3 rolls x 9 dithers (the paper's 3x3 grids), 200 000 stars."""
        return replace(cls(n_stars=200000, dithers=9), **changes)

    def noiseless(self) -> SimulationConfig:
        """Return this configuration without noise and outliers."""
        return replace(self, sigma_bright=0.0, outlier_fraction=0.0)


@dataclass(frozen=True)
class Simulation:
    """A simulated data set: catalogs, truth solutions and exposure truths."""

    config: SimulationConfig
    catalogs: list[Table]
    truth: dict[int, Solution]
    exposures: list[dict[str, float]] = field(default_factory=list)


def noise_sigma(mag: np.ndarray, sigma_bright: float, mag_knee: float) -> np.ndarray:
    """1-D position noise (pixels) at instrumental magnitude ``mag``.

    ``sigma_bright * sqrt(1 + 10**(0.4 (mag - mag_knee)))``: a floor for bright stars, photon
    noise (sigma ~ flux^-1/2) for faint ones.
    """
    return sigma_bright * np.sqrt(1.0 + 10.0 ** (0.4 * (np.asarray(mag) - mag_knee)))


def synthetic_table(chip: int, amplitude: float = 0.02, seed: int = 0
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(table_x, table_y)`` with jumps of ~``amplitude`` px at the lithographic lines.

    Each lithographic segment (x zone times y zone) gets an independent offset of rms
    ``amplitude``, plus a gradient and a curvature across the segment (rms ``amplitude / 4``
    each at the segment's edge), so the table is smooth inside a segment and jumps at its
    boundaries like the real one (Sect. 3, Fig. 2).
    """
    grid = LithographicGrid.for_chip(chip)
    rng = np.random.default_rng([seed, chip])
    gy, gx = np.meshgrid(grid.y_nodes, grid.x_nodes, indexing="ij")
    # Zone of each grid point by index: the two points on a line belong to different zones.
    zy, zx = np.meshgrid(np.repeat(np.arange(grid.y_cells.size), grid.y_cells),
                         np.repeat(np.arange(grid.x_cells.size), grid.x_cells), indexing="ij")
    nzx, nzy = grid.x_edges.size - 1, grid.y_edges.size - 1
    tables = []
    for _ in range(2):
        offset = amplitude * rng.standard_normal((nzy, nzx))
        slope = 0.25 * amplitude * rng.standard_normal((2, nzy, nzx))
        xmid = 0.5 * (grid.x_edges[zx] + grid.x_edges[zx + 1])
        ymid = 0.5 * (grid.y_edges[zy] + grid.y_edges[zy + 1])
        xw = grid.x_edges[zx + 1] - grid.x_edges[zx]
        yw = grid.y_edges[zy + 1] - grid.y_edges[zy]
        curve = 0.25 * amplitude * rng.standard_normal((nzy, nzx))
        ux, uy = 2 * (gx - xmid) / xw, 2 * (gy - ymid) / yw
        t = (offset[zy, zx] + slope[0, zy, zx] * ux + slope[1, zy, zx] * uy
             + curve[zy, zx] * (ux * ux + uy * uy - 2.0 / 3.0))
        tables.append(t)
    return tables[0], tables[1]


def truth_solutions(filter: str = "F606W", table_amplitude: float = 0.02, seed: int = 0,
                    *, source: str = "released") -> dict[int, Solution]:
    """Return the truth: a bundled solution, optionally with :func:`synthetic_table` tables.

    Parameters
    ----------
    filter : str
        Filter of the bundled polynomial and linear terms.
    table_amplitude : float
        If > 0, the tables are replaced by :func:`synthetic_table` and the result put in the
        canonical gauge (:func:`~wfc3gwcs.calibration.gauge.normalise_gauge`: tables
        orthogonal to the cubics), so a self-calibration's tables can be compared with it
        directly after normalising them the same way. If 0, the bundled solution of
        ``source`` itself, unchanged (released: its real tables; paper: zero tables).
    seed : int
        Seed of the synthetic tables.
    source : {"released", "paper"}
        Which bundled solution (:func:`~wfc3gwcs.solution.bundled_solution`).
    """
    out = {}
    for chip in (1, 2):
        sol = bundled_solution(filter, chip, source=source)
        if table_amplitude > 0:
            tx, ty = synthetic_table(chip, table_amplitude, seed)
            sol = normalise_gauge(sol.replace(
                table_x=tx, table_y=ty, table_origin="fitted",
                provenance={**sol.provenance,
                            "tables": f"synthetic_table(amplitude={table_amplitude}, "
                                      f"seed={seed})"}))
        out[chip] = sol
    return out


def _plummer(rng: np.random.Generator, n: int, a: float, rmax: float) -> np.ndarray:
    umax = (rmax / a) ** 2 / (1 + (rmax / a) ** 2)  # Plummer cumulative mass at rmax
    u = rng.uniform(0, umax ** 1.5, n) ** (2 / 3)
    r = a * np.sqrt(u / (1 - u))
    phi = rng.uniform(0, 2 * np.pi, n)
    return np.stack([r * np.cos(phi), r * np.sin(phi)], axis=1)


def _magnitudes(rng: np.random.Generator, n: int, bright: float, faint: float) -> np.ndarray:
    alpha = 0.3 * np.log(10)
    lo, hi = np.exp(alpha * bright), np.exp(alpha * faint)
    return np.log(lo + rng.uniform(0, 1, n) * (hi - lo)) / alpha


def _meta_to_chip(solution: Solution, X: np.ndarray, Y: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Invert the linear part: meta (X, Y) -> corrected chip frame (paper convention)."""
    return meta_to_chip_model(solution)(X, Y)


def simulate(config: SimulationConfig | None = None, *,
             truth: dict[int, Solution] | None = None) -> Simulation:
    """Simulate calibration catalogs.

    Parameters
    ----------
    config : SimulationConfig, optional
        Default :meth:`SimulationConfig.small`.
    truth : dict {chip: Solution}, optional
        Truth distortion; default :func:`truth_solutions` of ``config.filter`` with
        ``config.table_amplitude``.

    Returns
    -------
    Simulation
        Catalogs (astropy convention positions, see the module docstring), the truth and
        per-exposure truths (``u0, v0`` pointing in sky pixels, ``roll`` deg, ``scale``).
    """
    config = SimulationConfig.small() if config is None else config
    filt = normalize_filter(config.filter)
    if truth is None:
        truth = truth_solutions(filt, config.table_amplitude, config.seed,
                                source=config.source)
    rng = np.random.default_rng(config.seed)
    sky = _plummer(rng, config.n_stars, config.plummer_radius, config.field_radius)
    mags = _magnitudes(rng, config.n_stars, *config.mag_range)
    sigma_star = noise_sigma(mags, config.sigma_bright, config.mag_knee)
    n_side = int(np.ceil(np.sqrt(config.dithers)))
    grid = (np.arange(n_side) - (n_side - 1) / 2) * config.dither
    offsets = np.array([(gx_, gy_) for gy_ in grid for gx_ in grid])[:config.dithers]
    inverses = {c: correction_model(s, bounds_error=False).inverse for c, s in truth.items()}
    # Centre of the two-chip meta frame (paper convention): chip[1] spans Y ~ 200..2251 and
    # chip[2] ~ 2290..4340.
    meta_centre = np.array([PHI_CENTRE[0], PHI_CENTRE[1] + META_Y_OFFSET + 1050.0])
    catalogs, exposures = [], []
    for r_index, roll in enumerate(config.rolls):
        for d_index, off in enumerate(offsets):
            theta = np.deg2rad(roll + config.roll_jitter * rng.standard_normal())
            scale = 1.0 + config.scale_jitter * rng.standard_normal()
            c, s = np.cos(theta), np.sin(theta)
            rot = np.array([[c, -s], [s, c]])
            pointing = rot @ off + config.dither_jitter * rng.standard_normal(2)
            # sky -> meta: X = centre + scale * R(-theta) (u - pointing)
            rel = (sky - pointing) @ rot  # R(-theta) applied to each row
            meta = meta_centre + scale * rel
            name = f"roll{r_index}_dither{d_index}"
            rows = []
            for chip, sol in sorted(truth.items()):
                xc, yc = _meta_to_chip(sol, meta[:, 0], meta[:, 1])
                near = (xc > -250) & (xc < 4350) & (yc > -250) & (yc < 2300)
                idx = np.nonzero(near)[0]
                x, y = inverses[chip](xc[idx], yc[idx])
                ok = np.isfinite(x) & np.isfinite(y)
                idx, x, y = idx[ok], x[ok], y[ok]
                sig = sigma_star[idx]
                x = x + sig * rng.standard_normal(idx.size)
                y = y + sig * rng.standard_normal(idx.size)
                bad = rng.uniform(size=idx.size) < config.outlier_fraction
                x[bad] += config.outlier_sigma * rng.standard_normal(int(bad.sum()))
                y[bad] += config.outlier_sigma * rng.standard_normal(int(bad.sum()))
                inside = (x > 0) & (x < 4096) & (y > 0) & (y < 2051)
                rows.append((idx[inside], np.full(int(inside.sum()), chip), x[inside],
                             y[inside], mags[idx[inside]] + 0.02 * rng.standard_normal(
                                 int(inside.sum())), sig[inside], bad[inside]))
            cols = [np.concatenate(v) for v in zip(*rows, strict=True)]
            table = Table(
                {"star": cols[0], "chip": cols[1].astype(np.int8),
                 "x": cols[2] - PAPER_MINUS_ASTROPY, "y": cols[3] - PAPER_MINUS_ASTROPY,
                 "mag": cols[4], "sigma": cols[5], "outlier": cols[6]},
                meta={"exposure": name, "filter": filt, "roll": float(np.rad2deg(theta)),
                      "scale": float(scale)},
            )
            catalogs.append(table)
            exposures.append({"name": name, "u0": float(pointing[0]),
                              "v0": float(pointing[1]), "roll": float(np.rad2deg(theta)),
                              "scale": float(scale)})
    return Simulation(config, catalogs, truth, exposures)
