"""The layout of a distortion chain, defined once and recognised by structure.

:func:`wfc3gwcs.solution_model` builds, and the fast path, ASDF loading and the WCS
recognise, chains of this shape (``|`` between stages; names are free)::

    forward:  Shift & Shift | Identity(2) + LithographicTable
              | Identity(2) + normalised_polynomial | [AffineTransformation2D]
              | AffineTransformation2D
    inverse:  AffineTransformation2D | [AffineTransformation2D] | PolynomialInverse
              | TableInverse | Shift & Shift

(``[...]``: the chip[2] -> chip[1] map, chip 2 only). :func:`forward_layout` and
:func:`inverse_layout` return the stages' models, or None for anything else; types are
checked with ``isinstance``, so renamed or deep-copied chains are recognised.
"""

from __future__ import annotations

from dataclasses import dataclass

from astropy.modeling import CompoundModel, Model
from astropy.modeling.models import AffineTransformation2D, Identity, Shift

from ..models.inverse import PolynomialInverse, TableInverse
from ..models.lithographic import LithographicTable
from ..models.polynomial import PolynomialParts, polynomial_parts

__all__ = [
    "ForwardLayout",
    "InverseLayout",
    "forward_layout",
    "inverse_layout",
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

    @property
    def leaves(self) -> list[Model]:
        """Leaves holding the kernels' parameter vector ``p``, in its order."""
        out = [*self.to_paper, *self.polynomial.leaves]
        if self.chip_affine is not None:
            out.append(self.chip_affine)
        out.append(self.meta_affine)
        return out


@dataclass(frozen=True)
class InverseLayout:
    """The stages of an inverse chain (see the module docstring)."""

    meta_affine: AffineTransformation2D
    chip_affine: AffineTransformation2D | None
    polynomial_inverse: PolynomialInverse
    table_inverse: TableInverse
    from_paper: tuple[Shift, Shift]


def forward_layout(model: Model) -> ForwardLayout | None:
    """Return the stages of ``model`` if it is a forward distortion chain, else None."""
    parts = stages(model)
    if len(parts) not in (4, 5):
        return None
    to_paper = _shifts(parts[0])
    table = _plus_identity(parts[1], LithographicTable)
    poly_model = _plus_identity(parts[2], CompoundModel)
    poly = None if poly_model is None else polynomial_parts(poly_model)
    affines = parts[3:]
    if (to_paper is None or table is None or poly is None
            or not all(isinstance(a, AffineTransformation2D) for a in affines)):
        return None
    chip = affines[0] if len(affines) == 2 else None
    return ForwardLayout(to_paper, parts[1], table, parts[2], poly, chip, affines[-1])


def inverse_layout(model: Model) -> InverseLayout | None:
    """Return the stages of ``model`` if it is an inverse distortion chain, else None."""
    parts = stages(model)
    if len(parts) not in (4, 5):
        return None
    *affines, poly_inv, table_inv, from_paper = parts
    shifts = _shifts(from_paper)
    if (shifts is None or not isinstance(poly_inv, PolynomialInverse)
            or not isinstance(table_inv, TableInverse)
            or not all(isinstance(a, AffineTransformation2D) for a in affines)):
        return None
    chip = affines[1] if len(affines) == 2 else None
    return InverseLayout(affines[0], chip, poly_inv, table_inv, shifts)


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
