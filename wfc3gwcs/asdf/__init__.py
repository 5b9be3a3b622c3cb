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

Every other piece keeps its standard tag; the fast path's ``FusedChain`` is stored as its
composable chain and fused again on :func:`load` (see :mod:`wfc3gwcs.asdf.fused`).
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

__all__ = [
    "EXTENSION_URI",
    "MANIFEST_URI",
    "SCHEMA_URI_PREFIX",
    "TAG_URI_PREFIX",
    "FileFormatError",
    "get_extensions",
    "get_resource_mappings",
    "load",
    "save",
]
