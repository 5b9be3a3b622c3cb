"""The shape of a distortion chain, declared once: :data:`CHAIN`.

:func:`wfc3gwcs.solution_model` builds, and the fast path, ASDF loading and the WCS
recognise, chains of the stages of :data:`CHAIN`, in its order (``|`` between stages;
names are free)::

    forward:  Shift & Shift | Identity(2) + LithographicTable
              | Identity(2) + normalised_polynomial | [AffineTransformation2D]
              | AffineTransformation2D
    inverse:  AffineTransformation2D | [AffineTransformation2D] | PolynomialInverse
              | TableInverse | Shift & Shift

(``[...]``: the optional stage, the chip[2] -> chip[1] map, chip 2 only). Each
:class:`Stage` says how to recognise itself in a forward and in an inverse chain (types
are checked with ``isinstance``, so renamed or deep-copied chains are recognised), which
leaf models hold its parameters, the values the kernels' forward parameter vector
``p`` holds when it is absent, and a template to build it; its runs of ``p``
(:attr:`Stage.slots`; :data:`SLOTS`, :data:`N_PARAMS`) are
:data:`wfc3gwcs.fast.slots.RUNS` under its name (a leaf, so that the pieces the models
call need nothing that recognises models). Everything else reads them:
:func:`forward_layout` and :func:`inverse_layout` (the stages' models, or None for
anything else), :func:`forward_vector` (``p`` of a chain's current parameters),
:func:`build_forward` (a chain from ``p`` and a table alone), the fused chains
(:mod:`wfc3gwcs.fast.fused`) and the kernels' vectors (:mod:`wfc3gwcs.fast.pieces`). The
compiled kernels (:mod:`wfc3gwcs.fast.kernels`) index ``p`` by these slots' offsets,
written out as numbers (a test holds them to :data:`SLOTS`).

Adding a stage: one :class:`Stage` in :data:`CHAIN`, its runs of ``p`` in
:data:`~wfc3gwcs.fast.slots.RUNS` (and its numerics in the kernels).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from astropy.modeling import CompoundModel, Model
from astropy.modeling.models import AffineTransformation2D, Identity, Shift

from ..models.inverse import PolynomialInverse, TableInverse
from ..models.lithographic import LithographicTable
from ..models.polynomial import PolynomialParts, normalised_polynomial, polynomial_parts
from .slots import N_PARAMS, RUNS, SLOTS

__all__ = [
    "CHAIN",
    "LENGTHS",
    "N_PARAMS",
    "SLOTS",
    "ForwardLayout",
    "InverseLayout",
    "Stage",
    "build_forward",
    "forward_layout",
    "forward_vector",
    "inverse_layout",
    "position",
    "rebuild",
    "stages",
]


def stages(model: Model, op: str = "|") -> list[Model]:
    """The operands of the outermost run of ``op`` in ``model``, left to right."""
    if isinstance(model, CompoundModel) and model.op == op:
        return stages(model.left, op) + stages(model.right, op)
    return [model]


def _shifts(model) -> tuple[Shift, Shift] | None:
    if (isinstance(model, CompoundModel) and model.op == "&"
            and isinstance(model.left, Shift) and isinstance(model.right, Shift)):
        return model.left, model.right
    return None


def _plus_identity(model, right_type):
    if (isinstance(model, CompoundModel) and model.op == "+"
            and isinstance(model.left, Identity) and model.left.n_inputs == 2):
        right = model.right
        if isinstance(right, right_type):
            return right
    return None


# -- the stages: how each is recognised, where its parameters are, how it is built ------

def _to_paper(model) -> dict | None:
    shifts = _shifts(model)
    return None if shifts is None else {"to_paper": shifts}


def _from_paper(model) -> dict | None:
    shifts = _shifts(model)
    return None if shifts is None else {"from_paper": shifts}


def _table_step(model) -> dict | None:
    table = _plus_identity(model, LithographicTable)
    return None if table is None else {"table_step": model, "table": table}


def _table_inverse(model) -> dict | None:
    return {"table_inverse": model} if isinstance(model, TableInverse) else None


def _polynomial_step(model) -> dict | None:
    poly_model = _plus_identity(model, CompoundModel)
    parts = None if poly_model is None else polynomial_parts(poly_model)
    return None if parts is None else {"polynomial_step": model, "polynomial": parts}


def _polynomial_inverse(model) -> dict | None:
    return {"polynomial_inverse": model} if isinstance(model, PolynomialInverse) else None


def _affine(field: str) -> Callable[[Model], dict | None]:
    def match(model) -> dict | None:
        return {field: model} if isinstance(model, AffineTransformation2D) else None

    return match


def _shifts_template(table: LithographicTable) -> Model:
    return Shift(0.0) & Shift(0.0)


def _table_template(table: LithographicTable) -> Model:
    model = Identity(2) + table
    model.inverse = TableInverse(table, bounds_error=table.bounds_error)
    return model


def _polynomial_template(table: LithographicTable) -> Model:
    poly = normalised_polynomial([0.0] * 9, [0.0] * 9)
    model = Identity(2) + poly
    model.inverse = PolynomialInverse(poly, bounds_error=table.bounds_error)
    return model


def _affine_template(table: LithographicTable) -> Model:
    return AffineTransformation2D()


@dataclass(frozen=True)
class Stage:
    """One stage of the chain (see the module docstring).

    Attributes
    ----------
    name : str
        Its name (that of its model in :class:`ForwardLayout`).
    forward, inverse : callable
        ``model -> dict | None``: the fields of :class:`ForwardLayout` (of
        :class:`InverseLayout`) the stage's model fills if it is this stage of a forward
        (an inverse) chain, else None.
    leaves : callable
        ``ForwardLayout -> list of Model``: the leaves holding the stage's parameters, in
        the order of its slots.
    step : callable
        ``ForwardLayout -> Model``: the stage's model (the operand of ``|``).
    template : callable
        ``table -> Model``: the forward stage with any parameters (:func:`build_forward`
        writes them).
    optional : bool
        Whether a chain may leave it out; ``p`` then holds ``absent`` in its slots.
    absent : tuple of float
        The values of its slots when it is left out (a stage doing nothing).
    """

    name: str
    forward: Callable[[Model], dict | None]
    inverse: Callable[[Model], dict | None]
    leaves: Callable[[Any], list[Model]]
    step: Callable[[Any], Model]
    template: Callable[[LithographicTable], Model]
    optional: bool = False
    absent: tuple[float, ...] = ()

    @property
    def slots(self) -> tuple[tuple[str, int], ...]:
        """Its runs of the kernels' vector ``p``, in order: name and number of values
        (:data:`wfc3gwcs.fast.slots.RUNS`)."""
        return RUNS[self.name]

    @property
    def width(self) -> int:
        """How many values of ``p`` the stage holds."""
        return sum(n for _, n in self.slots)


#: An affine map (m00 m01 m10 m11 t0 t1) that does nothing.
_IDENTITY_AFFINE: tuple[float, ...] = (1.0, 0.0, 0.0, 1.0, 0.0, 0.0)

#: The chain, in forward order (the inverse chain runs it backwards).
CHAIN: tuple[Stage, ...] = (
    Stage("to_paper", _to_paper, _from_paper, leaves=lambda lay: list(lay.to_paper),
          step=lambda lay: lay.to_paper[0] & lay.to_paper[1],
          template=_shifts_template),
    Stage("table", _table_step, _table_inverse, leaves=lambda lay: [],
          step=lambda lay: lay.table_step, template=_table_template),
    Stage("polynomial", _polynomial_step, _polynomial_inverse,
          leaves=lambda lay: list(lay.polynomial.leaves),
          step=lambda lay: lay.polynomial_step,
          template=_polynomial_template),
    Stage("chip_affine", _affine("chip_affine"), _affine("chip_affine"),
          leaves=lambda lay: [lay.chip_affine], step=lambda lay: lay.chip_affine,
          template=_affine_template, optional=True, absent=_IDENTITY_AFFINE),
    Stage("meta_affine", _affine("meta_affine"), _affine("meta_affine"),
          leaves=lambda lay: [lay.meta_affine], step=lambda lay: lay.meta_affine,
          template=_affine_template),
)


if [stage.name for stage in CHAIN] != list(RUNS):
    raise RuntimeError(f"fast/slots.py's RUNS {list(RUNS)} must list CHAIN's stages in its"
                       f" order {[stage.name for stage in CHAIN]}")

#: How many stages a chain may have: the required ones, up to all.
LENGTHS: tuple[int, ...] = tuple(range(sum(not s.optional for s in CHAIN), len(CHAIN) + 1))


def position(name: str) -> int:
    """The index of stage ``name`` among a forward chain's stages (``stages(chain)``):
    fixed for the stages before the first optional one, which this is for (an inverse
    chain: ``-1 - position(name)``)."""
    names = [s.name for s in CHAIN]
    k = names.index(name)
    if any(s.optional for s in CHAIN[:k]):
        raise ValueError(f"stage {name!r} comes after an optional stage: no fixed index")
    return k


@dataclass(frozen=True)
class ForwardLayout:
    """The stages of a forward chain (see the module docstring)."""

    to_paper: tuple[Shift, Shift]
    table_step: CompoundModel
    table: LithographicTable
    polynomial_step: CompoundModel
    polynomial: PolynomialParts
    chip_affine: AffineTransformation2D | None
    meta_affine: AffineTransformation2D

    def present(self, stage: Stage) -> bool:
        """Whether ``stage`` of :data:`CHAIN` is in the chain."""
        return not stage.optional or getattr(self, stage.name) is not None

    @property
    def leaves(self) -> list[Model]:
        """Leaves holding the kernels' parameter vector ``p``, in its order (those of the
        stages present)."""
        return [leaf for stage in CHAIN if self.present(stage) for leaf in stage.leaves(self)]

    @property
    def steps(self) -> list[Model]:
        """The stages' models, in order (those present)."""
        return [stage.step(self) for stage in CHAIN if self.present(stage)]


