"""The asdf extension and resource mappings of wfc3gwcs (entry-point functions).

Both functions are registered in ``pyproject.toml``: ``asdf.resource_mappings`` ->
:func:`get_resource_mappings`, ``asdf.extensions`` -> :func:`get_extensions`. They import
nothing heavy: converters name their types as strings, so astropy models are only
imported when a file actually uses them.
"""

from __future__ import annotations

from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path

from asdf.extension import ManifestExtension
from asdf.resource import DirectoryResourceMapping

from .uris import (
    AUTHORITY,
    EXTENSION_URI,
    MANIFEST_URI,
    MANIFEST_URI_PREFIX,
    SCHEMA_URI_PREFIX,
    TAG_URI_PREFIX,
)

__all__ = [
    "AUTHORITY",
    "EXTENSION_URI",
    "MANIFEST_URI",
    "MANIFEST_URI_PREFIX",
    "SCHEMA_URI_PREFIX",
    "TAG_URI_PREFIX",
    "get_extensions",
    "get_resource_mappings",
    "schemas_root",
]


def schemas_root() -> Traversable:
    """Return the directory holding the schema files (``manifests/`` below it).

    The top-level ``schemas/`` folder of the source tree is the only copy. A wheel ships it
    as ``wfc3gwcs/asdf/schemas`` (the data package ``wfc3gwcs.asdf.schemas``, a setuptools
    ``package-dir`` mapping in ``pyproject.toml``), found with :mod:`importlib.resources`;
    in a source tree or an editable install the package has no such folder and the
    ``schemas/`` folder next to it is used.
    """
    packaged = resources.files("wfc3gwcs.asdf") / "schemas"
    if (packaged / "manifests").is_dir():
        return packaged
    source = Path(__file__).resolve().parents[2] / "schemas"
    if (source / "manifests").is_dir():
        return source
    raise RuntimeError(
        f"wfc3gwcs ASDF schemas not found in {packaged} nor in {source}: the installation "
        "is incomplete"
    )


def get_resource_mappings() -> list[DirectoryResourceMapping]:
    """Return the resource mappings of the schemas and manifests (``asdf.resource_mappings``)."""
    root = schemas_root()
    return [
        DirectoryResourceMapping(root, SCHEMA_URI_PREFIX),
        DirectoryResourceMapping(root / "manifests", MANIFEST_URI_PREFIX),
    ]


def get_extensions() -> list[ManifestExtension]:
    """Return the wfc3gwcs extensions (``asdf.extensions`` entry point)."""
    from .fused import FastWCSConverter, FusedChainConverter
    from .inverse import (
        LegacyCorrectionInverseConverter,
        PolynomialInverseConverter,
        TableInverseConverter,
    )
    from .lithographic import LithographicTableConverter
    from .solution import SolutionConverter

    converters = [LithographicTableConverter(), TableInverseConverter(),
                  PolynomialInverseConverter(), LegacyCorrectionInverseConverter(),
                  SolutionConverter(), FusedChainConverter(), FastWCSConverter()]
    return [ManifestExtension.from_uri(MANIFEST_URI, converters=converters)]
