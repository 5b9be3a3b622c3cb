"""The distortion solution of one filter and chip, and the bundled Bellini et al. (2011) sets.

A :class:`Solution` holds the numbers only (no models); :mod:`wfc3gwcs.distortion` turns
it into a composable model chain, always with the formulas of the authors' released
routine. Two sets are bundled (:func:`bundled_solution`): ``"released"`` (the default), the
released routine's numbers with its real look-up tables, and ``"paper"``, the printed
Tables A and 3 with zero tables. All position-like numbers are in the paper's pixel
convention (centre of pixel (1, 1) at (0.5, 0.5)).
"""

from __future__ import annotations

import copy
import dataclasses
import json
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from typing import Any, Literal

import numpy as np
import yaml

from .models.lithographic import TABLE_SHAPE

__all__ = [
    "CHIPS",
    "FILTERS",
    "LinearTerms",
    "Solution",
    "bundled_solution",
    "normalize_chip",
    "normalize_filter",
]

TableOrigin = Literal["released", "zero", "fitted", "imported"]
TABLE_ORIGINS: tuple[str, ...] = ("released", "zero", "fitted", "imported")

Source = Literal["released", "paper"]
#: Bundled sets of numbers: the released routine's (default) and the paper as printed.
SOURCES: tuple[str, ...] = ("released", "paper")

CHIPS: tuple[int, ...] = (1, 2)


@cache
def _bundled_data() -> dict[str, Any]:
    text = resources.files("wfc3gwcs").joinpath("data/bellini2011.yaml").read_text()
    return yaml.safe_load(text)


@cache
def _released_data() -> dict[str, Any]:
    text = resources.files("wfc3gwcs").joinpath("data/bellini2011_released.json").read_text()
    data = json.loads(text)
    from .models.lithographic import LithographicGrid

    # The released node positions must be the grid's (Sect. 3): checked once, here.
    for chip in CHIPS:
        grid = LithographicGrid.for_chip(chip)
        if not (np.array_equal(grid.x_nodes, data["x_nodes"])
                and np.array_equal(grid.y_nodes, data["y_nodes"][str(chip)])):
            raise RuntimeError(f"bundled released tables: node positions of chip {chip} are"
                               " not those of LithographicGrid.for_chip; data file damaged?")
    return data


#: The 10 filters with a solution, in the paper's order.
FILTERS: tuple[str, ...] = tuple(_bundled_data()["filters"])


def normalize_filter(filter: str) -> str:
    """Return the canonical (upper-case) filter name, or raise ``ValueError``.

    Parameters
    ----------
    filter : str
        A WFC3/UVIS filter name, any case (``"f606w"``, ``"F606W"``).
    """
    if not isinstance(filter, str):
        raise ValueError(f"filter must be a string, one of {FILTERS}; got {filter!r}")
    name = filter.strip().upper()
    if name not in FILTERS:
        raise ValueError(f"no solution for filter {filter!r}; valid filters are {FILTERS}")
    return name


def normalize_chip(chip: int) -> int:
    """Return ``chip`` as an int 1 or 2 (the paper's chip[1]/chip[2]), or raise ``ValueError``.

    chip[1] is UVIS2, the first SCI extension of an ``_flt`` (CCDCHIP=2); chip[2] is UVIS1.
    """
    if isinstance(chip, bool) or not isinstance(chip, (int, np.integer)) or int(chip) not in CHIPS:
        raise ValueError(
            f"chip must be 1 (chip[1] = UVIS2, CCDCHIP=2) or 2 (chip[2] = UVIS1, CCDCHIP=1);"
            f" got {chip!r}"
        )
    return int(chip)


