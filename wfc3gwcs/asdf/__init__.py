"""ASDF serialisation of the wfc3gwcs models and solutions with the package's own schemas.

The schemas and the manifest live in the top-level ``schemas/`` folder of the source tree
and are installed as ``wfc3gwcs/asdf/schemas``; asdf finds them through the
``asdf.resource_mappings`` entry point (:func:`~wfc3gwcs.asdf.extension.get_resource_mappings`)
and the converters through ``asdf.extensions``
(:func:`~wfc3gwcs.asdf.extension.get_extensions`). See ``docs/asdf.md``.

Tags (``asdf://wfc3gwcs.org/wfc3gwcs/tags/<name>-<version>``), the released routine's form:

* ``lithographic_table-1.1.0``: :class:`~wfc3gwcs.models.LithographicTable`;
* ``table_inverse-1.0.0``: :class:`~wfc3gwcs.models.TableInverse`;
* ``polynomial_inverse-1.0.0``: :class:`~wfc3gwcs.models.PolynomialInverse`;
* ``solution-1.1.0``: :class:`~wfc3gwcs.solution.Solution` with its model chain and
  provenance.

wfc3gwcs 0.1's tags (``lithographic_table-1.0.0``, ``correction_inverse-1.0.0``,
``solution-1.0.0``, the paper-as-printed form) are refused on reading.

The fast path has tags that wrap the standard object it is made of (``fused_chain-1.0.0``:
a ``FusedChain``; ``fast_wcs-1.0.0`` / ``grid_wcs-1.0.0``: a ``FastWCS`` / ``GridWCS``), so a
plain ``asdf.open`` gives these classes back wherever they sit in a tree; every other
piece keeps its standard tag. A portable file holds no wfc3gwcs tag: :func:`load`, or
:func:`restore` for a tree read with ``asdf.open``, gives back its exact models and
Solution (see :mod:`wfc3gwcs.asdf.fused`, :mod:`wfc3gwcs.asdf.restore_tree`).
"""

from .extension import (
    EXTENSION_URI,
    MANIFEST_URI,
    SCHEMA_URI_PREFIX,
    TAG_URI_PREFIX,
    get_extensions,
    get_resource_mappings,
)
from .files import FileFormatError, load, save
from .restore_tree import restore

__all__ = [
    "EXTENSION_URI",
    "MANIFEST_URI",
    "SCHEMA_URI_PREFIX",
    "TAG_URI_PREFIX",
    "FileFormatError",
    "get_extensions",
    "get_resource_mappings",
    "load",
    "restore",
    "save",
]
