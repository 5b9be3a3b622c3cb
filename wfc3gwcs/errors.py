"""The exceptions and warnings of wfc3gwcs, with a common base for each.

Catch :class:`Wfc3GwcsError` for any error the package raises on purpose (each also
subclasses the built-in it always did, ``ValueError``, so existing ``except ValueError``
code keeps working), or filter :class:`Wfc3GwcsWarning` for all its warnings (each a
``UserWarning``). Every class is importable from :mod:`wfc3gwcs` and, as before, from the
module that raises it (``wfc3gwcs.asdf.FileFormatError``,
``wfc3gwcs.pointing.fit.PointingFitError``...). This module imports nothing from the
package: any module may import it.

To add an error: define it here (subclassing :class:`Wfc3GwcsError` and the built-in it
stands for), add it to ``__all__`` and to ``_SOURCES``/``__all__`` in
``wfc3gwcs/__init__.py``.
"""

from __future__ import annotations

__all__ = [
    "ConvergenceWarning",
    "DegeneracyError",
    "FileFormatError",
    "HeaderError",
    "PointingFitError",
    "PointingFitWarning",
    "SolutionMismatchError",
    "SparseCellWarning",
    "Wfc3GwcsError",
    "Wfc3GwcsWarning",
]


class Wfc3GwcsError(Exception):
    """Base of the errors wfc3gwcs raises on purpose; the message names the bad value."""


class Wfc3GwcsWarning(UserWarning):
    """Base of the warnings wfc3gwcs issues."""


# -- files (wfc3gwcs.asdf) ------------------------------------------------------------------
class FileFormatError(Wfc3GwcsError, ValueError):
    """An ASDF file is not a valid wfc3gwcs file; the message names the problem."""


# -- solutions (wfc3gwcs.solutions) ---------------------------------------------------------
class SolutionMismatchError(Wfc3GwcsError, ValueError):
    """A user-supplied solution is for another filter or chip than the data it is used on."""


# -- headers and pointing fits (wfc3gwcs.wcs) -----------------------------------------------
class HeaderError(Wfc3GwcsError, ValueError):
    """A FITS header the Bellini et al. (2011) solution cannot be applied to."""


class PointingFitError(Wfc3GwcsError, ValueError):
    """A pointing fit too poor for the header to be a WFC3/UVIS _flt/_flc header."""


class PointingFitWarning(Wfc3GwcsWarning):
    """A poor pointing fit accepted on request (``bad_fit="warn"``)."""


# -- self-calibration (wfc3gwcs.calibration) ------------------------------------------------
class ConvergenceWarning(Wfc3GwcsWarning):
    """The iteration stopped at ``max_iterations`` before the update became negligible."""


class SparseCellWarning(Wfc3GwcsWarning):
    """Some look-up-table cells hold fewer than ``min_stars`` stars and were not updated."""


class DegeneracyError(Wfc3GwcsError, ValueError):
    """The exposures cannot constrain the solution (too few, no roll or dither spread)."""