@dataclass(frozen=True)
class LinearTerms:
    """Linear terms of Table 3 for one filter.

    ``dx, dy, A, B, C, D`` map chip[2] into chip[1] (pixels); ``scale, DX, DY`` put both
    chips into the meta frame. Pixels in the paper's convention.
    """

    dx: float
    dy: float
    A: float
    B: float
    C: float
    D: float
    scale: float
    DX: float
    DY: float

    @classmethod
    def from_columns(cls, columns: Any, values: Any) -> LinearTerms:
        """Build the terms from the data files' column names (``SCALE`` for ``scale``) and
        their values, in the same order."""
        return cls(**{("scale" if c == "SCALE" else c): float(v)
                      for c, v in zip(columns, values, strict=True)})


@dataclass(frozen=True)
class Solution:
    """The distortion solution of one filter and one chip.

    Attributes
    ----------
    filter : str
        Canonical filter name.
    chip : int
        1 or 2 (the paper's chip[1] = UVIS2, chip[2] = UVIS1).
    a, b : tuple of float
        The 9 normalised polynomial coefficients (pixels) correcting x and y,
        terms x~, y~, x~^2, x~y~, y~^2, x~^3, x~^2y~, x~y~^2, y~^3.
    linear : LinearTerms
        Table 3 terms; ``dx..D`` are used for chip 2 only.
    table_x, table_y : numpy.ndarray
        Look-up-table corrections (pixels), shape ``(18, 38)`` (rows in y, columns in x).
    table_origin : {"released", "zero", "fitted", "imported"}
        Where the tables come from: the released routine's (the bundled default), none
        (``"zero"``: e.g. the paper's printed numbers), fitted, or imported.
    provenance : dict
        Free-form provenance (bibcode, source tables, notes).
    """

    filter: str
    chip: int
    a: tuple[float, ...]
    b: tuple[float, ...]
    linear: LinearTerms
    table_x: np.ndarray = field(default_factory=lambda: np.zeros(TABLE_SHAPE))
    table_y: np.ndarray = field(default_factory=lambda: np.zeros(TABLE_SHAPE))
    table_origin: TableOrigin = "zero"
    provenance: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "filter", normalize_filter(self.filter))
        object.__setattr__(self, "chip", normalize_chip(self.chip))
        for name in ("a", "b"):
            coeffs = tuple(float(c) for c in getattr(self, name))
            if len(coeffs) != 9 or not np.all(np.isfinite(coeffs)):
                raise ValueError(f"{name} must hold 9 finite coefficients, got {coeffs!r}")
            object.__setattr__(self, name, coeffs)
        for name in ("table_x", "table_y"):
            table = np.array(getattr(self, name), dtype=float)
            if table.shape != TABLE_SHAPE:
                raise ValueError(f"{name} must have shape {TABLE_SHAPE}, got {table.shape}")
            if not np.all(np.isfinite(table)):
                raise ValueError(f"{name} holds non-finite values")
            table.flags.writeable = False
            object.__setattr__(self, name, table)
        if self.table_origin not in TABLE_ORIGINS:
            raise ValueError(
                f"table_origin must be one of {TABLE_ORIGINS}, got {self.table_origin!r}"
            )

    def replace(self, **changes: Any) -> Solution:
        """Return a copy with ``changes`` applied (see :func:`dataclasses.replace`)."""
        return dataclasses.replace(self, **changes)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Solution):
            return NotImplemented
        return (
            (self.filter, self.chip, self.a, self.b, self.linear, self.table_origin)
            == (other.filter, other.chip, other.a, other.b, other.linear, other.table_origin)
            and np.array_equal(self.table_x, other.table_x)
            and np.array_equal(self.table_y, other.table_y)
        )

    __hash__ = None  # type: ignore[assignment]

    def digest(self) -> str:
        """Return a SHA-256 hex digest of what :meth:`__eq__` compares.

        The filter, chip, polynomial, linear terms, table origin and tables (their float64
        bytes): equal solutions have equal digests, and any edit changes it. Used to name
        a solution in files and to key caches by content.
        """
        import hashlib

        h = hashlib.sha256()
        h.update(repr((self.filter, self.chip, self.a, self.b,
                       dataclasses.astuple(self.linear), self.table_origin)).encode())
        for table in (self.table_x, self.table_y):
            h.update(np.ascontiguousarray(table, dtype="<f8").tobytes())
        return h.hexdigest()

    def __repr__(self) -> str:
        source = self.provenance.get("source", "")
        tables = "zero tables" if not (self.table_x.any() or self.table_y.any()) else (
            f"tables max {max(np.abs(self.table_x).max(), np.abs(self.table_y).max()):.3f} px")
        return (f"<Solution {self.filter} chip {self.chip}: table_origin={self.table_origin!r},"
                f" {tables}{', ' + source if source else ''}>")


