"""Writing the portable form: distortion chains with standard transform tags only.

A file written with ``save(obj, path, portable=True)`` holds no wfc3gwcs tag, so asdf,
asdf-astropy and gwcs alone (no wfc3gwcs) read, evaluate and re-save it. Each distortion
chain of :mod:`wfc3gwcs.fast.layout` is rewritten as:

* the look-up table step ``Identity(2) + T`` with ``T = Mapping((0, 1, 0, 1)) | (Sx & Sy)``,
  each of ``Sx``, ``Sy`` a sum of one ``Tabular2D`` per lithographic zone (linear,
  ``bounds_error=False``, ``fill_value=0``) plus a zero ``Tabular2D`` over the chip with
  ``fill_value=NaN`` (NaN off the chip). A zone's grid is its own nodes; an edge strip (a
  single node in x) is two identical columns, so constant in x. Each zone is half-open
  with the released rule: the end a zone does not own (the left zone's end at an x line,
  the upper zone's start at the y line) is moved to the adjacent float
  (``numpy.nextafter``), so a point exactly on a line (a pixel centre in x) falls in
  exactly one zone. Forward values agree with the compiled kernel's to ~1e-12 px (meta
  frame; rounding only).
* the polynomial step unchanged (``Identity(2) + normalised_polynomial``, standard tags).
* step inverses made of standard models: the polynomial's is a fitted inverse polynomial
  (degree :data:`START_DEGREE`) followed by fixed-point iterations
  ``u <- u + M (xc - u - P(u))`` (``M`` the inverse Jacobian at the chip centre); the
  table's is ``x <- u - T(x)`` started at ``x = u``, with the outer zones extended
  linearly beyond the chip so iterates near an edge stay defined, then NaN off the chip.
  Beyond :data:`LINE_CLEARANCE` px of a lithographic line they reproduce the exact
  (Newton) inverse to the error measured at write time and recorded in the file (well
  below :data:`MAX_INVERSE_ERROR`); within it, where the table jumps, they may differ by
  up to the jump.

The file's tree also holds :data:`~wfc3gwcs.asdf.portable_form.PORTABLE_KEY`: plain
metadata (format, provenance, per-chain filter/chip, solution and table origin, the
measured errors; for a WCS its pointing fit). Reading back is
:mod:`~wfc3gwcs.asdf.portable_read`.

Positions: the chains take astropy pixels (centre of first pixel at 0); the table and
polynomial steps work in the paper's convention (centre of pixel (1, 1) at (0.5, 0.5)).
"""

from __future__ import annotations

import math
from datetime import UTC, datetime
from typing import Any

import numpy as np
from astropy.modeling import CompoundModel, Model
from astropy.modeling.models import (
    AffineTransformation2D,
    Identity,
    Mapping,
    Polynomial2D,
    Scale,
    Shift,
    Tabular2D,
)

from ..conventions import PAPER_MINUS_ASTROPY, POLY_CENTRE, POLY_NORM
from ..fast.layout import CHAIN, forward_layout, inverse_layout, rebuild, stages
from ..fast.pieces import EDGE_SLACK
from ..models.lithographic import X_LINES, LithographicGrid, LithographicTable
from ..models.polynomial import fit_inverse_start
from ._tree import key_for, map_tree, plain_meta
from .portable_form import FORMAT, MASK_NAN, MASK_RAISES, PORTABLE_KEY, axis_zones, compose

__all__ = [
    "LINE_CLEARANCE",
    "MAX_INVERSE_ERROR",
    "POLYNOMIAL_ITERATIONS",
    "START_DEGREE",
    "TABLE_ITERATIONS",
    "make_portable",
    "polynomial_inverse_model",
    "portable_metadata",
    "portable_table",
    "portable_tree",
    "sample_pixels",
    "solution_metadata",
    "table_inverse_model",
]

LINE_CLEARANCE: float = 1.0
#: Largest portable-inverse error (pixels) a file may be written with, beyond the clearance.
MAX_INVERSE_ERROR: float = 1e-3
#: Degree of the fitted inverse polynomial that starts the polynomial step's iterations.
START_DEGREE: int = 5
#: Fixed-point iterations of the polynomial (after the fitted start) and table inverses.
POLYNOMIAL_ITERATIONS: int = 4
TABLE_ITERATIONS: int = 4

