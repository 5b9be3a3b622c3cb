"""Helpers shared by the tests (and usable by anyone testing code built on wfc3gwcs).

* :mod:`wfc3gwcs.testing.cases`: objects of every kind the ASDF files hold
  (:func:`~wfc3gwcs.testing.cases.small_wcs`, ``model_cases``, ``solution_cases``,
  ``wcs_cases``);
* :mod:`wfc3gwcs.testing.assertions`: bit-identical outputs, same models, real round
  trips through ASDF files (needs ``pytest``, the ``test`` extra);
* :mod:`wfc3gwcs.testing.files`: writing invalid files without validation.

Nothing in the package imports this subpackage.
"""
