"""``__version__``: the installed distribution's version (``0.0.0`` in a source tree without
package metadata). A leaf module: every module that records the version imports it from
here, never from the package root."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

__all__ = ["__version__"]


def _version() -> str:
    try:
        return version("wfc3gwcs")
    except PackageNotFoundError:  # pragma: no cover - running from a source tree
        return "0.0.0"


#: The version of wfc3gwcs (what files, FITS headers and ``--version`` record).
__version__: str = _version()