def _nan_outside(domain, name: str) -> Tabular2D:
    """A zero ``Tabular2D`` over ``domain`` (paper convention) giving NaN outside it."""
    (x0, x1), (y0, y1) = domain
    return Tabular2D(points=(np.array([x0, x1]), np.array([y0, y1])),
                     lookup_table=np.zeros((2, 2)), method="linear", bounds_error=False,
                     fill_value=np.nan, name=name)


def _sum(models: list[Model], name: str) -> Model:
    total = models[0]
    for m in models[1:]:
        total = total + m
    total.name = name
    return total


def portable_table(table: LithographicTable, *, margin: float = 0.0,
                   off_chip: str | None = MASK_NAN) -> CompoundModel:
    """Return ``table`` as standard models: ``Mapping((0, 1, 0, 1)) | (Sx & Sy)``.

    Parameters
    ----------
    table : LithographicTable
        The look-up table (inputs in the paper's convention).
    margin : float
        Extend the zones at the detector edges by this many pixels (linearly); 0 for the
        forward step, where the chip's domain is closed.
    off_chip : str or None
        Name of the zero ``Tabular2D`` added to ``Sx`` and ``Sy`` that gives NaN outside
        the chip (``None``: no such term, 0 outside the zones).

    Returns
    -------
    astropy.modeling.CompoundModel
        ``(x, y) -> (dx, dy)`` (paper convention, pixels), each of ``Sx``/``Sy`` a sum of
        one half-open ``Tabular2D`` per lithographic zone.
    """
    grid = table.grid
    sums = []
    for values, label in ((table.table_x, "dx"), (table.table_y, "dy")):
        terms = [] if off_chip is None else [_nan_outside(grid.domain, off_chip)]
        for j, (ypts, wy) in enumerate(axis_zones(grid, "y", margin)):
            for i, (xpts, wx) in enumerate(axis_zones(grid, "x", margin)):
                terms.append(Tabular2D(points=(xpts, ypts), lookup_table=wx @ values.T @ wy.T,
                                       method="linear", bounds_error=False, fill_value=0.0,
                                       name=f"zone_x{i}_y{j}_{label}"))
        sums.append(_sum(terms, f"lithographic_{label}"))
    model = Mapping((0, 1, 0, 1), name="xy_xy") | (sums[0] & sums[1])
    model.name = "lithographic_table"
    model.inputs, model.outputs = ("x", "y"), ("dx", "dy")
    return model


# -- step inverses of standard models -------------------------------------------------------
def _state_step(update: Model) -> CompoundModel:
    """``(a, b, x, y) -> (a, b, update(a, b, x, y))``: one iteration on a 4-value state."""
    return Mapping((0, 1, 0, 1, 2, 3)) | (Identity(2) & update)


def _first(n_inputs: int = 4) -> Mapping:
    return Mapping((0, 1), n_inputs=n_inputs)


def _last() -> Mapping:
    return Mapping((2, 3), n_inputs=4)


def table_inverse_model(table: LithographicTable, iterations: int = TABLE_ITERATIONS
                        ) -> CompoundModel:
    """Return the standard-model inverse of ``Identity(2) + table``: ``(u, v) -> (x, y)``
    (paper convention) by ``x <- u - T(x)`` from ``x = u``; NaN off the chip."""
    margin = math.ceil(2.0 * table.reach + 1.0)
    extended = portable_table(table, margin=margin, off_chip=None)
    extended.name = "lithographic_table_extended"
    step = _state_step(_first() - (_last() | extended))
    step.name = "table_fixed_point"
    model = Mapping((0, 1, 0, 1), name="start_at_u")
    for _ in range(iterations):
        model = model | step
    (x0, x1), (y0, y1) = table.grid.domain  # preimages within EDGE_SLACK: on the edge
    mask = _nan_outside(((x0 - EDGE_SLACK, x1 + EDGE_SLACK), (y0 - EDGE_SLACK, y1 + EDGE_SLACK)),
                        "off_chip_nan")
    keep = Mapping((0, 1, 0, 1)) | ((Mapping((0,), n_inputs=2) + mask)
                                    & (Mapping((1,), n_inputs=2) + mask))
    model = model | _last() | keep
    model.name = "table_inverse"
    model.inputs, model.outputs = ("u", "v"), ("x", "y")
    return model


