"""Writing the pipeline's WCS back to FITS, in the forms HST tools read, and undoing it.

* :mod:`.export`: a TAN-SIP export of one WCS with its error measured on a dense grid;
* :mod:`.lookup`: one chip's FITS WCS, TAN-SIP plus the look-up tables that keep the
  lithographic jumps;
* :mod:`.fits_reuse`: that approximation fitted once per solution and chip, moved to each
  pointing;
* :mod:`.headerlet`: the previous WCS archived whole in a headerlet;
* :mod:`.identity`: the keywords (IDCTAB, NPOLFILE, ...) that name the new distortion;
* :mod:`.update`: :func:`update_fits`, the write-back into a copy of the file;
* :mod:`.restore`: :func:`restore_fits`, the archived WCS put back.

Imported on use (``import wfc3gwcs.writeback.update``): the package itself imports none
of them, so reading a header does not load the writers.
"""
