"""The asdf extension and resource mappings of wfc3gwcs (entry-point functions).

Both functions are registered in ``pyproject.toml``: ``asdf.resource_mappings`` ->
:func:`get_resource_mappings`, ``asdf.extensions`` -> :func:`get_extensions`. They import
nothing heavy: converters name their types as strings, so astropy models are only
imported when a file actually uses them.
"""

from __future__ import annotations

from pathlib import Path

from asdf.extension import ManifestExtension
from asdf.resource import DirectoryResourceMapping

__all__ = [
    "AUTHORITY",
    "EXTENSION_URI",
    "MANIFEST_URI",
    "SCHEMA_URI_PREFIX",
    "TAG_URI_PREFIX",
    "get_extensions",
    "get_resource_mappings",
    "schemas_root",
]

#: URI authority of every wfc3gwcs resource.
AUTHORITY: str = "wfc3gwcs.org"
_BASE = f"asdf://{AUTHORITY}/wfc3gwcs"
#: Prefix of tag URIs: ``TAG_URI_PREFIX + "lithographic_table-1.0.0"``.
TAG_URI_PREFIX: str = f"{_BASE}/tags/"
#: Prefix of schema URIs.
SCHEMA_URI_PREFIX: str = f"{_BASE}/schemas/"
#: Prefix of manifest URIs.
MANIFEST_URI_PREFIX: str = f"{_BASE}/manifests/"
#: The current manifest and extension.
MANIFEST_URI: str = f"{MANIFEST_URI_PREFIX}wfc3gwcs-1.1.0"
EXTENSION_URI: str = f"{_BASE}/extensions/wfc3gwcs-1.1.0"


def schemas_root() -> Path:
    """Return the directory holding the schema files (``manifests/`` below it).

    In a wheel install this is ``wfc3gwcs/asdf/schemas`` (copied from the top-level
    ``schemas/`` folder at build time); in a source tree or editable install it is the
    symbolic link of the same name, which points at ``schemas/``.
    """
    root = Path(__file__).resolve().parent / "schemas"
    if not (root / "manifests").is_dir():
        raise RuntimeError(
            f"wfc3gwcs ASDF schemas not found at {root}: the installation is incomplete"
        )
    return root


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