def bundled_solution(filter: str, chip: int, *, source: Source = "released") -> Solution:
    """Return a bundled Bellini et al. (2011) solution for ``filter`` and ``chip``.

    Parameters
    ----------
    filter : str
        One of :data:`FILTERS`, any case.
    chip : int
        1 (chip[1] = UVIS2) or 2 (chip[2] = UVIS1).
    source : {"released", "paper"}
        ``"released"`` (default): the numbers of the authors' released routine, what
        published work used -- 4-decimal polynomials, its meta constants and its real
        look-up tables (``table_origin="released"``). ``"paper"``: the paper as printed --
        Table A (3 decimals), Table 3 (whose DY differs from the routine's for 8
        filters) and zero tables. Both are evaluated with the released formulas; the
        differences are tabulated in ``docs/conventions.md``.

    Returns
    -------
    Solution
        A new object at each call, equal to the others: the numbers are read from the
        data files once per process, and each caller has its own ``provenance`` dict.
    """
    name = normalize_filter(filter)
    chip = normalize_chip(chip)
    if source not in SOURCES:
        raise ValueError(f"source must be one of {SOURCES}, got {source!r}")
    # Built once per (filter, chip, source); each caller gets its own object: the same
    # read-only numbers (views: their WRITEABLE flag cannot be set back) and its own copy
    # of the free-form provenance, so an edit by one caller never reaches another.
    cached = _built_solution(name, chip, source)
    out = copy.copy(cached)
    object.__setattr__(out, "table_x", cached.table_x.view())
    object.__setattr__(out, "table_y", cached.table_y.view())
    object.__setattr__(out, "provenance", copy.deepcopy(cached.provenance))
    return out


@cache
def _built_solution(name: str, chip: int, source: Source) -> Solution:
    if source == "released":
        return _released_solution(name, chip)
    return _paper_solution(name, chip)


def _paper_solution(name: str, chip: int) -> Solution:
    data = _bundled_data()
    poly = data["polynomial"]["coefficients"][name][f"chip{chip}"]
    linear = LinearTerms.from_columns(data["linear"]["columns"], data["linear"]["values"][name])
    provenance = {
        "bibcode": data["reference"]["bibcode"],
        "source": "paper as printed",
        "polynomial": "Table A",
        "linear": "Table 3",
        "tables": "zero placeholder: values not published in the paper",
    }
    return Solution(name, chip, poly["a"], poly["b"], linear, provenance=provenance)


def _released_solution(name: str, chip: int) -> Solution:
    data = _released_data()
    poly = data["poly"][name][str(chip)]
    meta = data["meta"][name]
    linear = LinearTerms.from_columns(meta.keys(), meta.values())
    tables = data["tables"][name][str(chip)]
    provenance = {
        "bibcode": data["reference"]["bibcode"],
        "source": "released routine",
        "polynomial": "released routine (4 decimals; Table A is their 3-decimal rounding)",
        "linear": "released routine meta constants (DY differs from Table 3 for 8 filters)",
        "tables": "released routine look-up tables (0.001 px)",
        "routine": data["reference"]["released_routine"],
    }
    return Solution(name, chip, poly["a"], poly["b"], linear, table_x=tables["dx"],
                    table_y=tables["dy"], table_origin="released", provenance=provenance)