def _normalise() -> CompoundModel:
    (cx, cy), (nx, ny) = POLY_CENTRE, POLY_NORM
    return ((Shift(-cx, name="centre_x") | Scale(1.0 / nx, name="norm_x"))
            & (Shift(-cy, name="centre_y") | Scale(1.0 / ny, name="norm_y")))


def _start_polynomial(polynomial: Model, domain, reach: float) -> CompoundModel:
    """The fitted inverse ``xc -> u ~ xc + Q(xc)`` of ``u -> u + P(u)`` (degree
    :data:`START_DEGREE` in the normalised corrected position), fitted on a grid over
    ``domain`` widened by ``reach`` + 2 px."""
    (x0, x1), (y0, y1) = domain
    pad = reach + 2.0
    names, coef = fit_inverse_start(polynomial, ((x0 - pad, x1 + pad), (y0 - pad, y1 + pad)),
                                    degree=START_DEGREE)
    fits = [Polynomial2D(START_DEGREE, name=name, **dict(zip(names, c, strict=True)))
            for name, c in zip(("start_x", "start_y"), coef, strict=True)]
    model = Identity(2) + (_normalise() | Mapping((0, 1, 0, 1)) | (fits[0] & fits[1]))
    model.name = "fitted_inverse_polynomial"
    return model


def _centre_preconditioner(polynomial: Model) -> AffineTransformation2D:
    """``(I + dP/du)^-1`` at the centre of the normalisation (the fixed-point's gain)."""
    from ..models.polynomial import polynomial_parts

    parts = polynomial_parts(polynomial)
    if parts is None:
        raise ValueError(f"not a normalised polynomial of wfc3gwcs: {polynomial!r}")
    kx, ky = float(parts.norm_x.factor.value), float(parts.norm_y.factor.value)
    jac = np.array([[parts.poly_x.c1_0.value * kx, parts.poly_x.c0_1.value * ky],
                    [parts.poly_y.c1_0.value * kx, parts.poly_y.c0_1.value * ky]])
    return AffineTransformation2D(matrix=np.linalg.inv(np.eye(2) + jac),
                                  translation=[0.0, 0.0], name="newton_gain")


def polynomial_inverse_model(polynomial: Model, domain, reach: float = 0.0,
                             iterations: int = POLYNOMIAL_ITERATIONS) -> CompoundModel:
    """Return the standard-model inverse of ``Identity(2) + polynomial``: corrected
    ``(xc, yc)`` -> table-corrected ``(u, v)`` (paper convention), a fitted start then
    ``u <- u + M (xc - u - P(u))``. ``polynomial`` is used as is (shared)."""
    start = _start_polynomial(polynomial, domain, reach)
    residual = (_first() - _last()) - (_last() | polynomial)
    step = _state_step(_last() + (residual | _centre_preconditioner(polynomial)))
    step.name = "polynomial_fixed_point"
    model = Mapping((0, 1, 0, 1)) | (Identity(2) & start)
    for _ in range(iterations):
        model = model | step
    model = model | _last()
    model.name = "polynomial_inverse"
    model.inputs, model.outputs = ("xc", "yc"), ("u", "v")
    return model


