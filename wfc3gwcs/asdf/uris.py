"""The URIs of the wfc3gwcs ASDF resources: tags, schemas, manifest and extension.

A leaf module (it imports nothing of the package), so that the converters and
:mod:`wfc3gwcs.asdf.extension`, which imports the converters, both take their URIs from
here without importing each other.
"""

from __future__ import annotations

__all__ = [
    "AUTHORITY",
    "EXTENSION_URI",
    "MANIFEST_URI",
    "MANIFEST_URI_PREFIX",
    "SCHEMA_URI_PREFIX",
    "TAG_URI_PREFIX",
]

#: URI authority of every wfc3gwcs resource.
AUTHORITY: str = "wfc3gwcs.org"
_BASE = f"asdf://{AUTHORITY}/wfc3gwcs"
#: Prefix of tag URIs: ``TAG_URI_PREFIX + "lithographic_table-1.1.0"``.
TAG_URI_PREFIX: str = f"{_BASE}/tags/"
#: Prefix of schema URIs.
SCHEMA_URI_PREFIX: str = f"{_BASE}/schemas/"
#: Prefix of manifest URIs.
MANIFEST_URI_PREFIX: str = f"{_BASE}/manifests/"
#: The current manifest and extension.
MANIFEST_URI: str = f"{MANIFEST_URI_PREFIX}wfc3gwcs-1.1.0"
EXTENSION_URI: str = f"{_BASE}/extensions/wfc3gwcs-1.1.0"
