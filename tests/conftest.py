"""Shared fixtures, and the ``docs`` marker of the slow documentation checks.

``python -m pytest`` runs everything (the README's test command). The documentation build
(``tests/project/test_docs.py``) and the tutorial notebooks (``docs/tutorials/*.ipynb``, collected
by nbmake) carry the ``docs`` marker, so ``.ci/run`` runs them as a step of their own:
``python -m pytest -m "not docs"`` then ``python -m pytest -m docs``.
"""

from __future__ import annotations

import os
import tempfile

import numpy as np
import pytest

import wfc3gwcs

# The write-back keeps its fitted approximations on disk (wfc3gwcs.wcs.fits_reuse): the
# tests use a folder of their own, so they never read a user's (or an earlier run's) cache;
# subprocesses inherit it.
os.environ["WFC3GWCS_CACHE_DIR"] = tempfile.mkdtemp(prefix="wfc3gwcs-test-cache-")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark the notebooks ``docs`` (nbmake items have no module to hold a marker)."""
    for item in items:
        if item.path.suffix == ".ipynb":
            item.add_marker(pytest.mark.docs)


@pytest.fixture(params=[(f, c) for f in wfc3gwcs.FILTERS for c in (1, 2)],
                ids=lambda fc: f"{fc[0]}-chip{fc[1]}")
def filter_chip(request):
    """Every (filter, chip) of the bundled solution."""
    return request.param


@pytest.fixture
def rng():
    return np.random.default_rng(20110622)


def pytest_configure(config: pytest.Config) -> None:
    """The tests check the compiled kernels: a kernel not in numba's cache compiles in the
    test process on first use (``WFC3GWCS_BACKGROUND_COMPILE=0``, inherited by the tests'
    subprocesses), as before the interpreted first calls of issue 26, which
    ``tests/fast/test_warmup.py`` switches on and ``tests/fast/test_interpreted.py`` calls
    directly."""
    import os

    os.environ["WFC3GWCS_BACKGROUND_COMPILE"] = "0"