# -- whole chains -----------------------------------------------------------------------------
class _Converter:
    """Rewrites models with standard tags only, sharing one portable step per exact step
    (so a WCS's stored inverse aliases its forward chain's) and recording each chain."""

    def __init__(self):
        self.steps: dict[tuple[int, int], tuple[CompoundModel, CompoundModel]] = {}
        self.chains: list[dict[str, Any]] = []
        self.done: dict[int, Model] = {}

    def portable_steps(self, table: LithographicTable, polynomial: Model):
        key = (id(table), id(polynomial))
        if key not in self.steps:
            step_t = Identity(2, name="raw") + portable_table(
                table, off_chip=MASK_RAISES if table.bounds_error else MASK_NAN)
            step_t.name = "table_correction"
            step_t.inverse = table_inverse_model(table)
            step_p = Identity(2, name="table_corrected") + polynomial
            step_p.name = "polynomial_correction"
            step_p.inverse = polynomial_inverse_model(polynomial, table.grid.domain,
                                                      table.reach)
            self.steps[key] = (step_t, step_p)
        return self.steps[key]

    def forward(self, model: CompoundModel, lay) -> CompoundModel:
        step_t, step_p = self.portable_steps(lay.table, lay.polynomial_step.right)
        # the stages of CHAIN, the table's and the polynomial's made portable; the
        # others (the user's own to_paper shifts kept as they are) unchanged
        own = {"to_paper": stages(model)[0], "table": step_t, "polynomial": step_p}
        chain = compose([own[stage.name] if stage.name in own else stage.step(lay)
                         for stage in CHAIN if lay.present(stage)])
        chain.name = model.name
        chain.inputs, chain.outputs = model.inputs, model.outputs
        if model._user_bounding_box is not None:
            chain.bounding_box = model.bounding_box
        self.chains.append(_measure(model, chain, lay.table))
        return chain

    def inverse(self, model: CompoundModel, lay) -> CompoundModel:
        step_t, step_p = self.portable_steps(lay.table_inverse.table,
                                             lay.polynomial_inverse.polynomial)
        own = {"to_paper": stages(model)[-1], "table": step_t.inverse,
               "polynomial": step_p.inverse}
        parts = [own[stage.name] if stage.name in own else getattr(lay, stage.name)
                 for stage in CHAIN[::-1]]
        chain = compose([part for part in parts if part is not None])
        chain.name = model.name
        chain.inputs, chain.outputs = model.inputs, model.outputs
        return chain

    def convert(self, model):
        """Return ``model`` with every distortion chain (or inverse) made portable."""
        from .fused import plain

        if not isinstance(model, Model):
            return model
        if id(model) in self.done:
            return self.done[id(model)]
        original = model
        model = plain(model)
        if isinstance(model, CompoundModel):
            lay = forward_layout(model)
            if lay is not None:
                new = self.forward(model, lay)
            elif (lay := inverse_layout(model)) is not None:
                new = self.inverse(model, lay)
            else:
                left, right = self.convert(model.left), self.convert(model.right)
                new = model if (left is model.left and right is model.right) else (
                    rebuild(model, left, right))
                if model._user_inverse is not None:
                    inverse = self.convert(model._user_inverse)
                    if new is model and inverse is not model._user_inverse:
                        new = rebuild(model, left, right)
                    if inverse is not model._user_inverse:
                        new.inverse = inverse
        else:
            _refuse_custom(model)
            new = model
            if model._user_inverse is not None:
                inverse = self.convert(model._user_inverse)
                if inverse is not model._user_inverse:
                    new = model.copy()
                    new.inverse = inverse
        self.done[id(original)] = new
        return new


def _refuse_custom(model: Model) -> None:
    module = type(model).__module__
    if module.startswith("wfc3gwcs"):
        raise ValueError(
            f"cannot write {type(model).__name__} {model.name!r} portably: it is not part of a"
            " distortion chain of wfc3gwcs.fast.layout (only whole chains, or their"
            " inverses, are rewritten with standard models); save it with portable=False")


