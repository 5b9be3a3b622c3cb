"""Your own distortion solution, wherever the bundled one is used: ``solution=`` arguments.

Every function that builds a model or a WCS from an image or a filter/chip (``correct``,
``wcs_from_exposure``, ``wcs_from_fits``, ``update_fits``, the ``attach``/``update``/
``correct`` commands) takes ``solution=`` as one of:

* ``None``: the bundled Bellini et al. (2011) solution;
* a :class:`~wfc3gwcs.Solution` (one filter and chip);
* a mapping ``{1: Solution, 2: Solution}`` keyed by the paper's chip (1 = chip[1] = UVIS2,
  CCDCHIP=2; 2 = chip[2] = UVIS1), or a sequence of solutions (keyed by their own chip);
* the result of :func:`~wfc3gwcs.self_calibrate` or :func:`~wfc3gwcs.import_gc_images`
  (anything with a ``solutions`` mapping or a ``solution`` attribute);
* a path to an ASDF file written by :func:`~wfc3gwcs.save` (``portable=True`` or not)
  holding one solution, or a mapping or list of them; or a sequence of such paths.

This module is the one place ``solution=`` is resolved: every function and command taking
it (and :func:`~wfc3gwcs.self_calibrate`'s ``initial``, the ``plot`` command's
``--solution``) calls :func:`solutions_by_chip` or :func:`solution_for`.

:func:`solutions_by_chip` turns any of these into ``{chip: Solution}``;
:func:`solution_for` picks the one for a filter and chip and refuses, naming both, a
solution made for another filter or chip.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

from .errors import SolutionMismatchError
from .solution import Solution, normalize_chip, normalize_filter

__all__ = ["SolutionLike", "solution_for", "solutions_by_chip"]  # (errors: wfc3gwcs.errors)

#: What ``solution=`` accepts (see the module docstring).
SolutionLike = Any


def _load(path: str | os.PathLike) -> Any:
    from .asdf.files import load

    return load(path)


def _collect(obj: Any, found: list[Solution], where: str) -> None:
    if isinstance(obj, Solution):
        found.append(obj)
    elif isinstance(obj, (str, os.PathLike)):
        _collect(_load(obj), found, f"the file {os.fspath(obj)} holds a")
    elif isinstance(obj, Mapping):
        for key, value in obj.items():
            before = len(found)
            _collect(value, found, where)
            for s in found[before:]:
                if isinstance(key, (int, str)) and str(key).strip() in ("1", "2") and (
                        int(key) != s.chip):
                    raise SolutionMismatchError(
                        f"solution under key {key!r} is for chip {s.chip} ({s.filter}); the"
                        " keys of a per-chip mapping are the paper's chips 1 and 2")
    elif hasattr(obj, "solutions") and isinstance(obj.solutions, Mapping):
        _collect(obj.solutions, found, where)
    elif hasattr(obj, "solution") and isinstance(obj.solution, Solution):
        found.append(obj.solution)
    elif isinstance(obj, Sequence) and not isinstance(obj, (bytes, bytearray)):
        for value in obj:
            _collect(value, found, where)
    else:
        raise TypeError(
            f"solution must be a Solution, a mapping {{1: Solution, 2: Solution}}, the result"
            f" of self_calibrate/import_gc_images or an ASDF file of a Solution saved by"
            f" wfc3gwcs.save (portable or not); {where or 'got'} {type(obj).__name__}")


def solutions_by_chip(solution: SolutionLike) -> dict[int, Solution] | None:
    """Return ``{chip: Solution}`` for any accepted ``solution=`` value (None -> None).

    Raises
    ------
    SolutionMismatchError
        Two different solutions given for one chip, a mapping key that is not the
        solution's chip, or solutions of different filters.
    TypeError
        An object that is not (and does not hold) a :class:`~wfc3gwcs.Solution`.
    wfc3gwcs.asdf.files.FileFormatError, FileNotFoundError
        An ASDF path that is not a valid wfc3gwcs file.
    """
    if solution is None:
        return None
    found: list[Solution] = []
    _collect(solution, found, "")
    if not found:
        raise TypeError("solution= holds no Solution")
    out: dict[int, Solution] = {}
    for s in found:
        if s.chip in out and out[s.chip] != s:
            raise SolutionMismatchError(f"two different solutions given for chip {s.chip}")
        out[s.chip] = s
    filters = sorted({s.filter for s in out.values()})
    if len(filters) > 1:
        raise SolutionMismatchError(f"the solutions given are for different filters {filters};"
                                    " give the solutions of one filter")
    return out


def solution_for(solution: SolutionLike, filter: str, chip: int, *,
                 what: str = "the image") -> Solution | None:
    """Return the solution of ``solution=`` to use for ``filter`` and ``chip`` (None: bundled).

    Parameters
    ----------
    solution : SolutionLike
        See the module docstring.
    filter : str
        Filter of the data (e.g. the header's FILTER).
    chip : int
        Paper chip of the data (1 = chip[1] = UVIS2, 2 = UVIS1).
    what : str
        How the data are named in the error message (e.g. ``"extension 'SCI,1'"``).

    Raises
    ------
    SolutionMismatchError
        If the solution is for another filter, or has no solution for ``chip``.
    """
    chips = solutions_by_chip(solution)
    if chips is None:
        return None
    filter = normalize_filter(filter)
    chip = normalize_chip(chip)
    sol_filter = next(iter(chips.values())).filter
    if sol_filter != filter:
        raise SolutionMismatchError(
            f"{what} is filter {filter} but the solution given is for {sol_filter}; give a"
            f" {filter} solution, or choose the filter explicitly (filter='{sol_filter}',"
            f" command line --filter {sol_filter}) to apply it anyway")
    if chip not in chips:
        raise SolutionMismatchError(
            f"{what} is chip {chip} (chip[{chip}] = UVIS{3 - chip}) but the solution given"
            f" has only chip(s) {sorted(chips)}; give a mapping {{1: Solution, 2: Solution}}"
            " or an ASDF file holding both")
    return chips[chip]
