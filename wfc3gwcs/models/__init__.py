"""Model pieces of the solution, each an ``astropy.modeling`` model."""

from .inverse import PolynomialInverse, TableInverse
from .linear import chip2_to_chip1, to_meta
from .lithographic import LithographicGrid, LithographicTable, TableFit, fit_table
from .polynomial import normalised_polynomial, polynomial_coefficients

__all__ = [
    "LithographicGrid",
    "LithographicTable",
    "PolynomialInverse",
    "TableFit",
    "TableInverse",
    "chip2_to_chip1",
    "fit_table",
    "normalised_polynomial",
    "polynomial_coefficients",
    "to_meta",
]