# -- measurement --------------------------------------------------------------------------------
def sample_pixels(chip: int) -> tuple[np.ndarray, np.ndarray]:
    """Return the astropy pixels (centre of first pixel at 0) where the portable form is
    measured: every 16 px over the chip plus its pixel edges, and points 1.01, 1.5 and 3 px
    either side of every lithographic line; points within :data:`LINE_CLEARANCE` px of a
    line are left out."""
    from ..conventions import CHIP_SHAPE_XY

    half = PAPER_MINUS_ASTROPY
    near = np.array([-3.0, -1.5, -1.01, 1.01, 1.5, 3.0])
    x_lines = np.array(X_LINES) - half
    y_line = LithographicGrid.for_chip(chip).y_edges[1] - half
    xs = np.concatenate([np.arange(0.0, CHIP_SHAPE_XY[0], 16.0), [-half, CHIP_SHAPE_XY[0] - half],
                         (x_lines[:, None] + near).ravel()])
    ys = np.concatenate([np.arange(0.0, CHIP_SHAPE_XY[1], 16.0), [-half, CHIP_SHAPE_XY[1] - half],
                         y_line + near])
    xs = xs[np.min(np.abs(xs[:, None] - x_lines), axis=1) > LINE_CLEARANCE]
    xs = xs[(xs >= -half) & (xs <= CHIP_SHAPE_XY[0] - half)]
    ys = ys[(np.abs(ys - y_line) > LINE_CLEARANCE)]
    x, y = np.meshgrid(np.unique(xs), np.unique(ys))
    return x.ravel(), y.ravel()


def _measure(exact: Model, portable: CompoundModel, table: LithographicTable) -> dict:
    """Errors of the portable chain against the exact one, pixels (see the module doc)."""
    from .fused import restore_fast_path

    exact = restore_fast_path(exact)
    x, y = sample_pixels(_chip(table))
    X, Y = exact(x, y)
    pX, pY = portable(x, y)
    forward = float(np.max(np.hypot(pX - X, pY - Y)))
    ix, iy = portable.inverse(X, Y)
    err = np.hypot(ix - x, iy - y)
    inverse = float(np.max(err)) if np.all(np.isfinite(err)) else math.inf
    name = portable.name
    if not inverse <= MAX_INVERSE_ERROR:
        raise ValueError(
            f"the portable inverse of {name!r} is off by up to {inverse:.3g} px beyond"
            f" {LINE_CLEARANCE} px of a lithographic line (limit {MAX_INVERSE_ERROR} px):"
            " its look-up table moves points too far for the fixed-point inverse; save it"
            " with portable=False")
    return {
        "chain": name,
        "forward_max_error_px": forward,
        "inverse_max_error_px": inverse,
        "inverse_rms_error_px": float(np.sqrt(np.mean(err**2))),
        "measured_on": (f"{x.size} pixels: every 16 px over the chip, its edges, and 1.01-3 px"
                        f" either side of each lithographic line (none within"
                        f" {LINE_CLEARANCE} px of one); errors against the exact chain and"
                        " its Newton inverse, astropy pixels"),
        "inverse_method": (f"polynomial: degree-{START_DEGREE} fitted inverse, then"
                           f" {POLYNOMIAL_ITERATIONS} iterations u <- u + M (xc - u - P(u));"
                           f" table: {TABLE_ITERATIONS} iterations x <- u - T(x) from x = u"),
        **_identify(exact, table),
    }


def _chip(table: LithographicTable) -> int:
    for chip in (1, 2):
        if table.grid == LithographicGrid.for_chip(chip):
            return chip
    raise ValueError("cannot write a look-up table with a custom grid portably (its grid is"
                     " neither chip 1's nor chip 2's of Sect. 3); save it with"
                     " portable=False")


def _identify(chain: Model, table: LithographicTable) -> dict:
    """Filter, chip and origin of a chain: a bundled solution if its numbers are one."""
    from ..distortion import distortion_model
    from ..solution import FILTERS, bundled_solution
    from .fused import plain

    chip = _chip(table)
    values = plain(chain).parameters
    for name in FILTERS:
        candidate = distortion_model(name, chip)
        bundled = bundled_solution(name, chip)
        if (np.array_equal(plain(candidate).parameters, values)
                and np.array_equal(bundled.table_x, table.table_x)
                and np.array_equal(bundled.table_y, table.table_y)):
            return {"filter": name, "chip": chip,
                    "solution_origin": "bundled Bellini et al. (2011) solution",
                    "table_origin": bundled.table_origin}
    return {"filter": None, "chip": chip, "solution_origin": "not a bundled solution",
            "table_origin": "zero" if table.is_zero else "not a bundled table"}