@dataclass(frozen=True)
class InverseLayout:
    """The stages of an inverse chain (see the module docstring)."""

    meta_affine: AffineTransformation2D
    chip_affine: AffineTransformation2D | None
    polynomial_inverse: PolynomialInverse
    table_inverse: TableInverse
    from_paper: tuple[Shift, Shift]


def _match(model: Model, order: tuple[Stage, ...], side: str) -> dict | None:
    """The fields the stages of ``model`` fill, ``order`` being :data:`CHAIN` in the
    order of ``model``'s side (``"forward"`` or ``"inverse"``); None if it is not such a
    chain. Optional stages left out fill their fields with None."""
    parts = stages(model)
    optional = [s for s in order if s.optional]
    extra = len(parts) - (len(order) - len(optional))
    if not 0 <= extra <= len(optional):
        return None
    for kept in itertools.combinations(optional, extra):
        chosen = [s for s in order if not s.optional or s in kept]
        fields: dict[str, Any] = {s.name: None for s in optional}
        for stage, part in zip(chosen, parts, strict=True):
            found = getattr(stage, side)(part)
            if found is None:
                break
            fields.update(found)
        else:
            return fields
    return None


def forward_layout(model: Model) -> ForwardLayout | None:
    """Return the stages of ``model`` if it is a forward distortion chain, else None."""
    fields = _match(model, CHAIN, "forward")
    return None if fields is None else ForwardLayout(**fields)


