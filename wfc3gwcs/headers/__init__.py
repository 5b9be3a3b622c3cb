"""Reading and checking the FITS headers of a WFC3/UVIS exposure, before any WCS is built.

* :mod:`.checks`: refusals of broken files and headers (truncated, duplicated extensions,
  unreadable WCS keywords), each a :class:`~wfc3gwcs.errors.HeaderError` naming the keyword;
* :mod:`.geometry`: the image shape and subarray offset checked against the chip;
* :mod:`.chip`: :func:`read_chip_header`, one SCI extension read and checked into a
  :class:`ChipHeader`.
"""

from .checks import HeaderError
from .chip import ChipHeader, nearest_filter, read_chip_header, sci_extensions
from .geometry import check_image_geometry

__all__ = [
    "ChipHeader",
    "HeaderError",
    "check_image_geometry",
    "nearest_filter",
    "read_chip_header",
    "sci_extensions",
]