# -- objects and trees ------------------------------------------------------------------------
def _portable_wcs(wcs, converter: _Converter):
    from gwcs import WCS

    steps = [(step.frame, converter.convert(step.transform)) for step in wcs.pipeline]
    new = WCS(steps, name=wcs.name)
    new.pixel_shape = wcs.pixel_shape
    return new


def make_portable(obj: Any) -> tuple[Any, list[dict[str, Any]]]:
    """Return ``obj`` written with standard models only, and one record per chain.

    Parameters
    ----------
    obj : astropy Model, gwcs.WCS, Solution, or a mapping/list of them
        A distortion chain (:func:`wfc3gwcs.distortion_model`), a WCS
        (:func:`wfc3gwcs.build_wcs`, :func:`wfc3gwcs.wcs_from_exposure`), a solution (its
        model chain), or e.g. ``ExposureWCS.wcs``. Positions keep their conventions.

    Returns
    -------
    (object, list of dict)
        The converted object (``Solution``: its chain) and, per chain, its filter, chip,
        origin and the measured forward and inverse errors (pixels).

    Raises
    ------
    ValueError
        If a custom model is not part of a whole chain, a table has a custom grid, or the
        portable inverse would be worse than :data:`MAX_INVERSE_ERROR`.
    """
    converter = _Converter()
    return _convert(obj, converter), converter.chains


def _convert(obj, converter):
    from gwcs import WCS

    def solution(obj):
        from ..distortion import solution_model

        return converter.convert(solution_model(obj))

    def wcs(obj: WCS):
        return _portable_wcs(obj, converter)

    def other(obj):
        raise TypeError(f"cannot write a {type(obj).__name__} portably: expected a Solution,"
                        " a gwcs.WCS, an astropy model or a mapping of them")

    return map_tree(obj, solution=solution, wcs=wcs, model=converter.convert, other=other)


def solution_metadata(solution) -> dict[str, Any]:
    """A :class:`~wfc3gwcs.solution.Solution`'s numbers and provenance as plain YAML: the
    solution document (``solution-1.1.0``) without its model chain and tag."""
    from .solution import SolutionConverter

    doc = SolutionConverter().to_yaml_tree(solution, SolutionConverter.tags[0], None)
    doc.pop("model")
    return plain_meta(doc)


def portable_metadata(obj: Any, chains: list[dict[str, Any]]) -> dict[str, Any]:
    """The plain metadata of a portable file holding ``obj`` (see :func:`make_portable`)."""
    from gwcs import WCS

    from .._version import __version__
    from ..solution import Solution
    from .solution import BIBCODE

    meta: dict[str, Any] = {
        "format": FORMAT,
        "note": ("standard transform tags only: the look-up table as one Tabular2D per"
                 " lithographic zone, step inverses of standard models (fixed-point"
                 " iterations); wfc3gwcs.load restores the exact models"),
        "bibcode": BIBCODE,
        "software": {"name": "wfc3gwcs", "version": __version__},
        "created": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%S.%fZ"),
        "line_clearance_px": LINE_CLEARANCE,
        "inverse_max_error_px": max((c["inverse_max_error_px"] for c in chains), default=0.0),
        "chains": chains,
    }
    if isinstance(obj, Solution):
        meta["solution"] = solution_metadata(obj)
    wcss = obj if isinstance(obj, dict) else {"wcs": obj}
    pointing = {k: getattr(w, "wfc3gwcs_meta", None) for k, w in wcss.items()
                if isinstance(w, WCS)}
    if any(v is not None for v in pointing.values()):
        meta["wcs"] = {k: v for k, v in pointing.items() if v is not None}
    return plain_meta(meta)


def portable_tree(obj: Any) -> dict[str, Any]:
    """Return the ASDF tree :func:`wfc3gwcs.save` writes for ``obj`` with ``portable=True``:
    ``{"model" or "wcs": converted, PORTABLE_KEY: metadata}`` (a Solution is written as
    its model chain, its numbers and provenance in the metadata)."""
    key = key_for(obj)  # refuses what save refuses, with the same message
    key = "model" if key == "solution" else key
    converted, chains = make_portable(obj)
    return {key: converted, PORTABLE_KEY: portable_metadata(obj, chains)}