def inverse_layout(model: Model) -> InverseLayout | None:
    """Return the stages of ``model`` if it is an inverse distortion chain, else None."""
    fields = _match(model, CHAIN[::-1], "inverse")
    return None if fields is None else InverseLayout(**fields)


def forward_vector(layout: ForwardLayout, values: np.ndarray) -> np.ndarray:
    """The kernels' ``p`` (:data:`N_PARAMS` values) from ``values``, the parameters of
    ``layout.leaves`` in order: the stages left out hold their ``absent`` values."""
    runs, at = [], 0
    for stage in CHAIN:
        if layout.present(stage):
            runs.append(values[at:at + stage.width])
            at += stage.width
        else:
            runs.append(np.asarray(stage.absent, dtype=float))
    return np.concatenate(runs)


def _assign(leaves: list[Model], values: np.ndarray) -> None:
    """Write ``values`` into the parameters of ``leaves``, in order."""
    at = 0
    for leaf in leaves:
        n = len(leaf.parameters)
        leaf.parameters = values[at:at + n]
        at += n


def build_forward(p: np.ndarray, table: LithographicTable,
                  present: dict[str, bool] | None = None) -> CompoundModel:
    """A forward chain of :data:`CHAIN` from the kernels' vector ``p`` and a table alone.

    Parameters
    ----------
    p : numpy.ndarray
        :data:`N_PARAMS` values, laid out as :data:`SLOTS`.
    table : LithographicTable
        The chain's look-up table.
    present : dict, optional
        Whether each optional stage is in the chain, by name; by default, unless ``p``
        holds its ``absent`` values.

    Returns
    -------
    astropy.modeling.CompoundModel
        ``stage | stage | ...``, one operand per stage present, each the stage's
        template with its parameters from ``p``.
    """
    p = np.asarray(p, dtype=float)
    if p.shape != (N_PARAMS,):
        raise ValueError(f"p must hold {N_PARAMS} values, got shape {p.shape}")
    parts, at = [], 0
    for stage in CHAIN:
        run = p[at:at + stage.width]
        at += stage.width
        keep = True
        if stage.optional:
            keep = (present or {}).get(stage.name,
                                       not np.array_equal(run, np.asarray(stage.absent)))
        if keep:
            parts.append((stage, stage.template(table), run))
    chain = parts[0][1]
    for _, model, _ in parts[1:]:
        chain = chain | model
    layout = forward_layout(chain)
    assert layout is not None  # the templates are the stages
    for stage, _, run in parts:
        _assign(stage.leaves(layout), run)
    return chain


def rebuild(model: CompoundModel, left: Model, right: Model, cls=CompoundModel, *args):
    """A compound model like ``model`` (same op, name, inputs, outputs, user inverse and
    bounding box) with operands ``left`` and ``right``, of class ``cls(*args, op, left,
    right, name=...)``: the one place fused, plain and restored chains are built."""
    new = cls(*args, model.op, left, right, name=model.name)
    new.inputs, new.outputs = model.inputs, model.outputs
    if model._user_inverse is not None:
        new.inverse = model._user_inverse
    if model._user_bounding_box is not None:
        try:
            new.bounding_box = model.bounding_box
        except NotImplementedError:  # explicitly disabled
            new.bounding_box = None
    return new
