"""Inputs of the self-calibration: the catalogs as one set of measurements, and the
initial solutions."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from astropy.table import Table

from ...conventions import CHIP_SHAPE_XY, to_paper_offset
from ...solution import Solution, bundled_solution, normalize_filter

__all__ = ["Measurements", "initial_solutions", "prepare", "split_catalogs"]


@dataclass(frozen=True)
class Measurements:
    """All measurements, sorted by exposure; positions raw, paper convention."""

    x: np.ndarray
    y: np.ndarray
    chip: np.ndarray
    mag: np.ndarray
    star: np.ndarray  # 0..n_stars-1
    exp: np.ndarray  # 0..n_exp-1
    star_ids: np.ndarray
    names: list[str]
    metas: list[dict]
    slices: list[slice]  # rows of each exposure

    @property
    def n_stars(self) -> int:
        return int(self.star_ids.size)

    @property
    def n_exp(self) -> int:
        return len(self.names)


def split_catalogs(catalogs) -> list[Table]:
    """One table per exposure (a single table is split on its ``exposure`` column)."""
    if isinstance(catalogs, Table):
        if "exposure" not in catalogs.colnames:
            raise ValueError("a single catalog table needs an 'exposure' column; or pass one "
                             "table per exposure")
        keys = np.asarray(catalogs["exposure"])
        out = []
        for key in dict.fromkeys(keys.tolist()):
            t = catalogs[keys == key]
            t.meta = {**catalogs.meta, "exposure": key}
            out.append(t)
        return out
    return [c if isinstance(c, Table) else Table(c) for c in catalogs]


def prepare(catalogs, origin: str | int, filter: str | None) -> tuple[Measurements, str]:
    """Check the catalogs and return their measurements and the (single) filter."""
    tables = split_catalogs(catalogs)
    filters = {normalize_filter(t.meta["filter"]) for t in tables if "filter" in t.meta}
    if filter is not None:
        filters.add(normalize_filter(filter))
    if len(filters) > 1:
        raise ValueError(f"catalogs (and initial solution) mix filters {sorted(filters)}; "
                         "self-calibrate one filter at a time")
    if not filters:
        raise ValueError("no filter given: set table.meta['filter'] or pass an initial "
                         "solution")
    filt = filters.pop()
    offset = to_paper_offset(origin)
    cols: dict[str, list] = {k: [] for k in ("x", "y", "chip", "mag", "star", "exp")}
    names, metas, slices = [], [], []
    start = 0
    for i, t in enumerate(tables):
        missing = [c for c in ("x", "y", "chip", "star") if c not in t.colnames]
        if missing:
            raise ValueError(f"catalog {i} lacks column(s) {missing}; need x, y, chip, star "
                             "(and optionally mag)")
        x = np.asarray(t["x"], dtype=float) + offset
        y = np.asarray(t["y"], dtype=float) + offset
        chip = np.asarray(t["chip"]).astype(np.int8)
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
            raise ValueError(f"catalog {i} holds non-finite positions")
        if not np.all(np.isin(chip, (1, 2))):
            raise ValueError(f"catalog {i}: chip must be 1 or 2")
        inside = (x >= 0) & (x <= CHIP_SHAPE_XY[0]) & (y >= 0) & (y <= CHIP_SHAPE_XY[1])
        if not inside.all():
            raise ValueError(f"catalog {i}: {int((~inside).sum())} position(s) off the chip "
                             f"(origin={origin!r}: is the pixel convention right?)")
        cols["x"].append(x)
        cols["y"].append(y)
        cols["chip"].append(chip)
        cols["mag"].append(np.asarray(t["mag"], dtype=float) if "mag" in t.colnames
                           else np.zeros(len(t)))
        cols["star"].append(np.asarray(t["star"]))
        cols["exp"].append(np.full(len(t), i, dtype=np.int32))
        names.append(str(t.meta.get("exposure", f"exposure{i}")))
        metas.append(dict(t.meta))
        slices.append(slice(start, start + len(t)))
        start += len(t)
    star_ids, star = np.unique(np.concatenate(cols["star"]), return_inverse=True)
    cat = {k: np.concatenate(v) for k, v in cols.items()}
    data = Measurements(cat["x"], cat["y"], cat["chip"], cat["mag"], star.astype(np.int64),
                        cat["exp"], star_ids, names, metas, slices)
    return data, filt


def filter_hint(initial) -> str | None:
    """The filter of the initial solution(s), if any."""
    if isinstance(initial, Solution):
        return initial.filter
    if isinstance(initial, Mapping):
        return next(iter(initial.values())).filter if initial else None
    if initial is not None and len(initial):
        return next(iter(initial)).filter
    return None


def initial_solutions(initial, filt: str, chips: Sequence[int]) -> dict[int, Solution]:
    """``{chip: Solution}`` to start from (default: the bundled released solution)."""
    if initial is None:
        return {c: bundled_solution(filt, c) for c in chips}
    if isinstance(initial, Solution):
        initial = [initial]
    if isinstance(initial, Mapping):
        sols = {int(c): s for c, s in initial.items()}
    else:
        sols = {s.chip: s for s in initial}
    for c, s in sols.items():
        if s.filter != filt:
            raise ValueError(f"initial solution is for {s.filter}, catalogs are {filt}")
        if s.chip != c:
            raise ValueError(f"initial solution for chip {c} says chip {s.chip}")
    missing = [c for c in chips if c not in sols]
    if missing:
        raise ValueError(f"catalogs hold chip(s) {missing} but no initial solution for them")
    return {c: sols[c] for c in chips}
